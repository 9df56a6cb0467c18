//! Training the CATOA ToA-error model and using it.

pub(crate) mod adam;
#[cfg(feature = "train")]
pub(crate) mod init;
pub(crate) mod params;
#[cfg(feature = "train")]
pub mod settings;
#[cfg(feature = "train")]
pub mod train;
pub mod trained;

/// Largest inducing set of either GP: training refuses more, and the on-node calibrator's
/// stack buffers hold this many.
pub const MAX_INDUCING: usize = 512;
/// Most features per ToA a model may take (the on-node calibrator's stack buffers).
pub const MAX_FEATURES: usize = 64;

pub use adam::{AdamConfig, OptimisationSummary, Progress};
pub use params::KernelKind;
#[cfg(feature = "train")]
pub use settings::{SettingsError, TrainSettings};
#[cfg(feature = "train")]
pub use train::{ModelConfig, PairSample, PairSet, ToaSet, TrainError, train_pairwise, train_toa};
pub use trained::{DataDescription, ModelError, TrainedModel, ZetaPrediction};
