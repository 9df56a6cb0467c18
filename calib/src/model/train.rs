//! Fitting the model: per-ToA (eq. 12) or warm-start pairwise (eq. 8), Adam over every GP
//! parameter and the per-node offsets, full batch or minibatch.

use super::KernelKind;
use super::adam::{AdamConfig, Progress, maximise};
use super::init::kmeans_pp;
use super::params::{Layout, pack, pack_gradient, unpack};
use super::trained::{MODEL_FORMAT, MODEL_FORMAT_VERSION, TrainedModel, TrainingSummary};
use crate::features::Standardizer;
use crate::gp::GpError;
use crate::gp::hetero::{BoundWorkspace, HeteroSvgp, PairData, ToaData};
use crate::gp::kernel::ArdRbf;
use crate::gp::svgp::Svgp;
use faer::Mat;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha12Rng;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
/// How ζ is trained.
#[non_exhaustive]
pub struct ModelConfig {
    /// Inducing points of b and of g.
    pub inducing_b: usize,
    /// Inducing points of g (those of b are `inducing_b`).
    pub inducing_g: usize,
    /// Kernel family.
    pub kernel: KernelKind,
    /// Optimiser.
    pub adam: AdamConfig,
    /// Minibatch size; `None` for full batch.
    pub batch_size: Option<usize>,
    /// Seed of the inducing-point initialisation and the minibatches.
    pub seed: u64,
    /// Time unit of the targets inside the model, s.
    pub unit_s: f64,
    /// Constant noise (g reduced to its mean μ0): the homoscedastic comparison.
    pub homoscedastic: bool,
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            inducing_b: 32,
            inducing_g: 16,
            kernel: KernelKind::Ard,
            adam: AdamConfig::default(),
            batch_size: None,
            seed: 0,
            unit_s: 1e-9,
            homoscedastic: false,
        }
    }
}

impl ModelConfig {
    /// Check every setting's bounds (the ones a user sets: [`super::TrainSettings::validate`]).
    ///
    /// Returns an error naming the first setting out of bounds: an inducing count outside
    /// 1..=[`super::MAX_INDUCING`], iterations outside 1..=[`super::settings::MAX_ITERATIONS`],
    /// a learning rate that is not a finite number above 0, a batch size of 0, or a time unit
    /// that is not a finite number above 0.
    pub fn validate(&self) -> Result<(), super::SettingsError> {
        use super::settings::MAX_ITERATIONS;
        let bad = |field: &'static str, value: String, bound: String| Err(super::SettingsError { field, value, bound });
        let inducing = format!("an inducing-point count from 1 to {}", super::MAX_INDUCING);
        if !(1..=super::MAX_INDUCING).contains(&self.inducing_b) {
            return bad("inducing_b", self.inducing_b.to_string(), inducing);
        }
        if !(1..=super::MAX_INDUCING).contains(&self.inducing_g) {
            return bad("inducing_g", self.inducing_g.to_string(), inducing);
        }
        if !(1..=MAX_ITERATIONS).contains(&self.adam.max_iterations) {
            return bad("iterations", self.adam.max_iterations.to_string(), format!("from 1 to {MAX_ITERATIONS}"));
        }
        if !(self.adam.learning_rate.is_finite() && self.adam.learning_rate > 0.0) {
            return bad("learning_rate", self.adam.learning_rate.to_string(), "a finite number above 0".into());
        }
        if self.batch_size == Some(0) {
            return bad("batch_size", "0".into(), "at least 1 (or none: full batch)".into());
        }
        if !(self.unit_s.is_finite() && self.unit_s > 0.0) {
            return bad("unit_s", self.unit_s.to_string(), "a finite number above 0".into());
        }
        Ok(())
    }
}

/// ToAs with known errors (per-ToA objective).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ToaSet {
    /// Raw features per ToA (2 × antennas each).
    pub features: Vec<Vec<f64>>,
    /// Known ToA error, s.
    pub error_s: Vec<f64>,
    /// Receiving node (index into the offsets).
    pub node: Vec<usize>,
    /// Nodes (offsets).
    pub nodes: usize,
}

/// One pair of one period with a known ToF error (warm start, positions known).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PairSample {
    /// The node that received ToA "a".
    pub i: usize,
    /// The node that received ToA "c".
    pub j: usize,
    /// Features of ToA "a" (node i's reception of j's frame).
    pub features_a: Vec<f64>,
    /// Features of ToA "c" (node j's reception of i's frame).
    pub features_c: Vec<f64>,
    /// ToF error ε = T̂ − d/c, s.
    pub tof_error_s: f64,
    /// How the receptions enter ε.
    pub form: PairForm,
}

/// How a sample's receptions enter its ToF error (docs/physics.md §2a).
#[derive(Clone, Debug, Default, PartialEq)]
pub enum PairForm {
    /// SM-NR (eq. 8): ε = ½ ε_a + ½ ε_c.
    #[default]
    Smnr,
    /// Two-way ranging: ε = w_a ε_a + w_c ε_c, plus w_d ε_d for B's second reception
    /// (DS-TWR's final; its features and weight in `second_c`).
    TwoWay {
        /// Weight of ToA "a" (the initiator's reception of the response).
        weight_a: f64,
        /// Weight of ToA "c" (the responder's reception of the poll).
        weight_c: f64,
        /// DS-TWR: the responder's reception of the final, its features and weight.
        second_c: Option<(Vec<f64>, f64)>,
    },
}

impl PairForm {
    /// The weights on ToAs a, c and the second c (0 where there is none).
    pub fn weights(&self) -> [f64; 3] {
        match self {
            PairForm::Smnr => [0.5, 0.5, 0.0],
            PairForm::TwoWay { weight_a, weight_c, second_c } => {
                [*weight_a, *weight_c, second_c.as_ref().map_or(0.0, |s| s.1)]
            }
        }
    }
}

/// The warm-start training set (eq. 8): pairs and the number of nodes whose o are fitted.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PairSet {
    /// The pairs.
    pub samples: Vec<PairSample>,
    /// Nodes (offsets).
    pub nodes: usize,
}

#[derive(Debug, thiserror::Error, PartialEq)]
/// Why training fails.
pub enum TrainError {
    #[error("no training data")]
    /// No samples.
    Empty,
    #[error("{what}: empty feature vectors")]
    /// Feature vectors of length 0.
    EmptyFeatures {
        /// Which input.
        what: &'static str,
    },
    #[error("{what}[{index}]: {got} features, expected {expected} (the first row's)")]
    /// A feature row of another width.
    BadRow {
        /// Which input.
        what: &'static str,
        /// The offending entry.
        index: usize,
        /// What was given.
        got: usize,
        /// What was expected.
        expected: usize,
    },
    #[error("{what}[{index}][{feature}] = {value}: features must be finite numbers")]
    /// A feature that is not a finite number.
    NonFinite {
        /// Which input.
        what: &'static str,
        /// The row.
        index: usize,
        /// The feature.
        feature: usize,
        /// Its value.
        value: f64,
    },
    #[error("{what}[{index}] = {value}: training targets must be finite numbers")]
    /// A training target that is not a finite number.
    BadTarget {
        /// Which input.
        what: &'static str,
        /// The entry.
        index: usize,
        /// Its value.
        value: f64,
    },
    #[error("settings: {0}")]
    /// A setting out of its bounds.
    Settings(#[from] super::SettingsError),
    #[error("pair {index}: weights {weights:?} must be finite and not all zero")]
    /// A two-way sample whose reception weights cannot weigh it.
    BadWeights {
        /// The offending entry.
        index: usize,
        /// Its weights on ToAs a, c and the second c.
        weights: [f64; 3],
    },
    #[error("{0} differ in length")]
    /// Parallel lists of different lengths.
    Lengths(&'static str),
    #[error("node[{index}] = {node} is not below nodes = {nodes}")]
    /// A node index beyond `nodes`.
    NodeOutOfRange {
        /// The offending entry.
        index: usize,
        /// The node.
        node: usize,
        /// Nodes in the set.
        nodes: usize,
    },
    #[error("pair {index}: ({i}, {j}) is not two distinct nodes below {nodes}")]
    /// A pair that is not two distinct nodes below `nodes`.
    BadPair {
        /// The offending entry.
        index: usize,
        /// The first node.
        i: usize,
        /// The second node.
        j: usize,
        /// Nodes in the set.
        nodes: usize,
    },
    #[error("features_a have {a} features, features_c {c}")]
    /// The two ToAs' feature widths differ.
    FeatureCounts {
        /// Features per ToA "a".
        a: usize,
        /// Features per ToA "c".
        c: usize,
    },
    #[error(transparent)]
    /// The GP could not be evaluated.
    Gp(#[from] GpError),
}

/// The rows `idx` of `rows` (every row without `idx`), standardised, as an N × D matrix.
fn rows_mat<R: AsRef<[f64]>>(rows: &[R], idx: Option<&[usize]>, s: &Standardizer) -> Mat<f64> {
    let row = |r: usize| rows[idx.map_or(r, |idx| idx[r])].as_ref();
    Mat::from_fn(idx.map_or(rows.len(), <[usize]>::len), s.dim(), |r, d| s.standardise(d, row(r)[d]))
}

fn initial_gp(x: &[Vec<f64>], m: usize, kind: KernelKind, variance: f64, mean0: f64, rng: &mut ChaCha12Rng) -> Svgp {
    let dim = x.first().map_or(0, Vec::len);
    let m = m.min(x.len()).max(1);
    // Standardised inputs: lengthscale √D keeps the kernel away from 0 between typical points.
    let ls = (dim as f64).sqrt().max(1.0);
    let variance = if kind == KernelKind::IsotropicUnit { 1.0 } else { variance };
    Svgp {
        kernel: ArdRbf { variance, lengthscales: vec![ls; dim] },
        z: kmeans_pp(x, m, 10, rng),
        m: vec![0.0; m],
        s: Mat::from_fn(m, m, |i, j| if i == j { 1.0 } else { 0.0 }),
        mean0,
    }
}

/// Most rows the inducing points' initialisation (k-means++ and Lloyd) looks at: beyond it,
/// rows evenly spaced through the data. 2¹⁷, above every training set in results/.
pub const INIT_ROWS: usize = 1 << 17;

fn check_rows<R: AsRef<[f64]>>(rows: &[R], what: &'static str) -> Result<usize, TrainError> {
    let d = rows.first().map_or(0, |r| r.as_ref().len());
    if d == 0 {
        return Err(TrainError::EmptyFeatures { what });
    }
    for (k, r) in rows.iter().map(AsRef::as_ref).enumerate() {
        if r.len() != d {
            return Err(TrainError::BadRow { what, index: k, got: r.len(), expected: d });
        }
        if let Some(f) = r.iter().position(|v| !v.is_finite()) {
            return Err(TrainError::NonFinite { what, index: k, feature: f, value: r[f] });
        }
    }
    Ok(d)
}

fn variance(v: &[f64]) -> f64 {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).max(1e-12)
}

/// Shared body of both objectives: initialise, then Adam over the packed parameters.
struct Fit<'a> {
    cfg: &'a ModelConfig,
    standardizer: Standardizer,
    gp: HeteroSvgp,
    o: Vec<f64>,
    layout: Layout,
}

impl Fit<'_> {
    fn new<'a, R: AsRef<[f64]>>(cfg: &'a ModelConfig, inputs: &[R], targets: &[f64], nodes: usize) -> Fit<'a> {
        let standardizer = Standardizer::fit(inputs);
        // The inducing points' k-means runs on at most INIT_ROWS evenly spaced rows, so that
        // the initialisation's memory does not grow with N (every row below the cap).
        let n = inputs.len();
        let picked = n.min(INIT_ROWS);
        let standardised: Vec<Vec<f64>> = (0..picked)
            .map(|k| {
                let mut v = inputs[k * n / picked.max(1)].as_ref().to_vec();
                standardizer.apply(&mut v);
                v
            })
            .collect();
        let mut rng = ChaCha12Rng::seed_from_u64(cfg.seed);
        let var_t = variance(targets);
        let b = initial_gp(&standardised, cfg.inducing_b, cfg.kernel, var_t, 0.0, &mut rng);
        let mut g = initial_gp(
            &standardised,
            if cfg.homoscedastic { 1 } else { cfg.inducing_g },
            cfg.kernel,
            1.0,
            var_t.ln(),
            &mut rng,
        );
        if cfg.homoscedastic {
            // A GP with (almost) no variance: g ≡ μ0.
            g.kernel.variance = 1e-10;
        }
        Fit {
            cfg,
            standardizer,
            gp: HeteroSvgp { b, g },
            o: vec![0.0; nodes],
            layout: Layout { kernel: cfg.kernel, learn_o: true },
        }
    }

    fn run(
        mut self,
        mut bound: impl FnMut(&HeteroSvgp, &[f64], usize) -> Result<(f64, crate::gp::hetero::HeteroGrad), GpError>,
        objective: &str,
        samples: usize,
        mut progress: impl FnMut(Progress),
    ) -> Result<TrainedModel, TrainError> {
        let homo = self.cfg.homoscedastic;
        let mut x = pack(&self.gp, &self.o, self.layout);
        let g_start = pack_range_of_g(&self.gp, self.layout);
        let mut model = self.gp.clone();
        let mut o = self.o.clone();
        let summary = maximise(
            &mut x,
            &self.cfg.adam,
            |v, it| {
                unpack(&mut model, &mut o, self.layout, v);
                if homo {
                    model.g.kernel.variance = 1e-10;
                }
                let (value, grad) = bound(&model, &o, it)?;
                let mut packed = pack_gradient(&model, &grad, self.layout);
                if homo {
                    // Only μ0 of g moves.
                    let (lo, hi) = g_start;
                    packed[lo..hi - 1].iter_mut().for_each(|g| *g = 0.0);
                }
                Ok::<_, GpError>((value, packed))
            },
            &mut progress,
        )?;
        unpack(&mut self.gp, &mut self.o, self.layout, &x);
        if homo {
            self.gp.g.kernel.variance = 1e-10;
        }
        Ok(TrainedModel {
            format: MODEL_FORMAT.to_string(),
            format_version: MODEL_FORMAT_VERSION,
            kernel: self.cfg.kernel,
            standardizer: self.standardizer,
            unit_s: self.cfg.unit_s,
            node_offsets_s: self.o.iter().map(|v| v * self.cfg.unit_s).collect(),
            gp: self.gp,
            summary: TrainingSummary {
                objective: objective.to_string(),
                samples,
                nodes: self.o.len(),
                optimisation: summary,
            },
            // The caller knows the data (calib::log, the experiments) and records it.
            data: None,
        })
    }
}

/// The packed index range of g's parameters (μ0 last).
fn pack_range_of_g(gp: &HeteroSvgp, layout: Layout) -> (usize, usize) {
    let b_len =
        pack(&HeteroSvgp { b: gp.b.clone(), g: gp.b.clone() }, &[], Layout { learn_o: false, ..layout }).len() / 2;
    let g_len = pack(gp, &[], Layout { learn_o: false, ..layout }).len() - b_len;
    (b_len, b_len + g_len)
}

/// Minibatch indices: a fresh seeded shuffle of 0..n each epoch, cut in batches of `size`
/// (or every row, without a size or with size ≥ n). The epoch's order is drawn once and
/// kept (n indices), not redrawn at every step.
struct Batches {
    n: usize,
    size: Option<usize>,
    seed: u64,
    /// The epoch `order` belongs to.
    epoch: Option<usize>,
    order: Vec<usize>,
}

impl Batches {
    fn new(n: usize, size: Option<usize>, seed: u64) -> Self {
        Batches { n, size: size.filter(|&b| b < n), seed, epoch: None, order: Vec::new() }
    }

    /// The rows of step `it`, or `None` for the full batch.
    fn indices(&mut self, it: usize) -> Option<&[usize]> {
        let b = self.size?;
        let per_epoch = self.n.div_ceil(b);
        let epoch = it / per_epoch;
        if self.epoch != Some(epoch) {
            self.order.clear();
            self.order.extend(0..self.n);
            let mut rng = ChaCha12Rng::seed_from_u64(self.seed ^ (epoch as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
            self.order.shuffle(&mut rng);
            self.epoch = Some(epoch);
        }
        let k = it % per_epoch;
        Some(&self.order[k * b..((k + 1) * b).min(self.n)])
    }
}

/// Fit on ToAs with known errors (eq. 12).
///
/// ```
/// use calib::model::{ToaSet, TrainSettings, train_toa};
/// // ToA errors of 0.3 ns at low SNR falling to 0 at high SNR, one receiving node.
/// let features: Vec<Vec<f64>> = (0..300).map(|k| vec![-95.0 + 0.1 * k as f64, 15.0 + 0.1 * k as f64]).collect();
/// let error_s = features.iter().map(|x| 0.3e-9 * (45.0 - x[1]) / 30.0).collect();
/// let set = ToaSet { node: vec![0; 300], features, error_s, nodes: 1 };
/// let mut settings = TrainSettings::default();
/// settings.iterations = 300;
/// let cfg = settings.config();
/// let model = train_toa(&cfg, &set, |_| {}).unwrap();
/// let z = model.predict(&[vec![-90.0, 20.0], vec![-67.0, 43.0]]).unwrap();
/// let o = model.node_offsets_s[0];
/// // μ_b + o follows the error: about 0.25 ns at the weak end, 0.02 ns at the strong one.
/// assert!((z[0].mean_s + o - 0.25e-9).abs() < 0.05e-9, "{}", z[0].mean_s + o);
/// assert!((z[1].mean_s + o - 0.02e-9).abs() < 0.05e-9, "{}", z[1].mean_s + o);
/// ```
pub fn train_toa(cfg: &ModelConfig, set: &ToaSet, progress: impl FnMut(Progress)) -> Result<TrainedModel, TrainError> {
    cfg.validate()?;
    let n = set.error_s.len();
    if n == 0 {
        return Err(TrainError::Empty);
    }
    if let Some(k) = set.error_s.iter().position(|e| !e.is_finite()) {
        return Err(TrainError::BadTarget { what: "toa_error_s", index: k, value: set.error_s[k] });
    }
    if set.features.len() != n || set.node.len() != n {
        return Err(TrainError::Lengths("features, errors and nodes"));
    }
    if let Some(k) = set.node.iter().position(|&v| v >= set.nodes) {
        return Err(TrainError::NodeOutOfRange { index: k, node: set.node[k], nodes: set.nodes });
    }
    check_rows(&set.features, "features")?;
    let w: Vec<f64> = set.error_s.iter().map(|e| e / cfg.unit_s).collect();
    let fit = Fit::new(cfg, &set.features, &w, set.nodes);
    let mut batches = Batches::new(n, cfg.batch_size, cfg.seed);
    // Full batch: the standardised N × D inputs, once. Minibatches: each batch's rows
    // standardised from the caller's rows as it is drawn (the same values), so that the
    // training holds no copy of the inputs and nothing N × M.
    let x = if batches.size.is_none() { rows_mat(&set.features, None, &fit.standardizer) } else { Mat::zeros(0, 0) };
    let standardizer = fit.standardizer.clone();
    let mut ws = BoundWorkspace::default();
    fit.run(
        move |model, o, it| {
            let Some(idx) = batches.indices(it) else {
                return model.toa_bound_with(o, &ToaData { x: x.as_ref(), w: &w, node: &set.node }, 1.0, &mut ws);
            };
            let weight = n as f64 / idx.len() as f64;
            let xb = rows_mat(&set.features, Some(idx), &standardizer);
            let wb: Vec<f64> = idx.iter().map(|&k| w[k]).collect();
            let nb: Vec<usize> = idx.iter().map(|&k| set.node[k]).collect();
            model.toa_bound_with(o, &ToaData { x: xb.as_ref(), w: &wb, node: &nb }, weight, &mut ws)
        },
        "toa",
        n,
        progress,
    )
}

/// Warm start: fit on pairs with known ToF error (eq. 8), learning o with the GPs.
pub fn train_pairwise(
    cfg: &ModelConfig,
    set: &PairSet,
    progress: impl FnMut(Progress),
) -> Result<TrainedModel, TrainError> {
    cfg.validate()?;
    let n = set.samples.len();
    if n == 0 {
        return Err(TrainError::Empty);
    }
    let s = &set.samples;
    if let Some(k) = s.iter().position(|p| !p.tof_error_s.is_finite()) {
        return Err(TrainError::BadTarget { what: "tof_error_s", index: k, value: s[k].tof_error_s });
    }
    if let Some(k) = (0..n).find(|&k| s[k].i >= set.nodes || s[k].j >= set.nodes || s[k].i == s[k].j) {
        return Err(TrainError::BadPair { index: k, i: s[k].i, j: s[k].j, nodes: set.nodes });
    }
    let c = PairColumns::gather(s)?;
    let eps: Vec<f64> = s.iter().map(|p| p.tof_error_s / cfg.unit_s).collect();
    let mut all: Vec<&[f64]> = c.features_a.iter().chain(&c.features_c).copied().collect();
    all.extend(c.second.iter().flatten().zip(&c.weights).filter(|(_, w)| w[2] != 0.0).map(|(x, _)| *x));
    // ε carries half of each ToA error: scale the target spread accordingly for the priors.
    let doubled: Vec<f64> = eps.iter().map(|e| 2.0 * e).collect();
    let fit = Fit::new(cfg, &all, &doubled, set.nodes);
    let mut batches = Batches::new(n, cfg.batch_size, cfg.seed);
    // As in train_toa: the full batch standardised once, minibatches as they are drawn.
    let standardizer = fit.standardizer.clone();
    let full = batches.size.is_none();
    let whole = |rows: &[&[f64]]| if full { rows_mat(rows, None, &standardizer) } else { Mat::zeros(0, 0) };
    let (xa, xc, xd) = (whole(&c.features_a), whole(&c.features_c), c.second.as_deref().map(whole));
    let mut ws = BoundWorkspace::default();
    fit.run(
        move |model, o, it| {
            let weights = c.weighted.then_some(c.weights.as_slice());
            let Some(idx) = batches.indices(it) else {
                let xd = xd.as_ref().map(Mat::as_ref);
                let data = PairData { xa: xa.as_ref(), xc: xc.as_ref(), eps: &eps, i: &c.i, j: &c.j, weights, xd };
                return model.pair_bound_with(o, &data, 1.0, &mut ws);
            };
            let weight = n as f64 / idx.len() as f64;
            let xab = rows_mat(&c.features_a, Some(idx), &standardizer);
            let xcb = rows_mat(&c.features_c, Some(idx), &standardizer);
            let xdb = c.second.as_deref().map(|rows| rows_mat(rows, Some(idx), &standardizer));
            let pick = |v: &[usize]| -> Vec<usize> { idx.iter().map(|&k| v[k]).collect() };
            let (ib, jb) = (pick(&c.i), pick(&c.j));
            let eb: Vec<f64> = idx.iter().map(|&k| eps[k]).collect();
            let wb: Vec<[f64; 3]> = idx.iter().map(|&k| c.weights[k]).collect();
            let weights = c.weighted.then_some(wb.as_slice());
            let xd = xdb.as_ref().map(Mat::as_ref);
            let data = PairData { xa: xab.as_ref(), xc: xcb.as_ref(), eps: &eb, i: &ib, j: &jb, weights, xd };
            model.pair_bound_with(o, &data, weight, &mut ws)
        },
        "pairwise",
        n,
        progress,
    )
}

/// A pair set as the bound takes it, in columns (the rows stay the caller's: views, no copy).
struct PairColumns<'s> {
    features_a: Vec<&'s [f64]>,
    features_c: Vec<&'s [f64]>,
    /// The second c reception's features, where any sample has one (others repeat c, weight 0).
    second: Option<Vec<&'s [f64]>>,
    i: Vec<usize>,
    j: Vec<usize>,
    weights: Vec<[f64; 3]>,
    /// Whether any sample is not SM-NR.
    weighted: bool,
}

impl<'s> PairColumns<'s> {
    /// Returns an error if the rows differ in width or hold a non-finite feature, or a weight
    /// is not finite or a sample's weights are all zero.
    fn gather(s: &'s [PairSample]) -> Result<Self, TrainError> {
        let features_a: Vec<&[f64]> = s.iter().map(|p| p.features_a.as_slice()).collect();
        let features_c: Vec<&[f64]> = s.iter().map(|p| p.features_c.as_slice()).collect();
        let (i, j): (Vec<usize>, Vec<usize>) = s.iter().map(|p| (p.i, p.j)).unzip();
        let da = check_rows(&features_a, "features_a")?;
        let dc = check_rows(&features_c, "features_c")?;
        if da != dc {
            return Err(TrainError::FeatureCounts { a: da, c: dc });
        }
        let weights: Vec<[f64; 3]> = s.iter().map(|p| p.form.weights()).collect();
        if let Some(index) =
            weights.iter().position(|w| w.iter().any(|x| !x.is_finite()) || w.iter().all(|&x| x == 0.0))
        {
            return Err(TrainError::BadWeights { index, weights: weights[index] });
        }
        let second_of = |p: &'s PairSample| match &p.form {
            PairForm::TwoWay { second_c: Some((x, _)), .. } => Some(x.as_slice()),
            _ => None,
        };
        let second = s
            .iter()
            .any(|p| second_of(p).is_some())
            .then(|| s.iter().zip(&features_c).map(|(p, c)| second_of(p).unwrap_or(c)).collect::<Vec<_>>());
        if let Some(rows) = &second {
            let dd = check_rows(rows, "second_c")?;
            if dd != da {
                return Err(TrainError::FeatureCounts { a: da, c: dd });
            }
        }
        let weighted = s.iter().any(|p| p.form != PairForm::Smnr);
        Ok(PairColumns { features_a, features_c, second, i, j, weights, weighted })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;
    use rand_distr::{Distribution, StandardNormal};

    /// Synthetic ToA errors with a known bias b(x) and noise σ(x) (ns).
    fn synthetic(n: usize, dim: usize, seed: u64, b: impl Fn(&[f64]) -> f64, s: impl Fn(&[f64]) -> f64) -> ToaSet {
        let mut rng = ChaCha12Rng::seed_from_u64(seed);
        let features: Vec<Vec<f64>> = (0..n).map(|_| (0..dim).map(|_| rng.random_range(-2.0..2.0)).collect()).collect();
        let error_s = features
            .iter()
            .map(|x| {
                let z: f64 = StandardNormal.sample(&mut rng);
                (b(x) + s(x) * z) * 1e-9
            })
            .collect();
        ToaSet { features, error_s, node: vec![0; n], nodes: 1 }
    }

    fn nll(model: &TrainedModel, set: &ToaSet) -> f64 {
        let p = model.predict(&set.features).unwrap();
        let o = model.node_offsets_s[0];
        p.iter()
            .zip(&set.error_s)
            .map(|(p, w)| 0.5 * ((std::f64::consts::TAU * p.var_s2).ln() + (w - p.mean_s - o).powi(2) / p.var_s2))
            .sum::<f64>()
            / set.error_s.len() as f64
    }

    fn recovery(dim: usize, n: usize) -> (f64, f64, f64, f64) {
        let b = |x: &[f64]| 0.3 * (1.5 * x[0]).sin() + 0.1 * x[dim.min(2) - 1];
        let s = |x: &[f64]| 0.03 + 0.12 * (1.0 + (x[0] * 0.8).tanh());
        let train = synthetic(n, dim, 1, b, s);
        let test = synthetic(2000, dim, 2, b, s);
        let cfg = ModelConfig {
            inducing_b: 24,
            inducing_g: 12,
            adam: AdamConfig { learning_rate: 0.02, max_iterations: 1500, ..AdamConfig::default() },
            ..ModelConfig::default()
        };
        let hetero = train_toa(&cfg, &train, |_| {}).unwrap();
        let homo = train_toa(&ModelConfig { homoscedastic: true, ..cfg.clone() }, &train, |_| {}).unwrap();
        let p = hetero.predict(&test.features).unwrap();
        let o = hetero.node_offsets_s[0];
        let (mut eb, mut es) = (0.0, 0.0);
        for (x, p) in test.features.iter().zip(&p) {
            eb += ((p.mean_s + o) * 1e9 - b(x)).powi(2);
            let noise = (p.var_s2 - p.bias_var_s2).max(0.0).sqrt() * 1e9;
            es += (noise - s(x)).powi(2);
        }
        let k = test.features.len() as f64;
        ((eb / k).sqrt(), (es / k).sqrt(), nll(&hetero, &test), nll(&homo, &test))
    }

    #[test]
    fn recovers_a_known_bias_and_noise_in_1d() {
        let (bias_rmse, noise_rmse, hetero, homo) = recovery(1, 1500);
        println!(
            "1-D: bias RMSE {bias_rmse:.4} ns, noise RMSE {noise_rmse:.4} ns, test NLL hetero {hetero:.3} homo {homo:.3}"
        );
        // Bias spans ±0.4 ns and noise 0.03–0.27 ns.
        assert!(bias_rmse < 0.03, "{bias_rmse}");
        assert!(noise_rmse < 0.03, "{noise_rmse}");
        assert!(hetero < homo, "heteroscedastic must beat homoscedastic: {hetero} vs {homo}");
    }

    #[test]
    fn recovers_a_known_bias_and_noise_in_8d() {
        let (bias_rmse, noise_rmse, hetero, homo) = recovery(8, 3000);
        println!(
            "8-D: bias RMSE {bias_rmse:.4} ns, noise RMSE {noise_rmse:.4} ns, test NLL hetero {hetero:.3} homo {homo:.3}"
        );
        assert!(bias_rmse < 0.05, "{bias_rmse}");
        assert!(noise_rmse < 0.05, "{noise_rmse}");
        assert!(hetero < homo, "{hetero} vs {homo}");
    }
}

#[cfg(test)]
mod determinism {
    use super::*;

    fn run(threads: usize, batch: Option<usize>) -> TrainedModel {
        let features: Vec<Vec<f64>> =
            (0..2500).map(|k| vec![(k as f64 * 0.013).sin() * 2.0, (k as f64 * 0.007).cos()]).collect();
        let error_s = features
            .iter()
            .enumerate()
            .map(|(k, x)| (0.2 * x[0] + 0.05 * ((k * 7919 % 101) as f64 / 50.0 - 1.0)) * 1e-9)
            .collect();
        let node = (0..2500).map(|k| k % 4).collect();
        let set = ToaSet { features, error_s, node, nodes: 4 };
        let cfg = ModelConfig {
            inducing_b: 10,
            inducing_g: 5,
            batch_size: batch,
            adam: AdamConfig { max_iterations: 40, ..AdamConfig::default() },
            ..ModelConfig::default()
        };
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| train_toa(&cfg, &set, |_| {}).unwrap())
    }

    /// Same data and seed → the same model bit for bit, whatever the thread count, full
    /// batch or minibatch (2500 rows span several parallel chunks).
    #[test]
    fn training_is_deterministic_across_thread_counts() {
        for batch in [None, Some(700)] {
            let a = run(1, batch);
            let b = run(2, batch);
            let c = run(3, batch);
            assert_eq!(a.to_json(), b.to_json(), "batch {batch:?}");
            assert_eq!(b.to_json(), c.to_json(), "batch {batch:?}");
        }
    }

    #[test]
    fn a_degenerate_kernel_is_a_typed_error_not_a_panic() {
        use crate::gp::svgp::Svgp;
        let gp = Svgp {
            kernel: ArdRbf { variance: f64::NAN, lengthscales: vec![1.0] },
            z: Mat::from_fn(3, 1, |i, _| i as f64),
            m: vec![0.0; 3],
            s: Mat::from_fn(3, 3, |i, j| if i == j { 1.0 } else { 0.0 }),
            mean0: 0.0,
        };
        assert!(matches!(gp.cholesky(), Err(GpError::Cholesky { inducing: 3, .. })));
        // Coincident inducing points are rescued by the jitter.
        let twins =
            Svgp { kernel: ArdRbf { variance: 1.0, lengthscales: vec![1.0] }, z: Mat::from_fn(3, 1, |_, _| 0.5), ..gp };
        assert!(twins.cholesky().is_ok());
    }

    #[test]
    fn bad_training_sets_are_refused() {
        let cfg = ModelConfig::default();
        assert_eq!(train_toa(&cfg, &ToaSet::default(), |_| {}).unwrap_err(), TrainError::Empty);
        let set =
            ToaSet { features: vec![vec![1.0], vec![f64::NAN]], error_s: vec![0.0, 0.0], node: vec![0, 0], nodes: 1 };
        // The cause is named: a non-finite value, not the width.
        let e = train_toa(&cfg, &set, |_| {}).unwrap_err();
        assert!(matches!(e, TrainError::NonFinite { what: "features", index: 1, feature: 0, value } if value.is_nan()));
        assert_eq!(e.to_string(), "features[1][0] = NaN: features must be finite numbers");
        let set = ToaSet { features: vec![vec![1.0], vec![1.0, 2.0]], ..set };
        assert_eq!(
            train_toa(&cfg, &set, |_| {}).unwrap_err(),
            TrainError::BadRow { what: "features", index: 1, got: 2, expected: 1 }
        );
        let set = ToaSet { features: vec![vec![1.0], vec![2.0]], error_s: vec![0.0, f64::INFINITY], ..set };
        assert!(matches!(train_toa(&cfg, &set, |_| {}).unwrap_err(), TrainError::BadTarget { index: 1, .. }));
        // Settings out of their bounds, each named (the Python keyword and scenario key).
        for (bad, field) in [
            (ModelConfig { inducing_b: 0, ..cfg.clone() }, "inducing_b"),
            (ModelConfig { inducing_g: crate::model::MAX_INDUCING + 1, ..cfg.clone() }, "inducing_g"),
            (ModelConfig { batch_size: Some(0), ..cfg.clone() }, "batch_size"),
            (ModelConfig { adam: AdamConfig { max_iterations: 0, ..cfg.adam }, ..cfg.clone() }, "iterations"),
            (ModelConfig { adam: AdamConfig { learning_rate: -0.02, ..cfg.adam }, ..cfg.clone() }, "learning_rate"),
        ] {
            match train_toa(&bad, &set, |_| {}).unwrap_err() {
                TrainError::Settings(e) => assert_eq!(e.field, field),
                other => panic!("{field}: {other}"),
            }
        }
        let set = ToaSet { features: vec![vec![1.0]], error_s: vec![0.0], node: vec![3], nodes: 1 };
        assert_eq!(
            train_toa(&cfg, &set, |_| {}).unwrap_err(),
            TrainError::NodeOutOfRange { index: 0, node: 3, nodes: 1 }
        );
    }
}

#[cfg(test)]
mod warm_start {
    use super::*;
    use rand::RngExt;
    use rand_distr::{Distribution, StandardNormal};

    /// Pairs ε = ½(b(P_a) + o_i + b(P_c) + o_j) + noise: the pairwise bound recovers the
    /// per-pair correction ΔT and the differences between the o's (their common part trades
    /// with the mean of b, which the prior keeps near zero).
    #[test]
    fn pairwise_training_recovers_offsets_and_bias() {
        let mut rng = ChaCha12Rng::seed_from_u64(8);
        let nodes = 4;
        let o_ns = [0.3, -0.2, 0.5, -0.4];
        let b = |x: &[f64]| 0.25 * (x[0] / 6.0).sin();
        let mut set = PairSet { nodes, ..PairSet::default() };
        for _ in 0..300 {
            for i in 0..nodes {
                for j in i + 1..nodes {
                    let fa = vec![rng.random_range(-95.0..-60.0)];
                    let fc = vec![fa[0] + rng.random_range(-2.0..2.0)];
                    let n: f64 = StandardNormal.sample(&mut rng);
                    let eps = 0.5 * (b(&fa) + o_ns[i] + b(&fc) + o_ns[j]) + 0.03 * n;
                    set.samples.push(PairSample {
                        i,
                        j,
                        features_a: fa,
                        features_c: fc,
                        tof_error_s: eps * 1e-9,
                        ..Default::default()
                    });
                }
            }
        }
        let cfg = ModelConfig {
            inducing_b: 16,
            inducing_g: 8,
            adam: AdamConfig { max_iterations: 1500, learning_rate: 0.02, ..AdamConfig::default() },
            ..ModelConfig::default()
        };
        let model = train_pairwise(&cfg, &set, |_| {}).unwrap();
        let o_fit: Vec<f64> = model.node_offsets_s.iter().map(|o| o * 1e9).collect();
        for i in 1..nodes {
            let want = o_ns[i] - o_ns[0];
            let got = o_fit[i] - o_fit[0];
            assert!((got - want).abs() < 0.02, "o_{i} − o_0: {got} vs {want}");
        }
        // The correction ΔT of a pair, as calibration applies it, against the truth.
        let mut sq = 0.0;
        let probe: Vec<f64> = (0..50).map(|k| -94.0 + 0.65 * k as f64).collect();
        let rows: Vec<Vec<f64>> = probe.iter().map(|&p| vec![p]).collect();
        let zeta = model.predict(&rows).unwrap();
        for (p, z) in probe.iter().zip(&zeta) {
            let fitted = 0.5 * (2.0 * z.mean_s * 1e9 + o_fit[0] + o_fit[1]);
            let truth = 0.5 * (2.0 * b(&[*p]) + o_ns[0] + o_ns[1]);
            sq += (fitted - truth).powi(2);
        }
        let rmse = (sq / probe.len() as f64).sqrt();
        println!("warm start: ΔT RMSE {:.4} ns over the level range", rmse);
        assert!(rmse < 0.02, "{rmse} ns");
    }
}

#[cfg(test)]
mod large_sets {
    use super::*;

    /// A minibatch's rows, standardised as they are drawn, are the full batch's standardised
    /// rows at the batch's indices, bit for bit; and each epoch visits every row once.
    #[test]
    fn streamed_minibatches_are_the_full_batch_rows() {
        let rows: Vec<Vec<f64>> =
            (0..1000).map(|k| vec![-90.0 + (k as f64 * 0.37).sin() * 9.0, 20.0 + (k as f64 * 0.011).cos()]).collect();
        let s = Standardizer::fit(&rows);
        let full = rows_mat(&rows, None, &s);
        // Standardised by hand, independently of rows_mat.
        for (k, r) in rows.iter().enumerate() {
            for d in 0..2 {
                assert_eq!(full[(k, d)].to_bits(), ((r[d] - s.mean[d]) / s.std[d]).to_bits());
            }
        }
        let mut batches = Batches::new(rows.len(), Some(300), 7);
        // 1000 rows in batches of 300: 4 steps an epoch; three epochs.
        for epoch in 0..3 {
            let mut seen = vec![0; rows.len()];
            for step in 0..4 {
                let idx = batches.indices(epoch * 4 + step).unwrap().to_vec();
                let xb = rows_mat(&rows, Some(&idx), &s);
                assert_eq!(xb.nrows(), idx.len());
                for (r, &k) in idx.iter().enumerate() {
                    seen[k] += 1;
                    for d in 0..2 {
                        assert_eq!(xb[(r, d)].to_bits(), full[(k, d)].to_bits(), "row {k} feature {d}");
                    }
                }
            }
            assert!(seen.iter().all(|&c| c == 1), "epoch {epoch} visits each row once");
        }
        assert!(Batches::new(1000, Some(1000), 7).indices(0).is_none(), "a batch of every row is the full batch");
    }

    /// Beyond INIT_ROWS the inducing points come from rows spread through the whole set: data
    /// sorted into two clusters, the second starting after the cap, gets inducing points in
    /// both, and a K_mm that factorises.
    #[test]
    fn the_inducing_init_reaches_rows_past_the_cap() {
        let n = 2 * INIT_ROWS + 10;
        let rows: Vec<Vec<f64>> = (0..n)
            .map(|k| {
                let jitter = ((k * 7919) % 1000) as f64 * 1e-3;
                if k < INIT_ROWS + 5 { vec![-90.0 + jitter, 10.0] } else { vec![-60.0 + jitter, 40.0] }
            })
            .collect();
        let targets = vec![0.0; n];
        let cfg = ModelConfig { inducing_b: 8, inducing_g: 4, ..ModelConfig::default() };
        let fit = Fit::new(&cfg, &rows, &targets, 1);
        let centre = |c: &[f64]| {
            let mut v = c.to_vec();
            fit.standardizer.apply(&mut v);
            v
        };
        for gp in [&fit.gp.b, &fit.gp.g] {
            for c in [centre(&[-89.5, 10.0]), centre(&[-59.5, 40.0])] {
                let nearest = (0..gp.z.nrows())
                    .map(|i| (0..2).map(|d| (gp.z[(i, d)] - c[d]).powi(2)).sum::<f64>().sqrt())
                    .fold(f64::INFINITY, f64::min);
                // The clusters are 2 standardised units apart and 0.07 wide.
                assert!(nearest < 0.1, "no inducing point near the cluster at {c:?}: nearest {nearest}");
            }
            assert!(gp.cholesky().is_ok());
        }
    }
}
