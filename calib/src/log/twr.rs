//! A log's two-way exchanges (docs/catoa-log.md, "Two-way ranging"): the `poll`, `response`
//! and `final` rows of one (period, slot) are one exchange. The poll's sender is the
//! initiator A, the response's the responder B; a final (from A) makes it DS-TWR, none
//! SS-TWR. Receptions by any other node (a broadcast overheard) are counted, not used.

use super::pairs::{Receptions, check_positions, toa};
use super::{Log, LogError, LogFrameKind, LogRow, PairOptions, Positions};
use crate::SPEED_OF_LIGHT_MPS;
use crate::baselines::PairMeasurement;
pub use crate::baselines::twr::TwrExchange;
use crate::baselines::twr::{SsTwrMeasurement, TwrMeasurement, TwrReception};
use crate::ranging::{DsTwrTimestamps, SsTwrTimestamps, ads_twr_tof_s, ss_twr_tof_s};
use std::collections::BTreeMap;

/// Which two-way form an exchange takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TwrForm {
    /// Poll and response: T̂ = ½ [R_a − D_b (1 − r)] (`ss_twr_tof_s`).
    SingleSided,
    /// Poll, response and final: the asymmetric form (`ads_twr_tof_s`).
    DoubleSided,
}

/// One exchange of a log, ranged.
#[derive(Clone, Debug, PartialEq)]
pub struct LogExchange {
    /// The period.
    pub period: u64,
    /// The exchange's index in its period.
    pub slot: usize,
    /// A, who polls (and sends the final).
    pub initiator: usize,
    /// B, who responds.
    pub responder: usize,
    /// SS-TWR or DS-TWR.
    pub form: TwrForm,
    /// The stamps (the final's are `None` in SS-TWR).
    pub stamps: DsTwrTimestamps,
    /// B's reception of the poll, A's of the response and B's of the final, each with its
    /// features when every antenna of its receiver logged diagnostics.
    pub receptions: [Option<TwrReception>; 3],
    /// SS-TWR: B's clock rate over A's less one, in ppm, as A's carrier integrator measured
    /// it (the `clock_offset_ppm` of A's response row); `None` when not logged.
    pub clock_offset_ppm: Option<f64>,
    /// c × the uncorrected ToF, m.
    pub raw_range_m: f64,
    /// The reference range from the positions; NaN without them.
    pub true_range_m: f64,
}

impl LogExchange {
    /// The exchange with every reception's features, or `None` when a receiver logged no
    /// diagnostics (the range stays raw).
    pub fn measurement(&self) -> Option<TwrExchange> {
        let [poll, response, final_] = self.receptions.clone();
        let (poll, response) = (poll?, response?);
        let (initiator, responder, true_range_m) = (self.initiator, self.responder, self.true_range_m);
        Some(match self.form {
            TwrForm::SingleSided => TwrExchange::Single(SsTwrMeasurement {
                initiator,
                responder,
                stamps: ss_stamps(&self.stamps),
                clock_offset_ratio: self.clock_offset_ppm.unwrap_or(0.0) * 1e-6,
                poll,
                response,
                true_range_m,
            }),
            TwrForm::DoubleSided => TwrExchange::Double(TwrMeasurement {
                initiator,
                responder,
                stamps: self.stamps,
                poll,
                response,
                final_: final_?,
                true_range_m,
            }),
        })
    }

    /// The exchange as a pair when one side alone logged diagnostics (the initiator its
    /// reception of the response, or the responder its receptions): that side's reception's
    /// features and levels on both ToAs, a reciprocal channel assumed. `None` when both sides
    /// or neither logged them.
    pub fn one_sided_view(&self) -> Option<PairMeasurement> {
        let [poll, response, final_] = &self.receptions;
        let responder = poll.as_ref().or(final_.as_ref());
        let logged = match (response, responder) {
            (Some(r), None) | (None, Some(r)) => r,
            _ => return None,
        };
        Some(PairMeasurement {
            i: self.initiator.min(self.responder),
            j: self.initiator.max(self.responder),
            raw_range_m: self.raw_range_m,
            features_a: logged.features.clone(),
            features_c: logged.features.clone(),
            fp_power_a_dbm: logged.fp_power_dbm,
            fp_power_c_dbm: logged.fp_power_dbm,
            rx_level_a_dbm: logged.rx_level_dbm,
            rx_level_c_dbm: logged.rx_level_dbm,
            true_range_m: self.true_range_m,
        })
    }
}

/// What became of a log's exchanges.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct TwrReport {
    /// Exchanges in the log (a (period, slot) with a poll).
    pub exchanges: usize,
    /// Ranged: every stamp there and the intervals not degenerate.
    pub ranged: usize,
    /// Not ranged: a stamp of the form missing (a frame lost, or no row gives its TX stamp).
    pub missing_stamp: usize,
    /// Not ranged: the intervals give no estimate (a reply time of 0, a round shorter than
    /// the reply, or a stamp that wrapped twice).
    pub degenerate: usize,
    /// Ranged exchanges with a reception whose receiver logged no diagnostics (its
    /// `receptions` entry is `None`: the range is raw there, and trains nothing).
    pub without_features: usize,
    /// Rows of a third node's reception (a broadcast overheard), not used.
    pub overheard_rows: usize,
}

/// Every exchange of a log, in (period, slot) order.
#[derive(Clone, Debug, PartialEq)]
pub struct TwrExchanges {
    /// Nodes in the log.
    pub nodes: usize,
    /// The ranged exchanges.
    pub exchanges: Vec<LogExchange>,
    /// What was left out and why.
    pub report: TwrReport,
}

/// Range every exchange of `log`; with `positions`, each gets its reference range.
///
/// Returns an error naming the line if an SM-NR row shares an exchange's (period, slot), if
/// an exchange has a response or final but no poll,
/// two frames of one kind, a response from its initiator or a final from another node than
/// its initiator, or two rows of one frame give different TX stamps; or if `positions` lack
/// a node of the log.
pub fn twr_exchanges(
    log: &Log,
    positions: Option<&Positions>,
    options: &PairOptions,
) -> Result<TwrExchanges, LogError> {
    if let Some(p) = positions {
        check_positions(log, p)?;
    }
    let mut by_exchange: BTreeMap<(u64, usize), Vec<&LogRow>> = BTreeMap::new();
    for r in log.rows.iter().filter(|r| r.kind != LogFrameKind::Smnr) {
        by_exchange.entry((r.period, r.slot)).or_default().push(r);
    }
    // An SM-NR slot is one node's broadcast, an exchange a poll's: one (period, slot) is not both.
    if let Some(r) =
        log.rows.iter().find(|r| r.kind == LogFrameKind::Smnr && by_exchange.contains_key(&(r.period, r.slot)))
    {
        let first = by_exchange[&(r.period, r.slot)][0].line;
        return Err(LogError::Line {
            file: log.source.clone(),
            line: r.line,
            message: format!(
                "period {} slot {}: an SM-NR row in a two-way exchange (its first row is line {first}); one slot holds one protocol",
                r.period, r.slot
            ),
        });
    }
    let mut out = TwrExchanges { nodes: log.nodes, exchanges: Vec::new(), report: TwrReport::default() };
    for (&(period, slot), rows) in &by_exchange {
        let frames = Frames::gather(log, period, slot, rows)?;
        out.report.exchanges += 1;
        if let Some(e) = frames.range(log, period, slot, positions, options, &mut out.report) {
            out.exchanges.push(e);
        }
    }
    out.report.ranged = out.exchanges.len();
    Ok(out)
}

/// The index of a frame kind in an exchange: poll 0, response 1, final 2.
fn index_of(kind: LogFrameKind) -> usize {
    match kind {
        LogFrameKind::Poll => 0,
        LogFrameKind::Response => 1,
        _ => 2,
    }
}

/// One frame of an exchange: its sender, TX stamp and first line.
#[derive(Clone, Copy)]
struct Frame {
    id: u64,
    sender: usize,
    tx: Option<u64>,
    line: usize,
}

/// An exchange's frames, the reference antenna's RX stamps per (frame kind, receiver), their
/// registers, and the clock offsets logged with the response, per receiver.
struct Frames {
    frames: [Option<Frame>; 3],
    rx: BTreeMap<(usize, usize), u64>,
    diag: Receptions,
    clock_offset_ppm: BTreeMap<usize, f64>,
}

impl Frames {
    fn gather(log: &Log, period: u64, slot: usize, rows: &[&LogRow]) -> Result<Self, LogError> {
        let at = |r: &LogRow, message: String| LogError::Line {
            file: log.source.clone(),
            line: r.line,
            message: format!("period {period} exchange {slot}: {message}"),
        };
        let mut f =
            Frames { frames: [None; 3], rx: BTreeMap::new(), diag: BTreeMap::new(), clock_offset_ppm: BTreeMap::new() };
        for r in rows {
            let k = index_of(r.kind);
            let frame = f.frames[k].get_or_insert(Frame { id: r.frame, sender: r.tx_node, tx: None, line: r.line });
            if frame.id != r.frame {
                let name = ["poll", "response", "final"][k];
                return Err(at(
                    r,
                    format!(
                        "a second {name} (frame {}); the first is frame {} on line {}",
                        r.frame, frame.id, frame.line
                    ),
                ));
            }
            if let Some(ts) = r.tx_timestamp_ticks {
                if let Some(other) = frame.tx.filter(|t| *t != ts) {
                    return Err(at(r, format!("TX stamp {ts} differs from {other} given before")));
                }
                frame.tx = Some(ts);
            }
            let Some((node, antenna)) = r.rx else { continue };
            if antenna == log.reference_antenna
                && let Some(ts) = r.rx_timestamp_ticks
                && f.rx.insert((k, node), ts).is_some()
            {
                return Err(at(r, format!("node {node} antenna {antenna} already has a stamp of this frame")));
            }
            if k == 1
                && antenna == log.reference_antenna
                && let Some(ppm) = r.clock_offset_ppm
            {
                f.clock_offset_ppm.insert(node, ppm);
            }
            let cell = f.diag.entry((k, node)).or_insert_with(|| vec![None; log.antennas[node]]);
            cell[antenna] = r.registers;
        }
        f.check(rows, &at)?;
        Ok(f)
    }

    /// A poll for every response and final; the response from another node than the
    /// initiator, the final from the initiator.
    fn check(&self, rows: &[&LogRow], at: &dyn Fn(&LogRow, String) -> LogError) -> Result<(), LogError> {
        let line_of = |k: usize| rows.iter().find(|r| index_of(r.kind) == k).copied();
        let [poll, response, fin] = self.frames;
        let Some(poll) = poll else {
            let r = line_of(1).or(line_of(2)).unwrap_or(rows[0]);
            return Err(at(r, "a response or final without a poll".into()));
        };
        if let (Some(resp), Some(r)) = (response, line_of(1))
            && resp.sender == poll.sender
        {
            return Err(at(r, format!("the response is sent by node {}, who sent the poll", resp.sender)));
        }
        if let (Some(fin), Some(r)) = (fin, line_of(2))
            && fin.sender != poll.sender
        {
            return Err(at(r, format!("the final is sent by node {}, the poll by node {}", fin.sender, poll.sender)));
        }
        if fin.is_some() && response.is_none() {
            return Err(at(line_of(2).unwrap_or(rows[0]), "a final without a response".into()));
        }
        Ok(())
    }

    /// The exchange's estimate, or `None` (counted in `report`) if a stamp is missing or the
    /// intervals are degenerate.
    fn range(
        &self,
        log: &Log,
        period: u64,
        slot: usize,
        positions: Option<&Positions>,
        options: &PairOptions,
        report: &mut TwrReport,
    ) -> Option<LogExchange> {
        let a = self.frames[0]?.sender;
        let Some(b) = self.frames[1].map(|f| f.sender) else {
            report.missing_stamp += 1;
            return None;
        };
        report.overheard_rows += self.diag.keys().filter(|(k, node)| *node != if *k == 1 { a } else { b }).count();
        let form = if self.frames[2].is_some() { TwrForm::DoubleSided } else { TwrForm::SingleSided };
        let stamps = DsTwrTimestamps {
            poll_tx: self.frames[0].and_then(|f| f.tx),
            poll_rx: self.rx.get(&(0, b)).copied(),
            response_tx: self.frames[1].and_then(|f| f.tx),
            response_rx: self.rx.get(&(1, a)).copied(),
            final_tx: self.frames[2].and_then(|f| f.tx),
            final_rx: self.rx.get(&(2, b)).copied(),
        };
        // A's carrier integrator measured B's clock against its own on the response.
        let clock_offset_ppm = self.clock_offset_ppm.get(&a).copied();
        let tof_s = match tof_of(form, &stamps, clock_offset_ppm) {
            Ok(t) => t,
            Err(Unranged::MissingStamp) => {
                report.missing_stamp += 1;
                return None;
            }
            Err(Unranged::Degenerate) => {
                report.degenerate += 1;
                return None;
            }
        };
        let receptions = self.receptions(log, (a, b), form, options);
        if receptions.iter().flatten().count() < if form == TwrForm::DoubleSided { 3 } else { 2 } {
            report.without_features += 1;
        }
        Some(LogExchange {
            period,
            slot,
            initiator: a,
            responder: b,
            form,
            stamps,
            receptions,
            clock_offset_ppm,
            raw_range_m: tof_s * SPEED_OF_LIGHT_MPS,
            true_range_m: positions.and_then(|p| p.range_m(period, a, b)).unwrap_or(f64::NAN),
        })
    }

    /// B's reception of the poll, A's of the response and (DS-TWR) B's of the final, each with
    /// its features when its receiver logged diagnostics on every antenna.
    fn receptions(
        &self,
        log: &Log,
        (a, b): (usize, usize),
        form: TwrForm,
        options: &PairOptions,
    ) -> [Option<TwrReception>; 3] {
        let reception = |k: usize, node: usize| {
            toa(&self.diag, k, node, log, options.features).map(|t| TwrReception {
                features: t.features,
                fp_power_dbm: t.fp_level_dbm,
                rx_level_dbm: t.rx_level_dbm,
            })
        };
        [reception(0, b), reception(1, a), if form == TwrForm::DoubleSided { reception(2, b) } else { None }]
    }
}

/// Why an exchange is not ranged.
enum Unranged {
    MissingStamp,
    Degenerate,
}

/// The uncorrected ToF of an exchange of `form`, s.
fn tof_of(form: TwrForm, stamps: &DsTwrTimestamps, clock_offset_ppm: Option<f64>) -> Result<f64, Unranged> {
    let ss = ss_stamps(stamps);
    let complete = [ss.poll_tx, ss.poll_rx, ss.response_tx, ss.response_rx].iter().all(Option::is_some)
        && (form == TwrForm::SingleSided || (stamps.final_tx.is_some() && stamps.final_rx.is_some()));
    if !complete {
        return Err(Unranged::MissingStamp);
    }
    let tof_s = match form {
        TwrForm::SingleSided => ss_twr_tof_s(&ss, clock_offset_ppm.unwrap_or(0.0) * 1e-6),
        TwrForm::DoubleSided => ads_twr_tof_s(stamps).filter(|_| replies_positive(stamps)),
    };
    tof_s.filter(|t| t.is_finite()).ok_or(Unranged::Degenerate)
}

/// The poll's and the response's stamps.
fn ss_stamps(t: &DsTwrTimestamps) -> SsTwrTimestamps {
    SsTwrTimestamps { poll_tx: t.poll_tx, poll_rx: t.poll_rx, response_tx: t.response_tx, response_rx: t.response_rx }
}

/// Both reply times of a DS-TWR exchange are positive (a reply of 0 ticks is no reply: the
/// estimator would still give a number).
fn replies_positive(t: &DsTwrTimestamps) -> bool {
    let reply = |later: Option<u64>, earlier: Option<u64>| {
        later.zip(earlier).is_some_and(|(l, e)| crate::dw1000::wrapping_delta(l, e) > 0)
    };
    reply(t.response_tx, t.poll_rx) && reply(t.final_tx, t.response_rx)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::parse_log;

    const HEAD: &str = "# catoa-log v2 prf_mhz=64\nperiod,frame,kind,slot,tx_node,tx_antenna,tx_timestamp_ticks,rx_node,rx_antenna,rx_timestamp_ticks,fp_index,fp_ampl1,fp_ampl2,fp_ampl3,std_noise,max_noise,cir_pwr,rxpacc,clock_offset_ppm\n";
    const REGS: &str = "47680,9000,9500,8800,60,900,400000,1000";

    /// One exchange's rows: (kind, sender, TX stamp, receiver, RX stamp, clock offset).
    fn log(rows: &[(&str, usize, u64, usize, u64, &str)]) -> Log {
        let mut text = HEAD.to_string();
        for (k, (kind, tx, tx_ts, rx, rx_ts, ppm)) in rows.iter().enumerate() {
            text.push_str(&format!("0,{k},{kind},0,{tx},0,{tx_ts},{rx},0,{rx_ts},{REGS},{ppm}\n"));
        }
        parse_log(&text, "t.csv").unwrap()
    }

    fn exchanges(l: &Log) -> Result<TwrExchanges, LogError> {
        twr_exchanges(l, None, &PairOptions::default())
    }

    /// Hand-worked DS-TWR, clocks equal: R_a = 1400, D_b = 1000, R_b = 2400, D_a = 2000 ticks
    /// give (1400·2400 − 2000·1000)/6800 = 200 ticks, and 200 ticks is 200·c/(128·499.2 MHz).
    #[test]
    fn a_double_sided_exchange_ranges_by_the_asymmetric_form() {
        let l = log(&[
            ("poll", 0, 10_000, 1, 50_200, ""),
            ("response", 1, 51_200, 0, 11_400, ""),
            ("final", 0, 13_400, 1, 53_600, ""),
        ]);
        let e = exchanges(&l).unwrap();
        assert_eq!(e.exchanges.len(), 1);
        let x = &e.exchanges[0];
        assert_eq!((x.initiator, x.responder, x.form), (0, 1, TwrForm::DoubleSided));
        let want = 200.0 * crate::dw1000::TICK_S * SPEED_OF_LIGHT_MPS;
        assert!((x.raw_range_m - want).abs() < 1e-9, "{} against {want}", x.raw_range_m);
        assert_eq!(x.receptions.iter().flatten().count(), 3);
    }

    /// SS-TWR: T̂ = ½ [R_a − D_b (1 − r)] with r from A's row of the response: R_a = 1400,
    /// D_b = 1000 and r = 200 ppm give ½ (1400 − 999.8) = 200.1 ticks.
    #[test]
    fn a_single_sided_exchange_takes_the_initiators_clock_offset() {
        let l = log(&[("poll", 0, 10_000, 1, 50_200, "7"), ("response", 1, 51_200, 0, 11_400, "200")]);
        let x = &exchanges(&l).unwrap().exchanges[0];
        assert_eq!((x.form, x.clock_offset_ppm), (TwrForm::SingleSided, Some(200.0)));
        let want = 200.1 * crate::dw1000::TICK_S * SPEED_OF_LIGHT_MPS;
        assert!((x.raw_range_m - want).abs() < 1e-9, "{} against {want}", x.raw_range_m);
    }

    #[test]
    fn contradictory_exchanges_are_refused_by_line() {
        let message = |rows: &[(&str, usize, u64, usize, u64, &str)]| exchanges(&log(rows)).unwrap_err().to_string();
        let m = message(&[("response", 1, 51_200, 0, 11_400, ""), ("final", 0, 13_400, 1, 53_600, "")]);
        assert!(m.starts_with("t.csv:3: period 0 exchange 0: a response or final without a poll"), "{m}");
        let m = message(&[("poll", 0, 10_000, 1, 50_200, ""), ("response", 0, 51_200, 1, 11_400, "")]);
        assert!(m.contains(":4: ") && m.contains("the response is sent by node 0, who sent the poll"), "{m}");
        let m = message(&[
            ("poll", 0, 10_000, 1, 50_200, ""),
            ("response", 1, 51_200, 0, 11_400, ""),
            ("final", 1, 13_400, 0, 53_600, ""),
        ]);
        assert!(m.contains(":5: ") && m.contains("the final is sent by node 1, the poll by node 0"), "{m}");
        let m = message(&[("poll", 0, 10_000, 1, 50_200, ""), ("poll", 0, 10_500, 1, 50_700, "")]);
        assert!(m.contains(":4: ") && m.contains("a second poll (frame 1)"), "{m}");
        let m = message(&[("poll", 0, 10_000, 1, 50_200, ""), ("smnr", 1, 51_200, 0, 11_400, "")]);
        assert!(
            m.starts_with("t.csv:4: period 0 slot 0: an SM-NR row in a two-way exchange (its first row is line 3)"),
            "{m}"
        );
    }

    #[test]
    fn a_lost_frame_and_a_reply_of_zero_are_counted_not_ranged() {
        // The response lost at A: no R_a.
        let mut text = HEAD.to_string();
        text.push_str(&format!("0,0,poll,0,0,0,10000,1,0,50200,{REGS},\n"));
        text.push_str("0,1,response,0,1,0,51200,0,0,,,,,,,,,,\n");
        let e = exchanges(&parse_log(&text, "t.csv").unwrap()).unwrap();
        assert_eq!((e.report.exchanges, e.report.missing_stamp, e.exchanges.len()), (1, 1, 0));
        // B replies in the tick it received the poll.
        let l = log(&[
            ("poll", 0, 10_000, 1, 50_200, ""),
            ("response", 1, 50_200, 0, 10_400, ""),
            ("final", 0, 12_400, 1, 52_600, ""),
        ]);
        let e = exchanges(&l).unwrap();
        assert_eq!((e.report.degenerate, e.exchanges.len()), (1, 0));
    }

    /// Stamps 40 bits wide: an exchange across the counter's wrap ranges as one that does not.
    #[test]
    fn stamps_across_the_wrap_range_as_unwrapped() {
        let top = 1u64 << 40;
        let l = log(&[
            ("poll", 0, top - 600, 1, 50_200, ""),
            ("response", 1, 51_200, 0, 800, ""),
            ("final", 0, 2_800, 1, 53_600, ""),
        ]);
        let x = &exchanges(&l).unwrap().exchanges[0];
        let want = 200.0 * crate::dw1000::TICK_S * SPEED_OF_LIGHT_MPS;
        assert!((x.raw_range_m - want).abs() < 1e-9, "{} against {want}", x.raw_range_m);
    }
}
