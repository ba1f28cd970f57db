//! The competition agent on crafted states of the sandbox grid: a maintenance that would island
//! a load is seen coming and prepared for, within the lookahead only; a state where doing
//! nothing ends the game is searched even below the hazard threshold; decisions repeat; with
//! `goal_space_splits` the search covers what `greedy` searches.

mod common;

use std::sync::Arc;

use agent::candidates::every_split;
use agent::features::FeatureSpec;
use agent::{Agent, Competition, CompetitionConfig, DecisionKind, GreedyTopology, GridContext, LoadedModel, SmaacAgent, GREEDY_CAP};
use common::*;
use grid::network::TopoElement;
use grid::{simulate, Action, Env, Network, Observation, PowerFlow};

/// A split of some substation whose bus 2 holds exactly one line end (and a load or a
/// generator): when that line goes, bus 2 is an island. Returns (substation, buses, line).
fn fragile_split(net: &Network) -> (usize, Vec<i32>, usize) {
    for s in 0..net.n_sub() {
        let r = net.layout.sub_range(s);
        for buses in agent::candidates::substation_splits(net, s, 64) {
            let on2: Vec<&TopoElement> = r.clone().zip(&buses).filter(|(_, b)| **b == 2).map(|(p, _)| &net.topo_elements[p]).collect();
            let lines: Vec<usize> = on2
                .iter()
                .filter_map(|e| match e {
                    TopoElement::LineOr(l) | TopoElement::LineEx(l) => Some(*l),
                    _ => None,
                })
                .collect();
            if lines.len() == 1 && on2.len() >= 2 {
                return (s, buses, lines[0]);
            }
        }
    }
    panic!("no fragile split on {}", net.name);
}

/// The grid after the fragile split, out of cooldown, with the split's line to go into
/// maintenance in `in_steps` steps.
fn state(in_steps: i32) -> (GridContext, Observation, usize, usize) {
    let spec = spec("l2rpn_case14_sandbox");
    let net = spec.network.clone();
    let (sub, buses, line) = fragile_split(&net);
    let mut env = Env::new(spec.clone());
    env.reset(&grid::ResetOptions::default()).unwrap();
    let r = env.step(&Action::do_nothing().set_sub(&net, sub, &buses));
    assert!(!r.done && !r.info.is_illegal, "the split itself is playable");
    let mut obs = r.obs;
    obs.time_before_cooldown_sub.iter_mut().for_each(|c| *c = 0);
    obs.time_next_maintenance[line] = in_steps;
    obs.duration_next_maintenance[line] = 12;
    (GridContext::of(&spec), obs, sub, line)
}

fn agent(ctx: &GridContext, lookahead: i32) -> Competition {
    preparing_from(ctx, lookahead, None)
}

fn preparing_from(ctx: &GridContext, lookahead: i32, prepare_rho: Option<f64>) -> Competition {
    configured(ctx, lookahead, prepare_rho, None)
}

fn configured(ctx: &GridContext, lookahead: i32, prepare_rho: Option<f64>, overflow_patience: Option<f64>) -> Competition {
    let net: &Arc<Network> = &ctx.network;
    let table = every_split(net, 64);
    let cfg = CompetitionConfig {
        table_size: table.len(),
        maintenance_lookahead: lookahead,
        policy: false,
        recovery_rho: None,
        goal_space_splits: 0,
        min_gain: 0.0,
        safe_rho: None,
        redispatch: false,
        prepare_rho,
        overflow_patience,
    };
    Competition::new(ctx.clone(), FeatureSpec::unnormalised(net), None, table, cfg)
}

fn ends_the_game(ctx: &GridContext, obs: &Observation, action: &Action) -> bool {
    let mut pf = PowerFlow::new(ctx.network.clone());
    simulate(&ctx.network, &ctx.params, obs, action, &mut pf).done
}

#[test]
fn a_maintenance_at_the_next_step_that_islands_a_load_is_searched_below_the_hazard_threshold() {
    let (ctx, obs, sub, _) = state(1);
    assert!(!FeatureSpec::unnormalised(&ctx.network).hazard(&obs), "no hazard now: the search must come from the simulation");
    assert!(ends_the_game(&ctx, &obs, &Action::do_nothing()), "doing nothing islands the load");
    let d = agent(&ctx, 1).act(&obs).unwrap();
    assert_eq!(d.reason.kind, DecisionKind::Greedy, "{:?}", d.reason);
    assert!(!ends_the_game(&ctx, &obs, &d.action), "the chosen action keeps the game going: {:?}", d.reason);
    assert!(
        d.action.set_bus[ctx.network.layout.sub_range(sub)].iter().any(|b| *b != 0),
        "it rearranges the split substation: {:?}",
        d.action
    );
}

#[test]
fn a_maintenance_within_the_lookahead_is_prepared_for_and_one_beyond_it_is_not() {
    let (ctx, obs, _, line) = state(6);
    assert!(!ends_the_game(&ctx, &obs, &Action::do_nothing()), "the line is still in at the next step");
    let mut agent12 = agent(&ctx, 12);
    let d = agent12.act(&obs).unwrap();
    assert_eq!(d.reason.kind, DecisionKind::Prepare, "{:?}", d.reason);
    // the grid it leaves survives the line going
    let mut gone = obs.clone();
    gone.time_next_maintenance[line] = 1;
    assert!(ends_the_game(&ctx, &gone, &Action::do_nothing()));
    assert!(!ends_the_game(&ctx, &gone, &d.action), "{:?}", d.reason);
    assert!(!ends_the_game(&ctx, &obs, &d.action));
    assert_eq!(agent12.searches(), 1);

    let d = agent(&ctx, 5).act(&obs).unwrap();
    assert!(d.action.is_do_nothing(), "6 steps away is beyond a lookahead of 5: {:?}", d.reason);
}

#[test]
fn prepare_rho_leaves_a_mild_overload_ahead_to_the_search_when_it_comes() {
    let spec = spec("l2rpn_case14_sandbox");
    let ctx = GridContext::of(&spec);
    let (net, features) = (&ctx.network, FeatureSpec::unnormalised(&ctx.network));
    let mut pf = PowerFlow::new(net.clone());
    let mut env = Env::new(spec.clone());
    env.reset(&grid::ResetOptions::default()).unwrap();
    for _ in 0..60 {
        let calm = env.step(&Action::do_nothing()).obs;
        for line in 0..net.n_line() {
            let mut obs = calm.clone();
            obs.time_next_maintenance[line] = 6;
            obs.duration_next_maintenance[line] = 12;
            let ahead = agent::maintenance::maintenance_ahead(&obs, 12).unwrap();
            let r = simulate(net, &ctx.params, &ahead, &Action::do_nothing(), &mut pf);
            if features.hazard(&obs) || r.done || !features.hazard(&r.obs) {
                continue; // not a mild overload that the maintenance alone brings
            }
            let rho = r.obs.max_rho();
            let eager = preparing_from(&ctx, 12, None).act(&obs).unwrap();
            if eager.reason.kind != DecisionKind::Prepare {
                continue; // nothing beats doing nothing: no preparation to withhold
            }
            let mut mild = preparing_from(&ctx, 12, Some(rho + 0.01));
            let d = mild.act(&obs).unwrap();
            assert!(d.action.is_do_nothing(), "max rho {rho} ahead is below prepare_rho: {:?}", d.reason);
            assert_eq!(mild.searches(), 0);
            let d = preparing_from(&ctx, 12, Some(rho - 0.01)).act(&obs).unwrap();
            assert_eq!(d, eager, "max rho {rho} ahead reaches prepare_rho: prepared as without it");
            return;
        }
    }
    panic!("no maintenance found that brings a mild overload on the first 60 steps");
}

#[test]
fn overflow_patience_waits_out_a_mild_overload_until_the_last_step_the_rules_allow() {
    let spec = spec("l2rpn_case14_sandbox");
    let ctx = GridContext::of(&spec);
    let mut env = Env::new(spec.clone());
    env.reset(&grid::ResetOptions::default()).unwrap();
    let calm = env.step(&Action::do_nothing()).obs;
    // the most loaded line's limit lowered so that it runs at 102 % and stays so at the next step
    let line = (0..ctx.network.n_line()).max_by(|a, b| calm.rho[*a].total_cmp(&calm.rho[*b])).unwrap();
    let mut obs = calm.clone();
    obs.thermal_limit[line] = obs.flows.a_or[line] / 1.02;
    obs.rho[line] = 1.02;
    obs.timestep_overflow[line] = 1;
    obs.timestep_protection_engaged[line] = 1;
    let allowed = ctx.params.NB_TIMESTEP_OVERFLOW_ALLOWED;
    assert!(allowed >= 2, "the sandbox's rules let an overload last: {allowed}");

    let mut eager = configured(&ctx, 12, None, None);
    let d = eager.act(&obs).unwrap();
    assert_eq!(eager.searches(), 1, "without patience the overload is searched at once: {:?}", d.reason);

    let mut patient = configured(&ctx, 12, None, Some(1.05));
    let d = patient.act(&obs).unwrap();
    assert!(d.action.is_do_nothing(), "a 2 % overload the rules let last is waited out: {:?}", d.reason);
    assert_eq!(patient.searches(), 0);

    // on the last step before the rules trip it, the line is searched for
    let mut last = obs.clone();
    last.timestep_overflow[line] = allowed;
    last.timestep_protection_engaged[line] = allowed;
    let mut patient = configured(&ctx, 12, None, Some(1.05));
    patient.act(&last).unwrap();
    assert_eq!(patient.searches(), 1, "the next step would trip the line");

    // an overload above the patience threshold is searched at once
    let mut strict = configured(&ctx, 12, None, Some(1.01));
    strict.act(&obs).unwrap();
    assert_eq!(strict.searches(), 1, "102 % is above a patience of 101 %");
}

#[test]
fn the_same_state_gets_the_same_decision() {
    let (ctx, obs, _, _) = state(4);
    let (mut a, mut b) = (agent(&ctx, 12), agent(&ctx, 12));
    let (da, db) = (a.act(&obs).unwrap(), b.act(&obs).unwrap());
    assert_eq!(da, db);
    assert_eq!(a.wins(), b.wins());
    assert_eq!(a.wins().iter().sum::<u64>(), 1, "one table entry won the search");
}

/// The sandbox test policy's competition agent with `table[..table_size]` and the goal-space
/// splits (at most `cap` per substation).
fn with_policy(ctx: &GridContext, table_size: usize, cap: usize) -> (Competition, LoadedModel) {
    with_settings(ctx, table_size, cap, 0.0)
}

fn with_settings(ctx: &GridContext, table_size: usize, cap: usize, min_gain: f64) -> (Competition, LoadedModel) {
    let m = LoadedModel::load(&test_model_dir("l2rpn_case14_sandbox"), &ctx.network).unwrap();
    let policy = SmaacAgent::new(ctx, &m.meta, m.policy.clone());
    let table = every_split(&ctx.network, 64);
    let cfg = CompetitionConfig {
        table_size,
        maintenance_lookahead: 12,
        policy: true,
        recovery_rho: None,
        goal_space_splits: cap,
        min_gain,
        safe_rho: None,
        redispatch: false,
        prepare_rho: None,
        overflow_patience: None,
    };
    (Competition::new(ctx.clone(), m.meta.features.clone(), Some(policy), table, cfg), m)
}

#[test]
fn goal_space_splits_are_the_goal_substations_splits_the_searched_table_lacks() {
    let spec = spec("l2rpn_case14_sandbox");
    let ctx = GridContext::of(&spec);
    let net = &ctx.network;
    let (none, m) = with_policy(&ctx, every_split(net, 64).len(), GREEDY_CAP);
    assert!(none.goal_space_candidates().is_empty(), "a table with every split leaves nothing to add");
    let searched = 5;
    let (a, _) = with_policy(&ctx, searched, GREEDY_CAP);
    let table = &every_split(net, 64)[..searched];
    let want: Vec<(usize, Vec<i32>)> = m
        .meta
        .goal
        .subs
        .iter()
        .flat_map(|&s| agent::candidates::substation_splits(net, s, GREEDY_CAP).into_iter().map(move |b| (s, b)))
        .filter(|(s, b)| !table.iter().any(|t| t.sub == *s && &t.buses == b))
        .collect();
    let got: Vec<(usize, Vec<i32>)> = a.goal_space_candidates().iter().map(|e| (e.sub, e.buses.clone())).collect();
    assert!(!got.is_empty());
    assert_eq!(got, want, "greedy's candidates, in its order, less the searched table's");
    let (off, _) = with_policy(&ctx, searched, 0);
    assert!(off.goal_space_candidates().is_empty(), "0 adds nothing");
}

#[test]
fn with_goal_space_splits_and_no_table_a_search_does_at_least_as_well_as_greedy() {
    let spec = spec("l2rpn_case14_sandbox");
    let ctx = GridContext::of(&spec);
    let (mut comp, m) = with_policy(&ctx, 0, GREEDY_CAP);
    let mut greedy = GreedyTopology::new(ctx.clone(), m.meta.goal.mask, GREEDY_CAP, m.meta.features.clone());
    let mut found = 0;
    for i in 0..3 {
        let obs = in_hazard(&spec, i);
        comp.reset();
        let d = comp.act(&obs).unwrap();
        let baseline = greedy.evaluate(&obs, &Action::do_nothing());
        let g = greedy.search(&obs, baseline);
        let rho = |d: &agent::Decision| d.reason.simulated_max_rho.unwrap();
        if d.reason.kind == DecisionKind::GoalStep {
            continue; // the policy's goal, judged by its whole topology: not one-step comparable
        }
        found += 1;
        assert!(rho(&d) <= rho(&g) + 1e-4, "scenario {i}: competition {:?} vs greedy {:?}", d.reason, g.reason);
        if !g.action.is_do_nothing() {
            assert!(!d.action.is_do_nothing(), "scenario {i}: greedy found a better action, so must the search: {:?}", d.reason);
        }
    }
    assert!(found > 0, "every state went to the policy's goal: nothing compared");
}

/// The first state of scenario `i` read as in hazard (every rho above 1, no cooldown): a search
/// runs from it while the simulated flows stay those of a calm grid.
fn in_hazard(spec: &Arc<grid::EnvSpec>, i: usize) -> Observation {
    let mut obs = first_obs(spec, i);
    obs.rho.iter_mut().for_each(|r| *r = r.max(0.0) * 3.0 + 1.0);
    obs.time_before_cooldown_sub.iter_mut().for_each(|c| *c = 0);
    obs
}

#[test]
fn below_the_limits_a_search_plays_only_a_gain_of_min_gain() {
    let spec = spec("l2rpn_case14_sandbox");
    let ctx = GridContext::of(&spec);
    let mut acted = 0;
    for i in 0..3 {
        let obs = in_hazard(&spec, i);
        let (mut any, _) = with_settings(&ctx, 0, GREEDY_CAP, 0.0);
        let d = any.act(&obs).unwrap();
        if d.reason.kind != DecisionKind::Greedy {
            continue; // the policy's goal, or nothing better than doing nothing
        }
        acted += 1;
        let gain = |d: &agent::Decision| d.reason.simulated_max_rho.unwrap();
        let (mut strict, _) = with_settings(&ctx, 0, GREEDY_CAP, 10.0);
        let s = strict.act(&obs).unwrap();
        assert!(s.action.is_do_nothing(), "scenario {i}: a gain of {} rho is below 10", gain(&d));
        assert!(s.reason.note.as_deref().unwrap_or("").contains("gains less than 10"), "{:?}", s.reason);
        let (mut loose, _) = with_settings(&ctx, 0, GREEDY_CAP, 1e-9);
        assert_eq!(loose.act(&obs).unwrap(), d, "scenario {i}: a tiny threshold changes nothing");
    }
    assert!(acted > 0, "no state searched to a topology: nothing checked");
}

#[test]
fn with_the_line_about_to_go_the_game_over_baseline_is_searched_whatever_min_gain() {
    // doing nothing islands a load at the next step: no threshold stops the search
    let (ctx, obs, _, _) = state(1);
    let table = every_split(&ctx.network, 64);
    let cfg = CompetitionConfig {
        table_size: table.len(),
        maintenance_lookahead: 1,
        policy: false,
        recovery_rho: None,
        goal_space_splits: 0,
        min_gain: 10.0,
        safe_rho: None,
        redispatch: false,
        prepare_rho: None,
        overflow_patience: None,
    };
    let d = Competition::new(ctx.clone(), FeatureSpec::unnormalised(&ctx.network), None, table, cfg).act(&obs).unwrap();
    assert_eq!(d.reason.kind, DecisionKind::Greedy, "{:?}", d.reason);
    assert!(!ends_the_game(&ctx, &obs, &d.action));
}

/// The competition agent's recovery (`recovery_rho`): out of trouble, a split substation goes
/// back to bus 1 when its simulated max rho stays below the threshold; with a maintenance
/// within the lookahead the return must stay below the threshold with that line out too,
/// or a substation split to prepare for it would go back at once and be split again.
#[test]
fn recovery_returns_a_split_unless_the_maintenance_ahead_takes_it_over_the_threshold() {
    let spec = spec("l2rpn_case14_sandbox");
    let ctx = GridContext::of(&spec);
    let net = ctx.network.clone();
    let features = FeatureSpec::unnormalised(&net);
    let mut pf = PowerFlow::new(net.clone());
    let sim = |pf: &mut PowerFlow, obs: &Observation, a: &Action| simulate(&net, &ctx.params, obs, a, pf);
    let with = |recovery_rho: f64| {
        let table = every_split(&net, 64);
        let cfg = CompetitionConfig {
            table_size: table.len(),
            maintenance_lookahead: 24,
            policy: false,
            recovery_rho: Some(recovery_rho),
            goal_space_splits: 0,
            min_gain: 0.0,
            safe_rho: None,
            redispatch: false,
            prepare_rho: None,
            overflow_patience: None,
        };
        Competition::new(ctx.clone(), features.clone(), None, table, cfg)
    };
    // a split out of trouble, and a line whose maintenance leaves doing nothing out of trouble
    // but takes the return to bus 1 higher than it is now
    let mut checked = 0;
    for s in (0..net.n_sub()).filter(|&s| net.layout.sub_info[s] >= 4) {
        for buses in agent::candidates::substation_splits(&net, s, 8).into_iter().filter(|b| b.contains(&2)) {
            let mut env = Env::new(spec.clone());
            env.reset(&grid::ResetOptions::default()).unwrap();
            let r = env.step(&Action::do_nothing().set_sub(&net, s, &buses));
            if r.done || r.info.is_illegal || features.hazard(&r.obs) || sim(&mut pf, &r.obs, &Action::do_nothing()).done {
                continue;
            }
            let mut obs = r.obs;
            obs.time_before_cooldown_sub.iter_mut().for_each(|c| *c = 0);
            obs.time_next_maintenance.iter_mut().for_each(|t| *t = -1);
            let back = agent::recovery::back_to_bus_1(&net, &obs).into_iter().next().expect("the split substation");
            let now = sim(&mut pf, &obs, &back);
            if now.done || features.hazard(&now.obs) {
                continue;
            }
            let limit_now = now.obs.max_rho();
            // nothing ahead: the return is played below the threshold, not above it
            let d = with(limit_now + 0.01).act(&obs).unwrap();
            assert_eq!(d.reason.kind, DecisionKind::Recover, "{:?}", d.reason);
            assert_eq!(d.action, back);
            assert_ne!(with(limit_now - 0.01).act(&obs).unwrap().reason.kind, DecisionKind::Recover);
            for l in (0..net.n_line()).filter(|&l| obs.line_status[l]) {
                let mut o = obs.clone();
                o.time_next_maintenance[l] = 10;
                o.duration_next_maintenance[l] = 12;
                let ahead = agent::maintenance::maintenance_ahead(&o, 24).expect("line within the lookahead");
                let nothing = sim(&mut pf, &ahead, &Action::do_nothing());
                let returned = sim(&mut pf, &ahead, &back);
                if nothing.done
                    || features.hazard(&nothing.obs)
                    || returned.done
                    || features.hazard(&returned.obs)
                    || returned.obs.max_rho() < limit_now + 0.02
                {
                    continue;
                }
                let between = (limit_now + returned.obs.max_rho()) / 2.0;
                let d = with(between).act(&o).unwrap();
                assert_ne!(
                    d.reason.kind,
                    DecisionKind::Recover,
                    "line {l} out takes the return to {:.3}, above {between:.3}: {:?}",
                    returned.obs.max_rho(),
                    d.reason
                );
                let d = with(returned.obs.max_rho() + 0.01).act(&o).unwrap();
                assert_eq!(d.reason.kind, DecisionKind::Recover, "below the threshold with line {l} out as well: {:?}", d.reason);
                checked += 1;
            }
        }
        if checked > 0 {
            break;
        }
    }
    assert!(checked > 0, "no split and maintenance found to check the lookahead with");
}

/// The sandbox test policy's competition agent searching the whole table, with `safe_rho`.
fn with_safe_rho(ctx: &GridContext, safe_rho: Option<f64>, lookahead: i32) -> Competition {
    let m = LoadedModel::load(&test_model_dir("l2rpn_case14_sandbox"), &ctx.network).unwrap();
    let policy = SmaacAgent::new(ctx, &m.meta, m.policy.clone());
    let table = every_split(&ctx.network, 64);
    let cfg = CompetitionConfig {
        table_size: table.len(),
        maintenance_lookahead: lookahead,
        policy: true,
        recovery_rho: None,
        goal_space_splits: 0,
        min_gain: 0.0,
        safe_rho,
        redispatch: false,
        prepare_rho: None,
        overflow_patience: None,
    };
    Competition::new(ctx.clone(), m.meta.features.clone(), Some(policy), table, cfg)
}

#[test]
fn while_doing_nothing_is_safe_nothing_is_searched_and_no_goal_is_played() {
    let spec = spec("l2rpn_case14_sandbox");
    let ctx = GridContext::of(&spec);
    let mut searched_without = 0;
    for i in 0..3 {
        // read as in hazard, while the simulated flows are a calm grid's
        let obs = in_hazard(&spec, i);
        let mut pf = PowerFlow::new(ctx.network.clone());
        let nothing = simulate(&ctx.network, &ctx.params, &obs, &Action::do_nothing(), &mut pf);
        assert!(!nothing.done && nothing.obs.max_rho() < 1.0, "scenario {i}: doing nothing is safe");
        let mut safe = with_safe_rho(&ctx, Some(1.0), 12);
        let d = safe.act(&obs).unwrap();
        assert!(d.action.is_do_nothing(), "scenario {i}: {:?}", d.reason);
        assert_eq!(safe.searches(), 0);
        let mut plain = with_safe_rho(&ctx, None, 12);
        let d = plain.act(&obs).unwrap();
        searched_without += plain.searches();
        assert!(
            plain.searches() == 1 || d.reason.kind == DecisionKind::GoalStep,
            "scenario {i}: at hazard the agent searches or plays the goal: {:?}",
            d.reason
        );
    }
    assert!(searched_without > 0, "without safe_rho no state was searched: nothing compared");
}

#[test]
fn with_safe_rho_trouble_ahead_is_still_searched_and_prepared_for() {
    // doing nothing islands a load at the next step: not safe
    let (ctx, obs, _, _) = state(1);
    let d = with_safe_rho(&ctx, Some(1.0), 12).act(&obs).unwrap();
    assert_eq!(d.reason.kind, DecisionKind::Greedy, "{:?}", d.reason);
    assert!(!ends_the_game(&ctx, &obs, &d.action));
    // the line goes in 6 steps: the next step is safe, the lookahead is not
    let (ctx, obs, _, _) = state(6);
    let d = with_safe_rho(&ctx, Some(1.0), 12).act(&obs).unwrap();
    assert_eq!(d.reason.kind, DecisionKind::Prepare, "{:?}", d.reason);
    let d = with_safe_rho(&ctx, Some(1.0), 5).act(&obs).unwrap();
    assert!(d.action.is_do_nothing(), "beyond the lookahead the grid is safe: {:?}", d.reason);
}

#[test]
fn while_doing_nothing_is_safe_a_line_out_goes_back_at_once() {
    let spec = spec("l2rpn_case14_sandbox");
    let ctx = GridContext::of(&spec);
    let net = ctx.network.clone();
    let mut checked = 0;
    for l in 0..net.n_line() {
        let mut env = Env::new(spec.clone());
        env.reset(&grid::ResetOptions::default()).unwrap();
        let r = env.step(&Action::do_nothing().set_line(&net, l, -1));
        if r.done || r.info.is_illegal {
            continue;
        }
        let mut obs = r.obs;
        obs.time_before_cooldown_line.iter_mut().for_each(|c| *c = 0);
        let mut pf = PowerFlow::new(net.clone());
        let nothing = simulate(&net, &ctx.params, &obs, &Action::do_nothing(), &mut pf);
        let back = simulate(&net, &ctx.params, &obs, &agent::reconnection::reconnect_line(&net, l, &vec![1; net.dim_topo()]), &mut pf);
        if nothing.done || nothing.obs.max_rho() >= 1.0 || back.done || back.obs.max_rho() >= 0.9 {
            continue;
        }
        let d = with_safe_rho(&ctx, Some(1.0), 12).act(&obs).unwrap();
        assert_eq!(d.reason.kind, DecisionKind::Reconnect, "line {l}: {:?}", d.reason);
        assert!(
            !d.action.set_bus.is_empty()
                && net.layout.line_ends(l).0 < d.action.set_bus.len()
                && d.action.set_bus[net.layout.line_ends(l).0] > 0,
            "line {l} is the one put back: {:?}",
            d.action
        );
        checked += 1;
    }
    assert!(checked > 0, "no line could be taken out and put back safely");
}

#[test]
fn redispatch_moves_go_by_ramps_and_release_takes_targets_back_towards_zero() {
    let spec = spec("l2rpn_wcci_2020");
    let net = spec.network.clone();
    let mut obs = first_obs(&spec, 0);
    let moves = agent::competition::redispatch_moves(&net, &obs);
    let dispatchable: Vec<usize> = (0..net.n_gen()).filter(|&g| net.gens[g].redispatchable()).collect();
    assert!(!moves.is_empty() && moves.len() <= 2 * dispatchable.len());
    for a in &moves {
        let moved: Vec<usize> = (0..net.n_gen()).filter(|&g| a.redispatch[g] != 0.0).collect();
        assert_eq!(moved.len(), 1, "one generator per move");
        let g = moved[0];
        let gen = &net.gens[g];
        assert!(gen.redispatchable());
        let mw = a.redispatch[g];
        assert!(mw <= gen.max_ramp_up + 1e-9 && -mw <= gen.max_ramp_down + 1e-9, "within the ramp: {mw}");
        assert!(obs.gen_p_target[g] + mw <= gen.pmax + 1e-9 && obs.gen_p_target[g] + mw >= gen.pmin - 1e-9, "within the limits");
    }
    assert_eq!(agent::competition::release_redispatch(&net, &obs), None, "nothing redispatched, nothing to release");
    let g = dispatchable[0];
    let ramp = net.gens[g].max_ramp_down;
    obs.target_dispatch[g] = 3.0 * ramp;
    let a = agent::competition::release_redispatch(&net, &obs).expect("a target to release");
    assert!((a.redispatch[g] + ramp).abs() < 1e-9, "one ramp back: {}", a.redispatch[g]);
    obs.target_dispatch[g] = -0.5 * ramp;
    let a = agent::competition::release_redispatch(&net, &obs).unwrap();
    assert!((a.redispatch[g] - 0.5 * ramp).abs() < 1e-9, "the rest of the way to zero");
}
