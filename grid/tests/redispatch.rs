//! Redispatching against real Grid2Op 1.12.6 + LightSim2Grid: scripted traces of redispatch
//! actions (within and past the ramps, two generators at once, with a topology change, back
//! to 0, ambiguous ones, refused ones, one with a line disconnection that is still played), and `simulate` of a redispatch from an observation that carries a
//! dispatch. Fixture: grid/tests/fixtures/redispatch.json.bz2, written by
//! tools/reference/redispatch.py.

mod common;

use std::sync::Arc;

use common::*;
use grid::chronics::MaintenanceSource;
use grid::{Action, Env, EnvSpec, Observation, PowerFlow, ResetOptions, Scenario};
use serde_json::Value;

/// How far our dispatch may be from Grid2Op's, MW. Most steps agree to rounding; where a
/// pmin / pmax or ramp bound binds, SLSQP (ftol 1e-4 on a scaled objective) stops short of
/// the optimum, or picks another of the equal optima, by up to 0.11 MW on these traces
/// (ours is the exact optimum nearest its start point), and the two meet again once the
/// targets are reached.
const DISPATCH_TOL_MW: f64 = 0.15;
/// Rho follows the dispatch: its difference stays proportional.
const RHO_TOL: f64 = 1e-3;

fn reset_options(tr: &Value) -> ResetOptions {
    let maintenance = match tr["maintenance_file"].as_str() {
        Some(f) => MaintenanceSource::File(std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(f)),
        None => MaintenanceSource::FromScenario,
    };
    ResetOptions { scenario: Scenario::Name(tr["chronic"].as_str().unwrap().to_string()), seed: 0, maintenance, ..ResetOptions::default() }
}

#[test]
fn redispatch_traces_match_grid2op() {
    let fx = fixture("redispatch.json.bz2");
    for tr in fx["traces"].as_array().unwrap() {
        let name = tr["env"].as_str().unwrap();
        let spec = Arc::new(EnvSpec::from_dir(env_dir(name)).unwrap());
        assert!(spec.network.redispatching, "{name}: redispatching should be available");
        let net = spec.network.clone();
        let mut env = Env::new(spec);
        env.reset(&reset_options(tr)).unwrap();
        let sims: Vec<&Value> = tr["simulate"].as_array().unwrap().iter().collect();
        let (mut worst_disp, mut worst_rho, mut worst_target, mut worst_cost) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for s in tr["steps"].as_array().unwrap() {
            let k = s["step"].as_u64().unwrap();
            let label = format!("{name} step {k}");
            for sim in sims.iter().filter(|x| x["after_step"].as_u64() == Some(k - 1)) {
                let act = Action::from_grid2op_dict(&net, &sim["action"]).unwrap();
                let r = env.simulate(&act);
                assert_eq!(r.done, sim["done"].as_bool().unwrap(), "{label}: simulate done ({:?})", r.info.game_over);
                let (d, g) = max_abs_diff(&r.obs.actual_dispatch, &f64s(&sim["actual_dispatch"]));
                assert!(
                    d <= DISPATCH_TOL_MW,
                    "{label}: simulated actual_dispatch[{g}] = {} vs Grid2Op {} ",
                    r.obs.actual_dispatch[g],
                    f64s(&sim["actual_dispatch"])[g]
                );
                let (dt, _) = max_abs_diff(&r.obs.target_dispatch, &f64s(&sim["target_dispatch"]));
                assert!(dt <= 1e-4, "{label}: simulated target_dispatch differs by {dt:.2e}");
                let (dr, l) = max_abs_diff(&r.obs.rho, &f64s(&sim["rho"]));
                assert!(dr <= RHO_TOL, "{label}: simulated rho[{l}] differs by {dr:.2e}");
                worst_disp = worst_disp.max(d);
                worst_rho = worst_rho.max(dr);
                // a harness sends the observation as Grid2Op's JSON (and its forecast): the
                // dispatch state travels in target_dispatch, actual_dispatch and gen_p_delta
                let here = env.observation();
                let mut sent = Observation::from_grid2op_json(&net, &here.to_grid2op_json(&net, env.spec().obs_schema)).unwrap();
                sent.forecast = here.forecast.clone();
                sent.last_topo = here.last_topo.clone();
                let mut pf = PowerFlow::new(net.clone());
                let from_json = grid::simulate(&net, env.params(), &sent, &act, &mut pf);
                let (dj, g) = max_abs_diff(&from_json.obs.actual_dispatch, &r.obs.actual_dispatch);
                assert!(
                    dj <= 1e-6,
                    "{label}: simulate from the JSON observation: actual_dispatch[{g}] {} vs {}",
                    from_json.obs.actual_dispatch[g],
                    r.obs.actual_dispatch[g]
                );
                assert!(max_abs_diff(&from_json.obs.rho, &r.obs.rho).0 <= 1e-6, "{label}: simulate from the JSON observation: rho");
            }
            let act = Action::from_grid2op_dict(&net, &s["action"]).unwrap_or_else(|e| panic!("{label}: {e}"));
            let r = env.step(&act);
            assert_eq!(
                r.info.is_ambiguous,
                s["is_ambiguous"].as_bool().unwrap(),
                "{label}: ambiguous ({:?}; Grid2Op {:?})",
                r.info.reason,
                s["exception"]
            );
            assert_eq!(r.info.is_illegal, s["is_illegal"].as_bool().unwrap(), "{label}: illegal ({:?})", r.info.reason);
            assert_eq!(
                r.info.failed_redispatching,
                s["failed_redispatching"].as_bool().unwrap(),
                "{label}: failed redispatching ({:?}; Grid2Op {:?})",
                r.info.reason,
                s["exception"]
            );
            assert_eq!(r.done, s["done"].as_bool().unwrap(), "{label}: done ({:?}; Grid2Op {:?})", r.info.game_over, s["exception"]);
            if r.done {
                break;
            }
            let (dt, g) = max_abs_diff(&r.obs.target_dispatch, &f64s(&s["target_dispatch"]));
            assert!(
                dt <= 1e-4,
                "{label}: target_dispatch[{g}] = {} vs Grid2Op {}",
                r.obs.target_dispatch[g],
                f64s(&s["target_dispatch"])[g]
            );
            let (d, g) = max_abs_diff(&r.obs.actual_dispatch, &f64s(&s["actual_dispatch"]));
            assert!(
                d <= DISPATCH_TOL_MW,
                "{label}: actual_dispatch[{g}] = {} vs Grid2Op {} (ours {:?})",
                r.obs.actual_dispatch[g],
                f64s(&s["actual_dispatch"])[g],
                r.obs.actual_dispatch
            );
            let (dr, l) = max_abs_diff(&r.obs.rho, &f64s(&s["rho"]));
            assert!(dr <= RHO_TOL, "{label}: rho[{l}] = {} vs Grid2Op {}", r.obs.rho[l], f64s(&s["rho"])[l]);
            // a refused redispatch still plays the action's topology, with no cooldown
            assert_eq!(r.obs.topo_vect, i32s(&s["topo_vect"]), "{label}: topo_vect");
            let status: Vec<bool> = s["line_status"].as_array().unwrap().iter().map(|v| v.as_bool().unwrap()).collect();
            assert_eq!(r.obs.line_status, status, "{label}: line_status");
            assert_eq!(r.obs.time_before_cooldown_line, i32s(&s["time_before_cooldown_line"]), "{label}: line cooldowns");
            assert_eq!(r.obs.time_before_cooldown_sub, i32s(&s["time_before_cooldown_sub"]), "{label}: substation cooldowns");
            // the step's cost: the redispatched energy counts; what the dispatch differs by
            // may move it by that energy at the highest marginal cost
            let g2op_actual = f64s(&s["actual_dispatch"]);
            let energy_diff: f64 =
                r.obs.actual_dispatch.iter().zip(&g2op_actual).map(|(a, b)| (a - b).abs()).sum::<f64>() * r.obs.delta_time / 60.0;
            let max_cost = net.gens.iter().map(|g| g.marginal_cost).fold(0.0, f64::max);
            let cost = s["cost"].as_f64().unwrap();
            let dc = (r.score_cost - cost).abs();
            assert!(dc <= 1e-3 * cost.abs() + energy_diff * max_cost, "{label}: cost {} vs Grid2Op {cost}", r.score_cost);
            worst_cost = worst_cost.max(dc / cost.abs());
            let (dp, _) = max_abs_diff(&r.obs.flows.gen_p, &f64s(&s["gen_p"]));
            assert!(dp <= DISPATCH_TOL_MW + 1e-2, "{label}: gen_p differs by {dp:.2e}");
            worst_disp = worst_disp.max(d);
            worst_rho = worst_rho.max(dr);
            worst_target = worst_target.max(dt);
        }
        eprintln!(
            "{name}: dispatch within {worst_disp:.2e} MW of Grid2Op's, target {worst_target:.1e}, rho {worst_rho:.1e}, cost {:.2} %",
            100.0 * worst_cost
        );
    }
}
