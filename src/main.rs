//! The `catoa` command line: parses the arguments and dispatches to one file per subcommand
//! (`commands/`), which calls the libraries and prints.
#![forbid(unsafe_code)]

mod commands;

use clap::{Parser, Subcommand};
use commands::{apply, calibrate, dataset, eval, radio, run, sweep, train, twin};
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
    Run(run::Args),
    /// Warm start (eq. 8): train the CATOA model on a log with known positions
    /// (`--log LOG.csv --positions POS.csv`), or run a warm-start experiment scenario; write
    /// the model file.
    Train(train::Args),
    /// Cold start (eq. 9): estimate the offsets (and positions) of the nodes in a log
    /// (`--log`), or of a simulated scenario's new nodes, with a saved model.
    Calibrate(calibrate::Args),
    /// Calibrate every pair of a log with a model and the nodes' offsets: OUT (ranges.csv)
    /// holds per period and pair the raw range, the calibrated range and its σ.
    Apply(apply::Args),
    /// Run a scenario over a grid of key values × seeds (in parallel) and write
    /// DIR/rows.csv, rows.json (one row per run), aggregate.csv and aggregate.json (mean and
    /// 95 % interval per grid point and method). Each finished run is stored in DIR/runs/ as
    /// it ends: running again into DIR resumes. `--shard K/N` (or a Slurm array task's or an
    /// Indexed Job's variables) runs one share; `catoa sweep merge` joins the shards.
    #[command(args_conflicts_with_subcommands = true)]
    Sweep(sweep::Args),
    /// Grouped K-fold cross-validation of raw, constant, per-node offsets, shalaby2023 and
    /// catoa on a log with positions (`--log LOG --positions POS --group-by COLUMN`): writes
    /// OUT/summary.json, folds.csv, predictions.csv and error-vs-level.png.
    Eval(eval::Args),
    /// Real measurement logs.
    Dataset {
        #[command(subcommand)]
        command: dataset::Command,
    },
    /// Digital twins of real logs.
    Twin {
        #[command(subcommand)]
        command: twin::Command,
    },
    /// Characterise the radio model.
    Radio {
        #[command(subcommand)]
        command: radio::Command,
    },
}

fn dispatch(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Run(a) => run::run(a),
        Command::Train(a) => train::run(a),
        Command::Calibrate(a) => calibrate::run(a),
        Command::Apply(a) => apply::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Dataset { command } => dataset::run(command),
        Command::Twin { command } => twin::run(command),
        Command::Radio { command } => radio::run(command),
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
    match dispatch(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Each error says what failed; its causes follow, each printed once (`{:#}`).
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
