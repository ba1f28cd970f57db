//! Reading a pandapower `grid.json` (pandapower 2.x "split" DataFrames inside JSON strings) and
//! turning its tables into per-unit branch models exactly as pandapower 2 builds its ppc
//! (which is what LightSim2Grid's pandapower converter reproduces).

use std::f64::consts::PI;
use std::path::Path;

use num_complex::Complex64;
use serde_json::Value;

use super::{BranchAdmittance, BranchKind, Generator, Line, Load, Shunt, Storage};
use crate::error::EnvError;

/// One pandapower table: column names, index, rows.
pub(crate) struct Table<'a> {
    path: &'a Path,
    name: &'static str,
    columns: Vec<String>,
    index: Vec<i64>,
    data: Vec<Vec<Value>>,
}

impl<'a> Table<'a> {
    fn parse(path: &'a Path, root: &Value, name: &'static str) -> Result<Table<'a>, EnvError> {
        let err = |msg: &str| EnvError::format(path, name, msg);
        let entry = root.get(name).ok_or_else(|| err("missing table"))?;
        // pandapower writes {"_module": "pandas.core.frame", "_class": "DataFrame", "_object": "<json>", "orient": "split"}
        let owned;
        let obj = match entry.get("_object") {
            Some(Value::String(s)) => {
                owned = serde_json::from_str::<Value>(s).map_err(|e| err(&format!("invalid DataFrame JSON: {e}")))?;
                &owned
            }
            Some(v @ Value::Object(_)) => v,
            _ => entry,
        };
        if let Some(orient) = entry.get("orient").and_then(Value::as_str) {
            if orient != "split" {
                return Err(err(&format!("DataFrame orient `{orient}` is not supported (expected `split`)")));
            }
        }
        let columns = obj
            .get("columns")
            .and_then(Value::as_array)
            .ok_or_else(|| err("DataFrame without `columns`"))?
            .iter()
            .map(|c| match c {
                Value::String(s) => s.clone(),
                other => other.to_string(),
            })
            .collect();
        let index = obj
            .get("index")
            .and_then(Value::as_array)
            .ok_or_else(|| err("DataFrame without `index`"))?
            .iter()
            .map(|v| v.as_i64().ok_or_else(|| err("non-integer index")))
            .collect::<Result<Vec<_>, _>>()?;
        let data = obj
            .get("data")
            .and_then(Value::as_array)
            .ok_or_else(|| err("DataFrame without `data`"))?
            .iter()
            .map(|row| row.as_array().cloned().ok_or_else(|| err("row is not an array")))
            .collect::<Result<Vec<_>, _>>()?;
        if data.len() != index.len() {
            return Err(err("`index` and `data` have different lengths"));
        }
        Ok(Table { path, name, columns, index, data })
    }

    pub(crate) fn len(&self) -> usize {
        self.data.len()
    }

    fn field(&self, col: &str) -> String {
        format!("{}.{}", self.name, col)
    }

    fn col_idx(&self, col: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == col)
    }

    fn require(&self, col: &str) -> Result<usize, EnvError> {
        self.col_idx(col).ok_or_else(|| EnvError::format(self.path, self.field(col), "missing column"))
    }

    fn cell(&self, row: usize, c: usize) -> &Value {
        self.data[row].get(c).unwrap_or(&Value::Null)
    }

    /// A numeric column; `null` (pandas NaN) reads as NaN.
    pub(crate) fn f64s(&self, col: &str) -> Result<Vec<f64>, EnvError> {
        let c = self.require(col)?;
        (0..self.len())
            .map(|r| match self.cell(r, c) {
                Value::Null => Ok(f64::NAN),
                Value::Number(n) => Ok(n.as_f64().unwrap_or(f64::NAN)),
                Value::Bool(b) => Ok(if *b { 1.0 } else { 0.0 }),
                Value::String(s) if s == "NaN" || s.is_empty() => Ok(f64::NAN),
                other => {
                    Err(EnvError::format(self.path, self.field(col), format!("row {}: expected a number, found {other}", self.index[r])))
                }
            })
            .collect()
    }

    /// A numeric column that may be absent: `default` everywhere then, NaN cells become `default`.
    pub(crate) fn f64s_or(&self, col: &str, default: f64) -> Result<Vec<f64>, EnvError> {
        if self.col_idx(col).is_none() {
            return Ok(vec![default; self.len()]);
        }
        Ok(self.f64s(col)?.into_iter().map(|v| if v.is_finite() { v } else { default }).collect())
    }

    /// An integer column (bus ids).
    pub(crate) fn usizes(&self, col: &str) -> Result<Vec<usize>, EnvError> {
        self.f64s(col)?
            .into_iter()
            .enumerate()
            .map(|(r, v)| {
                if v.is_finite() && v >= 0.0 && v.fract() == 0.0 {
                    Ok(v as usize)
                } else {
                    Err(EnvError::format(
                        self.path,
                        self.field(col),
                        format!("row {}: expected a non-negative integer, found {v}", self.index[r]),
                    ))
                }
            })
            .collect()
    }

    pub(crate) fn bools_or(&self, col: &str, default: bool) -> Result<Vec<bool>, EnvError> {
        let Some(c) = self.col_idx(col) else { return Ok(vec![default; self.len()]) };
        (0..self.len())
            .map(|r| match self.cell(r, c) {
                Value::Bool(b) => Ok(*b),
                Value::Null => Ok(default),
                Value::Number(n) => Ok(n.as_f64().map(|x| x != 0.0).unwrap_or(default)),
                other => {
                    Err(EnvError::format(self.path, self.field(col), format!("row {}: expected a boolean, found {other}", self.index[r])))
                }
            })
            .collect()
    }

    /// A string column; `None` for null cells (pandas None / NaN).
    pub(crate) fn opt_strings(&self, col: &str) -> Vec<Option<String>> {
        let Some(c) = self.col_idx(col) else { return vec![None; self.len()] };
        (0..self.len())
            .map(|r| match self.cell(r, c) {
                Value::String(s) => Some(s.clone()),
                Value::Null => None,
                other => Some(other.to_string()),
            })
            .collect()
    }
}

/// The parts of a pandapower net Grid2Op uses, already in per unit where it matters.
pub(crate) struct PandapowerGrid {
    pub sn_mva: f64,
    pub f_hz: f64,
    /// Nominal voltage of each bus, by bus index (the substation id).
    pub bus_vn_kv: Vec<f64>,
    /// Substation names, Grid2Op's `name_sub`.
    pub sub_names: Vec<String>,
    pub lines: Vec<Line>,
    /// Thermal limits as Grid2Op's backend computes them when config.py gives none (A).
    pub default_thermal_limit_a: Vec<f64>,
    pub gens: Vec<Generator>,
    pub loads: Vec<Load>,
    pub shunts: Vec<Shunt>,
    /// Storage units (capacities and losses come from storage_units_charac.csv).
    pub storages: Vec<Storage>,
}

/// Element types Grid2Op's pandapower backend cannot represent: refuse a grid that has any.
const UNSUPPORTED_TABLES: [&str; 6] = ["trafo3w", "impedance", "dcline", "ward", "xward", "switch"];

/// The file, the document's root and what every table's reader needs from the ones read
/// before it: the system base, the frequency and the buses' nominal voltages.
struct GridDoc<'a> {
    path: &'a Path,
    root: &'a Value,
    sn_mva: f64,
    f_hz: f64,
    bus_vn_kv: Vec<f64>,
}

impl<'a> GridDoc<'a> {
    fn table(&self, name: &'static str) -> Result<Table<'a>, EnvError> {
        Table::parse(self.path, self.root, name)
    }

    /// Every id of column `col` must be a bus of the grid.
    fn check_bus(&self, t: &Table, col: &str, ids: &[usize]) -> Result<(), EnvError> {
        let n_bus = self.bus_vn_kv.len();
        match ids.iter().enumerate().find(|(_, b)| **b >= n_bus) {
            Some((r, b)) => Err(EnvError::format(self.path, t.field(col), format!("row {r}: unknown bus {b}"))),
            None => Ok(()),
        }
    }
}

/// The element names of a table when every row has one, else `fallback(row)` for each.
fn names_or(names: Vec<Option<String>>, fallback: impl Fn(usize) -> String) -> Vec<String> {
    let all_named = names.iter().all(Option::is_some);
    names.into_iter().enumerate().map(|(i, n)| if all_named { n.unwrap() } else { fallback(i) }).collect()
}

pub(crate) fn read_grid_json(path: &Path) -> Result<PandapowerGrid, EnvError> {
    let text = std::fs::read_to_string(path).map_err(|e| EnvError::io(path, e))?;
    let doc: Value = serde_json::from_str(&text).map_err(|e| EnvError::format(path, "(document)", e.to_string()))?;
    let root = doc.get("_object").unwrap_or(&doc);
    let (sn_mva, f_hz) = read_bases(path, root)?;
    refuse_unsupported_tables(path, root)?;
    let (bus_vn_kv, sub_names) = read_buses(path, root)?;
    let grid = GridDoc { path, root, sn_mva, f_hz, bus_vn_kv };
    let (mut lines, mut default_thermal_limit_a) = read_lines(&grid)?;
    read_trafos(&grid, &mut lines, &mut default_thermal_limit_a)?;
    let gens = read_gens(&grid)?;
    let loads = read_loads(&grid)?;
    let shunts = read_shunts(&grid)?;
    let storages = read_storages(&grid)?;
    Ok(PandapowerGrid { sn_mva, f_hz, bus_vn_kv: grid.bus_vn_kv, sub_names, lines, default_thermal_limit_a, gens, loads, shunts, storages })
}

/// `sn_mva` and `f_hz`, both positive.
fn read_bases(path: &Path, root: &Value) -> Result<(f64, f64), EnvError> {
    let number = |field: &str| -> Result<f64, EnvError> {
        match root.get(field) {
            Some(Value::Number(n)) => Ok(n.as_f64().unwrap_or(f64::NAN)),
            Some(Value::String(s)) => s.parse().map_err(|_| EnvError::format(path, field, "not a number")),
            _ => Err(EnvError::format(path, field, "missing")),
        }
    };
    let sn_mva = number("sn_mva")?;
    let f_hz = number("f_hz")?;
    if !(sn_mva > 0.0) {
        return Err(EnvError::format(path, "sn_mva", "must be positive"));
    }
    if !(f_hz > 0.0) {
        return Err(EnvError::format(path, "f_hz", "must be positive"));
    }
    Ok((sn_mva, f_hz))
}

/// Refuses a grid with elements Grid2Op's pandapower backend cannot represent.
fn refuse_unsupported_tables(path: &Path, root: &Value) -> Result<(), EnvError> {
    for name in UNSUPPORTED_TABLES {
        if let Ok(t) = Table::parse(path, root, name) {
            if t.len() > 0 {
                return Err(EnvError::format(path, name, "this element type is not supported (the table must be empty)"));
            }
        }
    }
    Ok(())
}

/// Nominal voltage of each bus by label, and the substation names.
fn read_buses(path: &Path, root: &Value) -> Result<(Vec<f64>, Vec<String>), EnvError> {
    let bus = Table::parse(path, root, "bus")?;
    // Grid2Op uses the pandapower bus index as the substation id: the indices must be 0..n-1,
    // in any order (older files list them as strings sort: 0, 1, 10, 11, ..., 2, ...)
    let n_bus = bus.len();
    let mut row_of_label = vec![usize::MAX; n_bus];
    for (row, &label) in bus.index.iter().enumerate() {
        match usize::try_from(label).ok().filter(|&l| l < n_bus) {
            Some(l) if row_of_label[l] == usize::MAX => row_of_label[l] = row,
            _ => return Err(EnvError::format(path, "bus.index", format!("bus indices must be 0, 1, ..., n-1 (each once), found {label}"))),
        }
    }
    let vn_by_row = bus.f64s("vn_kv")?;
    let bus_vn_kv: Vec<f64> = row_of_label.iter().map(|&r| vn_by_row[r]).collect();
    if let Some((i, v)) = bus_vn_kv.iter().enumerate().find(|(_, v)| !(**v > 0.0)) {
        return Err(EnvError::format(path, "bus.vn_kv", format!("bus {i}: nominal voltage {v} must be positive")));
    }
    // as Grid2Op's backend names them: in row order, from the labels (so when the rows are not
    // in label order, substation k is not named sub_k, as in Grid2Op)
    let sub_names: Vec<String> = bus.index.iter().map(|l| format!("sub_{l}")).collect();
    Ok((bus_vn_kv, sub_names))
}

/// The `line` table as pi models in per unit, and their default thermal limits.
fn read_lines(grid: &GridDoc) -> Result<(Vec<Line>, Vec<f64>), EnvError> {
    let (path, sn_mva, f_hz, bus_vn_kv) = (grid.path, grid.sn_mva, grid.f_hz, &grid.bus_vn_kv);
    let line = grid.table("line")?;
    let from_bus = line.usizes("from_bus")?;
    let to_bus = line.usizes("to_bus")?;
    grid.check_bus(&line, "from_bus", &from_bus)?;
    grid.check_bus(&line, "to_bus", &to_bus)?;
    let length = line.f64s("length_km")?;
    let r_km = line.f64s("r_ohm_per_km")?;
    let x_km = line.f64s("x_ohm_per_km")?;
    let c_km = line.f64s("c_nf_per_km")?;
    let g_km = line.f64s_or("g_us_per_km", 0.0)?;
    let max_i_ka = line.f64s("max_i_ka")?;
    let parallel = line.f64s_or("parallel", 1.0)?;
    let in_service = line.bools_or("in_service", true)?;
    let names = line.opt_strings("name");
    let all_named = names.iter().all(Option::is_some);
    let mut lines = Vec::with_capacity(line.len() + 8);
    let mut default_thermal_limit_a = Vec::new();
    for i in 0..line.len() {
        let base_z = bus_vn_kv[from_bus[i]].powi(2) / sn_mva;
        let par = parallel[i];
        let r = r_km[i] * length[i] / par / base_z;
        let x = x_km[i] * length[i] / par / base_z;
        if !(r.is_finite() && x.is_finite()) || (r == 0.0 && x == 0.0) {
            return Err(EnvError::format(path, "line.x_ohm_per_km", format!("row {i}: zero or invalid impedance")));
        }
        let b = 2.0 * PI * f_hz * c_km[i] * 1e-9 * length[i] * par * base_z;
        let g = g_km[i] * 1e-6 * length[i] * par * base_z;
        lines.push(Line {
            name: if all_named { names[i].clone().unwrap() } else { format!("{}_{}_{}", from_bus[i], to_bus[i], i) },
            kind: BranchKind::Line,
            or_sub: from_bus[i],
            ex_sub: to_bus[i],
            adm: line_admittance(r, x, g, b),
            in_service: in_service[i],
        });
        default_thermal_limit_a.push(1000.0 * max_i_ka[i]);
    }
    Ok((lines, default_thermal_limit_a))
}

/// A line's symmetric pi model: series r + jx, half of the shunt g + jb at each end.
fn line_admittance(r: f64, x: f64, g: f64, b: f64) -> BranchAdmittance {
    let ys = Complex64::new(1.0, 0.0) / Complex64::new(r, x);
    let half = Complex64::new(g, b) * 0.5;
    let bdc = 1.0 / x;
    BranchAdmittance { yff: ys + half, yft: -ys, ytf: -ys, ytt: ys + half, bff: bdc, bft: -bdc, btf: -bdc, btt: bdc, shift_rad: 0.0 }
}

/// The `trafo` table (two-winding transformers), after the lines.
fn read_trafos(grid: &GridDoc, lines: &mut Vec<Line>, default_thermal_limit_a: &mut Vec<f64>) -> Result<(), EnvError> {
    let (path, sn_mva, bus_vn_kv) = (grid.path, grid.sn_mva, &grid.bus_vn_kv);
    let trafo = grid.table("trafo")?;
    if trafo.len() == 0 {
        return Ok(());
    }
    let n_line = lines.len();
    let hv_bus = trafo.usizes("hv_bus")?;
    let lv_bus = trafo.usizes("lv_bus")?;
    grid.check_bus(&trafo, "hv_bus", &hv_bus)?;
    grid.check_bus(&trafo, "lv_bus", &lv_bus)?;
    let sn_trafo = trafo.f64s("sn_mva")?;
    let vn_hv_kv = trafo.f64s("vn_hv_kv")?;
    let vn_lv_kv = trafo.f64s("vn_lv_kv")?;
    let vk = trafo.f64s("vk_percent")?;
    let vkr = trafo.f64s("vkr_percent")?;
    let pfe_kw = trafo.f64s_or("pfe_kw", 0.0)?;
    let i0 = trafo.f64s_or("i0_percent", 0.0)?;
    let shift_deg = trafo.f64s_or("shift_degree", 0.0)?;
    let tap_pos = trafo.f64s_or("tap_pos", 0.0)?;
    let tap_neutral = trafo.f64s_or("tap_neutral", 0.0)?;
    let tap_step = trafo.f64s_or("tap_step_percent", 0.0)?;
    let tap_side = trafo.opt_strings("tap_side");
    let parallel = trafo.f64s_or("parallel", 1.0)?;
    let in_service = trafo.bools_or("in_service", true)?;
    let phase_shifter = trafo.bools_or("tap_phase_shifter", false)?;
    let names = trafo.opt_strings("name");
    let all_named = names.iter().all(Option::is_some);
    for i in 0..trafo.len() {
        if phase_shifter[i] {
            return Err(EnvError::format(path, "trafo.tap_phase_shifter", format!("row {i}: ideal phase shifters are not supported")));
        }
        let vn_hv_bus = bus_vn_kv[hv_bus[i]];
        let vn_lv_bus = bus_vn_kv[lv_bus[i]];
        let du = tap_step[i] / 100.0 * (tap_pos[i] - tap_neutral[i]);
        let (vn_trafo_hv, vn_trafo_lv) = match tap_side[i].as_deref() {
            Some("hv") => (vn_hv_kv[i] * (1.0 + du), vn_lv_kv[i]),
            Some("lv") => (vn_hv_kv[i], vn_lv_kv[i] * (1.0 + du)),
            _ => (vn_hv_kv[i], vn_lv_kv[i]),
        };
        let ratio = (vn_trafo_hv / vn_hv_bus) / (vn_trafo_lv / vn_lv_bus);
        let (r, x, y) = trafo_rxy(sn_mva, sn_trafo[i], vk[i], vkr[i], pfe_kw[i], i0[i], vn_trafo_lv, vn_lv_bus, parallel[i])
            .map_err(|msg| EnvError::format(path, "trafo.vk_percent", format!("row {i}: {msg}")))?;
        lines.push(Line {
            name: if all_named {
                names[i].clone().unwrap()
            } else {
                // Grid2Op sorts the two bus ids as strings before naming a transformer
                let mut ends = [hv_bus[i].to_string(), lv_bus[i].to_string()];
                ends.sort();
                format!("{}_{}_{}", ends[0], ends[1], i + n_line)
            },
            kind: BranchKind::Trafo,
            or_sub: hv_bus[i],
            ex_sub: lv_bus[i],
            adm: trafo_admittance(r, x, y, ratio, shift_deg[i].to_radians()),
            in_service: in_service[i],
        });
        default_thermal_limit_a.push(1000.0 * sn_trafo[i] / (3f64.sqrt() * vn_hv_kv[i]));
    }
    Ok(())
}

/// A transformer's pi model: series r + jx, magnetising y at the low-voltage end, an
/// off-nominal ratio and a phase shift (radians) at the high-voltage end.
fn trafo_admittance(r: f64, x: f64, y: Complex64, ratio: f64, shift: f64) -> BranchAdmittance {
    let tap = Complex64::from_polar(ratio, shift);
    let ys = Complex64::new(1.0, 0.0) / Complex64::new(r, x);
    // pandapower makeYbus: Ytt = Ys + j Bc / 2 with Bc the (complex) magnetising term
    let ytt = ys + Complex64::i() * y * 0.5;
    let bdc = 1.0 / (x * ratio);
    BranchAdmittance {
        yff: ytt / (ratio * ratio),
        yft: -ys / tap.conj(),
        ytf: -ys / tap,
        ytt,
        bff: bdc,
        bft: -bdc,
        btf: -bdc,
        btt: bdc,
        shift_rad: shift,
    }
}

/// The `gen` table; the costs and ramps come from prods_charac.csv later.
fn read_gens(grid: &GridDoc) -> Result<Vec<Generator>, EnvError> {
    let gen = grid.table("gen")?;
    let gen_bus = gen.usizes("bus")?;
    grid.check_bus(&gen, "bus", &gen_bus)?;
    let gen_p = gen.f64s("p_mw")?;
    let gen_vm = gen.f64s("vm_pu")?;
    let min_q = gen.f64s_or("min_q_mvar", f64::NEG_INFINITY)?;
    let max_q = gen.f64s_or("max_q_mvar", f64::INFINITY)?;
    let slack = gen.bools_or("slack", false)?;
    let gen_in = gen.bools_or("in_service", true)?;
    let names = names_or(gen.opt_strings("name"), |i| format!("gen_{}_{}", gen_bus[i], i));
    Ok(names
        .into_iter()
        .enumerate()
        .map(|(i, name)| Generator {
            name,
            sub: gen_bus[i],
            p_mw: gen_p[i],
            vm_pu: gen_vm[i],
            min_q_mvar: min_q[i],
            max_q_mvar: max_q[i],
            slack: slack[i],
            in_service: gen_in[i],
            gen_type: String::new(),
            pmax: f64::NAN,
            pmin: f64::NAN,
            max_ramp_up: f64::NAN,
            max_ramp_down: f64::NAN,
            min_up_time: f64::NAN,
            min_down_time: f64::NAN,
            marginal_cost: f64::NAN,
            start_cost: f64::NAN,
            shut_down_cost: f64::NAN,
        })
        .collect())
}

/// The `load` table, its `scaling` applied.
fn read_loads(grid: &GridDoc) -> Result<Vec<Load>, EnvError> {
    let load = grid.table("load")?;
    let load_bus = load.usizes("bus")?;
    grid.check_bus(&load, "bus", &load_bus)?;
    let load_p = load.f64s("p_mw")?;
    let load_q = load.f64s("q_mvar")?;
    let scaling = load.f64s_or("scaling", 1.0)?;
    let load_in = load.bools_or("in_service", true)?;
    let names = names_or(load.opt_strings("name"), |i| format!("load_{}_{}", load_bus[i], i));
    Ok(names
        .into_iter()
        .enumerate()
        .map(|(i, name)| Load {
            name,
            sub: load_bus[i],
            p_mw: load_p[i] * scaling[i],
            q_mvar: load_q[i] * scaling[i],
            in_service: load_in[i],
        })
        .collect())
}

/// The `shunt` table, at the buses' nominal voltages.
fn read_shunts(grid: &GridDoc) -> Result<Vec<Shunt>, EnvError> {
    let shunt = grid.table("shunt")?;
    let mut shunts = Vec::new();
    if shunt.len() > 0 {
        let sh_bus = shunt.usizes("bus")?;
        grid.check_bus(&shunt, "bus", &sh_bus)?;
        let p = shunt.f64s_or("p_mw", 0.0)?;
        let q = shunt.f64s("q_mvar")?;
        let step = shunt.f64s_or("step", 1.0)?;
        let vn = shunt.f64s_or("vn_kv", f64::NAN)?;
        let sh_in = shunt.bools_or("in_service", true)?;
        for i in 0..shunt.len() {
            let b = sh_bus[i];
            // pandapower: value at rated voltage vn_kv, scaled to the bus nominal voltage
            let v_ratio = if vn[i].is_finite() && vn[i] > 0.0 { (grid.bus_vn_kv[b] / vn[i]).powi(2) } else { 1.0 };
            shunts.push(Shunt {
                name: format!("shunt_{}_{}", b, i),
                sub: b,
                p_mw: p[i] * step[i] * v_ratio,
                q_mvar: q[i] * step[i] * v_ratio,
                in_service: sh_in[i],
            });
        }
    }
    Ok(shunts)
}

/// The storage units (named as Grid2Op's backend names them when grid.json does not); a
/// missing table means none, a malformed one is an error, not "no storage".
fn read_storages(grid: &GridDoc) -> Result<Vec<Storage>, EnvError> {
    let mut storages = Vec::new();
    if grid.root.get("storage").is_some() {
        let storage = grid.table("storage")?;
        if storage.len() > 0 {
            let st_bus = storage.usizes("bus")?;
            grid.check_bus(&storage, "bus", &st_bus)?;
            let st_in = storage.bools_or("in_service", true)?;
            // played at rest: a set-point in grid.json would be a power this model never injects
            for col in ["p_mw", "q_mvar"] {
                if let Some((r, v)) = storage.f64s_or(col, 0.0)?.iter().enumerate().find(|(_, v)| **v != 0.0) {
                    return Err(EnvError::format(
                        grid.path,
                        format!("storage.{col}"),
                        format!("row {r}: {v} (storage units are played at rest: 0 expected)"),
                    ));
                }
            }
            let names = names_or(storage.opt_strings("name"), |i| format!("storage_{}_{}", st_bus[i], i));
            for (i, name) in names.into_iter().enumerate() {
                storages.push(Storage {
                    name,
                    sub: st_bus[i],
                    in_service: st_in[i],
                    emax: f64::NAN,
                    emin: f64::NAN,
                    loss_mw: f64::NAN,
                    storage_type: String::new(),
                    max_p_prod: f64::NAN,
                    max_p_absorb: f64::NAN,
                    marginal_cost: f64::NAN,
                    charging_efficiency: f64::NAN,
                    discharging_efficiency: f64::NAN,
                });
            }
        }
    }
    Ok(storages)
}

/// Series impedance and magnetising admittance of a two-winding transformer in per unit of the
/// system base, pandapower 2's default "t" model turned into a pi model (`_wye_delta`).
// the transformer's columns of pandapower's table, as its own formula names them
#[allow(clippy::too_many_arguments)]
fn trafo_rxy(
    sn_mva: f64,
    sn_trafo: f64,
    vk_percent: f64,
    vkr_percent: f64,
    pfe_kw: f64,
    i0_percent: f64,
    vn_trafo_lv: f64,
    vn_lv_bus: f64,
    parallel: f64,
) -> Result<(f64, f64, Complex64), String> {
    if !(sn_trafo > 0.0) {
        return Err(format!("sn_mva {sn_trafo} must be positive"));
    }
    let tap_lv = (vn_trafo_lv / vn_lv_bus).powi(2) * sn_mva;
    let z_sc = vk_percent / 100.0 / sn_trafo * tap_lv;
    let r_sc = vkr_percent / 100.0 / sn_trafo * tap_lv;
    let x_sq = z_sc * z_sc - r_sc * r_sc;
    if !(x_sq >= 0.0) {
        return Err(format!("vkr_percent {vkr_percent} exceeds vk_percent {vk_percent}"));
    }
    let mut r = r_sc / parallel;
    let mut x = z_sc.signum() * x_sq.sqrt() / parallel;
    if r == 0.0 && x == 0.0 {
        return Err("zero short-circuit impedance".into());
    }
    // magnetising admittance
    let base_r = vn_lv_bus * vn_lv_bus / sn_mva;
    let pfe = pfe_kw * 1e-3;
    let vnl_sq = vn_trafo_lv * vn_trafo_lv;
    let b_real = pfe / vnl_sq * base_r;
    let b_img = ((i0_percent / 100.0 * sn_trafo).powi(2) - pfe * pfe).max(0.0).sqrt() * base_r / vnl_sq;
    let mut y = (Complex64::new(0.0, -b_real) - b_img * i0_percent.signum()) / (vn_trafo_lv / vn_lv_bus).powi(2) * parallel;
    if y != Complex64::new(0.0, 0.0) {
        let za_star = Complex64::new(r, x) * 0.5;
        let zc_star = Complex64::new(0.0, -1.0) / y;
        let z_sum = za_star * za_star + 2.0 * za_star * zc_star;
        let zab = z_sum / zc_star;
        let zbc = z_sum / za_star;
        r = zab.re;
        x = zab.im;
        y = Complex64::new(0.0, -2.0) / zbc;
    }
    Ok((r, x, y))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trafo_without_losses_is_a_pure_reactance() {
        // case14 trafo 0: vk 2070.288 %, sn 9900 MVA, system base 100 MVA -> x = 0.20912 pu
        let (r, x, y) = trafo_rxy(100.0, 9900.0, 2070.288, 0.0, 0.0, 0.0, 14.0, 14.0, 1.0).unwrap();
        assert_eq!(r, 0.0);
        assert!((x - 0.20912).abs() < 1e-12);
        assert_eq!(y, Complex64::new(0.0, 0.0));
    }

    #[test]
    fn trafo_with_magnetising_branch_goes_through_wye_delta() {
        // pandapower's std type "160 MVA 380/110 kV" on a 1 MVA base
        let (r, x, y) = trafo_rxy(1.0, 160.0, 12.2, 0.25, 60.0, 0.06, 110.0, 110.0, 1.0).unwrap();
        // series impedance barely changes, the shunt branch gets conductance and inductive susceptance
        assert!((r - 0.25 / 100.0 / 160.0).abs() / r < 1e-2);
        assert!((x - (0.122f64.powi(2) - 0.0025f64.powi(2)).sqrt() / 160.0).abs() / x < 1e-2);
        let jy = Complex64::i() * y;
        assert!(jy.re > 0.0, "iron losses are a positive conductance: {jy}");
        assert!(jy.im < 0.0, "magnetising current is inductive: {jy}");
    }

    #[test]
    fn vkr_above_vk_is_rejected() {
        assert!(trafo_rxy(1.0, 100.0, 1.0, 2.0, 0.0, 0.0, 20.0, 20.0, 1.0).is_err());
    }
}
