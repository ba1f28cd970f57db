//! `actions.json` of a model folder: the one-substation topologies the competition agent
//! simulates at hazard, mined on training scenarios by a search expert
//! (`grid-eval mine-actions`, see [`crate::competition`]). Each entry is a target bus vector of
//! one substation (every element, 1 or 2); applying it leaves disconnected line ends alone.

use std::path::{Path, PathBuf};

use grid::Network;
use serde::{Deserialize, Serialize};

pub use crate::candidates::TableEntry;

use crate::competition::CompetitionConfig;
use crate::model::GridIdentity;
use crate::AgentError;

/// Format tag of `actions.json`.
pub const TABLE_FORMAT: &str = "gridagent-actions/1";

/// File name inside a model folder.
pub const TABLE_FILE: &str = "actions.json";

/// How a table was made (enough to make it again).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TableProvenance {
    /// The command line that wrote it.
    pub command: String,
    pub env: String,
    pub scenarios: Vec<String>,
    pub seeds: Vec<u64>,
    /// Splits per substation the expert searched.
    pub cap: usize,
    /// Candidates the expert had per search (before reconnections).
    pub expert_candidates: usize,
    /// The expert's maintenance lookahead (steps).
    #[serde(default)]
    pub expert_lookahead: i32,
    /// Searches the expert made, and how many of them chose a topology of the table.
    pub searches: u64,
    pub topology_wins: u64,
    /// Steps played, and survived, by the expert over the mining episodes.
    pub steps_played: u64,
    pub steps_max: u64,
}

/// The content of `actions.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActionTable {
    pub format: String,
    pub grid: GridIdentity,
    pub provenance: TableProvenance,
    /// How the competition agent uses the table.
    #[serde(default)]
    pub settings: CompetitionConfig,
    /// Most chosen first.
    pub actions: Vec<TableEntry>,
}

impl ActionTable {
    pub fn path(dir: &Path) -> PathBuf {
        dir.join(TABLE_FILE)
    }

    /// Read and check `dir/actions.json` against grid `net`.
    pub fn load(dir: &Path, net: &Network) -> Result<ActionTable, AgentError> {
        let path = ActionTable::path(dir);
        let text = std::fs::read_to_string(&path).map_err(|e| AgentError::Model { path: path.clone(), msg: e.to_string() })?;
        let table: ActionTable = serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(&text))
            .map_err(|e| AgentError::Model { path: path.clone(), msg: format!("{}: {}", e.path(), e.inner()) })?;
        table.validate(net).map_err(|msg| AgentError::Model { path: path.clone(), msg })?;
        Ok(table)
    }

    /// Every entry names a substation of the grid with one bus (1 or 2) per element, and no
    /// entry is there twice.
    pub fn validate(&self, net: &Network) -> Result<(), String> {
        if self.format != TABLE_FORMAT {
            return Err(format!("format `{}` (expected `{TABLE_FORMAT}`)", self.format));
        }
        self.grid.check(net).map_err(|e| e.to_string())?;
        let mut seen = std::collections::HashSet::new();
        if self.settings.table_size == 0 {
            return Err("settings.table_size: 0 leaves the search nothing from the table".into());
        }
        if let Some(r) = self.settings.recovery_rho.filter(|r| !(r.is_finite() && *r > 0.0)) {
            return Err(format!("settings.recovery_rho must be a positive number, got {r}"));
        }
        for (k, e) in self.actions.iter().enumerate() {
            if e.sub >= net.n_sub() {
                return Err(format!("actions[{k}].sub: {} is not a substation (the grid has {})", e.sub, net.n_sub()));
            }
            let n = net.layout.sub_info[e.sub];
            if e.buses.len() != n {
                return Err(format!("actions[{k}].buses: {} entries, substation {} has {n} elements", e.buses.len(), e.sub));
            }
            if let Some(b) = e.buses.iter().find(|b| !matches!(b, 1 | 2)) {
                return Err(format!("actions[{k}].buses: bus {b} (1 or 2 expected)"));
            }
            if !seen.insert((e.sub, e.buses.clone())) {
                return Err(format!("actions[{k}]: substation {} {:?} is listed twice", e.sub, e.buses));
            }
        }
        Ok(())
    }

    pub fn save(&self, dir: &Path) -> std::io::Result<PathBuf> {
        let path = ActionTable::path(dir);
        std::fs::write(&path, serde_json::to_string_pretty(self).expect("serialisable") + "\n")?;
        Ok(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case14() -> Network {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/l2rpn_case14_sandbox");
        grid::EnvSpec::from_dir(dir).unwrap().network.as_ref().clone()
    }

    fn table(net: &Network, actions: Vec<TableEntry>) -> ActionTable {
        ActionTable {
            format: TABLE_FORMAT.into(),
            grid: GridIdentity::of(net),
            provenance: TableProvenance::default(),
            settings: CompetitionConfig::default(),
            actions,
        }
    }

    #[test]
    fn bad_entries_are_named() {
        let net = case14();
        let n1 = net.layout.sub_info[1];
        let ok = TableEntry { sub: 1, buses: vec![1; n1], wins: 3 };
        assert!(table(&net, vec![ok.clone()]).validate(&net).is_ok());
        let e = table(&net, vec![TableEntry { sub: 99, ..ok.clone() }]).validate(&net).unwrap_err();
        assert!(e.contains("actions[0].sub"), "{e}");
        let e = table(&net, vec![ok.clone(), TableEntry { buses: vec![1; n1 + 1], ..ok.clone() }]).validate(&net).unwrap_err();
        assert!(e.contains("actions[1].buses") && e.contains("elements"), "{e}");
        let mut three = ok.clone();
        three.buses[0] = 3;
        assert!(table(&net, vec![three]).validate(&net).unwrap_err().contains("bus 3"));
        assert!(table(&net, vec![ok.clone(), ok.clone()]).validate(&net).unwrap_err().contains("twice"));
        let mut wrong = table(&net, vec![ok]);
        wrong.format = "other/1".into();
        assert!(wrong.validate(&net).unwrap_err().contains("format"));
    }

    #[test]
    fn a_table_round_trips_through_its_file() {
        let net = case14();
        let dir = std::env::temp_dir().join(format!("gridagent-actions-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let n = net.layout.sub_info[4];
        let mut buses = vec![1; n];
        buses[n - 1] = 2;
        buses[n - 2] = 2;
        let t = table(&net, vec![TableEntry { sub: 4, buses, wins: 7 }]);
        t.save(&dir).unwrap();
        assert_eq!(ActionTable::load(&dir, &net).unwrap(), t);
        std::fs::write(ActionTable::path(&dir), "{\"format\": 1}").unwrap();
        let e = ActionTable::load(&dir, &net).unwrap_err().to_string();
        assert!(e.contains("actions.json") && e.contains("format"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
