//! The ranging error that motion during an SM-NR period causes, against a closed form.
//!
//! Derivation (ideal radio, constant skews k_m = 1 + s_m, first order in v/c). Let e_s be
//! the emission of slot s, T = e_N − e_0, Δ = e_j − e_i for i < j, and d_{s→m} the distance
//! from slot s's sender at e_s to node m. Node m's arrival of slot s is e_s + d_{s→m}/c, so
//! its skew estimate is α_m = (k_m/k_0)(1 + δ_m), δ_m = (d_{N→m} − d_{0→m})/(cT), δ_0 = 0.
//! Then c·T̂_ij = ½ k_0 [(cΔ + d_{j→i})/(1 + δ_i) − (cΔ − d_{i→j})/(1 + δ_j)], which is
//!
//!   c·T̂_ij ≈ (1 + s_0) · ½(d_{j→i} + d_{i→j}) + ½ (Δ/T) · (Δd_{0j} − Δd_{0i}),
//!
//! with Δd_{0m} = d_{N→m} − d_{0→m} the change of node m's distance to node 0 over the
//! period. Against the truth d_ij(t_mid), t_mid = (e_i + e_j)/2, the motion error is
//!
//!   ε_ij = ½(d_ij(e_i) + d_ij(e_j)) − d_ij(t_mid)        (curvature, ~ a Δ²/8: tiny)
//!        + ½ (Δ/T) (Δd_{0j} − Δd_{0i})                    (skew estimate: node 0 moved)
//!        + s_0 · d_ij                                     (node 0's clock unit).
//!
//! The neglected terms are d·δ ≲ 1e-7 m and v·d/c ≲ 1e-7 m. The second term dominates: a
//! node that closes on node 0 at 2 m/s over T = 30 ms changes Δd_0m by up to 6 cm.

use crate::common::load;
use scenarios::run_scenario;
use scenarios::simulate::observe::RangeSample;
use sim_core::{SimTime, World};

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (n, sq) = v.fold((0usize, 0.0), |(n, s), x| (n + 1, s + x * x));
    (sq / n as f64).sqrt()
}

/// The closed form ε_ij for one sample, from the trajectories and the schedule alone.
fn predicted_error_m(world: &World, s: &RangeSample, slot_s: f64, period_s: f64, skew0: f64) -> f64 {
    let n = world.len();
    let at = |slot: usize| SimTime::from_secs_f64(s.period as f64 * period_s + slot as f64 * slot_s).unwrap();
    let sender = |slot: usize| if slot == n { 0 } else { slot };
    let d = |slot: usize, m: usize| {
        let t = at(slot);
        (world.reference_in_world(m, t) - world.reference_in_world(sender(slot), t)).norm()
    };
    let (i, j) = (s.i, s.j);
    let mean_flight = 0.5 * (d(j, i) + d(i, j));
    (1.0 + skew0) * mean_flight + skew_term(world, s, slot_s, period_s) - s.true_range_m
}

/// ½ (Δ/T) (Δd_{0j} − Δd_{0i}): the error of the skew estimates when nodes move relative to node 0.
fn skew_term(world: &World, s: &RangeSample, slot_s: f64, period_s: f64) -> f64 {
    let n = world.len();
    let at = |slot: usize| SimTime::from_secs_f64(s.period as f64 * period_s + slot as f64 * slot_s).unwrap();
    let d0 =
        |slot: usize, m: usize| (world.reference_in_world(m, at(slot)) - world.reference_in_world(0, at(slot))).norm();
    let change_to_0 = |m: usize| if m == 0 { 0.0 } else { d0(n, m) - d0(0, m) };
    let ratio = (s.j - s.i) as f64 / n as f64; // Δ / T
    0.5 * ratio * (change_to_0(s.j) - change_to_0(s.i))
}

#[test]
fn motion_error_matches_the_closed_form() {
    for seed in [7, 8, 9, 10] {
        check_motion_closed_form(seed);
    }
}

fn check_motion_closed_form(seed: u64) {
    let s = load("tests/scenarios/moving-smnr.toml", &[&format!("seed={seed}")]);
    let out = run_scenario(&s, scenarios::RunOptions::default()).unwrap();
    let skew0 = out.hardware[0].initial_skew_ppm * 1e-6;
    let residual: Vec<f64> =
        out.samples.iter().map(|smp| smp.error_m() - predicted_error_m(&out.world, smp, 0.005, 0.1, skew0)).collect();
    let motion_rms = rms(out.samples.iter().map(|smp| predicted_error_m(&out.world, smp, 0.005, 0.1, skew0)));
    let residual_rms = rms(residual.iter().copied());
    let residual_mean = residual.iter().sum::<f64>() / residual.len() as f64;

    // Quantisation alone, in closed form: the two RX stamps of the pair are each off by a
    // uniform ±½ tick (variance 1/12), entering T̂ with weight ½; each skew estimate α_m
    // (m ≠ 0) adds two more such stamps with weight ½·Δ/T.
    let n = out.world.len() as f64;
    let tick_m = radio_model::TICK_S * radio_model::SPEED_OF_LIGHT_MPS;
    let tick_rms = rms(out.samples.iter().map(|smp| {
        let ratio = (smp.j - smp.i) as f64 / n;
        let skew_stamps = [smp.i, smp.j].iter().filter(|&&m| m != 0).count() as f64 * 2.0;
        tick_m * (2.0 / 48.0 + 0.25 * ratio * ratio * skew_stamps / 12.0).sqrt()
    }));
    // Without the skew-estimate term, as a measure of what the test can detect.
    let without_skew_term = rms(out.samples.iter().map(|smp| {
        let full = predicted_error_m(&out.world, smp, 0.005, 0.1, skew0);
        smp.error_m() - full + skew_term(&out.world, smp, 0.005, 0.1)
    }));
    println!(
        "motion (seed {seed}): closed-form error RMS {:.4} m, raw RMSE {:.4} m, residual RMS {:.5} m (mean {:.2e}), \
         quantisation RMS (closed form) {:.5} m, residual without the skew term {:.4} m",
        motion_rms, out.summary.ranging_rmse_m["raw"], residual_rms, residual_mean, tick_rms, without_skew_term
    );
    // The motion term must be large for the comparison to mean anything.
    assert!(motion_rms > 8.0 * tick_rms, "motion {motion_rms} vs tick {tick_rms}");
    // If the closed form is right, the residual is quantisation only. Static pairs keep
    // fixed sub-tick phases, so their stamps are not quite independent: allow 1.5× the
    // independent-stamp figure. A term missing by 10 % of the motion error would exceed it.
    assert!(residual_rms < 1.5 * tick_rms, "residual {residual_rms} vs quantisation {tick_rms}");
    assert!(residual_mean.abs() < 0.1 * tick_rms, "residual mean {residual_mean}");
    assert!(without_skew_term > 5.0 * tick_rms, "the skew term is what the test checks: {without_skew_term}");
}
