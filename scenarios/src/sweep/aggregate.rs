//! A sweep's aggregate: per grid point and metric, the mean over the seeds with its two-sided
//! 95 % Student-t interval.

use crate::sweep::store::RunRecord;
use serde::Serialize;
use std::collections::BTreeMap;

/// Mean and two-sided 95 % Student-t interval of one metric over a grid point's seeds.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Aggregate {
    /// Seeds.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1); NaN for n = 1.
    pub std: f64,
    /// Lower end of the 95 % interval.
    pub ci95_low: f64,
    /// Upper end of the 95 % interval.
    pub ci95_high: f64,
}

/// Aggregate of finite values (NaN fields when there are none; the interval is NaN for one).
pub fn aggregate(values: &[f64]) -> Aggregate {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let n = v.len();
    if n == 0 {
        return Aggregate { n, mean: f64::NAN, std: f64::NAN, ci95_low: f64::NAN, ci95_high: f64::NAN };
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return Aggregate { n, mean, std: f64::NAN, ci95_low: f64::NAN, ci95_high: f64::NAN };
    }
    let std = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    let half = student_t_975(n - 1) * std / (n as f64).sqrt();
    Aggregate { n, mean, std, ci95_low: mean - half, ci95_high: mean + half }
}

/// The 0.975 quantile of Student's t with `df` degrees of freedom: exact table to 30, then
/// the Cornish–Fisher expansion around z = 1.959964 (error < 1e-5 for df > 30).
pub fn student_t_975(df: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706205, 4.302653, 3.182446, 2.776445, 2.570582, 2.446912, 2.364624, 2.306004, 2.262157, 2.228139, 2.200985,
        2.178813, 2.160369, 2.144787, 2.131450, 2.119905, 2.109816, 2.100922, 2.093024, 2.085963, 2.079614, 2.073873,
        2.068658, 2.063899, 2.059539, 2.055529, 2.051831, 2.048407, 2.045230, 2.042272,
    ];
    if (1..=30).contains(&df) {
        return TABLE[df - 1];
    }
    let z = 1.959_963_984_540_054_f64;
    let n = df.max(1) as f64;
    let g1 = (z.powi(3) + z) / 4.0;
    let g2 = (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / 96.0;
    let g3 = (3.0 * z.powi(7) + 19.0 * z.powi(5) + 17.0 * z.powi(3) - 15.0 * z) / 384.0;
    z + g1 / n + g2 / n.powi(2) + g3 / n.powi(3)
}

/// The aggregate per grid point and metric, in row order.
#[derive(Clone, Debug, Serialize)]
pub struct PointAggregate {
    /// The grid point.
    pub point: usize,
    /// Its values.
    pub values: BTreeMap<String, toml::Value>,
    /// Its seeds.
    pub seeds: Vec<u64>,
    /// Per metric.
    pub metrics: BTreeMap<String, Aggregate>,
}

/// Aggregate rows by grid point and metric.
pub fn aggregate_points(rows: &[RunRecord]) -> Vec<PointAggregate> {
    let mut points: Vec<PointAggregate> = Vec::new();
    let mut samples: Vec<BTreeMap<String, Vec<f64>>> = Vec::new();
    for r in rows {
        if points.last().is_none_or(|p| p.point != r.point) {
            points.push(PointAggregate {
                point: r.point,
                values: r.values.clone(),
                seeds: Vec::new(),
                metrics: BTreeMap::new(),
            });
            samples.push(BTreeMap::new());
        }
        let (p, s) = (points.last_mut().expect("pushed above"), samples.last_mut().expect("pushed above"));
        p.seeds.push(r.seed);
        for (m, v) in &r.metrics {
            s.entry(m.clone()).or_default().push(*v);
        }
    }
    for (p, s) in points.iter_mut().zip(&samples) {
        p.metrics = s.iter().map(|(m, v)| (m.clone(), aggregate(v))).collect();
    }
    points
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_quantiles_match_published_tables() {
        // Published two-sided 95 % critical values (e.g. NIST/SEMATECH e-Handbook, table 1.3.6.7.2).
        for (df, t) in
            [(1, 12.706), (2, 4.303), (4, 2.776), (10, 2.228), (30, 2.042), (40, 2.021), (60, 2.000), (120, 1.980)]
        {
            assert!((student_t_975(df) - t).abs() < 1.5e-3, "df {df}: {} vs {t}", student_t_975(df));
        }
        assert!((student_t_975(100_000) - 1.95996).abs() < 1e-4);
    }

    #[test]
    fn aggregate_of_known_values() {
        // 1, 2, 3: mean 2, s = 1, half-width t(2)·1/√3 = 4.302653/1.7320508.
        let a = aggregate(&[1.0, 2.0, 3.0, f64::NAN]);
        assert_eq!(a.n, 3);
        assert!((a.mean - 2.0).abs() < 1e-15 && (a.std - 1.0).abs() < 1e-15);
        assert!((a.ci95_high - (2.0 + 2.484138)).abs() < 1e-5, "{a:?}");
        assert!(aggregate(&[5.0]).ci95_low.is_nan());
    }
}
