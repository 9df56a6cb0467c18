//! The entry types of calib, for `use calib::prelude::*`: reading logs and models, features,
//! applying a model (prediction, on-node calibration, a method's correction of a pair), the
//! cold start and localization; with the `train` feature, training.

pub use crate::SPEED_OF_LIGHT_MPS;
pub use crate::baselines::catoa::Catoa;
pub use crate::baselines::{Calibration, Corrected, PairMeasurement};
pub use crate::calibrator::{Calibrated, OnNodeCalibrator};
pub use crate::cold_start::{ColdMeasurement, ColdStartConfig, ColdStartResult, cold_start};
pub use crate::features::{AntennaRegisters, Prf, antenna_features, frame_features};
pub use crate::localization::{RangeObservation, aligned_rmse, localize};
pub use crate::log::{
    Log, LogError, LogRow, PairOptions, Positions, SmnrPairs, model_pairs, read_log, read_positions, smnr_pairs,
};
pub use crate::model::{DataDescription, ModelError, TrainedModel, ZetaPrediction};
pub use crate::ranging::{SmnrOptions, SmnrPeriod, smnr_tofs};

#[cfg(feature = "train")]
pub use crate::log::train_warm;
#[cfg(feature = "train")]
pub use crate::model::{ModelConfig, PairSet, ToaSet, TrainSettings, train_pairwise, train_toa};
