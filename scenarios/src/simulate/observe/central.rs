//! Central estimation on the trace: gather each period's timestamp table from the frames and
//! receptions the run reports, then run calib's estimators on it.

use super::{Diag, PairDiagnostics, RangeSample, TwrDiagnostics, midpoint, true_range_m};
use calib::baselines::twr::TwrReception;
use calib::features::{AntennaRegisters, FeatureSet, Prf, frame_features};
use calib::ranging::{
    DsTwrTimestamps, SmnrOptions, SmnrPeriod, SsTwrTimestamps, ads_twr_tof_s, smnr_tofs, ss_twr_tof_s,
};
use sim_core::{Frame, FrameKind, Observer, Protocol, RxRecord, SimTime, TxTruth, World};

/// One antenna's diagnostics of one reception.
type AntennaDiag = Option<radio_model::RxDiagnostics>;

/// A DS-TWR exchange in progress: its stamps, the response's emission (the truth time), and
/// what the receiver made of the poll, the response and the final.
type Exchange = (DsTwrTimestamps, Option<SimTime>, [Option<(TwrReception, radio_model::RxTruth)>; 3]);

/// One node's reception over all its antennas: features under `set`, the reference antenna's
/// first-path and RX levels and its truth; `None` if an antenna lost the frame or reports
/// nothing.
fn reception(
    per_antenna: &[AntennaDiag],
    reference: usize,
    prf: Prf,
    set: FeatureSet,
) -> Option<(TwrReception, radio_model::RxTruth)> {
    let mut features = vec![0.0; set.per_antenna() * per_antenna.len()];
    let regs: Option<Vec<AntennaRegisters>> = per_antenna.iter().map(super::antenna_registers).collect();
    frame_features(&regs?, prf, set, &mut features).ok()?;
    let r = per_antenna.get(reference)?.as_ref()?;
    Some((TwrReception { features, fp_power_dbm: r.fp_level_dbm, rx_level_dbm: r.rx_level_dbm }, r.truth))
}

/// The central estimator: every frame's stamps in one table per period, ranges per pair.
pub struct CentralRanging<'w> {
    world: &'w World,
    /// Sets the constant A of the RX-level feature.
    prf: Prf,
    /// The features per antenna.
    features: FeatureSet,
    /// This period's diagnostics: [slot][node] → per antenna.
    diag: Vec<Vec<Vec<AntennaDiag>>>,
    options: SmnrOptions,
    pairs: Vec<(usize, usize)>,
    smnr: SmnrPeriod,
    slot_emission: Vec<Option<SimTime>>,
    exchanges: Vec<Exchange>,
    /// SS-TWR: the initiator's clock offset estimate from each exchange's response.
    ss_twr_offsets: Option<Vec<Option<f64>>>,
    /// Every estimate with its truth, in order.
    pub samples: Vec<RangeSample>,
    /// Pair-periods for which no estimate could be made.
    pub missing: u64,
    /// Receptions lost on the receiver's reference antenna.
    pub lost: u64,
}

impl<'w> CentralRanging<'w> {
    /// An estimator of `world`'s ranges under `protocol`; `prf` is the receivers' (their
    /// diagnostics become features under it, the set `features`).
    pub fn new(world: &'w World, protocol: &Protocol, options: SmnrOptions, prf: Prf, features: FeatureSet) -> Self {
        let n = world.len();
        let pairs = protocol.twr_pairs().to_vec();
        let antennas = world.nodes.iter().map(|nd| nd.antennas_in_body.len()).max().unwrap_or(1);
        CentralRanging {
            prf,
            features,
            diag: vec![vec![vec![None; antennas]; n]; n + 1],
            world,
            options,
            smnr: SmnrPeriod::new(n),
            slot_emission: vec![None; n + 1],
            exchanges: vec![Exchange::default(); pairs.len()],
            ss_twr_offsets: matches!(protocol, Protocol::SsTwr(_)).then(|| vec![None; pairs.len()]),
            pairs,
            samples: Vec::new(),
            missing: 0,
            lost: 0,
        }
    }

    /// Features of node `rx`'s reception of slot `slot` over all its antennas, and its
    /// reference antenna's levels and truth.
    fn toa(&self, slot: usize, rx: usize) -> Option<(Vec<f64>, f64, f64, radio_model::RxTruth)> {
        let node = &self.world.nodes[rx];
        let per_antenna = &self.diag[slot][rx][..node.antennas_in_body.len()];
        let (r, truth) = reception(per_antenna, node.reference_antenna, self.prf, self.features)?;
        Some((r.features, r.fp_power_dbm, r.rx_level_dbm, truth))
    }

    /// Node `rx`'s reception, over all its antennas, of the frame whose receptions these are.
    fn twr_reception(&self, receptions: &[RxRecord<Diag>], rx: usize) -> Option<(TwrReception, radio_model::RxTruth)> {
        let node = &self.world.nodes[rx];
        let mut per_antenna: Vec<AntennaDiag> = vec![None; node.antennas_in_body.len()];
        for r in receptions.iter().filter(|r| r.receiver == rx) {
            if let Some(cell) = per_antenna.get_mut(r.antenna) {
                *cell = r.diagnostics;
            }
        }
        reception(&per_antenna, node.reference_antenna, self.prf, self.features)
    }

    fn pair_diagnostics(&self, i: usize, j: usize) -> Option<PairDiagnostics> {
        let (features_a, fp_power_a_dbm, rx_level_a_dbm, truth_a) = self.toa(j, i)?;
        let (features_c, fp_power_c_dbm, rx_level_c_dbm, truth_c) = self.toa(i, j)?;
        Some(PairDiagnostics {
            features_a,
            features_c,
            fp_power_a_dbm,
            fp_power_c_dbm,
            rx_level_a_dbm,
            rx_level_c_dbm,
            truth_a,
            truth_c,
        })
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
                    if let Some(cell) = self.diag[slot][r.receiver].get_mut(r.antenna) {
                        *cell = r.diagnostics;
                    }
                }
            }
            FrameKind::Poll { exchange } => {
                let (_, responder) = self.pairs[exchange as usize];
                let rx = self.reference_rx(receptions, responder);
                let heard = self.twr_reception(receptions, responder);
                let (ts, _, rxs) = &mut self.exchanges[exchange as usize];
                ts.poll_tx = Some(frame.tx_timestamp);
                ts.poll_rx = rx;
                rxs[0] = heard;
            }
            FrameKind::Response { exchange } => {
                let (initiator, _) = self.pairs[exchange as usize];
                let rx = self.reference_rx(receptions, initiator);
                if let Some(offsets) = &mut self.ss_twr_offsets {
                    let reference = world.nodes[initiator].reference_antenna;
                    offsets[exchange as usize] = receptions
                        .iter()
                        .find(|r| r.receiver == initiator && r.antenna == reference)
                        .and_then(|r| r.diagnostics.as_ref())
                        .map(|d| d.clock_offset_ratio)
                        .filter(|r| r.is_finite())
                        // The ideal radio reports no carrier offset: its SS-TWR goes uncorrected.
                        .or(Some(0.0));
                }
                let heard = self.twr_reception(receptions, initiator);
                let (ts, at, rxs) = &mut self.exchanges[exchange as usize];
                ts.response_tx = Some(frame.tx_timestamp);
                ts.response_rx = rx;
                *at = Some(tx.emission);
                rxs[1] = heard;
            }
            FrameKind::Final { exchange } => {
                let (_, responder) = self.pairs[exchange as usize];
                let rx = self.reference_rx(receptions, responder);
                let heard = self.twr_reception(receptions, responder);
                let (ts, _, rxs) = &mut self.exchanges[exchange as usize];
                ts.final_tx = Some(frame.tx_timestamp);
                ts.final_rx = rx;
                rxs[2] = heard;
            }
        }
    }

    fn on_period_end(&mut self, period: u64) {
        if self.pairs.is_empty() {
            self.end_smnr_period(period);
        } else {
            self.end_exchanges(period);
        }
    }
}

impl CentralRanging<'_> {
    /// An SM-NR period's pairs from its stamp table, each with its truth and diagnostics.
    fn end_smnr_period(&mut self, period: u64) {
        let n = self.world.len();
        let tofs = smnr_tofs(&self.smnr, self.options);
        self.missing += (n * (n - 1) / 2 - tofs.len()) as u64;
        for t in tofs {
            // Both emissions exist whenever an estimate does.
            let (Some(ei), Some(ej)) = (self.slot_emission[t.i], self.slot_emission[t.j]) else {
                continue;
            };
            let truth_time = midpoint(ei, ej);
            let true_range_m = true_range_m(self.world, t.i, t.j, truth_time);
            let diagnostics = self.pair_diagnostics(t.i, t.j);
            self.samples.push(RangeSample {
                period,
                i: t.i,
                j: t.j,
                tof_s: t.tof_s,
                true_range_m,
                truth_time,
                diagnostics,
                exchange: None,
            });
        }
        self.smnr.clear();
        self.slot_emission.fill(None);
        for per_slot in &mut self.diag {
            for per_node in per_slot {
                per_node.fill(None);
            }
        }
    }

    /// Every exchange of the period ranged by its form, with its truth and receptions.
    fn end_exchanges(&mut self, period: u64) {
        for (k, &(a, b)) in self.pairs.iter().enumerate() {
            let (ts, at, [poll, response, final_]) = std::mem::take(&mut self.exchanges[k]);
            let ratio = self.ss_twr_offsets.as_mut().and_then(|offsets| offsets[k].take());
            let tof = match (&self.ss_twr_offsets, ratio) {
                (Some(_), r) => r.and_then(|r| {
                    let ss = SsTwrTimestamps {
                        poll_tx: ts.poll_tx,
                        poll_rx: ts.poll_rx,
                        response_tx: ts.response_tx,
                        response_rx: ts.response_rx,
                    };
                    ss_twr_tof_s(&ss, r)
                }),
                (None, _) => ads_twr_tof_s(&ts),
            };
            match (tof, at) {
                (Some(tof_s), Some(truth_time)) => {
                    let true_range_m = true_range_m(self.world, a, b, truth_time);
                    let (i, j) = (a.min(b), a.max(b));
                    // Every reception heard on every antenna (SS-TWR has no final).
                    let single = self.ss_twr_offsets.is_some();
                    let exchange = match (poll, response, final_) {
                        (Some(poll), Some(response), final_) if single || final_.is_some() => {
                            let (final_, final_truth) = final_.filter(|_| !single).unzip();
                            Some(Box::new(TwrDiagnostics {
                                initiator: a,
                                responder: b,
                                stamps: ts,
                                poll: poll.0,
                                response: response.0,
                                final_,
                                truths: [Some(poll.1), Some(response.1), final_truth],
                                clock_offset_ratio: ratio,
                            }))
                        }
                        _ => None,
                    };
                    self.samples.push(RangeSample {
                        period,
                        i,
                        j,
                        tof_s,
                        true_range_m,
                        truth_time,
                        diagnostics: None,
                        exchange,
                    });
                }
                _ => self.missing += 1,
            }
        }
    }
}
