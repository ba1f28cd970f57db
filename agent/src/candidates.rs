//! The candidate actions the search agents simulate and the demonstrator scores: the splits
//! of a substation (a bus vector for each of its elements), the table of every substation's
//! splits, and the one-substation actions that move the grid to a split from where it is.

use grid::{Action, Network, Observation};
use serde::{Deserialize, Serialize};

use crate::goal::GoalSpace;

/// One candidate: substation `sub` with its elements on `buses` (an entry of a model folder's
/// `actions.json`, see [`crate::actions`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TableEntry {
    pub sub: usize,
    pub buses: Vec<i32>,
    /// States of the mining run where the expert chose it.
    #[serde(default)]
    pub wins: u64,
}

impl TableEntry {
    /// The action that moves the grid to this entry now; `None` when it is already there (or
    /// only disconnected ends differ). The substation's cooldown is not checked here.
    pub fn change(&self, net: &Network, obs: &Observation) -> Option<Action> {
        target_change(net, obs, self.sub, &self.buses)
    }
}

/// Bus vectors of a substation: all on bus 1, then splits with at least one line end on
/// each bus (no load or generator left alone), fewest elements on bus 2 first, at most `cap`.
pub fn substation_splits(net: &Network, sub: usize, cap: usize) -> Vec<Vec<i32>> {
    let n = net.layout.sub_info[sub];
    let lines = net.layout.line_or_to_subid.iter().filter(|s| **s == sub).count()
        + net.layout.line_ex_to_subid.iter().filter(|s| **s == sub).count();
    let mut out: Vec<Vec<i32>> = vec![vec![1; n]];
    if !(2..=24).contains(&n) {
        return out;
    }
    let mut masks: Vec<u32> = (1u32..(1u32 << (n - 1))).collect();
    masks.sort_by_key(|m| (m.count_ones(), *m));
    for m in masks {
        if out.len() > cap {
            break;
        }
        // element k (k >= 1) on bus 2 when bit k-1 is set; line ends are elements 0..lines
        let on2 = |k: usize| k >= 1 && m & (1 << (k - 1)) != 0;
        let lines_on2 = (0..lines).filter(|&k| on2(k)).count();
        let lines_on1 = lines - lines_on2;
        let n_on2 = (0..n).filter(|&k| on2(k)).count();
        if lines_on1 == 0 || lines_on2 == 0 || n_on2 < 2 || n - n_on2 < 2 {
            continue;
        }
        out.push((0..n).map(|k| if on2(k) { 2 } else { 1 }).collect());
    }
    out
}

/// [`substation_splits`] of every substation of the goal space.
pub fn controllable_splits(net: &Network, space: &GoalSpace, cap: usize) -> Vec<(usize, Vec<Vec<i32>>)> {
    space.subs.iter().map(|&s| (s, substation_splits(net, s, cap))).collect()
}

/// The one-substation actions that move the grid to one of `splits` now: substations in
/// cooldown are skipped, disconnected line ends left alone, what is already in place dropped.
pub fn split_changes(net: &Network, obs: &Observation, splits: &[(usize, Vec<Vec<i32>>)]) -> Vec<Action> {
    let mut out = Vec::new();
    for (sub, options) in splits {
        if obs.time_before_cooldown_sub[*sub] > 0 {
            continue;
        }
        out.extend(options.iter().filter_map(|buses| target_change(net, obs, *sub, buses)));
    }
    out
}

/// Every split of every substation (at most `cap` each, "all on bus 1" included), substations
/// in order: the mining expert's table.
pub fn every_split(net: &Network, cap: usize) -> Vec<TableEntry> {
    (0..net.n_sub())
        .flat_map(|s| substation_splits(net, s, cap).into_iter().map(move |buses| TableEntry { sub: s, buses, wins: 0 }))
        .collect()
}

/// The action that puts substation `sub` on `buses`, leaving disconnected ends alone; `None`
/// when nothing would change.
pub fn target_change(net: &Network, obs: &Observation, sub: usize, buses: &[i32]) -> Option<Action> {
    let current = &obs.topo_vect[net.layout.sub_range(sub)];
    let b: Vec<i32> = buses.iter().zip(current).map(|(t, c)| if *c < 0 { 0 } else { *t }).collect();
    if b.iter().zip(current).all(|(t, c)| *t == 0 || t == c) {
        return None;
    }
    Some(Action::do_nothing().set_sub(net, sub, &b))
}
