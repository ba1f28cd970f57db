//! The environment against real Grid2Op 1.12.6 + LightSim2Grid: do-nothing episodes, scripted
//! action traces, observation JSON and the L2RPN 2020 score.
//! Fixtures: grid/tests/fixtures/{episodes,traces,obs_json,score}_*.json.bz2, written by
//! tools/reference/episodes.py (the bundled envs) and tools/reference/generated.py (the
//! generated scenario sets, data/*_generated).

mod common;

use std::sync::Arc;

use common::*;
use grid::chronics::MaintenanceSource;
use grid::score::{play, reconnect_reference_action, ScoreReference};
use grid::{Action, Env, EnvSpec, ObsSchema, Observation, ResetOptions, Scenario};
use serde_json::Value;

fn spec(name: &str) -> Arc<EnvSpec> {
    Arc::new(EnvSpec::from_dir(env_dir(name)).unwrap())
}

fn reset_options(run: &Value) -> ResetOptions {
    let maintenance = match run["maintenance_file"].as_str() {
        Some(f) => MaintenanceSource::File(std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(f)),
        None => MaintenanceSource::FromScenario,
    };
    let scenario = run.get("scenario").or_else(|| run.get("chronic")).and_then(Value::as_str).unwrap().to_string();
    ResetOptions { scenario: Scenario::Name(scenario), seed: run["seed"].as_u64().unwrap_or(0), maintenance, ..ResetOptions::default() }
}

/// Replays the fixture's runs (do-nothing, or Grid2Op's `RecoPowerlineAgent` where `agent` says
/// "reconnect"): same steps, same game over, rho within 1e-4 at every recorded step (every
/// step, or every `rho_every` steps for the long generated scenarios).
fn check_reference_runs(name: &str) {
    let fx = fixture(&format!("episodes_{name}.json.bz2"));
    let every = fx["rho_every"].as_u64().unwrap_or(1) as usize;
    let spec = spec(name);
    let mut env = Env::new(spec.clone());
    let mut worst_rho = 0.0f64;
    let mut summary = Vec::new();
    for run in fx["runs"].as_array().unwrap() {
        let scen = run["scenario"].as_str().unwrap();
        let agent = run["agent"].as_str().unwrap_or("do-nothing");
        let label = format!("{name} {scen} {agent}");
        let reconnect = match agent {
            "do-nothing" => false,
            "reconnect" => true,
            other => panic!("{label}: unknown agent {other}"),
        };
        let opts = reset_options(run);
        let obs = env.reset(&opts).unwrap();
        let rhos = run["rho"].as_array().unwrap();
        let cmp = |step: usize, obs: &Observation, worst: &mut f64| {
            if !step.is_multiple_of(every) {
                return;
            }
            let expected = f64s(&rhos[step / every]);
            let (d, l) = max_abs_diff(&obs.rho, &expected);
            assert!(d <= 1e-4, "{label} step {step}: rho[{l}] = {} vs Grid2Op {} (|diff| {d:.2e})", obs.rho[l], expected[l]);
            *worst = worst.max(d);
        };
        cmp(0, obs, &mut worst_rho);
        assert_eq!(env.max_steps(), run["max_steps"].as_u64().unwrap() as usize, "{label}: episode length");
        let mut steps = 0;
        loop {
            let act = if reconnect { reconnect_reference_action(&mut env) } else { Action::do_nothing() };
            let r = env.step(&act);
            steps += 1;
            if r.done {
                let failed = r.info.game_over.as_ref().unwrap().is_failure();
                assert_eq!(
                    failed,
                    !run["game_over"].is_null(),
                    "{label}: game over at step {steps}: {:?} (Grid2Op: {})",
                    r.info.game_over,
                    run["game_over"]
                );
                if !failed {
                    cmp(steps, &r.obs, &mut worst_rho);
                }
                break;
            }
            cmp(steps, &r.obs, &mut worst_rho);
        }
        assert_eq!(steps, run["steps_played"].as_u64().unwrap() as usize, "{label}: steps played");
        summary.push(format!("{scen} {agent} {steps}"));
    }
    eprintln!("{name}: steps played {summary:?}, worst |rho diff| {worst_rho:.1e}");
}

#[test]
fn do_nothing_rte_case5_example() {
    check_reference_runs("rte_case5_example");
}

#[test]
fn do_nothing_l2rpn_case14_sandbox() {
    check_reference_runs("l2rpn_case14_sandbox");
}

#[test]
fn do_nothing_l2rpn_wcci_2020_with_grid2op_maintenance() {
    check_reference_runs("l2rpn_wcci_2020");
}

fn check_traces(name: &str) {
    let fx = fixture(&format!("traces_{name}.json.bz2"));
    let spec = spec(name);
    for (t, tr) in fx["traces"].as_array().unwrap().iter().enumerate() {
        let mut spec_t = (*spec).clone();
        for (k, v) in tr["params_override"].as_object().unwrap() {
            spec_t.params.set(k, &v.to_string()).unwrap();
        }
        let net = spec_t.network.clone();
        let mut env = Env::new(Arc::new(spec_t));
        env.reset(&reset_options(tr)).unwrap();
        let steps = tr["steps"].as_array().unwrap();
        let first = steps[0]["step"].as_u64().unwrap() as usize;
        for _ in 1..first {
            let r = env.step(&Action::do_nothing());
            assert!(!r.done);
        }
        for s in steps {
            let k = s["step"].as_u64().unwrap();
            let label = format!("{name} trace {t} step {k}");
            let act = Action::from_grid2op_dict(&net, &s["action"]).unwrap_or_else(|e| panic!("{label}: {e}"));
            let r = env.step(&act);
            assert_eq!(r.info.is_illegal, s["is_illegal"].as_bool().unwrap(), "{label}: illegal ({:?})", r.info.reason);
            assert_eq!(r.info.is_ambiguous, s["is_ambiguous"].as_bool().unwrap(), "{label}: ambiguous ({:?})", r.info.reason);
            assert_eq!(r.done, s["done"].as_bool().unwrap(), "{label}: done ({:?}; Grid2Op {:?})", r.info.game_over, s["exception"]);
            if !s["disc_lines"].is_null() && !r.done {
                assert_eq!(r.info.disc_lines, i32s(&s["disc_lines"]), "{label}: lines tripped");
            }
            if s.get("topo_vect").is_some() && !(r.done && r.info.game_over.as_ref().unwrap().is_failure()) {
                let o = &r.obs;
                assert_eq!(o.topo_vect, i32s(&s["topo_vect"]), "{label}: topo_vect");
                let status: Vec<bool> = s["line_status"].as_array().unwrap().iter().map(|v| v.as_bool().unwrap()).collect();
                assert_eq!(o.line_status, status, "{label}: line_status");
                assert_eq!(o.time_before_cooldown_line, i32s(&s["time_before_cooldown_line"]), "{label}: time_before_cooldown_line");
                assert_eq!(o.time_before_cooldown_sub, i32s(&s["time_before_cooldown_sub"]), "{label}: time_before_cooldown_sub");
                assert_eq!(o.timestep_overflow, i32s(&s["timestep_overflow"]), "{label}: timestep_overflow");
                assert_eq!(o.time_next_maintenance, i32s(&s["time_next_maintenance"]), "{label}: time_next_maintenance");
                assert_eq!(o.duration_next_maintenance, i32s(&s["duration_next_maintenance"]), "{label}: duration_next_maintenance");
                let (d, l) = max_abs_diff(&o.rho, &f64s(&s["rho"]));
                assert!(d <= 1e-4, "{label}: rho[{l}] differs by {d:.2e}");
            }
            if r.done {
                break;
            }
        }
        eprintln!("{name} trace {t}: {} steps replayed", steps.len());
    }
}

#[test]
fn do_nothing_and_reconnect_on_generated_wcci_scenarios() {
    check_reference_runs("l2rpn_wcci_2020_generated");
}

#[test]
fn do_nothing_and_reconnect_on_generated_case14_scenarios() {
    check_reference_runs("l2rpn_case14_sandbox_generated");
}

#[test]
fn traces_on_generated_wcci_scenarios() {
    check_traces("l2rpn_wcci_2020_generated");
}

#[test]
fn traces_rte_case5_example() {
    check_traces("rte_case5_example");
}

#[test]
fn traces_l2rpn_case14_sandbox() {
    check_traces("l2rpn_case14_sandbox");
}

#[test]
fn traces_l2rpn_wcci_2020_including_maintenance() {
    check_traces("l2rpn_wcci_2020");
}

fn check_obs_json(name: &str, schema: ObsSchema) {
    let fx = fixture(&format!("obs_json_{name}.json.bz2"));
    let spec = spec(name);
    assert_eq!(spec.obs_schema, schema);
    let net = &spec.network;
    for (i, g2op) in fx["observations"].as_array().unwrap().iter().enumerate() {
        let obs = Observation::from_grid2op_json(net, g2op).unwrap_or_else(|e| panic!("{name} obs {i}: {e}"));
        let ours = obs.to_grid2op_json(net, schema);
        // the same keys, in the same order, as Grid2Op writes them
        let keys_g: Vec<&String> = g2op.as_object().unwrap().keys().collect();
        let keys_o: Vec<&String> = ours.as_object().unwrap().keys().collect();
        let mut sg = keys_g.clone();
        let mut so = keys_o.clone();
        sg.sort();
        so.sort();
        assert_eq!(so, sg, "{name} obs {i}: key set");
        // and the same values
        for k in keys_g {
            let (a, b) = (&g2op[k], &ours[k]);
            let (a, b) = (a.as_array().unwrap(), b.as_array().unwrap());
            assert_eq!(a.len(), b.len(), "{name} obs {i}: {k} length");
            for (x, y) in a.iter().zip(b) {
                match (x.as_f64(), y.as_f64()) {
                    (Some(x), Some(y)) => assert!((x - y).abs() <= 1e-4 * x.abs().max(1.0), "{name} obs {i}: {k}: {x} vs {y}"),
                    _ => assert_eq!(x, y, "{name} obs {i}: {k}"),
                }
            }
        }
    }
}

#[test]
fn grid2op_observation_json_round_trips_case14() {
    check_obs_json("l2rpn_case14_sandbox", ObsSchema::Complete);
}

#[test]
fn grid2op_observation_json_round_trips_case5() {
    check_obs_json("rte_case5_example", ObsSchema::Complete);
}

#[test]
fn grid2op_observation_json_round_trips_wcci() {
    check_obs_json("l2rpn_wcci_2020", ObsSchema::Wcci2020);
}

#[test]
fn our_observation_matches_grid2op_at_reset() {
    for (name, schema) in [("l2rpn_case14_sandbox", ObsSchema::Complete), ("l2rpn_wcci_2020", ObsSchema::Wcci2020)] {
        let fx = fixture(&format!("obs_json_{name}.json.bz2"));
        let g2op = &fx["observations"][0];
        let spec = spec(name);
        let mut env = Env::new(spec.clone());
        // Grid2Op's random maintenance for seed 0, as exported by the reference script
        let maint = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join(format!("tests/fixtures/maintenance_{name}_Scenario_april_000_seed0.csv.bz2"));
        let opts = ResetOptions {
            maintenance: if maint.exists() { MaintenanceSource::File(maint) } else { MaintenanceSource::FromScenario },
            ..ResetOptions::default()
        };
        let obs = env.reset(&opts).unwrap().clone();
        let ours = obs.to_grid2op_json(&spec.network, schema);
        for (k, a) in g2op.as_object().unwrap() {
            let b = &ours[k];
            for (x, y) in a.as_array().unwrap().iter().zip(b.as_array().unwrap()) {
                match (x.as_f64(), y.as_f64()) {
                    (Some(x), Some(y)) => assert!((x - y).abs() <= 2e-4 * x.abs().max(1.0), "{name}: {k}: Grid2Op {x} vs ours {y}"),
                    _ => assert_eq!(x, y, "{name}: {k}"),
                }
            }
        }
    }
}

#[test]
fn l2rpn_2020_score_on_wcci_april_000() {
    let fx = fixture("score_l2rpn_wcci_2020.json.bz2");
    let spec = spec("l2rpn_wcci_2020");
    let maint = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/maintenance_l2rpn_wcci_2020_Scenario_april_000_seed0.csv.bz2");
    let opts = ResetOptions {
        scenario: Scenario::Name("Scenario_april_000".into()),
        seed: 0,
        maintenance: MaintenanceSource::File(maint),
        ..ResetOptions::default()
    };
    let reference = ScoreReference::compute(&spec, &opts).unwrap();
    assert_eq!(reference.total_steps, fx["total_steps"].as_u64().unwrap() as usize);
    // the reference runs themselves, step by step
    let dn_costs = f64s(&fx["ref_do_nothing_costs"]);
    assert_eq!(reference.do_nothing.steps_played, dn_costs.len());
    let (d, k) = max_abs_diff(&reference.do_nothing.costs, &dn_costs);
    assert!(d < 1e-3 * dn_costs[k].abs().max(1.0), "do-nothing cost at step {k}: {d}");
    let rp_costs = f64s(&fx["ref_reconnect_costs"]);
    assert_eq!(reference.reconnect_no_overflow.steps_played, rp_costs.len());
    let (d, k) = max_abs_diff(&reference.reconnect_no_overflow.costs, &rp_costs);
    assert!(d < 1e-3 * rp_costs[k].abs().max(1.0), "reconnect cost at step {k}: {d}");
    let loads = f64s(&fx["ref_reconnect_load_sums"]);
    let (d, k) = max_abs_diff(&reference.reconnect_no_overflow.load_sums, &loads);
    assert!(d < 1e-2, "reconnect load at step {k}: {d}");

    let mut env = Env::new(spec.clone());
    let dn = play(&mut env, &opts, |_| Action::do_nothing()).unwrap();
    let rp = play(&mut env, &opts, reconnect_reference_action).unwrap();
    assert_eq!(dn.steps_played, fx["do_nothing"]["steps_played"].as_u64().unwrap() as usize);
    assert_eq!(rp.steps_played, fx["reconnect"]["steps_played"].as_u64().unwrap() as usize);
    let s_dn = reference.score(&dn);
    let s_rp = reference.score(&rp);
    eprintln!(
        "L2RPN 2020 score, wcci april_000 seed 0: do-nothing {s_dn:.4} ({} steps), reconnect {s_rp:.4} ({} steps)",
        dn.steps_played, rp.steps_played
    );
    assert!((s_dn - fx["do_nothing"]["score"].as_f64().unwrap()).abs() < 1e-3);
    assert!((s_rp - fx["reconnect"]["score"].as_f64().unwrap()).abs() < 1e-3, "reconnect score {s_rp}");
}

fn check_simulate(name: &str) {
    let fx = fixture(&format!("simulate_{name}.json.bz2"));
    let spec = spec(name);
    let net = spec.network.clone();
    let mut env = Env::new(spec);
    let run = &fx;
    env.reset(&reset_options(run)).unwrap();
    let mut step = 0;
    for c in fx["cases"].as_array().unwrap() {
        let at = c["step"].as_u64().unwrap() as usize;
        while step < at {
            assert!(!env.step(&Action::do_nothing()).done);
            step += 1;
        }
        let label = format!("{name} step {at} simulate {}", c["action"]);
        let before = env.observation().clone();
        let act = Action::from_grid2op_dict(&net, &c["action"]).unwrap();
        let r = env.simulate(&act);
        assert_eq!(env.observation(), &before, "{label}: simulate changed the state");
        assert_eq!(r.done, c["done"].as_bool().unwrap(), "{label}: done ({:?})", r.info.game_over);
        assert_eq!(r.info.is_illegal, c["is_illegal"].as_bool().unwrap(), "{label}: illegal ({:?})", r.info.reason);
        assert_eq!(r.info.is_ambiguous, c["is_ambiguous"].as_bool().unwrap(), "{label}: ambiguous");
        if r.done {
            continue;
        }
        let o = &r.obs;
        assert_eq!(o.topo_vect, i32s(&c["topo_vect"]), "{label}: topo_vect");
        let status: Vec<bool> = c["line_status"].as_array().unwrap().iter().map(|v| v.as_bool().unwrap()).collect();
        assert_eq!(o.line_status, status, "{label}: line_status");
        for (field, ours) in [
            ("time_before_cooldown_line", &o.time_before_cooldown_line),
            ("time_before_cooldown_sub", &o.time_before_cooldown_sub),
            ("time_next_maintenance", &o.time_next_maintenance),
            ("duration_next_maintenance", &o.duration_next_maintenance),
            ("timestep_overflow", &o.timestep_overflow),
        ] {
            assert_eq!(ours, &i32s(&c[field]), "{label}: {field}");
        }
        let (d, l) = max_abs_diff(&o.rho, &f64s(&c["rho"]));
        assert!(d <= 1e-4, "{label}: rho[{l}] {} vs Grid2Op {} ({d:.2e})", o.rho[l], c["rho"][l]);
        let (d, l) = max_abs_diff(&o.flows.load_p, &f64s(&c["load_p"]));
        assert!(d <= 1e-3, "{label}: load_p[{l}] (forecast) differs by {d:.2e}");
        let (d, l) = max_abs_diff(&o.flows.gen_p, &f64s(&c["gen_p"]));
        assert!(d <= 1e-3, "{label}: gen_p[{l}] differs by {d:.2e}");
    }
}

#[test]
fn simulate_matches_grid2op_case5() {
    check_simulate("rte_case5_example");
}

#[test]
fn simulate_matches_grid2op_case14() {
    check_simulate("l2rpn_case14_sandbox");
}

#[test]
fn simulate_matches_grid2op_wcci_with_maintenance() {
    check_simulate("l2rpn_wcci_2020");
}

/// A cloned episode plays ahead on its own: the same steps give the same observations, and
/// the original stays where it was.
#[test]
fn a_cloned_env_plays_ahead_without_moving_the_original() {
    let mut env = Env::new(spec("l2rpn_case14_sandbox"));
    env.reset(&ResetOptions { max_steps: Some(40), ..ResetOptions::default() }).unwrap();
    for _ in 0..5 {
        env.step(&Action::do_nothing());
    }
    let at = env.observation().clone();
    let mut ahead = env.clone();
    let mut seen = Vec::new();
    for _ in 0..10 {
        seen.push(ahead.step(&Action::do_nothing()).obs);
    }
    assert_eq!(env.observation(), &at);
    assert_eq!(env.steps_played(), 5);
    for expected in &seen {
        let r = env.step(&Action::do_nothing());
        for (a, b) in r.obs.rho.iter().zip(&expected.rho) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
        assert_eq!(r.obs.topo_vect, expected.topo_vect);
    }
}
