//! `catoa dataset eval`, `features`, `convert` and `compare`: real DW1000 logs in the outdoor static
//! dataset's layout, their grouped cross-validation, and real against twin.

use super::progress::spinner;
use anyhow::Result;
use clap::Subcommand;
use std::path::PathBuf;

/// `catoa dataset`'s subcommands.
#[derive(Subcommand)]
pub enum Command {
    /// Grouped K-fold cross-validation (grouped by anchor height) of raw, constant,
    /// shalaby2023 and catoa on a directory of the outdoor static UWB dataset's layout
    /// (`height_<cm>cm/<m>m.csv`, directly or one level down): writes OUT/summary.json,
    /// folds.csv, predictions.csv and error-vs-level.png.
    Eval {
        dir: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "results/real-data/los")]
        out: PathBuf,
        /// Number of folds (at most the number of anchor heights).
        #[arg(long, default_value_t = 5)]
        folds: usize,
        /// catoa's feature set: paper (P_R, P_F), leading-edge, level-gap, noise or all.
        #[arg(long, default_value = "paper", value_parser = super::feature_set)]
        features: calib::features::FeatureSet,
    },
    /// The same grouped cross-validation of catoa on every feature set (paper, leading-edge,
    /// level-gap, noise, all), the same folds for each: writes OUT/summary.json (each set's
    /// pooled RMSE, 95 % coverage, NLL and per-fold RMSE, and the best set whose coverage is
    /// in 0.93–0.97) and sets.csv.
    Features {
        dir: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "results/real-data/features")]
        out: PathBuf,
        /// Number of folds (at most the number of anchor heights).
        #[arg(long, default_value_t = 5)]
        folds: usize,
        /// catoa's inducing points of b (default: `dataset eval`'s, 16).
        #[arg(long)]
        inducing_b: Option<usize>,
        /// catoa's inducing points of g (default: `dataset eval`'s, 8).
        #[arg(long)]
        inducing_g: Option<usize>,
        /// catoa's Adam steps at most (default: `dataset eval`'s, 800).
        #[arg(long)]
        iterations: Option<usize>,
    },
    /// Write a directory of the outdoor dataset's layout as one catoa-log v2 (OUT: one SS-TWR
    /// exchange per imported row, a `session` column holding the anchor height in m) and its
    /// positions beside it (OUT with `-positions.csv` for `.csv`: the anchor per period, one
    /// period per file). `catoa eval --log OUT --positions … --group-by session` then gives
    /// `dataset eval`'s figures.
    Convert {
        dir: PathBuf,
        /// The log to write (`.csv`).
        #[arg(long)]
        out: PathBuf,
    },
    /// Real logs against a twin's logs of the same layout, per (height, distance) cell and
    /// per distance, on the fitting heights and the held-out ones: writes OUT/summary.json,
    /// cells.csv, distances.csv and plots.
    Compare {
        /// The real logs (the dataset's layout).
        real: PathBuf,
        /// The twin's logs (e.g. OUT/dataset of `catoa run scenarios/twins/outdoor-static.toml`).
        twin: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
}

/// Run the subcommand.
pub fn run(c: Command) -> Result<()> {
    match c {
        Command::Eval { dir, out, folds, features } => eval(dir, out, folds, features),
        Command::Features { dir, out, folds, inducing_b, inducing_g, iterations } => {
            select(dir, out, folds, inducing_b, inducing_g, iterations)
        }
        Command::Compare { real, twin, out } => compare(real, twin, out),
        Command::Convert { dir, out } => convert(dir, out),
    }
}

/// `dataset convert`.
fn convert(dir: PathBuf, out: PathBuf) -> Result<()> {
    let Some(stem) = out.to_str().and_then(|s| s.strip_suffix(".csv")) else {
        anyhow::bail!("--out {}: the log's name must end in .csv (its positions go beside it)", out.display());
    };
    let positions = PathBuf::from(format!("{stem}-positions.csv"));
    let (rows, report) = calib::dataset::outdoor::import_dir(&dir)?;
    if rows.is_empty() {
        anyhow::bail!("{}: no row could be imported (skipped: {:?})", dir.display(), report.skipped);
    }
    let c = calib::dataset::convert::outdoor_to_log(&rows);
    super::write(&positions, c.positions_csv.as_bytes())?;
    super::write(&out, c.log_csv.as_bytes())?;
    println!(
        "{}: {} rows read, {} imported, {} skipped {:?}, {} files ({} empty)",
        dir.display(),
        report.rows_read,
        rows.len(),
        report.skipped_total(),
        report.skipped,
        report.files,
        report.empty_files.len()
    );
    println!("-> {} ({} exchanges, {} periods), {}", out.display(), c.exchanges, c.periods, positions.display());
    Ok(())
}

/// `dataset eval`.
fn eval(dir: PathBuf, out: PathBuf, folds: usize, features: calib::features::FeatureSet) -> Result<()> {
    let bar = spinner()?;
    let s =
        scenarios::twin::real_data::eval_to_dir(&dir, &out, folds, features, |line| bar.set_message(line.to_string()));
    bar.finish_and_clear();
    let s = s?;
    let skipped: usize = s.skipped.values().sum();
    println!(
        "{}: {} rows read, {} imported, {} skipped {:?}, {} files ({} empty)",
        s.dataset,
        s.import.rows_read,
        s.rows,
        skipped,
        s.skipped,
        s.import.files,
        s.import.empty_files.len()
    );
    super::print_scores(&s.scores);
    println!("-> {}", out.join("summary.json").display());
    Ok(())
}

/// `dataset features`.
fn select(
    dir: PathBuf,
    out: PathBuf,
    folds: usize,
    inducing_b: Option<usize>,
    inducing_g: Option<usize>,
    iterations: Option<usize>,
) -> Result<()> {
    let mut model = calib::dataset::cv::default_model_config();
    model.inducing_b = inducing_b.unwrap_or(model.inducing_b);
    model.inducing_g = inducing_g.unwrap_or(model.inducing_g);
    model.adam.max_iterations = iterations.unwrap_or(model.adam.max_iterations);
    model.validate().map_err(|e| anyhow::anyhow!("--{} = {}: {}", e.field.replace('_', "-"), e.value, e.bound))?;
    let bar = spinner()?;
    let s = scenarios::twin::real_data::select_features(&dir, &out, folds, &model, |line| {
        bar.set_message(line.to_string())
    });
    bar.finish_and_clear();
    let s = s?;
    println!("{}: {} rows, {} folds by anchor height; catoa per feature set:", s.dataset, s.rows, s.folds);
    for set in &s.sets {
        println!(
            "  {:<13} RMSE {:.4} m, 95 % coverage {:.3}, NLL {:.3}",
            set.features.name(),
            set.rmse_m,
            set.coverage_95,
            set.nll
        );
    }
    match s.best {
        Some(b) => println!("best with coverage in {:?}: {b}", s.coverage_band),
        None => println!("no set's coverage is in {:?}", s.coverage_band),
    }
    println!("-> {}", out.join("summary.json").display());
    Ok(())
}

/// `dataset compare`.
fn compare(real: PathBuf, twin: PathBuf, out: PathBuf) -> Result<()> {
    let (s, _) = scenarios::twin::compare::compare_to_dir(&real, &twin, &out)?;
    println!(
        "{} real rows vs {} twin rows, {} cells in both ({} only real, {} only twin)",
        s.real_import.rows_imported,
        s.twin_import.rows_imported,
        s.all.cells,
        s.only_real.len(),
        s.only_twin.len()
    );
    for (name, sh) in [("fitting", &s.fitting), ("validation", &s.validation), ("all", &s.all)] {
        println!(
            "  {name:10} {:3} cells: mean error within {:.0} cm {:5.1} %, sd ratio in [{}, {}] {:5.1} %, RSSI within {} dB {:5.1} %, median KS {:.2}",
            sh.cells,
            s.bounds.mean_error_m * 100.0,
            sh.mean_error * 100.0,
            s.bounds.sd_ratio.0,
            s.bounds.sd_ratio.1,
            sh.sd_ratio * 100.0,
            s.bounds.rssi_db,
            sh.rssi * 100.0,
            sh.median_ks
        );
    }
    let c = &s.ceiling;
    for (name, ce) in [("fitting", &c.fitting), ("validation", &c.validation), ("all", &c.all)] {
        println!(
            "  ceiling of a height-blind twin, {name:10}: mean error {:5.1} %, sd ratio {:5.1} %, RSSI {:5.1} %",
            ce.mean_error * 100.0,
            ce.sd_ratio * 100.0,
            ce.rssi * 100.0
        );
    }
    println!("-> {}", out.join("summary.json").display());
    Ok(())
}
