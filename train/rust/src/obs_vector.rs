//! The named attributes of an observation as one float32 vector, for `gridagent_py.gym`: read from
//! the observation's fields where the name is one of them, else from its Grid2Op JSON (the same
//! values; the JSON is built only when a name needs it).

use grid::{EnvSpec, Observation};
use serde_json::Value;

fn of_field(obs: &Observation, name: &str) -> Option<Vec<f32>> {
    let f = |v: &[f64]| v.iter().map(|x| *x as f32).collect();
    let i = |v: &[i32]| v.iter().map(|x| *x as f32).collect();
    let fl = &obs.flows;
    Some(match name {
        "rho" => f(&obs.rho),
        "line_status" => obs.line_status.iter().map(|b| f32::from(u8::from(*b))).collect(),
        "topo_vect" => i(&obs.topo_vect),
        "p_or" => f(&fl.p_or),
        "q_or" => f(&fl.q_or),
        "v_or" => f(&fl.v_or),
        "a_or" => f(&fl.a_or),
        "theta_or" => f(&fl.theta_or),
        "p_ex" => f(&fl.p_ex),
        "q_ex" => f(&fl.q_ex),
        "v_ex" => f(&fl.v_ex),
        "a_ex" => f(&fl.a_ex),
        "theta_ex" => f(&fl.theta_ex),
        "gen_p" => f(&fl.gen_p),
        "gen_q" => f(&fl.gen_q),
        "gen_v" => f(&fl.gen_v),
        "gen_theta" => f(&fl.gen_theta),
        "load_p" => f(&fl.load_p),
        "load_q" => f(&fl.load_q),
        "load_v" => f(&fl.load_v),
        "load_theta" => f(&fl.load_theta),
        "timestep_overflow" => i(&obs.timestep_overflow),
        "time_before_cooldown_line" => i(&obs.time_before_cooldown_line),
        "time_before_cooldown_sub" => i(&obs.time_before_cooldown_sub),
        "time_next_maintenance" => i(&obs.time_next_maintenance),
        "duration_next_maintenance" => i(&obs.duration_next_maintenance),
        "target_dispatch" => f(&obs.target_dispatch),
        "actual_dispatch" => f(&obs.actual_dispatch),
        "thermal_limit" => f(&obs.thermal_limit),
        _ => return None,
    })
}

fn of_json(doc: &Value, name: &str) -> Result<Vec<f32>, String> {
    let number = |v: &Value| v.as_f64().map(|x| x as f32).or_else(|| v.as_bool().map(|b| f32::from(u8::from(b))));
    match doc.get(name) {
        Some(Value::Array(a)) => a.iter().map(|v| number(v).ok_or_else(|| format!("`{name}` holds `{v}`, not numbers"))).collect(),
        Some(v) => number(v).map(|x| vec![x]).ok_or_else(|| format!("`{name}` is `{v}`, not a number")),
        None => Err(format!("the observation has no attribute `{name}`")),
    }
}

/// `names`' values, concatenated in that order.
pub fn observation_vector(spec: &EnvSpec, obs: &Observation, names: &[String]) -> Result<Vec<f32>, String> {
    let mut json: Option<Value> = None;
    let mut out = Vec::new();
    for name in names {
        match of_field(obs, name) {
            Some(v) => out.extend(v),
            None => {
                let doc = json.get_or_insert_with(|| obs.to_grid2op_json(&spec.network, spec.obs_schema));
                out.extend(of_json(doc, name)?);
            }
        }
    }
    Ok(out)
}
