//! Training the CATOA ToA-error model and using it.

pub mod adam;
pub mod init;
pub mod params;
pub mod settings;
pub mod train;
pub mod trained;

pub use adam::{AdamConfig, OptimisationSummary, Progress};
pub use params::KernelKind;
pub use settings::TrainSettings;
pub use train::{ModelConfig, PairSet, ToaSet, TrainError, train_pairwise, train_toa};
pub use trained::{DataDescription, ModelError, TrainedModel, ZetaPrediction};
