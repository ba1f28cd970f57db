//! Our observation JSON loads with Grid2Op's `obs.from_json` (the other direction, Grid2Op's
//! JSON into ours, is grid/tests/reference_env.rs). Runs tools/reference/check_obs_json.py
//! with real Grid2Op (`GRIDAGENT_PYTHON`, default `.venv/bin/python`); and the gRPC message
//! carries the same observation.

use std::process::Command;
use std::sync::Arc;

use gridagent_e2e::*;
use serde_json::json;

#[test]
fn grid2op_loads_our_observations() {
    let py = grid2op_python();
    // and a grid with storage units, from the grid2op wheel
    let wheel = wheel_data();
    let envs = ["rte_case5_example", "l2rpn_case14_sandbox", "l2rpn_wcci_2020"]
        .map(|n| (n, data(n)))
        .into_iter()
        .chain([("educ_case14_storage", wheel.join("educ_case14_storage"))]);
    for (name, dir) in envs {
        let spec = Arc::new(grid::EnvSpec::from_dir(&dir).unwrap());
        let net = spec.network.clone();
        let mut env = grid::Env::new(spec.clone());
        let mut docs = vec![env.reset(&grid::ResetOptions::default()).unwrap().to_grid2op_json(&net, spec.obs_schema)];
        // the gRPC message carries the same observation (storage units and dispatch included)
        let o = env.observation().clone();
        let back = proto::observation_from_proto(&net, &proto::observation_to_proto(&o)).unwrap();
        assert_eq!(
            (&back.storage_charge, &back.storage_theta),
            (&o.storage_charge, &o.storage_theta),
            "{name}: storage fields through gRPC"
        );
        assert_eq!(
            (&back.target_dispatch, &back.actual_dispatch, &back.rho),
            (&o.target_dispatch, &o.actual_dispatch, &o.rho),
            "{name}: through gRPC"
        );
        // everything else the message carries comes back as it was (it has no shunt fields and
        // none of the env's own memory)
        let mut expected = o.clone();
        (expected.flows.shunt_p, expected.flows.shunt_q, expected.flows.shunt_v, expected.shunt_bus) =
            (back.flows.shunt_p.clone(), back.flows.shunt_q.clone(), back.flows.shunt_v.clone(), back.shunt_bus.clone());
        (expected.last_topo, expected.redispatched, expected.forecast) = (None, None, None);
        // the set-points travel as gen_p - gen_p_delta: equal to rounding
        assert!(
            back.gen_p_target.iter().zip(&o.gen_p_target).all(|(b, t)| (b - t).abs() <= 1e-9 * t.abs().max(1.0)),
            "{name}: set-points through gRPC"
        );
        expected.gen_p_target = back.gen_p_target.clone();
        assert_eq!(back, expected, "{name}: the observation through gRPC");
        // a line disconnected, then a few steps later (cooldowns and overflow counters move)
        let r = env.step(&grid::Action::do_nothing().set_line(&net, 1, -1));
        docs.push(r.obs.to_grid2op_json(&net, spec.obs_schema));
        for _ in 0..3 {
            let r = env.step(&grid::Action::do_nothing());
            if r.done {
                break;
            }
            docs.push(r.obs.to_grid2op_json(&net, spec.obs_schema));
        }
        let path = std::env::temp_dir().join(format!("gridagent-obs-{name}-{}.json", std::process::id()));
        std::fs::write(&path, json!({ "observations": docs }).to_string()).unwrap();
        let out = Command::new(&py)
            .arg(root().join("tools/reference/check_obs_json.py"))
            .arg(&dir)
            .arg(&path)
            .output()
            .expect("python (run scripts/test.sh)");
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{name}: {stdout}\n{}", String::from_utf8_lossy(&out.stderr));
        assert_eq!(stdout.lines().filter(|l| l.contains("loaded by grid2op")).count(), docs.len(), "{stdout}");
        let _ = std::fs::remove_file(path);
    }
}
