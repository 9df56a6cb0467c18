//! The run loop: protocol schedule → delayed transmissions → receptions → deliveries.

use crate::frame::{Frame, FrameKind, RxRecord, TIMESTAMP_MASK, Timestamp40, TxTruth};
use crate::node::{NodeId, World};
use crate::protocol::Protocol;
use crate::queue::EventQueue;
use crate::radio::{Emission, Radio, TxPlan};
use crate::rules::{Planned, ProtocolRules};
use crate::time::{SimDuration, SimTime};
use std::rc::Rc;

/// Receives everything that happens in a run. All methods default to doing nothing.
pub trait Observer<D = ()> {
    /// A frame was emitted; `receptions` holds every other node's every antenna, in
    /// (node, antenna) order, lost receptions included.
    fn on_frame(&mut self, _frame: &Frame, _tx: &TxTruth, _receptions: &[RxRecord<D>]) {}
    /// A node's protocol got a frame on its reference antenna (what the node itself knows).
    fn on_deliver(&mut self, _receiver: NodeId, _frame: &Frame, _rx_timestamp: Timestamp40) {}
    /// Every frame of `period` has been emitted and delivered.
    fn on_period_end(&mut self, _period: u64) {}
}

/// Does nothing (for benchmarks and dry runs).
pub struct NullObserver;
impl<D> Observer<D> for NullObserver {}

/// Forwards to two observers in order.
impl<D, A: Observer<D>, B: Observer<D>> Observer<D> for (A, B) {
    fn on_frame(&mut self, frame: &Frame, tx: &TxTruth, rx: &[RxRecord<D>]) {
        self.0.on_frame(frame, tx, rx);
        self.1.on_frame(frame, tx, rx);
    }
    fn on_deliver(&mut self, receiver: NodeId, frame: &Frame, ts: Timestamp40) {
        self.0.on_deliver(receiver, frame, ts);
        self.1.on_deliver(receiver, frame, ts);
    }
    fn on_period_end(&mut self, period: u64) {
        self.0.on_period_end(period);
        self.1.on_period_end(period);
    }
}

impl<D, O: Observer<D> + ?Sized> Observer<D> for &mut O {
    fn on_frame(&mut self, frame: &Frame, tx: &TxTruth, rx: &[RxRecord<D>]) {
        (**self).on_frame(frame, tx, rx)
    }
    fn on_deliver(&mut self, receiver: NodeId, frame: &Frame, ts: Timestamp40) {
        (**self).on_deliver(receiver, frame, ts)
    }
    fn on_period_end(&mut self, period: u64) {
        (**self).on_period_end(period)
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
/// What a run did.
pub struct RunStats {
    /// Events processed.
    pub events: u64,
    /// Frames emitted.
    pub frames: u64,
    /// (frame, antenna) receptions computed by the radio, lost ones included.
    pub receptions: u64,
    /// Simulated time at the end.
    pub end_time: SimTime,
}

#[derive(Debug, thiserror::Error, PartialEq)]
/// Why a simulation stops.
pub enum SimError {
    #[error(transparent)]
    /// The protocol does not fit the nodes.
    Protocol(#[from] crate::protocol::ProtocolError),
    #[error("the radio put an arrival at {arrival} before its emission at {emission}")]
    /// A radio returned an arrival before the emission.
    ArrivalBeforeEmission {
        /// True arrival.
        arrival: SimTime,
        /// True emission.
        emission: SimTime,
    },
    #[error("the radio planned node {node}'s emission at {emission}, before now ({now})")]
    /// A radio planned an emission in the past.
    EmissionInPast {
        /// The node.
        node: NodeId,
        /// True emission.
        emission: SimTime,
        /// The present.
        now: SimTime,
    },
    #[error("{periods} periods of {period_s} s overflow the simulation clock")]
    /// The run would overflow the picosecond clock.
    TooLong {
        /// Periods asked for.
        periods: u64,
        /// The period, s.
        period_s: f64,
    },
    #[error("node {node}: reference antenna {antenna} does not exist")]
    /// A node names an antenna it does not have.
    BadReferenceAntenna {
        /// The node.
        node: NodeId,
        /// The antenna.
        antenna: usize,
    },
    #[error("an event was scheduled at {at}, before now ({now})")]
    /// An event was scheduled before the present.
    ScheduledInPast {
        /// When it was scheduled.
        at: SimTime,
        /// The present.
        now: SimTime,
    },
}

enum Event {
    PeriodStart(u64),
    Transmit { period: u64, kind: FrameKind, sender: NodeId, plan: TxPlan },
    Deliver { frame: Rc<Frame>, receiver: NodeId, rx_device_ticks: u64 },
    RunEnd,
}

/// Run `periods` periods of `protocol` over `world` through `radio`, reporting to `observer`.
///
/// Returns an error if the protocol does not fit the nodes, a node names an antenna it does
/// not have, the run overflows the clock, or the radio puts an arrival before its emission or
/// an emission in the past.
pub fn run<R: Radio + ?Sized>(
    world: &World,
    radio: &mut R,
    protocol: &Protocol,
    periods: u64,
    observer: &mut dyn Observer<R::Diagnostics>,
) -> Result<RunStats, SimError> {
    let n = world.len();
    protocol.validate(n)?;
    for (node, nd) in world.nodes.iter().enumerate() {
        if nd.reference_antenna >= nd.antennas_in_body.len() {
            return Err(SimError::BadReferenceAntenna { node, antenna: nd.reference_antenna });
        }
    }
    let period = protocol.period();
    let total = i64::try_from(periods).ok().and_then(|p| period.checked_mul(p));
    let end = total.and_then(|d| SimTime::ZERO.checked_add(d));
    let Some(end) = end else {
        return Err(SimError::TooLong { periods, period_s: period.as_secs_f64() });
    };
    let mut state = Run {
        world,
        radio,
        rules: protocol.rules(n),
        observer,
        period,
        periods,
        queue: EventQueue::with_capacity(4 * n * n + 16),
        stats: RunStats::default(),
        scratch: Vec::with_capacity(n * 4),
        targets: Vec::with_capacity(n * 4),
        sent_this_period: vec![0; n],
        next_frame_id: 0,
    };
    if periods > 0 {
        schedule(&mut state.queue, SimTime::ZERO, Event::PeriodStart(0))?;
    }
    schedule(&mut state.queue, end, Event::RunEnd)?;
    while let Some((now, event)) = state.queue.pop() {
        state.stats.events += 1;
        match event {
            Event::PeriodStart(p) => state.period_start(now, p)?,
            Event::Transmit { period: p, kind, sender, plan } => state.transmit(p, kind, sender, plan)?,
            Event::Deliver { frame, receiver, rx_device_ticks } => {
                state.deliver(now, &frame, receiver, rx_device_ticks)?
            }
            Event::RunEnd => {
                if periods > 0 {
                    state.observer.on_period_end(periods - 1);
                }
                state.stats.end_time = now;
                break;
            }
        }
    }
    Ok(state.stats)
}

/// A run in progress: what the loop's three stages share.
struct Run<'a, R: Radio + ?Sized> {
    world: &'a World,
    radio: &'a mut R,
    rules: Box<dyn ProtocolRules + 'a>,
    observer: &'a mut dyn Observer<R::Diagnostics>,
    period: SimDuration,
    periods: u64,
    queue: EventQueue<Event>,
    stats: RunStats,
    /// Every reception of the frame being emitted, for the observer.
    scratch: Vec<RxRecord<R::Diagnostics>>,
    /// Every (receiver, antenna) of the frame being emitted.
    targets: Vec<(NodeId, usize)>,
    /// Frames each node has sent this period, for `Emission::sender_seq`.
    sent_this_period: Vec<u32>,
    next_frame_id: u64,
}

impl<R: Radio + ?Sized> Run<'_, R> {
    /// Fix `plan`'s delayed transmission at the sender's reference antenna and schedule it.
    fn plan(&mut self, now: SimTime, period: u64, planned: Planned) -> Result<(), SimError> {
        let antenna = self.world.nodes[planned.sender].reference_antenna;
        let plan = self.radio.plan_tx(planned.sender, antenna, planned.not_before);
        schedule_tx(&mut self.queue, now, period, planned.kind, planned.sender, plan)
    }

    /// A period starts: the previous one ends, and the protocol's transmissions are planned.
    fn period_start(&mut self, now: SimTime, p: u64) -> Result<(), SimError> {
        if p > 0 {
            self.observer.on_period_end(p - 1);
        }
        self.sent_this_period.fill(0);
        let start = SimTime::ZERO + SimDuration::from_ps(self.period.as_ps() * p as i64);
        for planned in self.rules.period_start(p, start) {
            self.plan(now, p, planned)?;
        }
        if p + 1 < self.periods {
            let next = SimTime::ZERO + SimDuration::from_ps(self.period.as_ps() * (p + 1) as i64);
            schedule(&mut self.queue, next, Event::PeriodStart(p + 1))?;
        }
        Ok(())
    }

    /// A frame leaves: every other antenna's reception, a delivery at each reference antenna
    /// that stamped it, and the frame to the observer.
    fn transmit(&mut self, p: u64, kind: FrameKind, sender: NodeId, plan: TxPlan) -> Result<(), SimError> {
        let tx_timestamp = plan.tx_device_ticks & TIMESTAMP_MASK;
        let payload = self.rules.transmit(kind, sender, tx_timestamp);
        let frame = Rc::new(Frame { id: self.next_frame_id, period: p, kind, sender, tx_timestamp, payload });
        self.next_frame_id += 1;
        self.stats.frames += 1;
        let world = self.world;
        let antenna = world.nodes[sender].reference_antenna;
        let tx = TxTruth {
            antenna,
            emission: plan.emission,
            antenna_in_world: world.antenna_in_world(sender, antenna, plan.emission),
        };
        let sender_seq = self.sent_this_period[sender];
        self.sent_this_period[sender] += 1;
        let emission = Emission { frame_id: frame.id, period: p, sender, sender_seq, tx };
        self.scratch.clear();
        self.targets.clear();
        for (receiver, node) in world.nodes.iter().enumerate() {
            if receiver != sender {
                self.targets.extend((0..node.antennas_in_body.len()).map(|antenna| (receiver, antenna)));
            }
        }
        let receptions = self.radio.receive_all(world, &emission, &self.targets);
        for (&(receiver, antenna), rx) in self.targets.iter().zip(receptions) {
            let node = &world.nodes[receiver];
            self.stats.receptions += 1;
            if rx.arrival < plan.emission {
                return Err(SimError::ArrivalBeforeEmission { arrival: rx.arrival, emission: plan.emission });
            }
            self.scratch.push(RxRecord {
                receiver,
                antenna,
                rx_timestamp: rx.rx_device_ticks.map(|t| t & TIMESTAMP_MASK),
                arrival: rx.arrival,
                antenna_in_world: node.antenna_in_world(antenna, rx.arrival),
                diagnostics: rx.diagnostics,
            });
            if let (true, Some(rx_device_ticks)) = (antenna == node.reference_antenna, rx.rx_device_ticks) {
                let deliver = Event::Deliver { frame: Rc::clone(&frame), receiver, rx_device_ticks };
                schedule(&mut self.queue, rx.arrival, deliver)?;
            }
        }
        self.observer.on_frame(&frame, &tx, &self.scratch);
        Ok(())
    }

    /// A frame reaches a node's reference antenna: the protocol's reply, then the observer.
    fn deliver(&mut self, now: SimTime, frame: &Frame, receiver: NodeId, rx_device_ticks: u64) -> Result<(), SimError> {
        let rx_timestamp = rx_device_ticks & TIMESTAMP_MASK;
        if let Some(reply) = self.rules.deliver(receiver, frame, rx_timestamp, rx_device_ticks) {
            self.plan(now, frame.period, reply)?;
        }
        self.observer.on_deliver(receiver, frame, rx_timestamp);
        Ok(())
    }
}

/// Every caller schedules at or after `now` (period starts lie ahead, arrivals were checked
/// against their emission, which is `now`); a radio or protocol that breaks this is an error,
/// not a silently dropped event.
fn schedule(queue: &mut EventQueue<Event>, t: SimTime, e: Event) -> Result<(), SimError> {
    queue.schedule(t, e).map(|_| ()).map_err(|p| SimError::ScheduledInPast { at: p.at, now: p.now })
}

fn schedule_tx(
    queue: &mut EventQueue<Event>,
    now: SimTime,
    period: u64,
    kind: FrameKind,
    sender: NodeId,
    plan: TxPlan,
) -> Result<(), SimError> {
    let emission = plan.emission;
    let event = Event::Transmit { period, kind, sender, plan };
    queue.schedule(emission, event).map(|_| ()).map_err(|_| SimError::EmissionInPast { node: sender, emission, now })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::Payload;
    use crate::geometry::{Trajectory, Vec3};
    use crate::node::Node;
    use crate::protocol::{DsTwrSchedule, SmnrSchedule};
    use crate::radio::Reception;
    use crate::radio::TxNotBefore;

    /// Device ticks = true picoseconds; 10 ns flight; drops the (receiver, frame id) pairs in `lose`.
    struct MockRadio {
        lose: Vec<(NodeId, u64)>,
    }

    impl Radio for MockRadio {
        type Diagnostics = ();
        fn plan_tx(&mut self, _node: NodeId, _antenna: usize, not_before: TxNotBefore) -> TxPlan {
            let ticks = match not_before {
                TxNotBefore::TrueTime(t) => t.as_ps() as u64,
                TxNotBefore::AfterDeviceTicks { base_ticks, delay } => base_ticks + delay.as_ps() as u64,
            };
            TxPlan { tx_device_ticks: ticks, emission: SimTime::from_ps(ticks as i64) }
        }
        fn receive(&mut self, _w: &World, e: &Emission, receiver: NodeId, _antenna: usize) -> Reception<()> {
            let arrival = e.tx.emission + SimDuration::from_ps(10_000);
            let lost = self.lose.contains(&(receiver, e.frame_id));
            Reception { arrival, rx_device_ticks: (!lost).then_some(arrival.as_ps() as u64), diagnostics: () }
        }
    }

    #[derive(Default)]
    struct Log {
        frames: Vec<(SimTime, u64, FrameKind, NodeId, Payload)>,
        delivered: Vec<(NodeId, u64)>,
        period_ends: Vec<u64>,
    }

    impl Observer for Log {
        fn on_frame(&mut self, f: &Frame, tx: &TxTruth, _rx: &[RxRecord]) {
            self.frames.push((tx.emission, f.period, f.kind, f.sender, f.payload.clone()));
        }
        fn on_deliver(&mut self, receiver: NodeId, f: &Frame, _ts: Timestamp40) {
            self.delivered.push((receiver, f.id));
        }
        fn on_period_end(&mut self, p: u64) {
            self.period_ends.push(p);
        }
    }

    fn world(n: usize) -> World {
        World::new(
            (0..n).map(|k| Node::single_antenna(Trajectory::stationary(Vec3::new(k as f64, 0.0, 0.0)))).collect(),
        )
    }

    const MS: i64 = 1_000_000_000;

    #[test]
    fn smnr_sends_n_plus_one_slots_and_carries_last_periods_stamps() {
        let protocol =
            Protocol::Smnr(SmnrSchedule { slot: SimDuration::from_ps(MS), period: SimDuration::from_ps(100 * MS) });
        let mut log = Log::default();
        let stats = run(&world(3), &mut MockRadio { lose: vec![] }, &protocol, 2, &mut log).unwrap();
        assert_eq!(stats.frames, 8);
        let senders: Vec<_> = log.frames.iter().map(|f| f.3).collect();
        assert_eq!(senders, [0, 1, 2, 0, 0, 1, 2, 0]);
        let times: Vec<_> = log.frames.iter().map(|f| f.0.as_ps() / MS).collect();
        assert_eq!(times, [0, 1, 2, 3, 100, 101, 102, 103]);
        // Period 0 frames carry nothing; node 1's period-1 frame carries its period-0 RX stamps
        // of slots 0, 2, 3 (device ticks = arrival ps = emission + 10 ns).
        assert_eq!(log.frames[1].4, Payload::PreviousPeriodRx(vec![]));
        let carried = |slot: u32, ms: i64| crate::frame::CarriedRx { slot, rx_timestamp: (ms * MS + 10_000) as u64 };
        assert_eq!(log.frames[5].4, Payload::PreviousPeriodRx(vec![carried(0, 0), carried(2, 2), carried(3, 3)]));
        assert_eq!(log.period_ends, [0, 1]);
        assert_eq!(log.delivered.len(), 8 * 2);
    }

    #[test]
    fn a_lost_frame_is_neither_delivered_nor_carried() {
        let protocol =
            Protocol::Smnr(SmnrSchedule { slot: SimDuration::from_ps(MS), period: SimDuration::from_ps(100 * MS) });
        let mut log = Log::default();
        // Node 1 misses frame 2 (node 2's slot in period 0).
        run(&world(3), &mut MockRadio { lose: vec![(1, 2)] }, &protocol, 2, &mut log).unwrap();
        assert!(!log.delivered.contains(&(1, 2)));
        let Payload::PreviousPeriodRx(carried) = &log.frames[5].4 else { panic!("payload") };
        assert_eq!(carried.iter().map(|c| c.slot).collect::<Vec<_>>(), [0, 3]);
    }

    #[test]
    fn ds_twr_replies_follow_receptions_with_their_delays() {
        let protocol = Protocol::DsTwr(DsTwrSchedule {
            pairs: vec![(0, 2)],
            exchange_spacing: SimDuration::from_ps(5 * MS),
            response_delay: SimDuration::from_ps(MS / 2),
            final_delay: SimDuration::from_ps(MS),
            period: SimDuration::from_ps(100 * MS),
        });
        let mut log = Log::default();
        run(&world(3), &mut MockRadio { lose: vec![] }, &protocol, 1, &mut log).unwrap();
        let kinds: Vec<_> = log.frames.iter().map(|f| (f.2, f.3, f.0.as_ps())).collect();
        let poll = 0;
        let response = poll + 10_000 + MS / 2;
        let fin = response + 10_000 + MS;
        assert_eq!(
            kinds,
            [
                (FrameKind::Poll { exchange: 0 }, 0, poll),
                (FrameKind::Response { exchange: 0 }, 2, response),
                (FrameKind::Final { exchange: 0 }, 0, fin)
            ]
        );
        assert_eq!(log.frames[2].4, Payload::FinalTimestamps { poll_tx: 0, response_rx: (response + 10_000) as u64 });
    }

    #[test]
    fn ss_twr_responds_once_and_carries_the_poll_rx_stamp() {
        let protocol = Protocol::SsTwr(crate::protocol::SsTwrSchedule {
            pairs: vec![(0, 2)],
            exchange_spacing: SimDuration::from_ps(5 * MS),
            response_delay: SimDuration::from_ps(MS),
            period: SimDuration::from_ps(100 * MS),
        });
        let mut log = Log::default();
        run(&world(3), &mut MockRadio { lose: vec![] }, &protocol, 2, &mut log).unwrap();
        // The mock's flight is 10 ns and its clocks are true time in ps.
        let response = 10_000 + MS;
        let kinds: Vec<_> = log.frames.iter().map(|f| (f.2, f.3, f.0.as_ps())).collect();
        let period = 100 * MS;
        assert_eq!(
            kinds,
            [
                (FrameKind::Poll { exchange: 0 }, 0, 0),
                (FrameKind::Response { exchange: 0 }, 2, response),
                (FrameKind::Poll { exchange: 0 }, 0, period),
                (FrameKind::Response { exchange: 0 }, 2, period + response),
            ]
        );
        assert_eq!(log.frames[1].4, Payload::PollRx { poll_rx: 10_000 });
        assert_eq!(log.frames[3].4, Payload::PollRx { poll_rx: (period + 10_000) as u64 });
    }

    #[test]
    fn a_lost_poll_ends_the_exchange() {
        let protocol = Protocol::DsTwr(DsTwrSchedule {
            pairs: vec![(0, 1)],
            exchange_spacing: SimDuration::from_ps(5 * MS),
            response_delay: SimDuration::from_ps(MS / 2),
            final_delay: SimDuration::from_ps(MS),
            period: SimDuration::from_ps(100 * MS),
        });
        let mut log = Log::default();
        run(&world(2), &mut MockRadio { lose: vec![(1, 0)] }, &protocol, 1, &mut log).unwrap();
        assert_eq!(log.frames.len(), 1);
    }

    #[test]
    fn schedules_that_do_not_fit_are_refused() {
        let protocol = Protocol::Smnr(SmnrSchedule {
            slot: SimDuration::from_ps(30 * MS),
            period: SimDuration::from_ps(100 * MS),
        });
        let err = run(&world(4), &mut MockRadio { lose: vec![] }, &protocol, 1, &mut Log::default()).unwrap_err();
        assert!(
            matches!(err, SimError::Protocol(crate::protocol::ProtocolError::PeriodTooShort { frames: 5, .. })),
            "{err}"
        );
    }
}
