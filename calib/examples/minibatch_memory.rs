//! Minibatch training's memory against N: trains on N synthetic ToAs (D = 8, M = 100/50)
//! in minibatches of 4096 and prints what training added to the resident memory at its peak
//! (the peak less what the data had made resident before): it should not grow with N beyond
//! the training's two per-row vectors (scaled targets and the epoch's shuffled order,
//! 16 B per ToA).
//! `cargo run -p calib --release --example minibatch_memory -- N [ITERATIONS]`
//! (Linux: the peak is /proc/self/status's VmHWM.)

use calib::model::{ModelConfig, ToaSet, train_toa};

/// A line of /proc/self/status in MB (Linux), or NaN.
fn status_mb(field: &str) -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with(field)).map(str::to_string))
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
    let mut cfg = ModelConfig::default();
    (cfg.inducing_b, cfg.inducing_g, cfg.batch_size) = (100, 50, Some(4096));
    cfg.adam.max_iterations = iterations;
    let resident = status_mb("VmRSS:");
    let model = train_toa(&cfg, &set, |_| {})?;
    let peak = status_mb("VmHWM:");
    println!(
        "N {n}: data resident {resident:.1} MB, peak {peak:.1} MB, training added {:.1} MB at its peak; final bound {:.6e}",
        peak - resident,
        model.summary.optimisation.final_bound
    );
    Ok(())
}
