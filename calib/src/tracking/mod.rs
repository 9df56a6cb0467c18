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

    /// One Monte Carlo of the filter on truth drawn from its own model.
    struct Trial<'a> {
        anchors: &'a [(usize, [f64; 2])],
        /// The ranges' white noise, m.
        sigma: f64,
        /// The σ the filter is told, m.
        told_sigma: f64,
        /// Each node's constant range bias β ~ N(0, this²), m.
        bias_std: f64,
        /// Whether the filter holds the biases in its state (prior: `bias_std`).
        bias_states: bool,
        seed: u64,
    }

    /// 40 runs of 100 steps of 0.1 s: two robots with constant velocity driven by white
    /// acceleration σ_a = 0.5 m/s² (the filter's model), among the anchors; every pair
    /// ranged each step. Returns the share of steps whose NEES, averaged over the runs, lies
    /// in its χ²(40·4)/40 band (0.95 if consistent), and the mean NIS of the robots' ranges.
    fn monte_carlo(t: Trial<'_>) -> (f64, f64) {
        let (dt, accel, runs, steps) = (0.1, 0.5, 40, 100);
        let (a, n) = (t.anchors.len(), t.anchors.len() + 2);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(t.seed);
        let unit = Normal::new(0.0, 1.0).unwrap();
        let mut nees_sum = vec![0.0; steps];
        let mut nis = Vec::new();
        for _ in 0..runs {
            let beta: Vec<f64> = (0..n).map(|_| t.bias_std * unit.sample(&mut rng)).collect();
            let mut truth = [[3.0, 3.0, 0.5, 0.0], [5.0, 4.0, 0.0, -0.5]];
            // The robots start at rest in the filter; the truth's velocity is within its 1 m/s.
            let start: Vec<[f64; 2]> = (0..n)
                .map(|k| match k >= a {
                    true => {
                        [truth[k - a][0] + 0.5 * unit.sample(&mut rng), truth[k - a][1] + 0.5 * unit.sample(&mut rng)]
                    }
                    false => [0.0; 2],
                })
                .collect();
            let cfg = TrackerConfig {
                accel_std_mps2: accel,
                link_std_m: 0.0,
                huber_k: f64::INFINITY,
                ..TrackerConfig::default()
            };
            let prior = vec![t.bias_std; n];
            let mut ekf = SwarmEkf::new(n, t.anchors, &start, t.bias_states.then_some(&prior[..]), cfg).unwrap();
            for step in nees_sum.iter_mut() {
                for robot in &mut truth {
                    for axis in 0..2 {
                        let acc = accel * unit.sample(&mut rng);
                        robot[axis] += dt * robot[2 + axis] + 0.5 * dt * dt * acc;
                        robot[2 + axis] += dt * acc;
                    }
                }
                ekf.predict(dt);
                let pos = |k: usize| if k < a { t.anchors[k].1 } else { [truth[k - a][0], truth[k - a][1]] };
                for i in 0..n {
                    for j in (i + 1)..n {
                        let (p, q) = (pos(i), pos(j));
                        let noise = t.sigma * unit.sample(&mut rng);
                        let range_m = (p[0] - q[0]).hypot(p[1] - q[1]) + beta[i] + beta[j] + noise;
                        let variance_m2 = Some(t.told_sigma * t.told_sigma);
                        let u = ekf.update(&RangeObservation { i, j, range_m, variance_m2 }).unwrap();
                        if j >= a {
                            nis.push(u.nis);
                        }
                    }
                }
                let truth_m: Vec<[f64; 2]> = (0..n).map(pos).collect();
                *step += ekf.position_nees(&truth_m).unwrap();
            }
        }
        let (lo, hi) = chi2::chi2_band_95((runs * 4) as f64, runs as f64);
        let inside = nees_sum.iter().filter(|s| (lo..=hi).contains(&(*s / runs as f64))).count();
        (inside as f64 / steps as f64, nis.iter().sum::<f64>() / nis.len() as f64)
    }

    /// Ranges with σ = 5 cm among 3 anchors and 2 robots, no biases. Told the true σ, the
    /// filter is consistent: the NEES lies in its band at about 95 % of the steps and the NIS
    /// averages 1. Told a σ three times too small, it is not.
    #[test]
    fn nees_and_nis_are_chi2_when_the_model_is_true_and_not_when_sigma_is_understated() {
        let anchors = [(0, [0.0, 0.0]), (1, [8.0, 0.0]), (2, [0.0, 8.0])];
        let trial = |told_sigma| Trial {
            anchors: &anchors,
            sigma: 0.05,
            told_sigma,
            bias_std: 0.0,
            bias_states: false,
            seed: 7,
        };
        let (inside, mean_nis) = monte_carlo(trial(0.05));
        assert!(inside >= 0.85, "consistent filter: {inside} of the steps in the band");
        assert!((mean_nis - 1.0).abs() < 0.1, "mean NIS {mean_nis}");
        let (inside, mean_nis) = monte_carlo(trial(0.05 / 3.0));
        assert!(inside < 0.2 && mean_nis > 3.0, "understated σ: {inside} of the steps in the band, NIS {mean_nis}");
    }

    /// Each node's o off by a constant drawn from the filter's prior (σ_β = 4 cm of range per
    /// node, anchors included; 3 cm of white noise; 4 anchors): with the biases in its state
    /// the filter is consistent; without them, told only the white σ, it is not (the error
    /// the biases leave is not white, and the NEES shows it).
    #[test]
    fn node_biases_in_the_state_keep_the_filter_consistent() {
        let anchors = [(0, [0.0, 0.0]), (1, [8.0, 0.0]), (2, [0.0, 8.0]), (3, [8.0, 8.0])];
        let trial = |bias_states| Trial {
            anchors: &anchors,
            sigma: 0.03,
            told_sigma: 0.03,
            bias_std: 0.04,
            bias_states,
            seed: 11,
        };
        let (with, _) = monte_carlo(trial(true));
        assert!(with >= 0.85, "with bias states: {with} of the steps in the band");
        let (without, _) = monte_carlo(trial(false));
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
