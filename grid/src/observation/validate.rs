//! What an observation from outside (Grid2Op's JSON, a gRPC message) must satisfy before an
//! agent reads it: one size per element of the grid, finite numbers, and only values a grid
//! produces. Every transport builds an [`Observation`] and calls [`Observation::validate`].

use super::{obs_err, ObsError, Observation, MAX_DELTA_TIME, MAX_RHO, MIN_DELTA_TIME};
use crate::network::Network;

fn sized<T>(k: &str, v: &[T], n: usize) -> Result<(), ObsError> {
    if v.len() != n {
        return Err(obs_err(k, format!("{} values, the grid needs {n}", v.len())));
    }
    Ok(())
}

fn finite(k: &str, v: &[f64], n: usize) -> Result<(), ObsError> {
    sized(k, v, n)?;
    match v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        Some((i, x)) => Err(obs_err(k, format!("[{i}] = {x} is not a finite number"))),
        None => Ok(()),
    }
}

fn in_range(k: &str, v: &[f64], lo: f64, hi: f64) -> Result<(), ObsError> {
    match v.iter().enumerate().find(|(_, x)| !(lo..=hi).contains(*x)) {
        Some((i, x)) => Err(obs_err(k, format!("[{i}] = {x} is outside [{lo}, {hi}]"))),
        None => Ok(()),
    }
}

/// Integers no grid produces (a counter of a billion steps): refused before the rules'
/// arithmetic (`+= 1`) can overflow on them. Grid2Op's JSON reader refuses them as well.
pub const MAX_COUNTER: i32 = 999_999_999;

fn bounded(k: &str, v: &[i32], n: usize) -> Result<(), ObsError> {
    sized(k, v, n)?;
    match v.iter().enumerate().find(|(_, x)| x.unsigned_abs() > MAX_COUNTER as u32) {
        Some((i, x)) => Err(obs_err(k, format!("[{i}] = {x} is not an integer a grid produces (|x| < 1e9)"))),
        None => Ok(()),
    }
}

fn at_least(k: &str, v: &[i32], n: usize, lo: i32) -> Result<(), ObsError> {
    bounded(k, v, n)?;
    match v.iter().enumerate().find(|(_, x)| **x < lo) {
        Some((i, x)) => Err(obs_err(k, format!("[{i}] = {x} is below {lo}"))),
        None => Ok(()),
    }
}

fn calendar_field(k: &str, v: i32, lo: i32, hi: i32) -> Result<(), ObsError> {
    if !(lo..=hi).contains(&v) {
        return Err(obs_err(k, format!("{v} is outside [{lo}, {hi}]")));
    }
    Ok(())
}

impl Observation {
    /// Check this observation against grid `net`; the error names the first field that does
    /// not fit (sizes, finite numbers, topology in {-1, 1, 2}, counters and calendar in range).
    pub fn validate(&self, net: &Network) -> Result<(), ObsError> {
        self.validate_topology(net)?;
        self.validate_calendar()?;
        self.validate_flows(net)?;
        self.validate_counters(net)?;
        self.validate_optional(net)
    }

    fn validate_topology(&self, net: &Network) -> Result<(), ObsError> {
        sized("topo_vect", &self.topo_vect, net.dim_topo())?;
        if let Some((i, b)) = self.topo_vect.iter().enumerate().find(|(_, b)| !matches!(**b, -1 | 1 | 2)) {
            return Err(obs_err("topo_vect", format!("[{i}] = {b} (expected 1, 2 or -1)")));
        }
        sized("line_status", &self.line_status, net.n_line())
    }

    fn validate_calendar(&self) -> Result<(), ObsError> {
        let c = &self.calendar;
        calendar_field("year", c.year, 0, 9999)?;
        calendar_field("month", c.month, 1, 12)?;
        calendar_field("day", c.day, 1, 31)?;
        calendar_field("hour_of_day", c.hour_of_day, 0, 23)?;
        calendar_field("minute_of_hour", c.minute_of_hour, 0, 59)?;
        calendar_field("day_of_week", c.day_of_week, 0, 6)
    }

    /// The electrical values: finite, one per element; rho within what a grid carries.
    fn validate_flows(&self, net: &Network) -> Result<(), ObsError> {
        let (ng, nl, nline) = (net.n_gen(), net.n_load(), net.n_line());
        finite("rho", &self.rho, nline)?;
        in_range("rho", &self.rho, 0.0, MAX_RHO)?;
        for (k, v, n) in [
            ("gen_p", &self.flows.gen_p, ng),
            ("gen_q", &self.flows.gen_q, ng),
            ("gen_v", &self.flows.gen_v, ng),
            ("gen_theta", &self.flows.gen_theta, ng),
            ("load_p", &self.flows.load_p, nl),
            ("load_q", &self.flows.load_q, nl),
            ("load_v", &self.flows.load_v, nl),
            ("load_theta", &self.flows.load_theta, nl),
            ("p_or", &self.flows.p_or, nline),
            ("q_or", &self.flows.q_or, nline),
            ("v_or", &self.flows.v_or, nline),
            ("a_or", &self.flows.a_or, nline),
            ("theta_or", &self.flows.theta_or, nline),
            ("p_ex", &self.flows.p_ex, nline),
            ("q_ex", &self.flows.q_ex, nline),
            ("v_ex", &self.flows.v_ex, nline),
            ("a_ex", &self.flows.a_ex, nline),
            ("theta_ex", &self.flows.theta_ex, nline),
            // the set-points: gen_p less Grid2Op's gen_p_delta
            ("gen_p_delta", &self.gen_p_target, ng),
        ] {
            finite(k, v, n)?;
        }
        Ok(())
    }

    /// The rules' counters: overflow, cooldowns, maintenance.
    fn validate_counters(&self, net: &Network) -> Result<(), ObsError> {
        let nline = net.n_line();
        at_least("timestep_overflow", &self.timestep_overflow, nline, 0)?;
        bounded("timestep_protection_engaged", &self.timestep_protection_engaged, nline)?;
        at_least("time_before_cooldown_line", &self.time_before_cooldown_line, nline, 0)?;
        at_least("time_before_cooldown_sub", &self.time_before_cooldown_sub, net.n_sub(), 0)?;
        at_least("time_next_maintenance", &self.time_next_maintenance, nline, -1)?;
        at_least("duration_next_maintenance", &self.duration_next_maintenance, nline, 0)
    }

    /// What Grid2Op's JSON may leave out (the readers fill in the grid's own values).
    fn validate_optional(&self, net: &Network) -> Result<(), ObsError> {
        let (ng, ns, nsh) = (net.n_gen(), net.n_storage(), net.shunts.len());
        finite("_thermal_limit", &self.thermal_limit, net.n_line())?;
        if let Some((i, t)) = self.thermal_limit.iter().enumerate().find(|(_, t)| **t <= 0.0) {
            return Err(obs_err("_thermal_limit", format!("[{i}] = {t} must be positive")));
        }
        for (k, v, n) in [
            ("target_dispatch", &self.target_dispatch, ng),
            ("actual_dispatch", &self.actual_dispatch, ng),
            ("_shunt_p", &self.flows.shunt_p, nsh),
            ("_shunt_q", &self.flows.shunt_q, nsh),
            ("_shunt_v", &self.flows.shunt_v, nsh),
            ("storage_charge", &self.storage_charge, ns),
            ("storage_theta", &self.storage_theta, ns),
        ] {
            finite(k, v, n)?;
        }
        bounded("_shunt_bus", &self.shunt_bus, nsh)?;
        bounded("current_step", &[self.current_step], 1)?;
        bounded("max_step", &[self.max_step], 1)?;
        if !self.delta_time.is_finite() {
            return Err(obs_err("delta_time", format!("[0] = {} is not a finite number", self.delta_time)));
        }
        in_range("delta_time", &[self.delta_time], MIN_DELTA_TIME, MAX_DELTA_TIME)
    }
}
