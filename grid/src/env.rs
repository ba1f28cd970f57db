//! The episode simulator with Grid2Op 1.12's rules: `reset`, `step`, and `simulate` (a
//! one-step lookahead from an observation, the same transition as `step`).
//!
//! One transition, as `BaseEnv.step` runs it: an ambiguous action or one that reconnects a
//! line with no known bus, or one the rules forbid (too many lines / substations affected,
//! cooldowns) becomes do-nothing and is flagged; the action and the environment's forced
//! disconnections (maintenance, hazards) are applied to the topology; the power flow runs;
//! overloaded lines trip (instantly above the hard threshold, after
//! `NB_TIMESTEP_OVERFLOW_ALLOWED` steps above the soft one) and the flow is re-run until no
//! new trip; then cooldowns and counters advance.

use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::action::Action;
use crate::chronics::{list_scenarios, Calendar, Chronic, ChronicOptions, MaintenanceSource};
use crate::dispatch::{self, DispatchState};
use crate::error::{EnvError, PowerFlowError};
use crate::network::Network;
use crate::observation::{ObsSchema, Observation};
use crate::opponent::{Attack, Opponent, OpponentSpec};
use crate::params::Parameters;
use crate::powerflow::{Injections, PfResults, PowerFlow};

/// Everything static about an environment folder.
#[derive(Debug, Clone)]
pub struct EnvSpec {
    pub dir: PathBuf,
    pub network: Arc<Network>,
    pub params: Parameters,
    pub obs_schema: ObsSchema,
    pub scenarios: Vec<String>,
    /// The opponent `config.py` declares (`None`: none).
    pub opponent: Option<OpponentSpec>,
}

impl EnvSpec {
    pub fn from_dir(dir: impl AsRef<Path>) -> Result<EnvSpec, EnvError> {
        let dir = dir.as_ref().to_path_buf();
        if !dir.join("grid.json").exists() {
            let mut mixes: Vec<String> = std::fs::read_dir(&dir)
                .map(|rd| rd.filter_map(|e| e.ok()).filter(|e| e.path().join("grid.json").is_file()).map(|e| e.file_name().to_string_lossy().into_owned()).collect())
                .unwrap_or_default();
            if !mixes.is_empty() {
                mixes.sort();
                return Err(EnvError::MultiMix { path: dir, mixes });
            }
        }
        let network = Arc::new(Network::from_env_dir(&dir)?);
        let mut params = Parameters::from_env_dir(&dir)?;
        let config = dir.join("config.py");
        let (obs_schema, opponent) = match std::fs::read_to_string(&config) {
            Ok(text) => {
                let opponent = OpponentSpec::from_config_text(&text, &network).map_err(|(field, msg)| EnvError::format(&config, field, msg))?;
                params.rules_by_area = crate::rules::areas_from_config(&text, &network).map_err(|msg| EnvError::format(&config, "gamerules_class", msg))?;
                (ObsSchema::from_config_text(&text), opponent)
            }
            Err(_) => (ObsSchema::Complete, None),
        };
        let scenarios = list_scenarios(&dir)?;
        Ok(EnvSpec { dir, network, params, obs_schema, scenarios, opponent })
    }

    /// Index of a scenario given by name or by index (as text).
    pub fn scenario_index(&self, s: &str) -> Option<usize> {
        self.scenarios.iter().position(|n| n == s).or_else(|| s.parse::<usize>().ok().filter(|i| *i < self.scenarios.len()))
    }
}

/// Which scenario to play.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Scenario {
    Index(usize),
    Name(String),
}

/// `reset` options (Grid2Op's `reset(seed, options={...})` plus scenario transforms).
#[derive(Debug, Clone, PartialEq)]
pub struct ResetOptions {
    pub scenario: Scenario,
    /// Seeds the random maintenance (when the scenario draws it).
    pub seed: u64,
    /// Row of the scenario the episode starts from (its first observation).
    pub start: usize,
    /// Cap on the number of steps (Grid2Op's `"max step"`).
    pub max_steps: Option<usize>,
    pub maintenance: MaintenanceSource,
    /// Scales loads and productions together (1.0 = the data as is).
    pub stress: f64,
}

impl Default for ResetOptions {
    fn default() -> Self {
        ResetOptions { scenario: Scenario::Index(0), seed: 0, start: 0, max_steps: None, maintenance: MaintenanceSource::FromScenario, stress: 1.0 }
    }
}

/// Why an episode ended.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "kind", content = "detail", rename_all = "snake_case")]
pub enum GameOver {
    /// The power flow has no solution (divergence, split grid, isolated element...).
    PowerFlow(String),
    /// No dispatch meets pmin / pmax and the ramps (Grid2Op's `ImpossibleRedispatching`).
    Redispatching(String),
    /// Every row of the scenario was played (not a failure).
    EndOfData,
}

impl GameOver {
    pub fn is_failure(&self) -> bool {
        !matches!(self, GameOver::EndOfData)
    }
}

impl std::fmt::Display for GameOver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GameOver::PowerFlow(e) => write!(f, "power flow: {e}"),
            GameOver::Redispatching(e) => write!(f, "{e}"),
            GameOver::EndOfData => f.write_str("end of data"),
        }
    }
}

/// What happened during a step (Grid2Op's `info`).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct StepInfo {
    pub is_illegal: bool,
    pub is_ambiguous: bool,
    /// Grid2Op's `failed_redispatching`: the redispatch was refused (the action was replaced
    /// by do-nothing) or no dispatch could be found (a game over).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub failed_redispatching: bool,
    /// Why the action was replaced by do-nothing.
    pub reason: Option<String>,
    /// Per line: the cascade iteration it tripped at, -1 if it did not (Grid2Op's `disc_lines`).
    pub disc_lines: Vec<i32>,
    pub game_over: Option<GameOver>,
    /// The opponent's attack this step (Grid2Op's `opponent_attack_line` / `_duration`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub attack: Option<Attack>,
}

impl StepInfo {
    /// Whether the agent's action was replaced by do-nothing (illegal, ambiguous, or a
    /// redispatch refused).
    pub fn refused(&self) -> bool {
        self.is_illegal || self.is_ambiguous || (self.failed_redispatching && self.game_over.is_none())
    }

    pub fn lines_tripped(&self) -> Vec<usize> {
        self.disc_lines.iter().enumerate().filter(|(_, d)| **d >= 0).map(|(l, _)| l).collect()
    }
}

/// Result of `step` and `simulate`.
#[derive(Debug, Clone)]
pub struct StepResult {
    pub obs: Observation,
    /// The SMAAC training reward (see [`crate::cost::loss_reward`]).
    pub reward: f64,
    /// This step's operational cost as Grid2Op's `L2RPNSandBoxScore` computes it.
    pub score_cost: f64,
    pub done: bool,
    pub info: StepInfo,
}

/// How the rules are applied: at reset (no legality, no overflow protection, counters
/// zeroed after), for a real step, or for a lookahead (the environment's forced
/// disconnections are applied before the agent's action, as Grid2Op's `_ObsEnv` does).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Reset,
    Step,
    Simulate,
}

/// Inputs of a transition that come from the scenario (or the forecast, for simulate).
struct TransitionInputs<'a> {
    injections: Cow<'a, Injections>,
    /// Lines the environment disconnects this step (maintenance, hazards).
    forced_out: Vec<bool>,
    time_next_maintenance: Cow<'a, [i32]>,
    duration_next_maintenance: Cow<'a, [i32]>,
    hazard_duration: Cow<'a, [i32]>,
    calendar: Calendar,
    current_step: i32,
    max_step: i32,
    delta_time: f64,
    forecast: Option<Injections>,
    /// The opponent's attack: its line is forced out, after everything else, for as long as
    /// the attack lasts.
    attack: Option<Attack>,
}

/// Which of `prev`'s lines are connected.
fn line_status_of(net: &Network, topo: &[i32]) -> Vec<bool> {
    net.layout.line_or_pos_topo_vect.iter().zip(&net.layout.line_ex_pos_topo_vect).map(|(&o, &e)| topo[o] > 0 && topo[e] > 0).collect()
}

/// The transition shared by reset, step and simulate.
fn transition(
    net: &Network,
    params: &Parameters,
    prev: &Observation,
    last_topo: &[i32],
    action: &Action,
    mut inputs: TransitionInputs<'_>,
    pf: &mut PowerFlow,
    mode: Mode,
) -> StepResult {
    let n_line = net.n_line();
    let mut info = StepInfo { disc_lines: vec![-1; n_line], ..StepInfo::default() };
    let do_nothing = Action::do_nothing();
    let mut act: &Action = action;
    if let Some(reason) = act.ambiguity(net) {
        act = &do_nothing;
        info.is_ambiguous = true;
        info.reason = Some(reason);
    }
    if let Some(reason) = act.reconnection_problem(net, &prev.line_status, last_topo) {
        act = &do_nothing;
        info.is_illegal = true;
        info.reason = Some(reason);
    }
    let mut impact = act.impact(net, &prev.line_status);
    if mode != Mode::Reset {
        if let Some(reason) = crate::rules::legality(net, params, &impact, &prev.time_before_cooldown_line, &prev.time_before_cooldown_sub) {
            act = &do_nothing;
            impact = act.impact(net, &prev.line_status);
            info.is_illegal = true;
            info.reason = Some(reason);
        }
    }

    // redispatching (Grid2Op's `_aux_apply_redisp`): the agent's amounts join the target (a
    // refused target cancels the whole action), then the dispatch of this step is solved
    let new_p = inputs.injections.gen_p.clone();
    let mut dispatch = DispatchState {
        target: prev.target_dispatch.clone(),
        actual: prev.actual_dispatch.clone(),
        modified: prev.redispatched.clone().unwrap_or_else(|| prev.target_dispatch.iter().map(|t| t.abs() >= 1e-7).collect()),
    };
    if mode != Mode::Reset {
        if let Err(reason) = dispatch::add_redispatch(net, params, &mut dispatch, &act.redispatch, &new_p) {
            act = &do_nothing;
            impact = act.impact(net, &prev.line_status);
            info.failed_redispatching = true;
            info.reason = Some(reason);
        }
        let prev_new_p: Vec<f64> = prev.gen_p_target.iter().zip(&prev.actual_dispatch).map(|(s, a)| s - a).collect();
        if let Err(reason) = dispatch::solve(net, params, &mut dispatch, &new_p, &prev_new_p) {
            info.failed_redispatching = true;
            info.game_over = Some(GameOver::Redispatching(reason));
            return StepResult { obs: game_over_obs(prev, &inputs), reward: loss_reward_error(&info), score_cost: 1.0, done: true, info };
        }
        if dispatch.actual.iter().any(|a| *a != 0.0) {
            let inj = inputs.injections.to_mut();
            for (p, a) in inj.gen_p.iter_mut().zip(&dispatch.actual) {
                *p += a;
            }
        }
    }

    // topology: the agent's action and the environment's forced disconnections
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

    let thermal = &prev.thermal_limit;
    let run = |pf: &mut PowerFlow, topo: &[i32]| -> Result<PfResults, PowerFlowError> {
        if params.ENV_DC {
            pf.dc(topo, &inputs.injections)
        } else {
            pf.ac(topo, &inputs.injections)
        }
    };
    let game_over = |info: StepInfo, err: PowerFlowError| -> StepResult {
        let mut info = info;
        info.game_over = Some(GameOver::PowerFlow(err.to_string()));
        StepResult { obs: game_over_obs(prev, &inputs), reward: loss_reward_error(&info), score_cost: 1.0, done: true, info }
    };
    let mut res = match run(pf, &topo) {
        Ok(r) => r,
        Err(e) => return game_over(info, e),
    };

    // overflow protection and cascade
    if !(params.NO_OVERFLOW_DISCONNECTION || mode == Mode::Reset) {
        let mut counter = prev.timestep_protection_engaged.clone();
        let mut increased = vec![false; n_line];
        let mut iteration = 0;
        loop {
            let status = line_status_of(net, &topo);
            let mut to_disc = vec![false; n_line];
            for l in 0..n_line {
                if !status[l] {
                    continue;
                }
                let a = res.a_or[l];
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
                break;
            }
            for l in 0..n_line {
                if to_disc[l] {
                    info.disc_lines[l] = iteration;
                    topo[net.layout.line_or_pos_topo_vect[l]] = -1;
                    topo[net.layout.line_ex_pos_topo_vect[l]] = -1;
                }
            }
            res = match run(pf, &topo) {
                Ok(r) => r,
                Err(e) => return game_over(info, e),
            };
            iteration += 1;
        }
    }

    // counters and cooldowns (Grid2Op's `_aux_register_env_converged`)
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
        let a = res.a_or[l];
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

    let line_status = line_status_of(net, &topo);
    let rho = res.rho(thermal);
    let storage_theta = storage_theta(net, &topo, &res);
    let obs = Observation {
        calendar: inputs.calendar,
        gen_p: res.gen_p.clone(),
        gen_q: res.gen_q.clone(),
        gen_v: res.gen_v.clone(),
        gen_theta: res.gen_theta.clone(),
        load_p: res.load_p.clone(),
        load_q: res.load_q.clone(),
        load_v: res.load_v.clone(),
        load_theta: res.load_theta.clone(),
        p_or: res.p_or.clone(),
        q_or: res.q_or.clone(),
        v_or: res.v_or.clone(),
        a_or: res.a_or.clone(),
        theta_or: res.theta_or.clone(),
        p_ex: res.p_ex.clone(),
        q_ex: res.q_ex.clone(),
        v_ex: res.v_ex.clone(),
        a_ex: res.a_ex.clone(),
        theta_ex: res.theta_ex.clone(),
        rho,
        line_status,
        timestep_overflow,
        timestep_protection_engaged: protection,
        topo_vect: topo,
        time_before_cooldown_line: cd_line,
        time_before_cooldown_sub: cd_sub,
        time_next_maintenance: inputs.time_next_maintenance.to_vec(),
        duration_next_maintenance: inputs.duration_next_maintenance.to_vec(),
        target_dispatch: dispatch.target,
        actual_dispatch: dispatch.actual,
        shunt_p: res.shunt_p.clone(),
        shunt_q: res.shunt_q.clone(),
        shunt_v: res.shunt_v.clone(),
        shunt_bus: net.shunts.iter().map(|s| if s.in_service { 1 } else { -1 }).collect(),
        current_step: inputs.current_step,
        max_step: inputs.max_step,
        delta_time: inputs.delta_time,
        thermal_limit: thermal.clone(),
        gen_p_target: inputs.injections.gen_p.clone(),
        storage_charge: storage_charge(net, params, prev, inputs.delta_time, mode == Mode::Reset),
        storage_theta,
        forecast: inputs.forecast,
        last_topo: Some(new_last),
        redispatched: Some(dispatch.modified),
    };
    let reward = crate::cost::loss_reward(&obs.load_p, &obs.gen_p);
    let score_cost = crate::cost::step_cost(net, &obs.gen_p, &obs.load_p, &obs.actual_dispatch, inputs.delta_time);
    StepResult { obs, reward, score_cost, done: false, info }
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
    // SMAAC's LossReward on an error: -0.5 if the action was illegal or ambiguous, else -1
    if info.refused() {
        -0.5
    } else {
        -1.0
    }
}

/// The observation Grid2Op shows after a game over: everything off.
fn game_over_obs(prev: &Observation, inputs: &TransitionInputs<'_>) -> Observation {
    let mut o = prev.clone();
    o.calendar = inputs.calendar;
    o.current_step = inputs.current_step;
    for v in [
        &mut o.gen_p, &mut o.gen_q, &mut o.gen_v, &mut o.gen_theta, &mut o.load_p, &mut o.load_q, &mut o.load_v, &mut o.load_theta, &mut o.p_or, &mut o.q_or, &mut o.v_or, &mut o.a_or,
        &mut o.theta_or, &mut o.p_ex, &mut o.q_ex, &mut o.v_ex, &mut o.a_ex, &mut o.theta_ex, &mut o.rho, &mut o.storage_theta,
    ] {
        v.iter_mut().for_each(|x| *x = 0.0);
    }
    o.line_status.iter_mut().for_each(|x| *x = false);
    o.topo_vect.iter_mut().for_each(|x| *x = -1);
    o.forecast = None;
    o
}

/// A one-step lookahead from an observation, as Grid2Op's `obs.simulate(action)`: the
/// forecast injections when the observation carries them, else the current ones; lines
/// whose maintenance starts (or goes on) next step disconnected; the same rules as `step`.
/// `obs` is not modified.
pub fn simulate(net: &Network, params: &Parameters, obs: &Observation, action: &Action, pf: &mut PowerFlow) -> StepResult {
    let n_line = net.n_line();
    let tnm = &obs.time_next_maintenance;
    let dnm = &obs.duration_next_maintenance;
    let mut new_tnm = tnm.clone();
    let mut new_dnm = dnm.clone();
    let mut forced_out = vec![false; n_line];
    for l in 0..n_line {
        let has = tnm[l] != -1;
        let started = has && tnm[l] <= 1;
        let over = has && tnm[l] + dnm[l] <= 1;
        let reconnected = has && tnm[l] + dnm[l] == 1;
        let first = tnm[l] == 1;
        let still = started && !over && !first;
        new_tnm[l] = (tnm[l] - 1).max(-1);
        if still {
            new_tnm[l] = 0;
            new_dnm[l] -= 1 - tnm[l];
        }
        if first {
            new_tnm[l] = 0;
        }
        if reconnected || over {
            new_tnm[l] = -1;
            new_dnm[l] = 0;
        }
        forced_out[l] = first || still;
    }
    let injections = match &obs.forecast {
        Some(f) => Cow::Borrowed(f),
        None => {
            // the time series' production: the set-points without this step's dispatch
            let mut inj = obs.current_injections(net);
            for (p, a) in inj.gen_p.iter_mut().zip(&obs.actual_dispatch) {
                *p -= a;
            }
            Cow::Owned(inj)
        }
    };
    // checked: a hand-made observation must not make the time arithmetic panic
    let next_time = obs.calendar.datetime().and_then(|t| chrono::Duration::try_minutes(obs.delta_time as i64).and_then(|d| t.checked_add_signed(d)));
    let inputs = TransitionInputs {
        injections,
        forced_out,
        time_next_maintenance: Cow::Owned(new_tnm),
        duration_next_maintenance: Cow::Owned(new_dnm),
        hazard_duration: Cow::Owned(vec![0; n_line]),
        calendar: next_time.map(Calendar::of).unwrap_or(obs.calendar),
        current_step: obs.current_step + 1,
        max_step: obs.max_step,
        delta_time: obs.delta_time,
        forecast: None,
        // Grid2Op's simulate has no opponent
        attack: None,
    };
    let fallback_last;
    let last_topo: &[i32] = match &obs.last_topo {
        Some(t) => t,
        None => {
            // unknown history: a disconnected end goes back to bus 1
            fallback_last = obs.topo_vect.iter().map(|b| if *b > 0 { *b } else { 1 }).collect::<Vec<_>>();
            &fallback_last
        }
    };
    let mut r = transition(net, params, obs, last_topo, action, inputs, pf, Mode::Simulate);
    r.done = r.info.game_over.is_some();
    r
}

/// An episode in progress.
pub struct Env {
    spec: Arc<EnvSpec>,
    pf: PowerFlow,
    sim_pf: PowerFlow,
    chronic: Option<(ChronicKey, Arc<Chronic>)>,
    obs: Option<Observation>,
    /// Row of the scenario the current observation comes from.
    row: usize,
    /// Steps played since reset.
    steps: usize,
    max_steps: usize,
    done: bool,
    opponent: Option<Opponent>,
}

/// A copy of the episode in progress, to play ahead of it (a lookahead search) while the
/// original stays where it is. The copy gets solvers of its own: their caches only save time.
impl Clone for Env {
    fn clone(&self) -> Env {
        let net = self.spec.network.clone();
        Env {
            spec: self.spec.clone(),
            pf: PowerFlow::new(net.clone()),
            sim_pf: PowerFlow::new(net),
            chronic: self.chronic.clone(),
            obs: self.obs.clone(),
            row: self.row,
            steps: self.steps,
            max_steps: self.max_steps,
            done: self.done,
            opponent: self.opponent.clone(),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
struct ChronicKey {
    name: String,
    seed: u64,
    maintenance: MaintenanceSource,
    stress: f64,
}

/// Why `reset` failed.
#[derive(Debug, thiserror::Error)]
pub enum ResetError {
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error("unknown scenario `{0}`")]
    UnknownScenario(String),
    #[error("start row {start} leaves no step in scenario `{scenario}` ({rows} rows)")]
    StartOutOfRange { scenario: String, start: usize, rows: usize },
    #[error("the initial power flow failed: {0}")]
    InitialPowerFlow(String),
    #[error("opponent: {0}")]
    Opponent(String),
}

impl Env {
    pub fn new(spec: Arc<EnvSpec>) -> Env {
        let net = spec.network.clone();
        Env { pf: PowerFlow::new(net.clone()), sim_pf: PowerFlow::new(net), spec, chronic: None, obs: None, row: 0, steps: 0, max_steps: 0, done: true, opponent: None }
    }

    pub fn spec(&self) -> &Arc<EnvSpec> {
        &self.spec
    }
    pub fn network(&self) -> &Arc<Network> {
        &self.spec.network
    }
    /// The rules in force (change them between episodes with `params_mut`).
    pub fn params(&self) -> &Parameters {
        &self.spec.params
    }
    pub fn params_mut(&mut self) -> &mut Parameters {
        &mut Arc::make_mut(&mut self.spec).params
    }
    pub fn chronic(&self) -> Option<&Arc<Chronic>> {
        self.chronic.as_ref().map(|c| &c.1)
    }
    pub fn scenario_name(&self) -> Option<&str> {
        self.chronic.as_ref().map(|c| c.0.name.as_str())
    }
    /// The current observation (after `reset`).
    pub fn observation(&self) -> &Observation {
        self.obs.as_ref().expect("reset the environment first")
    }
    pub fn steps_played(&self) -> usize {
        self.steps
    }
    pub fn max_steps(&self) -> usize {
        self.max_steps
    }
    pub fn is_done(&self) -> bool {
        self.done
    }

    fn inputs_for_row(&self, chronic: &Chronic, r: usize) -> TransitionInputs<'static> {
        let net = &self.spec.network;
        let inj = row_injections(net, chronic, r, false).expect("row exists");
        let forecast = row_injections(net, chronic, r, true);
        let forced_out: Vec<bool> = chronic.maintenance_row(r).iter().zip(chronic.hazards_row(r)).map(|(m, h)| *m || *h).collect();
        TransitionInputs {
            injections: Cow::Owned(inj),
            forced_out,
            time_next_maintenance: Cow::Owned(chronic.maintenance_time_row(r).to_vec()),
            duration_next_maintenance: Cow::Owned(chronic.maintenance_duration_row(r).to_vec()),
            hazard_duration: Cow::Owned(chronic.hazard_duration_row(r).to_vec()),
            calendar: Calendar::of(chronic.datetime_of_row(r)),
            current_step: self.steps as i32,
            max_step: self.max_steps as i32,
            delta_time: chronic.interval_minutes as f64,
            forecast,
            attack: None,
        }
    }

    /// Start an episode; returns its first observation.
    pub fn reset(&mut self, opts: &ResetOptions) -> Result<&Observation, ResetError> {
        let name = match &opts.scenario {
            Scenario::Index(i) => self.spec.scenarios.get(*i).cloned().ok_or_else(|| ResetError::UnknownScenario(i.to_string()))?,
            Scenario::Name(n) => self.spec.scenarios.iter().find(|s| *s == n).cloned().ok_or_else(|| ResetError::UnknownScenario(n.clone()))?,
        };
        let key = ChronicKey { name: name.clone(), seed: opts.seed, maintenance: opts.maintenance.clone(), stress: opts.stress };
        let chronic = match &self.chronic {
            Some((k, c)) if *k == key => c.clone(),
            _ => {
                let copts = ChronicOptions { seed: opts.seed, maintenance: opts.maintenance.clone(), stress: opts.stress };
                Arc::new(Chronic::load(&self.spec.network, &self.spec.dir, &name, &copts)?)
            }
        };
        if opts.start + 1 >= chronic.n_rows {
            return Err(ResetError::StartOutOfRange { scenario: name, start: opts.start, rows: chronic.n_rows });
        }
        let available = chronic.n_rows - 1 - opts.start;
        self.max_steps = opts.max_steps.map_or(available, |m| m.min(available));
        // the opponent of `env.reset(seed=k)`: seeded afresh, no draw at reset but a geometric
        // opponent's schedule
        self.opponent = match &self.spec.opponent {
            Some(o) => Some(Opponent::new(o, opts.seed, self.max_steps, chronic.interval_minutes as f64).map_err(ResetError::Opponent)?),
            None => None,
        };
        self.row = opts.start;
        self.steps = 0;
        self.done = false;
        self.pf.clear_cache();
        let net = self.spec.network.clone();
        let init_topo = net.initial_topo_vect();
        // the state before the first row: grid.json, nothing in cooldown
        let blank = blank_observation(&net, &init_topo);
        let inputs = self.inputs_for_row(&chronic, self.row);
        let r = transition(&net, &self.spec.params, &blank, &init_topo, &Action::do_nothing(), inputs, &mut self.pf, Mode::Reset);
        self.chronic = Some((key, chronic));
        if let Some(GameOver::PowerFlow(e)) = &r.info.game_over {
            self.done = true;
            return Err(ResetError::InitialPowerFlow(e.clone()));
        }
        self.obs = Some(r.obs);
        Ok(self.obs.as_ref().unwrap())
    }

    /// Play one step. After `done`, call `reset`.
    pub fn step(&mut self, action: &Action) -> StepResult {
        assert!(!self.done, "the episode is over: call reset");
        let chronic = self.chronic.as_ref().expect("reset first").1.clone();
        self.row += 1;
        self.steps += 1;
        let mut inputs = self.inputs_for_row(&chronic, self.row);
        let prev = self.obs.take().expect("reset first");
        // the opponent sees the observation the agent acted on
        inputs.attack = self.opponent.as_mut().and_then(|o| o.step(&prev));
        let last_topo = prev.last_topo.clone().unwrap_or_else(|| self.spec.network.initial_topo_vect());
        let mut r = transition(&self.spec.network, &self.spec.params, &prev, &last_topo, action, inputs, &mut self.pf, Mode::Step);
        if r.info.game_over.is_none() && self.steps >= self.max_steps {
            r.info.game_over = Some(GameOver::EndOfData);
        }
        r.done = r.info.game_over.is_some();
        self.done = r.done;
        self.obs = Some(r.obs.clone());
        r
    }

    /// `simulate(action)` on the current observation (see [`simulate`]).
    pub fn simulate(&mut self, action: &Action) -> StepResult {
        let obs = self.obs.as_ref().expect("reset first");
        simulate(&self.spec.network, &self.spec.params, obs, action, &mut self.sim_pf)
    }
}

/// Injections of row `r` (or its forecast), as Grid2Op passes them to the backend: the
/// float32 values of the files, voltage set-points divided by the nominal voltage in float32.
fn row_injections(net: &Network, c: &Chronic, r: usize, forecast: bool) -> Option<Injections> {
    let (lp, lq, pp, pv) = if forecast {
        (c.load_p_forecast.as_ref()?, c.load_q_forecast.as_ref(), c.prod_p_forecast.as_ref(), c.prod_v_forecast.as_ref().or(c.prod_v.as_ref()))
    } else {
        (&c.load_p, Some(&c.load_q), Some(&c.prod_p), c.prod_v.as_ref())
    };
    let lq = lq.unwrap_or(&c.load_q);
    let pp = pp.unwrap_or(&c.prod_p);
    let gen_v_pu = match pv {
        Some(pv) => pv.row(r).iter().enumerate().map(|(g, v)| (*v / net.gen_vn_kv(g) as f32) as f64).collect(),
        None => net.gens.iter().map(|g| g.vm_pu).collect(),
    };
    Some(Injections {
        load_p: lp.row(r).iter().map(|v| *v as f64).collect(),
        load_q: lq.row(r).iter().map(|v| *v as f64).collect(),
        gen_p: pp.row(r).iter().map(|v| *v as f64).collect(),
        gen_v_pu,
    })
}

/// The state before an episode's first row.
fn blank_observation(net: &Network, topo: &[i32]) -> Observation {
    let (ng, nl, nline, nsub, nsh) = (net.n_gen(), net.n_load(), net.n_line(), net.n_sub(), net.shunts.len());
    Observation {
        calendar: Calendar { year: 0, month: 0, day: 0, hour_of_day: 0, minute_of_hour: 0, day_of_week: 0 },
        gen_p: vec![0.0; ng],
        gen_q: vec![0.0; ng],
        gen_v: vec![0.0; ng],
        gen_theta: vec![0.0; ng],
        load_p: vec![0.0; nl],
        load_q: vec![0.0; nl],
        load_v: vec![0.0; nl],
        load_theta: vec![0.0; nl],
        p_or: vec![0.0; nline],
        q_or: vec![0.0; nline],
        v_or: vec![0.0; nline],
        a_or: vec![0.0; nline],
        theta_or: vec![0.0; nline],
        p_ex: vec![0.0; nline],
        q_ex: vec![0.0; nline],
        v_ex: vec![0.0; nline],
        a_ex: vec![0.0; nline],
        theta_ex: vec![0.0; nline],
        rho: vec![0.0; nline],
        line_status: line_status_of(net, topo),
        timestep_overflow: vec![0; nline],
        timestep_protection_engaged: vec![0; nline],
        topo_vect: topo.to_vec(),
        time_before_cooldown_line: vec![0; nline],
        time_before_cooldown_sub: vec![0; nsub],
        time_next_maintenance: vec![-1; nline],
        duration_next_maintenance: vec![0; nline],
        target_dispatch: vec![0.0; ng],
        actual_dispatch: vec![0.0; ng],
        shunt_p: vec![0.0; nsh],
        shunt_q: vec![0.0; nsh],
        shunt_v: vec![0.0; nsh],
        shunt_bus: vec![1; nsh],
        current_step: 0,
        max_step: 0,
        delta_time: 5.0,
        thermal_limit: net.thermal_limit_a.clone(),
        gen_p_target: vec![0.0; ng],
        storage_charge: Vec::new(),
        storage_theta: vec![0.0; net.n_storage()],
        forecast: None,
        last_topo: None,
        redispatched: None,
    }
}
