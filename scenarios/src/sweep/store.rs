//! A sweep's runs on disk: each finished run written durably as its own file the moment it
//! ends, so a sweep killed at any moment loses no finished run, resumes where it stopped, is
//! split over the tasks of a cluster job (`--shard K/N`) and merged back, byte for byte the
//! unsharded result.
//!
//! `DIR/sweep-state.json` names the sweep (a hash of the sweep file, the scenario file, the
//! overrides and catoa's version); `DIR/runs/run-NNNNNN.json` holds one finished run. A run
//! file is written to a hidden temporary, fsync'd and renamed, so it is whole or absent.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

/// Why a sweep directory cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("{path}")]
    /// A file could not be read or written.
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    #[error("{0}: exists and is not a catoa sweep directory (no sweep-state.json); refusing to use it")]
    /// The output path holds something else.
    NotOurs(PathBuf),
    #[error("{dir}: holds another sweep, refusing to resume it: {difference}")]
    /// Resuming into a directory of another sweep (file, scenario, overrides, version, shard).
    Changed {
        /// The directory.
        dir: PathBuf,
        /// What differs.
        difference: String,
    },
    #[error("{path}: not a sweep file of this catoa: {why}")]
    /// A state or run file that does not parse.
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Why.
        why: String,
    },
    #[error("merge: {0}")]
    /// Shards that do not make one whole sweep.
    Merge(String),
}

/// The `format` of a run file.
pub const RUN_FORMAT: &str = "catoa-sweep-run";
/// The `format` of a state file.
pub const STATE_FORMAT: &str = "catoa-sweep-state";

/// Task K of N (K counts from 1): the runs whose index i has i mod N = K − 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This task, 1..=n.
    pub k: usize,
    /// Tasks.
    pub n: usize,
}

impl Shard {
    /// Parse `K/N`.
    ///
    /// Returns an error naming the text unless 1 ≤ K ≤ N.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = |why: &str| format!("--shard {text}: {why}");
        let (k, n) = text.split_once('/').ok_or_else(|| bad("expected K/N, e.g. 2/8"))?;
        let k: usize = k.trim().parse().map_err(|_| bad("K is not a whole number"))?;
        let n: usize = n.trim().parse().map_err(|_| bad("N is not a whole number"))?;
        if n == 0 {
            return Err(bad("N must be at least 1"));
        }
        if k == 0 || k > n {
            return Err(bad(&format!("K counts from 1 to N = {n}")));
        }
        Ok(Shard { k, n })
    }

    /// The shard a cluster task is: Slurm's `SLURM_ARRAY_TASK_ID` (with `SLURM_ARRAY_TASK_MIN`,
    /// `SLURM_ARRAY_TASK_STEP`, and `SLURM_ARRAY_TASK_COUNT` or `SLURM_ARRAY_TASK_MAX`), or a
    /// Kubernetes Indexed Job's `JOB_COMPLETION_INDEX` with `JOB_COMPLETIONS`; `None` outside.
    ///
    /// Returns an error naming the variables if they are present but inconsistent.
    pub fn from_env(var: impl Fn(&str) -> Option<String>) -> Result<Option<Self>, String> {
        let num = |name: &str| -> Result<Option<usize>, String> {
            var(name)
                .map(|v| v.trim().parse::<usize>().map_err(|_| format!("{name} = {v:?} is not a whole number")))
                .transpose()
        };
        if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let step = num("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
            let n = match (num("SLURM_ARRAY_TASK_COUNT")?, num("SLURM_ARRAY_TASK_MAX")?) {
                (Some(c), _) => c,
                (None, Some(max)) if max >= min => (max - min) / step + 1,
                _ => {
                    return Err(
                        "SLURM_ARRAY_TASK_ID is set without SLURM_ARRAY_TASK_COUNT or SLURM_ARRAY_TASK_MAX".into()
                    );
                }
            };
            if id < min || (id - min) % step != 0 {
                return Err(format!("SLURM_ARRAY_TASK_ID = {id} is not in the array {min}..(step {step})"));
            }
            let k = (id - min) / step + 1;
            return Shard::parse(&format!("{k}/{n}")).map(Some).map_err(|e| format!("from Slurm's variables: {e}"));
        }
        if let Some(index) = num("JOB_COMPLETION_INDEX")? {
            let n = num("JOB_COMPLETIONS")?
                .ok_or("JOB_COMPLETION_INDEX is set without JOB_COMPLETIONS (the job's completions)")?;
            return Shard::parse(&format!("{}/{n}", index + 1))
                .map(Some)
                .map_err(|e| format!("from the Job's variables: {e}"));
        }
        Ok(None)
    }

    /// Whether run `index` is this shard's.
    pub fn takes(&self, index: usize) -> bool {
        index % self.n == self.k - 1
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

/// What a sweep is, for its state.
#[derive(Clone, Copy, Debug)]
pub struct SweepIdentity<'a> {
    /// Its name.
    pub name: &'a str,
    /// Runs in the whole sweep.
    pub runs: usize,
    /// The grid's keys.
    pub keys: &'a [String],
    /// The sweep file's text.
    pub sweep_text: &'a str,
    /// The scenario file's text.
    pub scenario_text: &'a str,
    /// The overrides as written.
    pub overrides: &'a [String],
}

/// What makes two sweep directories the same sweep.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SweepState {
    /// `STATE_FORMAT`.
    pub format: String,
    /// 1.
    pub format_version: u32,
    /// FNV-1a 64 of the sweep file, the scenario file, the overrides and catoa's version.
    pub sweep_hash: String,
    /// The sweep's name.
    pub name: String,
    /// catoa's version.
    pub catoa_version: String,
    /// The overrides given on the command line, as written.
    pub overrides: Vec<String>,
    /// Runs in the whole sweep.
    pub runs: usize,
    /// The grid's keys, in the sweep file's order.
    pub keys: Vec<String>,
    /// The sweep file's text (it becomes sweep.toml).
    pub sweep_text: String,
    /// The scenario file's text.
    pub scenario_text: String,
    /// This directory's shard, if any.
    pub shard: Option<String>,
}

fn fnv1a(parts: &[&[u8]]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for p in parts {
        for &b in p.iter().chain(&[0xff]) {
            h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

impl SweepState {
    /// The state of a sweep: its name, run count, grid keys, the texts of the sweep and
    /// scenario files, the overrides as written, and the shard.
    pub fn new(identity: SweepIdentity<'_>, shard: Option<Shard>) -> Self {
        let version = env!("CARGO_PKG_VERSION").to_string();
        let i = identity;
        let mut parts: Vec<&[u8]> = vec![i.sweep_text.as_bytes(), i.scenario_text.as_bytes(), version.as_bytes()];
        parts.extend(i.overrides.iter().map(|o| o.as_bytes()));
        SweepState {
            format: STATE_FORMAT.into(),
            format_version: 1,
            sweep_hash: format!("{:016x}", fnv1a(&parts)),
            name: i.name.to_string(),
            catoa_version: version,
            overrides: i.overrides.to_vec(),
            runs: i.runs,
            keys: i.keys.to_vec(),
            sweep_text: i.sweep_text.to_string(),
            scenario_text: i.scenario_text.to_string(),
            shard: shard.map(|s| s.to_string()),
        }
    }

    /// What differs between two states of one directory or two shards, for a message.
    pub fn difference(&self, other: &SweepState) -> Option<String> {
        let first_line = |a: &str, b: &str| {
            let k =
                a.lines().zip(b.lines()).position(|(x, y)| x != y).unwrap_or(a.lines().count().min(b.lines().count()));
            format!(
                "line {}: {:?} vs {:?}",
                k + 1,
                a.lines().nth(k).unwrap_or("(end of file)"),
                b.lines().nth(k).unwrap_or("(end of file)")
            )
        };
        if self.sweep_text != other.sweep_text {
            return Some(format!("the sweep file differs ({})", first_line(&self.sweep_text, &other.sweep_text)));
        }
        if self.scenario_text != other.scenario_text {
            return Some(format!(
                "the scenario file differs ({})",
                first_line(&self.scenario_text, &other.scenario_text)
            ));
        }
        if self.overrides != other.overrides {
            return Some(format!("the overrides differ ({:?} vs {:?})", self.overrides, other.overrides));
        }
        if self.catoa_version != other.catoa_version {
            return Some(format!("catoa's version differs ({} vs {})", self.catoa_version, other.catoa_version));
        }
        (self.sweep_hash != other.sweep_hash).then(|| "the sweep hash differs".to_string())
    }
}

/// One finished run as stored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// `RUN_FORMAT`.
    pub format: String,
    /// The sweep it belongs to.
    pub sweep_hash: String,
    /// Its index in the expanded sweep.
    pub run: usize,
    /// Its grid point.
    pub point: usize,
    /// Its seed.
    pub seed: u64,
    /// The grid point's values.
    pub values: BTreeMap<String, toml::Value>,
    /// Its metrics, in the order the row reports them.
    pub metrics: Vec<(String, f64)>,
    /// The row as rows.json holds it (pretty JSON).
    pub row: String,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> StoreError + '_ {
    move |source| StoreError::Io { path: path.to_path_buf(), source }
}

/// Write `bytes` to `path` durably: a hidden temporary beside it, fsync'd, renamed, and the
/// directory fsync'd, so `path` is either whole or absent whenever the process dies.
///
/// Returns an error if any step fails.
pub fn write_durably(path: &Path, bytes: &[u8]) -> Result<(), StoreError> {
    crate::staged::write_file(path, bytes).map_err(|(path, source)| StoreError::Io { path, source })
}

/// The run file of run `index` in `dir`.
pub fn run_path(dir: &Path, index: usize) -> PathBuf {
    dir.join("runs").join(format!("run-{index:06}.json"))
}

/// Store a finished run.
///
/// Returns an error if it cannot be written.
pub fn store(dir: &Path, record: &RunRecord) -> Result<(), StoreError> {
    let json = serde_json::to_string_pretty(record).map_err(|e| io(dir)(std::io::Error::other(e)))?;
    write_durably(&run_path(dir, record.run), (json + "\n").as_bytes())
}

/// Open `dir` for `state`: create it (and `runs/`) if absent, else check that it holds the
/// same sweep and shard, remove temporaries a killed run left, and return the runs already
/// finished.
///
/// Returns an error if `dir` exists and is not a sweep directory, holds another sweep or
/// shard (naming the difference), or a run file cannot be read.
pub fn open(dir: &Path, state: &SweepState) -> Result<BTreeMap<usize, RunRecord>, StoreError> {
    let state_file = dir.join("sweep-state.json");
    if dir.exists() {
        if !state_file.is_file() {
            return Err(StoreError::NotOurs(dir.to_path_buf()));
        }
        let found = read_state(dir)?;
        if let Some(d) = found.difference(state) {
            return Err(StoreError::Changed { dir: dir.to_path_buf(), difference: d });
        }
        if found.shard != state.shard {
            return Err(StoreError::Changed {
                dir: dir.to_path_buf(),
                difference: format!(
                    "it holds shard {} and this is shard {}",
                    found.shard.as_deref().unwrap_or("(none: the whole sweep)"),
                    state.shard.as_deref().unwrap_or("(none: the whole sweep)")
                ),
            });
        }
    } else {
        fs::create_dir_all(dir.join("runs")).map_err(io(dir))?;
        let json = serde_json::to_string_pretty(state).map_err(|e| io(dir)(std::io::Error::other(e)))?;
        write_durably(&state_file, (json + "\n").as_bytes())?;
    }
    let runs = dir.join("runs");
    fs::create_dir_all(&runs).map_err(io(&runs))?;
    let mut done = BTreeMap::new();
    let mut entries: Vec<PathBuf> =
        fs::read_dir(&runs).map_err(io(&runs))?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        if name.starts_with('.') && name.ends_with(".partial") {
            // A run killed while being written: it is simply not finished.
            fs::remove_file(&p).map_err(io(&p))?;
            continue;
        }
        let r = read_run(&p)?;
        if r.sweep_hash != state.sweep_hash || r.run >= state.runs {
            return Err(StoreError::Changed {
                dir: dir.to_path_buf(),
                difference: format!("{} belongs to another sweep", p.display()),
            });
        }
        done.insert(r.run, r);
    }
    Ok(done)
}

/// Read a directory's state file.
///
/// Returns an error if it is missing or not a sweep state.
pub fn read_state(dir: &Path) -> Result<SweepState, StoreError> {
    let path = dir.join("sweep-state.json");
    let text = fs::read_to_string(&path).map_err(|_| StoreError::NotOurs(dir.to_path_buf()))?;
    let s: SweepState =
        serde_json::from_str(&text).map_err(|e| StoreError::Corrupt { path: path.clone(), why: e.to_string() })?;
    if s.format != STATE_FORMAT || s.format_version != 1 {
        return Err(StoreError::Corrupt {
            path,
            why: format!("format {} v{} is not {STATE_FORMAT} v1", s.format, s.format_version),
        });
    }
    Ok(s)
}

fn read_run(path: &Path) -> Result<RunRecord, StoreError> {
    let text = fs::read_to_string(path).map_err(io(path))?;
    let r: RunRecord = serde_json::from_str(&text)
        .map_err(|e| StoreError::Corrupt { path: path.to_path_buf(), why: e.to_string() })?;
    if r.format != RUN_FORMAT {
        return Err(StoreError::Corrupt {
            path: path.to_path_buf(),
            why: format!("format {} is not {RUN_FORMAT}", r.format),
        });
    }
    Ok(r)
}

/// The records of shard directories of one sweep, checked to be one sweep and complete.
///
/// Returns an error naming the directory if one is not a sweep directory or holds another
/// sweep (naming the difference), or naming the run indices missing from all shards or
/// present in two.
pub fn gather(shards: &[PathBuf]) -> Result<(SweepState, Vec<RunRecord>), StoreError> {
    let Some(first) = shards.first() else {
        return Err(StoreError::Merge("no shard directory given".into()));
    };
    let state = read_state(first)?;
    let mut all: BTreeMap<usize, (RunRecord, PathBuf)> = BTreeMap::new();
    let mut twice = Vec::new();
    for dir in shards {
        let s = read_state(dir)?;
        if let Some(d) = s.difference(&state) {
            return Err(StoreError::Merge(format!("{} is another sweep than {}: {d}", dir.display(), first.display())));
        }
        for (k, r) in open(dir, &s)? {
            if let Some((_, other)) = all.get(&k) {
                twice.push(format!("run {k} in {} and {}", other.display(), dir.display()));
                continue;
            }
            all.insert(k, (r, dir.clone()));
        }
    }
    if !twice.is_empty() {
        return Err(StoreError::Merge(format!("runs given twice: {}", twice.join("; "))));
    }
    let missing: Vec<usize> = (0..state.runs).filter(|k| !all.contains_key(k)).collect();
    if !missing.is_empty() {
        return Err(StoreError::Merge(format!(
            "{} of {} runs are in no shard: {} (is a shard missing or unfinished?)",
            missing.len(),
            state.runs,
            ranges(&missing)
        )));
    }
    Ok((state, all.into_values().map(|(r, _)| r).collect()))
}

/// `0, 3-5, 9` for [0, 3, 4, 5, 9].
pub fn ranges(v: &[usize]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut k = 0;
    while k < v.len() {
        let start = v[k];
        while k + 1 < v.len() && v[k + 1] == v[k] + 1 {
            k += 1;
        }
        out.push(if v[k] == start { start.to_string() } else { format!("{start}-{}", v[k]) });
        k += 1;
    }
    out.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_partition_the_runs() {
        assert_eq!(Shard::parse("2/3"), Ok(Shard { k: 2, n: 3 }));
        assert_eq!(Shard::parse("0/3").unwrap_err(), "--shard 0/3: K counts from 1 to N = 3");
        assert_eq!(Shard::parse("4/3").unwrap_err(), "--shard 4/3: K counts from 1 to N = 3");
        assert!(Shard::parse("2").is_err() && Shard::parse("1/0").is_err() && Shard::parse("a/3").is_err());
        // Every run in exactly one of 3 shards.
        for i in 0..20 {
            assert_eq!((1..=3).filter(|&k| Shard { k, n: 3 }.takes(i)).count(), 1);
        }
    }

    #[test]
    fn cluster_variables_give_the_shard() {
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |name: &str| pairs.iter().find(|(k, _)| *k == name).map(|(_, v)| v.to_string())
        };
        // `sbatch --array=0-7`: task 3 of 8 is shard 4/8.
        let s = Shard::from_env(env(&[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_COUNT", "8"),
        ]));
        assert_eq!(s, Ok(Some(Shard { k: 4, n: 8 })));
        // `--array=1-5` with MAX only; `--array=0-10:5` (0, 5, 10) with a step.
        let s = Shard::from_env(env(&[
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_MAX", "5"),
        ]));
        assert_eq!(s, Ok(Some(Shard { k: 5, n: 5 })));
        let s = Shard::from_env(env(&[
            ("SLURM_ARRAY_TASK_ID", "10"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_MAX", "10"),
            ("SLURM_ARRAY_TASK_STEP", "5"),
        ]));
        assert_eq!(s, Ok(Some(Shard { k: 3, n: 3 })));
        let s = Shard::from_env(env(&[("JOB_COMPLETION_INDEX", "0"), ("JOB_COMPLETIONS", "4")]));
        assert_eq!(s, Ok(Some(Shard { k: 1, n: 4 })));
        assert_eq!(Shard::from_env(env(&[])), Ok(None));
        assert!(
            Shard::from_env(env(&[("SLURM_ARRAY_TASK_ID", "3")]))
                .unwrap_err()
                .contains("without SLURM_ARRAY_TASK_COUNT")
        );
        assert!(Shard::from_env(env(&[("JOB_COMPLETION_INDEX", "2")])).unwrap_err().contains("JOB_COMPLETIONS"));
    }

    #[test]
    fn ranges_are_compact() {
        assert_eq!(ranges(&[0, 3, 4, 5, 9]), "0, 3-5, 9");
        assert_eq!(ranges(&[]), "");
    }
}
