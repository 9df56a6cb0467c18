//! `catoa twin fit`: fit a twin's handful of physical constants to real logs of the same
//! layout, on the fitting heights only (dataset_compare::FITTING_HEIGHTS_M), by a
//! deterministic coordinate search. Each candidate is the scenario with `--set`-style
//! overrides; it is simulated (outdoor_log) and compared cell by cell with the real rows
//! (calib::dataset::compare). The objective is the mean over fitting cells of
//!
//! ((Δ mean error) / 3 cm)² + ((Δ RSSI) / 2 dB)² + (ln(sd ratio) / ln 1.4)²
//!   + (ln(RSSI sd ratio) / ln 1.4)² + (ln(RSSI_fp sd ratio) / ln 1.4)²
//!   + Σ ((Δ first-path value) / 3 dB)² (threshold, FP_AMPL3, FP_AMPL1 against FP_AMPL2),
//!
//! the three bounds of results/twin/README.md as one scale, the levels' spreads within the
//! cell on the sd's scale (what fixes the registers' read-out noise, docs/physics.md §3d),
//! and the first path's shape. The held-out heights never enter.

use crate::scenario::load::{Override, ScenarioError, load};
use crate::twin::compare::is_fitting;
use crate::twin::real_data::RealDataError;
use calib::dataset::compare::{Bounds, compare};
use calib::dataset::outdoor::{ImportReport, OutdoorRow, import_dir, parse_file};
use serde::Serialize;
use std::path::Path;

/// One constant to fit: its dotted scenario key and the interval searched.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FitParam {
    /// Dotted key, as for `--set`.
    pub key: String,
    /// Lower end.
    pub low: f64,
    /// Upper end.
    pub high: f64,
}

impl FitParam {
    /// `key=low:high`.
    ///
    /// Returns an error naming the argument if it is not of that form or low ≥ high.
    pub fn parse(arg: &str) -> Result<Self, String> {
        let bad = || format!("--param {arg}: expected key=low:high with low < high");
        let (key, range) = arg.split_once('=').ok_or_else(bad)?;
        let (lo, hi) = range.split_once(':').ok_or_else(bad)?;
        let (low, high) = (lo.trim().parse::<f64>().map_err(|_| bad())?, hi.trim().parse::<f64>().map_err(|_| bad())?);
        if !(low < high && low.is_finite() && high.is_finite()) || key.trim().is_empty() {
            return Err(bad());
        }
        Ok(FitParam { key: key.trim().to_string(), low, high })
    }
}

/// The constants `catoa twin fit` searches when none are given: link budget, level curve,
/// self-noise, the gain's delay, receiver noise, the pulse's rising and falling widths, the
/// detector's threshold multiplier, antenna delay and pattern, and the sampling phase, stamp
/// jitter and the registers' read-out noise (docs/physics.md §3d). The diffuse
/// multipath (`radio.los_k_factor_db`) is not among them: freed with the first path's shape
/// in the objective, the fit drives it to no multipath at all (K = 30 dB), and the twin's
/// registers then carry none of what the real ones do (results/twin/README.md); pass it
/// with `--param` to search it.
pub fn default_params() -> Vec<FitParam> {
    let p = |key: &str, low, high| FitParam { key: key.into(), low, high };
    vec![
        p("radio.tx_power_dbm", -14.0, 4.0),
        p("radio.agc.knee_dbm", -92.0, -74.0),
        p("radio.agc.slope", 0.0, 0.6),
        p("radio.agc.self_noise_db", -60.0, -20.0),
        p("radio.agc.delay_ps_per_db", 0.0, 100.0),
        p("radio.noise_dbm", -130.0, -100.0),
        p("radio.pulse.sigma_s", 0.2e-9, 1.5e-9),
        p("radio.pulse.fall_sigma_s", 0.2e-9, 3.0e-9),
        p("radio.ntm", 8.0, 40.0),
        p("hardware.antenna_delay_mean_s", 256.0e-9, 258.0e-9),
        p("radio.antenna.delay_cos1_m", 0.0, 0.08),
        p("radio.sampling_phase_taps", 0.0, 0.99),
        p("radio.stamp_jitter_s", 0.0, 300e-12),
        p("radio.fp_ampl_noise_db", 0.0, 4.0),
        p("radio.cir_pwr_noise_db", 0.0, 4.0),
    ]
}

/// What a fit found.
#[derive(Clone, Debug, Serialize)]
pub struct FitResult {
    /// The constants searched, with their final values.
    pub params: Vec<FitParam>,
    /// Final value of each constant.
    pub values: Vec<f64>,
    /// Objective at the start and after each sweep.
    pub objective_by_sweep: Vec<f64>,
    /// Candidates simulated.
    pub evaluations: usize,
    /// Exchanges per cell while fitting.
    pub periods: u64,
    /// The `--set` arguments that reproduce the fitted twin.
    pub set: Vec<String>,
}

/// Why a fit cannot run.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// The scenario or a candidate does not load.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The real logs do not import.
    #[error(transparent)]
    Real(#[from] RealDataError),
    /// A candidate's simulation failed.
    #[error(transparent)]
    Run(#[from] crate::simulate::run::RunError),
    /// The scenario does not write the outdoor layout.
    #[error("{0}: not an outdoor-layout twin (needs output.dataset = \"outdoor_static\")")]
    NotATwin(std::path::PathBuf),
}

fn overrides(params: &[FitParam], values: &[f64], periods: u64) -> Result<Vec<Override>, ScenarioError> {
    let mut v: Vec<Override> = params
        .iter()
        .zip(values)
        .map(|(p, x)| Override::parse(&format!("{}={x:e}", p.key)))
        .collect::<Result<_, _>>()?;
    v.push(Override::parse(&format!("periods={periods}"))?);
    Ok(v)
}

/// The twin's rows for a scenario file and overrides, read back by the real importer.
///
/// Returns an error if the scenario does not load or a cell's simulation fails.
pub fn twin_rows(file: &Path, set: &[Override]) -> Result<Vec<OutdoorRow>, FitError> {
    let s = load(file, set)?;
    if s.output.dataset.is_none() {
        return Err(FitError::NotATwin(file.to_path_buf()));
    }
    let cells = crate::twin::outdoor_log::simulate_cells(&s)?;
    let mut report = ImportReport::default();
    let mut rows = Vec::new();
    for c in &cells {
        let rel = crate::twin::outdoor_log::cell_path(c.anchor_height_m, c.distance_m);
        let text = c.csv.as_str();
        let rel_s = rel.display().to_string();
        // Our own writer's rows: an import error here is a bug worth surfacing.
        let got = parse_file(text, &rel, &rel_s, c.anchor_height_m, c.distance_m, &mut report)
            .map_err(|e| FitError::Real(RealDataError::Dataset(e)))?;
        rows.extend(got);
    }
    Ok(rows)
}

/// The objective on the fitting heights (see the module docs).
pub fn objective(real: &[OutdoorRow], twin: &[OutdoorRow]) -> f64 {
    let b = Bounds::default();
    let cmp = compare(real, twin);
    let cells: Vec<_> = cmp.cells.iter().filter(|c| is_fitting(c.anchor_height_m)).collect();
    // A cell the twin lost entirely counts as far off.
    let missing = cmp.only_real.iter().filter(|(h, _)| is_fitting(*h)).count() as f64;
    let sum: f64 = cells
        .iter()
        .map(|c| {
            let m = (c.twin.mean_error_m - c.real.mean_error_m) / b.mean_error_m;
            let r = (c.twin.mean_rssi_dbm - c.real.mean_rssi_dbm) / b.rssi_db;
            // A spread's ratio on the sd bound's scale.
            let ratio = |twin: f64, real: f64| (twin / real).max(1e-6).ln() / b.sd_ratio.1.ln();
            let s = ratio(c.twin.sd_error_m, c.real.sd_error_m);
            let f = ratio(c.twin.sd_rssi_fp_db, c.real.sd_rssi_fp_db);
            let g = ratio(c.twin.sd_rssi_db, c.real.sd_rssi_db);
            // The first path's shape: the threshold, the tap before FP_AMPL2 and the one after.
            let [t, e3, e1] = c.edge_differences_db().map(|d| d / b.edge_db);
            m * m + r * r + s * s + f * f + g * g + t * t + e3 * e3 + e1 * e1
        })
        .sum();
    (sum + 100.0 * missing) / (cells.len() as f64 + missing).max(1.0)
}

/// Fit `params` of the twin `file` to the real logs in `real_dir`, starting from the
/// scenario's own values (or the interval's middle where it has none), with `periods`
/// exchanges per cell and `sweeps` passes of the coordinate search.
///
/// Returns an error if the scenario or the logs do not load, or a simulation fails.
pub fn fit(
    file: &Path,
    real_dir: &Path,
    params: &[FitParam],
    start: &[f64],
    periods: u64,
    sweeps: usize,
    mut progress: impl FnMut(&str),
) -> Result<FitResult, FitError> {
    let (real, _) = import_dir(real_dir).map_err(RealDataError::from)?;
    let mut evaluations = 0usize;
    let mut eval = |values: &[f64]| -> Result<f64, FitError> {
        evaluations += 1;
        let rows = twin_rows(file, &overrides(params, values, periods)?)?;
        Ok(objective(&real, &rows))
    };
    let mut x = start.to_vec();
    let mut best = eval(&x)?;
    let mut history = vec![best];
    progress(&format!("start: objective {best:.4}"));
    // Steps start at a quarter of each interval and halve after every sweep.
    let mut step: Vec<f64> = params.iter().map(|p| (p.high - p.low) / 4.0).collect();
    for sweep in 0..sweeps {
        for k in 0..params.len() {
            for dir in [1.0, -1.0] {
                loop {
                    let mut y = x.clone();
                    y[k] = (x[k] + dir * step[k]).clamp(params[k].low, params[k].high);
                    if y[k] == x[k] {
                        break;
                    }
                    let f = eval(&y)?;
                    if f < best {
                        best = f;
                        x = y;
                    } else {
                        break;
                    }
                }
            }
        }
        step.iter_mut().for_each(|s| *s /= 2.0);
        history.push(best);
        let now: Vec<String> = params.iter().zip(&x).map(|(p, v)| format!("{}={v:.4e}", p.key)).collect();
        progress(&format!("sweep {}/{sweeps}: objective {best:.4} [{}]", sweep + 1, now.join(", ")));
    }
    let set = params.iter().zip(&x).map(|(p, v)| format!("{}={v:e}", p.key)).collect();
    Ok(FitResult { params: params.to_vec(), values: x, objective_by_sweep: history, evaluations, periods, set })
}

/// A parameter's value in the scenario as loaded, if it is a number there.
pub fn current_value(file: &Path, key: &str) -> Result<Option<f64>, ScenarioError> {
    let s = load(file, &[])?;
    let v = toml::Value::try_from(&s).ok();
    let mut at = v.as_ref();
    for seg in key.split('.') {
        at = at.and_then(|t| t.get(seg));
    }
    Ok(at.and_then(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64))))
}
