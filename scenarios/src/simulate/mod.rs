//! One simulation: the run with its observers (`run`, `observe`), the simulator's truth for
//! calib's oracle (`oracle`), the result types (`summary`, which imports nothing else of the
//! crate), and the radio's characterisation (`radio_report`).

pub mod observe;
pub mod oracle;
pub mod radio_report;
pub mod run;
pub mod summary;
