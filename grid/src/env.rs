//! The episode simulator with Grid2Op 1.12's rules: an env folder's static description
//! (`EnvSpec`) and `reset` and `step` of an episode (`Env`). One step is
//! [`crate::transition`], what it reports [`crate::step`]; `simulate` (a one-step lookahead) is
//! [`crate::simulate`].

use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::action::Action;
use crate::chronics::{list_scenarios, Calendar, Chronic, ChronicOptions, MaintenanceSource};
use crate::episode_data::ConfigClasses;
use crate::error::{EnvError, PowerFlowError};
use crate::network::Network;
use crate::observation::{ObsSchema, Observation};
use crate::opponent::{Opponent, OpponentSpec};
use crate::params::Parameters;
use crate::powerflow::ElementFlows;
use crate::powerflow::{Injections, PowerFlow};
use crate::series_cache::SeriesCache;
use crate::simulate::simulate;
pub use crate::step::{GameOver, StepInfo, StepResult};
use crate::transition::{line_status_of, Mode, Transition, TransitionInputs};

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
    /// The Grid2Op classes `config.py` names (what Grid2Op's episode logs describe).
    pub classes: ConfigClasses,
    /// The scenarios' parsed files, shared by every `Env` of this spec and kept across resets.
    pub series_cache: Arc<SeriesCache>,
}

impl EnvSpec {
    pub fn from_dir(dir: impl AsRef<Path>) -> Result<EnvSpec, EnvError> {
        let dir = dir.as_ref().to_path_buf();
        if !dir.join("grid.json").exists() {
            let mut mixes: Vec<String> = std::fs::read_dir(&dir)
                .map(|rd| {
                    rd.filter_map(|e| e.ok())
                        .filter(|e| e.path().join("grid.json").is_file())
                        .map(|e| e.file_name().to_string_lossy().into_owned())
                        .collect()
                })
                .unwrap_or_default();
            if !mixes.is_empty() {
                mixes.sort();
                return Err(EnvError::MultiMix { path: dir, mixes });
            }
        }
        let network = Arc::new(Network::from_env_dir(&dir)?);
        let mut params = Parameters::from_env_dir(&dir)?;
        let config = dir.join("config.py");
        let (obs_schema, opponent, classes) = match std::fs::read_to_string(&config) {
            Ok(text) => {
                let opponent =
                    OpponentSpec::from_config_text(&text, &network).map_err(|(field, msg)| EnvError::format(&config, field, msg))?;
                params.rules_by_area =
                    crate::rules::areas_from_config(&text, &network).map_err(|msg| EnvError::format(&config, "gamerules_class", msg))?;
                let classes = ConfigClasses::from_config_text(&text);
                (ObsSchema::of_class(classes.observation.as_deref()), opponent, classes)
            }
            Err(_) => (ObsSchema::Complete, None, ConfigClasses::default()),
        };
        let scenarios = list_scenarios(&dir)?;
        let series_cache = Arc::new(SeriesCache::from_env()?);
        Ok(EnvSpec { dir, network, params, obs_schema, scenarios, opponent, classes, series_cache })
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
        ResetOptions {
            scenario: Scenario::Index(0),
            seed: 0,
            start: 0,
            max_steps: None,
            maintenance: MaintenanceSource::FromScenario,
            stress: 1.0,
        }
    }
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
        let mut pf = step_solver(&self.spec);
        pf.continue_from(&self.pf);
        Env {
            spec: self.spec.clone(),
            pf,
            sim_pf: PowerFlow::new(self.spec.network.clone()),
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
    InitialPowerFlow(PowerFlowError),
    #[error("opponent: {0}")]
    Opponent(String),
}

impl Env {
    pub fn new(spec: Arc<EnvSpec>) -> Env {
        Env {
            pf: step_solver(&spec),
            sim_pf: PowerFlow::new(spec.network.clone()),
            spec,
            chronic: None,
            obs: None,
            row: 0,
            steps: 0,
            max_steps: 0,
            done: true,
            opponent: None,
        }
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
    /// The scenario row the current observation is of (the episode's start, then one more
    /// every step).
    pub fn row(&self) -> usize {
        self.row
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
            Scenario::Name(n) => {
                self.spec.scenarios.iter().find(|s| *s == n).cloned().ok_or_else(|| ResetError::UnknownScenario(n.clone()))?
            }
        };
        let key = ChronicKey { name: name.clone(), seed: opts.seed, maintenance: opts.maintenance.clone(), stress: opts.stress };
        let chronic = match &self.chronic {
            Some((k, c)) if *k == key => c.clone(),
            _ => {
                let copts = ChronicOptions { seed: opts.seed, maintenance: opts.maintenance.clone(), stress: opts.stress };
                Arc::new(Chronic::load(&self.spec.network, &self.spec.dir, &name, &copts, &self.spec.series_cache)?)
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
        let r = Transition { net: &net, params: &self.spec.params, prev: &blank, last_topo: &init_topo, mode: Mode::Reset }.run(
            &Action::do_nothing(),
            inputs,
            &mut self.pf,
        );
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
        let mut r = Transition { net: &self.spec.network, params: &self.spec.params, prev: &prev, last_topo: &last_topo, mode: Mode::Step }
            .run(action, inputs, &mut self.pf);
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

/// The steps' solver: each step's Newton starts from the step before's solution when the
/// topology has not changed (two iterations on most steps instead of LightSim2Grid's four
/// from the DC angles; the same flows to within its tolerance).
fn step_solver(spec: &EnvSpec) -> PowerFlow {
    let mut pf = PowerFlow::new(spec.network.clone());
    pf.options.warm_start = true;
    pf
}

/// Injections of row `r` (or its forecast), as Grid2Op passes them to the backend: the
/// float32 values of the files, voltage set-points divided by the nominal voltage in float32.
fn row_injections(net: &Network, c: &Chronic, r: usize, forecast: bool) -> Option<Injections> {
    let (lp, lq, pp, pv) = if forecast {
        (
            c.load_p_forecast.as_ref()?,
            c.load_q_forecast.as_ref(),
            c.prod_p_forecast.as_ref(),
            c.prod_v_forecast.as_ref().or(c.prod_v.as_ref()),
        )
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
    let (ng, nline, nsub, nsh) = (net.n_gen(), net.n_line(), net.n_sub(), net.shunts.len());
    Observation {
        calendar: Calendar { year: 0, month: 0, day: 0, hour_of_day: 0, minute_of_hour: 0, day_of_week: 0 },
        flows: ElementFlows::zeros(net),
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
