//! A model folder (`models/<env>/`): `policy.onnx`, `model.json` (grid identity, feature
//! spec, goal space, thresholds, ONNX contract, provenance), `README.md`, `parity.json`.

use std::path::{Path, PathBuf};

use grid::Network;
use serde::{Deserialize, Serialize};

use crate::features::FeatureSpec;
use crate::goal::GoalSpace;
use crate::AgentError;

/// Format tag written in every `model.json`.
pub const MODEL_FORMAT: &str = "gridagent-smaac/1";

/// The grid a model was trained for: a model used on another grid is refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridIdentity {
    pub env_name: String,
    /// [`Network::fingerprint`]: element names and substation layout.
    pub fingerprint: String,
    pub dim_topo: usize,
    pub n_sub: usize,
    pub n_line: usize,
}

impl GridIdentity {
    pub fn of(net: &Network) -> GridIdentity {
        GridIdentity {
            env_name: net.name.clone(),
            fingerprint: net.fingerprint(),
            dim_topo: net.dim_topo(),
            n_sub: net.n_sub(),
            n_line: net.n_line(),
        }
    }

    /// Refuse a grid that is not this one.
    pub fn check(&self, net: &Network) -> Result<(), AgentError> {
        let other = GridIdentity::of(net);
        if other.dim_topo != self.dim_topo || other.fingerprint != self.fingerprint {
            return Err(AgentError::WrongGrid {
                model: format!("{} (dim_topo {}, fingerprint {})", self.env_name, self.dim_topo, self.fingerprint),
                grid: format!("{} (dim_topo {}, fingerprint {})", other.env_name, other.dim_topo, other.fingerprint),
            });
        }
        Ok(())
    }
}

/// When the agent thinks and how it acts (SMAAC's hyper-parameters of the rule layer).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Thresholds {
    /// δh: hazard when a line's rho reaches this (0.9; 0.85 on small lines, see features).
    pub hazard_rho: f64,
    /// δτ: an element goes to bus 2 when its goal entry is above this.
    pub bus: f64,
    /// A goal is dropped after this many low-level steps.
    pub max_low_steps: usize,
    /// Which disconnected lines the rule layer reconnects by itself.
    #[serde(default)]
    pub reconnection: Reconnection,
    /// Recovery rule (beyond the paper; off when absent): out of hazard and with no goal in
    /// progress, put one split substation back on bus 1 when `simulate` says the max rho
    /// after it stays below this. A goal that split buses in a hazard then gives its losses
    /// back once the hazard is over, instead of keeping the topology to the episode's end.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recovery_rho: Option<f64>,
    /// How the recovery rule judges a return to bus 1: `simulate` (the default) as above, or
    /// `observed`: without `simulate`, when the observed max rho is below `recovery_rho`, so
    /// that an agent served without simulation (`smaac`) keeps the rule.
    #[serde(default, skip_serializing_if = "RecoveryCheck::is_default")]
    pub recovery_check: RecoveryCheck,
    /// Undo rule (beyond the paper; off when absent), observed, no simulation: when the max
    /// rho seen after a goal's steps is at least this and above the max rho the goal started
    /// from, the goal is dropped, its substations go back to the buses they had before it (one
    /// per step, as cooldowns allow), and the policy is not asked again until the hazard is
    /// over. A policy out of its training distribution then cannot hold the grid in a split
    /// that makes the overload worse until a cascade ends the episode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub undo_rho: Option<f64>,
}

/// What the recovery rule looks at before it puts a substation back on bus 1.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecoveryCheck {
    /// The simulated max rho after the return.
    #[default]
    Simulate,
    /// The observed max rho now (no simulation).
    Observed,
}

impl RecoveryCheck {
    fn is_default(&self) -> bool {
        *self == RecoveryCheck::Simulate
    }
}

/// The line reconnection rule.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reconnection {
    /// The paper's rule: only lines with both ends outside the controllable substations (the
    /// goal topology is meant to handle the others), at any time.
    #[default]
    OutsideGoal,
    /// Also every other line, while no goal is being executed (beyond the paper: a goal's
    /// `set_bus` never reconnects a line, so otherwise a line back from maintenance at a
    /// controllable substation stays out for the rest of the episode).
    Any,
}

/// ONNX tensor names and shapes (batch first, always 1 at serving time).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TensorSpec {
    pub name: String,
    pub shape: Vec<usize>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OnnxSpec {
    /// features [1, N, 5 × history], adjacency [1, N, N], topology [1, N]
    pub inputs: Vec<TensorSpec>,
    /// goal [1, goal_dim], tanh(mu)
    pub output: TensorSpec,
    pub opset: i64,
}

/// Where a model comes from.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    pub trainer: String,
    #[serde(default)]
    pub commit: String,
    #[serde(default)]
    pub updates: u64,
    #[serde(default)]
    pub env_steps: u64,
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub notes: String,
}

/// The content of `model.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelMeta {
    pub format: String,
    pub grid: GridIdentity,
    pub features: FeatureSpec,
    pub goal: GoalSpace,
    pub thresholds: Thresholds,
    pub low_level_rule: String,
    pub onnx: OnnxSpec,
    pub provenance: Provenance,
}

/// `dir/model.json` read as `T` (and its path); the error names the field
/// (`thresholds.recovery_rho: invalid type ...`), not only a column.
fn read_model_json<T: serde::de::DeserializeOwned>(dir: &Path) -> Result<(PathBuf, T), AgentError> {
    let path = dir.join("model.json");
    let text = std::fs::read_to_string(&path).map_err(|e| AgentError::Model { path: path.clone(), msg: e.to_string() })?;
    let value = serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(&text))
        .map_err(|e| AgentError::Model { path: path.clone(), msg: format!("{}: {}", e.path(), e.inner()) })?;
    Ok((path, value))
}

impl ModelMeta {
    /// Read and check `dir/model.json` against grid `net`.
    pub fn load(dir: &Path, net: &Network) -> Result<ModelMeta, AgentError> {
        let (path, meta): (_, ModelMeta) = read_model_json(dir)?;
        meta.validate(&path, net)?;
        Ok(meta)
    }

    /// The environment a model folder was trained on (`grid.env_name` of its `model.json`),
    /// read before the grid is loaded to check the rest against.
    pub fn env_name(dir: &Path) -> Result<String, AgentError> {
        #[derive(Deserialize)]
        struct GridOnly {
            grid: GridIdentity,
        }
        let (_, only): (_, GridOnly) = read_model_json(dir)?;
        Ok(only.grid.env_name)
    }

    fn validate(&self, path: &Path, net: &Network) -> Result<(), AgentError> {
        let bad = |msg: String| AgentError::Model { path: path.to_path_buf(), msg };
        if self.format != MODEL_FORMAT {
            return Err(bad(format!("format `{}` (expected `{MODEL_FORMAT}`)", self.format)));
        }
        self.grid.check(net)?;
        let n = net.dim_topo();
        if self.features.p_mean.len() != n || self.features.p_std.len() != n {
            return Err(bad(format!("features.p_mean / p_std need {n} values")));
        }
        if self.features.history == 0 {
            return Err(bad("features.history must be at least 1".into()));
        }
        let expected = GoalSpace::new(net, self.goal.mask, self.goal.mask_hi, self.goal.bus_threshold);
        if expected.subs != self.goal.subs || expected.dim != self.goal.dim {
            return Err(bad(format!(
                "goal space does not match the grid for mask {} (expected subs {:?}, dim {})",
                self.goal.mask, expected.subs, expected.dim
            )));
        }
        if self.low_level_rule != "capa" {
            return Err(bad(format!("low_level_rule `{}` is not supported (capa)", self.low_level_rule)));
        }
        if let Some(r) = self.thresholds.recovery_rho {
            if !(r.is_finite() && r > 0.0) {
                return Err(bad(format!("thresholds.recovery_rho must be a positive number, got {r}")));
            }
        }
        if self.onnx.inputs.len() != 3 {
            return Err(bad("onnx.inputs must list features, adjacency, topology".into()));
        }
        let f = self.features.features_per_node();
        let want = [vec![1, n, f], vec![1, n, n], vec![1, n]];
        for (t, w) in self.onnx.inputs.iter().zip(&want) {
            if &t.shape != w {
                return Err(bad(format!("onnx input `{}` has shape {:?}, the grid needs {:?}", t.name, t.shape, w)));
            }
        }
        if self.onnx.output.shape != [1, self.goal.dim] {
            return Err(bad(format!("onnx output shape {:?}, the goal needs [1, {}]", self.onnx.output.shape, self.goal.dim)));
        }
        Ok(())
    }

    /// The model folder under `models_root` for grid `net`: `models_root/<env name>` when it
    /// exists, else the first folder (by name) whose `model.json` was trained on this grid. An
    /// env folder of generated scenarios has its own name and the original's grid, so the
    /// original's model serves it.
    pub fn find_for(models_root: &Path, net: &Network) -> Option<PathBuf> {
        let own = models_root.join(&net.name);
        if own.join("model.json").is_file() {
            return Some(own);
        }
        let mut dirs: Vec<PathBuf> =
            std::fs::read_dir(models_root).ok()?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_dir()).collect();
        dirs.sort();
        dirs.into_iter().find(|d| ModelMeta::load(d, net).is_ok())
    }

    pub fn save(&self, dir: &Path) -> std::io::Result<PathBuf> {
        let path = dir.join("model.json");
        std::fs::write(&path, serde_json::to_string_pretty(self).expect("serialisable"))?;
        Ok(path)
    }

    /// A fresh description for grid `net` with the SMAAC defaults (mask 5, δh 0.9, δτ 0.1,
    /// 19 low-level steps, history 6).
    pub fn smaac_defaults(net: &Network, features: FeatureSpec, mask: usize) -> ModelMeta {
        let goal = GoalSpace::new(net, mask, 19, 0.1);
        let n = net.dim_topo();
        let f = features.features_per_node();
        ModelMeta {
            format: MODEL_FORMAT.into(),
            grid: GridIdentity::of(net),
            thresholds: Thresholds {
                hazard_rho: features.danger_rho,
                bus: goal.bus_threshold,
                max_low_steps: 19,
                reconnection: Reconnection::OutsideGoal,
                recovery_rho: None,
                recovery_check: RecoveryCheck::Simulate,
                undo_rho: None,
            },
            onnx: OnnxSpec {
                inputs: vec![
                    TensorSpec { name: "features".into(), shape: vec![1, n, f] },
                    TensorSpec { name: "adjacency".into(), shape: vec![1, n, n] },
                    TensorSpec { name: "topology".into(), shape: vec![1, n] },
                ],
                output: TensorSpec { name: "goal".into(), shape: vec![1, goal.dim] },
                opset: 17,
            },
            features,
            goal,
            low_level_rule: "capa".into(),
            provenance: Provenance::default(),
        }
    }
}
