//! Receiver characterisation: the ToA error of one LOS link swept over distance, averaged
//! over channel realisations and noise, as APS011 measures its bias table.

use crate::clock::Clock;
use crate::dw1000::{Dw1000Config, Dw1000Radio, RxDiagnostics};
use crate::hardware::{HardwareSpread, NodeHardware};
use crate::propagation::SPEED_OF_LIGHT_MPS;
use sim_core::{Emission, Node, Radio, RngStreams, SimTime, Trajectory, TxTruth, Vec3, World};

/// One row of results/radio/bias-vs-level.csv.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepPoint {
    /// Link length, m.
    pub distance_m: f64,
    /// Means over detected receptions of the register-derived levels, dBm.
    pub rx_level_dbm: f64,
    /// Mean register-derived first-path level, dBm.
    pub fp_level_dbm: f64,
    /// Mean true received level (link budget), dBm.
    pub true_level_dbm: f64,
    /// Mean ToA error, m.
    pub toa_error_mean_m: f64,
    /// Standard deviation of the ToA error, m.
    pub toa_error_std_m: f64,
    /// Share of receptions lost.
    pub loss: f64,
}

/// Every reception (diagnostics; `registers` is `None` when the frame was lost) of `frames`
/// frames over one static link of `distance_m`, for each channel-realisation seed in `seeds`,
/// with no hardware spread. The receiver's clock is skewed (7.3 ppm) so successive arrivals
/// land at different sub-tap phases, as they do between real nodes.
pub fn static_link_receptions(
    cfg: &Dw1000Config,
    distance_m: f64,
    seeds: std::ops::Range<u64>,
    frames: u64,
) -> Vec<RxDiagnostics> {
    let world = World::new(vec![
        Node::single_antenna(Trajectory::stationary(Vec3::new(0.0, 0.0, 1.0))),
        Node::single_antenna(Trajectory::stationary(Vec3::new(distance_m, 0.0, 1.0))),
    ]);
    let spread = HardwareSpread::none();
    let mut out = Vec::new();
    for seed in seeds {
        let streams = RngStreams::new(seed);
        let hardware: Vec<NodeHardware> = (0..2)
            .map(|k| spread.draw(&streams, k, 1, Clock::constant(7.3 * k as f64, 12_345 * k as u64, 0.0), 0.0))
            .collect::<Result<_, _>>()
            .unwrap_or_default();
        let mut radio = Dw1000Radio::new(cfg.clone(), hardware, streams);
        for f in 0..frames {
            // Frames 0.1 s apart (plus 3 ps, so the sub-tap phase also moves without skew).
            let emission = SimTime::from_ps(1_000_000_000 + 100_000_000_003 * f as i64);
            let tx = TxTruth { antenna: 0, emission, antenna_in_world: world.antenna_in_world(0, 0, emission) };
            let e = Emission { frame_id: f, period: f, sender: 0, sender_seq: 0, tx };
            if let Some(d) = radio.receive(&world, &e, 1, 0).diagnostics {
                out.push(d);
            }
        }
    }
    out
}

/// Sweep `distances_m`, drawing `realizations` channels per distance and `frames` receptions
/// per channel, with no hardware spread and no shadowing, so only the level moves.
pub fn bias_sweep(
    cfg: &Dw1000Config,
    distances_m: &[f64],
    realizations: u64,
    frames: u64,
    seed: u64,
) -> Vec<SweepPoint> {
    let mut cfg = cfg.clone();
    cfg.los.sigma_s_db = 0.0;
    distances_m
        .iter()
        .map(|&d| {
            let (mut n, mut lost) = (0u64, 0u64);
            let (mut sum, mut sum_sq, mut rx, mut fp, mut level) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for diag in static_link_receptions(&cfg, d, seed..seed.wrapping_add(realizations), frames) {
                if diag.registers.is_none() {
                    lost += 1;
                    continue;
                }
                let err_m = (diag.truth.detection_bias_s + diag.truth.detection_noise_s) * SPEED_OF_LIGHT_MPS;
                let err_m = if err_m.is_finite() { err_m } else { continue };
                n += 1;
                sum += err_m;
                sum_sq += err_m * err_m;
                rx += diag.rx_level_dbm;
                fp += diag.fp_level_dbm;
                level += diag.truth.rx_power_dbm;
            }
            let k = n.max(1) as f64;
            let mean = sum / k;
            SweepPoint {
                distance_m: d,
                rx_level_dbm: rx / k,
                fp_level_dbm: fp / k,
                true_level_dbm: level / k,
                toa_error_mean_m: mean,
                toa_error_std_m: (sum_sq / k - mean * mean).max(0.0).sqrt(),
                loss: lost as f64 / (n + lost).max(1) as f64,
            }
        })
        .collect()
}
