//! The competition agent (`competition`): SMAAC's policy and rule layer, checked and completed
//! by one-step search with `simulate`, as an L2RPN submission runs within the time budget.
//!
//! Every step the rule layer (with the policy when there is one) proposes an action. The agent
//! searches when the grid is in hazard now, when doing nothing would put it in hazard at the
//! next step, or when a scheduled maintenance within `maintenance_lookahead` steps would (the
//! grid is then simulated as if those lines went out at the next step, so the agent prepares
//! while the line is still in). The search simulates, from that state: the proposal (a new
//! goal's first CAPA step is also judged by its whole goal topology at once), the legal
//! reconnections and the first `table_size` topologies of the model folder's `actions.json`
//! (mined on training scenarios, see [`crate::actions`]) and, with `goal_space_splits`, the
//! splits of the policy's goal-space substations the table lacks (what `greedy` searches); it plays the best by
//! [`crate::ranking`] if it beats doing nothing, and drops the goal when the proposal lost.
//! Outside a search, a proposal that `simulate` shows ending the game, or bringing a hazard
//! that doing nothing avoids, is replaced by doing nothing. Deterministic: candidates come in a
//! fixed order and ties go to the earlier one.
//!
//! Without a policy and with every split of every substation as its table, the same agent is
//! the search expert that mines the table (`grid-eval mine-actions`).

use std::sync::Arc;

use grid::{simulate, Action, Network, Observation, Parameters, PowerFlow, StepResult};

use crate::baselines::plain_reason;
use crate::candidates::{every_split, substation_splits, TableEntry};
use crate::features::FeatureSpec;
use crate::goal::sub_action;
use crate::maintenance::maintenance_ahead;
use crate::ranking::{best_over, Outcome};
use crate::reconnection::{first_reconnection, reconnections, LastBuses};
use crate::recovery::back_to_bus_1;
use crate::{Agent, AgentError, Decision, DecisionKind, GridContext, SmaacAgent};

/// What the search covers (`settings` of `actions.json`, chosen on validation scenarios).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompetitionConfig {
    /// Table entries simulated per search (the table's order: most chosen first).
    pub table_size: usize,
    /// A maintenance starting within this many steps is prepared for; 1 (or 0) leaves only
    /// the next step's, which every simulation shows anyway.
    pub maintenance_lookahead: i32,
    /// Whether the SMAAC policy proposes (else the reconnection rule alone does).
    #[serde(default = "yes")]
    pub policy: bool,
    /// Recovery (off when absent): with nothing else to do, put one split substation back on
    /// bus 1 when the simulated max rho after it stays below this and no trouble is seen,
    /// neither at the next step nor with the maintenance of the lookahead.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recovery_rho: Option<f64>,
    /// Also simulated at a search: the splits of the policy's goal-space substations, at most
    /// this many each (fewest elements on bus 2 first, `greedy`'s candidates) that the table
    /// lacks; 0 (absent): the table alone.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub goal_space_splits: usize,
    /// While doing nothing keeps every line within its limit (simulated max rho below 1), a
    /// search's choice is played only if it lowers the simulated max rho by at least this
    /// much; else the agent does nothing. Without it the search moves a substation for any
    /// gain above the ranking's tolerance, step after step, and the splits pile up into a
    /// grid that one trip cascades through. 0 (absent): any gain.
    #[serde(default, skip_serializing_if = "is_zero_f64")]
    pub min_gain: f64,
    /// While doing nothing is safe (its simulated max rho below this, at the next step and
    /// with the lines of the maintenance lookahead out), the agent plays only what lowers the
    /// expected cost: a reconnection, else a return to bus 1 (`recovery_rho`), else nothing;
    /// no search and no policy goal. Where do-nothing survives, the L2RPN score is a contest
    /// of losses, and every split made "just in case" raises them. Absent: search at hazard.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub safe_rho: Option<f64>,
    /// Also searched: each redispatchable generator up or down by its ramp (Grid2Op spreads
    /// the opposite over the others); what topology cannot relieve, a few steps of redispatch
    /// may. Redispatch costs every step it is held (the L2RPN cost counts |dispatch|), so
    /// while doing nothing is safe the targets go back towards zero, by ramps.
    #[serde(default, skip_serializing_if = "is_false")]
    pub redispatch: bool,
    /// A maintenance ahead is prepared for only when doing nothing with its lines out would
    /// bring the simulated max rho to this or above (or end the game); a milder overload is
    /// left to the search when it comes, since do-nothing often rides it out and every split
    /// held until then costs losses. Absent: prepare for any hazard the maintenance brings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prepare_rho: Option<f64>,
    /// A mild overload is waited out: while doing nothing keeps the simulated max rho below
    /// this, every overloaded line can stay so one more step before the rules trip it
    /// (`NB_TIMESTEP_OVERFLOW_ALLOWED`), and the maintenance ahead brings no hazard, the agent
    /// acts as if doing nothing were safe; it searches on the last step the rules allow.
    /// Overloads of a few percent often clear by themselves within those steps, and the split
    /// that would have cleared them costs losses for as long as it is held. Absent: search at
    /// the first overload.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub overflow_patience: Option<f64>,
}

fn is_false(b: &bool) -> bool {
    !*b
}

/// Each redispatchable generator moved up and down by its ramp, where its limits leave room
/// (a move the rules refuse is refused again by `simulate`).
pub fn redispatch_moves(net: &Network, obs: &Observation) -> Vec<Action> {
    let mut out = Vec::new();
    for (g, gen) in net.gens.iter().enumerate() {
        if !gen.redispatchable() || gen.max_ramp_up <= 0.0 {
            continue;
        }
        let p = obs.gen_p_target[g];
        let up = gen.max_ramp_up.min(gen.pmax - p);
        let down = gen.max_ramp_down.min(p - gen.pmin);
        if up > 1e-3 {
            out.push(Action::do_nothing().redispatch_gen(net, g, up));
        }
        if down > 1e-3 {
            out.push(Action::do_nothing().redispatch_gen(net, g, -down));
        }
    }
    out
}

/// The redispatch that takes every target back towards zero by at most its ramp; `None`
/// when nothing is redispatched.
pub fn release_redispatch(net: &Network, obs: &Observation) -> Option<Action> {
    let mut a = Action::do_nothing();
    let mut any = false;
    for (g, gen) in net.gens.iter().enumerate() {
        let t = obs.target_dispatch.get(g).copied().unwrap_or(0.0);
        if t.abs() > 1e-6 {
            let step = if t > 0.0 { -t.min(gen.max_ramp_down) } else { (-t).min(gen.max_ramp_up) };
            a = a.redispatch_gen(net, g, step);
            any = true;
        }
    }
    any.then_some(a)
}

fn yes() -> bool {
    true
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

fn is_zero_f64(x: &f64) -> bool {
    *x == 0.0
}

impl Default for CompetitionConfig {
    fn default() -> Self {
        CompetitionConfig {
            table_size: 100,
            maintenance_lookahead: 24,
            policy: true,
            recovery_rho: None,
            goal_space_splits: 0,
            min_gain: 0.0,
            safe_rho: None,
            redispatch: false,
            prepare_rho: None,
            overflow_patience: None,
        }
    }
}

/// Where a candidate comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Source {
    Proposal,
    Reconnection,
    Table(usize),
    GoalSpaceSplit(usize),
    Redispatch,
}

pub struct Competition {
    ctx: GridContext,
    features: FeatureSpec,
    policy: Option<SmaacAgent>,
    table: Vec<TableEntry>,
    /// The goal space's splits the searched part of the table lacks (`goal_space_splits`).
    goal_splits: Vec<TableEntry>,
    cfg: CompetitionConfig,
    pf: PowerFlow,
    /// The rules with any number of substations per action: a goal topology judged at once.
    goal_params: Parameters,
    last: LastBuses,
    /// Per table entry, how often this agent chose it (the mining statistic).
    wins: Vec<u64>,
    searches: u64,
}

impl Competition {
    /// `policy`: SMAAC (its rule layer, goal and CAPA) proposes; without it the proposal is
    /// the reconnection rule alone. `features` gives the hazard threshold.
    pub fn new(
        ctx: GridContext,
        features: FeatureSpec,
        policy: Option<SmaacAgent>,
        table: Vec<TableEntry>,
        cfg: CompetitionConfig,
    ) -> Competition {
        let policy = policy.filter(|_| cfg.policy);
        let net = ctx.network.clone();
        let searched = &table[..cfg.table_size.min(table.len())];
        let goal_splits: Vec<TableEntry> = match (&policy, cfg.goal_space_splits) {
            (Some(p), cap) if cap > 0 => p
                .core()
                .goal_space
                .subs
                .iter()
                .flat_map(|&sub| substation_splits(&net, sub, cap).into_iter().map(move |buses| TableEntry { sub, buses, wins: 0 }))
                .filter(|e| !searched.iter().any(|t| t.sub == e.sub && t.buses == e.buses))
                .collect(),
            _ => Vec::new(),
        };
        let mut pf = PowerFlow::new(net.clone());
        // keep every candidate's structure: the same candidates come back at the next step
        pf.options.cached_topologies = (searched.len() + goal_splits.len() + net.n_line() + 8).min(1024);
        let mut goal_params = ctx.params.clone();
        goal_params.MAX_SUB_CHANGED = net.n_sub() as i32;
        let wins = vec![0; table.len()];
        Competition { last: LastBuses::new(&net), ctx, features, policy, table, goal_splits, cfg, pf, goal_params, wins, searches: 0 }
    }

    /// The search expert of the mining run: no policy, every split (at most `cap` per
    /// substation, fewest elements on bus 2 first) of every substation as the table.
    pub fn expert(ctx: GridContext, features: FeatureSpec, cap: usize, maintenance_lookahead: i32) -> Competition {
        let table = every_split(&ctx.network, cap);
        let cfg = CompetitionConfig {
            table_size: table.len(),
            maintenance_lookahead,
            policy: false,
            recovery_rho: None,
            goal_space_splits: 0,
            min_gain: 0.0,
            safe_rho: None,
            redispatch: false,
            prepare_rho: None,
            overflow_patience: None,
        };
        Competition::new(ctx, features, None, table, cfg)
    }

    pub fn table(&self) -> &[TableEntry] {
        &self.table
    }

    /// The goal space's splits searched beside the table (`goal_space_splits`).
    pub fn goal_space_candidates(&self) -> &[TableEntry] {
        &self.goal_splits
    }

    /// Per table entry, the searches that chose it since this agent was made.
    pub fn wins(&self) -> &[u64] {
        &self.wins
    }

    /// Searches made since this agent was made.
    pub fn searches(&self) -> u64 {
        self.searches
    }

    fn net(&self) -> Arc<Network> {
        self.ctx.network.clone()
    }

    /// The outcome of `action` from `obs`, and whether it is in trouble: the grid it leads to
    /// is in hazard, or the action ends the game (or is refused).
    fn evaluate(&mut self, obs: &Observation, action: &Action) -> (Outcome, bool) {
        let (_, o, trouble) = self.simulated(obs, action);
        (o, trouble)
    }

    /// [`Self::evaluate`] with the simulated step itself.
    fn simulated(&mut self, obs: &Observation, action: &Action) -> (StepResult, Outcome, bool) {
        let r = simulate(&self.ctx.network, &self.ctx.params, obs, action, &mut self.pf);
        let o = Outcome::of(obs, &r);
        let trouble = !o.max_rho.is_finite() || self.features.hazard(&r.obs);
        (r, o, trouble)
    }

    /// The reconnection rule, when there is no policy: the first line that can come back.
    fn rule(&self, obs: &Observation) -> Decision {
        let net = &self.ctx.network;
        match first_reconnection(net, obs, self.last.for_obs(obs), 0..net.n_line()) {
            Some(action) => Decision { action, reason: plain_reason(DecisionKind::Reconnect, obs, false) },
            None => Decision { action: Action::do_nothing(), reason: plain_reason(DecisionKind::DoNothing, obs, false) },
        }
    }

    /// The whole goal of a proposal that starts one: its first step and the substations CAPA
    /// has queued, as one action.
    fn goal_topology(&self, obs: &Observation, first: &Action) -> Option<Action> {
        let core = self.policy.as_ref()?.core();
        let net = self.net();
        let mut a = first.clone();
        for t in core.pending() {
            let step = sub_action(&net, obs, t);
            a = a.set_sub(&net, t.sub, &step.set_bus[net.layout.sub_range(t.sub)]);
        }
        Some(a)
    }

    /// With nothing else to do: the safest return of a split substation to bus 1, if its
    /// simulated max rho stays below the recovery threshold and it brings no trouble, now or
    /// with the lines of the maintenance lookahead out.
    fn recovery(&mut self, obs: &Observation, ahead: Option<&Observation>) -> Option<Decision> {
        let limit = self.cfg.recovery_rho?;
        let mut best: Option<(Action, f64)> = None;
        for action in back_to_bus_1(&self.ctx.network, obs) {
            // the maintenance ahead must stay below the threshold too, not just out of hazard:
            // else a substation prepared for it goes back at once and is split again
            let Some(o) = self.holds_below(obs, ahead, &action, limit, best.as_ref().map(|(_, b)| *b)) else { continue };
            best = Some((action, o.max_rho));
        }
        let (action, rho) = best?;
        let mut r = plain_reason(DecisionKind::Recover, obs, false);
        r.simulated_max_rho = Some(rho);
        Some(Decision { action, reason: r })
    }

    /// Outside a search: the proposal unless it ends the game or brings a hazard that doing
    /// nothing avoids; recovery when there is nothing to do.
    fn checked(&mut self, obs: &Observation, ahead: Option<&Observation>, mut proposal: Decision, nothing_trouble: bool) -> Decision {
        if proposal.action.is_do_nothing() {
            return if proposal.reason.goal_active { proposal } else { self.recovery(obs, ahead).unwrap_or(proposal) };
        }
        let (o, trouble) = self.evaluate(obs, &proposal.action);
        proposal.reason.simulated_max_rho = o.max_rho.is_finite().then_some(o.max_rho);
        if !trouble || (o.max_rho.is_finite() && nothing_trouble) {
            return proposal;
        }
        self.abandon(&proposal);
        let mut r = plain_reason(DecisionKind::DoNothing, obs, false);
        r.note = Some(format!(
            "{} refused: simulated {}",
            proposal.reason.kind.as_str(),
            if o.max_rho.is_finite() { "hazard" } else { "game over or illegal" }
        ));
        Decision { action: Action::do_nothing(), reason: r }
    }

    /// While doing nothing is safe: the proposal if it reconnects a line and brings no
    /// trouble, else the best reconnection that brings none, else a return to bus 1, else
    /// nothing. A goal the policy proposed is dropped.
    fn while_safe(&mut self, obs: &Observation, ahead: Option<&Observation>, proposal: Decision) -> Decision {
        if proposal.reason.kind == DecisionKind::Reconnect {
            let (o, trouble) = self.evaluate(obs, &proposal.action);
            if !trouble {
                let mut d = proposal;
                d.reason.simulated_max_rho = Some(o.max_rho);
                return d;
            }
        }
        self.abandon(&proposal);
        let net = self.net();
        let mut best: Option<(Action, Outcome)> = None;
        for a in reconnections(&net, obs, self.last.for_obs(obs)) {
            let (o, trouble) = self.evaluate(obs, &a);
            if !trouble && best.as_ref().is_none_or(|(_, b)| o.better_than(b)) {
                best = Some((a, o));
            }
        }
        if let Some((action, o)) = best {
            let mut r = plain_reason(DecisionKind::Reconnect, obs, false);
            r.simulated_max_rho = Some(o.max_rho);
            return Decision { action, reason: r };
        }
        if let Some(d) = self.release(obs, ahead) {
            return d;
        }
        if let Some(d) = self.recovery(obs, ahead) {
            return d;
        }
        let mut r = plain_reason(DecisionKind::DoNothing, obs, self.features.hazard(obs));
        if !proposal.action.is_do_nothing() {
            r.note = Some(format!("{} not played: doing nothing is safe", proposal.reason.kind.as_str()));
        }
        Decision { action: Action::do_nothing(), reason: r }
    }

    /// The outcome of `action` if it brings no trouble and keeps the simulated max rho below
    /// `limit` (and below `better_than`, when given) now, and below `limit` with the lines of
    /// the maintenance ahead out; `None` otherwise.
    fn holds_below(
        &mut self,
        obs: &Observation,
        ahead: Option<&Observation>,
        action: &Action,
        limit: f64,
        better_than: Option<f64>,
    ) -> Option<Outcome> {
        let (o, trouble) = self.evaluate(obs, action);
        if trouble || o.max_rho >= limit || better_than.is_some_and(|b| o.max_rho >= b) {
            return None;
        }
        if let Some(a) = ahead {
            let (oa, trouble_ahead) = self.evaluate(a, action);
            if trouble_ahead || oa.max_rho >= limit {
                return None;
            }
        }
        Some(o)
    }

    /// While safe: the redispatch held taken back towards zero, if the grid stays below the
    /// recovery threshold (else `safe_rho`) now and with the maintenance ahead.
    fn release(&mut self, obs: &Observation, ahead: Option<&Observation>) -> Option<Decision> {
        let action = release_redispatch(&self.ctx.network, obs)?;
        let limit = self.cfg.recovery_rho.or(self.cfg.safe_rho)?;
        let o = self.holds_below(obs, ahead, &action, limit, None)?;
        let mut r = plain_reason(DecisionKind::Recover, obs, false);
        r.simulated_max_rho = Some(o.max_rho);
        r.note = Some("redispatch released towards zero".into());
        Some(Decision { action, reason: r })
    }

    /// Whether doing nothing keeps every line below `safe_rho`, at the next step and with
    /// the lines of the maintenance lookahead out.
    fn nothing_is_safe(&mut self, nothing: &Outcome, ahead: Option<&Observation>) -> bool {
        let Some(limit) = self.cfg.safe_rho else { return false };
        if nothing.max_rho >= limit {
            return false;
        }
        match ahead {
            Some(a) => self.evaluate(a, &Action::do_nothing()).0.max_rho < limit,
            None => true,
        }
    }

    /// Whether the overload doing nothing leads to (`after`, with outcome `nothing`) can be
    /// waited out one more step (`overflow_patience`).
    fn can_wait(&mut self, obs: &Observation, after: &Observation, nothing: &Outcome, ahead: Option<&Observation>) -> bool {
        let Some(patience) = self.cfg.overflow_patience else { return false };
        // a game over (infinite max rho) is never waited out
        if !nothing.max_rho.is_finite() || nothing.max_rho >= patience {
            return false;
        }
        // the rules trip a line once its count of steps above the soft threshold passes the allowance
        let (soft, allowed) = (self.ctx.params.SOFT_OVERFLOW_THRESHOLD, self.ctx.params.NB_TIMESTEP_OVERFLOW_ALLOWED);
        let lasts = after.rho.iter().zip(&obs.timestep_protection_engaged).all(|(rho, count)| *rho <= soft || *count < allowed);
        let safe_ahead = match (ahead, self.cfg.safe_rho) {
            (Some(a), Some(limit)) => self.evaluate(a, &Action::do_nothing()).0.max_rho < limit,
            (Some(_), None) => false,
            (None, _) => true,
        };
        lasts && safe_ahead
    }

    /// Whether doing nothing's outcome with the maintenance's lines out is bad enough to
    /// prepare for now (`prepare_rho`).
    fn worth_preparing(&self, nothing_ahead: &Outcome) -> bool {
        self.cfg.prepare_rho.is_none_or(|p| !nothing_ahead.max_rho.is_finite() || nothing_ahead.max_rho >= p)
    }

    fn abandon(&mut self, proposal: &Decision) {
        if proposal.reason.kind == DecisionKind::GoalStep {
            if let Some(p) = self.policy.as_mut() {
                p.abandon_goal();
            }
        }
    }
}

impl Agent for Competition {
    fn name(&self) -> &str {
        "competition"
    }

    fn reset(&mut self) {
        self.last.reset();
        if let Some(p) = self.policy.as_mut() {
            p.reset();
        }
    }

    fn act(&mut self, obs: &Observation) -> Result<Decision, AgentError> {
        self.last.observe(obs);
        let proposal = match self.policy.as_mut() {
            Some(p) => p.act(obs)?,
            None => self.rule(obs),
        };
        let hazard_now = self.features.hazard(obs);
        let (nothing_step, nothing, nothing_trouble) = self.simulated(obs, &Action::do_nothing());
        let lines_going = maintenance_ahead(obs, self.cfg.maintenance_lookahead);
        if self.nothing_is_safe(&nothing, lines_going.as_ref()) || self.can_wait(obs, &nothing_step.obs, &nothing, lines_going.as_ref()) {
            return Ok(self.while_safe(obs, lines_going.as_ref(), proposal));
        }
        // the state to search from: the next step, or the grid without the lines about to go
        let ahead = if hazard_now || nothing_trouble { None } else { lines_going };
        let (target, baseline) = match ahead {
            Some(o) => match self.evaluate(&o, &Action::do_nothing()) {
                (b, true) if self.worth_preparing(&b) => (o, b),
                _ => return Ok(self.checked(obs, Some(&o), proposal, nothing_trouble)),
            },
            None if hazard_now || nothing_trouble => (obs.clone(), nothing),
            None => return Ok(self.checked(obs, None, proposal, nothing_trouble)),
        };
        let preparing = !(hazard_now || nothing_trouble);
        self.searches += 1;

        let net = self.net();
        let mut candidates: Vec<(Action, Source)> = Vec::new();
        if !proposal.action.is_do_nothing() {
            candidates.push((proposal.action.clone(), Source::Proposal));
        }
        candidates.extend(reconnections(&net, &target, self.last.for_obs(&target)).into_iter().map(|a| (a, Source::Reconnection)));
        let table = self.table.iter().take(self.cfg.table_size).enumerate().map(|(k, e)| (e, Source::Table(k)));
        let goal_splits = self.goal_splits.iter().enumerate().map(|(k, e)| (e, Source::GoalSpaceSplit(k)));
        for (e, source) in table.chain(goal_splits) {
            if target.time_before_cooldown_sub[e.sub] == 0 {
                if let Some(a) = e.change(&net, &target) {
                    candidates.push((a, source));
                }
            }
        }
        if self.cfg.redispatch {
            candidates.extend(redispatch_moves(&net, &target).into_iter().map(|a| (a, Source::Redispatch)));
        }
        let outcomes: Vec<Outcome> = candidates.iter().map(|(a, _)| self.evaluate(&target, a).0).collect();
        let mut chosen = best_over(&baseline, outcomes.iter().copied());
        // what the choice leads to: its own outcome, or a new goal's whole topology
        let mut judged = chosen.map(|(_, o)| o);
        // a new goal is judged by where it leads, as long as its first step is not worse than
        // doing nothing
        if proposal.reason.new_goal && proposal.reason.kind == DecisionKind::GoalStep && chosen.is_none_or(|(k, _)| k != 0) {
            if let Some(goal) = self.goal_topology(&target, &proposal.action) {
                let r = simulate(&net, &self.goal_params, &target, &goal, &mut self.pf);
                let whole = Outcome::of(&target, &r);
                let incumbent = chosen.map_or(baseline, |(_, o)| o);
                if whole.better_than(&incumbent) && outcomes[0].max_rho.is_finite() && !baseline.flows_better_than(&outcomes[0]) {
                    chosen = Some((0, outcomes[0]));
                    judged = Some(whole);
                }
            }
        }
        // a line put back is never held back by the gain threshold
        let reconnects = chosen.is_some_and(|(k, _)| {
            candidates[k].1 == Source::Reconnection
                || (candidates[k].1 == Source::Proposal && proposal.reason.kind == DecisionKind::Reconnect)
        });
        let small_gain = self.cfg.min_gain > 0.0
            && !reconnects
            && judged.is_some_and(|o| baseline.max_rho < 1.0 && o.max_rho > baseline.max_rho - self.cfg.min_gain);
        if small_gain {
            chosen = None;
        }
        if preparing {
            // what is played now must not bring a hazard now
            if let Some((k, _)) = chosen {
                if self.evaluate(obs, &candidates[k].0).1 {
                    chosen = None;
                }
            }
        }
        let n = candidates.len();
        let Some((k, best)) = chosen else {
            self.abandon(&proposal);
            let mut r = plain_reason(DecisionKind::DoNothing, obs, hazard_now);
            r.simulated_max_rho = Some(baseline.max_rho);
            let why = if small_gain {
                format!("the best of {n} candidates gains less than {} max rho", self.cfg.min_gain)
            } else {
                format!("none of {n} candidates beats doing nothing")
            };
            r.note = Some(format!("{why}{}", if preparing { " before the maintenance" } else { "" }));
            return Ok(Decision { action: Action::do_nothing(), reason: r });
        };
        let (action, source) = candidates.swap_remove(k);
        if source == Source::Proposal {
            let mut d = proposal;
            d.reason.simulated_max_rho = Some(best.max_rho);
            d.reason.note = Some(format!("the proposal, best of {n} candidates"));
            return Ok(d);
        }
        self.abandon(&proposal);
        if let Source::Table(t) = source {
            self.wins[t] += 1;
        }
        let kind = if preparing { DecisionKind::Prepare } else { DecisionKind::Greedy };
        let mut r = plain_reason(kind, obs, hazard_now);
        r.simulated_max_rho = Some(best.max_rho);
        r.note = Some(match source {
            Source::Table(t) => format!("table entry {t} (substation {}), best of {n} candidates", self.table[t].sub),
            Source::GoalSpaceSplit(t) => format!("split of goal-space substation {}, best of {n} candidates", self.goal_splits[t].sub),
            Source::Redispatch => format!("redispatch, best of {n} candidates"),
            _ => format!("reconnection, best of {n} candidates"),
        });
        Ok(Decision { action, reason: r })
    }
}
