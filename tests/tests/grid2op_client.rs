//! Real Grid2Op drives the server: clients/python/play_episode.py plays rte_case5_example in
//! Grid2Op 1.12 + LightSimBackend with every action asked to grid-agent over HTTP; every
//! action must be legal in Grid2Op, and the episode must last as long as in our simulator
//! with the same agent and chronic. Needs a Python with grid2op and lightsim2grid
//! (`GRIDAGENT_PYTHON`, default `.venv/bin/python`; scripts/test.sh installs it).

use std::process::Command;
use std::sync::Arc;

use agent::{make_agent, AgentKind, GridContext};
use grid_eval::{run_episode, EpisodeSpec, InProcess};
use gridagent_e2e::*;

fn python() -> String {
    let py = std::env::var("GRIDAGENT_PYTHON").unwrap_or_else(|_| root().join(".venv/bin/python").display().to_string());
    let ok = Command::new(&py).args(["-c", "import grid2op, lightsim2grid"]).output().map(|o| o.status.success()).unwrap_or(false);
    assert!(ok, "{py} cannot import grid2op and lightsim2grid: run scripts/test.sh (or set GRIDAGENT_PYTHON)");
    py
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grid2op_plays_legally_and_as_long_as_our_simulator() {
    let py = python();
    let srv = start(Options { kind: AgentKind::Greedy, ..Options::default() }).await;
    let url = format!("http://{}", srv.http_addr);
    let steps = 300;
    let out = tokio::task::spawn_blocking(move || {
        Command::new(py)
            .arg(root().join("clients/python/play_episode.py"))
            .args(["--env", data("rte_case5_example").to_str().unwrap(), "--chronic", "0", "--max-steps", &steps.to_string(), "--url", &url])
            .output()
            .unwrap()
    })
    .await
    .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "play_episode.py failed:\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let g2op: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(g2op["illegal"], 0);
    assert_eq!(g2op["ambiguous"], 0);
    let played = g2op["steps_played"].as_u64().unwrap() as usize;
    assert!(played >= 200, "only {played} steps in Grid2Op: {g2op}");
    assert!(g2op["actions"].as_u64().unwrap() >= 1, "the agent never acted: {g2op}");

    // the same agent and chronic in our simulator
    let spec = Arc::new(grid::EnvSpec::from_dir(data("rte_case5_example")).unwrap());
    let ctx = GridContext::of(&spec);
    let mut driver = InProcess { agent: make_agent(AgentKind::Greedy, &ctx, None).unwrap(), net: spec.network.clone() };
    let ep = EpisodeSpec { scenario: "00".into(), seed: 0, start: 0, max_steps: Some(steps), stress: 1.0 };
    let reference = grid::score::ScoreReference::compute(&spec, &ep.reset_options()).unwrap();
    let ours = run_episode(&spec, &ep, &mut driver, &reference, None, &|_, _| {}).unwrap();
    assert_eq!(ours.steps_played, played, "Grid2Op played {played} steps, our simulator {}", ours.steps_played);
    assert_eq!(ours.n_actions as u64, g2op["actions"].as_u64().unwrap(), "same number of actions");
    srv.shutdown().await.unwrap();
}
