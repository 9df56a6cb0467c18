//! On-node calibration cost per timestamp, M = 64 (b and g), D = 8: with its variance
//! (`calibrate`) and mean-only (`calibrate_mean`), each over a ring of 1024 feature vectors.
//! Statistics by criterion, written to results/perf/calibrator.json.
//! `cargo bench -p calib --bench calibrator`

use calib::calibrator::OnNodeCalibrator;
use calib::features::Standardizer;
use calib::gp::hetero::HeteroSvgp;
use calib::gp::kernel::ArdRbf;
use calib::gp::svgp::Svgp;
use calib::model::OptimisationSummary;
use calib::model::trained::{MODEL_FORMAT, MODEL_FORMAT_VERSION, TrainingSummary};
use calib::model::{KernelKind, TrainedModel};
use faer::Mat;
use rand::{RngExt, SeedableRng};
use std::hint::black_box;

#[path = "../../benches/support/criterion_report.rs"]
mod criterion_report;

fn gp(rng: &mut rand_chacha::ChaCha12Rng, m: usize, d: usize) -> Svgp {
    Svgp {
        kernel: ArdRbf { variance: 0.8, lengthscales: vec![2.0; d] },
        z: Mat::from_fn(m, d, |_, _| rng.random_range(-2.0..2.0)),
        m: (0..m).map(|_| rng.random_range(-0.5..0.5)).collect(),
        s: Mat::from_fn(m, m, |i, j| {
            if i == j {
                0.3
            } else if i > j {
                0.01
            } else {
                0.0
            }
        }),
        mean0: -1.0,
    }
}

fn main() {
    let (m, d) = (64, 8);
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(3);
    let model = TrainedModel {
        format: MODEL_FORMAT.into(),
        format_version: MODEL_FORMAT_VERSION,
        kernel: KernelKind::Ard,
        standardizer: Standardizer { mean: vec![-80.0; d], std: vec![8.0; d] },
        unit_s: 1e-9,
        gp: HeteroSvgp { b: gp(&mut rng, m, d), g: gp(&mut rng, m, d) },
        node_offsets_s: vec![0.0],
        summary: TrainingSummary {
            objective: "bench".into(),
            samples: 0,
            nodes: 1,
            optimisation: OptimisationSummary { iterations: 0, final_bound: 0.0, converged: true },
        },
        data: None,
    };
    let cal = OnNodeCalibrator::new(&model, 1e-10).unwrap();
    let inputs: Vec<Vec<f64>> = (0..1024).map(|_| (0..d).map(|_| rng.random_range(-95.0..-65.0)).collect()).collect();
    let started = std::time::SystemTime::now();
    // 100 samples over 10 s: several million calls of each, the median taken over samples.
    let mut c = criterion_report::criterion(100, 10.0);
    let mut group = c.benchmark_group(format!("on-node calibration M={m} D={d}"));
    let mut k = 0usize;
    group.bench_function("mean and variance", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            cal.calibrate(123_456_789 + k as u64, black_box(&inputs[k % inputs.len()])).unwrap()
        })
    });
    group.bench_function("mean only", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            cal.calibrate_mean(123_456_789 + k as u64, black_box(&inputs[k % inputs.len()])).unwrap()
        })
    });
    group.finish();
    c.final_summary();
    criterion_report::write("calibrator", started);
}
