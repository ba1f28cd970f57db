//! `train/splits.json`: the fixed episode splits of each grid, read once, here, by `grid-eval`
//! (`--split`) and by the trainer (through the bindings' `split`). Training samples windows of
//! the `train` scenarios; `valid` chooses checkpoints and settings; `test` is never trained or
//! chosen on.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// Why a splits file could not be used: the message names the file and the entry.
#[derive(Debug, thiserror::Error)]
#[error("{}: {msg}", path.display())]
pub struct SplitsError {
    pub path: PathBuf,
    pub msg: String,
}

/// One held-out episode: a whole scenario (or a window of it) with its maintenance seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeEntry {
    pub scenario: String,
    #[serde(default)]
    pub start: usize,
    #[serde(default)]
    pub max_steps: Option<usize>,
    #[serde(default)]
    pub seed: u64,
    #[serde(default = "one")]
    pub stress: f64,
}

/// The windows training draws from: a scenario, a start, a stress (and a random maintenance
/// seed when `random_seed`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainWindows {
    pub scenarios: Vec<String>,
    #[serde(default = "first_row")]
    pub starts: Vec<usize>,
    #[serde(default)]
    pub max_steps: Option<usize>,
    #[serde(default)]
    pub random_seed: bool,
    #[serde(default = "unstressed")]
    pub stress: Vec<f64>,
}

/// The splits of one grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvSplit {
    /// SMAAC's goal-space mask for this grid (substations with more elements are controlled).
    pub mask: usize,
    pub train: TrainWindows,
    pub valid: Vec<EpisodeEntry>,
    pub test: Vec<EpisodeEntry>,
}

fn one() -> f64 {
    1.0
}

fn first_row() -> Vec<usize> {
    vec![0]
}

fn unstressed() -> Vec<f64> {
    vec![1.0]
}

/// Which part of a split.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SplitName {
    Train,
    Valid,
    Test,
}

impl std::str::FromStr for SplitName {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "train" => Ok(SplitName::Train),
            "valid" => Ok(SplitName::Valid),
            "test" => Ok(SplitName::Test),
            other => Err(format!("unknown split `{other}` (train, valid or test)")),
        }
    }
}

impl EnvSplit {
    /// The split of grid `env_name` in `path` (keys starting with `_` are comments).
    pub fn load(path: &Path, env_name: &str) -> Result<EnvSplit, SplitsError> {
        let bad = |msg: String| SplitsError { path: path.to_path_buf(), msg };
        let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read: {e}")))?;
        let mut all: BTreeMap<String, serde_json::Value> = serde_json::from_str(&text).map_err(|e| bad(format!("invalid JSON: {e}")))?;
        let Some(entry) = all.remove(env_name) else {
            let known: Vec<&str> = all.keys().map(String::as_str).filter(|k| !k.starts_with('_')).collect();
            return Err(bad(format!("no split for {env_name} (known: {})", known.join(", "))));
        };
        // the error names the field (`{env}.valid[3].seed: invalid type ...`)
        serde_path_to_error::deserialize(entry).map_err(|e| bad(format!("{env_name}.{}: {}", e.path(), e.inner())))
    }

    /// The held-out episodes of `name`; training windows are not episodes (`None`).
    pub fn episodes(&self, name: SplitName) -> Option<&[EpisodeEntry]> {
        match name {
            SplitName::Train => None,
            SplitName::Valid => Some(&self.valid),
            SplitName::Test => Some(&self.test),
        }
    }

    /// The scenarios of `name` in the split's order: the training list, or one per held-out
    /// entry (a scenario held out several times, at other stresses or seeds, comes as often).
    pub fn scenarios(&self, name: SplitName) -> Vec<String> {
        match self.episodes(name) {
            None => self.train.scenarios.clone(),
            Some(eps) => eps.iter().map(|e| e.scenario.clone()).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn committed() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../train/splits.json")
    }

    /// Every grid of the committed file reads, with disjoint train / valid / test scenarios on
    /// the generated sets.
    #[test]
    fn the_committed_splits_read() {
        for env in
            ["rte_case5_example", "l2rpn_case14_sandbox", "l2rpn_wcci_2020", "l2rpn_wcci_2020_generated", "l2rpn_case14_sandbox_generated"]
        {
            let s = EnvSplit::load(&committed(), env).unwrap();
            assert!(!s.train.scenarios.is_empty() && !s.valid.is_empty() && !s.test.is_empty(), "{env}");
        }
        let g = EnvSplit::load(&committed(), "l2rpn_wcci_2020_generated").unwrap();
        let (train, valid, test) = (g.scenarios(SplitName::Train), g.scenarios(SplitName::Valid), g.scenarios(SplitName::Test));
        assert_eq!((train.len(), valid.len(), test.len()), (32, 8, 8));
        assert!(test.iter().all(|t| !train.contains(t) && !valid.contains(t)));
        assert_eq!(g.test[3].seed, 3);
    }

    /// A wrong entry is named with its path; an unknown grid lists the known ones.
    #[test]
    fn errors_name_the_entry() {
        let dir = std::env::temp_dir().join(format!("gridagent-splits-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("splits.json");
        std::fs::write(
            &path,
            r#"{"_doc": "x", "g": {"mask": 2, "train": {"scenarios": ["a"]}, "valid": [{"scenario": "b", "seed": "one"}], "test": []}}"#,
        )
        .unwrap();
        let e = EnvSplit::load(&path, "g").unwrap_err().to_string();
        assert!(e.contains("g.valid[0].seed") && e.contains("splits.json"), "{e}");
        let e = EnvSplit::load(&path, "h").unwrap_err().to_string();
        assert!(e.contains("no split for h (known: g)"), "{e}");
        std::fs::write(&path, r#"{"g": {"mask": 2, "train": {"scenarios": ["a"]}, "valid": [], "test": []}}"#).unwrap();
        let s = EnvSplit::load(&path, "g").unwrap();
        assert_eq!((s.train.starts.clone(), s.train.stress.clone(), s.train.random_seed), (vec![0], vec![1.0], false));
        let _ = std::fs::remove_dir_all(dir);
    }
}
