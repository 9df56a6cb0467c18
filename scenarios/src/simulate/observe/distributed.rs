//! Distributed SM-NR (the paper's mode): each node builds its own timestamp table from what
//! it knows — its own TX and RX timestamps and the timestamps carried in frames it received —
//! and estimates the ranges it takes part in. Period p's table is complete once period
//! p + 1's frames (which carry period p's RX timestamps) have arrived, so the last period of
//! a run has no distributed estimate.

use super::Diag;
use calib::ranging::{SmnrOptions, SmnrPeriod, smnr_pair_tof_s};
use sim_core::{Frame, FrameKind, NodeId, Observer, Payload, RxRecord, TxTruth};
use std::collections::BTreeMap;

/// A range one node computed from its own view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NodeEstimate {
    /// The node that estimated.
    pub node: NodeId,
    /// The period.
    pub period: u64,
    /// The lower node.
    pub i: usize,
    /// The higher node.
    pub j: usize,
    /// The ToF estimate, s.
    pub tof_s: f64,
}

/// Every node's own SM-NR estimates, from only the stamps it heard or was sent.
pub struct DistributedSmnr {
    nodes: usize,
    options: SmnrOptions,
    /// views[node][period] for the periods still open.
    views: Vec<BTreeMap<u64, SmnrPeriod>>,
    /// Every node's estimates, in order.
    pub estimates: Vec<NodeEstimate>,
}

impl DistributedSmnr {
    /// For `nodes` nodes.
    pub fn new(nodes: usize, options: SmnrOptions) -> Self {
        DistributedSmnr { nodes, options, views: vec![BTreeMap::new(); nodes], estimates: Vec::new() }
    }

    fn view(&mut self, node: NodeId, period: u64) -> &mut SmnrPeriod {
        let n = self.nodes;
        self.views[node].entry(period).or_insert_with(|| SmnrPeriod::new(n))
    }
}

impl Observer<Diag> for DistributedSmnr {
    fn on_frame(&mut self, frame: &Frame, _tx: &TxTruth, _rx: &[RxRecord<Diag>]) {
        // The sender knows the TX timestamp it programmed; nothing else is read here.
        if let FrameKind::Smnr { slot } = frame.kind {
            self.view(frame.sender, frame.period).set(slot as usize, frame.sender, frame.tx_timestamp);
        }
    }

    fn on_deliver(&mut self, receiver: NodeId, frame: &Frame, rx_timestamp: u64) {
        let FrameKind::Smnr { slot } = frame.kind else {
            return;
        };
        let view = self.view(receiver, frame.period);
        view.set(slot as usize, receiver, rx_timestamp);
        view.set(slot as usize, frame.sender, frame.tx_timestamp);
        if let (Payload::PreviousPeriodRx(carried), Some(previous)) = (&frame.payload, frame.period.checked_sub(1)) {
            let view = self.view(receiver, previous);
            for c in carried {
                view.set(c.slot as usize, frame.sender, c.rx_timestamp);
            }
        }
    }

    fn on_period_end(&mut self, period: u64) {
        let Some(done) = period.checked_sub(1) else {
            return;
        };
        for node in 0..self.nodes {
            let Some(view) = self.views[node].remove(&done) else {
                continue;
            };
            for other in (0..self.nodes).filter(|&o| o != node) {
                if let Some(tof_s) = smnr_pair_tof_s(&view, node, other, self.options) {
                    let (i, j) = (node.min(other), node.max(other));
                    self.estimates.push(NodeEstimate { node, period: done, i, j, tof_s });
                }
            }
        }
    }
}
