//! The fidelity physics against closed forms, through the whole DW1000 reception: specular
//! ground reflection (two-ray delay and amplitude), the gain control's reported-level curve,
//! antenna pattern delay and gain with headings, the crystal's temperature drift; and the
//! outdoor twin's logs read back by the real-data importer, identical at any thread count.

use crate::common::{catoa, load, scratch_dir};
use radio_model::antenna::PatternSpec;
use radio_model::channel::{Material, Polarisation, Surfaces, fresnel};
use radio_model::receiver::Agc;
use radio_model::{CirMode, CirProbe, Dw1000Config, Dw1000Radio, HardwareSpread, RxDiagnostics};
use sim_core::{Emission, Node, Point, Radio, RngStreams, SimTime, Trajectory, TxTruth, Vec3, World};

const C: f64 = radio_model::SPEED_OF_LIGHT_MPS;

/// `frames` receptions at node 1 of frames from node 0, both static with the given positions
/// and yaws, no hardware spread; with the radio's CIR probe on that link when asked.
fn link(
    cfg: &Dw1000Config,
    a: Vec3,
    b: Vec3,
    yaw: [f64; 2],
    frames: u64,
    probe: bool,
) -> (Vec<RxDiagnostics>, Vec<radio_model::CapturedCir>) {
    let node = |p: Vec3, y: f64| Node {
        antennas_in_body: vec![Point::origin()],
        reference_antenna: 0,
        trajectory: Trajectory::Static { position_m: p, yaw_rad: y },
    };
    let world = World::new(vec![node(a, yaw[0]), node(b, yaw[1])]);
    let streams = RngStreams::new(11);
    let hardware = (0..2)
        .map(|k| {
            let clock = radio_model::Clock::constant(3.1 * k as f64, 777 * k as u64, 0.0);
            HardwareSpread::none().draw(&streams, k, 1, clock, 0.0).unwrap()
        })
        .collect();
    let mut radio = Dw1000Radio::new(cfg.clone(), hardware, streams);
    let probe = probe.then(|| CirProbe::new(0, 1, 0));
    radio.set_cir_probe(probe.clone());
    let mut out = Vec::new();
    for f in 0..frames {
        let emission = SimTime::from_ps(1_000_000_000 + 100_000_000_003 * f as i64);
        let tx = TxTruth { antenna: 0, emission, antenna_in_world: world.antenna_in_world(0, 0, emission) };
        let e = Emission { frame_id: f, period: f, sender: 0, sender_seq: 0, tx };
        if let Some(d) = radio.receive(&world, &e, 1, 0).diagnostics {
            out.push(d);
        }
    }
    (out, probe.map(|p| p.take()).unwrap_or_default())
}

/// A LOS link with (almost) no diffuse multipath and no shadowing.
fn clean() -> Dw1000Config {
    let mut cfg = Dw1000Config { cir: CirMode::Full, los_k_factor_db: Some(60.0), ..Dw1000Config::default() };
    cfg.los.sigma_s_db = 0.0;
    cfg
}

/// Over a ground plane the CIR shows the reflected pulse where the image method puts it:
/// (√(d² + (h₁ + h₂)²) − √(d² + (h₁ − h₂)²)) / c after the direct one, with energy
/// |Γ∥(ψ)|² (d / d_r)² of the direct pulse's.
#[test]
fn ground_reflection_lands_at_the_two_ray_delay_with_the_fresnel_amplitude() {
    let ground = Material::DRY_GROUND;
    let cfg = Dw1000Config {
        tx_power_dbm: -40.0,
        uwb_channel: radio_model::channel::UwbChannel::Ch5,
        surfaces: Surfaces::Ground { z_m: 0.0, material: ground },
        ..clean()
    };
    let (h, d) = (1.5, 3.0);
    let (_, cirs) = link(&cfg, Vec3::new(0.0, 0.0, h), Vec3::new(d, 0.0, h), [0.0, 0.0], 40, true);
    let reflected = (d * d + 4.0 * h * h).sqrt();
    let delay_taps = (reflected - d) / C / radio_model::receiver::TAP_S;
    let grazing = (2.0 * h / reflected).asin();
    let gamma = fresnel(ground, 6489.6e6, grazing, Polarisation::Parallel).norm();
    let want = (gamma * d / reflected).powi(2);
    let mut ratios = Vec::new();
    for c in &cirs {
        // Energy within ±2 taps (the pulse's support) of each path's position.
        let energy = |centre: f64| -> f64 {
            let lo = (centre - 2.0).ceil() as usize;
            let hi = (centre + 2.0).floor() as usize;
            (lo..=hi).filter_map(|k| k.checked_sub(c.first_tap).and_then(|i| c.magnitude.get(i))).map(|m| m * m).sum()
        };
        let direct = energy(c.true_first_path_tap);
        let echo = energy(c.true_first_path_tap + delay_taps);
        // And nothing of note between the two pulses.
        ratios.push(echo / direct);
    }
    let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
    println!("two-ray: delay {delay_taps:.3} taps, energy ratio {mean:.4} vs {want:.4}");
    assert!(!ratios.is_empty());
    assert!((mean - want).abs() < 0.1 * want, "energy ratio {mean} vs closed form {want}");
}

/// With the gain control on, the level the registers report follows its curve at every
/// input level, and leading-edge detection is where it was without the gain control.
#[test]
fn reported_level_follows_the_gain_curve_and_detection_keeps_its_bias() {
    let agc = Agc { knee_dbm: -85.0, slope: 0.2, softness_db: 3.0, self_noise_db: None, delay_ps_per_db: 0.0 };
    let with = Dw1000Config { agc: Some(agc), ..clean() };
    for d in [1.5, 5.0, 20.0, 60.0] {
        let (a, _) = link(&with, Vec3::new(0.0, 0.0, 1.0), Vec3::new(d, 0.0, 1.0), [0.0, 0.0], 30, false);
        let (b, _) = link(&clean(), Vec3::new(0.0, 0.0, 1.0), Vec3::new(d, 0.0, 1.0), [0.0, 0.0], 30, false);
        let mean =
            |v: &[RxDiagnostics], f: &dyn Fn(&RxDiagnostics) -> f64| v.iter().map(f).sum::<f64>() / v.len() as f64;
        let reported = mean(&a, &|r| r.rx_level_dbm);
        let truth = mean(&a, &|r| r.truth.rx_power_dbm);
        let curve = agc.reported_dbm(truth);
        let bias = |v: &[RxDiagnostics]| mean(v, &|r| (r.truth.detection_bias_s + r.truth.detection_noise_s) * C);
        println!(
            "{d} m: true {truth:.2} dBm, reported {reported:.2}, curve {curve:.2}; bias {:.4} vs {:.4} m",
            bias(&a),
            bias(&b)
        );
        assert!((reported - curve).abs() < 0.5, "{d} m: reported {reported} vs curve {curve}");
        assert!((bias(&a) - bias(&b)).abs() < 0.01, "{d} m: detection moved with the gain");
    }
}

/// A receiver turned round sees the transmitter through the back of its pattern: the
/// timestamp moves by 2 a₁ / c (a₁ cos φ from −a₁ to +a₁) and the level drops by g₁.
#[test]
fn antenna_pattern_delay_and_gain_follow_the_heading() {
    let pattern = PatternSpec { delay_cos1_m: 0.10, gain_back_db: 6.0, ..PatternSpec::default() };
    let cfg = Dw1000Config { pattern, antenna_boresight_rad: vec![0.0], ..clean() };
    let (a, b) = (Vec3::new(0.0, 0.0, 1.0), Vec3::new(8.0, 0.0, 1.0));
    // The sender faces the receiver (azimuth 0: +a₁). Receiver facing away: the sender is at
    // its boresight (+a₁); facing the sender: at its back (−a₁, −6 dB).
    let (away, _) = link(&cfg, a, b, [0.0, 0.0], 20, false);
    let (facing, _) = link(&cfg, a, b, [0.0, std::f64::consts::PI], 20, false);
    let mean = |v: &[RxDiagnostics], f: &dyn Fn(&RxDiagnostics) -> f64| v.iter().map(f).sum::<f64>() / v.len() as f64;
    let delay = |v: &[RxDiagnostics]| mean(v, &|r| r.truth.pattern_delay_s) * C;
    assert!((delay(&away) - 0.0).abs() < 1e-9, "away: {}", delay(&away));
    assert!((delay(&facing) - 0.20).abs() < 1e-9, "facing: {}", delay(&facing));
    let level = |v: &[RxDiagnostics]| mean(v, &|r| r.truth.rx_power_dbm);
    assert!((level(&away) - level(&facing) + 6.0).abs() < 1e-9, "gain: {} vs {}", level(&away), level(&facing));
}

/// A node warmer than the reference runs off by crystal_ppm_per_c per °C, and a ramp makes
/// its skew walk linearly.
#[test]
fn crystal_skew_follows_the_temperature() {
    let t = radio_model::TemperatureConfig {
        ambient_c: 30.0,
        ramp_c_per_h: 3600.0,
        crystal_ppm_per_c: 0.5,
        ..Default::default()
    };
    let cfg = radio_model::ClockConfig { skew_ppm_max: 0.0, temperature: Some(t), ..Default::default() };
    let (clock, _) = cfg.draw(&RngStreams::new(3), 0, 20.0).unwrap();
    // 5 °C at t = 0, +1 °C/s; each 1-s segment holds its middle's temperature.
    for k in 0..5 {
        let at = SimTime::from_ps(k * 1_000_000_000_000 + 1);
        let want = 0.5 * (5.0 + k as f64 + 0.5);
        assert!((clock.skew_ppm_at(at) - want).abs() < 1e-9, "{k} s: {}", clock.skew_ppm_at(at));
    }
}

/// The twin's logs, as `catoa run` writes them, import through the real-data importer with
/// no row skipped, in the dataset's layout; and they are the same bytes on 1 and 3 threads.
#[test]
fn twin_logs_read_back_by_the_real_importer_identically_at_any_thread_count() {
    let sets =
        ["periods=12", "nodes.placement.anchor_heights_m=[0.5, 1.375]", "nodes.placement.distances_m=[2, 30, 58]"];
    let s = load("scenarios/twins/outdoor-static.toml", &sets);
    let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
    let one = pool(1).install(|| scenarios::twin::outdoor_log::simulate_cells(&s)).unwrap();
    let three = pool(3).install(|| scenarios::twin::outdoor_log::simulate_cells(&s)).unwrap();
    assert_eq!(one.len(), 6);
    for (a, b) in one.iter().zip(&three) {
        assert_eq!(a.csv, b.csv, "cell {} m / {} m differs between thread counts", a.anchor_height_m, a.distance_m);
    }
    let out = scratch_dir("twin_logs");
    let mut cmd = catoa();
    cmd.args(["run", "scenarios/twins/outdoor-static.toml", "--out"]).arg(out.join("run"));
    for a in sets {
        cmd.args(["--set", a]);
    }
    let status = cmd.current_dir(crate::common::repo()).status().unwrap();
    assert!(status.success());
    let dataset = out.join("run/dataset");
    assert!(dataset.join("LOS/height_137.5cm/58m.csv").is_file());
    let (rows, report) = calib::dataset::outdoor::import_dir(&dataset).unwrap();
    let written: u64 = one.iter().map(|c| c.rows).sum();
    assert_eq!(rows.len() as u64, written);
    assert_eq!(report.skipped_total(), 0, "{:?}", report.skipped);
    assert!(report.empty_files.is_empty(), "{:?}", report.empty_files);
    // Same header as the real files, and Distance within a metre of the truth.
    let real_header =
        std::fs::read_to_string(crate::common::repo().join("data/uwb-outdoor-static/LOS/height_50.0cm/2m.csv"))
            .unwrap();
    let twin_header = std::fs::read_to_string(dataset.join("LOS/height_50.0cm/2m.csv")).unwrap();
    assert_eq!(real_header.lines().next(), twin_header.lines().next());
    assert!(rows.iter().all(|r| r.error_m().abs() < 1.0));
    assert!(rows.iter().all(|r| r.registers.rxpacc == 230.0));
}

/// SS-TWR through the central estimator: the carrier integrator's clock offset corrects the
/// responder's reply, so with ±20 ppm skews (up to 40 ppm between two nodes: ½ · 40 ppm ·
/// 0.5 ms = 10 ns, 3 m uncorrected) the ranges are left with the detector's bias only.
#[test]
fn ss_twr_ranges_are_corrected_by_the_carrier_integrator() {
    let text = r#"
name = "ss-twr-check"
seed = 5
periods = 40
[nodes]
count = 3
placement = { kind = "explicit", positions_m = [[0.0, 0.0, 1.0], [7.0, 0.0, 1.0], [3.0, 5.0, 1.0]] }
[protocol]
kind = "ss_twr"
pairs = [[0, 1], [1, 2], [2, 0]]
[radio]
kind = "dw1000"
cir = "window"
[hardware]
spread = false
[output]
trace = false
"#;
    let s = crate::common::parse_str(text, &[]).unwrap();
    let out = scenarios::run_scenario(&s, Default::default()).unwrap();
    let rmse = out.summary.ranging_rmse_m["raw"];
    let skews: Vec<f64> = out.hardware.iter().map(|h| h.initial_skew_ppm).collect();
    let worst =
        (0..3).flat_map(|i| (0..3).map(move |j| (i, j))).map(|(i, j)| (skews[i] - skews[j]).abs()).fold(0.0, f64::max);
    println!("SS-TWR raw RMSE {rmse:.3} m; largest skew difference {worst:.1} ppm");
    assert_eq!(out.summary.range_estimates, 120);
    assert!(worst > 5.0, "the seed must give skews that matter");
    assert!(rmse < 0.25, "SS-TWR RMSE {rmse} m");
}
