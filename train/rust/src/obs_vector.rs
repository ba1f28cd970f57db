//! The named attributes of an observation as one float32 vector, for `gridagent_py.gym`: the
//! per-element arrays from the observation's attribute table (`Observation::attribute`), the
//! others (calendar, scalars, derived arrays) from its Grid2Op JSON, built only when a name needs it.

use grid::{EnvSpec, Observation};
use serde_json::Value;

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
        match obs.attribute(name) {
            Some(a) => a.extend_f32(&mut out),
            None => {
                let doc = json.get_or_insert_with(|| obs.to_grid2op_json(&spec.network, spec.obs_schema));
                out.extend(of_json(doc, name)?);
            }
        }
    }
    Ok(out)
}
