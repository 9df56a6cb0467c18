//! Tracking moving robots from calibrated ranges, and whether the tracker's uncertainty is
//! honest.
//!
//! [`SwarmEkf`] is an extended Kalman filter over every non-anchor node's 2-D position and
//! velocity, with k anchors at known positions. An EKF rather than a sliding-window least
//! squares: a robot needs its position every period at constant cost, and the filter's
//! covariance and innovations are what NEES and NIS test (a window's would need the
//! marginalised prior a window drops). Each range is one scalar update with the variance its
//! calibration gives (catoa's σ² from ζ), so a method's σ decides how much the filter trusts it.
//!
//! [`ConsistencyTally`] scores that trust: the position NEES eᵀP⁻¹e of each period (χ²(2T)
//! for T tracked nodes when the filter is consistent) and the NIS ν²/S of each range (χ²(1)),
//! with their 95 % bands ([`chi2`]).
//!
//! ```
//! use calib::localization::RangeObservation;
//! use calib::tracking::{SwarmEkf, TrackerConfig};
//! // Three anchors and one robot at (2, 1), first believed at (2.5, 0.5).
//! let anchors = [(0, [0.0, 0.0]), (1, [5.0, 0.0]), (2, [0.0, 5.0])];
//! let mut ekf = SwarmEkf::new(4, &anchors, &[[0.0; 2], [0.0; 2], [0.0; 2], [2.5, 0.5]], None, TrackerConfig::default())?;
//! for _ in 0..20 {
//!     ekf.predict(0.1);
//!     for (a, pos) in anchors {
//!         let range_m = ((2.0 - pos[0]).powi(2) + (1.0 - pos[1]).powi(2)).sqrt();
//!         ekf.update(&RangeObservation { i: 3, j: a, range_m, variance_m2: Some(1e-4) })?;
//!     }
//! }
//! let p = ekf.positions_m()[3];
//! assert!((p[0] - 2.0).abs() < 0.01 && (p[1] - 1.0).abs() < 0.01, "{p:?}");
//! # Ok::<(), calib::tracking::TrackError>(())
//! ```

pub mod chi2;
mod ekf;

pub use ekf::{Innovation, SwarmEkf, TrackError, TrackerConfig};

/// The consistency of one tracker over a run.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Consistency {
    /// Periods with a NEES.
    pub periods: usize,
    /// Degrees of freedom of each period's NEES (2 × tracked nodes).
    pub nees_dof: usize,
    /// Mean NEES over the periods.
    pub mean_nees: f64,
    /// The 95 % band of that mean were the periods' NEES independent χ²(dof):
    /// χ²(periods·dof) quantiles / periods.
    pub mean_nees_band_95: [f64; 2],
    /// Share of periods whose NEES lies in the 95 % band of one χ²(dof) (0.95 if consistent).
    pub nees_in_band: f64,
    /// Range updates.
    pub updates: usize,
    /// Mean NIS over the updates (1 if consistent).
    pub mean_nis: f64,
    /// Share of updates whose NIS lies in the 95 % band of χ²(1).
    pub nis_in_band: f64,
    /// Ranges beyond the Huber threshold, taken at an inflated variance (their NIS, against
    /// the variance before inflation, is in the mean above).
    pub downweighted: usize,
}

/// NEES and NIS as a run goes.
#[derive(Clone, Debug, Default)]
pub struct ConsistencyTally {
    nees_dof: usize,
    nees: Vec<f64>,
    nis: Vec<f64>,
    downweighted: usize,
}

impl ConsistencyTally {
    /// A tally of NEES with `nees_dof` degrees of freedom.
    pub fn new(nees_dof: usize) -> Self {
        ConsistencyTally { nees_dof, ..Default::default() }
    }
    /// One period's NEES.
    pub fn nees(&mut self, value: f64) {
        self.nees.push(value);
    }
    /// One update's NIS.
    pub fn nis(&mut self, value: f64) {
        self.nis.push(value);
    }
    /// One update: its NIS, and whether the Huber weight inflated its variance.
    pub fn innovation(&mut self, i: &Innovation) {
        self.nis(i.nis);
        self.downweighted += usize::from(!i.accepted);
    }
    /// The summary so far.
    pub fn summary(&self) -> Consistency {
        let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
        let inside = |v: &[f64], (lo, hi): (f64, f64)| {
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().filter(|x| **x >= lo && **x <= hi).count() as f64 / v.len() as f64
            }
        };
        let (k, n) = (self.nees.len() as f64, self.nees_dof as f64);
        let band = chi2::chi2_band_95(k * n, k);
        Consistency {
            periods: self.nees.len(),
            nees_dof: self.nees_dof,
            mean_nees: mean(&self.nees),
            mean_nees_band_95: [band.0, band.1],
            nees_in_band: inside(&self.nees, chi2::chi2_band_95(n, 1.0)),
            updates: self.nis.len(),
            mean_nis: mean(&self.nis),
            nis_in_band: inside(&self.nis, chi2::chi2_band_95(1.0, 1.0)),
            downweighted: self.downweighted,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::localization::RangeObservation;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// Truth drawn from the filter's own model (constant velocity, white acceleration
    /// σ_a = 0.5 m/s² per 0.1 s step, ranges with σ = 5 cm among 3 anchors and 2 robots), 40
    /// independent runs of 100 steps. Told the true σ, the filter is consistent: the NEES
    /// averaged over the runs lies in its χ²(40·4)/40 band at about 95 % of the steps, and the
    /// NIS averages 1. Told a σ three times too small, it is not.
    #[test]
    fn nees_and_nis_are_chi2_when_the_model_is_true_and_not_when_sigma_is_understated() {
        let (dt, accel, sigma, runs, steps) = (0.1, 0.5, 0.05, 40, 100);
        let anchors = [(0, [0.0, 0.0]), (1, [8.0, 0.0]), (2, [0.0, 8.0])];
        let run_all = |told_sigma: f64| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
            let unit = Normal::new(0.0, 1.0).unwrap();
            let mut nees_sum = vec![0.0; steps];
            let mut nis = Vec::new();
            for _ in 0..runs {
                let mut truth = [[3.0, 3.0, 0.5, 0.0], [5.0, 4.0, 0.0, -0.5]];
                let start: Vec<[f64; 2]> = (0..5)
                    .map(|n| match n {
                        3 | 4 => {
                            let t = truth[n - 3];
                            [t[0] + 0.5 * unit.sample(&mut rng), t[1] + 0.5 * unit.sample(&mut rng)]
                        }
                        _ => [0.0; 2],
                    })
                    .collect();
                // The robots start at rest in the filter; the truth's velocity is within its 1 m/s.
                let cfg = TrackerConfig {
                    accel_std_mps2: accel,
                    link_std_m: 0.0,
                    huber_k: f64::INFINITY,
                    ..TrackerConfig::default()
                };
                let mut ekf = SwarmEkf::new(5, &anchors, &start, None, cfg).unwrap();
                for k in 0..steps {
                    for t in &mut truth {
                        for axis in 0..2 {
                            let a = accel * unit.sample(&mut rng);
                            t[axis] += dt * t[2 + axis] + 0.5 * dt * dt * a;
                            t[2 + axis] += dt * a;
                        }
                    }
                    ekf.predict(dt);
                    let pos = |n: usize| match n {
                        0..=2 => anchors[n].1,
                        _ => [truth[n - 3][0], truth[n - 3][1]],
                    };
                    for i in 0..5 {
                        for j in (i + 1)..5 {
                            let (a, b) = (pos(i), pos(j));
                            let range_m = (a[0] - b[0]).hypot(a[1] - b[1]) + sigma * unit.sample(&mut rng);
                            let variance_m2 = Some(told_sigma * told_sigma);
                            let u = ekf.update(&RangeObservation { i, j, range_m, variance_m2 }).unwrap();
                            if i >= 3 || j >= 3 {
                                nis.push(u.nis);
                            }
                        }
                    }
                    let truth_m: Vec<[f64; 2]> = (0..5).map(pos).collect();
                    nees_sum[k] += ekf.position_nees(&truth_m).unwrap();
                }
            }
            let (lo, hi) = chi2::chi2_band_95((runs * 4) as f64, runs as f64);
            let inside = nees_sum.iter().filter(|s| (lo..=hi).contains(&(*s / runs as f64))).count();
            (inside as f64 / steps as f64, nis.iter().sum::<f64>() / nis.len() as f64)
        };
        let (inside, mean_nis) = run_all(sigma);
        assert!(inside >= 0.85, "consistent filter: {inside} of the steps in the band");
        assert!((mean_nis - 1.0).abs() < 0.1, "mean NIS {mean_nis}");
        let (inside, mean_nis) = run_all(sigma / 3.0);
        assert!(inside < 0.2 && mean_nis > 3.0, "understated σ: {inside} of the steps in the band, NIS {mean_nis}");
    }

    /// Each node's o off by a constant drawn from the filter's prior (σ_β = 4 cm of range per
    /// node, anchors included), 40 runs of 100 steps, robots with the model's motion: with the
    /// biases in its state the filter is consistent; without them, told only the white σ, it
    /// is not (the error the biases leave is not white, and the NEES shows it).
    #[test]
    fn node_biases_in_the_state_keep_the_filter_consistent() {
        let (dt, accel, sigma, bias_std, runs, steps) = (0.1, 0.5, 0.03, 0.04, 40, 100);
        let anchors = [(0, [0.0, 0.0]), (1, [8.0, 0.0]), (2, [0.0, 8.0]), (3, [8.0, 8.0])];
        let run_all = |with_biases: bool| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
            let unit = Normal::new(0.0, 1.0).unwrap();
            let mut nees_sum = vec![0.0; steps];
            for _ in 0..runs {
                let beta: Vec<f64> = (0..6).map(|_| bias_std * unit.sample(&mut rng)).collect();
                let mut truth = [[3.0, 3.0, 0.5, 0.0], [5.0, 4.0, 0.0, -0.5]];
                let start: Vec<[f64; 2]> = (0..6)
                    .map(|n| match n {
                        4 | 5 => [
                            truth[n - 4][0] + 0.5 * unit.sample(&mut rng),
                            truth[n - 4][1] + 0.5 * unit.sample(&mut rng),
                        ],
                        _ => [0.0; 2],
                    })
                    .collect();
                let cfg = TrackerConfig {
                    accel_std_mps2: accel,
                    link_std_m: 0.0,
                    huber_k: f64::INFINITY,
                    ..TrackerConfig::default()
                };
                let prior = [bias_std; 6];
                let mut ekf = SwarmEkf::new(6, &anchors, &start, with_biases.then_some(&prior[..]), cfg).unwrap();
                for k in 0..steps {
                    for t in &mut truth {
                        for axis in 0..2 {
                            let a = accel * unit.sample(&mut rng);
                            t[axis] += dt * t[2 + axis] + 0.5 * dt * dt * a;
                            t[2 + axis] += dt * a;
                        }
                    }
                    ekf.predict(dt);
                    let pos = |n: usize| match n {
                        0..=3 => anchors[n].1,
                        _ => [truth[n - 4][0], truth[n - 4][1]],
                    };
                    for i in 0..6 {
                        for j in (i + 1)..6 {
                            let (a, b) = (pos(i), pos(j));
                            let range_m =
                                (a[0] - b[0]).hypot(a[1] - b[1]) + beta[i] + beta[j] + sigma * unit.sample(&mut rng);
                            ekf.update(&RangeObservation { i, j, range_m, variance_m2: Some(sigma * sigma) }).unwrap();
                        }
                    }
                    let truth_m: Vec<[f64; 2]> = (0..6).map(pos).collect();
                    nees_sum[k] += ekf.position_nees(&truth_m).unwrap();
                }
            }
            let (lo, hi) = chi2::chi2_band_95((runs * 4) as f64, runs as f64);
            nees_sum.iter().filter(|s| (lo..=hi).contains(&(*s / runs as f64))).count() as f64 / steps as f64
        };
        let with = run_all(true);
        assert!(with >= 0.85, "with bias states: {with} of the steps in the band");
        let without = run_all(false);
        assert!(without < 0.2, "without: {without} of the steps in the band");
    }

    /// The tally's bands are χ²'s, and its shares count what lies inside them.
    #[test]
    fn tally_bands_and_shares() {
        let mut t = ConsistencyTally::new(2);
        for v in [0.01, 1.0, 2.0, 3.0, 50.0] {
            t.nees(v);
        }
        t.nis(0.5);
        t.nis(10.0);
        let s = t.summary();
        // χ²(2): 95 % band [0.0506, 7.378]: 1, 2 and 3 inside.
        assert!((s.nees_in_band - 0.6).abs() < 1e-12 && (s.nis_in_band - 0.5).abs() < 1e-12, "{s:?}");
        assert!((s.mean_nees - 56.01 / 5.0).abs() < 1e-12);
        // χ²(10) quantiles 3.247 and 20.483, over 5.
        assert!(
            (s.mean_nees_band_95[0] - 3.247 / 5.0).abs() < 1e-3 && (s.mean_nees_band_95[1] - 20.483 / 5.0).abs() < 1e-3
        );
    }
}
