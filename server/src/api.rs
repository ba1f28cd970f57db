//! The HTTP API's bodies as types: the handlers answer with them and `/openapi.json` is
//! generated from them (utoipa), so the document cannot drift from what is sent.
//!
//! Requests are read into these types too (`http.rs`, with the path of a wrong field in the
//! message); the observation inside is read by `grid::Observation::from_grid2op_json`, whose
//! errors name the observation's field.

use agent::Reason;
use serde::{Deserialize, Serialize};
use serde_json::value::RawValue;
use serde_json::Value;
use utoipa::ToSchema;

/// One-element list holding an integer (Grid2Op writes calendar fields so).
type One = Vec<i64>;

/// Grid2Op's `obs.to_json()`: the fields the agents read (others are ignored). Lists have one
/// entry per element of the model's grid (generators, loads, lines, substations, topology
/// positions); the calendar fields are one-element lists. Values outside what a grid
/// produces are refused with 422 naming the field.
#[derive(Deserialize, ToSchema)]
#[allow(dead_code)] // a description: the server reads observations with grid::Observation::from_grid2op_json
pub struct Grid2OpObservation {
    /// [0, 9999]
    #[schema(value_type = Vec<i64>, min_items = 1, max_items = 1)]
    year: One,
    /// [1, 12]
    #[schema(value_type = Vec<i64>, min_items = 1, max_items = 1)]
    month: One,
    /// [1, 31]
    #[schema(value_type = Vec<i64>, min_items = 1, max_items = 1)]
    day: One,
    /// [0, 23]
    #[schema(value_type = Vec<i64>, min_items = 1, max_items = 1)]
    hour_of_day: One,
    /// [0, 59]
    #[schema(value_type = Vec<i64>, min_items = 1, max_items = 1)]
    minute_of_hour: One,
    /// [0, 6]
    #[schema(value_type = Vec<i64>, min_items = 1, max_items = 1)]
    day_of_week: One,
    gen_p: Vec<f64>,
    gen_q: Vec<f64>,
    gen_v: Vec<f64>,
    load_p: Vec<f64>,
    load_q: Vec<f64>,
    load_v: Vec<f64>,
    p_or: Vec<f64>,
    q_or: Vec<f64>,
    v_or: Vec<f64>,
    a_or: Vec<f64>,
    p_ex: Vec<f64>,
    q_ex: Vec<f64>,
    v_ex: Vec<f64>,
    a_ex: Vec<f64>,
    /// Per line, in [0, 10000].
    rho: Vec<f64>,
    /// Per line: booleans (or 0 / 1).
    line_status: Vec<bool>,
    /// Per line, ≥ 0.
    timestep_overflow: Vec<i64>,
    /// Per topology position: 1, 2, or -1 (disconnected).
    topo_vect: Vec<i64>,
    /// Per line, ≥ 0.
    time_before_cooldown_line: Vec<i64>,
    /// Per substation, ≥ 0.
    time_before_cooldown_sub: Vec<i64>,
    /// Per line, ≥ -1 (-1: none planned, 0: in maintenance now).
    time_next_maintenance: Vec<i64>,
    /// Per line, ≥ 0.
    duration_next_maintenance: Vec<i64>,
    /// Minutes per step, one-element list in (0, 1440]; default 5.
    delta_time: Option<Vec<f64>>,
    /// Optional (defaults: zeros, the grid's own values).
    gen_theta: Option<Vec<f64>>,
    load_theta: Option<Vec<f64>>,
    theta_or: Option<Vec<f64>>,
    theta_ex: Option<Vec<f64>>,
    target_dispatch: Option<Vec<f64>>,
    actual_dispatch: Option<Vec<f64>>,
    gen_p_delta: Option<Vec<f64>>,
    timestep_protection_engaged: Option<Vec<i64>>,
    #[serde(rename = "_thermal_limit")]
    #[schema(rename = "_thermal_limit")]
    thermal_limit: Option<Vec<f64>>,
    #[serde(rename = "_shunt_p")]
    #[schema(rename = "_shunt_p")]
    shunt_p: Option<Vec<f64>>,
    #[serde(rename = "_shunt_q")]
    #[schema(rename = "_shunt_q")]
    shunt_q: Option<Vec<f64>>,
    #[serde(rename = "_shunt_v")]
    #[schema(rename = "_shunt_v")]
    shunt_v: Option<Vec<f64>>,
    #[serde(rename = "_shunt_bus")]
    #[schema(rename = "_shunt_bus")]
    shunt_bus: Option<Vec<i64>>,
    #[schema(value_type = Option<Vec<i64>>)]
    current_step: Option<One>,
    #[schema(value_type = Option<Vec<i64>>)]
    max_step: Option<One>,
}

/// A horizon-1 forecast, as Grid2Op's `obs.get_forecasted_inj()` (prod_v in kV): the search
/// agents simulate with it instead of the current injections.
#[derive(Deserialize, ToSchema)]
#[allow(dead_code)] // a description: read by grid::forecast_from_json
pub struct Forecast {
    load_p: Vec<f64>,
    load_q: Vec<f64>,
    prod_p: Vec<f64>,
    /// > 0
    prod_v: Vec<f64>,
}

/// `POST /act`. Without `episode_id` the call is stateless: the agent's history is this
/// observation repeated and no goal is pending. With one, the server keeps that episode's
/// history and pending goal.
#[derive(Deserialize, ToSchema)]
pub struct ActRequest {
    /// Read against the model's grid once the model is known (422 names the field).
    #[schema(value_type = Grid2OpObservation, required = true)]
    #[serde(default)]
    pub observation: Option<Box<RawValue>>,
    #[schema(value_type = Option<Forecast>, nullable)]
    #[serde(default)]
    pub forecast: Option<Box<RawValue>>,
    /// From `POST /episodes`.
    #[schema(nullable, max_length = 64)]
    #[serde(default)]
    pub episode_id: Option<String>,
    /// A model name (its environment, see `/v1/models`); default: the first loaded.
    #[schema(nullable, max_length = 256)]
    #[serde(default)]
    pub model: Option<String>,
}

/// The decision.
#[derive(Serialize, ToSchema)]
pub struct ActResponse {
    /// Grid2Op action dict, as `act.as_serializable_dict()` writes it (`{}` = do nothing).
    #[schema(value_type = Object)]
    pub action: Value,
    pub episode_id: Option<String>,
    pub model: String,
    pub reason: Reason,
    /// Time the decision took in the server.
    pub latency_us: u64,
}

/// `POST /episodes` (the body is optional).
#[derive(Deserialize, ToSchema)]
pub struct EpisodeRequest {
    /// A model name; default: the first loaded.
    #[schema(nullable, max_length = 256)]
    #[serde(default)]
    pub model: Option<String>,
}

#[derive(Serialize, ToSchema)]
pub struct EpisodeCreated {
    pub episode_id: String,
    /// Seconds an idle episode is kept.
    pub ttl_s: u64,
}

/// Every error, whoever answers it (handlers, limits, the API key check, unknown routes).
#[derive(Serialize, ToSchema)]
pub struct ErrorBody {
    pub error: String,
    /// A stable machine-readable category: bad_request, invalid_observation, unknown_model,
    /// unknown_episode, too_many_episodes, timeout, agent_failure, body_too_large,
    /// method_not_allowed, unsupported_media_type, unauthorized, not_found, unavailable, internal.
    pub kind: String,
}

#[derive(Serialize, ToSchema)]
pub struct Readiness {
    pub ready: bool,
    pub models: Vec<String>,
}

/// A loaded model.
#[derive(Serialize, ToSchema)]
pub struct ModelInfo {
    pub name: String,
    pub agent: String,
    /// The environment folder's name.
    pub env: String,
    pub dim_topo: usize,
    pub n_line: usize,
    pub n_sub: usize,
    pub fingerprint: String,
    pub goal_dim: Option<usize>,
    /// The model card's provenance (trainer, commit, updates, ...).
    #[schema(value_type = Option<Object>)]
    pub provenance: Option<agent::model::Provenance>,
}

#[derive(Serialize, ToSchema)]
pub struct Models {
    pub models: Vec<ModelInfo>,
}
