//! What each protocol does at the engine's three moments: a period starts (the frames it
//! schedules from true times), a frame leaves (what it carries), a frame reaches a node's
//! reference antenna (the reply it schedules from that stamp). The engine owns the queue,
//! the radio and the observers; a protocol is one [`ProtocolRules`] implementation, so the
//! run loop does not change when one is added.

use crate::frame::{CarriedRx, Frame, FrameKind, Payload, Timestamp40};
use crate::node::NodeId;
use crate::protocol::{DsTwrSchedule, Protocol, SmnrSchedule, SsTwrSchedule};
use crate::radio::TxNotBefore;
use crate::time::{SimDuration, SimTime};

/// A transmission a protocol asks for: who sends what, not before when.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Planned {
    /// The sender.
    pub sender: NodeId,
    /// What the frame is.
    pub kind: FrameKind,
    /// The earliest moment it may leave.
    pub not_before: TxNotBefore,
}

/// A protocol's memory during a run and its three reactions.
pub trait ProtocolRules {
    /// Period `period` starts at `start`: forget the previous one's exchanges, and the
    /// transmissions it schedules from true times, in order.
    fn period_start(&mut self, period: u64, start: SimTime) -> Vec<Planned>;
    /// A frame of `kind` leaves `sender` with TX stamp `tx_timestamp`: what it carries.
    fn transmit(&mut self, kind: FrameKind, sender: NodeId, tx_timestamp: Timestamp40) -> Payload;
    /// `frame` reached `receiver`'s reference antenna at `rx_timestamp` (the unwrapped counter
    /// `rx_device_ticks`): the reply it schedules, if any.
    fn deliver(
        &mut self,
        receiver: NodeId,
        frame: &Frame,
        rx_timestamp: Timestamp40,
        rx_device_ticks: u64,
    ) -> Option<Planned>;
}

impl Protocol {
    /// The rules of this protocol for `nodes` nodes, with empty memory.
    pub fn rules(&self, nodes: usize) -> Box<dyn ProtocolRules + '_> {
        match self {
            Protocol::Smnr(s) => Box::new(Smnr::new(s, nodes)),
            Protocol::DsTwr(d) => Box::new(Twr::ds(d)),
            Protocol::SsTwr(d) => Box::new(Twr::ss(d)),
        }
    }
}

/// SM-NR: node s in slot s, node 0 again in slot N; each frame carries the sender's RX stamps
/// of the previous period.
struct Smnr<'a> {
    schedule: &'a SmnrSchedule,
    nodes: usize,
    /// Per node, by slot: the RX stamps of this period and of the previous one.
    rx_current: Vec<Vec<Option<Timestamp40>>>,
    rx_previous: Vec<Vec<Option<Timestamp40>>>,
}

impl<'a> Smnr<'a> {
    fn new(schedule: &'a SmnrSchedule, nodes: usize) -> Self {
        let empty = vec![vec![None; nodes + 1]; nodes];
        Smnr { schedule, nodes, rx_current: empty.clone(), rx_previous: empty }
    }
}

impl ProtocolRules for Smnr<'_> {
    fn period_start(&mut self, period: u64, start: SimTime) -> Vec<Planned> {
        if period > 0 {
            std::mem::swap(&mut self.rx_current, &mut self.rx_previous);
            self.rx_current.iter_mut().for_each(|r| r.fill(None));
        }
        (0..=self.nodes)
            .map(|slot| Planned {
                sender: if slot == self.nodes { 0 } else { slot },
                kind: FrameKind::Smnr { slot: slot as u32 },
                not_before: TxNotBefore::TrueTime(
                    start + SimDuration::from_ps(self.schedule.slot.as_ps() * slot as i64),
                ),
            })
            .collect()
    }

    fn transmit(&mut self, _kind: FrameKind, sender: NodeId, _tx_timestamp: Timestamp40) -> Payload {
        Payload::PreviousPeriodRx(
            self.rx_previous[sender]
                .iter()
                .enumerate()
                .filter_map(|(slot, ts)| ts.map(|rx_timestamp| CarriedRx { slot: slot as u32, rx_timestamp }))
                .collect(),
        )
    }

    fn deliver(&mut self, receiver: NodeId, frame: &Frame, rx_timestamp: Timestamp40, _: u64) -> Option<Planned> {
        if let FrameKind::Smnr { slot } = frame.kind {
            self.rx_current[receiver][slot as usize] = Some(rx_timestamp);
        }
        None
    }
}

/// One two-way exchange's memory: the initiator's poll TX and response RX stamps, and the
/// responder's poll RX stamp.
#[derive(Clone, Copy, Default)]
struct Exchange {
    poll_tx: Option<Timestamp40>,
    response_rx: Option<Timestamp40>,
    poll_rx: Option<Timestamp40>,
}

/// Every exchange's poll at its start within the period: exchange k at `k × spacing`.
fn polls(pairs: &[(NodeId, NodeId)], spacing: SimDuration, start: SimTime) -> Vec<Planned> {
    pairs
        .iter()
        .enumerate()
        .map(|(k, &(initiator, _))| Planned {
            sender: initiator,
            kind: FrameKind::Poll { exchange: k as u32 },
            not_before: TxNotBefore::TrueTime(start + SimDuration::from_ps(spacing.as_ps() * k as i64)),
        })
        .collect()
}

/// A reply `delay` (device time) after the reception stamped `rx_device_ticks`.
fn reply(sender: NodeId, kind: FrameKind, rx_device_ticks: u64, delay: SimDuration) -> Planned {
    Planned { sender, kind, not_before: TxNotBefore::AfterDeviceTicks { base_ticks: rx_device_ticks, delay } }
}

/// Two-way ranging between listed (initiator, responder) pairs: poll, then the response
/// `response_delay` after its reception; asymmetric DS-TWR adds the final `final_delay`
/// after the response's (it carries the initiator's poll TX and response RX stamps), SS-TWR's
/// response carries the responder's poll RX stamp instead.
struct Twr<'a> {
    pairs: &'a [(NodeId, NodeId)],
    exchange_spacing: SimDuration,
    response_delay: SimDuration,
    /// DS-TWR's; `None` for SS-TWR.
    final_delay: Option<SimDuration>,
    exchanges: Vec<Exchange>,
}

impl<'a> Twr<'a> {
    fn ds(d: &'a DsTwrSchedule) -> Self {
        let (pairs, exchange_spacing, response_delay) = (&d.pairs[..], d.exchange_spacing, d.response_delay);
        let exchanges = vec![Exchange::default(); pairs.len()];
        Twr { pairs, exchange_spacing, response_delay, final_delay: Some(d.final_delay), exchanges }
    }
    fn ss(d: &'a SsTwrSchedule) -> Self {
        let (pairs, exchange_spacing, response_delay) = (&d.pairs[..], d.exchange_spacing, d.response_delay);
        Twr {
            pairs,
            exchange_spacing,
            response_delay,
            final_delay: None,
            exchanges: vec![Exchange::default(); pairs.len()],
        }
    }
}

impl ProtocolRules for Twr<'_> {
    fn period_start(&mut self, _period: u64, start: SimTime) -> Vec<Planned> {
        self.exchanges.fill(Exchange::default());
        polls(self.pairs, self.exchange_spacing, start)
    }

    fn transmit(&mut self, kind: FrameKind, _sender: NodeId, tx_timestamp: Timestamp40) -> Payload {
        match (kind, self.final_delay) {
            (FrameKind::Poll { exchange }, _) => {
                self.exchanges[exchange as usize].poll_tx = Some(tx_timestamp);
                Payload::None
            }
            (FrameKind::Response { exchange }, None) => match self.exchanges[exchange as usize].poll_rx {
                Some(poll_rx) => Payload::PollRx { poll_rx },
                None => Payload::None,
            },
            (FrameKind::Final { exchange }, Some(_)) => match self.exchanges[exchange as usize] {
                Exchange { poll_tx: Some(poll_tx), response_rx: Some(response_rx), .. } => {
                    Payload::FinalTimestamps { poll_tx, response_rx }
                }
                _ => Payload::None,
            },
            _ => Payload::None,
        }
    }

    fn deliver(&mut self, receiver: NodeId, frame: &Frame, rx: Timestamp40, rx_ticks: u64) -> Option<Planned> {
        match frame.kind {
            FrameKind::Poll { exchange } if self.pairs[exchange as usize].1 == receiver => {
                self.exchanges[exchange as usize].poll_rx = Some(rx);
                Some(reply(receiver, FrameKind::Response { exchange }, rx_ticks, self.response_delay))
            }
            FrameKind::Response { exchange } if self.pairs[exchange as usize].0 == receiver => {
                self.exchanges[exchange as usize].response_rx = Some(rx);
                self.final_delay.map(|d| reply(receiver, FrameKind::Final { exchange }, rx_ticks, d))
            }
            _ => None,
        }
    }
}
