//! `catoa twin fit`: a twin's physical constants fitted to real logs of its layout.

use anyhow::{Context, Result};
use clap::Subcommand;
use std::path::PathBuf;

/// `catoa twin`'s subcommands.
#[derive(Subcommand)]
pub enum Command {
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
        /// scenarios::twin::fit::default_params).
        #[arg(long = "param", value_parser = scenarios::twin::fit::FitParam::parse)]
        params: Vec<scenarios::twin::fit::FitParam>,
        /// Exchanges per cell while fitting.
        #[arg(long, default_value_t = 24)]
        periods: u64,
        /// Passes of the coordinate search (each halves the steps).
        #[arg(long, default_value_t = 4)]
        sweeps: usize,
    },
}

/// Fit and write OUT/fit.json.
pub fn run(c: Command) -> Result<()> {
    let Command::Fit { scenario, real, out, params, periods, sweeps } = c;
    let params = if params.is_empty() { scenarios::twin::fit::default_params() } else { params };
    let mut start = Vec::with_capacity(params.len());
    for p in &params {
        let v = scenarios::twin::fit::current_value(&scenario, &p.key)?.unwrap_or(0.5 * (p.low + p.high));
        start.push(v.clamp(p.low, p.high));
    }
    let r = scenarios::twin::fit::fit(&scenario, &real, &params, &start, periods, sweeps, |l| eprintln!("{l}"))?;
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let path = out.join("fit.json");
    super::write(&path, (serde_json::to_string_pretty(&r)? + "\n").as_bytes())?;
    println!("objective {:?} after {} evaluations", r.objective_by_sweep, r.evaluations);
    for s in &r.set {
        println!("  --set {s}");
    }
    println!("-> {}", path.display());
    Ok(())
}
