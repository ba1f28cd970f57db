//! `grid-eval`: plays episodes with an agent (in-process, or a running `grid-agent` over
//! HTTP or gRPC) and scores them with the L2RPN 2020 score.
//!
//! The agent always sees an observation as a remote agent would: the Grid2Op JSON of the
//! environment's observation, read back (no forecasts, no internal history). That is what
//! makes in-process and remote runs give the same actions.

pub mod episode_logs;
pub mod mine;
#[cfg(feature = "plot")]
pub mod plot;
#[cfg(feature = "plot")]
pub mod plot_grid;
pub mod reading;
#[cfg(feature = "remote")]
pub mod remote;
pub mod snapshot;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use agent::splits::{EnvSplit, SplitName};
use agent::{make_agent, Agent, AgentKind, GridContext, LoadedModel};
use anyhow::{bail, Context, Result};
use grid::chronics::MaintenanceSource;
use grid::score::{EpisodeCosts, ScoreReference};
use grid::{Action, Env, EnvSpec, Observation, ResetOptions, Scenario};
use serde::Serialize;
use serde_json::json;
use snapshot::{GridSnapshot, SnapshotAt};

/// One episode to play.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct EpisodeSpec {
    pub scenario: String,
    pub seed: u64,
    pub start: usize,
    pub max_steps: Option<usize>,
    pub stress: f64,
    /// A maintenance schedule to replay instead of the scenario's (e.g. the one Grid2Op drew
    /// for this seed, `--maintenance-dir`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub maintenance_file: Option<PathBuf>,
}

impl EpisodeSpec {
    pub fn new(scenario: String, seed: u64, start: usize, max_steps: Option<usize>, stress: f64) -> EpisodeSpec {
        EpisodeSpec { scenario, seed, start, max_steps, stress, maintenance_file: None }
    }

    pub fn reset_options(&self) -> ResetOptions {
        ResetOptions {
            scenario: Scenario::Name(self.scenario.clone()),
            seed: self.seed,
            start: self.start,
            max_steps: self.max_steps,
            maintenance: self.maintenance_file.clone().map_or(MaintenanceSource::FromScenario, MaintenanceSource::File),
            stress: self.stress,
        }
    }

    /// The file `tools/reference/freeze_maintenance.py` writes for this episode in `dir`.
    pub fn frozen_maintenance(&self, dir: &Path, env_name: &str) -> PathBuf {
        dir.join(format!("maintenance_{env_name}_{}_seed{}.csv.bz2", self.scenario, self.seed))
    }
}

/// The episodes of a run: every selected scenario in turn, the seed increasing by one at
/// each pass over them, `n_episodes` in all (default: one per scenario).
pub fn episode_list(
    spec: &EnvSpec,
    scenarios: &[String],
    n_episodes: Option<usize>,
    seed: u64,
    start: usize,
    max_steps: Option<usize>,
    stress: f64,
) -> Vec<EpisodeSpec> {
    let n = n_episodes.unwrap_or(scenarios.len());
    let _ = spec;
    (0..n)
        .map(|i| EpisodeSpec::new(scenarios[i % scenarios.len()].clone(), seed + (i / scenarios.len()) as u64, start, max_steps, stress))
        .collect()
}

/// Episodes of a named held-out split (`valid`, `test`) of `train/splits.json` for this
/// environment ([`agent::splits`]).
pub fn split_episodes(splits_file: &Path, env_name: &str, split: &str) -> Result<Vec<EpisodeSpec>> {
    let name: SplitName = split.parse().map_err(anyhow::Error::msg)?;
    let s = EnvSplit::load(splits_file, env_name)?;
    let entries = s.episodes(name).with_context(|| {
        format!("{}: the `{split}` split of {env_name} is training windows, not episodes (use valid or test)", splits_file.display())
    })?;
    Ok(entries.iter().map(|e| EpisodeSpec::new(e.scenario.clone(), e.seed, e.start, e.max_steps, e.stress)).collect())
}

/// The scenarios of a named split, whole, with seeds `seed`, `seed + 1`, ...: a training split's
/// scenario list (its windows are for the trainer) or one per held-out entry.
pub fn split_scenarios(splits_file: &Path, env_name: &str, split: &str, seed: u64) -> Result<Vec<EpisodeSpec>> {
    let name: SplitName = split.parse().map_err(anyhow::Error::msg)?;
    let names = EnvSplit::load(splits_file, env_name)?.scenarios(name);
    if names.is_empty() {
        bail!("{}: the `{split}` split for {env_name} names no scenario", splits_file.display());
    }
    Ok(names.into_iter().enumerate().map(|(i, scenario)| EpisodeSpec::new(scenario, seed + i as u64, 0, None, 1.0)).collect())
}

/// What a driver answers for one observation: the action, and the agent's account of it as
/// the API serialises [`agent::Reason`] (what traces record; `None` when the agent gave none).
pub struct Played {
    pub action: Action,
    pub reason: Option<serde_json::Value>,
}

/// Who decides: an in-process agent, or a running server.
pub trait Driver: Send {
    /// A new episode starts.
    fn begin(&mut self) -> Result<()>;
    /// The action for this observation (Grid2Op JSON of it is what a remote agent gets).
    fn act(&mut self, obs: &Observation, obs_json: &serde_json::Value) -> Result<Played>;
    /// The episode is over (release server-side state).
    fn end(&mut self);
}

/// An agent of the `agent` crate, in this process.
pub struct InProcess {
    pub agent: Box<dyn Agent>,
    pub kind: AgentKind,
    pub net: Arc<grid::Network>,
    /// Pass the environment's horizon-1 forecast along (as a harness sends it to the server).
    pub forecast: bool,
}

impl Driver for InProcess {
    fn begin(&mut self) -> Result<()> {
        self.agent.reset();
        Ok(())
    }
    fn act(&mut self, obs: &Observation, obs_json: &serde_json::Value) -> Result<Played> {
        // exactly what a server would parse
        let mut seen = Observation::from_grid2op_json(&self.net, obs_json)?;
        if self.forecast {
            seen.forecast = obs.forecast.clone();
        }
        let mut d = self.agent.act(&seen)?;
        d.mark_forecast(self.kind, &seen);
        Ok(Played { action: d.action, reason: Some(serde_json::to_value(&d.reason)?) })
    }
    fn end(&mut self) {}
}

/// How to build a driver for each episode.
pub trait DriverFactory: Sync {
    fn make(&self) -> Result<Box<dyn Driver>>;
    fn describe(&self) -> String;
}

pub struct InProcessFactory {
    pub kind: AgentKind,
    pub ctx: GridContext,
    pub model: Option<Arc<LoadedModel>>,
    pub forecast: bool,
}

impl DriverFactory for InProcessFactory {
    fn make(&self) -> Result<Box<dyn Driver>> {
        let agent = make_agent(self.kind, &self.ctx, self.model.as_deref())?;
        Ok(Box::new(InProcess { agent, kind: self.kind, net: self.ctx.network.clone(), forecast: self.forecast }))
    }
    fn describe(&self) -> String {
        format!("{} (in-process)", self.kind)
    }
}

/// What one episode gave.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct EpisodeResult {
    pub scenario: String,
    pub seed: u64,
    pub start: usize,
    pub stress: f64,
    /// The maintenance schedule replayed (`--maintenance-dir`), when not the seed's draw.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub maintenance_file: Option<PathBuf>,
    pub steps_played: usize,
    pub max_steps: usize,
    /// `null` when the episode reached its end.
    pub game_over: Option<String>,
    pub score: f64,
    pub n_actions: usize,
    pub n_illegal: usize,
    pub max_rho: f64,
    pub env_step_s: f64,
    pub agent_s: f64,
    pub wall_s: f64,
    #[serde(skip)]
    pub max_rho_per_step: Vec<f64>,
    /// Steps at which the agent's action was not do-nothing (1-based, as `max_rho_per_step`
    /// indexes the state after each step).
    pub action_steps: Vec<usize>,
    /// The grid at the moment `--plot-grid` asked for, when the episode reached it.
    #[serde(skip)]
    pub snapshot: Option<GridSnapshot>,
}

/// What an episode writes or keeps besides its result.
#[derive(Debug, Clone, Copy, Default)]
pub struct EpisodeOutputs<'a> {
    /// One JSON line per step.
    pub trace: Option<&'a Path>,
    /// The grid at this moment, for `--plot-grid`.
    pub snapshot: Option<SnapshotAt>,
    /// Grid2Op's `EpisodeData` of the episode ([`episode_logs`]).
    pub episode_log: Option<EpisodeLogTo<'a>>,
}

/// Where an episode's Grid2Op log goes, and the classes it is written in (resolved once per
/// run, by [`episode_logs::write_spaces`]).
#[derive(Debug, Clone, Copy)]
pub struct EpisodeLogTo<'a> {
    pub dir: &'a Path,
    pub spaces: grid::episode_data::Spaces,
}

/// The name of episode `index` of a run: its trace's file stem, its `--episode-logs` folder.
pub fn episode_name(index: usize, scenario: &str, seed: u64) -> String {
    format!("{index:03}_{scenario}_seed{seed}")
}

/// Play one episode with `driver`; write its trace (JSON lines) if asked.
pub fn run_episode(
    spec: &Arc<EnvSpec>,
    ep: &EpisodeSpec,
    driver: &mut dyn Driver,
    reference: &ScoreReference,
    outputs: EpisodeOutputs<'_>,
    on_step: &dyn Fn(usize, usize),
) -> Result<EpisodeResult> {
    let trace = outputs.trace;
    let t0 = Instant::now();
    let net = spec.network.clone();
    let mut env = Env::new(spec.clone());
    env.reset(&ep.reset_options()).with_context(|| format!("scenario {}", ep.scenario))?;
    let max_steps = env.max_steps();
    let mut trace_out = match trace {
        Some(p) => Some(std::io::BufWriter::new(std::fs::File::create(p).with_context(|| format!("{}: cannot create", p.display()))?)),
        None => None,
    };
    // the agent's input, built once per observation (the log's rows are taken from it too)
    let mut obs_json = env.observation().to_grid2op_json(&net, spec.obs_schema);
    let mut log = match outputs.episode_log {
        Some(to) => Some(
            episode_logs::EpisodeLog::start(&env, to.spaces, &obs_json)
                .with_context(|| format!("--episode-logs, scenario {}", ep.scenario))?,
        ),
        None => None,
    };
    driver.begin()?;
    let (mut env_s, mut agent_s) = (0.0, 0.0);
    let mut costs = EpisodeCosts::default();
    let (mut n_actions, mut n_illegal) = (0, 0);
    let mut max_rho_per_step = vec![env.observation().max_rho()];
    let mut action_steps = Vec::new();
    let mut game_over = None;
    let mut snapshot = (outputs.snapshot == Some(SnapshotAt::Step(0))).then(|| GridSnapshot::of(0, env.observation()));
    loop {
        let obs = env.observation().clone();
        let ta = Instant::now();
        let action = driver.act(&obs, &obs_json);
        let this_agent_s = ta.elapsed().as_secs_f64();
        agent_s += this_agent_s;
        let Played { action, reason } = match action {
            Ok(a) => a,
            Err(e) => {
                driver.end();
                return Err(e.context(format!("scenario {} step {}", ep.scenario, env.steps_played() + 1)));
            }
        };
        if !action.is_do_nothing() {
            n_actions += 1;
            action_steps.push(env.steps_played() + 1);
        }
        let te = Instant::now();
        let r = env.step(&action);
        env_s += te.elapsed().as_secs_f64();
        n_illegal += r.info.refused() as usize;
        obs_json = r.obs.to_grid2op_json(&net, spec.obs_schema);
        if let Some(log) = log.as_mut() {
            if let Err(e) = log.record(&env, &action, &r, &obs_json, this_agent_s) {
                driver.end();
                return Err(e.context(format!("--episode-logs, scenario {}", ep.scenario)));
            }
        }
        costs.push(r.score_cost, &r.obs.flows.load_p);
        max_rho_per_step.push(r.obs.max_rho());
        on_step(env.steps_played(), max_steps);
        // a fatal step leaves the empty grid of a game over: nothing to draw there
        let fatal = r.done && r.info.game_over.as_ref().is_some_and(|g| g.is_failure());
        if outputs.snapshot == Some(SnapshotAt::Step(env.steps_played())) && !fatal {
            snapshot = Some(GridSnapshot::of(env.steps_played(), &r.obs));
        }
        if let Some(w) = trace_out.as_mut() {
            let line = json!({
                "step": env.steps_played(),
                "action": action.to_grid2op_dict(&net),
                "rho": r.obs.rho,
                "line_status": r.obs.line_status,
                "topo_vect": r.obs.topo_vect,
                "reward": r.reward,
                "done": r.done,
                "info": r.info,
                // why the agent played it (kind, hazard, simulated max rho, note)
                "reason": reason,
                // as Grid2Op's info shows the opponent: a mask over lines (null without an attack)
                // and the attack's remaining steps, this one included (0 without)
                "opponent_attack_line": r.info.attack.as_ref().map(|a| (0..net.n_line()).map(|l| a.lines.contains(&l)).collect::<Vec<bool>>()),
                "opponent_attack_duration": r.info.attack.as_ref().map_or(0, |a| a.remaining),
            });
            writeln!(w, "{line}")?;
        }
        if r.done {
            if let Some(g) = r.info.game_over.filter(|g| g.is_failure()) {
                game_over = Some(g.to_string());
                if outputs.snapshot == Some(SnapshotAt::GameOver) {
                    // the state the fatal step was played from
                    snapshot = Some(GridSnapshot::of(env.steps_played() - 1, &obs));
                }
            }
            break;
        }
    }
    driver.end();
    if let Some(mut w) = trace_out {
        w.flush()?;
    }
    if let (Some(log), Some(to)) = (&log, outputs.episode_log) {
        log.write(to.dir, &env, ep, &episode_logs::EpisodeTimes { env_s, agent_s, wall_s: t0.elapsed().as_secs_f64() })?;
    }
    let played = env.steps_played();
    Ok(EpisodeResult {
        scenario: ep.scenario.clone(),
        seed: ep.seed,
        start: ep.start,
        stress: ep.stress,
        maintenance_file: ep.maintenance_file.clone(),
        steps_played: played,
        max_steps,
        game_over,
        score: reference.score(&costs),
        n_actions,
        n_illegal,
        max_rho: max_rho_per_step[..max_rho_per_step.len() - (played < max_steps) as usize].iter().copied().fold(0.0, f64::max),
        env_step_s: env_s,
        agent_s,
        wall_s: t0.elapsed().as_secs_f64(),
        max_rho_per_step,
        action_steps,
        snapshot,
    })
}

/// What a run writes or keeps besides its report.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOutputs<'a> {
    /// One JSON-lines trace per episode in this folder.
    pub trace_dir: Option<&'a Path>,
    /// Each episode's grid at this moment, for `--plot-grid`.
    pub snapshot: Option<SnapshotAt>,
    /// Grid2Op `EpisodeData` logs: the spaces in this folder, one sub-folder per episode.
    pub episode_logs: Option<&'a Path>,
}

/// A whole evaluation of one agent.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct Report {
    pub env: String,
    pub agent: String,
    pub mode: String,
    pub model: Option<String>,
    pub mean_score: f64,
    pub mean_survival: f64,
    pub wall_s: f64,
    pub episodes: Vec<EpisodeResult>,
}

/// Observer of a run's progress (the CLI draws progress bars with it).
pub trait Progress: Sync {
    fn started(&self, _index: usize, _ep: &EpisodeSpec) {}
    fn step(&self, _index: usize, _steps: usize, _max: usize) {}
    fn finished(&self, _index: usize, _r: &EpisodeResult) {}
}

pub struct NoProgress;
impl Progress for NoProgress {}

/// `work` on every item, `jobs` threads at a time; the results in item order, or the first error
/// in item order (after one fails no more are started).
pub fn in_parallel<T: Sync, R: Send>(items: &[T], jobs: usize, work: impl Fn(usize, &T) -> Result<R> + Sync) -> Result<Vec<R>> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<R>>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    let worker = || loop {
        let i = next.fetch_add(1, Ordering::SeqCst);
        if i >= items.len() {
            break;
        }
        let r = work(i, &items[i]);
        if r.is_err() {
            // no point starting more
            next.store(items.len(), Ordering::SeqCst);
        }
        results.lock().unwrap()[i] = Some(r);
    };
    std::thread::scope(|s| {
        for _ in 0..jobs.max(1).min(items.len().max(1)) {
            s.spawn(worker);
        }
    });
    results.into_inner().unwrap().into_iter().flatten().collect()
}

/// Score `episodes` with drivers from `factory`, `jobs` at a time. Results are in episode
/// order and do not depend on `jobs`.
// the bindings' play_episode and the CLI both call it with their own pieces
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    spec: &Arc<EnvSpec>,
    episodes: &[EpisodeSpec],
    factory: &dyn DriverFactory,
    jobs: usize,
    cache_dir: &Path,
    outputs: RunOutputs<'_>,
    progress: &dyn Progress,
    agent_label: &str,
    model: Option<String>,
) -> Result<Report> {
    let trace_dir = outputs.trace_dir;
    let t0 = Instant::now();
    if let Some(d) = trace_dir {
        std::fs::create_dir_all(d).with_context(|| format!("{}: cannot create", d.display()))?;
    }
    let log_spaces = match outputs.episode_logs {
        Some(d) => Some(episode_logs::write_spaces(d, spec)?),
        None => None,
    };
    let out = in_parallel(episodes, jobs, |i, ep| {
        progress.started(i, ep);
        let reference = ScoreReference::cached(cache_dir, spec, &ep.reset_options())
            .with_context(|| format!("reference runs for scenario {}", ep.scenario))?;
        let mut driver = factory.make()?;
        let name = episode_name(i, &ep.scenario, ep.seed);
        let trace = trace_dir.map(|d| d.join(format!("{name}.jsonl")));
        let log_dir = outputs.episode_logs.map(|d| d.join(&name));
        let episode_log = log_dir.as_deref().zip(log_spaces).map(|(dir, spaces)| EpisodeLogTo { dir, spaces });
        let res = run_episode(
            spec,
            ep,
            driver.as_mut(),
            &reference,
            EpisodeOutputs { trace: trace.as_deref(), snapshot: outputs.snapshot, episode_log },
            &|s, m| progress.step(i, s, m),
        )?;
        progress.finished(i, &res);
        Ok(res)
    })?;
    Report::of(&spec.network.name, agent_label, factory.describe(), model, out, t0.elapsed().as_secs_f64())
}

impl Report {
    /// The report of one agent's `episodes` (in order), with their means.
    pub fn of(env: &str, agent: &str, mode: String, model: Option<String>, episodes: Vec<EpisodeResult>, wall_s: f64) -> Result<Report> {
        if episodes.is_empty() {
            bail!("no episode was played");
        }
        let n = episodes.len() as f64;
        let mean_score = episodes.iter().map(|r| r.score).sum::<f64>() / n;
        let mean_survival = episodes.iter().map(|r| r.steps_played as f64 / r.max_steps.max(1) as f64).sum::<f64>() / n;
        Ok(Report { env: env.to_string(), agent: agent.to_string(), mode, model, mean_score, mean_survival, wall_s, episodes })
    }
}

/// The `--report` document of a run: the report of its one agent, or `{"env", "agents": [...]}`.
pub fn reports_document(env: &str, reports: &[Report]) -> Result<serde_json::Value> {
    Ok(match reports {
        [one] => serde_json::to_value(one)?,
        many => json!({ "env": env, "agents": many }),
    })
}

/// The per-episode table the CLI prints.
pub fn table(report: &Report) -> String {
    let mut s = String::new();
    s.push_str(&format!("{} — {} on {}\n", report.agent, report.mode, report.env));
    s.push_str(&format!(
        "{:<22} {:>5} {:>12} {:>8} {:>8} {:>8} {:>8} {:>8}  {}\n",
        "scenario", "seed", "steps", "score", "actions", "illegal", "max rho", "wall s", "game over"
    ));
    for e in &report.episodes {
        s.push_str(&format!(
            "{:<22} {:>5} {:>5} / {:<5} {:>8.2} {:>8} {:>8} {:>8.3} {:>8.2}  {}\n",
            e.scenario,
            e.seed,
            e.steps_played,
            e.max_steps,
            e.score,
            e.n_actions,
            e.n_illegal,
            e.max_rho,
            e.wall_s,
            e.game_over.as_deref().unwrap_or("-")
        ));
    }
    s.push_str(&format!(
        "mean score {:.2} over {} episode(s), mean survival {:.1} %, {:.1} s\n",
        report.mean_score,
        report.episodes.len(),
        100.0 * report.mean_survival,
        report.wall_s
    ));
    s
}

/// Where one agent's traces or logs go in a run of `n_agents`: `dir` itself for one agent,
/// `dir/<agent>` for several.
pub fn agent_dir(dir: &Path, agent: &str, n_agents: usize) -> PathBuf {
    if n_agents > 1 {
        dir.join(agent)
    } else {
        dir.to_path_buf()
    }
}

/// The model folder the SMAAC agents play with: `explicit`, else the one under `models_root`
/// for this grid ([`agent::ModelMeta::find_for`]), else `models_root/<env>`.
pub fn model_dir(explicit: Option<&Path>, models_root: &Path, net: &grid::Network) -> PathBuf {
    explicit
        .map(Path::to_path_buf)
        .unwrap_or_else(|| agent::ModelMeta::find_for(models_root, net).unwrap_or_else(|| models_root.join(&net.name)))
}

/// Default cache of the reference runs.
pub fn default_cache_dir() -> PathBuf {
    grid::score::default_cache_dir()
}
