//! DW1000 radio throughput on one core, full and window CIR: the time of 30 SM-NR periods of
//! 8 nodes (1680 receptions), criterion's receptions per second beside it. Statistics written
//! to results/perf/dw1000_receptions.json. `cargo bench --bench dw1000_receptions [-- Window]`

use criterion::Throughput;
use radio_model::{CirMode, ClockConfig, Dw1000Config, Dw1000Radio, HardwareSpread};
use sim_core::{Node, NullObserver, Protocol, RngStreams, SimDuration, SmnrSchedule, Trajectory, Vec3, World};

#[path = "support/criterion_report.rs"]
mod criterion_report;

fn main() {
    let n = 8usize;
    let periods = 30u64;
    let streams = RngStreams::new(3);
    let world = World::new(
        (0..n)
            .map(|k| {
                let a = k as f64 * 2.4;
                Node::single_antenna(Trajectory::stationary(Vec3::new(
                    5.0 + 4.0 * a.cos(),
                    5.0 + 4.0 * a.sin(),
                    1.0 + 0.2 * k as f64,
                )))
            })
            .collect(),
    );
    let protocol = Protocol::Smnr(SmnrSchedule {
        slot: SimDuration::from_ps(1_000_000_000),
        period: SimDuration::from_ps(100_000_000_000),
    });
    let started = std::time::SystemTime::now();
    let mut c = criterion_report::criterion(10, 5.0);
    let mut group = c.benchmark_group("dw1000 receptions 8 nodes");
    group.throughput(Throughput::Elements(periods * (n as u64 + 1) * (n as u64 - 1)));
    for mode in [CirMode::Full, CirMode::Window] {
        let hardware = (0..n)
            .map(|k| {
                let (clock, skew) = ClockConfig::default().draw(&streams, k, 40.0).unwrap();
                HardwareSpread::default().draw(&streams, k, 1, clock, skew).unwrap()
            })
            .collect();
        let cfg = Dw1000Config { cir: mode, ..Dw1000Config::default() };
        let mut radio = Dw1000Radio::new(cfg, hardware, streams);
        // One warm-up period draws every link's channel, as a long run amortises it.
        sim_core::run(&world, &mut radio, &protocol, 1, &mut NullObserver).unwrap();
        group.bench_function(format!("{mode:?}"), |b| {
            b.iter(|| sim_core::run(&world, &mut radio, &protocol, periods, &mut NullObserver).unwrap())
        });
    }
    group.finish();
    c.final_summary();
    criterion_report::write("dw1000_receptions", started);
}
