//! Online refinement: o keeps improving during operation, beyond the training periods of a
//! cold start.
//!
//! The pooled fit of [`cold_start`](super::cold_start) needs, per pair, only the count and
//! the sums of its measurements' ζ-corrected ranges, raw ranges, noise and bias variances and
//! level gaps. [`OnlineColdStart`] keeps those sums (memory in the pairs, not the periods),
//! adds each period's measurements as they come, and re-solves the fit from its previous
//! solution. After any period its estimate is the batch cold start of every period so far:
//! the same pair table, and the same minimum reached from a nearer start.
//!
//! ```
//! # use calib::cold_start::{ColdStartConfig, OnlineColdStart};
//! # fn periods() -> Vec<Vec<calib::cold_start::ColdMeasurement>> { Vec::new() }
//! # fn demo(model: &calib::model::TrainedModel) -> Result<(), calib::cold_start::ColdStartError> {
//! let mut online = OnlineColdStart::new(model, 8, ColdStartConfig::default())?;
//! for period in periods() {
//!     online.update(&period)?;
//!     if online.periods() >= 20 {
//!         let fit = online.estimate()?; // o and its standard errors so far
//!         println!("o of node 0: {:.3} ns", fit.offsets_s[0] * 1e9);
//!     }
//! }
//! # Ok(()) }
//! ```

use super::fit::{self, PairSums, PairTable, Prior};
use super::{ColdMeasurement, ColdStartConfig, ColdStartError, ColdStartResult};
use crate::model::TrainedModel;
use std::collections::BTreeMap;

/// A cold start that refines o with every period it is given (see the module docs).
pub struct OnlineColdStart<'m> {
    model: &'m TrainedModel,
    nodes: usize,
    cfg: ColdStartConfig,
    prior: Option<Prior>,
    /// Per pair (i < j), in pair order: what the pooled fit needs.
    sums: BTreeMap<(usize, usize), PairSums>,
    /// The last solution (positions node-major, then c·o) and its dimension.
    last: Option<(Vec<f64>, usize)>,
    periods: usize,
    measurements: usize,
}

impl<'m> OnlineColdStart<'m> {
    /// An estimator of `nodes` new nodes' o with ζ from `model`.
    ///
    /// Returns an error if `nodes` is outside 4..=256.
    pub fn new(model: &'m TrainedModel, nodes: usize, cfg: ColdStartConfig) -> Result<Self, ColdStartError> {
        if !(4..=256).contains(&nodes) {
            return Err(ColdStartError::Nodes(nodes));
        }
        let prior = cfg.offset_prior_scale.and_then(|k| Prior::from_population(&model.node_offsets_s, k));
        Ok(OnlineColdStart { model, nodes, cfg, prior, sums: BTreeMap::new(), last: None, periods: 0, measurements: 0 })
    }

    /// Add one period's measurements (any number of pairs, each pair at most once or more).
    ///
    /// Returns an error, adding nothing, if a measurement names a node outside `0..nodes`,
    /// has a non-finite ToF or level gap, or ζ cannot be evaluated on its features.
    pub fn update(&mut self, period: &[ColdMeasurement]) -> Result<(), ColdStartError> {
        let per = fit::prepare(self.model, self.nodes, period)?;
        for (k, d) in period.iter().enumerate() {
            self.sums.entry((d.i.min(d.j), d.i.max(d.j))).or_default().add(&per, period, k);
        }
        self.periods += 1;
        self.measurements += period.len();
        Ok(())
    }

    /// Periods given so far.
    pub fn periods(&self) -> usize {
        self.periods
    }

    /// Measurements given so far.
    pub fn measurements(&self) -> usize {
        self.measurements
    }

    /// The estimate from every period so far: o with its standard errors, positions, the
    /// per-pair fit. Per-measurement residuals are not kept (`residuals` and `residuals_m`
    /// are empty). The first estimate starts from the classical-MDS positions as the batch
    /// fit does, in its dimension (with [`Dimension::Auto`](super::Dimension::Auto): the better of 2-D and 3-D); the
    /// later ones from the previous solution, in the same dimension.
    ///
    /// Returns an error if a node has no measurement yet, or the pairs measured cannot fix
    /// the positions and offsets.
    pub fn estimate(&mut self) -> Result<ColdStartResult, ColdStartError> {
        let sums: Vec<((usize, usize), PairSums)> = self.sums.iter().map(|(k, s)| (*k, s.clone())).collect();
        let table = PairTable::from_sums(&sums, &self.cfg);
        let best = match &self.last {
            Some((x, dim)) => {
                super::determined(&table, self.nodes, *dim)?;
                fit::fit(&table, self.prior, &fit::Sites::single(self.nodes), *dim, &self.cfg, Some(x))
            }
            None => {
                super::determined(&table, self.nodes, super::first_dimension(self.cfg.dim))?;
                super::fit_configured(&table, self.prior, self.nodes, &self.cfg)
            }
        };
        self.last = Some((best.x.clone(), best.dim));
        Ok(best.into_result(None, &table, &fit::Sites::single(self.nodes)))
    }
}
