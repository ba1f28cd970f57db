//! `gridagent_py`: the Rust environment and SMAAC's rule layer, for the PyTorch trainer.
//!
//! Features, adjacency, CAPA and the reconnection rule are the agent crate's own code, so
//! training and serving cannot drift apart. Tensors cross as little-endian float32 bytes
//! (`numpy.frombuffer(b, dtype=numpy.float32)`).

mod evaluation;
mod obs_vector;

use std::path::PathBuf;
use std::sync::Arc;

use agent::features::{adjacency, topology_input, FeatureSpec, History, PolicyInput};
use agent::maintenance::maintenance_ahead;
use agent::smaac::{Observed, SmaacCore};
use agent::{CheapestChange, GreedyTopology, GridContext, ModelMeta};
use grid::chronics::MaintenanceSource;
use grid::score::{EpisodeCosts, ScoreReference};
use grid::{Action, EnvSpec, ResetOptions, Scenario};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

fn err<E: std::fmt::Display>(e: E) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn f32_bytes<'py>(py: Python<'py>, v: &[f32]) -> Bound<'py, PyBytes> {
    let mut b = Vec::with_capacity(v.len() * 4);
    for x in v {
        b.extend_from_slice(&x.to_le_bytes());
    }
    PyBytes::new(py, &b)
}

fn load_spec(env_dir: &str, params: Option<Vec<String>>) -> PyResult<Arc<EnvSpec>> {
    let mut spec = EnvSpec::from_dir(env_dir).map_err(err)?;
    if let Some(p) = params {
        spec.params.apply_overrides(&p).map_err(err)?;
    }
    Ok(Arc::new(spec))
}

fn scenario_of(spec: &EnvSpec, s: &str) -> PyResult<Scenario> {
    spec.scenario_index(s)
        .map(Scenario::Index)
        .ok_or_else(|| PyValueError::new_err(format!("unknown scenario `{s}` (known: {:?})", spec.scenarios)))
}

// the reset options of the Python Env.reset, passed through
#[allow(clippy::too_many_arguments)]
fn reset_options(
    spec: &EnvSpec,
    scenario: &str,
    seed: u64,
    start: usize,
    max_steps: Option<usize>,
    stress: f64,
    maintenance_file: Option<String>,
) -> PyResult<ResetOptions> {
    Ok(ResetOptions {
        scenario: scenario_of(spec, scenario)?,
        seed,
        start,
        max_steps,
        stress,
        maintenance: maintenance_file.map_or(MaintenanceSource::FromScenario, |f| MaintenanceSource::File(PathBuf::from(f))),
    })
}

/// The episode simulator with Grid2Op's rules.
#[pyclass(module = "gridagent_py")]
struct Env {
    inner: grid::Env,
    /// The L2RPN 2020 costs of the episode so far (what its score is computed from).
    costs: EpisodeCosts,
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (env_dir, params=None))]
    fn new(env_dir: &str, params: Option<Vec<String>>) -> PyResult<Env> {
        Ok(Env { inner: grid::Env::new(load_spec(env_dir, params)?), costs: EpisodeCosts::default() })
    }

    fn scenarios(&self) -> Vec<String> {
        self.inner.spec().scenarios.clone()
    }

    #[getter]
    fn dim_topo(&self) -> usize {
        self.inner.network().dim_topo()
    }

    /// Where every element sits (Grid2Op's `sub_info`, `line_or_pos_topo_vect`, ...), as JSON:
    /// what the export needs to pack the attention by substation.
    fn layout_json(&self) -> String {
        serde_json::to_string(&self.inner.network().layout).unwrap_or_default()
    }

    #[pyo3(signature = (scenario, seed=0, start=0, max_steps=None, stress=1.0, maintenance_file=None))]
    fn reset(
        &mut self,
        scenario: &str,
        seed: u64,
        start: usize,
        max_steps: Option<usize>,
        stress: f64,
        maintenance_file: Option<String>,
    ) -> PyResult<()> {
        let opts = reset_options(self.inner.spec(), scenario, seed, start, max_steps, stress, maintenance_file)?;
        self.inner.reset(&opts).map_err(err)?;
        self.costs = EpisodeCosts::default();
        Ok(())
    }

    /// The episode's L2RPN 2020 costs so far, as JSON (for `l2rpn_score`).
    fn episode_costs_json(&self) -> String {
        serde_json::to_string(&self.costs).unwrap_or_default()
    }

    /// SMAAC's reconnection rule on the current observation (the first line that can come
    /// back, to the buses the env last had it on), as Grid2Op's action dict (JSON text; `{}`
    /// when no line can).
    fn reconnection(&self) -> String {
        let (net, obs) = (self.inner.network(), self.inner.observation());
        let last = obs.last_topo.as_deref().unwrap_or(&obs.topo_vect);
        let action = agent::reconnection::first_reconnection(net, obs, last, 0..net.n_line()).unwrap_or_else(Action::do_nothing);
        action.to_grid2op_dict(net).to_string()
    }

    /// Play an action given as Grid2Op's action dict (JSON text). Returns (training reward,
    /// L2RPN step cost, done, info as JSON).
    fn step(&mut self, py: Python<'_>, action_json: &str) -> PyResult<(f64, f64, bool, String)> {
        let act = self.playable_action(action_json)?;
        let inner = &mut self.inner;
        let r = py.detach(|| inner.step(&act));
        self.costs.push(r.score_cost, &r.obs.flows.load_p);
        Ok((r.reward, r.score_cost, r.done, serde_json::to_string(&r.info).unwrap_or_default()))
    }

    /// Grid2Op's `obs.simulate(action)` on the current observation (time series forecasts,
    /// the rules of a real step, nothing changes in the episode). Returns (observation as
    /// JSON, training reward, L2RPN step cost, done, info as JSON).
    fn simulate(&mut self, py: Python<'_>, action_json: &str) -> PyResult<(String, f64, f64, bool, String)> {
        let act = self.playable_action(action_json)?;
        let inner = &mut self.inner;
        let r = py.detach(|| inner.simulate(&act));
        let spec = self.inner.spec();
        let obs = r.obs.to_grid2op_json(&spec.network, spec.obs_schema).to_string();
        Ok((obs, r.reward, r.score_cost, r.done, serde_json::to_string(&r.info).unwrap_or_default()))
    }

    /// The named attributes of the current observation (Grid2Op's names), concatenated as one
    /// float32 vector (little-endian bytes, for `numpy.frombuffer`): what `gridagent_py.gym`
    /// reads every step, without the whole observation's JSON.
    fn observation_vector<'py>(&self, py: Python<'py>, names: Vec<String>) -> PyResult<Bound<'py, PyBytes>> {
        let v = obs_vector::observation_vector(self.inner.spec(), self.inner.observation(), &names).map_err(err)?;
        Ok(f32_bytes(py, &v))
    }

    /// The current observation as Grid2Op's `obs.to_json()` (JSON text).
    fn observation_json(&self) -> String {
        let spec = self.inner.spec();
        self.inner.observation().to_grid2op_json(&spec.network, spec.obs_schema).to_string()
    }

    /// Active power of every topology node (what the feature normalisation is fitted on).
    fn node_power(&self) -> Vec<f32> {
        FeatureSpec::node_power(self.inner.network(), self.inner.observation())
    }

    fn max_rho(&self) -> f64 {
        self.inner.observation().max_rho()
    }

    fn steps_played(&self) -> usize {
        self.inner.steps_played()
    }

    fn max_steps(&self) -> usize {
        self.inner.max_steps()
    }
}

impl Env {
    /// An action for the current step (Grid2Op's action dict as JSON text).
    fn playable_action(&self, action_json: &str) -> PyResult<Action> {
        if self.inner.is_done() {
            return Err(PyRuntimeError::new_err("the episode is over: call reset"));
        }
        let v: serde_json::Value = serde_json::from_str(action_json).map_err(err)?;
        Action::from_grid2op_dict(self.inner.network(), &v).map_err(err)
    }
}

/// An episode driven by SMAAC's rule layer: Python is asked for a goal only when the rules
/// need one (first step, or hazard with no goal pending); every other step runs here.
#[pyclass(module = "gridagent_py")]
struct SmaacSim {
    env: grid::Env,
    core: SmaacCore,
    costs: EpisodeCosts,
    /// The demonstrator and its cap, built on first use.
    demonstrator: Option<(usize, CheapestChange)>,
    /// The search demonstrator (`greedy` over the goal space) and its cap, built on first use.
    searcher: Option<(usize, GreedyTopology)>,
}

/// The demonstrator for `cap` splits per substation, built on first use (and again when the cap changes).
fn demonstrator<'a>(
    slot: &'a mut Option<(usize, CheapestChange)>,
    env: &grid::Env,
    core: &SmaacCore,
    cap: usize,
) -> &'a mut CheapestChange {
    if slot.as_ref().is_none_or(|(c, _)| *c != cap) {
        *slot = Some((cap, CheapestChange::new(GridContext::of(env.spec()), &core.goal_space, cap)));
    }
    &mut slot.as_mut().expect("set above").1
}

/// The search demonstrator (`greedy` over the goal space) for `cap` splits per substation,
/// built on first use (and again when the cap changes).
fn searcher<'a>(slot: &'a mut Option<(usize, GreedyTopology)>, env: &grid::Env, core: &SmaacCore, cap: usize) -> &'a mut GreedyTopology {
    if slot.as_ref().is_none_or(|(c, _)| *c != cap) {
        *slot = Some((cap, GreedyTopology::new(GridContext::of(env.spec()), core.goal_space.mask, cap, core.features.clone())));
    }
    &mut slot.as_mut().expect("set above").1
}

/// The observation as a served agent sees it (Grid2Op's `obs.to_json()` carries no forecast).
fn served_view(env: &grid::Env) -> grid::Observation {
    let mut seen = env.observation().clone();
    seen.forecast = None;
    seen
}

/// The goal of the current topology.
fn current_goal(env: &grid::Env, core: &SmaacCore, value: f32) -> Vec<f32> {
    core.goal_space.goal_of(&env.spec().network, &env.observation().topo_vect, value)
}

/// The goal of the topology `action` leads to from the current observation.
fn goal_after(env: &grid::Env, core: &SmaacCore, action: &Action, value: f32) -> Vec<f32> {
    let (net, obs) = (&env.spec().network, env.observation());
    let mut topo = obs.topo_vect.clone();
    action.apply_to(net, &mut topo, obs.last_topo.as_deref().unwrap_or(&obs.topo_vect));
    core.goal_space.goal_of(net, &topo, value)
}

type State<'py> = (Bound<'py, PyBytes>, Bound<'py, PyBytes>, Bound<'py, PyBytes>);

fn state<'py>(py: Python<'py>, input: &PolicyInput) -> State<'py> {
    (f32_bytes(py, &input.features), f32_bytes(py, &input.adjacency), f32_bytes(py, &input.topology))
}

#[pymethods]
impl SmaacSim {
    #[new]
    #[pyo3(signature = (env_dir, meta_json, params=None))]
    fn new(env_dir: &str, meta_json: &str, params: Option<Vec<String>>) -> PyResult<SmaacSim> {
        let spec = load_spec(env_dir, params)?;
        let meta: ModelMeta = serde_json::from_str(meta_json).map_err(err)?;
        meta.grid.check(&spec.network).map_err(err)?;
        let core = SmaacCore::new(&GridContext::of(&spec), &meta);
        Ok(SmaacSim { env: grid::Env::new(spec), core, costs: EpisodeCosts::default(), demonstrator: None, searcher: None })
    }

    /// (nodes, features per node, goal dimension)
    #[getter]
    fn shapes(&self) -> (usize, usize, usize) {
        (self.env.network().dim_topo(), self.core.features.features_per_node(), self.core.goal_space.dim)
    }

    /// Start an episode; returns the first state the policy must answer (features,
    /// adjacency, topology as float32 bytes).
    #[pyo3(signature = (scenario, seed=0, start=0, max_steps=None, stress=1.0, maintenance_file=None))]
    // Python's keyword arguments, one Rust argument each
    #[allow(clippy::too_many_arguments)]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        scenario: &str,
        seed: u64,
        start: usize,
        max_steps: Option<usize>,
        stress: f64,
        maintenance_file: Option<String>,
    ) -> PyResult<State<'py>> {
        let opts = reset_options(self.env.spec(), scenario, seed, start, max_steps, stress, maintenance_file)?;
        let (env, core, costs) = (&mut self.env, &mut self.core, &mut self.costs);
        let first = py.detach(|| -> Result<PolicyInput, String> {
            env.reset(&opts).map_err(|e| e.to_string())?;
            core.reset();
            *costs = EpisodeCosts::default();
            loop {
                match core.observe(env.observation()) {
                    Observed::NeedGoal(input) => return Ok(input),
                    Observed::Act(d) => {
                        let r = env.step(&d.action);
                        costs.push(r.score_cost, &r.obs.flows.load_p);
                        if r.done {
                            return Err("the episode ended before the first decision".into());
                        }
                    }
                }
            }
        });
        first.map(|input| state(py, &input)).map_err(PyRuntimeError::new_err)
    }

    /// Play `goal` (and the rules after it) until the rules need a new goal or the episode
    /// ends. Returns (next state or None, summed reward, done, died, steps, goal accepted).
    /// A goal is not accepted when another goal is still pending and this one changes
    /// nothing: the previous transition then goes on.
    // the tuple Python receives, as the Python side unpacks it
    #[allow(clippy::type_complexity)]
    fn advance<'py>(&mut self, py: Python<'py>, goal: Vec<f32>) -> PyResult<(Option<State<'py>>, f64, bool, bool, usize, bool)> {
        if self.env.is_done() {
            return Err(PyRuntimeError::new_err("the episode is over: call reset"));
        }
        if goal.len() != self.core.goal_space.dim {
            return Err(PyValueError::new_err(format!("goal has {} values, expected {}", goal.len(), self.core.goal_space.dim)));
        }
        // the Rust part runs without the GIL: rollout workers step their episodes in parallel
        let (env, core, costs) = (&mut self.env, &mut self.core, &mut self.costs);
        let (next, reward, done, died, steps, accepted) = py.detach(|| {
            let mut d = core.act_with_goal(env.observation(), goal);
            let accepted = d.reason.new_goal;
            let mut reward = 0.0;
            let mut steps = 0;
            loop {
                let r = env.step(&d.action);
                reward += r.reward;
                steps += 1;
                costs.push(r.score_cost, &r.obs.flows.load_p);
                if r.done {
                    let died = r.info.game_over.as_ref().is_some_and(|g| g.is_failure());
                    return (None, reward, true, died, steps, accepted);
                }
                match core.observe(env.observation()) {
                    Observed::Act(next) => d = next,
                    Observed::NeedGoal(input) => return (Some(input), reward, false, false, steps, accepted),
                }
            }
        });
        Ok((next.map(|i| state(py, &i)), reward, done, died, steps, accepted))
    }

    /// A demonstration goal for the current observation: the current topology with the
    /// cheapest safe one-substation change (`agent::CheapestChange`: lowest simulated losses ×
    /// marginal cost, max rho below `safe_rho`, at most `cap` splits per substation), as a goal
    /// vector with entries ±`value`, and its cost relative to doing nothing. With `horizon` >
    /// 0, the `top` cheapest are played ahead on a copy of the episode for `horizon` steps
    /// (kept, with the reconnection rule) and the best that beats the rule alone is taken
    /// (the relative cost is then over those steps). When no change does better: None, or
    /// with `keep` the goal of the current topology (relative cost 0).
    #[pyo3(signature = (safe_rho=0.9, cap=90, value=0.8, horizon=0, top=8, keep=false))]
    // Python's keyword arguments, one Rust argument each
    #[allow(clippy::too_many_arguments)]
    fn demonstrator_goal(
        &mut self,
        py: Python<'_>,
        safe_rho: f64,
        cap: usize,
        value: f32,
        horizon: usize,
        top: usize,
        keep: bool,
    ) -> Option<(Vec<f32>, f64)> {
        let (env, core, slot) = (&self.env, &self.core, &mut self.demonstrator);
        py.detach(|| {
            let demo = demonstrator(slot, env, core, cap);
            let obs = env.observation();
            let found = if horizon > 0 { demo.search_ahead(env, safe_rho, top, horizon) } else { demo.search(obs, safe_rho) };
            let Some((action, rel)) = found else {
                return keep.then(|| (current_goal(env, core, value), 0.0));
            };
            Some((goal_after(env, core, &action, value), rel))
        })
    }

    /// The search demonstrator (DAgger-style, on the states the policy itself reaches): what
    /// `greedy` over the goal space would play now, simulated one step ahead on the
    /// observation as a served agent sees it (no forecast), as a goal vector with entries
    /// ±`value`. Outside hazard, or when nothing beats doing nothing: None, or with `keep` the
    /// goal of the current topology (the demonstrator also shows when not to act).
    #[pyo3(signature = (cap=24, value=0.8, keep=true))]
    fn search_goal(&mut self, py: Python<'_>, cap: usize, value: f32, keep: bool) -> Option<Vec<f32>> {
        let (env, core, slot) = (&self.env, &self.core, &mut self.searcher);
        py.detach(|| {
            let greedy = searcher(slot, env, core, cap);
            let seen = served_view(env);
            if !core.features.hazard(&seen) {
                return keep.then(|| current_goal(env, core, value));
            }
            let baseline = greedy.evaluate(&seen, &Action::do_nothing());
            let d = greedy.search(&seen, baseline);
            if d.action.is_do_nothing() || d.action.set_bus.iter().all(|b| *b == 0) {
                return keep.then(|| current_goal(env, core, value));
            }
            Some(goal_after(env, core, &d.action, value))
        })
    }

    /// What the search demonstrator sees at the current observation (as a served agent sees
    /// it, no forecast): (doing nothing's simulated max rho, [(goal vector with entries
    /// ±`value`, simulated max rho)] for every split of the goal space's substations that is
    /// legal now). Refused or game-ending candidates have an infinite max rho. Outside hazard
    /// the list is empty: the rules ask for no change there. With `lookahead` > 0, a line
    /// whose maintenance starts within that many steps is also simulated out
    /// (`agent::maintenance::maintenance_ahead`) and each max rho is the worse of the two: the
    /// expert prefers the splits that also hold once the line goes.
    #[pyo3(signature = (cap=24, value=0.8, lookahead=0))]
    // the tuple Python receives, as the Python side unpacks it
    #[allow(clippy::type_complexity)]
    fn search_outcomes(&mut self, py: Python<'_>, cap: usize, value: f32, lookahead: i32) -> (f64, Vec<(Vec<f32>, f64)>) {
        let (env, core, slot) = (&self.env, &self.core, &mut self.searcher);
        py.detach(|| {
            let greedy = searcher(slot, env, core, cap);
            let seen = served_view(env);
            let ahead = maintenance_ahead(&seen, lookahead);
            let judge = |greedy: &mut GreedyTopology, action: &Action, now: f64| match &ahead {
                Some(o) => now.max(greedy.evaluate(o, action).max_rho),
                None => now,
            };
            let now = greedy.evaluate(&seen, &Action::do_nothing()).max_rho;
            let baseline = judge(greedy, &Action::do_nothing(), now);
            if !core.features.hazard(&seen) {
                return (baseline, Vec::new());
            }
            let found = greedy
                .split_outcomes(&seen)
                .into_iter()
                .map(|(a, o)| (goal_after(env, core, &a, value), judge(greedy, &a, o.max_rho)))
                .collect();
            (baseline, found)
        })
    }

    /// Every safe change cheaper than doing nothing at the current observation
    /// (`CheapestChange::candidates`), cheapest first, as (goal vector with entries ±`value`,
    /// step cost relative to doing nothing). The trainer's consistent demonstrator
    /// (`train/demo.py`) plays the candidates of all the training windows' first states.
    #[pyo3(signature = (safe_rho=0.9, cap=90, value=0.8))]
    fn change_candidates(&mut self, py: Python<'_>, safe_rho: f64, cap: usize, value: f32) -> Vec<(Vec<f32>, f64)> {
        let (env, core, slot) = (&self.env, &self.core, &mut self.demonstrator);
        py.detach(|| {
            let found = demonstrator(slot, env, core, cap).candidates(env.observation(), safe_rho);
            found.into_iter().map(|(action, rel)| (goal_after(env, core, &action, value), rel)).collect()
        })
    }

    /// For every goal entry, (topology node it drives, its substation): what a policy head
    /// that picks one substation configuration needs to compose its goal (train/clone.py).
    #[getter]
    fn goal_nodes(&self) -> Vec<(usize, usize)> {
        let net = self.env.network();
        let gs = &self.core.goal_space;
        gs.goal_nodes(net).into_iter().map(|n| (n, net.layout.sub_of_pos(n))).collect()
    }

    /// The goal vector (entries ±`value`) that asks for the current topology.
    #[pyo3(signature = (value=0.8))]
    fn current_goal(&self, value: f32) -> Vec<f32> {
        current_goal(&self.env, &self.core, value)
    }

    /// The state of the current observation (after an episode ended by its length).
    fn current_state<'py>(&self, py: Python<'py>) -> State<'py> {
        state(py, &self.core.peek_input(self.env.observation()))
    }

    fn steps_played(&self) -> usize {
        self.env.steps_played()
    }

    fn max_steps(&self) -> usize {
        self.env.max_steps()
    }

    /// What the L2RPN score needs from the episode so far (JSON).
    fn episode_costs_json(&self) -> String {
        serde_json::to_string(&self.costs).unwrap_or_default()
    }
}

/// The agent's feature extraction on its own: feed it every observation of an episode (from
/// an `Env`, or Grid2Op's `obs.to_json()` of any simulator) and it returns the exact policy
/// input the Rust agent computes (history-stacked features, adjacency, topology).
#[pyclass(module = "gridagent_py")]
struct FeatureExtractor {
    net: Arc<grid::Network>,
    spec: FeatureSpec,
    history: History,
}

#[pymethods]
impl FeatureExtractor {
    #[new]
    fn new(env_dir: &str, meta_json: &str) -> PyResult<FeatureExtractor> {
        let spec = EnvSpec::from_dir(env_dir).map_err(err)?;
        let meta: ModelMeta = serde_json::from_str(meta_json).map_err(err)?;
        meta.grid.check(&spec.network).map_err(err)?;
        Ok(FeatureExtractor { net: spec.network.clone(), spec: meta.features, history: History::default() })
    }

    /// (nodes, features per node)
    #[getter]
    fn shapes(&self) -> (usize, usize) {
        (self.net.dim_topo(), self.spec.features_per_node())
    }

    /// A new episode: forget the history.
    fn reset(&mut self) {
        self.history.clear();
    }

    /// Record the current observation of `env`; returns the policy input.
    fn observe<'py>(&mut self, py: Python<'py>, env: &Env) -> State<'py> {
        let input = self.push(env.inner.observation());
        state(py, &input)
    }

    /// Record an observation given as Grid2Op's `obs.to_json()` (JSON text).
    fn observe_json<'py>(&mut self, py: Python<'py>, obs_json: &str) -> PyResult<State<'py>> {
        let v: serde_json::Value = serde_json::from_str(obs_json).map_err(err)?;
        let obs = grid::Observation::from_grid2op_json(&self.net, &v).map_err(err)?;
        let input = self.push(&obs);
        Ok(state(py, &input))
    }

    /// Whether the agent would see a hazard in the last observation's rho.
    fn hazard_json(&self, obs_json: &str) -> PyResult<bool> {
        let v: serde_json::Value = serde_json::from_str(obs_json).map_err(err)?;
        let obs = grid::Observation::from_grid2op_json(&self.net, &v).map_err(err)?;
        Ok(self.spec.hazard(&obs))
    }
}

impl FeatureExtractor {
    fn push(&mut self, obs: &grid::Observation) -> PolicyInput {
        self.history.push(&self.spec, self.spec.frame(&self.net, obs));
        PolicyInput {
            features: self.history.stacked(self.net.dim_topo()),
            adjacency: adjacency(&self.net, obs),
            topology: topology_input(obs),
        }
    }
}

/// `model.json` with SMAAC's defaults for this grid and normalisation (JSON text).
#[pyfunction]
#[pyo3(signature = (env_dir, p_mean, p_std, mask=5, maintenance_horizon=0, reconnection="outside_goal", recovery_rho=None))]
// Python's keyword arguments, one Rust argument each
#[allow(clippy::too_many_arguments)]
fn default_meta(
    env_dir: &str,
    p_mean: Vec<f32>,
    p_std: Vec<f32>,
    mask: usize,
    maintenance_horizon: u32,
    reconnection: &str,
    recovery_rho: Option<f64>,
) -> PyResult<String> {
    let spec = EnvSpec::from_dir(env_dir).map_err(err)?;
    let n = spec.network.dim_topo();
    if p_mean.len() != n || p_std.len() != n {
        return Err(PyValueError::new_err(format!("p_mean / p_std need {n} values")));
    }
    if recovery_rho.is_some_and(|r| !(r.is_finite() && r > 0.0)) {
        return Err(PyValueError::new_err("recovery_rho must be a positive number"));
    }
    let features = FeatureSpec { maintenance_horizon, ..FeatureSpec::smaac(p_mean, p_std) };
    let mut meta = ModelMeta::smaac_defaults(&spec.network, features, mask);
    meta.thresholds.reconnection = serde_json::from_value(serde_json::Value::from(reconnection))
        .map_err(|e| PyValueError::new_err(format!("reconnection `{reconnection}`: {e}")))?;
    meta.thresholds.recovery_rho = recovery_rho;
    Ok(serde_json::to_string_pretty(&meta).unwrap_or_default())
}

/// The split of grid `env_name` in `splits_file` (`train/splits.json`), as `grid-eval` reads it
/// (defaults filled in), as JSON.
#[pyfunction]
fn split(splits_file: &str, env_name: &str) -> PyResult<String> {
    let s = agent::splits::EnvSplit::load(std::path::Path::new(splits_file), env_name).map_err(err)?;
    Ok(serde_json::to_string(&s).unwrap_or_default())
}

/// The L2RPN 2020 reference runs of an episode (cached in `cache_dir`), as JSON.
#[pyfunction]
#[pyo3(signature = (env_dir, scenario, seed=0, start=0, max_steps=None, stress=1.0, cache_dir=None, params=None))]
// Python's keyword arguments, one Rust argument each
#[allow(clippy::too_many_arguments)]
fn score_reference(
    env_dir: &str,
    scenario: &str,
    seed: u64,
    start: usize,
    max_steps: Option<usize>,
    stress: f64,
    cache_dir: Option<String>,
    params: Option<Vec<String>>,
) -> PyResult<String> {
    let spec = load_spec(env_dir, params)?;
    let opts = reset_options(&spec, scenario, seed, start, max_steps, stress, None)?;
    let dir = cache_dir.map(PathBuf::from).unwrap_or_else(grid::score::default_cache_dir);
    let r = ScoreReference::cached(&dir, &spec, &opts).map_err(err)?;
    Ok(serde_json::to_string(&r).unwrap_or_default())
}

/// L2RPN 2020 score of an episode (costs from `SmaacSim.episode_costs_json`).
#[pyfunction]
fn l2rpn_score(reference_json: &str, costs_json: &str) -> PyResult<f64> {
    let r: ScoreReference = serde_json::from_str(reference_json).map_err(err)?;
    let c: EpisodeCosts = serde_json::from_str(costs_json).map_err(err)?;
    Ok(r.score(&c))
}

// gridagent_py._native: the package's __init__ re-exports it (python/gridagent_py)
#[pymodule]
#[pyo3(name = "_native")]
fn gridagent_py(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_class::<SmaacSim>()?;
    m.add_class::<FeatureExtractor>()?;
    m.add_function(wrap_pyfunction!(default_meta, m)?)?;
    m.add_function(wrap_pyfunction!(score_reference, m)?)?;
    m.add_function(wrap_pyfunction!(l2rpn_score, m)?)?;
    m.add_function(wrap_pyfunction!(split, m)?)?;
    m.add_function(wrap_pyfunction!(evaluation::eval_episodes, m)?)?;
    m.add_function(wrap_pyfunction!(evaluation::play_episode, m)?)?;
    m.add_function(wrap_pyfunction!(evaluation::eval_report, m)?)?;
    m.add_function(wrap_pyfunction!(evaluation::reports_document, m)?)?;
    Ok(())
}
