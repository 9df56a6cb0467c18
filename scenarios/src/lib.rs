#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod build;
pub mod dataset_compare;
pub mod experiment;
pub mod load;
pub mod method_result;
pub mod observe;
pub mod online_refinement;
pub mod oracle;
pub mod outdoor_log;
pub mod output;
pub mod plot;
pub mod radio_report;
pub mod real_data;
pub mod run;
pub mod schema;
pub mod staged;
pub mod summary;
pub mod sweep;
pub mod sweep_aggregate;
pub mod sweep_dir;
pub mod sweep_plot;
pub mod sweep_store;
pub mod tools;
pub mod tracking_experiment;
pub mod twin_fit;
pub mod validate;

pub use load::{Override, ScenarioError, load, parse};
pub use output::{DirOptions, OutputError, run_to_dir};
pub use run::{RunError, RunOptions, RunOutput, run_scenario};
pub use schema::Scenario;
pub use summary::Summary;
