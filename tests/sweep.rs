//! `catoa sweep`: a grid × seeds, one row per run, aggregates, determinism, errors.

use crate::common::{catoa, load, scenario_path, scratch_dir};
use std::path::Path;

fn sweep_into(out: &Path, threads: &str) {
    let run = catoa()
        .env("RAYON_NUM_THREADS", threads)
        .arg("sweep")
        .arg(scenario_path("tests/scenarios/sweep-ideal.toml"))
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
}

#[test]
fn sweep_rows_equal_single_runs_whatever_the_thread_count() {
    let dir = scratch_dir("sweep");
    let (one, two) = (dir.join("one"), dir.join("two"));
    sweep_into(&one, "1");
    sweep_into(&two, "2");
    for f in ["rows.csv", "rows.json", "aggregate.csv", "aggregate.json", "sweep.toml"] {
        let (a, b) = (std::fs::read(one.join(f)).unwrap(), std::fs::read(two.join(f)).unwrap());
        assert!(a == b, "{f} differs between 1 and 2 threads");
    }
    let rows: Vec<serde_json::Value> = serde_json::from_slice(&std::fs::read(one.join("rows.json")).unwrap()).unwrap();
    assert_eq!(rows.len(), 6, "2 grid points × 3 seeds");
    // Each row is the run `catoa run` would make with the same overrides.
    for r in &rows {
        let comp = r["values"]["protocol.skew_compensation"].as_bool().unwrap();
        let seed = r["seed"].as_u64().unwrap();
        let s = load(
            "scenarios/ideal-smnr.toml",
            &[
                "periods=50",
                "output.trace=false",
                &format!("protocol.skew_compensation={comp}"),
                &format!("seed={seed}"),
            ],
        );
        let single = scenarios::run_scenario(&s, scenarios::RunOptions::default()).unwrap().summary;
        assert_eq!(r["summary"]["ranging_rmse_m"]["raw"].as_f64().unwrap(), single.ranging_rmse_m["raw"]);
    }
    // The aggregate: mean and the Student-t 95 % interval, t(0.975, 2) = 4.303 (published tables).
    let agg: Vec<serde_json::Value> =
        serde_json::from_slice(&std::fs::read(one.join("aggregate.json")).unwrap()).unwrap();
    assert_eq!(agg.len(), 2);
    for (p, a) in agg.iter().enumerate() {
        let v: Vec<f64> =
            rows[3 * p..3 * p + 3].iter().map(|r| r["summary"]["ranging_rmse_m"]["raw"].as_f64().unwrap()).collect();
        let mean = v.iter().sum::<f64>() / 3.0;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 2.0).sqrt();
        let m = &a["metrics"]["ranging_rmse_m.raw"];
        assert!((m["mean"].as_f64().unwrap() - mean).abs() <= 1e-12 * mean);
        let half = m["ci95_high"].as_f64().unwrap() - m["mean"].as_f64().unwrap();
        assert!((half - 4.303 * sd / 3f64.sqrt()).abs() <= 1e-3 * half, "{half}");
    }
    // Without skew compensation the clocks' 20 ppm make metres of error; with it, ~1 mm.
    let csv = std::fs::read_to_string(one.join("aggregate.csv")).unwrap();
    assert!(csv.starts_with("point,protocol.skew_compensation,metric,n,mean,std,ci95_low,ci95_high\n"), "{csv}");
    let means: Vec<f64> = agg.iter().map(|a| a["metrics"]["ranging_rmse_m.raw"]["mean"].as_f64().unwrap()).collect();
    assert!(means[0] < 5e-3 && means[1] > 1.0, "{means:?}");
}

fn sweep_error(dir: &Path, text: &str) -> String {
    let file = dir.join("bad.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    let run = catoa().arg("sweep").arg(&file).arg("--out").arg(&out).output().unwrap();
    assert!(!run.status.success(), "{text}");
    assert!(!out.exists(), "nothing written for a bad sweep");
    String::from_utf8_lossy(&run.stderr).into_owned()
}

#[test]
fn sweep_errors_name_the_file_line_and_key() {
    let dir = scratch_dir("sweep-errors");
    let scenario = scenario_path("scenarios/ideal-smnr.toml");
    let head = format!("name = \"bad\"\nscenario = {:?}\n", scenario.to_str().unwrap());
    // A misspelt top-level key.
    let e = sweep_error(&dir, &format!("{head}seed = [1, 2]\n"));
    assert!(e.contains("bad.toml:3:1") && e.contains("seed"), "{e}");
    // A grid key the scenario does not have: the sweep file's line, not a --set.
    let e = sweep_error(&dir, &format!("{head}seeds = [1]\n[grid]\n\"protocol.skew_compensaton\" = [true]\n"));
    assert!(e.contains("bad.toml:5:1") && e.contains("skew_compensaton"), "{e}");
    // A value out of range in the grid.
    let e = sweep_error(&dir, &format!("{head}seeds = [1]\n[grid]\nperiods = [10, 0]\n"));
    assert!(e.contains("bad.toml:5:1") && e.contains("periods") && e.contains("= 0"), "{e}");
    // A grid key with a single value instead of a list.
    let e = sweep_error(&dir, &format!("{head}seeds = [1]\n[grid]\nperiods = 10\n"));
    assert!(e.contains("bad.toml:5:1") && e.contains("array"), "{e}");
    // Seeds of the wrong shape, and the seed swept as a key.
    let e = sweep_error(&dir, &format!("{head}seeds = \"1\"\n"));
    assert!(e.contains("bad.toml:3:1") && e.contains("list of seeds"), "{e}");
    let e = sweep_error(&dir, &format!("{head}seeds = [1]\n[grid]\nseed = [1, 2]\n"));
    assert!(e.contains("bad.toml:5:1") && e.contains("seeds"), "{e}");
    // The seed set from the command line: the sweep owns the seeds.
    let file = dir.join("ok.toml");
    std::fs::write(&file, format!("{head}seeds = [1]\n")).unwrap();
    let run = catoa().arg("sweep").arg(&file).args(["--set", "seed=3", "--out"]).arg(dir.join("o")).output().unwrap();
    let e = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success() && e.contains("--set seed=3") && e.contains("seeds"), "{e}");
    // A chart against a key that is not in the grid, and one that leaves a grid key free.
    let grid = "seeds = [1]\n[grid]\nperiods = [10, 20]\n\"protocol.skew_compensation\" = [true, false]\n";
    let e = sweep_error(&dir, &format!("{head}{grid}[plot]\nx = \"nodes.count\"\nseries = \"periods\"\n"));
    assert!(e.contains("bad.toml:8:1") && e.contains("plot.x") && e.contains("not a grid key"), "{e}");
    let e = sweep_error(&dir, &format!("{head}{grid}[plot]\nx = \"periods\"\n"));
    assert!(e.contains("plot.x") && e.contains("protocol.skew_compensation") && e.contains("fixed"), "{e}");
    let e = sweep_error(&dir, &format!("{head}{grid}[plot]\nx = \"protocol.skew_compensation\"\n"));
    assert!(e.contains("plot.x") && e.contains("non-numeric"), "{e}");
    // A scenario that does not exist.
    let e = sweep_error(&dir, "name = \"bad\"\nscenario = \"nowhere.toml\"\nseeds = [1]\n");
    assert!(e.contains("nowhere.toml"), "{e}");
}

#[test]
fn a_sweep_plot_charts_each_series_value_and_skips_unreported_metrics() {
    let dir = scratch_dir("sweep-plot");
    let scenario = scenario_path("scenarios/ideal-smnr.toml");
    let file = dir.join("plot.toml");
    std::fs::write(
        &file,
        format!(
            "name = \"plot\"\nscenario = {:?}\nseeds = [1, 2]\n[set]\noutput.trace = false\n\
             [grid]\nperiods = [10, 20]\n\"protocol.skew_compensation\" = [true, false]\n\
             [plot]\nx = \"periods\"\nseries = \"protocol.skew_compensation\"\n",
            scenario.to_str().unwrap()
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let run = catoa().arg("sweep").arg(&file).arg("--out").arg(&out).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let mut pngs: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".png"))
        .collect();
    pngs.sort();
    // Ideal SM-NR runs report ranging RMSE only: two charts, none for localization.
    assert_eq!(pngs, ["ranging_rmse_m-false.png", "ranging_rmse_m-true.png"]);
    for p in &pngs {
        let bytes = std::fs::read(out.join(p)).unwrap();
        // A PNG whose IHDR says 1000 × 640.
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{p}");
        assert_eq!((&bytes[16..20], &bytes[20..24]), (&1000u32.to_be_bytes()[..], &640u32.to_be_bytes()[..]), "{p}");
    }
    assert!(!std::fs::read_dir(&out).unwrap().any(|e| e.unwrap().file_name().to_string_lossy().starts_with('.')));
}

/// A sweep of cold starts trains their warm start once and every later run inherits it: each
/// row must still be what a fresh `catoa run` (its own warm-start training) writes.
#[test]
fn cold_starts_in_a_sweep_equal_fresh_runs() {
    let dir = scratch_dir("sweep-cold");
    let file = dir.join("cold.toml");
    let scenario = scenario_path("scenarios/cold-start-swarm.toml");
    let set = "periods = 30\n\"nodes.count\" = 8\n\"experiment.warm_start_set\" = [\"periods=100\"]\n";
    std::fs::write(
        &file,
        format!("name = \"cold\"\nscenario = {:?}\nseeds = [4, 5]\n[set]\n{set}", scenario.to_str().unwrap()),
    )
    .unwrap();
    let out = dir.join("out");
    let run = catoa().env("RAYON_NUM_THREADS", "2").arg("sweep").arg(&file).arg("--out").arg(&out).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let rows: Vec<serde_json::Value> = serde_json::from_slice(&std::fs::read(out.join("rows.json")).unwrap()).unwrap();
    assert_eq!(rows.len(), 2);
    for r in &rows {
        let seed = r["seed"].as_u64().unwrap();
        let one = dir.join(format!("run-{seed}"));
        let single = catoa()
            .arg("run")
            .arg(&scenario)
            .args([
                "--set",
                "periods=30",
                "--set",
                "nodes.count=8",
                "--set",
                "experiment.warm_start_set=[\"periods=100\"]",
            ])
            .args(["--set", &format!("seed={seed}"), "--out"])
            .arg(&one)
            .output()
            .unwrap();
        assert!(single.status.success(), "{}", String::from_utf8_lossy(&single.stderr));
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(one.join("summary.json")).unwrap()).unwrap();
        assert_eq!(r["summary"], summary, "seed {seed}: the sweep's row differs from a fresh run");
    }
}

/// A layout on which a cold start cannot be made (node 7 is 3 km from the rest, so no one
/// hears it) fails that fit, not the sweep: the methods that need its o are counted in
/// `fit_failures` with the reason and left out of the row, the others are still scored.
#[test]
fn a_cold_start_that_fails_on_a_layout_is_counted_not_fatal() {
    let dir = scratch_dir("sweep-fit-failure");
    // The shipped swarm with its placement replaced (an override would merge the tables).
    let swarm = std::fs::read_to_string(scenario_path("scenarios/cold-start-swarm.toml")).unwrap();
    let far = "[[0, 0, 1], [3, 0, 1], [6, 0, 1], [0, 3, 1], [3, 3, 1], [6, 3, 1], [0, 6, 1], [3000, 6, 1]]";
    let placement = swarm.lines().find(|l| l.starts_with("placement = ")).unwrap();
    let warm = scenario_path("scenarios/paper/warm-start.toml");
    let text = swarm
        .replace(placement, &format!("placement = {{ kind = \"explicit\", positions_m = {far} }}"))
        .replace("\"paper/warm-start.toml\"", &format!("{:?}", warm.to_str().unwrap()));
    let scenario = dir.join("far-swarm.toml");
    std::fs::write(&scenario, text).unwrap();
    let set = "periods = 30\n\"nodes.count\" = 8\n\"experiment.warm_start_set\" = [\"periods=100\"]\n\
               \"experiment.methods\" = [\"raw\", \"shalaby2023\", \"catoa\", \"catoa-eq9\", \"oracle\"]\n";
    let file = dir.join("far.toml");
    std::fs::write(
        &file,
        format!("name = \"far\"\nscenario = {:?}\nseeds = [4]\n[set]\n{set}", scenario.to_str().unwrap()),
    )
    .unwrap();
    let out = dir.join("out");
    let run = catoa().arg("sweep").arg(&file).arg("--out").arg(&out).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("catoa: fit failed in 1 runs"), "{stdout}");
    let rows: Vec<serde_json::Value> = serde_json::from_slice(&std::fs::read(out.join("rows.json")).unwrap()).unwrap();
    let summary = &rows[0]["summary"];
    let failures = summary["experiment"]["fit_failures"].as_array().unwrap();
    let failed: Vec<&str> = failures.iter().map(|f| f["method"].as_str().unwrap()).collect();
    assert_eq!(failed, ["shalaby2023", "catoa", "catoa-eq9"]);
    for f in failures {
        assert_eq!(f["topologies"], 1);
        assert!(f["error"].as_str().unwrap().contains("node 7 takes part in no measurement"), "{f}");
    }
    let scored: Vec<&String> = summary["ranging_rmse_m"].as_object().unwrap().keys().collect();
    assert_eq!(scored, ["oracle", "raw"]);
    // rows.csv: the count in its own column, no column for the failed method's RMSE.
    let csv = std::fs::read_to_string(out.join("rows.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    let cell = |name: &str| header.iter().position(|h| *h == name).map(|k| row[k]);
    assert_eq!(cell("fit_failures.catoa"), Some("1"));
    assert_eq!(cell("ranging_rmse_m.catoa"), None, "{csv}");
    assert!(cell("ranging_rmse_m.raw").is_some_and(|v| v.parse::<f64>().is_ok()));
}
