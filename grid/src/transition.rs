//! One transition of the environment, shared by `reset`, `step` and `simulate`, as Grid2Op
//! 1.12's `BaseEnv.step` runs it, in named phases: screen the action (ambiguous, unreconnectable
//! or illegal: do-nothing, flagged), the redispatch, the topology (the action and the
//! environment's forced disconnections), the power flow and its cascade (overloaded lines trip
//! instantly above the hard threshold, after `NB_TIMESTEP_OVERFLOW_ALLOWED` steps above the soft
//! one, and the flow is re-run until no new trip), the cooldowns and counters, the observation.

use std::borrow::Cow;

use crate::action::{Action, Impact};
use crate::chronics::Calendar;
use crate::dispatch::{self, DispatchState};
use crate::error::PowerFlowError;
use crate::network::Network;
use crate::observation::Observation;
use crate::opponent::Attack;
use crate::params::Parameters;
use crate::powerflow::{Injections, PfResults, PowerFlow};
use crate::step::{GameOver, StepInfo, StepResult};

/// How the rules are applied: at reset (no legality, no overflow protection, counters
/// zeroed after), for a real step, or for a lookahead (the environment's forced
/// disconnections are applied before the agent's action, as Grid2Op's `_ObsEnv` does).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Mode {
    Reset,
    Step,
    Simulate,
}

/// Inputs of a transition that come from the scenario (or the forecast, for simulate).
pub(crate) struct TransitionInputs<'a> {
    pub(crate) injections: Cow<'a, Injections>,
    /// Lines the environment disconnects this step (maintenance, hazards).
    pub(crate) forced_out: Vec<bool>,
    pub(crate) time_next_maintenance: Cow<'a, [i32]>,
    pub(crate) duration_next_maintenance: Cow<'a, [i32]>,
    pub(crate) hazard_duration: Cow<'a, [i32]>,
    pub(crate) calendar: Calendar,
    pub(crate) current_step: i32,
    pub(crate) max_step: i32,
    pub(crate) delta_time: f64,
    pub(crate) forecast: Option<Injections>,
    /// The opponent's attack: its line is forced out, after everything else, for as long as
    /// the attack lasts.
    pub(crate) attack: Option<Attack>,
}

/// Which of `prev`'s lines are connected.
pub(crate) fn line_status_of(net: &Network, topo: &[i32]) -> Vec<bool> {
    net.layout.line_or_pos_topo_vect.iter().zip(&net.layout.line_ex_pos_topo_vect).map(|(&o, &e)| topo[o] > 0 && topo[e] > 0).collect()
}

/// What every phase of one transition reads: the grid, the rules, the state the transition
/// starts from (and the last bus of every element, for reconnections), and why it runs.
#[derive(Clone, Copy)]
pub(crate) struct Transition<'a> {
    pub(crate) net: &'a Network,
    pub(crate) params: &'a Parameters,
    pub(crate) prev: &'a Observation,
    pub(crate) last_topo: &'a [i32],
    pub(crate) mode: Mode,
}

/// What a transition's phases build up: the action played and what it touches, the dispatch,
/// and the step's report.
struct Work<'a> {
    act: &'a Action,
    impact: Impact,
    dispatch: DispatchState,
    info: StepInfo,
}

impl Transition<'_> {
    /// The transition shared by reset, step and simulate, in Grid2Op's order: screen the action,
    /// the redispatch, the topology, the power flow and its cascade, the counters, the observation.
    pub(crate) fn run(&self, action: &Action, mut inputs: TransitionInputs<'_>, pf: &mut PowerFlow) -> StepResult {
        let (net, prev) = (self.net, self.prev);
        let do_nothing = Action::do_nothing();
        let mut info = StepInfo { disc_lines: vec![-1; net.n_line()], ..StepInfo::default() };
        let (act, impact) = self.screen(action, &do_nothing, &mut info);
        let dispatch = DispatchState {
            target: prev.target_dispatch.clone(),
            actual: prev.actual_dispatch.clone(),
            modified: prev.redispatched.clone().unwrap_or_else(|| prev.target_dispatch.iter().map(|t| t.abs() >= 1e-7).collect()),
        };
        let mut w = Work { act, impact, dispatch, info };
        if self.mode != Mode::Reset {
            if self.redispatch(&mut inputs, &mut w).is_err() {
                return self.game_over(&inputs, w.info);
            }
            if w.info.failed_redispatching {
                // a refused target: Grid2Op has already put the action's topology into its backend
                // action, which stays; only the rules' bookkeeping (cooldowns) sees a do-nothing
                w.impact = do_nothing.impact(net, &prev.line_status);
            }
        }
        let mut topo = self.apply_topology(w.act, &mut inputs, &mut w.info);
        let res = match self.power_flow_and_cascade(&inputs, &mut topo, pf, &mut w.info) {
            Ok(r) => r,
            Err(e) => {
                w.info.game_over = Some(GameOver::PowerFlow(e));
                return self.game_over(&inputs, w.info);
            }
        };
        let counters = self.advance_counters(&topo, &res, &inputs, &w);
        let obs = self.observation(topo, res, counters, w.dispatch, inputs);
        let reward = crate::cost::loss_reward(&obs.flows.load_p, &obs.flows.gen_p);
        let score_cost = crate::cost::step_cost(net, &obs.flows.gen_p, &obs.flows.load_p, &obs.actual_dispatch, obs.delta_time);
        StepResult { obs, reward, score_cost, done: false, info: w.info }
    }

    fn game_over(&self, inputs: &TransitionInputs<'_>, info: StepInfo) -> StepResult {
        StepResult { obs: game_over_obs(self.prev, inputs), reward: loss_reward_error(&info), score_cost: 1.0, done: true, info }
    }

    /// Screen the action (`BaseEnv.step`'s checks): an ambiguous one, one that reconnects a line with
    /// no known bus, or one the rules forbid becomes do-nothing, flagged in `info`. Returns the
    /// action played and what it touches.
    fn screen<'b>(&self, action: &'b Action, do_nothing: &'b Action, info: &mut StepInfo) -> (&'b Action, Impact) {
        let Transition { net, params, prev, last_topo, mode } = *self;
        let mut act = action;
        if let Some(reason) = act.ambiguity(net) {
            act = do_nothing;
            info.is_ambiguous = true;
            info.reason = Some(reason);
        }
        if let Some(reason) = act.reconnection_problem(net, &prev.line_status, last_topo) {
            act = do_nothing;
            info.is_illegal = true;
            info.reason = Some(reason);
        }
        let mut impact = act.impact(net, &prev.line_status);
        if mode != Mode::Reset {
            if let Some(reason) =
                crate::rules::legality(net, params, &impact, &prev.time_before_cooldown_line, &prev.time_before_cooldown_sub)
            {
                act = do_nothing;
                impact = act.impact(net, &prev.line_status);
                info.is_illegal = true;
                info.reason = Some(reason);
            }
        }
        (act, impact)
    }

    /// Redispatching (Grid2Op's `_aux_apply_redisp`): the agent's amounts join the target
    /// (`info.failed_redispatching` when refused: the caller counts no cooldown), the dispatch of
    /// this step is solved and added to the time series' production. `Err` is a game over, set in
    /// `info`.
    fn redispatch(&self, inputs: &mut TransitionInputs<'_>, w: &mut Work<'_>) -> Result<(), ()> {
        let Transition { net, params, prev, .. } = *self;
        let Work { act, dispatch, info, .. } = w;
        let new_p = inputs.injections.gen_p.clone();
        if let Err(reason) = dispatch::add_redispatch(net, params, dispatch, &act.redispatch, &new_p) {
            info.failed_redispatching = true;
            info.reason = Some(reason);
        }
        let prev_new_p: Vec<f64> = prev.gen_p_target.iter().zip(&prev.actual_dispatch).map(|(s, a)| s - a).collect();
        if let Err(reason) = dispatch::solve(net, params, dispatch, &new_p, &prev_new_p) {
            info.failed_redispatching = true;
            info.game_over = Some(GameOver::Redispatching(reason));
            return Err(());
        }
        if dispatch.actual.iter().any(|a| *a != 0.0) {
            let inj = inputs.injections.to_mut();
            for (p, a) in inj.gen_p.iter_mut().zip(&dispatch.actual) {
                *p += a;
            }
        }
        Ok(())
    }

    /// The topology after the agent's action and the environment's forced disconnections
    /// (maintenance, hazards, the opponent's attack): the agent first in a step, the environment
    /// first in a lookahead (Grid2Op's `_ObsEnv`).
    fn apply_topology(&self, act: &Action, inputs: &mut TransitionInputs<'_>, info: &mut StepInfo) -> Vec<i32> {
        let Transition { net, prev, last_topo, mode, .. } = *self;
        let mut env_act = Action::do_nothing();
        if let Some(a) = &inputs.attack {
            for &l in &a.lines {
                inputs.forced_out[l] = true;
            }
            info.attack = Some(a.clone());
        }
        if inputs.forced_out.iter().any(|x| *x) {
            env_act.set_line_status = inputs.forced_out.iter().map(|x| if *x { -1 } else { 0 }).collect();
        }
        let mut topo = prev.topo_vect.clone();
        if mode == Mode::Simulate {
            env_act.apply_to(net, &mut topo, last_topo);
            act.apply_to(net, &mut topo, last_topo);
        } else {
            act.apply_to(net, &mut topo, last_topo);
            env_act.apply_to(net, &mut topo, last_topo);
        }
        topo
    }

    /// The power flow, then the overflow protection (outside reset, unless disabled): lines above
    /// the hard threshold trip at once, lines above the soft one after `NB_TIMESTEP_OVERFLOW_ALLOWED`
    /// steps; the flow is run again until no new line trips. Tripped lines are cut in `topo` and
    /// recorded in `info.disc_lines` (the iteration they tripped at).
    fn power_flow_and_cascade(
        &self,
        inputs: &TransitionInputs<'_>,
        topo: &mut [i32],
        pf: &mut PowerFlow,
        info: &mut StepInfo,
    ) -> Result<PfResults, PowerFlowError> {
        let Transition { net, params, prev, mode, .. } = *self;
        let n_line = net.n_line();
        let thermal = &prev.thermal_limit;
        let run = |pf: &mut PowerFlow, topo: &[i32]| -> Result<PfResults, PowerFlowError> {
            if params.ENV_DC {
                pf.dc(topo, &inputs.injections)
            } else {
                pf.ac(topo, &inputs.injections)
            }
        };
        let mut res = run(pf, topo)?;
        if params.NO_OVERFLOW_DISCONNECTION || mode == Mode::Reset {
            return Ok(res);
        }
        let mut counter = prev.timestep_protection_engaged.clone();
        let mut increased = vec![false; n_line];
        let mut iteration = 0;
        loop {
            let status = line_status_of(net, topo);
            let mut to_disc = vec![false; n_line];
            for l in 0..n_line {
                if !status[l] {
                    continue;
                }
                let a = res.flows.a_or[l];
                if a > params.HARD_OVERFLOW_THRESHOLD * thermal[l] {
                    to_disc[l] = true;
                }
                if a > params.SOFT_OVERFLOW_THRESHOLD * thermal[l] && !increased[l] {
                    counter[l] += 1;
                    increased[l] = true;
                }
                if counter[l] > params.NB_TIMESTEP_OVERFLOW_ALLOWED {
                    to_disc[l] = true;
                }
            }
            if !to_disc.iter().any(|x| *x) {
                return Ok(res);
            }
            for l in 0..n_line {
                if to_disc[l] {
                    info.disc_lines[l] = iteration;
                    net.layout.disconnect_line(topo, l);
                }
            }
            res = run(pf, topo)?;
            iteration += 1;
        }
    }

    /// Cooldowns and counters after the step (Grid2Op's `_aux_register_env_converged`): the last
    /// bus of every connected element, line cooldowns (a trip, a maintenance, a hazard, an attack,
    /// an action on the line), substation cooldowns, overflow counters; all zeroed at reset.
    fn advance_counters(&self, topo: &[i32], res: &PfResults, inputs: &TransitionInputs<'_>, w: &Work<'_>) -> Counters {
        let Transition { net, params, prev, last_topo, mode } = *self;
        let (impact, info) = (&w.impact, &w.info);
        let n_line = net.n_line();
        let thermal = &prev.thermal_limit;
        let mut new_last = last_topo.to_vec();
        for (p, b) in topo.iter().enumerate() {
            if *b > 0 {
                new_last[p] = *b;
            }
        }
        let mut cd_line = prev.time_before_cooldown_line.clone();
        for c in cd_line.iter_mut() {
            if *c > 0 {
                *c -= 1;
            }
        }
        for l in 0..n_line {
            if info.disc_lines[l] >= 0 {
                cd_line[l] = params.NB_TIMESTEP_RECONNECTION;
            }
            if inputs.time_next_maintenance[l] == 0 {
                cd_line[l] = cd_line[l].max(inputs.duration_next_maintenance[l]);
            }
            cd_line[l] = cd_line[l].max(inputs.hazard_duration[l]);
        }
        if let Some(a) = &inputs.attack {
            // Grid2Op raises the cooldown to the attack's remaining steps before the power flow
            // and counts it down after, with every other cooldown
            for &l in &a.lines {
                cd_line[l] = cd_line[l].max(a.remaining - 1);
            }
        }
        let mut timestep_overflow = prev.timestep_overflow.clone();
        let mut protection = prev.timestep_protection_engaged.clone();
        for l in 0..n_line {
            let a = res.flows.a_or[l];
            if a > thermal[l] {
                timestep_overflow[l] += 1;
            } else {
                timestep_overflow[l] = 0;
            }
            if a > thermal[l] * params.SOFT_OVERFLOW_THRESHOLD {
                protection[l] += 1;
            } else {
                protection[l] = 0;
            }
        }
        let max_cd_line = params.NB_TIMESTEP_COOLDOWN_LINE;
        if max_cd_line > 0 {
            for l in 0..n_line {
                if impact.lines[l] && cd_line[l] < max_cd_line {
                    cd_line[l] = max_cd_line;
                }
            }
        }
        let mut cd_sub = prev.time_before_cooldown_sub.clone();
        if params.NB_TIMESTEP_COOLDOWN_SUB > 0 {
            for (s, c) in cd_sub.iter_mut().enumerate() {
                if *c > 0 {
                    *c -= 1;
                }
                if impact.subs[s] {
                    *c = params.NB_TIMESTEP_COOLDOWN_SUB;
                }
            }
        }
        if mode == Mode::Reset {
            // Grid2Op resets these right after the initial step
            cd_line.iter_mut().for_each(|c| *c = 0);
            cd_sub.iter_mut().for_each(|c| *c = 0);
            timestep_overflow.iter_mut().for_each(|c| *c = 0);
            protection.iter_mut().for_each(|c| *c = 0);
        }
        Counters { last_topo: new_last, cooldown_line: cd_line, cooldown_sub: cd_sub, timestep_overflow, protection }
    }

    /// The observation of the step.
    fn observation(
        &self,
        topo: Vec<i32>,
        res: PfResults,
        c: Counters,
        dispatch: DispatchState,
        inputs: TransitionInputs<'_>,
    ) -> Observation {
        let Transition { net, params, prev, mode, .. } = *self;
        let thermal = prev.thermal_limit.clone();
        Observation {
            calendar: inputs.calendar,
            rho: res.rho(&thermal),
            line_status: line_status_of(net, &topo),
            storage_theta: storage_theta(net, &topo, &res),
            storage_charge: storage_charge(net, params, prev, inputs.delta_time, mode == Mode::Reset),
            flows: res.flows,
            timestep_overflow: c.timestep_overflow,
            timestep_protection_engaged: c.protection,
            topo_vect: topo,
            time_before_cooldown_line: c.cooldown_line,
            time_before_cooldown_sub: c.cooldown_sub,
            time_next_maintenance: inputs.time_next_maintenance.to_vec(),
            duration_next_maintenance: inputs.duration_next_maintenance.to_vec(),
            target_dispatch: dispatch.target,
            actual_dispatch: dispatch.actual,
            shunt_bus: net.shunt_buses(),
            current_step: inputs.current_step,
            max_step: inputs.max_step,
            delta_time: inputs.delta_time,
            thermal_limit: thermal,
            gen_p_target: inputs.injections.gen_p.clone(),
            forecast: inputs.forecast,
            last_topo: Some(c.last_topo),
            redispatched: Some(dispatch.modified),
        }
    }
}

/// What the rules count from one step to the next.
struct Counters {
    last_topo: Vec<i32>,
    cooldown_line: Vec<i32>,
    cooldown_sub: Vec<i32>,
    timestep_overflow: Vec<i32>,
    protection: Vec<i32>,
}

/// Storage units at rest, as Grid2Op's storage module keeps them: the charge starts at
/// `INIT_STORAGE_CAPACITY` of the capacity and loses `power_loss` MW over each step, never
/// below 0. The loss is not seen on the grid.
fn storage_charge(net: &Network, params: &Parameters, prev: &Observation, delta_time_min: f64, reset: bool) -> Vec<f64> {
    net.storages
        .iter()
        .enumerate()
        .map(|(s, st)| match prev.storage_charge.get(s) {
            Some(c) if !reset => {
                let loss = if params.ACTIVATE_STORAGE_LOSS { st.loss_mw * delta_time_min / 60.0 } else { 0.0 };
                (c - loss).max(0.0)
            }
            _ => params.INIT_STORAGE_CAPACITY * st.emax,
        })
        .collect()
}

/// The angle of each storage unit's bus (degrees), 0 when it is disconnected.
fn storage_theta(net: &Network, topo: &[i32], res: &crate::powerflow::PfResults) -> Vec<f64> {
    let lay = &net.layout;
    (0..net.n_storage())
        .map(|s| match topo[lay.storage_pos_topo_vect[s]] {
            b if b > 0 => res.bus_va_deg.get(net.bus_index(lay.storage_to_subid[s], b)).copied().unwrap_or(0.0),
            _ => 0.0,
        })
        .collect()
}

fn loss_reward_error(info: &StepInfo) -> f64 {
    // SMAAC's LossReward on an error: -0.5 if the action was illegal or ambiguous (Grid2Op
    // counts a refused redispatch as illegal there), else -1
    if info.is_illegal || info.is_ambiguous || info.failed_redispatching {
        -0.5
    } else {
        -1.0
    }
}

/// The observation Grid2Op shows after a game over: everything off.
pub(crate) fn game_over_obs(prev: &Observation, inputs: &TransitionInputs<'_>) -> Observation {
    let mut o = prev.clone();
    o.calendar = inputs.calendar;
    o.current_step = inputs.current_step;
    for v in [
        &mut o.flows.gen_p,
        &mut o.flows.gen_q,
        &mut o.flows.gen_v,
        &mut o.flows.gen_theta,
        &mut o.flows.load_p,
        &mut o.flows.load_q,
        &mut o.flows.load_v,
        &mut o.flows.load_theta,
        &mut o.flows.p_or,
        &mut o.flows.q_or,
        &mut o.flows.v_or,
        &mut o.flows.a_or,
        &mut o.flows.theta_or,
        &mut o.flows.p_ex,
        &mut o.flows.q_ex,
        &mut o.flows.v_ex,
        &mut o.flows.a_ex,
        &mut o.flows.theta_ex,
        &mut o.rho,
        &mut o.storage_theta,
    ] {
        v.iter_mut().for_each(|x| *x = 0.0);
    }
    o.line_status.iter_mut().for_each(|x| *x = false);
    o.topo_vect.iter_mut().for_each(|x| *x = -1);
    // and the env's counters and dispatch, as Grid2Op's `set_game_over` leaves them
    for v in [
        &mut o.target_dispatch,
        &mut o.actual_dispatch,
        &mut o.storage_charge,
        &mut o.gen_p_target,
        &mut o.flows.shunt_p,
        &mut o.flows.shunt_q,
        &mut o.flows.shunt_v,
    ] {
        v.iter_mut().for_each(|x| *x = 0.0);
    }
    for v in [
        &mut o.time_before_cooldown_line,
        &mut o.time_before_cooldown_sub,
        &mut o.duration_next_maintenance,
        &mut o.timestep_overflow,
        &mut o.timestep_protection_engaged,
    ] {
        v.iter_mut().for_each(|x| *x = 0);
    }
    o.time_next_maintenance.iter_mut().for_each(|x| *x = -1);
    o.shunt_bus.iter_mut().for_each(|x| *x = -1);
    o.forecast = None;
    o
}
