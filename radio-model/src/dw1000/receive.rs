//! One reception, in the order the chip works: the link budget, the CIR accumulator, the
//! noise statistics, leading-edge detection, the registers, the RX timestamp. Each stage draws
//! from the reception's own stream in this order, which is part of the contract
//! (`catoa-rng-v1`: same seed, same bytes).

use super::db_to_power;
use super::{
    Dw1000Radio, FIRST_PATH_BASE_TAP, NOISE_GUARD_TAPS, POWER_AFTER, POWER_BEFORE, PROFILE_LEAD, RxDiagnostics,
    RxTruth, Scratch, WINDOW_AFTER, WINDOW_BEFORE,
};
use crate::channel::path_loss_db;
use crate::clock::FineTime;
use crate::propagation::{SPEED_OF_LIGHT_MPS, arrival_time};
use crate::receiver::accumulator::{add_noise_and_quantise, magnitude, render, saturate};
use crate::receiver::lde::Detection;
use crate::receiver::{LdeParams, Registers, TAP_S, aps011};
use crate::{BiasModel, CirMode};
use num_complex::Complex64;
use rand::RngExt;
use rand_distr::{Distribution, Gamma, StandardNormal};
use sim_core::{Emission, NodeId, Reception, World, key};

/// The reception's stream.
type Rng = sim_core::rng::StreamRng;

/// What arrives: level, accumulated amplitude, noise, and where the first path falls.
struct Budget {
    arrival: FineTime,
    los: bool,
    rx_power_dbm: f64,
    /// Accumulated amplitude of a unit ray over RXPACC symbols.
    amplitude: f64,
    /// Accumulated noise per tap (σ of each complex component's magnitude scale).
    sigma: f64,
    /// The arrival at the antenna's RX delay: the instant the chip stamps.
    at_stamp_unit: FineTime,
    /// The true first path on the tap grid.
    fp_true: f64,
    /// Both antennas' pattern delay on the direct path, s.
    pattern_delay_s: f64,
    /// What the gain control sees: the coherent sum of every ray, dBm.
    input_dbm: f64,
}

/// The taps the accumulator rendered (all of them, or the window around the first path).
struct Cir {
    start: usize,
    end: usize,
}

/// The link's key in `Dw1000Radio::links` (reciprocal: the lower antenna first).
fn link_id(tx: (NodeId, usize), rx: (NodeId, usize)) -> (NodeId, usize, NodeId, usize) {
    let (a, b) = if tx <= rx { (tx, rx) } else { (rx, tx) };
    (a.0, a.1, b.0, b.1)
}

impl Dw1000Radio {
    /// The whole reception of emission `e` on `receiver`'s `antenna`.
    /// Bring the link `e` travels to `receiver`'s `antenna` up to date (its realisation is
    /// drawn from the link's own streams, so the order of preparation does not matter).
    pub(super) fn prepare(&mut self, world: &World, e: &Emission, receiver: NodeId, antenna: usize) {
        let arrival = arrival_time(world, e, receiver, antenna);
        self.link(world, (e.sender, e.tx.antenna), (receiver, antenna), arrival.t);
    }

    /// The whole reception, on a prepared link, in scratch `s`.
    pub(super) fn reception(
        &self,
        world: &World,
        e: &Emission,
        receiver: NodeId,
        antenna: usize,
        s: &mut Scratch,
    ) -> Reception<Option<RxDiagnostics>> {
        let budget = self.link_budget(world, e, receiver, antenna);
        let mut rng = self.streams.stream(&key!("rx", e.period, e.sender, e.sender_seq, receiver, antenna));
        let id = link_id((e.sender, e.tx.antenna), (receiver, antenna));
        let cir = self.accumulate(id, &budget, &mut rng, s);
        let (std_noise, max_noise) = self.noise_statistics(budget.sigma, &mut rng, s);
        let scale = self.self_noise_scale(std_noise, &budget);
        let (std_noise, max_noise) = (std_noise * scale, max_noise * scale);
        let (detection, clean_detection) = self.detect(e, receiver, antenna, &cir, std_noise, max_noise, &budget, s);
        let hw = &self.hardware[receiver];
        let rays = &self.links[&id].rays;
        // First-path SNR: the direct ray's accumulated energy against the per-tap noise.
        let fp_energy = rays.first().filter(|r| r.delay_ns == 0.0).map_or(0.0, |r| r.amplitude.norm_sqr())
            * budget.amplitude
            * budget.amplitude;
        let fp_snr = fp_energy / (budget.sigma * budget.sigma);
        let mut truth = RxTruth {
            los: budget.los,
            rx_power_dbm: budget.rx_power_dbm,
            fp_snr_db: 10.0 * fp_snr.log10(),
            antenna_delay_error_s: hw.rx_delay_at(antenna, budget.arrival.t.as_secs_f64())
                - hw.rx_delay_configured_ticks as f64 * crate::clock::TICK_S,
            detection_bias_s: f64::NAN,
            detection_noise_s: f64::NAN,
            pattern_delay_s: budget.pattern_delay_s,
            agc_delay_s: self.cfg.agc.map_or(0.0, |a| a.delay_s(budget.input_dbm)),
        };
        let lost_extra = self.cfg.extra_loss_probability > 0.0 && rng.random::<f64>() < self.cfg.extra_loss_probability;
        let Some(det) = detection.filter(|_| !lost_extra) else {
            let diag = RxDiagnostics {
                registers: None,
                rx_level_dbm: f64::NAN,
                fp_level_dbm: f64::NAN,
                clock_offset_ratio: f64::NAN,
                truth,
            };
            return Reception { arrival: budget.arrival.t, rx_device_ticks: None, diagnostics: Some(diag) };
        };
        let registers = self.registers(id, &det, &cir, std_noise, &budget, &mut rng, s);
        let mut error_s = self.timestamp_error_s(&registers, clean_detection, fp_snr, &budget, &mut truth, &mut rng);
        if self.cfg.stamp_jitter_s > 0.0 {
            // Counted with the detector's noise in the truth's split (docs/physics.md §3d).
            let z: f64 = StandardNormal.sample(&mut rng);
            let jitter_s = self.cfg.stamp_jitter_s * z;
            error_s += jitter_s;
            truth.detection_noise_s += jitter_s;
        }
        let error_s = error_s + truth.agc_delay_s;
        let hw = &self.hardware[receiver];
        let stamp = hw.clock.timestamp(budget.at_stamp_unit.plus_ps(error_s * 1e12));
        let a_db = self.cfg.prf.a_db();
        // Drawn last, so the stages before it keep their draws.
        let t = budget.arrival.t;
        let true_ratio = (1.0 + self.hardware[e.sender].clock.skew_ppm_at(t) * 1e-6)
            / (1.0 + self.hardware[receiver].clock.skew_ppm_at(t) * 1e-6)
            - 1.0;
        let noise_ppm = self.cfg.carrier_offset_noise_ppm;
        let clock_offset_ratio = if noise_ppm > 0.0 {
            let z: f64 = StandardNormal.sample(&mut rng);
            true_ratio + z * noise_ppm * 1e-6
        } else {
            true_ratio
        };
        let diag = RxDiagnostics {
            registers: Some(registers),
            rx_level_dbm: registers.rx_level_dbm(a_db),
            fp_level_dbm: registers.fp_level_dbm(a_db),
            clock_offset_ratio,
            truth,
        };
        Reception {
            arrival: budget.arrival.t,
            rx_device_ticks: Some(stamp.saturating_sub(hw.rx_delay_configured_ticks)),
            diagnostics: Some(diag),
        }
    }

    /// Path loss, shadowing and gains to the received level; the accumulated amplitude and
    /// noise; where the first path lands on the receiver's tap grid (64 ticks per tap).
    fn link_budget(&self, world: &World, e: &Emission, receiver: NodeId, antenna: usize) -> Budget {
        let arrival = arrival_time(world, e, receiver, antenna);
        let distance_m = (world.antenna_in_world(receiver, antenna, arrival.t) - e.tx.antenna_in_world).norm();
        let (los, shadowing_db, pattern_gain_db, pattern_delay_s, input_energy_ratio) = {
            let link = &self.links[&link_id((e.sender, e.tx.antenna), (receiver, antenna))];
            (link.los, link.shadowing_db, link.pattern_gain_db, link.pattern_delay_s, link.input_energy_ratio)
        };
        let params = if los { self.cfg.los } else { self.cfg.nlos };
        let hw = &self.hardware[receiver];
        let rx_power_dbm = self.cfg.tx_power_dbm + 2.0 * self.cfg.antenna_gain_dbi + pattern_gain_db
            - path_loss_db(params.pl0_db, params.n, distance_m)
            - shadowing_db
            + hw.rx_gain_offset_db[antenna];
        let input_dbm = rx_power_dbm + 10.0 * input_energy_ratio.log10();
        let gain = self.cfg.agc.map_or(1.0, |agc| db_to_power(agc.gain_db(input_dbm)).sqrt());
        let (amplitude, sigma) = super::accumulated(&self.cfg, rx_power_dbm, gain);
        let rx_delay_s = hw.rx_delay_at(antenna, arrival.t.as_secs_f64());
        let at_stamp_unit = arrival.plus_ps((rx_delay_s + pattern_delay_s) * 1e12);
        let (whole, frac) = hw.clock.device_ticks(at_stamp_unit);
        // Free-running sampling: the first path lands where the arrival falls on the tap grid
        // of the receiver's clock (64 ticks per tap). Timing recovery: at the locked phase; the
        // stamp still carries the arrival, since the chip knows its grid's offset (§3d).
        let fp_true = FIRST_PATH_BASE_TAP + self.cfg.sampling_phase_taps.unwrap_or(((whole % 64) as f64 + frac) / 64.0);
        Budget { arrival, los, rx_power_dbm, amplitude, sigma, at_stamp_unit, fp_true, pattern_delay_s, input_dbm }
    }

    /// Render the link's rays into the accumulator (saturating), add the accumulated noise and
    /// quantise; keep the clean and noisy magnitudes.
    fn accumulate(&self, id: (NodeId, usize, NodeId, usize), b: &Budget, rng: &mut Rng, s: &mut Scratch) -> Cir {
        let n_taps = s.taps.len();
        let rays = &self.links[&id].rays;
        let first_ray_taps = rays.first().map_or(0.0, |r| r.delay_ns / (TAP_S * 1e9));
        let (noisy, end) = match self.cfg.cir {
            CirMode::Full => (0..n_taps, n_taps),
            CirMode::Window => {
                let w0 = ((b.fp_true + first_ray_taps).floor() as usize).saturating_sub(WINDOW_BEFORE).min(n_taps);
                let w1 = (w0 + WINDOW_BEFORE + WINDOW_AFTER).min(n_taps);
                (w0..w1, w1)
            }
        };
        let start = noisy.start;
        s.clean[start..end].fill(Complex64::new(0.0, 0.0));
        render(&mut s.clean, rays, &self.pulse, b.fp_true, b.amplitude, end);
        for k in start..end {
            s.clean[k] = saturate(s.clean[k]);
            s.taps[k] = s.clean[k];
        }
        add_noise_and_quantise(&mut s.taps, noisy, b.sigma, rng);
        for k in start..end {
            s.mag[k] = magnitude(s.taps[k]);
            s.clean_mag[k] = magnitude(s.clean[k]);
        }
        Cir { start, end }
    }

    /// STD_NOISE and MAX_NOISE over the taps before the first path: measured on the full CIR,
    /// drawn from their exact distributions in window mode.
    fn noise_statistics(&self, sigma: f64, rng: &mut Rng, s: &Scratch) -> (f64, f64) {
        let noise_end = noise_end();
        match self.cfg.cir {
            CirMode::Full => {
                let w = &s.mag[..noise_end];
                let var = w.iter().map(|m| m * m).sum::<f64>() / w.len() as f64;
                (var.sqrt(), w.iter().copied().fold(0.0, f64::max))
            }
            CirMode::Window => {
                // Σ|n|² over k taps is σ²·Gamma(k, 1); the max of k Rayleigh magnitudes has
                // CDF (1 − e^{−x²/σ²})^k.
                let k = noise_end as f64;
                let g = Gamma::new(k, 1.0).map_or(k, |g| g.sample(rng));
                let u: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
                let max = sigma * (-(1.0 - u.powf(1.0 / k)).ln()).sqrt();
                (sigma * (g / k).sqrt(), max)
            }
        }
    }

    /// Leading-edge detection on the noisy CIR, and on the clean one (for the truth's split
    /// into bias and noise); the CIR probe sees the noisy one.
    #[allow(clippy::too_many_arguments)]
    fn detect(
        &self,
        e: &Emission,
        receiver: NodeId,
        antenna: usize,
        cir: &Cir,
        std_noise: f64,
        max_noise: f64,
        b: &Budget,
        s: &Scratch,
    ) -> (Option<Detection>, Option<Detection>) {
        let ntm = self.cfg.lde.ntm + self.hardware[receiver].ntm_offset[antenna];
        let lde = LdeParams { ntm, ..self.cfg.lde };
        let threshold = lde.threshold(std_noise, max_noise);
        let search = (noise_end().max(cir.start))..cir.end;
        let detection = lde.detect(&s.mag, search.clone(), threshold);
        let clean_detection = lde.detect(&s.clean_mag, search, threshold);
        if let Some(probe) = self.cir_probe.as_ref().filter(|p| p.matches(e.sender, receiver, antenna)) {
            probe.push(crate::cir_probe::CapturedCir {
                period: e.period,
                tx: e.sender,
                rx: receiver,
                rx_antenna: antenna,
                first_tap: cir.start,
                magnitude: s.mag[cir.start..cir.end].to_vec(),
                detected_first_path_tap: detection.as_ref().map(|d| d.fp_index),
                true_first_path_tap: b.fp_true,
                threshold,
            });
        }
        (detection, clean_detection)
    }

    /// The factor the receiver's self-noise puts on the accumulator's noise statistics: it adds
    /// to the thermal noise in quadrature (receiver::agc, docs/physics.md §3b), in what the
    /// chip reports and in the threshold its detector sets from them; b.sigma is the thermal
    /// part at the same gain.
    fn self_noise_scale(&self, std_noise: f64, b: &Budget) -> f64 {
        match self.cfg.agc.and_then(|a| a.self_noise_db) {
            Some(r) if std_noise > 0.0 => {
                let floor = b.sigma * db_to_power(r + b.input_dbm - self.cfg.noise_dbm).sqrt();
                (std_noise * std_noise + floor * floor).sqrt() / std_noise
            }
            _ => 1.0,
        }
    }

    /// The diagnostic registers of a detected frame. CIR_PWR sums the channel region after the
    /// detected first path; in window mode the part outside the noisy window is the link's
    /// noise-free energy there plus drawn noise and cross terms.
    #[allow(clippy::too_many_arguments)]
    fn registers(
        &self,
        id: (NodeId, usize, NodeId, usize),
        det: &Detection,
        cir: &Cir,
        std_noise: f64,
        b: &Budget,
        rng: &mut Rng,
        s: &Scratch,
    ) -> Registers {
        let n_taps = s.taps.len();
        let fp_index = (det.fp_index * 64.0).round().clamp(0.0, u16::MAX as f64) as u16;
        let floor = (fp_index as f64 / 64.0).floor() as usize;
        let p0 = floor.saturating_sub(POWER_BEFORE);
        let p1 = (floor + POWER_AFTER).min(n_taps);
        let mut power: f64 = (p0.max(cir.start)..p1.min(cir.end)).map(|k| s.taps[k].norm_sqr()).sum();
        if self.cfg.cir == CirMode::Window {
            // The cached profile is at one sub-tap phase; a band-limited tail's energy barely
            // depends on it.
            let profile = &self.links[&id].profile;
            let base = b.fp_true.floor() as i64 - PROFILE_LEAD as i64;
            let outside: Vec<(usize, usize)> = [(p0, p0.max(cir.start).min(p1)), (p1.min(cir.end).max(p0), p1)]
                .into_iter()
                .filter(|(a, z)| z > a)
                .collect();
            for (lo, hi) in outside {
                let cached: f64 =
                    (lo..hi).filter_map(|k| usize::try_from(k as i64 - base).ok().and_then(|r| profile.get(r))).sum();
                let signal = cached * b.amplitude * b.amplitude;
                let k = (hi - lo) as f64;
                let noise = Gamma::new(k, 1.0).map_or(k, |g| g.sample(rng)) * b.sigma * b.sigma;
                let z: f64 = StandardNormal.sample(rng);
                power += (signal + noise + z * (2.0 * signal).sqrt() * b.sigma).max(0.0);
            }
        }
        let reg = |x: f64| x.round().min(u16::MAX as f64) as u16;
        // Only the rendered taps: what lies beyond them is another reception's.
        let noise_db = self.cfg.fp_ampl_noise_db;
        let mut ampl = |k: usize| {
            let m = if (cir.start..cir.end).contains(&k) { s.mag[k] } else { 0.0 };
            if noise_db > 0.0 {
                let z: f64 = StandardNormal.sample(rng);
                reg(m * db_to_power(z * noise_db).sqrt())
            } else {
                reg(m)
            }
        };
        let (fp_ampl1, fp_ampl2, fp_ampl3) = (ampl(floor + 3), ampl(floor + 2), ampl(floor + 1));
        if self.cfg.cir_pwr_noise_db > 0.0 {
            let z: f64 = StandardNormal.sample(rng);
            power *= db_to_power(z * self.cfg.cir_pwr_noise_db);
        }
        Registers {
            fp_index,
            fp_ampl1,
            fp_ampl2,
            fp_ampl3,
            std_noise: reg(std_noise),
            max_noise: reg(det.threshold),
            cir_pwr: reg(power / 131_072.0),
            rxpacc: self.cfg.rxpacc,
        }
    }

    /// The timestamp's error against the true arrival, s: the reported FP_INDEX against the
    /// true first path (less the chip's fixed lead) for the LDE model, or the APS011 / no bias
    /// plus CRLB noise; the truth's bias and noise split filled in.
    fn timestamp_error_s(
        &self,
        registers: &Registers,
        clean_detection: Option<Detection>,
        fp_snr: f64,
        b: &Budget,
        truth: &mut RxTruth,
        rng: &mut Rng,
    ) -> f64 {
        let lead_s = -self.reference_lead_taps * TAP_S;
        let detected_error_s = (registers.fp_index as f64 / 64.0 - b.fp_true) * TAP_S + lead_s;
        if let Some(c) = clean_detection {
            truth.detection_bias_s = (c.fp_index - b.fp_true) * TAP_S + lead_s;
            truth.detection_noise_s = detected_error_s - truth.detection_bias_s;
        }
        let crlb_s = 1.0 / (std::f64::consts::TAU * self.pulse.rms_bandwidth_hz() * (2.0 * fp_snr).sqrt());
        match self.cfg.bias_model {
            BiasModel::Lde => detected_error_s,
            BiasModel::Aps011 | BiasModel::None => {
                let z: f64 = StandardNormal.sample(rng);
                let noise = if crlb_s.is_finite() { z * crlb_s } else { 0.0 };
                let bias = match self.cfg.bias_model {
                    BiasModel::Aps011 => aps011::range_bias_m(self.cfg.prf, b.rx_power_dbm) / SPEED_OF_LIGHT_MPS,
                    _ => 0.0,
                };
                truth.detection_bias_s = bias;
                truth.detection_noise_s = noise;
                bias + noise
            }
        }
    }
}

/// The end of the taps before the first path that the noise statistics read.
fn noise_end() -> usize {
    (FIRST_PATH_BASE_TAP as usize).saturating_sub(NOISE_GUARD_TAPS)
}
