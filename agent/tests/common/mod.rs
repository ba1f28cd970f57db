// each test binary uses only some of the helpers
#![allow(dead_code)]
use std::path::PathBuf;
use std::sync::Arc;

use grid::{Env, EnvSpec, ResetOptions};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

pub fn spec(name: &str) -> Arc<EnvSpec> {
    Arc::new(EnvSpec::from_dir(root().join("data").join(name)).unwrap())
}

pub fn test_model_dir(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(format!("test_policy_{name}"))
}

/// The first observation of scenario `i`.
pub fn first_obs(spec: &Arc<EnvSpec>, i: usize) -> grid::Observation {
    let mut env = Env::new(spec.clone());
    env.reset(&ResetOptions { scenario: grid::Scenario::Index(i), ..ResetOptions::default() }).unwrap().clone()
}
