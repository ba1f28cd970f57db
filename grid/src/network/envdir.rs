//! A Grid2Op environment folder: `grid.json`, `prods_charac.csv`, and the thermal limits of
//! `config.py`.

use std::path::Path;

use super::config_py::ConfigClasses;
use super::pandapower::read_grid_json;
use super::{Layout, Network};
use crate::error::EnvError;

/// The files [`Network::from_env_dir`] reads.
pub const ENV_FILES: [&str; 4] = ["grid.json", "prods_charac.csv", "config.py", "storage_units_charac.csv"];

impl Network {
    /// Read the grid of a Grid2Op environment folder: element order, names and layout as
    /// Grid2Op builds them, thermal limits from `config.py` (else the backend defaults),
    /// generator characteristics from `prods_charac.csv`.
    pub fn from_env_dir(dir: impl AsRef<Path>) -> Result<Network, EnvError> {
        let dir = dir.as_ref();
        if !dir.is_dir() {
            return Err(EnvError::io(dir, std::io::Error::new(std::io::ErrorKind::NotFound, "not a directory")));
        }
        let grid_path = dir.join("grid.json");
        let pp = read_grid_json(&grid_path)?;
        let slack: Vec<usize> = pp.gens.iter().enumerate().filter(|(_, g)| g.slack).map(|(i, _)| i).collect();
        let slack_gen = match slack.as_slice() {
            [s, ..] => *s,
            [] => {
                return Err(EnvError::format(
                    &grid_path,
                    "gen.slack",
                    "no generator is marked as slack (an ext_grid alone is not supported)",
                ))
            }
        };
        let name = dir
            .canonicalize()
            .ok()
            .and_then(|p| p.file_name().map(|s| s.to_string_lossy().into_owned()))
            .unwrap_or_else(|| dir.display().to_string());
        let mut net = Network {
            name,
            sn_mva: pp.sn_mva,
            f_hz: pp.f_hz,
            sub_names: pp.sub_names,
            sub_vn_kv: pp.bus_vn_kv,
            lines: pp.lines,
            gens: pp.gens,
            loads: pp.loads,
            shunts: pp.shunts,
            storages: pp.storages,
            slack_gen,
            thermal_limit_a: pp.default_thermal_limit_a,
            layout: Layout::build(0, &[], &[], &[], &[]),
            topo_elements: Vec::new(),
            redispatching: false,
            unit_commitment_data: false,
        }
        .finish();
        let all_columns = read_prods_charac(&dir.join("prods_charac.csv"), &mut net)?;
        net.unit_commitment_data = all_columns;
        if net.n_storage() > 0 {
            read_storage_charac(&dir.join("storage_units_charac.csv"), &mut net)?;
        }
        let config = dir.join("config.py");
        if config.exists() {
            let text = std::fs::read_to_string(&config).map_err(|e| EnvError::io(&config, e))?;
            if let Some(limits) = parse_thermal_limits(&text, &net).map_err(|msg| EnvError::format(&config, "thermal_limits", msg))? {
                net.thermal_limit_a = limits;
            }
            net.redispatching =
                all_columns && ConfigClasses::from_config_text(&text).action.as_deref().is_some_and(action_class_redispatches);
        }
        if let Some((l, v)) = net.thermal_limit_a.iter().enumerate().find(|(_, v)| !(**v > 0.0)) {
            return Err(EnvError::format(dir.join("config.py"), "thermal_limits", format!("line {l}: limit {v} must be positive")));
        }
        Ok(net)
    }
}

/// A per-element characteristics CSV (`prods_charac.csv`, `storage_units_charac.csv`), read as
/// Grid2Op reads them: columns by header, each row matched to an element by its `name` column,
/// every element given by some row. `columns` finds the columns the caller reads in the
/// headers; `row_fn(columns, element, row, record)` reads one row (`row` counts from 1, for
/// error messages).
fn read_charac_rows<C>(
    path: &Path,
    what: &str,
    names: &[&str],
    columns: impl FnOnce(&csv::StringRecord) -> Result<C, EnvError>,
    mut row_fn: impl FnMut(&C, usize, usize, &csv::StringRecord) -> Result<(), EnvError>,
) -> Result<(), EnvError> {
    let file = std::fs::File::open(path).map_err(|e| EnvError::io(path, e))?;
    let mut rdr = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(file);
    let headers = rdr.headers().map_err(|e| EnvError::format(path, "(header)", e.to_string()))?.clone();
    let c_name = column(path, &headers, "name")?;
    let cols = columns(&headers)?;
    let mut seen = vec![false; names.len()];
    for (row, rec) in rdr.records().enumerate() {
        let row = row + 1;
        let rec = rec.map_err(|e| EnvError::format(path, format!("row {row}"), e.to_string()))?;
        let name = rec.get(c_name).unwrap_or("");
        let Some(k) = names.iter().position(|n| *n == name) else {
            return Err(EnvError::format(path, "name", format!("row {row}: {what} `{name}` is not in grid.json")));
        };
        row_fn(&cols, k, row, &rec)?;
        seen[k] = true;
    }
    if let Some(k) = seen.iter().position(|s| !s) {
        return Err(EnvError::format(path, "name", format!("{what} `{}` has no row", names[k])));
    }
    Ok(())
}

/// The index of a column of a characteristics CSV, or an error naming it.
fn column(path: &Path, headers: &csv::StringRecord, name: &str) -> Result<usize, EnvError> {
    headers.iter().position(|h| h == name).ok_or_else(|| EnvError::format(path, name, "missing column"))
}

/// Whether the action class config.py names takes `redispatch` (Grid2Op's `authorized_keys`):
/// `PlayableAction` and the competitions' classes built on it, the `*Dispatch*` classes and
/// `CompleteAction`; not `TopologyAction` and the other topology-only classes.
fn action_class_redispatches(class: &str) -> bool {
    class.contains("Dispatch")
        || matches!(
            class,
            "PlayableAction"
                | "CompleteAction"
                | "ActionWCCI2020"
                | "ActionNeurips2020"
                | "ActionICAPS2021"
                | "ActionIDF2023"
                | "ActionWCCI2022"
        )
}

/// Reads the generator characteristics; returns whether every column Grid2Op needs for
/// redispatching is there.
fn read_prods_charac(path: &Path, net: &mut Network) -> Result<bool, EnvError> {
    const OPTIONAL: [&str; 7] =
        ["max_ramp_up", "max_ramp_down", "min_up_time", "min_down_time", "marginal_cost", "start_cost", "shut_down_cost"];
    let names: Vec<String> = net.gens.iter().map(|g| g.name.clone()).collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let columns = |h: &csv::StringRecord| -> Result<_, EnvError> {
        let optional: Vec<Option<usize>> = OPTIONAL.iter().map(|n| h.iter().position(|x| x == *n)).collect();
        Ok((column(path, h, "type")?, column(path, h, "Pmax")?, column(path, h, "Pmin")?, optional))
    };
    let gens = &mut net.gens;
    let mut all_columns = false;
    let columns = |h: &csv::StringRecord| -> Result<_, EnvError> {
        let c = columns(h)?;
        all_columns = c.3.iter().all(Option::is_some);
        Ok(c)
    };
    read_charac_rows(path, "generator", &names, columns, |(c_type, c_pmax, c_pmin, c_opt), g, row, rec| {
        let num = |c: usize, field: &str| -> Result<f64, EnvError> {
            let s = rec.get(c).unwrap_or("");
            if s.is_empty() {
                return Ok(f64::NAN);
            }
            s.parse::<f64>().map_err(|_| EnvError::format(path, field, format!("row {row}: `{s}` is not a number")))
        };
        let gen = &mut gens[g];
        gen.gen_type = rec.get(*c_type).unwrap_or("").to_string();
        gen.pmax = num(*c_pmax, "Pmax")?;
        gen.pmin = num(*c_pmin, "Pmin")?;
        let mut vals = [f64::NAN; 7];
        for (k, c) in c_opt.iter().enumerate() {
            if let Some(c) = c {
                vals[k] = num(*c, OPTIONAL[k])?;
            }
        }
        // Grid2Op fills missing ramps / times / costs with 0
        let z = |v: f64| if v.is_finite() { v } else { 0.0 };
        gen.max_ramp_up = z(vals[0]);
        gen.max_ramp_down = z(vals[1]);
        gen.min_up_time = z(vals[2]);
        gen.min_down_time = z(vals[3]);
        gen.marginal_cost = z(vals[4]);
        gen.start_cost = z(vals[5]);
        gen.shut_down_cost = z(vals[6]);
        Ok(())
    })?;
    Ok(all_columns)
}

/// Every storage unit's row: capacity, least charge and loss (what the simulator uses), and
/// the rest Grid2Op's spaces describe. As in Grid2Op, the loss (0) and the efficiencies (1)
/// may be left out.
fn read_storage_charac(path: &Path, net: &mut Network) -> Result<(), EnvError> {
    const MANDATORY: [&str; 3] = ["max_p_prod", "max_p_absorb", "marginal_cost"];
    const OPTIONAL: [(&str, f64); 3] = [("power_loss", 0.0), ("charging_efficiency", 1.0), ("discharging_efficiency", 1.0)];
    let names: Vec<String> = net.storages.iter().map(|s| s.name.clone()).collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let columns = |h: &csv::StringRecord| -> Result<_, EnvError> {
        let mandatory: Vec<usize> = MANDATORY.iter().map(|n| column(path, h, n)).collect::<Result<_, _>>()?;
        let optional: Vec<Option<usize>> = OPTIONAL.iter().map(|(n, _)| h.iter().position(|x| x == *n)).collect();
        Ok((column(path, h, "Emax")?, column(path, h, "Emin")?, column(path, h, "type")?, mandatory, optional))
    };
    let storages = &mut net.storages;
    read_charac_rows(path, "storage unit", &names, columns, |(c_emax, c_emin, c_type, c_mandatory, c_optional), s, row, rec| {
        let (c_emax, c_emin) = (*c_emax, *c_emin);
        let num = |c: usize, field: &str| -> Result<f64, EnvError> {
            let t = rec.get(c).unwrap_or("");
            match t.parse::<f64>() {
                Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
                _ => Err(EnvError::format(path, field, format!("row {row}: `{t}` is not a non-negative number"))),
            }
        };
        let st = &mut storages[s];
        st.emax = num(c_emax, "Emax")?;
        st.emin = num(c_emin, "Emin")?;
        st.storage_type = rec.get(*c_type).unwrap_or("").to_string();
        let m: Vec<f64> = c_mandatory.iter().zip(MANDATORY).map(|(c, n)| num(*c, n)).collect::<Result<_, _>>()?;
        let o: Vec<f64> =
            c_optional.iter().zip(OPTIONAL).map(|(c, (n, default))| c.map_or(Ok(default), |c| num(c, n))).collect::<Result<_, _>>()?;
        (st.max_p_prod, st.max_p_absorb, st.marginal_cost) = (m[0], m[1], m[2]);
        (st.loss_mw, st.charging_efficiency, st.discharging_efficiency) = (o[0], o[1], o[2]);
        Ok(())
    })
}

/// The `"thermal_limits"` entry of a Grid2Op `config.py`: `None`, a list of numbers in line
/// order, or a dict from line name to limit. `Ok(None)` when absent or `None`.
pub(crate) fn parse_thermal_limits(text: &str, net: &Network) -> Result<Option<Vec<f64>>, String> {
    let key = ["\"thermal_limits\"", "'thermal_limits'"].iter().find_map(|k| text.find(k).map(|i| i + k.len()));
    let Some(mut i) = key else { return Ok(None) };
    let bytes = text.as_bytes();
    while i < bytes.len() && (bytes[i] as char).is_whitespace() {
        i += 1;
    }
    if i >= bytes.len() || bytes[i] != b':' {
        return Err("expected `:` after the key".into());
    }
    i += 1;
    while i < bytes.len() && (bytes[i] as char).is_whitespace() {
        i += 1;
    }
    let mut rest = &text[i..];
    if rest.starts_with("None") {
        return Ok(None);
    }
    // a name bound to a literal earlier in the file (`th_lim = [...]`, l2rpn_idf_2023)
    let ident = rest.find(|c: char| !(c.is_alphanumeric() || c == '_')).unwrap_or(rest.len());
    if ident > 0 {
        let name = &rest[..ident];
        rest = super::config_py::resolve(text, name).trim_start();
        if rest == name {
            return Err(format!("`{name}` is not bound to a list or a dict in config.py"));
        }
    }
    let (open, close) = match rest.chars().next() {
        Some('[') => ('[', ']'),
        Some('{') => ('{', '}'),
        _ => return Err("expected a list, a dict or None".into()),
    };
    let end = rest.find(close).ok_or("unterminated literal")?;
    let body = &rest[1..end];
    let strip = |s: &str| -> String { s.lines().map(|l| l.split('#').next().unwrap_or("")).collect::<Vec<_>>().join("\n") };
    let body = strip(body);
    let items: Vec<&str> = body.split(',').map(str::trim).filter(|s| !s.is_empty()).collect();
    let parse = |s: &str| s.parse::<f64>().map_err(|_| format!("`{s}` is not a number"));
    let limits = if open == '[' {
        let v = items.iter().map(|s| parse(s)).collect::<Result<Vec<_>, _>>()?;
        if v.len() != net.n_line() {
            return Err(format!("{} values for {} lines", v.len(), net.n_line()));
        }
        v
    } else {
        let mut v = vec![f64::NAN; net.n_line()];
        for item in items {
            let (k, val) = item.split_once(':').ok_or_else(|| format!("`{item}` is not `name: value`"))?;
            let k = k.trim().trim_matches(|c| c == '"' || c == '\'');
            let l = net.lines.iter().position(|l| l.name == k).ok_or_else(|| format!("unknown line `{k}`"))?;
            v[l] = parse(val.trim())?;
        }
        if let Some(l) = v.iter().position(|x| x.is_nan()) {
            return Err(format!("no limit for line `{}`", net.lines[l].name));
        }
        v
    };
    Ok(Some(limits))
}
