//! Time series of an episode ("chronics"), read as Grid2Op's
//! `GridStateFromFileWithForecasts(WithMaintenance)` reads them: `;`-separated `.csv.bz2`
//! files whose header names the elements, values kept as float32, forecasts from the
//! `*_forecasted` twins, maintenance from `maintenance.csv.bz2` or drawn at random from
//! `maintenance_meta.json`, hazards, `start_datetime.info` and `time_interval.info`.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use chrono::{Datelike, Duration, NaiveDate, NaiveDateTime, Timelike};

use crate::error::EnvError;
use crate::network::Network;
use crate::numpy_random::{grid2op_maintenance_stream, RandomState};
use crate::series_cache::SeriesCache;

/// Scenarios of an environment: the sub-folders of `chronics/`, sorted by name as Grid2Op's
/// `Multifolder` does.
pub fn list_scenarios(env_dir: &Path) -> Result<Vec<String>, EnvError> {
    let dir = env_dir.join("chronics");
    let entries = std::fs::read_dir(&dir).map_err(|e| EnvError::io(&dir, e))?;
    let mut names: Vec<String> =
        entries.filter_map(|e| e.ok()).filter(|e| e.path().is_dir()).map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    if names.is_empty() {
        return Err(EnvError::format(&dir, "(folder)", "no scenario sub-folder"));
    }
    Ok(names)
}

/// A dense table of one kind of value per row and element (row-major).
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub n_rows: usize,
    pub n_cols: usize,
    pub data: Vec<f32>,
}

impl Series {
    pub fn row(&self, r: usize) -> &[f32] {
        &self.data[r * self.n_cols..(r + 1) * self.n_cols]
    }
    /// Rows 0, k, 2k, ...
    fn keep_every(&mut self, k: usize) {
        let rows = self.n_rows / k;
        let data: Vec<f32> = (0..rows).flat_map(|r| self.row(r * k).to_vec()).collect();
        self.data = data;
        self.n_rows = rows;
    }
    fn scale(&mut self, factor: f32) {
        for v in &mut self.data {
            *v *= factor;
        }
    }
}

/// The parameters of Grid2Op's random maintenance (`maintenance_meta.json`).
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct MaintenanceMeta {
    pub maintenance_starting_hour: f64,
    pub maintenance_ending_hour: f64,
    pub line_to_maintenance: Vec<String>,
    pub daily_proba_per_month_maintenance: Vec<f64>,
    pub max_daily_number_per_month_maintenance: Vec<i64>,
    /// Python weekday numbers (Monday = 0); Monday to Friday when absent.
    #[serde(default)]
    pub maintenance_day_of_week: Option<Vec<u32>>,
}

/// Where an episode's maintenance comes from.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum MaintenanceSource {
    /// `maintenance.csv.bz2` when present, else a random draw from `maintenance_meta.json`
    /// with the episode seed, else none.
    #[default]
    FromScenario,
    /// A schedule given explicitly (rows × lines, 1 = in maintenance), e.g. the one Grid2Op
    /// drew for a seed.
    File(PathBuf),
    /// No maintenance at all.
    None,
}

/// How to read one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct ChronicOptions {
    /// Seed of the random maintenance draw.
    pub seed: u64,
    pub maintenance: MaintenanceSource,
    /// Multiplies load p, load q and production p (forecasts too): 1.0 keeps the data.
    pub stress: f64,
}

impl Default for ChronicOptions {
    fn default() -> Self {
        ChronicOptions { seed: 0, maintenance: MaintenanceSource::FromScenario, stress: 1.0 }
    }
}

/// One scenario, with every per-element series already in the grid's element order.
#[derive(Debug, Clone)]
pub struct Chronic {
    pub name: String,
    pub path: PathBuf,
    pub n_rows: usize,
    pub load_p: Arc<Series>,
    pub load_q: Arc<Series>,
    pub prod_p: Arc<Series>,
    /// Voltage set-points in kV (`None`: keep grid.json's).
    pub prod_v: Option<Arc<Series>>,
    pub load_p_forecast: Option<Arc<Series>>,
    pub load_q_forecast: Option<Arc<Series>>,
    pub prod_p_forecast: Option<Arc<Series>>,
    pub prod_v_forecast: Option<Arc<Series>>,
    /// Per row and line: in maintenance at that row.
    pub maintenance: Vec<bool>,
    /// Per row and line, as Grid2Op computes them (steps until the next maintenance, 0
    /// during one, -1 if none; remaining / next duration).
    pub maintenance_time: Vec<i32>,
    pub maintenance_duration: Vec<i32>,
    pub hazards: Vec<bool>,
    pub hazard_duration: Vec<i32>,
    pub start: NaiveDateTime,
    pub interval_minutes: i64,
    n_line: usize,
}

impl Chronic {
    /// Read scenario `name` of the env folder `env_dir` for grid `net`, its files through `cache`.
    pub fn load(net: &Network, env_dir: &Path, name: &str, opts: &ChronicOptions, cache: &SeriesCache) -> Result<Chronic, EnvError> {
        let path = env_dir.join("chronics").join(name);
        if !path.is_dir() {
            return Err(EnvError::io(&path, std::io::Error::new(std::io::ErrorKind::NotFound, "no such scenario folder")));
        }
        let line_names: Vec<&str> = net.lines.iter().map(|l| l.name.as_str()).collect();
        let mut series = ScenarioSeries::read(net, &path, cache)?;
        let n_rows = series.load_p.n_rows;
        series.stress(&path, opts.stress)?;
        let start = read_start(&path)?;
        let interval_minutes = read_interval(&path)?;
        let n_line = net.n_line();
        let maintenance = read_maintenance(&path, opts, &line_names, n_rows, start, interval_minutes, cache)?;
        let hazards: Vec<bool> = match read_series(&path, "hazards", &line_names, cache)? {
            Some(s) => {
                check_rows(&path, "hazards", &s, n_rows)?;
                s.data.iter().map(|v| v.abs() >= 1e-7).collect()
            }
            None => vec![false; n_rows * n_line],
        };
        let has_hazard_file = path.join("hazards.csv.bz2").exists() || path.join("hazards.csv").exists();
        let (maintenance_time, maintenance_duration, hazard_duration) =
            line_counters(&maintenance, &hazards, has_hazard_file, n_rows, n_line);
        let ScenarioSeries { load_p, load_q, prod_p, prod_v, load_p_forecast, load_q_forecast, prod_p_forecast, prod_v_forecast } = series;
        Ok(Chronic {
            name: name.to_string(),
            path,
            n_rows,
            load_p,
            load_q,
            prod_p,
            prod_v,
            load_p_forecast,
            load_q_forecast,
            prod_p_forecast,
            prod_v_forecast,
            maintenance,
            maintenance_time,
            maintenance_duration,
            hazards,
            hazard_duration,
            start,
            interval_minutes,
            n_line,
        })
    }

    /// Steps of a full episode: every row after the first.
    pub fn max_steps(&self) -> usize {
        self.n_rows - 1
    }

    pub fn maintenance_row(&self, r: usize) -> &[bool] {
        &self.maintenance[r * self.n_line..(r + 1) * self.n_line]
    }
    pub fn hazards_row(&self, r: usize) -> &[bool] {
        &self.hazards[r * self.n_line..(r + 1) * self.n_line]
    }
    pub fn maintenance_time_row(&self, r: usize) -> &[i32] {
        &self.maintenance_time[r * self.n_line..(r + 1) * self.n_line]
    }
    pub fn maintenance_duration_row(&self, r: usize) -> &[i32] {
        &self.maintenance_duration[r * self.n_line..(r + 1) * self.n_line]
    }
    pub fn hazard_duration_row(&self, r: usize) -> &[i32] {
        &self.hazard_duration[r * self.n_line..(r + 1) * self.n_line]
    }

    /// Time stamp Grid2Op gives the observation of row `r` (the clock advances before a row
    /// is read, so row 0 is `start + interval`).
    pub fn datetime_of_row(&self, r: usize) -> NaiveDateTime {
        self.start + Duration::minutes(self.interval_minutes * (r as i64 + 1))
    }
}

/// Calendar fields of an observation, as Grid2Op fills them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Calendar {
    pub year: i32,
    pub month: i32,
    pub day: i32,
    pub hour_of_day: i32,
    pub minute_of_hour: i32,
    /// Monday = 0 (Python's `weekday()`).
    pub day_of_week: i32,
}

impl Calendar {
    pub fn of(t: NaiveDateTime) -> Calendar {
        Calendar {
            year: t.year(),
            month: t.month() as i32,
            day: t.day() as i32,
            hour_of_day: t.hour() as i32,
            minute_of_hour: t.minute() as i32,
            day_of_week: t.weekday().num_days_from_monday() as i32,
        }
    }

    pub fn datetime(&self) -> Option<NaiveDateTime> {
        NaiveDate::from_ymd_opt(self.year, self.month as u32, self.day as u32)?.and_hms_opt(
            self.hour_of_day as u32,
            self.minute_of_hour as u32,
            0,
        )
    }
}

/// The per-element series of a scenario, in the grid's element order.
struct ScenarioSeries {
    load_p: Arc<Series>,
    load_q: Arc<Series>,
    prod_p: Arc<Series>,
    prod_v: Option<Arc<Series>>,
    load_p_forecast: Option<Arc<Series>>,
    load_q_forecast: Option<Arc<Series>>,
    prod_p_forecast: Option<Arc<Series>>,
    prod_v_forecast: Option<Arc<Series>>,
}

impl ScenarioSeries {
    /// Every series of the folder `path` (load_p, load_q and prod_p are required), each
    /// forecast kept at horizon 1, all with load_p's rows (at least 2).
    fn read(net: &Network, path: &Path, cache: &SeriesCache) -> Result<ScenarioSeries, EnvError> {
        let load_names: Vec<&str> = net.loads.iter().map(|l| l.name.as_str()).collect();
        let gen_names: Vec<&str> = net.gens.iter().map(|g| g.name.as_str()).collect();
        let req = |stem: &str, names: &[&str]| -> Result<Arc<Series>, EnvError> {
            read_series(path, stem, names, cache)?.ok_or_else(|| {
                EnvError::io(path.join(format!("{stem}.csv.bz2")), std::io::Error::new(std::io::ErrorKind::NotFound, "missing"))
            })
        };
        let mut series = ScenarioSeries {
            load_p: req("load_p", &load_names)?,
            load_q: req("load_q", &load_names)?,
            prod_p: req("prod_p", &gen_names)?,
            prod_v: read_series(path, "prod_v", &gen_names, cache)?,
            load_p_forecast: read_series(path, "load_p_forecasted", &load_names, cache)?,
            load_q_forecast: read_series(path, "load_q_forecasted", &load_names, cache)?,
            prod_p_forecast: read_series(path, "prod_p_forecasted", &gen_names, cache)?,
            prod_v_forecast: read_series(path, "prod_v_forecasted", &gen_names, cache)?,
        };
        series.keep_first_horizon();
        series.check_rows(path)?;
        Ok(series)
    }

    /// A forecast of several horizons (config.py's `h_forecast`, l2rpn_idf_2023: 12) has one
    /// row per step and horizon, time-major: the horizon-1 forecast is every k-th row.
    fn keep_first_horizon(&mut self) {
        let n_rows = self.load_p.n_rows;
        for s in [&mut self.load_p_forecast, &mut self.load_q_forecast, &mut self.prod_p_forecast, &mut self.prod_v_forecast]
            .into_iter()
            .flatten()
        {
            if s.n_rows > n_rows && n_rows > 0 && s.n_rows % n_rows == 0 {
                let k = s.n_rows / n_rows;
                Arc::make_mut(s).keep_every(k);
            }
        }
    }

    /// Every series must have load_p's rows, and a scenario at least 2.
    fn check_rows(&self, path: &Path) -> Result<(), EnvError> {
        let n_rows = self.load_p.n_rows;
        for (stem, s) in [
            ("load_q", Some(&self.load_q)),
            ("prod_p", Some(&self.prod_p)),
            ("prod_v", self.prod_v.as_ref()),
            ("load_p_forecasted", self.load_p_forecast.as_ref()),
            ("load_q_forecasted", self.load_q_forecast.as_ref()),
            ("prod_p_forecasted", self.prod_p_forecast.as_ref()),
            ("prod_v_forecasted", self.prod_v_forecast.as_ref()),
        ] {
            if let Some(s) = s {
                check_rows(path, stem, s, n_rows)?;
            }
        }
        if n_rows < 2 {
            return Err(EnvError::format(path.join("load_p.csv.bz2"), "(rows)", "a scenario needs at least 2 rows"));
        }
        Ok(())
    }

    /// Multiplies load p, load q and production p, forecasts too, by `factor` (1: unchanged).
    fn stress(&mut self, path: &Path, factor: f64) -> Result<(), EnvError> {
        if factor != 1.0 {
            if !(factor.is_finite() && factor > 0.0) {
                return Err(EnvError::format(path, "stress", format!("factor {} must be positive", factor)));
            }
            let f = factor as f32;
            for s in [&mut self.load_p, &mut self.load_q, &mut self.prod_p] {
                Arc::make_mut(s).scale(f);
            }
            for s in [&mut self.load_p_forecast, &mut self.load_q_forecast, &mut self.prod_p_forecast].into_iter().flatten() {
                Arc::make_mut(s).scale(f);
            }
        }
        Ok(())
    }
}

/// The maintenance schedule (rows × lines) `opts.maintenance` asks for: a given file, none,
/// or the scenario's `maintenance.csv.bz2`, else a draw from its `maintenance_meta.json`.
fn read_maintenance(
    path: &Path,
    opts: &ChronicOptions,
    line_names: &[&str],
    n_rows: usize,
    start: NaiveDateTime,
    interval_minutes: i64,
    cache: &SeriesCache,
) -> Result<Vec<bool>, EnvError> {
    let n_line = line_names.len();
    Ok(match &opts.maintenance {
        MaintenanceSource::None => vec![false; n_rows * n_line],
        MaintenanceSource::File(file) => read_flags(file, line_names, n_rows)?,
        MaintenanceSource::FromScenario => {
            if let Some(s) = read_series(path, "maintenance", line_names, cache)? {
                check_rows(path, "maintenance", &s, n_rows)?;
                s.data.iter().map(|v| v.abs() >= 1e-7).collect()
            } else if path.join("maintenance_meta.json").exists() {
                let meta_path = path.join("maintenance_meta.json");
                let text = std::fs::read_to_string(&meta_path).map_err(|e| EnvError::io(&meta_path, e))?;
                let meta: MaintenanceMeta =
                    serde_json::from_str(&text).map_err(|e| EnvError::format(&meta_path, "(document)", e.to_string()))?;
                // the stream Grid2Op draws from after env.seed(seed) and reset
                let mut rng = grid2op_maintenance_stream(opts.seed).map_err(|msg| EnvError::format(&meta_path, "(seed)", msg))?;
                generate_maintenance(&meta, line_names, n_rows, start, interval_minutes, &mut rng)
                    .map_err(|msg| EnvError::format(&meta_path, "line_to_maintenance", msg))?
            } else {
                vec![false; n_rows * n_line]
            }
        }
    })
}

/// Grid2Op's counters per row and line (rows × lines): steps to the next maintenance, its
/// duration, and the hazards' remaining duration (-1 everywhere without a hazards file).
fn line_counters(
    maintenance: &[bool],
    hazards: &[bool],
    has_hazard_file: bool,
    n_rows: usize,
    n_line: usize,
) -> (Vec<i32>, Vec<i32>, Vec<i32>) {
    let mut maintenance_time = vec![0i32; n_rows * n_line];
    let mut maintenance_duration = vec![0i32; n_rows * n_line];
    let mut hazard_duration = vec![if has_hazard_file { 0 } else { -1 }; n_rows * n_line];
    let mut col = vec![false; n_rows];
    for l in 0..n_line {
        for r in 0..n_rows {
            col[r] = maintenance[r * n_line + l];
        }
        let t = maintenance_time_1d(&col);
        let d = maintenance_duration_1d(&col);
        for r in 0..n_rows {
            maintenance_time[r * n_line + l] = t[r];
            maintenance_duration[r * n_line + l] = d[r];
        }
        if has_hazard_file {
            for r in 0..n_rows {
                col[r] = hazards[r * n_line + l];
            }
            let h = hazard_duration_1d(&col);
            for r in 0..n_rows {
                hazard_duration[r * n_line + l] = h[r];
            }
        }
    }
    (maintenance_time, maintenance_duration, hazard_duration)
}

fn check_rows(path: &Path, stem: &str, s: &Series, n_rows: usize) -> Result<(), EnvError> {
    if s.n_rows != n_rows {
        return Err(EnvError::format(path.join(format!("{stem}.csv.bz2")), "(rows)", format!("{} rows, load_p has {n_rows}", s.n_rows)));
    }
    Ok(())
}

/// `stem.csv.bz2` (or `stem.csv`) of `dir` with its columns put in `names` order; `None`
/// when neither file exists.
fn read_series(dir: &Path, stem: &str, names: &[&str], cache: &SeriesCache) -> Result<Option<Arc<Series>>, EnvError> {
    let bz = dir.join(format!("{stem}.csv.bz2"));
    let plain = dir.join(format!("{stem}.csv"));
    let path = if bz.exists() {
        bz
    } else if plain.exists() {
        plain
    } else {
        return Ok(None);
    };
    cache.get_or_read(&path, names, || parse_series(&path, &read_text(&path)?, names)).map(Some)
}

/// A file's text, decompressed when it ends in `.bz2`.
fn read_text(path: &Path) -> Result<String, EnvError> {
    if path.extension().is_some_and(|e| e == "bz2") {
        let file = std::fs::File::open(path).map_err(|e| EnvError::io(path, e))?;
        let mut text = String::new();
        bzip2::read::BzDecoder::new(file).read_to_string(&mut text).map_err(|e| EnvError::io(path, e))?;
        Ok(text)
    } else {
        std::fs::read_to_string(path).map_err(|e| EnvError::io(path, e))
    }
}

fn parse_series(path: &Path, text: &str, names: &[&str]) -> Result<Series, EnvError> {
    let mut rdr = csv::ReaderBuilder::new().delimiter(b';').trim(csv::Trim::All).from_reader(text.as_bytes());
    let header = rdr.headers().map_err(|e| EnvError::format(path, "(header)", e.to_string()))?.clone();
    // column of the file holding each element
    let cols: Vec<usize> = names
        .iter()
        .map(|n| header.iter().position(|h| h == *n).ok_or_else(|| EnvError::format(path, *n, "no column for this element")))
        .collect::<Result<_, _>>()?;
    let mut data = Vec::new();
    let mut n_rows = 0;
    for (r, rec) in rdr.records().enumerate() {
        let rec = rec.map_err(|e| EnvError::format(path, format!("row {}", r + 1), e.to_string()))?;
        for (k, &c) in cols.iter().enumerate() {
            let cell = rec.get(c).unwrap_or("");
            let v: f32 = cell.parse().map_err(|_| EnvError::format(path, names[k], format!("row {}: `{cell}` is not a number", r + 1)))?;
            data.push(v);
        }
        n_rows += 1;
    }
    Ok(Series { n_rows, n_cols: names.len(), data })
}

fn read_flags(path: &Path, names: &[&str], n_rows: usize) -> Result<Vec<bool>, EnvError> {
    let s = parse_series(path, &read_text(path)?, names)?;
    if s.n_rows != n_rows {
        return Err(EnvError::format(path, "(rows)", format!("{} rows, the scenario has {n_rows}", s.n_rows)));
    }
    Ok(s.data.iter().map(|v| v.abs() >= 1e-7).collect())
}

fn read_start(dir: &Path) -> Result<NaiveDateTime, EnvError> {
    let path = dir.join("start_datetime.info");
    if !path.exists() {
        // Grid2Op's default start
        return Ok(NaiveDate::from_ymd_opt(2019, 1, 1).unwrap().and_hms_opt(0, 0, 0).unwrap());
    }
    let text = std::fs::read_to_string(&path).map_err(|e| EnvError::io(&path, e))?;
    let t = text.trim();
    NaiveDateTime::parse_from_str(t, "%Y-%m-%d %H:%M")
        .or_else(|_| NaiveDate::parse_from_str(t, "%Y-%m-%d").map(|d| d.and_hms_opt(0, 0, 0).unwrap()))
        .map_err(|_| EnvError::format(&path, "start_datetime", format!("`{t}` is not \"%Y-%m-%d %H:%M\"")))
}

fn read_interval(dir: &Path) -> Result<i64, EnvError> {
    let path = dir.join("time_interval.info");
    if !path.exists() {
        return Ok(5);
    }
    let text = std::fs::read_to_string(&path).map_err(|e| EnvError::io(&path, e))?;
    let t = text.trim();
    let bad = || EnvError::format(&path, "time_interval", format!("`{t}` is not \"%H:%M\""));
    let (h, m) = t.split_once(':').ok_or_else(bad)?;
    let minutes = h.trim().parse::<i64>().map_err(|_| bad())? * 60 + m.trim().parse::<i64>().map_err(|_| bad())?;
    if minutes <= 0 {
        return Err(bad());
    }
    Ok(minutes)
}

/// Grid2Op's `GridValue.get_maintenance_time_1d`, quirks included (a maintenance that starts
/// at row 0 is not seen as a start).
pub fn maintenance_time_1d(m: &[bool]) -> Vec<i32> {
    let (start, end) = starts_ends(m);
    let mut res = vec![-9999999; m.len()];
    let mut prev = 0usize;
    for (&b, &e) in start.iter().zip(end.iter()) {
        for (k, r) in (prev..b).enumerate() {
            res[r] = (b - prev - k) as i32;
        }
        for r in b..e.min(m.len()) {
            res[r] = 0;
        }
        prev = e;
    }
    for r in res.iter_mut().skip(prev) {
        *r = -1;
    }
    res
}

/// Grid2Op's `GridValue.get_maintenance_duration_1d`.
pub fn maintenance_duration_1d(m: &[bool]) -> Vec<i32> {
    let (start, end) = starts_ends(m);
    let mut res = vec![-9999999; m.len()];
    let mut prev = 0usize;
    for (&b, &e) in start.iter().zip(end.iter()) {
        let len = e as i64 - b as i64;
        for r in prev..b {
            res[r] = len as i32;
        }
        for (k, r) in (b..e.min(m.len())).enumerate() {
            res[r] = (len - k as i64) as i32;
        }
        prev = e;
    }
    for r in res.iter_mut().skip(prev) {
        *r = 0;
    }
    res
}

/// Grid2Op's `GridValue.get_hazard_duration_1d`.
pub fn hazard_duration_1d(h: &[bool]) -> Vec<i32> {
    let (start, end) = starts_ends(h);
    let mut res = vec![-9999999; h.len()];
    let mut prev = 0usize;
    for (&b, &e) in start.iter().zip(end.iter()) {
        for r in prev..b {
            res[r] = 0;
        }
        let len = e as i64 - b as i64;
        for (k, r) in (b..e.min(h.len())).enumerate() {
            res[r] = (len - k as i64) as i32;
        }
        prev = e;
    }
    for r in res.iter_mut().skip(prev) {
        *r = 0;
    }
    res
}

/// numpy: `a = diff(concat(m, [0, 0]))`, starts where a == 1 (+1), ends where a == -1 (+1).
fn starts_ends(m: &[bool]) -> (Vec<usize>, Vec<usize>) {
    let mut ext: Vec<i32> = m.iter().map(|&b| b as i32).collect();
    ext.extend_from_slice(&[0, 0]);
    let mut start = Vec::new();
    let mut end = Vec::new();
    for i in 0..ext.len() - 1 {
        match ext[i + 1] - ext[i] {
            1 => start.push(i + 1),
            -1 => end.push(i + 1),
            _ => {}
        }
    }
    (start, end)
}

/// How random maintenance is drawn from a seed (part of the score cache's key).
pub const MAINTENANCE_DRAW: &str = "grid2op-1.12-numpy-legacy-mt19937";

/// Grid2Op's random maintenance (`GridStateFromFileWithForecastsWithMaintenance`): on each
/// maintenance weekday but the last day of data, each candidate line enters maintenance
/// between the two hours with the month's daily probability, at most the month's number of
/// lines per day. The same draws from the same stream (numpy's legacy `RandomState`): for the
/// generator of [`grid2op_maintenance_stream`]`(seed)`, the schedule Grid2Op draws after
/// `env.seed(seed)` for a whole scenario.
pub fn generate_maintenance(
    meta: &MaintenanceMeta,
    line_names: &[&str],
    n_rows: usize,
    start: NaiveDateTime,
    interval_minutes: i64,
    rng: &mut RandomState,
) -> Result<Vec<bool>, String> {
    let n_line = line_names.len();
    let mut res = vec![false; n_rows * n_line];
    let candidates: Vec<usize> = (0..n_line).filter(|&l| meta.line_to_maintenance.iter().any(|n| n == line_names[l])).collect();
    if candidates.is_empty() {
        return Ok(res);
    }
    if let Some(n) = meta.line_to_maintenance.iter().find(|n| !line_names.contains(&n.as_str())) {
        return Err(format!("line `{n}` is not in the grid"));
    }
    if meta.daily_proba_per_month_maintenance.len() != 12 || meta.max_daily_number_per_month_maintenance.len() != 12 {
        return Err("monthly tables must have 12 entries".into());
    }
    let days: Vec<NaiveDate> = {
        let mut d: Vec<NaiveDate> = (0..n_rows).map(|r| (start + Duration::minutes(interval_minutes * r as i64)).date()).collect();
        d.dedup();
        d.pop();
        d
    };
    let weekdays: Vec<u32> = meta.maintenance_day_of_week.clone().unwrap_or_else(|| (0..5).collect());
    let rows_per_day = (24 * 60 / interval_minutes) as usize;
    let beg = (meta.maintenance_starting_hour * 60.0 / interval_minutes as f64) as usize;
    let end = (meta.maintenance_ending_hour * 60.0 / interval_minutes as f64) as usize;
    for (day_idx, day) in days.iter().enumerate() {
        if !weekdays.contains(&day.weekday().num_days_from_monday()) {
            continue;
        }
        let month = day.month() as usize - 1;
        let p = meta.daily_proba_per_month_maintenance[month];
        let max_n = meta.max_daily_number_per_month_maintenance[month].max(0) as usize;
        let drawn = rng.choice_bernoulli(p, candidates.len());
        let mut chosen: Vec<usize> = candidates.iter().zip(&drawn).filter(|(_, d)| **d).map(|(l, _)| *l).collect();
        if chosen.len() > max_n {
            // as Grid2Op: `choice(n, replace=False, size=n - max)` of the drawn lines are dropped
            let dropped = rng.choice_without_replacement(chosen.len(), chosen.len() - max_n);
            chosen = chosen.iter().enumerate().filter(|(k, _)| !dropped.contains(k)).map(|(_, l)| *l).collect();
        }
        for &l in &chosen {
            for r in (day_idx * rows_per_day + beg)..(day_idx * rows_per_day + end).min((day_idx + 1) * rows_per_day) {
                if r < n_rows {
                    res[r * n_line + l] = true;
                }
            }
        }
    }
    Ok(res)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b(v: &[i32]) -> Vec<bool> {
        v.iter().map(|&x| x != 0).collect()
    }

    #[test]
    fn maintenance_vectors_match_grid2op_docstrings() {
        let m = b(&[0, 0, 0, 0, 0, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(maintenance_time_1d(&m), vec![5, 4, 3, 2, 1, 0, 0, 0, -1, -1, -1, -1, -1, -1, -1, -1]);
        assert_eq!(maintenance_duration_1d(&m), vec![3, 3, 3, 3, 3, 3, 2, 1, 0, 0, 0, 0, 0, 0, 0, 0]);
        let m = b(&[0, 0, 0, 0, 0, 1, 1, 1, 0, 0, 0, 0, 1, 1, 0, 0, 0]);
        assert_eq!(maintenance_time_1d(&m), vec![5, 4, 3, 2, 1, 0, 0, 0, 4, 3, 2, 1, 0, 0, -1, -1, -1]);
        assert_eq!(maintenance_duration_1d(&m), vec![3, 3, 3, 3, 3, 3, 2, 1, 2, 2, 2, 2, 2, 1, 0, 0, 0]);
        let h = b(&[0, 0, 0, 0, 0, 1, 1, 1, 0, 0, 0, 0, 1, 1, 0, 0, 0]);
        assert_eq!(hazard_duration_1d(&h), vec![0, 0, 0, 0, 0, 3, 2, 1, 0, 0, 0, 0, 2, 1, 0, 0, 0]);
        assert_eq!(maintenance_time_1d(&[false; 4]), vec![-1; 4]);
    }

    #[test]
    fn random_maintenance_is_seeded_and_within_the_window() {
        let meta = MaintenanceMeta {
            maintenance_starting_hour: 9.0,
            maintenance_ending_hour: 17.0,
            line_to_maintenance: vec!["a".into(), "c".into()],
            daily_proba_per_month_maintenance: vec![1.0; 12],
            max_daily_number_per_month_maintenance: vec![1; 12],
            maintenance_day_of_week: None,
        };
        let names = ["a", "b", "c"];
        let start = NaiveDate::from_ymd_opt(2012, 4, 2).unwrap().and_hms_opt(0, 0, 0).unwrap(); // a Monday
        let rows = 288 * 3;
        let draw = |seed| generate_maintenance(&meta, &names, rows, start, 5, &mut grid2op_maintenance_stream(seed).unwrap()).unwrap();
        let a = draw(1);
        assert_eq!(a, draw(1));
        for r in 0..rows {
            let minute = (r % 288) * 5;
            let in_window = (9 * 60..17 * 60).contains(&minute) && r < 288 * 2;
            let n: usize = (0..3).map(|l| a[r * 3 + l] as usize).sum();
            assert!(!a[r * 3 + 1], "line b is not a candidate");
            assert_eq!(n, in_window as usize, "row {r}: one line a day in the window, none on the last day");
        }
    }
}
