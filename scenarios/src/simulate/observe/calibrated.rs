//! The paper's distributed mode with calibration (its Fig. 4): every node applies the on-node
//! calibrator (eq. 10) to its own received frames, with its own diagnostics, before its
//! timestamps are shared; every node then computes the ranges it takes part in from the
//! calibrated stamps it received. Beside it, the same correction applied offline to the
//! trace (all receptions at once). Both run the same SM-NR estimator on fractional ticks.

use super::distributed::NodeEstimate;
use super::{Diag, antenna_registers};
use calib::calibrator::OnNodeCalibrator;
use calib::features::{AntennaRegisters, Prf, frame_features};
use calib::ranging::{SmnrOptions, SmnrPeriodF64, smnr_pair_tof_s, smnr_tofs};
use sim_core::{Frame, FrameKind, NodeId, Observer, RxRecord, TxTruth, World};
use std::collections::BTreeMap;

/// The distributed mode with on-node calibration (the paper's Fig. 4): each node calibrates
/// its own receptions before sharing its stamps.
pub struct CalibratedSmnr<'w> {
    world: &'w World,
    prf: Prf,
    options: SmnrOptions,
    calibrators: Vec<OnNodeCalibrator>,
    /// Offline: every calibrated stamp of the current period.
    table: SmnrPeriodF64,
    /// What each node holds, by period (its own stamps, and what it received).
    views: Vec<BTreeMap<u64, SmnrPeriodF64>>,
    /// (period, i, j, ToF s) from the offline table.
    pub offline: Vec<(u64, usize, usize, f64)>,
    /// Each node's own estimates (the distributed mode).
    pub per_node: Vec<NodeEstimate>,
    /// Receptions a node could not calibrate (an antenna lost the frame).
    pub uncalibrated: u64,
}

impl<'w> CalibratedSmnr<'w> {
    /// Calibrate each node with its own calibrator (indexed by node).
    pub fn new(world: &'w World, prf: Prf, options: SmnrOptions, calibrators: Vec<OnNodeCalibrator>) -> Self {
        let n = world.len();
        CalibratedSmnr {
            world,
            prf,
            options,
            calibrators,
            table: SmnrPeriodF64::new(n),
            views: vec![BTreeMap::new(); n],
            offline: Vec::new(),
            per_node: Vec::new(),
            uncalibrated: 0,
        }
    }

    fn view(&mut self, node: NodeId, period: u64) -> &mut SmnrPeriodF64 {
        let n = self.world.len();
        self.views[node].entry(period).or_insert_with(|| SmnrPeriodF64::new(n))
    }

    /// Node `r`'s calibrated stamp of a frame, from its own receptions of it.
    fn calibrate(&self, r: NodeId, receptions: &[RxRecord<Diag>]) -> Option<f64> {
        let node = &self.world.nodes[r];
        let mine: Vec<&RxRecord<Diag>> = receptions.iter().filter(|x| x.receiver == r).collect();
        let regs: Option<Vec<AntennaRegisters>> = mine.iter().map(|x| antenna_registers(&x.diagnostics)).collect();
        let regs = regs?;
        let set = self.calibrators[r].feature_set();
        let mut features = vec![0.0; set.per_antenna() * regs.len()];
        frame_features(&regs, self.prf, set, &mut features).ok()?;
        let ts = mine.iter().find(|x| x.antenna == node.reference_antenna)?.rx_timestamp?;
        Some(self.calibrators[r].calibrate(ts, &features).ok()?.timestamp_ticks)
    }
}

impl Observer<Diag> for CalibratedSmnr<'_> {
    fn on_frame(&mut self, frame: &Frame, _tx: &TxTruth, receptions: &[RxRecord<Diag>]) {
        let FrameKind::Smnr { slot } = frame.kind else { return };
        let slot = slot as usize;
        let tx = frame.tx_timestamp as f64;
        self.table.set(slot, frame.sender, tx);
        self.view(frame.sender, frame.period).set(slot, frame.sender, tx);
        for r in 0..self.world.len() {
            if r == frame.sender {
                continue;
            }
            match self.calibrate(r, receptions) {
                Some(c) => {
                    self.table.set(slot, r, c);
                    // The receiver calibrates with its own diagnostics and keeps the result.
                    self.view(r, frame.period).set(slot, r, c);
                }
                None => self.uncalibrated += 1,
            }
        }
    }

    fn on_deliver(&mut self, receiver: NodeId, frame: &Frame, _rx: u64) {
        let FrameKind::Smnr { slot } = frame.kind else { return };
        let view = self.view(receiver, frame.period);
        view.set(slot as usize, frame.sender, frame.tx_timestamp as f64);
        // The sender's frame carries its calibrated stamps of the previous period.
        let Some(previous) = frame.period.checked_sub(1) else { return };
        let shared: Vec<(usize, f64)> = match self.views[frame.sender].get(&previous) {
            Some(v) => (0..=self.world.len()).filter_map(|s| v.get(s, frame.sender).map(|t| (s, t))).collect(),
            None => Vec::new(),
        };
        let view = self.view(receiver, previous);
        for (s, t) in shared {
            view.set(s, frame.sender, t);
        }
    }

    fn on_period_end(&mut self, period: u64) {
        for t in smnr_tofs(&self.table, self.options) {
            self.offline.push((period, t.i, t.j, t.tof_s));
        }
        self.table.clear();
        let Some(done) = period.checked_sub(1) else { return };
        for node in 0..self.world.len() {
            let Some(view) = self.views[node].get(&done).cloned() else { continue };
            for other in (0..self.world.len()).filter(|&o| o != node) {
                if let Some(tof_s) = smnr_pair_tof_s(&view, node, other, self.options) {
                    self.per_node.push(NodeEstimate {
                        node,
                        period: done,
                        i: node.min(other),
                        j: node.max(other),
                        tof_s,
                    });
                }
            }
        }
        // A view is needed until the next period's frames have shared it.
        for v in &mut self.views {
            v.retain(|p, _| *p + 1 >= done);
        }
    }
}

/// Bytes of timestamps one node broadcasts per SM-NR period: its TX stamp(s) (5 bytes) and
/// the stamps it received, each with a slot byte — calibrated stamps carry 8 fractional bits
/// (6 bytes) — against a centralised scheme that ships the raw stamp (5 bytes) plus the
/// diagnostics the central model needs (CIR_PWR, RXPACC, FP_AMPL2, STD_NOISE: 8 bytes per
/// antenna).
pub fn bytes_per_node_per_period(nodes: usize, antennas: usize) -> (f64, f64) {
    let frames = (nodes + 1) as f64 / nodes as f64;
    let heard = nodes as f64 - 1.0 + if nodes > 1 { 1.0 / nodes as f64 } else { 0.0 };
    let catoa = 5.0 * frames + heard * (1.0 + 6.0);
    let central = 5.0 * frames + heard * (1.0 + 5.0 + 8.0 * antennas as f64);
    (catoa, central)
}
