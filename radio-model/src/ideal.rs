//! The ideal radio: arrival at the geometric time of flight, no detection error, no loss.
//! Clock effects (skew, offset, 40-bit wrap, tick quantisation, delayed-TX rounding) and the
//! per-antenna delays are still applied, so the protocol layer sees real timestamps.

use crate::clock::{DELAYED_TX_MASK, FineTime, ticks_from_ps};
use crate::hardware::NodeHardware;
use crate::propagation::arrival_time;
use sim_core::{Emission, NodeId, Radio, Reception, TxNotBefore, TxPlan, World};

/// A radio with no channel and no receiver error: only the clocks err.
pub struct IdealRadio {
    hardware: Vec<NodeHardware>,
}

impl IdealRadio {
    /// An ideal radio of these nodes' hardware.
    pub fn new(hardware: Vec<NodeHardware>) -> Self {
        IdealRadio { hardware }
    }
    /// The nodes' hardware.
    pub fn hardware(&self) -> &[NodeHardware] {
        &self.hardware
    }
}

/// Delayed TX as the DW1000 does it, shared by every radio model: the programmed time has its
/// low 9 bits cleared, the frame reports programmed + configured antenna delay, and the
/// wave leaves the antenna the true TX delay after the counter reaches the programmed time.
pub fn plan_delayed_tx(hw: &NodeHardware, antenna: usize, not_before: TxNotBefore) -> TxPlan {
    let programmed = match not_before {
        TxNotBefore::TrueTime(t) => {
            // Round *up* to the next multiple of 512 so the frame does not leave before its slot.
            let (whole, frac) = hw.clock.device_ticks(FineTime::exact(t));
            let ceil = whole + u64::from(frac > 0.0);
            (ceil + 0x1ff) & DELAYED_TX_MASK
        }
        TxNotBefore::AfterDeviceTicks { base_ticks, delay } => {
            let delay_ticks = ticks_from_ps(delay.as_ps()).max(0) as u64;
            (base_ticks + delay_ticks) & DELAYED_TX_MASK
        }
    };
    let start = hw.clock.time_of_ticks(programmed);
    let emission = start.plus_ps(hw.tx_delay_at(antenna, start.t.as_secs_f64()) * 1e12).rounded();
    TxPlan { tx_device_ticks: programmed + hw.tx_delay_configured_ticks, emission }
}

/// The RX timestamp of a wave reaching the antenna at `arrival`, before any detection error.
pub fn rx_timestamp(hw: &NodeHardware, antenna: usize, arrival: FineTime) -> u64 {
    let at_timestamp_unit = arrival.plus_ps(hw.rx_delay_at(antenna, arrival.t.as_secs_f64()) * 1e12);
    hw.clock.timestamp(at_timestamp_unit).saturating_sub(hw.rx_delay_configured_ticks)
}

impl Radio for IdealRadio {
    type Diagnostics = ();
    fn plan_tx(&mut self, node: NodeId, antenna: usize, not_before: TxNotBefore) -> TxPlan {
        plan_delayed_tx(&self.hardware[node], antenna, not_before)
    }

    fn receive(&mut self, world: &World, emission: &Emission, receiver: NodeId, antenna: usize) -> Reception<()> {
        let arrival = arrival_time(world, emission, receiver, antenna);
        let ticks = rx_timestamp(&self.hardware[receiver], antenna, arrival);
        Reception { arrival: arrival.t, rx_device_ticks: Some(ticks), diagnostics: () }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::Clock;
    use sim_core::{SimDuration, SimTime};

    fn hw(skew_ppm: f64, offset: u64) -> NodeHardware {
        NodeHardware::ideal(Clock::constant(skew_ppm, offset, 0.25), skew_ppm, 1)
    }

    #[test]
    fn delayed_tx_has_low_9_bits_zero_and_leaves_after_its_slot() {
        let h = hw(13.0, 987_654_321);
        for ps in [0i64, 1_000_000_000, 123_456_789_012] {
            let slot = SimTime::from_ps(ps);
            let plan = plan_delayed_tx(&h, 0, TxNotBefore::TrueTime(slot));
            assert_eq!(plan.tx_device_ticks & 0x1ff, 0);
            assert!(plan.emission >= slot, "left before its slot");
            // At most one 512-tick step (8.01 ns) late.
            assert!(plan.emission.as_ps() - ps <= 8_013, "{} ps late", plan.emission.as_ps() - ps);
            // The stamp is what the counter reads at emission (ideal radio: no antenna delay).
            let read = h.clock.timestamp(FineTime::exact(plan.emission));
            assert!(read.abs_diff(plan.tx_device_ticks) <= 1);
        }
    }

    #[test]
    fn reply_delay_is_counted_in_device_time_and_truncated() {
        let h = hw(-20.0, 5);
        let base = 1_000_000_000u64;
        let plan = plan_delayed_tx(
            &h,
            0,
            TxNotBefore::AfterDeviceTicks { base_ticks: base, delay: SimDuration::from_ps(500_000_000) },
        );
        // 0.5 ms = 31_948_800 ticks; base + that = 1_031_948_800, low 9 bits cleared.
        assert_eq!(plan.tx_device_ticks, (1_031_948_800u64) & !0x1ff);
    }

    #[test]
    fn antenna_delays_shift_emission_and_arrival_stamps() {
        let mut h = hw(0.0, 0);
        h.tx_delay_s = vec![100e-9];
        h.rx_delay_s = vec![50e-9];
        let slot = SimTime::from_ps(1_000_000_000);
        let ideal = plan_delayed_tx(&hw(0.0, 0), 0, TxNotBefore::TrueTime(slot));
        let delayed = plan_delayed_tx(&h, 0, TxNotBefore::TrueTime(slot));
        assert_eq!(delayed.tx_device_ticks, ideal.tx_device_ticks, "the stamp does not see the true delay");
        assert_eq!(delayed.emission.as_ps() - ideal.emission.as_ps(), 100_000);
        let arrival = FineTime::exact(SimTime::from_ps(2_000_000_000));
        let late = rx_timestamp(&h, 0, arrival) - rx_timestamp(&hw(0.0, 0), 0, arrival);
        // 50 ns = 3194.88 ticks.
        assert!((3194..=3196).contains(&late), "{late}");
    }
}
