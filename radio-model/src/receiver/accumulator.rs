//! The CIR accumulator: the channel convolved with the pulse, sampled at the tap, summed over
//! RXPACC preamble symbols, plus complex Gaussian noise, rounded to integers and saturated to
//! 16 bits per component.
//!
//! Scale: the RX-level formula `10 log10(Σ|a|² / N²) − A` (docs/physics.md §3) fixes the units:
//! a channel of received power P dBm has Σ_k |a_k|² = N² · 10^((P + A)/10) in the
//! accumulator. Noise is specified per tap and symbol on the same scale.

use super::pulse::Pulse;
use crate::channel::Ray;
use num_complex::Complex64;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use std::ops::Range;

/// Full scale of one accumulator component (16-bit signed).
pub const FULL_SCALE: f64 = 32767.0;

/// Add every ray of `rays` (delays after the first path, ns) landing before tap `end` to
/// `taps`, with the first path at fractional tap `first_path_tap` and amplitude `scale`.
pub fn render(taps: &mut [Complex64], rays: &[Ray], pulse: &Pulse, first_path_tap: f64, scale: f64, end: usize) {
    let half = pulse.half_width_taps();
    let taps_per_ns = 1.0 / (super::pulse::TAP_S * 1e9);
    let end = end.min(taps.len());
    for ray in rays {
        let centre = first_path_tap + ray.delay_ns * taps_per_ns;
        if centre - half >= end as f64 {
            break; // rays are sorted by delay
        }
        pulse.add_ray(taps, centre, ray.amplitude * scale, end);
    }
}

/// Add CN(0, σ²) noise (E|n|² = σ²) to `taps[range]`, then round and saturate them.
pub fn add_noise_and_quantise(taps: &mut [Complex64], range: Range<usize>, sigma: f64, rng: &mut impl Rng) {
    let s = sigma / std::f64::consts::SQRT_2;
    for tap in &mut taps[range] {
        let re: f64 = StandardNormal.sample(rng);
        let im: f64 = StandardNormal.sample(rng);
        *tap = quantise(*tap + Complex64::new(re * s, im * s));
    }
}

/// Round half away from zero by a truncating cast (libm's `round` is a call; this is one
/// instruction, exact for the accumulator's range).
#[inline]
fn round(x: f64) -> f64 {
    (x + 0.5f64.copysign(x)) as i64 as f64
}

/// Round to integers and clip each component to 16 bits.
#[inline]
pub fn quantise(z: Complex64) -> Complex64 {
    Complex64::new(round(z.re).clamp(-FULL_SCALE - 1.0, FULL_SCALE), round(z.im).clamp(-FULL_SCALE - 1.0, FULL_SCALE))
}

/// |z| without `hypot`'s overflow guard (accumulator values are far from overflow).
#[inline]
pub fn magnitude(z: Complex64) -> f64 {
    z.norm_sqr().sqrt()
}

/// Clip each component to 16 bits (signal-only taps: no rounding, which is noise-sized).
#[inline]
pub fn saturate(z: Complex64) -> Complex64 {
    Complex64::new(z.re.clamp(-FULL_SCALE - 1.0, FULL_SCALE), z.im.clamp(-FULL_SCALE - 1.0, FULL_SCALE))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn one_ray_puts_its_energy_on_the_taps() {
        let pulse = Pulse::default();
        let mut taps = vec![Complex64::new(0.0, 0.0); 64];
        let ray = Ray { delay_ns: 0.0, amplitude: Complex64::new(0.0, 2.0), cluster: 0 };
        render(&mut taps, &[ray], &pulse, 20.3, 10.0, 64);
        let e: f64 = taps.iter().map(|t| t.norm_sqr()).sum();
        assert!((e - 400.0).abs() < 4.0, "{e}");
        assert!(taps[..18].iter().chain(&taps[23..]).all(|t| t.norm_sqr() == 0.0), "support is ±2 taps");
    }

    #[test]
    fn noise_has_the_requested_power_and_saturation_clips() {
        let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(1);
        let mut taps = vec![Complex64::new(0.0, 0.0); 20_000];
        add_noise_and_quantise(&mut taps, 0..20_000, 50.0, &mut rng);
        let p = taps.iter().map(|t| t.norm_sqr()).sum::<f64>() / 20_000.0;
        // E|n|² = 2500, plus 1/6 from rounding each component (uniform ±½).
        assert!((p - 2500.0).abs() < 75.0, "{p}");
        assert_eq!(saturate(Complex64::new(1e6, -1e6)), Complex64::new(32767.0, -32768.0));
    }
}
