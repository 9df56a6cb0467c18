//! The distributed mode with on-node calibration (the paper's Fig. 4): each node corrects its
//! own received stamps before sharing them; the result equals correcting the trace offline.

use crate::common::load;
use calib::baselines::Calibration;
use calib::calibrator::OnNodeCalibrator;
use calib::features::Prf;
use calib::model::{AdamConfig, ModelConfig, train_pairwise};
use scenarios::observe::calibrated::{CalibratedSmnr, bytes_per_node_per_period};
use scenarios::run_scenario_with;
use std::collections::HashMap;

#[test]
fn on_node_calibration_equals_offline_calibration_of_the_trace() {
    // A model and offsets from a short warm start on the same nodes.
    let train = load(
        "tests/scenarios/warm-start-raw.toml",
        &["periods=80", "nodes.placement.width_m=6.6", "nodes.placement.height_m=4.95"],
    );
    let out = scenarios::run_scenario(&train, None, false).unwrap();
    let m: Vec<_> = out.samples.iter().filter_map(|s| s.measurement()).collect();
    let set = scenarios::experiment::pair_set(&m, 4);
    let cfg = ModelConfig {
        inducing_b: 12,
        inducing_g: 6,
        adam: AdamConfig { max_iterations: 300, learning_rate: 0.02, ..AdamConfig::default() },
        ..ModelConfig::default()
    };
    let model = train_pairwise(&cfg, &set, |_| {}).unwrap();

    // The same nodes, another run: every node calibrates its own receptions.
    let s = load(
        "tests/scenarios/warm-start-raw.toml",
        &["periods=40", "nodes.placement.width_m=6.6", "nodes.placement.height_m=4.95", "seed=11"],
    );
    let streams = sim_core::RngStreams::new(s.seed);
    let world = scenarios::build::world(&s, &streams).unwrap();
    let calibrators = model.node_offsets_s.iter().map(|&o| OnNodeCalibrator::new(&model, o).unwrap()).collect();
    let mut cal = CalibratedSmnr::new(&world, Prf::Mhz64, calib::ranging::SmnrOptions::default(), calibrators);
    let run = run_scenario_with(&s, None, false, Some(&mut cal)).unwrap();

    let offline: HashMap<(u64, usize, usize), f64> = cal.offline.iter().map(|&(p, i, j, t)| ((p, i, j), t)).collect();
    assert_eq!(cal.uncalibrated, 0);
    assert_eq!(cal.per_node.len(), 39 * 6 * 2, "39 closed periods × 6 pairs × both ends");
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
    let method = calib::baselines::catoa::Catoa { offsets_s: model.node_offsets_s.clone(), model: model.clone() };
    let c = calib::cold_start::SPEED_OF_LIGHT_MPS;
    let mut worst = 0.0f64;
    let (mut raw_sq, mut cal_sq, mut n) = (0.0, 0.0, 0usize);
    for smp in &run.samples {
        let Some(meas) = smp.measurement() else { continue };
        let Some(t) = offline.get(&(smp.period, smp.i, smp.j)) else { continue };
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
