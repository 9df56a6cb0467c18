//! A log's SM-NR periods as pair measurements: per period, the timestamp table of every
//! node's reference antenna, eq. (1)–(2) for every pair, and each ToA's features over all
//! antennas of its receiver (eqs. 4–5), exactly as the simulator's central estimator forms
//! them from the same frames.

use super::{Log, LogError, LogFrameKind, LogRegisters, LogRow, Positions};
use crate::SPEED_OF_LIGHT_MPS;
use crate::baselines::PairMeasurement;
use crate::features::{AntennaRegisters, FeatureSet, fp_level_dbm, frame_features, rx_level_dbm};
use crate::ranging::{SmnrOptions, SmnrPeriod, smnr_tofs};
use std::collections::BTreeMap;

/// How a log becomes pairs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[non_exhaustive]
pub struct PairOptions {
    /// SM-NR's estimator settings.
    pub smnr: SmnrOptions,
    /// The features formed per antenna (a saved model's own, in [`super::model_pairs`]).
    pub features: FeatureSet,
}

/// One pair of one period.
#[derive(Clone, Debug, PartialEq)]
pub struct LogPair {
    /// The period.
    pub period: u64,
    /// The measurement (reference range NaN without positions).
    pub measurement: PairMeasurement,
}

/// What became of a log's SM-NR periods.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct PairReport {
    /// SM-NR periods in the log.
    pub periods: usize,
    /// Pairs estimated, with features on both ToAs.
    pub pairs: usize,
    /// Pair-periods without an estimate (a stamp of the four missing).
    pub missing_estimates: usize,
    /// Estimated pairs left out because a ToA has no features (an antenna of its receiver
    /// lost the frame, gave no diagnostics, or a register the features need is not positive).
    pub without_features: usize,
    /// Rows of frames no row gives the TX stamp of, by line (first 20) and count.
    pub frames_without_tx: usize,
    /// Their first lines.
    pub frames_without_tx_lines: Vec<usize>,
    /// Rows of other kinds (TWR), which v1 does not range.
    pub other_kinds: usize,
}

/// The pairs of every SM-NR period, in period order then pair order.
#[derive(Clone, Debug, PartialEq)]
pub struct SmnrPairs {
    /// Nodes in the log.
    pub nodes: usize,
    /// The pairs.
    pub pairs: Vec<LogPair>,
    /// What was left out and why.
    pub report: PairReport,
}

/// One (slot, receiver)'s antennas: registers as logged.
pub(super) type Receptions = BTreeMap<(usize, usize), Vec<Option<LogRegisters>>>;

/// Form every SM-NR period's pairs; with `positions`, each gets its reference range.
///
/// Returns an error if an SM-NR row's slot is outside 0..=N or its sender is not the slot's
/// (node s in slot s, node 0 in slot N), two rows of one frame give different TX stamps or
/// one antenna two stamps, or `positions` lacks a node of the log (naming the node and the
/// line it first appears on).
pub fn smnr_pairs(log: &Log, positions: Option<&Positions>, options: &PairOptions) -> Result<SmnrPairs, LogError> {
    if let Some(p) = positions {
        check_positions(log, p)?;
    }
    let mut out = SmnrPairs { nodes: log.nodes, pairs: Vec::new(), report: PairReport::default() };
    let by_period = smnr_periods(log, &mut out.report)?;
    out.report.periods = by_period.len();
    let mut table = SmnrPeriod::new(log.nodes);
    for (&period, rows) in &by_period {
        let stamps = PeriodStamps::gather(log, period, rows)?;
        stamps.count_frames_without_tx(rows, &mut out.report);
        stamps.fill(&mut table, log.nodes);
        period_pairs(log, period, &stamps, &table, positions, options, &mut out);
    }
    out.report.pairs = out.pairs.len();
    Ok(out)
}

/// Refuses `positions` that lack a node of the log, naming the line it first appears on.
pub(super) fn check_positions(log: &Log, positions: &Positions) -> Result<(), LogError> {
    let Some(node) = (0..log.nodes).find(|&node| !positions.knows(node)) else { return Ok(()) };
    let line = log.rows.iter().find(|r| r.tx_node == node || r.rx.is_some_and(|x| x.0 == node));
    Err(LogError::File {
        file: positions.source.clone(),
        message: format!(
            "node {node} (in {}{}) has no position",
            log.source,
            line.map_or(String::new(), |r| format!(", first on line {}", r.line))
        ),
    })
}

/// The SM-NR rows by period, each checked to come from its slot's sender; rows of other kinds
/// are counted in `report`.
fn smnr_periods<'a>(log: &'a Log, report: &mut PairReport) -> Result<BTreeMap<u64, Vec<&'a LogRow>>, LogError> {
    let n = log.nodes;
    let mut by_period: BTreeMap<u64, Vec<&LogRow>> = BTreeMap::new();
    for r in &log.rows {
        if r.kind != LogFrameKind::Smnr {
            report.other_kinds += 1;
            continue;
        }
        let sender = if r.slot == n { Some(0) } else { (r.slot < n).then_some(r.slot) };
        if sender != Some(r.tx_node) {
            return Err(LogError::Line {
                file: log.source.clone(),
                line: r.line,
                message: format!(
                    "SM-NR slot {} is sent by node {} here; with {n} nodes slot s is node s's and slot {n} node 0's",
                    r.slot, r.tx_node
                ),
            });
        }
        by_period.entry(r.period).or_default().push(r);
    }
    Ok(by_period)
}

/// One period's stamps, each with the line that gave it, and its receptions' registers.
struct PeriodStamps {
    /// Per slot, the TX stamp.
    tx: BTreeMap<usize, (u64, usize)>,
    /// Per (slot, receiver), the reference antenna's RX stamp.
    rx: BTreeMap<(usize, usize), (u64, usize)>,
    diag: Receptions,
}

impl PeriodStamps {
    /// Returns an error if two rows of one frame give different TX stamps, or one antenna two
    /// RX stamps.
    fn gather(log: &Log, period: u64, rows: &[&LogRow]) -> Result<Self, LogError> {
        let mut stamps = PeriodStamps { tx: BTreeMap::new(), rx: BTreeMap::new(), diag: BTreeMap::new() };
        let at = |r: &LogRow, message: String| LogError::Line { file: log.source.clone(), line: r.line, message };
        for r in rows {
            if let Some(ts) = r.tx_timestamp_ticks {
                if let Some(&(other, line)) = stamps.tx.get(&r.slot).filter(|(t, _)| *t != ts) {
                    let message =
                        format!("period {period} slot {}: TX stamp {ts} differs from {other} on line {line}", r.slot);
                    return Err(at(r, message));
                }
                stamps.tx.insert(r.slot, (ts, r.line));
            }
            let Some((node, antenna)) = r.rx else { continue };
            if antenna == log.reference_antenna
                && let Some(ts) = r.rx_timestamp_ticks
            {
                if let Some(&(_, line)) = stamps.rx.get(&(r.slot, node)) {
                    let message = format!(
                        "period {period} slot {}: node {node} antenna {antenna} already has a stamp (line {line})",
                        r.slot
                    );
                    return Err(at(r, message));
                }
                stamps.rx.insert((r.slot, node), (ts, r.line));
            }
            let cell = stamps.diag.entry((r.slot, node)).or_insert_with(|| vec![None; log.antennas[node]]);
            cell[antenna] = r.registers;
        }
        Ok(stamps)
    }

    /// Counts the rows of frames no row gives the TX stamp of (and keeps the first lines).
    fn count_frames_without_tx(&self, rows: &[&LogRow], report: &mut PairReport) {
        for r in rows.iter().filter(|r| !self.tx.contains_key(&r.slot)) {
            report.frames_without_tx += 1;
            if report.frames_without_tx_lines.len() < 20 {
                report.frames_without_tx_lines.push(r.line);
            }
        }
    }

    /// The period's timestamp table: TX stamps, and RX stamps of frames whose TX is known.
    fn fill(&self, table: &mut SmnrPeriod, n: usize) {
        table.clear();
        for (&slot, &(ts, _)) in &self.tx {
            table.set(slot, if slot == n { 0 } else { slot }, ts);
        }
        for (&(slot, node), &(ts, _)) in &self.rx {
            if self.tx.contains_key(&slot) {
                table.set(slot, node, ts);
            }
        }
    }
}

/// Eqs. (1)–(2) on one period's table, each estimate with both ToAs' features, pushed onto
/// `out`; what has no estimate or no features is counted in its report.
fn period_pairs(
    log: &Log,
    period: u64,
    stamps: &PeriodStamps,
    table: &SmnrPeriod,
    positions: Option<&Positions>,
    options: &PairOptions,
    out: &mut SmnrPairs,
) {
    let n = log.nodes;
    let tofs = smnr_tofs(table, options.smnr);
    out.report.missing_estimates += n * (n - 1) / 2 - tofs.len();
    for t in tofs {
        // ToA "a": node i's reception of j's frame (slot j); "c": node j's of slot i.
        let (Some(a), Some(c)) =
            (toa(&stamps.diag, t.j, t.i, log, options.features), toa(&stamps.diag, t.i, t.j, log, options.features))
        else {
            out.report.without_features += 1;
            continue;
        };
        let true_range_m = positions.and_then(|p| p.range_m(period, t.i, t.j)).unwrap_or(f64::NAN);
        out.pairs.push(LogPair {
            period,
            measurement: PairMeasurement {
                i: t.i,
                j: t.j,
                raw_range_m: t.tof_s * SPEED_OF_LIGHT_MPS,
                features_a: a.features,
                features_c: c.features,
                fp_power_a_dbm: a.fp_level_dbm,
                fp_power_c_dbm: c.fp_level_dbm,
                rx_level_a_dbm: a.rx_level_dbm,
                rx_level_c_dbm: c.rx_level_dbm,
                true_range_m,
            },
        });
    }
}

pub(super) struct Toa {
    pub(super) features: Vec<f64>,
    pub(super) fp_level_dbm: f64,
    pub(super) rx_level_dbm: f64,
}

/// Node `rx`'s reception of slot `slot`: features under `set` over all its antennas, and its
/// reference antenna's levels.
pub(super) fn toa(diag: &Receptions, slot: usize, rx: usize, log: &Log, set: FeatureSet) -> Option<Toa> {
    let per_antenna = diag.get(&(slot, rx))?;
    let regs: Option<Vec<AntennaRegisters>> = per_antenna.iter().map(|r| r.map(|r| r.antenna_registers())).collect();
    let regs = regs?;
    let mut features = vec![0.0; set.per_antenna() * regs.len()];
    frame_features(&regs, log.prf, set, &mut features).ok()?;
    let reference = per_antenna.get(log.reference_antenna).copied().flatten()?;
    Some(Toa {
        features,
        fp_level_dbm: fp_level_dbm(
            [reference.fp_ampl1, reference.fp_ampl2, reference.fp_ampl3],
            reference.rxpacc,
            log.prf,
        ),
        rx_level_dbm: rx_level_dbm(reference.cir_pwr, reference.rxpacc, log.prf),
    })
}
