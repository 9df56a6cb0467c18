//! The scenario file schema. Every table rejects unknown keys; every key is documented in
//! scenarios/README.md with its default.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
/// A scenario file (scenarios/README.md documents every key).
pub struct Scenario {
    /// Used for the default output directory results/<name>/.
    pub name: String,
    #[serde(default)]
    /// Seed of every random stream.
    pub seed: u64,
    /// Periods to simulate (per topology).
    pub periods: u64,
    /// The nodes.
    pub nodes: NodesSpec,
    #[serde(default)]
    /// The ranging protocol.
    pub protocol: ProtocolSpec,
    #[serde(default)]
    /// The radio.
    pub radio: RadioSpec,
    /// DW1000 radio only.
    pub hardware: Option<HardwareSpec>,
    #[serde(default)]
    /// The clocks.
    pub clocks: ClocksSpec,
    /// Temperature drift of crystals and antenna delays (DW1000 radio only).
    pub temperature: Option<radio_model::TemperatureConfig>,
    #[serde(default)]
    /// What to write.
    pub output: OutputSpec,
    /// Calibration experiment over the run(s): split, methods, model.
    pub experiment: Option<ExperimentSpec>,
}

/// A calibration experiment: simulate every topology, pool the pair measurements, split them,
/// fit the methods on the training part and score them on the rest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentSpec {
    /// "warm_start": positions known, a random train/test split of all pairs.
    pub kind: ExperimentKind,
    /// Share of the pair measurements used for training.
    #[serde(default = "default_train_fraction")]
    pub train_fraction: f64,
    /// Seed of the split (independent of the simulation seed).
    #[serde(default)]
    pub split_seed: u64,
    /// Any of "raw", "shalaby2023", "per-pair", "catoa", "oracle"; cold starts also
    /// "catoa-eq9" (o by eq. 9 as printed) and "catoa-online" (o refined every period).
    pub methods: Vec<Method>,
    #[serde(default)]
    /// The CATOA model.
    pub model: ModelSpec,
    /// Cold start: the warm-start scenario whose model (ζ) and shalaby2023 spline the new
    /// nodes inherit, relative to this file.
    pub warm_start: Option<String>,
    /// Cold start: `--set`-style overrides applied to the warm-start scenario (e.g.
    /// `["periods=150"]` for a quicker run).
    #[serde(default)]
    pub warm_start_set: Vec<String>,
    /// Cold start: periods at the start of each topology used to estimate the new nodes'
    /// o (eq. 9); the following `periods` are the test.
    #[serde(default = "default_training_periods")]
    pub training_periods: u64,
    /// Training-periods experiment (a cold start): also evaluate o estimated from each of
    /// these numbers of periods (the paper's Fig. 9), reported as summary.json's `curve`.
    pub training_periods_curve: Option<Vec<u64>>,
    /// Cold start: localize every test period with each method's ranges (2-D).
    #[serde(default = "yes")]
    pub localization: bool,
    /// Cold start of a two-way network: what the training periods range by (`smnr`, the
    /// default: every pair both ways, as eq. 9 was written; `protocol`: the scenario's own
    /// DS-TWR or SS-TWR exchanges, a network that never runs SM-NR).
    #[serde(default, skip_serializing_if = "TrainBy::is_smnr")]
    pub train_by: TrainBy,
    /// Cold start: the estimator of `catoa`, `shalaby2023` and `catoa-online` (absent: the
    /// robust default of docs/cold-start.md; any key left out keeps its default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cold_start: Option<calib::cold_start::ColdStartConfig>,
    /// Tracking: the nodes at known, fixed positions (at least 3, none moving).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub anchors: Vec<usize>,
    /// Tracking: the EKF's settings (any key left out keeps its default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracker: Option<TrackerSpec>,
}

/// A tracking experiment's `[experiment.tracker]`: the filter's settings
/// (`calib::tracking::TrackerConfig`, same keys and defaults) and whether the cold-started
/// methods carry their o error in the state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerSpec {
    /// White acceleration of the constant-velocity model, m/s².
    pub accel_std_mps2: f64,
    /// Initial position σ per axis, m.
    pub initial_position_std_m: f64,
    /// Initial velocity σ per axis, m/s.
    pub initial_velocity_std_mps: f64,
    /// σ of ranges without a variance, m.
    pub range_std_without_variance_m: f64,
    /// White link term added to every range's variance, m.
    pub link_std_m: f64,
    /// Huber threshold on ν/√S (`inf`: the plain EKF).
    pub huber_k: f64,
    /// Each node's range bias in the state, its prior from the cold start's o standard
    /// errors (catoa, catoa-eq9, shalaby2023).
    pub node_biases: bool,
}

impl Default for TrackerSpec {
    fn default() -> Self {
        let c = calib::tracking::TrackerConfig::default();
        TrackerSpec {
            accel_std_mps2: c.accel_std_mps2,
            initial_position_std_m: c.initial_position_std_m,
            initial_velocity_std_mps: c.initial_velocity_std_mps,
            range_std_without_variance_m: c.range_std_without_variance_m,
            link_std_m: c.link_std_m,
            huber_k: c.huber_k,
            node_biases: true,
        }
    }
}

impl TrackerSpec {
    /// The filter's settings.
    pub fn filter(&self) -> calib::tracking::TrackerConfig {
        let mut c = calib::tracking::TrackerConfig::default();
        c.accel_std_mps2 = self.accel_std_mps2;
        c.initial_position_std_m = self.initial_position_std_m;
        c.initial_velocity_std_mps = self.initial_velocity_std_mps;
        c.range_std_without_variance_m = self.range_std_without_variance_m;
        c.link_std_m = self.link_std_m;
        c.huber_k = self.huber_k;
        c
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
/// Which experiment.
pub enum ExperimentKind {
    /// Positions known: fit and score every method on a split of the pairs.
    WarmStart,
    /// New nodes, ζ inherited, positions unknown: o from the first `training_periods`.
    ColdStart,
    /// Robots that move, tracked with k anchors: o from `training_periods` at rest, then
    /// each method's ranges through an EKF (scenarios/src/experiment/tracking.rs).
    Tracking,
}

fn default_training_periods() -> u64 {
    20
}

/// What a cold start's training periods range by.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrainBy {
    /// SM-NR periods of the same nodes before the test.
    #[default]
    Smnr,
    /// The scenario's own protocol (the test's).
    Protocol,
}

impl TrainBy {
    /// The default.
    pub fn is_smnr(&self) -> bool {
        *self == TrainBy::Smnr
    }
}

/// The CATOA model to train.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    #[serde(default = "default_inducing_b")]
    /// Inducing points of b.
    pub inducing_b: usize,
    #[serde(default = "default_inducing_g")]
    /// Inducing points of g.
    pub inducing_g: usize,
    /// "ard" or "isotropic_unit" (the paper's kernel).
    #[serde(default)]
    pub kernel: calib::model::KernelKind,
    #[serde(default = "default_iterations")]
    /// Adam steps at most.
    pub iterations: usize,
    #[serde(default = "default_learning_rate")]
    /// Adam's step size.
    pub learning_rate: f64,
    /// Minibatch size; absent for full batch.
    pub batch_size: Option<usize>,
    /// The features per antenna (`calib::features::FeatureSet`: "paper", the default, or
    /// "leading-edge", "level-gap", "noise", "all"). A cold start or tracking run forms its
    /// features under its warm start's model's set; this key is the warm start's.
    #[serde(default, skip_serializing_if = "calib::features::FeatureSet::is_paper")]
    pub features: calib::features::FeatureSet,
}

fn default_train_fraction() -> f64 {
    0.7
}
// The training defaults are calib's (`TrainSettings::default`), the CLI's and Python's.
fn default_inducing_b() -> usize {
    calib::model::TrainSettings::default().inducing_b
}
fn default_inducing_g() -> usize {
    calib::model::TrainSettings::default().inducing_g
}
fn default_iterations() -> usize {
    calib::model::TrainSettings::default().iterations
}
fn default_learning_rate() -> f64 {
    calib::model::TrainSettings::default().learning_rate
}

impl ModelSpec {
    /// calib's training settings with `seed`.
    pub fn settings(&self, seed: u64) -> calib::model::TrainSettings {
        let mut s = calib::model::TrainSettings::default();
        s.inducing_b = self.inducing_b;
        s.inducing_g = self.inducing_g;
        s.kernel = self.kernel;
        s.iterations = self.iterations;
        s.learning_rate = self.learning_rate;
        s.batch_size = self.batch_size;
        s.seed = seed;
        s
    }
}

impl Default for ModelSpec {
    fn default() -> Self {
        ModelSpec {
            inducing_b: default_inducing_b(),
            inducing_g: default_inducing_g(),
            kernel: calib::model::KernelKind::Ard,
            iterations: default_iterations(),
            learning_rate: default_learning_rate(),
            batch_size: None,
            features: calib::features::FeatureSet::Paper,
        }
    }
}

pub use calib::baselines::Method;

/// The calibration methods an experiment can run.
pub const METHODS: [Method; 15] = [
    Method::Raw,
    Method::Constant,
    Method::PerNode,
    Method::Shalaby2023,
    Method::PerPair,
    Method::Catoa,
    Method::Oracle,
    Method::CatoaEq9,
    Method::CatoaOnline,
    Method::CatoaAntennas,
    Method::CatoaLayouts,
    Method::CatoaNoPrior,
    Method::CatoaNoScreen,
    Method::CatoaSquared,
    Method::CatoaNoLink,
];

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
/// The nodes.
pub struct NodesSpec {
    /// How many.
    pub count: u32,
    /// Antenna offsets in the body frame, metres.
    #[serde(default = "default_antennas")]
    pub antennas_m: Vec<[f64; 3]>,
    #[serde(default)]
    /// The antenna whose stamps the protocol uses.
    pub reference_antenna: usize,
    /// Where they stand.
    pub placement: PlacementSpec,
    /// Nodes that move; the others stay at their placement.
    #[serde(default)]
    pub motion: Vec<MotionSpec>,
    /// Heading (yaw) of each static node, degrees counter-clockwise from +x (default 0).
    pub headings_deg: Option<Vec<f64>>,
    /// Each antenna's boresight as a yaw in the body frame, degrees (default: outward from
    /// the body origin along the antenna's offset, 0 for an antenna at the origin).
    pub antenna_boresight_deg: Option<Vec<f64>>,
}

fn default_aspect() -> f64 {
    0.75
}

fn default_antennas() -> Vec<[f64; 3]> {
    vec![[0.0; 3]]
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
/// Where the nodes stand.
pub enum PlacementSpec {
    /// One position per node.
    Explicit {
        /// Positions, m.
        positions_m: Vec<[f64; 3]>,
    },
    /// A family of rectangles (the paper's warm-start geometry): for each k, four nodes on
    /// the corners of a (k·base_m) × (aspect · k·base_m) rectangle at height z. Each k is one
    /// topology, simulated for `periods` periods with the same nodes.
    Rectangles {
        /// k = 1 side, m.
        base_m: f64,
        /// The sizes k.
        k: Vec<u32>,
        #[serde(default = "default_aspect")]
        /// Height over width.
        aspect: f64,
        #[serde(default)]
        /// Height of all nodes, m.
        z_m: f64,
    },
    /// Several explicit topologies (one position list each), simulated one after another.
    Topologies {
        /// Positions, m.
        positions_m: Vec<Vec<[f64; 3]>>,
    },
    /// Four nodes on the corners of a width × height rectangle at height z, counter-clockwise
    /// from the origin (the paper's warm-start geometry).
    Rectangle {
        /// Side along x, m.
        width_m: f64,
        /// Side along y, m.
        height_m: f64,
        #[serde(default)]
        /// Height of all nodes, m.
        z_m: f64,
    },
    /// A grid of two-node cells (the outdoor dataset's set-up): node 0, the tag, at `tag_m`;
    /// node 1, the anchor, `d` further along +x at height `h`, for every h of
    /// `anchor_heights_m` (outer) and d of `distances_m` (inner). Each cell is one topology.
    Cells {
        /// The tag's position, m.
        tag_m: [f64; 3],
        /// The anchor heights, m.
        anchor_heights_m: Vec<f64>,
        /// Horizontal tag-to-anchor distances, m.
        distances_m: Vec<f64>,
        /// The anchor is mounted anew for each height and faces the tag up to this spread of
        /// its yaw, degrees (1σ, stream ("mount", height index); default 0: facing the tag).
        #[serde(default)]
        mount_yaw_std_deg: f64,
    },
    /// A square-ish lattice that grows with `nodes.count`: ⌈√n⌉ columns `spacing_m` apart
    /// along +x, rows `spacing_m` apart along +y, filled row by row from the origin.
    Grid {
        /// Distance between neighbours, m.
        spacing_m: f64,
        #[serde(default)]
        /// Height of all nodes, m.
        z_m: f64,
    },
    /// Nodes evenly spaced, counter-clockwise from +x, on the rim of the disc that holds n
    /// nodes at one per `spacing_m`² (radius `spacing_m`·√(n/π)), centred on the origin: the
    /// same extent as a grid of the same density, every node on the hull.
    Ring {
        /// Sets the density (one node per spacing²), m.
        spacing_m: f64,
        #[serde(default)]
        /// Height of all nodes, m.
        z_m: f64,
    },
    /// Uniform in the square of side `spacing_m`·√n at the origin (one node per spacing² on
    /// average), node k from stream ("placement", k), redrawn until it is at least
    /// `min_separation_m` from every earlier node (bodies do not overlap).
    Scatter {
        /// Sets the density (one node per spacing²), m.
        spacing_m: f64,
        /// Least horizontal distance between two nodes, m (default: half the spacing).
        min_separation_m: Option<f64>,
        #[serde(default)]
        /// Height of all nodes, m.
        z_m: f64,
    },
    /// A corridor: node k at x = k·`spacing_m`, on alternate sides of it (y = 0 for even k,
    /// `width_m` for odd): a long, thin layout whose every node but the two ends is inside.
    Line {
        /// Distance along the corridor between consecutive nodes, m.
        spacing_m: f64,
        /// The corridor's width, m (default: the spacing).
        width_m: Option<f64>,
        #[serde(default)]
        /// Height of all nodes, m.
        z_m: f64,
    },
    /// `clusters` groups (default 3) at one node per `spacing_m`² each, their centres evenly
    /// on the circle of a `ring` of the same n: node k in group k mod `clusters`, uniform in
    /// its group's disc from stream ("placement", k), at least half the spacing from every
    /// earlier node. Dense groups, sparse links between them.
    Clusters {
        /// Sets the density within a group (one node per spacing²), m.
        spacing_m: f64,
        /// Groups (2 or more, at most n).
        clusters: Option<usize>,
        #[serde(default)]
        /// Height of all nodes, m.
        z_m: f64,
    },
    /// A hull-heavy scatter: the square of a `scatter` of the same n, three nodes in four
    /// (k mod 4 ≠ 3) uniform in the band within a tenth of its side from its edges, the rest
    /// uniform in the square; node k from stream ("placement", k), at least half the spacing
    /// from every earlier node. Most nodes at the hull, where one layout pins an o least.
    Hull {
        /// Sets the density (one node per spacing²), m.
        spacing_m: f64,
        #[serde(default)]
        /// Height of all nodes, m.
        z_m: f64,
    },
    /// Uniform in an axis-aligned box, from stream ("placement", node).
    RandomBox {
        /// Lower corner, m.
        min_m: [f64; 3],
        /// Upper corner, m.
        max_m: [f64; 3],
    },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
/// How a node moves.
pub enum MotionSpec {
    /// Horizontal circle, counter-clockwise, starting at angle `phase_rad` from +x.
    Circle {
        /// The node.
        node: usize,
        /// Default: the node's placement.
        center_m: Option<[f64; 3]>,
        /// Radius, m.
        radius_m: f64,
        /// Speed, m/s.
        speed_mps: f64,
        #[serde(default)]
        /// Start angle from +x, rad.
        phase_rad: f64,
    },
    /// Straight segments through the points, at constant speed or stopping at each point.
    Waypoints {
        /// The node.
        node: usize,
        /// The points, m.
        points_m: Vec<[f64; 3]>,
        /// Speed, m/s.
        speed_mps: f64,
        #[serde(default)]
        /// Start over after the last point.
        looped: bool,
        #[serde(default)]
        /// Brake into and accelerate out of every point at this rate, m/s² (the node stops
        /// and turns there); absent: constant speed, the velocity turning at a point in no time.
        accel_mps2: Option<f64>,
        #[serde(default)]
        /// Turn in place at a stop with this peak yaw rate, °/s (needs `accel_mps2`); absent:
        /// the heading turns in no time.
        turn_rate_dps: Option<f64>,
    },
}

impl MotionSpec {
    /// The node that moves.
    pub fn node(&self) -> usize {
        match self {
            MotionSpec::Circle { node, .. } | MotionSpec::Waypoints { node, .. } => *node,
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
/// Which protocol.
pub enum ProtocolKind {
    #[default]
    /// SM-NR.
    Smnr,
    /// Asymmetric DS-TWR.
    DsTwr,
    /// Single-sided TWR, the responder's clock offset from the carrier integrator.
    SsTwr,
}

/// The ranging protocol. Keys that belong to the other protocol kind are rejected by
/// validation, so a misplaced key never goes unnoticed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProtocolSpec {
    #[serde(default)]
    /// Which protocol.
    pub kind: ProtocolKind,
    /// Periods per second.
    #[serde(default = "default_rate_hz")]
    pub rate_hz: f64,
    /// SM-NR: slot spacing, s (default 1e-3).
    pub slot_s: Option<f64>,
    /// SM-NR: estimate skews from node 0's two frames (default true).
    pub skew_compensation: Option<bool>,
    /// DS-TWR: (initiator, responder) pairs, required.
    pub pairs: Option<Vec<[usize; 2]>>,
    /// DS-TWR: start-to-start spacing of exchanges, s (default 3e-3).
    pub exchange_spacing_s: Option<f64>,
    /// DS-TWR: responder's reply delay, device time, s (default 0.5e-3).
    pub response_delay_s: Option<f64>,
    /// DS-TWR: initiator's delay before the final, device time, s (default 0.8e-3).
    pub final_delay_s: Option<f64>,
}

impl Default for ProtocolSpec {
    fn default() -> Self {
        ProtocolSpec {
            kind: ProtocolKind::Smnr,
            rate_hz: default_rate_hz(),
            slot_s: None,
            skew_compensation: None,
            pairs: None,
            exchange_spacing_s: None,
            response_delay_s: None,
            final_delay_s: None,
        }
    }
}

impl ProtocolKind {
    /// The name used in scenario files and summaries.
    pub fn name(self) -> &'static str {
        match self {
            ProtocolKind::Smnr => "smnr",
            ProtocolKind::DsTwr => "ds_twr",
            ProtocolKind::SsTwr => "ss_twr",
        }
    }
}

impl ProtocolSpec {
    /// SM-NR slot spacing, s.
    pub fn slot_s(&self) -> f64 {
        self.slot_s.unwrap_or(1e-3)
    }
    /// Whether SM-NR compensates skews.
    pub fn skew_compensation(&self) -> bool {
        self.skew_compensation.unwrap_or(true)
    }
    /// DS-TWR exchange spacing, s.
    pub fn exchange_spacing_s(&self) -> f64 {
        self.exchange_spacing_s.unwrap_or(3e-3)
    }
    /// DS-TWR poll-to-response delay, s.
    pub fn response_delay_s(&self) -> f64 {
        self.response_delay_s.unwrap_or(0.5e-3)
    }
    /// DS-TWR response-to-final delay, s.
    pub fn final_delay_s(&self) -> f64 {
        self.final_delay_s.unwrap_or(0.8e-3)
    }
    /// The keys set that do not belong to `kind`.
    pub fn foreign_keys(&self) -> Vec<&'static str> {
        let smnr = [("slot_s", self.slot_s.is_some()), ("skew_compensation", self.skew_compensation.is_some())];
        let twr = [
            ("pairs", self.pairs.is_some()),
            ("exchange_spacing_s", self.exchange_spacing_s.is_some()),
            ("response_delay_s", self.response_delay_s.is_some()),
            ("final_delay_s", self.final_delay_s.is_some()),
        ];
        let ss: Vec<(&'static str, bool)> =
            smnr.iter().copied().chain([("final_delay_s", self.final_delay_s.is_some())]).collect();
        let foreign: &[(&'static str, bool)] = match self.kind {
            ProtocolKind::Smnr => &twr,
            ProtocolKind::DsTwr => &smnr,
            ProtocolKind::SsTwr => &ss,
        };
        foreign.iter().filter(|(_, set)| *set).map(|(k, _)| *k).collect()
    }
}

fn default_rate_hz() -> f64 {
    10.0
}
fn yes() -> bool {
    true
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
/// Which radio.
pub enum RadioKind {
    /// Geometric time of flight, no detection error, no loss.
    #[default]
    Ideal,
    /// DW1000: 802.15.4a channel, CIR accumulator, leading-edge detection, registers.
    Dw1000,
}

/// The radio. Every key but `kind` belongs to the DW1000 model and is rejected for the
/// ideal radio; absent keys take the defaults documented in scenarios/README.md.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RadioSpec {
    #[serde(default)]
    /// Which radio.
    pub kind: RadioKind,
    /// Pulse repetition frequency, MHz: 16 or 64.
    pub prf_mhz: Option<u32>,
    /// Preamble symbols accumulated.
    pub rxpacc: Option<u16>,
    /// "full" | "window".
    pub cir: Option<radio_model::CirMode>,
    /// "lde" | "aps011" | "none".
    pub bias_model: Option<radio_model::BiasModel>,
    /// Transmit power, dBm.
    pub tx_power_dbm: Option<f64>,
    /// Antenna gain, dBi.
    pub antenna_gain_dbi: Option<f64>,
    /// Noise per tap and symbol, dBm.
    pub noise_dbm: Option<f64>,
    /// LDE noise threshold multiplier.
    pub ntm: Option<f64>,
    /// LDE peak multiplier.
    pub pmult: Option<f64>,
    /// LDE search back from the peak, taps.
    pub search_back_taps: Option<usize>,
    /// Probability that a detected frame is dropped.
    pub extra_loss_probability: Option<f64>,
    /// Re-draw moving links' fading every this far, m.
    pub coherence_distance_m: Option<f64>,
    /// Level at which the detector reads true, dBm.
    pub lde_reference_level_dbm: Option<f64>,
    /// Rician K-factor of LOS links: direct-path energy over the rest, dB (default 3).
    pub los_k_factor_db: Option<f64>,
    /// The channel sets and NLOS links.
    pub channel: Option<ChannelSpec>,
    /// The UWB channel number (1, 2, 3, 4, 5, 7): sets the carrier, and with it the free-space
    /// path loss of the "hall" set and the pulse width (absent: the historical channel-2 set,
    /// PL0 44.5 dB, 2 ns pulse).
    pub uwb_channel: Option<radio_model::channel::UwbChannel>,
    /// Deterministic reflectors: `{ kind = "ground", ... }` or `{ kind = "room", ... }`.
    pub surfaces: Option<radio_model::channel::Surfaces>,
    /// Gain control and reported-level compression.
    pub agc: Option<radio_model::receiver::Agc>,
    /// Antenna pattern: gain and group delay against direction, per-unit spread.
    pub antenna: Option<radio_model::antenna::PatternSpec>,
    /// Noise of the carrier integrator's clock offset estimate, ppm (default 0.02).
    pub carrier_offset_noise_ppm: Option<f64>,
    /// The received pulse: `{ kind = "cos_squared", half_width_s }` or `{ kind = "gaussian",
    /// sigma_s }` (default: cos² with the half width of `uwb_channel`'s bandwidth, 2 ns at
    /// 499.2 MHz).
    pub pulse: Option<radio_model::receiver::PulseShape>,
    /// The first path's sub-tap phase on every frame, taps in [0, 1), when the receiver's
    /// timing recovery aligns its sampling to the signal (absent: free-running sampling).
    pub sampling_phase_taps: Option<f64>,
    /// Timestamp jitter the accumulator does not see, s (1σ; default 0).
    pub stamp_jitter_s: Option<f64>,
    /// Read-out noise on each of FP_AMPL1–3, dB (1σ; default 0).
    pub fp_ampl_noise_db: Option<f64>,
    /// Read-out noise on CIR_PWR, dB (1σ; default 0).
    pub cir_pwr_noise_db: Option<f64>,
}

impl RadioSpec {
    /// DW1000 keys present (for rejecting them on the ideal radio).
    pub fn dw1000_keys(&self) -> Vec<&'static str> {
        let present = [
            ("prf_mhz", self.prf_mhz.is_some()),
            ("rxpacc", self.rxpacc.is_some()),
            ("cir", self.cir.is_some()),
            ("bias_model", self.bias_model.is_some()),
            ("tx_power_dbm", self.tx_power_dbm.is_some()),
            ("antenna_gain_dbi", self.antenna_gain_dbi.is_some()),
            ("noise_dbm", self.noise_dbm.is_some()),
            ("ntm", self.ntm.is_some()),
            ("pmult", self.pmult.is_some()),
            ("search_back_taps", self.search_back_taps.is_some()),
            ("extra_loss_probability", self.extra_loss_probability.is_some()),
            ("coherence_distance_m", self.coherence_distance_m.is_some()),
            ("lde_reference_level_dbm", self.lde_reference_level_dbm.is_some()),
            ("los_k_factor_db", self.los_k_factor_db.is_some()),
            ("channel", self.channel.is_some()),
            ("uwb_channel", self.uwb_channel.is_some()),
            ("surfaces", self.surfaces.is_some()),
            ("agc", self.agc.is_some()),
            ("antenna", self.antenna.is_some()),
            ("carrier_offset_noise_ppm", self.carrier_offset_noise_ppm.is_some()),
            ("pulse", self.pulse.is_some()),
            ("sampling_phase_taps", self.sampling_phase_taps.is_some()),
            ("stamp_jitter_s", self.stamp_jitter_s.is_some()),
            ("fp_ampl_noise_db", self.fp_ampl_noise_db.is_some()),
            ("cir_pwr_noise_db", self.cir_pwr_noise_db.is_some()),
        ];
        present.iter().filter(|(_, p)| *p).map(|(k, _)| *k).collect()
    }
}

/// Which channel parameter set LOS and NLOS links use, and which links are NLOS.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelSpec {
    /// "hall" (CM3 multipath, free-space path loss; the default), "cm1".."cm4" or "custom".
    pub los: Option<String>,
    /// "cm4" (default), "cm1".."cm4" or "custom".
    pub nlos: Option<String>,
    /// The parameter sets named "custom" (every key of a set, see the README).
    pub custom_los: Option<radio_model::channel::ChannelParams>,
    /// The NLOS set named "custom".
    pub custom_nlos: Option<radio_model::channel::ChannelParams>,
    /// Each pair not listed below is NLOS with this probability.
    #[serde(default)]
    pub nlos_probability: f64,
    #[serde(default)]
    /// Pairs that are NLOS.
    pub nlos_pairs: Vec<[usize; 2]>,
    #[serde(default)]
    /// Pairs that are LOS.
    pub los_pairs: Vec<[usize; 2]>,
}

/// Per-node hardware spread (DW1000 radio only).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HardwareSpec {
    /// Switch all spread off: true delays = configured, no gain or NTM error.
    #[serde(default = "yes")]
    pub spread: bool,
    #[serde(default = "default_delay_mean_s")]
    /// Mean true delay per side, s.
    pub antenna_delay_mean_s: f64,
    #[serde(default = "default_delay_std_s")]
    /// Spread of the delays, s.
    pub antenna_delay_std_s: f64,
    #[serde(default = "default_gain_std_db")]
    /// Receiver gain error spread, dB.
    pub rx_gain_std_db: f64,
    #[serde(default = "default_ntm_std")]
    /// NTM spread.
    pub ntm_std: f64,
    #[serde(default = "default_configured_ticks")]
    /// The delay the firmware assumes, ticks.
    pub configured_delay_ticks: u64,
}

fn default_delay_mean_s() -> f64 {
    radio_model::HardwareSpread::default().antenna_delay_mean_s
}
fn default_delay_std_s() -> f64 {
    radio_model::HardwareSpread::default().antenna_delay_std_s
}
fn default_gain_std_db() -> f64 {
    radio_model::HardwareSpread::default().rx_gain_std_db
}
fn default_ntm_std() -> f64 {
    radio_model::HardwareSpread::default().ntm_std
}
fn default_configured_ticks() -> u64 {
    radio_model::HardwareSpread::default().configured_delay_ticks
}

impl Default for HardwareSpec {
    fn default() -> Self {
        HardwareSpec {
            spread: true,
            antenna_delay_mean_s: default_delay_mean_s(),
            antenna_delay_std_s: default_delay_std_s(),
            rx_gain_std_db: default_gain_std_db(),
            ntm_std: default_ntm_std(),
            configured_delay_ticks: default_configured_ticks(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
/// The nodes' clocks.
pub struct ClocksSpec {
    #[serde(default = "default_skew_ppm_max")]
    /// Skews uniform in ± this, ppm.
    pub skew_ppm_max: f64,
    #[serde(default = "yes")]
    /// Random 40-bit boot offsets.
    pub random_offset: bool,
    #[serde(default)]
    /// Skew random walk, ppm/√s.
    pub skew_walk_ppm_per_sqrt_s: f64,
    #[serde(default = "default_walk_step_s")]
    /// Its step, s.
    pub skew_walk_step_s: f64,
}

fn default_skew_ppm_max() -> f64 {
    20.0
}
fn default_walk_step_s() -> f64 {
    1.0
}

impl Default for ClocksSpec {
    fn default() -> Self {
        ClocksSpec { skew_ppm_max: 20.0, random_offset: true, skew_walk_ppm_per_sqrt_s: 0.0, skew_walk_step_s: 1.0 }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
/// What a run writes.
pub struct OutputSpec {
    /// Write trace.csv (one row per frame × receiving antenna).
    #[serde(default = "yes")]
    pub trace: bool,
    /// Also write the run as logs in a public dataset's layout, under `dataset/`.
    pub dataset: Option<DatasetLayout>,
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec { trace: true, dataset: None }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
/// A public dataset's file layout that runs can be written in.
pub enum DatasetLayout {
    /// The outdoor static DW1000 dataset (data/uwb-outdoor-static): `LOS/height_<cm>cm/<m>m.csv`,
    /// its 21 columns, SS-TWR between node 0 (the tag, which logs) and node 1 (the anchor), on
    /// a `cells` placement.
    OutdoorStatic,
}
