//! Sweeps: one scenario run over a grid of key values × Monte Carlo seeds, in parallel, with
//! one row per run and an aggregate (mean and 95 % interval per method) per grid point.
//!
//! Every run is an independent scenario (its own seed, its own streams), so the rows do not
//! depend on how rayon schedules them; they are collected in expansion order.

//!
//! Its parts: the durable run store and shards (`store`), output directories, resume and
//! merge (`dir`), the Student-t aggregates (`aggregate`) and the `[plot]` charts (`plot`).

pub mod aggregate;
pub mod dir;
pub mod plot;
pub mod store;

use crate::output::{OutputError, run_summary};
use crate::scenario::load::{Override, ScenarioError, location_of, location_of_segments, parse_toml};
use crate::scenario::schema::Scenario;
use crate::simulate::summary::Summary;
use crate::sweep::aggregate::aggregate_points;
use crate::sweep::store::{RunRecord, write_durably};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

#[derive(Debug, thiserror::Error)]
/// Why a sweep cannot be run or written.
pub enum SweepError {
    #[error(transparent)]
    /// The sweep or a run's scenario does not load.
    Scenario(#[from] ScenarioError),
    #[error("run {run} ({point})")]
    /// A run failed.
    Run {
        /// The run's index.
        run: usize,
        /// The grid point.
        point: String,
        /// The cause.
        source: Box<OutputError>,
    },
    #[error("{path}")]
    /// A file could not be written.
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    #[error(transparent)]
    /// The sweep directory cannot be used (another sweep, a shard problem, a bad file).
    Store(#[from] crate::sweep::store::StoreError),
}

/// The sweep file as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    name: String,
    /// The scenario to sweep, relative to the sweep file.
    scenario: PathBuf,
    seeds: Seeds,
    /// Fixed overrides for every run: dotted keys (or nested tables) → values.
    #[serde(default)]
    set: toml::Table,
    /// The grid: dotted keys (or nested tables) → arrays of values; runs are the product.
    #[serde(default)]
    grid: toml::Table,
    /// Charts of the aggregate (see [`crate::sweep::plot`]).
    plot: Option<crate::sweep::plot::PlotSpec>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
enum Seeds {
    List(Vec<u64>),
    Range(SeedRange),
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SeedRange {
    first: u64,
    count: u64,
}

/// One run of a sweep: its grid point, seed and the scenario as it will run.
#[derive(Clone, Debug)]
pub struct SweepRun {
    /// Its index in the expanded sweep.
    pub index: usize,
    /// Index of the grid point (runs with the same point differ only in seed).
    pub point: usize,
    /// (dotted key, value) of the grid point, in the sweep file's key order.
    pub values: Vec<(String, toml::Value)>,
    /// Its seed.
    pub seed: u64,
    /// The scenario as it runs.
    pub scenario: Scenario,
}

/// A sweep ready to run: every run's scenario loaded and validated.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The sweep's name.
    pub name: String,
    /// The sweep file.
    pub file: PathBuf,
    /// The scenario it sweeps.
    pub scenario_file: PathBuf,
    /// The grid's dotted keys.
    pub keys: Vec<String>,
    /// Seeds per grid point.
    pub seeds: Vec<u64>,
    /// Every run, grid point-major.
    pub runs: Vec<SweepRun>,
    /// The sweep file's text (copied to the output).
    pub text: String,
    /// The scenario file's text (part of the sweep's identity when resuming or merging).
    pub scenario_text: String,
}

/// One flattened entry of `[set]` or `[grid]`.
struct Entry {
    /// The dotted scenario key.
    key: String,
    value: toml::Value,
    /// The TOML keys that lead to it in the sweep file (a quoted key may hold dots).
    segments: Vec<String>,
}

/// Flatten a table of dotted keys / nested tables.
fn flatten(table: &toml::Table, prefix: &[String], out: &mut Vec<Entry>) {
    for (k, v) in table {
        let mut segments = prefix.to_vec();
        segments.push(k.clone());
        match v {
            toml::Value::Table(t) => flatten(t, &segments, out),
            other => out.push(Entry { key: segments[1..].join("."), value: other.clone(), segments }),
        }
    }
}

/// Read a sweep file and load every run's scenario (so a bad key or value fails before any
/// run starts). `overrides` (from `--set`) apply to every run, after the file's `[set]`.
///
/// Returns an error naming the file, line and key of the first bad entry, or the scenario's
/// own error for the first run that does not load.
pub fn load_sweep(file: &Path, overrides: &[Override]) -> Result<Sweep, ScenarioError> {
    let text = fs::read_to_string(file).map_err(|source| ScenarioError::Io { file: file.to_path_buf(), source })?;
    let (spanned, table) = parse_toml(&text, file)?;
    let at = Located { text: &text, spanned: spanned.get_ref(), file };
    let sweep: SweepFile = serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
        let message = match e.path().to_string().as_str() {
            "seeds" => "expected a list of seeds, e.g. [1, 2, 3], or { first = 1, count = 10 }".to_string(),
            _ => e.inner().message().to_string(),
        };
        at.invalid(&e.path().to_string(), message)
    })?;
    if sweep.name.is_empty() || sweep.name.contains(['/', '\\']) {
        return Err(at.invalid("name", "must be a non-empty name without path separators".into()));
    }
    let seeds = seeds_of(&sweep, &at)?;
    if let Some(o) = overrides.iter().find(|o| o.path == ["seed"]) {
        return Err(ScenarioError::BadOverride {
            origin: o.origin.clone(),
            message: "a sweep takes its seeds from `seeds`".into(),
        });
    }
    let base = file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let scenario_file = base.join(&sweep.scenario);
    let fixed = fixed_overrides(&sweep, &at)?;
    let axes = grid_axes(&sweep, &at)?;
    if let Some(plot) = &sweep.plot {
        let values: Vec<(String, Vec<toml::Value>)> = axes.iter().map(|a| (a.key.clone(), a.values.clone())).collect();
        if let Some((key, message)) = plot.check(&values) {
            return Err(at.invalid(&format!("plot.{key}"), message));
        }
    }
    let seed_origin = at.origin(&["seeds".to_string()]);
    let runs = expand(&axes, &fixed, overrides, &seeds, &seed_origin, &scenario_file)?;
    let scenario_text = fs::read_to_string(&scenario_file)
        .map_err(|source| ScenarioError::Io { file: scenario_file.clone(), source })?;
    Ok(Sweep {
        name: sweep.name,
        file: file.to_path_buf(),
        scenario_file,
        keys: axes.into_iter().map(|a| a.key).collect(),
        seeds,
        runs,
        text,
        scenario_text,
    })
}

/// A sweep file's text and spans, to name where a key sits.
struct Located<'a> {
    text: &'a str,
    spanned: &'a toml::de::DeTable<'a>,
    file: &'a Path,
}

impl Located<'_> {
    /// An invalid value at the dotted `key`.
    fn invalid(&self, key: &str, message: String) -> ScenarioError {
        ScenarioError::Invalid {
            location: location_of(self.text, self.spanned, self.file, key),
            key: key.to_string(),
            message,
        }
    }

    /// "file:line:column" of the entry these TOML keys lead to.
    fn origin(&self, segments: &[String]) -> String {
        location_of_segments(self.text, self.spanned, self.file, segments)
    }

    /// An invalid `[set]` or `[grid]` entry.
    fn invalid_entry(&self, e: &Entry, message: &str) -> ScenarioError {
        ScenarioError::Invalid {
            location: self.origin(&e.segments),
            key: e.segments.join("."),
            message: message.into(),
        }
    }
}

/// The sweep's seeds: a list, or `{ first, count }`; at least one, none twice.
fn seeds_of(sweep: &SweepFile, at: &Located<'_>) -> Result<Vec<u64>, ScenarioError> {
    let seeds: Vec<u64> = match &sweep.seeds {
        Seeds::List(v) => v.clone(),
        Seeds::Range(r) => (0..r.count).map(|k| r.first.saturating_add(k)).collect(),
    };
    if seeds.is_empty() {
        return Err(at.invalid("seeds", "at least one seed".into()));
    }
    if let Some(dup) = seeds.iter().enumerate().find(|(k, s)| seeds[..*k].contains(s)) {
        return Err(at.invalid("seeds", format!("seed {} is listed twice", dup.1)));
    }
    Ok(seeds)
}

/// `[set]` as overrides, each naming where it sits in the sweep file.
fn fixed_overrides(sweep: &SweepFile, at: &Located<'_>) -> Result<Vec<Override>, ScenarioError> {
    let mut fixed = Vec::new();
    flatten(&sweep.set, &["set".to_string()], &mut fixed);
    let mut out = Vec::new();
    for e in &fixed {
        if e.key == "seed" {
            return Err(at.invalid_entry(e, "seeds come from `seeds`"));
        }
        let origin = format!("{}: set `{}` = {}", at.origin(&e.segments), e.key, e.value);
        out.push(Override::at(origin, &e.key, e.value.clone())?);
    }
    Ok(out)
}

/// One key of `[grid]`: its values, and where it sits in the sweep file.
struct Axis {
    key: String,
    origin: String,
    values: Vec<toml::Value>,
}

/// `[grid]`'s keys, each with a non-empty array of values.
fn grid_axes(sweep: &SweepFile, at: &Located<'_>) -> Result<Vec<Axis>, ScenarioError> {
    let mut grid = Vec::new();
    flatten(&sweep.grid, &["grid".to_string()], &mut grid);
    let mut axes = Vec::new();
    for e in grid {
        if e.key == "seed" {
            return Err(at.invalid_entry(&e, "seeds come from `seeds`, not the grid"));
        }
        let toml::Value::Array(values) = &e.value else {
            return Err(at.invalid_entry(&e, "a grid key takes an array of values"));
        };
        if values.is_empty() {
            return Err(at.invalid_entry(&e, "an empty list of values gives no runs"));
        }
        axes.push(Axis { key: e.key.clone(), origin: at.origin(&e.segments), values: values.clone() });
    }
    Ok(axes)
}

/// Every run: the grid's product (last key fastest), then the seeds innermost; each run's
/// overrides are `[set]`, its grid point, `--set`, then its seed.
fn expand(
    axes: &[Axis],
    fixed: &[Override],
    overrides: &[Override],
    seeds: &[u64],
    seed_origin: &str,
    scenario_file: &Path,
) -> Result<Vec<SweepRun>, ScenarioError> {
    let points: usize = axes.iter().map(|a| a.values.len()).product();
    let mut runs = Vec::with_capacity(points * seeds.len());
    for point in 0..points {
        let mut rest = point;
        let mut values = Vec::with_capacity(axes.len());
        let mut point_overrides = fixed.to_vec();
        for axis in axes.iter().rev() {
            let v = axis.values[rest % axis.values.len()].clone();
            rest /= axis.values.len();
            point_overrides.push(Override::at(
                format!("{}: grid `{}` = {v}", axis.origin, axis.key),
                &axis.key,
                v.clone(),
            )?);
            values.push((axis.key.clone(), v));
        }
        values.reverse();
        point_overrides.extend_from_slice(overrides);
        for &seed in seeds {
            let mut all = point_overrides.clone();
            let origin = format!("{seed_origin}: seed {seed}");
            all.push(Override::at(origin, "seed", toml::Value::Integer(seed as i64))?);
            let scenario = crate::scenario::load::load(scenario_file, &all)?;
            runs.push(SweepRun { index: runs.len(), point, values: values.clone(), seed, scenario });
        }
    }
    Ok(runs)
}

/// One run's result.
#[derive(Clone, Debug, Serialize)]
pub struct SweepRow {
    /// The run's index.
    pub run: usize,
    /// Its grid point.
    pub point: usize,
    /// Its seed.
    pub seed: u64,
    /// The grid point: dotted key → value.
    pub values: BTreeMap<String, toml::Value>,
    /// Its summary.json.
    pub summary: Summary,
}

/// The metrics a row reports: `ranging_rmse_m.<method>` and `localization_rmse_m.<method>`,
/// and `fit_failures.<method>` (topologies on which its cold start failed, so not scored).
fn metrics(s: &Summary) -> Vec<(String, f64)> {
    let mut out: Vec<(String, f64)> =
        s.ranging_rmse_m.iter().map(|(m, v)| (format!("ranging_rmse_m.{m}"), *v)).collect();
    out.extend(s.localization_rmse_m.iter().map(|(m, v)| (format!("localization_rmse_m.{m}"), *v)));
    let failures = s.experiment.iter().flat_map(|e| &e.fit_failures);
    out.extend(failures.map(|f| (format!("fit_failures.{}", f.method), f.topologies as f64)));
    out
}

/// Run the runs `todo` (indices) of `sweep` on rayon's pool, handing each finished run's
/// record to `done` as soon as it ends (from the worker that ran it); `progress(finished,
/// total)` after each.
///
/// Returns the first error: a run that fails, or `done`'s.
pub fn run_sweep(
    sweep: &Sweep,
    sweep_hash: &str,
    todo: &[usize],
    done: &(dyn Fn(RunRecord) -> Result<(), SweepError> + Sync),
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(), SweepError> {
    let base = sweep.scenario_file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    // Cold starts share their warm start: train each once, before the runs share the pool.
    for &k in todo {
        let r = &sweep.runs[k];
        crate::experiment::train_warm_start(&r.scenario, base, |_| {}).map_err(|e| SweepError::Run {
            run: r.index,
            point: describe(&r.values, r.seed),
            source: Box::new(e.into()),
        })?;
    }
    let finished = AtomicUsize::new(0);
    let total = todo.len();
    todo.par_iter().try_for_each(|&k| {
        let r = &sweep.runs[k];
        let summary = run_summary(&r.scenario, base).map_err(|e| SweepError::Run {
            run: r.index,
            point: describe(&r.values, r.seed),
            source: Box::new(e),
        })?;
        done(record_of(r, summary, sweep_hash)?)?;
        progress(finished.fetch_add(1, Ordering::Relaxed) + 1, total);
        Ok(())
    })
}

/// A finished run as stored: its row as rows.json holds it, and its metrics.
fn record_of(r: &SweepRun, summary: Summary, sweep_hash: &str) -> Result<RunRecord, SweepError> {
    let metrics = metrics(&summary);
    let row =
        SweepRow { run: r.index, point: r.point, seed: r.seed, values: r.values.iter().cloned().collect(), summary };
    let json = serde_json::to_string_pretty(&row)
        .map_err(|e| SweepError::Io { path: PathBuf::from("rows.json"), source: std::io::Error::other(e) })?;
    Ok(RunRecord {
        format: crate::sweep::store::RUN_FORMAT.into(),
        sweep_hash: sweep_hash.into(),
        run: r.index,
        point: r.point,
        seed: r.seed,
        values: row.values,
        metrics,
        row: json,
    })
}

fn describe(values: &[(String, toml::Value)], seed: u64) -> String {
    let mut parts: Vec<String> = values.iter().map(|(k, v)| format!("{k} = {v}")).collect();
    parts.push(format!("seed = {seed}"));
    parts.join(", ")
}

/// A CSV field: TOML values as written, quoted when they hold a comma or quote.
fn csv_field(v: &toml::Value) -> String {
    let s = match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    if s.contains([',', '"', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s }
}

/// rows.json's text: what `serde_json::to_string_pretty` makes of the rows, from each row's
/// own pretty text (an array indents its elements by two spaces).
fn rows_json(rows: &[RunRecord]) -> String {
    if rows.is_empty() {
        return "[]".into();
    }
    let items: Vec<String> = rows.iter().map(|r| format!("  {}", r.row.replace('\n', "\n  "))).collect();
    format!("[\n{}\n]", items.join(",\n"))
}

/// Write the outputs of a whole sweep into `dir` (beside its state and runs): rows.csv,
/// rows.json, aggregate.csv, aggregate.json and sweep.toml (the file as given), each durably.
/// `rows` are every run, in run order; `keys` the grid's keys.
///
/// Returns an error if a file cannot be written.
pub fn write_outputs(dir: &Path, keys: &[String], sweep_text: &str, rows: &[RunRecord]) -> Result<(), SweepError> {
    let write =
        |name: &str, text: String| -> Result<(), SweepError> { Ok(write_durably(&dir.join(name), text.as_bytes())?) };
    let mut columns: Vec<String> = Vec::new();
    for r in rows {
        for (m, _) in &r.metrics {
            if !columns.contains(m) {
                columns.push(m.clone());
            }
        }
    }
    columns.sort();
    let mut csv = String::from("run,point,seed");
    for k in keys {
        csv.push(',');
        csv.push_str(k);
    }
    for c in &columns {
        csv.push(',');
        csv.push_str(c);
    }
    csv.push('\n');
    for r in rows {
        csv.push_str(&format!("{},{},{}", r.run, r.point, r.seed));
        for k in keys {
            csv.push(',');
            csv.push_str(&r.values.get(k).map(csv_field).unwrap_or_default());
        }
        let m: BTreeMap<&String, f64> = r.metrics.iter().map(|(k, v)| (k, *v)).collect();
        for c in &columns {
            csv.push(',');
            if let Some(v) = m.get(c) {
                csv.push_str(&v.to_string());
            }
        }
        csv.push('\n');
    }
    write("rows.csv", csv)?;
    write("rows.json", rows_json(rows) + "\n")?;
    let points = aggregate_points(rows);
    let mut agg = String::from("point");
    for k in keys {
        agg.push(',');
        agg.push_str(k);
    }
    agg.push_str(",metric,n,mean,std,ci95_low,ci95_high\n");
    for p in &points {
        for (m, a) in &p.metrics {
            agg.push_str(&p.point.to_string());
            for k in keys {
                agg.push(',');
                agg.push_str(&p.values.get(k).map(csv_field).unwrap_or_default());
            }
            agg.push_str(&format!(",{m},{},{},{},{},{}\n", a.n, a.mean, a.std, a.ci95_low, a.ci95_high));
        }
    }
    write("aggregate.csv", agg)?;
    let json = serde_json::to_string_pretty(&points)
        .map_err(|e| SweepError::Io { path: dir.join("aggregate.json"), source: std::io::Error::other(e) })?;
    write("aggregate.json", json + "\n")?;
    if let Some(plot) = crate::sweep::plot::spec_of(sweep_text) {
        let name = sweep_text.parse::<toml::Table>().ok().and_then(|t| t.get("name")?.as_str().map(String::from));
        crate::sweep::plot::draw(dir, name.as_deref().unwrap_or("sweep"), &plot, &points)
            .map_err(|e| SweepError::Io { path: PathBuf::from(&e.path), source: std::io::Error::other(e.message) })?;
    }
    write("sweep.toml", sweep_text.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_json_is_the_pretty_array_of_its_rows() {
        #[derive(Serialize)]
        struct Row {
            a: u32,
            b: Vec<f64>,
            c: BTreeMap<String, f64>,
        }
        let rows = vec![
            Row { a: 1, b: vec![0.1, 2.0], c: BTreeMap::from([("x".into(), 1.5)]) },
            Row { a: 2, b: vec![], c: BTreeMap::new() },
        ];
        let records: Vec<RunRecord> = rows
            .iter()
            .map(|r| RunRecord {
                format: String::new(),
                sweep_hash: String::new(),
                run: 0,
                point: 0,
                seed: 0,
                values: BTreeMap::new(),
                metrics: Vec::new(),
                row: serde_json::to_string_pretty(r).unwrap(),
            })
            .collect();
        assert_eq!(rows_json(&records), serde_json::to_string_pretty(&rows).unwrap());
        assert_eq!(rows_json(&[]), serde_json::to_string_pretty(&Vec::<Row>::new()).unwrap());
    }
}
