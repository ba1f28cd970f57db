//! SMAAC's reconnection rule, one implementation for every agent: a line that is out, out of
//! cooldown and not in maintenance goes back to the buses its ends were last on. Grid2Op keeps
//! that memory inside the env (`last_topo_registered`); an agent that only sees observations
//! keeps its own ([`LastBuses`]) unless the observation carries the env's (`obs.last_topo`).

use grid::{Action, Network, Observation};

/// The bus every topology position was last connected to (bus 1 before it was ever seen).
#[derive(Debug, Clone)]
pub struct LastBuses(Vec<i32>);

impl LastBuses {
    pub fn new(net: &Network) -> LastBuses {
        LastBuses(vec![1; net.dim_topo()])
    }

    /// New episode: nothing seen yet.
    pub fn reset(&mut self) {
        self.0.iter_mut().for_each(|b| *b = 1);
    }

    /// Record the bus of every connected element.
    pub fn observe(&mut self, obs: &Observation) {
        for (last, b) in self.0.iter_mut().zip(&obs.topo_vect) {
            if *b > 0 {
                *last = *b;
            }
        }
    }

    /// Where the line ends of `obs` go back: the env's memory when the observation carries
    /// it, else what this tracker has seen.
    pub fn for_obs<'a>(&'a self, obs: &'a Observation) -> &'a [i32] {
        obs.last_topo.as_deref().unwrap_or(&self.0)
    }
}

/// Whether line `l` can be reconnected now: out, out of cooldown, not in maintenance.
pub fn can_reconnect(obs: &Observation, l: usize) -> bool {
    !obs.line_status[l] && obs.time_before_cooldown_line[l] == 0 && obs.time_next_maintenance[l] != 0
}

/// The action that puts line `l` back on its last buses (`last`, bus 1 where it has none).
pub fn reconnect_line(net: &Network, l: usize, last: &[i32]) -> Action {
    let bus = |p: usize| if last[p] > 0 { last[p] } else { 1 };
    let (o, e) = net.layout.line_ends(l);
    Action::do_nothing().set_pos(net, o, bus(o)).set_pos(net, e, bus(e))
}

/// The reconnection of every line that [`can_reconnect`], in line order.
pub fn reconnections(net: &Network, obs: &Observation, last: &[i32]) -> Vec<Action> {
    (0..net.n_line()).filter(|&l| can_reconnect(obs, l)).map(|l| reconnect_line(net, l, last)).collect()
}

/// The first line of `lines` that [`can_reconnect`], put back.
pub fn first_reconnection(net: &Network, obs: &Observation, last: &[i32], mut lines: impl Iterator<Item = usize>) -> Option<Action> {
    lines.find(|&l| can_reconnect(obs, l)).map(|l| reconnect_line(net, l, last))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case5() -> std::sync::Arc<grid::EnvSpec> {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/rte_case5_example");
        std::sync::Arc::new(grid::EnvSpec::from_dir(&dir).unwrap())
    }

    /// A line goes back to the buses its ends were last seen on, not to bus 1; the env's own
    /// memory, when the observation carries it, wins over the tracker's.
    #[test]
    fn lines_go_back_to_their_last_buses() {
        let spec = case5();
        let net = &spec.network;
        let mut env = grid::Env::new(spec.clone());
        let mut obs = env.reset(&grid::ResetOptions::default()).unwrap().clone();
        // as a served agent sees it: without the env's own memory
        obs.last_topo = None;
        let (o, e) = net.layout.line_ends(0);
        let mut last = LastBuses::new(net);
        obs.topo_vect[o] = 2;
        last.observe(&obs);
        // the line trips: its ends read -1, the tracker keeps bus 2
        obs.topo_vect[o] = -1;
        obs.topo_vect[e] = -1;
        obs.line_status[0] = false;
        obs.time_before_cooldown_line[0] = 0;
        obs.time_next_maintenance[0] = -1;
        last.observe(&obs);
        let a = first_reconnection(net, &obs, last.for_obs(&obs), 0..net.n_line()).expect("line 0 can come back");
        assert_eq!((a.set_bus[o], a.set_bus[e]), (2, 1));
        // in cooldown or in maintenance: not now
        obs.time_before_cooldown_line[0] = 3;
        assert!(reconnections(net, &obs, last.for_obs(&obs)).is_empty());
        obs.time_before_cooldown_line[0] = 0;
        obs.time_next_maintenance[0] = 0;
        assert!(reconnections(net, &obs, last.for_obs(&obs)).is_empty());
        obs.time_next_maintenance[0] = -1;
        // the env's memory wins
        let mut env_last = vec![1; net.dim_topo()];
        env_last[e] = 2;
        obs.last_topo = Some(env_last);
        let a = reconnections(net, &obs, last.for_obs(&obs)).remove(0);
        assert_eq!((a.set_bus[o], a.set_bus[e]), (1, 2));
        last.reset();
        obs.last_topo = None;
        assert_eq!(reconnect_line(net, 0, last.for_obs(&obs)).set_bus[o], 1);
    }
}
