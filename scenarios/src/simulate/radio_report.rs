//! `catoa radio bias-sweep`: the receiver's ToA error against received level for one LOS
//! link swept 1–60 m (results/radio/bias-vs-level.csv and .png).

use crate::plot::{PlotError, Series, line_chart};
use plotters::style::RGBColor;
use radio_model::Dw1000Config;
use radio_model::characterise::{SweepPoint, bias_sweep};
use radio_model::receiver::aps011;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// bias-vs-level.csv's header.
pub const BIAS_HEADER: &str = "distance_m,rx_level_dbm,fp_level_dbm,toa_error_mean_m,toa_error_std_m";

#[derive(Debug, thiserror::Error)]
/// Why the radio characterisation cannot be written.
pub enum ReportError {
    #[error("{path}")]
    /// A file could not be written.
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    #[error(transparent)]
    /// The chart could not be drawn.
    Plot(#[from] PlotError),
}

/// The sweep's distances: 1 m, then every 2 m to 60 m.
pub fn sweep_distances() -> Vec<f64> {
    std::iter::once(1.0).chain((1..=30).map(|k| 2.0 * k as f64)).collect()
}

/// bias-vs-level.csv's rows.
pub fn bias_csv(points: &[SweepPoint]) -> String {
    let mut s = format!("{BIAS_HEADER}\n");
    for p in points {
        let _ = writeln!(
            s,
            "{},{:.3},{:.3},{:.5},{:.5}",
            p.distance_m, p.rx_level_dbm, p.fp_level_dbm, p.toa_error_mean_m, p.toa_error_std_m
        );
    }
    s
}

/// Run the sweep with `cfg` and write the CSV and the PNG into `dir`.
pub fn write_bias_sweep(dir: &Path, cfg: &Dw1000Config, seed: u64) -> Result<Vec<SweepPoint>, ReportError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ReportError::Io { path, source }
    };
    let points = bias_sweep(cfg, &sweep_distances(), 50, 40, seed);
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let csv = dir.join("bias-vs-level.csv");
    std::fs::write(&csv, bias_csv(&points)).map_err(io(&csv))?;
    let cm = |m: f64| m * 100.0;
    let lde = Series {
        name: "LDE on the simulated CIR: mean ± std (x: register RX level)",
        points: points.iter().map(|p| (p.rx_level_dbm, cm(p.toa_error_mean_m))).collect(),
        band: points
            .iter()
            .map(|p| {
                (p.rx_level_dbm, cm(p.toa_error_mean_m - p.toa_error_std_m), cm(p.toa_error_mean_m + p.toa_error_std_m))
            })
            .collect(),
        color: RGBColor(31, 119, 180),
        markers: true,
    };
    let true_level = Series {
        name: "LDE mean against the true RX level",
        points: points.iter().map(|p| (p.true_level_dbm, cm(p.toa_error_mean_m))).collect(),
        band: Vec::new(),
        color: RGBColor(44, 160, 44),
        markers: false,
    };
    let aps = Series {
        name: "APS011 table, 64 MHz PRF (per timestamp: range bias)",
        points: (0..=34).map(|k| -95.0 + k as f64).map(|l| (l, cm(aps011::range_bias_m(cfg.prf, l)))).collect(),
        band: Vec::new(),
        color: RGBColor(214, 39, 40),
        markers: false,
    };
    let png = dir.join("bias-vs-level.png");
    line_chart(
        &png,
        "ToA error against received level, one LOS link, 1-60 m",
        "received level (dBm)",
        "ToA error (cm)",
        &[lde, true_level, aps],
    )?;
    Ok(points)
}
