//! On-node calibration (eq. 10): one node, its offset o and the shared model ζ; for each
//! received frame, the calibrated timestamp t̂ − (μ_b + o) and its variance
//! σ²_b + exp(μ_g + σ²_g/2). Everything that does not depend on the frame is precomputed:
//! per GP, α = L⁻ᵀ m and B = L⁻ᵀ (S Sᵀ − I) L⁻¹, so that μ = kᵀα + μ0 and
//! σ² = σ²_k + kᵀ B k. A call allocates nothing; the calibrator is immutable and `Sync`.

use crate::dw1000::{COUNTER_MODULUS, TICK_S};
use crate::gp::GpError;
use crate::gp::exp::exp_fused;
use crate::gp::svgp::{Svgp, lower, predictive_factors};
use crate::model::{ModelError, TrainedModel, ZetaPrediction};

pub use crate::model::{MAX_FEATURES, MAX_INDUCING};

struct Precomputed {
    m: usize,
    dim: usize,
    /// Inducing inputs pre-divided by the lengthscales, feature-major (D × M₁₆, M rounded up
    /// to 16, zero past M): the distances of 16 or 32 inducing points then build up in
    /// registers over the features, from contiguous loads, stored once.
    z_t: Vec<f64>,
    /// ln σ², folded into the exponent: σ² e^a = e^(a + ln σ²).
    log_variance: f64,
    /// The kernel's σ² (the prior variance at any input).
    prior_variance: f64,
    alpha: Vec<f64>,
    /// Upper triangle of B in panels of four rows, off-diagonal doubled, so that
    /// kᵀBk = Σ_i k_i Σ_{j ≥ i} B'_ij k_j. Panel p holds rows 4p..4p+4 over columns
    /// 4p..M₄ (M rounded up to 4) in 4 × 4 blocks, each row-major (a row's four columns
    /// together), zero left of the diagonal and past M: one vector of a row's four columns
    /// times the vector k[j..j+4], with no broadcast of k_j.
    b: Vec<f64>,
    mean0: f64,
}

/// Dot product with eight independent accumulators (the sum's dependency chain, not the
/// multiplies, is what limits a scalar loop), each step a fused multiply-add.
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] = x[k].mul_add(y[k], acc[k]);
        }
    }
    let tail = ra.iter().zip(rb).fold(0.0, |s: f64, (x, y)| x.mul_add(*y, s));
    (acc[0] + acc[4]) + (acc[1] + acc[5]) + (acc[2] + acc[6]) + (acc[3] + acc[7]) + tail
}

impl Precomputed {
    fn new(gp: &Svgp) -> Result<Self, GpError> {
        let (m, dim) = (gp.inducing(), gp.dim());
        let (l, _) = gp.cholesky()?;
        let (alpha, bt) = predictive_factors(l.as_ref(), lower(gp.s.as_ref()).as_ref(), &gp.m);
        let m4 = m.next_multiple_of(4);
        let mut b = Vec::with_capacity(m4 * (m4 + 4) / 2);
        for p in 0..m4 / 4 {
            for block in (4 * p..m4).step_by(4) {
                for i in 4 * p..4 * p + 4 {
                    for j in block..block + 4 {
                        b.push(if i >= m || j >= m || j < i {
                            0.0
                        } else {
                            if i == j { bt[(i, j)] } else { 2.0 * bt[(i, j)] }
                        });
                    }
                }
            }
        }
        let m16 = m.next_multiple_of(16);
        let mut z_t = Vec::with_capacity(m16 * dim);
        for d in 0..dim {
            z_t.extend((0..m16).map(|i| if i < m { gp.z[(i, d)] / gp.kernel.lengthscales[d] } else { 0.0 }));
        }
        Ok(Precomputed {
            m,
            dim,
            z_t,
            log_variance: gp.kernel.variance.ln(),
            prior_variance: gp.kernel.variance,
            alpha,
            b,
            mean0: gp.mean0,
        })
    }

    /// k(Z, x) into `k`'s first M entries, and zeros on to M rounded up to 16 (what
    /// `variance` reads), at standardised, lengthscale-scaled `x`. Returns the first M.
    /// Each squared distance is summed over the features in order, in every vector width, so
    /// the bits do not depend on it.
    #[inline(always)]
    fn kernel_column<'k, S: pulp::Simd>(&self, simd: S, x: &[f64], k: &'k mut [f64]) -> &'k [f64] {
        let (m, m16) = (self.m, self.m.next_multiple_of(16));
        let x = &x[..self.dim];
        if S::F64_LANES == 4 {
            let (kv, _) = S::as_mut_simd_f64s(&mut k[..m16]);
            let mut start = 0;
            // Blocks of eight vectors (32 points), four for a last 16: the accumulators and
            // their temporaries fit in AVX2's sixteen registers.
            while start + 32 <= m16 {
                self.distances::<8, S>(simd, x, start, &mut kv[start / 4..start / 4 + 8]);
                start += 32;
            }
            if start < m16 {
                self.distances::<4, S>(simd, x, start, &mut kv[start / 4..start / 4 + 4]);
            }
        } else {
            k[..m16].fill(0.0);
            for (d, &xd) in x.iter().enumerate() {
                for (ki, zi) in k[..m16].iter_mut().zip(&self.z_t[d * m16..(d + 1) * m16]) {
                    let t = zi - xd;
                    *ki = t.mul_add(t, *ki);
                }
            }
        }
        k[m..m16].fill(0.0);
        let k = &mut k[..m];
        for ki in k.iter_mut() {
            *ki = exp_fused((-0.5f64).mul_add(*ki, self.log_variance));
        }
        k
    }

    /// The squared scaled distances to x of the 4U inducing points from `start`, into `out`:
    /// U vectors summed over the features in registers.
    #[inline(always)]
    fn distances<const U: usize, S: pulp::Simd>(&self, simd: S, x: &[f64], start: usize, out: &mut [S::f64s]) {
        let m16 = self.m.next_multiple_of(16);
        let mut a = [simd.splat_f64s(0.0); U];
        for (d, &xd) in x.iter().enumerate() {
            let xs = simd.splat_f64s(xd);
            let (zs, _) = S::as_simd_f64s(&self.z_t[d * m16 + start..d * m16 + start + 4 * U]);
            for (a, &z) in a.iter_mut().zip(zs) {
                let t = simd.sub_f64s(z, xs);
                *a = simd.mul_add_f64s(t, t, *a);
            }
        }
        out.copy_from_slice(&a);
    }

    /// The predictive mean μ = kᵀα + μ0 given k.
    #[inline(always)]
    fn mean(&self, k: &[f64]) -> f64 {
        dot(k, &self.alpha) + self.mean0
    }

    /// The predictive variance σ² = σ²_k + kᵀBk given k (zero past M, to M rounded up to 4).
    /// Each row's sum and the sum over rows run in the same order whatever the vector width
    /// (four chains over the columns mod 4, four over the rows mod 4, every step one fused
    /// multiply-add), so the bits do not depend on it.
    #[inline(always)]
    fn variance<S: pulp::Simd>(&self, simd: S, k: &[f64]) -> f64 {
        let m4 = self.m.next_multiple_of(4);
        // kᵀBk in four chains, rows ≡ r (mod 4), summed (0 + 2) + (1 + 3) at the end: one
        // chain through every row is M dependent adds (results/perf/README.md).
        let mut quad = [0.0; 4];
        let mut start = 0;
        for p in 0..m4 / 4 {
            let (c0, len) = (4 * p, m4 - 4 * p);
            let panel = &self.b[start..start + 4 * len];
            start += 4 * len;
            // acc[r][c]: row 4p + r's sum over the columns ≡ c (mod 4), four chains.
            let acc: [[f64; 4]; 4] = if S::F64_LANES == 4 {
                // One vector per row of a block: its four columns, against k's four.
                let (rows, _) = S::as_simd_f64s(panel);
                let (ks, _) = S::as_simd_f64s(&k[c0..m4]);
                let z = simd.splat_f64s(0.0);
                let mut a = [z; 4];
                for (rows, kv) in rows.chunks_exact(4).zip(ks) {
                    for r in 0..4 {
                        a[r] = simd.mul_add_f64s(rows[r], *kv, a[r]);
                    }
                }
                a.map(pulp::bytemuck::cast::<S::f64s, [f64; 4]>)
            } else {
                let mut a = [[0.0; 4]; 4];
                for (block, kv) in panel.chunks_exact(16).zip(k[c0..m4].chunks_exact(4)) {
                    for (r, a) in a.iter_mut().enumerate() {
                        for c in 0..4 {
                            a[c] = block[4 * r + c].mul_add(kv[c], a[c]);
                        }
                    }
                }
                a
            };
            for (r, a) in acc.iter().enumerate() {
                quad[r] = k[c0 + r].mul_add((a[0] + a[2]) + (a[1] + a[3]), quad[r]);
            }
        }
        self.prior_variance + ((quad[0] + quad[2]) + (quad[1] + quad[3]))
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
    /// The features the model reads per antenna.
    features: crate::features::FeatureSet,
    /// The widest SIMD this CPU runs (detected once): the loops are compiled for it. The
    /// arithmetic is the same in every width (fused multiply-adds, correctly rounded in every
    /// width), so are the bits.
    arch: pulp::Arch,
}

impl OnNodeCalibrator {
    /// A calibrator for a node with offset `offset_s` (from training, or from a cold start).
    ///
    /// Returns an error if `offset_s` is not finite, or the model has more features or
    /// inducing points than the calibrator's buffers hold.
    pub fn new(model: &TrainedModel, offset_s: f64) -> Result<Self, ModelError> {
        if !offset_s.is_finite() {
            return Err(ModelError::Inconsistent(format!(
                "offset_s = {offset_s}: the node's o must be a finite number"
            )));
        }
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
            features: model.feature_set(),
            arch: pulp::Arch::new(),
        })
    }

    /// Features it expects.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// The set its features are formed under ([`crate::features::frame_features`]).
    pub fn feature_set(&self) -> crate::features::FeatureSet {
        self.features
    }

    /// The standardised features scaled by `inv_ls` into `out`.
    ///
    /// Returns an error if `features` is not `dim()` long or holds a value that is not finite.
    #[inline]
    fn scaled(&self, features: &[f64], inv_ls: &[f64], out: &mut [f64; MAX_FEATURES]) -> Result<usize, GpError> {
        let d = self.dim();
        if features.len() != d {
            return Err(GpError::Dimension { expected: d, got: features.len() });
        }
        for k in 0..d {
            out[k] = (features[k] - self.mean[k]) * self.inv_std[k] * inv_ls[k];
        }
        // One check over the scaled row: a non-finite feature stays non-finite.
        if let Some(k) = out[..d].iter().position(|v| !v.is_finite()) {
            return Err(GpError::NonFinite { row: 0, feature: k, value: features[k] });
        }
        Ok(d)
    }

    /// ζ's moments for one frame's raw features (eq. 10).
    ///
    /// Returns an error if `features` is not `dim()` long or holds a value that is not finite.
    pub fn zeta(&self, features: &[f64]) -> Result<ZetaPrediction, GpError> {
        let (mut xb, mut xg) = ([0.0; MAX_FEATURES], [0.0; MAX_FEATURES]);
        let d = self.scaled(features, &self.inv_ls_b, &mut xb)?;
        self.scaled(features, &self.inv_ls_g, &mut xg)?;
        let [mb, vb, mg, vg] = self.arch.dispatch(Moments { cal: self, xb: &xb[..d], xg: Some(&xg[..d]) });
        let u = self.unit_s;
        let vb = vb.max(0.0);
        Ok(ZetaPrediction { mean_s: mb * u, var_s2: (vb + (mg + 0.5 * vg).exp()) * u * u, bias_var_s2: vb * u * u })
    }

    /// ζ's mean μ_b alone, s: the bias GP's mean, without either variance or the noise GP
    /// (about a fifth of `zeta`'s work). Equal to `zeta(features)?.mean_s` to the last bit.
    ///
    /// Returns an error if `features` is not `dim()` long or holds a value that is not finite.
    pub fn zeta_mean_s(&self, features: &[f64]) -> Result<f64, GpError> {
        let mut xb = [0.0; MAX_FEATURES];
        let d = self.scaled(features, &self.inv_ls_b, &mut xb)?;
        let [mean, ..] = self.arch.dispatch(Moments { cal: self, xb: &xb[..d], xg: None });
        Ok(mean * self.unit_s)
    }

    /// Calibrate one RX timestamp (40-bit device ticks): t̂ − (μ_b + o) and its variance.
    ///
    /// Returns an error if `features` is not `dim()` long or holds a value that is not finite.
    pub fn calibrate(&self, rx_timestamp_ticks: u64, features: &[f64]) -> Result<Calibrated, GpError> {
        let z = self.zeta(features)?;
        let correction_s = z.mean_s + self.offset_s;
        Ok(Calibrated {
            timestamp_ticks: corrected_ticks(rx_timestamp_ticks, correction_s),
            correction_s,
            variance_s2: z.var_s2,
        })
    }

    /// The calibrated timestamp alone, ticks (mean-only path, for nodes that do not use σ):
    /// `calibrate(..)?.timestamp_ticks` to the last bit, at a fraction of the cost.
    ///
    /// Returns an error if `features` is not `dim()` long or holds a value that is not finite.
    pub fn calibrate_mean(&self, rx_timestamp_ticks: u64, features: &[f64]) -> Result<f64, GpError> {
        let correction_s = self.zeta_mean_s(features)? + self.offset_s;
        Ok(corrected_ticks(rx_timestamp_ticks, correction_s))
    }
}

/// The GP moments of one frame, compiled for the SIMD width `pulp` dispatches to: [μ_b, σ²_b,
/// μ_g, σ²_g], or μ_b alone (the rest 0) without `xg`.
struct Moments<'a> {
    cal: &'a OnNodeCalibrator,
    xb: &'a [f64],
    xg: Option<&'a [f64]>,
}

impl Moments<'_> {
    /// The moments with stack scratch of `N` ≥ M entries: sized to the model, so that a small
    /// model does not clear the largest buffer on every call.
    #[inline(always)]
    fn run<const N: usize, S: pulp::Simd>(&self, simd: S) -> [f64; 4] {
        let mut k = [0.0; N];
        let (b, g) = (&self.cal.b, &self.cal.g);
        let mb = b.mean(b.kernel_column(simd, self.xb, &mut k));
        match self.xg {
            None => [mb, 0.0, 0.0, 0.0],
            Some(xg) => {
                let vb = b.variance(simd, &k);
                let mg = g.mean(g.kernel_column(simd, xg, &mut k));
                [mb, vb, mg, g.variance(simd, &k)]
            }
        }
    }
}

impl pulp::WithSimd for Moments<'_> {
    type Output = [f64; 4];

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> [f64; 4] {
        match self.cal.b.m.max(self.cal.g.m) {
            0..=64 => self.run::<64, S>(simd),
            65..=128 => self.run::<128, S>(simd),
            129..=256 => self.run::<256, S>(simd),
            _ => self.run::<MAX_INDUCING, S>(simd),
        }
    }
}

/// t̂ − correction in ticks, wrapped into [0, 2⁴⁰).
#[inline]
fn corrected_ticks(rx_timestamp_ticks: u64, correction_s: f64) -> f64 {
    let modulus = COUNTER_MODULUS as f64;
    let t = (rx_timestamp_ticks % COUNTER_MODULUS) as f64 - correction_s / TICK_S;
    // A correction is far below one wrap (17 s): one add or subtract is `rem_euclid`'s
    // result exactly (Sterbenz), without its `fmod` call, which cost a fifth of a call.
    if (0.0..modulus).contains(&t) {
        t
    } else if (-modulus..0.0).contains(&t) {
        t + modulus
    } else if (modulus..2.0 * modulus).contains(&t) {
        t - modulus
    } else {
        t.rem_euclid(modulus)
    }
}

#[cfg(all(test, feature = "train"))]
pub(crate) mod tests {
    use super::*;
    use crate::model::{AdamConfig, ModelConfig, ToaSet, train_toa};

    pub(crate) fn small_model() -> TrainedModel {
        model_of_size(12, 6, 2)
    }

    /// Features 0 and 1 as `small_model`'s, any more a slow sine of the row.
    fn row(k: usize, dim: usize) -> Vec<f64> {
        let k = k as f64;
        let mut x = vec![-95.0 + 0.1 * k, 20.0 + 0.05 * k];
        x.extend((2..dim).map(|d| 3.0 * (0.01 * d as f64 * k).sin()));
        x
    }

    fn model_of_size(inducing_b: usize, inducing_g: usize, dim: usize) -> TrainedModel {
        let features: Vec<Vec<f64>> = (0..300).map(|k| row(k, dim)).collect();
        let error_s =
            features.iter().map(|x| (0.2 * (x[0] / 5.0).sin() + 0.01 * ((x[1] * 37.0).sin())) * 1e-9).collect();
        let node = (0..300).map(|k| k % 3).collect();
        let cfg = ModelConfig {
            inducing_b,
            inducing_g,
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
        assert!(cal.calibrate_mean(5, &[1.0]).is_err());
    }

    #[test]
    fn the_wrap_equals_rem_euclid() {
        let m = COUNTER_MODULUS as f64;
        for &(ticks, corr_s) in &[
            (0u64, 1e-9),
            (0, -1e-9),
            (5, 3e-9),
            (COUNTER_MODULUS - 1, -2e-9),
            (COUNTER_MODULUS - 3, -5e-9),
            (123_456_789, 0.0),
            (7, 20.0),
            (7, -20.0),
        ] {
            let t = (ticks % COUNTER_MODULUS) as f64 - corr_s / TICK_S;
            assert_eq!(corrected_ticks(ticks, corr_s).to_bits(), t.rem_euclid(m).to_bits(), "{ticks} {corr_s}");
        }
    }

    #[test]
    fn the_mean_only_path_gives_the_full_paths_bits() {
        let model = small_model();
        let cal = OnNodeCalibrator::new(&model, model.node_offsets_s[2]).unwrap();
        for k in 0..50 {
            let x = [-96.0 + 0.7 * k as f64, 19.0 + 0.3 * k as f64];
            let stamp = 1_000_000_007 * k as u64;
            let full = cal.calibrate(stamp, &x).unwrap();
            assert_eq!(cal.calibrate_mean(stamp, &x).unwrap().to_bits(), full.timestamp_ticks.to_bits());
            assert_eq!(cal.zeta_mean_s(&x).unwrap().to_bits(), cal.zeta(&x).unwrap().mean_s.to_bits());
        }
    }

    /// The moments' bits do not depend on the vector width: what `pulp` dispatches to here
    /// (AVX2 on x86-64 with it, NEON on aarch64) against one lane at a time. The sizes cover
    /// the kernel column's blocks of 16 and 32 inducing points, alone and together.
    #[test]
    fn every_vector_width_gives_the_same_bits() {
        for (mb, mg) in [(12, 6), (40, 20)] {
            every_vector_width_gives_the_same_bits_at(&model_of_size(mb, mg, 5));
        }
    }

    fn every_vector_width_gives_the_same_bits_at(model: &TrainedModel) {
        let cal = OnNodeCalibrator::new(model, 0.0).unwrap();
        for k in 0..50 {
            let x = row(7 * k, model.dim());
            let (mut xb, mut xg) = ([0.0; MAX_FEATURES], [0.0; MAX_FEATURES]);
            let d = cal.scaled(&x, &cal.inv_ls_b, &mut xb).unwrap();
            cal.scaled(&x, &cal.inv_ls_g, &mut xg).unwrap();
            let moments = || Moments { cal: &cal, xb: &xb[..d], xg: Some(&xg[..d]) };
            let wide = cal.arch.dispatch(moments());
            let scalar = pulp::WithSimd::with_simd(moments(), pulp::Scalar::new());
            assert_eq!(wide.map(f64::to_bits), scalar.map(f64::to_bits), "{x:?}");
        }
    }

    #[test]
    fn calibrator_is_shareable_across_threads() {
        fn assert_sync<T: Sync + Send>() {}
        assert_sync::<OnNodeCalibrator>();
    }
}
