//! Three nodes, one SM-NR period per 10 ms, a radio and an observer of our own: the
//! smallest complete use of sim-core's API (run with `cargo run -p sim-core --example
//! three_nodes`).
//!
//! sim-core knows the schedule and geometry; everything physical sits behind [`Radio`]. This
//! radio is perfect: every device counter is true time in DW1000 ticks (63.8976 GHz), antennas
//! have no delay and frames fly at c. The observer sees every frame with every antenna's
//! reception and the truth beside it, and checks that each RX stamp minus its TX stamp is the
//! distance over c, to a tick.

use sim_core::{
    Emission, Frame, Node, Observer, Protocol, Radio, Reception, RxRecord, SimDuration, SimTime, SmnrSchedule,
    Trajectory, TxNotBefore, TxPlan, TxTruth, Vec3, World,
};

/// DW1000 ticks per picosecond.
const TICKS_PER_PS: f64 = 63.8976e9 / 1e12;
/// The speed of light, m/ps.
const C_M_PER_PS: f64 = 299_792_458.0e-12;

/// A radio with ideal clocks: the device counter is true time, in ticks.
struct PerfectRadio;

impl PerfectRadio {
    fn ticks(t: SimTime) -> u64 {
        (t.as_ps() as f64 * TICKS_PER_PS).floor() as u64
    }
    fn time(ticks: u64) -> SimTime {
        SimTime::from_ps((ticks as f64 / TICKS_PER_PS).ceil() as i64)
    }
}

impl Radio for PerfectRadio {
    // Nothing beside the timestamp.
    type Diagnostics = ();

    fn plan_tx(&mut self, _node: usize, _antenna: usize, not_before: TxNotBefore) -> TxPlan {
        // The first tick at or after the earliest moment (the DW1000 would also clear the low
        // 9 bits; a perfect radio need not).
        let ticks = match not_before {
            TxNotBefore::TrueTime(t) => Self::ticks(t) + 1,
            TxNotBefore::AfterDeviceTicks { base_ticks, delay } => {
                base_ticks + (delay.as_ps() as f64 * TICKS_PER_PS).ceil() as u64
            }
        };
        TxPlan { tx_device_ticks: ticks, emission: Self::time(ticks) }
    }

    fn receive(&mut self, world: &World, e: &Emission, receiver: usize, antenna: usize) -> Reception<()> {
        let at = world.antenna_in_world(receiver, antenna, e.tx.emission);
        let flight_ps = (at - e.tx.antenna_in_world).norm() / C_M_PER_PS;
        let arrival = e.tx.emission + SimDuration::from_ps(flight_ps.round() as i64);
        Reception { arrival, rx_device_ticks: Some(Self::ticks(arrival)), diagnostics: () }
    }
}

/// Counts frames and receptions and keeps the largest error of (RX − TX stamp) × c against
/// the true distance.
#[derive(Default)]
struct RangeCheck {
    frames: usize,
    receptions: usize,
    worst_m: f64,
}

impl Observer<()> for RangeCheck {
    fn on_frame(&mut self, frame: &Frame, tx: &TxTruth, receptions: &[RxRecord<()>]) {
        self.frames += 1;
        for r in receptions {
            let Some(rx) = r.rx_timestamp else { continue };
            self.receptions += 1;
            let ticks = rx.wrapping_sub(frame.tx_timestamp) as f64;
            let range_m = ticks / TICKS_PER_PS * C_M_PER_PS;
            let true_m = (r.antenna_in_world - tx.antenna_in_world).norm();
            self.worst_m = self.worst_m.max((range_m - true_m).abs());
        }
    }
}

fn main() -> Result<(), sim_core::SimError> {
    // Three robots standing still on a 3-4-5 triangle, one antenna each.
    let at =
        |x: f64, y: f64| Node::single_antenna(Trajectory::Static { position_m: Vec3::new(x, y, 1.0), yaw_rad: 0.0 });
    let world = World::new(vec![at(0.0, 0.0), at(3.0, 0.0), at(0.0, 4.0)]);
    // SM-NR: node s in slot s, node 0 again in slot N; 1 ms slots, one period per 10 ms.
    let protocol = Protocol::Smnr(SmnrSchedule {
        slot: SimDuration::from_ps(1_000_000_000),
        period: SimDuration::from_ps(10_000_000_000),
    });
    let mut check = RangeCheck::default();
    let stats = sim_core::run(&world, &mut PerfectRadio, &protocol, 5, &mut check)?;
    println!(
        "{} frames ({} events), {} receptions; worst range error {:.4} m",
        check.frames, stats.events, check.receptions, check.worst_m
    );
    // Four frames a period (slots 0, 1, 2 and node 0's closing slot 3), each heard by the two
    // others; one tick is 4.7 mm of range.
    assert_eq!((check.frames, check.receptions), (20, 40));
    assert!(check.worst_m < 0.01, "{} m", check.worst_m);
    Ok(())
}
