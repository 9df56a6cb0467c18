//! CATOA: one shared ToA-error model ζ and one offset per node. The range correction of a
//! pair is c·ΔT = c·(μ_b(P_a) + μ_b(P_c) + o_i + o_j)/2 with variance c²(σ²_a + σ²_c)/4.

use super::{Calibration, Corrected, Method, PairMeasurement, Skip};
use crate::SPEED_OF_LIGHT_MPS;
use crate::model::TrainedModel;

/// CATOA: the shared ToA-error model ζ and one offset per node.
pub struct Catoa {
    /// The trained ζ.
    pub model: TrainedModel,
    /// o per node, s (from warm-start training or a cold start).
    pub offsets_s: Vec<f64>,
}

/// The range of `m` calibrated by ζ of `model` and the nodes' `offsets_s` (the correction
/// above), with ζ's variance.
///
/// Returns an error (a [`Skip`]) if a node has no offset or ζ cannot be evaluated on the
/// features.
pub fn calibrated_range(model: &TrainedModel, offsets_s: &[f64], m: &PairMeasurement) -> Result<Corrected, Skip> {
    let oi = offsets_s.get(m.i).ok_or(Skip::UnknownNode(m.i))?;
    let oj = offsets_s.get(m.j).ok_or(Skip::UnknownNode(m.j))?;
    let z = model.predict(&[m.features_a.clone(), m.features_c.clone()])?;
    let c = SPEED_OF_LIGHT_MPS;
    let delta = 0.5 * (z[0].mean_s + z[1].mean_s + oi + oj);
    Ok(Corrected { range_m: m.raw_range_m - c * delta, variance_m2: Some(c * c * 0.25 * (z[0].var_s2 + z[1].var_s2)) })
}

impl Calibration for Catoa {
    fn method(&self) -> Method {
        Method::Catoa
    }
    fn correct(&self, m: &PairMeasurement) -> Result<Corrected, Skip> {
        calibrated_range(&self.model, &self.offsets_s, m)
    }
    fn parameters(&self) -> usize {
        // One o per node; ζ is shared, its size independent of the node count. Per GP: Z, m,
        // the lower triangle of S and the kernel's hyperparameters; g also has its prior mean.
        let kernel = |g: &crate::gp::svgp::Svgp| match self.model.kernel {
            crate::model::KernelKind::Ard => g.dim() + 1,
            crate::model::KernelKind::IsotropicUnit => 1,
        };
        let gp = |g: &crate::gp::svgp::Svgp| {
            g.inducing() * (g.dim() + 1) + g.inducing() * (g.inducing() + 1) / 2 + kernel(g)
        };
        self.offsets_s.len() + gp(&self.model.gp.b) + gp(&self.model.gp.g) + 1
    }
}
