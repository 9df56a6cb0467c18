//! Localization from ranges: classical MDS to start, weighted nonlinear least squares by
//! Levenberg–Marquardt (eq. 9 with o fixed), optional anchors with known positions, and
//! anchor-free evaluation after a rigid (Kabsch) alignment to the truth. 2-D and 3-D.

use crate::cold_start::classical_mds;
use crate::gp::linalg::{product, svd_uv};
use crate::lm::minimise;
pub use crate::lm::{LmConfig, LmSummary};
use faer::Mat;

/// One range between two nodes, with an optional variance (weight 1/variance).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeObservation {
    /// One end of the range.
    pub i: usize,
    /// The other end.
    pub j: usize,
    /// The range, m.
    pub range_m: f64,
    /// Its variance, m²; `None` weighs it as 1.
    pub variance_m2: Option<f64>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
/// Why a localization cannot be made.
pub enum LocalizationError {
    #[error("dimension must be 2 or 3, got {0}")]
    /// Not 2 or 3.
    Dim(usize),
    #[error("need at least {needed} nodes, got {got}")]
    /// Too few nodes for the dimension.
    TooFewNodes {
        /// At least this many.
        needed: usize,
        /// What was given.
        got: usize,
    },
    #[error(
        "observation {0} names a node out of range, a node with itself, or has a non-finite range or non-positive variance"
    )]
    /// An observation names a node out of range, or a non-finite range.
    BadObservation(usize),
    #[error("anchor {0} is out of range or has the wrong dimension")]
    /// An anchor names a node out of range or has the wrong dimension.
    BadAnchor(usize),
    #[error("point sets differ in size or dimension")]
    /// Point sets of different shapes, or an alignment that does not converge.
    Shapes,
}

/// A rigid transform `x ↦ R x + t` (proper rotation).
#[derive(Clone, Debug, PartialEq)]
pub struct Rigid {
    /// Row-major d × d.
    pub rotation: Vec<Vec<f64>>,
    /// Translation, applied after the rotation.
    pub translation: Vec<f64>,
}

impl Rigid {
    /// R·p + t.
    pub fn apply(&self, p: &[f64]) -> Vec<f64> {
        (0..p.len())
            .map(|r| (0..p.len()).map(|c| self.rotation[r][c] * p[c]).sum::<f64>() + self.translation[r])
            .collect()
    }
}

/// The proper rigid transform minimising Σ‖R a_k + t − b_k‖² (Kabsch 1976).
pub fn kabsch(a: &[Vec<f64>], b: &[Vec<f64>]) -> Result<Rigid, LocalizationError> {
    let d = a.first().map_or(0, Vec::len);
    if a.len() != b.len() || a.is_empty() || a.iter().chain(b).any(|p| p.len() != d) {
        return Err(LocalizationError::Shapes);
    }
    let n = a.len() as f64;
    let ca: Vec<f64> = (0..d).map(|k| a.iter().map(|p| p[k]).sum::<f64>() / n).collect();
    let cb: Vec<f64> = (0..d).map(|k| b.iter().map(|p| p[k]).sum::<f64>() / n).collect();
    // H = Σ (a − ā)(b − b̄)ᵀ = U Σ Vᵀ; R = V diag(1, …, det(V Uᵀ)) Uᵀ.
    let h = Mat::from_fn(d, d, |r, c| a.iter().zip(b).map(|(p, q)| (p[r] - ca[r]) * (q[c] - cb[c])).sum::<f64>());
    let Some((u, v)) = svd_uv(h.as_ref()) else { return Err(LocalizationError::Shapes) };
    let vut = product(v.as_ref(), u.transpose());
    let det = determinant(&vut, d);
    let mut fix = Mat::<f64>::identity(d, d);
    fix[(d - 1, d - 1)] = if det < 0.0 { -1.0 } else { 1.0 };
    let r = product(product(v.as_ref(), fix.as_ref()).as_ref(), u.transpose());
    let rotation: Vec<Vec<f64>> = (0..d).map(|i| (0..d).map(|j| r[(i, j)]).collect()).collect();
    let translation = (0..d).map(|i| cb[i] - (0..d).map(|j| rotation[i][j] * ca[j]).sum::<f64>()).collect();
    Ok(Rigid { rotation, translation })
}

fn determinant(m: &Mat<f64>, d: usize) -> f64 {
    match d {
        1 => m[(0, 0)],
        2 => m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)],
        _ => {
            m[(0, 0)] * (m[(1, 1)] * m[(2, 2)] - m[(1, 2)] * m[(2, 1)])
                - m[(0, 1)] * (m[(1, 0)] * m[(2, 2)] - m[(1, 2)] * m[(2, 0)])
                + m[(0, 2)] * (m[(1, 0)] * m[(2, 1)] - m[(1, 1)] * m[(2, 0)])
        }
    }
}

/// RMS position error after aligning `estimated` to `truth` (anchor-free evaluation). Ranges
/// fix a layout only up to rotation, translation *and reflection*, so the better of the
/// proper alignment and the alignment of the mirror image counts.
pub fn aligned_rmse(estimated: &[Vec<f64>], truth: &[Vec<f64>]) -> Result<f64, LocalizationError> {
    let rmse = |est: &[Vec<f64>]| -> Result<f64, LocalizationError> {
        let t = kabsch(est, truth)?;
        let sq: f64 = est
            .iter()
            .zip(truth)
            .map(|(e, q)| t.apply(e).iter().zip(q).map(|(a, b)| (a - b).powi(2)).sum::<f64>())
            .sum();
        Ok((sq / truth.len() as f64).sqrt())
    };
    let mirrored: Vec<Vec<f64>> =
        estimated.iter().map(|p| p.iter().enumerate().map(|(k, v)| if k == 0 { -v } else { *v }).collect()).collect();
    Ok(rmse(estimated)?.min(rmse(&mirrored)?))
}

#[derive(Clone, Debug, PartialEq)]
/// Estimated positions and the fit.
pub struct Localization {
    /// Per node, m.
    pub positions_m: Vec<Vec<f64>>,
    /// Range residuals (estimated − observed), m.
    pub residuals_m: Vec<f64>,
    /// The solver's report.
    pub summary: LmSummary,
}

fn residuals(obs: &[RangeObservation], x: &[f64], dim: usize, jac: Option<&mut Mat<f64>>) -> Vec<f64> {
    let mut jac = jac;
    obs.iter()
        .enumerate()
        .map(|(k, o)| {
            let w = o.variance_m2.map_or(1.0, |v| 1.0 / v.sqrt());
            let diff: Vec<f64> = (0..dim).map(|d| x[o.i * dim + d] - x[o.j * dim + d]).collect();
            let dist = diff.iter().map(|v| v * v).sum::<f64>().sqrt();
            if let Some(jm) = jac.as_deref_mut() {
                for d in 0..dim {
                    let u = if dist > 0.0 { diff[d] / dist } else { 0.0 };
                    jm[(k, o.i * dim + d)] = w * u;
                    jm[(k, o.j * dim + d)] = -w * u;
                }
            }
            w * (dist - o.range_m)
        })
        .collect()
}

/// Positions of `nodes` nodes from range observations. With ≥ dim + 1 anchors (node, known
/// position) the result is in the anchors' frame and anchors stay put; otherwise the frame is
/// arbitrary (align with `aligned_rmse` / `kabsch`).
pub fn localize(
    nodes: usize,
    dim: usize,
    obs: &[RangeObservation],
    anchors: &[(usize, Vec<f64>)],
    cfg: &LmConfig,
) -> Result<Localization, LocalizationError> {
    if dim != 2 && dim != 3 {
        return Err(LocalizationError::Dim(dim));
    }
    if nodes < dim + 1 {
        return Err(LocalizationError::TooFewNodes { needed: dim + 1, got: nodes });
    }
    for (k, o) in obs.iter().enumerate() {
        let var_ok = o.variance_m2.is_none_or(|v| v > 0.0 && v.is_finite());
        if o.i >= nodes || o.j >= nodes || o.i == o.j || !o.range_m.is_finite() || !var_ok {
            return Err(LocalizationError::BadObservation(k));
        }
    }
    for (k, (node, p)) in anchors.iter().enumerate() {
        if *node >= nodes || p.len() != dim || p.iter().any(|v| !v.is_finite()) {
            return Err(LocalizationError::BadAnchor(k));
        }
    }
    let pairs: Vec<(usize, usize, f64)> = obs.iter().map(|o| (o.i, o.j, o.range_m)).collect();
    let mut start = classical_mds(nodes, &pairs, dim);
    let mut free = vec![true; nodes * dim];
    if anchors.len() > dim {
        // Put the MDS solution in the anchors' frame, then pin the anchors.
        let from: Vec<Vec<f64>> = anchors.iter().map(|(n, _)| start[*n].clone()).collect();
        let to: Vec<Vec<f64>> = anchors.iter().map(|(_, p)| p.clone()).collect();
        let t = kabsch(&from, &to)?;
        start = start.iter().map(|p| t.apply(p)).collect();
        for (n, p) in anchors {
            start[*n] = p.clone();
            for d in 0..dim {
                free[n * dim + d] = false;
            }
        }
    }
    let mut x: Vec<f64> = start.into_iter().flatten().collect();
    let summary = minimise(&mut x, &free, cfg, |x, jac| residuals(obs, x, dim, jac));
    let positions_m: Vec<Vec<f64>> = (0..nodes).map(|i| x[i * dim..(i + 1) * dim].to_vec()).collect();
    let residuals_m = obs
        .iter()
        .map(|o| {
            let d: f64 = (0..dim).map(|k| (positions_m[o.i][k] - positions_m[o.j][k]).powi(2)).sum::<f64>().sqrt();
            d - o.range_m
        })
        .collect();
    Ok(Localization { positions_m, residuals_m, summary })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn layout(n: usize, dim: usize, seed: u64) -> Vec<Vec<f64>> {
        let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(seed);
        (0..n).map(|_| (0..dim).map(|d| rng.random_range(0.0..if d == 2 { 3.0 } else { 12.0 })).collect()).collect()
    }

    fn all_ranges(p: &[Vec<f64>]) -> Vec<RangeObservation> {
        let mut v = Vec::new();
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let r = p[i].iter().zip(&p[j]).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
                v.push(RangeObservation { i, j, range_m: r, variance_m2: None });
            }
        }
        v
    }

    #[test]
    fn kabsch_recovers_a_known_rigid_transform() {
        for dim in [2usize, 3] {
            let a = layout(7, dim, 3);
            let (c, s) = (0.6f64.cos(), 0.6f64.sin());
            let rot: Vec<Vec<f64>> = if dim == 2 {
                vec![vec![c, -s], vec![s, c]]
            } else {
                // 0.6 rad about z then 0.3 rad about x.
                let (c2, s2) = (0.3f64.cos(), 0.3f64.sin());
                let rz = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
                let rx = [[1.0, 0.0, 0.0], [0.0, c2, -s2], [0.0, s2, c2]];
                (0..3).map(|i| (0..3).map(|j| (0..3).map(|k| rx[i][k] * rz[k][j]).sum()).collect()).collect()
            };
            let known = Rigid { rotation: rot.clone(), translation: (0..dim).map(|k| 1.5 - k as f64).collect() };
            let b: Vec<Vec<f64>> = a.iter().map(|p| known.apply(p)).collect();
            let t = kabsch(&a, &b).unwrap();
            for i in 0..dim {
                for j in 0..dim {
                    assert!((t.rotation[i][j] - rot[i][j]).abs() < 1e-12, "dim {dim} R[{i}][{j}]");
                }
                assert!((t.translation[i] - known.translation[i]).abs() < 1e-12);
            }
            assert!(aligned_rmse(&a, &b).unwrap() < 1e-12);
        }
    }

    #[test]
    fn kabsch_never_returns_a_reflection() {
        let a = layout(6, 2, 9);
        let mirrored: Vec<Vec<f64>> = a.iter().map(|p| vec![-p[0], p[1]]).collect();
        let t = kabsch(&a, &mirrored).unwrap();
        let det = t.rotation[0][0] * t.rotation[1][1] - t.rotation[0][1] * t.rotation[1][0];
        assert!((det - 1.0).abs() < 1e-12);
    }

    #[test]
    fn lm_from_mds_converges_on_a_noiseless_network() {
        for dim in [2usize, 3] {
            let truth = layout(10, dim, 11 + dim as u64);
            let loc = localize(10, dim, &all_ranges(&truth), &[], &LmConfig::default()).unwrap();
            let err = aligned_rmse(&loc.positions_m, &truth).unwrap();
            assert!(err < 1e-9, "dim {dim}: {err} m after {:?}", loc.summary);
        }
    }

    #[test]
    fn anchors_fix_the_frame() {
        let truth = layout(8, 2, 5);
        let mut obs = all_ranges(&truth);
        // Drop a few ranges: MDS fills them in, LM does not need them.
        obs.retain(|o| (o.i + o.j) % 5 != 0);
        let anchors: Vec<(usize, Vec<f64>)> = [0usize, 3, 6].iter().map(|&k| (k, truth[k].clone())).collect();
        let loc = localize(8, 2, &obs, &anchors, &LmConfig::default()).unwrap();
        for (p, q) in loc.positions_m.iter().zip(&truth) {
            assert!(p.iter().zip(q).all(|(a, b)| (a - b).abs() < 1e-8), "{p:?} vs {q:?}");
        }
    }

    #[test]
    fn a_mirrored_solution_counts_as_exact() {
        let truth = layout(6, 2, 4);
        let mirrored: Vec<Vec<f64>> = truth.iter().map(|p| vec![-p[0] + 3.0, p[1] - 1.0]).collect();
        let e = aligned_rmse(&mirrored, &truth).unwrap();
        assert!(e < 1e-12, "{e}");
    }

    #[test]
    fn bad_inputs_are_refused() {
        let obs = [RangeObservation { i: 0, j: 0, range_m: 1.0, variance_m2: None }];
        assert_eq!(localize(4, 2, &obs, &[], &LmConfig::default()).unwrap_err(), LocalizationError::BadObservation(0));
        assert_eq!(
            localize(2, 2, &[], &[], &LmConfig::default()).unwrap_err(),
            LocalizationError::TooFewNodes { needed: 3, got: 2 }
        );
        assert_eq!(localize(4, 4, &[], &[], &LmConfig::default()).unwrap_err(), LocalizationError::Dim(4));
    }
}
