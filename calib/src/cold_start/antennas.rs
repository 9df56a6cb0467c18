//! The all-antenna cold start (`docs/cold-start.md`, "Every antenna"): the pair fit of eq. (9)
//! plus, for every frame a node heard, the stamps of its other antennas against its reference
//! antenna's. One clock stamps all of a node's antennas, so a difference has no clock in it:
//!
//! c·(t̂_a − t̂_ref) = ‖p_i − (p_j + R(ψ_j)·u_a)‖ − ‖p_i − p_j‖ + c·Δ_j,a + c·(ζ_a − ζ_ref),
//!
//! for a frame node i sent from its reference antenna at p_i and node j received, with u_a
//! antenna a's offset from the reference antenna in j's body frame, ψ_j j's heading and Δ_j,a
//! antenna a's own offset less the reference antenna's. Each node adds its heading and one Δ
//! per other antenna to the unknowns; the differences pin them, give every node a bearing to
//! every node it hears, and resolve the mirror image that ranges alone leave open.
//!
//! The offsets are per antenna: each antenna has its own TX and RX delay (the default hardware
//! spread draws them 1.2 ns apart, 36 cm), which a shared o per node cannot absorb. The
//! differences carry Δ only, not the reference antenna's o: they help o through the positions.

use super::covariance::Covariance;
use super::fit::{self, PairTable, Prior};
use super::{
    AntennaDifference, ColdMeasurement, ColdStartConfig, ColdStartError, ColdStartResult, Dimension, Loss,
    SPEED_OF_LIGHT_MPS,
};
use crate::lm::{LmConfig, minimise};
use crate::model::TrainedModel;
use faer::Mat;

/// Where the antennas sit on every node's body (the same on all nodes).
#[derive(Clone, Debug, PartialEq)]
pub struct AntennaLayout {
    /// x and y of each antenna in the body frame, m.
    pub antennas_m: Vec<[f64; 2]>,
    /// The antenna whose stamps range.
    pub reference: usize,
}

/// An all-antenna cold start's estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct AntennaColdStart {
    /// The reference antennas' o, positions and pair residuals, from the joint fit.
    /// `offsets_std_s` are the joint fit's.
    pub fit: ColdStartResult,
    /// Each node's heading in the positions' frame, rad, in [−π, π).
    pub headings_rad: Vec<f64>,
    /// Standard error of each heading, rad.
    pub headings_std_rad: Option<Vec<f64>>,
    /// Each node's o of each antenna, s (the reference antenna's is `fit.offsets_s`).
    pub antenna_offsets_s: Vec<Vec<f64>>,
    /// Standard error of each antenna's o, s.
    pub antenna_offsets_std_s: Option<Vec<Vec<f64>>>,
    /// Distinct (receiver, sender, antenna) rows fitted.
    pub difference_rows: usize,
    /// Rows left out with their link (the NLOS screen of the pair fit).
    pub difference_rows_screened: usize,
}

/// One row per (receiver, sender, antenna): its frames pooled.
struct DifferenceTable {
    rx: Vec<usize>,
    tx: Vec<usize>,
    antenna: Vec<usize>,
    /// Mean ζ-corrected stamp difference, m.
    target_m: Vec<f64>,
    /// σ the fit weighs by, m (`PairTable::sigma_m`).
    sigma_m: Vec<f64>,
    /// σ with the link term, m (`PairTable::se_sigma_m`).
    se_sigma_m: Vec<f64>,
}

/// Where the unknowns sit in x: positions (2 per node), c·o, headings, then c·Δ per node and
/// non-reference antenna.
#[derive(Clone, Copy)]
struct Layout {
    nodes: usize,
    antennas: usize,
    reference: usize,
}

impl Layout {
    fn o(&self, n: usize) -> usize {
        2 * self.nodes + n
    }
    fn heading(&self, n: usize) -> usize {
        3 * self.nodes + n
    }
    /// Δ of antenna `a` (≠ reference) of node `n`.
    fn delta(&self, n: usize, a: usize) -> usize {
        let slot = if a > self.reference { a - 1 } else { a };
        4 * self.nodes + n * (self.antennas - 1) + slot
    }
    fn len(&self) -> usize {
        4 * self.nodes + self.nodes * (self.antennas - 1)
    }
}

/// Estimate the new nodes' positions, headings and every antenna's o from the pair
/// measurements (as [`super::cold_start`]) and the antenna differences.
///
/// The fit is planar (headings are yaws): `cfg.dim` must be [`Dimension::Two`].
///
/// Returns an error if the pair measurements would be refused by [`super::cold_start`], the
/// layout has fewer than two antennas or a non-finite offset, a difference names a node,
/// antenna or value out of range, some node's antenna has differences from fewer than two
/// senders (its heading and Δ would not be determined), or ζ cannot be evaluated.
pub fn cold_start_antennas(
    model: &TrainedModel,
    nodes: usize,
    data: &[ColdMeasurement],
    differences: &[AntennaDifference],
    layout: &AntennaLayout,
    cfg: &ColdStartConfig,
) -> Result<AntennaColdStart, ColdStartError> {
    if !(4..=256).contains(&nodes) {
        return Err(ColdStartError::Nodes(nodes));
    }
    if cfg.dim != Dimension::Two {
        return Err(ColdStartError::AntennasPlanar(cfg.dim));
    }
    check_layout(layout)?;
    let at = Layout { nodes, antennas: layout.antennas_m.len(), reference: layout.reference };
    check_differences(differences, nodes, layout)?;
    let per = fit::prepare(model, nodes, data)?;
    let table = fit::PairTable::new(&per, data, cfg);
    super::determined(&table, nodes, 2)?;
    let prior = cfg.offset_prior_scale.and_then(|k| Prior::from_population(&model.node_offsets_s, k));
    let pairs = fit::fit(&table, prior, &fit::Sites::single(nodes), 2, cfg, None);
    // The joint fit's pair rows keep the pair fit's link term (estimated, with
    // `estimate_link_sigma`); the difference rows keep `link_sigma_m`.
    let table = pairs.table.clone().unwrap_or(table);
    let diffs = pool(model, differences, cfg)?;
    // A difference row goes with its link: the pair fit's NLOS screen leaves both out.
    let links: Vec<(usize, usize)> = (0..table.len()).map(|k| (table.i[k], table.j[k])).collect();
    let screened = |rx: usize, tx: usize| {
        let key = (rx.min(tx), rx.max(tx));
        links.binary_search(&key).is_ok_and(|k| pairs.weights[k] == 0.0)
    };
    let diff_base: Vec<f64> =
        (0..diffs.rx.len()).map(|k| if screened(diffs.rx[k], diffs.tx[k]) { 0.0 } else { 1.0 }).collect();
    let pair_base: Vec<f64> = pairs.weights.iter().map(|w| if *w > 0.0 { 1.0 } else { 0.0 }).collect();
    let offsets_m = &layout_offsets(layout);
    let x0 = start(&pairs.x, &diffs, &diff_base, offsets_m, at);
    let problem = Problem { pairs: &table, diffs: &diffs, offsets_m, prior, at };
    let solved = solve(&problem, x0, &pair_base, &diff_base, cfg);
    let std = problem.standard_errors(&solved);
    let mut pair_fit = pairs;
    pair_fit.x = solved.x[..3 * nodes].to_vec();
    pair_fit.weights = solved.pair_weights.clone();
    (pair_fit.iterations, pair_fit.cost, pair_fit.converged) =
        (pair_fit.iterations + solved.iterations, solved.cost, solved.converged);
    let mut result = pair_fit.into_result(Some(&per), &table, &fit::Sites::single(nodes));
    let c = SPEED_OF_LIGHT_MPS;
    result.offsets_std_s = std.as_ref().map(|s| (0..nodes).map(|n| s.sd(&[(at.o(n), 1.0)]) / c).collect());
    let antenna_offset = |x: &[f64], n: usize, a: usize| match a == at.reference {
        true => x[at.o(n)],
        false => x[at.o(n)] + x[at.delta(n, a)],
    };
    Ok(AntennaColdStart {
        headings_rad: (0..nodes).map(|n| wrap(solved.x[at.heading(n)])).collect(),
        headings_std_rad: std.as_ref().map(|s| (0..nodes).map(|n| s.sd(&[(at.heading(n), 1.0)])).collect()),
        antenna_offsets_s: (0..nodes)
            .map(|n| (0..at.antennas).map(|a| antenna_offset(&solved.x, n, a) / c).collect())
            .collect(),
        antenna_offsets_std_s: std.as_ref().map(|s| {
            (0..nodes)
                .map(|n| {
                    (0..at.antennas)
                        .map(|a| match a == at.reference {
                            true => s.sd(&[(at.o(n), 1.0)]) / c,
                            false => s.sd(&[(at.o(n), 1.0), (at.delta(n, a), 1.0)]) / c,
                        })
                        .collect()
                })
                .collect()
        }),
        difference_rows: diff_base.iter().filter(|b| **b > 0.0).count(),
        difference_rows_screened: diff_base.iter().filter(|b| **b == 0.0).count(),
        fit: result,
    })
}

/// An angle in [−π, π).
fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// Returns an error if the layout has fewer than two antennas, a non-finite offset, or its
/// reference antenna is not one of them.
fn check_layout(layout: &AntennaLayout) -> Result<(), ColdStartError> {
    let bad = |message: String| Err(ColdStartError::AntennaLayout(message));
    if layout.antennas_m.len() < 2 {
        return bad(format!("{} antennas: the all-antenna fit needs at least 2", layout.antennas_m.len()));
    }
    if layout.reference >= layout.antennas_m.len() {
        return bad(format!("reference antenna {} of {}", layout.reference, layout.antennas_m.len()));
    }
    if let Some(a) = layout.antennas_m.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
        return bad(format!("antenna {a}'s offset is not finite"));
    }
    Ok(())
}

/// Returns an error if a difference names a node or antenna out of range or a non-finite
/// stamp difference, or some node's non-reference antenna has differences from fewer than two
/// senders.
fn check_differences(d: &[AntennaDifference], nodes: usize, layout: &AntennaLayout) -> Result<(), ColdStartError> {
    let antennas = layout.antennas_m.len();
    for (index, x) in d.iter().enumerate() {
        let bad = |message: String| Err(ColdStartError::AntennaDifference { index, message });
        if x.rx >= nodes || x.tx >= nodes || x.rx == x.tx {
            return bad(format!("({}, {}) is not two distinct nodes below {nodes}", x.rx, x.tx));
        }
        if x.antenna >= antennas || x.antenna == layout.reference {
            return bad(format!("antenna {} is not a non-reference antenna of {antennas}", x.antenna));
        }
        if !x.stamp_difference_s.is_finite() {
            return bad("stamp difference is not finite".into());
        }
    }
    // Distinct senders per (node, antenna), counted in one sorted pass.
    let mut heard: Vec<(usize, usize, usize)> = d.iter().map(|x| (x.rx, x.antenna, x.tx)).collect();
    heard.sort_unstable();
    heard.dedup();
    let mut senders = vec![0usize; nodes * antennas];
    for (rx, antenna, _) in heard {
        senders[rx * antennas + antenna] += 1;
    }
    for node in 0..nodes {
        for antenna in (0..antennas).filter(|&a| a != layout.reference) {
            let count = senders[node * antennas + antenna];
            if count < 2 {
                return Err(ColdStartError::AntennaUnobserved { node, antenna, senders: count });
            }
        }
    }
    Ok(())
}

/// Each antenna's offset from the reference antenna in the body frame, m.
fn layout_offsets(layout: &AntennaLayout) -> Vec<[f64; 2]> {
    let r = layout.antennas_m[layout.reference];
    layout.antennas_m.iter().map(|p| [p[0] - r[0], p[1] - r[1]]).collect()
}

/// The differences pooled per (receiver, sender, antenna), ζ-corrected, with their σ: ζ's
/// noise of both stamps averages over the frames, its bias uncertainty and the link term
/// (`link_sigma_m`, the row's own static multipath) do not.
fn pool(
    model: &TrainedModel,
    d: &[AntennaDifference],
    cfg: &ColdStartConfig,
) -> Result<DifferenceTable, ColdStartError> {
    let rows: Vec<Vec<f64>> =
        d.iter().flat_map(|x| [x.features_antenna.clone(), x.features_reference.clone()]).collect();
    let z = model.predict(&rows)?;
    let c = SPEED_OF_LIGHT_MPS;
    let key = |x: &AntennaDifference| (x.rx, x.tx, x.antenna);
    let mut keys: Vec<(usize, usize, usize)> = d.iter().map(key).collect();
    keys.sort_unstable();
    keys.dedup();
    let n = keys.len();
    let (mut sum_m, mut noise_m2, mut bias_m2, mut count) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0usize; n]);
    for (k, x) in d.iter().enumerate() {
        // `keys` holds every difference's key (made from the same data): the first key not
        // below it is its own.
        let r = keys.partition_point(|k| *k < key(x));
        let (a, b) = (z[2 * k], z[2 * k + 1]);
        sum_m[r] += c * (x.stamp_difference_s - (a.mean_s - b.mean_s));
        noise_m2[r] += c * c * ((a.var_s2 - a.bias_var_s2) + (b.var_s2 - b.bias_var_s2)).max(0.0);
        bias_m2[r] += c * c * (a.bias_var_s2 + b.bias_var_s2);
        count[r] += 1;
    }
    let sigma = |r: usize, link_m: f64| {
        let m = count[r] as f64;
        crate::metrics::link_variance_m2(noise_m2[r], bias_m2[r], m, link_m).sqrt().max(cfg.sigma_floor_m)
    };
    let weighed_link_m = if cfg.link_in_weights { cfg.link_sigma_m } else { 0.0 };
    Ok(DifferenceTable {
        rx: keys.iter().map(|k| k.0).collect(),
        tx: keys.iter().map(|k| k.1).collect(),
        antenna: keys.iter().map(|k| k.2).collect(),
        target_m: (0..n).map(|r| sum_m[r] / count[r] as f64).collect(),
        sigma_m: (0..n).map(|r| sigma(r, weighed_link_m)).collect(),
        se_sigma_m: (0..n).map(|r| sigma(r, cfg.link_sigma_m)).collect(),
    })
}

/// The geometric part of a difference row and its derivatives: the range from the sender to
/// the receiver's antenna less that to its reference antenna, with ∂/∂p_rx (the sender's is
/// its negative) and ∂/∂ψ_rx.
fn difference_geometry(p_tx: [f64; 2], p_rx: [f64; 2], heading: f64, u: [f64; 2]) -> (f64, [f64; 2], f64) {
    let (s, c) = heading.sin_cos();
    let ru = [c * u[0] - s * u[1], s * u[0] + c * u[1]];
    let dru = [-s * u[0] - c * u[1], c * u[0] - s * u[1]];
    let to_a = [p_tx[0] - (p_rx[0] + ru[0]), p_tx[1] - (p_rx[1] + ru[1])];
    let to_ref = [p_tx[0] - p_rx[0], p_tx[1] - p_rx[1]];
    let (da, dr) = (to_a[0].hypot(to_a[1]), to_ref[0].hypot(to_ref[1]));
    let ea = if da > 0.0 { [to_a[0] / da, to_a[1] / da] } else { [0.0; 2] };
    let er = if dr > 0.0 { [to_ref[0] / dr, to_ref[1] / dr] } else { [0.0; 2] };
    // ∂‖p_tx − p_rx − R u‖/∂p_rx = −e_a; of ‖p_tx − p_rx‖, −e_ref.
    let d_rx = [er[0] - ea[0], er[1] - ea[1]];
    let d_heading = -(ea[0] * dru[0] + ea[1] * dru[1]);
    (da - dr, d_rx, d_heading)
}

/// Headings, Δ and the mirror image from the pair fit's positions: per node, the heading on
/// a 5° grid whose differences, each antenna's mean removed (that mean is its Δ), fit best;
/// the pair fit's positions or their mirror image, whichever fits the differences better.
fn start(pair_x: &[f64], d: &DifferenceTable, base: &[f64], offsets_m: &[[f64; 2]], at: Layout) -> Vec<f64> {
    let n = at.nodes;
    // Each node's rows per antenna, in table order.
    let mut rows_of = vec![vec![Vec::new(); at.antennas]; n];
    for k in 0..d.rx.len() {
        rows_of[d.rx[k]][d.antenna[k]].push(k);
    }
    // The pair fit's positions and their mirror image, each with its headings and Δ.
    let [plain, mirrored] = [false, true].map(|mirror| {
        let mut x = vec![0.0; at.len()];
        x[..3 * n].copy_from_slice(&pair_x[..3 * n]);
        if mirror {
            (0..n).for_each(|k| x[2 * k] = -x[2 * k]);
        }
        let mut total = 0.0;
        for node in 0..n {
            let mut node_best = (f64::INFINITY, 0.0);
            for step in 0..72 {
                let heading = step as f64 * std::f64::consts::TAU / 72.0;
                let (cost, _) = heading_cost(&x, d, base, offsets_m, at, (node, &rows_of[node]), heading);
                if cost < node_best.0 {
                    node_best = (cost, heading);
                }
            }
            total += node_best.0;
            x[at.heading(node)] = node_best.1;
            let (_, deltas) = heading_cost(&x, d, base, offsets_m, at, (node, &rows_of[node]), node_best.1);
            for (a, delta) in deltas {
                x[at.delta(node, a)] = delta;
            }
        }
        (total, x)
    });
    if mirrored.0 < plain.0 { mirrored.1 } else { plain.1 }
}

/// The weighted squared residuals of one node's difference rows at `heading`, each antenna's
/// weighted mean residual removed, and those means (the Δ that fit best). `node` comes with
/// its rows per antenna.
fn heading_cost(
    x: &[f64],
    d: &DifferenceTable,
    base: &[f64],
    offsets_m: &[[f64; 2]],
    at: Layout,
    (node, rows_of): (usize, &[Vec<usize>]),
    heading: f64,
) -> (f64, Vec<(usize, f64)>) {
    let mut cost = 0.0;
    let mut deltas = Vec::new();
    for a in (0..at.antennas).filter(|&a| a != at.reference) {
        let rows: Vec<(f64, f64)> = rows_of[a]
            .iter()
            .map(|&k| {
                let (tx, rx) = ([x[2 * d.tx[k]], x[2 * d.tx[k] + 1]], [x[2 * node], x[2 * node + 1]]);
                let (g, _, _) = difference_geometry(tx, rx, heading, offsets_m[a]);
                // A screened row counts with a small weight so a node whose links are all
                // screened still gets a heading.
                let w = base[k].max(1e-6) / (d.sigma_m[k] * d.sigma_m[k]);
                (d.target_m[k] - g, w)
            })
            .collect();
        let w: f64 = rows.iter().map(|r| r.1).sum();
        let mean = rows.iter().map(|r| r.0 * r.1).sum::<f64>() / w.max(f64::MIN_POSITIVE);
        cost += rows.iter().map(|r| r.1 * (r.0 - mean).powi(2)).sum::<f64>();
        deltas.push((a, mean));
    }
    (cost, deltas)
}

/// The joint least-squares problem.
struct Problem<'a> {
    pairs: &'a PairTable,
    diffs: &'a DifferenceTable,
    offsets_m: &'a [[f64; 2]],
    prior: Option<Prior>,
    at: Layout,
}

/// A finished joint fit.
struct Solved {
    x: Vec<f64>,
    pair_weights: Vec<f64>,
    diff_weights: Vec<f64>,
    iterations: usize,
    cost: f64,
    converged: bool,
}

impl Problem<'_> {
    fn rows(&self) -> usize {
        self.pairs.len() + self.diffs.rx.len() + if self.prior.is_some() { self.at.nodes } else { 0 }
    }

    /// Rows: per pair √w·(‖p_i − p_j‖ + (o_i + o_j)/2 − t̄)/σ; per difference row
    /// √w·(geometry + Δ − t̄)/σ; with a prior, (o_n − μ)/σ_o per node.
    fn residuals(&self, x: &[f64], pw: &[f64], dw: &[f64], jac: Option<&mut Mat<f64>>) -> Vec<f64> {
        let at = self.at;
        let n = at.nodes;
        let mut r = Vec::with_capacity(self.rows());
        let mut jac = jac;
        if let Some(j) = jac.as_deref_mut() {
            j.fill(0.0);
        }
        let t = self.pairs;
        for k in 0..t.len() {
            let (i, j) = (t.i[k], t.j[k]);
            let s = t.sigma_m[k] / pw[k].sqrt();
            if !s.is_finite() {
                r.push(0.0);
                continue;
            }
            let diff = [x[2 * i] - x[2 * j], x[2 * i + 1] - x[2 * j + 1]];
            let dist = diff[0].hypot(diff[1]);
            r.push((dist + 0.5 * (x[at.o(i)] + x[at.o(j)]) - t.target_m[k]) / s);
            if let Some(jm) = jac.as_deref_mut() {
                for d in 0..2 {
                    let u = if dist > 0.0 { diff[d] / dist } else { 0.0 };
                    jm[(k, 2 * i + d)] = u / s;
                    jm[(k, 2 * j + d)] = -u / s;
                }
                jm[(k, at.o(i))] = 0.5 / s;
                jm[(k, at.o(j))] = 0.5 / s;
            }
        }
        let d = self.diffs;
        for k in 0..d.rx.len() {
            let row = t.len() + k;
            let (rx, tx, a) = (d.rx[k], d.tx[k], d.antenna[k]);
            let s = d.sigma_m[k] / dw[k].sqrt();
            if !s.is_finite() {
                r.push(0.0);
                continue;
            }
            let (p_tx, p_rx) = ([x[2 * tx], x[2 * tx + 1]], [x[2 * rx], x[2 * rx + 1]]);
            let (g, d_rx, d_heading) = difference_geometry(p_tx, p_rx, x[at.heading(rx)], self.offsets_m[a]);
            r.push((g + x[at.delta(rx, a)] - d.target_m[k]) / s);
            if let Some(jm) = jac.as_deref_mut() {
                for c in 0..2 {
                    jm[(row, 2 * rx + c)] = d_rx[c] / s;
                    jm[(row, 2 * tx + c)] = -d_rx[c] / s;
                }
                jm[(row, at.heading(rx))] = d_heading / s;
                jm[(row, at.delta(rx, a))] = 1.0 / s;
            }
        }
        if let Some(p) = self.prior {
            let first = t.len() + d.rx.len();
            for node in 0..n {
                r.push((x[at.o(node)] - p.mean_m) / p.sigma_m);
                if let Some(jm) = jac.as_deref_mut() {
                    jm[(first + node, at.o(node))] = 1.0 / p.sigma_m;
                }
            }
        }
        r
    }

    /// The covariance at the fit (`covariance`: the sandwich, each row's ratio (σ_se/σ)²; the
    /// pseudo-inverse drops the rigid motions, a translation and a rotation of positions and
    /// headings together); `None` when no degree of freedom is left.
    fn standard_errors(&self, f: &Solved) -> Option<Covariance> {
        let used = f.pair_weights.iter().chain(&f.diff_weights).filter(|w| **w > 0.0).count();
        let priors = if self.prior.is_some() { self.at.nodes } else { 0 };
        let dof = (used + priors).checked_sub(self.at.len() - 3).filter(|&d| d > 0)?;
        let mut jac = Mat::<f64>::zeros(self.rows(), self.at.len());
        let r = self.residuals(&f.x, &f.pair_weights, &f.diff_weights, Some(&mut jac));
        let v: Vec<f64> = self.variance_ratios().chain(std::iter::repeat_n(1.0, priors)).collect();
        Covariance::new(jac.as_ref(), &r, &v, dof)
    }

    /// Each pair's and then each difference row's (σ_se/σ)².
    fn variance_ratios(&self) -> impl Iterator<Item = f64> + '_ {
        let d = self.diffs;
        fit::variance_ratios(self.pairs).chain(d.se_sigma_m.iter().zip(&d.sigma_m).map(|(se, s)| (se / s).powi(2)))
    }
}

/// Least squares from `x`, then iteratively reweighted by the robust loss, each kind of row
/// (pairs, differences) on its own robust scale.
fn solve(p: &Problem, mut x: Vec<f64>, pair_base: &[f64], diff_base: &[f64], cfg: &ColdStartConfig) -> Solved {
    let lm = LmConfig { max_iterations: cfg.max_iterations, tolerance: cfg.tolerance };
    let free = vec![true; x.len()];
    let (mut pw, mut dw) = (pair_base.to_vec(), diff_base.to_vec());
    let mut summary = minimise(&mut x, &free, &lm, |x, jac| p.residuals(x, &pw, &dw, jac));
    let mut iterations = summary.iterations;
    if cfg.loss != Loss::Squared {
        let np = p.pairs.len();
        for _ in 0..cfg.robust_iterations {
            let u = p.residuals(&x, &vec![1.0; np], &vec![1.0; diff_base.len()], None);
            let u = fit::in_se_sigmas(u, p.variance_ratios());
            let (up, ud) = (&u[..np], &u[np..np + diff_base.len()]);
            // Each kind's σ is the larger of its model's and what its own residuals show: where
            // the antennas' patterns add a bearing-dependent delay the differences' σ does not
            // know, their robust scale grows and their weight falls by its square.
            let (sp, sd) = (fit::robust_scale(up, pair_base), fit::robust_scale(ud, diff_base));
            let next_p: Vec<f64> = fit::reweight(cfg, up, pair_base).iter().map(|w| w / (sp * sp)).collect();
            let next_d: Vec<f64> = fit::reweight(cfg, ud, diff_base).iter().map(|w| w / (sd * sd)).collect();
            let change =
                next_p.iter().chain(&next_d).zip(pw.iter().chain(&dw)).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            (pw, dw) = (next_p, next_d);
            summary = minimise(&mut x, &free, &lm, |x, jac| p.residuals(x, &pw, &dw, jac));
            iterations += summary.iterations;
            if change < 1e-4 {
                break;
            }
        }
    }
    Solved { x, pair_weights: pw, diff_weights: dw, iterations, cost: summary.cost, converged: summary.converged }
}

#[cfg(all(test, feature = "train"))]
mod tests;
