//! Swarms on every core: SM-NR periods per second of N 4-antenna DW1000 nodes (window CIR) at
//! 1 and 2 threads, the receptions of each emission computed on rayon. Median and range over
//! repetitions; peak resident memory per node.
//! `cargo bench --bench swarm` (`CATOA_BENCH_REPS`, default 5; `CATOA_BENCH_NODES`, default
//! "16,64,256").

use radio_model::{CirMode, ClockConfig, Dw1000Config, Dw1000Radio, HardwareSpread};
use sim_core::{Node, NullObserver, Point, Protocol, RngStreams, SimDuration, SmnrSchedule, Trajectory, Vec3, World};
use std::time::Instant;

fn world(n: usize) -> World {
    let side = (n as f64).sqrt().ceil() * 6.0;
    let antennas: Vec<Point> =
        [[0.1, 0.1], [-0.1, 0.1], [-0.1, -0.1], [0.1, -0.1]].iter().map(|a| Point::new(a[0], a[1], 0.0)).collect();
    World::new(
        (0..n)
            .map(|k| {
                let (x, y) = ((k as f64 * 7.31) % side, (k as f64 * 3.77 + 1.3) % side);
                Node {
                    antennas_in_body: antennas.clone(),
                    reference_antenna: 0,
                    trajectory: Trajectory::stationary(Vec3::new(x, y, 1.0 + 0.01 * k as f64)),
                }
            })
            .collect(),
    )
}

/// Peak resident set of this process, kB (Linux), or 0.
fn peak_rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmHWM:")).map(str::to_string))
        .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        .unwrap_or(0)
}

fn main() {
    let reps: usize = std::env::var("CATOA_BENCH_REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(5);
    let sizes: Vec<usize> = std::env::var("CATOA_BENCH_NODES")
        .unwrap_or_else(|_| "16,64,256".into())
        .split(',')
        .filter_map(|v| v.trim().parse().ok())
        .collect();
    println!(
        "{:>6} {:>8} {:>8} {:>14} {:>22} {:>10} {:>14}",
        "nodes", "threads", "periods", "periods/s", "range", "speed-up", "peak kB/node"
    );
    for &n in &sizes {
        let w = world(n);
        let streams = RngStreams::new(5);
        let slot_ps = 1_000_000_000;
        let protocol = Protocol::Smnr(SmnrSchedule {
            slot: SimDuration::from_ps(slot_ps),
            period: SimDuration::from_ps(slot_ps * (n as i64 + 2)),
        });
        // Few periods for big swarms: each has N + 1 frames of 4(N − 1) receptions.
        let periods = (4096 / (n as u64 * n as u64 / 16).max(1)).clamp(1, 64);
        let mut single = f64::NAN;
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a rayon pool");
            let mut rates = Vec::with_capacity(reps);
            for _ in 0..reps {
                let hardware = (0..n)
                    .map(|k| {
                        let (clock, skew) = ClockConfig::default().draw(&streams, k, 40.0).expect("clock");
                        HardwareSpread::default().draw(&streams, k, 4, clock, skew).expect("hardware")
                    })
                    .collect();
                let cfg = Dw1000Config { cir: CirMode::Window, ..Dw1000Config::default() };
                let mut radio = Dw1000Radio::new(cfg, hardware, streams);
                // One period draws every link's channel first, as a long run amortises it.
                pool.install(|| sim_core::run(&w, &mut radio, &protocol, 1, &mut NullObserver)).expect("run");
                let start = Instant::now();
                pool.install(|| sim_core::run(&w, &mut radio, &protocol, periods, &mut NullObserver)).expect("run");
                rates.push(periods as f64 / start.elapsed().as_secs_f64());
            }
            rates.sort_by(f64::total_cmp);
            let median = rates[rates.len() / 2];
            if threads == 1 {
                single = median;
            }
            println!(
                "{n:>6} {threads:>8} {periods:>8} {median:>14.2} {:>22} {:>10.2} {:>14}",
                format!("[{:.2}, {:.2}]", rates[0], rates[rates.len() - 1]),
                median / single,
                peak_rss_kb() / n as u64
            );
        }
    }
}
