//! k-means++ seeding (Arthur & Vassilvitskii 2007) followed by Lloyd iterations, for the
//! inducing inputs.

use faer::Mat;
use rand::{Rng, RngExt};

fn d2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum()
}

/// `k` centres of the rows of `x` (n × D). Fewer distinct rows than `k`: duplicates are
/// nudged apart so K_mm stays factorisable.
pub fn kmeans_pp(x: &[Vec<f64>], k: usize, iterations: usize, rng: &mut impl Rng) -> Mat<f64> {
    let n = x.len();
    let dim = x.first().map_or(0, Vec::len);
    if n == 0 || k == 0 {
        return Mat::zeros(k, dim);
    }
    let mut centres: Vec<Vec<f64>> = vec![x[rng.random_range(0..n)].clone()];
    let mut nearest: Vec<f64> = x.iter().map(|p| d2(p, &centres[0])).collect();
    while centres.len() < k {
        let total: f64 = nearest.iter().sum();
        let pick = if total > 0.0 {
            let mut u = rng.random::<f64>() * total;
            let mut idx = n - 1;
            for (i, w) in nearest.iter().enumerate() {
                if u < *w {
                    idx = i;
                    break;
                }
                u -= w;
            }
            idx
        } else {
            rng.random_range(0..n)
        };
        let c = x[pick].clone();
        for (w, p) in nearest.iter_mut().zip(x) {
            *w = w.min(d2(p, &c));
        }
        centres.push(c);
    }
    let mut assign = vec![0usize; n];
    for _ in 0..iterations {
        for (a, p) in assign.iter_mut().zip(x) {
            // The first nearest centre, each distance computed once.
            let (mut best, mut best_d2) = (0, d2(p, &centres[0]));
            for (c, centre) in centres.iter().enumerate().skip(1) {
                let d = d2(p, centre);
                if d.total_cmp(&best_d2).is_lt() {
                    (best, best_d2) = (c, d);
                }
            }
            *a = best;
        }
        let mut sums = vec![vec![0.0; dim]; k];
        let mut counts = vec![0usize; k];
        for (a, p) in assign.iter().zip(x) {
            counts[*a] += 1;
            for (s, v) in sums[*a].iter_mut().zip(p) {
                *s += v;
            }
        }
        for c in 0..k {
            if counts[c] > 0 {
                centres[c] = sums[c].iter().map(|s| s / counts[c] as f64).collect();
            }
        }
    }
    // Coincident centres make K_mm singular: spread them by a small deterministic amount.
    for c in 1..k {
        if (0..c).any(|o| d2(&centres[c], &centres[o]) < 1e-12) {
            for (d, v) in centres[c].iter_mut().enumerate() {
                *v += 1e-3 * ((c * 31 + d * 7) % 13) as f64;
            }
        }
    }
    Mat::from_fn(k, dim, |i, d| centres[i][d])
}
