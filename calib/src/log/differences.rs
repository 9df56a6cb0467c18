//! A log's SM-NR frames as the all-antenna cold start's data: every reception's stamps on its
//! other antennas against its reference antenna's (`crate::cold_start::cold_start_antennas`).

use super::{Log, LogError, LogFrameKind};
use crate::cold_start::{AntennaDifference, AntennaStamp, reception_differences};
use crate::features::FeatureSet;
use std::collections::BTreeMap;

/// The differences of a log's SM-NR frames.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LogDifferences {
    /// Each difference with its period, in period, slot and receiver order.
    pub differences: Vec<(u64, AntennaDifference)>,
    /// Non-reference antenna receptions that gave none (the antenna or the reference antenna
    /// lost the frame, or the reception's features cannot be formed).
    pub missing: usize,
}

/// Every SM-NR slot frame's differences (node 0's second frame, slot N, is left out: one frame
/// per sender and period, as the pairs), ζ's inputs formed under `set` (the model's).
///
/// Returns an error if one antenna has two stamps of one frame.
pub fn smnr_differences(log: &Log, set: FeatureSet) -> Result<LogDifferences, LogError> {
    let n = log.nodes;
    // (period, slot, receiver) → per antenna its stamp and registers, and the line.
    let mut receptions: BTreeMap<(u64, usize, usize), Vec<(AntennaStamp, usize)>> = BTreeMap::new();
    for r in log.rows.iter().filter(|r| r.kind == LogFrameKind::Smnr && r.slot < n) {
        let Some((node, antenna)) = r.rx else { continue };
        let cell = receptions
            .entry((r.period, r.slot, node))
            .or_insert_with(|| vec![(AntennaStamp::default(), 0); log.antennas[node]]);
        let (stamp, line) = &mut cell[antenna];
        if stamp.stamp_ticks.is_some() && r.rx_timestamp_ticks.is_some() {
            return Err(LogError::Line {
                file: log.source.clone(),
                line: r.line,
                message: format!(
                    "period {} slot {}: node {node} antenna {antenna} already has a stamp (line {line})",
                    r.period, r.slot
                ),
            });
        }
        *stamp = AntennaStamp {
            stamp_ticks: stamp.stamp_ticks.or(r.rx_timestamp_ticks),
            registers: r.registers.map(|g| g.antenna_registers()),
        };
        *line = r.line;
    }
    let mut out = LogDifferences::default();
    let mut scratch = Vec::new();
    for (&(period, slot, rx), antennas) in &receptions {
        let stamps: Vec<AntennaStamp> = antennas.iter().map(|a| a.0).collect();
        scratch.clear();
        out.missing += reception_differences(rx, slot, &stamps, log.reference_antenna, log.prf, set, &mut scratch);
        out.differences.extend(scratch.drain(..).map(|d| (period, d)));
    }
    Ok(out)
}
