//! Antenna patterns: gain and group delay against the direction a ray leaves or reaches an
//! antenna, with per-unit variation (docs/physics.md §3a).
//!
//! Directions are taken in the antenna's frame: azimuth φ from its boresight in the body's
//! horizontal plane (the boresight is a yaw in the body frame; the body's yaw comes from its
//! trajectory), elevation θ above that plane. Both are smooth, low-order series:
//!
//! delay(φ, θ) = a₁ cos φ + b₁ sin φ + a₂ cos 2φ + b₂ sin 2φ + e sin θ  (metres of range)
//! gain(φ, θ)  = g₁ (cos φ − 1)/2 + h sin φ − g_e sin² θ                 (dB)
//!
//! The nominal pattern, shared by every unit, has no sine terms (it is symmetric about the
//! boresight); each unit adds its own zero-mean coefficients (stream ("pattern", node,
//! antenna)). Published DWM1000 measurements report orientation-dependent range changes of
//! several cm up to about ±15 cm: the nominal `a₁` and the per-unit spread set that scale.

use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use sim_core::{RngStreams, Vec3, key};

/// The pattern every unit shares and how much units differ (scenario keys `[radio.antenna]`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PatternSpec {
    /// a₁: group delay front-to-back term, m of range (one side).
    pub delay_cos1_m: f64,
    /// a₂: the second azimuth harmonic, m.
    pub delay_cos2_m: f64,
    /// e: group delay against elevation, m.
    pub delay_elevation_m: f64,
    /// g₁: gain lost at the back against the boresight, dB.
    pub gain_back_db: f64,
    /// g_e: gain lost towards zenith and nadir, dB.
    pub gain_elevation_db: f64,
    /// Per-unit spread of every delay coefficient (a₁, b₁, a₂, b₂, e), m.
    pub unit_delay_std_m: f64,
    /// Per-unit spread of the gain coefficients (g₁, h), dB.
    pub unit_gain_std_db: f64,
}

impl PatternSpec {
    /// Whether every value is finite and the spreads and losses are not negative.
    pub fn is_valid(&self) -> bool {
        let all = [
            self.delay_cos1_m,
            self.delay_cos2_m,
            self.delay_elevation_m,
            self.gain_back_db,
            self.gain_elevation_db,
            self.unit_delay_std_m,
            self.unit_gain_std_db,
        ];
        all.iter().all(|v| v.is_finite())
            && self.unit_delay_std_m >= 0.0
            && self.unit_gain_std_db >= 0.0
            && self.gain_back_db >= 0.0
            && self.gain_elevation_db >= 0.0
    }

    /// Whether the pattern is isotropic with no delay variation (the antennas of older runs).
    pub fn is_isotropic(&self) -> bool {
        *self == PatternSpec::default()
    }

    /// The pattern of one unit: the nominal coefficients plus this unit's draws.
    pub fn draw(&self, streams: &RngStreams, node: usize, antenna: usize) -> AntennaPattern {
        let mut p = AntennaPattern {
            a1: self.delay_cos1_m,
            b1: 0.0,
            a2: self.delay_cos2_m,
            b2: 0.0,
            e: self.delay_elevation_m,
            g1: self.gain_back_db,
            h: 0.0,
            ge: self.gain_elevation_db,
        };
        if self.unit_delay_std_m > 0.0 || self.unit_gain_std_db > 0.0 {
            let mut rng = streams.stream(&key!("pattern", node, antenna));
            let mut normal = |sd: f64| Normal::new(0.0, sd).map_or(0.0, |n| n.sample(&mut rng));
            // Draw order is part of the stream contract: a₁ b₁ a₂ b₂ e g₁ h.
            let d = self.unit_delay_std_m;
            p.a1 += normal(d);
            p.b1 += normal(d);
            p.a2 += normal(d);
            p.b2 += normal(d);
            p.e += normal(d);
            let g = self.unit_gain_std_db;
            p.g1 = (p.g1 + normal(g)).max(0.0);
            p.h += normal(g);
        }
        p
    }
}

/// One antenna's pattern (see the module docs for the series).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct AntennaPattern {
    /// cos φ delay coefficient, m.
    pub a1: f64,
    /// sin φ delay coefficient, m.
    pub b1: f64,
    /// cos 2φ delay coefficient, m.
    pub a2: f64,
    /// sin 2φ delay coefficient, m.
    pub b2: f64,
    /// sin θ delay coefficient, m.
    pub e: f64,
    /// Back loss, dB.
    pub g1: f64,
    /// sin φ gain coefficient, dB.
    pub h: f64,
    /// Elevation loss, dB.
    pub ge: f64,
}

/// Azimuth from the boresight and elevation of a world direction, for an antenna whose
/// boresight points at world yaw `boresight_yaw_rad`, rad.
pub fn angles(direction: Vec3, boresight_yaw_rad: f64) -> (f64, f64) {
    let n = direction.norm();
    if n == 0.0 {
        return (0.0, 0.0);
    }
    let elevation = (direction.z / n).clamp(-1.0, 1.0).asin();
    let azimuth = direction.y.atan2(direction.x) - boresight_yaw_rad;
    (azimuth, elevation)
}

impl AntennaPattern {
    /// Group delay towards (φ, θ), expressed as range, m.
    pub fn delay_m(&self, azimuth_rad: f64, elevation_rad: f64) -> f64 {
        let (s1, c1) = azimuth_rad.sin_cos();
        let (s2, c2) = (2.0 * azimuth_rad).sin_cos();
        self.a1 * c1 + self.b1 * s1 + self.a2 * c2 + self.b2 * s2 + self.e * elevation_rad.sin()
    }

    /// Group delay towards (φ, θ), s.
    pub fn delay_s(&self, azimuth_rad: f64, elevation_rad: f64) -> f64 {
        self.delay_m(azimuth_rad, elevation_rad) / crate::SPEED_OF_LIGHT_MPS
    }

    /// Gain towards (φ, θ) relative to the boresight, dB.
    pub fn gain_db(&self, azimuth_rad: f64, elevation_rad: f64) -> f64 {
        let (s, c) = azimuth_rad.sin_cos();
        let se = elevation_rad.sin();
        self.g1 * (c - 1.0) / 2.0 + self.h * s - self.ge * se * se
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nominal() -> PatternSpec {
        PatternSpec {
            delay_cos1_m: 0.05,
            delay_cos2_m: 0.02,
            delay_elevation_m: 0.03,
            gain_back_db: 6.0,
            gain_elevation_db: 3.0,
            unit_delay_std_m: 0.0,
            unit_gain_std_db: 0.0,
        }
    }

    #[test]
    fn the_nominal_pattern_is_symmetric_about_the_boresight_and_matches_its_series() {
        let p = nominal().draw(&RngStreams::new(1), 0, 0);
        for deg in [10.0f64, 45.0, 90.0, 135.0, 170.0] {
            let a = deg.to_radians();
            assert_eq!(p.delay_m(a, 0.2), p.delay_m(-a, 0.2));
            assert_eq!(p.gain_db(a, 0.2), p.gain_db(-a, 0.2));
        }
        // Closed forms: boresight a₁ + a₂; back −a₁ + a₂; side −a₂; gain 0 / −g₁ / −g₁/2.
        let pi = std::f64::consts::PI;
        assert!((p.delay_m(0.0, 0.0) - 0.07).abs() < 1e-15);
        assert!((p.delay_m(pi, 0.0) + 0.03).abs() < 1e-15);
        assert!((p.delay_m(pi / 2.0, 0.0) + 0.02).abs() < 1e-15);
        assert!((p.gain_db(pi, 0.0) + 6.0).abs() < 1e-12);
        assert!((p.gain_db(pi / 2.0, 0.0) + 3.0).abs() < 1e-12);
        // Zenith: delay +e, gain −g_e − g₁/2·(1 − cos 0) = −3.
        assert!((p.delay_m(0.0, pi / 2.0) - 0.07 - 0.03).abs() < 1e-15);
        assert!((p.gain_db(0.0, pi / 2.0) + 3.0).abs() < 1e-12);
    }

    #[test]
    fn units_differ_by_their_spread_and_angles_follow_the_boresight() {
        let spec = PatternSpec { unit_delay_std_m: 0.04, ..nominal() };
        let streams = RngStreams::new(7);
        let units: Vec<AntennaPattern> = (0..2000).map(|n| spec.draw(&streams, n, 1)).collect();
        let b1: Vec<f64> = units.iter().map(|u| u.b1).collect();
        let mean = b1.iter().sum::<f64>() / b1.len() as f64;
        let sd = (b1.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / b1.len() as f64).sqrt();
        assert!(mean.abs() < 0.004 && (sd - 0.04).abs() < 0.004, "b1 mean {mean} sd {sd}");
        assert_eq!(spec.draw(&streams, 3, 1), units[3]);
        // A ray towards +y seen by an antenna whose boresight points at +y: azimuth 0.
        let (az, el) = angles(Vec3::new(0.0, 2.0, 2.0), std::f64::consts::FRAC_PI_2);
        assert!(az.abs() < 1e-15 && (el - std::f64::consts::FRAC_PI_4).abs() < 1e-15);
    }
}
