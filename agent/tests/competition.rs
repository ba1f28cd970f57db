//! The competition agent on crafted states of the sandbox grid: a maintenance that would island
//! a load is seen coming and prepared for, within the lookahead only; a state where doing
//! nothing ends the game is searched even below the hazard threshold; decisions repeat.

mod common;

use std::sync::Arc;

use agent::competition::every_split;
use agent::features::FeatureSpec;
use agent::{Agent, Competition, CompetitionConfig, DecisionKind, GridContext};
use grid::network::TopoElement;
use grid::{simulate, Action, Env, Network, Observation, PowerFlow};
use common::*;

/// A split of some substation whose bus 2 holds exactly one line end (and a load or a
/// generator): when that line goes, bus 2 is an island. Returns (substation, buses, line).
fn fragile_split(net: &Network) -> (usize, Vec<i32>, usize) {
    for s in 0..net.n_sub() {
        let r = net.layout.sub_range(s);
        for buses in agent::baselines::substation_splits(net, s, 64) {
            let on2: Vec<&TopoElement> = r.clone().zip(&buses).filter(|(_, b)| **b == 2).map(|(p, _)| &net.topo_elements[p]).collect();
            let lines: Vec<usize> = on2.iter().filter_map(|e| match e { TopoElement::LineOr(l) | TopoElement::LineEx(l) => Some(*l), _ => None }).collect();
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
    let net: &Arc<Network> = &ctx.network;
    let table = every_split(net, 64);
    let cfg = CompetitionConfig { table_size: table.len(), maintenance_lookahead: lookahead, policy: false, recovery_rho: None };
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
    assert!(d.action.set_bus[ctx.network.layout.sub_range(sub)].iter().any(|b| *b != 0), "it rearranges the split substation: {:?}", d.action);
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
fn the_same_state_gets_the_same_decision() {
    let (ctx, obs, _, _) = state(4);
    let (mut a, mut b) = (agent(&ctx, 12), agent(&ctx, 12));
    let (da, db) = (a.act(&obs).unwrap(), b.act(&obs).unwrap());
    assert_eq!(da, db);
    assert_eq!(a.wins(), b.wins());
    assert_eq!(a.wins().iter().sum::<u64>(), 1, "one table entry won the search");
}
