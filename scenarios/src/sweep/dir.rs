//! `catoa sweep` and `catoa sweep merge` on their directories: run what is not yet done (all
//! of a sweep, or one shard's share), store each run as it ends, and write the outputs once
//! every run is there; merge shard directories into the directory the unsharded sweep writes.

use crate::sweep::aggregate::{PointAggregate, aggregate_points};
use crate::sweep::store::{RunRecord, Shard, SweepIdentity, SweepState, gather, open, store, write_durably};
use crate::sweep::{Sweep, SweepError, run_sweep, write_outputs};
use std::path::{Path, PathBuf};

/// What a sweep command did.
#[derive(Clone, Debug)]
pub struct SweepOutcome {
    /// The directory.
    pub dir: PathBuf,
    /// This invocation's share of the runs (all without a shard).
    pub share: usize,
    /// Of those, finished before this invocation.
    pub already_done: usize,
    /// Run now.
    pub ran: usize,
    /// Per grid point, when the directory holds the whole sweep (not a shard).
    pub aggregates: Option<Vec<PointAggregate>>,
}

/// The directory a sweep writes by default: results/sweeps/<name>/, a shard's
/// results/sweeps/<name>/shards/K-of-N/.
pub fn default_dir(sweep: &Sweep, shard: Option<Shard>) -> PathBuf {
    let base = Path::new("results").join("sweeps").join(&sweep.name);
    match shard {
        Some(s) => base.join("shards").join(format!("{}-of-{}", s.k, s.n)),
        None => base,
    }
}

/// Run `sweep` (loaded with `overrides`, as written) into `dir`: the runs of `shard` (all
/// without one; `1/1` is the whole sweep) not finished there yet, each stored as it ends.
/// `started(share, already_done)` is called before the first run, `progress(finished, to_run)`
/// after each. Without a shard the outputs (rows, aggregates) are written once all runs are in.
///
/// Returns an error if `dir` holds something else or another sweep or shard, a run fails
/// (the runs finished before it stay stored), or a file cannot be written.
pub fn run_into(
    sweep: &Sweep,
    overrides: &[String],
    shard: Option<Shard>,
    dir: &Path,
    started: impl FnOnce(usize, usize),
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<SweepOutcome, SweepError> {
    let shard = shard.filter(|s| s.n > 1);
    let identity = SweepIdentity {
        name: &sweep.name,
        runs: sweep.runs.len(),
        keys: &sweep.keys,
        sweep_text: &sweep.text,
        scenario_text: &sweep.scenario_text,
        overrides,
    };
    let state = SweepState::new(identity, shard);
    let done = open(dir, &state)?;
    let share: Vec<usize> = (0..sweep.runs.len()).filter(|&k| shard.is_none_or(|s| s.takes(k))).collect();
    let todo: Vec<usize> = share.iter().copied().filter(|k| !done.contains_key(k)).collect();
    let already_done = share.len() - todo.len();
    started(share.len(), already_done);
    run_sweep(sweep, &state.sweep_hash, &todo, &|record| Ok(store(dir, &record)?), progress)?;
    let aggregates = match shard {
        Some(_) => None,
        None => {
            // Read back what is on disk, so a resumed sweep writes from the same records.
            let all: Vec<RunRecord> = open(dir, &state)?.into_values().collect();
            write_outputs(dir, &sweep.keys, &sweep.text, &all)?;
            Some(aggregate_points(&all))
        }
    };
    Ok(SweepOutcome { dir: dir.to_path_buf(), share: share.len(), already_done, ran: todo.len(), aggregates })
}

/// Merge shard directories of one sweep into `out`: the directory the unsharded sweep writes,
/// byte for byte (state, run files and outputs). Staged and renamed into place.
///
/// Returns an error, writing nothing, if a directory is not a sweep shard, the shards are of
/// different sweeps (naming what differs), runs are missing from all or given twice (naming
/// them), `out` holds something that is not a sweep directory, or a file cannot be written.
pub fn merge_into(out: &Path, shards: &[PathBuf]) -> Result<Vec<PointAggregate>, SweepError> {
    let (state, records) = gather(shards)?;
    if out.exists() && !out.join("sweep-state.json").is_file() {
        return Err(crate::sweep::store::StoreError::NotOurs(out.to_path_buf()).into());
    }
    let whole = SweepState { shard: None, ..state };
    crate::staged::write_dir(
        out,
        |staging| {
            std::fs::create_dir_all(staging.join("runs"))
                .map_err(|source| SweepError::Io { path: staging.join("runs"), source })?;
            let json = serde_json::to_string_pretty(&whole).map_err(|e| SweepError::Io {
                path: staging.join("sweep-state.json"),
                source: std::io::Error::other(e),
            })?;
            write_durably(&staging.join("sweep-state.json"), (json + "\n").as_bytes())?;
            for r in &records {
                store(staging, r)?;
            }
            write_outputs(staging, &whole.keys, &whole.sweep_text, &records)?;
            Ok(aggregate_points(&records))
        },
        |path, source| SweepError::Io { path, source },
    )
}
