//! The grid-eval binary: report schema, traces and plot, determinism whatever --jobs,
//! in-process = HTTP = gRPC, and one-line errors with exit code 2.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::time::Duration;

use agent::AgentKind;
use serde_json::Value;
use server::{HttpLimits, ModelEntry, ServeConfig, Service};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grid-eval-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn grid_eval(args: &[&str], cache: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_grid-eval"))
        .args(args)
        .arg("--quiet")
        .env("GRIDAGENT_CACHE", cache)
        .current_dir(root())
        .output()
        .unwrap()
}

fn report(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

const MODEL: &str = "agent/tests/fixtures/test_policy_rte_case5_example";

#[test]
fn report_traces_plot_and_determinism() {
    let d = tmp("schema");
    let cache = d.join("cache");
    let r1 = d.join("r1.json");
    let out = grid_eval(
        &[
            "--env",
            "data/rte_case5_example",
            "--agent",
            "greedy",
            "--episodes",
            "4",
            "--max-steps",
            "300",
            "--jobs",
            "1",
            "--report",
            r1.to_str().unwrap(),
            "--trace-dir",
            d.join("traces").to_str().unwrap(),
            "--plot",
            d.join("plot.png").to_str().unwrap(),
            "--plot-grid",
            "150",
            "--plot-grid-dir",
            d.join("grids").to_str().unwrap(),
        ],
        &cache,
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("mean score"), "{stdout}");
    let v = report(&r1);
    for k in ["env", "agent", "mean_score", "episodes"] {
        assert!(v.get(k).is_some(), "report lacks {k}");
    }
    assert_eq!(v["env"], "rte_case5_example");
    assert_eq!(v["agent"], "greedy");
    let eps = v["episodes"].as_array().unwrap();
    assert_eq!(eps.len(), 4);
    for e in eps {
        for k in [
            "scenario",
            "seed",
            "steps_played",
            "max_steps",
            "game_over",
            "score",
            "n_actions",
            "n_illegal",
            "max_rho",
            "env_step_s",
            "agent_s",
        ] {
            assert!(e.get(k).is_some(), "episode lacks {k}: {e}");
        }
        assert_eq!(e["n_illegal"], 0);
        assert!(e["score"].as_f64().unwrap() >= -100.0 && e["score"].as_f64().unwrap() <= 100.0);
    }
    let traces: Vec<_> = std::fs::read_dir(d.join("traces")).unwrap().flatten().collect();
    assert_eq!(traces.len(), 4);
    let text = std::fs::read_to_string(traces[0].path()).unwrap();
    let first: Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    for k in ["step", "action", "rho", "line_status", "topo_vect", "reward", "done", "info", "reason"] {
        assert!(first.get(k).is_some(), "trace line lacks {k}");
    }
    let kinds: Vec<String> =
        text.lines().map(|l| serde_json::from_str::<Value>(l).unwrap()["reason"]["kind"].as_str().unwrap().to_string()).collect();
    assert!(
        kinds.iter().all(|k| ["do_nothing", "reconnect", "greedy"].contains(&k.as_str())),
        "greedy's decisions are explained: {kinds:?}"
    );
    let png = std::fs::read(d.join("plot.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // --plot-grid 150: one picture of the grid after step 150 per episode that got there (a
    // game over at step 150 leaves nothing to draw)
    let reached = eps
        .iter()
        .filter(|e| {
            let s = e["steps_played"].as_u64().unwrap();
            s > 150 || (s == 150 && e["game_over"].is_null())
        })
        .count();
    let mut grids: Vec<String> =
        std::fs::read_dir(d.join("grids")).unwrap().flatten().map(|e| e.file_name().to_string_lossy().to_string()).collect();
    grids.sort();
    assert!(reached > 0 && grids.len() == reached, "{grids:?}");
    assert!(grids.iter().all(|g| g.starts_with("grid_greedy_") && g.ends_with("_step150.png")), "{grids:?}");
    assert_eq!(&std::fs::read(d.join("grids").join(&grids[0])).unwrap()[1..4], b"PNG");
    // the same with 3 jobs: the same results
    let r3 = d.join("r3.json");
    let out = grid_eval(
        &[
            "--env",
            "data/rte_case5_example",
            "--agent",
            "greedy",
            "--episodes",
            "4",
            "--max-steps",
            "300",
            "--jobs",
            "3",
            "--report",
            r3.to_str().unwrap(),
        ],
        &cache,
    );
    assert!(out.status.success());
    let v3 = report(&r3);
    for (a, b) in eps.iter().zip(v3["episodes"].as_array().unwrap()) {
        for k in ["scenario", "seed", "steps_played", "game_over", "score", "n_actions", "max_rho"] {
            assert_eq!(a[k], b[k], "{k} differs with --jobs 3");
        }
    }
    // compare: several agents in one report
    let rc = d.join("rc.json");
    let out = grid_eval(
        &[
            "compare",
            "--agents",
            "do-nothing,reconnect",
            "--env",
            "data/rte_case5_example",
            "--episodes",
            "2",
            "--max-steps",
            "200",
            "--report",
            rc.to_str().unwrap(),
        ],
        &cache,
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let vc = report(&rc);
    assert_eq!(vc["agents"].as_array().unwrap().len(), 2);
    assert_eq!(vc["agents"][1]["agent"], "reconnect");
}

#[test]
fn in_process_http_and_grpc_agree() {
    agree(AgentKind::Smaac, &["--agent", "smaac", "--model", MODEL], "remote");
}

/// With `--forecast` the forecast travels in the HTTP body and the gRPC message, and the served
/// search agent simulates with it as the in-process one does.
#[test]
fn in_process_http_and_grpc_agree_with_the_forecast() {
    agree(AgentKind::Greedy, &["--agent", "greedy", "--forecast"], "forecast");
}

fn agree(kind: AgentKind, agent_args: &[&str], name: &str) {
    let rt = tokio::runtime::Runtime::new().unwrap();
    let model = kind.needs_model().then(|| root().join(MODEL));
    let entry = ModelEntry::load(kind, model.as_deref(), Some(&root().join("data/rte_case5_example")), &root().join("data"), &[]).unwrap();
    let svc = Arc::new(Service::new(vec![entry], 64, Duration::from_secs(600)));
    let mut cfg = ServeConfig::loopback();
    cfg.limits = HttpLimits { request_timeout: Duration::from_secs(30), concurrency: 16, ..HttpLimits::default() };
    let srv = rt.block_on(server::start(svc, cfg)).unwrap();
    let d = tmp(name);
    let cache = d.join("cache");
    let mut common = vec!["--env", "data/rte_case5_example", "--episodes", "3", "--max-steps", "200", "--jobs", "2"];
    common.extend(agent_args);
    let http = format!("http://{}", srv.http_addr);
    let grpc = format!("http://{}", srv.grpc_addr);
    let mut reports = Vec::new();
    for (label, extra) in [("in", vec![]), ("http", vec!["--server", http.as_str()]), ("grpc", vec!["--grpc", grpc.as_str()])] {
        let path = d.join(format!("{label}.json"));
        let traces = d.join(format!("traces-{label}"));
        let mut args: Vec<&str> = common.clone();
        args.extend(extra);
        let (p, t) = (path.to_str().unwrap().to_string(), traces.to_str().unwrap().to_string());
        args.extend(["--report", p.as_str(), "--trace-dir", t.as_str()]);
        let out = grid_eval(&args, &cache);
        assert!(out.status.success(), "{label}: {}", String::from_utf8_lossy(&out.stderr));
        reports.push((label, report(&path), traces));
    }
    let (_, base, base_traces) = &reports[0];
    assert!(
        base["episodes"].as_array().unwrap().iter().map(|e| e["n_actions"].as_u64().unwrap()).sum::<u64>() > 0,
        "{name}: the agent never acted"
    );
    for (label, r, traces) in &reports[1..] {
        for (a, b) in base["episodes"].as_array().unwrap().iter().zip(r["episodes"].as_array().unwrap()) {
            for k in ["scenario", "steps_played", "game_over", "score", "n_actions", "n_illegal", "max_rho"] {
                assert_eq!(a[k], b[k], "{label}: {k}");
            }
        }
        for f in std::fs::read_dir(base_traces).unwrap().flatten() {
            let mine = std::fs::read_to_string(f.path()).unwrap();
            let theirs = std::fs::read_to_string(traces.join(f.file_name())).unwrap();
            let actions = |s: &str| s.lines().map(|l| serde_json::from_str::<Value>(l).unwrap()["action"].clone()).collect::<Vec<_>>();
            assert_eq!(actions(&mine), actions(&theirs), "{label}: actions of {:?}", f.file_name());
            // each transport hands the agent's reason on as the in-process agent gave it
            // (numbers within 1e-9: a value parsed from JSON may differ in its last bit)
            let reasons = |s: &str| s.lines().map(|l| serde_json::from_str::<Value>(l).unwrap()["reason"].clone()).collect::<Vec<_>>();
            let (a, b) = (reasons(&mine), reasons(&theirs));
            assert_eq!(a.len(), b.len());
            for (x, y) in a.iter().zip(&b) {
                let keys: Vec<&String> = x.as_object().expect("a reason").keys().collect();
                assert_eq!(keys, y.as_object().expect("a reason").keys().collect::<Vec<_>>(), "{label}: reason fields");
                for k in keys {
                    match (x[k].as_f64(), y[k].as_f64()) {
                        (Some(u), Some(v)) if x[k].is_f64() || y[k].is_f64() => {
                            assert!((u - v).abs() <= 1e-9, "{label}: reason.{k} {u} vs {v}")
                        }
                        _ => assert_eq!(x[k], y[k], "{label}: reason.{k} of {:?}", f.file_name()),
                    }
                }
            }
        }
    }
    rt.block_on(srv.shutdown()).unwrap();
}

#[test]
fn bad_arguments_end_with_one_line_and_exit_code_2() {
    let d = tmp("errors");
    let cache = d.join("cache");
    for (args, needle) in [
        (vec!["--env", "data/nope"], "data/nope"),
        (vec!["--env", "data/l2rpn_case14_sandbox", "--model", MODEL], "made for grid rte_case5_example"),
        (vec!["--env", "data/rte_case5_example", "--agent", "greedy", "--scenarios", "99"], "unknown scenario `99`"),
        (vec!["--env", "data/rte_case5_example", "--agent", "greedy", "--server", "http://127.0.0.1:9"], "unreachable"),
        (vec!["--env", "data/rte_case5_example", "--agent", "greedy", "--grpc", "http://127.0.0.1:9"], "unreachable"),
        (vec!["--env", "data/rte_case5_example", "--agent", "wizard"], "unknown agent"),
        (vec!["--env", "data/rte_case5_example", "--agent", "greedy", "--param", "NOPE=1"], "unknown parameter"),
        (vec!["--env", "data/rte_case5_example", "--agent", "competition", "--model", MODEL], "actions.json"),
        (vec!["--env", "data/rte_case5_example", "mine-actions", "--out", "data/nope"], "data/nope/model.json"),
    ] {
        let out = grid_eval(&args, &cache);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        let err = String::from_utf8_lossy(&out.stderr);
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{args:?}: {err}");
        assert!(lines[0].starts_with("error: ") && lines[0].contains(needle), "{args:?}: {err}");
    }
}

/// `mine-actions` writes a valid table whatever --jobs (the counts are summed in scenario
/// order), the competition agent plays with it, and its provenance says how it was made.
#[test]
fn mined_action_table_is_deterministic_and_served_by_the_competition_agent() {
    let d = tmp("mine");
    let cache = d.join("cache");
    // three whole training scenarios of case5
    let splits: Value = serde_json::from_str(&std::fs::read_to_string(root().join("train/splits.json")).unwrap()).unwrap();
    let mut mine = splits.clone();
    mine["rte_case5_example"]["train"]["scenarios"] = serde_json::json!(["00", "01", "02"]);
    let splits_file = d.join("splits.json");
    std::fs::write(&splits_file, mine.to_string()).unwrap();
    let mut tables = Vec::new();
    for jobs in ["1", "2"] {
        let model = d.join(format!("model{jobs}"));
        std::fs::create_dir_all(&model).unwrap();
        for f in ["model.json", "policy.onnx"] {
            std::fs::copy(root().join(MODEL).join(f), model.join(f)).unwrap();
        }
        let args = [
            "--env",
            "data/rte_case5_example",
            "mine-actions",
            "--out",
            model.to_str().unwrap(),
            "--splits-file",
            splits_file.to_str().unwrap(),
            "--size",
            "40",
            "--jobs",
            jobs,
        ];
        let out = grid_eval(&args, &cache);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        assert!(String::from_utf8_lossy(&out.stdout).contains("topologies"), "{}", String::from_utf8_lossy(&out.stdout));
        tables.push((model.clone(), report(&model.join("actions.json"))));
    }
    let (model, t) = &tables[0];
    assert_eq!(t["actions"], tables[1].1["actions"], "the table depends on --jobs");
    assert_eq!(t["format"], "gridagent-actions/1");
    let actions = t["actions"].as_array().unwrap();
    assert!(!actions.is_empty() && actions.len() <= 40, "{} entries", actions.len());
    let wins: Vec<u64> = actions.iter().map(|a| a["wins"].as_u64().unwrap()).collect();
    assert!(wins.windows(2).all(|w| w[0] >= w[1]) && wins[wins.len() - 1] >= 1, "most chosen first: {wins:?}");
    let p = &t["provenance"];
    assert_eq!(p["scenarios"], serde_json::json!(["00", "01", "02"]));
    assert!(p["command"].as_str().unwrap().contains("mine-actions"));
    assert!(p["searches"].as_u64().unwrap() >= p["topology_wins"].as_u64().unwrap());
    assert!(p["topology_wins"].as_u64().unwrap() >= wins.iter().sum::<u64>());

    let r = d.join("competition.json");
    let out = grid_eval(
        &[
            "--env",
            "data/rte_case5_example",
            "--agent",
            "competition",
            "--model",
            model.to_str().unwrap(),
            "--episodes",
            "2",
            "--max-steps",
            "300",
            "--report",
            r.to_str().unwrap(),
        ],
        &cache,
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v = report(&r);
    assert_eq!(v["agent"], "competition");
    assert_eq!(v["episodes"].as_array().unwrap().iter().map(|e| e["n_illegal"].as_u64().unwrap()).sum::<u64>(), 0);
}

/// `--maintenance-dir` replays a frozen schedule for each episode (named by scenario and seed),
/// and says which file is missing.
#[test]
fn frozen_maintenance_is_replayed() {
    let d = tmp("maintenance");
    let cache = d.join("cache");
    let name = "maintenance_l2rpn_wcci_2020_generated_Scenario_2012-09-03_s1062_seed0.csv.bz2";
    let common = [
        "--env",
        "data/l2rpn_wcci_2020_generated",
        "--agent",
        "do-nothing",
        "--scenarios",
        "Scenario_2012-09-03_s1062",
        "--max-steps",
        "200",
        "--maintenance-dir",
        d.to_str().unwrap(),
    ];
    let out = grid_eval(&common, &cache);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains(name), "{}", String::from_utf8_lossy(&out.stderr));
    std::fs::copy(root().join("grid/tests/fixtures").join(name), d.join(name)).unwrap();
    let r = d.join("r.json");
    let mut args = common.to_vec();
    args.extend(["--report", r.to_str().unwrap()]);
    let out = grid_eval(&args, &cache);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v = report(&r);
    assert!(v["episodes"][0]["maintenance_file"].as_str().unwrap().ends_with(name), "{v}");
}

/// An env with an opponent (l2rpn_neurips_2020_track1): the trace shows each attack as
/// Grid2Op's info does, and do-nothing lives as long as in Grid2Op (seed 0: attacked at step 18
/// on line 13, game over at step 432; grid/tests/fixtures/opponent.json.bz2).
#[test]
fn the_opponent_shows_in_the_trace_as_in_grid2op() {
    let d = tmp("opponent");
    let cache = d.join("cache");
    let (r, traces) = (d.join("r.json"), d.join("traces"));
    let out = grid_eval(
        &[
            "--env",
            "data/l2rpn_neurips_2020_track1",
            "--agent",
            "do-nothing",
            "--scenarios",
            "Scenario_august_dummy",
            "--seed",
            "0",
            "--report",
            r.to_str().unwrap(),
            "--trace-dir",
            traces.to_str().unwrap(),
        ],
        &cache,
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(report(&r)["episodes"][0]["steps_played"], 432);
    let trace = std::fs::read_dir(&traces).unwrap().flatten().next().unwrap().path();
    let lines: Vec<Value> = std::fs::read_to_string(trace).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert!(lines[16]["opponent_attack_line"].is_null() && lines[16]["opponent_attack_duration"] == 0);
    let attacked: Vec<usize> = lines[17]["opponent_attack_line"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
        .filter(|(_, b)| b.as_bool().unwrap())
        .map(|(l, _)| l)
        .collect();
    assert_eq!((lines[17]["step"].as_u64(), attacked, lines[17]["opponent_attack_duration"].as_i64()), (Some(18), vec![13], Some(48)));
    assert_eq!(lines[18]["opponent_attack_duration"], 47);
    assert_eq!(lines[17]["line_status"][13], false);
}
