//! On-node calibration cost per timestamp (mean and variance), M = 64, D = 8.
//! `cargo bench -p calib --bench calibrator`

use calib::calibrator::OnNodeCalibrator;
use calib::features::Standardizer;
use calib::gp::hetero::HeteroSvgp;
use calib::gp::kernel::ArdRbf;
use calib::gp::svgp::Svgp;
use calib::model::adam::OptimisationSummary;
use calib::model::trained::{MODEL_FORMAT, MODEL_FORMAT_VERSION, TrainingSummary};
use calib::model::{KernelKind, TrainedModel};
use faer::Mat;
use rand::{RngExt, SeedableRng};
use std::hint::black_box;
use std::time::Instant;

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
    let calls = 1_000_000;
    let start = Instant::now();
    let mut acc = 0.0;
    for k in 0..calls {
        let c = cal.calibrate(123_456_789 + k as u64, black_box(&inputs[k % inputs.len()])).unwrap();
        acc += c.variance_s2;
    }
    let ns = start.elapsed().as_nanos() as f64 / calls as f64;
    black_box(acc);
    println!("on-node calibration, M = {m} (b and g), D = {d}: {:.0} ns per timestamp (mean and variance)", ns);
    let start = Instant::now();
    for k in 0..calls {
        acc += cal.calibrate_mean(123_456_789 + k as u64, black_box(&inputs[k % inputs.len()])).unwrap();
    }
    let ns = start.elapsed().as_nanos() as f64 / calls as f64;
    black_box(acc);
    println!("mean only: {:.0} ns", ns);
}
