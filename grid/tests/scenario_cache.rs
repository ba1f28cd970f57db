//! The scenario cache changes what a reset costs, never what it gives: resets with other seeds
//! (another maintenance draw of the same files) and the same seed again play the same episodes
//! as an env that reads every file each time.

mod common;

use std::sync::Arc;

use common::env_dir;
use grid::series_cache::SeriesCache;
use grid::{Action, Env, EnvSpec, ResetOptions, Scenario};

fn play(env: &mut Env, seed: u64, steps: usize) -> Vec<grid::Observation> {
    let opts = ResetOptions { scenario: Scenario::Index(0), seed, max_steps: Some(steps), ..Default::default() };
    let mut out = vec![env.reset(&opts).unwrap().clone()];
    for _ in 0..steps {
        let r = env.step(&Action::do_nothing());
        out.push(r.obs);
        if r.done {
            break;
        }
    }
    out
}

#[test]
fn cached_resets_play_the_episodes_of_fresh_reads() {
    let cached = Arc::new(EnvSpec::from_dir(env_dir("l2rpn_wcci_2020")).unwrap());
    let mut uncached_spec = (*cached).clone();
    uncached_spec.series_cache = Arc::new(SeriesCache::new(0));
    let (mut a, mut b) = (Env::new(cached.clone()), Env::new(Arc::new(uncached_spec)));
    for seed in [0, 1, 0] {
        let (ours, fresh) = (play(&mut a, seed, 30), play(&mut b, seed, 30));
        assert_eq!(ours, fresh, "seed {seed}");
    }
    let stats = cached.series_cache.stats();
    assert!(stats.misses > 0 && stats.hits >= 2 * stats.misses, "the files were read once, then reused: {stats:?}");
    assert!(stats.used_bytes > 0 && stats.used_bytes <= stats.budget_bytes);
}
