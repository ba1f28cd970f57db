//! `grid`: a Grid2Op-compatible power-grid simulator.
//!
//! - [`network`]: the static grid read from a Grid2Op environment folder (pandapower
//!   `grid.json`, `prods_charac.csv`, thermal limits), in Grid2Op's element order.
//! - [`powerflow`]: AC Newton–Raphson and DC power flow on faer's sparse LU.
//! - [`chronics`], [`params`]: an episode's time series and the rules' parameters.
//! - [`action`], [`observation`]: Grid2Op's topology and redispatching actions and
//!   observations, with their dict / JSON forms; [`dispatch`]: how the environment turns
//!   redispatch targets into each step's dispatch.
//! - [`env`]: `reset` and `step` with Grid2Op 1.12's rules (one step: the private
//!   `transition` module, in named phases; legality: [`rules`]); [`simulate`]: the lookahead.
//! - [`score`]: the L2RPN 2020 score and SMAAC's training reward.
//! - [`episode_data`]: what Grid2Op's `EpisodeData` logs store of an episode (vectors,
//!   space descriptions).
//!
//! The crate knows nothing of agents or neural networks.

// index loops walk several per-element arrays at once, as Grid2Op's numpy code does
#![allow(clippy::needless_range_loop)]
// `!(x <= limit)` is meant to be true for NaN (a value that is not a number fails the check)
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod action;
pub mod chronics;
pub mod cost;
pub mod dispatch;
pub mod env;
pub mod episode_data;
pub mod error;
pub mod forecast;
pub mod network;
pub mod numpy_random;
pub mod numpy_sum;
pub mod observation;
pub mod opponent;
pub mod params;
pub mod powerflow;
pub mod rules;
pub mod score;
pub mod series_cache;
pub mod simulate;
pub mod step;
mod transition;

pub use action::{Action, ActionError};
pub use chronics::Calendar;
pub use env::{Env, EnvSpec, ResetError, ResetOptions, Scenario};
pub use error::{ElementKind, EnvError, PowerFlowError};
pub use forecast::{forecast_from_json, forecast_from_parts, forecast_to_json, prod_v_kv};
pub use network::{BranchKind, Layout, Network, TopoElement};
pub use observation::{ObsError, ObsSchema, Observation, ObservationWire};
pub use params::Parameters;
pub use powerflow::{check_connectivity, ElementFlows, Injections, PfOptions, PfResults, PowerFlow};
pub use simulate::simulate;
pub use step::{GameOver, StepInfo, StepResult};
