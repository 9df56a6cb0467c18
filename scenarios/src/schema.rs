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

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProtocolKind {
    #[default]
    Smnr,
    DsTwr,
}

/// The ranging protocol. Keys that belong to the other protocol kind are rejected by
/// validation, so a misplaced key never goes unnoticed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProtocolSpec {
    #[serde(default)]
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

impl ProtocolSpec {
    pub fn slot_s(&self) -> f64 {
        self.slot_s.unwrap_or(1e-3)
    }
    pub fn skew_compensation(&self) -> bool {
        self.skew_compensation.unwrap_or(true)
    }
    pub fn exchange_spacing_s(&self) -> f64 {
        self.exchange_spacing_s.unwrap_or(3e-3)
    }
    pub fn response_delay_s(&self) -> f64 {
        self.response_delay_s.unwrap_or(0.5e-3)
    }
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
        let foreign: &[(&'static str, bool)] = match self.kind {
            ProtocolKind::Smnr => &twr,
            ProtocolKind::DsTwr => &smnr,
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
pub enum RadioKind {
    /// Geometric time of flight, no detection error, no loss.
    #[default]
    Ideal,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RadioSpec {
    #[serde(default)]
    pub kind: RadioKind,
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
