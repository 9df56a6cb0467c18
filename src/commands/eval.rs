//! `catoa eval`: the grouped cross-validation of raw, constant, per-node offsets,
//! shalaby2023 and catoa on any catoa-log with positions.

use super::progress::spinner;
use anyhow::Result;
use std::path::PathBuf;

/// `catoa eval`'s arguments.
#[derive(clap::Args)]
pub struct Args {
    /// The log (catoa-log v1 or v2: SM-NR pairs, SS-TWR and DS-TWR exchanges).
    #[arg(long)]
    log: PathBuf,
    /// Its positions (`node,x_m,y_m,z_m` or per period).
    #[arg(long)]
    positions: PathBuf,
    /// The log's column whose values group the measurements (a session, a height): no group
    /// is in both a fold's training and test data.
    #[arg(long)]
    group_by: String,
    /// Number of folds (at most the number of groups).
    #[arg(long, default_value_t = 5)]
    folds: usize,
    /// catoa's feature set: paper (P_R, P_F), leading-edge, level-gap, noise or all.
    #[arg(long, default_value = "paper", value_parser = super::feature_set)]
    features: calib::features::FeatureSet,
    /// Output directory: summary.json, folds.csv, predictions.csv, error-vs-level.png.
    #[arg(long)]
    out: PathBuf,
}

/// Run it.
pub fn run(a: Args) -> Result<()> {
    let mut e = scenarios::twin::log_eval::LogEval::new(&a.log, &a.positions, &a.group_by);
    e.folds = a.folds;
    e.features = a.features;
    let bar = spinner()?;
    let s = scenarios::twin::log_eval::eval_log_to_dir(&e, &a.out, |line| bar.set_message(line.to_string()));
    bar.finish_and_clear();
    let s = s?;
    let r = &s.report;
    println!(
        "{}: {} measurements in {} groups of `{}` ({} SM-NR pairs, {} two-way exchanges with both sides' diagnostics, {} with one side's); left out: {} exchanges without features, {} without a reference range",
        s.log,
        s.measurements,
        s.groups,
        s.grouped_by,
        r.smnr_pairs,
        r.two_sided,
        r.one_sided,
        r.without_features,
        r.without_reference
    );
    println!("{}", super::exchange_summary(&r.exchanges));
    super::print_scores(&s.scores);
    println!("-> {}", a.out.join("summary.json").display());
    Ok(())
}
