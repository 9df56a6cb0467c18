//! One file per subcommand: each parses its arguments (clap), calls one library function and
//! prints what it did. The work is the libraries': calib's pipeline for logs, scenarios' for
//! simulations.

pub mod apply;
pub mod calibrate;
pub mod dataset;
pub mod eval;
pub mod progress;
pub mod radio;
pub mod run;
pub mod sweep;
pub mod train;
pub mod twin;
pub mod watch;

use anyhow::Result;
use std::path::Path;

/// A `--features` value: one of the feature sets' names.
pub fn feature_set(name: &str) -> Result<calib::features::FeatureSet, calib::features::UnknownFeatureSet> {
    name.parse()
}

/// Read a log, keeping the periods `periods` takes.
pub fn read_log(path: &Path, periods: Option<calib::log::PeriodRange>) -> Result<calib::log::Log> {
    let mut log = calib::log::read_log(path)?;
    if let Some(p) = periods {
        log.keep_periods(p)?;
    }
    Ok(log)
}

/// Write `bytes` to `path` whole or not at all.
pub fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    calib::files::write_atomically(path, bytes)
        .map_err(|(p, e)| anyhow::Error::new(e).context(format!("writing {}", p.display())))
}

/// A cross-validation's pooled scores, one line per method.
pub fn print_scores(s: &scenarios::twin::real_data::PooledScores) {
    for (m, rmse) in &s.ranging_rmse_m {
        let extra = match (s.nll.get(m), s.coverage_95.get(m)) {
            (Some(n), Some(c)) => format!(", NLL {n:.3}, 95 % coverage {c:.3}"),
            _ => String::new(),
        };
        println!("  {m:12} ranging RMSE {rmse:.4} m{extra}");
    }
}

/// One line on what became of a log's two-way exchanges.
pub fn exchange_summary(x: &calib::log::TwrReport) -> String {
    format!(
        "two-way exchanges: {} of {} ranged ({} missing a stamp, {} degenerate, {} without features on every reception; {} overheard rows unused)",
        x.ranged, x.exchanges, x.missing_stamp, x.degenerate, x.without_features, x.overheard_rows
    )
}

/// One paragraph on what a log held and what became of it.
pub fn log_summary(log: &Path, r: &calib::log::LogReport, p: &calib::log::PairReport) -> String {
    format!(
        "{}: {} rows ({} received, {} lost, {} without diagnostics, {} TX-only); {} SM-NR periods, {} pairs; left out: {} pair-periods without an estimate, {} without features on both ToAs, {} rows of frames without a TX stamp{}, {} TWR rows",
        log.display(),
        r.rows,
        r.received,
        r.lost,
        r.without_diagnostics,
        r.tx_only,
        p.periods,
        p.pairs,
        p.missing_estimates,
        p.without_features,
        p.frames_without_tx,
        if p.frames_without_tx_lines.is_empty() {
            String::new()
        } else {
            format!(" (lines {:?})", p.frames_without_tx_lines)
        },
        p.other_kinds
    )
}
