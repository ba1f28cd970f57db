//! The grid model and power flow against real Grid2Op 1.12.6 + LightSim2Grid 1.2.0.
//! Fixtures: grid/tests/fixtures/powerflow_<env>.json.bz2, written by tools/reference/powerflow.py.

mod common;

use std::sync::Arc;

use common::*;
use grid::{Injections, Network, PowerFlow};
use serde_json::Value;

fn check_structure(name: &str, net: &Network, s: &Value) {
    let lay = &net.layout;
    assert_eq!(net.n_sub(), s["n_sub"].as_u64().unwrap() as usize, "{name}: n_sub");
    assert_eq!(net.sub_names, strings(&s["name_sub"]), "{name}: name_sub");
    let names = |v: Vec<String>| v;
    assert_eq!(names(net.lines.iter().map(|l| l.name.clone()).collect()), strings(&s["name_line"]), "{name}: name_line");
    assert_eq!(names(net.gens.iter().map(|l| l.name.clone()).collect()), strings(&s["name_gen"]), "{name}: name_gen");
    assert_eq!(names(net.loads.iter().map(|l| l.name.clone()).collect()), strings(&s["name_load"]), "{name}: name_load");
    assert_eq!(lay.dim_topo, s["dim_topo"].as_u64().unwrap() as usize, "{name}: dim_topo");
    for (field, ours) in [
        ("sub_info", &lay.sub_info),
        ("load_to_subid", &lay.load_to_subid),
        ("gen_to_subid", &lay.gen_to_subid),
        ("line_or_to_subid", &lay.line_or_to_subid),
        ("line_ex_to_subid", &lay.line_ex_to_subid),
        ("load_to_sub_pos", &lay.load_to_sub_pos),
        ("gen_to_sub_pos", &lay.gen_to_sub_pos),
        ("line_or_to_sub_pos", &lay.line_or_to_sub_pos),
        ("line_ex_to_sub_pos", &lay.line_ex_to_sub_pos),
        ("load_pos_topo_vect", &lay.load_pos_topo_vect),
        ("gen_pos_topo_vect", &lay.gen_pos_topo_vect),
        ("line_or_pos_topo_vect", &lay.line_or_pos_topo_vect),
        ("line_ex_pos_topo_vect", &lay.line_ex_pos_topo_vect),
    ] {
        assert_eq!(ours, &usizes(&s[field]), "{name}: {field}");
    }
    let (d, i) = max_abs_diff(&net.thermal_limit_a, &f64s(&s["thermal_limit"]));
    assert!(d < 1e-3, "{name}: thermal limit of line {i} differs by {d}");
    assert_eq!(vec![net.slack_gen], usizes(&s["slack_gen"]), "{name}: slack generator");
    for (field, ours) in [
        ("gen_pmax", net.gens.iter().map(|g| g.pmax).collect::<Vec<_>>()),
        ("gen_pmin", net.gens.iter().map(|g| g.pmin).collect()),
        ("gen_max_ramp_up", net.gens.iter().map(|g| g.max_ramp_up).collect()),
        ("gen_max_ramp_down", net.gens.iter().map(|g| g.max_ramp_down).collect()),
        ("gen_cost_per_MW", net.gens.iter().map(|g| g.marginal_cost).collect()),
    ] {
        // Grid2Op keeps these as float32
        let (d, i) = max_abs_diff(&ours, &f64s(&s[field]));
        assert!(d < 1e-4, "{name}: {field}[{i}] differs by {d}");
    }
    assert_eq!(net.gens.iter().map(|g| g.gen_type.clone()).collect::<Vec<_>>(), strings(&s["gen_type"]), "{name}: gen_type");
    let redisp: Vec<bool> = s["gen_redispatchable"].as_array().unwrap().iter().map(|v| v.as_bool().unwrap()).collect();
    assert_eq!(net.gens.iter().map(|g| g.redispatchable()).collect::<Vec<_>>(), redisp, "{name}: gen_redispatchable");

    // branch admittances as LightSim2Grid built them from the same grid.json
    let branches = s["branches"].as_array().unwrap();
    assert_eq!(branches.len(), net.n_line());
    for (l, b) in branches.iter().enumerate() {
        let yac = b["yac"].as_array().unwrap();
        let adm = &net.lines[l].adm;
        for (k, ours) in [adm.yff, adm.yft, adm.ytf, adm.ytt].iter().enumerate() {
            let re = yac[k][0].as_f64().unwrap();
            let im = yac[k][1].as_f64().unwrap();
            let scale = 1.0f64.max(re.abs().max(im.abs()));
            assert!(
                (ours.re - re).abs() / scale < 1e-9 && (ours.im - im).abs() / scale < 1e-9,
                "{name}: line {l} ({}) yac[{k}] = {ours}, LightSim2Grid {re}+{im}j",
                net.lines[l].name
            );
        }
        let ydc = f64s(&b["ydc"]);
        for (k, ours) in [adm.bff, adm.bft, adm.btf, adm.btt].iter().enumerate() {
            assert!((ours - ydc[k]).abs() / 1f64.max(ydc[k].abs()) < 1e-9, "{name}: line {l} ydc[{k}] = {ours}, LightSim2Grid {}", ydc[k]);
        }
    }
}

struct Worst {
    rho: f64,
    vpu: f64,
    power: f64,
    theta: f64,
}

fn compare_case(name: &str, net: &Network, pf: &mut PowerFlow, case: &Value, worst: &mut Worst) {
    let label = case["label"].as_str().unwrap();
    let input = &case["input"];
    let topo = i32s(&input["topo_vect"]);
    let inj = Injections {
        load_p: f64s(&input["load_p"]),
        load_q: f64s(&input["load_q"]),
        gen_p: f64s(&input["gen_p"]),
        gen_v_pu: f64s(&input["gen_v_pu"]),
    };
    let dc = case["dc"].as_bool().unwrap();
    let res = if dc { pf.dc(&topo, &inj) } else { pf.ac(&topo, &inj) };
    let converged = case["converged"].as_bool().unwrap();
    match (&res, converged) {
        (Ok(_), false) => panic!("{name} {label}: LightSim2Grid fails ({}) but we converged", case["error"]),
        (Err(e), true) => panic!("{name} {label}: LightSim2Grid converged but we failed: {e}"),
        (Err(_), false) => return,
        (Ok(_), true) => {}
    }
    let r = res.unwrap();
    let out = &case["output"];
    let cmp = |field: &str, ours: &[f64], tol: f64, acc: &mut f64| {
        let (d, i) = max_abs_diff(ours, &f64s(&out[field]));
        assert!(d <= tol, "{name} {label}: {field}[{i}] = {} vs LightSim2Grid {} (|diff| {d:.3e} > {tol:e})", ours[i], out[field][i]);
        *acc = acc.max(d);
    };
    // per-unit voltages: kV over the element's nominal voltage
    let pu = |kv: &[f64], subs: &[usize]| -> Vec<f64> { kv.iter().zip(subs).map(|(v, s)| v / net.sub_vn_kv[*s]).collect() };
    let ref_pu = |field: &str, subs: &[usize]| -> Vec<f64> { pu(&f64s(&out[field]), subs) };
    let lay = &net.layout;
    for (field, ours, subs) in [
        ("gen_v", &r.flows.gen_v, &lay.gen_to_subid),
        ("load_v", &r.flows.load_v, &lay.load_to_subid),
        ("v_or", &r.flows.v_or, &lay.line_or_to_subid),
        ("v_ex", &r.flows.v_ex, &lay.line_ex_to_subid),
    ] {
        let (d, i) = max_abs_diff(&pu(ours, subs), &ref_pu(field, subs));
        assert!(d <= 1e-5, "{name} {label}: {field}[{i}] differs by {d:.3e} pu");
        worst.vpu = worst.vpu.max(d);
    }
    cmp("rho", &r.rho(&net.thermal_limit_a), 1e-5, &mut worst.rho);
    for (field, ours) in [
        ("gen_p", &r.flows.gen_p),
        ("gen_q", &r.flows.gen_q),
        ("load_p", &r.flows.load_p),
        ("load_q", &r.flows.load_q),
        ("p_or", &r.flows.p_or),
        ("q_or", &r.flows.q_or),
        ("p_ex", &r.flows.p_ex),
        ("q_ex", &r.flows.q_ex),
    ] {
        cmp(field, ours, 1e-3, &mut worst.power);
    }
    for (field, ours) in [
        ("theta_or", &r.flows.theta_or),
        ("theta_ex", &r.flows.theta_ex),
        ("theta_gen", &r.flows.gen_theta),
        ("theta_load", &r.flows.load_theta),
    ] {
        cmp(field, ours, 1e-4, &mut worst.theta);
    }
}

fn run_env(name: &str) {
    let fx = fixture(&format!("powerflow_{name}.json.bz2"));
    let net = Arc::new(Network::from_env_dir(env_dir(name)).unwrap());
    check_structure(name, &net, &fx["structure"]);
    let mut pf = PowerFlow::new(net.clone());
    let mut worst = Worst { rho: 0.0, vpu: 0.0, power: 0.0, theta: 0.0 };
    let cases = fx["cases"].as_array().unwrap();
    let mut n_fail = 0;
    for case in cases {
        compare_case(name, &net, &mut pf, case, &mut worst);
        n_fail += !case["converged"].as_bool().unwrap() as usize;
    }
    eprintln!(
        "{name}: {} cases ({n_fail} failures reproduced), worst |diff|: rho {:.1e}, V {:.1e} pu, P/Q {:.1e} MW, theta {:.1e} deg",
        cases.len(),
        worst.rho,
        worst.vpu,
        worst.power,
        worst.theta
    );
}

#[test]
fn rte_case5_example_matches_lightsim2grid() {
    run_env("rte_case5_example");
}

#[test]
fn l2rpn_case14_sandbox_matches_lightsim2grid() {
    run_env("l2rpn_case14_sandbox");
}

#[test]
fn l2rpn_wcci_2020_matches_lightsim2grid() {
    run_env("l2rpn_wcci_2020");
}

#[test]
fn l2rpn_neurips_2020_track1_matches_lightsim2grid() {
    run_env("l2rpn_neurips_2020_track1");
}
