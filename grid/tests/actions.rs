//! Grid2Op's action dict form both ways, the topological impact and how actions modify a
//! topology vector.

mod common;

use grid::{Action, ActionError, Network};
use proptest::prelude::*;
use serde_json::json;

fn net(name: &str) -> Network {
    Network::from_env_dir(common::env_dir(name)).unwrap()
}

#[test]
fn dict_forms_grid2op_accepts() {
    let n = net("l2rpn_case14_sandbox");
    let lay = &n.layout;
    // per element type, by id and by name
    let a = Action::from_grid2op_dict(
        &n,
        &json!({"set_bus": {"lines_or_id": [[0, 2], ["1_2_2", 1]], "loads_id": [["load_1_0", 2]], "generators_id": [[0, -1]]}}),
    )
    .unwrap();
    assert_eq!(a.set_bus[lay.line_or_pos_topo_vect[0]], 2);
    assert_eq!(a.set_bus[lay.line_or_pos_topo_vect[2]], 1);
    assert_eq!(a.set_bus[lay.load_pos_topo_vect[0]], 2);
    assert_eq!(a.set_bus[lay.gen_pos_topo_vect[0]], -1);
    // a whole substation
    let a = Action::from_grid2op_dict(&n, &json!({"set_bus": {"substations_id": [[1, [1, 2, 1, 2, 1, 2]]]}})).unwrap();
    assert_eq!(&a.set_bus[lay.sub_range(1)], &[1, 2, 1, 2, 1, 2]);
    // full vectors
    let mut v = vec![0; n.dim_topo()];
    v[3] = 2;
    let a = Action::from_grid2op_dict(&n, &json!({ "set_bus": v })).unwrap();
    assert_eq!(a.set_bus[3], 2);
    let a =
        Action::from_grid2op_dict(&n, &json!({"set_line_status": [[3, -1], ["0_1_0", 1]], "change_line_status": [5, "1_3_3"]})).unwrap();
    assert_eq!(a.set_line_status[3], -1);
    assert_eq!(a.set_line_status[0], 1);
    assert!(a.change_line_status[5] && a.change_line_status[3]);
    let a = Action::from_grid2op_dict(
        &n,
        &json!({"change_bus": {"lines_ex_id": ["0_1_0"], "substations_id": [[2, [true, false, false, true]]]}}),
    )
    .unwrap();
    assert!(a.change_bus[lay.line_ex_pos_topo_vect[0]]);
    assert!(a.change_bus[lay.sub_range(2).start] && a.change_bus[lay.sub_range(2).start + 3]);
    assert_eq!(Action::from_grid2op_dict(&n, &json!({})).unwrap(), Action::do_nothing());
    // redispatching of zero is do-nothing; storage is refused
    assert!(Action::from_grid2op_dict(&n, &json!({"redispatch": []})).unwrap().is_do_nothing());
    assert!(Action::from_grid2op_dict(&n, &json!({"redispatch": [[0, 0.0]]})).unwrap().is_do_nothing());
    assert_eq!(Action::from_grid2op_dict(&n, &json!({"set_storage": [[0, 1.5]]})), Err(ActionError::NotSupported("set_storage".into())));
}

#[test]
fn redispatch_forms_grid2op_accepts() {
    let n = net("l2rpn_case14_sandbox");
    let by_pairs = Action::from_grid2op_dict(&n, &json!({"redispatch": [[0, 1.5], ["gen_0_5", -2.0]]})).unwrap();
    let mut full = vec![0.0; n.n_gen()];
    full[0] = 1.5;
    full[5] = -2.0;
    assert_eq!(by_pairs.redispatch, full);
    assert_eq!(Action::from_grid2op_dict(&n, &json!({ "redispatch": full })).unwrap(), by_pairs);
    assert_eq!(Action::from_grid2op_dict(&n, &json!({"redispatch": {"gen_1_0": 1.5, "gen_0_5": -2.0}})).unwrap(), by_pairs);
    // as Grid2Op's as_serializable_dict writes it, and back
    let d = by_pairs.to_grid2op_dict(&n);
    assert_eq!(d, json!({"redispatch": [["gen_1_0", 1.5], ["gen_0_5", -2.0]]}));
    assert_eq!(Action::from_grid2op_dict(&n, &d).unwrap(), by_pairs);
    assert!(!by_pairs.is_do_nothing() && !by_pairs.touches_topology());
    assert!(by_pairs.ambiguity(&n).is_none());
    for (d, needle) in [
        (json!({"redispatch": [1.0, 2.0]}), "one per generator"),
        (json!({"redispatch": [["nope", 1.0]]}), "nope"),
        (json!({"redispatch": [[0, "a lot"]]}), "MW"),
        (json!({"redispatch": [[0]]}), "pairs"),
        (json!({"redispatch": 3}), "redispatch"),
    ] {
        let e = Action::from_grid2op_dict(&n, &d).unwrap_err().to_string();
        assert!(e.contains(needle) && e.contains("redispatch"), "{d}: {e}");
    }
}

#[test]
fn ambiguous_redispatching_as_grid2op() {
    let n = net("l2rpn_case14_sandbox");
    let amb = |d: serde_json::Value| Action::from_grid2op_dict(&n, &d).unwrap().ambiguity(&n).unwrap_or_default();
    // gen_5_2 is wind; gen_1_0 ramps 5 MW a step
    assert!(amb(json!({"redispatch": [["gen_5_2", 1.0]]})).contains("not redispatchable"), "wind");
    assert!(amb(json!({"redispatch": [["gen_1_0", 5.5]]})).contains("ramp up"));
    assert!(amb(json!({"redispatch": [["gen_1_0", -5.5]]})).contains("ramp down"));
    assert!(amb(json!({"redispatch": [["gen_1_0", 5.0]]})).is_empty(), "at the ramp is fine");
    // rte_case5_example plays TopologyAction: no redispatching there
    let case5 = net("rte_case5_example");
    assert!(!case5.redispatching && n.redispatching);
    let a = Action::from_grid2op_dict(&case5, &json!({"redispatch": [[0, 1.0]]})).unwrap();
    assert!(a.ambiguity(&case5).unwrap().contains("not available"));
}

#[test]
fn bad_dicts_name_the_key() {
    let n = net("rte_case5_example");
    for (d, needle) in [
        (json!({"set_bus": {"lines_or_id": [[0, 3]]}}), "set_bus"),
        (json!({"set_bus": {"lines_or_id": [["nope", 1]]}}), "nope"),
        (json!({"set_bus": {"lines_or_id": [[99, 1]]}}), "out of range"),
        (json!({"set_bus": {"substations_id": [[0, [1, 2]]]}}), "elements"),
        (json!({"set_bus": {"switches": []}}), "switches"),
        (json!({"set_bus": [1, 2]}), "full vector"),
        (json!({"set_line_status": [[0, 2]]}), "status 2"),
        (json!({"teleport": 1}), "teleport"),
        (json!([1, 2]), "object"),
    ] {
        let e = Action::from_grid2op_dict(&n, &d).unwrap_err().to_string();
        assert!(e.contains(needle), "{d}: {e}");
    }
}

#[test]
fn serialisation_is_grid2op_s_as_serializable_dict() {
    let n = net("l2rpn_wcci_2020");
    // the reference output of act.as_serializable_dict() for this action (grid2op 1.12.6)
    let a = Action::from_grid2op_dict(&n, &json!({"set_bus": {"substations_id": [[4, [1, 2, 1, 2, 1, 1]]]}, "set_line_status": [[3, -1]]}))
        .unwrap();
    let expected = json!({"set_bus": {"lines_or_id": [["4_6_5", 2], ["4_7_6", 1]], "lines_ex_id": [["2_4_1", 1], ["0_4_2", 2], ["1_4_4", 1], ["4_5_55", 1]]}, "set_line_status": [["1_3_3", -1]]});
    assert_eq!(a.to_grid2op_dict(&n), expected);
    let a = Action::from_grid2op_dict(&n, &json!({"change_bus": {"lines_or_id": [2]}, "change_line_status": [5]})).unwrap();
    assert_eq!(a.to_grid2op_dict(&n), json!({"change_bus": {"lines_or_id": ["0_4_2"]}, "change_line_status": ["4_6_5"]}));
    assert_eq!(Action::do_nothing().to_grid2op_dict(&n), json!({}));
}

#[test]
fn impact_counts_substations_and_lines_as_grid2op() {
    let n = net("l2rpn_case14_sandbox");
    let lay = &n.layout;
    let all_on: Vec<bool> = vec![true; n.n_line()];
    // a set_bus that changes nothing still affects the substation
    let a = Action::do_nothing().set_sub(&n, 1, &[1; 6]);
    let i = a.impact(&n, &all_on);
    assert_eq!((i.n_subs(), i.n_lines()), (1, 0));
    // set_bus -1 on a connected line's end: a line disconnection, not a substation change
    let a = Action::do_nothing().set_pos(&n, lay.line_or_pos_topo_vect[3], -1);
    let i = a.impact(&n, &all_on);
    assert_eq!((i.n_subs(), i.n_lines()), (0, 1));
    assert!(i.lines[3]);
    // a set_bus on a disconnected line's end: a reconnection
    let mut off = all_on.clone();
    off[3] = false;
    let a = Action::do_nothing().set_pos(&n, lay.line_or_pos_topo_vect[3], 2);
    let i = a.impact(&n, &off);
    assert_eq!((i.n_subs(), i.n_lines()), (0, 1));
    // but on a connected line, a substation change
    let i = a.impact(&n, &all_on);
    assert_eq!((i.n_subs(), i.n_lines()), (1, 0));
    // line status actions
    let a = Action::do_nothing().set_line(&n, 2, 1).change_line(&n, 4);
    assert_eq!(a.impact(&n, &all_on).n_lines(), 2);
}

#[test]
fn applying_actions_to_a_topology() {
    let n = net("l2rpn_case14_sandbox");
    let lay = &n.layout;
    let base = n.initial_topo_vect();
    let (o3, e3) = lay.line_ends(3);
    // disconnect by set_bus -1 on one end: both ends go
    let mut t = base.clone();
    Action::do_nothing().set_pos(&n, o3, -1).apply_to(&n, &mut t, &base);
    assert_eq!((t[o3], t[e3]), (-1, -1));
    // reconnect by status: back to the last known buses
    let mut last = base.clone();
    last[e3] = 2;
    Action::do_nothing().set_line(&n, 3, 1).apply_to(&n, &mut t, &last);
    assert_eq!((t[o3], t[e3]), (1, 2));
    // reconnect by set_bus on one end: the other end goes back to its last bus
    let mut t2 = base.clone();
    t2[o3] = -1;
    t2[e3] = -1;
    Action::do_nothing().set_pos(&n, o3, 2).apply_to(&n, &mut t2, &last);
    assert_eq!((t2[o3], t2[e3]), (2, 2));
    // change_bus flips connected elements only
    let mut t3 = base.clone();
    t3[o3] = -1;
    t3[e3] = -1;
    Action::do_nothing().change_pos(&n, 0).change_pos(&n, o3).apply_to(&n, &mut t3, &base);
    assert_eq!(t3[0], 2);
    assert_eq!(t3[o3], -1);
    // change_line_status toggles
    let mut t4 = base.clone();
    Action::do_nothing().change_line(&n, 3).apply_to(&n, &mut t4, &base);
    assert_eq!((t4[o3], t4[e3]), (-1, -1));
    Action::do_nothing().change_line(&n, 3).apply_to(&n, &mut t4, &base);
    assert_eq!((t4[o3], t4[e3]), (1, 1));
}

#[test]
fn ambiguous_and_unreconnectable_actions() {
    let n = net("rte_case5_example");
    let lay = &n.layout;
    let a = Action::do_nothing().set_pos(&n, 0, 2).change_pos(&n, 0);
    assert!(a.ambiguity(&n).is_some());
    let a = Action::do_nothing().set_line(&n, 1, 1).change_line(&n, 1);
    assert!(a.ambiguity(&n).is_some());
    let a = Action::do_nothing().set_line(&n, 1, -1).set_pos(&n, lay.line_or_pos_topo_vect[1], 2);
    assert!(a.ambiguity(&n).is_some());
    let a = Action::do_nothing().set_pos(&n, lay.line_or_pos_topo_vect[1], -1).set_pos(&n, lay.line_ex_pos_topo_vect[1], 1);
    assert!(a.ambiguity(&n).is_some());
    assert!(Action::do_nothing().set_sub(&n, 0, &vec![2; n.layout.sub_info[0]]).ambiguity(&n).is_none());
    // a line never connected has no known bus: reconnecting it by status is illegal
    let mut last = n.initial_topo_vect();
    last[lay.line_or_pos_topo_vect[1]] = -1;
    let mut status = vec![true; n.n_line()];
    status[1] = false;
    let a = Action::do_nothing().set_line(&n, 1, 1);
    assert!(a.reconnection_problem(&n, &status, &last).is_some());
    let a = a.set_pos(&n, lay.line_or_pos_topo_vect[1], 1);
    assert!(a.reconnection_problem(&n, &status, &last).is_none());
}

fn arb_action(dim: usize, n_line: usize) -> impl Strategy<Value = Action> {
    (
        proptest::collection::vec(prop_oneof![4 => Just(0i32), 1 => Just(1), 1 => Just(2), 1 => Just(-1)], dim),
        proptest::collection::vec(prop_oneof![5 => Just(false), 1 => Just(true)], dim),
        proptest::collection::vec(prop_oneof![6 => Just(0i32), 1 => Just(1), 1 => Just(-1)], n_line),
        proptest::collection::vec(prop_oneof![6 => Just(false), 1 => Just(true)], n_line),
    )
        .prop_map(|(set_bus, change_bus, set_line_status, change_line_status)| {
            Action { set_bus, change_bus, set_line_status, change_line_status, redispatch: Vec::new() }.normalized()
        })
}

proptest! {
    /// Our dict is Grid2Op's serialisable form, and reading it back gives the same action.
    #[test]
    fn dict_round_trip(a in arb_action(57, 20)) {
        let n = net("l2rpn_case14_sandbox");
        let d = a.to_grid2op_dict(&n);
        let back = Action::from_grid2op_dict(&n, &d).unwrap().normalized();
        prop_assert_eq!(back, a);
    }

    /// Whatever the action, applying it keeps a consistent topology vector: values in
    /// {-1, 1, 2}, and a line has both ends connected or both cut.
    #[test]
    fn applied_topologies_stay_consistent(a in arb_action(57, 20), cut in proptest::collection::vec(any::<bool>(), 20)) {
        let n = net("l2rpn_case14_sandbox");
        let lay = &n.layout;
        let last = n.initial_topo_vect();
        let mut topo = last.clone();
        for (l, c) in cut.iter().enumerate() {
            if *c { lay.disconnect_line(&mut topo, l); }
        }
        a.apply_to(&n, &mut topo, &last);
        prop_assert!(topo.iter().all(|b| matches!(*b, -1 | 1 | 2)));
        for l in 0..n.n_line() {
            let (o, e) = lay.line_ends(l);
            let (o, e) = (topo[o], topo[e]);
            prop_assert_eq!(o > 0, e > 0, "line {} half connected: {} {}", l, o, e);
        }
    }
}

/// `simulate` on a hand-made observation whose time step is absurd does not panic (the time
/// arithmetic is checked; a served agent used to panic on `delta_time` 1e15).
#[test]
fn simulate_survives_an_absurd_time_step() {
    let spec = std::sync::Arc::new(grid::EnvSpec::from_dir(common::env_dir("rte_case5_example")).unwrap());
    let mut env = grid::Env::new(spec.clone());
    let mut obs = env.reset(&grid::ResetOptions::default()).unwrap().clone();
    let mut pf = grid::PowerFlow::new(spec.network.clone());
    for dt in [1e15, -1e15, 1e12, f64::NAN] {
        obs.delta_time = dt;
        let r = grid::simulate(&spec.network, &spec.params, &obs, &grid::Action::do_nothing(), &mut pf);
        assert!(r.obs.rho.iter().all(|x| x.is_finite()), "delta_time {dt}");
    }
}
