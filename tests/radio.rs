//! The DW1000 radio model: bias from detection, APS011 and no-bias models, full and window
//! CIRs, loss, fading, hardware spread, raw ranging at the paper's scale.

use crate::common::{load, parse_str};
use radio_model::characterise::bias_sweep;
use radio_model::receiver::{Registers, aps011};
use radio_model::{BiasModel, CirMode, Dw1000Config, SPEED_OF_LIGHT_MPS};
use scenarios::run_scenario;
use sim_core::{RngStreams, TxTruth};

fn spearman(a: &[f64], b: &[f64]) -> f64 {
    let rank = |v: &[f64]| {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
        let mut r = vec![0.0; v.len()];
        for (k, &i) in idx.iter().enumerate() {
            r[i] = k as f64;
        }
        r
    };
    let (ra, rb) = (rank(a), rank(b));
    let n = a.len() as f64;
    let d2: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - y).powi(2)).sum();
    1.0 - 6.0 * d2 / (n * (n * n - 1.0))
}

const DISTANCES: [f64; 9] = [1.0, 2.0, 4.0, 8.0, 15.0, 25.0, 35.0, 48.0, 60.0];

/// Strong signals read early, weak ones late, and the swing over −61…−95 dBm is within a
/// factor 2 of APS011's at 64 MHz PRF (−11.0 to +8.6 cm: 19.6 cm). Nothing in the model
/// looks the bias up: it comes from where the threshold crosses the sampled pulse.
#[test]
fn lde_bias_emerges_with_an_aps011_like_span() {
    let points = bias_sweep(&Dw1000Config::default(), &DISTANCES, 20, 20, 5);
    let level: Vec<f64> = points.iter().map(|p| p.rx_level_dbm).collect();
    let error: Vec<f64> = points.iter().map(|p| p.toa_error_mean_m).collect();
    for p in &points {
        println!(
            "{:5.1} m {:7.2} dBm {:+.3} m ± {:.3}",
            p.distance_m, p.rx_level_dbm, p.toa_error_mean_m, p.toa_error_std_m
        );
    }
    assert!(spearman(&level, &error) < -0.9, "error must fall as the level rises");
    let strongest = &points[0];
    let weakest = points.last().unwrap();
    assert!(strongest.toa_error_mean_m < -0.05, "strong reads early: {}", strongest.toa_error_mean_m);
    assert!(weakest.toa_error_mean_m > 0.05, "weak reads late: {}", weakest.toa_error_mean_m);
    assert!(weakest.rx_level_dbm < -92.0 && strongest.rx_level_dbm > -66.0, "the sweep spans the APS011 levels");
    let span = weakest.toa_error_mean_m - strongest.toa_error_mean_m;
    let aps = 0.086 - (-0.110);
    assert!(span > aps / 2.0 && span < 2.0 * aps, "span {span} m vs APS011 {aps} m");
}

/// The APS011 model puts its table's bias on every timestamp (per true level).
#[test]
fn aps011_model_reproduces_its_table() {
    let cfg = Dw1000Config { bias_model: BiasModel::Aps011, ..Dw1000Config::default() };
    for p in bias_sweep(&cfg, &DISTANCES, 10, 20, 6) {
        let table = aps011::range_bias_m(cfg.prf, p.true_level_dbm);
        assert!(
            (p.toa_error_mean_m - table).abs() < 0.003,
            "{} dBm: {} vs table {table}",
            p.true_level_dbm,
            p.toa_error_mean_m
        );
    }
}

/// Every reception of `frames` frames over a static link of `d` metres per realisation seed.
fn receptions(cfg: &Dw1000Config, d: f64, seeds: std::ops::Range<u64>, frames: u64) -> Vec<radio_model::RxDiagnostics> {
    radio_model::characterise::static_link_receptions(cfg, d, seeds, frames)
}

/// With no spread and no bias model, the ToA error is the CRLB noise of the first-path SNR:
/// σ = 1 / (2π β √(2 SNR)), β = 1/(√12 W) for the cos² pulse of half width W = 2 ns.
#[test]
fn no_bias_model_noise_matches_the_snr() {
    let cfg = Dw1000Config { bias_model: BiasModel::None, ..Dw1000Config::default() };
    let beta = 1.0 / (12f64.sqrt() * 2e-9);
    for d in [3.0, 20.0, 60.0] {
        let rx = receptions(&cfg, d, 0..20, 200);
        let z: Vec<f64> = rx
            .iter()
            .filter(|r| r.registers.is_some())
            .map(|r| {
                let snr = 10f64.powf(r.truth.fp_snr_db / 10.0);
                let sigma = 1.0 / (std::f64::consts::TAU * beta * (2.0 * snr).sqrt());
                assert_eq!(r.truth.detection_bias_s, 0.0);
                r.truth.detection_noise_s / sigma
            })
            .collect();
        let n = z.len() as f64;
        let mean = z.iter().sum::<f64>() / n;
        let sd = (z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
        assert!(n > 3900.0, "{d} m: only {n} detections");
        assert!((sd - 1.0).abs() < 0.05 && mean.abs() < 0.05, "{d} m: standardised error mean {mean}, sd {sd}");
    }
}

/// Two-sample Kolmogorov–Smirnov statistic (ties, common in integer registers, are stepped
/// over together so they do not inflate it).
fn ks(a: &mut [f64], b: &mut [f64]) -> f64 {
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    let (mut i, mut j, mut d) = (0, 0, 0.0f64);
    while i < a.len() && j < b.len() {
        let v = a[i].min(b[j]);
        while i < a.len() && a[i] == v {
            i += 1;
        }
        while j < b.len() && b[j] == v {
            j += 1;
        }
        d = d.max((i as f64 / a.len() as f64 - j as f64 / b.len() as f64).abs());
    }
    d
}

/// Reads one number out of a reception.
type Field = dyn Fn(&radio_model::RxDiagnostics, &Registers) -> f64;

/// The window fast path draws what it does not compute from the exact distributions, so
/// ToA error and registers agree in distribution with the full accumulator on fixed links.
#[test]
fn full_and_window_cir_agree_in_distribution() {
    let full = Dw1000Config { cir: CirMode::Full, ..Dw1000Config::default() };
    let window = Dw1000Config { cir: CirMode::Window, ..Dw1000Config::default() };
    for d in [3.0, 15.0, 45.0] {
        let a = receptions(&full, d, 0..10, 300);
        let b = receptions(&window, d, 0..10, 300);
        let field = |v: &[radio_model::RxDiagnostics],
                     f: &dyn Fn(&radio_model::RxDiagnostics, &Registers) -> f64|
         -> Vec<f64> { v.iter().filter_map(|r| r.registers.map(|g| f(r, &g))).collect() };
        let n = a.len().min(b.len()) as f64;
        // 1 % KS critical value for two samples of n: 1.63 √(2/n).
        let critical = 1.63 * (2.0 / n).sqrt();
        let checks: [(&str, &Field); 7] = [
            ("ToA error", &|r, _| r.truth.detection_bias_s + r.truth.detection_noise_s),
            ("FP_INDEX", &|_, g| g.fp_index as f64),
            ("FP_AMPL2", &|_, g| g.fp_ampl2 as f64),
            ("STD_NOISE", &|_, g| g.std_noise as f64),
            ("MAX_NOISE", &|_, g| g.max_noise as f64),
            ("CIR_PWR", &|_, g| g.cir_pwr as f64),
            ("RX level", &|r, _| r.rx_level_dbm),
        ];
        for (name, f) in checks {
            let (mut x, mut y) = (field(&a, f), field(&b, f));
            let stat = ks(&mut x, &mut y);
            assert!(stat < critical, "{d} m {name}: KS {stat:.3} ≥ {critical:.3}");
        }
    }
}

/// MAX_NOISE is what Decawave's driver reports under that name: LDE_THRESH, the threshold
/// the detector found the first path against (docs/physics.md §3). So it is the detector's
/// rule applied to the reported noise, max(NTM × STD_NOISE, PMULT × peak noise) ≥
/// NTM × STD_NOISE, and the first tap it accepts, ⌊FP_INDEX⌋ + 1 (FP_AMPL3), is at or above
/// it, as in all 34 414 rows of the outdoor logs. With PMULT = 0 it is NTM × STD_NOISE.
#[test]
fn max_noise_is_the_detectors_threshold() {
    for pmult in [0.0, 1.5] {
        let mut cfg = Dw1000Config::default();
        cfg.lde.pmult = pmult;
        let ntm = cfg.lde.ntm;
        let rx = receptions(&cfg, 20.0, 0..10, 100);
        let regs: Vec<Registers> = rx.iter().filter_map(|r| r.registers).collect();
        assert!(regs.len() > 900, "{} detections", regs.len());
        for g in &regs {
            // Registers are rounded to integers: half an LSB each side.
            let (thr, std) = (g.max_noise as f64, g.std_noise as f64);
            assert!(thr + 0.5 >= ntm * (std - 0.5), "MAX_NOISE {thr} below NTM × STD_NOISE {std}");
            if pmult == 0.0 {
                assert!(thr - 0.5 <= ntm * (std + 0.5), "MAX_NOISE {thr} above NTM × STD_NOISE {std}");
            }
            assert!(g.fp_ampl3 + 1 >= g.max_noise, "FP_AMPL3 {} below the threshold {thr}", g.fp_ampl3);
        }
    }
}

/// docs/physics.md §3d, each constant against the same receptions without it:
/// - a locked sampling phase without noise makes a static link's detection the same on every
///   frame (free-running, the sub-tap phase moves the detector's interpolation error);
/// - the stamp jitter is the only extra draw, so the ToA errors differ by σ·z: their
///   difference has sd σ;
/// - the read-out noise leaves the accumulator as it was, so 20 lg of FP_AMPL2 (10 lg of
///   CIR_PWR) against the noiseless register has sd σ (dB).
#[test]
fn sampling_phase_stamp_jitter_and_register_noise() {
    let quiet = Dw1000Config { noise_dbm: -200.0, ..Dw1000Config::default() };
    let toa = |r: &radio_model::RxDiagnostics| r.truth.detection_bias_s + r.truth.detection_noise_s;
    let spread = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
    };
    let errors = |cfg: &Dw1000Config| -> Vec<f64> {
        receptions(cfg, 20.0, 3..4, 200).iter().filter(|r| r.registers.is_some()).map(toa).collect()
    };
    let free = errors(&quiet);
    let locked = errors(&Dw1000Config { sampling_phase_taps: Some(0.3), ..quiet.clone() });
    assert!(free.len() > 190 && locked.len() > 190);
    assert!(spread(&free) > 5e-12, "free-running sampling: ToA error sd {:e} s", spread(&free));
    assert!(spread(&locked) < 1e-13, "locked sampling: ToA error sd {:e} s", spread(&locked));

    let base = Dw1000Config::default();
    let sigma_s = 100e-12;
    let a = receptions(&base, 20.0, 0..10, 100);
    let b = receptions(&Dw1000Config { stamp_jitter_s: sigma_s, ..base.clone() }, 20.0, 0..10, 100);
    let diff: Vec<f64> = a
        .iter()
        .zip(&b)
        .filter(|(x, y)| x.registers.is_some() && y.registers.is_some())
        .map(|(x, y)| toa(y) - toa(x))
        .collect();
    assert!(diff.len() > 900);
    let sd = spread(&diff);
    assert!((sd / sigma_s - 1.0).abs() < 0.06, "jitter sd {sd:e} s against {sigma_s:e}");

    // A register's read-out noise in dB against the noiseless one: `per_decade` 20 for an
    // amplitude (FP_AMPL2), 10 for a power (CIR_PWR).
    let noise_db = 1.5;
    let read_out = |cfg: Dw1000Config, register: fn(&Registers) -> f64, per_decade: f64, name: &str| {
        let c = receptions(&cfg, 20.0, 0..10, 100);
        let db: Vec<f64> = a
            .iter()
            .zip(&c)
            .filter_map(|(x, y)| Some((register(&x.registers?), register(&y.registers?))))
            .map(|(x, y)| per_decade * (y / x).log10())
            .collect();
        let sd = spread(&db);
        assert!(
            db.len() > 900 && (sd / noise_db - 1.0).abs() < 0.06,
            "{name} read-out noise {sd} dB against {noise_db}"
        );
    };
    read_out(Dw1000Config { fp_ampl_noise_db: noise_db, ..base.clone() }, |g| g.fp_ampl2 as f64, 20.0, "FP_AMPL2");
    read_out(Dw1000Config { cir_pwr_noise_db: noise_db, ..base.clone() }, |g| g.cir_pwr as f64, 10.0, "CIR_PWR");
}

/// Below sensitivity the LDE finds nothing and the frame is lost; the extra loss
/// probability drops detected frames on top.
#[test]
fn frames_are_lost_below_sensitivity_and_by_probability() {
    // 600 m: −114 dBm before shadowing (σ 1.9 dB), sensitivity ≈ −103 dBm.
    let far = receptions(&Dw1000Config::default(), 600.0, 0..5, 100);
    assert!(far.iter().all(|r| r.registers.is_none()), "600 m must be below sensitivity");
    let cfg = Dw1000Config { extra_loss_probability: 0.3, ..Dw1000Config::default() };
    let near = receptions(&cfg, 5.0, 0..10, 200);
    let lost = near.iter().filter(|r| r.registers.is_none()).count() as f64 / near.len() as f64;
    // 2000 Bernoulli(0.3) draws: sd 0.010.
    assert!((lost - 0.3).abs() < 0.04, "lost {lost}");
}

fn circling(coherence: f64) -> Vec<f64> {
    // Node 1 circles node 0 at 6 m, 1 m/s: the distance never changes, only the fading can.
    // NLOS (CM4): no dominant direct path, so the multipath decides the detection.
    let text = format!(
        r#"name = "circling"
periods = 200
[nodes]
count = 2
placement = {{ kind = "explicit", positions_m = [[0.0, 0.0, 1.0], [6.0, 0.0, 1.0]] }}
[[nodes.motion]]
node = 1
kind = "circle"
center_m = [0.0, 0.0, 1.0]
radius_m = 6.0
speed_mps = 1.0
[radio]
kind = "dw1000"
coherence_distance_m = {coherence}
channel = {{ nlos_pairs = [[0, 1]] }}
[hardware]
spread = false
[output]
trace = false
"#
    );
    let s = parse_str(&text, &[]).unwrap();
    let out = run_scenario(&s, scenarios::RunOptions::default()).unwrap();
    out.samples.iter().map(|s| s.error_m()).collect()
}

/// A static link keeps its multipath (only noise changes); a moving link re-draws its
/// small-scale fading every coherence distance.
#[test]
fn moving_links_redraw_fading_static_ones_keep_it() {
    let sd = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
    };
    let frozen = sd(&circling(1e9));
    let fading = sd(&circling(0.05));
    println!("NLOS link circling at constant range: error sd {fading:.4} m re-drawn every 5 cm, {frozen:.4} m frozen");
    assert!(fading > 1.5 * frozen, "re-drawn fading {fading} vs frozen {frozen}");
}

/// The paper's warm-start geometry with the default spread: raw SM-NR RMSE 0.20–0.60 m
/// (paper 0.38 m), pooled over 12 rectangle sizes and 5 hardware draws so that no single
/// lucky network decides. The breakdown: the reference antennas' delay errors (drawn with
/// 1.2 ns σ per delay, ~36 cm of range each) dominate; what is left after removing them is the
/// receiver's level-dependent detection bias (±17 cm over 1–60 m, results/radio) and noise.
#[test]
#[ignore = "long reproduction: the reproduction suite runs it (README, \"Tests\")"]
fn warm_start_raw_rmse_is_at_the_papers_scale() {
    let (mut total, mut antenna, mut rest, mut n) = (0.0, 0.0, 0.0, 0usize);
    for seed in 1..=5u64 {
        for k in 1..=12 {
            let w = 1.1 * k as f64;
            let sets = [
                format!("seed={seed}"),
                format!("nodes.placement.width_m={w}"),
                format!("nodes.placement.height_m={}", 0.75 * w),
            ];
            let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
            let s = load("tests/scenarios/warm-start-raw.toml", &sets);
            let out = run_scenario(&s, scenarios::RunOptions::default()).unwrap();
            let cfg_s = |t: u64| t as f64 * radio_model::TICK_S;
            // Per node: (true − configured) TX + RX delay of the reference antenna.
            let o: Vec<f64> = out
                .hardware
                .iter()
                .map(|h| {
                    h.tx_delay_s[0] - cfg_s(h.tx_delay_configured_ticks) + h.rx_delay_s[0]
                        - cfg_s(h.rx_delay_configured_ticks)
                })
                .collect();
            for smp in &out.samples {
                let delays_m = 0.5 * (o[smp.i] + o[smp.j]) * SPEED_OF_LIGHT_MPS;
                total += smp.error_m().powi(2);
                antenna += delays_m.powi(2);
                rest += (smp.error_m() - delays_m).powi(2);
                n += 1;
            }
        }
    }
    let rmse = (total / n as f64).sqrt();
    let antenna_rmse = (antenna / n as f64).sqrt();
    let rest_rmse = (rest / n as f64).sqrt();
    println!("warm-start raw RMSE {rmse:.3} m; antenna delays alone {antenna_rmse:.3} m; the rest {rest_rmse:.3} m");
    assert!((0.20..=0.60).contains(&rmse), "{rmse}");
    assert!(rest_rmse < 0.5 * antenna_rmse, "delays {antenna_rmse} m, the rest {rest_rmse} m");
    assert!(rest_rmse < 0.2, "detection bias and noise {rest_rmse} m");
}

/// Collects every reception of a run.
struct Collect(Vec<sim_core::RxRecord<scenarios::simulate::observe::Diag>>);
impl sim_core::Observer<scenarios::simulate::observe::Diag> for Collect {
    fn on_frame(
        &mut self,
        _f: &sim_core::Frame,
        _tx: &TxTruth,
        rx: &[sim_core::RxRecord<scenarios::simulate::observe::Diag>],
    ) {
        self.0.extend_from_slice(rx);
    }
}

/// Registers are recorded on every antenna, and the truth's parts add up to the timestamp's
/// actual error (to the tick quantisation).
#[test]
fn every_antenna_has_registers_and_the_error_parts_add_up() {
    let s = load("tests/scenarios/warm-start-raw.toml", &["periods=5"]);
    let streams = RngStreams::new(s.seed);
    let world = scenarios::scenario::build::world(&s, &streams).unwrap();
    let protocol = scenarios::scenario::build::protocol_of(&s.protocol).unwrap();
    let mut radio = scenarios::scenario::build::radio(&s, &streams, 1.0).unwrap();
    let mut seen = Collect(Vec::new());
    sim_core::run(&world, &mut radio, &protocol, s.periods, &mut seen).unwrap();
    let hardware = radio.hardware().to_vec();
    assert_eq!(seen.0.len(), 5 * 5 * 3 * 4, "5 periods × 5 frames × 3 receivers × 4 antennas");
    for r in &seen.0 {
        let d = r.diagnostics.expect("the DW1000 radio reports diagnostics");
        let g = d.registers.expect("every antenna hears every frame at these ranges");
        assert!(g.rxpacc == 120 && g.std_noise > 0 && g.cir_pwr > 0);
        let hw = &hardware[r.receiver];
        let ts = r.rx_timestamp.unwrap();
        let truth_ticks = hw.clock.device_ticks(radio_model::FineTime::exact(r.arrival));
        let measured =
            radio_model::wrapping_delta(ts + hw.rx_delay_configured_ticks, truth_ticks.0) as f64 - truth_ticks.1;
        let t = d.truth;
        let parts = (t.antenna_delay_error_s
            + hw.rx_delay_configured_ticks as f64 * radio_model::TICK_S
            + t.detection_bias_s
            + t.detection_noise_s)
            / radio_model::TICK_S;
        // ±½ tick of quantisation, ±1 ps of the trace's whole-ps arrival (0.06 tick).
        assert!(
            (measured - parts).abs() < 0.6,
            "node {} antenna {}: {measured} vs {parts} ticks",
            r.receiver,
            r.antenna
        );
    }
}

/// Same seed, same DW1000 run, for any thread count (the CLI, trace included).
#[test]
fn dw1000_runs_are_deterministic() {
    let dir = crate::common::scratch_dir("dw1000_determinism");
    for (name, threads) in [("a", "1"), ("b", "2")] {
        let run = crate::common::catoa()
            .arg("run")
            .arg(crate::common::scenario_path("tests/scenarios/warm-start-raw.toml"))
            .args(["--out", dir.join(name).to_str().unwrap(), "--set", "output.trace=true", "--set", "periods=30"])
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    }
    for f in ["summary.json", "trace.csv", "antennas.csv"] {
        assert!(
            std::fs::read(dir.join("a").join(f)).unwrap() == std::fs::read(dir.join("b").join(f)).unwrap(),
            "{f} differs"
        );
    }
}
