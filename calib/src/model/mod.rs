//! Training the CATOA ToA-error model and using it.

pub mod adam;
pub mod init;
pub mod params;
pub mod train;
pub mod trained;

pub use adam::{AdamConfig, OptimisationSummary, Progress};
pub use params::KernelKind;
pub use train::{ModelConfig, PairSet, ToaSet, TrainError, train_pairwise, train_toa};
pub use trained::{ModelError, TrainedModel, ZetaPrediction};
