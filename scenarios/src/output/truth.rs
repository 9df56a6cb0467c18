//! The hardware truth a run's directory records: nodes.csv and antennas.csv, and a warm-start
//! experiment's runs as one catoa-log.

use super::OutputError;
use crate::simulate::run::{RunError, RunOptions};
use std::path::PathBuf;

/// antennas.csv: one row per (node, antenna) of the hardware truth.
pub(super) fn antennas_csv(hardware: &[radio_model::NodeHardware]) -> String {
    let mut antennas = String::from(ANTENNAS_HEADER);
    antennas.push('\n');
    for (k, hw) in hardware.iter().enumerate() {
        for a in 0..hw.tx_delay_s.len() {
            antennas.push_str(&format!(
                "{k},{a},{},{},{},{},{},{}\n",
                hw.tx_delay_s[a],
                hw.rx_delay_s[a],
                hw.tx_delay_configured_ticks,
                hw.rx_delay_configured_ticks,
                hw.rx_gain_offset_db[a],
                hw.ntm_offset[a]
            ));
        }
    }
    antennas
}

/// One nodes.csv row: the node's clock truth and its reference antenna at t = 0.
pub(super) fn node_row(k: usize, hw: &radio_model::NodeHardware, world: &sim_core::World) -> String {
    let p = world.reference_in_world(k, sim_core::SimTime::ZERO);
    format!("{k},{},{},{},{},{}\n", hw.initial_skew_ppm, hw.clock.offset_ticks(), p.x, p.y, p.z)
}

/// An experiment's nodes.csv: the same nodes in every topology, one row per (topology, node).
pub const EXPERIMENT_NODES_HEADER: &str = "topology,node,skew_ppm,offset_ticks,x_m,y_m,z_m";

/// nodes.csv and antennas.csv of an experiment's nodes (their hardware is drawn from the
/// scenario's seed whatever the topology).
pub(super) fn experiment_truth(scenario: &crate::Scenario) -> Result<(String, String), OutputError> {
    let streams = sim_core::RngStreams::new(scenario.seed);
    let protocol =
        crate::scenario::build::protocol_of(&scenario.protocol).map_err(|e| OutputError::Run(RunError::Build(e)))?;
    let duration_s = protocol.period().as_secs_f64() * scenario.periods as f64;
    let radio = crate::scenario::build::radio(scenario, &streams, duration_s)
        .map_err(|e| OutputError::Run(RunError::Build(e)))?;
    let hardware = radio.hardware();
    let mut nodes = String::from(EXPERIMENT_NODES_HEADER);
    nodes.push('\n');
    let build = |e: crate::scenario::build::BuildError| OutputError::Run(RunError::Build(e));
    for t in 0..crate::scenario::build::topologies(scenario, &streams).len() {
        let Some(one) = crate::scenario::build::with_topology(scenario, &streams, t) else { break };
        let world = crate::scenario::build::world(&one, &streams).map_err(build)?;
        for (k, hw) in hardware.iter().enumerate() {
            nodes.push_str(&format!("{t},{}", node_row(k, hw, &world)));
        }
    }
    Ok((nodes, antennas_csv(hardware)))
}

/// A warm-start experiment as one catoa-log: every topology's run (the same runs the
/// experiment made) with the topologies' periods interleaved, topology t's period p as
/// p × topologies + t (so `--periods ..K` takes the first periods of every topology), and
/// positions.csv giving each period's reference-antenna positions.
pub(super) fn experiment_log(scenario: &crate::Scenario) -> Result<(String, String), OutputError> {
    let streams = sim_core::RngStreams::new(scenario.seed);
    let mut trace = String::new();
    let mut positions = String::from("period,node,x_m,y_m,z_m\n");
    let build = |e: crate::scenario::build::BuildError| OutputError::Run(RunError::Build(e));
    let topologies = crate::scenario::build::topologies(scenario, &streams).len() as u64;
    let mut rows: Vec<(u64, u64, String)> = Vec::new();
    let mut places: Vec<(u64, String)> = Vec::new();
    for t in 0..topologies as usize {
        let Some(one) = crate::scenario::build::with_topology(scenario, &streams, t) else { break };
        let mut bytes = Vec::new();
        crate::simulate::run::run_scenario(&one, RunOptions { trace: Some(&mut bytes), ..Default::default() })?;
        let text = String::from_utf8(bytes)
            .map_err(|e| OutputError::Io { path: PathBuf::from("trace.csv"), source: std::io::Error::other(e) })?;
        // The comment and header once; then each row with its period renumbered.
        for (k, line) in text.lines().enumerate() {
            if k < 2 {
                if t == 0 {
                    trace.push_str(line);
                    trace.push('\n');
                }
                continue;
            }
            let (period, rest) = line.split_once(',').unwrap_or((line, ""));
            let period: u64 = period.parse().map_err(|_| OutputError::Io {
                path: PathBuf::from("trace.csv"),
                source: std::io::Error::other(format!("row {k} of topology {t}: no period")),
            })?;
            rows.push((period * topologies + t as u64, k as u64, rest.to_string()));
        }
        let world = crate::scenario::build::world(&one, &streams).map_err(build)?;
        for p in 0..scenario.periods {
            for k in 0..world.len() {
                let q = world.reference_in_world(k, sim_core::SimTime::ZERO);
                places.push((p * topologies + t as u64, format!("{k},{},{},{}", q.x, q.y, q.z)));
            }
        }
    }
    // Stable sorts: within a period, the run's own row order stays.
    rows.sort_by_key(|(period, k, _)| (*period, *k));
    for (period, _, rest) in rows {
        trace.push_str(&format!("{period},{rest}\n"));
    }
    places.sort_by_key(|(period, _)| *period);
    for (period, rest) in places {
        positions.push_str(&format!("{period},{rest}\n"));
    }
    Ok((trace, positions))
}

/// nodes.csv's header.
pub const NODES_HEADER: &str = "node,skew_ppm,offset_ticks,x_m,y_m,z_m";
/// Per-antenna hardware truth: true delays (s), the firmware's configured delays (ticks),
/// receiver gain error (dB), NTM error.
pub const ANTENNAS_HEADER: &str = "node,antenna,tx_delay_s,rx_delay_s,tx_delay_configured_ticks,rx_delay_configured_ticks,rx_gain_offset_db,ntm_offset";
