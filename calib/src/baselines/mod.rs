//! Calibration methods behind one interface: fit on training pairs, correct test pairs.
//!
//! A method corrects a pair's raw range (c × the ToF estimate) and, where it has one, gives a
//! variance. `raw` does nothing; `shalaby2023` is the paper's baseline; `per_pair` is the
//! O(N²) family the paper argues against; `catoa` is the shared ζ plus one o per node;
//! `oracle` reads the truth (through its own interface) and leaves only the noise.

pub mod catoa;
pub mod constant;
pub mod oracle;
pub mod per_node;
pub mod per_pair;
pub mod raw;
pub mod shalaby2023;
pub mod twr;

/// The calibration methods, by the names results and scenario files use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
pub enum Method {
    /// No calibration.
    #[serde(rename = "raw")]
    Raw,
    /// One constant offset (real-data cross-validation).
    #[serde(rename = "constant")]
    Constant,
    /// The paper's baseline: per-node delays and a level-bias spline.
    #[serde(rename = "shalaby2023")]
    Shalaby2023,
    /// A line per pair: the O(N²) family.
    #[serde(rename = "per-pair")]
    PerPair,
    /// One offset per node and no level model: catoa without ζ (warm starts).
    #[serde(rename = "per-node")]
    PerNode,
    /// The shared ζ and one o per node.
    #[serde(rename = "catoa")]
    Catoa,
    /// The simulator's truth less the noise.
    #[serde(rename = "oracle")]
    Oracle,
    /// catoa with the new nodes' o from eq. (9) as printed: least squares, no link term, NLOS
    /// screen or prior (cold starts; the robust estimator is `catoa`'s).
    #[serde(rename = "catoa-eq9")]
    CatoaEq9,
    /// catoa with o refined online: each test period calibrated with the o of every period
    /// before it, training periods included (cold starts).
    #[serde(rename = "catoa-online")]
    CatoaOnline,
    /// catoa with the new nodes' o from the all-antenna cold start: the pair ranges and every
    /// antenna's stamps against the reference antenna's (cold starts).
    #[serde(rename = "catoa-antennas")]
    CatoaAntennas,
    /// catoa with the new nodes' o from one cold start over every topology's training
    /// periods: the same nodes in several layouts, one o each (cold starts with topologies).
    #[serde(rename = "catoa-layouts")]
    CatoaLayouts,
    /// catoa with o from the robust cold start without its prior on o (cold starts).
    #[serde(rename = "catoa-no-prior")]
    CatoaNoPrior,
    /// catoa with o from the robust cold start without its NLOS screen (cold starts).
    #[serde(rename = "catoa-no-screen")]
    CatoaNoScreen,
    /// catoa with o from the robust cold start by least squares (cold starts).
    #[serde(rename = "catoa-squared")]
    CatoaSquared,
    /// catoa with o from the robust cold start without its link term (cold starts).
    #[serde(rename = "catoa-no-link")]
    CatoaNoLink,
}

impl Method {
    /// The name in results and scenario files.
    pub fn name(self) -> &'static str {
        match self {
            Method::Raw => "raw",
            Method::Constant => "constant",
            Method::Shalaby2023 => "shalaby2023",
            Method::PerPair => "per-pair",
            Method::PerNode => "per-node",
            Method::Catoa => "catoa",
            Method::Oracle => "oracle",
            Method::CatoaEq9 => "catoa-eq9",
            Method::CatoaOnline => "catoa-online",
            Method::CatoaAntennas => "catoa-antennas",
            Method::CatoaLayouts => "catoa-layouts",
            Method::CatoaNoPrior => "catoa-no-prior",
            Method::CatoaNoScreen => "catoa-no-screen",
            Method::CatoaSquared => "catoa-squared",
            Method::CatoaNoLink => "catoa-no-link",
        }
    }

    /// Whether the method estimates new nodes' o (cold starts only).
    pub fn estimates_new_nodes(self) -> bool {
        matches!(
            self,
            Method::CatoaEq9
                | Method::CatoaOnline
                | Method::CatoaAntennas
                | Method::CatoaLayouts
                | Method::CatoaNoPrior
                | Method::CatoaNoScreen
                | Method::CatoaSquared
                | Method::CatoaNoLink
        )
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One SM-NR (or TWR) pair measurement: node i received a frame from j (ToA "a") and j one
/// from i (ToA "c").
#[derive(Clone, Debug, PartialEq)]
pub struct PairMeasurement {
    /// The node that received ToA "a".
    pub i: usize,
    /// The node that received ToA "c".
    pub j: usize,
    /// c × the uncalibrated ToF estimate, m.
    pub raw_range_m: f64,
    /// Model features of the two ToAs (P_R, P_F per antenna).
    pub features_a: Vec<f64>,
    /// Features of ToA "c".
    pub features_c: Vec<f64>,
    /// First-path power of the two ToAs (FP level), dBm.
    pub fp_power_a_dbm: f64,
    /// First-path power of ToA "c", dBm.
    pub fp_power_c_dbm: f64,
    /// Received level of the two ToAs (RX level), dBm.
    pub rx_level_a_dbm: f64,
    /// Received level of ToA "c", dBm.
    pub rx_level_c_dbm: f64,
    /// Reference distance for training (warm start); NaN where unknown.
    pub true_range_m: f64,
}

#[cfg(feature = "train")]
impl PairMeasurement {
    /// The warm-start training set (eq. 8) of measurements with reference ranges: each pair's
    /// ToF error is (raw range − reference range) / c.
    pub fn training_set(measurements: &[PairMeasurement], nodes: usize) -> crate::model::PairSet {
        crate::model::PairSet { samples: measurements.iter().map(PairMeasurement::training_sample).collect(), nodes }
    }

    /// The pair as a warm-start sample (eq. 8): its ToF error is (raw − reference range) / c.
    pub fn training_sample(&self) -> crate::model::PairSample {
        crate::model::PairSample {
            i: self.i,
            j: self.j,
            features_a: self.features_a.clone(),
            features_c: self.features_c.clone(),
            tof_error_s: (self.raw_range_m - self.true_range_m) / crate::SPEED_OF_LIGHT_MPS,
            form: crate::model::PairForm::Smnr,
        }
    }
}

/// A corrected range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Corrected {
    /// The corrected range, m.
    pub range_m: f64,
    /// Variance of the corrected range, m², for methods that have one.
    pub variance_m2: Option<f64>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
/// Why a method cannot be fitted.
pub enum FitError {
    #[error("{method}: {message}")]
    /// The training data do not support the method.
    Data {
        /// The method.
        method: Method,
        /// What is wrong.
        message: String,
    },
}

/// Why a method gives no corrected range for a pair. Callers count these by [`Skip::reason`].
#[derive(Clone, Debug, thiserror::Error, PartialEq)]
pub enum Skip {
    /// A node the method has no parameters for.
    #[error("node {0} is not one the method was fitted on")]
    UnknownNode(usize),
    /// A pair the method never saw in training (per-pair).
    #[error("pair ({0}, {1}) was not in the training data")]
    UnseenPair(usize, usize),
    /// No truth for the pair (oracle).
    #[error("no truth for pair ({0}, {1})")]
    NoTruth(usize, usize),
    /// The model could not be evaluated on the pair's features.
    #[error(transparent)]
    Model(#[from] crate::gp::GpError),
    /// The method has no DS-TWR form.
    #[error("{0} does not calibrate DS-TWR exchanges")]
    NotForTwr(Method),
    /// A DS-TWR exchange's stamps (after correction) give no ToF.
    #[error("the exchange's stamps give no ToF (missing, or degenerate intervals)")]
    Exchange,
    /// A reception of the exchange has no features (its receiver logged no diagnostics).
    #[error("a reception of the exchange has no features")]
    NoFeatures,
}

impl Skip {
    /// A stable name for counting (summary.json's `skipped_by_reason`).
    pub fn reason(&self) -> &'static str {
        match self {
            Skip::UnknownNode(_) => "unknown_node",
            Skip::UnseenPair(..) => "unseen_pair",
            Skip::NoTruth(..) => "no_truth",
            Skip::Model(_) => "model_error",
            Skip::NotForTwr(_) => "not_for_twr",
            Skip::Exchange => "degenerate_exchange",
            Skip::NoFeatures => "no_features",
        }
    }
}

/// A fitted calibration method.
pub trait Calibration: Send + Sync {
    /// Which method this is.
    fn method(&self) -> Method;
    /// The method's name in results.
    fn name(&self) -> &'static str {
        self.method().name()
    }
    /// The corrected range.
    ///
    /// Returns an error (a [`Skip`]) when the method cannot serve this pair: a pair or node it
    /// never saw in training, or a model that cannot be evaluated on its features.
    fn correct(&self, m: &PairMeasurement) -> Result<Corrected, Skip>;
    /// The corrected range of an SS-TWR or DS-TWR exchange ([`twr`]); range-level methods
    /// correct its [`twr::TwrExchange::pair_view`].
    ///
    /// Returns an error (a [`Skip`]) as [`Calibration::correct`] does, or if the method has no
    /// two-way form or the stamps give no ToF.
    fn correct_exchange(&self, m: &twr::TwrExchange) -> Result<Corrected, Skip> {
        self.correct(&m.pair_view().ok_or(Skip::Exchange)?)
    }
    /// Number of fitted parameters (for the scaling comparison).
    fn parameters(&self) -> usize;
}
