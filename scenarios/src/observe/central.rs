//! Central estimation on the trace: gather each period's timestamp table from the frames and
//! receptions the run reports, then run calib's estimators on it.

use super::{Diag, RangeSample, midpoint, true_range_m};
use calib::ranging::{DsTwrTimestamps, SmnrOptions, SmnrPeriod, ads_twr_tof_s, smnr_tofs};
use sim_core::{Frame, FrameKind, Observer, Protocol, RxRecord, SimTime, TxTruth, World};

pub struct CentralRanging<'w> {
    world: &'w World,
    options: SmnrOptions,
    pairs: Vec<(usize, usize)>,
    smnr: SmnrPeriod,
    slot_emission: Vec<Option<SimTime>>,
    exchanges: Vec<(DsTwrTimestamps, Option<SimTime>)>,
    pub samples: Vec<RangeSample>,
    /// Pair-periods for which no estimate could be made.
    pub missing: u64,
    /// Receptions lost on the receiver's reference antenna.
    pub lost: u64,
}

impl<'w> CentralRanging<'w> {
    pub fn new(world: &'w World, protocol: &Protocol, options: SmnrOptions) -> Self {
        let n = world.len();
        let pairs = match protocol {
            Protocol::DsTwr(d) => d.pairs.clone(),
            Protocol::Smnr(_) => Vec::new(),
        };
        CentralRanging {
            world,
            options,
            smnr: SmnrPeriod::new(n),
            slot_emission: vec![None; n + 1],
            exchanges: vec![(DsTwrTimestamps::default(), None); pairs.len()],
            pairs,
            samples: Vec::new(),
            missing: 0,
            lost: 0,
        }
    }

    fn reference_rx(&self, receptions: &[RxRecord<Diag>], node: usize) -> Option<u64> {
        let reference = self.world.nodes[node].reference_antenna;
        receptions.iter().find(|r| r.receiver == node && r.antenna == reference).and_then(|r| r.rx_timestamp)
    }
}

impl Observer<Diag> for CentralRanging<'_> {
    fn on_frame(&mut self, frame: &Frame, tx: &TxTruth, receptions: &[RxRecord<Diag>]) {
        let world = self.world;
        self.lost += receptions
            .iter()
            .filter(|r| r.rx_timestamp.is_none() && r.antenna == world.nodes[r.receiver].reference_antenna)
            .count() as u64;
        match frame.kind {
            FrameKind::Smnr { slot } => {
                let slot = slot as usize;
                self.smnr.set(slot, frame.sender, frame.tx_timestamp);
                self.slot_emission[slot] = Some(tx.emission);
                for r in receptions {
                    if let (true, Some(ts)) =
                        (r.antenna == self.world.nodes[r.receiver].reference_antenna, r.rx_timestamp)
                    {
                        self.smnr.set(slot, r.receiver, ts);
                    }
                }
            }
            FrameKind::Poll { exchange } => {
                let (_, responder) = self.pairs[exchange as usize];
                let rx = self.reference_rx(receptions, responder);
                let (ts, _) = &mut self.exchanges[exchange as usize];
                ts.poll_tx = Some(frame.tx_timestamp);
                ts.poll_rx = rx;
            }
            FrameKind::Response { exchange } => {
                let (initiator, _) = self.pairs[exchange as usize];
                let rx = self.reference_rx(receptions, initiator);
                let (ts, at) = &mut self.exchanges[exchange as usize];
                ts.response_tx = Some(frame.tx_timestamp);
                ts.response_rx = rx;
                *at = Some(tx.emission);
            }
            FrameKind::Final { exchange } => {
                let (_, responder) = self.pairs[exchange as usize];
                let rx = self.reference_rx(receptions, responder);
                let (ts, _) = &mut self.exchanges[exchange as usize];
                ts.final_tx = Some(frame.tx_timestamp);
                ts.final_rx = rx;
            }
        }
    }

    fn on_period_end(&mut self, period: u64) {
        let n = self.world.len();
        if self.pairs.is_empty() {
            let tofs = smnr_tofs(&self.smnr, self.options);
            self.missing += (n * (n - 1) / 2 - tofs.len()) as u64;
            for t in tofs {
                // Both emissions exist whenever an estimate does.
                let (Some(ei), Some(ej)) = (self.slot_emission[t.i], self.slot_emission[t.j]) else {
                    continue;
                };
                let truth_time = midpoint(ei, ej);
                let true_range_m = true_range_m(self.world, t.i, t.j, truth_time);
                self.samples.push(RangeSample { period, i: t.i, j: t.j, tof_s: t.tof_s, true_range_m, truth_time });
            }
            self.smnr.clear();
            self.slot_emission.fill(None);
        } else {
            for (k, &(a, b)) in self.pairs.iter().enumerate() {
                let (ts, at) = std::mem::take(&mut self.exchanges[k]);
                match (ads_twr_tof_s(&ts), at) {
                    (Some(tof_s), Some(truth_time)) => {
                        let true_range_m = true_range_m(self.world, a, b, truth_time);
                        let (i, j) = (a.min(b), a.max(b));
                        self.samples.push(RangeSample { period, i, j, tof_s, true_range_m, truth_time });
                    }
                    _ => self.missing += 1,
                }
            }
        }
    }
}
