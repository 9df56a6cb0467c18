//! Error metrics: ranging RMSE, mean, std and quantiles of |error|; for methods with a
//! variance, the mean Gaussian NLL and the coverage of the 68 % and 95 % intervals.

use serde::Serialize;

/// The variance of a link's mean over `n` measurements (docs/cold-start.md): their noise
/// (summed, m²) averages as 1/n², ζ's bias uncertainty (summed) is the same every period and
/// does not, nor does the link's own static multipath `link_sigma_m`.
pub fn link_variance_m2(noise_var_sum_m2: f64, bias_var_sum_m2: f64, n: f64, link_sigma_m: f64) -> f64 {
    noise_var_sum_m2 / n / n + bias_var_sum_m2 / n + link_sigma_m * link_sigma_m
}

/// Quantile levels reported for |error|.
pub const QUANTILES: [f64; 5] = [0.5, 0.68, 0.9, 0.95, 0.99];

#[derive(Clone, Debug, PartialEq, Serialize)]
/// Statistics of a set of range errors.
pub struct ErrorStats {
    /// How many.
    pub count: usize,
    /// Root-mean-square, m.
    pub rmse: f64,
    /// Mean (the bias), m.
    pub mean: f64,
    /// Standard deviation about the mean, m.
    pub std: f64,
    /// The largest |error|.
    pub max_abs: f64,
    /// (level, quantile of |error|) for `QUANTILES`.
    pub abs_quantiles: Vec<(f64, f64)>,
}

/// The `q` quantile of sorted values, linear between order statistics (R's type 7).
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let h = q.clamp(0.0, 1.0) * (n - 1) as f64;
            let lo = h.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
        }
    }
}

/// Statistics of `errors` (NaN for an empty set).
pub fn error_stats(errors: &[f64]) -> ErrorStats {
    let n = errors.len();
    if n == 0 {
        return ErrorStats {
            count: 0,
            rmse: f64::NAN,
            mean: f64::NAN,
            std: f64::NAN,
            max_abs: f64::NAN,
            abs_quantiles: QUANTILES.iter().map(|&q| (q, f64::NAN)).collect(),
        };
    }
    let nf = n as f64;
    let mean = errors.iter().sum::<f64>() / nf;
    let rmse = (errors.iter().map(|e| e * e).sum::<f64>() / nf).sqrt();
    let std = (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / nf).sqrt();
    let mut abs: Vec<f64> = errors.iter().map(|e| e.abs()).collect();
    abs.sort_by(f64::total_cmp);
    ErrorStats {
        count: n,
        rmse,
        mean,
        std,
        max_abs: abs[n - 1],
        abs_quantiles: QUANTILES.iter().map(|&q| (q, quantile_sorted(&abs, q))).collect(),
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
/// How well predicted variances match the errors.
pub struct UncertaintyStats {
    /// Mean −log N(error | 0, variance).
    pub nll: f64,
    /// Share of errors within ±1σ (nominal 68.27 %) and ±1.96σ (nominal 95 %).
    pub coverage_68: f64,
    /// Share within ±1.96 σ (nominal 95 %).
    pub coverage_95: f64,
}

/// How well predicted variances describe `errors` (same length; non-positive variances are
/// counted as failures of coverage and give infinite NLL).
pub fn uncertainty_stats(errors: &[f64], variances: &[f64]) -> UncertaintyStats {
    let n = errors.len().min(variances.len());
    if n == 0 {
        return UncertaintyStats { nll: f64::NAN, coverage_68: f64::NAN, coverage_95: f64::NAN };
    }
    let (mut nll, mut c68, mut c95) = (0.0, 0usize, 0usize);
    for (e, v) in errors.iter().zip(variances).take(n) {
        if *v > 0.0 {
            nll += 0.5 * ((std::f64::consts::TAU * v).ln() + e * e / v);
            let z = e.abs() / v.sqrt();
            c68 += usize::from(z <= 1.0);
            c95 += usize::from(z <= 1.959_963_984_540_054);
        } else {
            nll = f64::INFINITY;
        }
    }
    let nf = n as f64;
    UncertaintyStats { nll: nll / nf, coverage_68: c68 as f64 / nf, coverage_95: c95 as f64 / nf }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_by_hand() {
        let s = error_stats(&[1.0, -1.0, 3.0, -3.0]);
        assert_eq!(s.count, 4);
        assert!((s.rmse - 5f64.sqrt()).abs() < 1e-15);
        assert_eq!(s.mean, 0.0);
        assert!((s.std - 5f64.sqrt()).abs() < 1e-15);
        // |e| sorted 1, 1, 3, 3: median at h = 1.5 → 2.
        assert_eq!(s.abs_quantiles[0], (0.5, 2.0));
        assert!(error_stats(&[]).rmse.is_nan());
    }

    #[test]
    fn coverage_and_nll_follow_the_error_distribution() {
        // Errors at the quantiles of a unit-variance logistic, scaled by 2 (variance 4):
        // P(|X| ≤ z) = tanh(z π / (2√3)) in closed form.
        let n = 20_000;
        let errors: Vec<f64> = (1..n)
            .map(|k| {
                let p = k as f64 / n as f64;
                2.0 * (p / (1.0 - p)).ln() * 3f64.sqrt() / std::f64::consts::PI
            })
            .collect();
        let u = uncertainty_stats(&errors, &vec![4.0; errors.len()]);
        let cover = |z: f64| (z * std::f64::consts::PI / (2.0 * 3f64.sqrt())).tanh();
        assert!((u.coverage_68 - cover(1.0)).abs() < 1e-3, "{} vs {}", u.coverage_68, cover(1.0));
        assert!((u.coverage_95 - cover(1.959_963_984_540_054)).abs() < 1e-3, "{}", u.coverage_95);
        let wide = uncertainty_stats(&errors, &vec![400.0; errors.len()]);
        assert!(wide.coverage_95 > 0.999 && wide.nll > u.nll);
    }
}
