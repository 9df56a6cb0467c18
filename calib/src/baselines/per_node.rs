//! Per-node offsets only: one delay per node, no model of the level bias. A pair's range
//! error is ½(o_i + o_j) (eq. 9's offset term with ζ = 0), fitted by least squares on the
//! training pairs; the residual variance is every range's σ². It is catoa without ζ, the
//! rung between `constant` and `catoa`.

use super::{Calibration, Corrected, FitError, Method, PairMeasurement, Skip};
use crate::gp::linalg::Cholesky;
use faer::Mat;

/// One offset per node (m of range, each entering a pair's range with weight ½) and the
/// residual variance.
pub struct PerNode {
    /// o_k, m of range.
    pub offsets_m: Vec<f64>,
    /// Whether node k was in any training pair.
    pub seen: Vec<bool>,
    /// The training pairs' residual variance, m².
    pub variance_m2: f64,
}

impl PerNode {
    /// Least squares on `train` of `nodes` nodes. A ridge of 10⁻⁹ m⁻² leaves the offsets of
    /// a bipartite set of links (anchors only ever against robots: o_i + δ, o_j − δ fit
    /// alike) at their least-norm solution; the ranges it predicts are unaffected.
    ///
    /// Returns an error if there are no training pairs or a pair names a node beyond `nodes`.
    pub fn fit(nodes: usize, train: &[PairMeasurement]) -> Result<PerNode, FitError> {
        let bad = |message: String| FitError::Data { method: Method::PerNode, message };
        if train.is_empty() {
            return Err(bad("no training pairs".into()));
        }
        if let Some(m) = train.iter().find(|m| m.i >= nodes || m.j >= nodes) {
            return Err(bad(format!("pair ({}, {}) names a node beyond {nodes}", m.i, m.j)));
        }
        // Normal equations of e = ½ (o_i + o_j).
        let mut a = Mat::<f64>::zeros(nodes, nodes);
        let mut b = Mat::<f64>::zeros(nodes, 1);
        let mut seen = vec![false; nodes];
        for m in train {
            let e = m.raw_range_m - m.true_range_m;
            for (p, q) in [(m.i, m.i), (m.i, m.j), (m.j, m.i), (m.j, m.j)] {
                a[(p, q)] += 0.25;
            }
            b[(m.i, 0)] += 0.5 * e;
            b[(m.j, 0)] += 0.5 * e;
            (seen[m.i], seen[m.j]) = (true, true);
        }
        for k in 0..nodes {
            a[(k, k)] += 1e-9;
        }
        let chol =
            Cholesky::new(a.as_ref()).ok_or_else(|| bad("the normal equations are not positive definite".into()))?;
        let x = chol.solve(b.as_ref());
        let offsets_m: Vec<f64> = (0..nodes).map(|k| x[(k, 0)]).collect();
        let residual = |m: &PairMeasurement| m.raw_range_m - m.true_range_m - 0.5 * (offsets_m[m.i] + offsets_m[m.j]);
        let variance_m2 = train.iter().map(|m| residual(m).powi(2)).sum::<f64>() / train.len() as f64;
        Ok(PerNode { offsets_m, seen, variance_m2 })
    }
}

impl Calibration for PerNode {
    fn method(&self) -> Method {
        Method::PerNode
    }
    fn correct(&self, m: &PairMeasurement) -> Result<Corrected, Skip> {
        for k in [m.i, m.j] {
            if !self.seen.get(k).copied().unwrap_or(false) {
                return Err(Skip::UnknownNode(k));
            }
        }
        let range_m = m.raw_range_m - 0.5 * (self.offsets_m[m.i] + self.offsets_m[m.j]);
        Ok(Corrected { range_m, variance_m2: Some(self.variance_m2) })
    }
    fn parameters(&self) -> usize {
        self.offsets_m.len() + 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair(i: usize, j: usize, error_m: f64) -> PairMeasurement {
        PairMeasurement {
            i,
            j,
            raw_range_m: 5.0 + error_m,
            features_a: vec![],
            features_c: vec![],
            fp_power_a_dbm: -80.0,
            fp_power_c_dbm: -80.0,
            rx_level_a_dbm: -78.0,
            rx_level_c_dbm: -78.0,
            true_range_m: 5.0,
        }
    }

    /// Errors made of ½(o_i + o_j) exactly, on a triangle and a tail (odd cycle: every o
    /// identified): the fit finds the offsets and leaves no residual; a node never trained on
    /// is skipped.
    #[test]
    fn recovers_known_offsets_and_skips_unseen_nodes() {
        let o = [0.30, -0.10, 0.22, 0.05];
        let links = [(0, 1), (1, 2), (0, 2), (2, 3)];
        let train: Vec<PairMeasurement> = links.iter().map(|&(i, j)| pair(i, j, 0.5 * (o[i] + o[j]))).collect();
        let fit = PerNode::fit(5, &train).unwrap();
        for k in 0..4 {
            assert!((fit.offsets_m[k] - o[k]).abs() < 1e-6, "o[{k}] = {} against {}", fit.offsets_m[k], o[k]);
        }
        assert!(fit.variance_m2 < 1e-12);
        let c = fit.correct(&pair(1, 3, 0.5 * (o[1] + o[3]))).unwrap();
        assert!((c.range_m - 5.0).abs() < 1e-6, "{}", c.range_m);
        assert_eq!(fit.correct(&pair(1, 4, 0.0)).unwrap_err(), Skip::UnknownNode(4));
        assert!(PerNode::fit(3, &train).is_err(), "node 3 beyond 3 nodes");
    }
}
