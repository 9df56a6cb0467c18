//! `catoa train`: the warm start (eq. 8) on a log with known positions, or a warm-start
//! experiment scenario; writes the model file.

use super::progress::{spinner, training_bar};
use anyhow::Result;
use calib::model::TrainSettings;
use std::path::PathBuf;

/// `catoa train`'s arguments.
#[derive(clap::Args)]
pub struct Args {
    /// A warm-start experiment scenario (instead of --log).
    #[arg(required_unless_present = "log", conflicts_with_all = ["log", "positions"])]
    scenario: Option<PathBuf>,
    /// A catoa-log of SM-NR periods, SS-TWR or DS-TWR exchanges (docs/catoa-log.md; a
    /// simulated run's trace.csv is one).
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
    #[arg(long, value_parser = calib::log::PeriodRange::parse, requires = "log")]
    periods: Option<calib::log::PeriodRange>,
    /// Refuse, writing nothing, when the links do not close: per-node offsets cannot serve
    /// the network (docs/cold-start.md, "When per-node offsets cannot serve").
    #[arg(long, requires = "log")]
    strict: bool,
    #[command(flatten)]
    settings: TrainFlags,
}

/// Training settings for `train --log`: calib's `TrainSettings`, whose defaults these are.
#[derive(clap::Args)]
struct TrainFlags {
    /// Inducing points of b.
    #[arg(long, default_value_t = TrainSettings::default().inducing_b, requires = "log")]
    inducing_b: usize,
    /// Inducing points of g.
    #[arg(long, default_value_t = TrainSettings::default().inducing_g, requires = "log")]
    inducing_g: usize,
    /// Adam steps at most.
    #[arg(long, default_value_t = TrainSettings::default().iterations, requires = "log")]
    iterations: usize,
    /// Adam's step size.
    #[arg(long, default_value_t = TrainSettings::default().learning_rate, requires = "log")]
    learning_rate: f64,
    /// Minibatch size (full batch without it).
    #[arg(long, requires = "log")]
    batch_size: Option<usize>,
    /// Seeds the inducing points and minibatch shuffles.
    #[arg(long, default_value_t = TrainSettings::default().seed, requires = "log")]
    seed: u64,
    /// The features per antenna: paper (P_R, P_F), leading-edge, level-gap, noise or all
    /// (recorded in the model; `calibrate` and `apply` form theirs under it). A scenario sets
    /// it as `experiment.model.features`.
    #[arg(long, default_value = "paper", value_parser = super::feature_set, requires = "log")]
    features: calib::features::FeatureSet,
}

impl TrainFlags {
    /// The settings, checked by calib.
    fn settings(&self) -> Result<TrainSettings> {
        let mut s = TrainSettings::default();
        s.inducing_b = self.inducing_b;
        s.inducing_g = self.inducing_g;
        s.iterations = self.iterations;
        s.learning_rate = self.learning_rate;
        s.batch_size = self.batch_size;
        s.seed = self.seed;
        s.validate().map_err(|e| anyhow::anyhow!("--{} = {}: {}", e.field.replace('_', "-"), e.value, e.bound))?;
        Ok(s)
    }
}

/// Train and write the model.
pub fn run(a: Args) -> Result<()> {
    let model = match (a.scenario, a.log, a.positions) {
        (Some(scenario), _, _) => {
            let bar = spinner()?;
            let m = scenarios::experiment::tools::train(&scenario, &a.set, |line| bar.set_message(line.to_string()));
            bar.finish_and_clear();
            m?
        }
        (None, Some(log_file), Some(positions)) => {
            let s = a.settings.settings()?;
            let log = super::read_log(&log_file, a.periods)?;
            let positions = calib::log::read_positions(&positions)?;
            let bar = training_bar(s.iterations)?;
            let mut options = calib::log::PairOptions::default();
            options.features = a.settings.features;
            let r = calib::log::train_warm(&log, &positions, &s, &options, |p| bar.set_position(p.iteration as u64));
            bar.finish_and_clear();
            let (model, on) = r?;
            println!("{}", super::log_summary(&log_file, &log.report, &on.pairs.report));
            if let Some(x) = &on.exchanges {
                println!("{}", super::exchange_summary(&x.report));
            }
            if !on.closure.closes() {
                anyhow::ensure!(!a.strict, "strict: {}; nothing written", on.closure);
                eprintln!("warning: {}", on.closure);
            } else {
                println!("{}", on.closure);
            }
            model
        }
        _ => anyhow::bail!("give a scenario, or --log with --positions"),
    };
    model.save(&a.out)?;
    println!(
        "trained on {} ranges ({}) of {} nodes ({} Adam steps, features `{}`: {} per ToA) -> {}",
        model.summary.samples,
        model.data.as_ref().map_or("smnr".into(), |d| d
            .protocols
            .iter()
            .map(|p| p.to_string())
            .collect::<Vec<_>>()
            .join(", ")),
        model.summary.nodes,
        model.summary.optimisation.iterations,
        model.feature_set(),
        model.dim(),
        a.out.display()
    );
    Ok(())
}
