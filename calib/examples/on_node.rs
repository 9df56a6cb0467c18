//! On the robot (eq. 10): one node corrects each of its RX timestamps with the model and its
//! own o, with no allocation per frame. This needs only calib's slim build:
//!
//! `cargo run -p calib --release --no-default-features --example on_node`
//!
//! (no rayon, no training code). It reads one reception per antenna from
//! examples/data/robots.csv as the node's firmware would hand them over.

use calib::prelude::*;
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let model = TrainedModel::load(&root.join("../results/warm-start/model.json"))?;
    let log = read_log(&root.join("examples/data/robots.csv"))?;
    model.check_data(log.prf, log.antennas[1])?;

    // Node 1 with the offset a cold start gave it (here: a value for the example).
    let node = 1;
    let calibrator = OnNodeCalibrator::new(&model, 2.0e-9)?;

    // Node 1's receptions of node 0's first frame, one row per antenna.
    let rows: Vec<&LogRow> =
        log.rows.iter().filter(|r| r.period == 0 && r.slot == 0 && r.rx.is_some_and(|(n, _)| n == node)).collect();
    let registers: Vec<AntennaRegisters> = rows
        .iter()
        .map(|r| r.registers.map(|g| g.antenna_registers()))
        .collect::<Option<_>>()
        .ok_or("no diagnostics")?;
    // The features under the model's own set (the paper's P_R, P_F for this model).
    let set = model.feature_set();
    let mut features = vec![0.0; set.per_antenna() * registers.len()];
    frame_features(&registers, log.prf, set, &mut features)?;
    let stamp = rows.iter().find(|r| r.rx == Some((node, log.reference_antenna))).and_then(|r| r.rx_timestamp_ticks);
    let stamp = stamp.ok_or("the reference antenna lost the frame")?;

    let c = calibrator.calibrate(stamp, &features)?;
    println!("features ({set}) per antenna: {features:.2?}");
    println!(
        "RX stamp {stamp} ticks -> {:.3} ticks (subtracted {:.3} ns, σ {:.3} ns)",
        c.timestamp_ticks,
        c.correction_s * 1e9,
        c.variance_s2.sqrt() * 1e9
    );
    // Bit patterns, to compare builds with and without the `parallel` feature.
    println!("bits: {:016x} {:016x}", c.correction_s.to_bits(), c.variance_s2.to_bits());
    Ok(())
}
