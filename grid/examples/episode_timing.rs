//! Plays one do-nothing episode and prints, as JSON, the steps played and the median and
//! mean time of `step` (used by tools/bench/env_vs_grid2op.py).
//!
//!     episode_timing <env dir> <scenario> [maintenance file] [repeats]

use std::sync::Arc;
use std::time::Instant;

use grid::chronics::MaintenanceSource;
use grid::{Action, Env, EnvSpec, ResetOptions, Scenario};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let spec = Arc::new(EnvSpec::from_dir(&args[1]).expect("env"));
    let maintenance = match args.get(3).map(String::as_str) {
        Some("-") | None => MaintenanceSource::FromScenario,
        Some(f) => MaintenanceSource::File(f.into()),
    };
    let repeats: usize = args.get(4).map(|s| s.parse().unwrap()).unwrap_or(3);
    let opts = ResetOptions { scenario: Scenario::Name(args[2].clone()), maintenance, ..ResetOptions::default() };
    let mut env = Env::new(spec);
    // this shared machine runs slower for a while after it idled: warm up first
    let warm = Instant::now();
    env.reset(&opts).unwrap();
    while warm.elapsed().as_secs_f64() < 0.3 {
        if env.step(&Action::do_nothing()).done {
            env.reset(&opts).unwrap();
        }
    }
    let mut times = Vec::new();
    let mut steps = 0;
    let mut episode_medians = Vec::new();
    for _ in 0..repeats {
        let first = times.len();
        env.reset(&opts).unwrap();
        steps = 0;
        loop {
            let t = Instant::now();
            let r = env.step(&Action::do_nothing());
            times.push(t.elapsed().as_secs_f64() * 1e6);
            steps += 1;
            if r.done {
                break;
            }
        }
        let mut t = times[first..].to_vec();
        t.sort_by(f64::total_cmp);
        episode_medians.push(t[t.len() / 2]);
    }
    let mean = times.iter().sum::<f64>() / times.len() as f64;
    times.sort_by(f64::total_cmp);
    println!(
        "{}",
        serde_json::json!({"steps_played": steps, "median_step_us": times[times.len() / 2], "mean_step_us": mean,
                           "episode_medians_us": episode_medians})
    );
}
