//! What one step costs and earns, computed from its injections: the operational cost the
//! L2RPN 2020 score sums (losses and redispatch × the marginal cost, in Grid2Op's float32) and
//! SMAAC's training reward. Below
//! `env` (which reports both for every step) and `score` (which sums the costs).

use crate::network::Network;
use crate::numpy_sum::numpy_sum;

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

/// The float32 values of a float64 slice (what Grid2Op's observation holds).
pub fn as_f32(a: &[f64]) -> Vec<f32> {
    a.iter().map(|x| *x as f32).collect()
}

/// One step's operational cost as `L2RPNSandBoxScore` computes it, in float32 (storage at rest
/// and no curtailment cost nothing): (losses + |redispatch|) in MWh × the marginal cost.
pub fn step_cost(net: &Network, gen_p: &[f64], load_p: &[f64], actual_dispatch: &[f64], delta_minutes: f64) -> f64 {
    let dt_over_3600 = (delta_minutes * 60.0 / 3600.0) as f32;
    let p_t = marginal_cost(net, gen_p) as f32;
    let losses = (numpy_sum(&as_f32(gen_p)) - numpy_sum(&as_f32(load_p))) * dt_over_3600;
    let abs_dispatch: Vec<f32> = actual_dispatch.iter().map(|a| (*a as f32).abs()).collect();
    let c_redispatch = numpy_sum(&abs_dispatch) * p_t * dt_over_3600;
    let c_loss = losses * p_t;
    (c_loss + c_redispatch) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loss_reward_is_small_on_a_healthy_grid() {
        let r = loss_reward(&[100.0], &[102.0]);
        assert!((r - (100.0 / 102.0 * 10.0 - 9.0) * 0.1).abs() < 1e-12);
    }
}
