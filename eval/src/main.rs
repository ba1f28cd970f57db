//! grid-eval: score an agent on a Grid2Op environment with the L2RPN 2020 score.
//!
//!     grid-eval                                  # SMAAC on the bundled WCCI env, its scenarios
//!     grid-eval --agent greedy --env data/rte_case5_example --jobs 2 --report out.json
//!     grid-eval compare --agents smaac,greedy,reconnect,do-nothing --episodes 10

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use agent::{AgentKind, GridContext, LoadedModel};
use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use grid::EnvSpec;
use grid_eval::{
    episode_list, evaluate, plot, split_episodes, table, DriverFactory, EpisodeResult, EpisodeSpec, InProcessFactory, Progress, Report,
};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

#[derive(Parser, Debug)]
#[command(name = "grid-eval", version, about = "Score agents on Grid2Op environments (L2RPN 2020 score)")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: RunArgs,
    /// Agent to score.
    #[arg(long, default_value = "smaac", global = true)]
    agent: String,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run several agents on the same episodes and print them side by side.
    Compare {
        /// Comma-separated agents, e.g. smaac,greedy,reconnect,do-nothing
        #[arg(long, value_delimiter = ',')]
        agents: Vec<String>,
    },
    /// Mine the competition agent's action table: a search expert (every split of every
    /// substation) plays the whole scenarios of a split (default `train`); the topologies it
    /// chose most go to `actions.json` of the model folder.
    MineActions {
        /// Model folder to write `actions.json` into (default: the model of this grid).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Entries kept.
        #[arg(long, default_value_t = 300)]
        size: usize,
        /// Splits per substation the expert searches (fewest elements on bus 2 first).
        #[arg(long, default_value_t = agent::GREEDY_CAP)]
        cap: usize,
        /// The expert's maintenance lookahead in steps.
        #[arg(long, default_value_t = 12)]
        expert_lookahead: i32,
        /// Written into the table's `settings`: entries the served agent simulates per search.
        #[arg(long, default_value_t = agent::CompetitionConfig::default().table_size)]
        table_size: usize,
        /// Written into the table's `settings`: the served agent's maintenance lookahead.
        #[arg(long, default_value_t = agent::CompetitionConfig::default().maintenance_lookahead)]
        lookahead: i32,
        /// Written into the table's `settings`: the served agent's recovery threshold (off when
        /// absent).
        #[arg(long)]
        recovery_rho: Option<f64>,
        /// Written into the table's `settings`: splits per goal-space substation the served
        /// agent also simulates when the table lacks them (0: none).
        #[arg(long, default_value_t = 0)]
        goal_space_splits: usize,
        /// Written into the table's `settings`: the least gain in simulated max rho a search's
        /// choice must bring while doing nothing keeps every line within its limit (0: any).
        #[arg(long, default_value_t = 0.0)]
        min_gain: f64,
        /// Written into the table's `settings`: while doing nothing keeps the simulated max rho
        /// below this (next step and maintenance lookahead), the served agent only reconnects
        /// and recovers (absent: it searches at hazard).
        #[arg(long)]
        safe_rho: Option<f64>,
        /// Written into the table's `settings`: the served agent prepares for a maintenance only
        /// when doing nothing with its lines out would bring the simulated max rho to this
        /// (absent: any hazard it brings).
        #[arg(long)]
        prepare_rho: Option<f64>,
        /// Written into the table's `settings`: the served agent waits out an overload while
        /// doing nothing keeps the simulated max rho below this and the rules let every
        /// overloaded line last one more step (absent: it searches at the first overload).
        #[arg(long)]
        overflow_patience: Option<f64>,
    },
}

#[derive(Args, Debug, Clone)]
struct RunArgs {
    /// Grid2Op environment folder.
    #[arg(long, default_value = "data/l2rpn_wcci_2020", global = true, env = "GRIDAGENT_ENV")]
    env: PathBuf,
    /// Model folder for the SMAAC agents (default models/<env name>, else the model of models/
    /// trained on this grid: a generated-scenarios env is served by its original's model).
    #[arg(long, global = true)]
    model: Option<PathBuf>,
    /// Scenarios: `all` or comma-separated names.
    #[arg(long, default_value = "all", global = true)]
    scenarios: String,
    /// Episodes from a split of train/splits.json (train, valid or test) instead of --scenarios.
    #[arg(long, global = true)]
    split: Option<String>,
    #[arg(long, default_value = "train/splits.json", global = true)]
    splits_file: PathBuf,
    /// Seed of the first pass over the scenarios, +1 each pass: Grid2Op's `env.reset(seed=...)` for each episode (it draws the random maintenance).
    #[arg(long, default_value_t = 0, global = true)]
    seed: u64,
    /// Number of episodes (default: one per scenario).
    #[arg(long, global = true)]
    episodes: Option<usize>,
    /// First row of each scenario.
    #[arg(long, default_value_t = 0, global = true)]
    start: usize,
    /// Cap on the steps of an episode.
    #[arg(long, global = true)]
    max_steps: Option<usize>,
    /// Scale loads and productions.
    #[arg(long, default_value_t = 1.0, global = true)]
    stress: f64,
    /// Episodes played at once.
    #[arg(long, default_value_t = 1, global = true)]
    jobs: usize,
    /// Grid2Op parameter override NAME=VALUE (repeatable).
    #[arg(long = "param", global = true)]
    params: Vec<String>,
    /// Write the results as JSON.
    #[arg(long, global = true)]
    report: Option<PathBuf>,
    /// Write one JSON-lines trace per episode in this folder.
    #[arg(long, global = true)]
    trace_dir: Option<PathBuf>,
    /// Draw max rho per step and survival per episode (PNG).
    #[arg(long, global = true)]
    plot: Option<PathBuf>,
    /// Draw each episode's grid on the env's grid_layout.json (PNG): after step N, or at
    /// `game-over` (the state the fatal step was played from; lost episodes only).
    #[arg(long, global = true, value_name = "STEP|game-over")]
    plot_grid: Option<grid_eval::plot_grid::SnapshotAt>,
    /// Write each episode as Grid2Op's Runner does (`EpisodeData`: load it with
    /// `grid2op.Episode.EpisodeData.from_disk(DIR, name)`, or open DIR in grid2viz); one
    /// folder per agent under DIR with `compare`.
    #[arg(long, global = true, value_name = "DIR")]
    episode_logs: Option<PathBuf>,
    /// Where --plot-grid writes its pictures.
    #[arg(long, global = true, default_value = "grids")]
    plot_grid_dir: PathBuf,
    /// Send observations to a running grid-agent over HTTP (e.g. http://127.0.0.1:8080).
    #[arg(long, global = true, conflicts_with = "grpc")]
    server: Option<String>,
    /// ... or over gRPC (e.g. http://127.0.0.1:50051).
    #[arg(long, global = true)]
    grpc: Option<String>,
    /// Send the scenario's horizon-1 forecast with every observation (as Grid2Op's
    /// `obs.get_forecasted_inj()`): the search agents' `simulate` then uses it. Off by default,
    /// so that in-process and served runs see what a plain Grid2Op `obs.to_json()` carries.
    #[arg(long, global = true)]
    forecast: bool,
    /// Replay the maintenance Grid2Op drew for each episode's scenario and seed, from the files
    /// `tools/reference/freeze_maintenance.py` writes here
    /// (`maintenance_<env>_<scenario>_seed<seed>.csv.bz2`), instead of the seed's draw (which is Grid2Op's).
    #[arg(long, global = true)]
    maintenance_dir: Option<PathBuf>,
    /// Cache of the score's reference runs.
    #[arg(long, global = true, env = "GRIDAGENT_CACHE")]
    cache_dir: Option<PathBuf>,
    /// No progress bars.
    #[arg(long, global = true)]
    quiet: bool,
}

struct Bars {
    multi: MultiProgress,
    bars: Mutex<Vec<Option<ProgressBar>>>,
    quiet: bool,
}

impl Bars {
    fn new(n: usize, quiet: bool) -> Bars {
        Bars { multi: MultiProgress::new(), bars: Mutex::new(vec![None; n]), quiet }
    }
}

impl Progress for Bars {
    fn started(&self, i: usize, ep: &EpisodeSpec) {
        if self.quiet {
            return;
        }
        let pb = self.multi.add(ProgressBar::new(1));
        pb.set_style(ProgressStyle::with_template("{prefix:<32} [{bar:40}] {pos}/{len} steps {msg}").unwrap().progress_chars("=> "));
        pb.set_prefix(format!("{} seed {}", ep.scenario, ep.seed));
        self.bars.lock().unwrap()[i] = Some(pb);
    }
    fn step(&self, i: usize, steps: usize, max: usize) {
        if let Some(pb) = &self.bars.lock().unwrap()[i] {
            pb.set_length(max as u64);
            pb.set_position(steps as u64);
        }
    }
    fn finished(&self, i: usize, r: &EpisodeResult) {
        if let Some(pb) = self.bars.lock().unwrap()[i].take() {
            pb.finish_with_message(format!("score {:.2}", r.score));
        }
    }
}

fn factory(kind: AgentKind, ctx: &GridContext, model: &Option<Arc<LoadedModel>>, run: &RunArgs) -> Result<Box<dyn DriverFactory>> {
    if run.server.is_some() || run.grpc.is_some() {
        return grid_eval::remote::factory(kind, ctx, run.server.as_deref(), run.grpc.as_deref(), run.forecast);
    }
    if kind.needs_model() && model.is_none() {
        bail!("agent {kind} needs a model (--model)");
    }
    Ok(Box::new(InProcessFactory {
        kind,
        ctx: ctx.clone(),
        model: if kind.needs_model() { model.clone() } else { None },
        forecast: run.forecast,
    }))
}

fn run(cli: Cli) -> Result<()> {
    let run = cli.run.clone();
    if !run.env.is_dir() {
        bail!("environment folder {} not found", run.env.display());
    }
    let mut spec = EnvSpec::from_dir(&run.env)?;
    spec.params.apply_overrides(&run.params).map_err(|e| anyhow::anyhow!("--param {e}"))?;
    let spec = Arc::new(spec);
    let name = spec.network.name.clone();
    let model_dir = grid_eval::model_dir(run.model.as_deref(), Path::new("models"), &spec.network);
    let agents: Vec<String> = match &cli.command {
        Some(Command::Compare { agents }) if !agents.is_empty() => agents.clone(),
        Some(Command::Compare { .. }) => bail!("compare needs --agents a,b,..."),
        Some(Command::MineActions {
            out,
            size,
            cap,
            expert_lookahead,
            table_size,
            lookahead,
            recovery_rho,
            goal_space_splits,
            min_gain,
            safe_rho,
            prepare_rho,
            overflow_patience,
        }) => {
            let settings = agent::CompetitionConfig {
                table_size: *table_size,
                maintenance_lookahead: *lookahead,
                policy: true,
                recovery_rho: *recovery_rho,
                goal_space_splits: *goal_space_splits,
                min_gain: *min_gain,
                safe_rho: *safe_rho,
                redispatch: false,
                prepare_rho: *prepare_rho,
                overflow_patience: *overflow_patience,
            };
            return mine_actions(&spec, &run, out.clone().unwrap_or(model_dir), *size, *cap, *expert_lookahead, settings);
        }
        None => vec![cli.agent.clone()],
    };
    let kinds: Vec<AgentKind> = agents.iter().map(|a| a.parse::<AgentKind>()).collect::<Result<_, _>>()?;
    let episodes: Vec<EpisodeSpec> = match &run.split {
        Some(split) => split_episodes(&run.splits_file, &name, split)?,
        None => {
            let scenarios: Vec<String> = if run.scenarios == "all" {
                spec.scenarios.clone()
            } else {
                run.scenarios
                    .split(',')
                    .map(|s| {
                        spec.scenarios
                            .iter()
                            .find(|n| *n == s.trim())
                            .cloned()
                            .with_context(|| format!("unknown scenario `{s}` (known: {})", spec.scenarios.join(", ")))
                    })
                    .collect::<Result<_>>()?
            };
            episode_list(&spec, &scenarios, run.episodes, run.seed, run.start, run.max_steps, run.stress)
        }
    };
    let mut episodes = episodes;
    if let Some(dir) = &run.maintenance_dir {
        for ep in &mut episodes {
            let f = ep.frozen_maintenance(dir, &name);
            if !f.is_file() {
                bail!("--maintenance-dir: no {} (tools/reference/freeze_maintenance.py writes it)", f.display());
            }
            ep.maintenance_file = Some(f);
        }
    }
    let ctx = GridContext::of(&spec);
    let remote = run.server.is_some() || run.grpc.is_some();
    let model = if kinds.iter().any(|k| k.needs_model()) && !remote {
        // one session per job: a session runs one call at a time
        Some(Arc::new(LoadedModel::load_with(
            &model_dir,
            &spec.network,
            agent::OnnxOptions { sessions: run.jobs.max(1), intra_threads: 1 },
        )?))
    } else {
        None
    };
    let cache_dir = run.cache_dir.clone().unwrap_or_else(grid_eval::default_cache_dir);
    // --plot-grid's layout and folder checked before any episode is played
    let grid_layout = match run.plot_grid {
        Some(_) => {
            std::fs::create_dir_all(&run.plot_grid_dir).with_context(|| format!("{}: cannot create", run.plot_grid_dir.display()))?;
            Some(grid_eval::plot_grid::read_layout(&run.env, &spec.network)?)
        }
        None => None,
    };
    if run.episode_logs.is_some() {
        grid_eval::episode_logs::spaces_of(&spec)?;
    }
    let mut reports: Vec<Report> = Vec::new();
    for kind in &kinds {
        let f = factory(*kind, &ctx, &model, &run)?;
        let bars = Bars::new(episodes.len(), run.quiet);
        let trace_dir = run.trace_dir.as_ref().map(|d| grid_eval::agent_dir(d, kind.as_str(), kinds.len()));
        let model_label = kind.needs_model().then(|| model_dir.display().to_string());
        let episode_logs = run.episode_logs.as_ref().map(|d| grid_eval::agent_dir(d, kind.as_str(), kinds.len()));
        let outputs =
            grid_eval::RunOutputs { trace_dir: trace_dir.as_deref(), snapshot: run.plot_grid, episode_logs: episode_logs.as_deref() };
        let report = evaluate(&spec, &episodes, f.as_ref(), run.jobs, &cache_dir, outputs, &bars, kind.as_str(), model_label)?;
        drop(bars);
        print!("{}", table(&report));

        reports.push(report);
    }
    if reports.len() > 1 {
        println!("\n{:<16} {:>10} {:>12} {:>10}", "agent", "mean score", "survival %", "wall s");
        for r in &reports {
            println!("{:<16} {:>10.2} {:>12.1} {:>10.1}", r.agent, r.mean_score, 100.0 * r.mean_survival, r.wall_s);
        }
        println!();
        for line in grid_eval::reading::plain_readings(&reports) {
            println!("{line}");
        }
    }
    if let Some(path) = &run.report {
        let doc = grid_eval::reports_document(&name, &reports)?;
        std::fs::write(path, serde_json::to_string_pretty(&doc)?)
            .with_context(|| format!("{}: cannot write the report", path.display()))?;
    }
    if let Some(path) = &run.plot {
        // the threshold the agents' hazard rules use: the model's, else the rules' default
        let hazard = match &model {
            Some(m) => m.meta.features.danger_rho,
            None => agent::features::FeatureSpec::unnormalised(&spec.network).danger_rho,
        };
        plot::plot(&reports, path, Some(hazard))?;
    }
    if let Some(subs) = &grid_layout {
        for report in &reports {
            draw_grids(&spec, subs, report, &run.plot_grid_dir)?;
        }
    }
    Ok(())
}

/// `--plot-grid`: one picture per episode that reached the asked moment, named after the
/// agent, the episode's index in the report, its scenario, seed and step.
fn draw_grids(spec: &Arc<EnvSpec>, subs: &[(f64, f64)], report: &Report, dir: &std::path::Path) -> Result<()> {
    let mut written = 0;
    for (i, ep) in report.episodes.iter().enumerate() {
        let Some(snap) = &ep.snapshot else { continue };
        let path = dir.join(format!("grid_{}_{}_step{}.png", report.agent, grid_eval::episode_name(i, &ep.scenario, ep.seed), snap.step));
        let title = format!("{} — {} — {} seed {}", report.env, report.agent, ep.scenario, ep.seed);
        grid_eval::plot_grid::draw_grid(&path, &spec.network, subs, snap, &title)?;
        written += 1;
    }
    let skipped = report.episodes.len() - written;
    println!(
        "grid pictures of {}: {written} in {}{}",
        report.agent,
        dir.display(),
        if skipped > 0 { format!(" ({skipped} episode(s) did not reach that moment)") } else { String::new() }
    );
    Ok(())
}

fn mine_actions(
    spec: &Arc<EnvSpec>,
    run: &RunArgs,
    out: PathBuf,
    size: usize,
    cap: usize,
    expert_lookahead: i32,
    settings: agent::CompetitionConfig,
) -> Result<()> {
    let meta = agent::ModelMeta::load(&out, &spec.network)?;
    let split = run.split.clone().unwrap_or_else(|| "train".into());
    let episodes = grid_eval::split_scenarios(&run.splits_file, &spec.network.name, &split, run.seed)?;
    // the command as a user types it (the binary by its name, not the path it ran from)
    let args = std::env::args().skip(1).map(|a| if a.contains(' ') { format!("'{a}'") } else { a });
    let command = std::iter::once("grid-eval".to_string()).chain(args).collect::<Vec<_>>().join(" ");
    let opts = grid_eval::mine::MineOptions { cap, maintenance_lookahead: expert_lookahead, size, jobs: run.jobs, command, settings };
    let bars = Bars::new(episodes.len(), run.quiet);
    let t0 = std::time::Instant::now();
    let table = grid_eval::mine::mine(spec, &episodes, &meta.features, &opts, &bars)?;
    drop(bars);
    let path = table.save(&out).with_context(|| format!("{}: cannot write the table", out.display()))?;
    let p = &table.provenance;
    println!(
        "{}: {} topologies (of {} searched) from {} searches on {} scenarios; the expert survived {} of {} steps ({:.1} %); {:.0} s",
        path.display(),
        table.actions.len(),
        p.expert_candidates,
        p.searches,
        p.scenarios.len(),
        p.steps_played,
        p.steps_max,
        100.0 * p.steps_played as f64 / p.steps_max.max(1) as f64,
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

fn main() {
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        // one line that names the problem
        let chain: Vec<String> = e.chain().map(|c| c.to_string()).collect();
        eprintln!("error: {}", chain.join(": "));
        std::process::exit(2);
    }
}
