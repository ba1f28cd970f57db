//! Helpers for the tests that compare with fixtures written by real Grid2Op + LightSim2Grid
//! (scripts under tools/reference/).
// each test binary uses only some of the helpers
#![allow(dead_code)]

use std::io::Read;
use std::path::PathBuf;

use serde_json::Value;

pub const ENVS: [&str; 4] = ["rte_case5_example", "l2rpn_case14_sandbox", "l2rpn_wcci_2020", "l2rpn_neurips_2020_track1"];

pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

pub fn env_dir(name: &str) -> PathBuf {
    repo_root().join("data").join(name)
}

/// A `.json.bz2` fixture from grid/tests/fixtures/.
pub fn fixture(name: &str) -> Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name);
    let file = std::fs::File::open(&path).unwrap_or_else(|e| panic!("{}: {e} (run tools/reference/*.py)", path.display()));
    let mut text = String::new();
    bzip2::read::BzDecoder::new(file).read_to_string(&mut text).unwrap();
    serde_json::from_str(&text).unwrap()
}

pub fn f64s(v: &Value) -> Vec<f64> {
    v.as_array().unwrap_or_else(|| panic!("not an array: {v}")).iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect()
}

pub fn usizes(v: &Value) -> Vec<usize> {
    v.as_array().unwrap().iter().map(|x| x.as_u64().unwrap() as usize).collect()
}

pub fn i32s(v: &Value) -> Vec<i32> {
    v.as_array().unwrap().iter().map(|x| x.as_i64().unwrap() as i32).collect()
}

pub fn strings(v: &Value) -> Vec<String> {
    v.as_array().unwrap().iter().map(|x| x.as_str().unwrap().to_string()).collect()
}

/// Largest |a - b| (NaN in the reference compares equal to 0 in ours, as Grid2Op zeroes them).
pub fn max_abs_diff(a: &[f64], b: &[f64]) -> (f64, usize) {
    assert_eq!(a.len(), b.len(), "length mismatch");
    let mut worst = (0.0, 0);
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let y = if y.is_nan() { 0.0 } else { *y };
        let d = (x - y).abs();
        if d > worst.0 || d.is_nan() {
            worst = (d, i);
        }
    }
    worst
}

/// The reconnecting agent the fixture scripts play in Grid2Op (tools/reference/seeds.py,
/// opponent.py): the first line out, out of cooldown and not in maintenance, reconnected.
pub fn reconnecting_action(net: &grid::Network, obs: &grid::Observation) -> grid::Action {
    match (0..net.n_line()).find(|&l| !obs.line_status[l] && obs.time_before_cooldown_line[l] == 0 && obs.time_next_maintenance[l] != 0) {
        Some(l) => grid::Action::do_nothing().set_line(net, l, 1),
        None => grid::Action::do_nothing(),
    }
}

/// The `data/` folder of the grid2op wheel that `GRIDAGENT_PYTHON` (default `.venv/bin/python`)
/// imports: the env folders Grid2Op ships.
pub fn wheel_data() -> PathBuf {
    let py = std::env::var("GRIDAGENT_PYTHON").unwrap_or_else(|_| repo_root().join(".venv/bin/python").display().to_string());
    let out = std::process::Command::new(&py)
        .args(["-c", "import grid2op, os; print(os.path.join(os.path.dirname(grid2op.__file__), 'data'))"])
        .output()
        .unwrap_or_else(|e| panic!("{py}: {e} (run scripts/test.sh, or set GRIDAGENT_PYTHON)"));
    assert!(out.status.success(), "{py} cannot import grid2op: {}", String::from_utf8_lossy(&out.stderr));
    PathBuf::from(String::from_utf8(out.stdout).unwrap().trim())
}
