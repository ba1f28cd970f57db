//! Typed errors of the `grid` crate.

use std::path::PathBuf;

/// A Grid2Op environment folder could not be read: the message names the file and the field.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: field `{field}`: {msg}", path.display())]
    Format { path: PathBuf, field: String, msg: String },
    /// A multi-mix env folder (Grid2Op's `MultiMixEnvironment`, e.g. l2rpn_neurips_2020_track2):
    /// one mix is played at a time, by its subfolder.
    #[error("{} is a multi-mix env folder: play one of its mixes, {}", path.display(), mixes.iter().map(|m| path.join(m).display().to_string()).collect::<Vec<_>>().join(", "))]
    MultiMix { path: PathBuf, mixes: Vec<String> },
}

impl EnvError {
    pub(crate) fn format(path: impl Into<PathBuf>, field: impl Into<String>, msg: impl Into<String>) -> Self {
        EnvError::Format { path: path.into(), field: field.into(), msg: msg.into() }
    }
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        EnvError::Io { path: path.into(), source }
    }
}

/// Kind of element named in an [`PowerFlowError`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ElementKind {
    Load,
    Gen,
    Line,
    Shunt,
}

impl std::fmt::Display for ElementKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ElementKind::Load => "load",
            ElementKind::Gen => "generator",
            ElementKind::Line => "line",
            ElementKind::Shunt => "shunt",
        })
    }
}

/// Why a power flow has no solution. In an episode each of these is a game over.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PowerFlowError {
    /// A load or generator is disconnected (bus -1): Grid2Op without detachment forbids it.
    #[error("{kind} {id} is disconnected")]
    ElementDisconnected { kind: ElementKind, id: usize },
    /// A load or generator sits on a bus that the slack cannot reach.
    #[error("{kind} {id} is on an island without the slack bus")]
    IsolatedElement { kind: ElementKind, id: usize },
    /// Some energised buses are not connected to the slack bus (no load or generator on them).
    #[error("the grid is split: {n_buses} bus(es) are not connected to the slack bus")]
    SplitGrid { n_buses: usize },
    /// The slack generator is disconnected.
    #[error("the slack generator is disconnected")]
    SlackDisconnected,
    /// Newton-Raphson did not reach the tolerance.
    #[error("the AC power flow diverged after {iterations} iterations (mismatch {mismatch:.3e} pu)")]
    Diverged { iterations: usize, mismatch: f64 },
    /// The linear system could not be solved (singular Jacobian or DC matrix).
    #[error("singular power-flow matrix: {0}")]
    Singular(String),
    /// The input has the wrong size or non-finite values.
    #[error("invalid power-flow input: {0}")]
    InvalidInput(String),
}
