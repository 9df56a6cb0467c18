//! DW1000 radio throughput: frame receptions per second on one core, full and window CIR.
//! `cargo bench --bench dw1000_receptions`

use radio_model::{CirMode, ClockConfig, Dw1000Config, Dw1000Radio, HardwareSpread};
use sim_core::{Node, NullObserver, Protocol, RngStreams, SimDuration, SmnrSchedule, Trajectory, Vec3, World};
use std::time::Instant;

fn main() {
    let n = 8usize;
    let periods = 300u64;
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
    println!("{:>8} {:>12} {:>16} {:>10}", "cir", "receptions", "receptions/s", "µs each");
    let modes = match std::env::var("CATOA_BENCH_CIR").as_deref() {
        Ok("full") => vec![CirMode::Full],
        Ok("window") => vec![CirMode::Window],
        _ => vec![CirMode::Full, CirMode::Window],
    };
    for mode in modes {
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
        let start = Instant::now();
        let stats = sim_core::run(&world, &mut radio, &protocol, periods, &mut NullObserver).unwrap();
        let secs = start.elapsed().as_secs_f64();
        let rate = stats.receptions as f64 / secs;
        println!("{:>8} {:>12} {:>16.0} {:>10.2}", format!("{mode:?}"), stats.receptions, rate, 1e6 / rate);
    }
}
