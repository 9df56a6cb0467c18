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
    // A scenario that does not exist.
    let e = sweep_error(&dir, "name = \"bad\"\nscenario = \"nowhere.toml\"\nseeds = [1]\n");
    assert!(e.contains("nowhere.toml"), "{e}");
}
