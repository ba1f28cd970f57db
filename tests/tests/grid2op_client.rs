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
    let py = grid2op_python();
    let ok = Command::new(&py).args(["-c", "import grid2op, lightsim2grid"]).output().map(|o| o.status.success()).unwrap_or(false);
    assert!(ok, "{py} cannot import grid2op and lightsim2grid: run scripts/test.sh (or set GRIDAGENT_PYTHON)");
    py
}

/// clients/python/play_episode.py with these arguments: its JSON summary (the last line).
async fn play_in_grid2op(py: &str, args: &[&str]) -> serde_json::Value {
    let (py, args): (String, Vec<String>) = (py.to_string(), args.iter().map(|a| a.to_string()).collect());
    let out = tokio::task::spawn_blocking(move || {
        Command::new(py).arg(root().join("clients/python/play_episode.py")).args(&args).output().unwrap()
    })
    .await
    .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "play_episode.py failed:\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_str(stdout.lines().last().unwrap()).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grid2op_plays_legally_and_as_long_as_our_simulator() {
    let py = python();
    let srv = start(Options { kind: AgentKind::Greedy, ..Options::default() }).await;
    let url = format!("http://{}", srv.http_addr);
    let steps = 300;
    let env = data("rte_case5_example");
    let g2op =
        play_in_grid2op(&py, &["--env", env.to_str().unwrap(), "--chronic", "0", "--max-steps", &steps.to_string(), "--url", &url]).await;
    assert_eq!(g2op["illegal"], 0);
    assert_eq!(g2op["ambiguous"], 0);
    let played = g2op["steps_played"].as_u64().unwrap() as usize;
    assert!(played >= 200, "only {played} steps in Grid2Op: {g2op}");
    assert!(g2op["actions"].as_u64().unwrap() >= 1, "the agent never acted: {g2op}");

    // the same agent and chronic in our simulator
    let spec = Arc::new(grid::EnvSpec::from_dir(data("rte_case5_example")).unwrap());
    let ctx = GridContext::of(&spec);
    let mut driver = InProcess {
        agent: make_agent(AgentKind::Greedy, &ctx, None).unwrap(),
        kind: AgentKind::Greedy,
        net: spec.network.clone(),
        forecast: false,
    };
    let ep = EpisodeSpec::new("00".into(), 0, 0, Some(steps), 1.0);
    let reference = grid::score::ScoreReference::compute(&spec, &ep.reset_options()).unwrap();
    let ours = run_episode(&spec, &ep, &mut driver, &reference, Default::default(), &|_, _| {}).unwrap();
    assert_eq!(ours.steps_played, played, "Grid2Op played {played} steps, our simulator {}", ours.steps_played);
    assert_eq!(ours.n_actions as u64, g2op["actions"].as_u64().unwrap(), "same number of actions");
    srv.shutdown().await.unwrap();
}

/// Generated WCCI scenarios where `greedy` acts many times in the first steps, and how many
/// steps are played (Grid2Op's seed-0 maintenance, frozen into the fixtures of
/// tools/reference/generated.py, is what our simulator replays; Grid2Op plays the episode at
/// its full length and stops early, since a shortened episode draws other maintenance).
const GREEDY_SCENARIOS: [(&str, usize); 2] = [("Scenario_2012-09-03_s1062", 3000), ("Scenario_2012-05-30_s1038", 1800)];

/// The same for the competition agent (models/l2rpn_wcci_2020 with its action table): it
/// searches, prepares for maintenance and follows the policy's goals in these steps.
const COMPETITION_SCENARIOS: [(&str, usize); 2] = [("Scenario_2012-08-10_s1056", 2500), ("Scenario_2012-09-03_s1062", 3000)];

/// Served `greedy`, driven by real Grid2Op over HTTP, plays the episode that the same agent
/// plays in process on our simulator: the same length and, after every step where it acted,
/// the same topology and line status. Ties between candidates are where float32 noise used to
/// make the two differ (agent::ranking).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn served_greedy_plays_the_in_process_episode_in_grid2op() {
    served_agent_plays_the_in_process_episode_in_grid2op(AgentKind::Greedy, None, &GREEDY_SCENARIOS, 10).await;
}

/// The competition agent likewise: policy (ONNX on float32 features), table search and
/// maintenance preparation all decide the same on Grid2Op's observations.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn served_competition_agent_plays_the_in_process_episode_in_grid2op() {
    // (3: with `safe_rho` the agent acts only where doing nothing is not safe: 4 times in the
    // first scenario's 2500 steps)
    served_agent_plays_the_in_process_episode_in_grid2op(
        AgentKind::Competition,
        Some(root().join("models/l2rpn_wcci_2020")),
        &COMPETITION_SCENARIOS,
        3,
    )
    .await;
}

async fn served_agent_plays_the_in_process_episode_in_grid2op(
    kind: AgentKind,
    model_dir: Option<std::path::PathBuf>,
    scenarios: &[(&str, usize)],
    min_actions: usize,
) {
    use grid::chronics::MaintenanceSource;
    use grid::{Env, EnvSpec, ResetOptions, Scenario};
    use grid_eval::Driver;

    let py = python();
    let env_name = "l2rpn_wcci_2020_generated";
    let srv = start(Options { kind, models: vec![env_name], model_dir: model_dir.clone(), ..Options::default() }).await;
    let url = format!("http://{}", srv.http_addr);
    let spec = Arc::new(EnvSpec::from_dir(data(env_name)).unwrap());
    let net = spec.network.clone();
    let ctx = GridContext::of(&spec);
    let model = model_dir.map(|d| agent::LoadedModel::load(&d, &net).unwrap());
    for &(scenario, steps) in scenarios {
        let env = data(env_name);
        let args = [
            "--env",
            env.to_str().unwrap(),
            "--chronic",
            scenario,
            "--seed",
            "0",
            "--stop-after",
            &steps.to_string(),
            "--url",
            &url,
            "--trace",
        ];
        let g2op = play_in_grid2op(&py, &args).await;
        let theirs = g2op["trace"].as_array().unwrap();

        let maint = root().join(format!("grid/tests/fixtures/maintenance_{env_name}_{scenario}_seed0.csv.bz2"));
        let opts = ResetOptions {
            scenario: Scenario::Name(scenario.into()),
            seed: 0,
            max_steps: Some(steps),
            maintenance: MaintenanceSource::File(maint),
            ..ResetOptions::default()
        };
        let mut env = Env::new(spec.clone());
        env.reset(&opts).unwrap();
        let mut driver = InProcess { agent: make_agent(kind, &ctx, model.as_ref()).unwrap(), kind, net: net.clone(), forecast: false };
        driver.begin().unwrap();
        let mut ours = Vec::new();
        let mut played = 0;
        loop {
            let obs = env.observation().clone();
            let action = driver.act(&obs, &obs.to_grid2op_json(&net, spec.obs_schema)).unwrap().action;
            let r = env.step(&action);
            played += 1;
            if !action.is_do_nothing() && (!r.done || !r.info.game_over.as_ref().is_some_and(|g| g.is_failure())) {
                ours.push((played, r.obs.topo_vect.clone(), r.obs.line_status.clone()));
            }
            if r.done {
                break;
            }
        }
        let label = format!("{kind} on {scenario} ({steps} steps)");
        assert_eq!(g2op["illegal"], 0, "{label}: {g2op}");
        assert_eq!(played, g2op["steps_played"].as_u64().unwrap() as usize, "{label}: steps played, ours vs Grid2Op");
        assert!(ours.len() >= min_actions, "{label}: the agent acted only {} times", ours.len());
        for ((step, topo, status), t) in ours.iter().zip(theirs) {
            assert_eq!(*step as u64, t[0].as_u64().unwrap(), "{label}: an action at step {step} here, at step {} in Grid2Op", t[0]);
            let t_topo: Vec<i32> = t[1].as_array().unwrap().iter().map(|v| v.as_i64().unwrap() as i32).collect();
            let t_status: Vec<bool> = t[2].as_array().unwrap().iter().map(|v| v.as_bool().unwrap()).collect();
            assert_eq!(topo, &t_topo, "{label} step {step}: topology after the action");
            assert_eq!(status, &t_status, "{label} step {step}: line status after the action");
        }
        assert_eq!(
            ours.len(),
            theirs.len(),
            "{label}: number of actions, ours vs Grid2Op (our last at step {:?}, played {played})",
            ours.last().map(|o| o.0)
        );
        eprintln!("{label}: {played} steps, {} actions, the same in Grid2Op", ours.len());
    }
    srv.shutdown().await.unwrap();
}
