//! The typed reading of an observation's fields, whatever text form they came in: Grid2Op's
//! JSON read as a tree (`json.rs`) or in one pass (`wire.rs`) both implement [`Fields`], and
//! [`read_observation`] builds the observation from either.

use super::{obs_err, set_points, ObsError, Observation};
use crate::chronics::Calendar;
use crate::network::Network;
use crate::powerflow::ElementFlows;

/// The largest magnitude an integer field may have (counters, buses, steps).
pub(super) const INT_LIMIT: f64 = 1e9;

/// The fields of an observation, read by type: integers, numbers, booleans (lists of
/// them; scalars are one-element lists, as Grid2Op writes them). A field is read once.
pub(super) trait Fields {
    /// `None` when the key is absent.
    fn opt_floats(&mut self, k: &str) -> Result<Option<Vec<f64>>, ObsError>;
    fn opt_ints(&mut self, k: &str) -> Result<Option<Vec<i32>>, ObsError>;
    fn bools(&mut self, k: &str) -> Result<Vec<bool>, ObsError>;

    fn floats(&mut self, k: &str) -> Result<Vec<f64>, ObsError> {
        self.opt_floats(k)?.ok_or_else(|| obs_err(k, "missing"))
    }

    fn ints(&mut self, k: &str) -> Result<Vec<i32>, ObsError> {
        self.opt_ints(k)?.ok_or_else(|| obs_err(k, "missing"))
    }

    /// An optional field that is absent: `n` times `default`.
    fn floats_or(&mut self, k: &str, n: usize, default: f64) -> Result<Vec<f64>, ObsError> {
        Ok(self.opt_floats(k)?.unwrap_or_else(|| vec![default; n]))
    }

    fn opt_scalar(&mut self, k: &str) -> Result<Option<i32>, ObsError> {
        match self.opt_ints(k)? {
            Some(v) if v.len() == 1 => Ok(Some(v[0])),
            Some(v) => Err(obs_err(k, format!("{} values, the grid needs 1", v.len()))),
            None => Ok(None),
        }
    }

    fn scalar(&mut self, k: &str) -> Result<i32, ObsError> {
        self.opt_scalar(k)?.ok_or_else(|| obs_err(k, "missing"))
    }

    fn calendar(&mut self) -> Result<Calendar, ObsError> {
        Ok(Calendar {
            year: self.scalar("year")?,
            month: self.scalar("month")?,
            day: self.scalar("day")?,
            hour_of_day: self.scalar("hour_of_day")?,
            minute_of_hour: self.scalar("minute_of_hour")?,
            day_of_week: self.scalar("day_of_week")?,
        })
    }
}

/// The observation of grid `net` that the fields describe, checked.
pub(super) fn read_observation(net: &Network, r: &mut impl Fields) -> Result<Observation, ObsError> {
    let (ng, nl, nline, ns, nsh) = (net.n_gen(), net.n_load(), net.n_line(), net.n_storage(), net.shunts.len());
    let timestep_overflow = r.ints("timestep_overflow")?;
    let gen_p = r.floats("gen_p")?;
    let gen_p_target = set_points(net, &gen_p, r.opt_floats("gen_p_delta")?.as_deref())?;
    let obs = Observation {
        calendar: r.calendar()?,
        flows: ElementFlows {
            gen_q: r.floats("gen_q")?,
            gen_v: r.floats("gen_v")?,
            gen_theta: r.floats_or("gen_theta", ng, 0.0)?,
            gen_p,
            load_p: r.floats("load_p")?,
            load_q: r.floats("load_q")?,
            load_v: r.floats("load_v")?,
            load_theta: r.floats_or("load_theta", nl, 0.0)?,
            p_or: r.floats("p_or")?,
            q_or: r.floats("q_or")?,
            v_or: r.floats("v_or")?,
            a_or: r.floats("a_or")?,
            theta_or: r.floats_or("theta_or", nline, 0.0)?,
            p_ex: r.floats("p_ex")?,
            q_ex: r.floats("q_ex")?,
            v_ex: r.floats("v_ex")?,
            a_ex: r.floats("a_ex")?,
            theta_ex: r.floats_or("theta_ex", nline, 0.0)?,
            shunt_p: r.floats_or("_shunt_p", nsh, 0.0)?,
            shunt_q: r.floats_or("_shunt_q", nsh, 0.0)?,
            shunt_v: r.floats_or("_shunt_v", nsh, 0.0)?,
        },
        rho: r.floats("rho")?,
        line_status: r.bools("line_status")?,
        // the protection counter equals the overflow counter when the soft threshold is 1
        timestep_protection_engaged: r.opt_ints("timestep_protection_engaged")?.unwrap_or_else(|| timestep_overflow.clone()),
        timestep_overflow,
        topo_vect: r.ints("topo_vect")?,
        time_before_cooldown_line: r.ints("time_before_cooldown_line")?,
        time_before_cooldown_sub: r.ints("time_before_cooldown_sub")?,
        time_next_maintenance: r.ints("time_next_maintenance")?,
        duration_next_maintenance: r.ints("duration_next_maintenance")?,
        target_dispatch: r.floats_or("target_dispatch", ng, 0.0)?,
        actual_dispatch: r.floats_or("actual_dispatch", ng, 0.0)?,
        shunt_bus: r.opt_ints("_shunt_bus")?.unwrap_or_else(|| net.shunt_buses()),
        current_step: r.opt_scalar("current_step")?.unwrap_or(0),
        max_step: r.opt_scalar("max_step")?.unwrap_or(-1),
        delta_time: match r.opt_floats("delta_time")? {
            Some(d) if d.len() == 1 => d[0],
            Some(d) => return Err(obs_err("delta_time", format!("{} values, the grid needs 1", d.len()))),
            None => 5.0,
        },
        thermal_limit: r.opt_floats("_thermal_limit")?.unwrap_or_else(|| net.thermal_limit_a.clone()),
        gen_p_target,
        storage_charge: r.floats_or("storage_charge", ns, 0.0)?,
        storage_theta: r.floats_or("storage_theta", ns, 0.0)?,
        forecast: None,
        last_topo: None,
        redispatched: None,
    };
    obs.validate(net)?;
    Ok(obs)
}
