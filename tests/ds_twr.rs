//! Asymmetric DS-TWR: through the ideal radio, and through the DW1000 radio calibrated by a
//! model trained on SM-NR.

use crate::common::load;
use scenarios::run_scenario;

#[test]
fn ads_twr_cancels_skews_and_unequal_replies() {
    let s = load("scenarios/ideal-ds-twr.toml", &[]);
    let out = run_scenario(&s, scenarios::RunOptions::default()).unwrap();
    assert_eq!(out.summary.range_estimates, 5 * 500);
    assert_eq!(out.summary.frames, 3 * 5 * 500);
    // Four quantised RX stamps enter the estimate (≈ 1–1.5 mm RMS); ADS-TWR's residual skew
    // error is of order ε·τ (20 ppm × 24 ns ≈ 0.5 fs): nothing. A delayed-TX rounding or reply
    // timing bug would show as centimetres or more.
    let rmse = out.summary.ranging_rmse_m["raw"];
    assert!(rmse < 0.003, "{rmse}");
    for smp in &out.samples {
        assert!(smp.true_range_m > 3.9, "truth of pair ({}, {})", smp.i, smp.j);
    }
}

/// The nodes of tests/scenarios/warm-start-raw.toml ranging every pair by DS-TWR.
fn ds_twr_run(periods: u64) -> scenarios::RunOutput {
    let mut s = load(
        "tests/scenarios/warm-start-raw.toml",
        &[&format!("periods={periods}"), "nodes.placement.width_m=6.6", "nodes.placement.height_m=4.95"],
    );
    s.protocol = scenarios::scenario::schema::ProtocolSpec {
        kind: scenarios::scenario::schema::ProtocolKind::DsTwr,
        pairs: Some(vec![[0, 1], [2, 0], [0, 3], [1, 2], [3, 1], [2, 3]]),
        ..Default::default()
    };
    scenarios::run_scenario(&s, scenarios::RunOptions::default()).unwrap()
}

/// catoa on a DS-TWR exchange is what the nodes would do themselves: each receiver's on-node
/// calibrator (eq. 10) corrects its RX stamp, and Neirynck's ADS-TWR formula, written out here
/// on the calibrated stamps, gives the range. With an SM-NR-trained model this beats raw
/// against the simulator's truth.
#[test]
fn catoa_on_ds_twr_is_ads_twr_on_the_on_node_calibrated_stamps() {
    use calib::baselines::Calibration;
    use calib::calibrator::OnNodeCalibrator;
    let model = crate::on_node::small_warm_start_model();
    let nodes: Vec<OnNodeCalibrator> =
        model.node_offsets_s.iter().map(|&o| OnNodeCalibrator::new(&model, o).unwrap()).collect();
    let catoa = calib::baselines::catoa::Catoa {
        offsets_s: model.node_offsets_s.clone(),
        offsets_std_s: None,
        model: model.clone(),
    };
    let out = ds_twr_run(30);
    let tick = radio_model::TICK_S;
    let modulus = (1u64 << 40) as f64;
    let interval = |later: f64, earlier: f64| (later - earlier).rem_euclid(modulus);
    let (mut raw_sq, mut cal_sq, mut n) = (0.0, 0.0, 0usize);
    for smp in &out.samples {
        let m = smp.twr_measurement().expect("every DW1000 exchange carries its receptions");
        let (a, b) = (m.initiator, m.responder);
        let t = &m.stamps;
        let stamp = |x: Option<u64>| x.unwrap() as f64;
        let poll_rx = nodes[b].calibrate(t.poll_rx.unwrap(), &m.poll.features).unwrap().timestamp_ticks;
        let response_rx = nodes[a].calibrate(t.response_rx.unwrap(), &m.response.features).unwrap().timestamp_ticks;
        let final_rx = nodes[b].calibrate(t.final_rx.unwrap(), &m.final_.features).unwrap().timestamp_ticks;
        let ra = interval(response_rx, stamp(t.poll_tx));
        let db = interval(stamp(t.response_tx), poll_rx);
        let rb = interval(final_rx, stamp(t.response_tx));
        let da = interval(stamp(t.final_tx), response_rx);
        let expect_m = (ra * rb - da * db) / (ra + rb + da + db) * tick * radio_model::SPEED_OF_LIGHT_MPS;
        let got = catoa.correct_exchange(&calib::baselines::twr::TwrExchange::Double(m.clone())).unwrap();
        assert!(
            (got.range_m - expect_m).abs() < 1e-5,
            "({a}, {b}) period {}: {} vs {expect_m}",
            smp.period,
            got.range_m
        );
        raw_sq += smp.error_m().powi(2);
        cal_sq += (got.range_m - smp.true_range_m).powi(2);
        n += 1;
    }
    assert_eq!(n, 6 * 30);
    let (raw, cal) = ((raw_sq / n as f64).sqrt(), (cal_sq / n as f64).sqrt());
    println!("DS-TWR, SM-NR-trained model on its own nodes: raw {raw:.4} m, catoa {cal:.4} m");
    assert!(cal < raw / 3.0, "catoa {cal} vs raw {raw}");
}

/// scenarios/beyond/ds-twr-cold-start.toml at reduced size (warm start at 150 periods per
/// rectangle, 200 DS-TWR test periods per topology), the default seed and another: the
/// orderings catoa < shalaby2023 < raw in ranging and localization, with ζ trained on SM-NR
/// only and o from 20 periods of the new nodes: SM-NR periods, or (`experiment.train_by =
/// "protocol"`) their own DS-TWR exchanges, each reception weighted.
#[test]
#[ignore = "long reproduction: the reproduction suite runs it (README, \"Tests\")"]
fn a_ds_twr_cold_start_keeps_the_orderings_with_an_smnr_model() {
    for (seed, train_by) in [(101u64, "smnr"), (7, "smnr"), (101, "protocol"), (7, "protocol")] {
        let s = load(
            "scenarios/beyond/ds-twr-cold-start.toml",
            &[
                &format!("seed={seed}"),
                "periods=200",
                "experiment.warm_start_set=[\"periods=150\"]",
                &format!("experiment.train_by=\"{train_by}\""),
            ],
        );
        let res = scenarios::experiment::run_experiment(&s, &crate::common::scenario_path("scenarios/beyond"), |_| {})
            .unwrap();
        assert_eq!(res.runs[0].protocol, "ds_twr");
        assert_eq!(res.test_pairs, 4 * 200 * 28, "every exchange of every topology scored");
        let rmse = |n: &str| res.methods.iter().find(|m| m.name == n).map(|m| m.stats.rmse).unwrap();
        let loc = |n: &str| res.localization.iter().find(|m| m.0 == n).map(|m| m.1).unwrap();
        let (raw, shalaby, catoa, oracle) = (rmse("raw"), rmse("shalaby2023"), rmse("catoa"), rmse("oracle"));
        println!(
            "seed {seed}, trained by {train_by}: DS-TWR ranging raw {raw:.4} shalaby2023 {shalaby:.4} catoa {catoa:.4} oracle {oracle:.4}; localization raw {:.4} shalaby2023 {:.4} catoa {:.4}",
            loc("raw"),
            loc("shalaby2023"),
            loc("catoa")
        );
        assert!(catoa < shalaby && shalaby < raw, "seed {seed}, {train_by}: ranging {catoa} / {shalaby} / {raw}");
        assert!(loc("catoa") < loc("shalaby2023") && loc("shalaby2023") < loc("raw"), "seed {seed}, {train_by}");
    }
}

/// What a DS-TWR calibration experiment refuses, each by its key.
#[test]
fn ds_twr_experiments_refuse_what_they_cannot_do() {
    let path = crate::common::scenario_path("scenarios/beyond/ds-twr-cold-start.toml");
    let err = |sets: &[&str]| {
        let o: Vec<_> = sets.iter().map(|x| scenarios::Override::parse(x).unwrap()).collect();
        scenarios::load(&path, &o).unwrap_err().to_string()
    };
    let m = err(&["experiment.methods=[\"raw\", \"catoa-online\"]"]);
    assert!(m.contains("experiment.methods[1]") && m.contains("DS-TWR"), "{m}");
    for method in ["constant", "per-node", "per-pair"] {
        let m = err(&[&format!("experiment.methods=[\"raw\", \"{method}\"]")]);
        assert!(m.contains("experiment.methods[1]") && m.contains("warm starts only"), "{m}");
    }
    // Trained by its own exchanges, a cold start has no SM-NR periods for catoa-antennas; a
    // warm start and an SM-NR network have no training window to range otherwise.
    let m = err(&["experiment.train_by=\"protocol\"", "experiment.methods=[\"raw\", \"catoa-antennas\"]"]);
    assert!(m.contains("experiment.methods[1]") && m.contains("reads SM-NR periods"), "{m}");
    let smnr = crate::common::scenario_path("scenarios/paper/cold-start.toml");
    let o = [scenarios::Override::parse("experiment.train_by=\"protocol\"").unwrap()];
    let m = scenarios::load(&smnr, &o).unwrap_err().to_string();
    assert!(m.contains("experiment.train_by") && m.contains("cold starts of DS-TWR or SS-TWR networks"), "{m}");
    let m = err(&["experiment.train_by=\"tomorrow\""]);
    assert!(m.contains("train_by"), "{m}");
}

/// scenarios/beyond/twr-network.toml and its SS-TWR twin, warm start on 70 % of the exchanges,
/// the default seed and 3 others: on the held-out exchanges catoa < per-node offsets only <
/// constant, and catoa < shalaby2023 < raw, in ranging RMSE; catoa's 95 % interval covers
/// 0.90–0.98 of them.
#[test]
#[ignore = "long reproduction: the reproduction suite runs it (README, \"Tests\")"]
fn a_two_way_network_warm_start_keeps_the_orderings_on_held_out_exchanges() {
    for file in ["scenarios/beyond/twr-network.toml", "scenarios/beyond/twr-network-ss.toml"] {
        for seed in [11u64, 1, 2, 3] {
            let s = load(file, &[&format!("seed={seed}")]);
            let res =
                scenarios::experiment::run_experiment(&s, &crate::common::scenario_path("scenarios/beyond"), |_| {})
                    .unwrap();
            assert_eq!((res.train_pairs, res.test_pairs), (6300, 2700), "{file} seed {seed}: every exchange kept");
            let method = |n: &str| res.methods.iter().find(|m| m.name == n).unwrap();
            let rmse = |n: &str| method(n).stats.rmse;
            let (raw, shalaby, catoa, oracle) = (rmse("raw"), rmse("shalaby2023"), rmse("catoa"), rmse("oracle"));
            let (constant, per_node) = (rmse("constant"), rmse("per-node"));
            let coverage = method("catoa").uncertainty.as_ref().unwrap().coverage_95;
            println!(
                "{file} seed {seed}: raw {raw:.4} constant {constant:.4} per-node {per_node:.4} shalaby2023 {shalaby:.4} catoa {catoa:.4} oracle {oracle:.4} m; catoa 95 % coverage {coverage:.3}"
            );
            // constant < raw is not asserted: where the network's mean error is near 0, one
            // offset is raw to within 0.1 mm either way (seed 3: 33.51 against 33.50 cm, SS-TWR 33.51 against 33.49).
            assert!(catoa < per_node && per_node < constant, "{file} seed {seed}");
            assert!(catoa < shalaby && shalaby < raw, "{file} seed {seed}");
            assert!((0.90..=0.98).contains(&coverage), "{file} seed {seed}: coverage {coverage}");
        }
    }
}
