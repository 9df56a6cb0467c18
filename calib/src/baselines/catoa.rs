//! CATOA: one shared ToA-error model ζ and one offset per node. The range correction of a
//! pair is c·ΔT = c·(μ_b(P_a) + μ_b(P_c) + o_i + o_j)/2 with variance c²(σ²_a + σ²_c)/4.

use super::{Calibration, Corrected, PairMeasurement};
use crate::cold_start::SPEED_OF_LIGHT_MPS;
use crate::model::TrainedModel;

pub struct Catoa {
    pub model: TrainedModel,
    /// o per node, s (from warm-start training or a cold start).
    pub offsets_s: Vec<f64>,
}

impl Calibration for Catoa {
    fn name(&self) -> &'static str {
        "catoa"
    }
    fn correct(&self, m: &PairMeasurement) -> Option<Corrected> {
        let (oi, oj) = (self.offsets_s.get(m.i)?, self.offsets_s.get(m.j)?);
        let z = self.model.predict(&[m.features_a.clone(), m.features_c.clone()]).ok()?;
        let c = SPEED_OF_LIGHT_MPS;
        let delta = 0.5 * (z[0].mean_s + z[1].mean_s + oi + oj);
        Some(Corrected {
            range_m: m.raw_range_m - c * delta,
            variance_m2: Some(c * c * 0.25 * (z[0].var_s2 + z[1].var_s2)),
        })
    }
    fn parameters(&self) -> usize {
        // One o per node; ζ is shared, its size independent of the node count.
        let gp = |g: &crate::gp::svgp::Svgp| {
            g.inducing() * (g.dim() + 1) + g.inducing() * (g.inducing() + 1) / 2 + g.dim() + 2
        };
        self.offsets_s.len() + gp(&self.model.gp.b) + gp(&self.model.gp.g)
    }
}
