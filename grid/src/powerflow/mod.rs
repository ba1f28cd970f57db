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

/// Whether topology `topo` leaves one grid that the slack bus reaches, every load and
/// generator on it (the check a power flow makes before it solves anything): a topology
/// that islands an element is refused without a power flow.
pub fn check_connectivity(net: &Network, topo: &[i32]) -> Result<(), PowerFlowError> {
    structure::connectivity(net, topo)
}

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

/// The electrical state of every element, in Grid2Op's units: MW, MVAr, kV, A, degrees; a
/// disconnected element reports zeros. What a power flow gives and an observation carries
/// (flattened into both: the same field names as Grid2Op's).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ElementFlows {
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
}

impl ElementFlows {
    /// Every value 0 (the state before a first power flow).
    pub fn zeros(net: &Network) -> ElementFlows {
        let (ng, nl, nline, nsh) = (net.n_gen(), net.n_load(), net.n_line(), net.shunts.len());
        let z = |n: usize| vec![0.0; n];
        ElementFlows {
            gen_p: z(ng),
            gen_q: z(ng),
            gen_v: z(ng),
            gen_theta: z(ng),
            load_p: z(nl),
            load_q: z(nl),
            load_v: z(nl),
            load_theta: z(nl),
            p_or: z(nline),
            q_or: z(nline),
            v_or: z(nline),
            a_or: z(nline),
            theta_or: z(nline),
            p_ex: z(nline),
            q_ex: z(nline),
            v_ex: z(nline),
            a_ex: z(nline),
            theta_ex: z(nline),
            shunt_p: z(nsh),
            shunt_q: z(nsh),
            shunt_v: z(nsh),
        }
    }

    /// `a_or / thermal_limit`, as Grid2Op's `rho`.
    pub fn rho(&self, thermal_limit_a: &[f64]) -> Vec<f64> {
        self.a_or.iter().zip(thermal_limit_a).map(|(a, t)| a / t).collect()
    }
}

/// What a power flow gives: the elements' state, and the buses'.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct PfResults {
    #[serde(flatten)]
    pub flows: ElementFlows,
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
        self.flows.rho(thermal_limit_a)
    }

    /// Total losses, MW: generation minus consumption (shunts included).
    pub fn losses_mw(&self) -> f64 {
        self.flows.gen_p.iter().sum::<f64>() - self.flows.load_p.iter().sum::<f64>() - self.flows.shunt_p.iter().sum::<f64>()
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
    /// Start Newton from the last AC solution when it was on the same topology, instead of
    /// from the DC angles (LightSimBackend's start), falling back to the DC start if that
    /// fails: fewer iterations, and the result depends on the solve before (to rounding).
    pub warm_start: bool,
}

impl Default for PfOptions {
    fn default() -> Self {
        PfOptions { tol: 1e-8, max_iter: 10, cached_topologies: 32, warm_start: false }
    }
}

/// A power-flow solver bound to one network. Keep one per episode (or per thread): it caches
/// everything that only depends on the topology.
pub struct PowerFlow {
    net: Arc<Network>,
    pub options: PfOptions,
    /// Structures of recently seen topologies, most recent last.
    cache: Vec<Structure>,
    /// Working memory: bus voltages, as complex numbers and in polar form.
    v: Vec<Complex64>,
    vm: Vec<f64>,
    va: Vec<f64>,
    sbus: Vec<Complex64>,
    rhs: Vec<f64>,
    symbolic_analyses: usize,
    /// The last converged AC solve (for warm starts).
    last_solution: Option<Solution>,
}

/// A converged AC solve: its topology, the active power injected at each bus, the
/// magnitudes and angles it found.
#[derive(Debug, Clone, Default)]
struct Solution {
    topo: Vec<i32>,
    p: Vec<f64>,
    vm: Vec<f64>,
    va: Vec<f64>,
}

impl PowerFlow {
    pub fn new(net: Arc<Network>) -> PowerFlow {
        PowerFlow {
            net,
            options: PfOptions::default(),
            cache: Vec::new(),
            v: Vec::new(),
            vm: Vec::new(),
            va: Vec::new(),
            sbus: Vec::new(),
            rhs: Vec::new(),
            symbolic_analyses: 0,
            last_solution: None,
        }
    }

    pub fn network(&self) -> &Arc<Network> {
        &self.net
    }

    /// How many symbolic analyses (structure builds with their fill-reducing order) ran so
    /// far: one per topology not in the cache.
    pub fn symbolic_analyses(&self) -> usize {
        self.symbolic_analyses
    }

    /// Forget every cached structure and the last solution.
    pub fn clear_cache(&mut self) {
        self.cache.clear();
        self.last_solution = None;
    }

    /// Start the next warm-started solve where `other`'s would (a copy of an episode then
    /// computes what the original computes).
    pub fn continue_from(&mut self, other: &PowerFlow) {
        self.last_solution.clone_from(&other.last_solution);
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
        self.bus_injections(inj);
        let warm = self.options.warm_start && self.warm_voltages(topo, inj);
        let iterations = match warm.then(|| self.newton()) {
            Some(Ok(iterations)) => iterations,
            _ => {
                self.dc_start(inj)?;
                self.newton()?
            }
        };
        if self.options.warm_start {
            let last = self.last_solution.get_or_insert_with(Default::default);
            last.topo.clear();
            last.topo.extend_from_slice(topo);
            last.p.clear();
            last.p.extend(self.sbus.iter().map(|s| s.re));
            last.vm.clone_from(&self.vm);
            last.va.clone_from(&self.va);
        }
        self.write_results(inj, false, iterations, out);
        Ok(())
    }

    /// DC power flow writing into `out`.
    pub fn dc_into(&mut self, topo: &[i32], inj: &Injections, out: &mut PfResults) -> Result<(), PowerFlowError> {
        inj.validate(&self.net)?;
        self.prepare(topo)?;
        self.bus_injections(inj);
        self.dc_start(inj)?;
        self.write_results(inj, true, 1, out);
        Ok(())
    }

    /// The complex power injected at each bus, pu, into `self.sbus`.
    fn bus_injections(&mut self, inj: &Injections) {
        let net = &self.net;
        let s = self.cache.last().expect("prepared");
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
    }

    /// Loads the last solution into the voltages if it was on `topo` (false otherwise), with
    /// the generators' buses at this solve's set-points (Newton does not move those), and
    /// the angles moved by the DC model's response to the change of active injections.
    fn warm_voltages(&mut self, topo: &[i32], inj: &Injections) -> bool {
        let Some(last) = &self.last_solution else { return false };
        if last.topo != topo {
            return false;
        }
        self.vm.clone_from(&last.vm);
        self.va.clone_from(&last.va);
        let s = self.cache.last_mut().expect("prepared");
        set_generator_magnitudes(&mut self.vm, &s.gen_bus, inj);
        // Δθ = B'⁻¹ ΔP: most of the angles' change from one state to the next
        reset(&mut self.rhs, s.pvpq.len());
        for (k, &b) in s.pvpq.iter().enumerate() {
            self.rhs[k] = self.sbus[b].re - last.p[b];
        }
        if s.dc_lu.solve_in_place(&mut self.rhs).is_ok() {
            for (k, &b) in s.pvpq.iter().enumerate() {
                self.va[b] += self.rhs[k];
            }
        }
        set_voltages(&mut self.v, &self.vm, &self.va);
        true
    }

    /// Fills the voltages with |V| = set-point on PV / slack buses, 1 elsewhere, and the DC
    /// angles (`self.sbus` must hold the injections).
    fn dc_start(&mut self, inj: &Injections) -> Result<(), PowerFlowError> {
        let s = self.cache.last_mut().expect("prepared");
        let nb = s.nb;
        reset(&mut self.vm, nb);
        self.vm.fill(1.0);
        set_generator_magnitudes(&mut self.vm, &s.gen_bus, inj);
        // DC angles: B' θ = P - P_shift - P_shunt, slack angle 0
        reset(&mut self.rhs, s.pvpq.len());
        for b in 0..nb {
            let r = s.nonslack_pos[b];
            if r != usize::MAX {
                self.rhs[r] = self.sbus[b].re - s.p_dc_fixed[b];
            }
        }
        s.dc_lu.solve_in_place(&mut self.rhs).map_err(|e| PowerFlowError::Singular(format!("DC matrix: {e}")))?;
        reset(&mut self.va, nb);
        for b in 0..nb {
            let r = s.nonslack_pos[b];
            if r != usize::MAX {
                self.va[b] = self.rhs[r];
            }
        }
        set_voltages(&mut self.v, &self.vm, &self.va);
        Ok(())
    }

    /// Newton–Raphson from `self.v` (and its polar form `self.vm`, `self.va`); returns the
    /// number of iterations.
    fn newton(&mut self) -> Result<usize, PowerFlowError> {
        let opts = self.options;
        let s = self.cache.last_mut().expect("prepared");
        let n_pvpq = s.pvpq.len();
        let n = n_pvpq + s.pq.len();
        let (vm, va) = (&mut self.vm, &mut self.va);
        let mut f = std::mem::take(&mut self.rhs);
        f.resize(n, 0.0);
        let mut norm = s.mismatch(&self.v, &self.sbus, &mut f);
        let mut iter = 0;
        while !(norm < opts.tol) && iter < opts.max_iter {
            iter += 1;
            s.fill_jacobian(&self.v, vm);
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
            set_voltages(&mut self.v, vm, va);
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

    /// Every element's results, in Grid2Op's units, from the solved voltages `self.v`.
    fn write_results(&self, inj: &Injections, dc: bool, iterations: usize, out: &mut PfResults) {
        let s = self.cache.last().expect("prepared");
        out.dc = dc;
        out.iterations = iterations;
        let buses = SolvedBuses::new(&self.net, s, &self.v, &self.vm, &self.va, dc);
        buses.write_buses(out);
        let (bus_p, bus_q) = buses.power_balance(inj);
        buses.write_gens(inj, &bus_p, &bus_q, out);
        buses.write_loads(inj, out);
        buses.write_shunts(out);
        buses.write_lines(out);
    }
}

/// The magnitude of every bus with a generator: its set-point, the last connected generator
/// of a bus setting it (LightSim2Grid's order).
fn set_generator_magnitudes(vm: &mut [f64], gen_bus: &[Option<usize>], inj: &Injections) {
    for (g, bus) in gen_bus.iter().enumerate() {
        if let Some(b) = *bus {
            vm[b] = inj.gen_v_pu[g];
        }
    }
}

/// The complex voltages of the magnitudes `vm` and angles `va`, into `v` (its memory kept).
fn set_voltages(v: &mut Vec<Complex64>, vm: &[f64], va: &[f64]) {
    v.clear();
    v.extend(vm.iter().zip(va).map(|(&m, &a)| Complex64::from_polar(m, a)));
}

/// `v` emptied and refilled with `n` zeros, keeping its memory.
#[inline]
fn reset(v: &mut Vec<f64>, n: usize) {
    v.clear();
    v.resize(n, 0.0);
}

/// A solved power flow as every element's results read it: the voltage of each solver bus,
/// its magnitude (pu) and angle (degrees) once (hypot and atan2 per element end were a
/// fifth of a `simulate`).
struct SolvedBuses<'a> {
    net: &'a Network,
    s: &'a Structure,
    v: &'a [Complex64],
    vm_pu: Vec<f64>,
    va_deg: Vec<f64>,
    n_sub: usize,
    dc: bool,
}

impl<'a> SolvedBuses<'a> {
    /// From the voltages `v` and the polar form the solver updated them from, `vm` and `va`
    /// (read from `v` itself where they are not its magnitude and principal angle).
    fn new(net: &'a Network, s: &'a Structure, v: &'a [Complex64], vm: &[f64], va: &[f64], dc: bool) -> SolvedBuses<'a> {
        let (mut vm_pu, mut va_deg) = (Vec::with_capacity(v.len()), Vec::with_capacity(v.len()));
        for ((&z, &m), &a) in v.iter().zip(vm).zip(va) {
            let principal = m > 0.0 && a > -std::f64::consts::PI && a <= std::f64::consts::PI;
            let (m, a) = if principal { (m, a) } else { (magnitude(z), z.arg()) };
            vm_pu.push(m);
            va_deg.push(a.to_degrees());
        }
        SolvedBuses { net, s, v, vm_pu, va_deg, n_sub: net.n_sub(), dc }
    }

    /// Voltage magnitude of solver bus `b`, kV.
    #[inline]
    fn vm_kv(&self, b: usize) -> f64 {
        self.vm_pu[b] * self.net.sub_vn_kv[self.s.bus_global[b] % self.n_sub]
    }

    /// Magnitude and angle of every global bus, 0 for those with nothing on them.
    fn write_buses(&self, out: &mut PfResults) {
        reset(&mut out.bus_vm_pu, 2 * self.n_sub);
        reset(&mut out.bus_va_deg, 2 * self.n_sub);
        for (b, &g) in self.s.bus_global.iter().enumerate() {
            out.bus_vm_pu[g] = self.vm_pu[b];
            out.bus_va_deg[g] = self.va_deg[b];
        }
    }

    /// What the generators of each bus must produce, MW and MVAr: the power leaving the bus
    /// plus its loads (and, in DC, its shunts).
    fn power_balance(&self, inj: &Injections) -> (Vec<f64>, Vec<f64>) {
        let (net, s, sn) = (self.net, self.s, self.net.sn_mva);
        let mut bus_p = vec![0.0; s.nb];
        let mut bus_q = vec![0.0; s.nb];
        if self.dc {
            // P of a bus in DC: B θ + fixed injections; only the slack bus needs it
            bus_p[s.slack] = s.dc_bus_injection(s.slack, self.v) * sn;
        } else {
            for b in 0..s.nb {
                let injected = s.power_injection(b, self.v);
                bus_p[b] = injected.re * sn;
                bus_q[b] = injected.im * sn;
            }
        }
        for (l, bus) in s.load_bus.iter().enumerate() {
            if let Some(b) = *bus {
                bus_p[b] += inj.load_p[l];
                bus_q[b] += inj.load_q[l];
            }
        }
        if self.dc {
            for (i, bus) in s.shunt_bus.iter().enumerate() {
                if let Some(b) = *bus {
                    bus_p[b] += net.shunts[i].p_mw;
                }
            }
        }
        (bus_p, bus_q)
    }

    /// Generators: their set-points, the slack generator what its bus still lacks, and (AC)
    /// each bus' reactive power shared in proportion to the reactive ranges.
    fn write_gens(&self, inj: &Injections, bus_p: &[f64], bus_q: &[f64], out: &mut PfResults) {
        let (net, s) = (self.net, self.s);
        let ng = net.n_gen();
        for v in [&mut out.flows.gen_p, &mut out.flows.gen_q, &mut out.flows.gen_v, &mut out.flows.gen_theta] {
            reset(v, ng);
        }
        for (g, bus) in s.gen_bus.iter().enumerate() {
            if let Some(b) = *bus {
                out.flows.gen_p[g] = inj.gen_p[g];
                out.flows.gen_v[g] = self.vm_kv(b);
                out.flows.gen_theta[g] = self.va_deg[b];
            }
        }
        if let Some(b) = s.gen_bus[net.slack_gen] {
            let others: f64 = s.gens_at_bus[b].iter().filter(|&&g| g != net.slack_gen).map(|&g| inj.gen_p[g]).sum();
            out.flows.gen_p[net.slack_gen] = bus_p[b] - others;
        }
        if !self.dc {
            for (g, bus) in s.gen_bus.iter().enumerate() {
                if let Some(b) = *bus {
                    out.flows.gen_q[g] = bus_q[b] * s.gen_q_share[g];
                }
            }
        }
    }

    /// Loads: their set-points, and their bus' voltage.
    fn write_loads(&self, inj: &Injections, out: &mut PfResults) {
        let nl = self.net.n_load();
        for v in [&mut out.flows.load_p, &mut out.flows.load_q, &mut out.flows.load_v, &mut out.flows.load_theta] {
            reset(v, nl);
        }
        for (l, bus) in self.s.load_bus.iter().enumerate() {
            if let Some(b) = *bus {
                out.flows.load_p[l] = inj.load_p[l];
                // no reactive power in DC, as LightSim2Grid reports it
                out.flows.load_q[l] = if self.dc { 0.0 } else { inj.load_q[l] };
                out.flows.load_v[l] = self.vm_kv(b);
                out.flows.load_theta[l] = self.va_deg[b];
            }
        }
    }

    /// Shunts: their rated power scaled by |V|².
    fn write_shunts(&self, out: &mut PfResults) {
        let net = self.net;
        let nsh = net.shunts.len();
        for v in [&mut out.flows.shunt_p, &mut out.flows.shunt_q, &mut out.flows.shunt_v] {
            reset(v, nsh);
        }
        for (i, bus) in self.s.shunt_bus.iter().enumerate() {
            if let Some(b) = *bus {
                let vm = self.vm_pu[b];
                out.flows.shunt_p[i] = net.shunts[i].p_mw * vm * vm;
                out.flows.shunt_q[i] = if self.dc { 0.0 } else { net.shunts[i].q_mvar * vm * vm };
                out.flows.shunt_v[i] = self.vm_kv(b);
            }
        }
    }

    /// Lines and transformers: the power entering each end, its current and voltage.
    fn write_lines(&self, out: &mut PfResults) {
        let sn = self.net.sn_mva;
        let nline = self.net.n_line();
        for v in [
            &mut out.flows.p_or,
            &mut out.flows.q_or,
            &mut out.flows.v_or,
            &mut out.flows.a_or,
            &mut out.flows.theta_or,
            &mut out.flows.p_ex,
            &mut out.flows.q_ex,
            &mut out.flows.v_ex,
            &mut out.flows.a_ex,
            &mut out.flows.theta_ex,
        ] {
            reset(v, nline);
        }
        for (l, ends) in self.s.line_ends.iter().enumerate() {
            let Some((f, t)) = *ends else { continue };
            let (sf, st) = self.branch_flows(&self.net.lines[l].adm, f, t);
            let (kv_f, kv_t) = (self.vm_kv(f), self.vm_kv(t));
            out.flows.p_or[l] = sf.re * sn;
            out.flows.q_or[l] = sf.im * sn;
            out.flows.v_or[l] = kv_f;
            out.flows.a_or[l] = amps(sf, kv_f, sn);
            out.flows.theta_or[l] = self.va_deg[f];
            out.flows.p_ex[l] = st.re * sn;
            out.flows.q_ex[l] = st.im * sn;
            out.flows.v_ex[l] = kv_t;
            out.flows.a_ex[l] = amps(st, kv_t, sn);
            out.flows.theta_ex[l] = self.va_deg[t];
        }
    }

    /// Complex power entering a branch at its origin `f` and extremity `t`, pu (DC: active
    /// power from the angles and the phase shift).
    #[inline]
    fn branch_flows(&self, adm: &crate::network::BranchAdmittance, f: usize, t: usize) -> (Complex64, Complex64) {
        let (vf, vt) = (self.v[f], self.v[t]);
        if self.dc {
            let (af, at) = (vf.arg(), vt.arg());
            let shift = -adm.bff * adm.shift_rad;
            let pf = adm.bff * af + adm.bft * at + shift;
            let pt = adm.btf * af + adm.btt * at - shift;
            (Complex64::new(pf, 0.0), Complex64::new(pt, 0.0))
        } else {
            let i_f = adm.yff * vf + adm.yft * vt;
            let i_t = adm.ytf * vf + adm.ytt * vt;
            (vf * i_f.conj(), vt * i_t.conj())
        }
    }
}

/// Current of a branch end, A, from its power (pu) and voltage (kV); 0 without voltage.
#[inline]
fn amps(s: Complex64, kv: f64, sn: f64) -> f64 {
    if kv > 0.0 {
        1000.0 * magnitude(s) * sn / (3f64.sqrt() * kv)
    } else {
        0.0
    }
}

/// Each generator's share of its bus' reactive power ([`q_shares`] of the reactive ranges of
/// the bus' generators), 0 when it is disconnected.
fn gen_q_shares(net: &Network, gens_at_bus: &[Vec<usize>]) -> Vec<f64> {
    let mut share = vec![0.0; net.n_gen()];
    for gens in gens_at_bus {
        let spans: Vec<f64> = gens.iter().map(|&g| reactive_span(&net.gens[g])).collect();
        for (&g, s) in gens.iter().zip(q_shares(&spans)) {
            share[g] = s;
        }
    }
    share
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
