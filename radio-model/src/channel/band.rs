//! The IEEE 802.15.4 UWB channels the DW1000 supports: carrier, bandwidth, and what follows
//! from them (free-space path loss at 1 m, the received pulse's width).

use serde::{Deserialize, Serialize};

/// A DW1000 UWB channel (IEEE 802.15.4-2011 §14; DW1000 User Manual §10.5): 1, 2, 3, 5 are
/// 499.2 MHz wide, 4 is 1331.2 MHz and 7 is 1081.6 MHz wide.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "u8", into = "u8")]
pub enum UwbChannel {
    /// 3494.4 MHz.
    Ch1,
    /// 3993.6 MHz (the default).
    #[default]
    Ch2,
    /// 4492.8 MHz.
    Ch3,
    /// 3993.6 MHz, wide.
    Ch4,
    /// 6489.6 MHz.
    Ch5,
    /// 6489.6 MHz, wide.
    Ch7,
}

/// A channel number the DW1000 does not have.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("UWB channel {0} does not exist on the DW1000 (1, 2, 3, 4, 5 or 7)")]
pub struct BadChannel(pub u8);

impl TryFrom<u8> for UwbChannel {
    type Error = BadChannel;
    fn try_from(n: u8) -> Result<Self, BadChannel> {
        Ok(match n {
            1 => UwbChannel::Ch1,
            2 => UwbChannel::Ch2,
            3 => UwbChannel::Ch3,
            4 => UwbChannel::Ch4,
            5 => UwbChannel::Ch5,
            7 => UwbChannel::Ch7,
            other => return Err(BadChannel(other)),
        })
    }
}

impl From<UwbChannel> for u8 {
    fn from(c: UwbChannel) -> u8 {
        c.number()
    }
}

/// The pulse half width at 499.2 MHz bandwidth, s (receiver::pulse's shape).
const HALF_WIDTH_499_S: f64 = 2e-9;

impl UwbChannel {
    /// The channel number.
    pub fn number(self) -> u8 {
        match self {
            UwbChannel::Ch1 => 1,
            UwbChannel::Ch2 => 2,
            UwbChannel::Ch3 => 3,
            UwbChannel::Ch4 => 4,
            UwbChannel::Ch5 => 5,
            UwbChannel::Ch7 => 7,
        }
    }

    /// Centre frequency, Hz.
    pub fn centre_hz(self) -> f64 {
        match self {
            UwbChannel::Ch1 => 3494.4e6,
            UwbChannel::Ch2 | UwbChannel::Ch4 => 3993.6e6,
            UwbChannel::Ch3 => 4492.8e6,
            UwbChannel::Ch5 | UwbChannel::Ch7 => 6489.6e6,
        }
    }

    /// Bandwidth, Hz.
    pub fn bandwidth_hz(self) -> f64 {
        match self {
            UwbChannel::Ch4 => 1331.2e6,
            UwbChannel::Ch7 => 1081.6e6,
            _ => 499.2e6,
        }
    }

    /// Free-space path loss at 1 m between isotropic antennas, dB: 20·log10(4π f / c)
    /// (Friis at the centre frequency; docs/physics.md §4).
    pub fn free_space_pl0_db(self) -> f64 {
        20.0 * (4.0 * std::f64::consts::PI * self.centre_hz() / crate::SPEED_OF_LIGHT_MPS).log10()
    }

    /// Half width of the received pulse, s: 2 ns at 499.2 MHz, narrower in proportion to
    /// the bandwidth on the wide channels.
    pub fn pulse_half_width_s(self) -> f64 {
        HALF_WIDTH_499_S * 499.2e6 / self.bandwidth_hz()
    }

    /// Wavelength at the centre frequency, m.
    pub fn wavelength_m(self) -> f64 {
        crate::SPEED_OF_LIGHT_MPS / self.centre_hz()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_space_loss_follows_friis_at_each_carrier() {
        // 20 log10(4π/λ) with λ = c/f: channel 2 λ = 7.5068 cm → 44.475 dB, channel 5 λ = 4.6196 cm → 48.692 dB.
        assert!((UwbChannel::Ch2.free_space_pl0_db() - 44.475).abs() < 0.002);
        assert!((UwbChannel::Ch5.free_space_pl0_db() - 48.692).abs() < 0.002);
        // Doubling the frequency adds 6.02 dB; ch 5 / ch 2 = 1.625 → 4.22 dB.
        let d = UwbChannel::Ch5.free_space_pl0_db() - UwbChannel::Ch2.free_space_pl0_db();
        assert!((d - 20.0 * 1.625f64.log10()).abs() < 1e-9);
    }

    #[test]
    fn wide_channels_have_narrower_pulses_and_numbers_round_trip() {
        assert_eq!(UwbChannel::Ch5.pulse_half_width_s(), 2e-9);
        assert!((UwbChannel::Ch4.pulse_half_width_s() - 0.75e-9).abs() < 1e-15);
        for n in [1u8, 2, 3, 4, 5, 7] {
            assert_eq!(u8::from(UwbChannel::try_from(n).unwrap()), n);
        }
        assert_eq!(UwbChannel::try_from(6), Err(BadChannel(6)));
    }
}
