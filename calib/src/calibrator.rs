//! On-node calibration (eq. 10): one node, its offset o and the shared model ζ; for each
//! received frame, the calibrated timestamp t̂ − (μ_b + o) and its variance
//! σ²_b + exp(μ_g + σ²_g/2). Everything that does not depend on the frame is precomputed:
//! per GP, α = L⁻ᵀ m and B = L⁻ᵀ (S Sᵀ − I) L⁻¹, so that μ = kᵀα + μ0 and
//! σ² = σ²_k + kᵀ B k. A call allocates nothing; the calibrator is immutable and `Sync`.

use crate::dw1000::{COUNTER_MODULUS, TICK_S};
use crate::gp::GpError;
use crate::gp::linalg::{matmul, solve_upper_triangular_in_place};
use crate::gp::svgp::{Svgp, lower};
use crate::model::{ModelError, TrainedModel, ZetaPrediction};
use faer::{Accum, Mat, Par};

/// Largest inducing set and feature count a calibrator takes (its stack buffers).
pub const MAX_INDUCING: usize = 512;
/// Most features a model may take for on-node use (the stack buffers' size).
pub const MAX_FEATURES: usize = 64;

struct Precomputed {
    m: usize,
    dim: usize,
    /// Inducing inputs, row-major M × D, pre-divided by the lengthscales.
    z: Vec<f64>,
    variance: f64,
    alpha: Vec<f64>,
    /// Upper triangle of B, rows packed (row i holds columns i..M), off-diagonal doubled:
    /// kᵀBk = Σ_i k_i Σ_{j ≥ i} B'_ij k_j.
    b: Vec<f64>,
    /// Start of each packed row in `b`.
    row_start: Vec<usize>,
    mean0: f64,
}

/// Dot product with eight independent accumulators (the sum's dependency chain, not the
/// multiplies, is what limits a scalar loop).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let tail: f64 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    (acc[0] + acc[4]) + (acc[1] + acc[5]) + (acc[2] + acc[6]) + (acc[3] + acc[7]) + tail
}

impl Precomputed {
    fn new(gp: &Svgp) -> Result<Self, GpError> {
        let (m, dim) = (gp.inducing(), gp.dim());
        let (l, _) = gp.cholesky()?;
        // α = L⁻ᵀ m.
        let mut alpha = Mat::from_fn(m, 1, |i, _| gp.m[i]);
        solve_upper_triangular_in_place(l.as_ref().transpose(), alpha.as_mut(), Par::Seq);
        // B = L⁻ᵀ (S Sᵀ − I) L⁻¹ = L⁻ᵀ C L⁻¹ with C symmetric: solve twice.
        let s = lower(gp.s.as_ref());
        let mut c = Mat::<f64>::zeros(m, m);
        matmul(c.as_mut(), Accum::Replace, s.as_ref(), s.as_ref().transpose(), 1.0, Par::Seq);
        for i in 0..m {
            c[(i, i)] -= 1.0;
        }
        solve_upper_triangular_in_place(l.as_ref().transpose(), c.as_mut(), Par::Seq);
        let mut bt = c.transpose().to_owned();
        solve_upper_triangular_in_place(l.as_ref().transpose(), bt.as_mut(), Par::Seq);
        let mut b = Vec::with_capacity(m * (m + 1) / 2);
        let mut row_start = Vec::with_capacity(m);
        for i in 0..m {
            row_start.push(b.len());
            for j in i..m {
                let sym = 0.5 * (bt[(i, j)] + bt[(j, i)]);
                b.push(if i == j { sym } else { 2.0 * sym });
            }
        }
        let mut z = Vec::with_capacity(m * dim);
        for i in 0..m {
            for d in 0..dim {
                z.push(gp.z[(i, d)] / gp.kernel.lengthscales[d]);
            }
        }
        Ok(Precomputed {
            m,
            dim,
            z,
            variance: gp.kernel.variance,
            alpha: (0..m).map(|i| alpha[(i, 0)]).collect(),
            b,
            row_start,
            mean0: gp.mean0,
        })
    }

    /// (mean, variance) at standardised, lengthscale-scaled input `x`, using `k` as scratch.
    #[inline]
    fn moments(&self, x: &[f64], k: &mut [f64]) -> (f64, f64) {
        let k = &mut k[..self.m];
        for (i, ki) in k.iter_mut().enumerate() {
            let zi = &self.z[i * self.dim..(i + 1) * self.dim];
            let d2: f64 = zi.iter().zip(x).map(|(a, b)| (a - b) * (a - b)).sum();
            *ki = self.variance * (-0.5 * d2).exp();
        }
        let mean = dot(k, &self.alpha) + self.mean0;
        let mut quad = 0.0;
        for i in 0..self.m {
            let row = &self.b[self.row_start[i]..self.row_start[i] + (self.m - i)];
            quad += k[i] * dot(row, &k[i..]);
        }
        (mean, self.variance + quad)
    }
}

/// A calibrated reception.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Calibrated {
    /// The corrected RX timestamp, device ticks (fractional, modulo 2^40).
    pub timestamp_ticks: f64,
    /// μ_b + o, s: what was subtracted.
    pub correction_s: f64,
    /// Variance of the corrected timestamp, s².
    pub variance_s2: f64,
}

/// One node's calibrator (eq. 10): precomputed from a model and the node's o, no allocation
/// per call.
///
/// ```
/// use calib::calibrator::OnNodeCalibrator;
/// use calib::model::TrainedModel;
/// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../results/warm-start/model.json");
/// let model = TrainedModel::load(std::path::Path::new(path)).unwrap();
/// let node = OnNodeCalibrator::new(&model, 1.5e-9).unwrap();
/// let features = [-80.0, 35.0, -80.0, 35.0, -81.0, 34.0, -82.0, 33.0];
/// let c = node.calibrate(1_000_000, &features).unwrap();
/// // t̂ − (μ_b + o), in ticks of 1/(128 × 499.2 MHz).
/// let tick_s = 1.0 / (128.0 * 499.2e6);
/// assert!((c.timestamp_ticks - (1_000_000.0 - c.correction_s / tick_s)).abs() < 1e-6);
/// assert_eq!(c.correction_s, node.zeta(&features).unwrap().mean_s + 1.5e-9);
/// ```
pub struct OnNodeCalibrator {
    mean: Vec<f64>,
    inv_std: Vec<f64>,
    /// 1/ℓ per feature for b and g.
    inv_ls_b: Vec<f64>,
    inv_ls_g: Vec<f64>,
    b: Precomputed,
    g: Precomputed,
    unit_s: f64,
    offset_s: f64,
}

impl OnNodeCalibrator {
    /// A calibrator for a node with offset `offset_s` (from training, or from a cold start).
    pub fn new(model: &TrainedModel, offset_s: f64) -> Result<Self, ModelError> {
        let dim = model.dim();
        let (mb, mg) = (model.gp.b.inducing(), model.gp.g.inducing());
        if dim > MAX_FEATURES || mb > MAX_INDUCING || mg > MAX_INDUCING {
            return Err(ModelError::Inconsistent(format!(
                "on-node calibration takes at most {MAX_FEATURES} features and {MAX_INDUCING} inducing points (model: {dim}, {mb}, {mg})"
            )));
        }
        Ok(OnNodeCalibrator {
            mean: model.standardizer.mean.clone(),
            inv_std: model.standardizer.std.iter().map(|s| 1.0 / s).collect(),
            inv_ls_b: model.gp.b.kernel.lengthscales.iter().map(|l| 1.0 / l).collect(),
            inv_ls_g: model.gp.g.kernel.lengthscales.iter().map(|l| 1.0 / l).collect(),
            b: Precomputed::new(&model.gp.b)?,
            g: Precomputed::new(&model.gp.g)?,
            unit_s: model.unit_s,
            offset_s,
        })
    }

    /// Features it expects.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// ζ's moments for one frame's raw features (eq. 10).
    pub fn zeta(&self, features: &[f64]) -> Result<ZetaPrediction, GpError> {
        let d = self.dim();
        if features.len() != d {
            return Err(GpError::Dimension { expected: d, got: features.len() });
        }
        let (mut xb, mut xg) = ([0.0; MAX_FEATURES], [0.0; MAX_FEATURES]);
        for k in 0..d {
            let s = (features[k] - self.mean[k]) * self.inv_std[k];
            xb[k] = s * self.inv_ls_b[k];
            xg[k] = s * self.inv_ls_g[k];
        }
        let mut scratch = [0.0; MAX_INDUCING];
        let (mb, vb) = self.b.moments(&xb[..d], &mut scratch);
        let (mg, vg) = self.g.moments(&xg[..d], &mut scratch);
        let u = self.unit_s;
        let vb = vb.max(0.0);
        Ok(ZetaPrediction { mean_s: mb * u, var_s2: (vb + (mg + 0.5 * vg).exp()) * u * u, bias_var_s2: vb * u * u })
    }

    /// Calibrate one RX timestamp (40-bit device ticks): t̂ − (μ_b + o) and its variance.
    pub fn calibrate(&self, rx_timestamp_ticks: u64, features: &[f64]) -> Result<Calibrated, GpError> {
        let z = self.zeta(features)?;
        let correction_s = z.mean_s + self.offset_s;
        let t = (rx_timestamp_ticks % COUNTER_MODULUS) as f64 - correction_s / TICK_S;
        let modulus = COUNTER_MODULUS as f64;
        Ok(Calibrated { timestamp_ticks: t.rem_euclid(modulus), correction_s, variance_s2: z.var_s2 })
    }
}

#[cfg(all(test, feature = "train"))]
pub(crate) mod tests {
    use super::*;
    use crate::model::{AdamConfig, ModelConfig, ToaSet, train_toa};

    pub(crate) fn small_model() -> TrainedModel {
        let features: Vec<Vec<f64>> = (0..300).map(|k| vec![-95.0 + 0.1 * k as f64, 20.0 + 0.05 * k as f64]).collect();
        let error_s =
            features.iter().map(|x| (0.2 * (x[0] / 5.0).sin() + 0.01 * ((x[1] * 37.0).sin())) * 1e-9).collect();
        let node = (0..300).map(|k| k % 3).collect();
        let cfg = ModelConfig {
            inducing_b: 12,
            inducing_g: 6,
            adam: AdamConfig { max_iterations: 150, ..AdamConfig::default() },
            ..ModelConfig::default()
        };
        train_toa(&cfg, &ToaSet { features, error_s, node, nodes: 3 }, |_| {}).unwrap()
    }

    #[test]
    fn on_node_calibration_equals_the_batch_predictive() {
        let model = small_model();
        let cal = OnNodeCalibrator::new(&model, model.node_offsets_s[1]).unwrap();
        let rows: Vec<Vec<f64>> = (0..20).map(|k| vec![-90.0 + 1.3 * k as f64, 22.0 + 0.4 * k as f64]).collect();
        let batch = model.predict(&rows).unwrap();
        for (x, p) in rows.iter().zip(&batch) {
            let z = cal.zeta(x).unwrap();
            assert!((z.mean_s - p.mean_s).abs() < 1e-9 * p.mean_s.abs().max(1e-12), "{} vs {}", z.mean_s, p.mean_s);
            assert!((z.var_s2 - p.var_s2).abs() < 1e-9 * p.var_s2, "{} vs {}", z.var_s2, p.var_s2);
        }
        // The correction is subtracted from the timestamp, in ticks, wrapping at 2^40.
        let c = cal.calibrate(5, &rows[0]).unwrap();
        let expect = (5.0 - (batch[0].mean_s + model.node_offsets_s[1]) / TICK_S).rem_euclid(COUNTER_MODULUS as f64);
        assert!((c.timestamp_ticks - expect).abs() < 1e-3);
        assert!(cal.zeta(&[1.0]).is_err());
    }

    #[test]
    fn calibrator_is_shareable_across_threads() {
        fn assert_sync<T: Sync + Send>() {}
        assert_sync::<OnNodeCalibrator>();
    }
}
