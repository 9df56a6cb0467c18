//! Optional temperature drift of the crystal and the antenna delays (docs/physics.md §3c).
//!
//! Each node sits at the ambient temperature plus its own offset (stream ("temperature",
//! node)), and all of them follow a common linear ramp. The crystal's frequency and every
//! antenna delay of the node move linearly with its temperature away from the reference at
//! which the drawn skew and delays hold. DW1000 users report ranges drifting by about
//! 2.15 mm/°C, which is 3.6 ps/°C per side of a two-way range.

use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use sim_core::{RngStreams, key};

/// Temperature settings (scenario keys `[temperature]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TemperatureConfig {
    /// Temperature at which the drawn skews and delays hold, °C.
    pub reference_c: f64,
    /// Ambient temperature at t = 0, °C.
    pub ambient_c: f64,
    /// Spread of the nodes' own offsets from ambient, °C.
    pub node_std_c: f64,
    /// Common ramp, °C per hour.
    pub ramp_c_per_h: f64,
    /// Crystal frequency change, ppm per °C (linearised about the reference).
    pub crystal_ppm_per_c: f64,
    /// Change of every antenna delay (TX and RX), ps per °C.
    pub antenna_delay_ps_per_c: f64,
}

impl Default for TemperatureConfig {
    fn default() -> Self {
        TemperatureConfig {
            reference_c: 25.0,
            ambient_c: 25.0,
            node_std_c: 0.0,
            ramp_c_per_h: 0.0,
            crystal_ppm_per_c: 0.0,
            antenna_delay_ps_per_c: 3.6,
        }
    }
}

/// One node's temperature: where it starts against the reference and how fast it moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NodeTemperature {
    /// Temperature at t = 0 minus the reference, °C.
    pub offset_c: f64,
    /// Ramp, °C/s.
    pub ramp_c_per_s: f64,
}

impl TemperatureConfig {
    /// Whether every value is finite and the spread is not negative.
    pub fn is_valid(&self) -> bool {
        [
            self.reference_c,
            self.ambient_c,
            self.node_std_c,
            self.ramp_c_per_h,
            self.crystal_ppm_per_c,
            self.antenna_delay_ps_per_c,
        ]
        .iter()
        .all(|v| v.is_finite())
            && self.node_std_c >= 0.0
    }

    /// Node `node`'s temperature, from stream ("temperature", node).
    pub fn node(&self, streams: &RngStreams, node: usize) -> NodeTemperature {
        let mut offset_c = self.ambient_c - self.reference_c;
        if self.node_std_c > 0.0 {
            let mut rng = streams.stream(&key!("temperature", node));
            offset_c += Normal::new(0.0, self.node_std_c).map_or(0.0, |n| n.sample(&mut rng));
        }
        NodeTemperature { offset_c, ramp_c_per_s: self.ramp_c_per_h / 3600.0 }
    }

    /// The skew the temperature adds at `t_s`, ppm.
    pub fn skew_ppm(&self, node: NodeTemperature, t_s: f64) -> f64 {
        self.crystal_ppm_per_c * (node.offset_c + node.ramp_c_per_s * t_s)
    }

    /// How much every antenna delay of the node is off at t = 0 (s), and its drift (s/s).
    pub fn delay_shift(&self, node: NodeTemperature) -> (f64, f64) {
        let per_c = self.antenna_delay_ps_per_c * 1e-12;
        (per_c * node.offset_c, per_c * node.ramp_c_per_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delays_and_skew_follow_the_temperature_linearly() {
        let cfg = TemperatureConfig {
            ambient_c: 35.0,
            ramp_c_per_h: 36.0,
            crystal_ppm_per_c: -0.5,
            antenna_delay_ps_per_c: 3.6,
            ..Default::default()
        };
        let node = cfg.node(&RngStreams::new(1), 0);
        assert_eq!(node, NodeTemperature { offset_c: 10.0, ramp_c_per_s: 0.01 });
        // 10 °C + 0.01 °C/s · 100 s = 11 °C above the reference.
        assert!((cfg.skew_ppm(node, 100.0) + 5.5).abs() < 1e-12);
        let (shift, drift) = cfg.delay_shift(node);
        assert!((shift - 36e-12).abs() < 1e-24 && (drift - 0.036e-12).abs() < 1e-27, "{shift} {drift}");
    }
}
