//! Observations with Grid2Op's `CompleteObservation` fields, and the JSON of Grid2Op's
//! `obs.to_json()` both ways: a Grid2Op observation's JSON parses into ours, and ours (with
//! the exact key set of the environment's observation class) loads with `obs.from_json`.

use serde_json::{json, Map, Value};

use crate::chronics::Calendar;
use crate::network::Network;
use crate::powerflow::Injections;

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
    /// The observation class a Grid2Op `config.py` names.
    pub fn from_config_text(text: &str) -> ObsSchema {
        if text.contains("ObservationWCCI2020") || text.contains("ObservationNeurips2020") {
            ObsSchema::Wcci2020
        } else {
            ObsSchema::Complete
        }
    }
}

/// Injections forecast for the next step (Grid2Op's horizon-1 forecast).
pub type Forecast = Injections;

/// One observation. Values are in Grid2Op's units (MW, MVAr, kV, A, degrees).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Observation {
    pub calendar: Calendar,
    pub gen_p: Vec<f64>,
    pub gen_q: Vec<f64>,
    pub gen_v: Vec<f64>,
    pub gen_theta: Vec<f64>,
    pub load_p: Vec<f64>,
    pub load_q: Vec<f64>,
    pub load_v: Vec<f64>,
    pub load_theta: Vec<f64>,
    pub p_or: Vec<f64>,
    pub q_or: Vec<f64>,
    pub v_or: Vec<f64>,
    pub a_or: Vec<f64>,
    pub theta_or: Vec<f64>,
    pub p_ex: Vec<f64>,
    pub q_ex: Vec<f64>,
    pub v_ex: Vec<f64>,
    pub a_ex: Vec<f64>,
    pub theta_ex: Vec<f64>,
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
    pub shunt_p: Vec<f64>,
    pub shunt_q: Vec<f64>,
    pub shunt_v: Vec<f64>,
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

/// Largest rho an observation may carry (a line at 10,000 × its limit has long tripped).
pub const MAX_RHO: f64 = 1e4;
/// Range of `delta_time` (minutes between steps): more than zero, at most a day.
pub const MIN_DELTA_TIME: f64 = 1e-3;
pub const MAX_DELTA_TIME: f64 = 1440.0;

fn obs_err(field: &str, msg: impl Into<String>) -> ObsError {
    ObsError { field: field.to_string(), msg: msg.into() }
}

impl Observation {
    pub fn max_rho(&self) -> f64 {
        self.rho.iter().copied().fold(0.0, f64::max)
    }

    /// Injections of this step (what a lookahead without forecasts keeps).
    pub fn current_injections(&self, net: &Network) -> Injections {
        Injections {
            load_p: self.load_p.clone(),
            load_q: self.load_q.clone(),
            gen_p: self.gen_p_target.clone(),
            gen_v_pu: self.gen_v.iter().enumerate().map(|(g, v)| if *v > 0.0 { v / net.gen_vn_kv(g) } else { net.gens[g].vm_pu }).collect(),
        }
    }

    /// Grid2Op's `gen_margin_up` / `gen_margin_down`.
    fn gen_margins(&self, net: &Network) -> (Vec<f64>, Vec<f64>) {
        let mut up = vec![0.0; net.n_gen()];
        let mut down = vec![0.0; net.n_gen()];
        for (g, gen) in net.gens.iter().enumerate() {
            if gen.redispatchable() {
                up[g] = (gen.pmax - self.gen_p[g]).min(gen.max_ramp_up).max(0.0);
                down[g] = (self.gen_p[g] - gen.pmin).min(gen.max_ramp_down).max(0.0);
            }
        }
        (up, down)
    }

    /// The JSON `obs.to_json()` writes for this environment's observation class.
    pub fn to_grid2op_json(&self, net: &Network, schema: ObsSchema) -> Value {
        let ng = net.n_gen();
        let c = &self.calendar;
        let mut m = Map::new();
        let mut put = |k: &str, v: Value| {
            m.insert(k.to_string(), v);
        };
        put("year", json!([c.year]));
        put("month", json!([c.month]));
        put("day", json!([c.day]));
        put("hour_of_day", json!([c.hour_of_day]));
        put("minute_of_hour", json!([c.minute_of_hour]));
        put("day_of_week", json!([c.day_of_week]));
        put("gen_p", json!(self.gen_p));
        put("gen_q", json!(self.gen_q));
        put("gen_v", json!(self.gen_v));
        put("load_p", json!(self.load_p));
        put("load_q", json!(self.load_q));
        put("load_v", json!(self.load_v));
        put("p_or", json!(self.p_or));
        put("q_or", json!(self.q_or));
        put("v_or", json!(self.v_or));
        put("a_or", json!(self.a_or));
        put("p_ex", json!(self.p_ex));
        put("q_ex", json!(self.q_ex));
        put("v_ex", json!(self.v_ex));
        put("a_ex", json!(self.a_ex));
        put("rho", json!(self.rho));
        put("line_status", json!(self.line_status));
        put("timestep_overflow", json!(self.timestep_overflow));
        put("topo_vect", json!(self.topo_vect));
        put("time_before_cooldown_line", json!(self.time_before_cooldown_line));
        put("time_before_cooldown_sub", json!(self.time_before_cooldown_sub));
        put("time_next_maintenance", json!(self.time_next_maintenance));
        put("duration_next_maintenance", json!(self.duration_next_maintenance));
        put("target_dispatch", json!(self.target_dispatch));
        put("actual_dispatch", json!(self.actual_dispatch));
        let ns = net.n_storage();
        put("storage_charge", json!(self.storage_charge));
        // storage units are played at rest: no power asked, none delivered
        put("storage_power_target", json!(vec![0.0; ns]));
        put("storage_power", json!(vec![0.0; ns]));
        let before_curtail: Vec<f64> = net.gens.iter().enumerate().map(|(g, gen)| if gen.redispatchable() { 0.0 } else { self.gen_p[g] }).collect();
        put("gen_p_before_curtail", json!(before_curtail));
        put("curtailment", json!(vec![0.0; ng]));
        put("curtailment_limit", json!(vec![1.0; ng]));
        put("curtailment_limit_effective", json!(vec![1.0; ng]));
        if schema == ObsSchema::Complete {
            put("is_alarm_illegal", json!([false]));
            put("time_since_last_alarm", json!([-1]));
            put("last_alarm", json!([]));
            put("attention_budget", json!([0.0]));
            put("was_alarm_used_after_game_over", json!([false]));
        }
        put("_shunt_p", json!(self.shunt_p));
        put("_shunt_q", json!(self.shunt_q));
        put("_shunt_v", json!(self.shunt_v));
        put("_shunt_bus", json!(self.shunt_bus));
        put("current_step", json!([self.current_step]));
        put("max_step", json!([self.max_step]));
        put("delta_time", json!([self.delta_time]));
        let (up, down) = self.gen_margins(net);
        put("gen_margin_up", json!(up));
        put("gen_margin_down", json!(down));
        if schema == ObsSchema::Complete {
            for k in ["active_alert", "attack_under_alert", "time_since_last_alert", "alert_duration", "total_number_of_alert", "time_since_last_attack", "was_alert_used_after_attack"] {
                put(k, json!([]));
            }
            let delta: Vec<f64> = self.gen_p.iter().zip(&self.gen_p_target).map(|(p, t)| p - t).collect();
            put("gen_p_delta", json!(delta));
            put("timestep_protection_engaged", json!(self.timestep_protection_engaged));
        }
        put("_thermal_limit", json!(self.thermal_limit));
        put("support_theta", json!([true]));
        put("theta_or", json!(self.theta_or));
        put("theta_ex", json!(self.theta_ex));
        put("load_theta", json!(self.load_theta));
        put("gen_theta", json!(self.gen_theta));
        put("storage_theta", json!(self.storage_theta));
        Value::Object(m)
    }

    /// Read a Grid2Op `obs.to_json()` dict for grid `net`: sizes and values are checked
    /// (finite numbers, topology in {-1, 1, 2}), the error names the field. Keys this
    /// simulator does not model are ignored; optional ones default sensibly.
    pub fn from_grid2op_json(net: &Network, v: &Value) -> Result<Observation, ObsError> {
        let obj = v.as_object().ok_or_else(|| obs_err("(observation)", "expected a JSON object"))?;
        let ng = net.n_gen();
        let nl = net.n_load();
        let nline = net.n_line();
        let ns = net.n_storage();
        let get = |k: &str| -> Result<&Vec<Value>, ObsError> {
            obj.get(k).ok_or_else(|| obs_err(k, "missing"))?.as_array().ok_or_else(|| obs_err(k, "expected a list"))
        };
        let floats = |k: &str, n: usize| -> Result<Vec<f64>, ObsError> {
            let a = get(k)?;
            if a.len() != n {
                return Err(obs_err(k, format!("{} values, the grid needs {n}", a.len())));
            }
            a.iter()
                .enumerate()
                .map(|(i, x)| match x.as_f64() {
                    Some(f) if f.is_finite() => Ok(f),
                    _ => Err(obs_err(k, format!("[{i}] = {x} is not a finite number"))),
                })
                .collect()
        };
        let ints = |k: &str, n: usize| -> Result<Vec<i32>, ObsError> {
            let a = get(k)?;
            if a.len() != n {
                return Err(obs_err(k, format!("{} values, the grid needs {n}", a.len())));
            }
            a.iter()
                .enumerate()
                .map(|(i, x)| match x.as_f64() {
                    Some(f) if f.is_finite() && f.fract() == 0.0 && f.abs() < 1e9 => Ok(f as i32),
                    _ => Err(obs_err(k, format!("[{i}] = {x} is not an integer"))),
                })
                .collect()
        };
        let bools = |k: &str, n: usize| -> Result<Vec<bool>, ObsError> {
            let a = get(k)?;
            if a.len() != n {
                return Err(obs_err(k, format!("{} values, the grid needs {n}", a.len())));
            }
            a.iter()
                .enumerate()
                .map(|(i, x)| match x {
                    Value::Bool(b) => Ok(*b),
                    Value::Number(n) if n.as_f64() == Some(0.0) || n.as_f64() == Some(1.0) => Ok(n.as_f64() == Some(1.0)),
                    _ => Err(obs_err(k, format!("[{i}] = {x} is not a boolean"))),
                })
                .collect()
        };
        let scalar = |k: &str| -> Result<i32, ObsError> { Ok(ints(k, 1)?[0]) };
        let opt_floats = |k: &str, n: usize, default: f64| -> Result<Vec<f64>, ObsError> {
            if obj.contains_key(k) {
                floats(k, n)
            } else {
                Ok(vec![default; n])
            }
        };
        let topo_vect = ints("topo_vect", net.dim_topo())?;
        if let Some((i, b)) = topo_vect.iter().enumerate().find(|(_, b)| !matches!(**b, -1 | 1 | 2)) {
            return Err(obs_err("topo_vect", format!("[{i}] = {b} (expected 1, 2 or -1)")));
        }
        // values no grid produces are refused, not carried into the agents' arithmetic
        let in_range = |k: &str, v: Vec<f64>, lo: f64, hi: f64| -> Result<Vec<f64>, ObsError> {
            match v.iter().enumerate().find(|(_, x)| !(lo..=hi).contains(*x)) {
                Some((i, x)) => Err(obs_err(k, format!("[{i}] = {x} is outside [{lo}, {hi}]"))),
                None => Ok(v),
            }
        };
        let at_least = |k: &str, v: Vec<i32>, lo: i32| -> Result<Vec<i32>, ObsError> {
            match v.iter().enumerate().find(|(_, x)| **x < lo) {
                Some((i, x)) => Err(obs_err(k, format!("[{i}] = {x} is below {lo}"))),
                None => Ok(v),
            }
        };
        let rho = in_range("rho", floats("rho", nline)?, 0.0, MAX_RHO)?;
        let timestep_overflow = at_least("timestep_overflow", ints("timestep_overflow", nline)?, 0)?;
        let field = |k: &str, lo: i32, hi: i32| -> Result<i32, ObsError> {
            let v = scalar(k)?;
            if !(lo..=hi).contains(&v) {
                return Err(obs_err(k, format!("{v} is outside [{lo}, {hi}]")));
            }
            Ok(v)
        };
        let calendar = Calendar {
            year: field("year", 0, 9999)?,
            month: field("month", 1, 12)?,
            day: field("day", 1, 31)?,
            hour_of_day: field("hour_of_day", 0, 23)?,
            minute_of_hour: field("minute_of_hour", 0, 59)?,
            day_of_week: field("day_of_week", 0, 6)?,
        };
        let gen_p = floats("gen_p", ng)?;
        let nsh = net.shunts.len();
        let shunt_bus = if obj.contains_key("_shunt_bus") {
            ints("_shunt_bus", nsh)?
        } else {
            net.shunts.iter().map(|s| if s.in_service { 1 } else { -1 }).collect()
        };
        let thermal_limit = if obj.contains_key("_thermal_limit") { floats("_thermal_limit", nline)? } else { net.thermal_limit_a.clone() };
        if let Some((i, t)) = thermal_limit.iter().enumerate().find(|(_, t)| **t <= 0.0) {
            return Err(obs_err("_thermal_limit", format!("[{i}] = {t} must be positive")));
        }
        let gen_p_target = if obj.contains_key("gen_p_delta") {
            let d = floats("gen_p_delta", ng)?;
            gen_p.iter().zip(&d).map(|(p, d)| p - d).collect()
        } else {
            gen_p.clone()
        };
        // the protection counter equals the overflow counter when the soft threshold is 1
        let timestep_protection_engaged = if obj.contains_key("timestep_protection_engaged") {
            ints("timestep_protection_engaged", nline)?
        } else {
            timestep_overflow.clone()
        };
        Ok(Observation {
            calendar,
            gen_q: floats("gen_q", ng)?,
            gen_v: floats("gen_v", ng)?,
            gen_theta: opt_floats("gen_theta", ng, 0.0)?,
            gen_p,
            load_p: floats("load_p", nl)?,
            load_q: floats("load_q", nl)?,
            load_v: floats("load_v", nl)?,
            load_theta: opt_floats("load_theta", nl, 0.0)?,
            p_or: floats("p_or", nline)?,
            q_or: floats("q_or", nline)?,
            v_or: floats("v_or", nline)?,
            a_or: floats("a_or", nline)?,
            theta_or: opt_floats("theta_or", nline, 0.0)?,
            p_ex: floats("p_ex", nline)?,
            q_ex: floats("q_ex", nline)?,
            v_ex: floats("v_ex", nline)?,
            a_ex: floats("a_ex", nline)?,
            theta_ex: opt_floats("theta_ex", nline, 0.0)?,
            rho,
            line_status: bools("line_status", nline)?,
            timestep_overflow,
            timestep_protection_engaged,
            topo_vect,
            time_before_cooldown_line: at_least("time_before_cooldown_line", ints("time_before_cooldown_line", nline)?, 0)?,
            time_before_cooldown_sub: at_least("time_before_cooldown_sub", ints("time_before_cooldown_sub", net.n_sub())?, 0)?,
            time_next_maintenance: at_least("time_next_maintenance", ints("time_next_maintenance", nline)?, -1)?,
            duration_next_maintenance: at_least("duration_next_maintenance", ints("duration_next_maintenance", nline)?, 0)?,
            target_dispatch: opt_floats("target_dispatch", ng, 0.0)?,
            actual_dispatch: opt_floats("actual_dispatch", ng, 0.0)?,
            shunt_p: opt_floats("_shunt_p", nsh, 0.0)?,
            shunt_q: opt_floats("_shunt_q", nsh, 0.0)?,
            shunt_v: opt_floats("_shunt_v", nsh, 0.0)?,
            shunt_bus,
            current_step: if obj.contains_key("current_step") { scalar("current_step")? } else { 0 },
            max_step: if obj.contains_key("max_step") { scalar("max_step")? } else { -1 },
            delta_time: if obj.contains_key("delta_time") { in_range("delta_time", floats("delta_time", 1)?, MIN_DELTA_TIME, MAX_DELTA_TIME)?[0] } else { 5.0 },
            thermal_limit,
            gen_p_target,
            storage_charge: opt_floats("storage_charge", ns, 0.0)?,
            storage_theta: opt_floats("storage_theta", ns, 0.0)?,
            forecast: None,
            last_topo: None,
            redispatched: None,
        })
    }
}
