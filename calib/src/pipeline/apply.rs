//! Applying a model and the nodes' offsets to a log: every pair's calibrated range with its
//! σ (the correction of [`crate::baselines::catoa`]), and with `localize` every period's
//! positions.

use super::localize::{PeriodFixes, PeriodRanges, localize_periods};
use super::{OffsetsFile, PipelineError};
use crate::baselines::catoa::calibrated_range;
use crate::localization::RangeObservation;
use crate::log::{Log, PairOptions, PairReport, Positions, model_pairs};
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
    /// Every calibrated range, in period then pair order.
    pub ranges: Vec<AppliedRange>,
    /// Pairs the model could not correct, by reason.
    pub skipped: BTreeMap<&'static str, usize>,
    /// The dimension of the positions (the offsets file's, 2 without one).
    pub dim: usize,
    /// With `localize`: every period's positions, and the periods without.
    pub localized: Option<PeriodFixes>,
    /// With positions: the raw and the calibrated errors' statistics over the ranges.
    pub errors: Option<(ErrorStats, ErrorStats)>,
    /// What became of the log's pairs.
    pub pairs: PairReport,
}

/// ranges.csv's header, without the reference range.
pub const RANGES_HEADER: &str = "period,i,j,raw_range_m,calibrated_range_m,calibrated_sigma_m";
/// The positions file's header.
pub const LOCALIZED_HEADER: &str = "period,node,x_m,y_m,z_m";

/// Calibrate every pair of `log` with the model and `offsets` (a cold start's, whose standard
/// errors enter every σ; `None` takes the model's own warm-start nodes', taken as known).
/// With `positions`, every range gets its reference and the errors are reported.
///
/// Returns an error if the log is not the model's data or gives no pair, the positions lack a
/// node of the log, or there are fewer offsets than nodes in the log.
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
    let pairs = model_pairs(model, log, positions, &PairOptions::default())?;
    let mut out = Applied { dim, pairs: pairs.report.clone(), ..Applied::default() };
    let mut by_period = PeriodRanges::new();
    for p in &pairs.pairs {
        let m = &p.measurement;
        match calibrated_range(model, offsets_s, offsets_std_s, m) {
            Ok(c) => {
                let true_range_m = positions.map(|_| m.true_range_m);
                let sigma = c.variance_m2.map_or(f64::NAN, f64::sqrt);
                out.ranges.push(AppliedRange {
                    period: p.period,
                    i: m.i,
                    j: m.j,
                    raw_range_m: m.raw_range_m,
                    calibrated_range_m: c.range_m,
                    calibrated_sigma_m: sigma,
                    true_range_m,
                });
                let obs = RangeObservation { i: m.i, j: m.j, range_m: c.range_m, variance_m2: c.variance_m2 };
                by_period.entry(p.period).or_default().push(obs);
            }
            Err(skip) => *out.skipped.entry(skip.reason()).or_default() += 1,
        }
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
