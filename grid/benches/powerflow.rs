//! One AC power flow per bundled grid: with the topology unchanged since the last solve
//! (structure and symbolic LU reused), and right after a topology change (rebuilt).
//! `cargo bench -p grid --bench powerflow`; `tools/bench/powerflow_vs_lightsim.py` times
//! LightSim2Grid's `runpf` on the same states in the same run.

use std::hint::black_box;
use std::path::PathBuf;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use grid::{Injections, Network, PowerFlow};

const ENVS: [&str; 4] = ["rte_case5_example", "l2rpn_case14_sandbox", "l2rpn_wcci_2020", "l2rpn_neurips_2020_track1"];

fn env_dir(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join("data").join(name)
}

/// A topology with one substation split: the first substation with at least 4 elements gets
/// its second half on bus 2 (a state that still converges on every bundled grid).
fn split_topology(net: &Network) -> Vec<i32> {
    let mut topo = net.initial_topo_vect();
    let mut pf = PowerFlow::new(Arc::new(net.clone()));
    let inj = Injections::from_network(net);
    for sub in 0..net.n_sub() {
        let r = net.layout.sub_range(sub);
        if r.len() < 4 {
            continue;
        }
        let mut t = topo.clone();
        for b in &mut t[r.start + r.len() / 2..r.end] {
            *b = 2;
        }
        if pf.ac(&t, &inj).is_ok() {
            topo = t;
            break;
        }
    }
    topo
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("ac_powerflow");
    for name in ENVS {
        let net = Arc::new(Network::from_env_dir(env_dir(name)).expect("bundled env"));
        let inj = Injections::from_network(&net);
        let base = net.initial_topo_vect();
        let split = split_topology(&net);
        let mut pf = PowerFlow::new(net.clone());
        pf.ac(&base, &inj).expect("base case converges");
        group.bench_function(format!("{name}/same_topology"), |b| b.iter(|| black_box(pf.ac(black_box(&base), &inj).unwrap())));
        // every solve after a topology change: with one cached structure, each one rebuilds
        for (label, cache) in [("after_topology_change", 1), ("cached_topology_switch", grid::PfOptions::default().cached_topologies)] {
            pf.options.cached_topologies = cache;
            let mut flip = false;
            group.bench_function(format!("{name}/{label}"), |b| {
                b.iter(|| {
                    flip = !flip;
                    let t = if flip { &split } else { &base };
                    black_box(pf.ac(black_box(t), &inj).unwrap())
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
