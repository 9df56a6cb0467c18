//! The largest swarms a scenario takes: an SM-NR run of 1024 ideal-radio nodes (seconds per
//! period, peak memory), and a cold start (eq. 9) of 256 new 4-antenna DW1000 nodes: their o
//! and positions from 20 training periods with the committed warm-start model
//! (results/warm-start/model.json). Median and range over repetitions; the peak resident
//! memory of each phase (the kernel's high-water mark, reset between phases).
//! `cargo bench --bench large_swarm` (`CATOA_BENCH_REPS`, default 3; the pool's threads:
//! `RAYON_NUM_THREADS`).

use calib::cold_start::{ColdMeasurement, ColdStartConfig, cold_start};
use calib::model::TrainedModel;
use scenarios::{RunOptions, run_scenario};
use std::path::Path;
use std::time::Instant;

/// A line of /proc/self/status in MB (Linux), or 0.
fn status_mb(field: &str) -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with(field)).map(str::to_string))
        .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse::<f64>().ok()))
        .map_or(0.0, |kb| kb / 1024.0)
}

/// Peak resident set since the last [`Peak::reset`], and what was resident then, MB: the
/// allocator keeps memory an earlier phase freed, so a phase's own need is the difference.
struct Peak {
    start_mb: f64,
}

impl Peak {
    /// Reset the high-water mark to the present resident set (Linux ≥ 4.0; elsewhere the
    /// peak stays the process's).
    fn reset() -> Peak {
        let _ = std::fs::write("/proc/self/clear_refs", "5");
        Peak { start_mb: status_mb("VmRSS:") }
    }

    fn report(&self) -> String {
        format!("peak {:.0} MB ({:.0} MB resident at its start)", status_mb("VmHWM:"), self.start_mb)
    }
}

fn scenario(text: &str) -> scenarios::Scenario {
    scenarios::parse(text, Path::new("large_swarm.toml"), &[]).expect("the bench's scenario")
}

/// Median, low, high.
fn spread(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[0], v[v.len() - 1])
}

fn main() {
    let reps: usize = std::env::var("CATOA_BENCH_REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(3).max(1);
    println!("threads: {}, repetitions: {reps}", rayon::current_num_threads());

    // 1024 nodes, one antenna each, scattered at one per 3 m × 3 m (96 m square): 1025 frames
    // of 1023 receptions per period.
    let periods = 10;
    let ideal = scenario(&format!(
        "name = \"ideal-1024\"\nseed = 1\nperiods = {periods}\n[nodes]\ncount = 1024\n\
         placement = {{ kind = \"scatter\", spacing_m = 3.0, z_m = 1.0 }}\n\
         [protocol]\nkind = \"smnr\"\nrate_hz = 0.5\nslot_s = 0.001\n[radio]\nkind = \"ideal\"\n\
         [output]\ntrace = false\n"
    ));
    let peak = Peak::reset();
    let mut seconds = Vec::new();
    let mut estimates = 0;
    for _ in 0..reps {
        let start = Instant::now();
        let out = run_scenario(&ideal, RunOptions::default()).expect("the ideal run");
        seconds.push(start.elapsed().as_secs_f64());
        estimates = out.summary.range_estimates;
    }
    let (m, lo, hi) = spread(seconds);
    println!(
        "ideal radio, 1024 nodes, {periods} periods ({estimates} range estimates): {m:.2} s [{lo:.2}, {hi:.2}], \
         {:.3} s per period, {}",
        m / periods as f64,
        peak.report()
    );

    // 256 new nodes, the paper's four antennas, one per 2 m × 2 m (32 m square).
    let training = 20;
    let dw = scenario(&format!(
        "name = \"cold-256\"\nseed = 1\nperiods = {training}\n[nodes]\ncount = 256\n\
         antennas_m = [[0.1, 0.1, 0.0], [-0.1, 0.1, 0.0], [-0.1, -0.1, 0.0], [0.1, -0.1, 0.0]]\n\
         placement = {{ kind = \"scatter\", spacing_m = 2.0, z_m = 1.0 }}\n\
         [protocol]\nkind = \"smnr\"\nrate_hz = 2.0\nslot_s = 0.001\n[radio]\nkind = \"dw1000\"\ncir = \"window\"\n\
         [output]\ntrace = false\n"
    ));
    let peak = Peak::reset();
    let start = Instant::now();
    let out = run_scenario(&dw, RunOptions::default()).expect("the DW1000 run");
    let simulated_s = start.elapsed().as_secs_f64();
    let data: Vec<ColdMeasurement> =
        out.samples.iter().filter_map(|s| s.measurement()).map(|m| ColdMeasurement::from(&m)).collect();
    println!(
        "DW1000, 256 nodes × 4 antennas, {training} periods simulated once: {simulated_s:.1} s, {}, \
         {} pair measurements",
        peak.report(),
        data.len()
    );
    drop(out);
    let model_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/warm-start/model.json");
    let model = TrainedModel::load(&model_path).expect("results/warm-start/model.json");
    let peak = Peak::reset();
    let mut seconds = Vec::new();
    let mut worst_std_ns = 0.0;
    for _ in 0..reps {
        let start = Instant::now();
        let fit = cold_start(&model, 256, &data, &ColdStartConfig::default()).expect("the cold start");
        seconds.push(start.elapsed().as_secs_f64());
        worst_std_ns = fit.offsets_std_s.unwrap_or_default().iter().fold(0.0f64, |a, s| a.max(s * 1e9));
    }
    let (m, lo, hi) = spread(seconds);
    println!(
        "cold start (eq. 9), 256 nodes: {m:.1} s [{lo:.1}, {hi:.1}], {}, largest o standard error {worst_std_ns:.3} ns",
        peak.report()
    );
}
