//! SMAAC's rules on crafted observations: hazard thresholds, goal → topology, mask, CAPA's
//! order, isolation guard and cooldown abandonment, reconnection eligibility.

mod common;

use std::sync::Arc;

use agent::features::{adjacency, topology_input, FeatureSpec, History};
use agent::goal::{capa, isolation_guard, sub_action, GoalSpace, SubTarget};
use agent::maintenance::maintenance_ahead;
use agent::model::{Reconnection, RecoveryCheck};
use agent::smaac::{Observed, SmaacCore};
use agent::{CheapestChange, DecisionKind, GridContext, ModelMeta};
use common::*;

fn meta(net: &grid::Network, mask: usize) -> ModelMeta {
    ModelMeta::smaac_defaults(net, FeatureSpec::unnormalised(net), mask)
}

#[test]
fn hazard_thresholds() {
    let spec = spec("l2rpn_wcci_2020");
    let f = FeatureSpec::unnormalised(&spec.network);
    let mut obs = first_obs(&spec, 0);
    obs.rho.iter_mut().for_each(|r| *r = 0.5);
    assert!(!f.hazard(&obs));
    // a big line (>= 400 A) at 0.89: safe; at 0.9: hazard
    let big = (0..obs.rho.len()).find(|&l| obs.thermal_limit[l] >= 400.0).unwrap();
    obs.rho[big] = 0.89;
    assert!(!f.hazard(&obs));
    obs.rho[big] = 0.9;
    assert!(f.hazard(&obs));
    // a small line (< 400 A) is in danger from 0.85
    obs.rho[big] = 0.5;
    let small = (0..obs.rho.len()).find(|&l| obs.thermal_limit[l] < 400.0).unwrap();
    obs.rho[small] = 0.84;
    assert!(!f.hazard(&obs));
    obs.rho[small] = 0.85;
    assert!(f.hazard(&obs));
    assert!(f.line_in_danger(&obs, small) && !f.line_in_danger(&obs, big));
}

#[test]
fn mask_selects_substations_and_goal_dimension() {
    let spec = spec("l2rpn_wcci_2020");
    let g = GoalSpace::new(&spec.network, 5, 19, 0.1);
    assert_eq!(g.subs.len(), 11);
    assert_eq!(g.dim, 79);
    assert_eq!(g.subs, vec![1, 4, 7, 9, 16, 21, 23, 26, 29, 33, 35]);
    for (&s, &off) in g.subs.iter().zip(&g.offsets) {
        assert!(spec.network.layout.sub_info[s] > 5);
        let _ = off;
    }
    let g2 = GoalSpace::new(&spec.network, 2, 19, 0.1);
    assert_eq!((g2.subs.len(), g2.dim), (35, 140));
}

#[test]
fn goal_to_topology_keeps_the_first_element_on_bus_one() {
    let spec = spec("l2rpn_case14_sandbox");
    let net = &spec.network;
    let g = GoalSpace::new(net, 4, 19, 0.1);
    let mut goal = vec![-1.0f32; g.dim];
    // first controllable substation: its second and fourth elements above the threshold
    goal[g.offsets[0]] = 0.5;
    goal[g.offsets[0] + 2] = 0.11;
    goal[g.offsets[0] + 1] = 0.1; // not above
    let t = g.targets(net, &goal);
    assert_eq!(t[0].buses[..3], [2, 1, 2]);
    assert!(t[1..].iter().all(|t| t.buses.iter().all(|b| *b == 1)));
    let obs = first_obs(&spec, 0);
    let plan = g.plan(net, &goal, &obs.topo_vect);
    assert_eq!(plan.len(), 1);
    assert_eq!(plan[0].sub, g.subs[0]);
    let act = sub_action(net, &obs, &plan[0]);
    let r = net.layout.sub_range(g.subs[0]);
    assert_eq!(act.set_bus[r.start], 1);
    assert_eq!(&act.set_bus[r.start + 1..r.start + 4], &[2, 1, 2]);
}

#[test]
fn isolation_guard_resets_a_target_that_strands_a_load() {
    let spec = spec("l2rpn_case14_sandbox");
    let net = &spec.network;
    let sub = 1; // 6 elements: 4 line ends, 1 gen, 1 load
    let n = net.layout.sub_info[sub];
    let lines = net.layout.line_or_to_subid.iter().filter(|s| **s == sub).count()
        + net.layout.line_ex_to_subid.iter().filter(|s| **s == sub).count();
    assert_eq!((n, lines), (6, 4));
    // all other line ends on bus 1, the generator on bus 2: the generator would be alone
    let t = SubTarget { sub, buses: vec![1, 1, 1, 2, 1] };
    assert_eq!(isolation_guard(net, &t).buses, vec![1; 5]);
    // one line end on bus 2 with it: fine
    let t = SubTarget { sub, buses: vec![1, 2, 1, 2, 1] };
    assert_eq!(isolation_guard(net, &t).buses, t.buses);
}

#[test]
fn capa_orders_by_rho_then_cooldown_and_abandons_in_cooldown() {
    let spec = spec("l2rpn_case14_sandbox");
    let net = &spec.network;
    let lay = &net.layout;
    let mut obs = first_obs(&spec, 0);
    obs.rho.iter_mut().for_each(|r| *r = 0.3);
    let lines_of =
        |s: usize| -> Vec<usize> { (0..net.n_line()).filter(|&l| lay.line_or_to_subid[l] == s || lay.line_ex_to_subid[l] == s).collect() };
    // substation 3's line at 0.95, substation 5 untouched
    let hot = *lines_of(3).iter().find(|l| !lines_of(5).contains(l) && !lines_of(1).contains(l)).unwrap();
    obs.rho[hot] = 0.95;
    let split = |s: usize| {
        let n = lay.sub_info[s] - 1;
        let mut b = vec![1; n];
        b[0] = 2;
        b[1] = 2;
        SubTarget { sub: s, buses: b }
    };
    let pending = vec![split(5), split(3)];
    let out = capa(net, &obs, &pending);
    assert_eq!(out.iter().map(|t| t.sub).collect::<Vec<_>>(), vec![3, 5], "highest rho first");
    // a disconnected line counts as rho 3
    let mut obs2 = obs.clone();
    let cut = *lines_of(5).iter().find(|l| !lines_of(3).contains(l)).unwrap();
    obs2.rho[cut] = 0.0;
    let out = capa(net, &obs2, &pending);
    assert_eq!(out[0].sub, 5);
    // substation 3 in cooldown: sorted after 5
    let mut obs3 = obs.clone();
    obs3.time_before_cooldown_sub[3] = 2;
    let out = capa(net, &obs3, &pending);
    assert_eq!(out.iter().map(|t| t.sub).collect::<Vec<_>>(), vec![5, 3]);
    // both in cooldown: the goal is abandoned
    obs3.time_before_cooldown_sub[5] = 1;
    assert!(capa(net, &obs3, &pending).is_empty());
    // a target already in place is dropped
    let same = SubTarget { sub: 5, buses: vec![1; lay.sub_info[5] - 1] };
    assert_eq!(capa(net, &obs, &[same, split(3)]).len(), 1);
}

#[test]
fn reconnection_only_for_lonely_lines_out_of_cooldown_and_maintenance() {
    let spec = spec("l2rpn_wcci_2020");
    let net = spec.network.clone();
    let m = meta(&net, 5);
    let mut core = SmaacCore::new(&GridContext::of(&spec), &m);
    let g = &m.goal;
    let lay = &net.layout;
    let lonely =
        (0..net.n_line()).find(|&l| !g.is_controllable(lay.line_or_to_subid[l]) && !g.is_controllable(lay.line_ex_to_subid[l])).unwrap();
    let touching = (0..net.n_line()).find(|&l| g.is_controllable(lay.line_or_to_subid[l])).unwrap();
    let base = first_obs(&spec, 0);
    let cut = |obs: &mut grid::Observation, l: usize| {
        obs.line_status[l] = false;
        lay.disconnect_line(&mut obs.topo_vect, l);
        obs.rho[l] = 0.0;
    };
    let mut obs = base.clone();
    cut(&mut obs, lonely);
    let a = core.reconnection(&obs).expect("lonely line out of cooldown is reconnected");
    assert_eq!(a.set_bus[lay.line_or_pos_topo_vect[lonely]], 1);
    assert_eq!(a.set_bus[lay.line_ex_pos_topo_vect[lonely]], 1);
    obs.time_before_cooldown_line[lonely] = 3;
    assert!(core.reconnection(&obs).is_none(), "cooldown");
    obs.time_before_cooldown_line[lonely] = 0;
    obs.time_next_maintenance[lonely] = 0;
    assert!(core.reconnection(&obs).is_none(), "in maintenance");
    let mut obs = base.clone();
    cut(&mut obs, touching);
    assert!(core.reconnection(&obs).is_none(), "a line of a controllable substation is left to the goal");
    // and the core returns it first, before any goal
    let mut obs = base.clone();
    cut(&mut obs, lonely);
    core.reset();
    match core.observe(&obs) {
        Observed::Act(d) => assert_eq!(d.reason.kind, DecisionKind::Reconnect),
        Observed::NeedGoal(_) => panic!("reconnection comes first"),
    }
    // `reconnection: any` also brings back the line of a controllable substation, but not
    // while a goal is being executed
    let mut m_any = m.clone();
    m_any.thresholds.reconnection = Reconnection::Any;
    let mut core = SmaacCore::new(&GridContext::of(&spec), &m_any);
    let mut obs = base.clone();
    cut(&mut obs, touching);
    let a = core.reconnection(&obs).expect("reconnection: any");
    assert_eq!(a.set_bus[lay.line_or_pos_topo_vect[touching]], 1);
    obs.time_next_maintenance[touching] = 0;
    assert!(core.reconnection(&obs).is_none(), "in maintenance");
    let mut obs = base.clone();
    obs.rho.iter_mut().for_each(|r| *r = 0.95);
    core.reset();
    let Observed::NeedGoal(_) = core.observe(&obs) else { panic!("hazard at the first step asks for a goal") };
    // a goal that splits a substation: the goal is then in progress
    let split_goal: Vec<f32> = (0..m_any.goal.dim).map(|i| if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
    let d = core.act_with_goal(&obs, split_goal);
    assert_eq!(d.reason.kind, DecisionKind::GoalStep);
    assert!(core.goal_active());
    cut(&mut obs, touching);
    assert!(core.reconnection(&obs).is_none(), "not while a goal is executed");
}

#[test]
fn when_to_think() {
    let spec = spec("l2rpn_case14_sandbox");
    let net = spec.network.clone();
    let m = meta(&net, 4);
    let mut core = SmaacCore::new(&GridContext::of(&spec), &m);
    let mut obs = first_obs(&spec, 0);
    obs.rho.iter_mut().for_each(|r| *r = 0.3);
    // first step: always a goal
    assert!(matches!(core.observe(&obs), Observed::NeedGoal(_)));
    let d = core.act_with_goal(&obs, vec![-1.0; m.goal.dim]);
    assert!(d.reason.new_goal && d.action.is_do_nothing());
    // safe, nothing pending: do nothing, no thinking
    match core.observe(&obs) {
        Observed::Act(d) => assert!(d.action.is_do_nothing()),
        Observed::NeedGoal(_) => panic!("safe grid"),
    }
    // hazard, nothing pending: think
    obs.rho[0] = 0.95;
    assert!(matches!(core.observe(&obs), Observed::NeedGoal(_)));
    // a goal changing two substations: the first step now, the second next step even if safe
    let mut goal = vec![-1.0f32; m.goal.dim];
    goal[m.goal.offsets[0]] = 1.0;
    goal[m.goal.offsets[0] + 1] = 1.0;
    goal[m.goal.offsets[1]] = 1.0;
    goal[m.goal.offsets[1] + 1] = 1.0;
    let d = core.act_with_goal(&obs, goal);
    assert_eq!(d.reason.kind, DecisionKind::GoalStep);
    assert_eq!(d.reason.queue_len, 1);
    obs.rho[0] = 0.3;
    match core.observe(&obs) {
        Observed::Act(d) => {
            assert_eq!(d.reason.kind, DecisionKind::GoalStep, "a pending goal goes on after the hazard clears");
            assert!(!d.reason.goal_active || d.reason.queue_len == 0);
        }
        Observed::NeedGoal(_) => panic!("a goal is pending"),
    }
}

#[test]
fn features_adjacency_and_history() {
    let spec = spec("rte_case5_example");
    let net = spec.network.clone();
    let f = FeatureSpec::unnormalised(&net);
    let obs = first_obs(&spec, 0);
    let frame = f.frame(&net, &obs);
    assert_eq!(frame.len(), net.dim_topo() * 5);
    let lay = &net.layout;
    let l = 0;
    let o = lay.line_or_pos_topo_vect[l];
    assert!((frame[o * 5] - obs.flows.p_or[l] as f32).abs() < 1e-4);
    assert!((frame[o * 5 + 1] - obs.rho[l] as f32).abs() < 1e-6);
    let g = lay.gen_pos_topo_vect[0];
    assert_eq!(&frame[g * 5 + 1..g * 5 + 5], &[0.0; 4], "no line features on a generator");
    let mut h = History::default();
    h.push(&f, frame.clone());
    let stacked = h.stacked(net.dim_topo());
    assert_eq!(stacked.len(), net.dim_topo() * 30);
    assert_eq!(&stacked[0..5], &stacked[25..30], "the first frame fills the history");
    let a = adjacency(&net, &obs);
    let n = net.dim_topo();
    for i in 0..n {
        assert_eq!(a[i * n + i], 1.0);
    }
    let e = lay.line_ex_pos_topo_vect[l];
    assert_eq!(a[o * n + e], 1.0);
    assert_eq!(topology_input(&obs), vec![0.0; n]);
    let _ = Arc::clone(&net);
}

/// `maintenance_horizon`: a sixth feature per frame on line nodes, 1 when the maintenance starts
/// at the next step, 1/horizon at the horizon, 0 beyond, while under way, and on other nodes;
/// the paper's five come first, unchanged, and `model.json` without the field keeps five.
#[test]
fn maintenance_horizon_adds_how_soon_a_maintenance_starts() {
    let spec = spec("rte_case5_example");
    let net = spec.network.clone();
    let lay = &net.layout;
    let plain = FeatureSpec::unnormalised(&net);
    let f = FeatureSpec { maintenance_horizon: 4, ..plain.clone() };
    assert_eq!((f.per_frame(), f.features_per_node()), (6, 36));
    let mut obs = first_obs(&spec, 0);
    obs.time_next_maintenance.iter_mut().for_each(|t| *t = -1);
    let soon = |obs: &grid::Observation, l: usize| {
        let frame = f.frame(&net, obs);
        {
            let (o, e) = lay.line_ends(l);
            (frame[o * 6 + 5], frame[e * 6 + 5])
        }
    };
    for (t, want) in [(-1, 0.0), (0, 0.0), (1, 1.0), (2, 0.75), (4, 0.25), (5, 0.0)] {
        obs.time_next_maintenance[1] = t;
        assert_eq!(soon(&obs, 1), (want, want), "time_next_maintenance {t}");
    }
    let (wide, narrow) = (f.frame(&net, &obs), plain.frame(&net, &obs));
    for n in 0..net.dim_topo() {
        assert_eq!(&wide[n * 6..n * 6 + 5], &narrow[n * 5..n * 5 + 5]);
    }
    assert_eq!(wide[lay.gen_pos_topo_vect[0] * 6 + 5], 0.0);
    let mut h = History::default();
    h.push(&f, wide);
    assert_eq!(h.stacked(net.dim_topo()).len(), net.dim_topo() * 36);
    // older model.json files have no such field
    let mut v = serde_json::to_value(&plain).unwrap();
    assert!(v.get("maintenance_horizon").is_none(), "0 is not written");
    v.as_object_mut().unwrap().remove("maintenance_horizon");
    assert_eq!(serde_json::from_value::<FeatureSpec>(v).unwrap(), plain);
}

/// What the competition agent prepares on and the imitation expert scores: lines whose
/// maintenance starts within the lookahead (from 2 steps on) are marked as starting next step.
#[test]
fn maintenance_ahead_marks_the_lines_going_out_within_the_lookahead() {
    let spec = spec("rte_case5_example");
    let mut obs = first_obs(&spec, 0);
    obs.time_next_maintenance.iter_mut().for_each(|t| *t = -1);
    assert!(maintenance_ahead(&obs, 24).is_none());
    obs.time_next_maintenance[0] = 1;
    assert!(maintenance_ahead(&obs, 24).is_none(), "next step: every simulation shows it already");
    obs.time_next_maintenance[2] = 10;
    obs.time_next_maintenance[3] = 30;
    let ahead = maintenance_ahead(&obs, 24).expect("line 2 within 24 steps");
    assert_eq!(&ahead.time_next_maintenance[..4], &[1, -1, 1, 30]);
    assert!(maintenance_ahead(&obs, 9).is_none());
    obs.line_status[2] = false;
    assert!(maintenance_ahead(&obs, 24).is_none(), "a line already out is not taken out again");
}

/// The recovery rule (`thresholds.recovery_rho`): out of hazard and between goals, a split
/// substation goes back to bus 1 when `simulate` says it is safe; never in hazard, in
/// cooldown, above the threshold, or when the model does not ask for it.
#[test]
fn recovery_puts_a_split_substation_back_when_safe() {
    let spec = spec("l2rpn_case14_sandbox");
    let net = spec.network.clone();
    let lay = &net.layout;
    let ctx = GridContext::of(&spec);
    // a split that the grid survives out of hazard: bus 2 for the second half of a
    // substation's elements
    let features = FeatureSpec::unnormalised(&net);
    let (sub, mut env) = (0..net.n_sub())
        .filter(|&s| lay.sub_info[s] >= 4)
        .find_map(|s| {
            let n = lay.sub_info[s];
            let buses: Vec<i32> = (0..n).map(|k| if k < n / 2 { 1 } else { 2 }).collect();
            let mut env = grid::Env::new(spec.clone());
            env.reset(&grid::ResetOptions::default()).unwrap();
            let r = env.step(&grid::Action::do_nothing().set_sub(&net, s, &buses));
            let split = !r.done && !r.info.is_illegal && !r.info.is_ambiguous && r.obs.topo_vect[lay.sub_range(s)].contains(&2);
            (split && !features.hazard(&r.obs)).then_some((s, env))
        })
        .expect("some substation can be split");
    // (the sandbox's parameters have no substation cooldown; the cooldown case is crafted below)
    while env.observation().time_before_cooldown_sub[sub] > 0 {
        assert!(!env.step(&grid::Action::do_nothing()).done);
    }
    let split = env.observation().clone();
    assert!(!features.hazard(&split));
    let core_checked = |rho: Option<f64>, check: RecoveryCheck| {
        let mut m = meta(&net, 4);
        m.thresholds.recovery_rho = rho;
        m.thresholds.recovery_check = check;
        let mut core = SmaacCore::new(&ctx, &m);
        // the first step (before the split) always asks for a goal: one that keeps everything
        // on bus 1, already in place
        let first = first_obs(&spec, 0);
        let Observed::NeedGoal(_) = core.observe(&first) else { panic!("first step") };
        assert!(core.act_with_goal(&first, vec![-1.0; m.goal.dim]).action.is_do_nothing());
        // that goal's (empty) low-level step
        let Observed::Act(d) = core.observe(&first) else { panic!("safe grid") };
        assert!(d.action.is_do_nothing() && !core.goal_active());
        core
    };
    let core_with = |rho: Option<f64>| core_checked(rho, RecoveryCheck::Simulate);
    let mut core = core_with(Some(0.99));
    let Observed::Act(d) = core.observe(&split) else { panic!("safe grid, no goal asked") };
    assert_eq!(d.reason.kind, DecisionKind::Recover);
    assert!(d.reason.simulated_max_rho.unwrap() < 0.99);
    let r = env.step(&d.action);
    assert!(!r.done && !r.info.is_illegal, "{:?}", r.info.reason);
    assert!(
        r.obs.topo_vect[lay.sub_range(sub)].iter().all(|b| *b == 1),
        "substation {sub} back on bus 1: {:?}",
        &r.obs.topo_vect[lay.sub_range(sub)]
    );
    // and nothing is left to recover
    let Observed::Act(d) = core.observe(&r.obs) else { panic!("safe grid") };
    assert_eq!(d.reason.kind, DecisionKind::DoNothing);

    let do_nothing = |core: &mut SmaacCore, obs: &grid::Observation, why: &str| match core.observe(obs) {
        Observed::Act(d) => assert_eq!(d.reason.kind, DecisionKind::DoNothing, "{why}"),
        Observed::NeedGoal(_) => panic!("{why}: no goal expected"),
    };
    do_nothing(&mut core_with(None), &split, "recovery off");
    do_nothing(&mut core_with(Some(0.01)), &split, "simulated max rho above the threshold");
    let mut cooling = split.clone();
    cooling.time_before_cooldown_sub[sub] = 1;
    do_nothing(&mut core_with(Some(0.99)), &cooling, "substation in cooldown");
    let mut hazard = split.clone();
    hazard.rho[0] = 0.95;
    assert!(matches!(core_with(Some(0.99)).observe(&hazard), Observed::NeedGoal(_)), "in hazard the policy decides");

    // without simulation: the same return, decided on the observed max rho alone
    let seen = split.max_rho();
    let mut blind = core_checked(Some(seen + 0.01), RecoveryCheck::Observed);
    let Observed::Act(b) = blind.observe(&split) else { panic!("safe grid, no goal asked") };
    assert_eq!(b.reason.kind, DecisionKind::Recover);
    assert_eq!(b.reason.simulated_max_rho, None, "nothing simulated");
    assert_eq!(b.action, first_return_to_bus_1(&net, &split));
    do_nothing(&mut core_checked(Some(seen - 0.01), RecoveryCheck::Observed), &split, "observed max rho above the threshold");
    do_nothing(&mut core_checked(Some(0.99), RecoveryCheck::Observed), &cooling, "substation in cooldown, observed");
}

/// What the recovery rule puts back first: the first split substation, all on bus 1.
fn first_return_to_bus_1(net: &grid::Network, obs: &grid::Observation) -> grid::Action {
    agent::recovery::back_to_bus_1(net, obs).into_iter().next().expect("a split substation")
}

proptest::proptest! {
    /// `goal_of` is the inverse of `targets` on every topology of the controllable substations.
    #[test]
    fn goal_of_round_trips_through_targets(bits in proptest::collection::vec(proptest::bool::ANY, 177)) {
        let spec = spec("l2rpn_wcci_2020");
        let net = &spec.network;
        let space = meta(net, 5).goal;
        let mut topo = vec![1; net.dim_topo()];
        for (&sub, _) in space.subs.iter().zip(&space.offsets) {
            let r = net.layout.sub_range(sub);
            for p in r.start + 1..r.end {
                topo[p] = if bits[p] { 2 } else { 1 };
            }
        }
        let goal = space.goal_of(net, &topo, 0.8);
        for t in space.targets(net, &goal) {
            let r = net.layout.sub_range(t.sub);
            proptest::prop_assert_eq!(&t.buses[..], &topo[r.start + 1..r.end]);
        }
    }
}

/// The WCCI grid, its SMAAC goal space (mask 5) and a demonstrator over it.
fn wcci_demonstrator() -> (std::sync::Arc<grid::EnvSpec>, GridContext, agent::goal::GoalSpace, CheapestChange) {
    let spec = spec("l2rpn_wcci_2020");
    let ctx = GridContext::of(&spec);
    let space = meta(&spec.network, 5).goal;
    let demonstrator = CheapestChange::new(ctx.clone(), &space, 90);
    (spec, ctx, space, demonstrator)
}

/// The demonstrator: the cheapest safe one-substation change is cheaper than doing nothing
/// in `simulate`, changes one controllable substation, and respects the max rho asked for.
#[test]
fn cheapest_change_is_cheaper_and_safe() {
    let (spec, ctx, space, mut demonstrator) = wcci_demonstrator();
    let net = spec.network.clone();
    let obs = first_obs(&spec, 0);
    let (action, rel) = demonstrator.search(&obs, 0.9).expect("the meshed WCCI grid has a cheaper split");
    assert!(rel < 0.0, "{rel}");
    let changed: Vec<usize> = (0..net.n_sub()).filter(|&s| action.set_bus[net.layout.sub_range(s)].iter().any(|b| *b != 0)).collect();
    assert_eq!(changed.len(), 1);
    assert!(space.is_controllable(changed[0]));
    let mut pf = grid::PowerFlow::new(net.clone());
    let with = grid::simulate(&net, &ctx.params, &obs, &action, &mut pf);
    let without = grid::simulate(&net, &ctx.params, &obs, &grid::Action::do_nothing(), &mut pf);
    assert!(!with.done && with.obs.max_rho() < 0.9);
    assert!((with.score_cost / without.score_cost - 1.0 - rel).abs() < 1e-9);
    assert!(demonstrator.search(&obs, 0.0).is_none(), "nothing is below max rho 0");
}

/// The lookahead demonstrator keeps its change to the horizon on a copy of the episode: what
/// it returns survives as long as the reconnection rule alone, at the summed cost it reports.
#[test]
fn cheapest_change_ahead_beats_the_reconnection_rule_over_its_horizon() {
    let (spec, _, _, mut demonstrator) = wcci_demonstrator();
    let net = spec.network.clone();
    let mut env = grid::Env::new(spec.clone());
    // the first validation window of train/splits.json
    let opts = grid::ResetOptions { start: 1728, seed: 1000, stress: 1.2, max_steps: Some(288), ..grid::ResetOptions::default() };
    env.reset(&opts).unwrap();
    let (action, rel) = demonstrator.search_ahead(&env, 0.9, 8, 288).expect("a kept split beats reconnection on this window");
    let play = |first: grid::Action| {
        let mut e = env.clone();
        let mut rule = agent::Reconnect::new(net.clone());
        let (mut steps, mut cost, mut a) = (0, 0.0, first);
        loop {
            let r = e.step(&a);
            steps += 1;
            cost += r.score_cost;
            if r.done || steps == 288 {
                return (steps, cost);
            }
            a = rule.reconnection(&r.obs).unwrap_or_else(grid::Action::do_nothing);
        }
    };
    let (with_steps, with_cost) = play(action);
    let (base_steps, base_cost) = play(grid::Action::do_nothing());
    assert!(with_steps >= base_steps);
    assert!(with_cost < base_cost, "{with_cost} vs {base_cost}");
    assert!((with_cost / base_cost - 1.0 - rel).abs() < 1e-6, "{rel}");
}

/// A core on the sandbox grid (mask 4) that has played its first step (a goal that keeps
/// everything on bus 1), with `undo_rho`.
fn core_after_first_step(spec: &Arc<grid::EnvSpec>, undo_rho: Option<f64>) -> (SmaacCore, GoalSpace) {
    let ctx = GridContext::of(spec);
    let mut m = meta(&spec.network, 4);
    m.thresholds.undo_rho = undo_rho;
    let mut core = SmaacCore::new(&ctx, &m);
    let first = first_obs(spec, 0);
    let Observed::NeedGoal(_) = core.observe(&first) else { panic!("first step") };
    assert!(core.act_with_goal(&first, vec![-1.0; m.goal.dim]).action.is_do_nothing());
    // that goal's (empty) low-level step
    let Observed::Act(d) = core.observe(&first) else { panic!("safe grid") };
    assert!(d.action.is_do_nothing() && !core.goal_active());
    (core, m.goal)
}

/// A goal that puts the elements `on2` (1-based within substation `sub`, the first element
/// excluded) on bus 2 and every other goal entry on bus 1.
fn goal_with(g: &GoalSpace, sub: usize, on2: &[usize]) -> Vec<f32> {
    let i = g.subs.iter().position(|&s| s == sub).expect("a controllable substation");
    let mut goal = vec![-1.0f32; g.dim];
    for &k in on2 {
        goal[g.offsets[i] + k - 1] = 0.8;
    }
    goal
}

#[test]
fn a_goal_step_that_islands_part_of_the_grid_is_not_played() {
    let spec = spec("l2rpn_case14_sandbox");
    let net = spec.network.clone();
    let sub = 1;
    let r = net.layout.sub_range(sub);
    let (grid::network::TopoElement::LineOr(line) | grid::network::TopoElement::LineEx(line)) = net.topo_elements[r.start + 1] else {
        panic!("element 1 is a line end")
    };
    assert!(matches!(net.topo_elements[r.start + 5], grid::network::TopoElement::Load(_)), "element 5 is the load");
    // the line of element 1 is out (in cooldown, so not reconnected), the grid in hazard
    let mut obs = first_obs(&spec, 0);
    obs.line_status[line] = false;
    let (o, e) = net.layout.line_ends(line);
    obs.topo_vect[o] = -1;
    obs.topo_vect[e] = -1;
    obs.time_before_cooldown_line[line] = 5;
    obs.rho[line] = 0.0;
    obs.rho[0] = 0.95;
    // the load and that line's end on bus 2: SMAAC's isolation guard lets it pass (a line
    // end is on bus 2), but the line is out, so the load would be alone there
    let (mut core, g) = core_after_first_step(&spec, None);
    let Observed::NeedGoal(_) = core.observe(&obs) else { panic!("in hazard the policy decides") };
    let d = core.act_with_goal(&obs, goal_with(&g, sub, &[1, 5]));
    assert!(d.action.is_do_nothing(), "{:?}", d.action);
    assert!(d.reason.note.as_deref().unwrap_or("").contains("island"), "{:?}", d.reason);
    assert!(!core.goal_active(), "the goal is dropped");
    // with the line in, the same goal is played
    let (mut core, g) = core_after_first_step(&spec, None);
    let mut calm = first_obs(&spec, 0);
    calm.rho[0] = 0.95;
    let Observed::NeedGoal(_) = core.observe(&calm) else { panic!("in hazard the policy decides") };
    assert_eq!(core.act_with_goal(&calm, goal_with(&g, sub, &[1, 5])).reason.kind, DecisionKind::GoalStep);
}

#[test]
fn undo_puts_back_a_goal_that_made_the_overload_worse() {
    let spec = spec("l2rpn_case14_sandbox");
    let net = spec.network.clone();
    let sub = 1;
    let r = net.layout.sub_range(sub);
    let mut hazard = first_obs(&spec, 0);
    hazard.rho[0] = 0.95;
    let before = hazard.topo_vect[r.clone()].to_vec();
    let play = |undo_rho: Option<f64>| {
        let (mut core, g) = core_after_first_step(&spec, undo_rho);
        let Observed::NeedGoal(_) = core.observe(&hazard) else { panic!("in hazard the policy decides") };
        let d = core.act_with_goal(&hazard, goal_with(&g, sub, &[1, 2]));
        assert_eq!(d.reason.kind, DecisionKind::GoalStep);
        // the split is in place and the overload grew
        let mut after = hazard.clone();
        for p in r.clone() {
            if d.action.set_bus[p] > 0 {
                after.topo_vect[p] = d.action.set_bus[p];
            }
        }
        assert!(after.topo_vect[r.clone()].contains(&2));
        after.rho[0] = 1.2;
        (core, after)
    };
    let (mut core, mut after) = play(Some(1.0));
    after.time_before_cooldown_sub[sub] = 2;
    match core.observe(&after) {
        Observed::Act(d) => {
            assert!(d.action.is_do_nothing() && d.reason.kind == DecisionKind::DoNothing, "in cooldown: wait, no new goal: {:?}", d.reason)
        }
        Observed::NeedGoal(_) => panic!("the policy is not asked again in this hazard"),
    }
    after.time_before_cooldown_sub[sub] = 0;
    let Observed::Act(d) = core.observe(&after) else { panic!("the undo rule acts") };
    assert_eq!(d.reason.kind, DecisionKind::Undo, "{:?}", d.reason);
    assert_eq!(&d.action.set_bus[r.clone()], &before[..], "substation {sub} back as before the goal");
    // the substation is back; the hazard goes on: the policy still waits
    let mut back = after.clone();
    back.topo_vect[r.clone()].copy_from_slice(&before);
    assert!(matches!(core.observe(&back), Observed::Act(d) if d.action.is_do_nothing()));
    // once the hazard is over, the policy decides again at the next one
    let mut calm = back.clone();
    calm.rho[0] = 0.5;
    let _ = core.observe(&calm);
    calm.rho[0] = 0.95;
    assert!(matches!(core.observe(&calm), Observed::NeedGoal(_)));

    // a max rho that stays below undo_rho, or the rule off: the goal stands
    let (mut core, mut after) = play(Some(1.3));
    after.time_before_cooldown_sub[sub] = 0;
    assert!(!matches!(core.observe(&after), Observed::Act(d) if d.reason.kind == DecisionKind::Undo));
    let (mut core, mut after) = play(None);
    after.time_before_cooldown_sub[sub] = 0;
    assert!(!matches!(core.observe(&after), Observed::Act(d) if d.reason.kind == DecisionKind::Undo));
}
