//! Times our AC power flow on states given as JSON (used by tools/bench/powerflow_vs_lightsim.py
//! so that both solvers see the same states in the same run). Prints JSON on stdout.
//!
//!     pf_timing <states.json> <repeats>
//!
//! states.json: {"env_dir": str, "topo_base": [int], "topo_split": [int],
//!               "load_p": [f], "load_q": [f], "gen_p": [f], "gen_v_pu": [f]}

use std::sync::Arc;
use std::time::Instant;

use grid::{Injections, Network, PowerFlow};
use serde_json::Value;

fn ints(v: &Value) -> Vec<i32> {
    v.as_array().expect("array").iter().map(|x| x.as_i64().expect("int") as i32).collect()
}
fn floats(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number")).collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let states: Value = serde_json::from_str(&std::fs::read_to_string(&args[1]).expect("states file")).expect("json");
    let repeats: usize = args.get(2).map(|s| s.parse().expect("repeats")).unwrap_or(2000);
    let net = Arc::new(Network::from_env_dir(states["env_dir"].as_str().unwrap()).expect("env"));
    let inj = Injections {
        load_p: floats(&states["load_p"]),
        load_q: floats(&states["load_q"]),
        gen_p: floats(&states["gen_p"]),
        gen_v_pu: floats(&states["gen_v_pu"]),
    };
    let base = ints(&states["topo_base"]);
    let split = ints(&states["topo_split"]);
    let mut pf = PowerFlow::new(net.clone());
    let first = pf.ac(&base, &inj).expect("base converges");
    let max_rho = first.rho(&net.thermal_limit_a).into_iter().fold(0.0, f64::max);
    // this shared machine runs slower for a while after it idled: warm up first
    let warm = Instant::now();
    while warm.elapsed().as_secs_f64() < 0.3 {
        std::hint::black_box(pf.ac(&base, &inj).unwrap());
    }
    let mut same = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let t = Instant::now();
        std::hint::black_box(pf.ac(&base, &inj).unwrap());
        same.push(t.elapsed().as_secs_f64() * 1e6);
    }
    // alternate two topologies: with a cache of one structure every solve rebuilds it
    // (symbolic analysis included); with the default cache both stay
    let alternate = |pf: &mut PowerFlow| -> f64 {
        let mut times = Vec::with_capacity(repeats);
        for i in 0..repeats {
            let topo = if i % 2 == 0 { &split } else { &base };
            let t = Instant::now();
            std::hint::black_box(pf.ac(topo, &inj).unwrap());
            times.push(t.elapsed().as_secs_f64() * 1e6);
        }
        median(times)
    };
    pf.options.cached_topologies = 1;
    let rebuild = alternate(&mut pf);
    pf.options.cached_topologies = grid::PfOptions::default().cached_topologies;
    let cached = alternate(&mut pf);
    println!(
        "{}",
        serde_json::json!({"same_topology_us": median(same), "after_topology_change_us": rebuild,
                           "cached_topology_switch_us": cached, "max_rho": max_rho, "iterations": first.iterations})
    );
}
