//! The workspace's one integration-test binary.

mod baselines;
mod cold_start_nlos;
mod common;
mod constants;
mod determinism;
mod distributed;
mod ds_twr;
mod feature_sets;
mod fidelity;
mod ideal_smnr;
mod logs;
mod motion;
mod mutations;
mod on_node;
mod paper;
mod placements;
mod radio;
mod real_data;
mod scenario_errors;
mod sweep;
mod sweep_shards;
mod tools;
mod tracking;
mod twr_logs;
#[cfg(feature = "rerun")]
mod viz;
