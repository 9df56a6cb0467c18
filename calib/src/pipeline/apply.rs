//! Applying a model and the nodes' offsets to a log: every SM-NR pair's and every two-way
//! exchange's calibrated range with its σ (the corrections of [`crate::baselines::catoa`]:
//! ζ is per reception, so one model serves every protocol), and with `localize` every
//! period's positions.

use super::localize::{PeriodFixes, PeriodRanges, localize_periods};
use super::{OffsetsFile, PipelineError};
use crate::baselines::catoa::{calibrated_range, calibrated_ss_twr_range, calibrated_twr_range};
use crate::baselines::{Corrected, Skip};
use crate::localization::RangeObservation;
use crate::log::{Log, PairOptions, PairReport, Positions, TwrExchange, TwrReport, model_exchanges, model_pairs};
use crate::metrics::{ErrorStats, error_stats};
use crate::model::TrainedModel;
use std::collections::BTreeMap;

/// How [`apply`] runs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[non_exhaustive]
pub struct ApplyOptions {
    /// Also localize every period.
    pub localize: bool,
}

impl ApplyOptions {
    /// Options that localize every period when `localize`.
    pub fn localizing(localize: bool) -> Self {
        ApplyOptions { localize }
    }
}

/// One calibrated range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AppliedRange {
    /// The period.
    pub period: u64,
    /// One node.
    pub i: usize,
    /// The other.
    pub j: usize,
    /// The uncalibrated range, m.
    pub raw_range_m: f64,
    /// The calibrated range, m.
    pub calibrated_range_m: f64,
    /// Its standard deviation (ζ's and the offsets'), m.
    pub calibrated_sigma_m: f64,
    /// The reference range from the positions, m, when given.
    pub true_range_m: Option<f64>,
}

/// What [`apply`] gives.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Applied {
    /// Every calibrated range: the SM-NR pairs in period then pair order, then the
    /// exchanges in period then exchange order.
    pub ranges: Vec<AppliedRange>,
    /// Pairs the model could not correct, by reason.
    pub skipped: BTreeMap<&'static str, usize>,
    /// The dimension of the positions (the offsets file's, 2 without one).
    pub dim: usize,
    /// With `localize`: every period's positions, and the periods without.
    pub localized: Option<PeriodFixes>,
    /// With positions: the raw and the calibrated errors' statistics over the ranges.
    pub errors: Option<(ErrorStats, ErrorStats)>,
    /// What became of the log's SM-NR pairs (empty when it has none).
    pub pairs: PairReport,
    /// What became of its two-way exchanges, when it has any.
    pub exchanges: Option<TwrReport>,
}

/// ranges.csv's header, without the reference range.
pub const RANGES_HEADER: &str = "period,i,j,raw_range_m,calibrated_range_m,calibrated_sigma_m";
/// The positions file's header.
pub const LOCALIZED_HEADER: &str = "period,node,x_m,y_m,z_m";

/// Calibrate every pair and exchange of `log` with the model and `offsets` (a cold start's,
/// whose standard errors enter every σ; `None` takes the model's own warm-start nodes', taken
/// as known). With `positions`, every range gets its reference and the errors are reported.
///
/// Returns an error if the log is not the model's data or gives no pair or exchange, the
/// positions lack a node of the log, or there are fewer offsets than nodes in the log.
pub fn apply(
    model: &TrainedModel,
    offsets: Option<&OffsetsFile>,
    log: &Log,
    positions: Option<&Positions>,
    options: &ApplyOptions,
) -> Result<Applied, PipelineError> {
    let (offsets_s, offsets_std_s, dim) = match offsets {
        Some(o) => (&o.offsets_s, o.offsets_std_s.as_deref(), if o.dim == 3 { 3 } else { 2 }),
        None => (&model.node_offsets_s, None, 2),
    };
    if offsets_s.len() < log.nodes {
        let from_model = offsets.is_none();
        return Err(PipelineError::TooFewOffsets {
            offsets: offsets_s.len(),
            log: log.source.clone(),
            nodes: log.nodes,
            from_model,
        });
    }
    let mut out = Applied { dim, ..Applied::default() };
    let mut by_period = PeriodRanges::new();
    let correct = Correct { model, offsets_s, offsets_std_s, positions: positions.is_some() };
    if log.has_smnr() {
        let pairs = model_pairs(model, log, positions, &PairOptions::default())?;
        for p in &pairs.pairs {
            let m = &p.measurement;
            let c = calibrated_range(model, offsets_s, offsets_std_s, m);
            correct.push(&mut out, &mut by_period, (p.period, m.i, m.j), (m.raw_range_m, m.true_range_m), c);
        }
        out.pairs = pairs.report;
    }
    if log.has_two_way() {
        let found = model_exchanges(model, log, positions)?;
        for e in &found.exchanges {
            let (i, j) = (e.initiator.min(e.responder), e.initiator.max(e.responder));
            let c = correct.exchange(e.measurement());
            correct.push(&mut out, &mut by_period, (e.period, i, j), (e.raw_range_m, e.true_range_m), c);
        }
        out.exchanges = Some(found.report);
    }
    if positions.is_some() {
        let raw: Vec<f64> = out.ranges.iter().map(|r| r.raw_range_m - r.true_range_m.unwrap_or(f64::NAN)).collect();
        let cal: Vec<f64> =
            out.ranges.iter().map(|r| r.calibrated_range_m - r.true_range_m.unwrap_or(f64::NAN)).collect();
        out.errors = Some((error_stats(&raw), error_stats(&cal)));
    }
    if options.localize {
        out.localized = Some(localize_periods(log.nodes, dim, &by_period));
    }
    Ok(out)
}

/// The correction's inputs, shared by every range.
struct Correct<'a> {
    model: &'a TrainedModel,
    offsets_s: &'a [f64],
    offsets_std_s: Option<&'a [f64]>,
    /// Whether the ranges have references.
    positions: bool,
}

impl Correct<'_> {
    /// An exchange's calibrated range (SS-TWR or DS-TWR), or why there is none.
    fn exchange(&self, m: Option<TwrExchange>) -> Result<Corrected, Skip> {
        let (model, o, s) = (self.model, self.offsets_s, self.offsets_std_s);
        match m {
            None => Err(Skip::NoFeatures),
            Some(TwrExchange::Single(m)) => calibrated_ss_twr_range(model, o, s, &m),
            Some(TwrExchange::Double(m)) => calibrated_twr_range(model, o, s, &m),
        }
    }

    /// Records one range `(period, i, j)` with its `(raw, true)` ranges and its correction
    /// (or the reason it has none).
    fn push(
        &self,
        out: &mut Applied,
        by_period: &mut PeriodRanges,
        (period, i, j): (u64, usize, usize),
        (raw_range_m, true_range_m): (f64, f64),
        corrected: Result<Corrected, Skip>,
    ) {
        match corrected {
            Ok(c) => {
                out.ranges.push(AppliedRange {
                    period,
                    i,
                    j,
                    raw_range_m,
                    calibrated_range_m: c.range_m,
                    calibrated_sigma_m: c.variance_m2.map_or(f64::NAN, f64::sqrt),
                    true_range_m: self.positions.then_some(true_range_m),
                });
                let obs = RangeObservation { i, j, range_m: c.range_m, variance_m2: c.variance_m2 };
                by_period.entry(period).or_default().push(obs);
            }
            Err(skip) => *out.skipped.entry(skip.reason()).or_default() += 1,
        }
    }
}

impl Applied {
    /// ranges.csv: per period and pair the raw range, the calibrated one and its σ, and the
    /// reference range when positions were given (floats in their shortest exact form).
    pub fn ranges_csv(&self) -> String {
        let with_truth = self.errors.is_some();
        let mut csv = format!("{RANGES_HEADER}{}\n", if with_truth { ",true_range_m" } else { "" });
        for r in &self.ranges {
            csv.push_str(&format!(
                "{},{},{},{},{},{}",
                r.period, r.i, r.j, r.raw_range_m, r.calibrated_range_m, r.calibrated_sigma_m
            ));
            if let Some(t) = r.true_range_m {
                csv.push_str(&format!(",{t}"));
            }
            csv.push('\n');
        }
        csv
    }

    /// The positions file of `localize`: per period and node x, y and z (0 in 2-D), m;
    /// `None` without `localize`.
    pub fn positions_csv(&self) -> Option<String> {
        let fixes = self.localized.as_ref()?;
        let mut text = format!("{LOCALIZED_HEADER}\n");
        for (period, l) in &fixes.fixes {
            for (k, p) in l.positions_m.iter().enumerate() {
                let z = if self.dim == 3 { p[2] } else { 0.0 };
                text.push_str(&format!("{period},{k},{},{},{z}\n", p[0], p[1]));
            }
        }
        Some(text)
    }
}
