//! The opponent an env's `config.py` declares, draw for draw as Grid2Op 1.12.6 plays it: on
//! l2rpn_neurips_2020_track1 (WeightedRandomOpponent) every scenario with seeds 0-9, played by
//! do-nothing and by a reconnecting agent, with and without overflow disconnections: the steps
//! played, every attacked step (line, remaining duration) and every refused action are
//! Grid2Op's. Fixture: tools/reference/opponent.py. And l2rpn_idf_2023's multi-area opponent
//! (GeometricOpponentMultiArea: one geometric opponent per area, attacking together) and its
//! per-area rules (RulesByArea), fixture tools/reference/opponent_multi_area.py.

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
        let mut obs =
            env.reset(&ResetOptions { scenario: Scenario::Name(scenario.into()), seed, ..ResetOptions::default() }).unwrap().clone();
        let (mut steps, mut attacks, mut refused) = (0usize, Vec::new(), Vec::new());
        loop {
            let action = if agent == "reconnect" { reconnecting_action(&net, &obs) } else { Action::do_nothing() };
            let r = env.step(&action);
            steps += 1;
            if let Some(Attack { lines, remaining }) = r.info.attack.clone() {
                assert_eq!(lines.len(), 1, "{label}: step {steps}: one line per attack");
                let line = lines[0];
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
        let want_attacks: Vec<[usize; 3]> = want("attacks")
            .iter()
            .map(|a| {
                let v = usizes(a);
                [v[0], v[1], v[2]]
            })
            .collect();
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

/// l2rpn_idf_2023: every scenario of the wheel's folder, seeds 0-5, do-nothing, with and
/// without overflow disconnections: the same steps played and, on every attacked step, the same
/// lines (one per area at most) and duration as Grid2Op's `GeometricOpponentMultiArea`.
#[test]
fn idf_2023_multi_area_attacks_equal_grid2ops() {
    let fx = fixture("opponent_multi_area.json.bz2");
    let base = EnvSpec::from_dir(wheel_data().join("l2rpn_idf_2023")).unwrap();
    let opp = base.opponent.clone().expect("idf_2023 declares an opponent");
    let OpponentKind::GeometricMultiArea { areas, .. } = &opp.kind else { panic!("{:?}", opp.kind) };
    assert_eq!(areas.iter().map(Vec::len).collect::<Vec<_>>(), [6, 10, 6]);
    assert_eq!(base.params.rules_by_area.as_ref().map(Vec::len), Some(3));
    let (mut checked, mut attacked, mut ties) = (0, 0, Vec::new());
    for ep in fx["episodes"].as_array().unwrap() {
        let (scenario, seed) = (ep["scenario"].as_str().unwrap(), ep["seed"].as_u64().unwrap());
        let no_overflow = ep["no_overflow_disconnection"].as_bool().unwrap();
        let label = format!("{scenario} seed {seed}{}", if no_overflow { " (no overflow disconnection)" } else { "" });
        let mut spec = base.clone();
        spec.params.NO_OVERFLOW_DISCONNECTION = no_overflow;
        let mut env = Env::new(Arc::new(spec));
        env.reset(&ResetOptions { scenario: Scenario::Name(scenario.into()), seed, ..ResetOptions::default() }).unwrap();
        let want: Vec<serde_json::Value> = ep["attacks"].as_array().unwrap().clone();
        let (mut steps, mut k, mut tie) = (0usize, 0usize, None);
        let mut prev_rho = env.observation().rho.clone();
        loop {
            let r = env.step(&Action::do_nothing());
            steps += 1;
            if let Some(a) = r.info.attack.as_ref().filter(|_| tie.is_none()) {
                let mut lines = a.lines.clone();
                lines.sort_unstable();
                let got = serde_json::json!([steps, lines, a.remaining]);
                let expected = want.get(k).unwrap_or_else(|| panic!("{label}: step {steps}: attack {got} Grid2Op does not make"));
                if &got != expected {
                    // numpy's argsort (the rank in rho) breaks ties in its own order: two lines in
                    // series carry the same current, so the same float32 rho; accepted there only,
                    // and the episode is not compared after it
                    let theirs = usizes(&expected[1]);
                    assert_eq!(
                        (expected[0].as_u64(), expected[2].as_i64()),
                        (Some(steps as u64), Some(a.remaining as i64)),
                        "{label}: attacked step {got} vs Grid2Op {expected}"
                    );
                    let tied = lines.iter().zip(&theirs).all(|(&x, &y)| x == y || (prev_rho[x] as f32) == (prev_rho[y] as f32));
                    assert!(tied, "{label}: attacked step {got} vs Grid2Op {expected}");
                    tie = Some(steps);
                }
                k += 1;
                if r.info.game_over.is_none() {
                    assert!(a.lines.iter().all(|&l| !r.obs.line_status[l]), "{label}: step {steps}: the attacked lines are out");
                }
            }
            prev_rho = r.obs.rho.clone();
            if r.done {
                break;
            }
        }
        match tie {
            Some(t) => {
                ties.push(format!("{label} at step {t}"));
            }
            None => {
                assert_eq!(k, want.len(), "{label}: attacked steps");
                assert_eq!(steps, ep["steps"].as_u64().unwrap() as usize, "{label}: steps played");
            }
        }
        let attacks = &want[..k];
        attacked += attacks.len();
        checked += 1;
    }
    assert!(checked >= 12 && attacked > 100 && ties.len() <= 2, "{checked} episodes, {attacked} attacked steps, ties {ties:?}");
    eprintln!("{checked} episodes, {attacked} attacked steps as in Grid2Op; a rho tie broken otherwise: {ties:?}");
}

/// RulesByArea: two substations (or lines) of different areas in one action are legal, two of
/// one area are not, as in Grid2Op.
#[test]
fn idf_2023_rules_count_per_area() {
    let fx = fixture("opponent_multi_area.json.bz2");
    let spec = Arc::new(EnvSpec::from_dir(wheel_data().join("l2rpn_idf_2023")).unwrap());
    let net = spec.network.clone();
    let mut env = Env::new(spec);
    env.reset(&ResetOptions { scenario: Scenario::Index(0), seed: 0, ..ResetOptions::default() }).unwrap();
    let mut acted = 0;
    for s in fx["rules"].as_array().unwrap() {
        let act = Action::from_grid2op_dict(&net, &s["action"]).unwrap();
        let r = env.step(&act);
        assert_eq!(r.info.is_illegal, s["is_illegal"].as_bool().unwrap(), "step {}: {} ({:?})", s["step"], s["action"], r.info.reason);
        assert_eq!(r.done, s["done"].as_bool().unwrap());
        acted += !act.is_do_nothing() as usize;
        if r.done {
            break;
        }
    }
    assert_eq!(acted, 4);
}
