//! The scenario file schema. Every table rejects unknown keys; every key is documented in
//! scenarios/README.md with its default.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Used for the default output directory results/<name>/.
    pub name: String,
    #[serde(default)]
    pub seed: u64,
    pub periods: u64,
    pub nodes: NodesSpec,
    #[serde(default)]
    pub protocol: ProtocolSpec,
    #[serde(default)]
    pub radio: RadioSpec,
    #[serde(default)]
    pub clocks: ClocksSpec,
    #[serde(default)]
    pub output: OutputSpec,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodesSpec {
    pub count: u32,
    /// Antenna offsets in the body frame, metres.
    #[serde(default = "default_antennas")]
    pub antennas_m: Vec<[f64; 3]>,
    #[serde(default)]
    pub reference_antenna: usize,
    pub placement: PlacementSpec,
    /// Nodes that move; the others stay at their placement.
    #[serde(default)]
    pub motion: Vec<MotionSpec>,
}

fn default_antennas() -> Vec<[f64; 3]> {
    vec![[0.0; 3]]
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PlacementSpec {
    /// One position per node.
    Explicit { positions_m: Vec<[f64; 3]> },
    /// Uniform in an axis-aligned box, from stream ("placement", node).
    RandomBox { min_m: [f64; 3], max_m: [f64; 3] },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MotionSpec {
    /// Horizontal circle, counter-clockwise, starting at angle `phase_rad` from +x.
    Circle {
        node: usize,
        /// Default: the node's placement.
        center_m: Option<[f64; 3]>,
        radius_m: f64,
        speed_mps: f64,
        #[serde(default)]
        phase_rad: f64,
    },
    /// Straight segments through the points at constant speed.
    Waypoints {
        node: usize,
        points_m: Vec<[f64; 3]>,
        speed_mps: f64,
        #[serde(default)]
        looped: bool,
    },
}

impl MotionSpec {
    pub fn node(&self) -> usize {
        match self {
            MotionSpec::Circle { node, .. } | MotionSpec::Waypoints { node, .. } => *node,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ProtocolSpec {
    Smnr {
        #[serde(default = "default_rate_hz")]
        rate_hz: f64,
        #[serde(default = "default_slot_s")]
        slot_s: f64,
        #[serde(default = "yes")]
        skew_compensation: bool,
    },
    DsTwr {
        #[serde(default = "default_rate_hz")]
        rate_hz: f64,
        /// (initiator, responder) node pairs.
        pairs: Vec<[usize; 2]>,
        #[serde(default = "default_exchange_spacing_s")]
        exchange_spacing_s: f64,
        #[serde(default = "default_response_delay_s")]
        response_delay_s: f64,
        #[serde(default = "default_final_delay_s")]
        final_delay_s: f64,
    },
}

impl Default for ProtocolSpec {
    fn default() -> Self {
        ProtocolSpec::Smnr { rate_hz: default_rate_hz(), slot_s: default_slot_s(), skew_compensation: true }
    }
}

fn default_rate_hz() -> f64 {
    10.0
}
fn default_slot_s() -> f64 {
    1e-3
}
fn default_exchange_spacing_s() -> f64 {
    3e-3
}
fn default_response_delay_s() -> f64 {
    0.5e-3
}
fn default_final_delay_s() -> f64 {
    0.8e-3
}
fn yes() -> bool {
    true
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum RadioSpec {
    /// Geometric time of flight, no detection error, no loss.
    #[default]
    Ideal,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClocksSpec {
    #[serde(default = "default_skew_ppm_max")]
    pub skew_ppm_max: f64,
    #[serde(default = "yes")]
    pub random_offset: bool,
    #[serde(default)]
    pub skew_walk_ppm_per_sqrt_s: f64,
    #[serde(default = "default_walk_step_s")]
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
pub struct OutputSpec {
    /// Write trace.csv (one row per frame × receiving antenna).
    #[serde(default = "yes")]
    pub trace: bool,
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec { trace: true }
    }
}
