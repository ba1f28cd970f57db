//! Baseline agents: do-nothing, the reconnection rule alone, and a greedy search over a
//! reduced action set with `simulate`.

use grid::{simulate, Action, Env, Network, Observation, PowerFlow};

use crate::features::FeatureSpec;
use crate::actions::target_change;
use crate::goal::GoalSpace;
use crate::ranking::{best_over, Outcome};
use crate::{Agent, AgentError, Decision, DecisionKind, GridContext, Reason};

pub(crate) fn plain_reason(kind: DecisionKind, obs: &Observation, hazard: bool) -> Reason {
    Reason { kind, hazard, max_rho: obs.max_rho(), goal_active: false, new_goal: false, queue_len: 0, simulated_max_rho: None, note: None, forecast: false }
}

/// Never acts.
#[derive(Debug, Default)]
pub struct DoNothing {
    features: Option<FeatureSpec>,
}

impl DoNothing {
    pub fn new(net: &Network) -> DoNothing {
        DoNothing { features: Some(FeatureSpec::unnormalised(net)) }
    }
}

impl Agent for DoNothing {
    fn name(&self) -> &str {
        "do-nothing"
    }
    fn reset(&mut self) {}
    fn act(&mut self, obs: &Observation) -> Result<Decision, AgentError> {
        let hazard = self.features.as_ref().is_some_and(|f| f.hazard(obs));
        Ok(Decision { action: Action::do_nothing(), reason: plain_reason(DecisionKind::DoNothing, obs, hazard) })
    }
}

/// SMAAC's reconnection rule alone: a line out, not in maintenance, out of cooldown, goes
/// back to its last buses (one per step). Every line is eligible here.
pub struct Reconnect {
    net: std::sync::Arc<Network>,
    features: FeatureSpec,
    last_topo: Vec<i32>,
}

impl Reconnect {
    pub fn new(net: std::sync::Arc<Network>) -> Reconnect {
        Reconnect { features: FeatureSpec::unnormalised(&net), last_topo: vec![1; net.dim_topo()], net }
    }

    /// The reconnection to make now, if any: the first line that can come back.
    pub fn reconnection(&mut self, obs: &Observation) -> Option<Action> {
        remember_buses(&mut self.last_topo, obs);
        reconnections(&self.net, obs, obs.last_topo.as_deref().unwrap_or(&self.last_topo)).into_iter().next()
    }
}

impl Agent for Reconnect {
    fn name(&self) -> &str {
        "reconnect"
    }
    fn reset(&mut self) {
        self.last_topo.iter_mut().for_each(|b| *b = 1);
    }
    fn act(&mut self, obs: &Observation) -> Result<Decision, AgentError> {
        let hazard = self.features.hazard(obs);
        Ok(match self.reconnection(obs) {
            Some(a) => Decision { action: a, reason: plain_reason(DecisionKind::Reconnect, obs, hazard) },
            None => Decision { action: Action::do_nothing(), reason: plain_reason(DecisionKind::DoNothing, obs, hazard) },
        })
    }
}

/// In hazard, `simulate` every candidate of a reduced action set and take the one with the
/// lowest max rho if it beats doing nothing. Candidates: for each controllable substation,
/// the splits (first element on bus 1, at least one line end on each bus) with the fewest
/// elements moved first, at most `cap` per substation, plus "all on bus 1"; and the
/// reconnection of each line that is out.
pub struct GreedyTopology {
    ctx: GridContext,
    features: FeatureSpec,
    /// Per controllable substation, its candidate buses (full substation vectors).
    splits: Vec<(usize, Vec<Vec<i32>>)>,
    pf: PowerFlow,
    last_topo: Vec<i32>,
}

impl GreedyTopology {
    pub fn new(ctx: GridContext, mask: usize, cap: usize, features: FeatureSpec) -> GreedyTopology {
        let net = &ctx.network;
        let splits = controllable_splits(net, &GoalSpace::new(net, mask, usize::MAX, 0.0), cap);
        let n_candidates: usize = splits.iter().map(|(_, v)| v.len()).sum::<usize>() + net.n_line();
        let mut pf = PowerFlow::new(net.clone());
        // keep every candidate's structure: the same candidates come back at the next step
        pf.options.cached_topologies = (n_candidates + 8).min(512);
        GreedyTopology { last_topo: vec![1; net.dim_topo()], ctx, features, splits, pf }
    }

    pub fn reset(&mut self) {
        self.last_topo.iter_mut().for_each(|b| *b = 1);
    }

    /// Number of topology candidates (before the per-step reconnections).
    pub fn n_candidates(&self) -> usize {
        self.splits.iter().map(|(_, v)| v.len()).sum()
    }

    /// What simulating `action` leads to ([`Outcome::REFUSED`] when it ends the game or is refused).
    pub fn evaluate(&mut self, obs: &Observation, action: &Action) -> Outcome {
        let r = simulate(&self.ctx.network, &self.ctx.params, obs, action, &mut self.pf);
        Outcome::of(obs, &r)
    }

    /// Every substation-split candidate (reconnections aside) with what simulating it leads
    /// to, in the search's order: what an imitation learner is taught from (train/clone.py).
    pub fn split_outcomes(&mut self, obs: &Observation) -> Vec<(Action, Outcome)> {
        let net = self.ctx.network.clone();
        split_changes(&net, obs, &self.splits).into_iter().map(|a| {
            let o = self.evaluate(obs, &a);
            (a, o)
        }).collect()
    }

    /// The best candidate if it beats `baseline` (doing nothing, simulated), else do-nothing;
    /// ranked by [`crate::ranking`].
    pub fn search(&mut self, obs: &Observation, baseline: Outcome) -> Decision {
        let net = self.ctx.network.clone();
        remember_buses(&mut self.last_topo, obs);
        let mut candidates = split_changes(&net, obs, &self.splits);
        candidates.extend(reconnections(&net, obs, obs.last_topo.as_deref().unwrap_or(&self.last_topo)));
        let outcomes: Vec<Outcome> = candidates.iter().map(|a| self.evaluate(obs, a)).collect();
        let hazard = self.features.hazard(obs);
        let n = candidates.len();
        match best_over(&baseline, outcomes) {
            Some((k, best)) => {
                let mut r = plain_reason(DecisionKind::Greedy, obs, hazard);
                r.simulated_max_rho = Some(best.max_rho);
                r.note = Some(format!("best of {n} candidates"));
                Decision { action: candidates.swap_remove(k), reason: r }
            }
            None => {
                let mut r = plain_reason(DecisionKind::DoNothing, obs, hazard);
                r.simulated_max_rho = Some(baseline.max_rho);
                r.note = Some(format!("none of {n} candidates beats doing nothing"));
                Decision { action: Action::do_nothing(), reason: r }
            }
        }
    }
}

impl Agent for GreedyTopology {
    fn name(&self) -> &str {
        "greedy"
    }
    fn reset(&mut self) {
        GreedyTopology::reset(self);
    }
    fn act(&mut self, obs: &Observation) -> Result<Decision, AgentError> {
        if !self.features.hazard(obs) {
            return Ok(Decision { action: Action::do_nothing(), reason: plain_reason(DecisionKind::DoNothing, obs, false) });
        }
        let baseline = self.evaluate(obs, &Action::do_nothing());
        Ok(self.search(obs, baseline))
    }
}

/// [`substation_splits`] of every substation of the goal space.
fn controllable_splits(net: &Network, space: &GoalSpace, cap: usize) -> Vec<(usize, Vec<Vec<i32>>)> {
    space.subs.iter().map(|&s| (s, substation_splits(net, s, cap))).collect()
}

/// The one-substation actions that move the grid to one of `splits` now: substations in
/// cooldown are skipped, disconnected line ends left alone, what is already in place dropped.
fn split_changes(net: &Network, obs: &Observation, splits: &[(usize, Vec<Vec<i32>>)]) -> Vec<Action> {
    let mut out = Vec::new();
    for (sub, options) in splits {
        if obs.time_before_cooldown_sub[*sub] > 0 {
            continue;
        }
        out.extend(options.iter().filter_map(|buses| target_change(net, obs, *sub, buses)));
    }
    out
}

/// Whether line `l` can be reconnected now: out, out of cooldown, not in maintenance.
pub(crate) fn can_reconnect(obs: &Observation, l: usize) -> bool {
    !obs.line_status[l] && obs.time_before_cooldown_line[l] == 0 && obs.time_next_maintenance[l] != 0
}

/// The action that puts line `l` back on its last buses (`last`, bus 1 where it has none).
pub(crate) fn reconnect_line(net: &Network, l: usize, last: &[i32]) -> Action {
    let lay = &net.layout;
    let bus = |p: usize| if last[p] > 0 { last[p] } else { 1 };
    let (o, e) = (lay.line_or_pos_topo_vect[l], lay.line_ex_pos_topo_vect[l]);
    Action::do_nothing().set_pos(net, o, bus(o)).set_pos(net, e, bus(e))
}

/// The reconnection of every line that [`can_reconnect`], in line order.
pub(crate) fn reconnections(net: &Network, obs: &Observation, last: &[i32]) -> Vec<Action> {
    (0..net.n_line()).filter(|&l| can_reconnect(obs, l)).map(|l| reconnect_line(net, l, last)).collect()
}

/// Record the bus of every connected element: where a line goes back when reconnected.
pub(crate) fn remember_buses(last: &mut [i32], obs: &Observation) {
    for (p, b) in obs.topo_vect.iter().enumerate() {
        if *b > 0 {
            last[p] = *b;
        }
    }
}

/// Bus vectors of a substation: all on bus 1, then splits with at least one line end on
/// each bus (no load or generator left alone), fewest elements on bus 2 first, at most `cap`.
pub fn substation_splits(net: &Network, sub: usize, cap: usize) -> Vec<Vec<i32>> {
    let n = net.layout.sub_info[sub];
    let lines = net.layout.line_or_to_subid.iter().filter(|s| **s == sub).count() + net.layout.line_ex_to_subid.iter().filter(|s| **s == sub).count();
    let mut out: Vec<Vec<i32>> = vec![vec![1; n]];
    if n < 2 || n > 24 {
        return out;
    }
    let mut masks: Vec<u32> = (1u32..(1u32 << (n - 1))).collect();
    masks.sort_by_key(|m| (m.count_ones(), *m));
    for m in masks {
        if out.len() > cap {
            break;
        }
        // element k (k >= 1) on bus 2 when bit k-1 is set; line ends are elements 0..lines
        let on2 = |k: usize| k >= 1 && m & (1 << (k - 1)) != 0;
        let lines_on2 = (0..lines).filter(|&k| on2(k)).count();
        let lines_on1 = lines - lines_on2;
        let n_on2 = (0..n).filter(|&k| on2(k)).count();
        if lines_on1 == 0 || lines_on2 == 0 || n_on2 < 2 || n - n_on2 < 2 {
            continue;
        }
        out.push((0..n).map(|k| if on2(k) { 2 } else { 1 }).collect());
    }
    out
}

/// The one-substation change with the lowest simulated step cost (losses × marginal cost):
/// among the splits of [`substation_splits`] ("all on bus 1" included) of every controllable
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
