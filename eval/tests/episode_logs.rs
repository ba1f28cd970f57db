//! `grid-eval --episode-logs`: what it writes is Grid2Op's `EpisodeData`, checked with real
//! Grid2Op (`GRIDAGENT_PYTHON`, default `.venv/bin/python`) by
//! tools/reference/check_episode_data.py: `EpisodeData.from_disk` loads it, the spaces and
//! parameters are Grid2Op's own, every array has the Runner's shape and dtype, the actions
//! are the trace's, and replayed in Grid2Op they give the same steps, env modifications,
//! attacks and observations (within 1e-5), game over included.

use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn python() -> String {
    std::env::var("GRIDAGENT_PYTHON").unwrap_or_else(|_| root().join(".venv/bin/python").display().to_string())
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grid-eval-logs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Play `agents` on one scenario with logs and traces, then check every agent's episode
/// against real Grid2Op; returns the checker's JSON line per agent.
fn play_and_check(env: &str, scenario: &str, max_steps: Option<&str>, agents: &[&str]) -> Vec<serde_json::Value> {
    let d = tmp(&format!("{env}-{scenario}"));
    let (logs, traces) = (d.join("logs"), d.join("traces"));
    let mut args = vec![
        "--env".to_string(),
        format!("data/{env}"),
        "--scenarios".into(),
        scenario.into(),
        "--episode-logs".into(),
        logs.display().to_string(),
        "--trace-dir".into(),
        traces.display().to_string(),
        "--quiet".into(),
    ];
    if let Some(m) = max_steps {
        args.extend(["--max-steps".into(), m.into()]);
    }
    args.extend(["compare".into(), "--agents".into(), agents.join(",")]);
    let out = Command::new(env!("CARGO_BIN_EXE_grid-eval"))
        .args(&args)
        .env("GRIDAGENT_CACHE", d.join("cache"))
        .current_dir(root())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let name = format!("000_{scenario}_seed0");
    let results = agents
        .iter()
        .map(|a| {
            // one folder per agent when there are several (as traces)
            let per_agent = |d: &PathBuf| if agents.len() > 1 { d.join(a) } else { d.clone() };
            let (episode_logs, trace) = (per_agent(&logs), per_agent(&traces).join(format!("{name}.jsonl")));
            for f in ["dict_observation_space.json", "dict_action_space.json", "dict_env_modification_space.json", "dict_attack_space.json"]
            {
                assert!(episode_logs.join(f).is_file(), "{a}: no {f}");
            }
            let check = Command::new(python())
                .arg(root().join("tools/reference/check_episode_data.py"))
                .arg(root().join("data").join(env))
                .arg(&episode_logs)
                .arg(&name)
                .arg(&trace)
                .output()
                .expect("python (run scripts/test.sh, or set GRIDAGENT_PYTHON)");
            let stdout = String::from_utf8_lossy(&check.stdout);
            assert!(check.status.success(), "{env} {a}: {stdout}\n{}", String::from_utf8_lossy(&check.stderr));
            serde_json::from_str(stdout.lines().last().unwrap()).unwrap()
        })
        .collect();
    let _ = std::fs::remove_dir_all(d);
    results
}

/// case5 (`TopologyAction`, `CompleteObservation`), 300 steps of a scenario: the search agent
/// acts; the reconnecting agent loses the grid at step 119, whose game-over row Grid2Op
/// reads as its own.
#[test]
fn case5_logs_are_grid2op_episodes() {
    let r = play_and_check("rte_case5_example", "00", Some("300"), &["greedy", "reconnect"]);
    assert_eq!((r[0]["steps"].as_u64(), r[0]["game_over"].as_bool()), (Some(300), Some(false)), "{r:?}");
    assert!(r[0]["actions"].as_u64().unwrap() >= 1, "{r:?}");
    assert_eq!((r[1]["steps"].as_u64(), r[1]["game_over"].as_bool()), (Some(119), Some(true)), "{r:?}");
}

/// case14 (`PlayableAction`, redispatching data, a shunt).
#[test]
fn case14_logs_are_grid2op_episodes() {
    let r = play_and_check("l2rpn_case14_sandbox", "0001", Some("200"), &["greedy"]);
    assert_eq!(r[0]["steps"].as_u64(), Some(200), "{r:?}");
    assert!(r[0]["actions"].as_u64().unwrap() >= 1, "{r:?}");
}

/// The WCCI grid's competition classes (`ActionWCCI2020`, `ObservationWCCI2020`), a whole
/// scenario with its maintenance, to the game over.
#[test]
fn wcci_logs_are_grid2op_episodes() {
    let r = play_and_check("l2rpn_wcci_2020", "Scenario_april_000", None, &["greedy"]);
    assert_eq!(r[0]["game_over"].as_bool(), Some(true), "{r:?}");
    assert!(r[0]["steps"].as_u64().unwrap() > 1000 && r[0]["actions"].as_u64().unwrap() >= 5, "{r:?}");
}

/// The NeurIPS 2020 grid with its opponent: the attacks stored are Grid2Op's, step by step.
#[test]
fn neurips_logs_carry_the_opponents_attacks() {
    let r = play_and_check("l2rpn_neurips_2020_track1", "Scenario_august_dummy", None, &["reconnect"]);
    assert!(r[0]["attacked_steps"].as_u64().unwrap() > 0 && r[0]["actions"].as_u64().unwrap() > 0, "{r:?}");
}

/// An env whose action class has no known layout is refused before anything is played, with
/// the file and key named.
#[test]
fn an_unknown_class_is_refused_up_front() {
    let d = tmp("unknown-class");
    let env = d.join("rte_case5_example");
    let src = root().join("data/rte_case5_example");
    std::fs::create_dir_all(env.join("chronics")).unwrap();
    for f in ["grid.json", "prods_charac.csv", "grid_layout.json"] {
        std::fs::copy(src.join(f), env.join(f)).unwrap();
    }
    let config = std::fs::read_to_string(src.join("config.py"))
        .unwrap()
        .replace("\"action_class\": TopologyAction", "\"action_class\": CurtailAction");
    assert!(config.contains("CurtailAction"), "the test's config.py edit did not apply");
    std::fs::write(env.join("config.py"), config).unwrap();
    let chronic = env.join("chronics/00");
    std::fs::create_dir_all(&chronic).unwrap();
    for f in std::fs::read_dir(src.join("chronics/00")).unwrap() {
        let f = f.unwrap();
        std::fs::copy(f.path(), chronic.join(f.file_name())).unwrap();
    }
    let logs = d.join("logs");
    let out = Command::new(env!("CARGO_BIN_EXE_grid-eval"))
        .args([
            "--env",
            env.to_str().unwrap(),
            "--agent",
            "do-nothing",
            "--max-steps",
            "5",
            "--quiet",
            "--episode-logs",
            logs.to_str().unwrap(),
        ])
        .env("GRIDAGENT_CACHE", d.join("cache"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("config.py") && err.contains("action_class") && err.contains("CurtailAction"), "{err}");
    assert!(!logs.exists(), "nothing is written");
    // and an env with Grid2Op's alerts, which the simulator does not model
    std::fs::write(env.join("config.py"), std::fs::read_to_string(src.join("config.py")).unwrap()).unwrap();
    std::fs::write(env.join("alerts_info.json"), "{}").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_grid-eval"))
        .args([
            "--env",
            env.to_str().unwrap(),
            "--agent",
            "do-nothing",
            "--max-steps",
            "5",
            "--quiet",
            "--episode-logs",
            logs.to_str().unwrap(),
        ])
        .env("GRIDAGENT_CACHE", d.join("cache"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("alerts_info.json"), "{err}");
    assert!(!logs.exists(), "nothing is written");
    let _ = std::fs::remove_dir_all(d);
}
