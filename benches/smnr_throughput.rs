//! SM-NR simulation throughput with the ideal radio on one core: per N, the time of a run of
//! P periods for the engine + radio alone (no observer) and with the central estimator;
//! criterion reports receptions per second beside it. Statistics written to
//! results/perf/smnr_throughput.json. `cargo bench --bench smnr_throughput`

use calib::ranging::SmnrOptions;
use criterion::Throughput;
use radio_model::{AnyRadio, ClockConfig, IdealRadio, NodeHardware};
use scenarios::simulate::observe::central::CentralRanging;
use sim_core::{
    Node, NullObserver, Observer, Protocol, RngStreams, SimDuration, SmnrSchedule, Trajectory, Vec3, World,
};

#[path = "support/criterion_report.rs"]
mod criterion_report;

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

fn run(
    n: usize,
    periods: u64,
    observer: &mut dyn Observer<scenarios::simulate::observe::Diag>,
    world: &World,
    protocol: &Protocol,
    hw: &[NodeHardware],
) {
    let mut radio = AnyRadio::Ideal(IdealRadio::new(hw.to_vec()));
    let stats = sim_core::run(world, &mut radio, protocol, periods, observer).unwrap();
    assert_eq!(stats.receptions, periods * (n as u64 + 1) * (n as u64 - 1));
}

fn main() {
    let started = std::time::SystemTime::now();
    let mut c = criterion_report::criterion(10, 5.0);
    let mut group = c.benchmark_group("smnr ideal radio");
    for (n, periods) in [(8usize, 2_000u64), (32, 200), (128, 15)] {
        let (world, protocol, hw) = setup(n, periods);
        group.throughput(Throughput::Elements(periods * (n as u64 + 1) * (n as u64 - 1)));
        group.bench_function(format!("N={n} periods={periods}"), |b| {
            b.iter(|| run(n, periods, &mut NullObserver, &world, &protocol, &hw))
        });
        group.bench_function(format!("N={n} periods={periods} +estimator"), |b| {
            b.iter(|| {
                let mut central = CentralRanging::new(
                    &world,
                    &protocol,
                    SmnrOptions::default(),
                    calib::features::Prf::Mhz64,
                    calib::features::FeatureSet::Paper,
                );
                run(n, periods, &mut central, &world, &protocol, &hw)
            })
        });
    }
    group.finish();
    c.final_summary();
    criterion_report::write("smnr_throughput", started);
}
