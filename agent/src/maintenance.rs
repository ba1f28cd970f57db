//! What a scheduled maintenance will do to the grid, seen before it starts: the observation
//! as if every connected line whose maintenance starts within the lookahead were taken out at
//! the next step (Grid2Op's `time_next_maintenance`, as an agent observes it). The competition
//! agent prepares on it; the imitation expert of `train/clone.py` scores candidates on it.

use grid::Observation;

/// `obs` with every connected line whose maintenance starts in 2..=`lookahead` steps marked as
/// starting at the next step (which every simulation of `obs` already shows, so 1 is left
/// out); `None` when there is none.
pub fn maintenance_ahead(obs: &Observation, lookahead: i32) -> Option<Observation> {
    let soon: Vec<usize> = (0..obs.line_status.len())
        .filter(|&l| obs.line_status[l] && obs.time_next_maintenance[l] > 1 && obs.time_next_maintenance[l] <= lookahead)
        .collect();
    if soon.is_empty() {
        return None;
    }
    let mut o = obs.clone();
    for l in soon {
        o.time_next_maintenance[l] = 1;
    }
    Some(o)
}
