//! Grid2Op's `obs.to_json()` both ways: ours written with the exact key set of the
//! environment's observation class (it loads with `obs.from_json`), and a Grid2Op observation's
//! JSON read into ours (types here, sizes and values in [`Observation::validate`]).

use serde_json::{json, Map, Value};

use super::fields::{read_observation, Fields, INT_LIMIT};
use super::{obs_err, ObsError, ObsSchema, Observation};
use crate::network::Network;

impl Observation {
    /// The JSON `obs.to_json()` writes for this environment's observation class.
    pub fn to_grid2op_json(&self, net: &Network, schema: ObsSchema) -> Value {
        let mut m = Map::new();
        let c = &self.calendar;
        for (k, v) in [
            ("year", c.year),
            ("month", c.month),
            ("day", c.day),
            ("hour_of_day", c.hour_of_day),
            ("minute_of_hour", c.minute_of_hour),
            ("day_of_week", c.day_of_week),
        ] {
            m.insert(k.into(), json!([v]));
        }
        let put = |m: &mut Map<String, Value>, names: &[&str]| {
            for name in names {
                let a = self.attribute(name).expect("an attribute of the table");
                m.insert((*name).into(), a.to_json());
            }
        };
        put(
            &mut m,
            &[
                "gen_p",
                "gen_q",
                "gen_v",
                "load_p",
                "load_q",
                "load_v",
                "p_or",
                "q_or",
                "v_or",
                "a_or",
                "p_ex",
                "q_ex",
                "v_ex",
                "a_ex",
                "rho",
                "line_status",
                "timestep_overflow",
                "topo_vect",
                "time_before_cooldown_line",
                "time_before_cooldown_sub",
                "time_next_maintenance",
                "duration_next_maintenance",
                "target_dispatch",
                "actual_dispatch",
            ],
        );
        self.put_storage_and_curtailment(net, &mut m);
        if schema == ObsSchema::Complete {
            put_alarms(&mut m);
        }
        put(&mut m, &["_shunt_p", "_shunt_q", "_shunt_v", "_shunt_bus"]);
        m.insert("current_step".into(), json!([self.current_step]));
        m.insert("max_step".into(), json!([self.max_step]));
        m.insert("delta_time".into(), json!([self.delta_time]));
        let (up, down) = self.gen_margins(net);
        m.insert("gen_margin_up".into(), json!(up));
        m.insert("gen_margin_down".into(), json!(down));
        if schema == ObsSchema::Complete {
            self.put_alerts_and_protection(&mut m);
        }
        put(&mut m, &["_thermal_limit"]);
        m.insert("support_theta".into(), json!([true]));
        put(&mut m, &["theta_or", "theta_ex", "load_theta", "gen_theta", "storage_theta"]);
        Value::Object(m)
    }

    /// Storage (played at rest: no power asked, none delivered) and curtailment (none).
    fn put_storage_and_curtailment(&self, net: &Network, m: &mut Map<String, Value>) {
        let (ng, ns) = (net.n_gen(), net.n_storage());
        m.insert("storage_charge".into(), self.attribute("storage_charge").expect("in the table").to_json());
        m.insert("storage_power_target".into(), json!(vec![0.0; ns]));
        m.insert("storage_power".into(), json!(vec![0.0; ns]));
        let before_curtail: Vec<f64> =
            net.gens.iter().enumerate().map(|(g, gen)| if gen.redispatchable() { 0.0 } else { self.flows.gen_p[g] }).collect();
        m.insert("gen_p_before_curtail".into(), json!(before_curtail));
        m.insert("curtailment".into(), json!(vec![0.0; ng]));
        m.insert("curtailment_limit".into(), json!(vec![1.0; ng]));
        m.insert("curtailment_limit_effective".into(), json!(vec![1.0; ng]));
    }

    /// `CompleteObservation`'s alert fields (none raised) and its protection counters.
    fn put_alerts_and_protection(&self, m: &mut Map<String, Value>) {
        for k in [
            "active_alert",
            "attack_under_alert",
            "time_since_last_alert",
            "alert_duration",
            "total_number_of_alert",
            "time_since_last_attack",
            "was_alert_used_after_attack",
        ] {
            m.insert(k.into(), json!([]));
        }
        let delta: Vec<f64> = self.flows.gen_p.iter().zip(&self.gen_p_target).map(|(p, t)| p - t).collect();
        m.insert("gen_p_delta".into(), json!(delta));
        let counters = self.attribute("timestep_protection_engaged").expect("in the table");
        m.insert("timestep_protection_engaged".into(), counters.to_json());
    }

    /// Read a Grid2Op `obs.to_json()` dict for grid `net`: sizes and values are checked
    /// ([`Observation::validate`]), the error names the field. Keys this simulator does not
    /// model are ignored; optional ones default to the grid's own values.
    pub fn from_grid2op_json(net: &Network, v: &Value) -> Result<Observation, ObsError> {
        let obj = v.as_object().ok_or_else(|| obs_err("(observation)", "expected a JSON object"))?;
        read_observation(net, &mut Reader(obj))
    }

    /// [`Observation::from_grid2op_json`] of the JSON text: the same observation, or the same
    /// error, for any text serde_json reads into a `Value` (text that is not JSON:
    /// [`ObsError::is_malformed_json`]). Text in the plain form Grid2Op writes is read straight
    /// into typed fields ([`super::wire`]), without a `Value` tree; anything else goes through
    /// the tree. (The typed reader skips the keys it does not read after a syntax check only:
    /// a number out of f64's range there is not refused.)
    pub fn from_grid2op_json_str(net: &Network, text: &str) -> Result<Observation, ObsError> {
        if let Some(mut wire) = super::wire::Wire::parse(text) {
            return read_observation(net, &mut wire);
        }
        let v: Value = serde_json::from_str(text).map_err(ObsError::malformed)?;
        Observation::from_grid2op_json(net, &v)
    }

    /// An observation read in Grid2Op's plain form without its grid (in a request body's pass),
    /// read against `net`: the same observation, or the same error, as
    /// [`Observation::from_grid2op_json_str`] of its text.
    pub fn from_wire(net: &Network, mut wire: super::ObservationWire) -> Result<Observation, ObsError> {
        read_observation(net, &mut wire.0)
    }
}

/// The fields of a JSON object tree; accepts integers written as numbers (`3.0`) and
/// booleans written as 0 / 1.
struct Reader<'a>(&'a Map<String, Value>);

impl Reader<'_> {
    fn list(&self, k: &str) -> Result<&Vec<Value>, ObsError> {
        self.0.get(k).ok_or_else(|| obs_err(k, "missing"))?.as_array().ok_or_else(|| obs_err(k, "expected a list"))
    }

    fn each<T>(&self, k: &str, what: &str, read: impl Fn(&Value) -> Option<T>) -> Result<Vec<T>, ObsError> {
        self.list(k)?.iter().enumerate().map(|(i, x)| read(x).ok_or_else(|| obs_err(k, format!("[{i}] = {x} is not {what}")))).collect()
    }
}

impl Fields for Reader<'_> {
    fn opt_floats(&mut self, k: &str) -> Result<Option<Vec<f64>>, ObsError> {
        self.0.contains_key(k).then(|| self.each(k, "a finite number", |x| x.as_f64().filter(|f| f.is_finite()))).transpose()
    }

    fn opt_ints(&mut self, k: &str) -> Result<Option<Vec<i32>>, ObsError> {
        self.0
            .contains_key(k)
            .then(|| {
                self.each(k, "an integer", |x| {
                    x.as_f64().filter(|f| f.is_finite() && f.fract() == 0.0 && f.abs() < INT_LIMIT).map(|f| f as i32)
                })
            })
            .transpose()
    }

    fn bools(&mut self, k: &str) -> Result<Vec<bool>, ObsError> {
        self.each(k, "a boolean", |x| match x {
            Value::Bool(b) => Some(*b),
            Value::Number(n) if n.as_f64() == Some(0.0) || n.as_f64() == Some(1.0) => Some(n.as_f64() == Some(1.0)),
            _ => None,
        })
    }
}

/// `CompleteObservation`'s alarm fields (no alarm raised).
fn put_alarms(m: &mut Map<String, Value>) {
    for (k, v) in [
        ("is_alarm_illegal", json!([false])),
        ("time_since_last_alarm", json!([-1])),
        ("last_alarm", json!([])),
        ("attention_budget", json!([0.0])),
        ("was_alarm_used_after_game_over", json!([false])),
    ] {
        m.insert(k.into(), v);
    }
}
