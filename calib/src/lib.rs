#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
// Unsafe only in `gp::linalg` (one measured `vzeroupper`, see there).
#![deny(unsafe_code)]
// Index loops mirror the formulas (A_in, S_ij) more plainly than zipped iterators.
#![allow(clippy::needless_range_loop)]
// `!(x > 0.0)` is how a check also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

/// The speed of light in vacuum, m/s.
pub const SPEED_OF_LIGHT_MPS: f64 = 299_792_458.0;

pub mod baselines;
pub mod calibrator;
pub mod cold_start;
pub mod dataset;
pub mod dw1000;
pub mod features;
pub mod files;
pub mod gp;
pub(crate) mod lm;
pub mod localization;
pub mod log;
pub mod metrics;
pub mod model;
pub mod pipeline;
pub mod ranging;
pub mod spline;
pub mod text;
pub mod tracking;

/// The entry types, for `use calib::prelude::*`.
pub mod prelude;
