//! `catoa run --rerun`: viz's watcher (the binary's `rerun` feature); without the feature
//! the flag is refused and the binary holds no rerun code.

use anyhow::Result;
use std::path::{Path, PathBuf};

/// Run the scenario with the logger beside it.
#[cfg(feature = "rerun")]
pub fn run(
    scenario_file: &Path,
    overrides: &[scenarios::Override],
    out: Option<&Path>,
    catoa: Option<(calib::model::TrainedModel, Vec<f64>)>,
    sink: &str,
    cir: Option<&str>,
) -> Result<(PathBuf, scenarios::Summary)> {
    let mut options = viz::watch::WatchOptions::new(sink.parse()?);
    options.cir_link = cir.map(str::to_string);
    options.catoa = catoa;
    Ok(viz::watch::watch(scenario_file, overrides, out, options)?)
}

/// Without the `rerun` feature the flag is refused; the binary holds no rerun code.
#[cfg(not(feature = "rerun"))]
pub fn run(
    _scenario_file: &Path,
    _overrides: &[scenarios::Override],
    _out: Option<&Path>,
    _catoa: Option<(calib::model::TrainedModel, Vec<f64>)>,
    _sink: &str,
    _cir: Option<&str>,
) -> Result<(PathBuf, scenarios::Summary)> {
    anyhow::bail!(
        "--rerun: this catoa was built without rerun support; rebuild with `cargo build --release --features rerun`"
    )
}
