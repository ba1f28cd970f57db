//! What one step costs and earns, computed from its injections: the operational cost the
//! L2RPN 2020 score sums (losses and redispatch × the marginal cost, in Grid2Op's float32) and
//! SMAAC's training reward. Below
//! `env` (which reports both for every step) and `score` (which sums the costs).

use crate::network::Network;

/// SMAAC's training reward (`LossReward`): `(Σload / Σprod × 10 − 9) × 0.1`, about 0.01 a
/// step on a healthy grid; −1 on a game over, −0.5 on one after an illegal action.
pub fn loss_reward(load_p: &[f64], gen_p: &[f64]) -> f64 {
    let prod: f64 = gen_p.iter().sum();
    let load: f64 = load_p.iter().sum();
    if prod.abs() < 1e-9 {
        return -1.0;
    }
    (load / prod * 10.0 - 9.0) * 0.1
}

/// Highest marginal cost among the generators producing (Grid2Op's `p_t`).
pub fn marginal_cost(net: &Network, gen_p: &[f64]) -> f64 {
    net.gens.iter().zip(gen_p).filter(|(_, p)| **p > 0.0).map(|(g, _)| g.marginal_cost).fold(f64::NEG_INFINITY, f64::max).max(0.0)
}

/// numpy's `sum` of a float32 array: float32 accumulators, pairwise (blocks of 8 unrolled, 128
/// per leaf). Grid2Op keeps the score's costs and loads in float32 and sums them this way; the
/// same rounding makes the same score.
pub fn numpy_sum_f32(a: &[f32]) -> f32 {
    let n = a.len();
    if n < 8 {
        return a.iter().fold(0.0f32, |s, x| s + x);
    }
    if n <= 128 {
        let mut r = [0.0f32; 8];
        r.copy_from_slice(&a[..8]);
        let full = n - n % 8;
        for i in (8..full).step_by(8) {
            for j in 0..8 {
                r[j] += a[i + j];
            }
        }
        let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for x in &a[full..] {
            res += x;
        }
        return res;
    }
    let mut half = n / 2;
    half -= half % 8;
    numpy_sum_f32(&a[..half]) + numpy_sum_f32(&a[half..])
}

/// The float32 values of a float64 slice (what Grid2Op's observation holds).
pub fn as_f32(a: &[f64]) -> Vec<f32> {
    a.iter().map(|x| *x as f32).collect()
}

/// One step's operational cost as `L2RPNSandBoxScore` computes it, in float32 (storage at rest
/// and no curtailment cost nothing): (losses + |redispatch|) in MWh × the marginal cost.
pub fn step_cost(net: &Network, gen_p: &[f64], load_p: &[f64], actual_dispatch: &[f64], delta_minutes: f64) -> f64 {
    let dt_over_3600 = (delta_minutes * 60.0 / 3600.0) as f32;
    let p_t = marginal_cost(net, gen_p) as f32;
    let losses = (numpy_sum_f32(&as_f32(gen_p)) - numpy_sum_f32(&as_f32(load_p))) * dt_over_3600;
    let abs_dispatch: Vec<f32> = actual_dispatch.iter().map(|a| (*a as f32).abs()).collect();
    let c_redispatch = numpy_sum_f32(&abs_dispatch) * p_t * dt_over_3600;
    let c_loss = losses * p_t;
    (c_loss + c_redispatch) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numpy_sum_f32_is_numpys() {
        // numpy 2.4: np.array([0.1 * (k + 1) ** 1.5 for k in range(n)], dtype=np.float32).sum()
        let a = |n: usize| (0..n).map(|k| (0.1 * ((k + 1) as f64).powf(1.5)) as f32).collect::<Vec<f32>>();
        assert_eq!(numpy_sum_f32(&a(10)), 14.267231);
        assert_eq!(numpy_sum_f32(&a(300)), 62613.84375);
        assert_eq!(numpy_sum_f32(&a(1300)), 2439696.75);
    }

    #[test]
    fn loss_reward_is_small_on_a_healthy_grid() {
        let r = loss_reward(&[100.0], &[102.0]);
        assert!((r - (100.0 / 102.0 * 10.0 - 9.0) * 0.1).abs() < 1e-12);
    }
}
