//! AC (Newton–Raphson, polar) and DC power flow on the bus-branch model that a topology
//! vector selects, with results per element in Grid2Op's units.
//!
//! As LightSim2Grid does inside Grid2Op: two busbars per substation, the AC solve starts from
//! a DC solution (|V| = set-point on PV buses, 1 elsewhere), converges when the largest
//! mismatch is below `tol` (1e-8 pu), in at most `max_iter` (10) iterations; generator
//! reactive limits are not enforced, a generator with p = 0 still holds its voltage.
//! Linear systems go through faer's sparse LU; the bus structure, admittance matrix,
//! Jacobian pattern and symbolic factorisations are kept until the topology changes.

mod sparse;
mod structure;

use std::sync::Arc;

use num_complex::Complex64;

use crate::error::PowerFlowError;
use crate::network::Network;
use structure::Structure;

/// Power-flow inputs that change from step to step: loads and generator set-points.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Injections {
    /// MW
    pub load_p: Vec<f64>,
    /// MVAr
    pub load_q: Vec<f64>,
    /// MW (ignored for the slack generator, which balances the grid)
    pub gen_p: Vec<f64>,
    /// Voltage set-point, per unit of the generator's substation nominal voltage.
    pub gen_v_pu: Vec<f64>,
}

impl Injections {
    /// The set-points grid.json holds.
    pub fn from_network(net: &Network) -> Injections {
        Injections {
            load_p: net.loads.iter().map(|l| l.p_mw).collect(),
            load_q: net.loads.iter().map(|l| l.q_mvar).collect(),
            gen_p: net.gens.iter().map(|g| g.p_mw).collect(),
            gen_v_pu: net.gens.iter().map(|g| g.vm_pu).collect(),
        }
    }

    fn validate(&self, net: &Network) -> Result<(), PowerFlowError> {
        let check = |name: &str, v: &[f64], n: usize| -> Result<(), PowerFlowError> {
            if v.len() != n {
                return Err(PowerFlowError::InvalidInput(format!("{name} has {} values for {n} elements", v.len())));
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(PowerFlowError::InvalidInput(format!("{name}[{i}] is not finite")));
            }
            Ok(())
        };
        check("load_p", &self.load_p, net.n_load())?;
        check("load_q", &self.load_q, net.n_load())?;
        check("gen_p", &self.gen_p, net.n_gen())?;
        check("gen_v_pu", &self.gen_v_pu, net.n_gen())?;
        if let Some(i) = self.gen_v_pu.iter().position(|v| *v <= 0.0) {
            return Err(PowerFlowError::InvalidInput(format!("gen_v_pu[{i}] must be positive")));
        }
        Ok(())
    }
}

/// Results per element, in Grid2Op's units: MW, MVAr, kV, A, degrees. A disconnected
/// element reports zeros.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct PfResults {
    pub gen_p: Vec<f64>,
    pub gen_q: Vec<f64>,
    pub gen_v: Vec<f64>,
    pub gen_theta: Vec<f64>,
    pub load_p: Vec<f64>,
    pub load_q: Vec<f64>,
    pub load_v: Vec<f64>,
    pub load_theta: Vec<f64>,
    pub p_or: Vec<f64>,
    pub q_or: Vec<f64>,
    pub v_or: Vec<f64>,
    pub a_or: Vec<f64>,
    pub theta_or: Vec<f64>,
    pub p_ex: Vec<f64>,
    pub q_ex: Vec<f64>,
    pub v_ex: Vec<f64>,
    pub a_ex: Vec<f64>,
    pub theta_ex: Vec<f64>,
    pub shunt_p: Vec<f64>,
    pub shunt_q: Vec<f64>,
    pub shunt_v: Vec<f64>,
    /// Voltage magnitude (pu) and angle (degrees) of every bus, `sub + (busbar-1) * n_sub`;
    /// 0 for a bus with nothing on it.
    pub bus_vm_pu: Vec<f64>,
    pub bus_va_deg: Vec<f64>,
    /// Newton iterations (1 for DC).
    pub iterations: usize,
    pub dc: bool,
}

impl PfResults {
    /// `a_or / thermal_limit`, as Grid2Op's `rho`.
    pub fn rho(&self, thermal_limit_a: &[f64]) -> Vec<f64> {
        self.a_or.iter().zip(thermal_limit_a).map(|(a, t)| a / t).collect()
    }

    /// Total losses, MW: generation minus consumption (shunts included).
    pub fn losses_mw(&self) -> f64 {
        self.gen_p.iter().sum::<f64>() - self.load_p.iter().sum::<f64>() - self.shunt_p.iter().sum::<f64>()
    }
}

/// Newton–Raphson settings (LightSimBackend's defaults) and the structure cache size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PfOptions {
    pub tol: f64,
    pub max_iter: usize,
    /// How many topologies keep their structure (admittance matrix, Jacobian pattern,
    /// orderings): an agent that simulates a set of candidate actions every step meets the
    /// same topologies again and again. At least 1.
    pub cached_topologies: usize,
}

impl Default for PfOptions {
    fn default() -> Self {
        PfOptions { tol: 1e-8, max_iter: 10, cached_topologies: 32 }
    }
}

/// A power-flow solver bound to one network. Keep one per episode (or per thread): it caches
/// everything that only depends on the topology.
pub struct PowerFlow {
    net: Arc<Network>,
    pub options: PfOptions,
    /// Structures of recently seen topologies, most recent last.
    cache: Vec<Structure>,
    /// Working memory.
    v: Vec<Complex64>,
    sbus: Vec<Complex64>,
    rhs: Vec<f64>,
    symbolic_analyses: usize,
}

impl PowerFlow {
    pub fn new(net: Arc<Network>) -> PowerFlow {
        PowerFlow { net, options: PfOptions::default(), cache: Vec::new(), v: Vec::new(), sbus: Vec::new(), rhs: Vec::new(), symbolic_analyses: 0 }
    }

    pub fn network(&self) -> &Arc<Network> {
        &self.net
    }

    /// How many symbolic analyses (structure builds with their fill-reducing order) ran so
    /// far: one per topology not in the cache.
    pub fn symbolic_analyses(&self) -> usize {
        self.symbolic_analyses
    }

    /// Forget every cached structure.
    pub fn clear_cache(&mut self) {
        self.cache.clear();
    }

    /// Make the structure of `topo` the last one of the cache, building it if needed.
    fn prepare(&mut self, topo: &[i32]) -> Result<(), PowerFlowError> {
        let cap = self.options.cached_topologies.max(1);
        if self.cache.len() > cap {
            self.cache.drain(..self.cache.len() - cap);
        }
        if let Some(i) = self.cache.iter().rposition(|s| s.topo == topo) {
            let s = self.cache.remove(i);
            self.cache.push(s);
            return Ok(());
        }
        let s = Structure::build(&self.net, topo)?;
        self.symbolic_analyses += 1;
        if self.cache.len() >= cap {
            self.cache.remove(0);
        }
        self.cache.push(s);
        Ok(())
    }

    /// AC power flow.
    pub fn ac(&mut self, topo: &[i32], inj: &Injections) -> Result<PfResults, PowerFlowError> {
        let mut out = PfResults::default();
        self.ac_into(topo, inj, &mut out)?;
        Ok(out)
    }

    /// DC power flow.
    pub fn dc(&mut self, topo: &[i32], inj: &Injections) -> Result<PfResults, PowerFlowError> {
        let mut out = PfResults::default();
        self.dc_into(topo, inj, &mut out)?;
        Ok(out)
    }

    /// AC power flow writing into `out` (reusing its memory).
    pub fn ac_into(&mut self, topo: &[i32], inj: &Injections, out: &mut PfResults) -> Result<(), PowerFlowError> {
        inj.validate(&self.net)?;
        self.prepare(topo)?;
        self.solve_dc_angles(inj)?;
        let iterations = self.newton()?;
        self.write_results(inj, false, iterations, out);
        Ok(())
    }

    /// DC power flow writing into `out`.
    pub fn dc_into(&mut self, topo: &[i32], inj: &Injections, out: &mut PfResults) -> Result<(), PowerFlowError> {
        inj.validate(&self.net)?;
        self.prepare(topo)?;
        self.solve_dc_angles(inj)?;
        self.write_results(inj, true, 1, out);
        Ok(())
    }

    /// Fills `self.v` with |V| = set-point on PV / slack buses, 1 elsewhere, and the DC angles.
    fn solve_dc_angles(&mut self, inj: &Injections) -> Result<(), PowerFlowError> {
        let net = self.net.clone();
        let s = self.cache.last_mut().expect("prepared");
        let nb = s.nb;
        // complex injections per bus, pu
        self.sbus.clear();
        self.sbus.resize(nb, Complex64::new(0.0, 0.0));
        for (g, bus) in s.gen_bus.iter().enumerate() {
            if let Some(b) = *bus {
                self.sbus[b].re += inj.gen_p[g] / net.sn_mva;
            }
        }
        for (l, bus) in s.load_bus.iter().enumerate() {
            if let Some(b) = *bus {
                self.sbus[b] -= Complex64::new(inj.load_p[l], inj.load_q[l]) / net.sn_mva;
            }
        }
        // voltage magnitudes: the last connected generator of a bus sets it (LightSim2Grid's order)
        self.v.clear();
        self.v.resize(nb, Complex64::new(1.0, 0.0));
        for (g, bus) in s.gen_bus.iter().enumerate() {
            if let Some(b) = *bus {
                self.v[b] = Complex64::new(inj.gen_v_pu[g], 0.0);
            }
        }
        // DC angles: B' θ = P - P_shift - P_shunt, slack angle 0
        self.rhs.clear();
        self.rhs.resize(s.pvpq.len(), 0.0);
        for b in 0..nb {
            let r = s.nonslack_pos[b];
            if r != usize::MAX {
                self.rhs[r] = self.sbus[b].re - s.p_dc_fixed[b];
            }
        }
        s.dc_lu.solve_in_place(&mut self.rhs).map_err(|e| PowerFlowError::Singular(format!("DC matrix: {e}")))?;
        for b in 0..nb {
            let r = s.nonslack_pos[b];
            let va = if r == usize::MAX { 0.0 } else { self.rhs[r] };
            self.v[b] = Complex64::from_polar(self.v[b].re, va);
        }
        Ok(())
    }

    /// Newton–Raphson from `self.v`; returns the number of iterations.
    fn newton(&mut self) -> Result<usize, PowerFlowError> {
        let opts = self.options;
        let s = self.cache.last_mut().expect("prepared");
        let n_pvpq = s.pvpq.len();
        let n = n_pvpq + s.pq.len();
        let mut vm: Vec<f64> = self.v.iter().map(|v| magnitude(*v)).collect();
        let mut va: Vec<f64> = self.v.iter().map(|v| v.arg()).collect();
        let mut f = std::mem::take(&mut self.rhs);
        f.resize(n, 0.0);
        let mut norm = s.mismatch(&self.v, &self.sbus, &mut f);
        let mut iter = 0;
        while !(norm < opts.tol) && iter < opts.max_iter {
            iter += 1;
            s.fill_jacobian(&self.v);
            if s.jac_lu.factorize(&s.jac).is_err() || s.jac_lu.solve_in_place(&mut f).is_err() {
                self.rhs = f;
                return Err(PowerFlowError::Diverged { iterations: iter, mismatch: norm });
            }
            for (k, &b) in s.pvpq.iter().enumerate() {
                va[b] -= f[k];
            }
            for (k, &b) in s.pq.iter().enumerate() {
                vm[b] -= f[n_pvpq + k];
            }
            for b in 0..s.nb {
                self.v[b] = Complex64::from_polar(vm[b], va[b]);
            }
            norm = s.mismatch(&self.v, &self.sbus, &mut f);
            if !norm.is_finite() {
                break;
            }
        }
        self.rhs = f;
        if norm < opts.tol {
            Ok(iter)
        } else {
            Err(PowerFlowError::Diverged { iterations: iter, mismatch: norm })
        }
    }

    fn write_results(&self, inj: &Injections, dc: bool, iterations: usize, out: &mut PfResults) {
        let net = &*self.net;
        let s = self.cache.last().expect("prepared");
        let sn = net.sn_mva;
        let n_sub = net.n_sub();
        let reset = |v: &mut Vec<f64>, n: usize| {
            v.clear();
            v.resize(n, 0.0);
        };
        out.dc = dc;
        out.iterations = iterations;
        reset(&mut out.bus_vm_pu, 2 * n_sub);
        reset(&mut out.bus_va_deg, 2 * n_sub);
        // each bus's magnitude and angle once: every element on the bus reads them (hypot and
        // atan2 per element end were a fifth of a `simulate`)
        let vm_pu: Vec<f64> = self.v.iter().map(|v| magnitude(*v)).collect();
        let va: Vec<f64> = self.v.iter().map(|v| v.arg().to_degrees()).collect();
        for (b, &g) in s.bus_global.iter().enumerate() {
            out.bus_vm_pu[g] = vm_pu[b];
            out.bus_va_deg[g] = va[b];
        }
        let vn_of = |b: usize| net.sub_vn_kv[s.bus_global[b] % n_sub];
        let vm_kv = |b: usize| vm_pu[b] * vn_of(b);
        let va_deg = |b: usize| va[b];

        // bus power balance: what the generators of each bus must produce
        let mut s_calc = vec![Complex64::new(0.0, 0.0); s.nb];
        if dc {
            for b in 0..s.nb {
                // P of a bus in DC: B θ + fixed injections; only the slack bus needs it
                if b == s.slack {
                    s_calc[b] = Complex64::new(s.dc_bus_injection(b, &self.v), 0.0);
                }
            }
        } else {
            s.power_injections(&self.v, &mut s_calc);
        }
        let mut bus_p = vec![0.0; s.nb];
        let mut bus_q = vec![0.0; s.nb];
        for b in 0..s.nb {
            bus_p[b] = s_calc[b].re * sn;
            bus_q[b] = s_calc[b].im * sn;
        }
        for (l, bus) in s.load_bus.iter().enumerate() {
            if let Some(b) = *bus {
                bus_p[b] += inj.load_p[l];
                bus_q[b] += inj.load_q[l];
            }
        }
        if dc {
            for (i, bus) in s.shunt_bus.iter().enumerate() {
                if let Some(b) = *bus {
                    bus_p[b] += net.shunts[i].p_mw;
                }
            }
        }

        // generators
        let ng = net.n_gen();
        for v in [&mut out.gen_p, &mut out.gen_q, &mut out.gen_v, &mut out.gen_theta] {
            reset(v, ng);
        }
        for (g, bus) in s.gen_bus.iter().enumerate() {
            if let Some(b) = *bus {
                out.gen_p[g] = inj.gen_p[g];
                out.gen_v[g] = vm_kv(b);
                out.gen_theta[g] = va_deg(b);
            }
        }
        // the slack generator takes what its bus still lacks
        if let Some(b) = s.gen_bus[net.slack_gen] {
            let others: f64 = s.gens_at_bus[b].iter().filter(|&&g| g != net.slack_gen).map(|&g| inj.gen_p[g]).sum();
            out.gen_p[net.slack_gen] = bus_p[b] - others;
        }
        // reactive power of a bus shared in proportion to the reactive ranges
        if !dc {
            for (b, gens) in s.gens_at_bus.iter().enumerate() {
                if gens.is_empty() {
                    continue;
                }
                let spans: Vec<f64> = gens.iter().map(|&g| reactive_span(&net.gens[g])).collect();
                let shares = q_shares(&spans);
                for (k, &g) in gens.iter().enumerate() {
                    out.gen_q[g] = bus_q[b] * shares[k];
                }
            }
        }

        // loads
        let nl = net.n_load();
        for v in [&mut out.load_p, &mut out.load_q, &mut out.load_v, &mut out.load_theta] {
            reset(v, nl);
        }
        for (l, bus) in s.load_bus.iter().enumerate() {
            if let Some(b) = *bus {
                out.load_p[l] = inj.load_p[l];
                // no reactive power in DC, as LightSim2Grid reports it
                out.load_q[l] = if dc { 0.0 } else { inj.load_q[l] };
                out.load_v[l] = vm_kv(b);
                out.load_theta[l] = va_deg(b);
            }
        }

        // shunts
        let nsh = net.shunts.len();
        for v in [&mut out.shunt_p, &mut out.shunt_q, &mut out.shunt_v] {
            reset(v, nsh);
        }
        for (i, bus) in s.shunt_bus.iter().enumerate() {
            if let Some(b) = *bus {
                let vm = vm_pu[b];
                out.shunt_p[i] = net.shunts[i].p_mw * vm * vm;
                out.shunt_q[i] = if dc { 0.0 } else { net.shunts[i].q_mvar * vm * vm };
                out.shunt_v[i] = vm_kv(b);
            }
        }

        // lines
        let nline = net.n_line();
        for v in [
            &mut out.p_or,
            &mut out.q_or,
            &mut out.v_or,
            &mut out.a_or,
            &mut out.theta_or,
            &mut out.p_ex,
            &mut out.q_ex,
            &mut out.v_ex,
            &mut out.a_ex,
            &mut out.theta_ex,
        ] {
            reset(v, nline);
        }
        let sqrt3 = 3f64.sqrt();
        for (l, ends) in s.line_ends.iter().enumerate() {
            let Some((f, t)) = *ends else { continue };
            let adm = &net.lines[l].adm;
            let (vf, vt) = (self.v[f], self.v[t]);
            let (sf, st) = if dc {
                let (af, at) = (vf.arg(), vt.arg());
                let shift = -adm.bff * adm.shift_rad;
                let pf = adm.bff * af + adm.bft * at + shift;
                let pt = adm.btf * af + adm.btt * at - shift;
                (Complex64::new(pf, 0.0), Complex64::new(pt, 0.0))
            } else {
                let i_f = adm.yff * vf + adm.yft * vt;
                let i_t = adm.ytf * vf + adm.ytt * vt;
                (vf * i_f.conj(), vt * i_t.conj())
            };
            let (kv_f, kv_t) = (vm_kv(f), vm_kv(t));
            out.p_or[l] = sf.re * sn;
            out.q_or[l] = sf.im * sn;
            out.v_or[l] = kv_f;
            out.a_or[l] = if kv_f > 0.0 { 1000.0 * magnitude(sf) * sn / (sqrt3 * kv_f) } else { 0.0 };
            out.theta_or[l] = va_deg(f);
            out.p_ex[l] = st.re * sn;
            out.q_ex[l] = st.im * sn;
            out.v_ex[l] = kv_t;
            out.a_ex[l] = if kv_t > 0.0 { 1000.0 * magnitude(st) * sn / (sqrt3 * kv_t) } else { 0.0 };
            out.theta_ex[l] = va_deg(t);
        }
    }
}

/// Reactive range of a generator, infinite when grid.json gives no limit.
fn reactive_span(g: &crate::network::Generator) -> f64 {
    let span = g.max_q_mvar - g.min_q_mvar;
    if span.is_nan() {
        f64::INFINITY
    } else {
        span
    }
}

/// Share of a bus' reactive power per generator: proportional to the reactive ranges; the
/// generators with an infinite range split it evenly if there are any; evenly as well when
/// every range is zero.
fn q_shares(spans: &[f64]) -> Vec<f64> {
    let n = spans.len();
    let n_inf = spans.iter().filter(|s| s.is_infinite()).count();
    if n_inf > 0 {
        return spans.iter().map(|s| if s.is_infinite() { 1.0 / n_inf as f64 } else { 0.0 }).collect();
    }
    let total: f64 = spans.iter().map(|s| s.max(0.0)).sum();
    if total > 0.0 {
        spans.iter().map(|s| s.max(0.0) / total).collect()
    } else {
        vec![1.0 / n as f64; n]
    }
}

/// |z| as sqrt(re² + im²): `Complex::norm` is `hypot`, which guards against overflow that
/// per-unit voltages and flows never reach, at several times the cost.
#[inline]
pub(crate) fn magnitude(z: Complex64) -> f64 {
    z.norm_sqr().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn magnitude_is_the_complex_norm() {
        for (re, im) in [(1.02, -0.3), (0.0, 0.0), (-3.5e3, 2e-4), (1e-9, 1.0), (0.97, 0.0)] {
            let z = Complex64::new(re, im);
            let (a, b) = (magnitude(z), z.norm());
            assert!((a - b).abs() <= 2.0 * f64::EPSILON * b, "{z}: {a} vs {b}");
        }
    }

    #[test]
    fn q_shares_follow_ranges() {
        assert_eq!(q_shares(&[10.0, 30.0]), vec![0.25, 0.75]);
        assert_eq!(q_shares(&[f64::INFINITY, 5.0]), vec![1.0, 0.0]);
        assert_eq!(q_shares(&[0.0, 0.0]), vec![0.5, 0.5]);
        assert_eq!(q_shares(&[7.0]), vec![1.0]);
    }
}
