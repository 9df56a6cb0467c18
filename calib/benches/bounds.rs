//! Bound + gradient timings, full batch, D = 8. `cargo bench -p calib --bench bounds`

use calib::gp::hetero::{HeteroSvgp, PairData, ToaData};
use calib::gp::kernel::ArdRbf;
use calib::gp::svgp::Svgp;
use faer::Mat;
use rand::{RngExt, SeedableRng};
use std::time::Instant;

fn gp(rng: &mut rand_chacha::ChaCha12Rng, m: usize, d: usize, mean0: f64) -> Svgp {
    Svgp {
        kernel: ArdRbf { variance: 0.7, lengthscales: (0..d).map(|_| 0.8 + rng.random::<f64>()).collect() },
        z: Mat::from_fn(m, d, |_, _| rng.random::<f64>() * 2.0 - 1.0),
        m: (0..m).map(|_| rng.random::<f64>() - 0.5).collect(),
        s: Mat::from_fn(m, m, |i, j| {
            if i == j {
                0.5
            } else if i > j {
                0.01 * (rng.random::<f64>() - 0.5)
            } else {
                0.0
            }
        }),
        mean0,
    }
}

fn time<F: FnMut()>(mut f: F, reps: usize) -> f64 {
    f();
    let start = Instant::now();
    for _ in 0..reps {
        f();
    }
    start.elapsed().as_secs_f64() / reps as f64
}

fn main() {
    let d = 8;
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(1);
    println!("{:>28} {:>8} {:>6} {:>10} {:>10}", "objective", "N", "M", "ms", "GFLOP/s");
    let only: Option<usize> = std::env::var("CATOA_BENCH_CASE").ok().and_then(|s| s.parse().ok());
    for (case, (n, m, pairs)) in
        [(10_000usize, 100usize, false), (10_000, 100, true), (100_000, 200, true)].into_iter().enumerate()
    {
        if only.is_some_and(|k| k != case) {
            continue;
        }
        let model = HeteroSvgp { b: gp(&mut rng, m, d, 0.0), g: gp(&mut rng, m, d, -1.0) };
        let o = vec![0.0; 8];
        let x = Mat::from_fn(n, d, |_, _| rng.random::<f64>() * 2.0 - 1.0);
        let xc = Mat::from_fn(n, d, |_, _| rng.random::<f64>() * 2.0 - 1.0);
        let w: Vec<f64> = (0..n).map(|_| rng.random::<f64>()).collect();
        let node: Vec<usize> = (0..n).map(|k| k % 8).collect();
        let node2: Vec<usize> = (0..n).map(|k| (k + 1) % 8).collect();
        let reps = if n > 50_000 { 2 } else { 10 };
        let (secs, points) = if pairs {
            let data = PairData { xa: x.as_ref(), xc: xc.as_ref(), eps: &w, i: &node, j: &node2 };
            let mut ws = calib::gp::hetero::BoundWorkspace::default();
            (time(|| drop(model.pair_bound_with(&o, &data, 1.0, &mut ws).unwrap()), reps), 2 * n)
        } else {
            let data = ToaData { x: x.as_ref(), w: &w, node: &node };
            let mut ws = calib::gp::hetero::BoundWorkspace::default();
            (time(|| drop(model.toa_bound_with(&o, &data, 1.0, &mut ws).unwrap()), reps), n)
        };
        // ~6 M² N flops per GP (two triangular solves and four products of M × M × N), two GPs.
        let flops = 2.0 * 6.0 * (m * m * points) as f64;
        let name = if pairs { "pairwise bound + gradient" } else { "per-ToA bound + gradient" };
        println!("{name:>28} {n:>8} {m:>6} {:>10.1} {:>10.1}", secs * 1e3, flops / secs / 1e9);
    }
}
