//! Invariants of the power flow on the bundled grids: power balance, Kirchhoff at every bus,
//! typed errors instead of NaN, structure reuse.

mod common;

use std::sync::Arc;

use common::env_dir;
use grid::{ElementKind, Injections, Network, PowerFlow, PowerFlowError};
use proptest::prelude::*;

fn load(name: &str) -> Arc<Network> {
    Arc::new(Network::from_env_dir(env_dir(name)).unwrap())
}

/// Active power balance at every energised bus: injections equal the flows leaving the bus.
fn check_kirchhoff(net: &Network, topo: &[i32], inj: &Injections, r: &grid::PfResults) {
    let n_sub = net.n_sub();
    let mut p = vec![0.0; 2 * n_sub];
    let bus = |sub: usize, pos: usize| -> Option<usize> { (topo[pos] > 0).then(|| net.bus_index(sub, topo[pos])) };
    let lay = &net.layout;
    for g in 0..net.n_gen() {
        if let Some(b) = bus(lay.gen_to_subid[g], lay.gen_pos_topo_vect[g]) {
            p[b] += r.flows.gen_p[g];
        }
    }
    for l in 0..net.n_load() {
        if let Some(b) = bus(lay.load_to_subid[l], lay.load_pos_topo_vect[l]) {
            p[b] -= inj.load_p[l];
        }
    }
    for (i, sh) in net.shunts.iter().enumerate() {
        if sh.in_service {
            p[sh.sub] -= r.flows.shunt_p[i];
        }
    }
    for l in 0..net.n_line() {
        if let (Some(f), Some(t)) =
            (bus(lay.line_or_to_subid[l], lay.line_or_pos_topo_vect[l]), bus(lay.line_ex_to_subid[l], lay.line_ex_pos_topo_vect[l]))
        {
            p[f] -= r.flows.p_or[l];
            p[t] -= r.flows.p_ex[l];
        } else {
            assert_eq!(
                (r.flows.p_or[l], r.flows.q_or[l], r.flows.a_or[l], r.flows.p_ex[l], r.flows.a_ex[l]),
                (0.0, 0.0, 0.0, 0.0, 0.0),
                "disconnected line {l} carries power"
            );
        }
    }
    let scale = inj.load_p.iter().map(|x| x.abs()).sum::<f64>().max(1.0);
    for (b, mismatch) in p.iter().enumerate() {
        assert!(mismatch.abs() < 1e-6 * scale, "bus {b}: active power mismatch {mismatch} MW");
    }
    let line_losses: f64 = r.flows.p_or.iter().zip(&r.flows.p_ex).map(|(a, b)| a + b).sum();
    assert!((line_losses - r.losses_mw()).abs() < 1e-6 * scale, "losses {} vs {}", line_losses, r.losses_mw());
    assert!(r.losses_mw() > -1e-6, "negative losses {}", r.losses_mw());
}

fn all_finite(r: &grid::PfResults) -> bool {
    [
        &r.flows.gen_p,
        &r.flows.gen_q,
        &r.flows.gen_v,
        &r.flows.load_v,
        &r.flows.p_or,
        &r.flows.q_or,
        &r.flows.v_or,
        &r.flows.a_or,
        &r.flows.p_ex,
        &r.flows.a_ex,
        &r.flows.theta_or,
    ]
    .iter()
    .all(|v| v.iter().all(|x| x.is_finite()))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]

    /// Random loads scaling and a random split of one substation: either a typed error, or a
    /// finite solution that balances at every bus.
    #[test]
    fn random_splits_balance_or_fail_cleanly(env in 0usize..3, scale in 0.5f64..1.3, sub_pick in 0usize..1000, mask in 1u32..u32::MAX) {
        let name = ["rte_case5_example", "l2rpn_case14_sandbox", "l2rpn_wcci_2020"][env];
        let net = load(name);
        let mut inj = Injections::from_network(&net);
        for v in inj.load_p.iter_mut().chain(inj.load_q.iter_mut()) { *v *= scale; }
        let total_load: f64 = inj.load_p.iter().sum();
        let others: f64 = inj.gen_p.iter().enumerate().filter(|(g, _)| *g != net.slack_gen).map(|(_, p)| p).sum();
        // keep the slack's share plausible: scale the other generators with the loads
        for (g, p) in inj.gen_p.iter_mut().enumerate() { if g != net.slack_gen && others > 0.0 { *p *= (0.9 * total_load / others).min(1.5); } }
        let sub = sub_pick % net.n_sub();
        let mut topo = net.initial_topo_vect();
        for (k, p) in net.layout.sub_range(sub).enumerate() {
            if k > 0 && mask & (1 << (k % 32)) != 0 { topo[p] = 2; }
        }
        let mut pf = PowerFlow::new(net.clone());
        match pf.ac(&topo, &inj) {
            Ok(r) => {
                prop_assert!(all_finite(&r));
                check_kirchhoff(&net, &topo, &inj, &r);
            }
            Err(e) => prop_assert!(matches!(e, PowerFlowError::IsolatedElement{..} | PowerFlowError::SplitGrid{..} | PowerFlowError::Diverged{..} | PowerFlowError::Singular(_)), "unexpected error {e}"),
        }
        // DC too
        if let Ok(r) = pf.dc(&topo, &inj) {
            prop_assert!(all_finite(&r));
            let total: f64 = r.flows.p_or.iter().zip(&r.flows.p_ex).map(|(a, b)| a + b).sum();
            prop_assert!(total.abs() < 1e-6, "DC flows are lossless: {total}");
        }
    }
}

#[test]
fn base_cases_balance() {
    for name in common::ENVS {
        let net = load(name);
        let inj = Injections::from_network(&net);
        let topo = net.initial_topo_vect();
        let r = PowerFlow::new(net.clone()).ac(&topo, &inj).unwrap();
        check_kirchhoff(&net, &topo, &inj, &r);
        assert!(r.iterations >= 1 && r.iterations <= 10);
    }
}

#[test]
fn structure_and_symbolic_analysis_are_reused_while_the_topology_stays() {
    let net = load("l2rpn_case14_sandbox");
    let inj = Injections::from_network(&net);
    let base = net.initial_topo_vect();
    let mut pf = PowerFlow::new(net.clone());
    pf.ac(&base, &inj).unwrap();
    pf.ac(&base, &inj).unwrap();
    assert_eq!(pf.symbolic_analyses(), 1);
    let mut line_out = base.clone();
    line_out[net.layout.line_or_pos_topo_vect[3]] = -1;
    line_out[net.layout.line_ex_pos_topo_vect[3]] = -1;
    let r = pf.ac(&line_out, &inj).unwrap();
    assert_eq!(pf.symbolic_analyses(), 2);
    assert_eq!(r.flows.a_or[3], 0.0);
    // back to a cached topology: nothing rebuilt, same answer as a fresh solver
    let again = pf.ac(&base, &inj).unwrap();
    assert_eq!(pf.symbolic_analyses(), 2);
    let fresh = PowerFlow::new(net.clone()).ac(&base, &inj).unwrap();
    for (a, b) in again.flows.a_or.iter().zip(&fresh.flows.a_or) {
        assert!((a - b).abs() < 1e-9);
    }
    // with a cache of one, alternating rebuilds every time
    pf.options.cached_topologies = 1;
    pf.ac(&line_out, &inj).unwrap();
    pf.ac(&base, &inj).unwrap();
    assert_eq!(pf.symbolic_analyses(), 4);
}

#[test]
fn isolated_load_and_generator_are_typed_errors() {
    let net = load("l2rpn_case14_sandbox");
    let inj = Injections::from_network(&net);
    let mut pf = PowerFlow::new(net.clone());
    // load 0 alone on bus 2 of its substation
    let mut topo = net.initial_topo_vect();
    topo[net.layout.load_pos_topo_vect[0]] = 2;
    assert_eq!(pf.ac(&topo, &inj), Err(PowerFlowError::IsolatedElement { kind: ElementKind::Load, id: 0 }));
    assert_eq!(pf.dc(&topo, &inj), Err(PowerFlowError::IsolatedElement { kind: ElementKind::Load, id: 0 }));
    let mut topo = net.initial_topo_vect();
    topo[net.layout.gen_pos_topo_vect[0]] = 2;
    assert_eq!(pf.ac(&topo, &inj), Err(PowerFlowError::IsolatedElement { kind: ElementKind::Gen, id: 0 }));
    let mut topo = net.initial_topo_vect();
    topo[net.layout.load_pos_topo_vect[2]] = -1;
    assert_eq!(pf.ac(&topo, &inj), Err(PowerFlowError::ElementDisconnected { kind: ElementKind::Load, id: 2 }));
    let mut topo = net.initial_topo_vect();
    topo[net.layout.gen_pos_topo_vect[net.slack_gen]] = -1;
    assert_eq!(pf.ac(&topo, &inj), Err(PowerFlowError::SlackDisconnected));
}

#[test]
fn a_line_end_alone_on_a_bus_is_fine_but_a_bus_of_lines_cut_off_is_a_split() {
    let net = load("l2rpn_case14_sandbox");
    let inj = Injections::from_network(&net);
    let mut pf = PowerFlow::new(net.clone());
    // one line origin alone on bus 2: the line only carries its charging current
    let mut topo = net.initial_topo_vect();
    let l = 0;
    topo[net.layout.line_or_pos_topo_vect[l]] = 2;
    let r = pf.ac(&topo, &inj).unwrap();
    assert!(r.flows.p_or[l].abs() < 1e-9, "dangling line carries {} MW", r.flows.p_or[l]);
    // the shunt of substation 8 left alone on bus 1 (everything else on bus 2): LightSim2Grid fails too
    let mut topo = net.initial_topo_vect();
    for p in net.layout.sub_range(8) {
        topo[p] = 2;
    }
    assert_eq!(pf.ac(&topo, &inj), Err(PowerFlowError::SplitGrid { n_buses: 1 }));
}

#[test]
fn an_impossible_load_is_a_divergence_not_nan() {
    let net = load("l2rpn_case14_sandbox");
    let mut inj = Injections::from_network(&net);
    for p in inj.load_p.iter_mut() {
        *p *= 40.0;
    }
    let err = PowerFlow::new(net.clone()).ac(&net.initial_topo_vect(), &inj).unwrap_err();
    assert!(matches!(err, PowerFlowError::Diverged { .. } | PowerFlowError::Singular(_)), "{err}");
}

#[test]
fn bad_inputs_are_rejected() {
    let net = load("rte_case5_example");
    let inj = Injections::from_network(&net);
    let mut pf = PowerFlow::new(net.clone());
    let mut topo = net.initial_topo_vect();
    topo[0] = 3;
    assert!(matches!(pf.ac(&topo, &inj), Err(PowerFlowError::InvalidInput(_))));
    assert!(matches!(pf.ac(&topo[1..], &inj), Err(PowerFlowError::InvalidInput(_))));
    let mut bad = inj.clone();
    bad.load_p[0] = f64::NAN;
    assert!(matches!(pf.ac(&net.initial_topo_vect(), &bad), Err(PowerFlowError::InvalidInput(_))));
    bad = inj.clone();
    bad.gen_p.pop();
    assert!(matches!(pf.ac(&net.initial_topo_vect(), &bad), Err(PowerFlowError::InvalidInput(_))));
}

/// A warm start converges to the cold (DC-started) solution in fewer iterations, on the
/// same topology only: after a change the solve is the cold one exactly.
#[test]
fn warm_start_reaches_the_cold_solution_in_fewer_iterations() {
    for name in ["l2rpn_case14_sandbox", "l2rpn_wcci_2020"] {
        let net = load(name);
        let base = net.initial_topo_vect();
        let mut warm = PowerFlow::new(net.clone());
        warm.options.warm_start = true;
        let mut cold = PowerFlow::new(net.clone());
        let mut inj = Injections::from_network(&net);
        let first = warm.ac(&base, &inj).unwrap();
        assert_eq!(first, cold.ac(&base, &inj).unwrap(), "{name}: no solution yet, so a cold start");
        for step in 1..6 {
            // the next step's loads a little heavier, and the voltage set-points moved
            for p in inj.load_p.iter_mut().chain(inj.load_q.iter_mut()) {
                *p *= 1.01;
            }
            for v in inj.gen_v_pu.iter_mut() {
                *v += 0.002;
            }
            let (w, c) = (warm.ac(&base, &inj).unwrap(), cold.ac(&base, &inj).unwrap());
            assert!(w.iterations < c.iterations, "{name} step {step}: {} vs {} iterations", w.iterations, c.iterations);
            for (a, b) in w.flows.a_or.iter().zip(&c.flows.a_or) {
                assert!((a - b).abs() <= 1e-6 * b.abs().max(1.0), "{name} step {step}: {a} vs {b} A");
            }
            for (a, b) in w.bus_va_deg.iter().zip(&c.bus_va_deg) {
                // Newton stops below 1e-8 pu of mismatch, from either start
                assert!((a - b).abs() < 1e-6, "{name} step {step}: {a} vs {b} degrees");
            }
            for (a, b) in w.flows.gen_v.iter().zip(&c.flows.gen_v) {
                assert!((a - b).abs() < 1e-9 * b, "{name} step {step}: generator at {a} vs {b} kV");
            }
        }
        let mut line_out = base.clone();
        line_out[net.layout.line_or_pos_topo_vect[3]] = -1;
        line_out[net.layout.line_ex_pos_topo_vect[3]] = -1;
        assert_eq!(warm.ac(&line_out, &inj).unwrap(), cold.ac(&line_out, &inj).unwrap(), "{name}: new topology, cold start");
        warm.clear_cache();
        let fresh = PowerFlow::new(net.clone()).ac(&base, &inj).unwrap();
        assert_eq!(warm.ac(&base, &inj).unwrap(), fresh, "{name}: cache cleared, cold start");
    }
}
