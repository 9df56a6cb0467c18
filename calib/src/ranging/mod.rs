//! Time-of-flight estimators on timestamp tables. Pure functions: they know timestamps, not
//! where the timestamps came from.
//!
//! A missing timestamp yields no estimate for every pair it affects, never a wrong one.

pub mod ads_twr;
pub mod smnr;
pub mod ss_twr;

pub use ads_twr::{CorrectedTof, DsTwrTimestamps, RxCorrections, ads_twr_corrected_tof_s, ads_twr_tof_s};
pub use smnr::{PairTof, SmnrOptions, SmnrPeriod, SmnrPeriodF64, StampTable, smnr_pair_tof_s, smnr_tofs};
pub use ss_twr::{CorrectedSsTof, SsTwrTimestamps, decawave_distance_m, ss_twr_corrected_tof_s, ss_twr_tof_s};
