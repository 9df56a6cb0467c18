//! The all-antenna cold start's data (`calib::cold_start::cold_start_antennas`): for every
//! SM-NR frame, each receiver's stamps on its other antennas against its reference antenna's.

use super::{Diag, antenna_registers};
use calib::cold_start::{AntennaDifference, AntennaStamp, reception_differences};
use calib::features::{FeatureSet, Prf};
use sim_core::{Frame, FrameKind, Observer, RxRecord, TxTruth};

/// Collects [`AntennaDifference`]s of every SM-NR slot frame, with the period it was sent in.
pub struct AntennaDifferences {
    prf: Prf,
    features: FeatureSet,
    reference: usize,
    /// Slots of one period (node 0's second frame, slot `nodes`, is left out: one frame per
    /// sender and period, as the pair measurements).
    nodes: usize,
    /// Every difference with its period.
    pub differences: Vec<(u64, AntennaDifference)>,
    /// Non-reference antenna receptions that gave no difference (the antenna or the reference
    /// antenna lost the frame, or the reception's features cannot be formed).
    pub missing: u64,
    scratch: Vec<AntennaDifference>,
}

impl AntennaDifferences {
    /// A collector for `nodes` nodes whose reference antenna is `reference`, features under
    /// `prf` and `features` (the model's set).
    pub fn new(nodes: usize, reference: usize, prf: Prf, features: FeatureSet) -> Self {
        AntennaDifferences { prf, features, reference, nodes, differences: Vec::new(), missing: 0, scratch: Vec::new() }
    }
}

impl Observer<Diag> for AntennaDifferences {
    fn on_frame(&mut self, frame: &Frame, _tx: &TxTruth, receptions: &[RxRecord<Diag>]) {
        let FrameKind::Smnr { slot } = frame.kind else { return };
        if slot as usize >= self.nodes {
            return;
        }
        // The engine reports a receiver's antennas together, one record each.
        for mine in receptions.chunk_by(|a, b| a.receiver == b.receiver) {
            let mut stamps = vec![AntennaStamp::default(); mine.iter().map(|r| r.antenna + 1).max().unwrap_or(0)];
            for r in mine {
                stamps[r.antenna] =
                    AntennaStamp { stamp_ticks: r.rx_timestamp, registers: antenna_registers(&r.diagnostics) };
            }
            self.scratch.clear();
            let rx = mine[0].receiver;
            self.missing += reception_differences(
                rx,
                frame.sender,
                &stamps,
                self.reference,
                self.prf,
                self.features,
                &mut self.scratch,
            ) as u64;
            self.differences.extend(self.scratch.drain(..).map(|d| (frame.period, d)));
        }
    }
}
