//! The demonstrator of SMAAC training (`python -m train --demo-prob`, the bindings'
//! `SmaacSim.demonstrator_goal`): the one-substation change with the lowest simulated step cost,
//! and its lookahead variant that plays the episode's own future (training data only).

use grid::{simulate, Action, Env, Observation, PowerFlow};

use crate::baselines::Reconnect;
use crate::candidates::{controllable_splits, split_changes};
use crate::goal::GoalSpace;
use crate::GridContext;

/// The one-substation change with the lowest simulated step cost (losses × marginal cost):
/// among the splits of [`crate::candidates::substation_splits`] ("all on bus 1" included) of every controllable
/// substation out of cooldown, those that are legal, keep the game going and keep max rho
/// below a safe level; none when no candidate is cheaper than doing nothing. Where surviving is
/// easy, the L2RPN score is won by losses; this is the demonstrator of `python -m train
/// --demo-prob` (see `tools/analysis/loss_splits.py`).
pub struct CheapestChange {
    ctx: GridContext,
    splits: Vec<(usize, Vec<Vec<i32>>)>,
    pf: PowerFlow,
}

impl CheapestChange {
    /// At most `cap` splits per substation.
    pub fn new(ctx: GridContext, space: &GoalSpace, cap: usize) -> CheapestChange {
        let net = &ctx.network;
        let splits = controllable_splits(net, space, cap);
        CheapestChange { pf: PowerFlow::new(net.clone()), ctx, splits }
    }

    /// Every change cheaper than doing nothing whose simulated max rho stays below
    /// `safe_rho`, cheapest first, with its step cost relative to doing nothing (negative).
    pub fn candidates(&mut self, obs: &Observation, safe_rho: f64) -> Vec<(Action, f64)> {
        let net = self.ctx.network.clone();
        let base = simulate(&net, &self.ctx.params, obs, &Action::do_nothing(), &mut self.pf);
        if base.done || base.score_cost <= 0.0 {
            return Vec::new();
        }
        let mut out = Vec::new();
        for action in split_changes(&net, obs, &self.splits) {
            let r = simulate(&net, &self.ctx.params, obs, &action, &mut self.pf);
            if r.done || r.info.refused() || r.obs.max_rho() >= safe_rho {
                continue;
            }
            let rel = (r.score_cost - base.score_cost) / base.score_cost;
            if rel < 0.0 {
                out.push((action, rel));
            }
        }
        out.sort_by(|a, b| a.1.total_cmp(&b.1));
        out
    }

    /// The cheapest change whose simulated max rho stays below `safe_rho`, and its step cost
    /// relative to doing nothing (negative).
    pub fn search(&mut self, obs: &Observation, safe_rho: f64) -> Option<(Action, f64)> {
        self.candidates(obs, safe_rho).into_iter().next()
    }

    /// Lookahead on the episode itself (training data only: it plays the future): the `top`
    /// cheapest changes, each kept for `horizon` steps of a copy of `env` with the reconnection
    /// rule, against the reconnection rule alone; the best that does better (survives longer,
    /// or as long at a lower summed cost), with its summed cost relative to the rule alone's.
    pub fn search_ahead(&mut self, env: &Env, safe_rho: f64, top: usize, horizon: usize) -> Option<(Action, f64)> {
        let obs = env.observation();
        let candidates: Vec<(Action, f64)> = self.candidates(obs, safe_rho).into_iter().take(top).collect();
        if candidates.is_empty() {
            return None;
        }
        let net = self.ctx.network.clone();
        let rollout = |first: &Action| -> (usize, f64) {
            let mut env = env.clone();
            let mut rule = Reconnect::new(net.clone());
            let (mut steps, mut cost) = (0, 0.0);
            let mut action = first.clone();
            while steps < horizon {
                let r = env.step(&action);
                steps += 1;
                cost += r.score_cost;
                if r.done {
                    // a game over ends the comparison: the shorter survivor loses
                    return (if r.info.game_over.as_ref().is_some_and(|g| g.is_failure()) { steps - 1 } else { usize::MAX }, cost);
                }
                action = rule.reconnection(&r.obs).unwrap_or_else(Action::do_nothing);
            }
            (usize::MAX, cost)
        };
        // longer survival first, then the lower summed cost
        let better = |a: (usize, f64), b: (usize, f64)| a.0 > b.0 || (a.0 == b.0 && a.1 < b.1);
        let base = rollout(&Action::do_nothing());
        let mut best: Option<(Action, (usize, f64))> = None;
        for (a, _) in candidates {
            let r = rollout(&a);
            if better(r, base) && best.as_ref().is_none_or(|(_, b)| better(r, *b)) {
                best = Some((a, r));
            }
        }
        best.map(|(a, (_, cost))| (a, cost / base.1 - 1.0))
    }
}
