//! The distributed mode with on-node calibration (the paper's Fig. 4): each node corrects its
//! own received stamps before sharing them; the result equals calibrating trace.csv offline
//! through calib's public API (registers → features → calibrator → SM-NR).

use crate::common::load;
use calib::baselines::Calibration;
use calib::calibrator::OnNodeCalibrator;
use calib::features::Prf;
use calib::model::{ModelConfig, train_pairwise};
use scenarios::simulate::observe::calibrated::{CalibratedSmnr, bytes_per_node_per_period};
use std::collections::HashMap;

/// A model and offsets from a short warm start (tests/scenarios/warm-start-raw.toml, the
/// rectangle at k = 6, 80 periods): the nodes of every run of that file.
pub fn small_warm_start_model() -> calib::model::TrainedModel {
    let train = load(
        "tests/scenarios/warm-start-raw.toml",
        &["periods=80", "nodes.placement.width_m=6.6", "nodes.placement.height_m=4.95"],
    );
    let out = scenarios::run_scenario(&train, scenarios::RunOptions::default()).unwrap();
    let m: Vec<_> = out.samples.iter().filter_map(|s| s.measurement()).collect();
    let set = scenarios::experiment::pair_set(&m, 4);
    let mut cfg = ModelConfig::default();
    (cfg.inducing_b, cfg.inducing_g) = (12, 6);
    (cfg.adam.max_iterations, cfg.adam.learning_rate) = (300, 0.02);
    train_pairwise(&cfg, &set, |_| {}).unwrap()
}

#[test]
fn on_node_calibration_equals_offline_calibration_of_the_trace() {
    let model = small_warm_start_model();

    // The same nodes, another run: every node calibrates its own receptions.
    let s = load(
        "tests/scenarios/warm-start-raw.toml",
        &["periods=40", "nodes.placement.width_m=6.6", "nodes.placement.height_m=4.95", "seed=11"],
    );
    let streams = sim_core::RngStreams::new(s.seed);
    let world = scenarios::scenario::build::world(&s, &streams).unwrap();
    let calibrators = model.node_offsets_s.iter().map(|&o| OnNodeCalibrator::new(&model, o).unwrap()).collect();
    let mut cal = CalibratedSmnr::new(&world, Prf::Mhz64, calib::ranging::SmnrOptions::default(), calibrators);
    let mut trace = Vec::new();
    let run = scenarios::run_scenario(
        &s,
        scenarios::RunOptions { trace: Some(&mut trace), observer: Some(&mut cal), ..Default::default() },
    )
    .unwrap();
    assert_eq!(cal.uncalibrated, 0);
    assert_eq!(cal.per_node.len(), 39 * 6 * 2, "39 closed periods × 6 pairs × both ends");

    // Offline, from trace.csv alone through calib's public API: each reception's registers →
    // features → the receiver's calibrator on its reference antenna's raw stamp → one SM-NR
    // table per period → ToFs.
    let offline = offline_tofs_from_trace(&trace, &world, &model);
    for e in &cal.per_node {
        let o = offline[&(e.period, e.i, e.j)];
        assert!(
            (e.tof_s - o).abs() <= 1e-12,
            "node {} period {} ({}, {}): {} vs {o}",
            e.node,
            e.period,
            e.i,
            e.j,
            e.tof_s
        );
    }
    // And it is the CATOA correction: to first order a pair's ToF moves by ½(μ_a + μ_c + o_i + o_j).
    let method = calib::baselines::catoa::Catoa {
        offsets_s: model.node_offsets_s.clone(),
        offsets_std_s: None,
        model: model.clone(),
    };
    let c = calib::SPEED_OF_LIGHT_MPS;
    let mut worst = 0.0f64;
    let (mut raw_sq, mut cal_sq, mut n) = (0.0, 0.0, 0usize);
    for smp in &run.samples {
        let Some(meas) = smp.measurement() else { continue };
        let Some(t) = offline.get(&(smp.period, smp.i, smp.j)) else { continue };
        let t = *t;
        let first_order = method.correct(&meas).unwrap().range_m / c;
        worst = worst.max((t - first_order).abs());
        raw_sq += smp.error_m().powi(2);
        cal_sq += (t * c - smp.true_range_m).powi(2);
        n += 1;
    }
    println!(
        "on-node vs pairwise first-order correction: worst {worst:e} s; RMSE raw {:.4} m, calibrated {:.4} m",
        (raw_sq / n as f64).sqrt(),
        (cal_sq / n as f64).sqrt()
    );
    // Not asserted: the pairwise formula leaves out that calibrated stamps also move the
    // skew estimates (by the change of the correction between node 0's two frames, ½(Δ/T)·δ),
    // here ~1e-10 s, 0.04 mm. Calibration must pay off, though: the raw error is the
    // antenna delays (tens of cm), the calibrated one a few cm.
    assert!(cal_sq < 0.25 * raw_sq);
    let (catoa, central) = bytes_per_node_per_period(4, 4);
    println!("bytes per node per period: catoa {catoa:.1}, centralised {central:.1}");
    assert!(catoa < central);
}

/// SM-NR ToFs per (period, i, j) from a trace.csv of the DW1000 radio, every RX stamp
/// calibrated on its receiver with the model and that node's o.
fn offline_tofs_from_trace(
    trace: &[u8],
    world: &sim_core::World,
    model: &calib::model::TrainedModel,
) -> HashMap<(u64, usize, usize), f64> {
    use calib::features::{AntennaRegisters, frame_features};
    use calib::ranging::{SmnrPeriodF64, smnr_tofs};
    let text = std::str::from_utf8(trace).unwrap();
    // The first line is the catoa-log comment (PRF, reference antenna).
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
    let (period, kind, slot, tx_node, tx_ts) =
        (col("period"), col("kind"), col("slot"), col("tx_node"), col("tx_timestamp_ticks"));
    let (rx_node, rx_antenna, rx_ts) = (col("rx_node"), col("rx_antenna"), col("rx_timestamp_ticks"));
    let regs = [
        col("cir_pwr"),
        col("rxpacc"),
        col("fp_ampl2"),
        col("std_noise"),
        col("fp_ampl1"),
        col("fp_ampl3"),
        col("max_noise"),
    ];
    // (period, slot, receiver) → (antenna, raw stamp, registers), in trace order.
    type Reception = (usize, Option<u64>, AntennaRegisters);
    let mut receptions: std::collections::BTreeMap<(u64, usize, usize), Vec<Reception>> = Default::default();
    let mut tx: std::collections::BTreeMap<(u64, usize), (usize, u64)> = Default::default();
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f[kind], "smnr");
        let key = (f[period].parse().unwrap(), f[slot].parse().unwrap());
        tx.insert(key, (f[tx_node].parse().unwrap(), f[tx_ts].parse().unwrap()));
        let v = |k: usize| f[regs[k]].parse::<f64>().unwrap();
        let r = AntennaRegisters {
            cir_pwr: v(0),
            rxpacc: v(1),
            fp_ampl2: v(2),
            std_noise: v(3),
            fp_ampl1: v(4),
            fp_ampl3: v(5),
            max_noise: v(6),
        };
        receptions.entry((key.0, key.1, f[rx_node].parse().unwrap())).or_default().push((
            f[rx_antenna].parse().unwrap(),
            f[rx_ts].parse().ok(),
            r,
        ));
    }
    let calibrators: Vec<OnNodeCalibrator> =
        model.node_offsets_s.iter().map(|&o| OnNodeCalibrator::new(model, o).unwrap()).collect();
    let mut tables: std::collections::BTreeMap<u64, SmnrPeriodF64> = Default::default();
    let n = world.len();
    for (&(p, sl), &(sender, ts)) in &tx {
        tables.entry(p).or_insert_with(|| SmnrPeriodF64::new(n)).set(sl, sender, ts as f64);
    }
    for (&(p, sl, r), recs) in &receptions {
        let antennas: Vec<AntennaRegisters> = recs.iter().map(|x| x.2).collect();
        let set = model.feature_set();
        let mut features = vec![0.0; set.per_antenna() * antennas.len()];
        frame_features(&antennas, Prf::Mhz64, set, &mut features).unwrap();
        let reference = world.nodes[r].reference_antenna;
        let raw = recs.iter().find(|x| x.0 == reference).and_then(|x| x.1).unwrap();
        let c = calibrators[r].calibrate(raw, &features).unwrap().timestamp_ticks;
        tables.get_mut(&p).unwrap().set(sl, r, c);
    }
    let mut out = HashMap::new();
    for (p, t) in &tables {
        for e in smnr_tofs(t, calib::ranging::SmnrOptions::default()) {
            out.insert((*p, e.i, e.j), e.tof_s);
        }
    }
    out
}
