//! The UWB pulse as it appears in the CIR accumulator, sampled at the 1.0016 ns tap.
//!
//! A raised-cosine-squared shape `cos²(π t / 2W)` for |t| < W with W = 2 ns: 2 ns full width
//! at half maximum and a −10 dB bandwidth near 500 MHz, with a finite leading edge (a
//! Gaussian's endless tail would make the leading-edge lead grow without bound with SNR).
//! Scaled so a tap-sampled pulse has unit energy: Σ_k p(k − x)² ≈ 1 for any sub-tap offset.

use num_complex::Complex64;

/// Accumulator tap spacing: exactly 64 timestamp ticks, 1/(998.4 MHz) ≈ 1.0016 ns.
pub const TAP_S: f64 = 64.0 / crate::clock::TICK_HZ;

#[derive(Clone, Debug)]
/// The received pulse shape, sampled on the tap grid.
pub struct Pulse {
    /// Half width W in taps.
    half_width_taps: f64,
    /// Amplitude scale for unit sampled energy.
    scale: f64,
    /// p at `TABLE_STEPS` points per tap over [−W, W], for fast evaluation.
    table: Vec<f64>,
    /// cos and sin of πt/W at `TABLE_STEPS` points per tap over [−W, −W + 1], the start of a
    /// ray's taps in `add_ray`.
    phase_table: Vec<(f64, f64)>,
    /// cos and sin of π/W: one tap of rotation.
    step: (f64, f64),
}

const TABLE_STEPS: f64 = 256.0;

impl Pulse {
    /// A pulse of half width `half_width_s`.
    pub fn new(half_width_s: f64) -> Self {
        let w = half_width_s / TAP_S;
        // ∫ cos⁴(πt/2W) dt over [−W, W] = 3W/4 (in taps): the energy per unit tap spacing.
        let scale = (4.0 / (3.0 * w)).sqrt();
        let n = (2.0 * w * TABLE_STEPS).ceil() as usize + 2;
        let table = (0..n)
            .map(|i| {
                let t = i as f64 / TABLE_STEPS - w;
                Self::shape(t, w) * scale
            })
            .collect();
        let phase_table = (0..=TABLE_STEPS as usize)
            .map(|i| {
                let t = i as f64 / TABLE_STEPS - w;
                let (s, c) = (std::f64::consts::PI * t / w).sin_cos();
                (c, s)
            })
            .collect();
        let (s, c) = (std::f64::consts::PI / w).sin_cos();
        Pulse { half_width_taps: w, scale, table, phase_table, step: (c, s) }
    }

    /// Add a ray of complex amplitude `a` centred at fractional tap `centre` to `taps[..end]`.
    /// p = scale · ½(1 + cos(πt/W)) on |t| < W: the cosine steps from tap to tap by a fixed
    /// rotation, so a ray costs one table lookup and a few multiplies per tap.
    #[inline]
    pub fn add_ray(&self, taps: &mut [Complex64], centre: f64, a: Complex64, end: usize) {
        let w = self.half_width_taps;
        let start = centre - w;
        // First tap strictly inside the support (the pulse is 0 at its edges).
        let lo = if start < 0.0 { 0 } else { start as usize + 1 };
        let last = centre + w;
        if last < 0.0 || lo >= end {
            return;
        }
        let hi = (last as usize).min(end - 1);
        if lo > hi {
            return;
        }
        let t0 = lo as f64 - centre; // in (−W, −W + 1] unless clipped at tap 0
        let x = (t0 + w) * TABLE_STEPS;
        let (mut c, mut s) = if (0.0..TABLE_STEPS).contains(&x) {
            let i = x as usize;
            let f = x - i as f64;
            let (c0, s0) = self.phase_table[i];
            let (c1, s1) = self.phase_table[i + 1];
            (c0 + f * (c1 - c0), s0 + f * (s1 - s0))
        } else {
            let (s, c) = (std::f64::consts::PI * t0 / w).sin_cos();
            (c, s)
        };
        let (cs, ss) = self.step;
        let half_scale = 0.5 * self.scale;
        for tap in &mut taps[lo..=hi] {
            *tap += a * (half_scale * (1.0 + c));
            (c, s) = (c * cs - s * ss, s * cs + c * ss);
        }
    }

    fn shape(t: f64, w: f64) -> f64 {
        if t.abs() >= w { 0.0 } else { (std::f64::consts::FRAC_PI_2 * t / w).cos().powi(2) }
    }

    /// Half width in taps (the pulse is zero beyond ±this).
    pub fn half_width_taps(&self) -> f64 {
        self.half_width_taps
    }

    /// Peak value (at t = 0).
    pub fn peak(&self) -> f64 {
        self.scale
    }

    /// p(t), t in taps from the pulse centre (table lookup, linear interpolation).
    #[inline]
    pub fn at(&self, t_taps: f64) -> f64 {
        let x = (t_taps + self.half_width_taps) * TABLE_STEPS;
        if !(0.0..(self.table.len() - 1) as f64).contains(&x) {
            return 0.0;
        }
        let i = x as usize;
        let f = x - i as f64;
        self.table[i] + f * (self.table[i + 1] - self.table[i])
    }

    /// Exact p(t) (no table), for tests and reference computations.
    pub fn exact(&self, t_taps: f64) -> f64 {
        Self::shape(t_taps, self.half_width_taps) * self.scale
    }

    /// RMS bandwidth β of the pulse, Hz: β² = ∫|p'|² / (4π² ∫|p|²) = 1 / (12 W²).
    pub fn rms_bandwidth_hz(&self) -> f64 {
        1.0 / (12f64.sqrt() * self.half_width_taps * TAP_S)
    }

    /// Time (taps, ≤ 0) at which a single pulse of peak amplitude `ratio × threshold` first
    /// crosses the threshold: `cos²(πt/2W) = 1/ratio`.
    pub fn crossing_lead_taps(&self, ratio: f64) -> f64 {
        if ratio <= 1.0 {
            return 0.0;
        }
        -2.0 * self.half_width_taps / std::f64::consts::PI * (1.0 / ratio.sqrt()).acos()
    }
}

impl Default for Pulse {
    fn default() -> Self {
        Pulse::new(2.0e-9)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampled_energy_is_one_at_any_offset() {
        let p = Pulse::default();
        for k in 0..16 {
            let x = k as f64 / 16.0;
            let e: f64 = (-5..=5).map(|i| p.at(i as f64 - x).powi(2)).sum();
            assert!((e - 1.0).abs() < 0.01, "offset {x}: {e}");
        }
    }

    #[test]
    fn two_ns_wide_at_half_maximum() {
        let p = Pulse::default();
        let half = p.exact(1e-9 / TAP_S) / p.peak();
        assert!((half - 0.5).abs() < 1e-12);
        assert!((p.at(0.37) - p.exact(0.37)).abs() < 1e-5 * p.peak());
    }

    #[test]
    fn add_ray_matches_the_exact_pulse() {
        let p = Pulse::default();
        for centre in [0.3, 7.0, 7.999, 12.5, 29.2] {
            let mut taps = vec![Complex64::new(0.0, 0.0); 32];
            let a = Complex64::new(0.6, -0.8);
            p.add_ray(&mut taps, centre, a, 30);
            for (k, t) in taps.iter().enumerate() {
                let want = if k < 30 { a * p.exact(k as f64 - centre) } else { Complex64::new(0.0, 0.0) };
                // Linear interpolation of the cos/sin table at 1/256 tap: error ≤ (π/512W)²/8 ≈ 5e-6.
                assert!((t - want).norm() < 1e-5, "centre {centre} tap {k}: {t} vs {want}");
            }
        }
    }

    #[test]
    fn crossing_lead_inverts_the_shape() {
        let p = Pulse::default();
        let t = p.crossing_lead_taps(10.0);
        assert!((p.exact(t) / p.peak() - 0.1).abs() < 1e-12);
        assert!(t < 0.0);
    }
}
