//! Bound + gradient, full batch, D = 8: per-ToA at N = 10⁴, M = 100; pairwise at 10⁴ pairs,
//! M = 100 and at 10⁵ pairs, M = 200. Statistics by criterion, written to
//! results/perf/bounds.json. `cargo bench -p calib --bench bounds [-- FILTER]`

use calib::gp::hetero::{HeteroSvgp, PairData, ToaData};
use calib::gp::kernel::ArdRbf;
use calib::gp::svgp::Svgp;
use faer::Mat;
use rand::{RngExt, SeedableRng};
use std::hint::black_box;

#[path = "../../benches/support/criterion_report.rs"]
mod criterion_report;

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

fn main() {
    let d = 8;
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(1);
    let started = std::time::SystemTime::now();
    let mut c = criterion_report::criterion(10, 10.0);
    let mut group = c.benchmark_group("bound + gradient D=8");
    for (n, m, pairs) in [(10_000usize, 100usize, false), (10_000, 100, true), (100_000, 200, true)] {
        let model = HeteroSvgp { b: gp(&mut rng, m, d, 0.0), g: gp(&mut rng, m, d, -1.0) };
        let o = vec![0.0; 8];
        let x = Mat::from_fn(n, d, |_, _| rng.random::<f64>() * 2.0 - 1.0);
        let xc = Mat::from_fn(n, d, |_, _| rng.random::<f64>() * 2.0 - 1.0);
        let w: Vec<f64> = (0..n).map(|_| rng.random::<f64>()).collect();
        let node: Vec<usize> = (0..n).map(|k| k % 8).collect();
        let node2: Vec<usize> = (0..n).map(|k| (k + 1) % 8).collect();
        let mut ws = calib::gp::hetero::BoundWorkspace::default();
        if pairs {
            let data =
                PairData { xa: x.as_ref(), xc: xc.as_ref(), eps: &w, i: &node, j: &node2, weights: None, xd: None };
            group.bench_function(format!("pairwise N={n} M={m}"), |b| {
                b.iter(|| black_box(model.pair_bound_with(&o, &data, 1.0, &mut ws).unwrap()))
            });
        } else {
            let data = ToaData { x: x.as_ref(), w: &w, node: &node };
            group.bench_function(format!("per-ToA N={n} M={m}"), |b| {
                b.iter(|| black_box(model.toa_bound_with(&o, &data, 1.0, &mut ws).unwrap()))
            });
        }
    }
    group.finish();
    c.final_summary();
    criterion_report::write("bounds", started);
}
