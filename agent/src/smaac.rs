//! SMAAC's decision pipeline: history of observations, goal from the policy when the grid is
//! in hazard and no goal is pending, CAPA to play the goal one substation per step, line
//! reconnection first; when `model.json` asks for it, the recovery rule between goals. [`SmaacCore`] holds everything but the policy, so that training
//! (through the Python bindings) and serving run the same rules.

use std::sync::Arc;

use grid::{Action, Network, Observation};

use crate::baselines::GreedyTopology;
use crate::features::{adjacency, topology_input, FeatureSpec, History, PolicyInput};
use crate::goal::{capa, sub_action, GoalSpace, SubTarget};
use crate::model::{ModelMeta, Reconnection, Thresholds};
use crate::policy::Policy;
use crate::reconnection::{first_reconnection, LastBuses};
use crate::recovery::Recovery;
use crate::{Agent, AgentError, Decision, DecisionKind, GridContext, Reason};

/// What the core needs after seeing an observation.
#[derive(Debug)]
pub enum Observed {
    /// Act now (reconnection, a pending goal's next step, or do-nothing).
    Act(Decision),
    /// Ask the policy for a goal and pass it to [`SmaacCore::act_with_goal`].
    NeedGoal(PolicyInput),
}

/// The SMAAC rule layer of one episode.
#[derive(Debug, Clone)]
pub struct SmaacCore {
    net: Arc<Network>,
    pub features: FeatureSpec,
    pub goal_space: GoalSpace,
    pub thresholds: Thresholds,
    history: History,
    /// Where reconnected lines go back.
    last: LastBuses,
    goal: Option<Vec<f32>>,
    queue: Vec<SubTarget>,
    /// Low-level steps of the goal in progress; none between goals.
    low_len: Option<usize>,
    hazard: bool,
    /// Lines whose ends are both outside the controllable substations.
    lonely_lines: Vec<usize>,
    /// The recovery rule, when `thresholds.recovery_rho` asks for it.
    recovery: Option<Recovery>,
    /// What the undo rule (`thresholds.undo_rho`) puts back: the max rho the goal in
    /// progress started from and, per substation it changed, the buses it had before.
    before_goal: Option<BeforeGoal>,
    /// The undo rule fired in this hazard: the policy waits until the hazard is over.
    undone: bool,
}

/// The grid as a goal found it, for the undo rule.
#[derive(Debug, Clone)]
struct BeforeGoal {
    max_rho: f64,
    subs: Vec<(usize, Vec<i32>)>,
}

impl SmaacCore {
    pub fn new(ctx: &GridContext, meta: &ModelMeta) -> SmaacCore {
        let net = ctx.network.clone();
        let goal_space = meta.goal.clone();
        let lay = &net.layout;
        let lonely_lines = (0..net.n_line())
            .filter(|&l| !goal_space.is_controllable(lay.line_or_to_subid[l]) && !goal_space.is_controllable(lay.line_ex_to_subid[l]))
            .collect();
        SmaacCore {
            last: LastBuses::new(&net),
            net,
            features: meta.features.clone(),
            goal_space,
            thresholds: meta.thresholds.clone(),
            history: History::default(),
            goal: None,
            queue: Vec::new(),
            low_len: None,
            hazard: false,
            lonely_lines,
            recovery: meta.thresholds.recovery_rho.map(|rho| Recovery::new(ctx, rho, meta.thresholds.recovery_check)),
            before_goal: None,
            undone: false,
        }
    }

    pub fn network(&self) -> &Arc<Network> {
        &self.net
    }

    /// New episode.
    pub fn reset(&mut self) {
        self.history.clear();
        self.last.reset();
        self.goal = None;
        self.queue.clear();
        self.low_len = None;
        self.hazard = false;
        self.before_goal = None;
        self.undone = false;
    }

    /// Drop the goal in progress.
    pub fn abandon_goal(&mut self) {
        self.queue.clear();
        self.low_len = None;
    }

    pub fn queue_len(&self) -> usize {
        self.queue.len()
    }

    /// The substations the goal in progress still has to change, in CAPA's order.
    pub fn pending(&self) -> &[SubTarget] {
        &self.queue
    }

    pub fn goal_active(&self) -> bool {
        self.low_len.is_some()
    }

    /// The policy input for the current history and observation.
    pub fn policy_input(&self, obs: &Observation) -> PolicyInput {
        let n = self.net.dim_topo();
        PolicyInput { features: self.history.stacked(n), adjacency: adjacency(&self.net, obs), topology: topology_input(obs) }
    }

    /// The policy input this observation would give, without recording it (the state an
    /// episode ends in, for training).
    pub fn peek_input(&self, obs: &Observation) -> PolicyInput {
        let mut history = self.history.clone();
        history.push(&self.features, self.features.frame(&self.net, obs));
        PolicyInput { features: history.stacked(self.net.dim_topo()), adjacency: adjacency(&self.net, obs), topology: topology_input(obs) }
    }

    fn reason(&self, kind: DecisionKind, obs: &Observation, new_goal: bool) -> Reason {
        Reason {
            kind,
            hazard: self.hazard,
            max_rho: obs.max_rho(),
            goal_active: self.goal_active(),
            new_goal,
            queue_len: self.queue.len(),
            simulated_max_rho: None,
            note: None,
            forecast: false,
        }
    }

    /// The reconnection rule: a line out, not in maintenance, out of cooldown, with both
    /// ends outside the controllable substations, goes back to its last buses; with
    /// [`Reconnection::Any`] so does any other such line while no goal is being executed.
    pub fn reconnection(&self, obs: &Observation) -> Option<Action> {
        let any = self.thresholds.reconnection == Reconnection::Any && !self.goal_active();
        let last = self.last.for_obs(obs);
        // lonely lines first, as in the paper; then, with `Any`, the first other eligible line
        first_reconnection(&self.net, obs, last, self.lonely_lines.iter().copied()).or_else(|| {
            if any {
                first_reconnection(&self.net, obs, last, 0..self.net.n_line())
            } else {
                None
            }
        })
    }

    /// See an observation (every step, the history needs them all).
    pub fn observe(&mut self, obs: &Observation) -> Observed {
        let frame = self.features.frame(&self.net, obs);
        self.history.push(&self.features, frame);
        self.last.observe(obs);
        self.hazard = self.features.hazard(obs);
        if !self.hazard {
            self.undone = false;
        }
        if obs.line_status.iter().any(|s| !s) {
            if let Some(a) = self.reconnection(obs) {
                return Observed::Act(Decision { action: a, reason: self.reason(DecisionKind::Reconnect, obs, false) });
            }
        }
        if let Some(d) = self.undo(obs) {
            return Observed::Act(d);
        }
        if self.undone && self.goal.is_some() {
            return Observed::Act(Decision { action: Action::do_nothing(), reason: self.reason(DecisionKind::DoNothing, obs, false) });
        }
        if self.goal.is_none() || (self.hazard && self.low_len.is_none()) {
            return Observed::NeedGoal(self.policy_input(obs));
        }
        if !self.hazard && self.low_len.is_none() {
            if let Some((action, sim_rho)) = self.recovery.as_mut().and_then(|r| r.propose(obs)) {
                let mut reason = self.reason(DecisionKind::Recover, obs, false);
                reason.simulated_max_rho = sim_rho;
                return Observed::Act(Decision { action, reason });
            }
        }
        Observed::Act(self.low_level_step(obs, false))
    }

    /// The undo rule: once the observed max rho has risen to `undo_rho` and above where the
    /// goal started, drop the goal and put back, one per step, the substations it changed
    /// (those out of cooldown; disconnected ends stay out).
    fn undo(&mut self, obs: &Observation) -> Option<Decision> {
        let limit = self.thresholds.undo_rho?;
        let before = self.before_goal.as_ref()?;
        let worse = obs.max_rho() >= limit && obs.max_rho() > before.max_rho;
        if !(worse || self.undone) {
            // out of hazard, the goal's work is the recovery rule's to undo
            if !self.hazard && self.low_len.is_none() {
                self.before_goal = None;
            }
            return None;
        }
        if !self.undone {
            self.undone = true;
            self.abandon_goal();
        }
        let net = self.net.clone();
        let before = self.before_goal.as_mut()?;
        let k = before.subs.iter().position(|(sub, buses)| {
            obs.time_before_cooldown_sub[*sub] == 0
                && obs.topo_vect[net.layout.sub_range(*sub)].iter().zip(buses).any(|(c, b)| *c > 0 && *b > 0 && c != b)
        })?;
        let (sub, buses) = before.subs.remove(k);
        let current = &obs.topo_vect[net.layout.sub_range(sub)];
        let target: Vec<i32> = current.iter().zip(&buses).map(|(c, b)| if *c < 0 { 0 } else { (*b).max(1) }).collect();
        if before.subs.is_empty() {
            self.before_goal = None;
        }
        let mut reason = self.reason(DecisionKind::Undo, obs, false);
        reason.note = Some(format!("substation {sub} back as before the goal: max rho rose to {:.3}", obs.max_rho()));
        Some(Decision { action: Action::do_nothing().set_sub(&net, sub, &target), reason })
    }

    /// Whether `action` would leave a load or generator, or part of the grid, out of the
    /// slack bus's reach (a check of the bus graph, no power flow: the policy-only agent may
    /// use it). The grid as observed already split is not this step's doing.
    fn islands(&self, obs: &Observation, action: &Action) -> bool {
        if grid::check_connectivity(&self.net, &obs.topo_vect).is_err() {
            return false;
        }
        let mut topo = obs.topo_vect.clone();
        let last = self.last.for_obs(obs).to_vec();
        action.apply_to(&self.net, &mut topo, &last);
        grid::check_connectivity(&self.net, &topo).is_err()
    }

    /// Remember, for the undo rule, where a goal step's substation was before it.
    fn record_before(&mut self, obs: &Observation, sub: usize) {
        if self.thresholds.undo_rho.is_none() {
            return;
        }
        let buses = obs.topo_vect[self.net.layout.sub_range(sub)].to_vec();
        // goals that follow one another in one hazard share the record: the grid before the first
        let before = self.before_goal.get_or_insert_with(|| BeforeGoal { max_rho: obs.max_rho(), subs: Vec::new() });
        if !before.subs.iter().any(|(s, _)| *s == sub) {
            before.subs.push((sub, buses));
        }
    }

    /// Continue after [`Observed::NeedGoal`] with the policy's goal.
    pub fn act_with_goal(&mut self, obs: &Observation, goal: Vec<f32>) -> Decision {
        let plan = self.goal_space.plan(&self.net, &goal, &obs.topo_vect);
        let plan = capa(&self.net, obs, &plan);
        if plan.is_empty() {
            let new_goal = self.goal.is_none();
            if new_goal {
                self.goal = Some(goal);
                self.queue.clear();
                self.low_len = Some(0);
            }
            return Decision { action: Action::do_nothing(), reason: self.reason(DecisionKind::DoNothing, obs, new_goal) };
        }
        self.goal = Some(goal);
        self.queue = plan;
        self.low_len = Some(0);
        self.low_level_step(obs, true)
    }

    /// SMAAC's `pick_low_action`.
    fn low_level_step(&mut self, obs: &Observation, new_goal: bool) -> Decision {
        if !self.hazard && self.low_len.is_none() {
            return Decision { action: Action::do_nothing(), reason: self.reason(DecisionKind::DoNothing, obs, new_goal) };
        }
        self.queue = capa(&self.net, obs, &self.queue);
        // low-level steps of this goal, this one included
        let steps = self.low_len.map_or(0, |n| n + 1);
        self.low_len = Some(steps);
        let (action, kind) = if self.queue.is_empty() {
            self.low_len = None;
            (Action::do_nothing(), DecisionKind::DoNothing)
        } else {
            let t = self.queue.remove(0);
            let action = sub_action(&self.net, obs, &t);
            if self.islands(obs, &action) {
                // the goal would cut the grid: dropped, as a goal that ends
                self.abandon_goal();
                let mut reason = self.reason(DecisionKind::DoNothing, obs, new_goal);
                reason.note = Some(format!("goal step at substation {} not played: it would island part of the grid", t.sub));
                return Decision { action: Action::do_nothing(), reason };
            }
            self.record_before(obs, t.sub);
            (action, DecisionKind::GoalStep)
        };
        if self.thresholds.max_low_steps <= steps {
            self.low_len = None;
        }
        Decision { action, reason: self.reason(kind, obs, new_goal) }
    }
}

/// SMAAC with its ONNX (or any) policy.
pub struct SmaacAgent {
    core: SmaacCore,
    policy: Arc<dyn Policy>,
}

impl SmaacAgent {
    pub fn new(ctx: &GridContext, meta: &ModelMeta, policy: Arc<dyn Policy>) -> SmaacAgent {
        SmaacAgent { core: SmaacCore::new(ctx, meta), policy }
    }
    pub fn core(&self) -> &SmaacCore {
        &self.core
    }

    /// Drop the goal in progress (a search chose another action).
    pub fn abandon_goal(&mut self) {
        self.core.abandon_goal();
    }
}

impl Agent for SmaacAgent {
    fn name(&self) -> &str {
        "smaac"
    }
    fn reset(&mut self) {
        self.core.reset();
    }
    fn act(&mut self, obs: &Observation) -> Result<Decision, AgentError> {
        match self.core.observe(obs) {
            Observed::Act(d) => Ok(d),
            Observed::NeedGoal(input) => {
                let goal = self.policy.goal(&input)?;
                Ok(self.core.act_with_goal(obs, goal))
            }
        }
    }
}

/// SMAAC as the competition build ran it: the first action of every new goal is simulated
/// first; if it ends the game or raises the max rho above doing nothing, the greedy search
/// picks the action instead (or nothing) and the goal is dropped.
pub struct SmaacGuarded {
    inner: SmaacAgent,
    greedy: GreedyTopology,
}

impl SmaacGuarded {
    pub fn new(ctx: GridContext, meta: &ModelMeta, policy: Arc<dyn Policy>, greedy_cap: usize) -> SmaacGuarded {
        let greedy = GreedyTopology::new(ctx.clone(), meta.goal.mask, greedy_cap, meta.features.clone());
        SmaacGuarded { inner: SmaacAgent::new(&ctx, meta, policy), greedy }
    }
}

impl Agent for SmaacGuarded {
    fn name(&self) -> &str {
        "smaac-guarded"
    }
    fn reset(&mut self) {
        self.inner.reset();
        self.greedy.reset();
    }
    fn act(&mut self, obs: &Observation) -> Result<Decision, AgentError> {
        let mut d = self.inner.act(obs)?;
        if !(d.reason.new_goal && d.reason.kind == DecisionKind::GoalStep) {
            return Ok(d);
        }
        let candidate = self.greedy.evaluate(obs, &d.action);
        let baseline = self.greedy.evaluate(obs, &Action::do_nothing());
        d.reason.simulated_max_rho = Some(candidate.max_rho);
        // the goal keeps its step unless doing nothing gives clearly better flows (crate::ranking)
        if !baseline.flows_better_than(&candidate) {
            return Ok(d);
        }
        self.inner.core.abandon_goal();
        let mut fallback = self.greedy.search(obs, baseline);
        fallback.reason.kind = DecisionKind::Fallback;
        fallback.reason.note = Some(format!(
            "goal's first action simulated at max rho {:.3}, worse than doing nothing ({:.3})",
            candidate.max_rho, baseline.max_rho
        ));
        Ok(fallback)
    }
}
