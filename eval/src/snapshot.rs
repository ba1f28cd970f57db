//! The moment of an episode `--plot-grid` draws, and what is kept of it (no drawing here:
//! the episode runner keeps it whatever the crate's features).

/// When an episode's grid is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SnapshotAt {
    /// The state after this step (0: the first observation).
    Step(usize),
    /// The state the fatal step was played from (lost episodes only).
    GameOver,
}

impl std::str::FromStr for SnapshotAt {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "game-over" => Ok(SnapshotAt::GameOver),
            n => n.parse().map(SnapshotAt::Step).map_err(|_| format!("`{n}`: a step number or `game-over`")),
        }
    }
}

/// What is drawn of one moment of an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct GridSnapshot {
    /// Steps played when the state was seen.
    pub step: usize,
    pub rho: Vec<f64>,
    pub line_status: Vec<bool>,
    pub topo_vect: Vec<i32>,
}

impl GridSnapshot {
    pub fn of(step: usize, obs: &grid::Observation) -> GridSnapshot {
        GridSnapshot { step, rho: obs.rho.clone(), line_status: obs.line_status.clone(), topo_vect: obs.topo_vect.clone() }
    }
}
