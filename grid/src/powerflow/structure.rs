//! Everything that depends on the topology only: which buses are energised, where each
//! element sits, the admittance matrix, the Jacobian pattern, the DC matrix and their
//! factorisations. Rebuilt when the topology vector changes, reused otherwise.

use num_complex::Complex64;

use super::sparse::{amd_order, CscMatrix, SparseLu};
use crate::error::{ElementKind, PowerFlowError};
use crate::network::Network;

const NONE: usize = usize::MAX;

pub(super) struct Structure {
    /// The topology vector this structure was built for.
    pub topo: Vec<i32>,
    /// Number of energised buses (solver buses).
    pub nb: usize,
    /// Global bus index (`sub + (busbar-1) * n_sub`) of each solver bus.
    pub bus_global: Vec<usize>,
    pub slack: usize,
    /// Non-slack buses (Newton's angle unknowns) and PQ buses (magnitude unknowns).
    pub pvpq: Vec<usize>,
    pub pq: Vec<usize>,
    pq_pos: Vec<usize>,
    /// Solver bus of each element, `None` when disconnected.
    pub gen_bus: Vec<Option<usize>>,
    pub load_bus: Vec<Option<usize>>,
    pub shunt_bus: Vec<Option<usize>>,
    pub line_ends: Vec<Option<(usize, usize)>>,
    /// Connected generators of each solver bus, in generator order.
    pub gens_at_bus: Vec<Vec<usize>>,
    /// Each generator's share of its bus' reactive power.
    pub gen_q_share: Vec<f64>,
    /// Bus admittance matrix (CSC pattern, complex values).
    y_col_ptr: Vec<usize>,
    y_row_idx: Vec<usize>,
    y_val: Vec<Complex64>,
    ibus: Vec<Complex64>,
    /// The Jacobian; its `values` have one slot past the last entry, where the derivatives
    /// that are not unknowns' (slack angle, PV magnitudes and rows) are written and ignored,
    /// so that filling it needs no branch.
    pub jac: CscMatrix,
    /// Per Ybus slot (row i, column k): the Jacobian slots of dP_i/dVa_k, dQ_i/dVa_k,
    /// dP_i/dVm_k and dQ_i/dVm_k.
    jac_dst: Vec<[u32; 4]>,
    pub jac_lu: SparseLu,
    /// Row of each solver bus in the DC matrix (the slack bus has none); also the column
    /// of its angle in the Jacobian.
    pub nonslack_pos: Vec<usize>,
    /// The DC matrix without the slack row and column, factorised once.
    pub dc_lu: SparseLu,
    /// Fixed DC injections (phase shifters, shunt conductance), pu, per solver bus.
    pub p_dc_fixed: Vec<f64>,
    /// Full DC matrix rows of the slack bus: (column, value), for its injection.
    slack_dc_row: Vec<(usize, f64)>,
}

/// Global bus (`sub + (busbar-1) * n_sub`) of every element, `None` when disconnected.
struct GlobalBuses {
    gen: Vec<Option<usize>>,
    load: Vec<Option<usize>>,
    line: Vec<Option<(usize, usize)>>,
    shunt: Vec<Option<usize>>,
}

/// The solver's numbering: energised buses in global order, and where every element and
/// every Newton unknown sits in it.
struct Numbering {
    bus_global: Vec<usize>,
    slack: usize,
    gen_bus: Vec<Option<usize>>,
    load_bus: Vec<Option<usize>>,
    shunt_bus: Vec<Option<usize>>,
    line_ends: Vec<Option<(usize, usize)>>,
    gens_at_bus: Vec<Vec<usize>>,
    pvpq: Vec<usize>,
    pq: Vec<usize>,
    nonslack_pos: Vec<usize>,
    pq_pos: Vec<usize>,
}

/// The bus admittance matrix: its pattern and values.
struct Ybus {
    pattern: CscMatrix,
    values: Vec<Complex64>,
}

/// The DC model: the matrix without the slack row and column, the fixed injections, and
/// the slack bus' full row.
struct DcModel {
    matrix: CscMatrix,
    p_fixed: Vec<f64>,
    slack_row: Vec<(usize, f64)>,
}

impl Structure {
    /// Everything the solver keeps for topology `topo`: check it, number the energised
    /// buses, then the admittance matrix, the Jacobian pattern, the DC matrix and their
    /// symbolic factorisations.
    pub fn build(net: &Network, topo: &[i32]) -> Result<Structure, PowerFlowError> {
        let (global, energised) = connected_buses(net, topo)?;
        let num = Numbering::new(net, &global, &energised);
        let ybus = Ybus::build(net, &num);
        let (jac, jac_dst) = jacobian_pattern(&ybus.pattern, &num);
        let dc = DcModel::build(net, &num);
        let (dc_lu, jac_lu) = factorise_orders(&dc.matrix, &num)?;

        let nb = num.bus_global.len();
        Ok(Structure {
            topo: topo.to_vec(),
            nb,
            bus_global: num.bus_global,
            slack: num.slack,
            pvpq: num.pvpq,
            pq: num.pq,
            pq_pos: num.pq_pos,
            gen_bus: num.gen_bus,
            load_bus: num.load_bus,
            shunt_bus: num.shunt_bus,
            line_ends: num.line_ends,
            gen_q_share: super::gen_q_shares(net, &num.gens_at_bus),
            gens_at_bus: num.gens_at_bus,
            y_col_ptr: ybus.pattern.col_ptr,
            y_row_idx: ybus.pattern.row_idx,
            y_val: ybus.values,
            ibus: vec![Complex64::new(0.0, 0.0); nb],
            jac,
            jac_dst,
            jac_lu,
            nonslack_pos: num.nonslack_pos,
            dc_lu,
            p_dc_fixed: dc.p_fixed,
            slack_dc_row: dc.slack_row,
        })
    }

    /// Ibus = Ybus V into `self.ibus`.
    fn compute_ibus(&mut self, v: &[Complex64]) {
        self.ibus.iter_mut().for_each(|x| *x = Complex64::new(0.0, 0.0));
        for k in 0..self.nb {
            let vk = v[k];
            for p in self.y_col_ptr[k]..self.y_col_ptr[k + 1] {
                self.ibus[self.y_row_idx[p]] += self.y_val[p] * vk;
            }
        }
    }

    /// S_b = V_b conj((Ybus V)_b), pu, for voltages `v` whose Ybus V the last `mismatch`
    /// computed.
    pub fn power_injection(&self, b: usize, v: &[Complex64]) -> Complex64 {
        v[b] * self.ibus[b].conj()
    }

    /// Active power leaving bus `b` in the DC model, pu.
    pub fn dc_bus_injection(&self, b: usize, v: &[Complex64]) -> f64 {
        debug_assert_eq!(b, self.slack);
        self.slack_dc_row.iter().map(|&(c, val)| val * v[c].arg()).sum::<f64>() + self.p_dc_fixed[b]
    }

    /// Newton's mismatch F = [ΔP(pvpq), ΔQ(pq)] into `f`; returns its largest magnitude.
    pub fn mismatch(&mut self, v: &[Complex64], sbus: &[Complex64], f: &mut [f64]) -> f64 {
        self.compute_ibus(v);
        let n_pvpq = self.pvpq.len();
        let mut norm = 0.0f64;
        for (k, &b) in self.pvpq.iter().enumerate() {
            let mis = v[b] * self.ibus[b].conj() - sbus[b];
            f[k] = mis.re;
            norm = norm.max(mis.re.abs());
            if self.pq_pos[b] != NONE {
                let r = n_pvpq + self.pq_pos[b];
                f[r] = mis.im;
                norm = norm.max(mis.im.abs());
            }
        }
        if norm.is_nan() {
            f64::INFINITY
        } else {
            norm
        }
    }

    /// Jacobian values at `v`, whose magnitudes are `vm` (Ibus must be the one of `v`:
    /// `mismatch` computes it), in one pass over the Ybus entries.
    pub fn fill_jacobian(&mut self, v: &[Complex64], vm: &[f64]) {
        let vals = &mut self.jac.values;
        for k in 0..self.nb {
            let (vk, vm_k) = (v[k], vm[k]);
            let vnorm_k = vk / vm_k;
            for p in self.y_col_ptr[k]..self.y_col_ptr[k + 1] {
                let i = self.y_row_idx[p];
                // dS_i/dVm_k = V_i conj(Y_ik V_k/|V_k|); dS_i/dVa_k = -j |V_k| dS_i/dVm_k
                let mut dvm = v[i] * (self.y_val[p] * vnorm_k).conj();
                let mut dva = Complex64::new(vm_k * dvm.im, -vm_k * dvm.re);
                if i == k {
                    let ib = self.ibus[k].conj();
                    dvm += ib * vnorm_k;
                    dva += Complex64::i() * vk * ib;
                }
                let [p_va, q_va, p_vm, q_vm] = self.jac_dst[p];
                vals[p_va as usize] = dva.re;
                vals[q_va as usize] = dva.im;
                vals[p_vm as usize] = dvm.re;
                vals[q_vm as usize] = dvm.im;
            }
        }
    }
}

/// Whether `topo` gives a power flow a grid to solve, before any number is computed: every
/// load and generator on a bus, the slack bus reaching every energised bus.
pub(super) fn connectivity(net: &Network, topo: &[i32]) -> Result<(), PowerFlowError> {
    connected_buses(net, topo).map(|_| ())
}

/// [`connectivity`], with where each element is and which buses are energised.
fn connected_buses(net: &Network, topo: &[i32]) -> Result<(GlobalBuses, Vec<bool>), PowerFlowError> {
    check_topology(net, topo)?;
    let global = GlobalBuses::of(net, topo);
    global.check_connected(net)?;
    let energised = energised_and_connected(net, &global)?;
    Ok((global, energised))
}

/// The topology vector must have one entry per element, each 1, 2 or -1.
fn check_topology(net: &Network, topo: &[i32]) -> Result<(), PowerFlowError> {
    let lay = &net.layout;
    if topo.len() != lay.dim_topo {
        return Err(PowerFlowError::InvalidInput(format!("topology vector has {} entries, the grid {}", topo.len(), lay.dim_topo)));
    }
    if let Some(p) = topo.iter().position(|&b| !matches!(b, -1 | 1 | 2)) {
        return Err(PowerFlowError::InvalidInput(format!("topo_vect[{p}] = {} (expected 1, 2 or -1)", topo[p])));
    }
    Ok(())
}

impl GlobalBuses {
    /// Where `topo` puts each element.
    fn of(net: &Network, topo: &[i32]) -> GlobalBuses {
        let lay = &net.layout;
        let n_sub = net.n_sub();
        let global = |sub: usize, busbar: i32| -> Option<usize> { (busbar > 0).then(|| sub + (busbar as usize - 1) * n_sub) };
        let gen = (0..net.n_gen()).map(|g| global(lay.gen_to_subid[g], topo[lay.gen_pos_topo_vect[g]])).collect();
        let load = (0..net.n_load()).map(|l| global(lay.load_to_subid[l], topo[lay.load_pos_topo_vect[l]])).collect();
        let line = (0..net.n_line())
            .map(|l| {
                let or = global(lay.line_or_to_subid[l], topo[lay.line_or_pos_topo_vect[l]]);
                let ex = global(lay.line_ex_to_subid[l], topo[lay.line_ex_pos_topo_vect[l]]);
                or.zip(ex)
            })
            .collect();
        let shunt = net.shunts.iter().map(|s| s.in_service.then_some(s.sub)).collect();
        GlobalBuses { gen, load, line, shunt }
    }

    /// Every load and generator must be on a bus (the slack generator is named first).
    fn check_connected(&self, net: &Network) -> Result<(), PowerFlowError> {
        if let Some(l) = self.load.iter().position(Option::is_none) {
            return Err(PowerFlowError::ElementDisconnected { kind: ElementKind::Load, id: l });
        }
        if self.gen[net.slack_gen].is_none() {
            return Err(PowerFlowError::SlackDisconnected);
        }
        if let Some(g) = self.gen.iter().position(Option::is_none) {
            return Err(PowerFlowError::ElementDisconnected { kind: ElementKind::Gen, id: g });
        }
        Ok(())
    }
}

/// Which global buses have something on them; refuses a grid that the slack bus does not
/// reach in one piece.
fn energised_and_connected(net: &Network, global: &GlobalBuses) -> Result<Vec<bool>, PowerFlowError> {
    let n_global = 2 * net.n_sub();
    let mut energised = vec![false; n_global];
    for b in global.gen.iter().chain(global.load.iter()).chain(global.shunt.iter()).flatten() {
        energised[*b] = true;
    }
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n_global];
    for (f, t) in global.line.iter().flatten() {
        energised[*f] = true;
        energised[*t] = true;
        adj[*f].push(*t);
        adj[*t].push(*f);
    }
    let reached = reached_from(global.gen[net.slack_gen].unwrap(), &adj);
    let cut = |b: &Option<usize>| b.is_some_and(|b| !reached[b]);
    if let Some(l) = global.load.iter().position(cut) {
        return Err(PowerFlowError::IsolatedElement { kind: ElementKind::Load, id: l });
    }
    if let Some(g) = global.gen.iter().position(cut) {
        return Err(PowerFlowError::IsolatedElement { kind: ElementKind::Gen, id: g });
    }
    let n_cut = (0..n_global).filter(|&b| energised[b] && !reached[b]).count();
    if n_cut > 0 {
        return Err(PowerFlowError::SplitGrid { n_buses: n_cut });
    }
    Ok(energised)
}

/// The buses a depth-first walk along `adj` reaches from `start`.
fn reached_from(start: usize, adj: &[Vec<usize>]) -> Vec<bool> {
    let mut reached = vec![false; adj.len()];
    let mut stack = vec![start];
    reached[start] = true;
    while let Some(b) = stack.pop() {
        for &o in &adj[b] {
            if !reached[o] {
                reached[o] = true;
                stack.push(o);
            }
        }
    }
    reached
}

impl Numbering {
    /// Solver buses are the energised buses in global order; angle unknowns are every bus
    /// but the slack, magnitude unknowns the buses without a generator.
    fn new(net: &Network, global: &GlobalBuses, energised: &[bool]) -> Numbering {
        let n_global = energised.len();
        let mut solver_of = vec![NONE; n_global];
        let mut bus_global = Vec::new();
        for b in 0..n_global {
            if energised[b] {
                solver_of[b] = bus_global.len();
                bus_global.push(b);
            }
        }
        let nb = bus_global.len();
        let map = |b: Option<usize>| b.map(|b| solver_of[b]);
        let gen_bus: Vec<Option<usize>> = global.gen.iter().map(|b| map(*b)).collect();
        let load_bus = global.load.iter().map(|b| map(*b)).collect();
        let shunt_bus = global.shunt.iter().map(|b| map(*b)).collect();
        let line_ends = global.line.iter().map(|e| e.map(|(f, t)| (solver_of[f], solver_of[t]))).collect();
        let slack = solver_of[global.gen[net.slack_gen].unwrap()];
        let mut gens_at_bus = vec![Vec::new(); nb];
        for (g, b) in gen_bus.iter().enumerate() {
            if let Some(b) = b {
                gens_at_bus[*b].push(g);
            }
        }
        let pvpq: Vec<usize> = (0..nb).filter(|&b| b != slack).collect();
        let pq: Vec<usize> = (0..nb).filter(|&b| b != slack && gens_at_bus[b].is_empty()).collect();
        // solver bus -> row of its angle unknown (every bus but the slack), also the DC row
        let nonslack_pos = positions(nb, &pvpq);
        let pq_pos = positions(nb, &pq);
        Numbering { bus_global, slack, gen_bus, load_bus, shunt_bus, line_ends, gens_at_bus, pvpq, pq, nonslack_pos, pq_pos }
    }
}

/// Position of each of `0..n` in `list`, `NONE` for those not in it.
fn positions(n: usize, list: &[usize]) -> Vec<usize> {
    let mut pos = vec![NONE; n];
    for (k, &b) in list.iter().enumerate() {
        pos[b] = k;
    }
    pos
}

impl Ybus {
    /// The lines' pi models and the shunts on the pattern of the diagonal plus each line's
    /// four entries.
    fn build(net: &Network, num: &Numbering) -> Ybus {
        let nb = num.bus_global.len();
        let mut entries: Vec<(usize, usize)> = (0..nb).map(|b| (b, b)).collect();
        for (f, t) in num.line_ends.iter().flatten() {
            entries.extend_from_slice(&[(*f, *f), (*f, *t), (*t, *f), (*t, *t)]);
        }
        let (pattern, slots) = CscMatrix::from_pattern(nb, &entries);
        let mut values = vec![Complex64::new(0.0, 0.0); pattern.nnz()];
        let diag: Vec<usize> = slots[..nb].to_vec();
        let mut k = nb;
        for (l, ends) in num.line_ends.iter().enumerate() {
            if ends.is_some() {
                let a = &net.lines[l].adm;
                values[slots[k]] += a.yff;
                values[slots[k + 1]] += a.yft;
                values[slots[k + 2]] += a.ytf;
                values[slots[k + 3]] += a.ytt;
                k += 4;
            }
        }
        for (i, b) in num.shunt_bus.iter().enumerate() {
            if let Some(b) = b {
                let sh = &net.shunts[i];
                values[diag[*b]] += Complex64::new(sh.p_mw, -sh.q_mvar) / net.sn_mva;
            }
        }
        Ybus { pattern, values }
    }
}

/// The Jacobian's pattern on the Ybus pattern (angle columns, then magnitude columns), and
/// where each Ybus slot's four derivatives go in it (the slot past its entries when the
/// Jacobian has no such entry).
fn jacobian_pattern(ypat: &CscMatrix, num: &Numbering) -> (CscMatrix, Vec<[u32; 4]>) {
    let n_pvpq = num.pvpq.len();
    let n = n_pvpq + num.pq.len();
    let p_row = |i: usize| (num.nonslack_pos[i] != NONE).then(|| num.nonslack_pos[i]);
    let q_row = |i: usize| (num.pq_pos[i] != NONE).then(|| n_pvpq + num.pq_pos[i]);
    let mut entries = Vec::new();
    // (Ybus slot, part 0..4) of each entry
    let mut sources = Vec::new();
    for k in 0..ypat.n {
        let cols = [p_row(k), q_row(k)];
        for p in ypat.col_ptr[k]..ypat.col_ptr[k + 1] {
            let i = ypat.row_idx[p];
            for (part, (row, col)) in
                [(p_row(i), cols[0]), (q_row(i), cols[0]), (p_row(i), cols[1]), (q_row(i), cols[1])].into_iter().enumerate()
            {
                if let (Some(r), Some(c)) = (row, col) {
                    entries.push((r, c));
                    sources.push((p, part));
                }
            }
        }
    }
    let (mut jac, slots) = CscMatrix::from_pattern(n, &entries);
    let unused = u32::try_from(jac.nnz()).expect("Jacobian entries fit in u32");
    jac.values.push(0.0);
    let mut dst = vec![[unused; 4]; ypat.nnz()];
    for (e, &(p, part)) in sources.iter().enumerate() {
        dst[p][part] = slots[e] as u32;
    }
    (jac, dst)
}

impl DcModel {
    /// B' without the slack bus, the phase shifters' and shunts' fixed injections, and the
    /// slack bus' row (for its injection).
    fn build(net: &Network, num: &Numbering) -> DcModel {
        let n_pvpq = num.pvpq.len();
        let (slack, nonslack_pos) = (num.slack, &num.nonslack_pos);
        let mut d_entries: Vec<(usize, usize)> = (0..n_pvpq).map(|k| (k, k)).collect();
        let mut d_vals: Vec<f64> = vec![0.0; n_pvpq];
        let mut p_fixed = vec![0.0; num.bus_global.len()];
        let mut slack_row = Vec::new();
        for (l, ends) in num.line_ends.iter().enumerate() {
            let Some((f, t)) = *ends else { continue };
            let a = &net.lines[l].adm;
            for (r, c, v) in [(f, f, a.bff), (f, t, a.bft), (t, f, a.btf), (t, t, a.btt)] {
                if r == slack {
                    slack_row.push((c, v));
                }
                if nonslack_pos[r] != NONE && nonslack_pos[c] != NONE {
                    d_entries.push((nonslack_pos[r], nonslack_pos[c]));
                    d_vals.push(v);
                }
            }
            // phase shifter: P_f = b (θf - θt - shift)  =>  fixed injection b*shift at t, -b*shift at f
            let p_shift = -a.bff * a.shift_rad;
            p_fixed[f] += p_shift;
            p_fixed[t] -= p_shift;
        }
        for (i, b) in num.shunt_bus.iter().enumerate() {
            if let Some(b) = b {
                p_fixed[*b] += net.shunts[i].p_mw / net.sn_mva;
            }
        }
        let (mut matrix, dslots) = CscMatrix::from_pattern(n_pvpq, &d_entries);
        for (e, v) in d_vals.iter().enumerate() {
            matrix.values[dslots[e]] += v;
        }
        DcModel { matrix, p_fixed, slack_row }
    }
}

/// The symbolic step: one fill-reducing order of the buses, for both matrices (the
/// Jacobian eliminates each bus' angle then its magnitude); the DC matrix is factorised
/// now, once per topology.
fn factorise_orders(bdc: &CscMatrix, num: &Numbering) -> Result<(SparseLu, SparseLu), PowerFlowError> {
    let n_pvpq = num.pvpq.len();
    let bus_order = amd_order(bdc);
    let mut jac_order = Vec::with_capacity(n_pvpq + num.pq.len());
    for &k in &bus_order {
        jac_order.push(k);
        let q = num.pq_pos[num.pvpq[k]];
        if q != NONE {
            jac_order.push(n_pvpq + q);
        }
    }
    let mut dc_lu = SparseLu::with_order(bus_order);
    dc_lu.factorize(bdc).map_err(|e| PowerFlowError::Singular(format!("DC matrix: {e}")))?;
    let jac_lu = SparseLu::with_order(jac_order);
    Ok((dc_lu, jac_lu))
}
