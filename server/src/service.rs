//! The decision service shared by the HTTP and gRPC front ends: loaded models, the episode
//! registry (per-episode agent state), and one `act`.

use std::collections::HashMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use agent::{
    make_agent, Agent, AgentError, AgentKind, BatchOptions, BatchingPolicy, GridContext, LoadedModel, ModelMeta, OnnxOptions, Reason,
};
use grid::{Action, EnvSpec, Network, ObsError, ObsSchema, Observation};

use crate::metrics::Metrics;
use crate::tenants::Client;

/// A client's string as an error message shows it: at most 64 characters (an error never
/// echoes a megabyte back).
pub fn shown(s: &str) -> String {
    match s.char_indices().nth(64) {
        Some((i, _)) => format!("{}…", &s[..i]),
        None => s.to_string(),
    }
}

/// What a client is told when a decision failed inside the server (the details are logged).
pub const INTERNAL_FAILURE: &str = "the agent failed on this observation (an internal error; the server logged it)";

/// What a request can get wrong, or the server cannot do. Maps to HTTP statuses and gRPC codes.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// 400: not JSON, or not the expected shape.
    #[error("{0}")]
    BadRequest(String),
    /// 422: an observation that does not fit the model's grid, naming the field.
    #[error("observation field `{field}`: {msg}")]
    InvalidObservation { field: String, msg: String },
    /// 422: unknown model name.
    #[error("field `model`: unknown model `{0}` (loaded: {1})")]
    UnknownModel(String, String),
    /// 408 / DEADLINE_EXCEEDED: the decision (waiting for a permit included) took too long.
    #[error("no decision within {0:?} (the server is busy or the agent slow)")]
    Timeout(Duration),
    /// 404
    #[error("unknown episode `{0}` (expired or deleted?)")]
    UnknownEpisode(String),
    /// 429
    #[error("too many episodes held ({0}): delete finished episodes or wait for idle ones to expire")]
    TooManyEpisodes(usize),
    /// 429: this client already holds its share.
    #[error("client {0} holds {1} episodes, its quota (--max-episodes-per-client): delete finished ones or wait for idle ones to expire")]
    ClientQuota(String, usize),
    /// 500: the agent could not decide (its own error).
    #[error("agent failure: {0}")]
    Agent(#[from] AgentError),
    /// 503 / UNAVAILABLE: no more decisions are taken.
    #[error("the server is shutting down")]
    ShuttingDown,
    /// 500: the decision panicked (the server logged it; the client gets no details).
    #[error("agent failure: {INTERNAL_FAILURE}")]
    Internal,
}

impl From<ObsError> for ServiceError {
    fn from(e: ObsError) -> Self {
        ServiceError::InvalidObservation { field: e.field, msg: e.msg }
    }
}

/// How a model's policy is run: ONNX Runtime sessions and threads, and the batching queue that
/// gathers concurrent goal requests (of any episode, HTTP and gRPC) into one call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PolicyServing {
    pub onnx: OnnxOptions,
    /// None: every decision calls the policy itself (one call at a time per session).
    pub batch: Option<BatchOptions>,
}

impl PolicyServing {
    /// `workers` batches at once, each on its own session of one intra-op thread, the queue's
    /// other sizes as [`BatchOptions::default`] (batches of up to 4, no added wait).
    pub fn with_workers(workers: usize) -> PolicyServing {
        PolicyServing {
            onnx: OnnxOptions { sessions: workers, intra_threads: 1 },
            batch: Some(BatchOptions { workers, ..BatchOptions::default() }),
        }
    }

    /// The workers `grid-agent serve` starts with: one core fewer than the machine has, at
    /// least 1 and at most 4. The workers, not ONNX Runtime's threads, use the cores, and the
    /// core left over reads and answers the requests: on 2 cores one worker gave 4 stateless
    /// WCCI clients a lower p99 than two in 32 of 37 rounds, for 0.85-0.91x the requests per
    /// second at 16 stateless clients (the README's "Policy batching"). Without the queue
    /// (`--max-batch 0`) the workers are the sessions the decisions share.
    pub fn default_workers() -> usize {
        workers_for_cores(std::thread::available_parallelism().map_or(1, |n| n.get()))
    }
}

/// [`PolicyServing::default_workers`] on a machine of `cores` cores.
fn workers_for_cores(cores: usize) -> usize {
    cores.saturating_sub(1).clamp(1, 4)
}

impl Default for PolicyServing {
    /// What `grid-agent serve` starts with.
    fn default() -> Self {
        PolicyServing::with_workers(PolicyServing::default_workers())
    }
}

/// One servable model: the agent kind, its grid and rules, and its policy if it has one.
pub struct ModelEntry {
    pub name: String,
    pub kind: AgentKind,
    pub ctx: GridContext,
    pub schema: ObsSchema,
    pub env_dir: PathBuf,
    pub model: Option<Arc<LoadedModel>>,
    /// Agents for stateless calls, reused (reset before each call).
    pool: Mutex<Vec<Box<dyn Agent>>>,
    /// Sizes of the policy batches run for this model (`gridagent_policy_batch_size`).
    pub batch_sizes: prometheus::Histogram,
}

impl ModelEntry {
    /// Load a model folder (its `model.json` names the environment, looked for in `data_dir`),
    /// or, for agents without a model, an environment folder.
    pub fn load(
        kind: AgentKind,
        model_dir: Option<&Path>,
        env_dir: Option<&Path>,
        data_dir: &Path,
        params: &[String],
    ) -> anyhow::Result<ModelEntry> {
        ModelEntry::load_with(kind, model_dir, env_dir, data_dir, params, PolicyServing::default())
    }

    /// [`ModelEntry::load`] with the policy run as `serving` says.
    pub fn load_with(
        kind: AgentKind,
        model_dir: Option<&Path>,
        env_dir: Option<&Path>,
        data_dir: &Path,
        params: &[String],
        serving: PolicyServing,
    ) -> anyhow::Result<ModelEntry> {
        let env_dir = match (env_dir, model_dir) {
            (Some(e), _) => e.to_path_buf(),
            (None, Some(m)) => data_dir.join(ModelMeta::env_name(m)?),
            (None, None) => anyhow::bail!("a model folder or an environment folder is needed"),
        };
        let mut spec = EnvSpec::from_dir(&env_dir)?;
        spec.params.apply_overrides(params).map_err(|e| anyhow::anyhow!("--param {e}"))?;
        let ctx = GridContext::of(&spec);
        let name = spec.network.name.clone();
        let batch_sizes = Metrics::policy_batch_sizes(&name)?;
        let model = match model_dir {
            Some(m) => {
                let mut loaded = LoadedModel::load_with(m, &spec.network, serving.onnx)?;
                if let Some(batch) = serving.batch {
                    let observed = batch_sizes.clone();
                    loaded.policy =
                        Arc::new(BatchingPolicy::new(loaded.policy, batch, Some(Box::new(move |n| observed.observe(n as f64)))));
                }
                Some(Arc::new(loaded))
            }
            None if kind.needs_model() => anyhow::bail!("agent {kind} needs --model"),
            None => None,
        };
        // fail at start-up, not at the first request
        make_agent(kind, &ctx, model.as_deref())?;
        Ok(ModelEntry { name, kind, schema: spec.obs_schema, env_dir, ctx, model, pool: Mutex::new(Vec::new()), batch_sizes })
    }

    pub fn network(&self) -> &Arc<Network> {
        &self.ctx.network
    }

    fn new_agent(&self) -> Result<Box<dyn Agent>, ServiceError> {
        Ok(make_agent(self.kind, &self.ctx, self.model.as_deref())?)
    }

    pub fn describe(&self) -> crate::api::ModelInfo {
        let net = self.network();
        crate::api::ModelInfo {
            name: self.name.clone(),
            agent: self.kind.as_str().to_string(),
            // the folder name only: the server's file layout is not the client's business
            env: self.env_dir.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default(),
            dim_topo: net.dim_topo(),
            n_line: net.n_line(),
            n_sub: net.n_sub(),
            fingerprint: net.fingerprint(),
            goal_dim: self.model.as_ref().map(|m| m.meta.goal.dim),
            provenance: self.model.as_ref().map(|m| m.meta.provenance.clone()),
        }
    }
}

struct EpisodeSlot {
    model: Arc<ModelEntry>,
    agent: Mutex<Box<dyn Agent>>,
    last_used: Mutex<Instant>,
    /// Held by an open gRPC stream: not reaped by the TTL (the stream's end deletes it).
    pinned: std::sync::atomic::AtomicBool,
    /// The client that created it: the per-client quota counts by it, and with named keys no
    /// other client reaches it.
    client: Client,
}

impl EpisodeSlot {
    /// Whether `client` may use (or delete) this episode: with named keys only its creator;
    /// without them the id is the capability (a random UUID).
    fn reachable_by(&self, client: &Client) -> bool {
        !matches!(self.client, Client::Named(_)) || self.client == *client
    }
}

/// Where one decision goes ([`Service::route`]).
pub struct Route {
    entry: Arc<ModelEntry>,
    slot: Option<Arc<EpisodeSlot>>,
    episode_id: Option<String>,
}

impl Route {
    /// The grid the observation must fit.
    pub fn network(&self) -> &Arc<Network> {
        self.entry.network()
    }
}

/// A decision as the front ends return it.
pub struct Outcome {
    pub action: Action,
    pub reason: Reason,
    pub episode_id: Option<String>,
    pub model: Arc<ModelEntry>,
    pub latency_us: u64,
}

pub struct Service {
    models: Vec<Arc<ModelEntry>>,
    episodes: Mutex<HashMap<String, Arc<EpisodeSlot>>>,
    pub max_episodes: usize,
    /// Episodes one client (a named key's, or an address without named keys) may hold
    /// (default: `max_episodes`, no extra limit).
    pub max_episodes_per_client: usize,
    pub episode_ttl: Duration,
    pub metrics: Metrics,
}

impl Service {
    pub fn new(models: Vec<ModelEntry>, max_episodes: usize, episode_ttl: Duration) -> Service {
        let metrics = Metrics::new();
        for m in &models {
            metrics.register_model(&m.name, &m.batch_sizes);
        }
        Service {
            models: models.into_iter().map(Arc::new).collect(),
            episodes: Mutex::new(HashMap::new()),
            max_episodes,
            max_episodes_per_client: max_episodes,
            episode_ttl,
            metrics,
        }
    }

    pub fn models(&self) -> &[Arc<ModelEntry>] {
        &self.models
    }

    /// The model named, or the first one loaded.
    pub fn model(&self, name: Option<&str>) -> Result<Arc<ModelEntry>, ServiceError> {
        match name.filter(|n| !n.is_empty()) {
            None => self.models.first().cloned().ok_or_else(|| ServiceError::UnknownModel(String::new(), String::new())),
            Some(n) => self.models.iter().find(|m| m.name == n).cloned().ok_or_else(|| {
                ServiceError::UnknownModel(shown(n), self.models.iter().map(|m| m.name.as_str()).collect::<Vec<_>>().join(", "))
            }),
        }
    }

    pub fn active_episodes(&self) -> usize {
        self.episodes.lock().unwrap_or_else(PoisonError::into_inner).len()
    }

    /// A new episode for `client`.
    pub fn create_episode(&self, model: Option<&str>, client: Client) -> Result<String, ServiceError> {
        let m = self.model(model)?;
        let agent = m.new_agent()?;
        let mut eps = self.episodes.lock().unwrap_or_else(PoisonError::into_inner);
        if eps.len() >= self.max_episodes {
            return Err(ServiceError::TooManyEpisodes(self.max_episodes));
        }
        if client != Client::Unknown {
            let held = eps.values().filter(|s| s.client == client).count();
            if held >= self.max_episodes_per_client {
                return Err(ServiceError::ClientQuota(client.to_string(), held));
            }
        }
        let id = uuid::Uuid::new_v4().to_string();
        eps.insert(
            id.clone(),
            Arc::new(EpisodeSlot {
                model: m,
                agent: Mutex::new(agent),
                last_used: Mutex::new(Instant::now()),
                pinned: false.into(),
                client: client.clone(),
            }),
        );
        self.count_episodes(&eps, &client);
        Ok(id)
    }

    /// The episode gauges, overall and of `client` when it is named.
    fn count_episodes(&self, eps: &HashMap<String, Arc<EpisodeSlot>>, client: &Client) {
        self.metrics.set_active_episodes(eps.len());
        if let Client::Named(name) = client {
            self.metrics.set_client_episodes(name, eps.values().filter(|s| s.client == *client).count());
        }
    }

    /// Keep episode `id` out of the TTL's reach (an open stream holds it).
    pub fn pin_episode(&self, id: &str) {
        if let Some(s) = self.episodes.lock().unwrap_or_else(PoisonError::into_inner).get(id) {
            s.pinned.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    }

    /// Delete episode `id` if `client` may reach it (else it is, for that client, unknown).
    pub fn delete_episode(&self, id: &str, client: &Client) -> bool {
        let mut eps = self.episodes.lock().unwrap_or_else(PoisonError::into_inner);
        let Some(slot) = eps.get(id).filter(|s| s.reachable_by(client)).cloned() else { return false };
        eps.remove(id);
        self.count_episodes(&eps, &slot.client);
        true
    }

    /// Drop the episodes idle for longer than the TTL; returns how many.
    pub fn expire_idle(&self) -> usize {
        let mut eps = self.episodes.lock().unwrap_or_else(PoisonError::into_inner);
        let before = eps.len();
        let ttl = self.episode_ttl;
        let mut expired = Vec::new();
        eps.retain(|_, s| {
            let keep = s.pinned.load(std::sync::atomic::Ordering::Relaxed)
                || s.last_used.lock().unwrap_or_else(PoisonError::into_inner).elapsed() < ttl;
            if !keep && !expired.contains(&s.client) {
                expired.push(s.client.clone());
            }
            keep
        });
        self.metrics.set_active_episodes(eps.len());
        for c in &expired {
            self.count_episodes(&eps, c);
        }
        before - eps.len()
    }

    /// Where a decision goes (for `client`, who must be able to reach the episode): the episode's model (`episode`, when the call has one), `model`
    /// (which must then be the episode's), or the first one loaded. The transports parse the
    /// observation against the route's grid and pass both to [`Service::act`].
    pub fn route(&self, model: Option<&str>, episode: Option<&str>, client: &Client) -> Result<Route, ServiceError> {
        let slot = match episode.filter(|e| !e.is_empty()) {
            Some(id) => {
                let found =
                    self.episodes.lock().unwrap_or_else(PoisonError::into_inner).get(id).filter(|s| s.reachable_by(client)).cloned();
                Some(found.ok_or_else(|| ServiceError::UnknownEpisode(shown(id)))?)
            }
            None => None,
        };
        let entry = match (&slot, model.filter(|m| !m.is_empty())) {
            (Some(s), None) => s.model.clone(),
            (Some(s), Some(m)) if s.model.name == m => s.model.clone(),
            (Some(s), Some(m)) => {
                return Err(ServiceError::BadRequest(format!(
                    "episode `{}` plays model `{}`, not `{}`",
                    shown(episode.unwrap_or("")),
                    s.model.name,
                    shown(m)
                )));
            }
            (None, m) => self.model(m)?,
        };
        Ok(Route { entry, slot, episode_id: episode.filter(|e| !e.is_empty()).map(str::to_string) })
    }

    /// Decide on `obs` (checked against `route`'s grid; its forecast, Grid2Op's horizon-1
    /// one, is what the search agents' `simulate` then uses). CPU-bound: call from a blocking
    /// thread.
    pub fn act(&self, route: Route, obs: Observation) -> Result<Outcome, ServiceError> {
        let t0 = Instant::now();
        let Route { entry, slot, episode_id } = route;
        // a panic in a decision fails this request only: it is logged, the client gets a
        // generic message, and no lock is left poisoned (the episode takes the next request)
        let guarded = |agent: &mut Box<dyn Agent>| match catch_unwind(AssertUnwindSafe(|| agent.act(&obs))) {
            Ok(d) => d.map_err(ServiceError::from),
            Err(panic) => {
                let msg = panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_default();
                tracing::error!(model = %entry.name, episode = episode_id.as_deref().unwrap_or("-"), "decision panicked: {msg}");
                Err(ServiceError::Internal)
            }
        };
        let mut decision = match &slot {
            Some(s) => {
                *s.last_used.lock().unwrap_or_else(PoisonError::into_inner) = Instant::now();
                let mut agent = s.agent.lock().unwrap_or_else(PoisonError::into_inner);
                guarded(&mut agent)
            }
            None => {
                let mut agent = match entry.pool.lock().unwrap_or_else(PoisonError::into_inner).pop() {
                    Some(a) => a,
                    None => entry.new_agent()?,
                };
                agent.reset();
                let d = guarded(&mut agent);
                if d.is_ok() {
                    // an agent that failed is not reused
                    entry.pool.lock().unwrap_or_else(PoisonError::into_inner).push(agent);
                }
                d
            }
        }?;
        decision.mark_forecast(entry.kind, &obs);
        self.metrics.record_decision(decision.reason.kind.as_str(), t0.elapsed());
        Ok(Outcome {
            action: decision.action,
            reason: decision.reason,
            episode_id,
            model: entry,
            latency_us: t0.elapsed().as_micros() as u64,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::workers_for_cores;

    #[test]
    fn a_core_is_left_to_the_front_end_and_at_most_four_workers_run() {
        let workers: Vec<usize> = [1, 2, 3, 4, 5, 8, 64].into_iter().map(workers_for_cores).collect();
        assert_eq!(workers, vec![1, 1, 2, 3, 4, 4, 4]);
    }
}
