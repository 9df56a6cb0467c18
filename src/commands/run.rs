//! `catoa run`: one scenario into its result directory, optionally streamed to rerun.

use super::progress::spinner;
use anyhow::Result;
use std::path::PathBuf;

/// `catoa run`'s arguments.
#[derive(clap::Args)]
pub struct Args {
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
}

/// Run and print one line.
pub fn run(a: Args) -> Result<()> {
    let catoa = match (a.model, a.offsets) {
        (Some(m), Some(o)) => {
            Some((calib::model::TrainedModel::load(&m)?, calib::pipeline::OffsetsFile::load(&o)?.offsets_s))
        }
        _ => None,
    };
    let bar = spinner()?;
    let (dir, summary) = match a.rerun {
        None => scenarios::run_to_dir(
            &a.scenario,
            &a.set,
            a.out.as_deref(),
            scenarios::DirOptions {
                catoa,
                progress: Some(&|line: &str| bar.set_message(line.to_string())),
                ..Default::default()
            },
        )?,
        Some(sink) => super::watch::run(&a.scenario, &a.set, a.out.as_deref(), catoa, &sink, a.rerun_cir.as_deref())?,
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
    // Counted, not silent: a method whose cold start failed is absent from the scores there.
    if let Some(e) = &summary.experiment {
        for f in &e.fit_failures {
            eprintln!(
                "warning: {} not scored on {} of {} topologies: {}",
                f.method, f.topologies, e.topologies, f.error
            );
        }
    }
    Ok(())
}
