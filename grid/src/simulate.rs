//! `simulate`: a one-step lookahead from an observation, as Grid2Op's `obs.simulate(action)`
//! (its `_ObsEnv`): the same transition as a step, from what the observation carries.

use std::borrow::Cow;

use crate::action::Action;
use crate::chronics::Calendar;
use crate::network::Network;
use crate::observation::Observation;
use crate::params::Parameters;
use crate::powerflow::PowerFlow;
use crate::step::StepResult;
use crate::transition::{Mode, Transition, TransitionInputs};

/// A one-step lookahead from an observation, as Grid2Op's `obs.simulate(action)`: the
/// forecast injections when the observation carries them, else the current ones; lines
/// whose maintenance starts (or goes on) next step disconnected; the same rules as `step`.
/// `obs` is not modified.
pub fn simulate(net: &Network, params: &Parameters, obs: &Observation, action: &Action, pf: &mut PowerFlow) -> StepResult {
    let n_line = net.n_line();
    let tnm = &obs.time_next_maintenance;
    let dnm = &obs.duration_next_maintenance;
    let mut new_tnm = tnm.clone();
    let mut new_dnm = dnm.clone();
    let mut forced_out = vec![false; n_line];
    for l in 0..n_line {
        let has = tnm[l] != -1;
        let started = has && tnm[l] <= 1;
        let over = has && tnm[l] + dnm[l] <= 1;
        let reconnected = has && tnm[l] + dnm[l] == 1;
        let first = tnm[l] == 1;
        let still = started && !over && !first;
        new_tnm[l] = (tnm[l] - 1).max(-1);
        if still {
            new_tnm[l] = 0;
            new_dnm[l] -= 1 - tnm[l];
        }
        if first {
            new_tnm[l] = 0;
        }
        if reconnected || over {
            new_tnm[l] = -1;
            new_dnm[l] = 0;
        }
        forced_out[l] = first || still;
    }
    let injections = match &obs.forecast {
        Some(f) => Cow::Borrowed(f),
        None => {
            // the time series' production: the set-points without this step's dispatch
            let mut inj = obs.current_injections(net);
            for (p, a) in inj.gen_p.iter_mut().zip(&obs.actual_dispatch) {
                *p -= a;
            }
            Cow::Owned(inj)
        }
    };
    // checked: a hand-made observation must not make the time arithmetic panic
    let next_time =
        obs.calendar.datetime().and_then(|t| chrono::Duration::try_minutes(obs.delta_time as i64).and_then(|d| t.checked_add_signed(d)));
    let inputs = TransitionInputs {
        injections,
        forced_out,
        time_next_maintenance: Cow::Owned(new_tnm),
        duration_next_maintenance: Cow::Owned(new_dnm),
        hazard_duration: Cow::Owned(vec![0; n_line]),
        calendar: next_time.map(Calendar::of).unwrap_or(obs.calendar),
        current_step: obs.current_step + 1,
        max_step: obs.max_step,
        delta_time: obs.delta_time,
        forecast: None,
        // Grid2Op's simulate has no opponent
        attack: None,
    };
    let fallback_last;
    let last_topo: &[i32] = match &obs.last_topo {
        Some(t) => t,
        None => {
            // unknown history: a disconnected end goes back to bus 1
            fallback_last = obs.topo_vect.iter().map(|b| if *b > 0 { *b } else { 1 }).collect::<Vec<_>>();
            &fallback_last
        }
    };
    let mut r = Transition { net, params, prev: obs, last_topo, mode: Mode::Simulate }.run(action, inputs, pf);
    r.done = r.info.game_over.is_some();
    r
}
