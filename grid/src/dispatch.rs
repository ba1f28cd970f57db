//! Redispatching as Grid2Op 1.12's environment computes it (`BaseEnv._aux_apply_redisp`,
//! `_prepare_redisp`, `_make_redisp` and its `DefaultRedispatchSolver`).
//!
//! An agent asks for a change of a generator's output; the environment keeps a *target*
//! dispatch per generator and moves the *actual* dispatch towards it every step, within
//! pmin / pmax and the ramps, while the other dispatchable generators compensate so that the
//! dispatch sums to zero. Grid2Op finds that dispatch with scipy's SLSQP: the weighted least
//! squares distance to the targets of the generators ever redispatched (weights ∝ 1 / (ramp
//! up + ramp down)), from a start point that splits the change among the others. Here the same
//! problem is solved exactly: the optimum nearest to Grid2Op's start point. When the start
//! point is optimal (the targets are reachable within the bounds: SLSQP stops there at once)
//! the two agree to rounding; when a bound binds, the generators outside the objective can be
//! shared in many ways at the same cost and SLSQP's path picks one of them (see
//! `grid/tests/redispatch.rs` for how close the two are on scripted traces).

use crate::network::Network;
use crate::params::Parameters;

/// `BaseEnv._epsilon_poly`: the relaxation of the bounds.
const EPSILON: f64 = 1e-4;
/// `BaseEnv._tol_poly`: a dispatch further than this from its target (or not summing to 0)
/// is computed again.
const TOL: f64 = 1e-2;
/// Below this a redispatch amount is "none" (Grid2Op's 1e-7 everywhere).
const ZERO: f64 = 1e-7;

/// What the environment keeps from one step to the next.
#[derive(Debug, Clone, PartialEq)]
pub struct DispatchState {
    pub target: Vec<f64>,
    pub actual: Vec<f64>,
    /// Generators the agent has redispatched this episode (`_already_modified_gen`).
    pub modified: Vec<bool>,
}

impl DispatchState {
    pub fn zero(n_gen: usize) -> DispatchState {
        DispatchState { target: vec![0.0; n_gen], actual: vec![0.0; n_gen], modified: vec![false; n_gen] }
    }

    fn is_zero(&self) -> bool {
        self.target.iter().chain(&self.actual).all(|v| v.abs() <= ZERO)
    }
}

/// Why Grid2Op refuses a redispatch before solving (the action is replaced by do-nothing and
/// the target put back; not a game over).
fn refusal(net: &Network, params: &Parameters, state: &DispatchState, redispatch: &[f64], new_p: &[f64]) -> Option<String> {
    for (g, gen) in net.gens.iter().enumerate() {
        if state.target[g] > gen.pmax - gen.pmin {
            return Some(format!("redispatching: the target of generator {g} ({}) would be above pmax - pmin", gen.name));
        }
        if state.target[g] < gen.pmin - gen.pmax {
            return Some(format!("redispatching: the target of generator {g} ({}) would be below pmin - pmax", gen.name));
        }
    }
    if !params.ALLOW_DISPATCH_GEN_SWITCH_OFF {
        if let Some(g) = (0..net.n_gen()).find(|&g| redispatch.get(g).is_some_and(|r| r.abs() > 0.0) && new_p[g].abs() <= ZERO) {
            return Some(format!("redispatching: generator {g} ({}) is turned off", net.gens[g].name));
        }
    }
    None
}

/// Take the agent's redispatch into the target (`_get_already_modified_gen` +
/// `_prepare_redisp`). `Err(reason)` when Grid2Op refuses it: the amounts are taken back off
/// the target, and the generators stay marked as redispatched (as in Grid2Op).
pub fn add_redispatch(
    net: &Network,
    params: &Parameters,
    state: &mut DispatchState,
    redispatch: &[f64],
    new_p: &[f64],
) -> Result<(), String> {
    if redispatch.iter().all(|r| r.abs() <= ZERO) {
        return Ok(());
    }
    for (g, r) in redispatch.iter().enumerate() {
        if state.modified[g] {
            state.target[g] += r;
        } else if r.abs() > ZERO {
            state.target[g] = state.actual[g] + r;
        }
    }
    for (g, r) in redispatch.iter().enumerate() {
        if r.abs() > ZERO {
            state.modified[g] = true;
        }
    }
    match refusal(net, params, state, redispatch, new_p) {
        Some(reason) => {
            // Grid2Op takes the amounts back off (`_target_dispatch -= redisp`): a generator
            // redispatched for the first time keeps its actual dispatch as its target
            for (t, r) in state.target.iter_mut().zip(redispatch) {
                *t -= r;
            }
            Err(reason)
        }
        None => Ok(()),
    }
}

/// This step's actual dispatch (`_make_redisp`): `new_p` is the time series' production,
/// `prev_new_p` the previous step's. Unchanged when nothing is (or was) dispatched;
/// `Err(reason)` when no dispatch meets the bounds (a game over in Grid2Op).
pub fn solve(net: &Network, params: &Parameters, state: &mut DispatchState, new_p: &[f64], prev_new_p: &[f64]) -> Result<(), String> {
    if state.is_zero() {
        return Ok(());
    }
    if !params.ENV_DOES_REDISPATCHING {
        state.actual = state.target.clone();
        return Ok(());
    }
    let sum: f64 = state.actual.iter().sum();
    let mismatch = state.actual.iter().zip(&state.target).map(|(a, t)| (a - t).abs()).fold(0.0, f64::max);
    if sum.abs() < TOL && mismatch < TOL {
        return Ok(());
    }
    let ng = net.n_gen();
    let incr: Vec<f64> = (0..ng).map(|g| new_p[g] - prev_new_p[g]).collect();
    let mut part: Vec<bool> = (0..ng)
        .map(|g| net.gens[g].redispatchable() && (new_p[g] > 0.0 || state.actual[g].abs() >= ZERO || state.target[g] != state.actual[g]))
        .collect();
    if let Err(e) = feasible(net, &part, &incr, prev_new_p, &state.actual) {
        // Grid2Op lets every dispatchable generator take part when the rules allow it
        let all: Vec<bool> = net.gens.iter().map(|g| g.redispatchable()).collect();
        if params.IGNORE_MIN_UP_DOWN_TIME
            && params.ALLOW_DISPATCH_GEN_SWITCH_OFF
            && feasible(net, &all, &incr, prev_new_p, &state.actual).is_ok()
        {
            part = all;
        } else {
            return Err(e);
        }
    }
    let idx: Vec<usize> = (0..ng).filter(|&g| part[g]).collect();
    if idx.is_empty() {
        return Err("redispatching: no generator can take part".into());
    }
    let n = idx.len();
    let gen = |k: usize| &net.gens[idx[k]];
    // objective: the generators ever redispatched (all of them if none), towards their target
    let coeff: Vec<f64> = (0..n).map(|k| 1.0 / (gen(k).max_ramp_up + gen(k).max_ramp_down + EPSILON)).collect();
    let total: f64 = coeff.iter().sum();
    let w: Vec<f64> = coeff.iter().map(|c| c / total).collect();
    let want: Vec<f64> = idx.iter().map(|&g| state.target[g] - state.actual[g]).collect();
    let mut in_obj: Vec<bool> = idx.iter().map(|&g| state.modified[g]).collect();
    if !in_obj.iter().any(|m| *m) {
        in_obj = vec![true; n];
    }
    // bounds: pmin / pmax of the set-point, and the ramps counted with the time series' move
    let added = 0.5 * EPSILON;
    let (mut lo, mut hi) = (vec![0.0; n], vec![0.0; n]);
    for k in 0..n {
        let g = idx[k];
        let p_th = new_p[g] + state.actual[g];
        lo[k] = (gen(k).pmin - p_th).max(-gen(k).max_ramp_down - incr[g]) - added;
        hi[k] = (gen(k).pmax - p_th).min(gen(k).max_ramp_up - incr[g]) + added;
    }
    let x0 = start_point(state, &idx, &w);
    let x = nearest_optimum(&w, &want, &in_obj, &x0, &lo, &hi, 0.0).ok_or_else(|| {
        format!(
            "redispatching: no dispatch meets pmin / pmax and the ramps (the participating generators can move between {:.2} and {:.2} MW in all)",
            lo.iter().sum::<f64>(),
            hi.iter().sum::<f64>()
        )
    })?;
    for (k, &g) in idx.iter().enumerate() {
        state.actual[g] += x[k];
    }
    Ok(())
}

/// `_check_feasibility`: can the participating generators absorb the time series' move?
fn feasible(net: &Network, part: &[bool], incr: &[f64], prev_set_point: &[f64], actual: &[f64]) -> Result<(), String> {
    let (mut up, mut down, mut moved) = (0.0, 0.0, 0.0);
    for (g, gen) in net.gens.iter().enumerate() {
        if !part[g] {
            continue;
        }
        let set_point = prev_set_point[g] + actual[g];
        down += (gen.pmin - set_point).max(-gen.max_ramp_down);
        up += (gen.pmax - set_point).min(gen.max_ramp_up);
        moved += incr[g];
    }
    if moved > up {
        return Err(format!("redispatching: the time series ask the generators for {moved:.2} MW more, they can give {up:.2}"));
    }
    if moved < down {
        return Err(format!("redispatching: the time series ask the generators for {:.2} MW less, they can give {:.2}", -moved, -down));
    }
    Ok(())
}

/// Grid2Op's start point: the remaining change of the targeted generators, the rest split
/// among the others in proportion to their ramps (so that it sums to 0); all back to 0 when
/// nothing is targeted.
fn start_point(state: &DispatchState, idx: &[usize], w: &[f64]) -> Vec<f64> {
    let n = idx.len();
    let mut x0 = vec![0.0; n];
    if state.target.iter().any(|t| t.abs() >= ZERO) || state.modified.iter().any(|m| *m) {
        for (k, &g) in idx.iter().enumerate() {
            if state.target[g].abs() >= ZERO || state.modified[g] {
                x0[k] = state.target[g] - state.actual[g];
            }
        }
        let adjust: Vec<bool> = x0.iter().map(|x| x.abs() <= ZERO).collect();
        if adjust.iter().any(|a| *a) {
            let init: f64 = x0.iter().sum();
            let mut denom: f64 = (0..n).filter(|&k| adjust[k]).map(|k| 1.0 / w[k]).sum();
            if denom <= 1e-2 {
                denom = 1.0;
            }
            for k in 0..n {
                if adjust[k] {
                    x0[k] = -init / (w[k] * denom);
                }
            }
        }
    } else {
        for (k, &g) in idx.iter().enumerate() {
            x0[k] = -state.actual[g];
        }
    }
    x0
}

/// argmin Σ_{k in obj} w_k (x_k − want_k)² over lo ≤ x ≤ hi, Σ x = sum; among the optima the
/// one nearest to `x0` (a tiny proximal term selects it). `None` when the bounds cannot meet
/// the sum. Solved on the multiplier of the sum constraint: every x_k is a clamped affine
/// function of it, the sum is monotone, bisection brackets the pieces and the last piece is
/// solved exactly.
fn nearest_optimum(w: &[f64], want: &[f64], obj: &[bool], x0: &[f64], lo: &[f64], hi: &[f64], sum: f64) -> Option<Vec<f64>> {
    let n = w.len();
    // a generator whose bounds cross (its set-point beyond pmin / pmax by more than a ramp: a
    // hand-made observation can say so), or a NaN, has no dispatch either
    if (0..n).any(|k| !(lo[k] <= hi[k])) || lo.iter().sum::<f64>() > sum + 1e-9 || hi.iter().sum::<f64>() < sum - 1e-9 {
        return None;
    }
    const PROX: f64 = 1e-9;
    // x_k(λ) = clamp(c_k + λ / s_k, lo_k, hi_k)
    let s: Vec<f64> = (0..n).map(|k| 2.0 * (if obj[k] { w[k] } else { 0.0 } + PROX)).collect();
    let c: Vec<f64> = (0..n).map(|k| if obj[k] { (w[k] * want[k] + PROX * x0[k]) / (w[k] + PROX) } else { x0[k] }).collect();
    let x_of = |lam: f64| -> Vec<f64> { (0..n).map(|k| (c[k] + lam / s[k]).clamp(lo[k], hi[k])).collect() };
    // each x_k leaves its bounds between λ = (lo_k − c_k) s_k and (hi_k − c_k) s_k
    let (mut a, mut b) = (0.0f64, 0.0f64);
    for k in 0..n {
        a = a.min((lo[k] - c[k]) * s[k]);
        b = b.max((hi[k] - c[k]) * s[k]);
    }
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        if x_of(m).iter().sum::<f64>() < sum {
            a = m;
        } else {
            b = m;
        }
    }
    // the generators strictly inside their bounds take the rest: Σ_free (c_k + λ / s_k) = rest
    let mid = x_of(0.5 * (a + b));
    let free: Vec<bool> = (0..n).map(|k| mid[k] > lo[k] && mid[k] < hi[k]).collect();
    let fixed: f64 = (0..n).filter(|&k| !free[k]).map(|k| mid[k]).sum();
    let inv: f64 = (0..n).filter(|&k| free[k]).map(|k| 1.0 / s[k]).sum();
    if inv == 0.0 {
        return Some(mid);
    }
    let base: f64 = (0..n).filter(|&k| free[k]).map(|k| c[k]).sum();
    let lam = (sum - fixed - base) / inv;
    Some((0..n).map(|k| if free[k] { (c[k] + lam / s[k]).clamp(lo[k], hi[k]) } else { mid[k] }).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reachable_target_is_the_start_point() {
        // one generator asked +5, the two others share −5 in proportion to 1 / w
        let w = [0.5, 0.25, 0.25];
        let x0 = [5.0, -2.5, -2.5];
        let x = nearest_optimum(&w, &[5.0, 0.0, 0.0], &[true, false, false], &x0, &[-10.0; 3], &[10.0; 3], 0.0).unwrap();
        for k in 0..3 {
            assert!((x[k] - x0[k]).abs() < 1e-6, "{x:?}");
        }
    }

    #[test]
    fn a_binding_ramp_keeps_the_sum_and_the_bounds() {
        // +8 asked, but the others can only go down by 3 each: 6 in all
        let w = [0.4, 0.3, 0.3];
        let lo = [-10.0, -3.0, -3.0];
        let x = nearest_optimum(&w, &[8.0, 0.0, 0.0], &[true, false, false], &[8.0, -4.0, -4.0], &lo, &[10.0; 3], 0.0).unwrap();
        assert!(x.iter().sum::<f64>().abs() < 1e-9, "{x:?}");
        assert!((x[0] - 6.0).abs() < 1e-6 && (x[1] + 3.0).abs() < 1e-6 && (x[2] + 3.0).abs() < 1e-6, "{x:?}");
    }

    #[test]
    fn bounds_that_cannot_meet_the_sum_have_no_dispatch() {
        assert!(nearest_optimum(&[0.5, 0.5], &[0.0, 0.0], &[true, true], &[0.0, 0.0], &[1.0, 1.0], &[2.0, 2.0], 0.0).is_none());
        // crossed or NaN bounds: no dispatch, no panic
        assert!(nearest_optimum(&[0.5, 0.5], &[0.0, 0.0], &[true, true], &[0.0, 0.0], &[1.0, -1.0], &[-1.0, 1.0], 0.0).is_none());
        assert!(nearest_optimum(&[0.5, 0.5], &[0.0, 0.0], &[true, true], &[0.0, 0.0], &[f64::NAN, -1.0], &[1.0, 1.0], 0.0).is_none());
    }

    #[test]
    fn among_equal_optima_the_nearest_to_the_start_point() {
        // only generator 0 is in the objective and it reaches its target; 1 and 2 are free
        // to share −4 any way: the start point's split is kept
        let x =
            nearest_optimum(&[0.5, 0.25, 0.25], &[4.0, 0.0, 0.0], &[true, false, false], &[4.0, -1.0, -3.0], &[-10.0; 3], &[10.0; 3], 0.0)
                .unwrap();
        assert!((x[1] + 1.0).abs() < 1e-6 && (x[2] + 3.0).abs() < 1e-6, "{x:?}");
    }
}
