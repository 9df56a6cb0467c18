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
    /// Step of the random walk (and of a temperature ramp's skew), s.
    pub skew_walk_step_s: f64,
    /// Temperature drift of the crystal, if any.
    pub temperature: Option<crate::temperature::TemperatureConfig>,
}

impl Default for ClockConfig {
    fn default() -> Self {
        ClockConfig {
            skew_ppm_max: 20.0,
            random_offset: true,
            skew_walk_ppm_per_sqrt_s: 0.0,
            skew_walk_step_s: 1.0,
            temperature: None,
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
/// Why hardware settings are refused.
pub enum HardwareError {
    #[error("skew_ppm_max must be in [0, 1000), got {0}")]
    /// A skew bound outside [0, 1000) ppm.
    BadSkew(f64),
    #[error("skew random walk must be ≥ 0 ppm/√s with a positive step, got {0} ppm/√s, step {1} s")]
    /// A negative random walk or a non-positive step.
    BadWalk(f64, f64),
    #[error("temperature settings must be finite, with a spread ≥ 0")]
    /// A temperature setting that is not finite, or a negative spread.
    BadTemperature,
    #[error("hardware spread values must be finite and ≥ 0")]
    /// A negative or non-finite spread.
    BadSpread,
}

/// A node's drawn hardware: what the simulator knows and the node does not.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeHardware {
    /// The node's clock.
    pub clock: Clock,
    /// Skew at t = 0, ppm (the whole story unless the random walk is on).
    pub initial_skew_ppm: f64,
    /// True delay from the TX timestamp instant to the antenna, per antenna, s.
    pub tx_delay_s: Vec<f64>,
    /// True delay from the antenna to the RX timestamp instant, per antenna, s.
    pub rx_delay_s: Vec<f64>,
    /// What the firmware adds to TX timestamps / subtracts from RX timestamps, ticks.
    pub tx_delay_configured_ticks: u64,
    /// What the firmware subtracts from RX timestamps, ticks.
    pub rx_delay_configured_ticks: u64,
    /// Receiver gain error per antenna, dB (shifts every level the antenna sees).
    pub rx_gain_offset_db: Vec<f64>,
    /// Leading-edge threshold multiplier error per antenna (added to the configured NTM).
    pub ntm_offset: Vec<f64>,
    /// Drift of every antenna delay with the node's temperature ramp, s per s
    /// (`temperature::TemperatureConfig`; 0 without one).
    pub delay_drift_s_per_s: f64,
}

/// The DW1000 firmware default antenna delay, per side: 16436 ticks ≈ 257.2 ns.
pub const DEFAULT_ANTENNA_DELAY_TICKS: u64 = 16436;

/// How much the hardware of different nodes differs: the truth calibration must recover.
#[derive(Clone, Debug, PartialEq)]
pub struct HardwareSpread {
    /// Mean true TX and RX antenna delay, s.
    pub antenna_delay_mean_s: f64,
    /// Std of each antenna's TX and RX delay around the mean, s.
    pub antenna_delay_std_s: f64,
    /// Std of each antenna's receiver gain error, dB.
    pub rx_gain_std_db: f64,
    /// Std of each antenna's NTM error (NTM units).
    pub ntm_std: f64,
    /// The delay the firmware is configured with, per side, ticks.
    pub configured_delay_ticks: u64,
}

impl Default for HardwareSpread {
    fn default() -> Self {
        HardwareSpread {
            antenna_delay_mean_s: 257e-9,
            antenna_delay_std_s: 1.2e-9,
            rx_gain_std_db: 1.0,
            ntm_std: 0.5,
            configured_delay_ticks: DEFAULT_ANTENNA_DELAY_TICKS,
        }
    }
}

impl HardwareSpread {
    /// No spread: every antenna's true delays equal the configured ones, no gain or NTM error.
    pub fn none() -> Self {
        let cfg = DEFAULT_ANTENNA_DELAY_TICKS as f64 * crate::clock::TICK_S;
        HardwareSpread {
            antenna_delay_mean_s: cfg,
            antenna_delay_std_s: 0.0,
            rx_gain_std_db: 0.0,
            ntm_std: 0.0,
            configured_delay_ticks: DEFAULT_ANTENNA_DELAY_TICKS,
        }
    }

    /// Check the settings.
    ///
    /// Returns an error if the skew bound or the random walk is out of range.
    pub fn validate(&self) -> Result<(), HardwareError> {
        let ok = |x: f64| x >= 0.0 && x.is_finite();
        if !(ok(self.antenna_delay_mean_s)
            && ok(self.antenna_delay_std_s)
            && ok(self.rx_gain_std_db)
            && ok(self.ntm_std))
        {
            return Err(HardwareError::BadSpread);
        }
        Ok(())
    }

    /// Draw node `node`'s hardware with `antennas` antennas from stream ("hardware", node),
    /// around `clock`.
    pub fn draw(
        &self,
        streams: &RngStreams,
        node: usize,
        antennas: usize,
        clock: Clock,
        initial_skew_ppm: f64,
    ) -> Result<NodeHardware, HardwareError> {
        self.validate()?;
        let mut rng = streams.stream(&key!("hardware", node));
        let normal = |rng: &mut sim_core::rng::StreamRng, mean: f64, sd: f64| -> f64 {
            if sd == 0.0 { mean } else { Normal::new(mean, sd).map_or(mean, |d| d.sample(rng)) }
        };
        let mut hw = NodeHardware::ideal(clock, initial_skew_ppm, antennas);
        hw.tx_delay_configured_ticks = self.configured_delay_ticks;
        hw.rx_delay_configured_ticks = self.configured_delay_ticks;
        // Draw order per antenna is part of the stream contract: tx, rx, gain, ntm.
        for a in 0..antennas {
            hw.tx_delay_s[a] = normal(&mut rng, self.antenna_delay_mean_s, self.antenna_delay_std_s);
            hw.rx_delay_s[a] = normal(&mut rng, self.antenna_delay_mean_s, self.antenna_delay_std_s);
            hw.rx_gain_offset_db[a] = normal(&mut rng, 0.0, self.rx_gain_std_db);
            hw.ntm_offset[a] = normal(&mut rng, 0.0, self.ntm_std);
        }
        Ok(hw)
    }
}

impl ClockConfig {
    /// Check the settings.
    ///
    /// Returns an error if a spread is negative or not finite.
    pub fn validate(&self) -> Result<(), HardwareError> {
        if !(0.0..1000.0).contains(&self.skew_ppm_max) {
            return Err(HardwareError::BadSkew(self.skew_ppm_max));
        }
        let walk_ok = self.skew_walk_ppm_per_sqrt_s >= 0.0 && self.skew_walk_ppm_per_sqrt_s.is_finite();
        let step_ok = self.skew_walk_step_s > 0.0 && self.skew_walk_step_s.is_finite();
        if !(walk_ok && step_ok) {
            return Err(HardwareError::BadWalk(self.skew_walk_ppm_per_sqrt_s, self.skew_walk_step_s));
        }
        if self.temperature.is_some_and(|t| !t.is_valid()) {
            return Err(HardwareError::BadTemperature);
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
        let thermal = self.temperature.map(|t| (t, t.node(streams, node)));
        let thermal_ppm = |t_s: f64| thermal.map_or(0.0, |(cfg, n)| cfg.skew_ppm(n, t_s));
        let ramps = thermal.is_some_and(|(cfg, n)| cfg.crystal_ppm_per_c * n.ramp_c_per_s != 0.0);
        if self.skew_walk_ppm_per_sqrt_s == 0.0 && !ramps {
            let skew = skew_ppm + thermal_ppm(0.0);
            return Ok((Clock::constant(skew, offset, frac), skew));
        }
        let step_ps = (self.skew_walk_step_s * 1e12).round() as i64;
        let steps = (horizon_s / self.skew_walk_step_s).ceil().max(0.0) as usize + 1;
        let sd = self.skew_walk_ppm_per_sqrt_s * self.skew_walk_step_s.sqrt();
        let walk = if sd > 0.0 {
            Some(
                Normal::new(0.0, sd)
                    .map_err(|_| HardwareError::BadWalk(self.skew_walk_ppm_per_sqrt_s, self.skew_walk_step_s))?,
            )
        } else {
            None
        };
        let mut skews = Vec::with_capacity(steps);
        let mut s = skew_ppm;
        for k in 0..steps {
            // A segment holds the temperature of its middle.
            skews.push(s + thermal_ppm((k as f64 + 0.5) * self.skew_walk_step_s));
            if let Some(w) = &walk {
                s += w.sample(&mut rng);
            }
        }
        let skew_ppm = skews[0];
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
            rx_gain_offset_db: vec![0.0; antennas],
            ntm_offset: vec![0.0; antennas],
            delay_drift_s_per_s: 0.0,
        }
    }

    /// Shift every antenna delay to the node's temperature at t = 0 and set their drift
    /// (temperature::TemperatureConfig::delay_shift).
    pub fn apply_temperature(
        &mut self,
        cfg: &crate::temperature::TemperatureConfig,
        node: crate::temperature::NodeTemperature,
    ) {
        let (shift_s, drift_s_per_s) = cfg.delay_shift(node);
        for d in self.tx_delay_s.iter_mut().chain(self.rx_delay_s.iter_mut()) {
            *d += shift_s;
        }
        self.delay_drift_s_per_s = drift_s_per_s;
    }

    /// True TX delay of `antenna` at true time `t_s`, s.
    pub fn tx_delay_at(&self, antenna: usize, t_s: f64) -> f64 {
        self.tx_delay_s[antenna] + self.delay_drift_s_per_s * t_s
    }

    /// True RX delay of `antenna` at true time `t_s`, s.
    pub fn rx_delay_at(&self, antenna: usize, t_s: f64) -> f64 {
        self.rx_delay_s[antenna] + self.delay_drift_s_per_s * t_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temperature_shifts_and_drifts_every_delay() {
        let cfg = crate::temperature::TemperatureConfig { ambient_c: 35.0, ramp_c_per_h: 36.0, ..Default::default() };
        let node = cfg.node(&RngStreams::new(1), 0);
        let mut hw = NodeHardware::ideal(Clock::constant(0.0, 0, 0.0), 0.0, 2);
        hw.apply_temperature(&cfg, node);
        // 10 °C × 3.6 ps/°C, then 0.01 °C/s for 100 s more.
        assert!((hw.rx_delay_s[1] - 36e-12).abs() < 1e-24);
        assert!((hw.rx_delay_at(1, 100.0) - 39.6e-12).abs() < 1e-22);
        assert!((hw.tx_delay_at(0, 100.0) - 39.6e-12).abs() < 1e-22);
    }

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
    fn spread_draws_have_the_configured_moments_and_none_is_exact() {
        let streams = RngStreams::new(8);
        let spread = HardwareSpread::default();
        let clock = Clock::constant(0.0, 0, 0.0);
        let delays: Vec<f64> =
            (0..2000).flat_map(|n| spread.draw(&streams, n, 4, clock.clone(), 0.0).unwrap().rx_delay_s).collect();
        let mean = delays.iter().sum::<f64>() / delays.len() as f64;
        let sd = (delays.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / delays.len() as f64).sqrt();
        assert!((mean - 257e-9).abs() < 0.03e-9, "{mean}");
        assert!((sd - 1.2e-9).abs() < 0.05e-9, "{sd}");
        let exact = HardwareSpread::none().draw(&streams, 3, 4, clock, 0.0).unwrap();
        let cfg_s = DEFAULT_ANTENNA_DELAY_TICKS as f64 * crate::clock::TICK_S;
        assert!(exact.tx_delay_s.iter().chain(&exact.rx_delay_s).all(|&d| d == cfg_s));
        assert!(exact.rx_gain_offset_db.iter().chain(&exact.ntm_offset).all(|&x| x == 0.0));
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
