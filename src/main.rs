//! The `catoa` command line.
#![forbid(unsafe_code)]

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "catoa", version, about = "Event-level UWB swarm simulation and CATOA timestamp calibration")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one scenario and write DIR/summary.json (and trace.csv, nodes.csv, scenario.toml).
    Run {
        /// The scenario TOML file.
        scenario: PathBuf,
        /// Output directory [default: results/<scenario name>/].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a scenario key by dotted path with a TOML value, e.g.
        /// `--set protocol.skew_compensation=false` or `--set name="other"`. Repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE", value_parser = scenarios::Override::parse)]
        set: Vec<scenarios::Override>,
        /// Run the distributed mode with on-node calibration: every simulated node corrects
        /// its own receptions with this saved CATOA model (from `catoa train`) before sharing
        /// its stamps; summary.json gains "catoa" (the nodes' own estimates) and the bytes
        /// each node broadcasts per period…
        #[arg(long, requires = "offsets")]
        model: Option<PathBuf>,
        /// …with these node offsets (from `catoa calibrate`).
        #[arg(long, requires = "model")]
        offsets: Option<PathBuf>,
        /// Stream the run to rerun while it advances: `save=PATH.rrd`, `spawn` (starts the
        /// `rerun` viewer) or `connect[=URL]`. Needs a build with `--features rerun`.
        #[arg(long, value_name = "SINK")]
        rerun: Option<String>,
        /// With --rerun: also log the CIR of the link TX,RX (node ids; receiver's reference
        /// antenna) with the detected and true first path.
        #[arg(long = "rerun-cir", value_name = "TX,RX", requires = "rerun")]
        rerun_cir: Option<String>,
    },
    /// Warm start (eq. 8): train the CATOA model on a log with known positions
    /// (`--log LOG.csv --positions POS.csv`), or run a warm-start experiment scenario; write
    /// the model file.
    Train {
        /// A warm-start experiment scenario (instead of --log).
        #[arg(required_unless_present = "log", conflicts_with_all = ["log", "positions"])]
        scenario: Option<PathBuf>,
        /// A catoa-log v1 (docs/catoa-log.md; a simulated trace.csv is one).
        #[arg(long, requires = "positions")]
        log: Option<PathBuf>,
        /// Reference-antenna positions: `node,x_m,y_m,z_m` (or with `period` first, per
        /// period); a run's nodes.csv is one.
        #[arg(long, requires = "log")]
        positions: Option<PathBuf>,
        /// Model file to write.
        #[arg(long, default_value = "model.json")]
        out: PathBuf,
        #[arg(long = "set", value_name = "KEY=VALUE", value_parser = scenarios::Override::parse, conflicts_with = "log")]
        set: Vec<scenarios::Override>,
        /// Only these periods of the log: `A..B` (B excluded), `A..` or `..B`.
        #[arg(long, value_parser = scenarios::log_tools::PeriodRange::parse, requires = "log")]
        periods: Option<scenarios::log_tools::PeriodRange>,
        #[command(flatten)]
        settings: TrainFlags,
    },
    /// Cold start (eq. 9): estimate the offsets (and positions) of the nodes in a log
    /// (`--log`), or of a simulated scenario's new nodes, with a saved model.
    Calibrate {
        /// Model file from `catoa train`.
        model: PathBuf,
        /// A plain scenario to simulate (instead of --log).
        #[arg(required_unless_present = "log", conflicts_with = "log")]
        scenario: Option<PathBuf>,
        /// A catoa-log v1 of the nodes to calibrate. Repeated (`--log A --log B`): the same
        /// nodes in several layouts, moved between the logs, node k of each being the same
        /// node; one o per node from every log at once (docs/cold-start.md, "Several layouts").
        #[arg(long)]
        log: Vec<PathBuf>,
        /// Only these periods of each log: `A..B` (B excluded), `A..` or `..B`.
        #[arg(long, value_parser = scenarios::log_tools::PeriodRange::parse, requires = "log")]
        periods: Option<scenarios::log_tools::PeriodRange>,
        /// Offsets file to write.
        #[arg(long, default_value = "offsets.json")]
        out: PathBuf,
        #[arg(long = "set", value_name = "KEY=VALUE", value_parser = scenarios::Override::parse, conflicts_with = "log")]
        set: Vec<scenarios::Override>,
        /// Refuse (and write nothing) when an offset lies far outside the warm-start
        /// population or a link's residual is far above its σ; without it these are warnings.
        #[arg(long)]
        strict: bool,
        /// The all-antenna cold start: every antenna's body-frame x,y in metres, in antenna
        /// order, e.g. "0.1,0.1 -0.1,0.1 -0.1,-0.1 0.1,-0.1". Adds each node's heading and
        /// each antenna's o (docs/cold-start.md, "Every antenna").
        #[arg(long, value_name = "X,Y X,Y …", value_parser = parse_antennas_m, allow_hyphen_values = true)]
        antennas_m: Option<AntennasM>,
    },
    /// Calibrate every pair of a log with a model and the nodes' offsets: OUT (ranges.csv)
    /// holds per period and pair the raw range, the calibrated range and its σ.
    Apply {
        /// Model file from `catoa train`.
        model: PathBuf,
        /// Offsets file from `catoa calibrate`; without it, the model's own warm-start nodes'.
        #[arg(long)]
        offsets: Option<PathBuf>,
        /// The catoa-log v1 to calibrate.
        #[arg(long)]
        log: PathBuf,
        /// Reference positions: ranges.csv gains true_range_m and the errors are printed.
        #[arg(long)]
        positions: Option<PathBuf>,
        /// Only these periods of the log: `A..B` (B excluded), `A..` or `..B`.
        #[arg(long, value_parser = scenarios::log_tools::PeriodRange::parse)]
        periods: Option<scenarios::log_tools::PeriodRange>,
        /// Ranges file to write.
        #[arg(long, default_value = "ranges.csv")]
        out: PathBuf,
        /// Also localize every period from the calibrated ranges (weighted by their
        /// variances) into `<OUT stem>-positions.csv` (arbitrary frame).
        #[arg(long)]
        localize: bool,
    },
    /// Run a scenario over a grid of key values × seeds (in parallel) and write
    /// DIR/rows.csv, rows.json (one row per run), aggregate.csv and aggregate.json (mean and
    /// 95 % interval per grid point and method). Each finished run is stored in DIR/runs/ as
    /// it ends: running again into DIR resumes. `--shard K/N` (or a Slurm array task's or an
    /// Indexed Job's variables) runs one share; `catoa sweep merge` joins the shards.
    #[command(args_conflicts_with_subcommands = true)]
    Sweep {
        #[command(subcommand)]
        command: Option<SweepCommand>,
        /// The sweep TOML file (see scenarios/README.md, "Sweeps").
        #[arg(required = true)]
        sweep: Option<PathBuf>,
        /// Output directory [default: results/sweeps/<sweep name>/, a shard's
        /// results/sweeps/<name>/shards/K-of-N/].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a scenario key for every run (after the sweep's own `[set]`). Repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE", value_parser = scenarios::Override::parse)]
        set: Vec<scenarios::Override>,
        /// Run only task K of N (K from 1): the runs whose index i has i mod N = K − 1.
        #[arg(long, value_name = "K/N", value_parser = scenarios::sweep_store::Shard::parse)]
        shard: Option<scenarios::sweep_store::Shard>,
    },
    /// Real measurement logs.
    Dataset {
        #[command(subcommand)]
        command: DatasetCommand,
    },
    /// Digital twins of real logs.
    Twin {
        #[command(subcommand)]
        command: TwinCommand,
    },
    /// Characterise the radio model.
    Radio {
        #[command(subcommand)]
        command: RadioCommand,
    },
}

/// Training settings for `train --log` (the defaults of calib's `TrainSettings`).
#[derive(clap::Args)]
struct TrainFlags {
    /// Inducing points of b.
    #[arg(long, default_value_t = 16, requires = "log")]
    inducing_b: usize,
    /// Inducing points of g.
    #[arg(long, default_value_t = 8, requires = "log")]
    inducing_g: usize,
    /// Adam steps at most.
    #[arg(long, default_value_t = 800, requires = "log")]
    iterations: usize,
    /// Adam's step size.
    #[arg(long, default_value_t = 0.02, requires = "log")]
    learning_rate: f64,
    /// Minibatch size (full batch without it).
    #[arg(long, requires = "log")]
    batch_size: Option<usize>,
    /// Seeds the inducing points and minibatch shuffles.
    #[arg(long, default_value_t = 0, requires = "log")]
    seed: u64,
    /// The features per antenna: paper (P_R, P_F), leading-edge, level-gap, noise or all
    /// (recorded in the model; `calibrate` and `apply` form theirs under it). A scenario sets
    /// it as `experiment.model.features`.
    #[arg(long, default_value = "paper", value_parser = feature_set, requires = "log")]
    features: calib::features::FeatureSet,
}

impl TrainFlags {
    fn settings(&self) -> calib::model::TrainSettings {
        calib::model::TrainSettings {
            inducing_b: self.inducing_b,
            inducing_g: self.inducing_g,
            iterations: self.iterations,
            learning_rate: self.learning_rate,
            batch_size: self.batch_size,
            seed: self.seed,
            ..Default::default()
        }
    }
}

/// A spinner with the current step, drawn only on a terminal (indicatif hides itself
/// otherwise), for commands whose length is not known in advance.
fn spinner() -> Result<indicatif::ProgressBar> {
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {elapsed} {msg}")
            .map_err(|e| anyhow::anyhow!("progress template: {e}"))?,
    );
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    Ok(bar)
}

/// A bar of Adam steps, drawn only on a terminal (indicatif hides itself otherwise).
fn training_bar(iterations: usize) -> Result<indicatif::ProgressBar> {
    let bar = indicatif::ProgressBar::new(iterations as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "training {bar:40} {pos}/{len} Adam steps (stops early when flat), {elapsed}",
        )
        .map_err(|e| anyhow::anyhow!("progress template: {e}"))?,
    );
    Ok(bar)
}

/// One paragraph on what a log held and what became of it.
fn log_summary(log: &std::path::Path, r: &calib::log::LogReport, p: &calib::log::PairReport) -> String {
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

#[derive(Subcommand)]
enum SweepCommand {
    /// Merge the shard directories of one sweep into OUT: byte for byte what the unsharded
    /// sweep writes. Refuses, writing nothing, shards of different sweeps and missing or
    /// repeated runs.
    Merge {
        /// The merged directory.
        #[arg(long)]
        out: PathBuf,
        /// The shards' directories.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
    },
}

/// One line per grid point: the ranging RMSE per method with its 95 % interval.
fn print_aggregates(points: &[scenarios::sweep_aggregate::PointAggregate]) {
    for p in points {
        let at: Vec<String> = p.values.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let cells: Vec<String> = p
            .metrics
            .iter()
            .filter(|(m, _)| m.starts_with("ranging_rmse_m."))
            .map(|(m, a)| {
                format!("{} {:.4} [{:.4}, {:.4}]", &m["ranging_rmse_m.".len()..], a.mean, a.ci95_low, a.ci95_high)
            })
            .collect();
        println!("{}: ranging RMSE m {}", if at.is_empty() { "all".into() } else { at.join(" ") }, cells.join(", "));
    }
}

#[derive(Subcommand)]
enum DatasetCommand {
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
        #[arg(long, default_value = "paper", value_parser = feature_set)]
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

#[derive(Subcommand)]
enum TwinCommand {
    /// Fit a twin's physical constants to real logs of its layout on the fitting heights
    /// (coordinate search; the held-out heights never enter): writes OUT/fit.json with the
    /// values and the `--set` arguments that reproduce them.
    Fit {
        /// The twin scenario (output.dataset set).
        scenario: PathBuf,
        /// The real logs.
        #[arg(long, default_value = "data/uwb-outdoor-static")]
        real: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// A constant to fit, `key=low:high` (repeatable; default: the eight of
        /// scenarios::twin_fit::default_params).
        #[arg(long = "param", value_parser = scenarios::twin_fit::FitParam::parse)]
        params: Vec<scenarios::twin_fit::FitParam>,
        /// Exchanges per cell while fitting.
        #[arg(long, default_value_t = 24)]
        periods: u64,
        /// Passes of the coordinate search (each halves the steps).
        #[arg(long, default_value_t = 4)]
        sweeps: usize,
    },
}

#[derive(Subcommand)]
enum RadioCommand {
    /// ToA error against received level for one LOS link swept 1-60 m: writes
    /// DIR/bias-vs-level.csv and DIR/bias-vs-level.png.
    BiasSweep {
        /// Output directory.
        #[arg(long, default_value = "results/radio")]
        out: PathBuf,
        /// Take the radio configuration from this scenario (its radio must be "dw1000");
        /// default: the DW1000 defaults.
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Override scenario keys, as for `run` (needs --scenario).
        #[arg(long = "set", value_name = "KEY=VALUE", value_parser = scenarios::Override::parse)]
        set: Vec<scenarios::Override>,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run { scenario, out, set, model, offsets, rerun, rerun_cir } => {
            let catoa = match (model, offsets) {
                (Some(m), Some(o)) => {
                    Some((calib::model::TrainedModel::load(&m)?, scenarios::tools::OffsetsFile::load(&o)?.offsets_s))
                }
                _ => None,
            };
            let bar = spinner()?;
            let (dir, summary) = match rerun {
                None => scenarios::run_to_dir(
                    &scenario,
                    &set,
                    out.as_deref(),
                    scenarios::DirOptions {
                        catoa,
                        progress: Some(&|line: &str| bar.set_message(line.to_string())),
                        ..Default::default()
                    },
                )?,
                Some(sink) => watch::run(&scenario, &set, out.as_deref(), catoa, &sink, rerun_cir.as_deref())?,
            };
            bar.finish_and_clear();
            let rmse = summary.ranging_rmse_m.get("raw").copied().unwrap_or(f64::NAN);
            println!(
                "{}: {} nodes, {} periods, {} range estimates, raw ranging RMSE {:.4} m -> {}",
                summary.scenario,
                summary.nodes,
                summary.periods,
                summary.range_estimates,
                rmse,
                dir.join("summary.json").display()
            );
        }
        Command::Train { scenario, log, positions, out, set, periods, settings } => {
            let model = match (scenario, log, positions) {
                (Some(scenario), _, _) => {
                    let bar = spinner()?;
                    let m = scenarios::tools::train(&scenario, &set, &out, |line| bar.set_message(line.to_string()));
                    bar.finish_and_clear();
                    m?
                }
                (None, Some(log), Some(positions)) => {
                    let s = settings.settings();
                    let bar = training_bar(s.iterations)?;
                    let r = scenarios::log_tools::train_log(
                        &log,
                        &positions,
                        &s,
                        settings.features,
                        periods.unwrap_or_default(),
                        &out,
                        |p| bar.set_position(p.iteration as u64),
                    );
                    bar.finish_and_clear();
                    let r = r?;
                    println!("{}", log_summary(&log, &r.log_report, &r.pairs));
                    r.model
                }
                _ => anyhow::bail!("give a scenario, or --log with --positions"),
            };
            println!(
                "trained on {} pairs of {} nodes ({} Adam steps, features `{}`: {} per ToA) -> {}",
                model.summary.samples,
                model.summary.nodes,
                model.summary.optimisation.iterations,
                model.feature_set(),
                model.dim(),
                out.display()
            );
        }
        Command::Calibrate { model, scenario, log, periods, out, set, strict, antennas_m } => {
            let antennas_m = antennas_m.map(|a| a.0);
            let options = scenarios::tools::CalibrateOptions { strict, antennas_m, ..Default::default() };
            let o = match (scenario, log.is_empty()) {
                (_, false) => {
                    let bar = spinner()?;
                    bar.set_message("cold start (eq. 9)");
                    let r =
                        scenarios::log_tools::calibrate_logs(&model, &log, periods.unwrap_or_default(), &out, &options);
                    bar.finish_and_clear();
                    let (o, reports) = r?;
                    for (file, pairs) in log.iter().zip(&reports) {
                        println!("{}: {} pairs of {} periods", file.display(), pairs.pairs, pairs.periods);
                    }
                    o
                }
                (Some(scenario), true) => {
                    let bar = spinner()?;
                    bar.set_message("simulating the new nodes, then the cold start (eq. 9)");
                    let o = scenarios::tools::calibrate(&model, &scenario, &set, &out, &options);
                    bar.finish_and_clear();
                    o?
                }
                (None, true) => anyhow::bail!("give a scenario or --log"),
            };
            print!("{}", scenarios::tools::calibrate_report(&o));
            for c in &o.concerns {
                eprintln!("warning: {c}");
            }
            println!("-> {}", out.display());
        }
        Command::Apply { model, offsets, log, positions, periods, out, localize } => {
            let options = scenarios::log_tools::ApplyOptions {
                offsets: offsets.as_deref(),
                positions: positions.as_deref(),
                periods: periods.unwrap_or_default(),
                localize,
            };
            let a = scenarios::log_tools::apply_log(&model, &log, &out, &options)?;
            let skipped: usize = a.skipped.values().sum();
            println!(
                "{}: {} ranges calibrated, {} skipped {:?}; {} pair-periods without an estimate, {} without features",
                log.display(),
                a.ranges,
                skipped,
                a.skipped,
                a.pairs.missing_estimates,
                a.pairs.without_features
            );
            if let Some((raw, cal)) = &a.errors {
                println!(
                    "against the positions: raw RMSE {:.4} m (mean {:+.4}), calibrated RMSE {:.4} m (mean {:+.4})",
                    raw.rmse, raw.mean, cal.rmse, cal.mean
                );
            }
            if localize {
                println!(
                    "localized {} periods ({} could not be) -> {}",
                    a.localized_periods,
                    a.localization_failures.len(),
                    scenarios::log_tools::localized_path(&out).display()
                );
                for (p, e) in a.localization_failures.iter().take(5) {
                    eprintln!("warning: period {p}: {e}");
                }
            }
            println!("-> {}", out.display());
        }
        Command::Sweep { command: Some(SweepCommand::Merge { out, shards }), .. } => {
            let points = scenarios::sweep_dir::merge_into(&out, &shards)?;
            eprintln!("merged {} shard directories", shards.len());
            print_aggregates(&points);
            println!("-> {}", out.join("aggregate.csv").display());
        }
        Command::Sweep { command: None, sweep, out, set, shard } => {
            let file = sweep.context("a sweep file is needed")?;
            let shard = match shard {
                Some(s) => Some(s),
                None => {
                    scenarios::sweep_store::Shard::from_env(|k| std::env::var(k).ok()).map_err(anyhow::Error::msg)?
                }
            };
            let sweep = scenarios::sweep::load_sweep(&file, &set)?;
            let overrides: Vec<String> = set.iter().map(|o| o.origin.clone()).collect();
            let dir = out.unwrap_or_else(|| scenarios::sweep_dir::default_dir(&sweep, shard.filter(|s| s.n > 1)));
            let points = sweep.runs.last().map_or(0, |r| r.point + 1);
            // Drawn only on a terminal (indicatif hides itself otherwise).
            let bar = indicatif::ProgressBar::new(0);
            bar.set_style(
                indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} elapsed, ETA {eta}")
                    .map_err(|e| anyhow::anyhow!("progress template: {e}"))?,
            );
            let outcome = scenarios::sweep_dir::run_into(
                &sweep,
                &overrides,
                shard,
                &dir,
                |share, done| {
                    eprintln!(
                        "{}: {} runs ({} grid points × {} seeds) of {}{}; {done} of {share} already done, {} to run",
                        sweep.name,
                        sweep.runs.len(),
                        points,
                        sweep.seeds.len(),
                        sweep.scenario_file.display(),
                        shard.filter(|s| s.n > 1).map_or(String::new(), |s| format!("; shard {s}: {share} runs")),
                        share - done
                    );
                    bar.set_length((share - done) as u64);
                },
                &|done, _| bar.set_position(done as u64),
            );
            bar.finish_and_clear();
            let outcome = outcome?;
            match &outcome.aggregates {
                Some(points) => {
                    print_aggregates(points);
                    println!("-> {}", outcome.dir.join("aggregate.csv").display());
                }
                None => println!(
                    "shard done: {} runs in {} (merge every shard: catoa sweep merge --out DIR SHARD_DIR...)",
                    outcome.share,
                    outcome.dir.display()
                ),
            }
        }
        Command::Twin { command: TwinCommand::Fit { scenario, real, out, params, periods, sweeps } } => {
            let params = if params.is_empty() { scenarios::twin_fit::default_params() } else { params };
            let mut start = Vec::with_capacity(params.len());
            for p in &params {
                let v = scenarios::twin_fit::current_value(&scenario, &p.key)?.unwrap_or(0.5 * (p.low + p.high));
                start.push(v.clamp(p.low, p.high));
            }
            let r = scenarios::twin_fit::fit(&scenario, &real, &params, &start, periods, sweeps, |l| eprintln!("{l}"))?;
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let path = out.join("fit.json");
            std::fs::write(&path, serde_json::to_string_pretty(&r)? + "\n")
                .with_context(|| format!("writing {}", path.display()))?;
            println!("objective {:?} after {} evaluations", r.objective_by_sweep, r.evaluations);
            for s in &r.set {
                println!("  --set {s}");
            }
            println!("-> {}", path.display());
        }
        Command::Dataset { command: DatasetCommand::Compare { real, twin, out } } => {
            let (s, _) = scenarios::dataset_compare::compare_to_dir(&real, &twin, &out)?;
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
        }
        Command::Dataset {
            command: DatasetCommand::Features { dir, out, folds, inducing_b, inducing_g, iterations },
        } => {
            let mut model = calib::dataset::cv::default_model_config();
            model.inducing_b = inducing_b.unwrap_or(model.inducing_b);
            model.inducing_g = inducing_g.unwrap_or(model.inducing_g);
            model.adam.max_iterations = iterations.unwrap_or(model.adam.max_iterations);
            let (b, g) = (model.inducing_b, model.inducing_g);
            if !(1..=512).contains(&b) || !(1..=512).contains(&g) || model.adam.max_iterations == 0 {
                anyhow::bail!("--inducing-b and --inducing-g must be 1–512 and --iterations at least 1");
            }
            let bar = spinner()?;
            let s = scenarios::real_data::select_features(&dir, &out, folds, &model, |line| {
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
        }
        Command::Dataset { command: DatasetCommand::Eval { dir, out, folds, features } } => {
            let bar = spinner()?;
            let s = scenarios::real_data::eval_to_dir(&dir, &out, folds, features, |line| {
                bar.set_message(line.to_string())
            });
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
            for (m, rmse) in &s.ranging_rmse_m {
                let extra = match (s.nll.get(m), s.coverage_95.get(m)) {
                    (Some(n), Some(c)) => format!(", NLL {n:.3}, 95 % coverage {:.3}", c),
                    _ => String::new(),
                };
                println!("  {m:12} ranging RMSE {rmse:.4} m{extra}");
            }
            println!("-> {}", out.join("summary.json").display());
        }
        Command::Radio { command: RadioCommand::BiasSweep { out, scenario, set, seed } } => {
            let cfg = match scenario {
                Some(file) => {
                    let s = scenarios::load(&file, &set)?;
                    if s.radio.kind != scenarios::schema::RadioKind::Dw1000 {
                        anyhow::bail!("{}: radio.kind must be \"dw1000\" for a bias sweep", file.display());
                    }
                    scenarios::build::dw1000_config(&s)
                }
                None if !set.is_empty() => anyhow::bail!("--set needs --scenario"),
                None => radio_model::Dw1000Config::default(),
            };
            let points = scenarios::radio_report::write_bias_sweep(&out, &cfg, seed)?;
            for p in &points {
                println!(
                    "{:5.1} m  RX level {:7.2} dBm  FP level {:7.2} dBm  ToA error {:+.3} ± {:.3} m",
                    p.distance_m, p.rx_level_dbm, p.fp_level_dbm, p.toa_error_mean_m, p.toa_error_std_m
                );
            }
            println!("-> {}", out.join("bias-vs-level.csv").display());
        }
    }
    Ok(())
}

/// `catoa run --rerun`: the run with the rerun logger beside it.
#[cfg(feature = "rerun")]
mod watch {
    use anyhow::Result;
    use std::path::{Path, PathBuf};

    pub fn run(
        scenario_file: &Path,
        overrides: &[scenarios::Override],
        out: Option<&Path>,
        catoa: Option<(calib::model::TrainedModel, Vec<f64>)>,
        sink: &str,
        cir: Option<&str>,
    ) -> Result<(PathBuf, scenarios::Summary)> {
        let sink: viz::logger::Sink = sink.parse()?;
        let s = scenarios::load(scenario_file, overrides)?;
        let tracking = s.experiment.as_ref().map(|e| e.kind) == Some(scenarios::schema::ExperimentKind::Tracking);
        if tracking {
            if cir.is_some() {
                anyhow::bail!("--rerun-cir: a tracking experiment logs its tracks, not a link's CIR");
            }
            return tracks(&s, scenario_file, overrides, out, &sink);
        }
        if s.experiment.is_some() {
            // Refused before the recording (and its file) exists.
            anyhow::bail!(
                "{}: a calibration experiment cannot be watched (--rerun); watch a plain scenario or a tracking experiment",
                scenario_file.display()
            );
        }
        let streams = sim_core::RngStreams::new(s.seed);
        let world = scenarios::build::world(&s, &streams)?;
        let protocol = scenarios::build::protocol_of(&s.protocol)?;
        let probe = match cir {
            Some(link) => {
                let (tx, rx) = viz::logger::parse_link(link, world.len())?;
                Some(radio_model::CirProbe::new(tx, rx, world.nodes[rx].reference_antenna))
            }
            None => None,
        };
        let central = scenarios::observe::central::CentralRanging::new(
            &world,
            &protocol,
            scenarios::run::smnr_options(&s),
            scenarios::build::prf(&s),
            catoa.as_ref().map_or(calib::features::FeatureSet::Paper, |(m, _)| m.feature_set()),
        );
        let method = catoa.as_ref().map(|(m, o)| calib::baselines::catoa::Catoa {
            model: m.clone(),
            offsets_s: o.clone(),
            offsets_std_s: None,
        });
        let rec = viz::logger::recording(&s.name, s.seed, &sink)?;
        let text = toml::to_string(&s)?;
        let mut logger =
            viz::logger::RerunLogger::new(rec, &world, &protocol, central, s.periods, &text, method, probe.clone())?;
        // The run simulates this same world (no second copy beside it).
        let options = scenarios::DirOptions {
            catoa,
            observer: Some(&mut logger),
            cir_probe: probe,
            world: Some(&world),
            progress: None,
        };
        let result = scenarios::run_to_dir(scenario_file, overrides, out, options)?;
        logger.finish()?;
        Ok(result)
    }

    /// A tracking experiment: run it into its directory, then log its tracks.csv (every
    /// method's estimate beside the truth, per period).
    fn tracks(
        s: &scenarios::Scenario,
        scenario_file: &Path,
        overrides: &[scenarios::Override],
        out: Option<&Path>,
        sink: &viz::logger::Sink,
    ) -> Result<(PathBuf, scenarios::Summary)> {
        let (dir, summary) = scenarios::run_to_dir(scenario_file, overrides, out, scenarios::DirOptions::default())?;
        let path = dir.join("tracks.csv");
        let text = std::fs::read_to_string(&path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let rec = viz::logger::recording(&s.name, s.seed, sink)?;
        viz::logger::log_tracks(&rec, &text)?;
        Ok((dir, summary))
    }
}

/// Without the `rerun` feature the flag is refused; the binary holds no rerun code.
#[cfg(not(feature = "rerun"))]
mod watch {
    use anyhow::Result;
    use std::path::{Path, PathBuf};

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
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // A bad `--set` is bad input like any other: one line naming the argument.
        Err(e) if e.kind() == clap::error::ErrorKind::ValueValidation => {
            match std::error::Error::source(&e) {
                Some(cause) => eprintln!("error: {cause}"),
                None => eprintln!("error: {}", e.render().to_string().lines().next().unwrap_or_default()),
            }
            return ExitCode::from(2);
        }
        Err(e) => e.exit(),
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Each error says what failed; its causes follow, each printed once (`{:#}`).
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// A `--features` value: one of the feature sets' names.
fn feature_set(name: &str) -> Result<calib::features::FeatureSet, calib::features::UnknownFeatureSet> {
    name.parse()
}

/// `--antennas-m`'s value: every antenna's body-frame x, y, m.
#[derive(Clone, Debug)]
struct AntennasM(Vec<[f64; 2]>);

/// `--antennas-m`: "x,y" per antenna, separated by spaces or semicolons.
fn parse_antennas_m(text: &str) -> Result<AntennasM, String> {
    let antennas: Vec<[f64; 2]> = text
        .split(|c: char| c == ';' || c.is_whitespace())
        .filter(|w| !w.is_empty())
        .enumerate()
        .map(|(k, w)| {
            let v: Vec<f64> = w
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|e| format!("antenna {k} (\"{w}\"): {e}"))?;
            match v[..] {
                [x, y] if x.is_finite() && y.is_finite() => Ok([x, y]),
                _ => Err(format!("antenna {k} (\"{w}\"): give x,y in metres")),
            }
        })
        .collect::<Result<_, _>>()?;
    if antennas.len() < 2 {
        return Err(format!("{} antenna(s): the all-antenna cold start needs 2 or more", antennas.len()));
    }
    Ok(AntennasM(antennas))
}
