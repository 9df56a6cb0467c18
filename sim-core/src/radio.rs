//! The boundary between protocol timing (here) and physics (radio-model).
//!
//! sim-core asks a [`Radio`] two questions: when does a node's delayed transmission leave
//! the antenna and what timestamp does it carry, and what does a given antenna make of a
//! given emission. Clocks, antenna delays, propagation and detection all live behind it.

use crate::frame::TxTruth;
use crate::node::{NodeId, World};
use crate::time::{SimDuration, SimTime};

/// The earliest moment a delayed transmission may start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TxNotBefore {
    /// At or after a true time (a slot of the schedule).
    TrueTime(SimTime),
    /// `delay` (nominal device time) after an earlier device timestamp of the same node,
    /// given as the unwrapped device counter (a DS-TWR reply).
    AfterDeviceTicks {
        /// The earlier timestamp, unwrapped ticks.
        base_ticks: u64,
        /// The delay, in nominal device time.
        delay: SimDuration,
    },
}

/// A delayed transmission fixed in advance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TxPlan {
    /// Unwrapped device counter value the frame reports as its TX timestamp.
    pub tx_device_ticks: u64,
    /// True time the frame leaves the antenna.
    pub emission: SimTime,
}

/// One antenna's reception of an emission, with whatever the radio model reports beside
/// the timestamp (`D`: receiver diagnostics and their truth; sim-core never looks inside).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reception<D> {
    /// True arrival at the receiving antenna.
    pub arrival: SimTime,
    /// Unwrapped device counter of the RX timestamp, `None` if the frame was lost.
    pub rx_device_ticks: Option<u64>,
    /// The radio's diagnostics.
    pub diagnostics: D,
}

/// The emission a receiver is asked about.
#[derive(Clone, Copy, Debug)]
pub struct Emission {
    /// The frame.
    pub frame_id: u64,
    /// Its period.
    pub period: u64,
    /// Its sender.
    pub sender: NodeId,
    /// This frame's index among the sender's frames of the period (SM-NR: node 0 sends 0
    /// and 1). With `period` and `sender` it names the frame stably, whatever the node
    /// count: radios key their per-frame random streams on it.
    pub sender_seq: u32,
    /// The truth about the emission.
    pub tx: TxTruth,
}

/// A physical layer: plans delayed transmissions and says what each antenna receives.
pub trait Radio {
    /// What the radio reports per reception besides the timestamp.
    type Diagnostics: Clone;

    /// Fix the delayed transmission of `node` from `antenna` not before `not_before`.
    fn plan_tx(&mut self, node: NodeId, antenna: usize, not_before: TxNotBefore) -> TxPlan;

    /// What antenna `antenna` of node `receiver` makes of `emission`.
    fn receive(
        &mut self,
        world: &World,
        emission: &Emission,
        receiver: NodeId,
        antenna: usize,
    ) -> Reception<Self::Diagnostics>;

    /// Every target's (receiver, antenna) reception of `emission`, in target order. The
    /// default receives them one by one; a radio may compute them in parallel, provided the
    /// result is the same whatever the thread count.
    fn receive_all(
        &mut self,
        world: &World,
        emission: &Emission,
        targets: &[(NodeId, usize)],
    ) -> Vec<Reception<Self::Diagnostics>> {
        targets.iter().map(|&(receiver, antenna)| self.receive(world, emission, receiver, antenna)).collect()
    }

    /// Number of bits of the device counter as seen in frames (40 on the DW1000).
    fn timestamp_bits(&self) -> u32 {
        40
    }
}
