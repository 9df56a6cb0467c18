//! `catoa sweep` and `catoa sweep merge`: a scenario over a grid × seeds, sharded or whole,
//! and the merge of shard directories.

use anyhow::{Context, Result};
use clap::Subcommand;
use std::path::PathBuf;

/// `catoa sweep`'s arguments.
#[derive(clap::Args)]
pub struct Args {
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
    #[arg(long, value_name = "K/N", value_parser = scenarios::sweep::store::Shard::parse)]
    shard: Option<scenarios::sweep::store::Shard>,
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
fn print_aggregates(points: &[scenarios::sweep::aggregate::PointAggregate]) {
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
        // A failed fit leaves its method out of that run's mean: say how often.
        for (m, a) in p.metrics.iter().filter(|(m, _)| m.starts_with("fit_failures.")) {
            println!("  {}: fit failed in {} runs, not scored there", &m["fit_failures.".len()..], a.n);
        }
    }
}

/// Sweep, or merge.
pub fn run(a: Args) -> Result<()> {
    if let Some(SweepCommand::Merge { out, shards }) = a.command {
        let points = scenarios::sweep::dir::merge_into(&out, &shards)?;
        eprintln!("merged {} shard directories", shards.len());
        print_aggregates(&points);
        println!("-> {}", out.join("aggregate.csv").display());
        return Ok(());
    }
    let file = a.sweep.context("a sweep file is needed")?;
    let shard = match a.shard {
        Some(s) => Some(s),
        None => scenarios::sweep::store::Shard::from_env(|k| std::env::var(k).ok()).map_err(anyhow::Error::msg)?,
    };
    let sweep = scenarios::sweep::load_sweep(&file, &a.set)?;
    let overrides: Vec<String> = a.set.iter().map(|o| o.origin.clone()).collect();
    let dir = a.out.unwrap_or_else(|| scenarios::sweep::dir::default_dir(&sweep, shard.filter(|s| s.n > 1)));
    let points = sweep.runs.last().map_or(0, |r| r.point + 1);
    let bar = super::progress::runs_bar()?;
    let outcome = scenarios::sweep::dir::run_into(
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
    Ok(())
}
