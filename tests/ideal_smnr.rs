//! The shipped ideal SM-NR scenario: with a perfect channel only the clocks err.

use crate::common::load;
use scenarios::run_scenario;

/// Ideal radio: the error is tick quantisation (±½ tick uniform on two RX stamps and the
/// skew ratio, ≈ 1 mm RMS) plus node 0's skew scaling ranges (≤ 20 ppm of 17 m = 0.35 mm).
/// 5 mm is the bound; anything systematic (a wrong unwrap, a skew sign) is metres.
#[test]
fn ideal_smnr_raw_rmse_is_at_the_tick_level_for_any_seed() {
    for seed in [1u64, 2, 3, 17, 12345] {
        let s = load("scenarios/ideal-smnr.toml", &[&format!("seed={seed}"), "output.trace=false"]);
        let out = run_scenario(&s, None, false).unwrap();
        let rmse = out.summary.ranging_rmse_m["raw"];
        assert_eq!(out.summary.range_estimates, 28 * 1000, "seed {seed}");
        assert!(rmse < 0.005, "seed {seed}: raw RMSE {rmse} m");
        assert!(out.summary.counter_wraps > 0, "seed {seed}: no counter wrapped");
    }
}

/// Without skew compensation, ½ Δ (k_i − k_j) with Δ up to 7 ms and skews ±20 ppm is tens
/// of metres; the bound 0.5 m is the issue's.
#[test]
fn without_skew_compensation_ranging_fails_by_metres() {
    let s = load("scenarios/ideal-smnr.toml", &["protocol.skew_compensation=false", "output.trace=false"]);
    let out = run_scenario(&s, None, false).unwrap();
    assert!(out.summary.ranging_rmse_m["raw"] > 0.5, "{}", out.summary.ranging_rmse_m["raw"]);
}

/// The shipped scenario wraps at least one node's 40-bit counter mid-run (100 s vs 17.2 s).
#[test]
fn counter_wraps_within_a_period_are_unwrapped() {
    let s = load("scenarios/ideal-smnr.toml", &["output.trace=false", "periods=200"]);
    let out = run_scenario(&s, None, false).unwrap();
    // 20 s of run at ~17.2 s per wrap: each of 8 nodes wraps once or twice.
    assert!(out.summary.counter_wraps >= 8, "{}", out.summary.counter_wraps);
    let worst = out.samples.iter().map(|s| s.error_m().abs()).fold(0.0, f64::max);
    assert!(worst < 0.01, "a wrap leaked into a range: worst error {worst} m");
}
