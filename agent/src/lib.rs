//! `agent`: decision pipelines behind one trait.
//!
//! - [`smaac`]: SMAAC (features → ONNX policy → goal topology → CAPA), with line
//!   reconnection first; and its guarded variant that simulates a goal's first action.
//! - [`baselines`]: do-nothing, reconnect, greedy search with `simulate`.
//! - [`reconnection`]: the reconnection rule and the last-bus memory every agent uses;
//!   [`candidates`]: the splits the search agents simulate; [`demonstrator`]: the
//!   cheapest-change demonstrator of training.
//! - [`competition`]: the competition agent (policy + search over a mined action table +
//!   maintenance preparation), and the search expert that mines its table ([`actions`]).
//! - [`features`], [`goal`], [`model`], [`policy`]: the pieces, shared with training.
//!
//! Knows nothing of HTTP or gRPC.

pub mod actions;
pub mod baselines;
pub mod batching;
pub mod candidates;
pub mod competition;
pub mod demonstrator;
pub mod features;
pub mod goal;
pub mod maintenance;
pub mod model;
pub mod policy;
pub mod ranking;
pub mod reconnection;
pub mod recovery;
pub mod smaac;
pub mod splits;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use grid::{Action, EnvSpec, Network, Observation, Parameters};
use serde::Serialize;

pub use actions::ActionTable;
pub use baselines::{DoNothing, GreedyTopology, Reconnect};
pub use batching::{BatchOptions, BatchingPolicy};
pub use competition::{Competition, CompetitionConfig};
pub use demonstrator::CheapestChange;
pub use model::ModelMeta;
pub use policy::{OnnxOptions, OnnxPolicy, Policy};
pub use smaac::{SmaacAgent, SmaacCore, SmaacGuarded};

/// Why an agent could not decide (never a panic).
#[derive(Debug, Clone, thiserror::Error)]
pub enum AgentError {
    #[error("{}: {msg}", path.display())]
    Model { path: PathBuf, msg: String },
    #[error("the model was made for grid {model}, not for {grid}")]
    WrongGrid { model: String, grid: String },
    #[error("ONNX Runtime: {0}")]
    Runtime(String),
    #[error("unknown agent `{0}` (smaac, smaac-guarded, competition, greedy, reconnect, do-nothing)")]
    UnknownAgent(String),
    #[error("agent `{0}` needs a model folder")]
    NeedsModel(String),
}

/// What kind of decision an agent made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum DecisionKind {
    DoNothing,
    Reconnect,
    GoalStep,
    Greedy,
    Fallback,
    Recover,
    /// Played before a scheduled maintenance, for the grid without the line.
    Prepare,
    /// A substation put back where it was before a goal that made the overload worse.
    Undo,
}

impl DecisionKind {
    pub fn as_str(&self) -> &'static str {
        match self {
            DecisionKind::DoNothing => "do_nothing",
            DecisionKind::Reconnect => "reconnect",
            DecisionKind::GoalStep => "goal_step",
            DecisionKind::Greedy => "greedy",
            DecisionKind::Fallback => "fallback",
            DecisionKind::Recover => "recover",
            DecisionKind::Prepare => "prepare",
            DecisionKind::Undo => "undo",
        }
    }
}

/// A short structured account of a decision, for logs and for the API.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Reason {
    pub kind: DecisionKind,
    /// Some line's rho is above the hazard threshold.
    pub hazard: bool,
    pub max_rho: f64,
    /// A goal is being executed.
    pub goal_active: bool,
    /// This step started a new goal (SMAAC's transition boundary in training).
    pub new_goal: bool,
    /// Substations the goal still has to change.
    pub queue_len: usize,
    /// Max rho of the chosen action's one-step lookahead, when one was simulated.
    pub simulated_max_rho: Option<f64>,
    pub note: Option<String>,
    /// The decision's lookaheads (`simulate`) used the horizon-1 forecast that came with the
    /// observation (set by whoever passed it: the server, `grid-eval --forecast`).
    pub forecast: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    pub action: Action,
    pub reason: Reason,
}

impl Decision {
    /// Mark `reason.forecast` for what agent `kind` decided on `obs`: its lookaheads used the
    /// observation's forecast (whoever hands the observation over calls this: the server,
    /// `grid-eval` in process).
    pub fn mark_forecast(&mut self, kind: AgentKind, obs: &Observation) {
        self.reason.forecast = obs.forecast.is_some() && kind.simulates();
    }
}

/// An agent sees one observation per step of an episode and answers an action.
pub trait Agent: Send {
    fn name(&self) -> &str;
    /// A new episode starts.
    fn reset(&mut self);
    fn act(&mut self, obs: &Observation) -> Result<Decision, AgentError>;
}

/// The grid and its rules, for agents that simulate.
#[derive(Debug, Clone)]
pub struct GridContext {
    pub network: Arc<Network>,
    pub params: Parameters,
}

impl GridContext {
    pub fn of(spec: &EnvSpec) -> GridContext {
        GridContext { network: spec.network.clone(), params: spec.params.clone() }
    }
}

/// A model folder loaded once and shared by every episode that uses it.
pub struct LoadedModel {
    pub dir: PathBuf,
    pub meta: ModelMeta,
    pub policy: Arc<dyn Policy>,
    /// `actions.json`, when the folder has one (the competition agent needs it).
    pub actions: Option<ActionTable>,
}

impl LoadedModel {
    /// Read `dir/model.json`, check it against the grid, load `dir/policy.onnx`.
    pub fn load(dir: &Path, net: &Network) -> Result<LoadedModel, AgentError> {
        LoadedModel::load_with(dir, net, OnnxOptions::default())
    }

    /// [`LoadedModel::load`] with the policy's sessions and threads chosen.
    pub fn load_with(dir: &Path, net: &Network, options: OnnxOptions) -> Result<LoadedModel, AgentError> {
        let meta = ModelMeta::load(dir, net)?;
        let policy = OnnxPolicy::load_with(&dir.join("policy.onnx"), &meta, options)?;
        let actions = if ActionTable::path(dir).exists() { Some(ActionTable::load(dir, net)?) } else { None };
        Ok(LoadedModel { dir: dir.to_path_buf(), meta, policy: Arc::new(policy), actions })
    }
}

/// The agents `grid-eval` and the server know by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AgentKind {
    Smaac,
    SmaacGuarded,
    Competition,
    Greedy,
    Reconnect,
    DoNothing,
}

impl AgentKind {
    pub const ALL: [AgentKind; 6] =
        [AgentKind::Smaac, AgentKind::SmaacGuarded, AgentKind::Competition, AgentKind::Greedy, AgentKind::Reconnect, AgentKind::DoNothing];

    pub fn as_str(&self) -> &'static str {
        match self {
            AgentKind::Smaac => "smaac",
            AgentKind::SmaacGuarded => "smaac-guarded",
            AgentKind::Competition => "competition",
            AgentKind::Greedy => "greedy",
            AgentKind::Reconnect => "reconnect",
            AgentKind::DoNothing => "do-nothing",
        }
    }

    /// Whether the agent looks ahead with `simulate` (and so uses a forecast when it has one).
    pub fn simulates(&self) -> bool {
        matches!(self, AgentKind::SmaacGuarded | AgentKind::Competition | AgentKind::Greedy)
    }

    pub fn needs_model(&self) -> bool {
        matches!(self, AgentKind::Smaac | AgentKind::SmaacGuarded | AgentKind::Competition)
    }
}

impl std::str::FromStr for AgentKind {
    type Err = AgentError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        AgentKind::ALL.iter().copied().find(|k| k.as_str() == s).ok_or_else(|| AgentError::UnknownAgent(s.to_string()))
    }
}

impl std::fmt::Display for AgentKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Default number of split candidates per substation for the greedy searches.
pub const GREEDY_CAP: usize = 24;

/// Build an agent of `kind` for grid `ctx` (SMAAC kinds need `model`).
pub fn make_agent(kind: AgentKind, ctx: &GridContext, model: Option<&LoadedModel>) -> Result<Box<dyn Agent>, AgentError> {
    let net = ctx.network.clone();
    Ok(match kind {
        AgentKind::DoNothing => Box::new(DoNothing::new(&net)),
        AgentKind::Reconnect => Box::new(Reconnect::new(net)),
        AgentKind::Greedy => {
            let mask = model.map_or(5, |m| m.meta.goal.mask);
            let features = model.map_or_else(|| features::FeatureSpec::unnormalised(&net), |m| m.meta.features.clone());
            Box::new(GreedyTopology::new(ctx.clone(), mask, GREEDY_CAP, features))
        }
        AgentKind::Smaac => {
            let m = model.ok_or_else(|| AgentError::NeedsModel(kind.to_string()))?;
            Box::new(SmaacAgent::new(ctx, &m.meta, m.policy.clone()))
        }
        AgentKind::SmaacGuarded => {
            let m = model.ok_or_else(|| AgentError::NeedsModel(kind.to_string()))?;
            Box::new(SmaacGuarded::new(ctx.clone(), &m.meta, m.policy.clone(), GREEDY_CAP))
        }
        AgentKind::Competition => {
            let m = model.ok_or_else(|| AgentError::NeedsModel(kind.to_string()))?;
            let table = m.actions.as_ref().ok_or_else(|| AgentError::Model {
                path: ActionTable::path(&m.dir),
                msg: "the competition agent needs the folder's action table (grid-eval mine-actions)".into(),
            })?;
            // one recovery rule at a time: the agent's own (simulated, with the maintenance
            // lookahead) replaces the proposer's when the table's settings turn it on
            let mut meta = m.meta.clone();
            if table.settings.recovery_rho.is_some() {
                meta.thresholds.recovery_rho = None;
            }
            let policy = SmaacAgent::new(ctx, &meta, m.policy.clone());
            Box::new(Competition::new(ctx.clone(), m.meta.features.clone(), Some(policy), table.actions.clone(), table.settings))
        }
    })
}
