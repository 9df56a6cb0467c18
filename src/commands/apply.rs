//! `catoa apply`: calibrate every pair and exchange of a log with a model and the nodes' offsets; writes
//! ranges.csv and, with `--localize`, the positions of every period.

use anyhow::Result;
use calib::pipeline::{ApplyOptions, OffsetsFile, apply};
use std::path::{Path, PathBuf};

/// `catoa apply`'s arguments.
#[derive(clap::Args)]
pub struct Args {
    /// Model file from `catoa train`.
    model: PathBuf,
    /// Offsets file from `catoa calibrate`; without it, the model's own warm-start nodes'.
    #[arg(long)]
    offsets: Option<PathBuf>,
    /// The catoa-log to calibrate (SM-NR pairs, SS-TWR and DS-TWR exchanges alike).
    #[arg(long)]
    log: PathBuf,
    /// Reference positions: ranges.csv gains true_range_m and the errors are printed.
    #[arg(long)]
    positions: Option<PathBuf>,
    /// Only these periods of the log: `A..B` (B excluded), `A..` or `..B`.
    #[arg(long, value_parser = calib::log::PeriodRange::parse)]
    periods: Option<calib::log::PeriodRange>,
    /// Ranges file to write.
    #[arg(long, default_value = "ranges.csv")]
    out: PathBuf,
    /// Also localize every period from the calibrated ranges (weighted by their
    /// variances) into `<OUT stem>-positions.csv` (arbitrary frame).
    #[arg(long)]
    localize: bool,
}

/// Where `apply --localize` writes positions: beside `out`, `<stem>-positions.csv`.
fn localized_path(out: &Path) -> PathBuf {
    let stem = out.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "ranges".into());
    out.with_file_name(format!("{stem}-positions.csv"))
}

/// Apply and write.
pub fn run(a: Args) -> Result<()> {
    let model = calib::model::TrainedModel::load(&a.model)?;
    let offsets = a.offsets.as_deref().map(OffsetsFile::load).transpose()?;
    let positions = a.positions.as_deref().map(calib::log::read_positions).transpose()?;
    let log = super::read_log(&a.log, a.periods)?;
    let r = apply(&model, offsets.as_ref(), &log, positions.as_ref(), &ApplyOptions::localizing(a.localize))?;
    // Both files are formed before either is written.
    let positions_csv = r.positions_csv();
    super::write(&a.out, r.ranges_csv().as_bytes())?;
    if let Some(text) = &positions_csv {
        super::write(&localized_path(&a.out), text.as_bytes())?;
    }
    let skipped: usize = r.skipped.values().sum();
    println!(
        "{}: {} ranges calibrated, {} skipped {:?}; {} pair-periods without an estimate, {} without features",
        a.log.display(),
        r.ranges.len(),
        skipped,
        r.skipped,
        r.pairs.missing_estimates,
        r.pairs.without_features
    );
    if let Some(x) = &r.exchanges {
        println!("{}", super::exchange_summary(x));
    }
    if let Some((raw, cal)) = &r.errors {
        println!(
            "against the positions: raw RMSE {:.4} m (mean {:+.4}), calibrated RMSE {:.4} m (mean {:+.4})",
            raw.rmse, raw.mean, cal.rmse, cal.mean
        );
    }
    if let Some(fixes) = &r.localized {
        println!(
            "localized {} periods ({} could not be) -> {}",
            fixes.fixes.len(),
            fixes.failures.len(),
            localized_path(&a.out).display()
        );
        for (p, e) in fixes.failures.iter().take(5) {
            eprintln!("warning: period {p}: {e}");
        }
    }
    println!("-> {}", a.out.display());
    Ok(())
}
