//! The DW1000 radio: 802.15.4a channel per link, CIR accumulator, leading-edge detection,
//! registers, frame loss. The timestamp error *emerges* from detecting the first path on the
//! sampled, noisy CIR (`BiasModel::Lde`); APS011 and no-bias models are there to compare.

mod receive;

use crate::antenna::{AntennaPattern, PatternSpec, angles};
use crate::channel::{ChannelParams, Ray, Realization, Surfaces, UwbChannel, realize};
use crate::hardware::NodeHardware;
use crate::ideal::plan_delayed_tx;
use crate::receiver::accumulator::render;
use crate::receiver::{Agc, LdeParams, Prf, Pulse, Registers, TAP_S};
use num_complex::Complex64;
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use sim_core::{Emission, NodeId, Radio, Reception, RngStreams, TxNotBefore, TxPlan, World, key};
use std::collections::{HashMap, HashSet};

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
/// How the RX timestamp's error arises.
pub enum BiasModel {
    /// Timestamp from leading-edge detection on the CIR: the bias emerges.
    #[default]
    Lde,
    /// APS011's table of range bias against true received level, plus CRLB noise.
    Aps011,
    /// No bias: truth plus CRLB noise at the first-path SNR.
    None,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
/// How much of the CIR accumulator is simulated tap by tap.
pub enum CirMode {
    /// All accumulator taps with noise.
    #[default]
    Full,
    /// Noise only on a window around the first path; noise statistics and the rest of
    /// CIR_PWR drawn from their exact distributions.
    Window,
}

/// Which node pairs are NLOS.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LinkStates {
    /// Each pair not listed is NLOS with this probability (stream ("los", a, b)).
    pub nlos_probability: f64,
    /// Pairs declared NLOS / LOS, either order.
    pub nlos_pairs: HashSet<(NodeId, NodeId)>,
    /// Pairs declared LOS, either order.
    pub los_pairs: HashSet<(NodeId, NodeId)>,
}

/// Everything about the DW1000 radio that is the same for all nodes.
#[derive(Clone, Debug, PartialEq)]
pub struct Dw1000Config {
    /// Pulse repetition frequency.
    pub prf: Prf,
    /// Preamble symbols accumulated (RXPACC).
    pub rxpacc: u16,
    /// How much of the accumulator is simulated.
    pub cir: CirMode,
    /// How the timestamp error arises.
    pub bias_model: BiasModel,
    /// Transmit power, dBm.
    pub tx_power_dbm: f64,
    /// Gain of each antenna (TX and RX), dBi.
    pub antenna_gain_dbi: f64,
    /// Noise per tap and preamble symbol on the RX-level scale, dBm.
    pub noise_dbm: f64,
    /// Leading-edge detection.
    pub lde: LdeParams,
    /// Probability that a detected frame is dropped anyway.
    pub extra_loss_probability: f64,
    /// A moving link re-draws its small-scale fading every this much path travelled, m.
    pub coherence_distance_m: f64,
    /// Channel parameters of LOS links.
    pub los: ChannelParams,
    /// Channel parameters of NLOS links.
    pub nlos: ChannelParams,
    /// LOS links: the direct path carries this many dB more energy than all other rays
    /// together (a Rician K-factor; 802.15.4a's LOS sets give the direct ray no special
    /// weight, which leaves DW1000 first-path levels 7–10 dB under the RX level, the
    /// chip's own NLOS signature). `None` keeps the set as drawn.
    pub los_k_factor_db: Option<f64>,
    /// Which pairs are NLOS.
    pub links: LinkStates,
    /// Level at which the chip's fixed first-path offset makes the LDE read true, dBm:
    /// the detector's lead there is folded into the timestamp (as a manufacturer's
    /// calibration would), so only the level-dependent part remains.
    pub lde_reference_level_dbm: f64,
    /// The received pulse.
    pub pulse: crate::receiver::PulseShape,
    /// The UWB channel: its carrier sets the specular rays' phases and Fresnel coefficients
    /// (path loss and pulse width are set from it where the scenario is built).
    pub uwb_channel: UwbChannel,
    /// Deterministic reflectors (image method), added to the diffuse multipath.
    pub surfaces: Surfaces,
    /// Gain control and the reported-level compression; `None` keeps the accumulator linear.
    pub agc: Option<Agc>,
    /// Antenna gain and group delay against direction; the default is isotropic.
    pub pattern: PatternSpec,
    /// Boresight of each antenna as a yaw in the body frame, rad (shorter lists repeat 0).
    pub antenna_boresight_rad: Vec<f64>,
    /// Noise of the carrier recovery's clock offset estimate, ppm (1σ).
    pub carrier_offset_noise_ppm: f64,
    /// Where the accumulator's taps fall on the first path, as its sub-tap phase in [0, 1)
    /// (docs/physics.md §3d). `None`: the tap grid runs on the receiver's clock, so the phase
    /// is wherever the arrival falls and changes from frame to frame. `Some(φ)`: the
    /// receiver's timing recovery aligns its sampling to the signal, the phase is φ on every
    /// frame, and the timestamp carries the grid's own offset.
    pub sampling_phase_taps: Option<f64>,
    /// Timestamp jitter the accumulator does not see, s (1σ, per reception; 0: none).
    pub stamp_jitter_s: f64,
    /// Noise on each reported first-path amplitude (FP_AMPL1–3), dB (1σ, log-normal per
    /// register and reception; 0: none): the registers' own read-out noise, which the
    /// timestamp does not share.
    pub fp_ampl_noise_db: f64,
    /// Noise on the reported CIR_PWR, dB (1σ, log-normal, per reception; 0: none): the
    /// received level's read-out noise.
    pub cir_pwr_noise_db: f64,
}

impl Default for Dw1000Config {
    fn default() -> Self {
        Dw1000Config {
            prf: Prf::Mhz64,
            rxpacc: 120,
            cir: CirMode::Full,
            bias_model: BiasModel::Lde,
            tx_power_dbm: -14.3,
            antenna_gain_dbi: 0.0,
            noise_dbm: -108.0,
            lde: LdeParams::default(),
            extra_loss_probability: 0.0,
            coherence_distance_m: 0.05,
            los: hall_los(),
            nlos: ChannelParams::CM4,
            los_k_factor_db: Some(3.0),
            links: LinkStates::default(),
            lde_reference_level_dbm: -77.0,
            pulse: crate::receiver::PulseShape::CosSquared { half_width_s: 2e-9 },
            uwb_channel: UwbChannel::Ch2,
            surfaces: Surfaces::None,
            agc: None,
            pattern: PatternSpec::default(),
            antenna_boresight_rad: Vec::new(),
            carrier_offset_noise_ppm: 0.02,
            sampling_phase_taps: None,
            stamp_jitter_s: 0.0,
            fp_ampl_noise_db: 0.0,
            cir_pwr_noise_db: 0.0,
        }
    }
}

/// The default LOS set: CM3 multipath with free-space path loss at 3.9936 GHz (PL0 = 44.5 dB,
/// n = 2), as in a large open hall; receive levels then span ≈ −59 to −95 dBm over 1–60 m.
pub fn hall_los() -> ChannelParams {
    ChannelParams { pl0_db: 44.5, n: 2.0, ..ChannelParams::CM3 }
}

/// The nominal tap of the true first path (the DW1000 reports ≈ 745–750).
pub const FIRST_PATH_BASE_TAP: f64 = 745.0;
/// Taps before the first path used for the noise estimate, and the gap kept before it.
const NOISE_GUARD_TAPS: usize = 16;
/// Window mode: noisy taps from first path − 16 to + 48.
const WINDOW_BEFORE: usize = 16;
const WINDOW_AFTER: usize = 48;
/// CIR_PWR sums the taps from the detected first path − 3 to + 125.
const POWER_BEFORE: usize = 3;
const POWER_AFTER: usize = 125;
/// First-path position in a link's cached energy profile (window mode).
const PROFILE_LEAD: usize = 8;
/// Rays below this share of a link's energy are dropped when it is drawn.
const RAY_FLOOR: f64 = 1e-6;

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
/// What only the simulator knows about one reception.
pub struct RxTruth {
    /// Whether the link is LOS.
    pub los: bool,
    /// True received level at the antenna (link budget, this antenna's gain error included), dBm.
    pub rx_power_dbm: f64,
    /// First-path SNR E_fp/σ² of the accumulated CIR, dB.
    pub fp_snr_db: f64,
    /// Parts of the RX timestamp error, s: antenna (true − configured RX delay), detection
    /// bias (noise-free detection − true first path, incl. the chip's fixed offset),
    /// detection noise (the rest); their sum is the error before tick quantisation.
    pub antenna_delay_error_s: f64,
    /// Detection bias, s (see above).
    pub detection_bias_s: f64,
    /// Detection noise, s (see above).
    pub detection_noise_s: f64,
    /// Group delay of both antennas' patterns along the direct path, s (in the timestamp,
    /// outside the three parts above).
    pub pattern_delay_s: f64,
    /// The receive chain's delay at its gain setting, s (receiver::agc; in the timestamp's
    /// error, outside the detection parts).
    pub agc_delay_s: f64,
}

/// What the DW1000 reports for one reception, and its truth.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RxDiagnostics {
    /// `None` when the frame was lost.
    pub registers: Option<Registers>,
    /// Received level from the registers, dBm (NaN when lost).
    pub rx_level_dbm: f64,
    /// First-path level from the registers, dBm (NaN when lost).
    pub fp_level_dbm: f64,
    /// The carrier recovery's estimate of the sender's clock rate over the receiver's, less
    /// one (what the carrier integrator reports, before its register's quantisation; NaN
    /// when lost).
    pub clock_offset_ratio: f64,
    /// The truth.
    pub truth: RxTruth,
}

struct Link {
    los: bool,
    shadowing_db: f64,
    epoch: u64,
    /// The realisation's rays, sorted by delay; in window mode only those that can reach the
    /// window (see [`window_rays`]).
    rays: Vec<Ray>,
    /// Window mode: the noise-free CIR energy per tap at unit amplitude, first path at local
    /// tap `PROFILE_LEAD` (coherent sum of the rays), for the part of CIR_PWR outside the
    /// noisy window.
    profile: Vec<f64>,
    /// Both antennas' pattern gain along the direct path, dB.
    pattern_gain_db: f64,
    /// Both antennas' pattern group delay along the direct path, s.
    pattern_delay_s: f64,
    /// Energy of the coherent sum of all rays against the realisation without specular rays
    /// (1 without them): what the gain control sees.
    input_energy_ratio: f64,
}

/// The DW1000 radio model (docs/physics.md §3–4).
pub struct Dw1000Radio {
    cfg: Dw1000Config,
    hardware: Vec<NodeHardware>,
    streams: RngStreams,
    pulse: Pulse,
    links: HashMap<(NodeId, usize, NodeId, usize), Link>,
    /// Scratch of the receptions made one at a time.
    scratch: Scratch,
    /// Lead of the detector at the reference level, taps (see `lde_reference_level_dbm`).
    reference_lead_taps: f64,
    /// Captures of one link's CIR, when asked for.
    cir_probe: Option<crate::cir_probe::CirProbe>,
    /// Each node's antenna patterns.
    patterns: Vec<Vec<AntennaPattern>>,
}

/// One reception's working memory: the accumulator and its magnitudes, noisy and noise-free.
/// Each reception overwrites the part it renders and reads only that part, so a reception's
/// result does not depend on which scratch it ran in.
#[derive(Clone, Debug, Default)]
pub(crate) struct Scratch {
    taps: Vec<Complex64>,
    clean: Vec<Complex64>,
    mag: Vec<f64>,
    clean_mag: Vec<f64>,
}

impl Scratch {
    fn new(taps: usize) -> Self {
        let zero = Complex64::new(0.0, 0.0);
        Scratch { taps: vec![zero; taps], clean: vec![zero; taps], mag: vec![0.0; taps], clean_mag: vec![0.0; taps] }
    }
}

/// Receptions of one emission at least this many go to rayon; fewer run on the caller's
/// thread (a task costs more than a small swarm's reception).
const PARALLEL_RECEPTIONS: usize = 16;

// The window starts WINDOW_BEFORE taps before the first ray, at a first path never earlier
// than FIRST_PATH_BASE_TAP: so it ends at most WINDOW_AFTER taps after the first ray's tap.
const _: () = assert!(FIRST_PATH_BASE_TAP >= WINDOW_BEFORE as f64);

/// The rays of a window-mode link that can touch the accumulator window, in a vector of
/// their own length: a reception renders rays in delay order until one starts (centre −
/// pulse half width) at or after the window's end, which lies at most `WINDOW_AFTER` + 1 taps
/// after the first ray's centre. Rays two taps beyond that are dropped, so every reception
/// renders exactly what it would with them all. A swarm holds every link's channel: this
/// keeps about half the rays of an 802.15.4a realisation, and none of the generator's spare
/// capacity (together a quarter of the memory). The energy profile and the gain control's
/// energy are taken from the whole realisation before this.
fn window_rays(mut rays: Vec<Ray>, half_width_taps: f64) -> Vec<Ray> {
    let taps_per_ns = 1.0 / (TAP_S * 1e9);
    let first_taps = rays.first().map_or(0.0, |r| r.delay_ns * taps_per_ns);
    let reach_taps = first_taps + WINDOW_AFTER as f64 + 1.0 + half_width_taps + 2.0;
    let keep = rays.partition_point(|r| r.delay_ns * taps_per_ns < reach_taps);
    rays.truncate(keep);
    rays.shrink_to_fit();
    rays
}

fn db_to_power(db: f64) -> f64 {
    10f64.powf(db / 10.0)
}

/// Accumulated amplitude of a unit-energy ray and the accumulated thermal noise per tap at
/// received level `level_dbm`, dBm, both scaled by the gain control's amplitude gain
/// `gain` (it acts ahead of the accumulator on signal and noise alike, so it keeps the
/// accumulator in range and leaves the detector's SNR as it is).
fn accumulated(cfg: &Dw1000Config, level_dbm: f64, gain: f64) -> (f64, f64) {
    let a_db = cfg.prf.a_db();
    let n = cfg.rxpacc as f64;
    (gain * n * db_to_power(level_dbm + a_db).sqrt(), gain * (n * db_to_power(cfg.noise_dbm + a_db)).sqrt())
}

/// Energy of the noise-free, tap-sampled sum of `rays` (a unit-energy realisation gives ≈ 1).
fn coherent_energy(rays: &[Ray], pulse: &Pulse) -> f64 {
    let len = 64 + rays.last().map_or(0, |r| (r.delay_ns / (TAP_S * 1e9)).ceil() as usize);
    let mut taps = vec![Complex64::new(0.0, 0.0); len];
    render(&mut taps, rays, pulse, 8.0, 1.0, len);
    taps.iter().map(|t| t.norm_sqr()).sum()
}

impl Dw1000Radio {
    /// A radio of these nodes' hardware drawing from `streams`.
    pub fn new(cfg: Dw1000Config, hardware: Vec<NodeHardware>, streams: RngStreams) -> Self {
        let pulse = Pulse::of(cfg.pulse);
        let taps = cfg.prf.taps();
        // A single unit-energy path at the reference level against the nominal threshold.
        let (amplitude, sigma) = accumulated(&cfg, cfg.lde_reference_level_dbm, 1.0);
        let reference_lead_taps = pulse.crossing_lead_taps(amplitude * pulse.peak() / (cfg.lde.ntm * sigma));
        let patterns = hardware
            .iter()
            .enumerate()
            .map(|(node, hw)| (0..hw.rx_delay_s.len()).map(|a| cfg.pattern.draw(&streams, node, a)).collect())
            .collect();

        Dw1000Radio {
            cfg,
            hardware,
            streams,
            pulse,
            links: HashMap::new(),
            scratch: Scratch::new(taps),
            reference_lead_taps,
            cir_probe: None,
            patterns,
        }
    }

    /// Node `node`'s antenna patterns.
    pub fn patterns(&self, node: NodeId) -> &[AntennaPattern] {
        &self.patterns[node]
    }

    /// World yaw of `antenna`'s boresight on `node` at `t`, rad.
    fn boresight_yaw(&self, world: &World, node: NodeId, antenna: usize, t: sim_core::SimTime) -> f64 {
        let body = world.nodes[node].trajectory.world_from_body(t).rotation.euler_angles().2;
        body + self.cfg.antenna_boresight_rad.get(antenna).copied().unwrap_or(0.0)
    }

    /// Both ends' pattern gain (dB) and group delay (s) for a ray leaving `a` along
    /// `departure` and reaching `b` from `arrival_from` (world directions).
    #[allow(clippy::too_many_arguments)]
    fn pattern_terms(
        &self,
        world: &World,
        a: (NodeId, usize),
        b: (NodeId, usize),
        departure: sim_core::Vec3,
        arrival_from: sim_core::Vec3,
        t: sim_core::SimTime,
    ) -> (f64, f64) {
        let (pa, pb) = (&self.patterns[a.0][a.1], &self.patterns[b.0][b.1]);
        let (az_a, el_a) = angles(departure, self.boresight_yaw(world, a.0, a.1, t));
        let (az_b, el_b) = angles(arrival_from, self.boresight_yaw(world, b.0, b.1, t));
        (pa.gain_db(az_a, el_a) + pb.gain_db(az_b, el_b), pa.delay_s(az_a, el_a) + pb.delay_s(az_b, el_b))
    }

    /// The nodes' hardware.
    pub fn hardware(&self) -> &[NodeHardware] {
        &self.hardware
    }

    /// Capture the CIR of every reception on the probe's link (read-only: results do not change).
    pub fn set_cir_probe(&mut self, probe: Option<crate::cir_probe::CirProbe>) {
        self.cir_probe = probe;
    }

    /// Its configuration.
    pub fn config(&self) -> &Dw1000Config {
        &self.cfg
    }

    fn is_los(&self, a: NodeId, b: NodeId) -> bool {
        let pair = (a.min(b), a.max(b));
        let rev = (pair.1, pair.0);
        let links = &self.cfg.links;
        if links.nlos_pairs.contains(&pair) || links.nlos_pairs.contains(&rev) {
            return false;
        }
        if links.los_pairs.contains(&pair) || links.los_pairs.contains(&rev) {
            return true;
        }
        if links.nlos_probability <= 0.0 {
            return true;
        }
        let mut rng = self.streams.stream(&key!("los", pair.0, pair.1));
        rng.random::<f64>() >= links.nlos_probability
    }

    /// The link between two antennas: reciprocal (one realisation for both directions),
    /// re-drawn when a moving end has travelled another coherence distance.
    fn link(&mut self, world: &World, tx: (NodeId, usize), rx: (NodeId, usize), t: sim_core::SimTime) -> &Link {
        let (a, b) = if tx <= rx { (tx, rx) } else { (rx, tx) };
        let travelled =
            world.nodes[a.0].trajectory.distance_travelled_m(t) + world.nodes[b.0].trajectory.distance_travelled_m(t);
        let epoch = (travelled / self.cfg.coherence_distance_m).floor() as u64;
        let id = (a.0, a.1, b.0, b.1);
        if self.links.get(&id).is_none_or(|l| l.epoch != epoch) {
            let link = self.draw_link(world, a, b, t, epoch);
            self.links.insert(id, link);
        }
        &self.links[&id]
    }

    /// A new realisation of the link between antennas `a` ≤ `b` for this epoch. Its LOS state
    /// and shadowing stay those of the link's first draw.
    fn draw_link(
        &self,
        world: &World,
        a: (NodeId, usize),
        b: (NodeId, usize),
        t: sim_core::SimTime,
        epoch: u64,
    ) -> Link {
        let place = place_of(world, a, b);
        let before = self.links.get(&(a.0, a.1, b.0, b.1));
        let los = before.map_or_else(|| self.is_los(a.0, b.0), |l| l.los);
        let params = if los { self.cfg.los } else { self.cfg.nlos };
        let shadowing_db = before.map_or_else(
            || {
                let mut rng = self.streams.stream(&key!("shadowing", a.0, a.1, b.0, b.1, place));
                let z: f64 = StandardNormal.sample(&mut rng);
                z * params.sigma_s_db
            },
            |l| l.shadowing_db,
        );
        let mut rng = self.streams.stream(&key!("multipath", a.0, a.1, b.0, b.1, place, epoch));
        // Rays beyond the accumulator's end (≈ 270 ns after the first path) never show.
        let max_delay_ns = (self.cfg.prf.taps() as f64 - FIRST_PATH_BASE_TAP) * TAP_S * 1e9;
        let mut drawn = realize(&params, &mut rng);
        if let (true, Some(k_db)) = (los, self.cfg.los_k_factor_db) {
            set_k_factor(&mut drawn, k_db);
        }
        let mut realization = drawn.normalise(RAY_FLOOR, max_delay_ns);
        let (pa, pb) = (world.antenna_in_world(a.0, a.1, t), world.antenna_in_world(b.0, b.1, t));
        let direct = pb - pa;
        let (pattern_gain_db, pattern_delay_s) = match self.cfg.pattern.is_isotropic() {
            true => (0.0, 0.0),
            false => self.pattern_terms(world, a, b, direct, -direct, t),
        };
        let ends = Ends { world, a, b, t, pattern_gain_db, pattern_delay_s };
        let input_energy_ratio = self.add_specular(&mut realization, &ends, max_delay_ns);
        let profile = match self.cfg.cir {
            CirMode::Window => {
                let len = PROFILE_LEAD + POWER_AFTER + 2 * WINDOW_AFTER;
                let mut taps = vec![Complex64::new(0.0, 0.0); len];
                render(&mut taps, &realization.rays, &self.pulse, PROFILE_LEAD as f64, 1.0, len);
                taps.iter().map(|t| t.norm_sqr()).collect()
            }
            CirMode::Full => Vec::new(),
        };
        let rays = match self.cfg.cir {
            CirMode::Window => window_rays(realization.rays, self.pulse.half_width_taps()),
            CirMode::Full => realization.rays,
        };
        Link { los, shadowing_db, epoch, rays, profile, pattern_gain_db, pattern_delay_s, input_energy_ratio }
    }

    /// Adds the surfaces' specular reflections to `realization` (each relative to the direct
    /// ray, with both antennas' pattern along it) and returns the coherent energy against
    /// the realisation without them: 1 when there are none.
    fn add_specular(&self, realization: &mut Realization, ends: &Ends<'_>, max_delay_ns: f64) -> f64 {
        let Ends { world, a, b, t, pattern_gain_db, pattern_delay_s } = *ends;
        let (pa, pb) = (world.antenna_in_world(a.0, a.1, t), world.antenna_in_world(b.0, b.1, t));
        let specular = self.cfg.surfaces.paths(pa.coords, pb.coords, self.cfg.uwb_channel.centre_hz());
        if specular.is_empty() {
            return 1.0;
        }
        let isotropic = self.cfg.pattern.is_isotropic();
        let direct_amplitude =
            realization.rays.iter().find(|r| r.delay_ns == 0.0).map_or(Complex64::new(0.0, 0.0), |r| r.amplitude);
        let before = coherent_energy(&realization.rays, &self.pulse);
        for p in specular {
            let (g, d) =
                if isotropic { (0.0, 0.0) } else { self.pattern_terms(world, a, b, p.departure, p.arrival_from, t) };
            let extra_s = p.excess_length_m / crate::SPEED_OF_LIGHT_MPS + d - pattern_delay_s;
            let delay_ns = extra_s * 1e9;
            if delay_ns > max_delay_ns {
                continue;
            }
            let amplitude = direct_amplitude * p.relative_amplitude * db_to_power(g - pattern_gain_db).sqrt();
            realization.rays.push(Ray { delay_ns: delay_ns.max(0.0), amplitude, cluster: u16::MAX });
        }
        // Stable: the direct ray stays first among equal delays.
        realization.rays.sort_by(|x, y| x.delay_ns.total_cmp(&y.delay_ns));
        coherent_energy(&realization.rays, &self.pulse) / before.max(f64::MIN_POSITIVE)
    }
}

/// A link's two antennas at one instant, with the pattern's terms along the direct path.
#[derive(Clone, Copy)]
struct Ends<'a> {
    world: &'a World,
    a: (NodeId, usize),
    b: (NodeId, usize),
    t: sim_core::SimTime,
    pattern_gain_db: f64,
    pattern_delay_s: f64,
}

/// The link's place: both antennas' starting positions to the centimetre, hashed (FNV-1a).
/// The same placement keeps its channel from run to run; nodes put somewhere else (another
/// rectangle of an experiment) get a new one, as moving real nodes would.
fn place_of(world: &World, a: (NodeId, usize), b: (NodeId, usize)) -> u64 {
    let (pa, pb) = (
        world.antenna_in_world(a.0, a.1, sim_core::SimTime::ZERO),
        world.antenna_in_world(b.0, b.1, sim_core::SimTime::ZERO),
    );
    let cm = |v: f64| (v * 100.0).round() as i64 as u64;
    [pa.x, pa.y, pa.z, pb.x, pb.y, pb.z]
        .iter()
        .fold(0xcbf2_9ce4_8422_2325u64, |h, &v| (h ^ cm(v)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// Rescales the direct ray (delay 0, drawn first) to `k_db` × the other rays' energy.
fn set_k_factor(drawn: &mut Realization, k_db: f64) {
    if let Some(direct) = drawn.rays.iter_mut().find(|r| r.delay_ns == 0.0) {
        let rest = drawn.energy - direct.amplitude.norm_sqr();
        let want = db_to_power(k_db) * rest;
        let have = direct.amplitude.norm_sqr();
        if have > 0.0 {
            direct.amplitude *= (want / have).sqrt();
        }
        drawn.energy = rest + want;
    }
}

impl Radio for Dw1000Radio {
    type Diagnostics = Option<RxDiagnostics>;

    fn plan_tx(&mut self, node: NodeId, antenna: usize, not_before: TxNotBefore) -> TxPlan {
        plan_delayed_tx(&self.hardware[node], antenna, not_before)
    }

    fn receive(
        &mut self,
        world: &World,
        e: &Emission,
        receiver: NodeId,
        antenna: usize,
    ) -> Reception<Option<RxDiagnostics>> {
        self.prepare(world, e, receiver, antenna);
        let mut s = std::mem::take(&mut self.scratch);
        let r = self.reception(world, e, receiver, antenna, &mut s);
        self.scratch = s;
        r
    }

    /// Every target's reception of `e`: the links brought up to date in target order, then
    /// the receptions, on rayon when there are many. Each draws from its own stream and they
    /// are returned in target order, so the result does not depend on the thread count.
    fn receive_all(
        &mut self,
        world: &World,
        e: &Emission,
        targets: &[(NodeId, usize)],
    ) -> Vec<Reception<Option<RxDiagnostics>>> {
        for &(receiver, antenna) in targets {
            self.prepare(world, e, receiver, antenna);
        }
        if targets.len() < PARALLEL_RECEPTIONS || rayon::current_num_threads() < 2 {
            let mut s = std::mem::take(&mut self.scratch);
            let out = targets.iter().map(|&(r, a)| self.reception(world, e, r, a, &mut s)).collect();
            self.scratch = s;
            return out;
        }
        use rayon::prelude::*;
        let taps = self.cfg.prf.taps();
        let this = &*self;
        targets.par_iter().map_init(|| Scratch::new(taps), |s, &(r, a)| this.reception(world, e, r, a, s)).collect()
    }
}

/// A radio that can be either model, so one run path serves both.
pub enum AnyRadio {
    /// The ideal radio.
    Ideal(crate::ideal::IdealRadio),
    /// The DW1000 model.
    Dw1000(Box<Dw1000Radio>),
}

impl AnyRadio {
    /// The nodes' hardware.
    pub fn hardware(&self) -> &[NodeHardware] {
        match self {
            AnyRadio::Ideal(r) => r.hardware(),
            AnyRadio::Dw1000(r) => r.hardware(),
        }
    }
}

impl Radio for AnyRadio {
    type Diagnostics = Option<RxDiagnostics>;

    fn plan_tx(&mut self, node: NodeId, antenna: usize, not_before: TxNotBefore) -> TxPlan {
        match self {
            AnyRadio::Ideal(r) => r.plan_tx(node, antenna, not_before),
            AnyRadio::Dw1000(r) => r.plan_tx(node, antenna, not_before),
        }
    }

    fn receive(
        &mut self,
        world: &World,
        e: &Emission,
        receiver: NodeId,
        antenna: usize,
    ) -> Reception<Option<RxDiagnostics>> {
        match self {
            AnyRadio::Ideal(r) => {
                let rx = r.receive(world, e, receiver, antenna);
                Reception { arrival: rx.arrival, rx_device_ticks: rx.rx_device_ticks, diagnostics: None }
            }
            AnyRadio::Dw1000(r) => r.receive(world, e, receiver, antenna),
        }
    }

    fn receive_all(
        &mut self,
        world: &World,
        e: &Emission,
        targets: &[(NodeId, usize)],
    ) -> Vec<Reception<Option<RxDiagnostics>>> {
        match self {
            AnyRadio::Dw1000(r) => r.receive_all(world, e, targets),
            // One at a time, through `receive`'s conversion of the ideal radio's reception.
            AnyRadio::Ideal(_) => {
                targets.iter().map(|&(receiver, antenna)| self.receive(world, e, receiver, antenna)).collect()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::channel::ChannelParams;
    use crate::receiver::PulseShape;

    /// What a window-mode reception renders of a link: the accumulator window placed as
    /// `accumulate` places it for a first path at `fp_true`, every ray up to its end.
    fn window(rays: &[Ray], pulse: &Pulse, fp_true: f64) -> Vec<Complex64> {
        let taps = Prf::Mhz64.taps();
        let first = rays.first().map_or(0.0, |r| r.delay_ns / (TAP_S * 1e9));
        let w0 = ((fp_true + first).floor() as usize).saturating_sub(WINDOW_BEFORE).min(taps);
        let w1 = (w0 + WINDOW_BEFORE + WINDOW_AFTER).min(taps);
        let mut acc = vec![Complex64::new(0.0, 0.0); taps];
        render(&mut acc, rays, pulse, fp_true, 1.0, w1);
        acc[w0..w1].to_vec()
    }

    #[test]
    fn a_link_keeps_every_ray_its_window_renders_and_drops_the_rest() {
        let streams = RngStreams::new(3);
        let (mut kept_rays, mut all_rays) = (0, 0);
        for (k, params) in [ChannelParams::CM1, ChannelParams::CM3].iter().enumerate() {
            for shape in [PulseShape::default(), PulseShape::Gaussian { sigma_s: 0.8e-9, fall_sigma_s: None }] {
                let pulse = Pulse::of(shape);
                for link in 0..20u64 {
                    let mut rng = streams.stream(&key!("window-rays", k, link));
                    let all = realize(params, &mut rng).normalise(RAY_FLOOR, 270.0).rays;
                    let kept = window_rays(all.clone(), pulse.half_width_taps());
                    (kept_rays, all_rays) = (kept_rays + kept.len(), all_rays + all.len());
                    assert_eq!(kept[..], all[..kept.len()], "a prefix of the rays");
                    // Every fractional first-path position a reception can have.
                    for step in 0..16 {
                        let fp_true = FIRST_PATH_BASE_TAP + step as f64 / 16.0;
                        assert_eq!(window(&kept, &pulse, fp_true), window(&all, &pulse, fp_true));
                    }
                }
            }
        }
        println!("rays kept: {kept_rays} of {all_rays}");
        // CM1 and CM3 keep 57 % of their rays.
        assert!(10 * kept_rays < 7 * all_rays, "kept {kept_rays} of {all_rays} rays");
    }
}
