//! An observation's per-element attributes by their Grid2Op names (`obs.rho`, `obs.topo_vect`,
//! `obs._shunt_p`, ...): the one table that the Grid2Op JSON writer and the bindings'
//! observation vectors (`gridagent_py.gym`) read.

use serde_json::{json, Value};

use super::Observation;

/// The values of one attribute, in the type Grid2Op gives them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Attribute<'a> {
    Floats(&'a [f64]),
    Ints(&'a [i32]),
    Flags(&'a [bool]),
}

impl Attribute<'_> {
    pub fn to_json(&self) -> Value {
        match self {
            Attribute::Floats(v) => json!(v),
            Attribute::Ints(v) => json!(v),
            Attribute::Flags(v) => json!(v),
        }
    }

    /// As float32, booleans as 0 / 1 (what a Gymnasium Box holds).
    pub fn extend_f32(&self, out: &mut Vec<f32>) {
        match self {
            Attribute::Floats(v) => out.extend(v.iter().map(|x| *x as f32)),
            Attribute::Ints(v) => out.extend(v.iter().map(|x| *x as f32)),
            Attribute::Flags(v) => out.extend(v.iter().map(|b| f32::from(u8::from(*b)))),
        }
    }
}

impl Observation {
    /// The attribute Grid2Op names `name`, if it is one of the per-element arrays this
    /// observation holds as such (scalars, calendar fields and derived arrays are not).
    pub fn attribute(&self, name: &str) -> Option<Attribute<'_>> {
        use Attribute::{Flags, Floats, Ints};
        let fl = &self.flows;
        Some(match name {
            "gen_p" => Floats(&fl.gen_p),
            "gen_q" => Floats(&fl.gen_q),
            "gen_v" => Floats(&fl.gen_v),
            "gen_theta" => Floats(&fl.gen_theta),
            "load_p" => Floats(&fl.load_p),
            "load_q" => Floats(&fl.load_q),
            "load_v" => Floats(&fl.load_v),
            "load_theta" => Floats(&fl.load_theta),
            "p_or" => Floats(&fl.p_or),
            "q_or" => Floats(&fl.q_or),
            "v_or" => Floats(&fl.v_or),
            "a_or" => Floats(&fl.a_or),
            "theta_or" => Floats(&fl.theta_or),
            "p_ex" => Floats(&fl.p_ex),
            "q_ex" => Floats(&fl.q_ex),
            "v_ex" => Floats(&fl.v_ex),
            "a_ex" => Floats(&fl.a_ex),
            "theta_ex" => Floats(&fl.theta_ex),
            "_shunt_p" => Floats(&fl.shunt_p),
            "_shunt_q" => Floats(&fl.shunt_q),
            "_shunt_v" => Floats(&fl.shunt_v),
            "_shunt_bus" => Ints(&self.shunt_bus),
            "rho" => Floats(&self.rho),
            "line_status" => Flags(&self.line_status),
            "timestep_overflow" => Ints(&self.timestep_overflow),
            "timestep_protection_engaged" => Ints(&self.timestep_protection_engaged),
            "topo_vect" => Ints(&self.topo_vect),
            "time_before_cooldown_line" => Ints(&self.time_before_cooldown_line),
            "time_before_cooldown_sub" => Ints(&self.time_before_cooldown_sub),
            "time_next_maintenance" => Ints(&self.time_next_maintenance),
            "duration_next_maintenance" => Ints(&self.duration_next_maintenance),
            "target_dispatch" => Floats(&self.target_dispatch),
            "actual_dispatch" => Floats(&self.actual_dispatch),
            "storage_charge" => Floats(&self.storage_charge),
            "storage_theta" => Floats(&self.storage_theta),
            // `obs.thermal_limit` is Grid2Op's property over `_thermal_limit`, the JSON's key
            "_thermal_limit" | "thermal_limit" => Floats(&self.thermal_limit),
            _ => return None,
        })
    }
}
