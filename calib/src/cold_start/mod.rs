//! Cold start (eq. 9): new nodes, ζ inherited from a trained model, positions unknown but
//! fixed. Find positions p and offsets o that minimise
//! Σ_{pairs} ρ([‖p_i − p_j‖ + c·(o_i + o_j)/2 − t̄_ij] / σ_ij), where t̄_ij is the pair's
//! ζ-corrected range c·(T̂_ij − (μ_b(P_a) + μ_b(P_c))/2) averaged over its periods.
//!
//! Eq. (9) as printed is the least-squares case (ρ(u) = u²) over every measurement. Real
//! links break its assumptions in two ways, and the default handles both
//! (`docs/cold-start.md` derives each step):
//! - a link's own bias does not average over periods (its multipath is static), so the
//!   periods of a pair are pooled into one residual whose variance is
//!   σ²_ij = σ̄²_noise/n + σ̄²_b + σ²_link: ζ's noise averages, ζ's bias uncertainty and the
//!   link's own bias do not;
//! - NLOS links are late by decimetres to metres. They are screened by the DW1000's
//!   RX-minus-first-path level gap where the data has it (a wide gap means the direct path
//!   is weak), and what escapes the screen is down-weighted by a robust loss (Cauchy by
//!   default) in iteratively reweighted least squares.
//!
//! Positions are fitted in 2-D, 3-D, or (`Dimension::Auto`) in both with the lower BIC.
//! Internally everything is in metres (times × c); Levenberg–Marquardt from a classical-MDS
//! start with o = 0.

mod antennas;
mod covariance;
mod differences;
mod fit;
mod layouts;
mod mds;
mod online;
mod review;

pub use antennas::{AntennaColdStart, AntennaLayout, cold_start_antennas};
pub use differences::{AntennaDifference, AntennaStamp, reception_differences, stamp_difference_ticks};
pub use layouts::{LayoutMeasurements, LayoutsColdStart, cold_start_layouts};
pub use mds::classical_mds;
pub use online::OnlineColdStart;
pub use review::{Concern, ReviewConfig, review, review_layouts};

use crate::gp::GpError;
use crate::model::TrainedModel;
use serde::{Deserialize, Serialize};

pub use crate::SPEED_OF_LIGHT_MPS;

/// One raw ToF estimate between two new nodes with the features of its two ToAs.
#[derive(Clone, Debug, PartialEq)]
pub struct ColdMeasurement {
    /// The two nodes.
    pub i: usize,
    /// The other node.
    pub j: usize,
    /// The uncalibrated ToF estimate T̂_ij, s.
    pub tof_s: f64,
    /// Features of the ToA node i received (from j).
    pub features_a: Vec<f64>,
    /// Features of the ToA node j received (from i).
    pub features_c: Vec<f64>,
    /// Received level minus first-path level of the two ToAs, averaged, dB (the DW1000's NLOS
    /// indicator); `None` when the log has no levels.
    pub level_gap_db: Option<f64>,
    /// DS-TWR: node j's second reception (the final; `features_c` is the poll), with its share
    /// λ of j's half of the correction (docs/physics.md, "A two-way range's error"); `None`
    /// for SM-NR pairs and SS-TWR exchanges.
    pub second_c: Option<(Vec<f64>, f64)>,
}

impl From<&crate::baselines::PairMeasurement> for ColdMeasurement {
    fn from(m: &crate::baselines::PairMeasurement) -> Self {
        let gap = 0.5 * ((m.rx_level_a_dbm - m.fp_power_a_dbm) + (m.rx_level_c_dbm - m.fp_power_c_dbm));
        ColdMeasurement {
            i: m.i,
            j: m.j,
            tof_s: m.raw_range_m / SPEED_OF_LIGHT_MPS,
            features_a: m.features_a.clone(),
            features_c: m.features_c.clone(),
            level_gap_db: gap.is_finite().then_some(gap),
            second_c: None,
        }
    }
}

impl ColdMeasurement {
    /// A DS-TWR exchange: i the initiator A, j the responder B; ToA "a" A's reception of the
    /// response, "c" B's of the poll, and B's of the final second, sharing B's half of the
    /// correction by the stamps' weights (λ = w_final / (w_poll + w_final)).
    ///
    /// Returns `None` if the stamps give no ToF.
    pub fn from_ds_twr(m: &crate::baselines::twr::TwrMeasurement) -> Option<Self> {
        let t = crate::ranging::ads_twr_corrected_tof_s(&m.stamps, &Default::default())?;
        let [w_poll, _, w_final] = t.weights;
        let share = w_final / (w_poll + w_final);
        let gap = |r: &crate::baselines::twr::TwrReception| r.rx_level_dbm - r.fp_power_dbm;
        let gap_c = (1.0 - share) * gap(&m.poll) + share * gap(&m.final_);
        let gap = 0.5 * (gap(&m.response) + gap_c);
        Some(ColdMeasurement {
            i: m.initiator,
            j: m.responder,
            tof_s: t.tof_s,
            features_a: m.response.features.clone(),
            features_c: m.poll.features.clone(),
            level_gap_db: gap.is_finite().then_some(gap),
            second_c: Some((m.final_.features.clone(), share)),
        })
    }

    /// An SS-TWR exchange: i the initiator A, j the responder B; ToA "a" A's reception of the
    /// response, "c" B's of the poll (weights ½ and ½(1 − r): r of a few ppm leaves them ½).
    ///
    /// Returns `None` if the stamps give no ToF.
    pub fn from_ss_twr(m: &crate::baselines::twr::SsTwrMeasurement) -> Option<Self> {
        let tof_s = crate::ranging::ss_twr_tof_s(&m.stamps, m.clock_offset_ratio)?;
        let gap =
            0.5 * ((m.response.rx_level_dbm - m.response.fp_power_dbm) + (m.poll.rx_level_dbm - m.poll.fp_power_dbm));
        Some(ColdMeasurement {
            i: m.initiator,
            j: m.responder,
            tof_s,
            features_a: m.response.features.clone(),
            features_c: m.poll.features.clone(),
            level_gap_db: gap.is_finite().then_some(gap),
            second_c: None,
        })
    }
}

/// How the residuals are weighted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Loss {
    /// Least squares: eq. (9) as printed.
    Squared,
    /// Huber: quadratic within `loss_scale` standard deviations, linear beyond.
    Huber,
    /// Cauchy (Lorentzian): redescending, an outlier's weight falls as 1/u².
    Cauchy,
}

/// Which positions the fit estimates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Dimension {
    /// Positions in a plane.
    Two,
    /// Positions in space.
    Three,
    /// Both, where 3-D is determined, keeping the one with the lower BIC.
    Auto,
}

impl Dimension {
    /// 2 or 3 for a fixed dimension.
    pub fn fixed(d: usize) -> Option<Dimension> {
        match d {
            2 => Some(Dimension::Two),
            3 => Some(Dimension::Three),
            _ => None,
        }
    }
}

/// Settings of the cold start. The default is the robust fit; [`ColdStartConfig::eq9`] is
/// eq. (9)'s least squares without the link term, the NLOS screen or the prior (pooled per
/// pair with ζ's bias variance not averaging: `docs/cold-start.md`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct ColdStartConfig {
    /// Positions in 2-D, 3-D or whichever fits better.
    pub dim: Dimension,
    /// Levenberg–Marquardt iterations per solve.
    pub max_iterations: usize,
    /// Stop when the cost improves by less than this fraction.
    pub tolerance: f64,
    /// Lower bound on a pair's σ, m: keeps a confident model from giving one pair all the
    /// weight.
    pub sigma_floor_m: f64,
    /// Standard deviation of a link's own bias, the part that ζ cannot predict and periods do
    /// not average, m. It is in o's standard errors, the review's σ of each link and, with
    /// `link_in_weights`, the fit's weights.
    pub link_sigma_m: f64,
    /// Weigh each pair by ζ's σ and the link term together (`false`: by ζ's σ alone, the
    /// link term in the standard errors and the robust loss's scale only, which the defaults
    /// study's round 2 found worse than raw in the hall's networks: `docs/cold-start.md`,
    /// "Defaults by evidence").
    pub link_in_weights: bool,
    /// Estimate the link term from the fit's own residuals, `link_sigma_m` its start: the σ
    /// at which the weighted residuals match their degrees of freedom, re-estimated at each
    /// reweighting (`docs/cold-start.md`, "The link term from the data"). The result reports
    /// it (`ColdStartResult::link_sigma_m`). Not the default: the defaults study's round 3
    /// found it more accurate, but its standard errors cover too little on the paper's cold
    /// start (`false` keeps `link_sigma_m` fixed).
    pub estimate_link_sigma: bool,
    /// The loss on the normalised pair residuals.
    pub loss: Loss,
    /// The loss's scale, in units of the normalised residual (Huber's 1.345 and Cauchy's 2.385
    /// give 95 % efficiency on Gaussian residuals).
    pub loss_scale: f64,
    /// Iterations of reweighting (robust losses only).
    pub robust_iterations: usize,
    /// Pairs whose mean RX-minus-first-path level gap exceeds this are taken as NLOS and left
    /// out of the fit, dB (`None`: no screen). 6 dB is the DW1000's LOS/NLOS boundary
    /// (`docs/cold-start.md`).
    pub nlos_gap_db: Option<f64>,
    /// A prior on every o from the warm-start nodes' offsets: N(their mean, (this × their
    /// spread)²), which makes the estimate MAP and keeps an ill-determined node's o near the
    /// population instead of trading it against its position (`None`: maximum likelihood).
    /// Needs a model trained on at least three nodes; otherwise no prior is used. A scale of
    /// 0 is no prior either (what a TOML file, which has no null, writes for `None`).
    pub offset_prior_scale: Option<f64>,
}

impl Default for ColdStartConfig {
    fn default() -> Self {
        ColdStartConfig {
            dim: Dimension::Two,
            max_iterations: 200,
            tolerance: 1e-12,
            sigma_floor_m: 0.01,
            link_sigma_m: 0.03,
            link_in_weights: true,
            estimate_link_sigma: false,
            loss: Loss::Cauchy,
            loss_scale: 2.385,
            robust_iterations: 20,
            nlos_gap_db: Some(6.0),
            offset_prior_scale: Some(1.0),
        }
    }
}

/// A cold-start setting out of its bounds: the field (as a scenario's
/// `experiment.cold_start` names it) and what it must be.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{field} {message}")]
pub struct ConfigError {
    /// The setting.
    pub field: &'static str,
    /// What it must be, with the value.
    pub message: String,
}

impl ColdStartConfig {
    /// Check every setting's bounds.
    ///
    /// Returns an error naming the first setting out of bounds: `max_iterations` outside
    /// 1..=100 000, `tolerance` outside (0, 1), a `sigma_floor_m` or `loss_scale` that is not
    /// a finite number above 0, a negative or non-finite `link_sigma_m`, `robust_iterations`
    /// above 1000, a non-finite `nlos_gap_db`, or a negative or non-finite
    /// `offset_prior_scale`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |field: &'static str, message: String| Err(ConfigError { field, message });
        let positive = |x: f64| x > 0.0 && x.is_finite();
        let at_least_zero = |x: f64| x >= 0.0 && x.is_finite();
        if !(1..=100_000).contains(&self.max_iterations) {
            return bad("max_iterations", format!("must be 1 to 100000, got {}", self.max_iterations));
        }
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return bad("tolerance", format!("must be in (0, 1), got {}", self.tolerance));
        }
        if !positive(self.sigma_floor_m) {
            return bad("sigma_floor_m", format!("must be positive and finite (m), got {}", self.sigma_floor_m));
        }
        if !at_least_zero(self.link_sigma_m) {
            return bad("link_sigma_m", format!("must be ≥ 0 and finite (m), got {}", self.link_sigma_m));
        }
        if !positive(self.loss_scale) {
            let got = self.loss_scale;
            return bad("loss_scale", format!("must be positive and finite (standard deviations), got {got}"));
        }
        if self.robust_iterations > 1000 {
            return bad("robust_iterations", format!("must be at most 1000, got {}", self.robust_iterations));
        }
        if let Some(g) = self.nlos_gap_db.filter(|g| !g.is_finite()) {
            return bad("nlos_gap_db", format!("must be finite (dB), got {g}"));
        }
        if let Some(k) = self.offset_prior_scale.filter(|k| !at_least_zero(*k)) {
            return bad("offset_prior_scale", format!("must be ≥ 0 and finite (0: no prior), got {k}"));
        }
        Ok(())
    }

    /// Eq. (9) as printed: least squares, no link term, no NLOS screen, no prior, 2-D.
    pub fn eq9() -> Self {
        ColdStartConfig {
            link_sigma_m: 0.0,
            estimate_link_sigma: false,
            loss: Loss::Squared,
            nlos_gap_db: None,
            offset_prior_scale: None,
            ..ColdStartConfig::default()
        }
    }
}

/// One part of the robust cold start taken away (docs/cold-start.md, "What real links add"),
/// to weigh each against the whole: the experiments' `catoa-no-prior`, `catoa-no-screen`,
/// `catoa-squared` and `catoa-no-link`. All four away is eq. 9 as printed ([`ColdStartConfig::eq9`]
/// in 2-D).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ablation {
    /// No population prior on o: maximum likelihood.
    NoPrior,
    /// No NLOS screen: every pair in the fit.
    NoScreen,
    /// Least squares instead of the robust loss.
    Squared,
    /// No link term: a link's own bias taken as 0.
    NoLinkTerm,
}

impl Ablation {
    /// Every ablation.
    pub const ALL: [Ablation; 4] = [Ablation::NoPrior, Ablation::NoScreen, Ablation::Squared, Ablation::NoLinkTerm];

    /// The part `method`'s o goes without (`catoa-no-prior` … `catoa-no-link`); `None` for
    /// every other method.
    pub fn of(method: crate::baselines::Method) -> Option<Ablation> {
        use crate::baselines::Method;
        match method {
            Method::CatoaNoPrior => Some(Ablation::NoPrior),
            Method::CatoaNoScreen => Some(Ablation::NoScreen),
            Method::CatoaSquared => Some(Ablation::Squared),
            Method::CatoaNoLink => Some(Ablation::NoLinkTerm),
            _ => None,
        }
    }

    /// `cfg` without this part, every other setting kept.
    pub fn apply(self, cfg: &ColdStartConfig) -> ColdStartConfig {
        let mut out = cfg.clone();
        match self {
            Ablation::NoPrior => out.offset_prior_scale = None,
            Ablation::NoScreen => out.nlos_gap_db = None,
            Ablation::Squared => out.loss = Loss::Squared,
            Ablation::NoLinkTerm => (out.link_sigma_m, out.estimate_link_sigma) = (0.0, false),
        }
        out
    }
}

/// One pair's part in the fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinkFit {
    /// The pair (i < j).
    pub i: usize,
    /// The other node.
    pub j: usize,
    /// Measurements pooled.
    pub count: usize,
    /// Fitted range minus the pair's ζ-corrected mean range, m.
    pub residual_m: f64,
    /// The pair's σ (ζ's variance and the link term), m.
    pub sigma_m: f64,
    /// Its final weight in the fit, 0 to 1 (0: left out).
    pub weight: f64,
    /// Mean RX-minus-first-path level gap, dB, where known.
    pub level_gap_db: Option<f64>,
    /// Left out by the NLOS screen.
    pub nlos: bool,
}

/// A cold start's estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct ColdStartResult {
    /// o per node, s.
    pub offsets_s: Vec<f64>,
    /// Positions in an arbitrary frame (fix it with anchors or an alignment), m.
    pub positions_m: Vec<Vec<f64>>,
    /// The dimension fitted (2 or 3).
    pub dim: usize,
    /// Per measurement, after the fit: the residual over the pair's σ, and in metres.
    pub residuals: Vec<f64>,
    /// Per measurement: fitted minus ζ-corrected range, m.
    pub residuals_m: Vec<f64>,
    /// Per pair.
    pub links: Vec<LinkFit>,
    /// Pairs left out by the NLOS screen.
    pub nlos_pairs: usize,
    /// Flagged pairs kept in because leaving them out would leave positions and offsets
    /// undetermined (the robust loss still down-weights them).
    pub nlos_kept: usize,
    /// Levenberg–Marquardt iterations, summed over the reweighting.
    pub iterations: usize,
    /// ½ Σ w r² at the end.
    pub cost: f64,
    /// Whether the last solve converged.
    pub converged: bool,
    /// Standard error of each o, s: the covariance of the pair fit, the Gauss–Newton
    /// s²(JᵀWJ)⁺ or, when the weights leave the link term out, its sandwich (the
    /// pseudo-inverse drops the rigid-motion directions, which leave every o unchanged; s²
    /// from the residuals over pairs − unknowns degrees of freedom: `docs/cold-start.md`,
    /// "Standard errors"). `None` when no degree of freedom is left.
    pub offsets_std_s: Option<Vec<f64>>,
    /// Per node, the share of o's variance that the population prior holds: the fit's
    /// unscaled variance of o over the prior's σ² (near 1: the pairs say almost nothing about
    /// o, the prior holds it; near 0: the pairs pin it). `None` without a prior. The review's
    /// `unpinned_prior_share` reads it.
    pub offsets_prior_share: Option<Vec<f64>>,
    /// The link term the fit used, m: `link_sigma_m`, or its estimate from the residuals
    /// with `estimate_link_sigma`.
    pub link_sigma_m: f64,
}

/// Why a cold start cannot be made.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ColdStartError {
    /// Node count out of range.
    #[error("cold start needs 4 to 256 nodes, got {0}")]
    Nodes(usize),
    /// A measurement is malformed.
    #[error("measurement {index}: {message}")]
    Measurement {
        /// Its index in the input.
        index: usize,
        /// What is wrong.
        message: String,
    },
    /// A node has no measurement.
    #[error("node {0} takes part in no measurement")]
    Unobserved(usize),
    /// Too few distinct pairs.
    #[error(
        "{pairs} measured pairs cannot fix {unknowns} unknowns ({nodes} nodes in {dim}-D: positions up to a rigid motion, plus one o each); eq. (9) needs more pairs than unknowns: at least 7 nodes in 2-D, 8 in 3-D, all pairs measured"
    )]
    Underdetermined {
        /// Distinct pairs measured.
        pairs: usize,
        /// Positions (less a rigid motion) and offsets.
        unknowns: usize,
        /// Nodes.
        nodes: usize,
        /// Dimension.
        dim: usize,
    },
    /// The all-antenna fit was asked for in another dimension than 2-D.
    #[error("the all-antenna cold start is planar (headings are yaws): set dim = \"two\", not {0:?}")]
    AntennasPlanar(Dimension),
    /// The antenna layout cannot be used.
    #[error("antenna layout: {0}")]
    AntennaLayout(String),
    /// An antenna difference is malformed.
    #[error("antenna difference {index}: {message}")]
    AntennaDifference {
        /// Its index in the input.
        index: usize,
        /// What is wrong.
        message: String,
    },
    /// A node's antenna heard too few senders to fix its heading and offset.
    #[error(
        "node {node}'s antenna {antenna} has stamp differences from {senders} sender(s); its heading and offset need at least 2"
    )]
    AntennaUnobserved {
        /// The node.
        node: usize,
        /// Its antenna.
        antenna: usize,
        /// Distinct senders heard on it.
        senders: usize,
    },
    /// A cold start over layouts was given none.
    #[error("a cold start over layouts needs at least one layout")]
    NoLayouts,
    /// A layout's list of nodes is malformed.
    #[error("layout {layout}: {message}")]
    LayoutNodes {
        /// The layout's index.
        layout: usize,
        /// What is wrong.
        message: String,
    },
    /// One layout, fitted alone, is refused.
    #[error("layout {layout}: {source}")]
    Layout {
        /// The layout's index.
        layout: usize,
        /// Why it is refused.
        source: Box<ColdStartError>,
    },
    /// A setting is out of its bounds.
    #[error("cold-start settings: {0}")]
    Config(#[from] ConfigError),
    /// ζ could not be evaluated.
    #[error(transparent)]
    Gp(#[from] GpError),
}

/// Mean and sample standard deviation of the warm-start nodes' offsets, s; `None` with fewer
/// than two.
pub fn population(offsets_s: &[f64]) -> Option<(f64, f64)> {
    if offsets_s.len() < 2 {
        return None;
    }
    let n = offsets_s.len() as f64;
    let mean = offsets_s.iter().sum::<f64>() / n;
    let var = offsets_s.iter().map(|o| (o - mean).powi(2)).sum::<f64>() / (n - 1.0);
    Some((mean, var.sqrt()))
}

/// Unknowns of a fit: positions up to a rigid motion, plus one o per node.
pub fn unknowns(nodes: usize, dim: usize) -> usize {
    nodes * dim - dim * (dim + 1) / 2 + nodes
}

/// Estimate the new nodes' o and positions (eq. 9, robust by default: see the module docs).
///
/// Returns an error if a setting is out of its bounds ([`ColdStartConfig::validate`]), a
/// measurement names a node outside `0..nodes` or has a non-finite ToF,
/// a node has no measurement, there are no more distinct pairs than unknowns, or ζ cannot be
/// evaluated on the features.
pub fn cold_start(
    model: &TrainedModel,
    nodes: usize,
    data: &[ColdMeasurement],
    cfg: &ColdStartConfig,
) -> Result<ColdStartResult, ColdStartError> {
    cfg.validate()?;
    if !(4..=256).contains(&nodes) {
        return Err(ColdStartError::Nodes(nodes));
    }
    let per = fit::prepare(model, nodes, data)?;
    let table = fit::PairTable::new(&per, data, cfg);
    determined(&table, nodes, first_dimension(cfg.dim))?;
    let prior = cfg.offset_prior_scale.and_then(|k| fit::Prior::from_population(&model.node_offsets_s, k));
    let best = fit_configured(&table, prior, nodes, cfg);
    Ok(best.into_result(Some(&per), &table, &fit::Sites::single(nodes)))
}

/// The fit in the configured dimension: with `Auto`, 2-D, then 3-D where it keeps at least two
/// degrees of freedom on the pairs in use and has the lower BIC.
fn fit_configured(table: &fit::PairTable, prior: Option<fit::Prior>, nodes: usize, cfg: &ColdStartConfig) -> fit::Fit {
    let sites = fit::Sites::single(nodes);
    let mut best = fit::fit(table, prior, &sites, first_dimension(cfg.dim), cfg, None);
    if cfg.dim == Dimension::Auto && best.used_pairs() > unknowns(nodes, 3) + 1 {
        let space = fit::fit(table, prior, &sites, 3, cfg, None);
        if space.bic(table, &best.weights, &sites) < best.bic(table, &best.weights, &sites) {
            best = space;
        }
    }
    best
}

/// The dimension fitted first (`Auto` tries 3-D after 2-D).
fn first_dimension(dim: Dimension) -> usize {
    match dim {
        Dimension::Three => 3,
        Dimension::Two | Dimension::Auto => 2,
    }
}

/// Whether the pairs of `table` can fix `nodes` positions in `dim` dimensions and their o.
///
/// Returns an error if a node is in no pair, or there are no more pairs than unknowns.
fn determined(table: &fit::PairTable, nodes: usize, dim: usize) -> Result<(), ColdStartError> {
    let mut seen = vec![false; nodes];
    for k in 0..table.len() {
        seen[table.i[k]] = true;
        seen[table.j[k]] = true;
    }
    if let Some(k) = seen.iter().position(|s| !s) {
        return Err(ColdStartError::Unobserved(k));
    }
    // Ranges fix positions only up to a rigid motion, and each node adds its o: with no more
    // distinct pairs than that, every range fits exactly whatever the offsets (e.g. 6 nodes in
    // 2-D: 15 pairs, 15 unknowns) and o is not determined.
    if table.len() <= unknowns(nodes, dim) {
        return Err(ColdStartError::Underdetermined { pairs: table.len(), unknowns: unknowns(nodes, dim), nodes, dim });
    }
    Ok(())
}

#[cfg(all(test, feature = "train"))]
mod tests;
