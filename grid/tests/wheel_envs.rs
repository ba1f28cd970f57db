//! Every env folder of the grid2op 1.12.6 wheel (found through `GRIDAGENT_PYTHON`, default
//! `.venv/bin/python`): its first scenario, seed 0, played with do-nothing, lives exactly as
//! long as in Grid2Op, or the folder is refused with an error naming what is not modelled.
//! Fixture: tools/reference/wheel_envs.py (Grid2Op 1.12.6 + LightSim2Grid 1.2.0).

mod common;

use std::path::PathBuf;
use std::sync::Arc;

use common::*;
use grid::{Action, Env, EnvSpec, ResetOptions, Scenario};

/// Folders Grid2Op plays that this simulator refuses, and the word its error must contain.
const NOT_MODELLED: [(&str, &str); 3] = [("educ_case14_storage", "storage"), ("l2rpn_idf_2023", "storage"), ("l2rpn_wcci_2022_dev", "storage")];

fn wheel_data() -> PathBuf {
    let py = std::env::var("GRIDAGENT_PYTHON").unwrap_or_else(|_| repo_root().join(".venv/bin/python").display().to_string());
    let out = std::process::Command::new(&py)
        .args(["-c", "import grid2op, os; print(os.path.join(os.path.dirname(grid2op.__file__), 'data'))"])
        .output()
        .unwrap_or_else(|e| panic!("{py}: {e} (run scripts/test.sh, or set GRIDAGENT_PYTHON)"));
    assert!(out.status.success(), "{py} cannot import grid2op: {}", String::from_utf8_lossy(&out.stderr));
    PathBuf::from(String::from_utf8(out.stdout).unwrap().trim())
}

#[test]
fn every_wheel_env_plays_do_nothing_as_in_grid2op_or_names_what_it_lacks() {
    let fx = fixture("wheel_envs.json.bz2");
    let data = wheel_data();
    let mut played = Vec::new();
    for e in fx["envs"].as_array().unwrap() {
        let name = e["env"].as_str().unwrap();
        let lacks = NOT_MODELLED.iter().find(|(n, _)| *n == name).map(|(_, what)| *what);
        let spec = EnvSpec::from_dir(data.join(name));
        match (e["grid2op_steps"].as_u64(), spec) {
            (None, Err(_)) => {}
            (None, Ok(_)) => panic!("{name}: loads here, but not in Grid2Op ({})", e["grid2op_error"]),
            (Some(_), Err(err)) => {
                let what = lacks.unwrap_or_else(|| panic!("{name}: plays in Grid2Op, refused here: {err}"));
                assert!(err.to_string().contains(what), "{name}: the error should name `{what}`: {err}");
            }
            (Some(steps), Ok(spec)) => {
                assert!(lacks.is_none(), "{name} plays now: take it out of NOT_MODELLED");
                let scenario = e["scenario"].as_str().unwrap();
                let mut env = Env::new(Arc::new(spec));
                env.reset(&ResetOptions { scenario: Scenario::Name(scenario.into()), seed: 0, ..ResetOptions::default() }).unwrap();
                let mut n = 0u64;
                loop {
                    n += 1;
                    if env.step(&Action::do_nothing()).done {
                        break;
                    }
                }
                assert_eq!(n, steps, "{name} {scenario}: do-nothing steps");
                played.push(format!("{name} {n}"));
            }
        }
    }
    assert!(played.len() >= 14, "only {} wheel folders played: {played:?}", played.len());
    eprintln!("as in Grid2Op: {played:?}");
}
