//! A cold start's `catoa-online` method: the new nodes' o refined through the test periods
//! (`calib::cold_start::OnlineColdStart`), each test period calibrated with the o of every
//! period before it (prequential: no period is scored with an o that has seen it), and the
//! o error against the periods used.
//!
//! The o error needs a reference: the o that the positions, had they been known, give on the
//! same ζ, every period of the topology pooled per pair, by least squares of
//! c·(o_i + o_j)/2 = mean(ζ-corrected range − true range). It is the best any cold start can
//! reach on that data (a link's own bias stays in it, as in every estimate).

use calib::SPEED_OF_LIGHT_MPS;
use calib::baselines::catoa::calibrated_range;
use calib::baselines::{Corrected, PairMeasurement, Skip};
use calib::cold_start::{ColdMeasurement, ColdStartConfig, ColdStartError, OnlineColdStart};
use calib::model::TrainedModel;
use std::collections::BTreeMap;

pub use crate::simulate::summary::OnlineCurve;

/// o per test period, refined online.
pub struct PerPeriod<'m> {
    model: &'m TrainedModel,
    /// The o every test period is calibrated with, s, and their standard errors.
    offsets_s: BTreeMap<u64, (Vec<f64>, Option<Vec<f64>>)>,
}

impl PerPeriod<'_> {
    /// Period `period`'s measurement `m`, calibrated with that period's o.
    ///
    /// Returns an error (a [`Skip`]) if the period has no o or ζ cannot be evaluated.
    pub fn correct(&self, period: u64, m: &PairMeasurement) -> Result<Corrected, Skip> {
        // Every test period has its o (`refine` records one per period it is given); a period
        // outside them has no o for its nodes.
        let (offsets, std) = self.offsets_s.get(&period).ok_or(Skip::UnknownNode(m.i))?;
        calibrated_range(self.model, offsets, std.as_deref(), m)
    }
}

/// One topology's online refinement: o per test period, and its error at the checkpoints.
pub struct Refinement<'m> {
    /// What calibrates each test period.
    pub per_period: PerPeriod<'m>,
    /// (periods used, RMS over nodes of o − reference o in s (NaN where the reference is not
    /// determined), mean standard error in s).
    pub checkpoints: Vec<(u64, f64, f64)>,
}

/// The periods after which the o error is recorded: the training count and its multiples
/// 2, 5, 10, 25, then every 100 periods, and the last period, up to `total`.
fn checkpoints(training: u64, total: u64) -> Vec<u64> {
    let mut c: Vec<u64> = [1, 2, 5, 10, 25].iter().map(|k| k * training.max(1)).collect();
    c.extend((1..).map(|k| k * 100).take_while(|p| *p < total));
    c.push(total);
    c.retain(|p| *p <= total);
    c.sort_unstable();
    c.dedup();
    c
}

/// Refine o through the test periods of one topology with the estimator `cfg`: start from the
/// `train` periods, then calibrate each test period with the o so far before adding it. The
/// measurements' true ranges give the reference o.
///
/// Returns an error if the online fit cannot be made (a node unheard, too few pairs).
pub fn refine<'m>(
    model: &'m TrainedModel,
    nodes: usize,
    cfg: &ColdStartConfig,
    train: &[(u64, PairMeasurement)],
    test: &[(u64, PairMeasurement)],
) -> Result<Refinement<'m>, ColdStartError> {
    let by_period = |items: &[(u64, PairMeasurement)]| {
        let mut out: BTreeMap<u64, Vec<ColdMeasurement>> = BTreeMap::new();
        for (p, m) in items {
            out.entry(*p).or_default().push(ColdMeasurement::from(m));
        }
        out
    };
    let reference = reference_offsets_s(model, nodes, train.iter().chain(test))?;
    let mut online = OnlineColdStart::new(model, nodes, cfg.clone())?;
    for period in by_period(train).values() {
        online.update(period)?;
    }
    let test_periods = by_period(test);
    let total = (online.periods() + test_periods.len()) as u64;
    let marks = checkpoints(online.periods() as u64, total);
    let mut fit = online.estimate()?;
    let mut checkpoints = Vec::with_capacity(marks.len());
    let mut record = |used: u64, fit: &calib::cold_start::ColdStartResult| {
        if marks.contains(&used) {
            let n = nodes as f64;
            let err = reference.as_ref().map_or(f64::NAN, |r| {
                (fit.offsets_s.iter().zip(r).map(|(o, r)| (o - r).powi(2)).sum::<f64>() / n).sqrt()
            });
            let std = fit.offsets_std_s.as_ref().map_or(f64::NAN, |s| s.iter().sum::<f64>() / n);
            checkpoints.push((used, err, std));
        }
    };
    record(online.periods() as u64, &fit);
    let mut offsets_s = BTreeMap::new();
    for (p, period) in &test_periods {
        offsets_s.insert(*p, (fit.offsets_s.clone(), fit.offsets_std_s.clone()));
        online.update(period)?;
        fit = online.estimate()?;
        record(online.periods() as u64, &fit);
    }
    Ok(Refinement { per_period: PerPeriod { model, offsets_s }, checkpoints })
}

/// The reference o (module docs), s; `None` where the pairs do not determine it (a node in
/// no pair, or a bipartite graph of pairs).
///
/// Returns an error if ζ cannot be evaluated on a measurement's features.
fn reference_offsets_s<'a>(
    model: &TrainedModel,
    nodes: usize,
    items: impl Iterator<Item = &'a (u64, PairMeasurement)>,
) -> Result<Option<Vec<f64>>, ColdStartError> {
    let c = SPEED_OF_LIGHT_MPS;
    let no_offsets = vec![0.0; nodes];
    // Per pair: Σ (ζ-corrected range with o = 0, less the true range), count.
    let mut pairs: BTreeMap<(usize, usize), (f64, usize)> = BTreeMap::new();
    for (index, (_, m)) in items.enumerate() {
        let corrected = calibrated_range(model, &no_offsets, None, m).map_err(|skip| match skip {
            Skip::Model(e) => ColdStartError::Gp(e),
            other => ColdStartError::Measurement { index, message: other.to_string() },
        })?;
        let e = pairs.entry((m.i.min(m.j), m.i.max(m.j))).or_default();
        e.0 += corrected.range_m - m.true_range_m;
        e.1 += 1;
    }
    // Least squares of c·½(o_i + o_j) = r̄_ij: the normal equations AᵀA o = Aᵀ r̄ / c.
    let mut ata = nalgebra::DMatrix::<f64>::zeros(nodes, nodes);
    let mut atb = nalgebra::DVector::<f64>::zeros(nodes);
    for (&(i, j), &(sum, n)) in &pairs {
        let r_s = sum / n as f64 / c;
        for (a, b) in [(i, i), (i, j), (j, i), (j, j)] {
            ata[(a, b)] += 0.25;
        }
        atb[i] += 0.5 * r_s;
        atb[j] += 0.5 * r_s;
    }
    Ok(ata.cholesky().map(|ch| ch.solve(&atb).iter().copied().collect()))
}
