//! `catoa radio bias-sweep`: the radio model's ToA error against received level.

use anyhow::Result;
use clap::Subcommand;
use std::path::PathBuf;

/// `catoa radio`'s subcommands.
#[derive(Subcommand)]
pub enum Command {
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

/// Sweep and write.
pub fn run(c: Command) -> Result<()> {
    let Command::BiasSweep { out, scenario, set, seed } = c;
    let cfg = match scenario {
        Some(file) => {
            let s = scenarios::load(&file, &set)?;
            if s.radio.kind != scenarios::scenario::schema::RadioKind::Dw1000 {
                anyhow::bail!("{}: radio.kind must be \"dw1000\" for a bias sweep", file.display());
            }
            scenarios::scenario::build::dw1000_config(&s)
        }
        None if !set.is_empty() => anyhow::bail!("--set needs --scenario"),
        None => radio_model::Dw1000Config::default(),
    };
    let points = scenarios::simulate::radio_report::write_bias_sweep(&out, &cfg, seed)?;
    for p in &points {
        println!(
            "{:5.1} m  RX level {:7.2} dBm  FP level {:7.2} dBm  ToA error {:+.3} ± {:.3} m",
            p.distance_m, p.rx_level_dbm, p.fp_level_dbm, p.toa_error_mean_m, p.toa_error_std_m
        );
    }
    println!("-> {}", out.join("bias-vs-level.csv").display());
    Ok(())
}
