//! Reading an observation as the server gets it: Grid2Op's `obs.to_json()` text on the WCCI
//! grid, parsed to JSON and then to an `Observation` (`cargo bench -p grid --bench
//! observation_json`). What a request costs before its agent decides: through a `Value` tree
//! (parse_text + to_observation), or straight from the text (`from_grid2op_json_str`, what the
//! server does).

use std::hint::black_box;
use std::path::PathBuf;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use grid::{Env, EnvSpec, Observation, ResetOptions};

fn bench(c: &mut Criterion) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/l2rpn_wcci_2020");
    let spec = Arc::new(EnvSpec::from_dir(dir).expect("bundled env"));
    let net = spec.network.clone();
    let mut env = Env::new(spec.clone());
    env.reset(&ResetOptions::default()).unwrap();
    let text = env.observation().to_grid2op_json(&net, spec.obs_schema).to_string();
    let mut g = c.benchmark_group("observation_json");
    g.bench_function("wcci/parse_text", |b| b.iter(|| black_box(serde_json::from_str::<serde_json::Value>(black_box(&text)).unwrap())));
    let value: serde_json::Value = serde_json::from_str(&text).unwrap();
    g.bench_function("wcci/to_observation", |b| b.iter(|| black_box(Observation::from_grid2op_json(&net, black_box(&value)).unwrap())));
    g.bench_function("wcci/text_to_observation", |b| {
        b.iter(|| black_box(Observation::from_grid2op_json_str(&net, black_box(&text)).unwrap()))
    });
    g.bench_function("wcci/write_text", |b| b.iter(|| black_box(env.observation().to_grid2op_json(&net, spec.obs_schema).to_string())));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
