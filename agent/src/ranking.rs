//! How the search agents (`greedy`, `smaac-guarded`) rank simulated outcomes.
//!
//! Grid2Op's observations are float32: the same state read from Grid2Op's JSON and from our own
//! simulator differ by ~1e-7 in rho, and when many candidates leave the max rho where it is
//! (the overloaded line is one no candidate touches), a plain argmin picks by that noise.
//! So values closer than [`RHO_TOLERANCE`] are a tie, and ties go to the next criterion:
//! lower max rho, then a lower sum of overloads (Σ max(rho − 1, 0)), then fewer elements moved
//! (bus changes and line status changes); doing nothing moves nothing, so it wins any tie it is
//! part of; the earlier candidate (in the agent's fixed candidate order) wins the rest.

use grid::{Observation, StepResult};

/// Max rho or overload sums closer than this are equal: 1000× float32 rounding at rho ≈ 1.
pub const RHO_TOLERANCE: f64 = 1e-4;

/// What a simulated action leads to, as the search compares it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// Simulated max rho; infinite when the action ends the game or is refused.
    pub max_rho: f64,
    /// Σ over lines of max(rho − 1, 0).
    pub overload: f64,
    /// Elements whose bus changed plus lines whose status changed.
    pub moved: usize,
}

impl Outcome {
    /// An action that ends the game, is illegal or ambiguous: worse than anything that is not.
    pub const REFUSED: Outcome = Outcome { max_rho: f64::INFINITY, overload: f64::INFINITY, moved: usize::MAX };

    /// The outcome of simulating an action from `before`.
    pub fn of(before: &Observation, r: &StepResult) -> Outcome {
        if r.done || r.info.refused() {
            return Outcome::REFUSED;
        }
        let after = &r.obs;
        let moved = before.topo_vect.iter().zip(&after.topo_vect).filter(|(a, b)| a != b).count()
            + before.line_status.iter().zip(&after.line_status).filter(|(a, b)| a != b).count();
        Outcome { max_rho: after.max_rho(), overload: after.rho.iter().map(|r| (r - 1.0).max(0.0)).sum(), moved }
    }

    /// Strictly better: lower max rho beyond the tolerance; on a tie, lower overload sum beyond
    /// the tolerance; on a tie again, fewer elements moved.
    pub fn better_than(&self, other: &Outcome) -> bool {
        self.flows_better_than(other) || (!other.flows_better_than(self) && self.moved < other.moved)
    }

    /// Better flows, whatever it moves: lower max rho beyond the tolerance, or on a tie a lower
    /// overload sum beyond the tolerance.
    pub fn flows_better_than(&self, other: &Outcome) -> bool {
        if !self.max_rho.is_finite() || !other.max_rho.is_finite() {
            return self.max_rho.is_finite() && !other.max_rho.is_finite();
        }
        if (self.max_rho - other.max_rho).abs() > RHO_TOLERANCE {
            return self.max_rho < other.max_rho;
        }
        (self.overload - other.overload).abs() > RHO_TOLERANCE && self.overload < other.overload
    }
}

/// The index of the best of `outcomes` if it is better than `baseline` (doing nothing), else
/// `None`. The first of equals wins: the result does not depend on noise below the tolerance
/// between candidates that tie.
pub fn best_over(baseline: &Outcome, outcomes: impl IntoIterator<Item = Outcome>) -> Option<(usize, Outcome)> {
    let mut best: Option<(usize, Outcome)> = None;
    for (k, o) in outcomes.into_iter().enumerate() {
        let incumbent = best.as_ref().map_or(baseline, |(_, b)| b);
        if o.better_than(incumbent) {
            best = Some((k, o));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn o(max_rho: f64, overload: f64, moved: usize) -> Outcome {
        Outcome { max_rho, overload, moved }
    }

    #[test]
    fn noise_below_the_tolerance_is_a_tie_and_doing_nothing_wins_it() {
        let nothing = o(1.0032864, 0.0032864, 0);
        // what float32 rounding does to the same state: not better
        for noise in [-5e-8, 5e-8, -5e-5] {
            assert!(!o(1.0032864 + noise, 0.0032864 + noise, 2).better_than(&nothing), "noise {noise}");
        }
        assert_eq!(best_over(&nothing, [o(1.0032864 - 5e-8, 0.0032864, 2), o(1.0032863, 0.0032863, 3)]), None);
    }

    #[test]
    fn criteria_in_order() {
        let base = o(1.05, 0.05, 0);
        assert!(o(1.04, 0.30, 6).better_than(&base), "lower max rho first, whatever else");
        assert!(o(1.05, 0.01, 4).better_than(&base), "then the overload sum");
        assert!(!o(1.05, 0.05, 1).better_than(&base), "then fewer elements moved: doing nothing");
        assert!(o(1.05, 0.05, 1).better_than(&o(1.05, 0.05, 2)));
        assert!(!Outcome::REFUSED.better_than(&base));
        assert!(base.better_than(&Outcome::REFUSED));
        assert!(!Outcome::REFUSED.better_than(&Outcome::REFUSED));
        assert!(!base.flows_better_than(&o(1.05, 0.05, 3)), "a tie on flows");
        assert!(base.better_than(&o(1.05, 0.05, 3)));
    }

    #[test]
    fn first_of_equals_wins_and_a_clear_winner_is_found_anywhere() {
        let base = o(1.2, 0.2, 0);
        let outcomes = [o(1.1, 0.1, 2), o(1.1 - 1e-6, 0.1, 2), o(1.3, 0.3, 2), o(0.95, 0.0, 4), o(0.95 + 1e-6, 0.0, 4)];
        assert_eq!(best_over(&base, outcomes).map(|(k, _)| k), Some(3));
        assert_eq!(best_over(&base, outcomes[..3].to_vec()).map(|(k, _)| k), Some(0));
    }
}
