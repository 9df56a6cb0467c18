//! Any catoa-log as cross-validation data (`catoa eval --group-by COLUMN`): its SM-NR pairs
//! and two-way exchanges with their reference ranges, each in the group its rows name.

use super::cv::{CvData, CvMeasurement, CvSample};
use crate::log::{
    GroupKey, Log, LogError, PairOptions, PairReport, Positions, TwrReport, groups_of, smnr_pairs, twr_exchanges,
};
use serde::Serialize;
use std::collections::BTreeMap;

/// What a log gave a cross-validation, beside the logs' own reports.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LogCvReport {
    /// The SM-NR periods' report.
    pub pairs: PairReport,
    /// The exchanges' report.
    pub exchanges: TwrReport,
    /// SM-NR pairs used.
    pub smnr_pairs: usize,
    /// Exchanges used with every reception's features.
    pub two_sided: usize,
    /// Exchanges used with one side's features ([`CvMeasurement::OneSided`]).
    pub one_sided: usize,
    /// Ranged exchanges left out: no reception has features.
    pub without_features: usize,
    /// Measurements left out: the positions give no reference range in their period.
    pub without_reference: usize,
}

impl CvData {
    /// The measurements of `log` with reference ranges from `positions`, each in the group
    /// `by_line` (the values of `column`, [`crate::log::read_group_column`]) gives its rows:
    /// the SM-NR pairs, then the exchanges, each in (period, slot) order.
    ///
    /// Returns an error if the pairs or exchanges cannot be formed (docs/catoa-log.md), the
    /// positions lack a node of the log, or the rows of one period or exchange name two groups.
    pub fn from_log(
        log: &Log,
        positions: &Positions,
        column: &str,
        by_line: &BTreeMap<usize, String>,
        options: &PairOptions,
    ) -> Result<(CvData, LogCvReport), LogError> {
        let groups = groups_of(log, column, by_line)?;
        let pairs = smnr_pairs(log, Some(positions), options)?;
        let exchanges = twr_exchanges(log, Some(positions), options)?;
        let mut report =
            LogCvReport { pairs: pairs.report.clone(), exchanges: exchanges.report.clone(), ..Default::default() };
        let mut samples = Vec::new();
        let mut push = |measurement: CvMeasurement, key: GroupKey, report: &mut LogCvReport| {
            if !measurement.pair().true_range_m.is_finite() {
                report.without_reference += 1;
                return false;
            }
            // Every row of a period or exchange has a group: `groups_of` read them all.
            let group = groups.get(&key).cloned().unwrap_or_default();
            samples.push(CvSample { measurement, group });
            true
        };
        for p in pairs.pairs {
            report.smnr_pairs +=
                usize::from(push(CvMeasurement::Pair(p.measurement), GroupKey::Period(p.period), &mut report));
        }
        for e in exchanges.exchanges {
            let key = GroupKey::Exchange(e.period, e.slot);
            match (e.measurement().and_then(|x| x.pair_view().map(|v| (x, v))), e.one_sided_view()) {
                (Some((x, view)), _) => {
                    report.two_sided += usize::from(push(CvMeasurement::Exchange(Box::new(x), view), key, &mut report));
                }
                (None, Some(view)) => {
                    report.one_sided += usize::from(push(CvMeasurement::OneSided(view), key, &mut report))
                }
                (None, None) => report.without_features += 1,
            }
        }
        Ok((CvData { nodes: log.nodes, grouped_by: column.to_string(), samples }, report))
    }
}
