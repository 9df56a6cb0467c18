#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod experiment;
pub mod output;
pub mod plot;
pub mod scenario;
pub mod simulate;
pub mod staged;
pub mod sweep;
pub mod twin;

pub use output::{DirOptions, OutputError, run_to_dir};
pub use scenario::load::{Override, ScenarioError, load, parse};
pub use scenario::schema::Scenario;
pub use simulate::run::{RunError, RunOptions, RunOutput, run_scenario};
pub use simulate::summary::Summary;
