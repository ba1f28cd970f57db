//! The goal topology and CAPA, SMAAC's low-level rule that turns a goal into one legal
//! bus assignment per step.
//!
//! The goal has one entry per element of each controllable substation but its first (which
//! stays on bus 1); an element goes to bus 2 when its entry is above the bus threshold δτ.
//! A substation is controllable when it has more than `mask` elements (and fewer than
//! `mask_hi`). Elements are in Grid2Op's order inside a substation: line ends first.

use grid::{Action, Network, Observation};
use serde::{Deserialize, Serialize};

/// Which substations the goal covers and where each sits in the goal vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GoalSpace {
    pub mask: usize,
    pub mask_hi: usize,
    pub bus_threshold: f64,
    /// Controllable substations, ascending.
    pub subs: Vec<usize>,
    /// Start of each controllable substation's entries in the goal.
    pub offsets: Vec<usize>,
    pub dim: usize,
}

/// One pending low-level step: a substation and the buses of its elements after the first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SubTarget {
    pub sub: usize,
    pub buses: Vec<i32>,
}

impl GoalSpace {
    pub fn new(net: &Network, mask: usize, mask_hi: usize, bus_threshold: f64) -> GoalSpace {
        let mut subs = Vec::new();
        let mut offsets = Vec::new();
        let mut dim = 0;
        for s in 0..net.n_sub() {
            let n = net.layout.sub_info[s];
            if n > mask && n < mask_hi {
                subs.push(s);
                offsets.push(dim);
                dim += n - 1;
            }
        }
        GoalSpace { mask, mask_hi, bus_threshold, subs, offsets, dim }
    }

    pub fn is_controllable(&self, sub: usize) -> bool {
        self.subs.binary_search(&sub).is_ok()
    }

    /// Target buses of every controllable substation for a goal vector.
    pub fn targets(&self, net: &Network, goal: &[f32]) -> Vec<SubTarget> {
        assert_eq!(goal.len(), self.dim, "goal has {} entries, the goal space {}", goal.len(), self.dim);
        self.subs
            .iter()
            .zip(&self.offsets)
            .map(|(&sub, &off)| {
                let n = net.layout.sub_info[sub] - 1;
                // compared in float32, as torch compares a float32 goal with the threshold
                let thr = self.bus_threshold as f32;
                let buses = goal[off..off + n].iter().map(|g| if *g > thr { 2 } else { 1 }).collect();
                SubTarget { sub, buses }
            })
            .collect()
    }

    /// The topology node each goal entry drives (the elements after the first of every
    /// controllable substation, in goal order).
    pub fn goal_nodes(&self, net: &Network) -> Vec<usize> {
        self.subs.iter().flat_map(|&sub| net.layout.sub_range(sub).skip(1)).collect()
    }

    /// The goal vector that asks for topology `topo` (the inverse of [`GoalSpace::targets`]):
    /// `value` for an element on bus 2, `-value` otherwise (disconnected elements included).
    pub fn goal_of(&self, net: &Network, topo: &[i32], value: f32) -> Vec<f32> {
        let mut goal = vec![-value; self.dim];
        for (&sub, &off) in self.subs.iter().zip(&self.offsets) {
            let r = net.layout.sub_range(sub);
            for (k, b) in topo[r.start + 1..r.end].iter().enumerate() {
                if *b == 2 {
                    goal[off + k] = value;
                }
            }
        }
        goal
    }

    /// The substations whose current buses differ from the goal's (SMAAC's `plan_act`).
    pub fn plan(&self, net: &Network, goal: &[f32], topo: &[i32]) -> Vec<SubTarget> {
        self.targets(net, goal).into_iter().filter(|t| !matches_current(net, t, topo)).collect()
    }
}

/// Whether the elements after the first already sit on the target buses (disconnected line
/// ends are left out: CAPA never reconnects them, see [`sub_action`]).
fn matches_current(net: &Network, t: &SubTarget, topo: &[i32]) -> bool {
    let r = net.layout.sub_range(t.sub);
    t.buses.iter().zip(&topo[r.start + 1..r.end]).all(|(b, cur)| *cur < 0 || b == cur)
}

/// Number of line ends in a substation (they come first in its element order).
fn n_line_ends(net: &Network, sub: usize) -> usize {
    let lay = &net.layout;
    lay.line_or_to_subid.iter().filter(|s| **s == sub).count() + lay.line_ex_to_subid.iter().filter(|s| **s == sub).count()
}

/// SMAAC's isolation guard: if every line end of the target (after the first) is on bus 1
/// while a generator or load is not, the generator / load would be alone on bus 2: keep
/// the whole substation on bus 1 instead.
pub fn isolation_guard(net: &Network, t: &SubTarget) -> SubTarget {
    let lines = n_line_ends(net, t.sub);
    let k = lines.saturating_sub(1).min(t.buses.len());
    if t.buses[..k].iter().all(|b| *b == 1) && t.buses[k..].iter().any(|b| *b != 1) {
        SubTarget { sub: t.sub, buses: vec![1; t.buses.len()] }
    } else {
        t.clone()
    }
}

/// CAPA (`optimize_low_actions` with rule "c"): order the pending substations by the
/// highest rho of their lines (a disconnected line counts as 3, ties by the mean rho),
/// apply the isolation guard, drop the ones already matching, stable-sort by substation
/// cooldown; if the first one still has a cooldown, the goal is abandoned (empty result).
pub fn capa(net: &Network, obs: &Observation, pending: &[SubTarget]) -> Vec<SubTarget> {
    let lay = &net.layout;
    let mut keyed: Vec<(f64, f64, SubTarget)> = pending
        .iter()
        .map(|t| {
            let rhos: Vec<f64> = (0..net.n_line())
                .filter(|&l| lay.line_or_to_subid[l] == t.sub || lay.line_ex_to_subid[l] == t.sub)
                .map(|l| if obs.rho[l] == 0.0 { 3.0 } else { obs.rho[l] })
                .collect();
            let max = rhos.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let mean = if rhos.is_empty() { 0.0 } else { rhos.iter().sum::<f64>() / rhos.len() as f64 };
            (max, mean, t.clone())
        })
        .collect();
    // Python's sorted(key=(-max, -mean)) is stable
    keyed.sort_by(|a, b| b.0.total_cmp(&a.0).then(b.1.total_cmp(&a.1)));
    let mut kept: Vec<SubTarget> =
        keyed.into_iter().map(|(_, _, t)| isolation_guard(net, &t)).filter(|t| !matches_current(net, t, &obs.topo_vect)).collect();
    kept.sort_by_key(|t| obs.time_before_cooldown_sub[t.sub]);
    if kept.first().is_some_and(|t| obs.time_before_cooldown_sub[t.sub] > 0) {
        return Vec::new();
    }
    kept
}

/// The set_bus action of a low-level step: first element on bus 1, the others on their
/// target bus; ends of disconnected lines are left untouched, so the action never becomes
/// a reconnection (which the line's cooldown could make illegal).
pub fn sub_action(net: &Network, obs: &Observation, t: &SubTarget) -> Action {
    let r = net.layout.sub_range(t.sub);
    let mut buses = Vec::with_capacity(r.len());
    buses.push(if obs.topo_vect[r.start] < 0 { 0 } else { 1 });
    for (k, b) in t.buses.iter().enumerate() {
        buses.push(if obs.topo_vect[r.start + 1 + k] < 0 { 0 } else { *b });
    }
    Action::do_nothing().set_sub(net, t.sub, &buses)
}
