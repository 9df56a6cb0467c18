//! The shipped ideal SM-NR scenario: with a perfect channel only the clocks err.

use crate::common::load;
use scenarios::run_scenario;

/// Ideal radio: the error is tick quantisation (±½ tick uniform on two RX stamps and the
/// skew ratio, ≈ 1 mm RMS) plus node 0's skew scaling ranges (≤ 20 ppm of 17 m = 0.35 mm).
/// 5 mm is five times that floor; anything systematic (a wrong unwrap, a skew sign) is metres.
#[test]
fn ideal_smnr_raw_rmse_is_at_the_tick_level_for_any_seed() {
    for seed in [1u64, 2, 3, 17, 12345] {
        let s = load("scenarios/ideal-smnr.toml", &[&format!("seed={seed}"), "output.trace=false"]);
        let out = run_scenario(&s, scenarios::RunOptions::default()).unwrap();
        let rmse = out.summary.ranging_rmse_m["raw"];
        assert_eq!(out.summary.range_estimates, 28 * 1000, "seed {seed}");
        assert!(rmse < 0.005, "seed {seed}: raw RMSE {rmse} m");
        assert!(out.summary.counter_wraps > 0, "seed {seed}: no counter wrapped");
    }
}

/// Without skew compensation, ½ Δ (k_i − k_j) with Δ up to 7 ms and skews ±20 ppm is tens
/// of metres; 0.5 m is far above any compensated error and far below the uncompensated one.
#[test]
fn without_skew_compensation_ranging_fails_by_metres() {
    let s = load("scenarios/ideal-smnr.toml", &["protocol.skew_compensation=false", "output.trace=false"]);
    let out = run_scenario(&s, scenarios::RunOptions::default()).unwrap();
    assert!(out.summary.ranging_rmse_m["raw"] > 0.5, "{}", out.summary.ranging_rmse_m["raw"]);
}

/// The shipped scenario wraps at least one node's 40-bit counter mid-run (100 s vs 17.2 s).
#[test]
fn counter_wraps_within_a_period_are_unwrapped() {
    let s = load("scenarios/ideal-smnr.toml", &["output.trace=false", "periods=200"]);
    let out = run_scenario(&s, scenarios::RunOptions::default()).unwrap();
    // 20 s of run at ~17.2 s per wrap: each of 8 nodes wraps once or twice.
    assert!(out.summary.counter_wraps >= 8, "{}", out.summary.counter_wraps);
    let worst = out.samples.iter().map(|s| s.error_m().abs()).fold(0.0, f64::max);
    assert!(worst < 0.01, "a wrap leaked into a range: worst error {worst} m");
}

/// A 24-hour run: picosecond time, the exact tick counter and the unwrap hold for a day
/// (~5000 wraps of every counter). 1 Hz keeps it to 86 400 periods.
#[test]
fn a_day_long_run_stays_at_the_tick_level() {
    let s = load("scenarios/ideal-smnr.toml", &["output.trace=false", "periods=86400", "protocol.rate_hz=1.0"]);
    let out = run_scenario(&s, scenarios::RunOptions::default()).unwrap();
    assert_eq!(out.stats.end_time.as_ps(), 86_400 * 1_000_000_000_000);
    assert!(out.summary.counter_wraps > 8 * 5000, "{}", out.summary.counter_wraps);
    let rmse = out.summary.ranging_rmse_m["raw"];
    assert!(rmse < 0.005, "{rmse}");
    let late: Vec<_> = out.samples.iter().filter(|s| s.period > 86_000).map(|s| s.error_m().abs()).collect();
    assert!(late.iter().all(|e| *e < 0.01), "errors grow late in the day");
}

/// With the skew random walk on, each period's skew estimate follows the drifting clocks.
#[test]
fn skew_random_walk_is_tracked_period_by_period() {
    let s = load("scenarios/ideal-smnr.toml", &["output.trace=false", "clocks.skew_walk_ppm_per_sqrt_s=0.5"]);
    let out = run_scenario(&s, scenarios::RunOptions::default()).unwrap();
    // Over 100 s the skews wander by ~5 ppm: the ranges must not notice.
    let moved = out
        .hardware
        .iter()
        .map(|h| (h.clock.skew_ppm_at(out.stats.end_time) - h.initial_skew_ppm).abs())
        .fold(0.0, f64::max);
    assert!(moved > 1.0, "the walk barely moved: {moved} ppm");
    assert!(out.summary.ranging_rmse_m["raw"] < 0.005, "{}", out.summary.ranging_rmse_m["raw"]);
}
