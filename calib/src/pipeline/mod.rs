//! The user's three steps, each written once and called by every front end: the `catoa`
//! CLI, the Python package and the scenario experiments.
//!
//! | step | in | out | function |
//! |---|---|---|---|
//! | warm start (eq. 8) | a log and the nodes' positions | a [`TrainedModel`] | [`crate::log::train_warm`] |
//! | cold start (eq. 9) | a model and one or several logs of new nodes | an [`OffsetsFile`] | [`calibrate_logs`] (logs), [`calibrate_pairs`], [`calibrate_layouts`] (measurements) |
//! | apply (eq. 10) | a model, offsets and a log | ranges with σ, positions per period | [`apply`] |
//!
//! The offsets file is the cold start's result on disk: each o with its standard error,
//! positions, links and the quality review ([`crate::cold_start::review`]).
//!
//! [`TrainedModel`]: crate::model::TrainedModel

mod apply;
mod calibrate;
mod localize;
mod offsets;

pub use apply::{Applied, AppliedRange, ApplyOptions, LOCALIZED_HEADER, RANGES_HEADER, apply};
pub use calibrate::{
    AntennaData, CalibrateOptions, Calibrated, NamedLayout, calibrate_layouts, calibrate_logs, calibrate_pairs,
    cold_measurements,
};
pub use localize::{PeriodFixes, PeriodRanges, localize_periods};
pub use offsets::{AntennaOffsets, LayoutFit, OFFSETS_FORMAT, OFFSETS_VERSION, OffsetsError, OffsetsFile};

use crate::cold_start::{ColdStartError, Concern};
use crate::log::{LogError, WarmStartError};

/// Why a step of the pipeline cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// A log or positions file cannot be used.
    #[error(transparent)]
    Log(#[from] LogError),
    /// A log is not the model's data, or gives nothing to use.
    #[error(transparent)]
    Data(#[from] WarmStartError),
    /// The cold start refuses the data.
    #[error(transparent)]
    ColdStart(#[from] ColdStartError),
    /// An offsets file cannot be read or written.
    #[error(transparent)]
    Offsets(#[from] OffsetsError),
    /// One layout of a cold start over several is refused.
    #[error("{name}: {source}")]
    Layout {
        /// The layout (its log).
        name: String,
        /// Why.
        source: ColdStartError,
    },
    /// The quality gate raised concerns and the cold start was strict.
    #[error(
        "strict: the cold start raises {} concern(s), nothing written:\n  {}",
        .0.len(),
        crate::text::bounded_lines(.0.iter())
    )]
    Concerns(Vec<Concern>),
    /// A cold start was given no log.
    #[error("a cold start needs at least one log")]
    NoLog,
    /// The all-antenna cold start was asked of several layouts.
    #[error("the all-antenna cold start (antennas_m) takes one log: it fits one layout")]
    AntennasWithLayouts,
    /// The antenna layout does not match the nodes.
    #[error("antennas_m gives {given} antennas, the nodes have {nodes}")]
    AntennaCount {
        /// Antennas given.
        given: usize,
        /// Antennas per node in the log.
        nodes: usize,
    },
    /// Fewer offsets than nodes.
    #[error(
        "{offsets} offsets{}, the log {log} has {nodes} nodes (calibrate the new ones with a cold start: `catoa calibrate --log`)",
        if *from_model { " (the model's warm-start nodes)" } else { "" }
    )]
    TooFewOffsets {
        /// Offsets given.
        offsets: usize,
        /// The log.
        log: String,
        /// Its nodes.
        nodes: usize,
        /// Whether they are the model's own.
        from_model: bool,
    },
    /// The measurements' features are not the model's.
    #[error("the model takes {model} features, the data gives {data}")]
    Features {
        /// The model's.
        model: usize,
        /// The data's.
        data: usize,
    },
}
