//! Real DW1000 logs (calib::dataset): the importer on a checked-in fixture cut from the
//! outdoor static dataset, and the methods' grouped cross-validation on the whole LOS data.

use crate::common::{catoa, scenario_path, scratch_dir};
use calib::dataset::outdoor::import_dir;
use std::path::PathBuf;

fn fixture() -> PathBuf {
    scenario_path("tests/fixtures/uwb-outdoor-static")
}

#[test]
fn importer_counts_the_fixture_rows_by_reason_and_file() {
    let (rows, report) = import_dir(&fixture()).unwrap();
    // Counted by hand outside the importer (tests/fixtures/uwb-outdoor-static/README.md).
    assert_eq!(report.files, 7);
    assert_eq!(report.rows_read, 161);
    assert_eq!(report.rows_imported, 135);
    assert_eq!(rows.len(), 135);
    assert_eq!(report.skipped.get("field_count"), Some(&24), "{:?}", report.skipped);
    assert_eq!(report.skipped.get("empty_field"), Some(&1));
    assert_eq!(report.skipped.get("not_a_number"), Some(&1));
    assert_eq!(report.skipped.len(), 3);
    assert_eq!(report.skipped_by_file["LOS/height_50.0cm/56m.csv"]["not_a_number"], 1);
    assert_eq!(report.skipped_by_file["LOS/height_150.0cm/56m.csv"]["empty_field"], 1);
    assert_eq!(report.skipped_by_file["LOS/height_200.0cm/60m.csv"]["field_count"], 6);
    assert_eq!(report.empty_files, ["LOS/height_137.5cm/50m.csv"]);
    // The glued row is the only one of its file's 16 that is missing.
    let glued: Vec<usize> = rows.iter().filter(|r| r.file == "LOS/height_50.0cm/56m.csv").map(|r| r.line).collect();
    assert_eq!(glued.len(), 15);
    assert!(!glued.contains(&10));
}

#[test]
fn features_of_a_known_row() {
    let (rows, _) = import_dir(&fixture()).unwrap();
    // height_50.0cm/10m.csv line 2: CIR_PWR 6491, RXPACC 230, FP_AMPL2 15276, STD_NOISE 52,
    // Distance 10.168694, RSSI(dBm) −79.68 as logged by the device.
    let r = rows.iter().find(|r| r.file == "LOS/height_50.0cm/10m.csv" && r.line == 2).unwrap();
    assert_eq!(r.device_range_m, 10.168694);
    // Truth: tag at 1.00 m, anchor at 0.50 m, 10 m apart: √(100 + 0.25).
    assert!((r.true_range_m - 10.012_492_197_250_394).abs() < 1e-12);
    // P_R (eq. 4) is what the chip's own RSSI formula logged, to its 0.01 dB rounding.
    assert!((r.features[0] - r.logged_rssi_dbm).abs() < 0.005, "{} vs {}", r.features[0], r.logged_rssi_dbm);
    // P_F (eq. 5) = 20 log10(15276 / 52), by hand 49.36013 dB.
    assert!((r.features[1] - 49.360_126).abs() < 1e-5);
    // Both ToAs of the pair get these features (the reciprocal-channel assumption).
    let m = r.measurement(calib::features::FeatureSet::Paper);
    assert_eq!(m.features_a, m.features_c);
    assert_eq!((m.i, m.j), (0, 1));
}

#[test]
fn dataset_eval_writes_its_outputs_and_refuses_other_layouts() {
    let dir = scratch_dir("real-data");
    let out = dir.join("eval");
    let run =
        catoa().args(["dataset", "eval"]).arg(fixture()).args(["--folds", "3", "--out"]).arg(&out).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["rows"], 135);
    assert_eq!(s["skipped"]["field_count"], 24);
    for m in ["raw", "constant", "shalaby2023", "catoa"] {
        assert!(s["ranging_rmse_m"][m].as_f64().unwrap() > 0.0, "{m}");
    }
    assert!(s["nll"].get("raw").is_none() && s["coverage_95"].get("raw").is_none(), "raw has no variance");
    for m in ["constant", "per-node", "shalaby2023", "catoa"] {
        let c = s["coverage_95"][m].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&c) && s["nll"][m].as_f64().unwrap().is_finite(), "{m}");
    }
    let folds = std::fs::read_to_string(out.join("folds.csv")).unwrap();
    assert_eq!(folds.lines().count(), 1 + 3 * 5, "3 folds × 5 methods");
    // Grouped: no anchor height is in two folds' test sets.
    let heights: Vec<&str> = folds.lines().skip(1).step_by(5).map(|l| l.split(',').nth(1).unwrap()).collect();
    assert_eq!(heights, ["0.5", "1", "2"]);
    assert!(std::fs::metadata(out.join("error-vs-level.png")).unwrap().len() > 10_000);

    // A directory of another layout fails, naming it, and writes nothing.
    let bad_out = dir.join("bad");
    let run = catoa()
        .args(["dataset", "eval"])
        .arg(scenario_path("tests/scenarios"))
        .arg("--out")
        .arg(&bad_out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        !run.status.success() && stderr.contains("tests/scenarios") && stderr.contains("not the outdoor-static layout"),
        "{stderr}"
    );
    assert!(!bad_out.exists());
    // More folds than anchor heights is refused with the counts.
    let run = catoa()
        .args(["dataset", "eval"])
        .arg(fixture())
        .args(["--folds", "4", "--out"])
        .arg(&bad_out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success() && stderr.contains("4 folds") && stderr.contains("has 3"), "{stderr}");
}

/// The LOS half of the outdoor static dataset, as shipped in the repository
/// (`data/uwb-outdoor-static`, or `$CATOA_REAL_DATA`).
fn real_data() -> PathBuf {
    std::env::var_os("CATOA_REAL_DATA").map(PathBuf::from).unwrap_or_else(|| scenario_path("data/uwb-outdoor-static"))
}

#[test]
fn real_los_logs_order_the_methods_catoa_shalaby_constant_raw() {
    let dir = real_data();
    assert!(dir.is_dir(), "{}: the real dataset is needed (set CATOA_REAL_DATA)", dir.display());
    let (rows, report) = import_dir(&dir).unwrap();
    // The import report of the whole directory, against an independent count (Python csv
    // over every file: 36 719 data lines, of which 2 304 are the files' summary lines).
    assert_eq!((report.files, report.rows_read, rows.len()), (390, 36_719, 34_413));
    assert_eq!(report.skipped.get("field_count"), Some(&2304));
    assert_eq!(report.skipped.get("empty_field"), Some(&1));
    assert_eq!(report.skipped.get("not_a_number"), Some(&1));
    assert_eq!(report.empty_files.len(), 4);
    let data = calib::dataset::cv::CvData::from_outdoor(&rows, calib::features::FeatureSet::Paper);
    let cv = calib::dataset::cv::grouped_cv(&data, 5, &calib::dataset::cv::default_model_config(), |_| {}).unwrap();
    let get = |m: &str| cv.pooled.iter().find(|s| s.method == m).unwrap();
    let (raw, constant, shalaby, cat) = (get("raw"), get("constant"), get("shalaby2023"), get("catoa"));
    println!(
        "grouped 5-fold CV RMSE: raw {:.4}, constant {:.4}, shalaby2023 {:.4}, catoa {:.4} m; catoa 95 % coverage {:.3}",
        raw.rmse_m,
        constant.rmse_m,
        shalaby.rmse_m,
        cat.rmse_m,
        cat.coverage_95.unwrap()
    );
    // The orderings the paper reports on its own hardware; no margin is added or removed.
    assert!(cat.rmse_m < shalaby.rmse_m && shalaby.rmse_m < constant.rmse_m && constant.rmse_m < raw.rmse_m);
    // A calibrated 95 % interval should hold 95 % of held-out errors; 0.90–0.98 allows for
    // ~7 000 held-out rows that are correlated within a cell (96 exchanges of one link).
    let c = cat.coverage_95.unwrap();
    assert!((0.90..=0.98).contains(&c), "catoa coverage {c}");
}

/// `catoa dataset convert` writes the whole LOS data as one catoa-log v2; `catoa eval
/// --group-by session` on it scores every method as `catoa dataset eval` does on the
/// directory, to 0.1 mm of RMSE. (Not to the bit: the log's SS-TWR range comes from the
/// stamps and the recovered clock offset, within 1e-10 m of the device's `Distance`, and
/// catoa's Adam steps carry that on.)
#[test]
fn the_converted_outdoor_log_evaluates_as_dataset_eval_does() {
    use crate::common::{arg as s, catoa_ok};
    let dir = scratch_dir("convert");
    let data = real_data();
    let log = dir.join("outdoor.csv");
    let printed = catoa_ok(&["dataset", "convert", s(&data), "--out", s(&log)]);
    assert!(printed.contains("34413 exchanges, 385 periods"), "{printed}");
    let positions = dir.join("outdoor-positions.csv");
    let eval = dir.join("eval");
    let args = ["eval", "--log", s(&log), "--positions", s(&positions), "--group-by", "session", "--out", s(&eval)];
    let printed = catoa_ok(&args);
    assert!(printed.contains("34413 measurements in 13 groups of `session`"), "{printed}");
    assert!(printed.contains("34413 with one side's"), "{printed}");
    catoa_ok(&["dataset", "eval", s(&data), "--out", s(&dir.join("dataset-eval"))]);
    let read = |p: &std::path::Path| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(p.join("summary.json")).unwrap()).unwrap()
    };
    let (a, b) = (read(&eval), read(&dir.join("dataset-eval")));
    let methods = b["ranging_rmse_m"].as_object().unwrap();
    assert_eq!(methods.len(), 5, "{methods:?}");
    for (m, want) in methods {
        let got = a["ranging_rmse_m"][m].as_f64().unwrap();
        let want = want.as_f64().unwrap();
        println!("{m:12} catoa eval {got:.6} m, dataset eval {want:.6} m");
        assert!((got - want).abs() < 1e-4, "{m}: {got} against {want}");
    }
    // A log's folds group by its column; more folds than sessions is refused by name.
    let args = ["eval", "--log", s(&log), "--positions", s(&positions), "--group-by", "session", "--folds", "14"];
    let bad = catoa().args(args).args(["--out", s(&dir.join("bad"))]).output().unwrap();
    crate::common::assert_refused(&bad, "14 folds need at least 14 groups of `session`; the data has 13");
    let args = ["eval", "--log", s(&log), "--positions", s(&positions), "--group-by", "day"];
    let bad = catoa().args(args).args(["--out", s(&dir.join("bad"))]).output().unwrap();
    crate::common::assert_refused(&bad, "has no column `day` to group by");
    assert!(!dir.join("bad").exists());
}

/// The richer features of a real row against the formulas on its CSV fields, computed here
/// from the line itself: FirstPathAmp1/2/3, Max Growth CIR, Rx Preamble Count, Standard
/// Noise and maxNoise (docs: calib::features::FeatureSet).
#[test]
fn richer_features_of_a_real_row_follow_from_its_registers() {
    let file = fixture().join("LOS/height_50.0cm/10m.csv");
    let text = std::fs::read_to_string(&file).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let line: Vec<f64> = text.lines().nth(1).unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    let col = |name: &str| line[header.iter().position(|h| *h == name).unwrap()];
    let (f1, f2, f3) = (col("FirstPathAmp1"), col("FirstPathAmp2"), col("FirstPathAmp3"));
    let (c, n, sigma, max_noise) =
        (col("Max Growth CIR"), col("Rx Preamble Count"), col("Standard Noise"), col("maxNoise"));
    let p_r = 10.0 * (c * 131_072.0 / (n * n)).log10() - 121.74;
    let p_f = 20.0 * (f2 / sigma).log10();
    let fp_level = 10.0 * ((f1 * f1 + f2 * f2 + f3 * f3) / (n * n)).log10() - 121.74;
    let want = [
        p_r,
        p_f,
        20.0 * ((f1 + 1.0) / f2).log10(),
        20.0 * ((f3 + 1.0) / f2).log10(),
        p_r - fp_level,
        20.0 * ((max_noise + 1.0) / sigma).log10(),
    ];
    let (rows, _) = import_dir(&fixture()).unwrap();
    let row = rows.iter().find(|r| r.file.ends_with("height_50.0cm/10m.csv") && r.line == 2).unwrap();
    let got = row.features_of(calib::features::FeatureSet::All);
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() < 1e-9, "feature {k}: {g} vs {w}");
    }
}

/// `catoa dataset features` on the fixture: every set scored on the same folds, the paper
/// set's RMSE the one `dataset eval` gives, a best set only if its coverage is in the band;
/// bad model settings refused.
#[test]
fn feature_selection_scores_every_set_on_the_same_folds() {
    let dir = scratch_dir("features");
    let run = |args: &[&str], out: &str| {
        catoa()
            .args(["dataset"])
            .args(args)
            .arg(fixture())
            .args(["--folds", "3", "--out"])
            .arg(dir.join(out))
            .output()
            .unwrap()
    };
    let sel = run(&["features"], "sel");
    assert!(sel.status.success(), "{}", String::from_utf8_lossy(&sel.stderr));
    let eval = run(&["eval"], "eval");
    assert!(eval.status.success(), "{}", String::from_utf8_lossy(&eval.stderr));
    let read = |p: &str| -> serde_json::Value { serde_json::from_slice(&std::fs::read(dir.join(p)).unwrap()).unwrap() };
    let (s, e) = (read("sel/summary.json"), read("eval/summary.json"));
    let sets = s["sets"].as_array().unwrap();
    let names: Vec<&str> = sets.iter().map(|x| x["features"].as_str().unwrap()).collect();
    assert_eq!(names, ["paper", "leading-edge", "level-gap", "noise", "all"]);
    assert_eq!(sets[0]["rmse_m"], e["ranging_rmse_m"]["catoa"], "the same folds and model as dataset eval");
    assert_eq!(sets[4]["columns"].as_array().unwrap().len(), 6);
    match s["best"].as_str() {
        Some(best) => {
            let b = sets.iter().find(|x| x["features"] == best).unwrap();
            let c = b["coverage_95"].as_f64().unwrap();
            assert!((0.93..=0.97).contains(&c), "best {best} with coverage {c}");
        }
        None => assert!(sets.iter().all(|x| !(0.93..=0.97).contains(&x["coverage_95"].as_f64().unwrap()))),
    }
    assert_eq!(std::fs::read_to_string(dir.join("sel/sets.csv")).unwrap().lines().count(), 6);
    let bad = run(&["features", "--inducing-b", "0"], "bad");
    crate::common::assert_refused(&bad, "--inducing-b");
    assert!(!dir.join("bad").exists());
    let bad = run(&["eval", "--features", "shape"], "bad");
    crate::common::assert_refused(&bad, "unknown feature set");
}
