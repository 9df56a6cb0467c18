//! The pair table, the (reweighted) Levenberg–Marquardt fit and its standard errors.

use super::covariance::Covariance;
use super::{ColdMeasurement, ColdStartConfig, ColdStartError, ColdStartResult, LinkFit, Loss, SPEED_OF_LIGHT_MPS};
use crate::lm::{LmConfig, minimise};
use crate::model::TrainedModel;
use faer::Mat;

/// Per measurement, what ζ says, in metres.
pub(super) struct PerMeasurement {
    /// c · (T̂ − (μ_a + μ_c)/2).
    pub target_m: Vec<f64>,
    /// c² · (σ²_a + σ²_c)/4 less the bias part: the noise, which averages over periods.
    pub noise_var_m2: Vec<f64>,
    /// c² · (σ²_b,a + σ²_b,c)/4: ζ's uncertainty about the bias, which does not.
    pub bias_var_m2: Vec<f64>,
    /// The pair (i < j) of each measurement, as an index into the pair table.
    pub pair: Vec<usize>,
}

pub(super) fn prepare(
    model: &TrainedModel,
    nodes: usize,
    data: &[ColdMeasurement],
) -> Result<PerMeasurement, ColdStartError> {
    for (index, d) in data.iter().enumerate() {
        if d.i >= nodes || d.j >= nodes || d.i == d.j {
            return Err(ColdStartError::Measurement {
                index,
                message: format!("({}, {}) is not two distinct nodes below {nodes}", d.i, d.j),
            });
        }
        if !d.tof_s.is_finite() {
            return Err(ColdStartError::Measurement { index, message: "ToF is not finite".into() });
        }
        if d.level_gap_db.is_some_and(|g| !g.is_finite()) {
            return Err(ColdStartError::Measurement { index, message: "level gap is not finite".into() });
        }
    }
    // Each measurement's rows: a, c, and c's second reception when it has one.
    let mut rows: Vec<Vec<f64>> = Vec::with_capacity(2 * data.len());
    let mut first = Vec::with_capacity(data.len());
    for d in data {
        first.push(rows.len());
        rows.extend([d.features_a.clone(), d.features_c.clone()]);
        rows.extend(d.second_c.as_ref().map(|(f, _)| f.clone()));
    }
    let z = model.predict(&rows)?;
    let c = SPEED_OF_LIGHT_MPS;
    let mut p = PerMeasurement {
        target_m: Vec::with_capacity(data.len()),
        noise_var_m2: Vec::with_capacity(data.len()),
        bias_var_m2: Vec::with_capacity(data.len()),
        pair: Vec::with_capacity(data.len()),
    };
    let mut keys: Vec<(usize, usize)> = data.iter().map(|d| (d.i.min(d.j), d.i.max(d.j))).collect();
    keys.sort_unstable();
    keys.dedup();
    for (k, d) in data.iter().enumerate() {
        let (a, mut b) = (z[first[k]], z[first[k] + 1]);
        if let Some((_, share)) = d.second_c {
            // B's two receptions share its half: μ = (1 − λ) μ_poll + λ μ_final.
            let b2 = z[first[k] + 2];
            let keep = 1.0 - share;
            b.mean_s = keep * b.mean_s + share * b2.mean_s;
            b.var_s2 = keep * keep * b.var_s2 + share * share * b2.var_s2;
            b.bias_var_s2 = keep * keep * b.bias_var_s2 + share * share * b2.bias_var_s2;
        }
        p.target_m.push(c * (d.tof_s - 0.5 * (a.mean_s + b.mean_s)));
        let bias = 0.25 * (a.bias_var_s2 + b.bias_var_s2);
        let total = 0.25 * (a.var_s2 + b.var_s2);
        p.bias_var_m2.push(c * c * bias);
        p.noise_var_m2.push(c * c * (total - bias).max(0.0));
        let key = (d.i.min(d.j), d.i.max(d.j));
        // `keys` holds every measurement's key (made from the same data): the first key not
        // below it is its own.
        p.pair.push(keys.partition_point(|k| *k < key));
    }
    Ok(p)
}

/// One row per distinct pair: its periods pooled.
#[derive(Clone)]
pub(super) struct PairTable {
    pub i: Vec<usize>,
    pub j: Vec<usize>,
    pub count: Vec<usize>,
    /// Mean ζ-corrected range, m.
    pub target_m: Vec<f64>,
    /// Mean raw range (for the MDS start), m.
    pub raw_m: Vec<f64>,
    /// σ of the mean's error the fit weighs by, m: ζ's, and the link term with
    /// `link_in_weights`.
    pub sigma_m: Vec<f64>,
    /// σ of the mean's error a per-node fit cannot explain, link term included, m: the
    /// standard errors' and the review's.
    pub se_sigma_m: Vec<f64>,
    /// ζ's part of the mean's variance, σ̄²_noise/n + σ̄²_b, m² (no floor, no link term).
    pub zeta_var_m2: Vec<f64>,
    pub gap_db: Vec<Option<f64>>,
    /// Over the NLOS threshold.
    pub flagged: Vec<bool>,
}

/// What the pooled fit keeps of one pair's measurements: their count and sums. Adding the
/// same measurements in the same order gives the same sums, however they arrive.
#[derive(Clone, Debug, Default, PartialEq)]
pub(super) struct PairSums {
    pub count: usize,
    /// Σ ζ-corrected range, m.
    pub target_m: f64,
    /// Σ raw range, m.
    pub raw_m: f64,
    /// Σ noise variance, m².
    pub noise_var_m2: f64,
    /// Σ ζ bias variance, m².
    pub bias_var_m2: f64,
    /// Σ level gap over the measurements that have one, dB.
    pub gap_db: f64,
    pub gaps: usize,
}

impl PairSums {
    /// Add measurement `k` of `data`.
    pub fn add(&mut self, per: &PerMeasurement, data: &[ColdMeasurement], k: usize) {
        self.count += 1;
        self.target_m += per.target_m[k];
        self.raw_m += data[k].tof_s * SPEED_OF_LIGHT_MPS;
        self.noise_var_m2 += per.noise_var_m2[k];
        self.bias_var_m2 += per.bias_var_m2[k];
        if let Some(g) = data[k].level_gap_db {
            self.gap_db += g;
            self.gaps += 1;
        }
    }
}

impl PairTable {
    pub fn new(per: &PerMeasurement, data: &[ColdMeasurement], cfg: &ColdStartConfig) -> PairTable {
        let pairs = per.pair.iter().copied().max().map_or(0, |m| m + 1);
        let mut sums = vec![((0, 0), PairSums::default()); pairs];
        for (k, d) in data.iter().enumerate() {
            let p = per.pair[k];
            sums[p].0 = (d.i.min(d.j), d.i.max(d.j));
            sums[p].1.add(per, data, k);
        }
        PairTable::from_sums(&sums, cfg)
    }

    /// The table of pairs `(i < j)` with these sums, in the order given.
    pub fn from_sums(sums: &[((usize, usize), PairSums)], cfg: &ColdStartConfig) -> PairTable {
        let pairs = sums.len();
        let mut t = PairTable {
            i: vec![0; pairs],
            j: vec![0; pairs],
            count: vec![0; pairs],
            target_m: vec![0.0; pairs],
            raw_m: vec![0.0; pairs],
            sigma_m: vec![0.0; pairs],
            se_sigma_m: vec![0.0; pairs],
            zeta_var_m2: vec![0.0; pairs],
            gap_db: vec![None; pairs],
            flagged: vec![false; pairs],
        };
        for (p, ((i, j), s)) in sums.iter().enumerate() {
            let n = s.count as f64;
            (t.i[p], t.j[p], t.count[p]) = (*i, *j, s.count);
            t.target_m[p] = s.target_m / n;
            t.raw_m[p] = s.raw_m / n;
            t.zeta_var_m2[p] = crate::metrics::link_variance_m2(s.noise_var_m2, s.bias_var_m2, n, 0.0);
            t.gap_db[p] = (s.gaps > 0).then(|| s.gap_db / s.gaps as f64);
            t.flagged[p] = match (cfg.nlos_gap_db, t.gap_db[p]) {
                (Some(limit), Some(g)) => g > limit,
                _ => false,
            };
        }
        t.set_link(cfg.link_sigma_m, cfg);
        t
    }

    /// Every pair's σ with a link term of `link_m`: in `se_sigma_m`, and in `sigma_m` too
    /// with `link_in_weights`; both floored at `sigma_floor_m`.
    pub fn set_link(&mut self, link_m: f64, cfg: &ColdStartConfig) {
        let weighed_m = if cfg.link_in_weights { link_m } else { 0.0 };
        for (p, z) in self.zeta_var_m2.iter().enumerate() {
            self.se_sigma_m[p] = (z + link_m * link_m).sqrt().max(cfg.sigma_floor_m);
            self.sigma_m[p] = (z + weighed_m * weighed_m).sqrt().max(cfg.sigma_floor_m);
        }
    }

    pub fn len(&self) -> usize {
        self.i.len()
    }

    /// Appends `other`'s rows, its nodes renumbered from `base` (another layout's sites).
    pub fn append(&mut self, other: &PairTable, base: usize) {
        self.i.extend(other.i.iter().map(|i| i + base));
        self.j.extend(other.j.iter().map(|j| j + base));
        self.count.extend_from_slice(&other.count);
        self.target_m.extend_from_slice(&other.target_m);
        self.raw_m.extend_from_slice(&other.raw_m);
        self.sigma_m.extend_from_slice(&other.sigma_m);
        self.se_sigma_m.extend_from_slice(&other.se_sigma_m);
        self.zeta_var_m2.extend_from_slice(&other.zeta_var_m2);
        self.gap_db.extend_from_slice(&other.gap_db);
        self.flagged.extend_from_slice(&other.flagged);
    }
}

/// The prior on every o (MAP): N(mean, sigma²), in metres (c · o).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Prior {
    pub mean_m: f64,
    pub sigma_m: f64,
}

impl Prior {
    /// From the warm-start nodes' offsets, `scale` × their spread; `None` with fewer than three
    /// (no spread to speak of).
    pub fn from_population(offsets_s: &[f64], scale: f64) -> Option<Prior> {
        if offsets_s.len() < 3 || !(scale > 0.0) {
            return None;
        }
        let (mean, sd) = super::population(offsets_s)?;
        (sd > 0.0).then_some(Prior { mean_m: mean * SPEED_OF_LIGHT_MPS, sigma_m: scale * sd * SPEED_OF_LIGHT_MPS })
    }
}

/// What the fit places and what it offsets: one position per site (a node in one layout), one
/// o per node, which every site of that node shares. A single layout has one site per node.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Sites {
    /// The node at each site.
    pub node: Vec<usize>,
    /// Nodes (offsets).
    pub nodes: usize,
    /// Layouts: each fixes its sites' positions only up to its own rigid motion.
    pub layouts: usize,
}

impl Sites {
    /// One layout: site n is node n.
    pub fn single(nodes: usize) -> Sites {
        Sites { node: (0..nodes).collect(), nodes, layouts: 1 }
    }

    pub fn len(&self) -> usize {
        self.node.len()
    }

    /// Unknowns: every site's position up to its layout's rigid motion, plus one o per node.
    pub fn unknowns(&self, dim: usize) -> usize {
        self.len() * dim - self.layouts * (dim * (dim + 1) / 2) + self.nodes
    }
}

/// Residuals and, optionally, their Jacobian (columns: the sites' positions site-major, then
/// each node's o in metres). Rows: per pair of sites √w·(‖p_i − p_j‖ + (o_n(i) + o_n(j))/2 −
/// t̄)/σ, then with a prior one row (o_n − μ)/σ_o per node.
pub(super) fn residuals(
    t: &PairTable,
    weights: &[f64],
    prior: Option<Prior>,
    x: &[f64],
    sites: &Sites,
    dim: usize,
    jac: Option<&mut Mat<f64>>,
) -> Vec<f64> {
    let (off, nodes) = (sites.len() * dim, sites.nodes);
    let mut r = Vec::with_capacity(t.len() + nodes);
    let mut jac = jac;
    for k in 0..t.len() {
        let (i, j) = (t.i[k], t.j[k]);
        let (oi, oj) = (off + sites.node[i], off + sites.node[j]);
        let diff: Vec<f64> = (0..dim).map(|d| x[i * dim + d] - x[j * dim + d]).collect();
        let dist = diff.iter().map(|v| v * v).sum::<f64>().sqrt();
        let s = t.sigma_m[k] / weights[k].sqrt();
        if !s.is_finite() {
            r.push(0.0);
            if let Some(jm) = jac.as_deref_mut() {
                for c in [i * dim, j * dim].into_iter().flat_map(|b| b..b + dim).chain([oi, oj]) {
                    jm[(k, c)] = 0.0;
                }
            }
            continue;
        }
        r.push((dist + 0.5 * (x[oi] + x[oj]) - t.target_m[k]) / s);
        if let Some(jm) = jac.as_deref_mut() {
            for d in 0..dim {
                let u = if dist > 0.0 { diff[d] / dist } else { 0.0 };
                jm[(k, i * dim + d)] = u / s;
                jm[(k, j * dim + d)] = -u / s;
            }
            // Two sites of one node never share a pair, so the two halves never add.
            jm[(k, oi)] = 0.5 / s;
            jm[(k, oj)] = 0.5 / s;
        }
    }
    if let Some(p) = prior {
        for n in 0..nodes {
            r.push((x[off + n] - p.mean_m) / p.sigma_m);
            if let Some(jm) = jac.as_deref_mut() {
                jm[(t.len() + n, off + n)] = 1.0 / p.sigma_m;
            }
        }
    }
    r
}

/// Rows of the residual vector.
pub(super) fn rows(t: &PairTable, prior: Option<Prior>, sites: &Sites) -> usize {
    t.len() + if prior.is_some() { sites.nodes } else { 0 }
}

/// The normalised residual (fitted − target)/σ of every pair, weights aside.
fn normalised(t: &PairTable, x: &[f64], sites: &Sites, dim: usize) -> Vec<f64> {
    residuals(t, &vec![1.0; t.len()], None, x, sites, dim, None)
}

/// Normalised residuals `u` (in the σ the fit weighs by) in the standard errors' σ, given each
/// row's (σ_se/σ)²: the robust loss judges a residual against all the error a per-node fit
/// cannot explain, link term included, so its scale's floor of 1 is that σ.
pub(super) fn in_se_sigmas(u: Vec<f64>, ratios: impl Iterator<Item = f64>) -> Vec<f64> {
    u.into_iter().zip(ratios).map(|(u, v)| u / v.sqrt()).collect()
}

/// A finished fit in one dimension.
pub(super) struct Fit {
    pub x: Vec<f64>,
    pub prior: Option<Prior>,
    pub dim: usize,
    pub weights: Vec<f64>,
    pub iterations: usize,
    pub cost: f64,
    pub converged: bool,
    pub nlos_pairs: usize,
    pub nlos_kept: usize,
    /// The link term the fit ended with, m (`link_sigma_m`, or estimated).
    pub link_sigma_m: f64,
    /// The pair table with that link term, when it was estimated (otherwise the caller's).
    pub table: Option<PairTable>,
}

/// Fit the sites' positions in `dim` dimensions and the nodes' offsets: least squares from
/// `start` (positions site-major, then c·o; `None`: the classical-MDS positions and o = 0,
/// for a single layout), then iteratively reweighted by the robust loss, the link term
/// re-estimated at each step when `estimate_link_sigma` asks for it.
pub(super) fn fit(
    t: &PairTable,
    prior: Option<Prior>,
    sites: &Sites,
    dim: usize,
    cfg: &ColdStartConfig,
    start: Option<&[f64]>,
) -> Fit {
    let mut x = start.map_or_else(|| mds_start(t, sites, dim), <[f64]>::to_vec);
    let (base, screened, flagged) = screen(t, prior, sites, dim);
    let lm = LmConfig { max_iterations: cfg.max_iterations, tolerance: cfg.tolerance };
    let free = vec![true; x.len()];
    let mut weights = base.clone();
    let mut link_m = cfg.link_sigma_m;
    let mut table: Option<PairTable> = None;
    let mut summary = minimise(&mut x, &free, &lm, |x, jac| residuals(t, &weights, prior, x, sites, dim, jac));
    let mut iterations = summary.iterations;
    let steps = if cfg.loss != Loss::Squared || cfg.estimate_link_sigma { cfg.robust_iterations } else { 0 };
    for _ in 0..steps {
        let before = link_m;
        if cfg.estimate_link_sigma {
            let current = table.as_ref().unwrap_or(t);
            link_m = estimate_link_m(current, &weights, prior, (&x, sites, dim), cfg).unwrap_or(link_m);
            table.get_or_insert_with(|| t.clone()).set_link(link_m, cfg);
        }
        let tt = table.as_ref().unwrap_or(t);
        let u = in_se_sigmas(normalised(tt, &x, sites, dim), variance_ratios(tt));
        let next = if cfg.loss == Loss::Squared { base.clone() } else { reweight(cfg, &u, &base) };
        let change = next.iter().zip(&weights).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        weights = next;
        summary = minimise(&mut x, &free, &lm, |x, jac| residuals(tt, &weights, prior, x, sites, dim, jac));
        iterations += summary.iterations;
        if change < 1e-4 && (link_m - before).abs() <= 1e-4 * before.max(1e-3) {
            break;
        }
    }
    Fit {
        x,
        prior,
        dim,
        weights,
        iterations,
        cost: summary.cost,
        converged: summary.converged,
        nlos_pairs: if screened { flagged } else { 0 },
        nlos_kept: if screened { 0 } else { flagged },
        link_sigma_m: link_m,
        table,
    }
}

/// The classical-MDS positions of a single layout's raw ranges, and o = 0.
fn mds_start(t: &PairTable, sites: &Sites, dim: usize) -> Vec<f64> {
    let raw: Vec<(usize, usize, f64)> = (0..t.len()).map(|k| (t.i[k], t.j[k], t.raw_m[k])).collect();
    let mut x: Vec<f64> = super::classical_mds(sites.len(), &raw, dim).into_iter().flatten().collect();
    x.extend(std::iter::repeat_n(0.0, sites.nodes));
    x
}

/// Each pair's base weight (0: left out by the NLOS screen), whether the screen acts, and how
/// many pairs it flags: it leaves flagged pairs out only where the rest still determine the
/// fit and reach every site.
fn screen(t: &PairTable, prior: Option<Prior>, sites: &Sites, dim: usize) -> (Vec<f64>, bool, usize) {
    let flagged = t.flagged.iter().filter(|f| **f).count();
    let mut covered = vec![false; sites.len()];
    for k in (0..t.len()).filter(|&k| !t.flagged[k]) {
        covered[t.i[k]] = true;
        covered[t.j[k]] = true;
    }
    // Without a prior the pairs must fix positions and offsets; with one, the positions alone.
    let needed = if prior.is_some() { sites.unknowns(dim) - sites.nodes } else { sites.unknowns(dim) };
    let screened = flagged > 0 && t.len() - flagged > needed && covered.iter().all(|c| *c);
    (t.flagged.iter().map(|f| if screened && *f { 0.0 } else { 1.0 }).collect(), screened, flagged)
}

/// The link term σ_link (m) at which the weighted residuals match their degrees of freedom,
/// a method-of-moments (REML-like) estimate (`docs/cold-start.md`, "The link term from the
/// data"): Σ w e²/(σ²_ζ + σ²_link) + Σ prior rows² = dof · (mean weight in use), each pair's
/// σ floored at `sigma_floor_m` as in the fit. The mean weight takes out what the robust
/// loss's down-weighting alone removes. 0 when ζ's σ already explains the residuals; at most
/// 10 m. `None` when no degree of freedom is left.
fn estimate_link_m(
    t: &PairTable,
    weights: &[f64],
    prior: Option<Prior>,
    (x, sites, dim): (&[f64], &Sites, usize),
    cfg: &ColdStartConfig,
) -> Option<f64> {
    let used: Vec<usize> = (0..t.len()).filter(|&k| weights[k] > 0.0).collect();
    let priors = if prior.is_some() { sites.nodes } else { 0 };
    let dof = (used.len() + priors).checked_sub(sites.unknowns(dim)).filter(|&d| d > 0)?;
    let u = normalised(t, x, sites, dim);
    let e2: Vec<f64> = used.iter().map(|&k| (u[k] * t.sigma_m[k]).powi(2)).collect();
    let off = sites.len() * dim;
    let prior_part: f64 =
        prior.map_or(0.0, |p| (0..sites.nodes).map(|n| ((x[off + n] - p.mean_m) / p.sigma_m).powi(2)).sum());
    let mean_weight = used.iter().map(|&k| weights[k]).sum::<f64>() / used.len() as f64;
    let target = dof as f64 * mean_weight;
    let floor2 = cfg.sigma_floor_m * cfg.sigma_floor_m;
    let excess = |link_m: f64| {
        let l2 = link_m * link_m;
        used.iter().zip(&e2).map(|(&k, e2)| weights[k] * e2 / (t.zeta_var_m2[k] + l2).max(floor2)).sum::<f64>()
            + prior_part
            - target
    };
    if excess(0.0) <= 0.0 {
        return Some(0.0);
    }
    let (mut lo, mut hi) = (0.0, 10.0);
    if excess(hi) > 0.0 {
        return Some(hi);
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if excess(mid) > 0.0 { lo = mid } else { hi = mid }
    }
    Some(0.5 * (lo + hi))
}

/// The IRLS weights of normalised residuals `u`: `base` (0 leaves a row out) × the loss's
/// weight at u over a robust scale of the rows in use. The scale is never below 1, the model's
/// own σ: with few degrees of freedom the fit shrinks the residuals and their spread alone
/// would under-state it.
pub(super) fn reweight(cfg: &ColdStartConfig, u: &[f64], base: &[f64]) -> Vec<f64> {
    let scale = robust_scale(u, base);
    (0..u.len()).map(|k| base[k] * robust_weight(cfg, u[k] / scale)).collect()
}

/// 1.4826 × the median |u| of the rows in use (`base` > 0), never below 1.
pub(super) fn robust_scale(u: &[f64], base: &[f64]) -> f64 {
    let mut abs: Vec<f64> = (0..u.len()).filter(|&k| base[k] > 0.0).map(|k| u[k].abs()).collect();
    abs.sort_by(f64::total_cmp);
    (1.4826 * crate::metrics::quantile_sorted(&abs, 0.5)).max(1.0)
}

/// IRLS weight ψ(u)/u of the loss at a scaled residual u.
fn robust_weight(cfg: &ColdStartConfig, u: f64) -> f64 {
    let k = cfg.loss_scale;
    match cfg.loss {
        Loss::Squared => 1.0,
        Loss::Huber => {
            if u.abs() <= k {
                1.0
            } else {
                k / u.abs()
            }
        }
        Loss::Cauchy => 1.0 / (1.0 + (u / k).powi(2)),
    }
}

impl Fit {
    pub fn used_pairs(&self) -> usize {
        self.weights.iter().filter(|w| **w > 0.0).count()
    }

    /// Bayesian information criterion of this fit, its residuals weighted by `weights` (the
    /// same for both dimensions, so the two are compared on the same pairs).
    pub fn bic(&self, t: &PairTable, weights: &[f64], sites: &Sites) -> f64 {
        let u = normalised(t, &self.x, sites, self.dim);
        let m: f64 = weights.iter().sum();
        let rss: f64 = u.iter().zip(weights).map(|(r, w)| w * r * r).sum::<f64>().max(f64::MIN_POSITIVE);
        m * (rss / m).ln() + sites.unknowns(self.dim) as f64 * m.ln()
    }

    /// The result (positions per site, offsets per node); per-measurement residuals where the
    /// measurements are given (`per`).
    pub fn into_result(mut self, per: Option<&PerMeasurement>, t: &PairTable, sites: &Sites) -> ColdStartResult {
        let own = self.table.take();
        let t = own.as_ref().unwrap_or(t);
        let errors = standard_errors(t, &self, sites);
        let (dim, nodes) = (self.dim, sites.len());
        let off = nodes * dim;
        let u = normalised(t, &self.x, sites, dim);
        let fitted: Vec<f64> = (0..t.len()).map(|k| t.target_m[k] + u[k] * t.sigma_m[k]).collect();
        let (pair, target): (&[usize], &[f64]) = per.map_or((&[], &[]), |p| (&p.pair, &p.target_m));
        let residuals_m: Vec<f64> = pair.iter().zip(target).map(|(&p, t)| fitted[p] - t).collect();
        let residuals = residuals_m.iter().zip(pair).map(|(r, p)| r / t.sigma_m[*p]).collect();
        let links = (0..t.len())
            .map(|k| LinkFit {
                i: t.i[k],
                j: t.j[k],
                count: t.count[k],
                residual_m: u[k] * t.sigma_m[k],
                sigma_m: t.se_sigma_m[k],
                weight: self.weights[k],
                level_gap_db: t.gap_db[k],
                nlos: t.flagged[k] && self.weights[k] == 0.0,
            })
            .collect();
        ColdStartResult {
            offsets_std_s: errors.as_ref().map(|e| e.0.clone()),
            offsets_prior_share: errors.and_then(|e| e.1),
            link_sigma_m: self.link_sigma_m,
            offsets_s: self.x[off..].iter().map(|o| o / SPEED_OF_LIGHT_MPS).collect(),
            positions_m: (0..nodes).map(|i| self.x[i * dim..(i + 1) * dim].to_vec()).collect(),
            dim,
            residuals,
            residuals_m,
            links,
            nlos_pairs: self.nlos_pairs,
            nlos_kept: self.nlos_kept,
            iterations: self.iterations,
            cost: self.cost,
            converged: self.converged,
        }
    }
}

/// Standard errors of o at the fit (see `ColdStartResult::offsets_std_s`), per node: the
/// sandwich of `covariance`, each pair's ratio (σ_se/σ)²; and with a prior, the share of each
/// o's variance the prior holds (`ColdStartResult::offsets_prior_share`).
fn standard_errors(t: &PairTable, f: &Fit, sites: &Sites) -> Option<(Vec<f64>, Option<Vec<f64>>)> {
    let used = f.used_pairs();
    let nodes = sites.nodes;
    let priors = if f.prior.is_some() { nodes } else { 0 };
    let dof = (used + priors).checked_sub(sites.unknowns(f.dim)).filter(|&d| d > 0)?;
    let mut jac = Mat::<f64>::zeros(rows(t, f.prior, sites), f.x.len());
    let r = residuals(t, &f.weights, f.prior, &f.x, sites, f.dim, Some(&mut jac));
    let v: Vec<f64> = variance_ratios(t).chain(std::iter::repeat_n(1.0, priors)).collect();
    let cov = Covariance::new(jac.as_ref(), &r, &v, dof)?;
    let off = sites.len() * f.dim;
    let std = (0..nodes).map(|o| cov.sd(&[(off + o, 1.0)]) / SPEED_OF_LIGHT_MPS).collect();
    // The prior's row alone puts σ²_prior at o; A⁺ over it is the part the pairs leave.
    let share = f.prior.map(|p| (0..nodes).map(|o| cov.unscaled_var(off + o) / (p.sigma_m * p.sigma_m)).collect());
    Some((std, share))
}

/// Each pair's (σ_se/σ)²: its error's variance over what its weight assumes.
pub(super) fn variance_ratios(t: &PairTable) -> impl Iterator<Item = f64> + '_ {
    t.se_sigma_m.iter().zip(&t.sigma_m).map(|(se, s)| (se / s).powi(2))
}
