//! SM-NR simulation throughput with the ideal radio on one core.
//! `cargo bench --bench smnr_throughput`
//!
//! Three figures per N: the engine + radio alone (no observer), the same with the central
//! estimator, and the frame receptions per second of the first.

use calib::ranging::SmnrOptions;
use radio_model::{AnyRadio, ClockConfig, IdealRadio, NodeHardware};
use scenarios::observe::central::CentralRanging;
use sim_core::{
    Node, NullObserver, Observer, Protocol, RngStreams, SimDuration, SmnrSchedule, Trajectory, Vec3, World,
};
use std::time::Instant;

fn setup(n: usize, periods: u64) -> (World, Protocol, Vec<NodeHardware>) {
    let streams = RngStreams::new(1);
    let nodes = (0..n)
        .map(|k| {
            let a = k as f64 * 2.399_963; // golden-angle spiral, ~30 m across
            let r = 15.0 * ((k as f64 + 0.5) / n as f64).sqrt();
            Node::single_antenna(Trajectory::stationary(Vec3::new(r * a.cos(), r * a.sin(), 1.0)))
        })
        .collect();
    // 1 ms slots up to N = 64; shorter beyond so N + 1 slots fit in the 100 ms period.
    let slot_ps = (1_000_000_000i64).min(100_000_000_000 / (n as i64 + 1));
    let protocol = Protocol::Smnr(SmnrSchedule {
        slot: SimDuration::from_ps(slot_ps),
        period: SimDuration::from_ps(100_000_000_000),
    });
    let cfg = ClockConfig::default();
    let hardware = (0..n)
        .map(|k| {
            let (clock, skew) = cfg.draw(&streams, k, periods as f64 * 0.1).unwrap();
            NodeHardware::ideal(clock, skew, 1)
        })
        .collect();
    (World::new(nodes), protocol, hardware)
}

fn time(
    n: usize,
    periods: u64,
    observer: &mut dyn Observer<scenarios::observe::Diag>,
    world: &World,
    protocol: &Protocol,
    hw: &[NodeHardware],
) -> (f64, sim_core::RunStats) {
    let mut radio = AnyRadio::Ideal(IdealRadio::new(hw.to_vec()));
    let start = Instant::now();
    let stats = sim_core::run(world, &mut radio, protocol, periods, observer).unwrap();
    let secs = start.elapsed().as_secs_f64();
    assert_eq!(stats.receptions, periods * (n as u64 + 1) * (n as u64 - 1));
    (secs, stats)
}

fn main() {
    println!(
        "{:>5} {:>9} {:>16} {:>20} {:>14} {:>22}",
        "N", "periods", "periods/s", "receptions/s", "events/s", "periods/s (+estimator)"
    );
    for (n, periods) in [(8usize, 20_000u64), (32, 2_000), (128, 150)] {
        let (world, protocol, hw) = setup(n, periods);
        let (secs, stats) = time(n, periods, &mut NullObserver, &world, &protocol, &hw);
        let mut central = CentralRanging::new(&world, &protocol, SmnrOptions::default(), calib::features::Prf::Mhz64);
        let (secs_est, _) = time(n, periods, &mut central, &world, &protocol, &hw);
        println!(
            "{n:>5} {periods:>9} {:>16.0} {:>20.3e} {:>14.3e} {:>22.0}",
            periods as f64 / secs,
            stats.receptions as f64 / secs,
            stats.events as f64 / secs,
            periods as f64 / secs_est
        );
    }
}
