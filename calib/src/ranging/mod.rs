//! Time-of-flight estimators on timestamp tables. Pure functions: they know timestamps, not
//! where the timestamps came from.
//!
//! A missing timestamp yields no estimate for every pair it affects, never a wrong one.

pub mod ads_twr;
pub mod smnr;
pub mod ss_twr;

pub use ads_twr::{CorrectedTof, DsTwrTimestamps, RxCorrections, ads_twr_corrected_tof_s, ads_twr_tof_s};
pub use smnr::{PairTof, SmnrOptions, SmnrPeriod, SmnrPeriodF64, StampTable, smnr_pair_tof_s, smnr_tofs};
/// A ranging protocol, as a model records what it was trained on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Protocol {
    /// Simultaneous multi-node ranging, the paper's protocol (eqs. 1–2).
    Smnr,
    /// Single-sided two-way ranging (poll, response).
    SsTwr,
    /// Double-sided two-way ranging (poll, response, final), the asymmetric form.
    DsTwr,
}

impl std::fmt::Display for Protocol {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Protocol::Smnr => "smnr",
            Protocol::SsTwr => "ss_twr",
            Protocol::DsTwr => "ds_twr",
        })
    }
}

pub use ss_twr::{CorrectedSsTof, SsTwrTimestamps, decawave_distance_m, ss_twr_corrected_tof_s, ss_twr_tof_s};
