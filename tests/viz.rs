//! rerun recordings (`--features rerun`): what they hold, read back with rerun's own reader;
//! they never change results; same seed, equal recordings.

use crate::common::{catoa, load, scenario_path, scratch_dir};
use std::path::Path;
use std::process::Command;

const SCENARIO: &str = "tests/scenarios/viz-small.toml";

fn run(out: &Path, extra: &[&str]) {
    let run = catoa().arg("run").arg(scenario_path(SCENARIO)).arg("--out").arg(out).args(extra).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
}

/// The `rerun` command line (`pip install rerun-sdk==0.36.3` puts it on PATH).
fn rerun_cli(args: &[&str]) -> std::process::Output {
    Command::new("rerun")
        .args(args)
        .env("RERUN_ANALYTICS", "0")
        .output()
        .expect("the `rerun` CLI is needed: pip install rerun-sdk==0.36.3")
}

#[test]
fn recording_reads_back_with_rerun_s_own_reader_and_changes_nothing() {
    let dir = scratch_dir("viz");
    let rrd = dir.join("a.rrd");
    run(&dir.join("plain"), &[]);
    run(&dir.join("watched"), &["--rerun", &format!("save={}", rrd.display()), "--rerun-cir", "1,0"]);
    // Logging never changes simulation results.
    let (plain, watched) = (
        std::fs::read(dir.join("plain/summary.json")).unwrap(),
        std::fs::read(dir.join("watched/summary.json")).unwrap(),
    );
    assert!(plain == watched, "summary.json differs with --rerun");

    // rerun-sdk's Python reader.
    let read = Command::new("python3").arg(scenario_path("tests/rrd_read.py")).arg(&rrd).output().unwrap();
    assert!(read.status.success(), "{}", String::from_utf8_lossy(&read.stderr));
    let got: serde_json::Value = serde_json::from_slice(&read.stdout).unwrap();
    let entities = got["entities"].as_object().unwrap();
    let s = load(SCENARIO, &[]);
    let periods = s.periods;
    let mut expected = vec!["/scenario".to_string(), "/world".into(), "/world/ranges".into()];
    for k in 0..4 {
        expected.push(format!("/world/nodes/{k}/truth"));
        expected.push(format!("/world/nodes/{k}/trajectory"));
        expected.push(format!("/world/nodes/{k}/estimate/raw"));
    }
    for (i, j) in [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)] {
        expected.push(format!("/metrics/range_error/raw/{i}-{j}"));
    }
    for part in ["magnitude", "first_path", "threshold"] {
        expected.push(format!("/cir/1-0/{part}"));
    }
    let mut have: Vec<String> = entities.keys().cloned().collect();
    have.sort();
    expected.sort();
    assert_eq!(have, expected);
    // One time point per period on `period` and `sim_time`, no wall-clock timeline.
    for (path, info) in entities {
        if info["static"].as_bool().unwrap() {
            continue;
        }
        assert_eq!(info["rows"].as_u64().unwrap(), periods, "{path}");
        assert_eq!(info["timelines"], serde_json::json!(["period", "sim_time"]), "{path}");
    }
    // Node 0's true positions at each period's start, in closed form: the scenario drives it
    // counter-clockwise round a 1 m circle about its placement (0, 0, 1) at 1 m/s from phase 0,
    // so at period p (t = 0.1 p s) it is at (cos t, sin t, 1) (one antenna, at the body origin).
    let truth = got["truth0"].as_array().unwrap();
    assert_eq!(truth.len() as u64, periods);
    for (p, logged) in truth.iter().enumerate() {
        let t = 0.1 * p as f64;
        let want = [t.cos(), t.sin(), 1.0];
        let xyz: Vec<f64> = logged.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        for (a, b) in xyz.iter().zip(want) {
            // Points3D stores f32.
            assert!((a - b).abs() < 1e-6, "period {p}: logged {xyz:?}, truth {want:?}");
        }
    }
    // Node 0 moves (a circle of 1 m), so the test sees more than one position.
    assert!(truth.first() != truth.last());

    // rerun's own tools: the file verifies; two same-seed runs compare equal; another seed does not.
    let v = rerun_cli(&["rrd", "verify", rrd.to_str().unwrap()]);
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
    let again = dir.join("b.rrd");
    run(&dir.join("again"), &["--rerun", &format!("save={}", again.display()), "--rerun-cir", "1,0"]);
    let c = rerun_cli(&["rrd", "compare", rrd.to_str().unwrap(), again.to_str().unwrap()]);
    assert!(c.status.success(), "same seed: {}", String::from_utf8_lossy(&c.stderr));
    let other = dir.join("c.rrd");
    run(
        &dir.join("other"),
        &["--set", "seed=6", "--rerun", &format!("save={}", other.display()), "--rerun-cir", "1,0"],
    );
    let c = rerun_cli(&["rrd", "compare", rrd.to_str().unwrap(), other.to_str().unwrap()]);
    assert!(!c.status.success(), "another seed must differ");
}

#[test]
fn bad_rerun_arguments_are_refused() {
    let dir = scratch_dir("viz-bad");
    for (args, needle) in [
        (vec!["--rerun", "sav=x.rrd"], "expected save=PATH.rrd"),
        (vec!["--rerun", "save=x.rrd", "--rerun-cir", "1,1"], "--rerun-cir 1,1"),
        (vec!["--rerun", "save=x.rrd", "--rerun-cir", "0,9"], "below 4"),
    ] {
        let out = catoa()
            .arg("run")
            .arg(scenario_path(SCENARIO))
            .arg("--out")
            .arg(dir.join("o"))
            .args(&args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && stderr.contains(needle), "{args:?}: {stderr}");
    }
    // An experiment cannot be watched.
    let out = catoa()
        .arg("run")
        .arg(scenario_path("scenarios/paper/warm-start.toml"))
        .args(["--set", "periods=5", "--out"])
        .arg(dir.join("e"))
        .args(["--rerun", &format!("save={}", dir.join("e.rrd").display())])
        .output()
        .unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("experiment"));
    assert!(!dir.join("e.rrd").exists() && !dir.join("e").exists(), "nothing written");
}

#[test]
fn the_binary_with_the_feature_holds_the_rerun_sdk() {
    // The positive control of `binary_without_the_feature_holds_no_rerun_code`.
    let bytes = std::fs::read(env!("CARGO_BIN_EXE_catoa")).unwrap();
    assert!(bytes.windows(6).any(|w| w == b"re_sdk"));
}

/// A tracking experiment is watched after it runs: each tracked node's truth and every
/// method's track (`world/nodes/<i>/track/<method>`), one point per period, read back with
/// rerun's own reader; the summary is the unwatched run's.
#[test]
fn a_tracking_experiment_records_each_method_s_track_beside_the_truth() {
    let dir = scratch_dir("viz-tracks");
    let rrd = dir.join("t.rrd");
    let sets = ["--set", "periods=20", "--set", "experiment.warm_start_set=[\"periods=40\"]"];
    let go = |out: &str, extra: &[String]| {
        let run = catoa()
            .arg("run")
            .arg(scenario_path("scenarios/beyond/moving-swarm.toml"))
            .args(sets)
            .arg("--out")
            .arg(dir.join(out))
            .args(extra)
            .output()
            .unwrap();
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    };
    go("plain", &[]);
    go("watched", &["--rerun".into(), format!("save={}", rrd.display())]);
    let (plain, watched) = (
        std::fs::read(dir.join("plain/summary.json")).unwrap(),
        std::fs::read(dir.join("watched/summary.json")).unwrap(),
    );
    assert!(plain == watched, "summary.json differs with --rerun");
    let read = Command::new("python3").arg(scenario_path("tests/rrd_read.py")).arg(&rrd).output().unwrap();
    assert!(read.status.success(), "{}", String::from_utf8_lossy(&read.stderr));
    let got: serde_json::Value = serde_json::from_slice(&read.stdout).unwrap();
    let entities = got["entities"].as_object().unwrap();
    let mut expected = vec!["/world".to_string()];
    for node in 4..12 {
        expected.push(format!("/world/nodes/{node}/truth"));
        for method in ["raw", "shalaby2023", "catoa", "oracle"] {
            expected.push(format!("/world/nodes/{node}/track/{method}"));
        }
    }
    let mut have: Vec<String> = entities.keys().cloned().collect();
    have.sort();
    expected.sort();
    assert_eq!(have, expected);
    for (path, info) in entities.iter().filter(|(p, _)| p.as_str() != "/world") {
        assert_eq!(info["rows"].as_u64().unwrap(), 20, "{path}");
        assert_eq!(info["timelines"], serde_json::json!(["period"]), "{path}");
    }
}
