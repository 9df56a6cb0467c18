//! Training the CATOA ToA-error model and using it.

pub mod adam;
#[cfg(feature = "train")]
pub mod init;
pub mod params;
#[cfg(feature = "train")]
pub mod settings;
#[cfg(feature = "train")]
pub mod train;
pub mod trained;

pub use adam::{AdamConfig, OptimisationSummary, Progress};
pub use params::KernelKind;
#[cfg(feature = "train")]
pub use settings::TrainSettings;
#[cfg(feature = "train")]
pub use train::{ModelConfig, PairSample, PairSet, ToaSet, TrainError, train_pairwise, train_toa};
pub use trained::{DataDescription, ModelError, TrainedModel, ZetaPrediction};
