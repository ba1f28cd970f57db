//! Baseline agents: do-nothing, the reconnection rule alone, and a greedy search over a
//! reduced action set with `simulate`.

use grid::{simulate, Action, Network, Observation, PowerFlow};

use crate::candidates::{controllable_splits, split_changes};
use crate::features::FeatureSpec;
use crate::goal::GoalSpace;
use crate::ranking::{best_over, Outcome};
use crate::reconnection::{first_reconnection, reconnections, LastBuses};
use crate::{Agent, AgentError, Decision, DecisionKind, GridContext, Reason};

pub(crate) fn plain_reason(kind: DecisionKind, obs: &Observation, hazard: bool) -> Reason {
    Reason {
        kind,
        hazard,
        max_rho: obs.max_rho(),
        goal_active: false,
        new_goal: false,
        queue_len: 0,
        simulated_max_rho: None,
        note: None,
        forecast: false,
    }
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
    last: LastBuses,
}

impl Reconnect {
    pub fn new(net: std::sync::Arc<Network>) -> Reconnect {
        Reconnect { features: FeatureSpec::unnormalised(&net), last: LastBuses::new(&net), net }
    }

    /// The reconnection to make now, if any: the first line that can come back.
    pub fn reconnection(&mut self, obs: &Observation) -> Option<Action> {
        self.last.observe(obs);
        first_reconnection(&self.net, obs, self.last.for_obs(obs), 0..self.net.n_line())
    }
}

impl Agent for Reconnect {
    fn name(&self) -> &str {
        "reconnect"
    }
    fn reset(&mut self) {
        self.last.reset();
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
    last: LastBuses,
}

impl GreedyTopology {
    pub fn new(ctx: GridContext, mask: usize, cap: usize, features: FeatureSpec) -> GreedyTopology {
        let net = &ctx.network;
        let splits = controllable_splits(net, &GoalSpace::new(net, mask, usize::MAX, 0.0), cap);
        let n_candidates: usize = splits.iter().map(|(_, v)| v.len()).sum::<usize>() + net.n_line();
        let mut pf = PowerFlow::new(net.clone());
        // keep every candidate's structure: the same candidates come back at the next step
        pf.options.cached_topologies = (n_candidates + 8).min(512);
        GreedyTopology { last: LastBuses::new(net), ctx, features, splits, pf }
    }

    pub fn reset(&mut self) {
        self.last.reset();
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
        split_changes(&net, obs, &self.splits)
            .into_iter()
            .map(|a| {
                let o = self.evaluate(obs, &a);
                (a, o)
            })
            .collect()
    }

    /// The best candidate if it beats `baseline` (doing nothing, simulated), else do-nothing;
    /// ranked by [`crate::ranking`].
    pub fn search(&mut self, obs: &Observation, baseline: Outcome) -> Decision {
        let net = self.ctx.network.clone();
        self.last.observe(obs);
        let mut candidates = split_changes(&net, obs, &self.splits);
        candidates.extend(reconnections(&net, obs, self.last.for_obs(obs)));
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
