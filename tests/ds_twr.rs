//! Asymmetric DS-TWR through the ideal radio.

use crate::common::load;
use scenarios::run_scenario;

#[test]
fn ads_twr_cancels_skews_and_unequal_replies() {
    let s = load("scenarios/ideal-ds-twr.toml", &[]);
    let out = run_scenario(&s, scenarios::RunOptions::default()).unwrap();
    assert_eq!(out.summary.range_estimates, 5 * 500);
    assert_eq!(out.summary.frames, 3 * 5 * 500);
    // Four quantised RX stamps enter the estimate (≈ 1–1.5 mm RMS); ADS-TWR's residual skew
    // error is of order ε·τ (20 ppm × 24 ns ≈ 0.5 fs): nothing. A delayed-TX rounding or reply
    // timing bug would show as centimetres or more.
    let rmse = out.summary.ranging_rmse_m["raw"];
    assert!(rmse < 0.003, "{rmse}");
    for smp in &out.samples {
        assert!(smp.true_range_m > 3.9, "truth of pair ({}, {})", smp.i, smp.j);
    }
}
