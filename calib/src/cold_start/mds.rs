//! Classical multidimensional scaling: a starting layout from a distance table.

use crate::gp::linalg::symmetric_eigen;
use faer::Mat;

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
