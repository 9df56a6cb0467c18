//! Minibatch training's memory against N: trains on N synthetic ToAs (D = 8) in minibatches
//! of 4096 and prints the process's peak resident memory beside the bytes of the data
//! itself (the caller's rows, their standardised copy, targets and node ids). The
//! difference should not grow with N.
//! `cargo run -p calib --release --example minibatch_memory -- N [ITERATIONS]`
//! (Linux: the peak is /proc/self/status's VmHWM.)

use calib::model::{AdamConfig, ModelConfig, ToaSet, train_toa};

fn peak_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmHWM:")).map(str::to_string))
        .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse::<f64>().ok()))
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().ok_or("usage: minibatch_memory N [ITERATIONS]")?.parse()?;
    let iterations: usize = args.next().map_or(Ok(30), |s| s.parse())?;
    let d = 8;
    // A deterministic spread of inputs (no RNG crate needed): a Weyl sequence per feature.
    let features: Vec<Vec<f64>> = (0..n)
        .map(|k| (0..d).map(|j| -95.0 + 30.0 * ((k as f64 * (0.618_034 + 0.1 * j as f64)) % 1.0)).collect())
        .collect();
    let error_s = features.iter().map(|x| 0.2e-9 * ((x[0] + 80.0) / 5.0).sin()).collect();
    let set = ToaSet { node: (0..n).map(|k| k % 8).collect(), features, error_s, nodes: 8 };
    let cfg = ModelConfig {
        inducing_b: 100,
        inducing_g: 50,
        batch_size: Some(4096),
        adam: AdamConfig { max_iterations: iterations, ..AdamConfig::default() },
        ..ModelConfig::default()
    };
    let before = peak_mb();
    let model = train_toa(&cfg, &set, |_| {})?;
    // The caller's Vec<Vec<f64>> rows (24 B header + 8 D each), the standardised N × D
    // copy, the targets and the node ids.
    let data_mb = (n * (24 + 8 * d) + n * 8 * d + n * 8 + n * 8) as f64 / 1048576.0;
    println!(
        "N {n}: peak {:.1} MB (before training {before:.1}), data {data_mb:.1} MB, peak beyond the data {:.1} MB; final bound {:.6e}",
        peak_mb(),
        peak_mb() - data_mb,
        model.summary.optimisation.final_bound
    );
    Ok(())
}
