//! `step` and `simulate` per bundled grid (`cargo bench -p grid --bench env`).
//! `tools/bench/env_vs_grid2op.py` compares a whole do-nothing episode with Grid2Op.

use std::hint::black_box;
use std::path::PathBuf;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use grid::{Action, Env, EnvSpec, ResetOptions};

const ENVS: [&str; 3] = ["rte_case5_example", "l2rpn_case14_sandbox", "l2rpn_wcci_2020"];

fn env_dir(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join("data").join(name)
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("env");
    for name in ENVS {
        let spec = Arc::new(EnvSpec::from_dir(env_dir(name)).expect("bundled env"));
        let net = spec.network.clone();
        // case5 chronic 13 is the one do-nothing survives
        let opts =
            ResetOptions { scenario: grid::Scenario::Index(if name == "rte_case5_example" { 13 } else { 0 }), ..ResetOptions::default() };
        let mut env = Env::new(spec.clone());
        env.reset(&opts).unwrap();
        let dn = Action::do_nothing();
        group.bench_function(format!("{name}/step_do_nothing"), |b| {
            b.iter(|| {
                let r = env.step(black_box(&dn));
                if r.done {
                    env.reset(&opts).unwrap();
                }
                black_box(r.reward)
            })
        });
        env.reset(&opts).unwrap();
        group.bench_function(format!("{name}/simulate_do_nothing"), |b| b.iter(|| black_box(env.simulate(black_box(&dn)).reward)));
        // a split of the largest substation, second half of its elements on bus 2
        let sub = (0..net.n_sub()).max_by_key(|&s| net.layout.sub_info[s]).unwrap();
        let n = net.layout.sub_info[sub];
        let buses: Vec<i32> = (0..n).map(|k| if k < n.div_ceil(2) { 1 } else { 2 }).collect();
        let split = Action::do_nothing().set_sub(&net, sub, &buses);
        group.bench_function(format!("{name}/simulate_bus_split"), |b| b.iter(|| black_box(env.simulate(black_box(&split)).reward)));
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
