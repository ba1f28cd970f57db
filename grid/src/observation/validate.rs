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

/// Bounds no transmission grid approaches: what is beyond them is not a measurement.
pub const MAX_VOLTAGE_KV: f64 = 1e4;
pub const MAX_CURRENT_A: f64 = 1e7;
pub const MAX_POWER: f64 = 1e6;

/// Days of `month` (1-12) in `year` of the Gregorian calendar.
fn days_in_month(year: i32, month: i32) -> i32 {
    match month {
        4 | 6 | 9 | 11 => 30,
        2 if (year % 4 == 0 && year % 100 != 0) || year % 400 == 0 => 29,
        2 => 28,
        _ => 31,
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
        calendar_field("day_of_week", c.day_of_week, 0, 6)?;
        let days = days_in_month(c.year, c.month);
        if c.day > days {
            return Err(obs_err("day", format!("{}-{:02}-{:02} is not a date (that month has {days} days)", c.year, c.month, c.day)));
        }
        Ok(())
    }

    /// The electrical values: finite, one per element, and of what a grid can carry: voltages
    /// and currents not negative (Grid2Op's observation space bounds them below by 0, the value
    /// of a disconnected element), angles within a turn, and every magnitude below a bound no
    /// transmission grid approaches (1e4 kV, 1e7 A, 1e6 MW or MVAr); rho within [0, 1e4].
    fn validate_flows(&self, net: &Network) -> Result<(), ObsError> {
        let (ng, nl, nline) = (net.n_gen(), net.n_load(), net.n_line());
        finite("rho", &self.rho, nline)?;
        in_range("rho", &self.rho, 0.0, MAX_RHO)?;
        let f = &self.flows;
        let power = (-MAX_POWER, MAX_POWER);
        let voltage = (0.0, MAX_VOLTAGE_KV);
        let current = (0.0, MAX_CURRENT_A);
        let angle = (-360.0, 360.0);
        for (k, v, n, (lo, hi)) in [
            ("gen_p", &f.gen_p, ng, power),
            ("gen_q", &f.gen_q, ng, power),
            ("gen_v", &f.gen_v, ng, voltage),
            ("gen_theta", &f.gen_theta, ng, angle),
            ("load_p", &f.load_p, nl, power),
            ("load_q", &f.load_q, nl, power),
            ("load_v", &f.load_v, nl, voltage),
            ("load_theta", &f.load_theta, nl, angle),
            ("p_or", &f.p_or, nline, power),
            ("q_or", &f.q_or, nline, power),
            ("v_or", &f.v_or, nline, voltage),
            ("a_or", &f.a_or, nline, current),
            ("theta_or", &f.theta_or, nline, angle),
            ("p_ex", &f.p_ex, nline, power),
            ("q_ex", &f.q_ex, nline, power),
            ("v_ex", &f.v_ex, nline, voltage),
            ("a_ex", &f.a_ex, nline, current),
            ("theta_ex", &f.theta_ex, nline, angle),
            // the set-points: gen_p less Grid2Op's gen_p_delta
            ("gen_p_delta", &self.gen_p_target, ng, power),
        ] {
            finite(k, v, n)?;
            in_range(k, v, lo, hi)?;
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
        bounded("max_step", &[self.max_step], 1)?;
        at_least("current_step", &[self.current_step], 1, 0)?;
        // Grid2Op's max_step is -1 for an episode without an end
        if self.max_step >= 0 && self.current_step > self.max_step {
            return Err(obs_err("current_step", format!("{} is beyond max_step {}", self.current_step, self.max_step)));
        }
        if !self.delta_time.is_finite() {
            return Err(obs_err("delta_time", format!("[0] = {} is not a finite number", self.delta_time)));
        }
        in_range("delta_time", &[self.delta_time], MIN_DELTA_TIME, MAX_DELTA_TIME)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case14() -> (Network, Observation) {
        let spec = crate::EnvSpec::from_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../data/l2rpn_case14_sandbox")).unwrap();
        let mut env = crate::Env::new(std::sync::Arc::new(spec.clone()));
        env.reset(&crate::ResetOptions::default()).unwrap();
        ((*spec.network).clone(), env.observation().clone())
    }

    fn refused(net: &Network, obs: &Observation, field: &str) -> String {
        let e = obs.validate(net).expect_err(field);
        assert_eq!(e.field, field, "{e}");
        e.msg
    }

    #[test]
    fn a_simulated_observation_passes() {
        let (net, obs) = case14();
        obs.validate(&net).unwrap();
    }

    #[test]
    fn physically_impossible_values_are_refused_naming_the_field() {
        let (net, obs) = case14();
        let mut o = obs.clone();
        o.flows.gen_v[0] = -1e300;
        assert!(refused(&net, &o, "gen_v").contains("outside [0, 10000]"));
        let mut o = obs.clone();
        o.flows.a_or[3] = -0.5;
        refused(&net, &o, "a_or");
        let mut o = obs.clone();
        o.flows.v_ex[1] = 2e4;
        refused(&net, &o, "v_ex");
        let mut o = obs.clone();
        o.flows.theta_or[0] = 720.0;
        refused(&net, &o, "theta_or");
        let mut o = obs.clone();
        o.flows.load_p[0] = 5e6;
        refused(&net, &o, "load_p");
        // a disconnected element's zeros and negative powers are what grids produce
        let mut o = obs.clone();
        o.flows.p_or[2] = -50.0;
        o.flows.a_ex[2] = 0.0;
        o.flows.v_or[2] = 0.0;
        o.validate(&net).unwrap();
    }

    #[test]
    fn the_step_is_within_the_episode_and_the_date_is_real() {
        let (net, obs) = case14();
        let mut o = obs.clone();
        o.current_step = -1;
        refused(&net, &o, "current_step");
        let mut o = obs.clone();
        o.max_step = 100;
        o.current_step = 101;
        assert!(refused(&net, &o, "current_step").contains("beyond max_step 100"));
        o.max_step = -1; // an episode without an end
        o.validate(&net).unwrap();
        let mut o = obs.clone();
        (o.calendar.year, o.calendar.month, o.calendar.day) = (2019, 4, 31);
        assert!(refused(&net, &o, "day").contains("2019-04-31 is not a date"));
        (o.calendar.year, o.calendar.month, o.calendar.day) = (2019, 2, 29);
        refused(&net, &o, "day");
        (o.calendar.year, o.calendar.month, o.calendar.day) = (2020, 2, 29);
        o.validate(&net).unwrap();
        (o.calendar.year, o.calendar.month, o.calendar.day) = (1900, 2, 29);
        refused(&net, &o, "day");
        (o.calendar.year, o.calendar.month, o.calendar.day) = (2000, 2, 29);
        o.validate(&net).unwrap();
    }
}
