//! Frames: what goes on the air, and the truth recorded beside it.

use crate::node::NodeId;
use crate::time::SimTime;

/// The 40-bit device timestamp as carried in a frame (low 40 bits of the device counter).
pub type Timestamp40 = u64;
/// The 40 bits of a DW1000 timestamp.
pub const TIMESTAMP_MASK: u64 = (1 << 40) - 1;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
/// What a frame is, in its protocol.
pub enum FrameKind {
    /// SM-NR frame in `slot` (0..=N; slot N is node 0's closing frame).
    Smnr {
        /// Its slot.
        slot: u32,
    },
    /// Two-way ranging exchange `exchange` (index into the pair list): poll / response /
    /// final (DS-TWR only).
    Poll {
        /// The exchange (index into the pair list).
        exchange: u32,
    },
    /// DS-TWR response.
    Response {
        /// The exchange.
        exchange: u32,
    },
    /// DS-TWR final.
    Final {
        /// The exchange.
        exchange: u32,
    },
}

impl FrameKind {
    /// The slot (SM-NR) or exchange index (DS-TWR).
    pub fn index(self) -> u32 {
        match self {
            FrameKind::Smnr { slot } => slot,
            FrameKind::Poll { exchange } | FrameKind::Response { exchange } | FrameKind::Final { exchange } => exchange,
        }
    }
    /// A short name for traces.
    pub fn name(self) -> &'static str {
        match self {
            FrameKind::Smnr { .. } => "smnr",
            FrameKind::Poll { .. } => "poll",
            FrameKind::Response { .. } => "response",
            FrameKind::Final { .. } => "final",
        }
    }
}

/// One RX timestamp a node made in the previous SM-NR period, carried in its frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CarriedRx {
    /// The slot of the frame received.
    pub slot: u32,
    /// Its RX timestamp.
    pub rx_timestamp: Timestamp40,
}

/// What a frame carries besides its header.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Payload {
    /// Nothing.
    None,
    /// SM-NR: the sender's RX timestamps (reference antenna) of the previous period.
    PreviousPeriodRx(Vec<CarriedRx>),
    /// SS-TWR response: the responder's poll RX timestamp (its TX timestamp is the frame's).
    PollRx {
        /// The poll's RX timestamp at the responder.
        poll_rx: Timestamp40,
    },
    /// DS-TWR final: the initiator's poll TX and response RX timestamps.
    FinalTimestamps {
        /// The poll's TX timestamp.
        poll_tx: Timestamp40,
        /// The response's RX timestamp.
        response_rx: Timestamp40,
    },
}

/// A frame as it is on the air: everything a receiver can read.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    /// Unique per run, in emission order.
    pub id: u64,
    /// The protocol period.
    pub period: u64,
    /// What the frame is.
    pub kind: FrameKind,
    /// The transmitting node.
    pub sender: NodeId,
    /// Delayed-TX timestamp fixed before emission and written into the frame.
    pub tx_timestamp: Timestamp40,
    /// What it carries.
    pub payload: Payload,
}

/// The truth about one emission.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TxTruth {
    /// The transmitting antenna.
    pub antenna: usize,
    /// True emission time at the transmit antenna.
    pub emission: SimTime,
    /// Where that antenna was at emission.
    pub antenna_in_world: crate::geometry::Point,
}

/// One (frame, receiving antenna) outcome with its truth and the radio's diagnostics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RxRecord<D = ()> {
    /// The receiving node.
    pub receiver: NodeId,
    /// The receiving antenna.
    pub antenna: usize,
    /// `None` when the frame was lost on this antenna.
    pub rx_timestamp: Option<Timestamp40>,
    /// True arrival time at the antenna (also for lost frames).
    pub arrival: SimTime,
    /// Where that antenna was at arrival.
    pub antenna_in_world: crate::geometry::Point,
    /// What the radio reports beside the timestamp.
    pub diagnostics: D,
}
