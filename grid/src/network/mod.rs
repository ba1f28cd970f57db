//! The static grid: elements in Grid2Op's order, their electrical models, and the layout of
//! the topology vector. Built once from an environment folder ([`Network::from_env_dir`]).

pub(crate) mod config_py;
mod envdir;
mod pandapower;

use num_complex::Complex64;

pub use envdir::ENV_FILES;

/// Two busbars per substation, as every L2RPN environment has.
pub const BUSBARS_PER_SUB: usize = 2;

/// Whether a Grid2Op "line" is a pandapower line or a two-winding transformer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BranchKind {
    Line,
    Trafo,
}

/// The pi-model of a branch as the four entries it adds to the bus admittance matrix (per
/// unit on the system base), plus its DC susceptances. Side `f` is the origin ("or", the
/// pandapower from/hv bus), side `t` the extremity.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BranchAdmittance {
    pub yff: Complex64,
    pub yft: Complex64,
    pub ytf: Complex64,
    pub ytt: Complex64,
    /// DC model: P_f = bff θ_f + bft θ_t (+ p_shift_f), in per unit.
    pub bff: f64,
    pub bft: f64,
    pub btf: f64,
    pub btt: f64,
    /// Phase shift in radians (DC: injected at both ends).
    pub shift_rad: f64,
}

/// A Grid2Op powerline: a pandapower line or transformer.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Line {
    pub name: String,
    pub kind: BranchKind,
    pub or_sub: usize,
    pub ex_sub: usize,
    pub adm: BranchAdmittance,
    /// In service in grid.json.
    pub in_service: bool,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct Generator {
    pub name: String,
    pub sub: usize,
    /// Initial set-points from grid.json.
    pub p_mw: f64,
    pub vm_pu: f64,
    pub min_q_mvar: f64,
    pub max_q_mvar: f64,
    pub slack: bool,
    pub in_service: bool,
    /// From prods_charac.csv (Grid2Op's `gen_*` class attributes).
    pub gen_type: String,
    pub pmax: f64,
    pub pmin: f64,
    pub max_ramp_up: f64,
    pub max_ramp_down: f64,
    pub min_up_time: f64,
    pub min_down_time: f64,
    pub marginal_cost: f64,
    pub start_cost: f64,
    pub shut_down_cost: f64,
}

impl Generator {
    /// Grid2Op: a generator is redispatchable unless it is wind or solar.
    pub fn redispatchable(&self) -> bool {
        !matches!(self.gen_type.as_str(), "wind" | "solar")
    }
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct Load {
    pub name: String,
    pub sub: usize,
    pub p_mw: f64,
    pub q_mvar: f64,
    pub in_service: bool,
}

/// A storage unit (Grid2Op's `storage_*` class attributes). Played at rest only: no action
/// sets its power, so it injects nothing and its charge falls by its loss every step.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Storage {
    pub name: String,
    pub sub: usize,
    pub in_service: bool,
    /// From storage_units_charac.csv: capacity (MWh), the least charge, the loss (MW).
    pub emax: f64,
    pub emin: f64,
    pub loss_mw: f64,
    /// The rest of its row, which Grid2Op's spaces describe (this simulator never moves a
    /// storage unit's power): type, power limits (MW), cost, efficiencies.
    pub storage_type: String,
    pub max_p_prod: f64,
    pub max_p_absorb: f64,
    pub marginal_cost: f64,
    pub charging_efficiency: f64,
    pub discharging_efficiency: f64,
}

/// A shunt, always on busbar 1 of its substation (Grid2Op actions do not move shunts here).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Shunt {
    pub name: String,
    pub sub: usize,
    /// Consumption at 1 pu voltage, `step` and the rated-voltage ratio already applied.
    pub p_mw: f64,
    pub q_mvar: f64,
    pub in_service: bool,
}

/// Where every element sits in its substation and in the topology vector, computed exactly
/// as Grid2Op's `GridObjects` does: per substation, lines (origin then extremity, in line
/// order, transformers after lines), then generators, then loads, then storage units.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Layout {
    pub sub_info: Vec<usize>,
    pub dim_topo: usize,
    pub load_to_subid: Vec<usize>,
    pub gen_to_subid: Vec<usize>,
    pub line_or_to_subid: Vec<usize>,
    pub line_ex_to_subid: Vec<usize>,
    pub load_to_sub_pos: Vec<usize>,
    pub gen_to_sub_pos: Vec<usize>,
    pub line_or_to_sub_pos: Vec<usize>,
    pub line_ex_to_sub_pos: Vec<usize>,
    pub load_pos_topo_vect: Vec<usize>,
    pub gen_pos_topo_vect: Vec<usize>,
    pub line_or_pos_topo_vect: Vec<usize>,
    pub line_ex_pos_topo_vect: Vec<usize>,
    pub storage_to_subid: Vec<usize>,
    pub storage_to_sub_pos: Vec<usize>,
    pub storage_pos_topo_vect: Vec<usize>,
    /// First topology-vector position of each substation.
    pub sub_start: Vec<usize>,
}

/// What a topology-vector position holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum TopoElement {
    Load(usize),
    Gen(usize),
    LineOr(usize),
    LineEx(usize),
    Storage(usize),
}

impl Layout {
    /// Topology-vector positions of line `l`'s origin and extremity.
    #[inline]
    pub fn line_ends(&self, l: usize) -> (usize, usize) {
        (self.line_or_pos_topo_vect[l], self.line_ex_pos_topo_vect[l])
    }

    /// Both ends of line `l` off their bus in `topo` (-1).
    #[inline]
    pub fn disconnect_line(&self, topo: &mut [i32], l: usize) {
        let (o, e) = self.line_ends(l);
        topo[o] = -1;
        topo[e] = -1;
    }

    fn build(n_sub: usize, lines: &[(usize, usize)], gen_subs: &[usize], load_subs: &[usize], storage_subs: &[usize]) -> Layout {
        let mut sub_info = vec![0usize; n_sub];
        let mut next = vec![0usize; n_sub];
        let mut take = |sub: usize, sub_info: &mut Vec<usize>| {
            sub_info[sub] += 1;
            let p = next[sub];
            next[sub] += 1;
            p
        };
        let mut line_or_to_sub_pos = Vec::with_capacity(lines.len());
        let mut line_ex_to_sub_pos = Vec::with_capacity(lines.len());
        for &(or, ex) in lines {
            line_or_to_sub_pos.push(take(or, &mut sub_info));
            line_ex_to_sub_pos.push(take(ex, &mut sub_info));
        }
        let gen_to_sub_pos: Vec<usize> = gen_subs.iter().map(|&s| take(s, &mut sub_info)).collect();
        let load_to_sub_pos: Vec<usize> = load_subs.iter().map(|&s| take(s, &mut sub_info)).collect();
        let storage_to_sub_pos: Vec<usize> = storage_subs.iter().map(|&s| take(s, &mut sub_info)).collect();
        let mut sub_start = vec![0usize; n_sub];
        for s in 1..n_sub {
            sub_start[s] = sub_start[s - 1] + sub_info[s - 1];
        }
        let pos = |subs: &[usize], in_sub: &[usize]| -> Vec<usize> { subs.iter().zip(in_sub).map(|(&s, &p)| sub_start[s] + p).collect() };
        let line_or_to_subid: Vec<usize> = lines.iter().map(|l| l.0).collect();
        let line_ex_to_subid: Vec<usize> = lines.iter().map(|l| l.1).collect();
        Layout {
            dim_topo: sub_info.iter().sum(),
            load_pos_topo_vect: pos(load_subs, &load_to_sub_pos),
            gen_pos_topo_vect: pos(gen_subs, &gen_to_sub_pos),
            line_or_pos_topo_vect: pos(&line_or_to_subid, &line_or_to_sub_pos),
            line_ex_pos_topo_vect: pos(&line_ex_to_subid, &line_ex_to_sub_pos),
            storage_pos_topo_vect: pos(storage_subs, &storage_to_sub_pos),
            storage_to_subid: storage_subs.to_vec(),
            storage_to_sub_pos,
            sub_info,
            load_to_subid: load_subs.to_vec(),
            gen_to_subid: gen_subs.to_vec(),
            line_or_to_subid,
            line_ex_to_subid,
            load_to_sub_pos,
            gen_to_sub_pos,
            line_or_to_sub_pos,
            line_ex_to_sub_pos,
            sub_start,
        }
    }

    /// Topology-vector positions of substation `sub`.
    pub fn sub_range(&self, sub: usize) -> std::ops::Range<usize> {
        self.sub_start[sub]..self.sub_start[sub] + self.sub_info[sub]
    }

    /// The substation a topology-vector position belongs to.
    pub fn sub_of_pos(&self, pos: usize) -> usize {
        match self.sub_start.binary_search(&pos) {
            Ok(s) => {
                // several empty substations may start at the same position: take the last
                let mut s = s;
                while s + 1 < self.sub_start.len() && self.sub_start[s + 1] == pos {
                    s += 1;
                }
                s
            }
            Err(s) => s - 1,
        }
    }
}

/// The static description of a grid, in Grid2Op's element order.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Network {
    /// Environment name (the folder name).
    pub name: String,
    pub sn_mva: f64,
    pub f_hz: f64,
    pub sub_names: Vec<String>,
    /// Nominal voltage of each substation (pandapower bus), kV.
    pub sub_vn_kv: Vec<f64>,
    pub lines: Vec<Line>,
    pub gens: Vec<Generator>,
    pub loads: Vec<Load>,
    pub shunts: Vec<Shunt>,
    pub storages: Vec<Storage>,
    /// Index of the slack generator.
    pub slack_gen: usize,
    /// Thermal limit per line, in A, as Grid2Op uses it for rho.
    pub thermal_limit_a: Vec<f64>,
    pub layout: Layout,
    /// What each topology-vector position holds.
    pub topo_elements: Vec<TopoElement>,
    /// Whether agents may redispatch (Grid2Op's `redispatching_unit_commitment_availble` and an
    /// action class with `redispatch`): prods_charac.csv has every column Grid2Op asks for and
    /// config.py's action class takes redispatching.
    pub redispatching: bool,
    /// Grid2Op's `redispatching_unit_commitment_availble`: prods_charac.csv has every column
    /// of the generators' ramps, times and costs (whatever the action class).
    pub unit_commitment_data: bool,
}

impl Network {
    pub fn n_sub(&self) -> usize {
        self.sub_names.len()
    }
    pub fn n_line(&self) -> usize {
        self.lines.len()
    }
    pub fn n_gen(&self) -> usize {
        self.gens.len()
    }
    pub fn n_load(&self) -> usize {
        self.loads.len()
    }
    pub fn n_storage(&self) -> usize {
        self.storages.len()
    }
    pub fn dim_topo(&self) -> usize {
        self.layout.dim_topo
    }

    /// Global bus index of busbar `busbar` (1 or 2) of substation `sub`, as Grid2Op numbers
    /// them: bus k of substation s is `s + (k - 1) * n_sub`.
    pub fn bus_index(&self, sub: usize, busbar: i32) -> usize {
        sub + (busbar as usize - 1) * self.n_sub()
    }

    /// Nominal voltage of each generator's substation (Grid2Op's `prod_pu_to_kv`).
    pub fn gen_vn_kv(&self, gen: usize) -> f64 {
        self.sub_vn_kv[self.gens[gen].sub]
    }

    /// The bus of every shunt as grid.json describes it (1 in service, -1 out): what an
    /// observation shows, shunts being outside the agents' actions.
    pub fn shunt_buses(&self) -> Vec<i32> {
        self.shunts.iter().map(|s| if s.in_service { 1 } else { -1 }).collect()
    }

    /// The topology vector of the grid as grid.json describes it: every element on bus 1,
    /// out-of-service lines at -1.
    pub fn initial_topo_vect(&self) -> Vec<i32> {
        let mut topo = vec![1i32; self.dim_topo()];
        for (l, line) in self.lines.iter().enumerate() {
            if !line.in_service {
                self.layout.disconnect_line(&mut topo, l);
            }
        }
        for (s, st) in self.storages.iter().enumerate() {
            if !st.in_service {
                topo[self.layout.storage_pos_topo_vect[s]] = -1;
            }
        }
        topo
    }

    /// A stable fingerprint of the grid's identity (element names and topology layout), for
    /// refusing a model or an observation made for another grid.
    pub fn fingerprint(&self) -> String {
        // FNV-1a over names and layout: stable across platforms and releases
        let mut h: u64 = 0xcbf29ce484222325;
        let mut eat = |bytes: &[u8]| {
            for b in bytes {
                h ^= *b as u64;
                h = h.wrapping_mul(0x100000001b3);
            }
            h ^= 0xff;
            h = h.wrapping_mul(0x100000001b3);
        };
        for n in &self.sub_names {
            eat(n.as_bytes());
        }
        for l in &self.lines {
            eat(l.name.as_bytes());
        }
        for g in &self.gens {
            eat(g.name.as_bytes());
        }
        for l in &self.loads {
            eat(l.name.as_bytes());
        }
        // (grids without storage keep the fingerprint they had before storage was read)
        for s in &self.storages {
            eat(s.name.as_bytes());
        }
        for s in &self.layout.sub_info {
            eat(&(*s as u64).to_le_bytes());
        }
        format!("{h:016x}")
    }

    fn finish(mut self) -> Network {
        let line_subs: Vec<(usize, usize)> = self.lines.iter().map(|l| (l.or_sub, l.ex_sub)).collect();
        let gen_subs: Vec<usize> = self.gens.iter().map(|g| g.sub).collect();
        let load_subs: Vec<usize> = self.loads.iter().map(|l| l.sub).collect();
        let storage_subs: Vec<usize> = self.storages.iter().map(|s| s.sub).collect();
        self.layout = Layout::build(self.sub_names.len(), &line_subs, &gen_subs, &load_subs, &storage_subs);
        let mut topo_elements = vec![TopoElement::Load(0); self.layout.dim_topo];
        for (i, &p) in self.layout.load_pos_topo_vect.iter().enumerate() {
            topo_elements[p] = TopoElement::Load(i);
        }
        for (i, &p) in self.layout.gen_pos_topo_vect.iter().enumerate() {
            topo_elements[p] = TopoElement::Gen(i);
        }
        for (i, &p) in self.layout.line_or_pos_topo_vect.iter().enumerate() {
            topo_elements[p] = TopoElement::LineOr(i);
        }
        for (i, &p) in self.layout.line_ex_pos_topo_vect.iter().enumerate() {
            topo_elements[p] = TopoElement::LineEx(i);
        }
        for (i, &p) in self.layout.storage_pos_topo_vect.iter().enumerate() {
            topo_elements[p] = TopoElement::Storage(i);
        }
        self.topo_elements = topo_elements;
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_orders_lines_then_gens_then_loads() {
        // 3 substations; line 0: 0-1, line 1: 1-2; gen on 0; loads on 2 and 1
        let l = Layout::build(3, &[(0, 1), (1, 2)], &[0], &[2, 1], &[1]);
        assert_eq!(l.sub_info, vec![2, 4, 2]);
        assert_eq!(l.dim_topo, 8);
        assert_eq!(l.storage_to_sub_pos, vec![3], "storage units last");
        assert_eq!(l.storage_pos_topo_vect, vec![5]);
        assert_eq!(l.line_or_to_sub_pos, vec![0, 1]);
        assert_eq!(l.line_ex_to_sub_pos, vec![0, 0]);
        assert_eq!(l.gen_to_sub_pos, vec![1]);
        assert_eq!(l.load_to_sub_pos, vec![1, 2]);
        assert_eq!(l.line_or_pos_topo_vect, vec![0, 3]);
        assert_eq!(l.line_ex_pos_topo_vect, vec![2, 6]);
        assert_eq!(l.gen_pos_topo_vect, vec![1]);
        assert_eq!(l.load_pos_topo_vect, vec![7, 4]);
        assert_eq!(l.sub_of_pos(0), 0);
        assert_eq!(l.sub_of_pos(2), 1);
        assert_eq!(l.sub_of_pos(4), 1);
        assert_eq!(l.sub_of_pos(5), 1);
        assert_eq!(l.sub_of_pos(6), 2);
    }
}
