//! Two-way exchanges in catoa-log v2: a simulated DS-TWR or SS-TWR run's trace.csv is a log
//! whose exchanges range exactly as the simulator's own estimator ranged them.

use crate::common::parse_str;
use calib::log::{PairOptions, TwrForm, parse_log, twr_exchanges};

/// Four DW1000 nodes, every pair by two-way ranging, lopsided reply times.
fn twr_scenario(kind: &str) -> String {
    network(kind, &[[0.0, 0.0, 0.0], [7.0, 0.0, 0.5], [7.0, 5.0, 1.0], [0.0, 5.0, 0.2]])
}

/// DW1000 nodes at `positions_m`, every pair by two-way ranging, lopsided reply times.
fn network(kind: &str, positions_m: &[[f64; 3]]) -> String {
    let final_delay = if kind == "ds_twr" { "final_delay_s = 0.0031\n" } else { "" };
    let n = positions_m.len();
    let pairs: Vec<String> = (0..n).flat_map(|i| (i + 1..n).map(move |j| format!("[{i}, {j}]"))).collect();
    let places: Vec<String> = positions_m.iter().map(|p| format!("[{:?}, {:?}, {:?}]", p[0], p[1], p[2])).collect();
    format!(
        r#"name = "twr-log"
seed = 5
periods = 12
[nodes]
count = {n}
placement = {{ kind = "explicit", positions_m = [{}] }}
[protocol]
kind = "{kind}"
rate_hz = 5.0
pairs = [{}]
exchange_spacing_s = 0.006
response_delay_s = 0.0004
{final_delay}[radio]
kind = "dw1000"
"#,
        places.join(", "),
        pairs.join(", ")
    )
}

/// Eight nodes in a plane, irregular: enough pairs (28) for a cold start's 23 unknowns.
const EIGHT: [[f64; 3]; 8] = [
    [0.0, 0.0, 0.0],
    [6.1, 0.4, 0.0],
    [11.8, 1.2, 0.0],
    [1.3, 5.2, 0.0],
    [7.4, 6.3, 0.0],
    [12.2, 7.9, 0.0],
    [2.2, 11.1, 0.0],
    [9.0, 12.4, 0.0],
];

/// The run's range estimates by (period, i, j), and its trace's text.
fn run_and_read(kind: &str) -> (std::collections::BTreeMap<(u64, usize, usize), f64>, String) {
    let sc = parse_str(&twr_scenario(kind), &[]).unwrap();
    let mut bytes = Vec::new();
    let options = scenarios::RunOptions { trace: Some(&mut bytes), ..Default::default() };
    let out = scenarios::run_scenario(&sc, options).unwrap();
    let text = String::from_utf8(bytes).unwrap();
    assert!(text.starts_with("# catoa-log v2 "), "{}", text.lines().next().unwrap());
    let ranges = out.samples.iter().map(|s| ((s.period, s.i, s.j), s.tof_s * calib::SPEED_OF_LIGHT_MPS)).collect();
    (ranges, text)
}

fn exchanges_range_as_the_simulator(kind: &str, form: TwrForm, tolerance_m: f64) {
    let (ranges, text) = run_and_read(kind);
    let log = parse_log(&text, "trace.csv").unwrap();
    let found = twr_exchanges(&log, None, &PairOptions::default()).unwrap();
    assert_eq!(found.report.exchanges, 12 * 6);
    assert!(found.report.overheard_rows > 0, "every frame is a broadcast the other two nodes hear");
    assert!(!ranges.is_empty());
    assert_eq!(found.exchanges.len(), ranges.len(), "{:?}", found.report);
    for e in &found.exchanges {
        assert_eq!(e.form, form);
        let (i, j) = (e.initiator.min(e.responder), e.initiator.max(e.responder));
        let sim = ranges[&(e.period, i, j)];
        assert!((e.raw_range_m - sim).abs() <= tolerance_m, "{kind} {e:?}: {} against {sim}", e.raw_range_m);
        let receptions = e.receptions.iter().flatten().count();
        assert_eq!(receptions, if form == TwrForm::DoubleSided { 3 } else { 2 });
    }
}

#[test]
fn a_ds_twr_trace_ranges_as_the_simulator() {
    // The same integer intervals through the same formula: the same bits.
    exchanges_range_as_the_simulator("ds_twr", TwrForm::DoubleSided, 0.0);
}

#[test]
fn an_ss_twr_trace_ranges_as_the_simulator_with_its_logged_clock_offset() {
    // The clock offset goes through the trace in ppm: a rounding of 1e-16 relative at most.
    exchanges_range_as_the_simulator("ss_twr", TwrForm::SingleSided, 1e-9);
    // Without the column, the reply time goes uncorrected: ½·r·D_b of error, at these
    // nodes' few-ppm offsets and a 0.4 ms reply some centimetres.
    let (_, text) = run_and_read("ss_twr");
    let log = parse_log(&text, "trace.csv").unwrap();
    let text = text.replace(",clock_offset_ppm", ",ignored");
    let blind = twr_exchanges(&parse_log(&text, "blind.csv").unwrap(), None, &PairOptions::default()).unwrap();
    let with = twr_exchanges(&log, None, &PairOptions::default()).unwrap();
    let worst = blind
        .exchanges
        .iter()
        .zip(&with.exchanges)
        .map(|(b, w)| (b.raw_range_m - w.raw_range_m).abs())
        .fold(0.0, f64::max);
    assert!(worst > 0.005, "the clock offset's correction changed the ranges by at most {worst} m");
}

/// A model trained on an SM-NR log of four nodes calibrates the same nodes' DS-TWR and SS-TWR
/// logs through `catoa apply` (ζ is per reception): the calibrated ranges beat the raw ones
/// against the positions, and every exchange is ranged. And the other way round: a model
/// trained on either two-way log calibrates the SM-NR log.
#[test]
fn a_model_trained_on_smnr_calibrates_the_same_nodes_two_way_logs() {
    use crate::common::{arg as s, catoa_ok as run_ok, scratch_dir};
    let dir = scratch_dir("twr-apply");
    let smnr = smnr_scenario(&twr_scenario("ds_twr"), 200);
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let smnr_file = write("smnr.toml", &(smnr + "\n[output]\ntrace = true\n"));
    run_ok(&["run", s(&smnr_file), "--out", s(&dir.join("smnr"))]);
    let model = dir.join("model.json");
    let (trace, nodes) = (dir.join("smnr/trace.csv"), dir.join("smnr/nodes.csv"));
    run_ok(&["train", "--log", s(&trace), "--positions", s(&nodes), "--iterations", "300", "--out", s(&model)]);
    for kind in ["ds_twr", "ss_twr"] {
        let text = twr_scenario(kind).replace("periods = 12", "periods = 40") + "[output]\ntrace = true\n";
        let file = write(&format!("{kind}.toml"), &text);
        let run = dir.join(kind);
        run_ok(&["run", s(&file), "--out", s(&run)]);
        let ranges = run.join("ranges.csv");
        let printed = run_ok(&[
            "apply",
            s(&model),
            "--log",
            s(&run.join("trace.csv")),
            "--positions",
            s(&nodes),
            "--out",
            s(&ranges),
        ]);
        assert!(printed.contains("two-way exchanges: 240 of 240 ranged"), "{kind}: {printed}");
        let (rows, raw, calibrated) = ranges_rmse(&ranges);
        assert_eq!(rows, 240);
        println!("{kind}: raw RMSE {raw:.4} m, calibrated {calibrated:.4} m");
        assert!(calibrated < 0.5 * raw, "{kind}: calibrated {calibrated} m against raw {raw} m");
        // The other way round: a model trained on the two-way log calibrates the SM-NR one.
        let twr_model = run.join("model.json");
        let log = run.join("trace.csv");
        run_ok(&["train", "--log", s(&log), "--positions", s(&nodes), "--iterations", "300", "--out", s(&twr_model)]);
        let smnr_ranges = run.join("smnr-ranges.csv");
        let args = ["apply", s(&twr_model), "--log", s(&trace), "--positions", s(&nodes), "--out", s(&smnr_ranges)];
        run_ok(&args);
        let (_, raw, calibrated) = ranges_rmse(&smnr_ranges);
        println!("SM-NR log, model trained on {kind}: raw RMSE {raw:.4} m, calibrated {calibrated:.4} m");
        assert!(calibrated < 0.5 * raw, "{kind} model on SM-NR: calibrated {calibrated} m against raw {raw} m");
    }
}

/// A DS-TWR or SS-TWR trace trains, through `catoa train --log --positions`, the model the
/// run's own exchanges train in memory, byte for byte; the model records its protocol.
fn a_two_way_trace_trains_the_model_its_run_trains(kind: &str, protocol: calib::ranging::Protocol) {
    use crate::common::{arg as s, catoa_ok as run_ok, scratch_dir};
    use calib::model::{DataDescription, PairSet, TrainSettings, train_pairwise};
    let dir = scratch_dir(&format!("twr-round-trip-{kind}"));
    let file = dir.join("net.toml");
    std::fs::write(&file, twr_scenario(kind) + "[output]\ntrace = true\n").unwrap();
    run_ok(&["run", s(&file), "--out", s(&dir.join("run"))]);
    let model = dir.join("model.json");
    let (trace, nodes) = (dir.join("run/trace.csv"), dir.join("run/nodes.csv"));
    let printed =
        run_ok(&["train", "--log", s(&trace), "--positions", s(&nodes), "--iterations", "150", "--out", s(&model)]);
    assert!(printed.contains("two-way exchanges: 72 of 72 ranged"), "{printed}");
    // In memory: the run's own exchanges.
    let out = scenarios::run_scenario(&parse_str(&twr_scenario(kind), &[]).unwrap(), Default::default()).unwrap();
    let exchanges: Vec<_> = out.samples.iter().filter_map(|smp| smp.twr_exchange()).collect();
    assert_eq!(exchanges.len(), 72);
    assert!(exchanges.iter().all(|x| x.protocol() == protocol));
    let samples = exchanges.iter().filter_map(|x| x.training_sample()).collect();
    let mut settings = TrainSettings::default();
    settings.iterations = 150;
    let mut direct = train_pairwise(&settings.config(), &PairSet { samples, nodes: 4 }, |_| {}).unwrap();
    let paper = calib::features::FeatureSet::Paper;
    direct.data = Some(DataDescription::dw1000(calib::features::Prf::Mhz64, 1, paper).trained_on(vec![protocol]));
    let from_log = std::fs::read_to_string(&model).unwrap();
    assert!(
        from_log.contains(&format!("\"protocols\": [\n      \"{protocol}\"")),
        "{}",
        &from_log[from_log.len() - 400..]
    );
    assert_eq!(direct.summary.samples, 72);
    assert!(from_log == direct.to_json(), "{kind}: the model from the trace differs from the run's");
}

#[test]
fn a_ds_twr_trace_trains_the_model_its_run_trains() {
    a_two_way_trace_trains_the_model_its_run_trains("ds_twr", calib::ranging::Protocol::DsTwr);
}

#[test]
fn an_ss_twr_trace_trains_the_model_its_run_trains() {
    a_two_way_trace_trains_the_model_its_run_trains("ss_twr", calib::ranging::Protocol::SsTwr);
}

/// `catoa calibrate MODEL --log` on eight nodes' DS-TWR and SS-TWR logs (positions unknown),
/// then `catoa apply --offsets` on the same log against the positions: the cold start's
/// offsets calibrate the ranges to under a quarter of the raw error, and within 1.5 × what
/// the cold start of an SM-NR log of the same nodes gives on that log (the protocol is not
/// what limits a cold start).
#[test]
fn a_cold_start_on_two_way_logs_calibrates_them_as_an_smnr_cold_start_does() {
    use crate::common::{arg as s, catoa_ok as run_ok, scratch_dir};
    let dir = scratch_dir("twr-calibrate");
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let smnr = smnr_scenario(&network("ds_twr", &EIGHT), 300) + "\n[output]\ntrace = true\n";
    run_ok(&["run", s(&write("smnr.toml", &smnr)), "--out", s(&dir.join("smnr"))]);
    let model = dir.join("model.json");
    let (trace, nodes) = (dir.join("smnr/trace.csv"), dir.join("smnr/nodes.csv"));
    run_ok(&["train", "--log", s(&trace), "--positions", s(&nodes), "--iterations", "300", "--out", s(&model)]);
    let smnr_offsets = dir.join("smnr-offsets.json");
    run_ok(&["calibrate", s(&model), "--log", s(&trace), "--out", s(&smnr_offsets)]);
    // Calibrated RMSE of `log` with `offsets`, and the raw one.
    let rmse = |log: &std::path::Path, offsets: &std::path::Path| {
        let out = dir.join("ranges.csv");
        let printed = run_ok(&[
            "apply",
            s(&model),
            "--offsets",
            s(offsets),
            "--log",
            s(log),
            "--positions",
            s(&nodes),
            "--out",
            s(&out),
        ]);
        let (_, raw, calibrated) = ranges_rmse(&out);
        (raw, calibrated, printed)
    };
    for kind in ["ds_twr", "ss_twr"] {
        let text = network(kind, &EIGHT).replace("periods = 12", "periods = 40") + "[output]\ntrace = true\n";
        let run = dir.join(kind);
        run_ok(&["run", s(&write(&format!("{kind}.toml"), &text)), "--out", s(&run)]);
        let offsets = run.join("offsets.json");
        let log = run.join("trace.csv");
        let printed = run_ok(&["calibrate", s(&model), "--log", s(&log), "--out", s(&offsets)]);
        assert!(printed.contains("1120 of 1120 two-way exchanges ranged"), "{kind}: {printed}");
        let (raw, own, shown) = rmse(&log, &offsets);
        assert!(shown.contains("two-way exchanges: 1120 of 1120 ranged"), "{kind}: {shown}");
        let (_, from_smnr, _) = rmse(&log, &smnr_offsets);
        println!("{kind}: raw {raw:.4} m, its own cold start {own:.4} m, the SM-NR log's cold start {from_smnr:.4} m");
        assert!(own < 0.25 * raw, "{kind}: cold-started {own} m against raw {raw} m");
        assert!(own < 1.5 * from_smnr, "{kind}: {own} m against the SM-NR cold start's {from_smnr} m");
    }
}

/// The SM-NR scenario of a network's nodes (same seed, so the same hardware).
fn smnr_scenario(twr: &str, periods: u64) -> String {
    twr.replace("kind = \"ds_twr\"", "kind = \"smnr\"")
        .replace("periods = 12", &format!("periods = {periods}"))
        .lines()
        .filter(|l| {
            !["rate_hz", "pairs", "exchange_spacing_s", "response_delay_s", "final_delay_s"]
                .iter()
                .any(|k| l.starts_with(k))
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// A ranges.csv with true ranges: its rows, and the raw and calibrated RMSE against them, m.
fn ranges_rmse(path: &std::path::Path) -> (usize, f64, f64) {
    let rows: Vec<Vec<f64>> = std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let at = |k: usize| (rows.iter().map(|r| (r[k] - r[6]).powi(2)).sum::<f64>() / rows.len() as f64).sqrt();
    (rows.len(), at(3), at(4))
}

/// Six static nodes at varied headings ranging every pair by DS-TWR in the hall, with the
/// antenna section `antenna` (empty: isotropic antennas).
fn headed_network(antenna: &str) -> String {
    let positions =
        [[0.0, 0.0, 1.0], [8.0, 0.5, 1.2], [8.5, 6.0, 0.9], [0.5, 6.5, 1.1], [4.0, 2.5, 0.3], [3.5, 4.5, 0.4]];
    network("ds_twr", &positions)
        .replace("periods = 12", "periods = 60")
        .replace("[protocol]", "headings_deg = [10.0, 130.0, 250.0, 40.0, 300.0, 170.0]\n[protocol]")
        + antenna
        + "[output]\ntrace = true\n"
}

/// The closure gate: with strong per-unit antenna patterns (8 cm per delay coefficient, peaks
/// of ±15–20 cm, the top of what DWM1000 units measure), links do not close and `catoa train` warns, naming the
/// worst cycle with its residual and σ; `--strict` refuses and writes nothing. With isotropic
/// antennas it stays silent.
#[test]
fn the_closure_gate_fires_on_antenna_patterns_and_not_without() {
    use crate::common::{arg as s, catoa, catoa_ok as run_ok, scratch_dir};
    let dir = scratch_dir("twr-closure");
    let train = |name: &str, text: &str, strict: bool| {
        let file = dir.join(format!("{name}.toml"));
        std::fs::write(&file, text).unwrap();
        let run = dir.join(name);
        run_ok(&["run", s(&file), "--out", s(&run)]);
        let model = run.join("model.json");
        let (log, nodes) = (run.join("trace.csv"), run.join("nodes.csv"));
        let mut args =
            vec!["train", "--log", s(&log), "--positions", s(&nodes), "--iterations", "300", "--out", s(&model)];
        if strict {
            args.push("--strict");
        }
        (catoa().args(&args).output().unwrap(), model)
    };
    let (plain, model) = train("isotropic", &headed_network(""), true);
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    assert!(plain.status.success(), "{}", text(&plain.stderr));
    assert!(text(&plain.stdout).contains("closure: all 45 4-cycles close within 4 σ"), "{}", text(&plain.stdout));
    assert!(model.exists());
    let patterned = headed_network("[radio.antenna]\ndelay_cos1_m = 0.04\nunit_delay_std_m = 0.08\n");
    let (warned, model) = train("patterned", &patterned, false);
    assert!(warned.status.success());
    let err = text(&warned.stderr);
    assert!(err.contains("4-cycles do not close within 4 σ; the worst is cycle "), "{err}");
    assert!(err.contains(" m against σ ") && err.contains("per-pair calibration or antenna patterns"), "{err}");
    assert!(model.exists());
    std::fs::remove_file(&model).unwrap();
    let (refused, model) = train("patterned", &patterned, true);
    crate::common::assert_refused(&refused, "strict: closure: ");
    assert!(!model.exists(), "strict wrote the model");
}

/// Bad two-way logs through `catoa train`: a final without its poll and an SM-NR row inside an
/// exchange are one error naming the line, and no model is written; a lost stamp and a reply
/// of 0 ticks are counted skips, the rest trains.
#[test]
fn bad_two_way_logs_get_one_error_or_a_counted_skip_and_nothing_half_written() {
    use crate::common::{arg as s, catoa, catoa_ok as run_ok, scratch_dir};
    let dir = scratch_dir("twr-bad-logs");
    let file = dir.join("net.toml");
    std::fs::write(&file, twr_scenario("ds_twr") + "[output]\ntrace = true\n").unwrap();
    run_ok(&["run", s(&file), "--out", s(&dir.join("run"))]);
    let text = std::fs::read_to_string(dir.join("run/trace.csv")).unwrap();
    let nodes = dir.join("run/nodes.csv");
    let (head, rows): (Vec<&str>, Vec<&str>) =
        text.lines().partition(|l| l.starts_with('#') || l.starts_with("period"));
    let header: Vec<&str> = head.last().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (rx_node, rx_stamp) = (col("rx_node"), col("rx_timestamp_ticks"));
    // Period 3's first exchange: (period, slot) 3, 0.
    let of = |l: &str, kind: &str| {
        l.starts_with("3,") && l.split(',').nth(2) == Some(kind) && l.split(',').nth(3) == Some("0")
    };
    let write = |name: &str, rows: Vec<String>| {
        let path = dir.join(name);
        std::fs::write(&path, head.join("\n") + "\n" + &rows.join("\n") + "\n").unwrap();
        path
    };
    let train = |log: &std::path::Path| {
        let out = dir.join("model.json");
        let _ = std::fs::remove_file(&out);
        let o = catoa()
            .args(["train", "--log", s(log), "--positions", s(&nodes), "--iterations", "20", "--out", s(&out)])
            .output()
            .unwrap();
        (o, out.exists())
    };
    let no_poll = write("no-poll.csv", rows.iter().filter(|l| !of(l, "poll")).map(|l| l.to_string()).collect());
    let (o, written) = train(&no_poll);
    crate::common::assert_refused(&o, "period 3 exchange 0: a response or final without a poll");
    assert!(!written);
    // B's row of the poll marked SM-NR (node 0's slot 0 is a valid SM-NR slot).
    let to_b = |l: &str| l.split(',').nth(rx_node) == Some("1");
    let mixed: Vec<String> = rows
        .iter()
        .map(|l| if of(l, "poll") && to_b(l) { l.replacen(",poll,", ",smnr,", 1) } else { l.to_string() })
        .collect();
    let (o, written) = train(&write("mixed.csv", mixed));
    crate::common::assert_refused(&o, "an SM-NR row in a two-way exchange");
    assert!(!written);
    // The exchange's response rows with field `column` set to `value`.
    let responses_with = |column: usize, value: &str| -> Vec<String> {
        let edit = |l: &&str| {
            let mut f: Vec<&str> = l.split(',').collect();
            f[column] = value;
            f.join(",")
        };
        rows.iter().map(|l| if of(l, "response") { edit(l) } else { l.to_string() }).collect()
    };
    // A log that trains, with `report` among what it prints.
    let trains = |name: &str, rows: Vec<String>, report: &str| {
        let (o, written) = train(&write(name, rows));
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success() && written, "{}", String::from_utf8_lossy(&o.stderr));
        assert!(out.contains(&format!("two-way exchanges: 71 of 72 ranged ({report}")), "{out}");
    };
    // The response's RX stamps emptied at A: a missing stamp, counted.
    trains("lost.csv", responses_with(rx_stamp, ""), "1 missing a stamp, 0 degenerate");
    // B replies in the tick it received the poll: the response's TX stamp is the poll's RX.
    let poll_rx = rows.iter().find(|l| of(l, "poll") && to_b(l)).unwrap().split(',').nth(rx_stamp).unwrap();
    trains("zero.csv", responses_with(col("tx_timestamp_ticks"), poll_rx), "0 missing a stamp, 1 degenerate");
}

/// `catoa eval` on a simulated DS-TWR network's trace, grouped by period: the exchanges have
/// both sides' diagnostics, so catoa is the warm start (the weighted bound) and corrects each
/// reception; every method is scored on held-out periods against the simulator's truth.
#[test]
fn a_two_way_log_evaluates_by_grouped_cross_validation() {
    use crate::common::{arg as s, catoa_ok as run_ok, scratch_dir};
    let dir = scratch_dir("twr-eval");
    let file = dir.join("net.toml");
    let text = network("ds_twr", &EIGHT).replace("periods = 12", "periods = 20") + "[output]\ntrace = true\n";
    std::fs::write(&file, text).unwrap();
    run_ok(&["run", s(&file), "--out", s(&dir.join("run"))]);
    let (trace, nodes) = (dir.join("run/trace.csv"), dir.join("run/nodes.csv"));
    let out = dir.join("eval");
    let args = ["eval", "--log", s(&trace), "--positions", s(&nodes), "--group-by", "period", "--out", s(&out)];
    let printed = run_ok(&args);
    println!("{printed}");
    assert!(printed.contains("560 measurements in 20 groups of `period`"), "{printed}");
    assert!(printed.contains("560 two-way exchanges with both sides' diagnostics, 0 with one side's"), "{printed}");
    let summary: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let rmse = |m: &str| summary["ranging_rmse_m"][m].as_f64().unwrap();
    let (raw, constant, per_node, catoa) = (rmse("raw"), rmse("constant"), rmse("per-node"), rmse("catoa"));
    assert!(catoa < per_node && per_node < constant && constant < raw, "{}", summary["ranging_rmse_m"]);
    let coverage = summary["coverage_95"]["catoa"].as_f64().unwrap();
    assert!((0.90..=0.98).contains(&coverage), "catoa coverage {coverage}");
    let predictions = std::fs::read_to_string(out.join("predictions.csv")).unwrap();
    assert_eq!(predictions.lines().filter(|l| l.contains(",two_way,")).count(), 5 * 560);
}
