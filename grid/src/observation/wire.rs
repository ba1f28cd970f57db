//! The fast path of [`Observation::from_grid2op_json_str`](super::Observation::from_grid2op_json_str):
//! a Grid2Op observation's JSON text read straight into typed lists, without building a
//! `serde_json::Value` tree (the largest cost of a served decision inside an episode). It takes
//! only the plain form Grid2Op writes: numbers, integers as integers, booleans as booleans,
//! each key once, no `null`. Any other text goes through the tree reader instead, which accepts
//! more; where the typed reader reads the text, the checks are the same function and its
//! errors the tree's, so the two give the same observation, or the same error (tested below
//! on random observations). Keys it does not read are skipped after a syntax check only.

use std::fmt;

use serde::de::value::MapAccessDeserializer;
use serde::de::{MapAccess, Visitor};
use serde::{Deserialize, Deserializer};

use super::fields::{Fields, INT_LIMIT};
use super::{obs_err, ObsError};

/// A key of the object: absent, or a list (`null` is not a list, so it sends the text to the
/// tree reader, which refuses it by name).
#[derive(Debug, Default)]
enum Field<T> {
    #[default]
    Absent,
    Present(Vec<T>),
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Field<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Vec::deserialize(d).map(Field::Present)
    }
}

impl<T> Field<T> {
    fn take(&mut self) -> Option<Vec<T>> {
        match std::mem::take(self) {
            Field::Absent => None,
            Field::Present(v) => Some(v),
        }
    }
}

/// The typed reader's struct and its key -> field tables from one list: each key the
/// observation reader asks for is named once here (the others are skipped unread).
macro_rules! wire {
    (floats: [$($f:ident = $fk:literal),* $(,)?], ints: [$($i:ident = $ik:literal),* $(,)?], bools: [$($b:ident = $bk:literal),* $(,)?] $(,)?) => {
        /// The keys the observation reader asks for; the others are skipped unread.
        #[derive(Debug, Default, Deserialize)]
        #[serde(default)]
        pub(super) struct Wire {
            $(#[serde(rename = $fk)] $f: Field<f64>,)*
            $(#[serde(rename = $ik)] $i: Field<i64>,)*
            $(#[serde(rename = $bk)] $b: Field<bool>,)*
        }

        impl Wire {
            fn floats_field(&mut self, k: &str) -> Option<&mut Field<f64>> {
                Some(match k {
                    $($fk => &mut self.$f,)*
                    _ => return None,
                })
            }

            fn ints_field(&mut self, k: &str) -> Option<&mut Field<i64>> {
                Some(match k {
                    $($ik => &mut self.$i,)*
                    _ => return None,
                })
            }

            fn bools_field(&mut self, k: &str) -> Option<&mut Field<bool>> {
                Some(match k {
                    $($bk => &mut self.$b,)*
                    _ => return None,
                })
            }
        }
    };
}

wire! {
    floats: [
        gen_p = "gen_p", gen_q = "gen_q", gen_v = "gen_v", gen_theta = "gen_theta", gen_p_delta = "gen_p_delta",
        load_p = "load_p", load_q = "load_q", load_v = "load_v", load_theta = "load_theta",
        p_or = "p_or", q_or = "q_or", v_or = "v_or", a_or = "a_or", theta_or = "theta_or",
        p_ex = "p_ex", q_ex = "q_ex", v_ex = "v_ex", a_ex = "a_ex", theta_ex = "theta_ex",
        shunt_p = "_shunt_p", shunt_q = "_shunt_q", shunt_v = "_shunt_v",
        rho = "rho", target_dispatch = "target_dispatch", actual_dispatch = "actual_dispatch", delta_time = "delta_time",
        thermal_limit = "_thermal_limit", storage_charge = "storage_charge", storage_theta = "storage_theta",
    ],
    ints: [
        year = "year", month = "month", day = "day", hour_of_day = "hour_of_day", minute_of_hour = "minute_of_hour", day_of_week = "day_of_week",
        shunt_bus = "_shunt_bus", timestep_overflow = "timestep_overflow", timestep_protection_engaged = "timestep_protection_engaged",
        topo_vect = "topo_vect", time_before_cooldown_line = "time_before_cooldown_line", time_before_cooldown_sub = "time_before_cooldown_sub",
        time_next_maintenance = "time_next_maintenance", duration_next_maintenance = "duration_next_maintenance",
        current_step = "current_step", max_step = "max_step",
    ],
    bools: [line_status = "line_status"],
}

/// An observation's JSON in Grid2Op's plain form, read without its grid: a request body's
/// observation, read in the same pass as the body; [`Observation::from_wire`](super::Observation::from_wire)
/// then reads it against the grid. Anything else fails to deserialize into it (the caller then
/// reads the text with [`Observation::from_grid2op_json_str`](super::Observation::from_grid2op_json_str),
/// which accepts more and names the error).
#[derive(Debug)]
pub struct ObservationWire(pub(super) Wire);

impl<'de> Deserialize<'de> for ObservationWire {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Object;
        impl<'de> Visitor<'de> for Object {
            type Value = Wire;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an observation object")
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Wire, A::Error> {
                Wire::deserialize(MapAccessDeserializer::new(map))
            }
        }
        // an object only: serde would also read the struct from a JSON array of its fields
        d.deserialize_map(Object).map(ObservationWire)
    }
}

impl Wire {
    /// `None` when the text is not in the plain form (the tree reader then reads it).
    pub(super) fn parse(text: &str) -> Option<Wire> {
        serde_json::from_str::<ObservationWire>(text).ok().map(|w| w.0)
    }
}

/// A key the reader does not know here: a programming error, reported as the field's.
fn unknown(k: &str) -> ObsError {
    obs_err(k, "not a field of the typed reader")
}

impl Fields for Wire {
    fn opt_floats(&mut self, k: &str) -> Result<Option<Vec<f64>>, ObsError> {
        // JSON numbers are finite: serde_json refuses what would overflow
        Ok(self.floats_field(k).ok_or_else(|| unknown(k))?.take())
    }

    fn opt_ints(&mut self, k: &str) -> Result<Option<Vec<i32>>, ObsError> {
        let Some(v) = self.ints_field(k).ok_or_else(|| unknown(k))?.take() else { return Ok(None) };
        // the tree reader's bound and message, so that both refuse the same values alike
        if let Some((i, x)) = v.iter().enumerate().find(|(_, &x)| (x as f64).abs() >= INT_LIMIT) {
            return Err(obs_err(k, format!("[{i}] = {x} is not an integer")));
        }
        Ok(Some(v.into_iter().map(|i| i as i32).collect()))
    }

    fn bools(&mut self, k: &str) -> Result<Vec<bool>, ObsError> {
        self.bools_field(k).ok_or_else(|| unknown(k))?.take().ok_or_else(|| obs_err(k, "missing"))
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;
    use serde_json::{json, Value};

    use crate::network::Network;
    use crate::observation::{ObsSchema, Observation};

    fn case14() -> (Network, Observation) {
        let spec = crate::EnvSpec::from_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../data/l2rpn_case14_sandbox")).unwrap();
        let mut env = crate::Env::new(std::sync::Arc::new(spec.clone()));
        env.reset(&crate::ResetOptions::default()).unwrap();
        ((*spec.network).clone(), env.observation().clone())
    }

    /// Both readers on one text: the same observation, or errors naming the same field.
    fn same(net: &Network, text: &str) {
        let tree = serde_json::from_str::<Value>(text)
            .map_err(|e| e.to_string())
            .and_then(|v| Observation::from_grid2op_json(net, &v).map_err(|e| e.to_string()));
        let fast = Observation::from_grid2op_json_str(net, text).map_err(|e| {
            if e.is_malformed_json() {
                "(observation)".to_string()
            } else {
                e.to_string()
            }
        });
        match (tree, fast) {
            (Ok(a), Ok(b)) => assert_eq!(a, b),
            (Err(a), Err(b)) if serde_json::from_str::<Value>(text).is_ok() => assert_eq!(a, b, "{text}"),
            (Err(_), Err(b)) => assert_eq!(b, "(observation)"),
            (a, b) => panic!("tree {a:?}, typed {b:?} on {text}"),
        }
    }

    /// Text in Grid2Op's plain form that the tree reader accepts: the typed reader alone reads
    /// it, into the same observation.
    fn fast_path_reads(net: &Network, text: &str) {
        let tree = Observation::from_grid2op_json(net, &serde_json::from_str(text).unwrap()).unwrap();
        let mut wire = super::Wire::parse(text).expect("Grid2Op's plain form is the typed reader's");
        assert_eq!(crate::observation::fields::read_observation(net, &mut wire).unwrap(), tree);
        assert_eq!(Observation::from_grid2op_json_str(net, text).unwrap(), tree);
    }

    #[test]
    fn grid2op_text_takes_the_fast_path_and_reads_the_same() {
        let (net, obs) = case14();
        fast_path_reads(&net, &obs.to_grid2op_json(&net, ObsSchema::Complete).to_string());
        // the WCCI class's key set (storage, curtailment, alarms)
        let spec = crate::EnvSpec::from_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../data/l2rpn_wcci_2020")).unwrap();
        let mut env = crate::Env::new(std::sync::Arc::new(spec.clone()));
        env.reset(&crate::ResetOptions::default()).unwrap();
        fast_path_reads(&spec.network, &env.observation().to_grid2op_json(&spec.network, ObsSchema::Wcci2020).to_string());
    }

    #[test]
    fn a_plain_observation_is_read_in_its_body_s_pass_into_the_same_observation() {
        #[derive(serde::Deserialize)]
        struct Body {
            observation: super::ObservationWire,
            // read only to check the document's shape
            #[allow(dead_code)]
            model: String,
        }
        let (net, obs) = case14();
        let text = obs.to_grid2op_json(&net, ObsSchema::Complete).to_string();
        let body: Body = serde_json::from_str(&format!("{{\"observation\": {text}, \"model\": \"m\"}}")).unwrap();
        assert_eq!(Observation::from_wire(&net, body.observation).unwrap(), Observation::from_grid2op_json_str(&net, &text).unwrap());
        // an array of the fields, null, a 0/1 boolean: not the plain form
        let v: Value = serde_json::from_str(&text).unwrap();
        let mut loose = v.clone();
        loose["line_status"][0] = json!(1);
        let mut null = v.clone();
        null["rho"] = Value::Null;
        let array = Value::Array(v.as_object().unwrap().values().cloned().collect());
        for other in [loose, null, array] {
            assert!(serde_json::from_value::<super::ObservationWire>(other.clone()).is_err(), "{other}");
            assert!(serde_json::from_str::<super::ObservationWire>(&other.to_string()).is_err());
        }
    }

    #[test]
    fn what_only_the_tree_accepts_or_refuses_is_left_to_it() {
        let (net, obs) = case14();
        let base = obs.to_grid2op_json(&net, ObsSchema::Complete);
        let n_line = net.n_line();
        let edits: Vec<(&str, Value)> = vec![
            ("line_status", json!(vec![1; n_line])), // booleans as 0 / 1
            ("topo_vect", json!(obs.topo_vect.iter().map(|&b| b as f64).collect::<Vec<_>>())), // integers as 3.0
            ("rho", Value::Null),                    // null
            ("gen_theta", Value::Null),              // null on an optional key
            ("time_next_maintenance", json!(vec![2_000_000_000i64; n_line])), // above the bound
            ("year", json!([2019, 2020])),           // a scalar of two values
            ("rho", json!("high")),                  // a string
            ("delta_time", json!([5.0, 5.0])),
        ];
        for (k, v) in edits {
            let mut o = base.clone();
            o[k] = v;
            same(&net, &o.to_string());
        }
        let mut missing = base.clone();
        missing.as_object_mut().unwrap().remove("p_or");
        same(&net, &missing.to_string());
        // a key twice: the tree keeps the last
        let text = base.to_string();
        let twice = format!("{{\"rho\": [0.0],{}", &text[1..]);
        same(&net, &twice);
        for bad in ["[1, 2]", "{", "{\"rho\": [1,]}", "null", ""] {
            assert!(Observation::from_grid2op_json_str(&net, bad).is_err(), "{bad}");
        }
        assert!(Observation::from_grid2op_json_str(&net, "{").unwrap_err().is_malformed_json());
        assert!(!Observation::from_grid2op_json_str(&net, "[1, 2]").unwrap_err().is_malformed_json(), "JSON, but not an object");
        // the fields in order as a JSON array: the tree reader refuses it, so the typed one must
        let keys = ["year", "month", "day", "hour_of_day", "minute_of_hour", "day_of_week"];
        let array = Value::Array(keys.iter().map(|k| base[*k].clone()).collect());
        same(&net, &array.to_string());
        // other spellings of numbers: 1e2 and -0 in integer fields, integers in float fields
        for (k, v) in [("topo_vect", "1e0"), ("timestep_overflow", "-0"), ("rho", "1")] {
            let mut o = base.clone();
            o[k][0] = serde_json::from_str(v).unwrap();
            same(&net, &o.to_string());
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// Random observations (rho and flows moved, lines out, buses changed, counters set):
        /// both readers agree.
        #[test]
        fn both_readers_agree_on_random_observations(scale in 0.0f64..3.0, out in proptest::collection::vec(any::<bool>(), 20), bus2 in proptest::collection::vec(any::<bool>(), 56), counter in 0i32..20, frac in any::<bool>()) {
            let (net, mut obs) = case14();
            for (i, r) in obs.rho.iter_mut().enumerate() {
                *r *= scale * (1.0 + i as f64 / 7.0);
            }
            for (l, o) in out.iter().enumerate().take(net.n_line()) {
                if *o {
                    obs.line_status[l] = false;
                }
            }
            for (i, b) in bus2.iter().enumerate().take(obs.topo_vect.len()) {
                if *b && obs.topo_vect[i] > 0 {
                    obs.topo_vect[i] = 2;
                }
            }
            obs.timestep_overflow.iter_mut().for_each(|c| *c = counter);
            let mut v = obs.to_grid2op_json(&net, ObsSchema::Complete);
            if frac {
                v["p_or"][0] = json!(0.1 + 0.2);
            }
            let text = v.to_string();
            same(&net, &text);
            if Observation::from_grid2op_json(&net, &v).is_ok() {
                fast_path_reads(&net, &text);
            }
        }
    }
}
