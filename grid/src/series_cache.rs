//! Parsed time-series files kept across resets. Decompressing and parsing a scenario's
//! `.csv.bz2` files is most of a reset (a WCCI week: 176 ms), and a training loop or a
//! Gymnasium env replays the same scenarios with new seeds; Grid2Op reads them again each
//! time unless asked (`MultifolderWithCache`).
//!
//! Files are admitted while the byte budget lasts, then read each time: a loop over more
//! scenarios than fit keeps a fixed share of them cached, where least-recently-used eviction
//! would keep none. A file whose size or modification time changed is read again.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::SystemTime;

use crate::chronics::Series;
use crate::error::EnvError;

/// The budget when `GRIDAGENT_SCENARIO_CACHE_MB` is unset: about 50 WCCI weeks.
pub const DEFAULT_BUDGET_MB: usize = 512;

pub struct SeriesCache {
    budget_bytes: usize,
    state: Mutex<State>,
}

#[derive(Default)]
struct State {
    used_bytes: usize,
    files: HashMap<PathBuf, Entry>,
    hits: u64,
    misses: u64,
}

struct Entry {
    stamp: Stamp,
    names: Vec<String>,
    series: Arc<Series>,
}

/// What tells a file changed: its length and modification time.
#[derive(Clone, Copy, PartialEq, Eq)]
struct Stamp {
    len: u64,
    modified: Option<SystemTime>,
}

impl Stamp {
    fn of(path: &Path) -> Option<Stamp> {
        let m = std::fs::metadata(path).ok()?;
        Some(Stamp { len: m.len(), modified: m.modified().ok() })
    }
}

/// Hits and misses so far, and the bytes held.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CacheStats {
    pub hits: u64,
    pub misses: u64,
    pub used_bytes: usize,
    pub budget_bytes: usize,
}

impl std::fmt::Debug for SeriesCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SeriesCache").field("stats", &self.stats()).finish()
    }
}

impl SeriesCache {
    pub fn new(budget_bytes: usize) -> SeriesCache {
        SeriesCache { budget_bytes, state: Mutex::new(State::default()) }
    }

    /// The budget `GRIDAGENT_SCENARIO_CACHE_MB` sets (0: no cache), else [`DEFAULT_BUDGET_MB`].
    pub fn from_env() -> Result<SeriesCache, EnvError> {
        let mb = match std::env::var("GRIDAGENT_SCENARIO_CACHE_MB") {
            Ok(v) => v
                .trim()
                .parse::<usize>()
                .map_err(|_| EnvError::format("GRIDAGENT_SCENARIO_CACHE_MB", "(value)", format!("`{v}` is not a whole number of MiB")))?,
            Err(_) => DEFAULT_BUDGET_MB,
        };
        Ok(SeriesCache::new(mb.saturating_mul(1 << 20)))
    }

    pub fn stats(&self) -> CacheStats {
        let s = self.lock();
        CacheStats { hits: s.hits, misses: s.misses, used_bytes: s.used_bytes, budget_bytes: self.budget_bytes }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        // a panic while holding the lock leaves nothing half-written that matters: a map of
        // complete entries
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The series of `path` with columns in `names` order: the cached one while the file is
    /// unchanged, else `read()`'s, kept when it fits.
    pub fn get_or_read(
        &self,
        path: &Path,
        names: &[&str],
        read: impl FnOnce() -> Result<Series, EnvError>,
    ) -> Result<Arc<Series>, EnvError> {
        let stamp = Stamp::of(path);
        if let Some(stamp) = stamp {
            let mut s = self.lock();
            if let Some(e) = s.files.get(path) {
                if e.stamp == stamp && e.names.iter().map(String::as_str).eq(names.iter().copied()) {
                    let series = e.series.clone();
                    s.hits += 1;
                    return Ok(series);
                }
            }
            s.misses += 1;
        }
        let series = Arc::new(read()?);
        let Some(stamp) = stamp else { return Ok(series) };
        let bytes = series.data.len() * std::mem::size_of::<f32>();
        let mut s = self.lock();
        let replaced = s.files.get(path).map_or(0, |e| e.series.data.len() * std::mem::size_of::<f32>());
        if s.used_bytes - replaced + bytes <= self.budget_bytes {
            s.used_bytes = s.used_bytes - replaced + bytes;
            s.files
                .insert(path.to_path_buf(), Entry { stamp, names: names.iter().map(|n| n.to_string()).collect(), series: series.clone() });
        }
        Ok(series)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A folder of its own under the system's temporary folder, removed when dropped.
    struct TempDir(PathBuf);
    impl TempDir {
        fn new(name: &str) -> TempDir {
            let d = std::env::temp_dir().join(format!("gridagent-series-cache-{}-{name}", std::process::id()));
            std::fs::create_dir_all(&d).unwrap();
            TempDir(d)
        }
        fn path(&self) -> &Path {
            &self.0
        }
    }
    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn series(v: f32, n: usize) -> Series {
        Series { n_rows: n, n_cols: 1, data: vec![v; n] }
    }

    #[test]
    fn a_file_is_read_once_while_unchanged_then_again_when_it_changes() {
        let dir = TempDir::new("changes");
        let path = dir.path().join("load_p.csv");
        std::fs::write(&path, "a\n1\n").unwrap();
        let cache = SeriesCache::new(1 << 20);
        let mut reads = 0;
        for _ in 0..3 {
            let s = cache
                .get_or_read(&path, &["a"], || {
                    reads += 1;
                    Ok(series(1.0, 1))
                })
                .unwrap();
            assert_eq!(s.data, vec![1.0]);
        }
        assert_eq!(reads, 1);
        assert_eq!(cache.stats().hits, 2);
        // a longer file: read again, and the new one kept
        std::fs::write(&path, "a\n2\n3\n").unwrap();
        let s = cache.get_or_read(&path, &["a"], || Ok(series(2.0, 2))).unwrap();
        assert_eq!(s.data, vec![2.0, 2.0]);
        assert_eq!(cache.stats().used_bytes, 8);
        // other column names: not the cached table
        let s = cache.get_or_read(&path, &["b"], || Ok(series(3.0, 2))).unwrap();
        assert_eq!(s.data, vec![3.0, 3.0]);
    }

    #[test]
    fn files_beyond_the_budget_are_read_each_time_and_the_first_stay() {
        let dir = TempDir::new("budget");
        let cache = SeriesCache::new(16);
        let paths: Vec<PathBuf> = (0..3).map(|i| dir.path().join(format!("{i}.csv"))).collect();
        for p in &paths {
            std::fs::write(p, "a\n").unwrap();
        }
        for _ in 0..2 {
            for p in &paths {
                cache.get_or_read(p, &["a"], || Ok(series(0.0, 3))).unwrap();
            }
        }
        // 12 bytes each: the first fits, the others never do
        let st = cache.stats();
        assert_eq!((st.hits, st.misses, st.used_bytes), (1, 5, 12));
    }

    #[test]
    fn a_budget_of_zero_caches_nothing() {
        let dir = TempDir::new("zero");
        let path = dir.path().join("x.csv");
        std::fs::write(&path, "a\n").unwrap();
        let cache = SeriesCache::new(0);
        for _ in 0..2 {
            cache.get_or_read(&path, &["a"], || Ok(series(0.0, 1))).unwrap();
        }
        assert_eq!(cache.stats().hits, 0);
    }
}
