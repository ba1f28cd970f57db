//! Observations with Grid2Op's `CompleteObservation` fields; their JSON both ways
//! ([`json`]) and the checks every observation from outside passes ([`validate`]).

mod attributes;
mod fields;
mod json;
mod validate;
mod wire;

pub use attributes::Attribute;
pub use wire::ObservationWire;

use crate::chronics::Calendar;
use crate::network::Network;
use crate::powerflow::{ElementFlows, Injections};

/// Which Grid2Op observation class an environment uses: its JSON key set differs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObsSchema {
    /// `CompleteObservation` (rte_case5_example, l2rpn_case14_sandbox, ...).
    Complete,
    /// `ObservationWCCI2020` / `ObservationNeurips2020` (l2rpn_wcci_2020, neurips track 1).
    Wcci2020,
}

impl ObsSchema {
    /// The schema of the observation class `config.py` names (`None`: Grid2Op's default).
    pub fn of_class(name: Option<&str>) -> ObsSchema {
        match name {
            Some("ObservationWCCI2020" | "ObservationNeurips2020") => ObsSchema::Wcci2020,
            _ => ObsSchema::Complete,
        }
    }
}

/// Injections forecast for the next step (Grid2Op's horizon-1 forecast).
pub type Forecast = Injections;

/// One observation. Values are in Grid2Op's units (MW, MVAr, kV, A, degrees).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Observation {
    pub calendar: Calendar,
    /// Generators, loads, lines (both ends) and shunts, as the power flow left them.
    #[serde(flatten)]
    pub flows: ElementFlows,
    pub rho: Vec<f64>,
    pub line_status: Vec<bool>,
    pub timestep_overflow: Vec<i32>,
    /// Grid2Op's protection counter (steps above the soft threshold).
    pub timestep_protection_engaged: Vec<i32>,
    pub topo_vect: Vec<i32>,
    pub time_before_cooldown_line: Vec<i32>,
    pub time_before_cooldown_sub: Vec<i32>,
    pub time_next_maintenance: Vec<i32>,
    pub duration_next_maintenance: Vec<i32>,
    pub target_dispatch: Vec<f64>,
    pub actual_dispatch: Vec<f64>,
    pub shunt_bus: Vec<i32>,
    pub current_step: i32,
    pub max_step: i32,
    /// Minutes between two steps.
    pub delta_time: f64,
    pub thermal_limit: Vec<f64>,
    /// Production set-points of this step (the time series plus the actual dispatch), MW:
    /// `gen_p` differs on the slack (Grid2Op's `gen_p − gen_p_delta`).
    pub gen_p_target: Vec<f64>,
    /// Charge of every storage unit, MWh (at rest: it falls by the unit's loss every step).
    #[serde(default)]
    pub storage_charge: Vec<f64>,
    /// Voltage angle of every storage unit's bus, degrees (0 when disconnected).
    #[serde(default)]
    pub storage_theta: Vec<f64>,
    /// Not part of Grid2Op's JSON: the horizon-1 forecast when the scenario has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub forecast: Option<Forecast>,
    /// Not part of Grid2Op's JSON: last bus each topology position was connected to
    /// (Grid2Op keeps it inside the env); reconnections go back there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_topo: Option<Vec<i32>>,
    /// Not part of Grid2Op's JSON: the generators redispatched this episode (Grid2Op keeps
    /// `_already_modified_gen` inside the env); unknown, those with a target.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub redispatched: Option<Vec<bool>>,
}

/// Why a JSON observation was refused: the message names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("observation field `{field}`: {msg}")]
pub struct ObsError {
    pub field: String,
    pub msg: String,
}

impl ObsError {
    /// The text of the observation is not JSON (a transport answers as for a malformed body).
    pub(crate) fn malformed(e: serde_json::Error) -> ObsError {
        obs_err("(observation)", format!("malformed JSON: {e}"))
    }

    pub fn is_malformed_json(&self) -> bool {
        self.field == "(observation)" && self.msg.starts_with("malformed JSON")
    }
}

/// Largest rho an observation may carry (a line at 10,000 × its limit has long tripped).
pub const MAX_RHO: f64 = 1e4;
/// Range of `delta_time` (minutes between steps): more than zero, at most a day.
pub const MIN_DELTA_TIME: f64 = 1e-3;
pub const MAX_DELTA_TIME: f64 = 1440.0;

fn obs_err(field: &str, msg: impl Into<String>) -> ObsError {
    ObsError { field: field.to_string(), msg: msg.into() }
}

/// The production set-points of an observation from outside: `gen_p` less Grid2Op's
/// `gen_p_delta` (`gen_p` itself without one). A `gen_p` of the wrong size is
/// [`Observation::validate`]'s to name; `gen_p_delta`'s own size is checked here.
pub fn set_points(net: &Network, gen_p: &[f64], gen_p_delta: Option<&[f64]>) -> Result<Vec<f64>, ObsError> {
    let ng = net.n_gen();
    match gen_p_delta {
        Some(d) if d.len() != ng => Err(obs_err("gen_p_delta", format!("{} values, the grid needs {ng}", d.len()))),
        Some(d) if gen_p.len() == ng => Ok(gen_p.iter().zip(d).map(|(p, d)| p - d).collect()),
        _ => Ok(gen_p.to_vec()),
    }
}

impl Observation {
    pub fn max_rho(&self) -> f64 {
        self.rho.iter().copied().fold(0.0, f64::max)
    }

    /// Injections of this step (what a lookahead without forecasts keeps).
    pub fn current_injections(&self, net: &Network) -> Injections {
        Injections {
            load_p: self.flows.load_p.clone(),
            load_q: self.flows.load_q.clone(),
            gen_p: self.gen_p_target.clone(),
            gen_v_pu: self
                .flows
                .gen_v
                .iter()
                .enumerate()
                .map(|(g, v)| if *v > 0.0 { v / net.gen_vn_kv(g) } else { net.gens[g].vm_pu })
                .collect(),
        }
    }

    /// Whether this is the observation of a game over (Grid2Op's `set_game_over`: every
    /// element off the grid, which no playable state is).
    pub fn is_game_over(&self) -> bool {
        !self.topo_vect.is_empty() && self.topo_vect.iter().all(|b| *b == -1)
    }

    /// Grid2Op's `gen_margin_up` / `gen_margin_down` (0 after a game over).
    fn gen_margins(&self, net: &Network) -> (Vec<f64>, Vec<f64>) {
        let mut up = vec![0.0; net.n_gen()];
        let mut down = vec![0.0; net.n_gen()];
        if self.is_game_over() {
            return (up, down);
        }
        for (g, gen) in net.gens.iter().enumerate() {
            if gen.redispatchable() {
                up[g] = (gen.pmax - self.flows.gen_p[g]).min(gen.max_ramp_up).max(0.0);
                down[g] = (self.flows.gen_p[g] - gen.pmin).min(gen.max_ramp_down).max(0.0);
            }
        }
        (up, down)
    }
}
