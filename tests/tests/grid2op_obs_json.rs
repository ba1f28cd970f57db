//! Our observation JSON loads with Grid2Op's `obs.from_json` (the other direction, Grid2Op's
//! JSON into ours, is grid/tests/reference_env.rs). Runs tools/reference/check_obs_json.py
//! with real Grid2Op (`GRIDAGENT_PYTHON`, default `.venv/bin/python`).

use std::process::Command;
use std::sync::Arc;

use gridagent_e2e::*;
use serde_json::json;

#[test]
fn grid2op_loads_our_observations() {
    let py = std::env::var("GRIDAGENT_PYTHON").unwrap_or_else(|_| root().join(".venv/bin/python").display().to_string());
    // and a grid with storage units, from the grid2op wheel
    let wheel = Command::new(&py).args(["-c", "import grid2op, os; print(os.path.join(os.path.dirname(grid2op.__file__), 'data'))"]).output().expect("python (run scripts/test.sh)");
    assert!(wheel.status.success(), "{py} cannot import grid2op: {}", String::from_utf8_lossy(&wheel.stderr));
    let wheel = std::path::PathBuf::from(String::from_utf8_lossy(&wheel.stdout).trim());
    let envs = ["rte_case5_example", "l2rpn_case14_sandbox", "l2rpn_wcci_2020"].map(|n| (n, data(n))).into_iter().chain([("educ_case14_storage", wheel.join("educ_case14_storage"))]);
    for (name, dir) in envs {
        let spec = Arc::new(grid::EnvSpec::from_dir(&dir).unwrap());
        let net = spec.network.clone();
        let mut env = grid::Env::new(spec.clone());
        let mut docs = vec![env.reset(&grid::ResetOptions::default()).unwrap().to_grid2op_json(&net, spec.obs_schema)];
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
        let out = Command::new(&py).arg(root().join("tools/reference/check_obs_json.py")).arg(&dir).arg(&path).output().expect("python (run scripts/test.sh)");
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{name}: {stdout}\n{}", String::from_utf8_lossy(&out.stderr));
        assert_eq!(stdout.lines().filter(|l| l.contains("loaded by grid2op")).count(), docs.len(), "{stdout}");
        let _ = std::fs::remove_file(path);
    }
}
