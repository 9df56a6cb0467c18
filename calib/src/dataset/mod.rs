//! Real DW1000 logs: importers for public datasets and the cross-validation of the
//! calibration methods on them. Nothing here knows about the simulator.

pub mod compare;
pub mod convert;
#[cfg(feature = "train")]
pub mod cv;
#[cfg(feature = "train")]
pub mod log_cv;
pub mod outdoor;
