//! Warm start on your own robots' log (eq. 8): a catoa-log of SM-NR periods and each node's
//! reference-antenna position train the shared ToA-error model ζ and every node's offset o.
//!
//! `cargo run -p calib --release --example train_on_logs`
//!
//! The log (examples/data/robots.csv) is eight 4-antenna DW1000 robots for 20 periods; see
//! examples/data/README.md for where it comes from.

use calib::prelude::*;
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/data");
    let log = read_log(&data.join("robots.csv"))?;
    let r = &log.report;
    println!(
        "{} rows: {} received, {} lost, {} nodes of {:?} antennas",
        r.rows, r.received, r.lost, log.nodes, log.antennas
    );
    let positions = read_positions(&data.join("positions.csv"))?;

    let mut settings = TrainSettings::default();
    settings.iterations = 400;
    let (model, trained_on) = train_warm(&log, &positions, &settings, &PairOptions::default(), |_| {})?;
    let pairs = trained_on.pairs;
    println!(
        "trained on {} pairs of {} periods ({} Adam steps); o = {:?} ns",
        pairs.report.pairs,
        pairs.report.periods,
        model.summary.optimisation.iterations,
        model.node_offsets_s.iter().map(|o| (o * 1e9 * 1000.0).round() / 1000.0).collect::<Vec<_>>()
    );

    // The warm-start nodes calibrate with their own o.
    let catoa = Catoa { offsets_s: model.node_offsets_s.clone(), offsets_std_s: None, model: model.clone() };
    let (mut raw, mut calibrated) = (Vec::new(), Vec::new());
    for p in &pairs.pairs {
        let m = &p.measurement;
        raw.push(m.raw_range_m - m.true_range_m);
        calibrated.push(catoa.correct(m)?.range_m - m.true_range_m);
    }
    let rmse = |e: &[f64]| (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
    println!("ranging RMSE on the training pairs: raw {:.3} m, calibrated {:.3} m", rmse(&raw), rmse(&calibrated));

    let out = std::env::temp_dir().join("catoa-example-model.json");
    model.save(&out)?;
    println!("-> {}", out.display());
    Ok(())
}
