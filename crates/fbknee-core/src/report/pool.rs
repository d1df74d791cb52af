//! Warm-start pools for the search ([`crate::gait::search::search_interruptible`]) from
//! files: result files (`fbknee optimize --out`, `fbknee evaluate --out`, any parameter
//! file [`super::params_file::read_params`] reads), folders of them, and sweep folders
//! (`results.jsonl`). The one reader of `fbknee optimize --pool` and `fbknee.optimize(pool=)`.
//!
//! - An entry with a joint-space chart (`result.chart`, `chart`) joins the search's chart
//!   pool: the chart is the gait itself and serves any knee kind of the same gait (the
//!   search cuts it to this gait's bounds). An entry with only `params` joins the
//!   parameter pool (mapped into this gait's chart by the search; one that cannot be
//!   assembled there is skipped and counted in its certificate).
//! - A folder: every `*.json` file in it (not in sub-folders), by name; a sweep folder
//!   (one holding `results.jsonl`): the journal's rows of the same gait at the speed
//!   nearest to the run's (every knee kind), in journal order; rows that record a failed
//!   case are left out.
//! - What does not fit (another gait, not a parameter file, a journal line that is not a
//!   row) is skipped with the reason ([`Pool::skipped`]); a path that cannot be read at
//!   all is an error.

use std::path::Path;

use crate::error::{Error, Result};
use crate::gait::Gait;

use super::params_file::params_from_value;

/// Name of a sweep folder's journal.
const JOURNAL: &str = "results.jsonl";

/// Relative tolerance within which two recorded speeds are the same speed.
const SPEED_TOLERANCE: f64 = 1e-9;

/// Which of the search's two pools an entry joined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PoolKind {
    /// [`Pool::params`]: public parameters.
    Params,
    /// [`Pool::charts`]: a joint-space chart.
    Chart,
}

/// One entry of a pool, in the order read.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PoolEntry {
    /// Where it comes from: the file, `FILE:LINE` for a journal row, or what the caller
    /// named it.
    pub source: String,
    /// Which pool it joined.
    pub kind: PoolKind,
    /// Its index there (the `k` of the search's `pool k` / `pool chart k` starts).
    pub index: usize,
}

/// Something left out of a pool, and why.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PoolSkip {
    /// The file (or `FILE:LINE`).
    pub source: String,
    /// Why it was left out.
    pub reason: String,
}

/// Warm starts for one gait: the search's two pools and what fed them.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Pool {
    /// Public parameter vectors (entries without a chart).
    pub params: Vec<Vec<f64>>,
    /// Joint-space charts.
    pub charts: Vec<Vec<f64>>,
    /// Every entry, in the order read.
    pub entries: Vec<PoolEntry>,
    /// What was left out.
    pub skipped: Vec<PoolSkip>,
}

impl Pool {
    /// An empty pool.
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether it holds no entry.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Adds one entry: the chart if there is one, else the parameters (the caller checked
    /// their lengths against the gait).
    pub fn push(&mut self, source: impl Into<String>, params: Vec<f64>, chart: Option<Vec<f64>>) {
        let (kind, index) = match chart {
            Some(z) => {
                self.charts.push(z);
                (PoolKind::Chart, self.charts.len() - 1)
            }
            None => {
                self.params.push(params);
                (PoolKind::Params, self.params.len() - 1)
            }
        };
        self.entries.push(PoolEntry {
            source: source.into(),
            kind,
            index,
        });
    }

    /// Adds a start the caller named (`--start`, `start=`) as an entry: its chart if it
    /// has one, else its public parameters mapped into `gait`'s chart, so that a start
    /// that cannot be assembled is the mapping's error here rather than a start the
    /// search skips.
    pub fn push_start(
        &mut self,
        source: impl Into<String>,
        gait: &Gait,
        params: &[f64],
        chart: Option<Vec<f64>>,
    ) -> Result<()> {
        let chart = match chart {
            Some(z) => z,
            None => {
                crate::error::check_len("start", params, gait.n_params())?;
                crate::error::check_finite("start", params)?;
                crate::gait::problem::GaitProblem::new(gait.clone())?.chart_from_params(params)?
            }
        };
        self.push(source, params.to_vec(), Some(chart));
        Ok(())
    }

    /// The entry behind the search's `pool k` (`kind` [`PoolKind::Params`]) or `pool chart
    /// k` start.
    pub fn entry(&self, kind: PoolKind, index: usize) -> Option<&PoolEntry> {
        self.entries
            .iter()
            .find(|e| e.kind == kind && e.index == index)
    }

    fn skip(&mut self, source: impl Into<String>, reason: impl Into<String>) {
        self.skipped.push(PoolSkip {
            source: source.into(),
            reason: reason.into(),
        });
    }

    /// Adds what `path` holds for `gait` run at `speed_kmh` (see the module docs): a file,
    /// a folder of files or a sweep folder. Errs only when `path` cannot be read.
    pub fn read(&mut self, path: &Path, gait: &Gait, speed_kmh: f64) -> Result<()> {
        let meta = std::fs::metadata(path).map_err(|e| Error::io(path, &e))?;
        if !meta.is_dir() {
            return if path.extension().is_some_and(|e| e == "jsonl") {
                self.read_journal(path, gait, speed_kmh)
            } else {
                self.read_file(path, gait);
                Ok(())
            };
        }
        let journal = path.join(JOURNAL);
        if journal.is_file() {
            return self.read_journal(&journal, gait, speed_kmh);
        }
        let mut files: Vec<std::path::PathBuf> = std::fs::read_dir(path)
            .map_err(|e| Error::io(path, &e))?
            .filter_map(|d| d.ok().map(|d| d.path()))
            .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "json"))
            .collect();
        files.sort();
        if files.is_empty() {
            self.skip(path.display().to_string(), "no *.json files in the folder");
        }
        for f in files {
            self.read_file(&f, gait);
        }
        Ok(())
    }

    /// One parameter file; anything wrong with it is a skip.
    fn read_file(&mut self, path: &Path, gait: &Gait) {
        let name = path.display().to_string();
        let read = crate::model::read_input(path).and_then(|text| {
            let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::BadFile {
                path: name.clone(),
                message: format!("not valid JSON: {e}"),
            })?;
            params_from_value(&name, &v, gait)
        });
        match read {
            Ok((p, source)) => self.push(name, p, source.chart),
            Err(e) => self.skip(name, reason_of(e)),
        }
    }

    /// A sweep journal: its rows of `gait` at the recorded speed nearest to `speed_kmh`.
    fn read_journal(&mut self, path: &Path, gait: &Gait, speed_kmh: f64) -> Result<()> {
        let name = path.display().to_string();
        let text = crate::model::read_input(path)?;
        let mut rows = Vec::new();
        let mut other_gait = 0;
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let at = format!("{name}:{}", i + 1);
            let v: serde_json::Value = match serde_json::from_str(line) {
                Ok(v) => v,
                Err(e) => {
                    self.skip(at, format!("not valid JSON: {e}"));
                    continue;
                }
            };
            if v.get("gait").and_then(|g| g.as_u64()) != Some(u64::from(gait.kind().number())) {
                other_gait += 1;
                continue;
            }
            if let Some(e) = v.get("error").filter(|e| !e.is_null()) {
                let why = e.as_str().map_or_else(|| e.to_string(), str::to_string);
                self.skip(at, format!("the case failed: {why}"));
                continue;
            }
            let Some(speed) = v.get("speed_kmh").and_then(|s| s.as_f64()) else {
                self.skip(at, "a row without `speed_kmh`");
                continue;
            };
            match params_from_value(&at, &v, gait) {
                Ok((p, source)) => rows.push((at, speed, p, source.chart)),
                Err(e) => self.skip(at, reason_of(e)),
            }
        }
        if other_gait > 0 {
            self.skip(
                name.clone(),
                format!(
                    "{other_gait} rows of another gait than {}",
                    gait.kind().number()
                ),
            );
        }
        let Some(nearest) = rows
            .iter()
            .map(|r| r.1)
            .min_by(|a, b| (a - speed_kmh).abs().total_cmp(&(b - speed_kmh).abs()))
        else {
            return Ok(());
        };
        let same = |v: f64| (v - nearest).abs() <= SPEED_TOLERANCE * nearest.abs().max(1.0);
        let others = rows.iter().filter(|r| !same(r.1)).count();
        if others > 0 {
            self.skip(
                name,
                format!(
                    "{others} rows at other speeds than {nearest} km/h, the nearest to the run's"
                ),
            );
        }
        for (at, _, p, chart) in rows.into_iter().filter(|r| same(r.1)) {
            self.push(at, p, chart);
        }
        Ok(())
    }
}

/// A refusal as a skip's reason: its message without the file's name in front.
fn reason_of(e: Error) -> String {
    match e {
        Error::BadFile { message, .. } | Error::Io { message, .. } => message,
        e => e.to_string(),
    }
}

/// The pool of every path in `paths`, in order (see [`Pool::read`]).
pub fn read_pool<P: AsRef<Path>>(paths: &[P], gait: &Gait, speed_kmh: f64) -> Result<Pool> {
    let mut pool = Pool::new();
    for p in paths {
        pool.read(p.as_ref(), gait, speed_kmh)?;
    }
    Ok(pool)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::GaitKind;
    use crate::Model;

    #[test]
    fn files_folders_and_journals_feed_the_pool() {
        let g = Gait::new(&Model::default(), GaitKind::One, 2.2 / 3.6).unwrap();
        let dir = std::env::temp_dir().join(format!("fbknee-pool-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("sweep")).unwrap();
        let p: Vec<f64> = vec![0.1; 16];
        let z: Vec<f64> = vec![0.2; 16];
        let write = |name: &str, v: serde_json::Value| {
            std::fs::write(dir.join(name), v.to_string()).unwrap();
        };
        write(
            "a.json",
            serde_json::json!({"gait": 1, "params": p, "result": {"chart": z}}),
        );
        write("b.json", serde_json::json!(p));
        write("c.json", serde_json::json!({"gait": 2, "params": p}));
        std::fs::write(dir.join("d.json"), "{").unwrap();
        let rows = [
            serde_json::json!({"gait": 1, "knee": "open", "speed_kmh": 2.0, "params": p, "chart": z}),
            serde_json::json!({"gait": 1, "knee": "revolute", "speed_kmh": 2.3, "params": p}),
            serde_json::json!({"gait": 2, "knee": "open", "speed_kmh": 2.2, "params": p}),
            serde_json::json!({"gait": 1, "knee": "crossed", "speed_kmh": 2.3, "params": p, "error": "no"}),
        ];
        let journal: Vec<String> = rows.iter().map(|r| r.to_string()).collect();
        std::fs::write(dir.join("sweep").join(JOURNAL), journal.join("\n")).unwrap();

        let pool = read_pool(&[dir.clone(), dir.join("sweep")], &g, 2.2).unwrap();
        let kinds: Vec<PoolKind> = pool.entries.iter().map(|e| e.kind).collect();
        // a.json (chart), b.json (params), the revolute row at 2.3 km/h (params)
        assert_eq!(kinds, [PoolKind::Chart, PoolKind::Params, PoolKind::Params]);
        assert_eq!(pool.charts, vec![z.clone()]);
        assert_eq!(pool.params.len(), 2);
        assert!(pool.entries[2].source.ends_with("results.jsonl:2"));
        assert_eq!(
            pool.entry(PoolKind::Params, 1).unwrap().source,
            pool.entries[2].source
        );
        let reasons: Vec<&str> = pool.skipped.iter().map(|s| s.reason.as_str()).collect();
        assert!(reasons[0].contains("for gait 2"), "{reasons:?}");
        assert!(reasons[1].contains("not valid JSON"), "{reasons:?}");
        assert!(
            reasons.iter().any(|r| r.contains("the case failed")),
            "{reasons:?}"
        );
        assert!(
            reasons.iter().any(|r| r.contains("another gait")),
            "{reasons:?}"
        );
        assert!(
            reasons.iter().any(|r| r.contains("other speeds")),
            "{reasons:?}"
        );
        // a path that does not exist is an error
        assert!(matches!(
            read_pool(&[dir.join("missing")], &g, 2.2),
            Err(Error::Io { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
