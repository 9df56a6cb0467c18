//! Gaussian-process machinery: the ARD kernel, whitened SVGPs, the heteroscedastic model.

pub(crate) mod exp;
pub mod hetero;
pub mod kernel;
pub(crate) mod linalg;
pub mod svgp;

use faer::Par;

/// Parallelism of the dense algebra: always split in two, so results do not depend on the
/// size of the rayon pool (the split, not the pool, fixes the summation order).
#[cfg(feature = "parallel")]
pub const PAR: Par = Par::Rayon(match std::num::NonZeroUsize::new(2) {
    Some(n) => n,
    None => unreachable!(),
});
/// Without the `parallel` feature the dense algebra runs on the calling thread.
#[cfg(not(feature = "parallel"))]
pub const PAR: Par = Par::Seq;

#[derive(Clone, Debug, thiserror::Error, PartialEq)]
/// Why a GP computation fails.
pub enum GpError {
    #[error(
        "Cholesky of K_mm ({inducing} inducing points) failed even with jitter {jitter:e}: inducing points coincide or the lengthscales collapsed"
    )]
    /// K_mm is not positive definite even with the largest jitter.
    Cholesky {
        /// Inducing points.
        inducing: usize,
        /// The largest jitter tried.
        jitter: f64,
    },
    #[error("{what} has {got} rows, the data's other parts have {expected}")]
    /// A training set's parts disagree in length.
    Length {
        /// Which part.
        what: &'static str,
        /// The length of the first part.
        expected: usize,
        /// This part's length.
        got: usize,
    },
    #[error("node {node} is out of range: the bound has offsets for {nodes} nodes")]
    /// A node index beyond the offsets given.
    Node {
        /// The index.
        node: usize,
        /// How many offsets.
        nodes: usize,
    },
    #[error("features[{row}][{feature}] = {value}: features must be finite numbers")]
    /// An input feature that is not a finite number.
    NonFinite {
        /// The row.
        row: usize,
        /// The feature.
        feature: usize,
        /// Its value.
        value: f64,
    },
    #[error("input has {got} features, the model expects {expected}")]
    /// Input rows of the wrong width.
    Dimension {
        /// What was expected.
        expected: usize,
        /// What was given.
        got: usize,
    },
}

/// faer matrices as nested row arrays in JSON.
pub mod serde_mat {
    use faer::Mat;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// Write a matrix as rows.
    pub fn serialize<S: Serializer>(m: &Mat<f64>, s: S) -> Result<S::Ok, S::Error> {
        let rows: Vec<Vec<f64>> = (0..m.nrows()).map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect()).collect();
        rows.serialize(s)
    }

    /// Read a matrix from rows.
    ///
    /// Returns an error if the rows differ in length.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Mat<f64>, D::Error> {
        let rows = Vec::<Vec<f64>>::deserialize(d)?;
        let ncols = rows.first().map_or(0, Vec::len);
        if rows.iter().any(|r| r.len() != ncols) {
            return Err(serde::de::Error::custom("matrix rows differ in length"));
        }
        Ok(Mat::from_fn(rows.len(), ncols, |i, j| rows[i][j]))
    }
}
