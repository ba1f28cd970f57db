//! Every committed model (models/<env>/) loads on its grid, and ONNX Runtime reproduces the
//! PyTorch outputs recorded at export (parity.json, within its tolerance of 1e-4), one input
//! per call and all in one batched call.
//! `GRIDAGENT_EXTRA_MODEL` adds one more model folder (the CI training smoke test's).

mod common;

use std::path::{Path, PathBuf};

use agent::features::PolicyInput;
use agent::{LoadedModel, OnnxOptions, OnnxPolicy, Policy};

fn check(dir: &Path) -> usize {
    let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("model.json")).unwrap()).unwrap();
    let env = meta["grid"]["env_name"].as_str().unwrap();
    let spec = common::spec(env);
    let m = LoadedModel::load(dir, &spec.network).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let parity: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("parity.json")).expect("parity.json")).unwrap();
    let tol = parity["tolerance"].as_f64().unwrap();
    assert!(tol <= 1e-4);
    let cases = parity["cases"].as_array().unwrap();
    assert!(!cases.is_empty());
    let v = |case: &serde_json::Value, k: &str| -> Vec<f32> {
        case[k].as_array().unwrap().iter().map(|x| x.as_f64().unwrap() as f32).collect()
    };
    let inputs: Vec<PolicyInput> = cases
        .iter()
        .map(|c| PolicyInput { features: v(c, "features"), adjacency: v(c, "adjacency"), topology: v(c, "topology") })
        .collect();
    let wanted: Vec<Vec<f32>> = cases.iter().map(|c| v(c, "goal")).collect();
    let two_sessions = OnnxPolicy::load_with(&dir.join("policy.onnx"), &m.meta, OnnxOptions { sessions: 2, intra_threads: 1 }).unwrap();
    assert!(two_sessions.batches(), "{}: policy.onnx has no batch axis (python -m train.export --batch-axis)", dir.display());
    let mut worst = 0.0f64;
    for (got, want) in inputs.iter().map(|i| m.policy.goal(i).unwrap()).zip(&wanted) {
        assert_eq!(got.len(), want.len());
        for (a, b) in got.iter().zip(want) {
            worst = worst.max((a - b).abs() as f64);
        }
    }
    assert!(worst <= tol, "{}: ONNX Runtime differs from PyTorch by {worst:e}", dir.display());
    // one call for a batch that mixes inputs (each recorded one, then with its features halved)
    // gives what one call per input gives
    let mut mixed = inputs.clone();
    mixed.extend(inputs.iter().map(|i| PolicyInput { features: i.features.iter().map(|x| 0.5 * x).collect(), ..i.clone() }));
    let batched = two_sessions.goals(&mixed.iter().collect::<Vec<_>>()).unwrap();
    assert_eq!(batched.len(), mixed.len());
    for (input, got) in mixed.iter().zip(&batched) {
        let alone = two_sessions.goal(input).unwrap();
        let diff = alone.iter().zip(got).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(diff <= 1e-5, "{}: a batched goal differs from the goal alone by {diff:e}", dir.display());
    }
    eprintln!("{}: {} parity cases, worst |diff| {worst:.1e}", dir.display(), cases.len());
    cases.len()
}

#[test]
fn committed_models_match_their_pytorch_outputs() {
    let models = common::root().join("models");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&models)
        .map(|d| d.flatten().map(|e| e.path()).filter(|p| p.join("model.json").exists()).collect())
        .unwrap_or_default();
    if let Some(extra) = std::env::var_os("GRIDAGENT_EXTRA_MODEL") {
        dirs.push(PathBuf::from(extra));
    }
    dirs.sort();
    assert!(!dirs.is_empty(), "no model under {}", models.display());
    for d in dirs {
        check(&d);
    }
}

#[test]
fn a_generated_scenarios_env_finds_its_grids_model() {
    let models = common::root().join("models");
    for (env, model) in [
        ("l2rpn_wcci_2020", "l2rpn_wcci_2020"),
        ("l2rpn_wcci_2020_year", "l2rpn_wcci_2020"),
        ("l2rpn_wcci_2020_generated", "l2rpn_wcci_2020"),
        ("l2rpn_case14_sandbox_generated", "l2rpn_case14_sandbox"),
    ] {
        let spec = common::spec(env);
        let found = agent::ModelMeta::find_for(&models, &spec.network).unwrap_or_else(|| panic!("{env}: no model found"));
        assert_eq!(found, models.join(model), "{env}");
    }
    let case5 = common::spec("rte_case5_example");
    assert_eq!(agent::ModelMeta::find_for(&common::root().join("data"), &case5.network), None, "a folder without models");
}
