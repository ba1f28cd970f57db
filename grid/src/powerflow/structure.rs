//! Everything that depends on the topology only: which buses are energised, where each
//! element sits, the admittance matrix, the Jacobian pattern, the DC matrix and their
//! factorisations. Rebuilt when the topology vector changes, reused otherwise.

use num_complex::Complex64;

use super::sparse::{amd_order, CscMatrix, SparseLu};
use crate::error::{ElementKind, PowerFlowError};
use crate::network::Network;

const NONE: usize = usize::MAX;

/// What a Jacobian entry reads from dS/dVa or dS/dVm.
#[derive(Debug, Clone, Copy)]
enum JacPart {
    ReVa,
    ReVm,
    ImVa,
    ImVm,
}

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
    /// Bus admittance matrix (CSC pattern, complex values).
    y_col_ptr: Vec<usize>,
    y_row_idx: Vec<usize>,
    y_val: Vec<Complex64>,
    y_diag: Vec<usize>,
    /// dS/dVa and dS/dVm on the Ybus pattern (working memory).
    ds_dva: Vec<Complex64>,
    ds_dvm: Vec<Complex64>,
    ibus: Vec<Complex64>,
    pub jac: CscMatrix,
    jac_src: Vec<(usize, JacPart)>,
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

impl Structure {
    pub fn build(net: &Network, topo: &[i32]) -> Result<Structure, PowerFlowError> {
        let lay = &net.layout;
        if topo.len() != lay.dim_topo {
            return Err(PowerFlowError::InvalidInput(format!("topology vector has {} entries, the grid {}", topo.len(), lay.dim_topo)));
        }
        if let Some(p) = topo.iter().position(|&b| !matches!(b, -1 | 1 | 2)) {
            return Err(PowerFlowError::InvalidInput(format!("topo_vect[{p}] = {} (expected 1, 2 or -1)", topo[p])));
        }
        let n_sub = net.n_sub();
        let global = |sub: usize, busbar: i32| -> Option<usize> { (busbar > 0).then(|| sub + (busbar as usize - 1) * n_sub) };

        // element -> global bus
        let gen_g: Vec<Option<usize>> = (0..net.n_gen()).map(|g| global(lay.gen_to_subid[g], topo[lay.gen_pos_topo_vect[g]])).collect();
        let load_g: Vec<Option<usize>> = (0..net.n_load()).map(|l| global(lay.load_to_subid[l], topo[lay.load_pos_topo_vect[l]])).collect();
        let line_g: Vec<Option<(usize, usize)>> = (0..net.n_line())
            .map(|l| {
                let or = global(lay.line_or_to_subid[l], topo[lay.line_or_pos_topo_vect[l]]);
                let ex = global(lay.line_ex_to_subid[l], topo[lay.line_ex_pos_topo_vect[l]]);
                or.zip(ex)
            })
            .collect();
        let shunt_g: Vec<Option<usize>> = net.shunts.iter().map(|s| s.in_service.then_some(s.sub)).collect();

        if let Some(l) = load_g.iter().position(Option::is_none) {
            return Err(PowerFlowError::ElementDisconnected { kind: ElementKind::Load, id: l });
        }
        if gen_g[net.slack_gen].is_none() {
            return Err(PowerFlowError::SlackDisconnected);
        }
        if let Some(g) = gen_g.iter().position(Option::is_none) {
            return Err(PowerFlowError::ElementDisconnected { kind: ElementKind::Gen, id: g });
        }

        // energised buses, connectivity from the slack bus
        let n_global = 2 * n_sub;
        let mut energised = vec![false; n_global];
        for b in gen_g.iter().chain(load_g.iter()).chain(shunt_g.iter()).flatten() {
            energised[*b] = true;
        }
        let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n_global];
        for (f, t) in line_g.iter().flatten() {
            energised[*f] = true;
            energised[*t] = true;
            adj[*f].push(*t);
            adj[*t].push(*f);
        }
        let slack_global = gen_g[net.slack_gen].unwrap();
        let mut reached = vec![false; n_global];
        let mut stack = vec![slack_global];
        reached[slack_global] = true;
        while let Some(b) = stack.pop() {
            for &o in &adj[b] {
                if !reached[o] {
                    reached[o] = true;
                    stack.push(o);
                }
            }
        }
        let cut = |b: &Option<usize>| b.is_some_and(|b| !reached[b]);
        if let Some(l) = load_g.iter().position(cut) {
            return Err(PowerFlowError::IsolatedElement { kind: ElementKind::Load, id: l });
        }
        if let Some(g) = gen_g.iter().position(cut) {
            return Err(PowerFlowError::IsolatedElement { kind: ElementKind::Gen, id: g });
        }
        let n_cut = (0..n_global).filter(|&b| energised[b] && !reached[b]).count();
        if n_cut > 0 {
            return Err(PowerFlowError::SplitGrid { n_buses: n_cut });
        }

        // solver numbering: energised buses in global order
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
        let gen_bus: Vec<Option<usize>> = gen_g.iter().map(|b| map(*b)).collect();
        let load_bus: Vec<Option<usize>> = load_g.iter().map(|b| map(*b)).collect();
        let shunt_bus: Vec<Option<usize>> = shunt_g.iter().map(|b| map(*b)).collect();
        let line_ends: Vec<Option<(usize, usize)>> = line_g.iter().map(|e| e.map(|(f, t)| (solver_of[f], solver_of[t]))).collect();
        let slack = solver_of[slack_global];
        let mut gens_at_bus = vec![Vec::new(); nb];
        for (g, b) in gen_bus.iter().enumerate() {
            if let Some(b) = b {
                gens_at_bus[*b].push(g);
            }
        }
        let pvpq: Vec<usize> = (0..nb).filter(|&b| b != slack).collect();
        let pq: Vec<usize> = (0..nb).filter(|&b| b != slack && gens_at_bus[b].is_empty()).collect();
        // solver bus -> row of its angle unknown (every bus but the slack), also the DC row
        let mut nonslack_pos = vec![NONE; nb];
        for (k, &b) in pvpq.iter().enumerate() {
            nonslack_pos[b] = k;
        }
        let mut pq_pos = vec![NONE; nb];
        for (k, &b) in pq.iter().enumerate() {
            pq_pos[b] = k;
        }

        // Ybus
        let mut entries: Vec<(usize, usize)> = (0..nb).map(|b| (b, b)).collect();
        for (f, t) in line_ends.iter().flatten() {
            entries.extend_from_slice(&[(*f, *f), (*f, *t), (*t, *f), (*t, *t)]);
        }
        let (ypat, slots) = CscMatrix::from_pattern(nb, &entries);
        let mut y_val = vec![Complex64::new(0.0, 0.0); ypat.nnz()];
        let y_diag: Vec<usize> = slots[..nb].to_vec();
        let mut k = nb;
        for (l, ends) in line_ends.iter().enumerate() {
            if ends.is_some() {
                let a = &net.lines[l].adm;
                y_val[slots[k]] += a.yff;
                y_val[slots[k + 1]] += a.yft;
                y_val[slots[k + 2]] += a.ytf;
                y_val[slots[k + 3]] += a.ytt;
                k += 4;
            }
        }
        for (i, b) in shunt_bus.iter().enumerate() {
            if let Some(b) = b {
                let sh = &net.shunts[i];
                y_val[y_diag[*b]] += Complex64::new(sh.p_mw, -sh.q_mvar) / net.sn_mva;
            }
        }

        // Jacobian pattern on the Ybus pattern
        let n_pvpq = pvpq.len();
        let n = n_pvpq + pq.len();
        let mut j_entries = Vec::new();
        let mut j_src_unsorted = Vec::new();
        let cols = pvpq.iter().map(|&b| (b, false)).chain(pq.iter().map(|&b| (b, true)));
        for (jc, (bus_k, is_vm)) in cols.enumerate() {
            for p in ypat.col_ptr[bus_k]..ypat.col_ptr[bus_k + 1] {
                let i = ypat.row_idx[p];
                if nonslack_pos[i] != NONE {
                    j_entries.push((nonslack_pos[i], jc));
                    j_src_unsorted.push((p, if is_vm { JacPart::ReVm } else { JacPart::ReVa }));
                }
                if pq_pos[i] != NONE {
                    j_entries.push((n_pvpq + pq_pos[i], jc));
                    j_src_unsorted.push((p, if is_vm { JacPart::ImVm } else { JacPart::ImVa }));
                }
            }
        }
        let (jac, jslots) = CscMatrix::from_pattern(n, &j_entries);
        let mut jac_src = vec![(0usize, JacPart::ReVa); jac.nnz()];
        for (e, &slot) in jslots.iter().enumerate() {
            jac_src[slot] = j_src_unsorted[e];
        }

        // DC matrix without the slack bus
        let mut d_entries: Vec<(usize, usize)> = (0..n_pvpq).map(|k| (k, k)).collect();
        let mut d_vals: Vec<f64> = vec![0.0; n_pvpq];
        let mut p_dc_fixed = vec![0.0; nb];
        let mut slack_dc_row = Vec::new();
        for (l, ends) in line_ends.iter().enumerate() {
            let Some((f, t)) = *ends else { continue };
            let a = &net.lines[l].adm;
            for (r, c, v) in [(f, f, a.bff), (f, t, a.bft), (t, f, a.btf), (t, t, a.btt)] {
                if r == slack {
                    slack_dc_row.push((c, v));
                }
                if nonslack_pos[r] != NONE && nonslack_pos[c] != NONE {
                    d_entries.push((nonslack_pos[r], nonslack_pos[c]));
                    d_vals.push(v);
                }
            }
            // phase shifter: P_f = b (θf - θt - shift)  =>  fixed injection b*shift at t, -b*shift at f
            let p_shift = -a.bff * a.shift_rad;
            p_dc_fixed[f] += p_shift;
            p_dc_fixed[t] -= p_shift;
        }
        for (i, b) in shunt_bus.iter().enumerate() {
            if let Some(b) = b {
                p_dc_fixed[*b] += net.shunts[i].p_mw / net.sn_mva;
            }
        }
        let (mut bdc, dslots) = CscMatrix::from_pattern(n_pvpq, &d_entries);
        for (e, v) in d_vals.iter().enumerate() {
            bdc.values[dslots[e]] += v;
        }

        // the symbolic step: one fill-reducing order of the buses, for both matrices; the
        // Jacobian eliminates each bus' angle then its magnitude
        let bus_order = amd_order(&bdc);
        let mut jac_order = Vec::with_capacity(n);
        for &k in &bus_order {
            jac_order.push(k);
            let q = pq_pos[pvpq[k]];
            if q != NONE {
                jac_order.push(n_pvpq + q);
            }
        }
        let mut dc_lu = SparseLu::with_order(bus_order);
        dc_lu.factorize(&bdc).map_err(|e| PowerFlowError::Singular(format!("DC matrix: {e}")))?;
        let jac_lu = SparseLu::with_order(jac_order);

        let nnz_y = ypat.nnz();
        Ok(Structure {
            topo: topo.to_vec(),
            nb,
            bus_global,
            slack,
            pvpq,
            pq,
            pq_pos,
            gen_bus,
            load_bus,
            shunt_bus,
            line_ends,
            gens_at_bus,
            y_col_ptr: ypat.col_ptr,
            y_row_idx: ypat.row_idx,
            y_val,
            y_diag,
            ds_dva: vec![Complex64::new(0.0, 0.0); nnz_y],
            ds_dvm: vec![Complex64::new(0.0, 0.0); nnz_y],
            ibus: vec![Complex64::new(0.0, 0.0); nb],
            jac,
            jac_src,
            jac_lu,
            nonslack_pos,
            dc_lu,
            p_dc_fixed,
            slack_dc_row,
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

    /// S = V conj(Ybus V), pu, per solver bus.
    pub fn power_injections(&self, v: &[Complex64], out: &mut [Complex64]) {
        let mut ibus = vec![Complex64::new(0.0, 0.0); self.nb];
        for k in 0..self.nb {
            for p in self.y_col_ptr[k]..self.y_col_ptr[k + 1] {
                ibus[self.y_row_idx[p]] += self.y_val[p] * v[k];
            }
        }
        for b in 0..self.nb {
            out[b] = v[b] * ibus[b].conj();
        }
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

    /// Jacobian values at `v` (Ibus must be the one of `v`: `mismatch` computes it).
    pub fn fill_jacobian(&mut self, v: &[Complex64]) {
        let j = Complex64::i();
        for k in 0..self.nb {
            let vk = v[k];
            let vnorm_k = vk / super::magnitude(vk);
            for p in self.y_col_ptr[k]..self.y_col_ptr[k + 1] {
                let i = self.y_row_idx[p];
                let y = self.y_val[p];
                self.ds_dvm[p] = v[i] * (y * vnorm_k).conj();
                self.ds_dva[p] = -j * v[i] * (y * vk).conj();
            }
        }
        for b in 0..self.nb {
            let p = self.y_diag[b];
            let vnorm = v[b] / super::magnitude(v[b]);
            self.ds_dvm[p] += self.ibus[b].conj() * vnorm;
            self.ds_dva[p] += j * v[b] * self.ibus[b].conj();
        }
        for (q, &(p, part)) in self.jac_src.iter().enumerate() {
            self.jac.values[q] = match part {
                JacPart::ReVa => self.ds_dva[p].re,
                JacPart::ReVm => self.ds_dvm[p].re,
                JacPart::ImVa => self.ds_dva[p].im,
                JacPart::ImVm => self.ds_dvm[p].im,
            };
        }
    }
}
