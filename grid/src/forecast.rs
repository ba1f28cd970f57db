//! The horizon-1 forecast a harness may send with an observation (Grid2Op's
//! `obs.get_forecasted_inj()`: `prod_p`, `prod_v` in kV, `load_p`, `load_q`), as JSON
//! `{"load_p": [...], "load_q": [...], "prod_p": [...], "prod_v": [...]}`. A Grid2Op
//! `obs.to_json()` carries none; with one, `simulate` uses the forecast injections as Grid2Op's
//! own `obs.simulate` does.

use serde_json::{json, Value};

use crate::observation::{Forecast, ObsError};
use crate::Network;

fn err(field: &str, msg: impl Into<String>) -> ObsError {
    ObsError { field: format!("forecast.{field}"), msg: msg.into() }
}

/// Read Grid2Op's horizon-1 forecast JSON (`{load_p, load_q, prod_p, prod_v}`, prod_v in kV)
/// and check it ([`forecast_from_parts`]).
pub fn forecast_from_json(net: &Network, v: &Value) -> Result<Forecast, ObsError> {
    let obj = v
        .as_object()
        .ok_or_else(|| ObsError { field: "forecast".into(), msg: "expected an object {load_p, load_q, prod_p, prod_v}".into() })?;
    let floats = |k: &str| -> Result<Vec<f64>, ObsError> {
        let a = obj.get(k).ok_or_else(|| err(k, "missing"))?.as_array().ok_or_else(|| err(k, "expected an array of numbers"))?;
        a.iter().enumerate().map(|(i, x)| x.as_f64().ok_or_else(|| err(k, format!("[{i}] = {x} is not a finite number")))).collect()
    };
    forecast_from_parts(net, &floats("load_p")?, &floats("load_q")?, &floats("prod_p")?, &floats("prod_v")?)
}

/// A forecast from its four vectors as Grid2Op carries them (float32; prod_v in kV), checked
/// against grid `net`: one value per load / generator, finite, voltages positive. The error
/// names the field (`forecast.prod_v`).
pub fn forecast_from_parts(net: &Network, load_p: &[f64], load_q: &[f64], prod_p: &[f64], prod_v: &[f64]) -> Result<Forecast, ObsError> {
    let floats = |k: &str, a: &[f64], n: usize| -> Result<Vec<f32>, ObsError> {
        if a.len() != n {
            return Err(err(k, format!("{} values, the grid needs {n}", a.len())));
        }
        a.iter()
            .enumerate()
            .map(|(i, x)| if x.is_finite() { Ok(*x as f32) } else { Err(err(k, format!("[{i}] = {x} is not a finite number"))) })
            .collect()
    };
    let (nl, ng) = (net.n_load(), net.n_gen());
    let load_p = floats("load_p", load_p, nl)?;
    let load_q = floats("load_q", load_q, nl)?;
    let prod_p = floats("prod_p", prod_p, ng)?;
    let prod_v = floats("prod_v", prod_v, ng)?;
    if let Some((i, x)) = prod_v.iter().enumerate().find(|(_, x)| **x <= 0.0) {
        return Err(err("prod_v", format!("[{i}] = {x} must be positive (kV)")));
    }
    Ok(Forecast {
        load_p: load_p.iter().map(|x| *x as f64).collect(),
        load_q: load_q.iter().map(|x| *x as f64).collect(),
        gen_p: prod_p.iter().map(|x| *x as f64).collect(),
        gen_v_pu: prod_v.iter().enumerate().map(|(g, v)| (*v / net.gen_vn_kv(g) as f32) as f64).collect(),
    })
}

/// The forecast's voltage set-points back in kV (float32, as Grid2Op carries them).
pub fn prod_v_kv(net: &Network, f: &Forecast) -> Vec<f64> {
    f.gen_v_pu.iter().enumerate().map(|(g, v)| ((*v as f32) * net.gen_vn_kv(g) as f32) as f64).collect()
}

/// The JSON form of a forecast (voltages back in kV).
pub fn forecast_to_json(net: &Network, f: &Forecast) -> Value {
    json!({ "load_p": f.load_p, "load_q": f.load_q, "prod_p": f.gen_p, "prod_v": prod_v_kv(net, f) })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn net() -> std::sync::Arc<Network> {
        crate::EnvSpec::from_dir(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/rte_case5_example")).unwrap().network
    }

    #[test]
    fn the_environment_forecast_round_trips_within_float32() {
        let net = net();
        let spec = std::sync::Arc::new(
            crate::EnvSpec::from_dir(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/rte_case5_example")).unwrap(),
        );
        let mut env = crate::Env::new(spec);
        let obs = env.reset(&crate::ResetOptions::default()).unwrap().clone();
        let f = obs.forecast.clone().expect("case5 has forecasts");
        let back = forecast_from_json(&net, &forecast_to_json(&net, &f)).unwrap();
        assert_eq!(back.load_p, f.load_p);
        assert_eq!(back.gen_p, f.gen_p);
        for (a, b) in back.gen_v_pu.iter().zip(&f.gen_v_pu) {
            assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        }
    }

    #[test]
    fn bad_forecasts_name_the_field() {
        let net = net();
        let (nl, ng) = (net.n_load(), net.n_gen());
        let good = json!({ "load_p": vec![1.0; nl], "load_q": vec![0.5; nl], "prod_p": vec![2.0; ng], "prod_v": vec![100.0; ng] });
        assert!(forecast_from_json(&net, &good).is_ok());
        let cases = [
            (json!([1, 2]), "forecast"),
            (json!({ "load_q": vec![0.5; nl], "prod_p": vec![2.0; ng], "prod_v": vec![100.0; ng] }), "forecast.load_p"),
            (
                json!({ "load_p": vec![1.0; nl + 1], "load_q": vec![0.5; nl], "prod_p": vec![2.0; ng], "prod_v": vec![100.0; ng] }),
                "forecast.load_p",
            ),
            (json!({ "load_p": vec![1.0; nl], "load_q": "x", "prod_p": vec![2.0; ng], "prod_v": vec![100.0; ng] }), "forecast.load_q"),
            (
                json!({ "load_p": vec![1.0; nl], "load_q": vec![0.5; nl], "prod_p": vec![2.0; ng], "prod_v": vec![0.0; ng] }),
                "forecast.prod_v",
            ),
        ];
        for (v, field) in cases {
            let e = forecast_from_json(&net, &v).unwrap_err();
            assert_eq!(e.field, field, "{v}: {e}");
        }
        let mut nan = good.clone();
        nan["prod_p"][0] = json!(null);
        assert_eq!(forecast_from_json(&net, &nan).unwrap_err().field, "forecast.prod_p");
    }
}
