//! The paper's baseline, Shalaby, Cossette, Forbes, Le Ny (ICRA 2023), adapted to SM-NR (the
//! two ToAs of a pair play fpp1 and fpp2), docs/physics.md §5:
//! 1. one combined delay per node by robust least squares (Cauchy loss, f_scale 0.1 m) of
//!    the range bias ≈ (d_i + d_j)/2, from zeros;
//! 2. a smoothing spline of the remaining bias against x = ½(f(fpp1) + f(fpp2)),
//!    f(P) = 10^((P + 82)/10), keeping x < 2; samples more than 0.3 m from a first fit are
//!    dropped and the spline refitted;
//! 3. σ(x): samples sorted by x, a rolling std over 25, smoothed by a spline.

use super::{Calibration, Corrected, FitError, Method, PairMeasurement, Skip};
use crate::spline::Spline;

const F_SCALE_M: f64 = 0.1;
const OUTLIER_M: f64 = 0.3;
const ROLLING: usize = 25;
const X_MAX: f64 = 2.0;

/// The lifted first-path power f(P) = 10^((P + 82)/10) (docs/physics.md §5).
pub fn lifted(fpp_dbm: f64) -> f64 {
    10f64.powf((fpp_dbm + 82.0) / 10.0)
}

fn x_of(m: &PairMeasurement) -> f64 {
    0.5 * (lifted(m.fp_power_a_dbm) + lifted(m.fp_power_c_dbm))
}

#[derive(Clone, Debug)]
/// The shalaby2023 baseline: per-node delays and a bias spline in lifted power.
pub struct Shalaby2023 {
    /// Combined delay per node, m of range.
    pub delays_m: Vec<f64>,
    /// Range bias against the pair's mean lifted power x, m.
    pub bias: Spline,
    /// σ of the corrected range against x, m (when enough data).
    pub sigma: Option<Spline>,
}

/// Per-node delays d minimising Σ ρ((b_k − (d_i + d_j)/2)/f) with Cauchy ρ, by iteratively
/// reweighted least squares from d = 0.
pub fn robust_delays(nodes: usize, pairs: &[(usize, usize, f64)]) -> Vec<f64> {
    let mut d = vec![0.0; nodes];
    for _ in 0..50 {
        let mut ata = vec![vec![0.0; nodes]; nodes];
        let mut atb = vec![0.0; nodes];
        for &(i, j, b) in pairs {
            let r = b - 0.5 * (d[i] + d[j]);
            let w = 1.0 / (1.0 + (r / F_SCALE_M).powi(2));
            for (p, q) in [(i, i), (i, j), (j, i), (j, j)] {
                ata[p][q] += w * 0.25;
            }
            atb[i] += w * 0.5 * b;
            atb[j] += w * 0.5 * b;
        }
        // Tiny ridge: a node in no pair keeps d = 0.
        for (k, row) in ata.iter_mut().enumerate() {
            row[k] += 1e-12;
        }
        let next = solve_dense(ata, atb);
        let change = next.iter().zip(&d).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        d = next;
        if change < 1e-12 {
            break;
        }
    }
    d
}

/// Gaussian elimination with partial pivoting (small systems).
fn solve_dense(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for c in 0..n {
        let p = (c..n).max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs())).unwrap_or(c);
        a.swap(c, p);
        b.swap(c, p);
        let piv = a[c][c];
        if piv.abs() < 1e-300 {
            continue;
        }
        for r in c + 1..n {
            let f = a[r][c] / piv;
            for k in c..n {
                a[r][k] -= f * a[c][k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|k| a[r][k] * x[k]).sum();
        x[r] = if a[r][r].abs() < 1e-300 { 0.0 } else { (b[r] - s) / a[r][r] };
    }
    x
}

impl Shalaby2023 {
    /// Fit delays and the bias spline on `train` (positions known) of `nodes` nodes. On one
    /// link (a tag and an anchor, as in single-link logs) per-node delays cannot be told from
    /// the spline's constant, so the delays are zero and the spline takes it all.
    ///
    /// Returns an error if the pairs name a node beyond `nodes`, span more than one link but
    /// fewer than three nodes, or a spline cannot be fitted.
    pub fn fit(nodes: usize, train: &[PairMeasurement]) -> Result<Shalaby2023, FitError> {
        let err = |message: String| FitError::Data { method: Method::Shalaby2023, message };
        if let Some(m) = train.iter().find(|m| m.i >= nodes || m.j >= nodes) {
            return Err(err(format!("pair ({}, {}) names a node beyond {nodes}", m.i, m.j)));
        }
        let usable: Vec<&PairMeasurement> =
            train.iter().filter(|m| (m.raw_range_m - m.true_range_m).is_finite()).collect();
        if usable.iter().all(|m| (m.i, m.j) == (usable[0].i, usable[0].j)) {
            return Self::fit_curves(vec![0.0; nodes], &usable);
        }
        if nodes < 3 {
            return Err(err(format!("needs at least 3 nodes, got {nodes}")));
        }
        let pairs: Vec<(usize, usize, f64)> =
            usable.iter().map(|m| (m.i, m.j, m.raw_range_m - m.true_range_m)).collect();
        let delays_m = robust_delays(nodes, &pairs);
        Self::fit_curves(delays_m, &usable)
    }

    /// Steps 2 and 3 after the delays.
    fn fit_curves(delays_m: Vec<f64>, usable: &[&PairMeasurement]) -> Result<Shalaby2023, FitError> {
        let err = |message: String| FitError::Data { method: Method::Shalaby2023, message };
        // Step 2: bias left after the delays against the lifted power.
        let mut pts: Vec<(f64, f64)> = usable
            .iter()
            .map(|m| (x_of(m), m.raw_range_m - m.true_range_m - 0.5 * (delays_m[m.i] + delays_m[m.j])))
            .filter(|(x, y)| x.is_finite() && y.is_finite() && *x < X_MAX)
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let fit = |p: &[(f64, f64)]| {
            let (xs, ys): (Vec<f64>, Vec<f64>) = p.iter().copied().unzip();
            Spline::fit(&xs, &ys, 15).map_err(|e| err(e.to_string()))
        };
        let first = fit(&pts)?;
        let kept: Vec<(f64, f64)> =
            pts.iter().copied().filter(|(x, y)| (y - first.eval(*x)).abs() <= OUTLIER_M).collect();
        let bias = fit(&kept)?;
        // Step 3: rolling std of the residuals, smoothed.
        let resid: Vec<(f64, f64)> = kept.iter().map(|(x, y)| (*x, y - bias.eval(*x))).collect();
        let sigma = if resid.len() >= ROLLING + 4 {
            let rolled: Vec<(f64, f64)> = resid
                .windows(ROLLING)
                .map(|w| {
                    let n = w.len() as f64;
                    let mx = w.iter().map(|p| p.0).sum::<f64>() / n;
                    let m = w.iter().map(|p| p.1).sum::<f64>() / n;
                    (mx, (w.iter().map(|p| (p.1 - m).powi(2)).sum::<f64>() / n).sqrt())
                })
                .collect();
            fit(&rolled).ok()
        } else {
            None
        };
        Ok(Shalaby2023 { delays_m, bias, sigma })
    }

    /// Keep the warm-start bias and σ splines, take new nodes' delays from elsewhere (the
    /// cold-start estimate), as in the paper's cold-start comparison.
    pub fn with_delays(&self, delays_m: Vec<f64>) -> Shalaby2023 {
        Shalaby2023 { delays_m, bias: self.bias.clone(), sigma: self.sigma.clone() }
    }
}

impl Calibration for Shalaby2023 {
    fn method(&self) -> Method {
        Method::Shalaby2023
    }
    fn correct(&self, m: &PairMeasurement) -> Result<Corrected, Skip> {
        let di = self.delays_m.get(m.i).ok_or(Skip::UnknownNode(m.i))?;
        let dj = self.delays_m.get(m.j).ok_or(Skip::UnknownNode(m.j))?;
        let x = x_of(m).min(X_MAX);
        let variance_m2 = self.sigma.as_ref().map(|s| s.eval(x).max(1e-4).powi(2));
        Ok(Corrected { range_m: m.raw_range_m - 0.5 * (di + dj) - self.bias.eval(x), variance_m2 })
    }
    fn parameters(&self) -> usize {
        self.delays_m.len() + 2 * 18
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Injected per-node delays and a known bias curve in x: both come back.
    #[test]
    fn recovers_injected_delays_and_bias_curve() {
        let nodes = 6;
        let delays = [0.30, -0.10, 0.55, 0.05, -0.25, 0.40];
        let curve = |x: f64| -0.08 + 0.12 * x - 0.03 * x * x;
        let mut train = Vec::new();
        for k in 0..3000 {
            let i = k % nodes;
            let j = (k / nodes + i + 1) % nodes;
            if i == j {
                continue;
            }
            // fpp from −92 to −80 dBm: x from 0.06 to 1.6.
            let fpp = -92.0 + 12.0 * ((k * 37 % 1000) as f64 / 1000.0);
            let m = PairMeasurement {
                i,
                j,
                raw_range_m: 10.0
                    + 0.5 * (delays[i] + delays[j])
                    + curve(lifted(fpp))
                    + 0.01 * ((k * 7919 % 200) as f64 / 100.0 - 1.0),
                features_a: vec![],
                features_c: vec![],
                fp_power_a_dbm: fpp,
                fp_power_c_dbm: fpp,
                rx_level_a_dbm: fpp,
                rx_level_c_dbm: fpp,
                true_range_m: 10.0,
            };
            train.push(m);
        }
        let fit = Shalaby2023::fit(nodes, &train).unwrap();
        // Delays are identified up to what the bias curve absorbs: a common constant. Compare
        // the differences, and the total correction.
        for i in 1..nodes {
            let got = fit.delays_m[i] - fit.delays_m[0];
            assert!((got - (delays[i] - delays[0])).abs() < 0.01, "node {i}: {got}");
        }
        for fpp in [-91.0, -88.0, -85.0, -81.0] {
            let x = lifted(fpp);
            let total = 0.5 * (fit.delays_m[1] + fit.delays_m[2]) + fit.bias.eval(x);
            let want = 0.5 * (delays[1] + delays[2]) + curve(x);
            assert!((total - want).abs() < 0.01, "fpp {fpp}: {total} vs {want}");
        }
        assert!(fit.sigma.is_some());
    }

    #[test]
    fn cauchy_loss_ignores_outliers() {
        // Four nodes, all pairs, biases from d = [0.2, 0.4, 0.0, 0.1], one pair corrupted by 5 m.
        let d = [0.2, 0.4, 0.0, 0.1];
        let mut pairs = Vec::new();
        for i in 0..4 {
            for j in i + 1..4 {
                for _ in 0..10 {
                    pairs.push((i, j, 0.5 * (d[i] + d[j])));
                }
            }
        }
        pairs.push((0, 1, 5.0));
        let est = robust_delays(4, &pairs);
        for k in 0..4 {
            assert!((est[k] - d[k]).abs() < 0.01, "{est:?}");
        }
    }
}
