//! Cold start (eq. 9): new nodes, ζ inherited from a trained model, positions unknown but
//! fixed. Minimise Σ_{i<j} [‖p_i − p_j‖/c + ΔT_ij − T̂_ij]² / σ²_ij over positions and o, with
//! ΔT_ij = (ζ(P_j^(i)) + ζ(P_i^(j)) + o_i + o_j)/2 and σ²_ij = (σ²_b(P_j^(i)) + σ²_b(P_i^(j)))/4
//! (uwb-facts §1), from o = 0 and positions by classical MDS of the raw ranges, by
//! Levenberg–Marquardt. Internally in metres (times × c).

use crate::gp::GpError;
use crate::gp::linalg::{product, symmetric_eigen};
use crate::lm::{LmConfig, minimise};
use crate::model::TrainedModel;
use faer::Mat;
use serde::{Deserialize, Serialize};

pub const SPEED_OF_LIGHT_MPS: f64 = 299_792_458.0;

/// One raw ToF estimate between two new nodes with the features of its two ToAs.
#[derive(Clone, Debug, PartialEq)]
pub struct ColdMeasurement {
    pub i: usize,
    pub j: usize,
    /// The uncalibrated ToF estimate T̂_ij, s.
    pub tof_s: f64,
    /// Features of the ToA node i received (from j), and of the one node j received.
    pub features_a: Vec<f64>,
    pub features_c: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColdStartConfig {
    /// 2 or 3.
    pub dim: usize,
    pub max_iterations: usize,
    /// Stop when the cost improves by less than this fraction.
    pub tolerance: f64,
    /// Lower bound on σ_ij, m: keeps a confident model from giving one pair all the weight.
    pub sigma_floor_m: f64,
}

impl Default for ColdStartConfig {
    fn default() -> Self {
        ColdStartConfig { dim: 2, max_iterations: 200, tolerance: 1e-12, sigma_floor_m: 0.01 }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct ColdStartResult {
    /// o per node, s.
    pub offsets_s: Vec<f64>,
    /// Positions in an arbitrary frame (fix it with anchors or an alignment), m.
    pub positions_m: Vec<Vec<f64>>,
    /// Weighted residual per measurement after the fit (dimensionless) and unweighted, m.
    pub residuals: Vec<f64>,
    pub residuals_m: Vec<f64>,
    pub iterations: usize,
    pub cost: f64,
    pub converged: bool,
    /// Standard error of each o, s: from the fit's Jacobian with one residual per pair (each
    /// pair's mean), scaled by the residual variance left over pairs − unknowns degrees of
    /// freedom. Per-pair means because a link's own bias does not average out over periods.
    /// `None` when no degree of freedom is left.
    pub offsets_std_s: Option<Vec<f64>>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ColdStartError {
    #[error("cold start needs 4 to 256 nodes, got {0}")]
    Nodes(usize),
    #[error("dimension must be 2 or 3, got {0}")]
    Dim(usize),
    #[error("measurement {index}: {message}")]
    Measurement { index: usize, message: String },
    #[error("node {0} takes part in no measurement")]
    Unobserved(usize),
    #[error(
        "{pairs} measured pairs cannot fix {unknowns} unknowns ({nodes} nodes in {dim}-D: positions up to a rigid motion, plus one o each); eq. (9) needs more pairs than unknowns: at least 7 nodes in 2-D, 8 in 3-D, all pairs measured"
    )]
    Underdetermined { pairs: usize, unknowns: usize, nodes: usize, dim: usize },
    #[error(transparent)]
    Gp(#[from] GpError),
}

/// The fixed part of each residual: what ζ says and how sure it is, in metres.
#[derive(Clone, Debug)]
pub struct Prepared {
    pub i: Vec<usize>,
    pub j: Vec<usize>,
    /// c · (T̂ − (μ_a + μ_c)/2).
    pub target_m: Vec<f64>,
    pub sigma_m: Vec<f64>,
}

pub fn prepare(
    model: &TrainedModel,
    nodes: usize,
    data: &[ColdMeasurement],
    cfg: &ColdStartConfig,
) -> Result<Prepared, ColdStartError> {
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
    }
    let rows: Vec<Vec<f64>> = data.iter().flat_map(|d| [d.features_a.clone(), d.features_c.clone()]).collect();
    let z = model.predict(&rows)?;
    let c = SPEED_OF_LIGHT_MPS;
    let mut p = Prepared { i: Vec::new(), j: Vec::new(), target_m: Vec::new(), sigma_m: Vec::new() };
    for (k, d) in data.iter().enumerate() {
        let (a, b) = (z[2 * k], z[2 * k + 1]);
        p.i.push(d.i);
        p.j.push(d.j);
        p.target_m.push(c * (d.tof_s - 0.5 * (a.mean_s + b.mean_s)));
        p.sigma_m.push((c * (0.25 * (a.bias_var_s2 + b.bias_var_s2)).sqrt()).max(cfg.sigma_floor_m));
    }
    Ok(p)
}

/// Weighted residuals r and, optionally, their Jacobian (rows: measurements; columns: the
/// positions node-major, then o in metres).
pub fn residuals(p: &Prepared, x: &[f64], nodes: usize, dim: usize, jac: Option<&mut Mat<f64>>) -> Vec<f64> {
    let off = nodes * dim;
    let mut r = Vec::with_capacity(p.i.len());
    let mut jac = jac;
    for k in 0..p.i.len() {
        let (i, j) = (p.i[k], p.j[k]);
        let diff: Vec<f64> = (0..dim).map(|d| x[i * dim + d] - x[j * dim + d]).collect();
        let dist = diff.iter().map(|v| v * v).sum::<f64>().sqrt();
        let s = p.sigma_m[k];
        r.push((dist + 0.5 * (x[off + i] + x[off + j]) - p.target_m[k]) / s);
        if let Some(jm) = jac.as_deref_mut() {
            for d in 0..dim {
                let u = if dist > 0.0 { diff[d] / dist } else { 0.0 };
                jm[(k, i * dim + d)] = u / s;
                jm[(k, j * dim + d)] = -u / s;
            }
            jm[(k, off + i)] = 0.5 / s;
            jm[(k, off + j)] = 0.5 / s;
        }
    }
    r
}

/// Classical MDS of a (possibly incomplete) distance table: double-centred squared
/// distances, top `dim` eigenvectors scaled by √λ. Missing pairs take the mean distance.
pub fn classical_mds(nodes: usize, pairs: &[(usize, usize, f64)], dim: usize) -> Vec<Vec<f64>> {
    let mut sum = vec![vec![0.0; nodes]; nodes];
    let mut count = vec![vec![0usize; nodes]; nodes];
    for &(i, j, d) in pairs {
        sum[i][j] += d;
        sum[j][i] += d;
        count[i][j] += 1;
        count[j][i] += 1;
    }
    let known: Vec<f64> = pairs.iter().map(|p| p.2).collect();
    let fill = known.iter().sum::<f64>() / known.len().max(1) as f64;
    let d2 = Mat::from_fn(nodes, nodes, |i, j| {
        if i == j {
            0.0
        } else if count[i][j] > 0 {
            (sum[i][j] / count[i][j] as f64).powi(2)
        } else {
            fill * fill
        }
    });
    let n = nodes as f64;
    let row: Vec<f64> = (0..nodes).map(|i| (0..nodes).map(|j| d2[(i, j)]).sum::<f64>() / n).collect();
    let all = row.iter().sum::<f64>() / n;
    let b = Mat::from_fn(nodes, nodes, |i, j| -0.5 * (d2[(i, j)] - row[i] - row[j] + all));
    let mut out = vec![vec![0.0; dim]; nodes];
    if let Some((vals, vecs)) = symmetric_eigen(b.as_ref()) {
        // Eigenvalues ascend: take the last `dim`.
        for d in 0..dim.min(nodes) {
            let col = nodes - 1 - d;
            let lambda = vals[col].max(0.0).sqrt();
            for i in 0..nodes {
                out[i][d] = vecs[(i, col)] * lambda;
            }
        }
    }
    out
}

/// Standard errors of o at the solution `x` (see `ColdStartResult::offsets_std_s`): the
/// Gauss–Newton covariance s²·(JᵀJ)⁺ of the pair-mean problem, the pseudo-inverse dropping
/// the rigid-motion directions (which leave every o unchanged).
fn offset_standard_errors(
    p: &Prepared,
    x: &[f64],
    nodes: usize,
    dim: usize,
    pairs: &[(usize, usize)],
    unknowns: usize,
) -> Option<Vec<f64>> {
    let dof = pairs.len().checked_sub(unknowns).filter(|&d| d > 0)?;
    // Each pair's mean target (metres); the Jacobian rows are the unweighted ones.
    let mut sum = vec![0.0; pairs.len()];
    let mut count = vec![0usize; pairs.len()];
    for k in 0..p.i.len() {
        let key = (p.i[k].min(p.j[k]), p.i[k].max(p.j[k]));
        let at = pairs.binary_search(&key).ok()?;
        sum[at] += p.target_m[k];
        count[at] += 1;
    }
    let mean = Prepared {
        i: pairs.iter().map(|q| q.0).collect(),
        j: pairs.iter().map(|q| q.1).collect(),
        target_m: sum.iter().zip(&count).map(|(s, c)| s / *c as f64).collect(),
        sigma_m: vec![1.0; pairs.len()],
    };
    let n = x.len();
    let mut jac = Mat::<f64>::zeros(pairs.len(), n);
    let r = residuals(&mean, x, nodes, dim, Some(&mut jac));
    let s2 = r.iter().map(|v| v * v).sum::<f64>() / dof as f64;
    let jtj = product(jac.transpose(), jac.as_ref());
    let (vals, vecs) = symmetric_eigen(jtj.as_ref())?;
    let largest = (0..n).map(|k| vals[k]).fold(0.0, f64::max);
    let off = nodes * dim;
    let std = (0..nodes)
        .map(|o| {
            let var: f64 =
                (0..n).filter(|&k| vals[k] > 1e-9 * largest).map(|k| vecs[(off + o, k)].powi(2) / vals[k]).sum();
            (s2 * var).sqrt() / SPEED_OF_LIGHT_MPS
        })
        .collect();
    Some(std)
}

/// Cold start `nodes` new nodes from raw ToF estimates between them.
pub fn cold_start(
    model: &TrainedModel,
    nodes: usize,
    data: &[ColdMeasurement],
    cfg: &ColdStartConfig,
) -> Result<ColdStartResult, ColdStartError> {
    if !(4..=256).contains(&nodes) {
        return Err(ColdStartError::Nodes(nodes));
    }
    if cfg.dim != 2 && cfg.dim != 3 {
        return Err(ColdStartError::Dim(cfg.dim));
    }
    let p = prepare(model, nodes, data, cfg)?;
    let mut seen = vec![false; nodes];
    for d in data {
        seen[d.i] = true;
        seen[d.j] = true;
    }
    if let Some(k) = seen.iter().position(|s| !s) {
        return Err(ColdStartError::Unobserved(k));
    }
    let dim = cfg.dim;
    // Ranges fix positions only up to a rigid motion (dim(dim+1)/2 freedoms), and each node
    // adds its o: with no more distinct pairs than that, every range fits exactly whatever
    // the offsets (e.g. 6 nodes in 2-D: 15 pairs, 15 unknowns) and o is not determined.
    let mut pairs: Vec<(usize, usize)> = data.iter().map(|d| (d.i.min(d.j), d.i.max(d.j))).collect();
    pairs.sort_unstable();
    pairs.dedup();
    let unknowns = nodes * dim - dim * (dim + 1) / 2 + nodes;
    if pairs.len() <= unknowns {
        return Err(ColdStartError::Underdetermined { pairs: pairs.len(), unknowns, nodes, dim });
    }
    let raw: Vec<(usize, usize, f64)> = data.iter().map(|d| (d.i, d.j, d.tof_s * SPEED_OF_LIGHT_MPS)).collect();
    let start = classical_mds(nodes, &raw, dim);
    let mut x: Vec<f64> = start.iter().flatten().copied().collect();
    x.extend(std::iter::repeat_n(0.0, nodes));
    let lm = LmConfig { max_iterations: cfg.max_iterations, tolerance: cfg.tolerance };
    let free = vec![true; x.len()];
    let s = minimise(&mut x, &free, &lm, |x, jac| residuals(&p, x, nodes, dim, jac));
    let (iterations, cost, converged) = (s.iterations, s.cost, s.converged);
    let r = residuals(&p, &x, nodes, dim, None);
    let residuals_m = r.iter().zip(&p.sigma_m).map(|(r, s)| r * s).collect();
    let off = nodes * dim;
    let offsets_std_s = offset_standard_errors(&p, &x, nodes, dim, &pairs, unknowns);
    Ok(ColdStartResult {
        offsets_std_s,
        offsets_s: x[off..].iter().map(|o| o / SPEED_OF_LIGHT_MPS).collect(),
        positions_m: (0..nodes).map(|i| x[i * dim..(i + 1) * dim].to_vec()).collect(),
        residuals: r,
        residuals_m,
        iterations,
        cost,
        converged,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_distr::{Distribution, StandardNormal};

    fn prepared(nodes: usize, seed: u64) -> (Prepared, Vec<f64>) {
        let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(seed);
        let mut p = Prepared { i: Vec::new(), j: Vec::new(), target_m: Vec::new(), sigma_m: Vec::new() };
        for i in 0..nodes {
            for j in i + 1..nodes {
                p.i.push(i);
                p.j.push(j);
                p.target_m.push(rng.random_range(2.0..9.0));
                p.sigma_m.push(rng.random_range(0.02..0.1));
            }
        }
        let x: Vec<f64> = (0..nodes * 4).map(|_| rng.random_range(-4.0..4.0)).collect();
        (p, x)
    }

    #[test]
    fn jacobian_and_gradient_match_finite_differences() {
        for dim in [2usize, 3] {
            let nodes = 5;
            let (p, mut x) = prepared(nodes, dim as u64);
            x.truncate(nodes * (dim + 1));
            let mut jac = Mat::<f64>::zeros(p.i.len(), x.len());
            let r = residuals(&p, &x, nodes, dim, Some(&mut jac));
            let f = |x: &[f64]| 0.5 * residuals(&p, x, nodes, dim, None).iter().map(|v| v * v).sum::<f64>();
            for c in 0..x.len() {
                let h = 1e-6;
                let (mut up, mut dn) = (x.clone(), x.clone());
                up[c] += h;
                dn[c] -= h;
                let (ru, rd) = (residuals(&p, &up, nodes, dim, None), residuals(&p, &dn, nodes, dim, None));
                for k in 0..r.len() {
                    let fd = (ru[k] - rd[k]) / (2.0 * h);
                    assert!(
                        (jac[(k, c)] - fd).abs() < 1e-5 * fd.abs().max(1.0),
                        "dim {dim} J[{k},{c}] {} vs {fd}",
                        jac[(k, c)]
                    );
                }
                let grad: f64 = (0..r.len()).map(|k| jac[(k, c)] * r[k]).sum();
                let fd = (f(&up) - f(&dn)) / (2.0 * h);
                assert!((grad - fd).abs() < 1e-5 * fd.abs().max(1.0), "dim {dim} ∂F/∂x[{c}] {grad} vs {fd}");
            }
        }
    }

    #[test]
    fn mds_reproduces_the_distances_of_a_known_layout() {
        let pts = [[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0], [2.0, 5.0]];
        let d = |a: &[f64], b: &[f64]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        let pairs: Vec<(usize, usize, f64)> =
            (0..5).flat_map(|i| (i + 1..5).map(move |j| (i, j))).map(|(i, j)| (i, j, d(&pts[i], &pts[j]))).collect();
        let x = classical_mds(5, &pairs, 2);
        for &(i, j, dij) in &pairs {
            assert!((d(&x[i], &x[j]) - dij).abs() < 1e-9, "{i}-{j}");
        }
    }

    /// A converged ζ with a bias of ±6 cm over the levels and 3 mm of ToA noise.
    fn true_zeta() -> TrainedModel {
        use crate::model::{AdamConfig, ModelConfig, ToaSet, train_toa};
        let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(4);
        let features: Vec<Vec<f64>> =
            (0..600).map(|_| vec![rng.random_range(-95.0..-60.0), rng.random_range(25.0..45.0)]).collect();
        let error_s = features
            .iter()
            .map(|x| (0.2 * (x[0] / 5.0).sin() + 0.01 * Distribution::<f64>::sample(&StandardNormal, &mut rng)) * 1e-9)
            .collect();
        let cfg = ModelConfig {
            inducing_b: 12,
            inducing_g: 6,
            adam: AdamConfig { max_iterations: 1500, learning_rate: 0.02, ..AdamConfig::default() },
            ..ModelConfig::default()
        };
        train_toa(&cfg, &ToaSet { features, error_s, node: vec![0; 600], nodes: 1 }, |_| {}).unwrap()
    }

    /// 8 new nodes in a 12 m square, ζ known (the model that generates the data), 10 periods
    /// of SM-NR ToFs: the offsets come back to within 1 cm (c · o). The o's trade against the
    /// geometry (a node at the edge can move outwards instead of growing its o): for this
    /// layout the worst error is ≈ 2.4 × the ToA noise at 10 periods, so the 1 cm holds for a
    /// ζ whose remaining noise is ≤ 4 mm (here 3 mm; 1 cm of noise gives 2.4 cm).
    #[test]
    fn cold_start_recovers_offsets_of_eight_nodes_from_ten_periods() {
        let model = true_zeta();
        let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(21);
        let nodes = 8;
        let side = 12.0;
        let pos: Vec<[f64; 2]> =
            (0..nodes).map(|_| [rng.random_range(0.0..side), rng.random_range(0.0..side)]).collect();
        let o_true: Vec<f64> =
            (0..nodes).map(|_| 0.5e-9 * Distribution::<f64>::sample(&StandardNormal, &mut rng)).collect();
        let mut data = Vec::new();
        for _period in 0..10 {
            for i in 0..nodes {
                for j in i + 1..nodes {
                    let d = ((pos[i][0] - pos[j][0]).powi(2) + (pos[i][1] - pos[j][1]).powi(2)).sqrt();
                    let feat = |rng: &mut rand_chacha::ChaCha12Rng| {
                        vec![-60.0 - 20.0 * d.log10() + rng.random_range(-1.0..1.0), 35.0 + rng.random_range(-2.0..2.0)]
                    };
                    let (fa, fc) = (feat(&mut rng), feat(&mut rng));
                    let z = model.predict(&[fa.clone(), fc.clone()]).unwrap();
                    let draw = |p: &crate::model::ZetaPrediction, rng: &mut rand_chacha::ChaCha12Rng| {
                        let n: f64 = StandardNormal.sample(rng);
                        p.mean_s + n * p.var_s2.sqrt()
                    };
                    let wa = draw(&z[0], &mut rng) + o_true[i];
                    let wc = draw(&z[1], &mut rng) + o_true[j];
                    data.push(ColdMeasurement {
                        i,
                        j,
                        tof_s: d / SPEED_OF_LIGHT_MPS + 0.5 * (wa + wc),
                        features_a: fa,
                        features_c: fc,
                    });
                }
            }
        }
        let res = cold_start(&model, nodes, &data, &ColdStartConfig::default()).unwrap();
        let worst =
            res.offsets_s.iter().zip(&o_true).map(|(e, t)| ((e - t) * SPEED_OF_LIGHT_MPS).abs()).fold(0.0, f64::max);
        let z = model.predict(&[data[0].features_a.clone()]).unwrap();
        println!("ζ noise sd at a typical input: {:.4} m", z[0].var_s2.sqrt() * SPEED_OF_LIGHT_MPS);
        println!(
            "cold start: worst offset error {:.4} m after {} LM iterations (converged {})",
            worst, res.iterations, res.converged
        );
        assert!(worst <= 0.01, "worst c·o error {worst} m");
        assert!(res.converged);
    }

    /// The o standard errors against Monte Carlo: a ring of 8 nodes on a 12 m square (corners
    /// and edge midpoints), each link with its own static bias N(0, 3 cm) and 1 mm of frame
    /// noise, 300 draws. The empirical spread of each o about its truth matches the predicted
    /// standard error, and the corners' o is several times less certain than the midpoints'
    /// (a corner sees every other node within 90°: moving it outwards mimics a larger o).
    #[test]
    fn offset_standard_errors_match_monte_carlo_and_show_the_corner_weakness() {
        let model = true_zeta();
        let nodes = 8;
        let pos: [[f64; 2]; 8] =
            [[0.0, 0.0], [6.0, 0.0], [12.0, 0.0], [12.0, 6.0], [12.0, 12.0], [6.0, 12.0], [0.0, 12.0], [0.0, 6.0]];
        let o_true: Vec<f64> = (0..nodes).map(|k| (k as f64 - 3.5) * 0.3e-9).collect();
        let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(5);
        let draws = 300;
        let (mut err2, mut predicted) = (vec![0.0; nodes], vec![0.0; nodes]);
        for _ in 0..draws {
            let mut data = Vec::new();
            let bias: Vec<f64> =
                (0..nodes * nodes).map(|_| 0.03 * Distribution::<f64>::sample(&StandardNormal, &mut rng)).collect();
            for _period in 0..5 {
                for i in 0..nodes {
                    for j in i + 1..nodes {
                        let d: f64 = ((pos[i][0] - pos[j][0]).powi(2) + (pos[i][1] - pos[j][1]).powi(2)).sqrt();
                        let f = vec![-60.0 - 20.0 * d.log10(), 35.0];
                        let z = model.predict(std::slice::from_ref(&f)).unwrap()[0];
                        let noise: f64 = 0.001 * Distribution::<f64>::sample(&StandardNormal, &mut rng);
                        let range = d + bias[i * nodes + j] + noise;
                        data.push(ColdMeasurement {
                            i,
                            j,
                            tof_s: range / SPEED_OF_LIGHT_MPS + z.mean_s + 0.5 * (o_true[i] + o_true[j]),
                            features_a: f.clone(),
                            features_c: f,
                        });
                    }
                }
            }
            let res = cold_start(&model, nodes, &data, &ColdStartConfig::default()).unwrap();
            let std = res.offsets_std_s.unwrap();
            for k in 0..nodes {
                err2[k] += (res.offsets_s[k] - o_true[k]).powi(2);
                predicted[k] += std[k];
            }
        }
        let empirical: Vec<f64> = err2.iter().map(|e| (e / draws as f64).sqrt()).collect();
        let predicted: Vec<f64> = predicted.iter().map(|p| p / draws as f64).collect();
        println!("o error sd (ns): empirical {:?}", empirical.iter().map(|v| v * 1e9).collect::<Vec<_>>());
        println!("o error sd (ns): predicted {:?}", predicted.iter().map(|v| v * 1e9).collect::<Vec<_>>());
        for k in 0..nodes {
            let ratio = empirical[k] / predicted[k];
            // 300 draws: the sd of an sd estimate is ~4 %; the s² of 7 degrees of freedom is
            // unbiased but its square root is ~4 % low on average.
            assert!((0.8..1.25).contains(&ratio), "node {k}: empirical/predicted {ratio}");
        }
        let corners = (empirical[0] + empirical[2] + empirical[4] + empirical[6]) / 4.0;
        let edges = (empirical[1] + empirical[3] + empirical[5] + empirical[7]) / 4.0;
        assert!(corners > 2.5 * edges, "corners {corners:e} vs edges {edges:e}");
    }

    #[test]
    fn bad_inputs_are_refused() {
        let model = crate::calibrator::tests::small_model();
        let m =
            ColdMeasurement { i: 0, j: 1, tof_s: 1e-8, features_a: vec![-70.0, 30.0], features_c: vec![-70.0, 30.0] };
        assert_eq!(
            cold_start(&model, 3, std::slice::from_ref(&m), &ColdStartConfig::default()).unwrap_err(),
            ColdStartError::Nodes(3)
        );
        assert_eq!(
            cold_start(&model, 4, std::slice::from_ref(&m), &ColdStartConfig::default()).unwrap_err(),
            ColdStartError::Unobserved(2)
        );
        let bad = ColdMeasurement { j: 0, ..m };
        assert!(matches!(
            cold_start(&model, 4, &[bad], &ColdStartConfig::default()),
            Err(ColdStartError::Measurement { index: 0, .. })
        ));
    }

    /// Regression: 6 nodes in 2-D gave −38 ns offsets with a 3 cm fit (15 pairs, 15 unknowns).
    #[test]
    fn too_few_pairs_for_positions_and_offsets_are_refused() {
        let model = crate::calibrator::tests::small_model();
        let all = |n: usize| -> Vec<ColdMeasurement> {
            (0..n)
                .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
                .map(|(i, j)| ColdMeasurement {
                    i,
                    j,
                    tof_s: 1e-8 * (1 + i + j) as f64,
                    features_a: vec![-70.0, 30.0],
                    features_c: vec![-70.0, 30.0],
                })
                .collect()
        };
        // 2-D: 3n − 3 unknowns against n(n − 1)/2 pairs; 3-D: 4n − 6.
        for (nodes, dim, unknowns) in [(6, 2, 15), (7, 3, 22)] {
            let cfg = ColdStartConfig { dim, ..ColdStartConfig::default() };
            assert_eq!(
                cold_start(&model, nodes, &all(nodes), &cfg).unwrap_err(),
                ColdStartError::Underdetermined { pairs: nodes * (nodes - 1) / 2, unknowns, nodes, dim }
            );
        }
        for (nodes, dim) in [(7, 2), (8, 3)] {
            let cfg = ColdStartConfig { dim, ..ColdStartConfig::default() };
            assert!(!matches!(
                cold_start(&model, nodes, &all(nodes), &cfg),
                Err(ColdStartError::Underdetermined { .. })
            ));
        }
    }
}
