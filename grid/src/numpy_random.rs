//! numpy's legacy `RandomState` (MT19937), for the draws Grid2Op makes from it: with it, a
//! seed here is the seed `env.seed(k)` / `env.reset(seed=k)` takes there (see
//! [`grid2op_maintenance_stream`]). The algorithms are numpy's `legacy` paths
//! (`_legacy_seeding`, `random_sample`, masked-rejection `randint` / `random_interval`,
//! `choice` with `p` by inverse CDF, `permutation` by a reversed Fisher-Yates shuffle);
//! MT19937 itself is the `rand_mt` crate's.

use rand_mt::Mt;

/// `np.iinfo(np.int32).max`: the bound of every seed Grid2Op hands on (`randint(max_int)`).
pub const MAX_INT32: u64 = 2_147_483_647;

#[derive(Debug, Clone)]
pub struct RandomState(Mt);

/// The smallest all-ones mask covering `v`.
fn mask_of(v: u64) -> u64 {
    let mut m = v;
    for s in [1, 2, 4, 8, 16, 32] {
        m |= m >> s;
    }
    m
}

impl RandomState {
    /// `np.random.RandomState(seed)` for an integer seed (numpy's `init_genrand`).
    pub fn new(seed: u32) -> RandomState {
        RandomState(Mt::new(seed))
    }

    fn next_u32(&mut self) -> u32 {
        self.0.next_u32()
    }

    /// A value in `0..=max` by masked rejection on 32-bit draws (`max` < 2^32).
    fn bounded(&mut self, max: u64) -> u64 {
        debug_assert!(max <= u32::MAX as u64);
        if max == 0 {
            return 0;
        }
        let mask = mask_of(max);
        loop {
            let v = self.next_u32() as u64 & mask;
            if v <= max {
                return v;
            }
        }
    }

    /// `randint(high)`: uniform in `0..high`, for `1 <= high <= 2^32`.
    pub fn randint(&mut self, high: u64) -> u64 {
        assert!((1..=1 << 32).contains(&high), "randint bound {high} outside [1, 2^32]");
        self.bounded(high - 1)
    }

    /// `random_sample()`: a double in [0, 1) from 53 random bits.
    pub fn random_sample(&mut self) -> f64 {
        let a = (self.next_u32() >> 5) as f64;
        let b = (self.next_u32() >> 6) as f64;
        (a * 67_108_864.0 + b) / 9_007_199_254_740_992.0
    }

    /// `choice([False, True], p=[1 - p, p], size=n)`.
    pub fn choice_bernoulli(&mut self, p: f64, n: usize) -> Vec<bool> {
        // the CDF as numpy builds it: cumsum, then divided by its last entry
        let c0 = 1.0 - p;
        let threshold = c0 / (c0 + p);
        (0..n).map(|_| self.random_sample() >= threshold).collect()
    }

    /// `permutation(n)`.
    pub fn permutation(&mut self, n: usize) -> Vec<usize> {
        let mut v: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let j = self.bounded(i as u64) as usize;
            v.swap(i, j);
        }
        v
    }

    /// `choice(len(p), p=p)`: the CDF as numpy builds it (cumsum, divided by its last entry),
    /// searched to the right of one `random_sample()`.
    pub fn choice_p(&mut self, p: &[f64]) -> usize {
        let mut cdf: Vec<f64> = p
            .iter()
            .scan(0.0, |acc, x| {
                *acc += x;
                Some(*acc)
            })
            .collect();
        let last = *cdf.last().expect("choice from an empty population");
        cdf.iter_mut().for_each(|c| *c /= last);
        let u = self.random_sample();
        cdf.partition_point(|c| *c <= u).min(p.len() - 1)
    }

    /// `geometric(p)` for `p` < 1/3 (numpy's legacy inversion: ceil(log1p(-U) / log(1 - p))).
    pub fn geometric(&mut self, p: f64) -> i64 {
        assert!(p > 0.0 && p < 1.0 / 3.0, "geometric({p}): only the inversion branch (p < 1/3) is implemented");
        ((-self.random_sample()).ln_1p() / (1.0 - p).ln()).ceil() as i64
    }

    /// `choice(n, replace=False, size=k)`: the first `k` of a permutation.
    pub fn choice_without_replacement(&mut self, n: usize, k: usize) -> Vec<usize> {
        let mut p = self.permutation(n);
        p.truncate(k);
        p
    }
}

/// The generator Grid2Op's random maintenance is drawn from after `env.seed(seed)` and the
/// next `reset`: the environment's generator seeds the chronics handler's, which seeds the
/// multi-folder's, which seeds the episode's data at `initialize` — each with `randint(max_int)`.
/// `seed` must fit Grid2Op's int32 seeds.
pub fn grid2op_maintenance_stream(seed: u64) -> Result<RandomState, String> {
    let mut s = grid2op_env_stream(seed)?.randint(MAX_INT32);
    for _ in 0..2 {
        s = RandomState::new(s as u32).randint(MAX_INT32);
    }
    Ok(RandomState::new(s as u32))
}

/// The environment's own generator after `env.seed(seed)`, which hands a `randint(max_int)`
/// seed on to each component in turn; `seed` must fit Grid2Op's int32 seeds.
pub fn grid2op_env_stream(seed: u64) -> Result<RandomState, String> {
    if seed > MAX_INT32 {
        return Err(format!("seed {seed} is above Grid2Op's largest seed {MAX_INT32}"));
    }
    Ok(RandomState::new(seed as u32))
}

#[cfg(test)]
mod tests {
    use super::*;

    // expected values printed by numpy 2.4 (np.random.RandomState)
    #[test]
    fn draws_equal_numpy_legacy_random_state() {
        let mut r = RandomState::new(0);
        assert_eq!([r.randint(MAX_INT32), r.randint(MAX_INT32), r.randint(MAX_INT32)], [209652396, 398764591, 924231285]);
        let mut r = RandomState::new(12345);
        assert_eq!(
            [r.random_sample(), r.random_sample(), r.random_sample()],
            [0.9296160928171479, 0.3163755545817859, 0.18391881167709445]
        );
        assert_eq!(RandomState::new(7).permutation(10), [8, 5, 0, 2, 1, 9, 7, 3, 6, 4]);
        assert_eq!(RandomState::new(7).choice_without_replacement(10, 4), [8, 5, 0, 2]);
        let t = [false, true, false, false, true, true, false, false, false, false, false, false];
        assert_eq!(RandomState::new(3).choice_bernoulli(0.3, 12), t);
        let mut r = RandomState::new(3);
        let p = [0.1, 0.2, 0.05, 0.15, 0.2, 0.1, 0.2];
        assert_eq!((0..5).map(|_| r.choice_p(&p)).collect::<Vec<_>>(), [4, 5, 1, 4, 6]);
        let mut r = RandomState::new(11);
        assert_eq!((0..6).map(|_| r.geometric(1.0 / 36.0)).collect::<Vec<_>>(), [8, 1, 23, 46, 20, 24]);
        assert_eq!((0..3).map(|_| r.geometric(1.0 / 240.0)).collect::<Vec<_>>(), [4, 161, 682]);
        let mut r = RandomState::new(2147483647);
        assert_eq!([r.randint(MAX_INT32), r.randint(5), r.randint(1 << 32)], [1689602031, 2, 2820341149]);
    }

    #[test]
    fn seeds_beyond_int32_are_refused() {
        assert!(grid2op_maintenance_stream(MAX_INT32).is_ok());
        assert!(grid2op_maintenance_stream(MAX_INT32 + 1).unwrap_err().contains("2147483647"));
    }
}
