//! Every env folder of the grid2op 1.12.6 wheel (found through `GRIDAGENT_PYTHON`, default
//! `.venv/bin/python`): its first scenario, seed 0, played with do-nothing, lives exactly as
//! long as in Grid2Op, or the folder is refused with an error naming what is not modelled;
//! storage units (at rest) sit where Grid2Op puts them, with its charge and bus angle.
//! Fixture: tools/reference/wheel_envs.py (Grid2Op 1.12.6 + LightSim2Grid 1.2.0).

mod common;

use std::sync::Arc;

use common::*;
use grid::{Action, Env, EnvSpec, ResetOptions, Scenario};

/// Folders Grid2Op plays that this simulator refuses, and the word its error must contain
/// (none since l2rpn_idf_2023 plays).
const NOT_MODELLED: [(&str, &str); 0] = [];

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
                let net = env.network().clone();
                let storage = e.get("storage").filter(|s| !s.is_null());
                if let Some(st) = storage {
                    assert_eq!(
                        net.storages.iter().map(|s| s.name.clone()).collect::<Vec<_>>(),
                        strings(&st["names"]),
                        "{name}: storage names"
                    );
                    assert_eq!(net.layout.storage_pos_topo_vect, usizes(&st["pos_topo_vect"]), "{name}: storage positions");
                } else {
                    assert_eq!(net.n_storage(), 0, "{name}: storage units Grid2Op does not have");
                }
                let check_storage = |step: usize, obs: &grid::Observation| {
                    let Some(st) = storage else { return };
                    let Some(charge) = st["charge"].as_array().unwrap().get(step) else { return };
                    // Grid2Op keeps both as float32
                    let (d, i) = max_abs_diff(&obs.storage_charge, &f64s(charge));
                    assert!(d < 1e-4, "{name} step {step}: storage {i} charge differs by {d}");
                    let (d, i) = max_abs_diff(&obs.storage_theta, &f64s(&st["theta"][step]));
                    assert!(d < 1e-3, "{name} step {step}: storage {i} bus angle differs by {d} degrees");
                };
                check_storage(0, env.observation());
                let mut n = 0u64;
                loop {
                    n += 1;
                    let r = env.step(&Action::do_nothing());
                    if r.done {
                        break;
                    }
                    check_storage(n as usize, &r.obs);
                }
                assert_eq!(n, steps, "{name} {scenario}: do-nothing steps");
                played.push(format!("{name} {n}"));
            }
        }
    }
    assert!(played.len() >= 17, "only {} wheel folders played: {played:?}", played.len());
    eprintln!("as in Grid2Op: {played:?}");
}

/// A storage unit is a topology element: `set_bus` reaches it by name or id under
/// `storages_id`, and the dict Grid2Op's `as_serializable_dict` writes lists it there;
/// `set_storage` (a power set-point) is refused, naming the key.
#[test]
fn storage_units_move_bus_by_name_and_refuse_set_points() {
    let spec = EnvSpec::from_dir(wheel_data().join("educ_case14_storage")).unwrap();
    let net = &spec.network;
    let v = serde_json::json!({"set_bus": {"storages_id": [["storage_5_0", 2], [1, 1]]}});
    let a = grid::Action::from_grid2op_dict(net, &v).unwrap();
    let pos = net.layout.storage_pos_topo_vect.clone();
    assert_eq!((a.set_bus[pos[0]], a.set_bus[pos[1]]), (2, 1));
    assert_eq!(a.set_bus.iter().filter(|b| **b != 0).count(), 2);
    assert_eq!(a.to_grid2op_dict(net), serde_json::json!({"set_bus": {"storages_id": [["storage_5_0", 2], ["storage_7_1", 1]]}}));
    let err = grid::Action::from_grid2op_dict(net, &serde_json::json!({"set_storage": [1.0, 0.0]})).unwrap_err();
    assert!(err.to_string().contains("set_storage"), "{err}");
}

/// A storage set-point in grid.json would be a power this model never injects: refused, naming
/// the field.
#[test]
fn a_storage_set_point_in_grid_json_is_refused() {
    let src = wheel_data().join("educ_case14_storage");
    let dir = std::env::temp_dir().join(format!("gridagent-storage-p-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for f in grid::network::ENV_FILES {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    let p = dir.join("grid.json");
    let mut doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    let mut table: serde_json::Value = serde_json::from_str(doc["_object"]["storage"]["_object"].as_str().unwrap()).unwrap();
    let col = table["columns"].as_array().unwrap().iter().position(|c| c == "p_mw").unwrap();
    table["data"][1][col] = serde_json::json!(2.5);
    doc["_object"]["storage"]["_object"] = serde_json::Value::String(table.to_string());
    std::fs::write(&p, doc.to_string()).unwrap();
    let msg = grid::Network::from_env_dir(&dir).unwrap_err().to_string();
    assert!(msg.contains("storage.p_mw") && msg.contains("row 1"), "{msg}");
    std::fs::remove_dir_all(&dir).unwrap();
}
