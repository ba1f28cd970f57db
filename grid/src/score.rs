//! The L2RPN 2020 score as Grid2Op 1.12.6's `ScoreL2RPN2020` computes it, its per-step cost
//! (`L2RPNSandBoxScore`), the reference runs it needs (do-nothing, and reconnect-lines with
//! overflow disconnection off), and SMAAC's training reward.
//!
//! Kept from upstream on purpose: the "best" reference reads the reconnect run's *load*
//! where production was meant (`prod_p_rp = stat.get("load_p")`), so the losses it is built
//! from are zero and the best reference cost is 0; the last step's cost of an episode is
//! dropped, and the loads of the steps after the last one played are charged at the
//! highest marginal cost.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::action::Action;
use crate::cost::{as_f32, marginal_cost};
use crate::env::{Env, EnvSpec, ResetError, ResetOptions};
use crate::numpy_sum::numpy_sum;

/// numpy's `interp` (piecewise linear, clamped at both ends, `xp` increasing).
pub fn np_interp(x: f64, xp: &[f64], fp: &[f64]) -> f64 {
    assert_eq!(xp.len(), fp.len());
    let n = xp.len();
    if x <= xp[0] {
        return fp[0];
    }
    if x >= xp[n - 1] {
        return fp[n - 1];
    }
    // last j with xp[j] <= x
    let j = xp.partition_point(|v| *v <= x) - 1;
    let slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]);
    let r = slope * (x - xp[j]) + fp[j];
    if r.is_nan() {
        // numpy falls back to the other end when the slope is not finite
        let r2 = slope * (x - xp[j + 1]) + fp[j + 1];
        if r2.is_nan() && fp[j] == fp[j + 1] {
            return fp[j];
        }
        return r2;
    }
    r
}

/// What the score needs from an episode.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeCosts {
    /// Steps played, the failing one included.
    pub steps_played: usize,
    /// Per step played: the step's cost (1.0 for the step that failed).
    pub costs: Vec<f64>,
    /// Per step played: total load after the step, MW.
    pub load_sums: Vec<f64>,
}

impl EpisodeCosts {
    /// Record one step.
    pub fn push(&mut self, cost: f64, obs_load_p: &[f64]) {
        self.steps_played += 1;
        self.costs.push(cost);
        // Grid2Op's statistics keep the loads in float32 and sum each step's in float32
        self.load_sums.push(numpy_sum(&as_f32(obs_load_p)) as f64);
    }
}

/// The two reference episodes of a scenario, and the score of an agent against them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScoreReference {
    pub scenario: String,
    pub total_steps: usize,
    pub do_nothing: EpisodeCosts,
    pub reconnect_no_overflow: EpisodeCosts,
    /// Highest marginal cost of the grid (charged on the loads an agent did not serve).
    pub max_marginal_cost: f64,
    pub min_losses_ratio: f64,
}

/// The reconnect-lines reference agent (Grid2Op's `RecoPowerlineAgent`): reconnect a line
/// that is out and out of cooldown; when several are, the one whose simulated step has the
/// lowest losses × marginal cost (Grid2Op ranks them by `RedispReward`); else do nothing.
pub fn reconnect_reference_action(env: &mut Env) -> Action {
    let net = env.network().clone();
    let obs = env.observation();
    let candidates: Vec<usize> = (0..net.n_line()).filter(|&l| !obs.line_status[l] && obs.time_before_cooldown_line[l] == 0).collect();
    match candidates.len() {
        0 => Action::do_nothing(),
        1 => Action::do_nothing().set_line(&net, candidates[0], 1),
        _ => {
            let mut best = (f64::NEG_INFINITY, 0usize);
            for (k, &l) in candidates.iter().enumerate() {
                let act = Action::do_nothing().set_line(&net, l, 1);
                let r = env.simulate(&act);
                let reward = if r.info.game_over.is_some() || r.info.refused() {
                    f64::MIN
                } else {
                    let losses = r.obs.flows.gen_p.iter().sum::<f64>() - r.obs.flows.load_p.iter().sum::<f64>();
                    -losses * marginal_cost(&net, &r.obs.flows.gen_p)
                };
                if reward > best.0 || k == 0 {
                    best = (reward, k);
                }
            }
            Action::do_nothing().set_line(&net, candidates[best.1], 1)
        }
    }
}

/// Play an episode with `policy`, recording what the score needs.
pub fn play(env: &mut Env, opts: &ResetOptions, mut policy: impl FnMut(&mut Env) -> Action) -> Result<EpisodeCosts, ResetError> {
    env.reset(opts)?;
    let mut rec = EpisodeCosts::default();
    loop {
        let act = policy(env);
        let r = env.step(&act);
        rec.push(r.score_cost, &r.obs.flows.load_p);
        if r.done {
            break;
        }
    }
    Ok(rec)
}

impl ScoreReference {
    /// Run both reference episodes for this scenario and options.
    pub fn compute(spec: &Arc<EnvSpec>, opts: &ResetOptions) -> Result<ScoreReference, ResetError> {
        let mut env = Env::new(spec.clone());
        let do_nothing = play(&mut env, opts, |_| Action::do_nothing())?;
        let mut spec_no_ov = (**spec).clone();
        spec_no_ov.params.NO_OVERFLOW_DISCONNECTION = true;
        let mut env_rp = Env::new(Arc::new(spec_no_ov));
        let reconnect_no_overflow = play(&mut env_rp, opts, reconnect_reference_action)?;
        let net = &spec.network;
        Ok(ScoreReference {
            scenario: env.scenario_name().unwrap_or_default().to_string(),
            total_steps: env.max_steps(),
            do_nothing,
            reconnect_no_overflow,
            max_marginal_cost: net.gens.iter().map(|g| g.marginal_cost).fold(0.0, f64::max),
            min_losses_ratio: 0.8,
        })
    }

    /// The cached reference runs for this scenario and options, computed and stored in
    /// `cache_dir` the first time.
    pub fn cached(cache_dir: &Path, spec: &Arc<EnvSpec>, opts: &ResetOptions) -> Result<ScoreReference, ResetError> {
        let path = cache_dir.join(format!("{}.json", cache_key(spec, opts)));
        if let Ok(text) = std::fs::read_to_string(&path) {
            if let Ok(r) = serde_json::from_str::<ScoreReference>(&text) {
                return Ok(r);
            }
        }
        let r = ScoreReference::compute(spec, opts)?;
        // write then rename: parallel evaluations never read half a file
        let tmp = path.with_extension(format!("tmp{}", std::process::id()));
        let written = std::fs::create_dir_all(cache_dir)
            .and_then(|_| std::fs::write(&tmp, serde_json::to_vec(&r).unwrap_or_default()))
            .and_then(|_| std::fs::rename(&tmp, &path));
        if let Err(e) = written {
            // not fatal (the reference is computed again next time), but never silent
            static WARNED: std::sync::Once = std::sync::Once::new();
            WARNED.call_once(|| {
                eprintln!(
                    "warning: {}: cannot write the score cache ({e}); set GRIDAGENT_CACHE to a writable folder, \
                     or every run computes the do-nothing and reconnect references again",
                    cache_dir.display()
                )
            });
        }
        Ok(r)
    }

    /// The L2RPN 2020 score of an episode of the same scenario, in [-100, 100].
    pub fn score(&self, agent: &EpisodeCosts) -> f64 {
        // in float32 and numpy's summation, as Grid2Op: a score near 0 is a small difference of
        // two sums of thousands of costs, where the rounding shows
        let sum = |v: &[f64]| numpy_sum(&as_f32(v));
        let loads = &self.reconnect_no_overflow.load_sums;
        let max_cost = self.max_marginal_cost as f32;
        let tail = |from: usize| sum(loads.get(from..).unwrap_or(&[])) * max_cost;
        let sum_but_last = |c: &[f64]| sum(&c[..c.len().saturating_sub(1)]);
        let dn = &self.do_nothing;
        let zero = (sum_but_last(&dn.costs) + tail(dn.steps_played)) as f64;
        let nodisc = sum_but_last(&self.reconnect_no_overflow.costs) as f64;
        let cost = (sum_but_last(&agent.costs) + tail(agent.steps_played)) as f64;
        let worst = (sum(loads) * max_cost) as f64;
        // upstream reads load for production here: the losses, hence the best cost, are 0
        let best = 0.0 * self.min_losses_ratio;
        if zero != nodisc {
            np_interp(cost, &[best, nodisc, zero, worst], &[100.0, 80.0, 0.0, -100.0])
        } else {
            np_interp(cost, &[best, zero, worst], &[100.0, 0.0, -100.0])
        }
    }
}

/// File name of a cached reference: the grid, the rules and the episode options.
fn cache_key(spec: &EnvSpec, opts: &ResetOptions) -> String {
    // the maintenance draw is part of what a seed means: references drawn otherwise are not reused
    // (and how the costs are computed: float32 as Grid2Op since the float32 score)
    let mut text = format!(
        "{:?}|{:?}|{:?}|{}|{}|costs-f32",
        spec.network.fingerprint(),
        spec.params,
        opts,
        env!("CARGO_PKG_VERSION"),
        crate::chronics::MAINTENANCE_DRAW
    );
    // ...and so is the opponent's (envs without one keep their keys)
    if let Some(o) = &spec.opponent {
        text.push_str(&format!("|{o:?}"));
    }
    let mut h: u64 = 0xcbf29ce484222325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    let scen = match &opts.scenario {
        crate::env::Scenario::Index(i) => spec.scenarios.get(*i).cloned().unwrap_or_default(),
        crate::env::Scenario::Name(n) => n.clone(),
    };
    format!("{}-{}-seed{}-{h:016x}", spec.network.name, scen, opts.seed)
}

/// Default location of the reference cache: `$GRIDAGENT_CACHE` or `target/score-cache`.
pub fn default_cache_dir() -> PathBuf {
    std::env::var_os("GRIDAGENT_CACHE").map(PathBuf::from).unwrap_or_else(|| PathBuf::from("target/score-cache"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interp_matches_numpy() {
        let xp = [0.0, 10.0, 20.0, 40.0];
        let fp = [100.0, 80.0, 0.0, -100.0];
        assert_eq!(np_interp(-5.0, &xp, &fp), 100.0);
        assert_eq!(np_interp(5.0, &xp, &fp), 90.0);
        assert_eq!(np_interp(10.0, &xp, &fp), 80.0);
        assert_eq!(np_interp(30.0, &xp, &fp), -50.0);
        assert_eq!(np_interp(50.0, &xp, &fp), -100.0);
    }

    #[test]
    fn score_of_the_do_nothing_agent_is_zero() {
        let dn = EpisodeCosts { steps_played: 3, costs: vec![1.0, 1.0, 1.0], load_sums: vec![10.0; 3] };
        let rp = EpisodeCosts { steps_played: 5, costs: vec![0.5; 5], load_sums: vec![10.0; 5] };
        let r = ScoreReference {
            scenario: "s".into(),
            total_steps: 5,
            do_nothing: dn.clone(),
            reconnect_no_overflow: rp.clone(),
            max_marginal_cost: 2.0,
            min_losses_ratio: 0.8,
        };
        assert_eq!(r.score(&dn), 0.0);
        // the reconnect run itself scores 80
        assert!((r.score(&rp) - 80.0).abs() < 1e-12);
    }
}
