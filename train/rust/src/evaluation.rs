//! Episodes played as `grid-eval` plays them, one call per episode, for evaluations spread
//! over processes or machines (`python -m train.ray_eval`): the episode list, one episode's
//! result, and the report, all as grid-eval's JSON.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use agent::{AgentKind, GridContext, LoadedModel, OnnxOptions};
use grid::score::ScoreReference;
use grid_eval::{DriverFactory, EpisodeOutputs, EpisodeResult, EpisodeSpec, InProcessFactory, Report};
use pyo3::prelude::*;

use crate::{err, load_spec};

/// The episodes `grid-eval` plays with these options, as JSON (`[EpisodeSpec]`): a held-out
/// `split` (`valid`, `test`) of `splits_file`, or else `scenarios` (all when `None`) with
/// `episodes`, `seed`, `start` and `max_steps` as grid-eval's flags of those names.
#[pyfunction]
#[pyo3(signature = (env_dir, split=None, splits_file="train/splits.json", scenarios=None, episodes=None, seed=0, start=0, max_steps=None))]
// Python's keyword arguments, one Rust argument each
#[allow(clippy::too_many_arguments)]
pub fn eval_episodes(
    env_dir: &str,
    split: Option<&str>,
    splits_file: &str,
    scenarios: Option<Vec<String>>,
    episodes: Option<usize>,
    seed: u64,
    start: usize,
    max_steps: Option<usize>,
) -> PyResult<String> {
    let spec = load_spec(env_dir, None)?;
    let list = match split {
        Some(s) => grid_eval::split_episodes(Path::new(splits_file), &spec.network.name, s).map_err(|e| err(format!("{e:#}")))?,
        None => {
            let names: Vec<String> = scenarios.map_or_else(|| spec.scenarios.clone(), |s| s.iter().map(|n| n.trim().to_string()).collect());
            if names.is_empty() {
                return Err(err("no scenario to play"));
            }
            if let Some(bad) = names.iter().find(|n| !spec.scenarios.contains(n)) {
                return Err(err(format!("unknown scenario `{bad}` (known: {})", spec.scenarios.join(", "))));
            }
            grid_eval::episode_list(&spec, &names, episodes, seed, start, max_steps, 1.0)
        }
    };
    serde_json::to_string(&list).map_err(err)
}

/// The model folder an agent plays with, as `grid-eval` chooses it (`model_dir`, else the one
/// under `./models` for this grid); `None` for the agents without a policy.
fn model_for(kind: AgentKind, model_dir: Option<&str>, spec: &grid::EnvSpec) -> Option<PathBuf> {
    kind.needs_model().then(|| grid_eval::model_dir(model_dir.map(Path::new), Path::new("models"), &spec.network))
}

/// Play one episode (`episode_json`: one item of [`eval_episodes`]) with `agent`
/// in-process, exactly as `grid-eval --jobs 1` does, and score it (the reference runs cached
/// in `cache_dir`); its result as grid-eval's report has it (JSON).
#[pyfunction]
#[pyo3(signature = (env_dir, agent, episode_json, model_dir=None, cache_dir=None, params=None))]
pub fn play_episode(
    py: Python<'_>,
    env_dir: &str,
    agent: &str,
    episode_json: &str,
    model_dir: Option<&str>,
    cache_dir: Option<String>,
    params: Option<Vec<String>>,
) -> PyResult<String> {
    let spec = load_spec(env_dir, params)?;
    let kind: AgentKind = agent.parse().map_err(err)?;
    let ep: EpisodeSpec = serde_json::from_str(episode_json).map_err(err)?;
    let model = match model_for(kind, model_dir, &spec) {
        Some(dir) => {
            Some(Arc::new(LoadedModel::load_with(&dir, &spec.network, OnnxOptions { sessions: 1, intra_threads: 1 }).map_err(err)?))
        }
        None => None,
    };
    let cache = cache_dir.map(PathBuf::from).unwrap_or_else(grid::score::default_cache_dir);
    let result = py.detach(|| -> anyhow::Result<EpisodeResult> {
        let reference = ScoreReference::cached(&cache, &spec, &ep.reset_options())?;
        let factory = InProcessFactory { kind, ctx: GridContext::of(&spec), model, forecast: false };
        let mut driver = factory.make()?;
        grid_eval::run_episode(&spec, &ep, driver.as_mut(), &reference, EpisodeOutputs::default(), &|_, _| {})
    });
    let result = result.map_err(|e| err(format!("scenario {}: {e:#}", ep.scenario)))?;
    serde_json::to_string(&result).map_err(err)
}

/// One agent's report from its episodes' results (in episode order), as `grid-eval --report`
/// writes it; `mode` says where they were played.
#[pyfunction]
#[pyo3(signature = (env_dir, agent, mode, results_json, wall_s, model_dir=None))]
pub fn eval_report(
    env_dir: &str,
    agent: &str,
    mode: &str,
    results_json: Vec<String>,
    wall_s: f64,
    model_dir: Option<&str>,
) -> PyResult<String> {
    let spec = load_spec(env_dir, None)?;
    let kind: AgentKind = agent.parse().map_err(err)?;
    let model = model_for(kind, model_dir, &spec).map(|d| d.display().to_string());
    let episodes: Vec<EpisodeResult> = results_json.iter().map(|r| serde_json::from_str(r)).collect::<Result<_, _>>().map_err(err)?;
    let report = Report::of(&spec.network.name, kind.as_str(), mode.to_string(), model, episodes, wall_s).map_err(err)?;
    serde_json::to_string(&report).map_err(err)
}

/// The `--report` document of several agents' reports (one alone is itself).
#[pyfunction]
pub fn reports_document(env_name: &str, reports_json: Vec<String>) -> PyResult<String> {
    let reports: Vec<Report> = reports_json.iter().map(|r| serde_json::from_str(r)).collect::<Result<_, _>>().map_err(err)?;
    let doc = grid_eval::reports_document(env_name, &reports).map_err(err)?;
    serde_json::to_string_pretty(&doc).map_err(err)
}
