//! The three steps on catoa-logs: a simulated trace trains the model the run's own samples
//! train (bit for bit), the warm start through logs scores as the experiment does, a cold
//! start on a log finds the simulator's offsets, and bad logs are refused by the CLI with
//! one clear message and nothing written.

use crate::common::{catoa, load, scenario_path, scratch_dir};
use calib::baselines::PairMeasurement;
use calib::model::{DataDescription, TrainSettings, train_pairwise};
use std::path::Path;

use crate::common::{arg as s, catoa_ok as run_ok};

const SMALL: [&str; 2] = ["periods=60", "nodes.count=5"];

#[test]
fn a_trace_trains_the_model_its_run_trains() {
    let dir = scratch_dir("logs-round-trip");
    let run = dir.join("run");
    let mut args = vec!["run".to_string(), s(&scenario_path("scenarios/dw1000-smnr.toml")).into()];
    for set in SMALL {
        args.extend(["--set".into(), set.into()]);
    }
    args.extend(["--out".into(), s(&run).into()]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    run_ok(&args);
    let mut settings = TrainSettings::default();
    settings.iterations = 150;
    // In memory: the run's own samples, as the experiments train on them.
    let sc = load("scenarios/dw1000-smnr.toml", &SMALL);
    let out = scenarios::simulate::run::run_scenario(&sc, Default::default()).unwrap();
    let m: Vec<_> = out.samples.iter().filter_map(|smp| smp.measurement()).collect();
    let mut direct = train_pairwise(&settings.config(), &PairMeasurement::training_set(&m, 5), |_| {}).unwrap();
    direct.data = Some(DataDescription::dw1000(calib::features::Prf::Mhz64, 4, calib::features::FeatureSet::Paper));
    // Through the files: trace.csv and nodes.csv as the positions.
    let model = dir.join("model.json");
    run_ok(&[
        "train",
        "--log",
        s(&run.join("trace.csv")),
        "--positions",
        s(&run.join("nodes.csv")),
        "--iterations",
        "150",
        "--out",
        s(&model),
    ]);
    let from_log = std::fs::read_to_string(&model).unwrap();
    assert_eq!(from_log.len(), direct.to_json().len());
    assert!(from_log == direct.to_json(), "the model from the trace differs from the run's");
    assert_eq!(direct.summary.samples, m.len());
}

#[test]
#[ignore = "long reproduction: the reproduction suite runs it (README, \"Tests\")"]
fn the_warm_start_through_logs_scores_as_the_experiment() {
    // The paper's warm start, shortened: the experiment's own catoa RMSE (random 70/30 split)
    // against training on the first 70 % of every topology's periods of its log and applying
    // to the rest.
    let dir = scratch_dir("logs-warm-start");
    let exp = dir.join("exp");
    let sets = ["periods=200", "output.trace=true", "experiment.model.batch_size=4096"];
    let mut args = vec!["run".to_string(), s(&scenario_path("scenarios/paper/warm-start.toml")).into()];
    for set in sets {
        args.extend(["--set".into(), set.into()]);
    }
    args.extend(["--out".into(), s(&exp).into()]);
    run_ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(exp.join("summary.json")).unwrap()).unwrap();
    let experiment = summary["ranging_rmse_m"]["catoa"].as_f64().unwrap();
    let cut = format!("{}", 200 * 12 * 7 / 10);
    let (model, ranges) = (dir.join("model.json"), dir.join("ranges.csv"));
    let (trace, positions) = (exp.join("trace.csv"), exp.join("positions.csv"));
    run_ok(&[
        "train",
        "--log",
        s(&trace),
        "--positions",
        s(&positions),
        "--periods",
        &format!("..{cut}"),
        "--batch-size",
        "4096",
        "--out",
        s(&model),
    ]);
    let printed = run_ok(&[
        "apply",
        s(&model),
        "--log",
        s(&trace),
        "--positions",
        s(&positions),
        "--periods",
        &format!("{cut}.."),
        "--out",
        s(&ranges),
    ]);
    // RMSE from ranges.csv itself.
    let text = std::fs::read_to_string(&ranges).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (cal, truth) = (
        header.iter().position(|h| *h == "calibrated_range_m").unwrap(),
        header.iter().position(|h| *h == "true_range_m").unwrap(),
    );
    let errors: Vec<f64> = lines
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|v| v.parse().unwrap()).collect();
            f[cal] - f[truth]
        })
        .collect();
    let rmse = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    assert_eq!(errors.len(), 200 * 12 * 6 * 3 / 10, "{printed}");
    assert!((rmse / experiment - 1.0).abs() < 0.05, "through logs {rmse:.4} m, experiment {experiment:.4} m");
}

#[test]
fn a_cold_start_on_a_log_finds_the_offsets_the_experiment_finds() {
    // The model of the warm start, then the nodes of a plain run calibrated from their log;
    // applying the offsets must beat the raw ranges by the margin the simulated cold start
    // does (tests/tools.rs: catoa < raw).
    let dir = scratch_dir("logs-cold-start");
    let model = warm_model(&dir);
    let run = dir.join("run");
    crate::common::los_robots(&run, 40, &[]);
    let (trace, offsets, ranges) = (run.join("trace.csv"), dir.join("offsets.json"), dir.join("ranges.csv"));
    run_ok(&["calibrate", s(&model), "--log", s(&trace), "--out", s(&offsets)]);
    let (raw, cal) = crate::common::applied_rmse_m(&model, &offsets, &run, &ranges, &["--localize"]);
    assert!(cal < 0.6 * raw, "raw {raw} m, calibrated {cal} m");
    assert!(dir.join("ranges-positions.csv").is_file());

    // Every antenna: the fitted o of each antenna less its node's reference antenna's is that
    // antenna's RX delay less the reference antenna's (the simulator's antennas.csv), to
    // 0.1 ns: 3 × the 35 ps that seven senders' rows with 2.8 cm of static error each leave
    // (docs/cold-start.md); the robots, which all stand at heading 0, get one common heading
    // (the frame's rotation) to 5°.
    let every = dir.join("offsets-antennas.json");
    let layout = "0.1,0.1 -0.1,0.1 -0.1,-0.1 0.1,-0.1";
    let printed = run_ok(&["calibrate", s(&model), "--log", s(&trace), "--out", s(&every), "--antennas-m", layout]);
    assert!(printed.contains("every antenna: 168 difference rows"), "{printed}");
    let o: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&every).unwrap()).unwrap();
    let a = &o["antennas"];
    let truth = std::fs::read_to_string(run.join("antennas.csv")).unwrap();
    let rx_delay_s = |node: usize, antenna: usize| -> f64 {
        let prefix = format!("{node},{antenna},");
        truth.lines().find(|l| l.starts_with(&prefix)).unwrap().split(',').nth(3).unwrap().parse().unwrap()
    };
    for node in 0..8 {
        let est = |k: usize| a["offsets_s"][node][k].as_f64().unwrap();
        for antenna in 1..4 {
            let fitted = est(antenna) - est(0);
            let want = rx_delay_s(node, antenna) - rx_delay_s(node, 0);
            assert!((fitted - want).abs() < 0.1e-9, "node {node} antenna {antenna}: Δ {fitted:e} s, true {want:e} s");
        }
        let turn = |k: usize| a["headings_rad"][k].as_f64().unwrap();
        let spread =
            (turn(node) - turn(0) + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        assert!(spread.abs() < 5f64.to_radians(), "node {node}: heading {spread} rad from node 0's");
    }
}

/// The same robots (one seed: the same hardware) logged in two layouts, calibrated from both
/// logs at once (`--log A --log B`): the offsets file holds each log's positions, which
/// match that layout's geometry, and the offsets calibrate either log as well as a log's
/// own cold start is required to (tests above: below 0.6 × raw). With `--antennas-m` two logs
/// are refused.
#[test]
fn two_logs_of_the_same_robots_in_two_layouts_calibrate_together() {
    let dir = scratch_dir("logs-layouts");
    let model = warm_model(&dir);
    let (a, b) = (dir.join("a"), dir.join("b"));
    // Both layouts planar (the cold start fits 2-D): a box at one height, and a ring.
    let flat = "nodes.placement={ kind = \"random_box\", min_m = [0.0, 0.0, 1.0], max_m = [20.0, 12.0, 1.0] }";
    crate::common::los_robots(&a, 30, &["--set", flat]);
    let ring: Vec<String> = (0..8)
        .map(|k| {
            let t = k as f64 * std::f64::consts::TAU / 8.0;
            format!("[{:.3}, {:.3}, 1.0]", 10.0 + 7.0 * t.cos(), 6.0 + 5.0 * t.sin())
        })
        .collect();
    let placement = format!("nodes.placement={{ kind = \"explicit\", positions_m = [{}] }}", ring.join(", "));
    crate::common::los_robots(&b, 30, &["--set", &placement]);
    let hardware = |run: &Path| std::fs::read_to_string(run.join("antennas.csv")).unwrap();
    assert_eq!(hardware(&a), hardware(&b), "one seed, the same robots");
    let offsets = dir.join("offsets.json");
    let (ta, tb) = (a.join("trace.csv"), b.join("trace.csv"));
    let printed = run_ok(&["calibrate", s(&model), "--log", s(&ta), "--log", s(&tb), "--out", s(&offsets)]);
    assert!(
        printed.contains(&format!("{}:", ta.display())) && printed.contains(&format!("{}:", tb.display())),
        "{printed}"
    );
    let o: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&offsets).unwrap()).unwrap();
    let layouts = o["layouts"].as_array().unwrap();
    assert_eq!(layouts.len(), 2);
    for (layout, run) in layouts.iter().zip([&a, &b]) {
        let truth = std::fs::read_to_string(run.join("nodes.csv")).unwrap();
        let p: Vec<[f64; 2]> = truth
            .lines()
            .skip(1)
            .map(|l| {
                let f: Vec<f64> = l.split(',').skip(3).take(2).map(|v| v.parse().unwrap()).collect();
                [f[0], f[1]]
            })
            .collect();
        let q =
            |k: usize| [layout["positions_m"][k][0].as_f64().unwrap(), layout["positions_m"][k][1].as_f64().unwrap()];
        let d = |u: [f64; 2], v: [f64; 2]| ((u[0] - v[0]).powi(2) + (u[1] - v[1]).powi(2)).sqrt();
        for i in 0..8 {
            for j in i + 1..8 {
                // A few cm of calibrated range error per pair, over 8 nodes' fit.
                assert!((d(q(i), q(j)) - d(p[i], p[j])).abs() < 0.1, "{}: {i}–{j}", run.display());
            }
        }
    }
    for run in [&a, &b] {
        let (raw, cal) = crate::common::applied_rmse_m(&model, &offsets, run, &dir.join("ranges.csv"), &[]);
        assert!(cal < 0.6 * raw, "{}: raw {raw} m, calibrated {cal} m", run.display());
    }
    let layout = "0.1,0.1 -0.1,0.1 -0.1,-0.1 0.1,-0.1";
    refused(
        &["calibrate", s(&model), "--log", s(&ta), "--log", s(&tb), "--out", s(&offsets), "--antennas-m", layout],
        "--antennas-m takes one log",
    );
}

/// The paper's warm start at 100 periods per rectangle, trained by `catoa train` into `dir`.
/// A corridor's end nodes see every other node within a narrow angle: one layout cannot pin
/// their o. `catoa calibrate` on its log names them (and only nodes at the corridor's ends)
/// and advises a second layout; the corridor and a ring of the same robots calibrated
/// together pin them, and the advice is gone.
#[test]
fn calibrate_names_a_node_one_layout_cannot_pin_and_advises_a_second_layout() {
    let dir = scratch_dir("logs-unpinned");
    let model = warm_model(&dir);
    let corridor: Vec<String> = (0..8).map(|k| format!("[{}.0, {}.0, 1.0]", 3 * k, 3 * (k % 2))).collect();
    let ring: Vec<String> = (0..8)
        .map(|k| {
            let t = k as f64 * std::f64::consts::TAU / 8.0;
            format!("[{:.3}, {:.3}, 1.0]", 10.0 + 7.0 * t.cos(), 6.0 + 5.0 * t.sin())
        })
        .collect();
    let placement =
        |p: &[String]| format!("nodes.placement={{ kind = \"explicit\", positions_m = [{}] }}", p.join(", "));
    let (a, b) = (dir.join("corridor"), dir.join("ring"));
    crate::common::los_robots(&a, 30, &["--set", &placement(&corridor)]);
    crate::common::los_robots(&b, 30, &["--set", &placement(&ring)]);
    let (ta, tb) = (a.join("trace.csv"), b.join("trace.csv"));
    let one = dir.join("one.json");
    let out = catoa().args(["calibrate", s(&model), "--log", s(&ta), "--out", s(&one)]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let warned = String::from_utf8_lossy(&out.stderr);
    let unpinned = |file: &Path| -> Vec<u64> {
        let o: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(file).unwrap()).unwrap();
        let concerns = o["concerns"].as_array().unwrap();
        concerns.iter().filter(|c| c["kind"] == "unpinned").map(|c| c["node"].as_u64().unwrap()).collect()
    };
    let named = unpinned(&one);
    assert!(named.contains(&0) || named.contains(&7), "{named:?}\n{warned}");
    assert!(named.iter().all(|n| [0, 1, 6, 7].contains(n)), "an inner node named: {named:?}");
    assert!(warned.contains("this layout cannot pin its o") && warned.contains("--log A --log B"), "{warned}");
    let both = dir.join("both.json");
    run_ok(&["calibrate", s(&model), "--log", s(&ta), "--log", s(&tb), "--out", s(&both)]);
    assert_eq!(unpinned(&both), Vec::<u64>::new(), "a second layout pins every o");
}

fn warm_model(dir: &Path) -> std::path::PathBuf {
    let model = dir.join("model.json");
    let warm = scenario_path("scenarios/paper/warm-start.toml");
    run_ok(&["train", s(&warm), "--set", "periods=100", "--out", s(&model)]);
    model
}

fn refused(args: &[&str], expect: &str) {
    crate::common::assert_refused(&catoa().args(args).output().unwrap(), expect);
}

#[test]
fn bad_logs_get_one_clear_error_and_nothing_is_written() {
    let dir = scratch_dir("logs-bad");
    let run = dir.join("run");
    run_ok(&["run", s(&scenario_path("scenarios/dw1000-smnr.toml")), "--set", "periods=30", "--out", s(&run)]);
    let trace = std::fs::read_to_string(run.join("trace.csv")).unwrap();
    let positions = run.join("nodes.csv");
    let model = dir.join("model.json");
    let train = |log: &Path, pos: &Path| {
        vec![
            "train".to_string(),
            "--log".into(),
            s(log).into(),
            "--positions".into(),
            s(pos).into(),
            "--out".into(),
            s(&model).into(),
        ]
    };
    let refuse = |name: &str, text: &str, pos: &Path, expect: &str| {
        let log = dir.join(name);
        std::fs::write(&log, text).unwrap();
        refused(&train(&log, pos).iter().map(String::as_str).collect::<Vec<_>>(), expect);
        assert!(!model.exists(), "{name}: a model was written");
    };
    // A missing column.
    refuse(
        "no-column.csv",
        &trace.replacen(",cir_pwr,", ",cir_power,", 1),
        &positions,
        "the header (line 2) lacks the column `cir_pwr`",
    );
    // A non-numeric stamp on line 5.
    let mut lines: Vec<String> = trace.lines().map(String::from).collect();
    let header: Vec<String> = lines[1].split(',').map(String::from).collect();
    let rx = header.iter().position(|h| h == "rx_timestamp_ticks").unwrap();
    let mut f: Vec<String> = lines[4].split(',').map(String::from).collect();
    f[rx] = "12a4".into();
    lines[4] = f.join(",");
    refuse(
        "stamp.csv",
        &(lines.join("\n") + "\n"),
        &positions,
        ":5: column `rx_timestamp_ticks`: `12a4` is not a non-negative integer",
    );
    // A node in the log but not in the positions file.
    let few = dir.join("few.csv");
    let nodes = std::fs::read_to_string(&positions).unwrap();
    std::fs::write(&few, nodes.lines().take(6).collect::<Vec<_>>().join("\n")).unwrap();
    refuse("good.csv", &trace, &few, "node 5 (in");
    // A model refuses another antenna set: the first antenna's rows only.
    let good = dir.join("good.csv");
    run_ok(&train(&good, &positions).iter().map(String::as_str).collect::<Vec<_>>());
    let ant = header.iter().position(|h| h == "rx_antenna").unwrap();
    let one: Vec<&str> = trace
        .lines()
        .enumerate()
        .filter(|(k, l)| *k < 2 || l.split(',').nth(ant) == Some("0"))
        .map(|(_, l)| l)
        .collect();
    let one_antenna = dir.join("one-antenna.csv");
    std::fs::write(&one_antenna, one.join("\n")).unwrap();
    let offsets = dir.join("offsets.json");
    refused(&["calibrate", s(&model), "--log", s(&one_antenna), "--out", s(&offsets)], "refusing to apply it");
    assert!(!offsets.exists());
    // And another PRF.
    let prf16 = dir.join("prf16.csv");
    std::fs::write(&prf16, trace.replacen("prf_mhz=64", "prf_mhz=16", 1)).unwrap();
    refused(&["apply", s(&model), "--log", s(&prf16), "--out", s(&dir.join("r.csv"))], "Mhz64 with 4 antenna(s)");
    assert!(!dir.join("r.csv").exists());
}

#[test]
fn rx_rows_whose_frame_has_no_tx_stamp_are_counted_by_line() {
    let dir = scratch_dir("logs-no-tx");
    let run = dir.join("run");
    run_ok(&["run", s(&scenario_path("scenarios/dw1000-smnr.toml")), "--set", "periods=20", "--out", s(&run)]);
    let trace = std::fs::read_to_string(run.join("trace.csv")).unwrap();
    let mut lines: Vec<String> = trace.lines().map(String::from).collect();
    let header: Vec<String> = lines[1].split(',').map(String::from).collect();
    let (tx, frame) = (
        header.iter().position(|h| h == "tx_timestamp_ticks").unwrap(),
        header.iter().position(|h| h == "frame").unwrap(),
    );
    // Blank the TX stamp on every row of the frame on line 3 (all its receptions).
    let target = lines[2].split(',').nth(frame).unwrap().to_string();
    let mut blanked = Vec::new();
    for (k, l) in lines.iter_mut().enumerate().skip(2) {
        let mut f: Vec<String> = l.split(',').map(String::from).collect();
        if f[frame] == target {
            f[tx].clear();
            *l = f.join(",");
            blanked.push(k + 1);
        }
    }
    let log = dir.join("no-tx.csv");
    std::fs::write(&log, lines.join("\n") + "\n").unwrap();
    let printed = run_ok(&[
        "train",
        "--log",
        s(&log),
        "--positions",
        s(&run.join("nodes.csv")),
        "--iterations",
        "20",
        "--out",
        s(&dir.join("m.json")),
    ]);
    let first: Vec<usize> = blanked.iter().copied().take(20).collect();
    assert!(
        printed.contains(&format!("{} rows of frames without a TX stamp (lines {first:?})", blanked.len())),
        "{printed}"
    );
}

/// The log reader forms the all-antenna cold start's differences exactly as the simulator's
/// observer does from the same frames: the run's trace.csv read back gives the same rows, bit
/// for bit, and the same count of receptions without one. ζ's inputs are the richest set's,
/// so every register the features read goes through the trace and back.
#[test]
fn a_logs_antenna_differences_are_the_simulators() {
    let s = load("scenarios/dw1000-smnr.toml", &["periods=6", "radio.cir=\"window\""]);
    let all = calib::features::FeatureSet::All;
    let mut observer =
        scenarios::simulate::observe::antennas::AntennaDifferences::new(8, 0, calib::features::Prf::Mhz64, all);
    let mut trace = Vec::new();
    scenarios::run_scenario(
        &s,
        scenarios::RunOptions { trace: Some(&mut trace), observer: Some(&mut observer), ..Default::default() },
    )
    .unwrap();
    let text = String::from_utf8(trace).unwrap();
    let log = calib::log::parse_log(&text, "trace.csv").unwrap();
    let read = calib::log::smnr_differences(&log, all).unwrap();
    let key = |d: &(u64, calib::cold_start::AntennaDifference)| (d.0, d.1.tx, d.1.rx, d.1.antenna);
    let mut simulated = observer.differences.clone();
    simulated.sort_by_key(key);
    let mut from_log = read.differences.clone();
    from_log.sort_by_key(key);
    assert_eq!(simulated.len(), 6 * 8 * 7 * 3 - observer.missing as usize);
    assert_eq!((from_log.len(), read.missing), (simulated.len(), observer.missing as usize));
    assert!(simulated == from_log, "the log's differences differ from the simulator's");
    assert_eq!(simulated[0].1.features_reference.len(), 4 * all.per_antenna());
}

/// A 5-period log with one row's `rx_node` mistyped: one error under 1 KiB naming the line
/// and column (an id past the limit), or the nodes it lacks (an id below it, which makes
/// thousands of nodes with no antenna) without listing them all.
#[test]
fn a_mistyped_node_id_gets_one_short_error_naming_line_and_column() {
    let dir = scratch_dir("logs-node-id");
    let run = dir.join("run");
    run_ok(&["run", s(&scenario_path("scenarios/dw1000-smnr.toml")), "--set", "periods=5", "--out", s(&run)]);
    let trace = std::fs::read_to_string(run.join("trace.csv")).unwrap();
    let model = warm_model(&dir);
    let lines: Vec<String> = trace.lines().map(String::from).collect();
    let header: Vec<String> = lines[1].split(',').map(String::from).collect();
    let rx = header.iter().position(|h| h == "rx_node").unwrap();
    for (id, expect) in [
        ("1048575", ":7: column `rx_node`: 1048575 is not a node id (at most 4095".to_string()),
        ("4000", "nodes have different antenna counts (node 0: 4; node 8: 0, node 9: 0".to_string()),
    ] {
        let mut f: Vec<String> = lines[6].split(',').map(String::from).collect();
        f[rx] = id.into();
        let mut bad = lines.clone();
        bad[6] = f.join(",");
        let log = dir.join(format!("node-{id}.csv"));
        std::fs::write(&log, bad.join("\n") + "\n").unwrap();
        let out = catoa().args(["calibrate", s(&model), "--log", s(&log), "--out", s(&dir.join("o.json"))]).output();
        let out = out.unwrap();
        crate::common::assert_refused(&out, &expect);
        assert!(out.stderr.len() < 1024, "{id}: {} bytes of error", out.stderr.len());
        assert!(!dir.join("o.json").exists());
    }
}
