//! `catoa train` → `catoa calibrate` → `catoa run --model --offsets`, end to end.

use crate::common::{catoa, scenario_path, scratch_dir};

#[test]
fn train_calibrate_and_run_with_a_saved_model() {
    let dir = scratch_dir("tools");
    let model = dir.join("model.json");
    let offsets = dir.join("offsets.json");
    let run = catoa()
        .args([
            "train",
            scenario_path("scenarios/paper/warm-start.toml").to_str().unwrap(),
            "--set",
            "periods=100",
            "--out",
        ])
        .arg(&model)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    // New nodes: the first cold-start topology, 20 periods to estimate o.
    let scenario = dir.join("new.toml");
    std::fs::write(
        &scenario,
        r#"name = "new"
seed = 101
periods = 20
[nodes]
count = 8
antennas_m = [[0.1, 0.1, 0.0], [-0.1, 0.1, 0.0], [-0.1, -0.1, 0.0], [0.1, -0.1, 0.0]]
placement = { kind = "explicit", positions_m = [[0.0, 0.0, 1.0], [6.0, 0.0, 1.0], [12.0, 0.0, 1.0], [12.0, 6.0, 1.0], [12.0, 12.0, 1.0], [6.0, 12.0, 1.0], [0.0, 12.0, 1.0], [0.0, 6.0, 1.0]] }
[radio]
kind = "dw1000"
cir = "window"
[output]
trace = false
"#,
    )
    .unwrap();
    let run = catoa().arg("calibrate").arg(&model).arg(&scenario).arg("--out").arg(&offsets).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let out = dir.join("run");
    let run = catoa()
        .arg("run")
        .arg(&scenario)
        .args(["--set", "periods=100", "--model"])
        .arg(&model)
        .arg("--offsets")
        .arg(&offsets)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let (raw, cal) =
        (summary["ranging_rmse_m"]["raw"].as_f64().unwrap(), summary["ranging_rmse_m"]["catoa"].as_f64().unwrap());
    // The raw error is the new nodes' antenna delays (tens of cm); calibrated, a few cm.
    assert!(cal < 0.5 * raw, "catoa {cal} vs raw {raw}");
    // The catoa figure is the nodes' own estimates from stamps they calibrated on board: both
    // ends of every pair, so twice the raw estimates, and the broadcast cost beside it.
    assert!(summary["bytes_per_node_per_period"]["catoa"].as_f64().unwrap() > 0.0);
    // Offsets for another number of nodes are refused before anything runs.
    let mut short: serde_json::Value = serde_json::from_slice(&std::fs::read(&offsets).unwrap()).unwrap();
    short["offsets_s"].as_array_mut().unwrap().truncate(3);
    let short_path = dir.join("short.json");
    // A file whose parts disagree (3 offsets, 8 standard errors) is refused as such.
    std::fs::write(&short_path, short.to_string()).unwrap();
    let run = catoa().arg("run").arg(&scenario).arg("--model").arg(&model).arg("--offsets").arg(&short_path).output();
    let stderr = String::from_utf8_lossy(&run.as_ref().unwrap().stderr).to_string();
    assert!(stderr.contains("short.json: 8 standard errors for 3 offsets"), "{stderr}");
    // A whole file for 3 nodes.
    short["offsets_std_s"].as_array_mut().unwrap().truncate(3);
    short["positions_m"].as_array_mut().unwrap().truncate(3);
    std::fs::write(&short_path, short.to_string()).unwrap();
    let run = catoa()
        .arg("run")
        .arg(&scenario)
        .args(["--model"])
        .arg(&model)
        .arg("--offsets")
        .arg(&short_path)
        .arg("--out")
        .arg(dir.join("short-run"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success() && stderr.contains("3 offsets") && stderr.contains("8 nodes"), "{stderr}");
    assert!(!dir.join("short-run").exists(), "nothing half-written");
    // A scenario the model cannot read is refused with a reason.
    let run = catoa()
        .arg("calibrate")
        .arg(&model)
        .arg(scenario_path("scenarios/ideal-smnr.toml"))
        .arg("--out")
        .arg(dir.join("x.json"))
        .output()
        .unwrap();
    assert!(!run.status.success() && String::from_utf8_lossy(&run.stderr).contains("dw1000"));
}

/// Built without `--features rerun`, the binary refuses `--rerun` and carries none of the
/// rerun SDK (its crate names appear in every build that links it: panic locations, symbols).
#[cfg(not(feature = "rerun"))]
#[test]
fn binary_without_the_feature_holds_no_rerun_code() {
    let bytes = std::fs::read(env!("CARGO_BIN_EXE_catoa")).unwrap();
    assert!(!bytes.windows(6).any(|w| w == b"re_sdk"), "re_sdk found in a build without the feature");
    let out = catoa()
        .arg("run")
        .arg(scenario_path("tests/scenarios/viz-small.toml"))
        .args(["--rerun", "spawn", "--out"])
        .arg(scratch_dir("no-rerun").join("o"))
        .output()
        .unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--features rerun"));
}
