//! The `catoa` command line.

use anyhow::Result;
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
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run { scenario, out, set } => {
            let overrides = set.iter().map(|s| scenarios::Override::parse(s)).collect::<Result<Vec<_>, _>>()?;
            let (dir, summary) = scenarios::run_to_dir(&scenario, &overrides, out.as_deref())?;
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
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Library errors already carry their causes in their messages: print once.
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
