//! The UWB pulse as it appears in the CIR accumulator, sampled at the 1.0016 ns tap.
//!
//! Two shapes ([`PulseShape`]). The default is a raised-cosine-squared `cos²(π t / 2W)` for
//! |t| < W with W = 2 ns: 2 ns full width at half maximum and a −10 dB bandwidth near 500 MHz,
//! with a finite leading edge, so the detector's lead stops growing at high SNR. The Gaussian
//! `exp(−t² / 2σ²)` has an edge that keeps softening: its lead grows as σ √(2 ln SNR), which
//! gives the slope of range error against level real receivers show at high SNR
//! (results/twin/). Both are scaled so a tap-sampled pulse has unit energy:
//! Σ_k p(k − x)² ≈ 1 for any sub-tap offset.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

/// The received pulse's shape (scenario key `radio.pulse`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PulseShape {
    /// cos²(π t / 2W) on |t| < W.
    CosSquared {
        /// W, s.
        half_width_s: f64,
    },
    /// exp(−t² / 2σ²), cut at ±4.5 σ (−88 dB); with `fall_sigma_s`, a two-sided Gaussian:
    /// σ before the peak (the leading edge the detector reads) and `fall_sigma_s` after it.
    Gaussian {
        /// σ, s (of the rising edge, when `fall_sigma_s` is given).
        sigma_s: f64,
        /// σ of the falling edge, s (absent: `sigma_s`, a symmetric pulse).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        fall_sigma_s: Option<f64>,
    },
}

impl Default for PulseShape {
    fn default() -> Self {
        PulseShape::CosSquared { half_width_s: 2e-9 }
    }
}

impl PulseShape {
    /// Whether the width is usable: 0.1–20 ns.
    pub fn is_valid(&self) -> bool {
        let ok = |w: f64| (0.1e-9..=20e-9).contains(&w);
        match *self {
            PulseShape::CosSquared { half_width_s } => ok(half_width_s),
            PulseShape::Gaussian { sigma_s, fall_sigma_s } => ok(sigma_s) && fall_sigma_s.is_none_or(ok),
        }
    }
}

/// Where a Gaussian pulse is cut, in σ.
const GAUSSIAN_CUT: f64 = 4.5;

/// Accumulator tap spacing: exactly 64 timestamp ticks, 1/(998.4 MHz) ≈ 1.0016 ns.
pub const TAP_S: f64 = 64.0 / crate::clock::TICK_HZ;

#[derive(Clone, Debug)]
/// The received pulse shape, sampled on the tap grid.
pub struct Pulse {
    /// The shape.
    shape: PulseShape,
    /// Half width of the support in taps (W, or the Gaussian's cut).
    half_width_taps: f64,
    /// The Gaussian's σ in taps before the peak (0 for cos²).
    sigma_taps: f64,
    /// Its σ in taps after the peak (`sigma_taps` for a symmetric pulse; 0 for cos²).
    fall_sigma_taps: f64,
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
    /// A cos² pulse of half width `half_width_s`.
    pub fn new(half_width_s: f64) -> Self {
        Pulse::of(PulseShape::CosSquared { half_width_s })
    }

    /// A pulse of the given shape.
    pub fn of(shape: PulseShape) -> Self {
        match shape {
            PulseShape::CosSquared { half_width_s } => Self::cos_squared(half_width_s),
            PulseShape::Gaussian { sigma_s, fall_sigma_s } => {
                let sigma = sigma_s / TAP_S;
                let fall = fall_sigma_s.unwrap_or(sigma_s) / TAP_S;
                // The support is symmetric; the narrower side is cut further out than 4.5 σ.
                let w = GAUSSIAN_CUT * sigma.max(fall);
                // ∫ p² dt = (σ_rise + σ_fall) √π / 2 (in taps): σ √π when symmetric.
                let scale = (2.0 / ((sigma + fall) * std::f64::consts::PI.sqrt())).sqrt();
                let n = (2.0 * w * TABLE_STEPS).ceil() as usize + 2;
                let table = (0..n)
                    .map(|i| {
                        let t = i as f64 / TABLE_STEPS - w;
                        Self::gaussian(t, sigma, fall) * scale
                    })
                    .collect();
                Pulse {
                    shape,
                    half_width_taps: w,
                    sigma_taps: sigma,
                    fall_sigma_taps: fall,
                    scale,
                    table,
                    phase_table: Vec::new(),
                    step: (1.0, 0.0),
                }
            }
        }
    }

    fn cos_squared(half_width_s: f64) -> Self {
        let w = half_width_s / TAP_S;
        // ∫ cos⁴(πt/2W) dt over [−W, W] = 3W/4 (in taps): the energy per unit tap spacing.
        let scale = (4.0 / (3.0 * w)).sqrt();
        let n = (2.0 * w * TABLE_STEPS).ceil() as usize + 2;
        let table = (0..n)
            .map(|i| {
                let t = i as f64 / TABLE_STEPS - w;
                Self::cos2(t, w) * scale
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
        Pulse {
            shape: PulseShape::CosSquared { half_width_s },
            half_width_taps: w,
            sigma_taps: 0.0,
            fall_sigma_taps: 0.0,
            scale,
            table,
            phase_table,
            step: (c, s),
        }
    }

    /// The shape.
    pub fn shape(&self) -> PulseShape {
        self.shape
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
        if let PulseShape::Gaussian { .. } = self.shape {
            for (k, tap) in taps[lo..=hi].iter_mut().enumerate() {
                *tap += a * self.at((lo + k) as f64 - centre);
            }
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

    /// exp(−t²/2σ²) with σ = `rise` before the peak and `fall` after it.
    fn gaussian(t: f64, rise: f64, fall: f64) -> f64 {
        let s = if t < 0.0 { rise } else { fall };
        (-0.5 * (t / s).powi(2)).exp()
    }

    fn cos2(t: f64, w: f64) -> f64 {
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
        match self.shape {
            PulseShape::CosSquared { .. } => Self::cos2(t_taps, self.half_width_taps) * self.scale,
            PulseShape::Gaussian { .. } => {
                if t_taps.abs() > self.half_width_taps {
                    0.0
                } else {
                    Self::gaussian(t_taps, self.sigma_taps, self.fall_sigma_taps) * self.scale
                }
            }
        }
    }

    /// RMS bandwidth β of the pulse, Hz: β² = ∫|p'|² / (4π² ∫|p|²): 1 / (12 W²) for cos²,
    /// 1 / (8π² σ_rise σ_fall) for the Gaussian (each half contributes √π/(4σ) to ∫|p'|² and
    /// σ√π/2 to ∫|p|²).
    pub fn rms_bandwidth_hz(&self) -> f64 {
        match self.shape {
            PulseShape::CosSquared { .. } => 1.0 / (12f64.sqrt() * self.half_width_taps * TAP_S),
            PulseShape::Gaussian { .. } => {
                1.0 / (2.0
                    * 2f64.sqrt()
                    * std::f64::consts::PI
                    * (self.sigma_taps * self.fall_sigma_taps).sqrt()
                    * TAP_S)
            }
        }
    }

    /// Time (taps, ≤ 0) at which a single pulse of peak amplitude `ratio × threshold` first
    /// crosses the threshold: `cos²(πt/2W) = 1/ratio`, or `exp(−t²/2σ²) = 1/ratio` (σ of the
    /// rising edge).
    pub fn crossing_lead_taps(&self, ratio: f64) -> f64 {
        if ratio <= 1.0 {
            return 0.0;
        }
        match self.shape {
            PulseShape::CosSquared { .. } => {
                -2.0 * self.half_width_taps / std::f64::consts::PI * (1.0 / ratio.sqrt()).acos()
            }
            PulseShape::Gaussian { .. } => -(self.sigma_taps * (2.0 * ratio.ln()).sqrt()).min(self.half_width_taps),
        }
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
    fn gaussian_pulse_has_unit_energy_its_closed_forms_and_adds_rays_exactly() {
        let p = Pulse::of(PulseShape::Gaussian { sigma_s: 0.7e-9, fall_sigma_s: None });
        let sigma = 0.7e-9 / TAP_S;
        // Sampled at one tap, σ ≈ 0.7 tap: by Poisson summation the sampled energy is
        // 1 + 2 exp(−π²σ²) cos(2πx) (+ terms of e^{−4π²σ²}) at sub-tap offset x.
        let ripple = 2.0 * (-(std::f64::consts::PI * sigma).powi(2)).exp();
        for k in 0..8 {
            let x = k as f64 / 8.0;
            let e: f64 = (-8..=8).map(|i| p.at(i as f64 - x).powi(2)).sum();
            let want = 1.0 + ripple * (std::f64::consts::TAU * x).cos();
            assert!((e - want).abs() < 1e-4, "offset {x}: {e} vs {want}");
        }
        // Half maximum at σ √(2 ln 2); the lead at ratio r is σ √(2 ln r).
        assert!((p.exact(sigma * (2.0 * 2f64.ln()).sqrt()) / p.peak() - 0.5).abs() < 1e-12);
        let t = p.crossing_lead_taps(20.0);
        assert!((p.exact(t) / p.peak() - 0.05).abs() < 1e-12);
        // β = 1 / (2√2 π σ).
        assert!((p.rms_bandwidth_hz() - 1.0 / (2.0 * 2f64.sqrt() * std::f64::consts::PI * 0.7e-9)).abs() < 1.0);
        let mut taps = vec![Complex64::new(0.0, 0.0); 24];
        let a = Complex64::new(0.3, 0.4);
        p.add_ray(&mut taps, 11.3, a, 24);
        for (k, tap) in taps.iter().enumerate() {
            assert!((tap - a * p.exact(k as f64 - 11.3)).norm() < 1e-5 * p.peak());
        }
    }

    /// The two-sided Gaussian against its closed forms, by quadrature on a fine grid:
    /// ∫ p² dt = 1 (in taps), β² = ∫ p'² / (4π² ∫ p²) = 1 / (8π² σ_rise σ_fall), half
    /// maximum at σ √(2 ln 2) on each side with that side's σ, and the lead on the rising one.
    #[test]
    fn two_sided_gaussian_has_unit_energy_and_its_closed_forms() {
        let (rise_s, fall_s) = (0.4e-9, 1.1e-9);
        let p = Pulse::of(PulseShape::Gaussian { sigma_s: rise_s, fall_sigma_s: Some(fall_s) });
        let (rise, fall) = (rise_s / TAP_S, fall_s / TAP_S);
        let h = 1e-4;
        let grid: Vec<f64> = (-200_000..=200_000).map(|i| i as f64 * h).collect();
        let energy: f64 = grid.iter().map(|&t| p.exact(t).powi(2)).sum::<f64>() * h;
        assert!((energy - 1.0).abs() < 1e-6, "energy {energy}");
        let slope: f64 =
            grid.iter().map(|&t| ((p.exact(t + h / 2.0) - p.exact(t - h / 2.0)) / h).powi(2)).sum::<f64>() * h;
        let beta_taps = (slope / (4.0 * std::f64::consts::PI.powi(2) * energy)).sqrt();
        let want = 1.0 / (2.0 * 2f64.sqrt() * std::f64::consts::PI * (rise * fall).sqrt());
        assert!((beta_taps / want - 1.0).abs() < 1e-4, "β {beta_taps} vs {want} per tap");
        assert!((p.rms_bandwidth_hz() * TAP_S / want - 1.0).abs() < 1e-12);
        let half = (2.0 * 2f64.ln()).sqrt();
        assert!((p.exact(-rise * half) / p.peak() - 0.5).abs() < 1e-12);
        assert!((p.exact(fall * half) / p.peak() - 0.5).abs() < 1e-12);
        assert!((p.crossing_lead_taps(20.0) + rise * (2.0 * 20f64.ln()).sqrt()).abs() < 1e-12);
        // A symmetric one is the plain Gaussian.
        let sym = Pulse::of(PulseShape::Gaussian { sigma_s: 0.7e-9, fall_sigma_s: Some(0.7e-9) });
        let plain = Pulse::of(PulseShape::Gaussian { sigma_s: 0.7e-9, fall_sigma_s: None });
        for t in [-2.3, -0.4, 0.0, 0.9, 2.6] {
            assert_eq!(sym.exact(t), plain.exact(t));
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
