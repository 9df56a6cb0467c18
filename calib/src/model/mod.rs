//! Training the CATOA ToA-error model and using it.

pub(crate) mod adam;
#[cfg(feature = "train")]
pub mod closure;
#[cfg(feature = "train")]
pub(crate) mod init;
#[cfg(feature = "train")]
pub(crate) mod params;
#[cfg(feature = "train")]
pub mod settings;
#[cfg(feature = "train")]
pub mod train;
pub mod trained;

/// The kernel family. The paper uses an isotropic unit-variance kernel; ARD with a learned
/// variance is the default.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KernelKind {
    #[default]
    /// ARD: a variance and one lengthscale per input.
    Ard,
    /// The paper's: unit variance, one lengthscale.
    IsotropicUnit,
}

/// Largest inducing set of either GP: training refuses more, and the on-node calibrator's
/// stack buffers hold this many.
pub const MAX_INDUCING: usize = 512;
/// Most features per ToA a model may take (the on-node calibrator's stack buffers).
pub const MAX_FEATURES: usize = 64;

pub use adam::{AdamConfig, OptimisationSummary, Progress};
#[cfg(feature = "train")]
pub use closure::{Closure, ClosureConfig, Cycle, LinkResidual, closure};
#[cfg(feature = "train")]
pub use settings::{SettingsError, TrainSettings};
#[cfg(feature = "train")]
pub use train::{ModelConfig, PairForm, PairSample, PairSet, ToaSet, TrainError, train_pairwise, train_toa};
pub use trained::{DataDescription, ModelError, TrainedModel, ZetaPrediction};
