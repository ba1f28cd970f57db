//! A seed here is Grid2Op's seed: for a whole scenario, `ResetOptions { seed: k }` draws the
//! random maintenance `env.set_id(scenario); env.reset(seed=k)` draws in real Grid2Op 1.12.6
//! (numpy's legacy MT19937 stream and its draws, grid::numpy_random), and do-nothing then lives
//! (and a reconnecting agent) as long. Fixture: tools/reference/seeds.py.

mod common;

use std::sync::Arc;

use common::*;
use grid::{Action, Env, EnvSpec, ResetOptions, Scenario};

#[test]
fn seeds_draw_grid2ops_maintenance_and_do_nothing_lives_as_long() {
    let fx = fixture("seeds.json.bz2");
    let mut summary = Vec::new();
    for ep in fx["episodes"].as_array().unwrap() {
        let (name, scenario, seed) = (ep["env"].as_str().unwrap(), ep["scenario"].as_str().unwrap(), ep["seed"].as_u64().unwrap());
        let label = format!("{name} {scenario} seed {seed}");
        let spec = Arc::new(EnvSpec::from_dir(env_dir(name)).unwrap());
        let mut env = Env::new(spec.clone());
        env.reset(&ResetOptions { scenario: Scenario::Name(scenario.into()), seed, ..ResetOptions::default() }).unwrap();
        let chronic = env.chronic().unwrap().clone();
        let net = env.network().clone();
        let expected = ep["maintenance"].as_object().unwrap();
        for (l, line) in net.lines.iter().map(|x| &x.name).enumerate() {
            let runs: Vec<[usize; 2]> = {
                let mut out = Vec::new();
                let mut start = None;
                for r in 0..chronic.n_rows {
                    let on = chronic.maintenance_row(r)[l];
                    match (on, start) {
                        (true, None) => start = Some(r),
                        (false, Some(s)) => {
                            out.push([s, r]);
                            start = None;
                        }
                        _ => {}
                    }
                }
                if let Some(s) = start {
                    out.push([s, chronic.n_rows]);
                }
                out
            };
            let want: Vec<[usize; 2]> = expected
                .get(line.as_str())
                .map(|v| v.as_array().unwrap().iter().map(|r| [r[0].as_u64().unwrap() as usize, r[1].as_u64().unwrap() as usize]).collect())
                .unwrap_or_default();
            assert_eq!(runs, want, "{label}: maintenance of line {line}");
        }
        if let Some(steps) = ep["do_nothing_steps"].as_u64() {
            let played = play_out(&mut env, false);
            assert_eq!(played, steps as usize, "{label}: do-nothing steps");
            env.reset(&ResetOptions { scenario: Scenario::Name(scenario.into()), seed, ..ResetOptions::default() }).unwrap();
            let reconnecting = play_out(&mut env, true);
            assert_eq!(reconnecting, ep["reconnect_steps"].as_u64().unwrap() as usize, "{label}: reconnecting agent's steps");
            summary.push(format!("seed {seed}: {played} / {reconnecting}"));
        }
    }
    eprintln!("do-nothing / reconnecting agent on l2rpn_wcci_2020 Scenario_april_000 as in Grid2Op: {summary:?}");
}

/// Play to the end: do-nothing, or the first line out, out of cooldown and not in maintenance,
/// reconnected (what tools/reference/seeds.py plays in Grid2Op).
fn play_out(env: &mut Env, reconnect: bool) -> usize {
    let net = env.network().clone();
    let mut played = 0;
    loop {
        let action = if reconnect { reconnecting_action(&net, env.observation()) } else { Action::do_nothing() };
        played += 1;
        if env.step(&action).done {
            return played;
        }
    }
}

/// How far our L2RPN 2020 score may be from Grid2Op's (points out of 100). The costs and sums
/// follow Grid2Op's float32 (grid::numpy_sum): the scores come out equal; with float64
/// sums they were 1.4e-6 apart on seed 0's reconnect agent.
const SCORE_TOL: f64 = 1e-6;

/// `--seed k` is `ScoreL2RPN2020(env_seeds=[k])`: Grid2Op's own score of do-nothing and of its
/// RecoPowerlineAgent on Scenario_april_000, with the maintenance each seed draws (no frozen
/// file), equals ours (the same steps; the score within `SCORE_TOL`). Fixture:
/// tools/reference/score_seeds.py.
#[test]
fn the_l2rpn_2020_score_of_a_seed_is_grid2ops() {
    use grid::score::{play, reconnect_reference_action, ScoreReference};
    let fx = fixture("score_seeds.json.bz2");
    let spec = Arc::new(EnvSpec::from_dir(env_dir("l2rpn_wcci_2020")).unwrap());
    let mut env = Env::new(spec.clone());
    let mut worst = 0.0f64;
    for run in fx["runs"].as_array().unwrap() {
        let seed = run["seed"].as_u64().unwrap();
        let opts = ResetOptions { scenario: Scenario::Name(fx["scenario"].as_str().unwrap().into()), seed, ..ResetOptions::default() };
        let reference = ScoreReference::compute(&spec, &opts).unwrap();
        assert_eq!(reference.total_steps, run["total_steps"].as_u64().unwrap() as usize, "seed {seed}: steps of the scenario");
        for (agent, ours) in [
            ("do_nothing", play(&mut env, &opts, |_| Action::do_nothing()).unwrap()),
            ("reconnect", play(&mut env, &opts, reconnect_reference_action).unwrap()),
        ] {
            let theirs = &run[agent];
            assert_eq!(ours.steps_played, theirs["steps_played"].as_u64().unwrap() as usize, "seed {seed} {agent}: steps played");
            let (s, want) = (reference.score(&ours), theirs["score"].as_f64().unwrap());
            assert!((s - want).abs() <= SCORE_TOL, "seed {seed} {agent}: score {s} vs Grid2Op {want}");
            worst = worst.max((s - want).abs());
        }
    }
    eprintln!("scores within {worst:.1e} of Grid2Op's ScoreL2RPN2020");
}
