//! Shared by every benchmark: criterion's configuration, and after the run its statistics
//! (median with its 95 % interval, median absolute deviation, mean, standard deviation) for
//! each benchmark of this binary, written to `results/perf/<bench>.json`.
//!
//! Criterion keeps its estimates in `<target>/criterion/<id>/new/`; this reads them back
//! from there (its `benchmark.json` names the id, `estimates.json` holds the statistics),
//! for the benchmarks written since this binary started (those it ran, not older ones).

#![allow(dead_code)]

use criterion::Criterion;
use std::path::{Path, PathBuf};

/// criterion's output folder: `<target>/criterion`, the target folder found from this
/// binary's path (`<target>/<profile>/deps/<bench>`).
fn criterion_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the benchmark's own path");
    let target = exe.ancestors().nth(3).map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("target"));
    target.join("criterion")
}

/// criterion configured for these benchmarks: `samples` samples (criterion's minimum is
/// 10), the command line's options applied.
pub fn criterion(samples: usize, measurement_s: f64) -> Criterion {
    Criterion::default()
        .output_directory(&criterion_dir())
        .sample_size(samples)
        .measurement_time(std::time::Duration::from_secs_f64(measurement_s))
        .configure_from_args()
}

/// One benchmark's statistics, ns per iteration.
fn summary(dir: &Path) -> Option<(String, serde_json::Value)> {
    let read = |f: &str| -> Option<serde_json::Value> {
        serde_json::from_str(&std::fs::read_to_string(dir.join(f)).ok()?).ok()
    };
    let bench = read("benchmark.json")?;
    let est = read("estimates.json")?;
    let id = bench["full_id"].as_str()?.to_string();
    let point = |k: &str| est[k]["point_estimate"].as_f64();
    let ci = |k: &str| {
        let c = &est[k]["confidence_interval"];
        Some([c["lower_bound"].as_f64()?, c["upper_bound"].as_f64()?])
    };
    let sample: serde_json::Value = read("sample.json")?;
    let iterations: f64 = sample["iters"].as_array()?.iter().filter_map(|x| x.as_f64()).sum();
    Some((
        id.clone(),
        serde_json::json!({
            "id": id,
            "median_ns": point("median")?,
            "median_ci95_ns": ci("median")?,
            "median_abs_dev_ns": point("median_abs_dev")?,
            "mean_ns": point("mean")?,
            "std_dev_ns": point("std_dev")?,
            "samples": sample["iters"].as_array()?.len(),
            "iterations": iterations,
        }),
    ))
}

/// Write `results/perf/<bench>.json` (or `$CATOA_PERF_JSON`, for scripts that take a
/// filtered run's figures) with the statistics of every benchmark criterion wrote since
/// `started` (what this binary ran), sorted by id, and print where it went.
pub fn write(bench: &str, started: std::time::SystemTime) {
    let mut found = Vec::new();
    let mut stack = vec![criterion_dir()];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else { continue };
        for e in entries.flatten() {
            let p = e.path();
            if p.file_name().is_some_and(|n| n == "new") {
                let fresh =
                    std::fs::metadata(p.join("estimates.json")).and_then(|m| m.modified()).is_ok_and(|t| t >= started);
                if let Some((id, s)) = summary(&p).filter(|_| fresh) {
                    found.push((id, s));
                }
            } else if p.is_dir() {
                stack.push(p);
            }
        }
    }
    found.sort_by(|a, b| a.0.cmp(&b.0));
    let path = match std::env::var_os("CATOA_PERF_JSON") {
        Some(p) => PathBuf::from(p),
        None => {
            let out = Path::new(env!("CARGO_MANIFEST_DIR")).ancestors().find(|p| p.join("results").is_dir());
            let Some(root) = out else {
                eprintln!("no results/ folder above {}: statistics not written", env!("CARGO_MANIFEST_DIR"));
                return;
            };
            root.join("results/perf").join(format!("{bench}.json"))
        }
    };
    let doc = serde_json::json!({
        "bench": bench,
        "command": match env!("CARGO_PKG_NAME") {
            "catoa" => format!("cargo bench --bench {bench}"),
            pkg => format!("cargo bench -p {pkg} --bench {bench}"),
        },
        "threads": std::thread::available_parallelism().map_or(1, |n| n.get()),
        "benchmarks": found.into_iter().map(|(_, s)| s).collect::<Vec<_>>(),
    });
    let text = serde_json::to_string_pretty(&doc).expect("JSON") + "\n";
    match std::fs::create_dir_all(path.parent().expect("parent")).and_then(|_| std::fs::write(&path, text)) {
        Ok(()) => println!("statistics: {}", path.display()),
        Err(e) => eprintln!("{}: {e}", path.display()),
    }
}
