//! Cold start of new robots (eq. 9): with ζ fixed from a warm start, the ranges among the new
//! nodes give each node's offset o and their positions, without knowing where they are.
//!
//! `cargo run -p calib --release --example cold_start`
//!
//! The model is the paper's simulated warm start (results/warm-start/model.json); the new
//! robots are examples/data/robots.csv. Their true positions (examples/data/positions.csv)
//! are read only to score the result.

use calib::prelude::*;
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let model = TrainedModel::load(&root.join("../results/warm-start/model.json"))?;
    let log = read_log(&root.join("examples/data/robots.csv"))?;
    // Refused unless the log is the model's data (PRF, antennas).
    let pairs = model_pairs(&model, &log, None, &PairOptions::default())?;
    let data: Vec<ColdMeasurement> = pairs.pairs.iter().map(|p| ColdMeasurement::from(&p.measurement)).collect();

    let r = cold_start(&model, log.nodes, &data, &ColdStartConfig::default())?;
    println!("cold start in {}-D from {} pairs, converged: {}", r.dim, data.len(), r.converged);
    for (k, o) in r.offsets_s.iter().enumerate() {
        let se = r.offsets_std_s.as_ref().map_or(f64::NAN, |s| s[k]);
        println!("  node {k}: o = {:+.3} ns ± {:.3}", o * 1e9, se * 1e9);
    }

    // Score the positions after the best rigid alignment to the truth.
    let truth = read_positions(&root.join("examples/data/positions.csv"))?;
    let truth: Vec<Vec<f64>> = (0..log.nodes)
        .map(|k| truth.at(0, k).map(|p| p[..r.dim].to_vec()).ok_or("a node without a position"))
        .collect::<Result<_, _>>()?;
    println!("position RMSE after alignment: {:.3} m", aligned_rmse(&r.positions_m, &truth)?);
    Ok(())
}
