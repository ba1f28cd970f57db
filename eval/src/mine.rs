//! `grid-eval mine-actions`: the competition agent's action table, mined on training scenarios.
//!
//! The search expert ([`agent::Competition::expert`]: no policy, every split of every
//! substation) plays each scenario to its end, seeing the observations as a served agent does;
//! every search it makes chooses one candidate. The table keeps the topologies chosen at least
//! once, most chosen first (ties in the expert's candidate order), at most `size`. Counts are
//! summed in scenario order, so the table does not depend on `jobs`.

use std::sync::Arc;

use agent::actions::{TableEntry, TableProvenance, TABLE_FORMAT};
use agent::features::FeatureSpec;
use agent::model::GridIdentity;
use agent::{ActionTable, Agent, Competition, GridContext};
use anyhow::{Context, Result};
use grid::{Env, EnvSpec, Observation};

use crate::{EpisodeSpec, Progress};

/// What the expert did on one scenario.
struct Mined {
    wins: Vec<u64>,
    searches: u64,
    steps: u64,
    max_steps: u64,
}

pub struct MineOptions {
    /// Splits per substation the expert searches.
    pub cap: usize,
    /// The expert's maintenance lookahead (steps).
    pub maintenance_lookahead: i32,
    /// Entries kept.
    pub size: usize,
    pub jobs: usize,
    /// Written into the table's provenance.
    pub command: String,
    /// How the served agent is to use the table (chosen on validation scenarios).
    pub settings: agent::CompetitionConfig,
}

fn mine_one(
    spec: &Arc<EnvSpec>,
    ep: &EpisodeSpec,
    features: &FeatureSpec,
    opts: &MineOptions,
    on_step: &dyn Fn(usize, usize),
) -> Result<Mined> {
    let net = spec.network.clone();
    let mut expert = Competition::expert(GridContext::of(spec), features.clone(), opts.cap, opts.maintenance_lookahead);
    let mut env = Env::new(spec.clone());
    env.reset(&ep.reset_options()).with_context(|| format!("scenario {}", ep.scenario))?;
    expert.reset();
    let max_steps = env.max_steps();
    loop {
        // what a served agent sees: the Grid2Op JSON, read back
        let seen = Observation::from_grid2op_json(&net, &env.observation().to_grid2op_json(&net, spec.obs_schema))?;
        let d = expert.act(&seen)?;
        let r = env.step(&d.action);
        on_step(env.steps_played(), max_steps);
        if r.done {
            break;
        }
    }
    Ok(Mined { wins: expert.wins().to_vec(), searches: expert.searches(), steps: env.steps_played() as u64, max_steps: max_steps as u64 })
}

/// Mine the table on `episodes` (whole scenarios) with the hazard threshold of `features`.
pub fn mine(
    spec: &Arc<EnvSpec>,
    episodes: &[EpisodeSpec],
    features: &FeatureSpec,
    opts: &MineOptions,
    progress: &dyn Progress,
) -> Result<ActionTable> {
    let candidates = agent::candidates::every_split(&spec.network, opts.cap);
    let mined = crate::in_parallel(episodes, opts.jobs, |i, ep| {
        progress.started(i, ep);
        mine_one(spec, ep, features, opts, &|s, m| progress.step(i, s, m))
    })?;
    let mut wins = vec![0u64; candidates.len()];
    let mut prov = TableProvenance {
        command: opts.command.clone(),
        env: spec.network.name.clone(),
        scenarios: episodes.iter().map(|e| e.scenario.clone()).collect(),
        seeds: episodes.iter().map(|e| e.seed).collect(),
        cap: opts.cap,
        expert_candidates: candidates.len(),
        expert_lookahead: opts.maintenance_lookahead,
        ..TableProvenance::default()
    };
    for m in mined {
        wins.iter_mut().zip(&m.wins).for_each(|(w, x)| *w += x);
        prov.searches += m.searches;
        prov.steps_played += m.steps;
        prov.steps_max += m.max_steps;
    }
    prov.topology_wins = wins.iter().sum();
    let mut ranked: Vec<(u64, TableEntry)> =
        candidates.into_iter().zip(wins).filter(|(_, w)| *w > 0).map(|(e, w)| (w, TableEntry { wins: w, ..e })).collect();
    // most chosen first; the sort is stable, so ties keep the expert's order
    ranked.sort_by_key(|e| std::cmp::Reverse(e.0));
    ranked.truncate(opts.size);
    Ok(ActionTable {
        format: TABLE_FORMAT.into(),
        grid: GridIdentity::of(&spec.network),
        provenance: prov,
        settings: opts.settings,
        actions: ranked.into_iter().map(|(_, e)| e).collect(),
    })
}
