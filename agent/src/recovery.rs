//! The recovery rule (beyond SMAAC; `thresholds.recovery_rho` turns it on): out of hazard,
//! put split substations back on bus 1, one per step, when `simulate` says it is safe. Agents
//! that split buses in a hazard then get the meshed grid's lower losses back afterwards.
//! With [`RecoveryCheck::Observed`] the rule simulates nothing: it acts on the observed max rho.

use std::sync::Arc;

use grid::{simulate, Action, Network, Observation, Parameters, PowerFlow};

use crate::model::RecoveryCheck;
use crate::GridContext;

/// The recovery rule: among the substations with an element on bus 2 and out of cooldown,
/// the one whose return to bus 1 `simulate` rates lowest, if its max rho stays below
/// `rho` and it is legal. One substation per step, as the rules allow. Without simulation
/// ([`RecoveryCheck::Observed`]): the first such substation, while the observed max rho is
/// below `rho`.
pub struct Recovery {
    net: Arc<Network>,
    params: Parameters,
    rho: f64,
    check: RecoveryCheck,
    pf: PowerFlow,
}

// A clone gets its own solver: the cache is only an optimisation.
impl Clone for Recovery {
    fn clone(&self) -> Recovery {
        Recovery {
            net: self.net.clone(),
            params: self.params.clone(),
            rho: self.rho,
            check: self.check,
            pf: PowerFlow::new(self.net.clone()),
        }
    }
}

impl std::fmt::Debug for Recovery {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recovery").field("rho", &self.rho).field("check", &self.check).finish_non_exhaustive()
    }
}

/// For every substation out of cooldown with an element on bus 2, the action that puts it
/// all back on bus 1; disconnected elements stay out (recovery never reconnects).
pub fn back_to_bus_1(net: &Network, obs: &Observation) -> Vec<Action> {
    (0..net.n_sub())
        .filter_map(|sub| {
            let topo = &obs.topo_vect[net.layout.sub_range(sub)];
            if obs.time_before_cooldown_sub[sub] > 0 || !topo.contains(&2) {
                return None;
            }
            let buses: Vec<i32> = topo.iter().map(|b| if *b > 0 { 1 } else { 0 }).collect();
            Some(Action::do_nothing().set_sub(net, sub, &buses))
        })
        .collect()
}

impl Recovery {
    pub fn new(ctx: &GridContext, rho: f64, check: RecoveryCheck) -> Recovery {
        Recovery { net: ctx.network.clone(), params: ctx.params.clone(), rho, check, pf: PowerFlow::new(ctx.network.clone()) }
    }

    /// The recovery action to play now and, when it was simulated, its simulated max rho.
    pub fn propose(&mut self, obs: &Observation) -> Option<(Action, Option<f64>)> {
        let net = self.net.clone();
        if self.check == RecoveryCheck::Observed {
            if obs.max_rho() >= self.rho {
                return None;
            }
            return back_to_bus_1(&net, obs).into_iter().next().map(|a| (a, None));
        }
        let mut best: Option<(Action, f64)> = None;
        for action in back_to_bus_1(&net, obs) {
            let sim = simulate(&net, &self.params, obs, &action, &mut self.pf);
            if sim.done || sim.info.refused() {
                continue;
            }
            let rho = sim.obs.max_rho();
            if rho < self.rho && best.as_ref().is_none_or(|(_, b)| rho < *b) {
                best = Some((action, rho));
            }
        }
        best.map(|(a, rho)| (a, Some(rho)))
    }
}
