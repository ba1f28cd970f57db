//! Full episodes through the environment with every agent: no action is ever illegal or
//! ambiguous, and the greedy search outlives do-nothing where do-nothing fails early. The
//! SMAAC agents run the committed test policy (agent/tests/fixtures, tools/make_test_policy.py).

mod common;

use std::sync::Arc;

use agent::{make_agent, AgentError, AgentKind, GridContext, LoadedModel};
use common::*;
use grid::{Env, EnvSpec, ResetOptions, Scenario};

struct Outcome {
    steps: usize,
    actions: usize,
    kinds: std::collections::BTreeMap<&'static str, usize>,
}

fn play(spec: &Arc<EnvSpec>, kind: AgentKind, model: Option<&LoadedModel>, scenario: usize, max_steps: usize) -> Outcome {
    let ctx = GridContext::of(spec);
    let mut agent = make_agent(kind, &ctx, model).unwrap();
    let mut env = Env::new(spec.clone());
    let mut obs = env
        .reset(&ResetOptions { scenario: Scenario::Index(scenario), max_steps: Some(max_steps), ..ResetOptions::default() })
        .unwrap()
        .clone();
    agent.reset();
    let mut out = Outcome { steps: 0, actions: 0, kinds: Default::default() };
    loop {
        let d = agent.act(&obs).unwrap();
        *out.kinds.entry(d.reason.kind.as_str()).or_default() += 1;
        if !d.action.is_do_nothing() {
            out.actions += 1;
        }
        let r = env.step(&d.action);
        assert!(
            !r.info.is_illegal && !r.info.is_ambiguous,
            "{kind} on {} scenario {scenario} step {}: {:?} was refused: {:?}",
            spec.network.name,
            out.steps + 1,
            d.action.to_grid2op_dict(&spec.network),
            r.info.reason
        );
        out.steps += 1;
        if r.done {
            break;
        }
        obs = r.obs;
    }
    out
}

fn model(name: &str, spec: &EnvSpec) -> LoadedModel {
    LoadedModel::load(&test_model_dir(name), &spec.network).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn baselines_are_always_legal_and_greedy_outlives_do_nothing_on_case5() {
    let spec = spec("rte_case5_example");
    let mut better = 0;
    for scenario in [0usize, 1, 2, 4] {
        let dn = play(&spec, AgentKind::DoNothing, None, scenario, 400);
        let rc = play(&spec, AgentKind::Reconnect, None, scenario, 400);
        let greedy = play(&spec, AgentKind::Greedy, None, scenario, 400);
        eprintln!(
            "case5 {scenario:02}: do-nothing {} steps, reconnect {}, greedy {} ({} actions, {:?})",
            dn.steps, rc.steps, greedy.steps, greedy.actions, greedy.kinds
        );
        assert!(greedy.steps >= dn.steps, "greedy {} < do-nothing {}", greedy.steps, dn.steps);
        better += (greedy.steps > dn.steps) as usize;
    }
    assert!(better >= 2, "greedy should outlive do-nothing on most early-failing chronics");
}

#[test]
fn smaac_agents_play_legal_episodes() {
    for (name, scenario, steps) in [("rte_case5_example", 3usize, 500usize), ("l2rpn_case14_sandbox", 0, 575), ("l2rpn_wcci_2020", 0, 300)]
    {
        let spec = spec(name);
        let m = model(name, &spec);
        for kind in [AgentKind::Smaac, AgentKind::SmaacGuarded] {
            let o = play(&spec, kind, Some(&m), scenario, steps);
            eprintln!("{name}: {kind} {} steps, {} actions {:?}", o.steps, o.actions, o.kinds);
            assert!(
                o.kinds.contains_key("goal_step") || o.kinds.contains_key("fallback") || kind == AgentKind::SmaacGuarded,
                "{kind} never executed a goal on {name}"
            );
        }
    }
}

#[test]
fn reconnect_agent_is_legal_on_wcci_with_maintenance() {
    let spec = spec("l2rpn_wcci_2020");
    let o = play(&spec, AgentKind::Reconnect, None, 0, 1400);
    assert!(o.steps > 1000);
}

#[test]
fn a_model_for_another_grid_is_refused() {
    let spec = spec("l2rpn_case14_sandbox");
    match LoadedModel::load(&test_model_dir("l2rpn_wcci_2020"), &spec.network) {
        Err(AgentError::WrongGrid { model, grid }) => {
            assert!(model.contains("l2rpn_wcci_2020") && grid.contains("l2rpn_case14_sandbox"), "{model} / {grid}");
        }
        Err(e) => panic!("wrong error: {e}"),
        Ok(_) => panic!("a WCCI model loaded on case14"),
    }
    assert!(matches!(make_agent(AgentKind::Smaac, &GridContext::of(&spec), None), Err(AgentError::NeedsModel(_))));
    assert!("smarter".parse::<AgentKind>().is_err());
}

#[test]
fn recovery_rho_in_model_json_is_read_and_checked() {
    let spec = spec("rte_case5_example");
    let src = test_model_dir("rte_case5_example");
    let dir = std::env::temp_dir().join(format!("gridagent-recovery-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(src.join("model.json")).unwrap()).unwrap();
    assert!(doc["thresholds"].get("recovery_rho").is_none(), "off unless asked for");
    for (rho, ok) in [(serde_json::json!(0.8), true), (serde_json::json!(-1.0), false), (serde_json::json!("high"), false)] {
        doc["thresholds"]["recovery_rho"] = rho.clone();
        std::fs::write(dir.join("model.json"), doc.to_string()).unwrap();
        match agent::ModelMeta::load(&dir, &spec.network) {
            Ok(meta) => {
                assert!(ok, "recovery_rho {rho} accepted");
                assert_eq!(meta.thresholds.recovery_rho, Some(0.8));
            }
            Err(e) => {
                assert!(!ok, "recovery_rho {rho} refused: {e}");
                assert!(e.to_string().contains("recovery_rho") && e.to_string().contains("model.json"), "{e}");
            }
        }
    }
    // how it is judged: simulated unless the file says otherwise; a misspelt mode is named
    doc["thresholds"]["recovery_rho"] = serde_json::json!(0.8);
    for (check, want) in [
        ("observed", Some(agent::model::RecoveryCheck::Observed)),
        ("simulate", Some(agent::model::RecoveryCheck::Simulate)),
        ("sometimes", None),
    ] {
        doc["thresholds"]["recovery_check"] = serde_json::json!(check);
        std::fs::write(dir.join("model.json"), doc.to_string()).unwrap();
        match (agent::ModelMeta::load(&dir, &spec.network), want) {
            (Ok(meta), Some(w)) => assert_eq!(meta.thresholds.recovery_check, w),
            (Err(e), None) => assert!(e.to_string().contains("thresholds.recovery_check"), "{e}"),
            (r, w) => panic!("recovery_check {check}: {:?}, expected {w:?}", r.map(|m| m.thresholds.recovery_check)),
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn onnx_runtime_reproduces_the_recorded_outputs() {
    for name in ["rte_case5_example", "l2rpn_case14_sandbox", "l2rpn_wcci_2020"] {
        let spec = spec(name);
        let m = model(name, &spec);
        let parity: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(test_model_dir(name).join("parity.json")).unwrap()).unwrap();
        let tol = parity["tolerance"].as_f64().unwrap();
        for case in parity["cases"].as_array().unwrap() {
            let v = |k: &str| -> Vec<f32> { case[k].as_array().unwrap().iter().map(|x| x.as_f64().unwrap() as f32).collect() };
            let input = agent::features::PolicyInput { features: v("features"), adjacency: v("adjacency"), topology: v("topology") };
            let goal = m.policy.goal(&input).unwrap();
            for (a, b) in goal.iter().zip(v("goal")) {
                assert!((a - b).abs() as f64 <= tol, "{name}: {a} vs {b}");
            }
        }
    }
}
