//! The ideal radio: arrival at the geometric time of flight, no detection error, no loss.
//! Clock effects (skew, offset, 40-bit wrap, tick quantisation, delayed-TX rounding) and the
//! per-antenna delays are still applied, so the protocol layer sees real timestamps.

use crate::clock::{DELAYED_TX_MASK, FineTime, ticks_from_ps};
use crate::hardware::NodeHardware;
use crate::propagation::arrival_time;
use sim_core::{Emission, NodeId, Radio, Reception, TxNotBefore, TxPlan, World};

pub struct IdealRadio {
    hardware: Vec<NodeHardware>,
}

impl IdealRadio {
    pub fn new(hardware: Vec<NodeHardware>) -> Self {
        IdealRadio { hardware }
    }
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
    let emission = start.plus_ps(hw.tx_delay_s[antenna] * 1e12).rounded();
    TxPlan { tx_device_ticks: programmed + hw.tx_delay_configured_ticks, emission }
}

/// The RX timestamp of a wave reaching the antenna at `arrival`, before any detection error.
pub fn rx_timestamp(hw: &NodeHardware, antenna: usize, arrival: FineTime) -> u64 {
    let at_timestamp_unit = arrival.plus_ps(hw.rx_delay_s[antenna] * 1e12);
    hw.clock.timestamp(at_timestamp_unit).saturating_sub(hw.rx_delay_configured_ticks)
}

impl Radio for IdealRadio {
    fn plan_tx(&mut self, node: NodeId, antenna: usize, not_before: TxNotBefore) -> TxPlan {
        plan_delayed_tx(&self.hardware[node], antenna, not_before)
    }

    fn receive(&mut self, world: &World, emission: &Emission, receiver: NodeId, antenna: usize) -> Reception {
        let arrival = arrival_time(world, emission, receiver, antenna);
        let ticks = rx_timestamp(&self.hardware[receiver], antenna, arrival);
        Reception { arrival: arrival.t, rx_device_ticks: Some(ticks) }
    }
}
