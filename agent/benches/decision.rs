//! One SMAAC decision on WCCI 2020, in process: features of the observation, the ONNX goal
//! head, goal → CAPA plan → the first bus assignment. Uses models/l2rpn_wcci_2020 when it is
//! there (else the test policy of agent/tests/fixtures, same contract and sizes' grid) or the
//! folder in GRIDAGENT_BENCH_MODEL.
//!
//! `cargo bench -p agent --bench decision` (needs ONNX Runtime: ORT_DYLIB_PATH or .venv).
//! After criterion's groups it prints p50 / p99 of 2000 timed decisions.
//!
//! The competition agent (models/l2rpn_wcci_2020, with its `actions.json`): criterion times its
//! searching decisions, from states of a whole-year WCCI validation scenario where it searched
//! (hazard, trouble at the next step, or a maintenance to prepare for); then it prints p50 /
//! p99 / max of every decision of that episode and of its searching ones.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use agent::{Agent, GreedyTopology, GridContext, LoadedModel, SmaacAgent, GREEDY_CAP};
use criterion::{criterion_group, criterion_main, Criterion};
use grid::{Env, EnvSpec, ResetOptions, Scenario};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn model_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("GRIDAGENT_BENCH_MODEL") {
        return PathBuf::from(d);
    }
    let trained = root().join("models/l2rpn_wcci_2020");
    if trained.join("model.json").exists() {
        trained
    } else {
        root().join("agent/tests/fixtures/test_policy_l2rpn_wcci_2020")
    }
}

/// Observations of a do-nothing run of the first WCCI scenario.
fn observations(spec: &Arc<EnvSpec>, n: usize) -> Vec<grid::Observation> {
    let mut env = Env::new(spec.clone());
    let mut out = vec![env.reset(&ResetOptions { scenario: Scenario::Index(0), ..ResetOptions::default() }).unwrap().clone()];
    while out.len() < n {
        let r = env.step(&grid::Action::do_nothing());
        if r.done {
            break;
        }
        out.push(r.obs);
    }
    out
}

fn bench(c: &mut Criterion) {
    let spec = Arc::new(EnvSpec::from_dir(root().join("data/l2rpn_wcci_2020")).unwrap());
    let dir = model_dir();
    let model = LoadedModel::load(&dir, &spec.network).unwrap();
    eprintln!("decision bench: model {}", dir.display());
    let obs = observations(&spec, 200);
    let mut agent = SmaacAgent::new(&GridContext::of(&spec), &model.meta, model.policy.clone());

    let mut g = c.benchmark_group("smaac_wcci");
    // A fresh episode always asks the policy for a goal: features + ONNX + plan + CAPA.
    g.bench_function("decision_with_policy", |b| {
        b.iter(|| {
            agent.reset();
            agent.act(&obs[0]).unwrap()
        })
    });
    let input = agent.core().peek_input(&obs[0]);
    g.bench_function("policy_only", |b| b.iter(|| model.policy.goal(&input).unwrap()));
    g.bench_function("features_only", |b| b.iter(|| agent.core().peek_input(&obs[0])));
    // One ONNX Runtime call for several observations (the server's batching queue): the
    // inputs of the first steps, as concurrent episodes would send them.
    let inputs: Vec<_> = obs.iter().take(16).map(|o| agent.core().peek_input(o)).collect();
    for n in [1usize, 4, 16] {
        let batch: Vec<&agent::features::PolicyInput> = inputs.iter().cycle().take(n).collect();
        g.throughput(criterion::Throughput::Elements(n as u64));
        g.bench_function(format!("policy_batch_{n}"), |b| b.iter(|| model.policy.goals(&batch).unwrap()));
    }
    g.throughput(criterion::Throughput::Elements(1));
    // The steady state of an episode: most steps carry on without a policy call.
    let mut i = 0;
    agent.reset();
    g.bench_function("episode_step", |b| {
        b.iter(|| {
            i = (i + 1) % obs.len();
            if i == 0 {
                agent.reset();
            }
            agent.act(&obs[i]).unwrap()
        })
    });
    let ctx = agent::GridContext::of(&spec);
    let mut greedy = GreedyTopology::new(ctx, model.meta.goal.mask, GREEDY_CAP, model.meta.features.clone());
    g.sample_size(10);
    g.bench_function("greedy_search_decision", |b| b.iter(|| greedy.search(&obs[0], agent::ranking::Outcome::REFUSED)));
    g.finish();

    // Tail latency of the full decision (criterion reports means and their spread).
    let mut times: Vec<f64> = (0..2000)
        .map(|k| {
            agent.reset();
            let t = Instant::now();
            agent.act(&obs[k % obs.len()]).unwrap();
            t.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    times.sort_by(f64::total_cmp);
    let q = |p: f64| times[((times.len() - 1) as f64 * p).round() as usize];
    println!(
        "smaac_wcci/decision_with_policy over {} decisions: p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
        times.len(),
        q(0.5),
        q(0.99),
        q(1.0)
    );
}

/// A validation scenario of the whole-year WCCI set where the competition agent acts most.
const SEARCH_SCENARIO: &str = "Scenario_2012-10-22_s3080";

fn bench_competition(c: &mut Criterion) {
    // the WCCI model (policy + action table) on the whole-year set
    let dir = root().join("models/l2rpn_wcci_2020");
    let year = root().join("data/l2rpn_wcci_2020_year");
    if !dir.join("actions.json").exists() || !year.is_dir() {
        eprintln!("competition bench skipped: no {} or no {}", dir.join("actions.json").display(), year.display());
        return;
    }
    let spec = Arc::new(EnvSpec::from_dir(&year).unwrap());
    let net = spec.network.clone();
    let model = LoadedModel::load(&dir, &net).unwrap();
    let ctx = GridContext::of(&spec);
    let mut agent = agent::make_agent(agent::AgentKind::Competition, &ctx, Some(&model)).unwrap();
    // one whole episode, every decision timed, as a served agent sees the observations
    let mut env = Env::new(spec.clone());
    env.reset(&ResetOptions { scenario: Scenario::Name(SEARCH_SCENARIO.into()), seed: 121, ..ResetOptions::default() }).unwrap();
    agent.reset();
    let (mut all, mut searching, mut states) = (Vec::new(), Vec::new(), Vec::new());
    loop {
        let seen = grid::Observation::from_grid2op_json(&net, &env.observation().to_grid2op_json(&net, spec.obs_schema)).unwrap();
        let t = Instant::now();
        let d = agent.act(&seen).unwrap();
        let us = t.elapsed().as_secs_f64() * 1e6;
        all.push(us);
        if d.reason.note.as_deref().is_some_and(|n| n.contains("candidates")) {
            searching.push(us);
            states.push(seen);
        }
        if env.step(&d.action).done {
            break;
        }
    }
    let mut g = c.benchmark_group("competition_wcci");
    g.sample_size(20);
    let mut k = 0;
    g.bench_function("searching_decision", |b| {
        b.iter(|| {
            k = (k + 1) % states.len();
            agent.reset();
            agent.act(&states[k]).unwrap()
        })
    });
    g.finish();
    let report = |name: &str, v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        println!(
            "competition_wcci/{name} over {} decisions ({SEARCH_SCENARIO}, {} steps): p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
            v.len(),
            env.steps_played(),
            q(0.5),
            q(0.99),
            q(1.0)
        );
    };
    report("every_decision", &mut all);
    report("searching_decisions", &mut searching);
}

criterion_group!(benches, bench, bench_competition);
criterion_main!(benches);
