//! The opponent an env's `config.py` declares, draw for draw as Grid2Op 1.12.6 plays it: on
//! l2rpn_neurips_2020_track1 (WeightedRandomOpponent) every scenario with seeds 0-9, played by
//! do-nothing and by a reconnecting agent, with and without overflow disconnections: the steps
//! played, every attacked step (line, remaining duration) and every refused action are
//! Grid2Op's. Fixture: tools/reference/opponent.py.

mod common;

use std::sync::Arc;

use common::*;
use grid::opponent::{Attack, OpponentKind};
use grid::{Action, Env, EnvSpec, ResetOptions, Scenario};

#[test]
fn track1_attacks_and_episode_lengths_equal_grid2ops() {
    let fx = fixture("opponent.json.bz2");
    let base = EnvSpec::from_dir(env_dir("l2rpn_neurips_2020_track1")).unwrap();
    let opp = base.opponent.clone().expect("track1 declares an opponent");
    assert!(matches!(opp.kind, OpponentKind::WeightedRandom { attack_period: 288, .. }));
    assert_eq!((opp.attack_duration, opp.attack_cooldown, opp.init_budget, opp.budget_per_ts), (48, 288, 144.0, 0.16667));
    let names: Vec<&str> = opp.lines.iter().map(|&l| base.network.lines[l].name.as_str()).collect();
    assert_eq!(names[..2], ["62_58_180", "62_63_160"]);
    let mut checked = 0;
    for ep in fx["episodes"].as_array().unwrap() {
        let (scenario, seed, agent) = (ep["scenario"].as_str().unwrap(), ep["seed"].as_u64().unwrap(), ep["agent"].as_str().unwrap());
        let no_overflow = ep["no_overflow_disconnection"].as_bool().unwrap();
        let label = format!("{scenario} seed {seed} {agent}{}", if no_overflow { " (no overflow disconnection)" } else { "" });
        let mut spec = base.clone();
        spec.params.NO_OVERFLOW_DISCONNECTION = no_overflow;
        let net = spec.network.clone();
        let mut env = Env::new(Arc::new(spec));
        let mut obs = env.reset(&ResetOptions { scenario: Scenario::Name(scenario.into()), seed, ..ResetOptions::default() }).unwrap().clone();
        let (mut steps, mut attacks, mut refused) = (0usize, Vec::new(), Vec::new());
        loop {
            let action = if agent == "reconnect" { reconnecting_action(&net, &obs) } else { Action::do_nothing() };
            let r = env.step(&action);
            steps += 1;
            if let Some(Attack { line, remaining }) = r.info.attack {
                attacks.push([steps, line, remaining as usize]);
                if r.info.game_over.is_none() {
                    assert!(!r.obs.line_status[line], "{label}: step {steps}: the attacked line is out");
                    // at least the attack's remaining steps (a maintenance or a trip may hold it longer)
                    assert!(r.obs.time_before_cooldown_line[line] >= remaining - 1, "{label}: step {steps}: cooldown of the attacked line");
                }
            }
            if r.info.refused() {
                refused.push(steps);
            }
            obs = r.obs;
            if r.done {
                break;
            }
        }
        let want = |k: &str| ep[k].as_array().unwrap().clone();
        let want_attacks: Vec<[usize; 3]> = want("attacks").iter().map(|a| { let v = usizes(a); [v[0], v[1], v[2]] }).collect();
        assert_eq!(attacks, want_attacks, "{label}: attacked steps [step, line, remaining]");
        assert_eq!(refused, usizes(&ep["refused"]), "{label}: refused actions");
        assert_eq!(steps, ep["steps"].as_u64().unwrap() as usize, "{label}: steps played");
        checked += 1;
    }
    assert_eq!(checked, 80);
}

/// `simulate` has no opponent (Grid2Op's observation env disables it), and an env without an
/// opponent in its config has none.
#[test]
fn simulate_sees_no_attack_and_other_envs_have_no_opponent() {
    let spec = Arc::new(EnvSpec::from_dir(env_dir("l2rpn_neurips_2020_track1")).unwrap());
    let mut env = Env::new(spec);
    env.reset(&ResetOptions::default()).unwrap();
    for _ in 0..30 {
        assert!(env.simulate(&Action::do_nothing()).info.attack.is_none());
        env.step(&Action::do_nothing());
    }
    for name in ["rte_case5_example", "l2rpn_case14_sandbox", "l2rpn_wcci_2020"] {
        assert!(EnvSpec::from_dir(env_dir(name)).unwrap().opponent.is_none(), "{name}");
    }
}
