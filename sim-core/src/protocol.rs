//! Protocol schedules: when each node transmits, as events.

use crate::node::NodeId;
use crate::time::SimDuration;

/// Signal-multiplexing network ranging: node n transmits in slot n (n = 0..N−1), node 0
/// again in slot N; every node timestamps every frame it hears.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SmnrSchedule {
    /// Slot spacing.
    pub slot: SimDuration,
    /// Period (start to start).
    pub period: SimDuration,
}

/// Asymmetric double-sided two-way ranging between listed (initiator, responder) pairs, one
/// exchange after another: poll, response after `response_delay`, final after
/// `final_delay` (both in the node's own device time, as DW1000 delayed TX).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DsTwrSchedule {
    /// (initiator, responder) per exchange.
    pub pairs: Vec<(NodeId, NodeId)>,
    /// Start-to-start spacing of consecutive exchanges.
    pub exchange_spacing: SimDuration,
    /// Poll to response, device time.
    pub response_delay: SimDuration,
    /// Response to final, device time.
    pub final_delay: SimDuration,
    /// Period (start to start).
    pub period: SimDuration,
}

/// Single-sided TWR between listed (initiator, responder) pairs, one exchange after another:
/// poll, then the response `response_delay` after the poll's reception (device time, as
/// DW1000 delayed TX). The initiator ranges from its two stamps and the responder's two,
/// carried in the response (Decawave's `ss_twr_init` example; docs/physics.md §2).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SsTwrSchedule {
    /// (initiator, responder) per exchange.
    pub pairs: Vec<(NodeId, NodeId)>,
    /// Start-to-start spacing of consecutive exchanges.
    pub exchange_spacing: SimDuration,
    /// Poll to response, device time.
    pub response_delay: SimDuration,
    /// Period (start to start).
    pub period: SimDuration,
}

#[derive(Clone, Debug, PartialEq, Eq)]
/// A ranging protocol.
pub enum Protocol {
    /// Signal-multiplexing network ranging.
    Smnr(SmnrSchedule),
    /// Asymmetric double-sided TWR.
    DsTwr(DsTwrSchedule),
    /// Single-sided TWR.
    SsTwr(SsTwrSchedule),
}

#[derive(Debug, thiserror::Error, PartialEq)]
/// Why a protocol does not fit the nodes.
pub enum ProtocolError {
    #[error("SM-NR needs at least 2 nodes, got {0}")]
    /// SM-NR needs two nodes.
    TooFewNodes(usize),
    #[error("durations must be positive")]
    /// A duration that is not positive.
    NonPositive,
    #[error("the {frames} frames of a period need {needed_s} s (frames × slot) but the period is {period_s} s")]
    /// The frames of a period do not fit in it.
    PeriodTooShort {
        /// Frames per period.
        frames: usize,
        /// Time they need, s.
        needed_s: f64,
        /// The period, s.
        period_s: f64,
    },
    #[error("the period ({period_s} s) must be under 8.59 s (2^39 ticks) so the 40-bit counter unwraps unambiguously")]
    /// The period does not fit the 40-bit counter's wrap.
    PeriodTooLong {
        /// The period, s.
        period_s: f64,
    },
    #[error("pair {index} ({a}, {b}) names a node outside 0..{n} or a node with itself")]
    /// A pair names a node that does not exist, or a node twice.
    BadPair {
        /// The offending entry.
        index: usize,
        /// The initiator.
        a: NodeId,
        /// The responder.
        b: NodeId,
        /// Nodes.
        n: usize,
    },
    #[error("an exchange needs response + final delays ({needed_s} s) plus margin within its spacing ({spacing_s} s)")]
    /// An exchange does not fit its spacing.
    ExchangeTooShort {
        /// Time they need, s.
        needed_s: f64,
        /// The spacing, s.
        spacing_s: f64,
    },
    #[error("two-way ranging needs at least one pair")]
    /// Two-way ranging with no pair.
    NoPairs,
}

/// Longest period whose intervals unwrap unambiguously: just under 2^39 ticks of 15.65 ps
/// (8.603 s), rounded down to 8.59 s.
const MAX_PERIOD_PS: i64 = 8_590_000_000_000;

impl Protocol {
    /// The period.
    pub fn period(&self) -> SimDuration {
        match self {
            Protocol::Smnr(s) => s.period,
            Protocol::DsTwr(d) => d.period,
            Protocol::SsTwr(d) => d.period,
        }
    }

    /// The (initiator, responder) pairs of a two-way ranging protocol (none for SM-NR).
    pub fn twr_pairs(&self) -> &[(NodeId, NodeId)] {
        match self {
            Protocol::Smnr(_) => &[],
            Protocol::DsTwr(d) => &d.pairs,
            Protocol::SsTwr(d) => &d.pairs,
        }
    }

    /// Check the protocol against `n_nodes`.
    ///
    /// Returns an error if it needs more nodes, a duration is not positive, its frames do not
    /// fit its period, or a pair names a missing node.
    pub fn validate(&self, n_nodes: usize) -> Result<(), ProtocolError> {
        let period = self.period();
        if period.as_ps() <= 0 {
            return Err(ProtocolError::NonPositive);
        }
        if period.as_ps() >= MAX_PERIOD_PS {
            return Err(ProtocolError::PeriodTooLong { period_s: period.as_secs_f64() });
        }
        match self {
            Protocol::Smnr(s) => {
                if n_nodes < 2 {
                    return Err(ProtocolError::TooFewNodes(n_nodes));
                }
                if s.slot.as_ps() <= 0 {
                    return Err(ProtocolError::NonPositive);
                }
                // N + 1 frames, and the last slot must end (all its receptions delivered)
                // before the next period starts.
                let frames = n_nodes + 1;
                let needed = s.slot.as_ps() as i128 * frames as i128;
                if needed > period.as_ps() as i128 {
                    return Err(ProtocolError::PeriodTooShort {
                        frames,
                        needed_s: needed as f64 * 1e-12,
                        period_s: period.as_secs_f64(),
                    });
                }
            }
            Protocol::DsTwr(_) | Protocol::SsTwr(_) => {
                let (pairs, spacing, delays, frames) = match self {
                    Protocol::DsTwr(d) => (&d.pairs, d.exchange_spacing, vec![d.response_delay, d.final_delay], 3),
                    Protocol::SsTwr(d) => (&d.pairs, d.exchange_spacing, vec![d.response_delay], 2),
                    Protocol::Smnr(_) => unreachable!("matched above"),
                };
                if pairs.is_empty() {
                    return Err(ProtocolError::NoPairs);
                }
                for (index, &(a, b)) in pairs.iter().enumerate() {
                    if a >= n_nodes || b >= n_nodes || a == b {
                        return Err(ProtocolError::BadPair { index, a, b, n: n_nodes });
                    }
                }
                if spacing.as_ps() <= 0 || delays.iter().any(|d| d.as_ps() <= 0) {
                    return Err(ProtocolError::NonPositive);
                }
                // Delayed TX may round up by 512 ticks (8 ns) per reply and skews stretch the
                // delays by ppm: 1 µs margin covers both with room.
                let needed = delays.iter().map(|d| d.as_ps()).sum::<i64>() + 1_000_000;
                if needed > spacing.as_ps() {
                    return Err(ProtocolError::ExchangeTooShort {
                        needed_s: needed as f64 * 1e-12,
                        spacing_s: spacing.as_secs_f64(),
                    });
                }
                let total = spacing.as_ps() as i128 * pairs.len() as i128;
                if total > period.as_ps() as i128 {
                    return Err(ProtocolError::PeriodTooShort {
                        frames: frames * pairs.len(),
                        needed_s: total as f64 * 1e-12,
                        period_s: period.as_secs_f64(),
                    });
                }
            }
        }
        Ok(())
    }
}
