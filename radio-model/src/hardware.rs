//! Per-node hardware: the clock and the antenna delays, drawn from the node's RNG stream.
//! These are the truths calibration must recover.

use crate::clock::{COUNTER_MODULUS, Clock};
use rand::RngExt;
use rand_distr::{Distribution, Normal};
use sim_core::{RngStreams, key};

/// How node clocks are drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct ClockConfig {
    /// Skews are uniform in ±`skew_ppm_max`.
    pub skew_ppm_max: f64,
    /// Boot offsets uniform over the 40-bit range, or all zero.
    pub random_offset: bool,
    /// Skew random walk intensity, ppm/√s; 0 turns it off.
    pub skew_walk_ppm_per_sqrt_s: f64,
    /// Step of the random walk, s.
    pub skew_walk_step_s: f64,
}

impl Default for ClockConfig {
    fn default() -> Self {
        ClockConfig { skew_ppm_max: 20.0, random_offset: true, skew_walk_ppm_per_sqrt_s: 0.0, skew_walk_step_s: 1.0 }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum HardwareError {
    #[error("skew_ppm_max must be in [0, 1000), got {0}")]
    BadSkew(f64),
    #[error("skew random walk must be ≥ 0 ppm/√s with a positive step, got {0} ppm/√s, step {1} s")]
    BadWalk(f64, f64),
}

/// A node's drawn hardware: what the simulator knows and the node does not.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeHardware {
    pub clock: Clock,
    /// Skew at t = 0, ppm (the whole story unless the random walk is on).
    pub initial_skew_ppm: f64,
    /// True delay from the TX timestamp instant to the antenna, per antenna, s.
    pub tx_delay_s: Vec<f64>,
    /// True delay from the antenna to the RX timestamp instant, per antenna, s.
    pub rx_delay_s: Vec<f64>,
    /// What the firmware adds to TX timestamps / subtracts from RX timestamps, ticks.
    pub tx_delay_configured_ticks: u64,
    pub rx_delay_configured_ticks: u64,
}

impl ClockConfig {
    pub fn validate(&self) -> Result<(), HardwareError> {
        if !(0.0..1000.0).contains(&self.skew_ppm_max) {
            return Err(HardwareError::BadSkew(self.skew_ppm_max));
        }
        let walk_ok = self.skew_walk_ppm_per_sqrt_s >= 0.0 && self.skew_walk_ppm_per_sqrt_s.is_finite();
        let step_ok = self.skew_walk_step_s > 0.0 && self.skew_walk_step_s.is_finite();
        if !(walk_ok && step_ok) {
            return Err(HardwareError::BadWalk(self.skew_walk_ppm_per_sqrt_s, self.skew_walk_step_s));
        }
        Ok(())
    }

    /// Draw node `node`'s clock from stream ("clock", node), covering `horizon_s` seconds
    /// of random walk (the skew holds still afterwards).
    pub fn draw(&self, streams: &RngStreams, node: usize, horizon_s: f64) -> Result<(Clock, f64), HardwareError> {
        self.validate()?;
        let mut rng = streams.stream(&key!("clock", node));
        // Draw order is part of the stream contract: skew, offset, fraction, walk steps.
        let skew_ppm =
            if self.skew_ppm_max > 0.0 { rng.random_range(-self.skew_ppm_max..=self.skew_ppm_max) } else { 0.0 };
        let offset: u64 = rng.random_range(0..COUNTER_MODULUS);
        let frac: f64 = rng.random();
        let (offset, frac) = if self.random_offset { (offset, frac) } else { (0, 0.0) };
        if self.skew_walk_ppm_per_sqrt_s == 0.0 {
            return Ok((Clock::constant(skew_ppm, offset, frac), skew_ppm));
        }
        let step_ps = (self.skew_walk_step_s * 1e12).round() as i64;
        let steps = (horizon_s / self.skew_walk_step_s).ceil().max(0.0) as usize + 1;
        let sd = self.skew_walk_ppm_per_sqrt_s * self.skew_walk_step_s.sqrt();
        let normal = Normal::new(0.0, sd)
            .map_err(|_| HardwareError::BadWalk(self.skew_walk_ppm_per_sqrt_s, self.skew_walk_step_s))?;
        let mut skews = Vec::with_capacity(steps);
        let mut s = skew_ppm;
        for _ in 0..steps {
            skews.push(s);
            s += normal.sample(&mut rng);
        }
        Ok((Clock::piecewise(offset, frac, &skews, step_ps), skew_ppm))
    }
}

impl NodeHardware {
    /// Hardware with the given clock and zero antenna delays (the ideal radio).
    pub fn ideal(clock: Clock, initial_skew_ppm: f64, antennas: usize) -> Self {
        NodeHardware {
            clock,
            initial_skew_ppm,
            tx_delay_s: vec![0.0; antennas],
            rx_delay_s: vec![0.0; antennas],
            tx_delay_configured_ticks: 0,
            rx_delay_configured_ticks: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_per_node_streams() {
        let streams = RngStreams::new(42);
        let cfg = ClockConfig::default();
        let (c3, s3) = cfg.draw(&streams, 3, 100.0).unwrap();
        let (c3b, _) = cfg.draw(&streams, 3, 100.0).unwrap();
        let (_, s4) = cfg.draw(&streams, 4, 100.0).unwrap();
        assert_eq!(c3, c3b);
        assert_ne!(s3, s4);
        assert!(s3.abs() <= 20.0 && s4.abs() <= 20.0);
    }

    #[test]
    fn skews_cover_the_configured_range_uniformly() {
        let streams = RngStreams::new(1);
        let cfg = ClockConfig::default();
        let skews: Vec<f64> = (0..4000).map(|n| cfg.draw(&streams, n, 1.0).unwrap().1).collect();
        let mean = skews.iter().sum::<f64>() / skews.len() as f64;
        let var = skews.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / skews.len() as f64;
        // Uniform(±20): mean 0, variance 400/3 = 133.3; sampling sd of the mean 0.18.
        assert!(mean.abs() < 0.75, "mean {mean}");
        assert!((var - 133.33).abs() < 10.0, "variance {var}");
    }

    #[test]
    fn random_walk_spreads_skew_as_sqrt_time() {
        let streams = RngStreams::new(5);
        let cfg = ClockConfig { skew_walk_ppm_per_sqrt_s: 0.1, ..ClockConfig::default() };
        // After 100 s the skew has moved by N(0, (0.1·√100)²) = N(0, 1 ppm²).
        let t = sim_core::SimTime::from_ps(100 * 1_000_000_000_000);
        let moves: Vec<f64> = (0..2000)
            .map(|n| {
                let (c, s0) = cfg.draw(&streams, n, 200.0).unwrap();
                c.skew_ppm_at(t) - s0
            })
            .collect();
        let var = moves.iter().map(|m| m * m).sum::<f64>() / moves.len() as f64;
        assert!((var - 1.0).abs() < 0.12, "variance {var}");
    }
}
