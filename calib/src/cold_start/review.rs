//! A quality gate on a finished cold start: offsets far outside the warm-start population,
//! and links whose residual ζ's σ cannot explain.

use super::{ColdStartResult, LayoutsColdStart, LinkFit};
use crate::model::TrainedModel;
use serde::{Deserialize, Serialize};

/// Thresholds of [`review`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct ReviewConfig {
    /// An offset is suspect when it lies more than this many combined standard deviations
    /// (the population's spread and the offset's standard error) from the training nodes' mean.
    pub offset_sigmas: f64,
    /// A link is suspect when its residual exceeds this many of its σ (NLOS-screened links
    /// are reported by the fit, not here).
    pub residual_sigmas: f64,
}

impl Default for ReviewConfig {
    fn default() -> Self {
        // Four σ: under Gaussian errors about one link in 16 000 passes it by chance.
        ReviewConfig { offset_sigmas: 4.0, residual_sigmas: 4.0 }
    }
}

/// Something a user should look at before trusting the offsets.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Concern {
    /// An offset far from the warm-start nodes' offsets.
    Offset {
        /// The node.
        node: usize,
        /// Its offset, ns.
        offset_ns: f64,
        /// The training nodes' mean offset, ns.
        population_mean_ns: f64,
        /// How many combined standard deviations away.
        sigmas: f64,
    },
    /// A link the fit does not explain.
    Link {
        /// The pair.
        i: usize,
        /// The other node.
        j: usize,
        /// Fitted minus ζ-corrected range, m.
        residual_m: f64,
        /// The residual over the link's σ.
        sigmas: f64,
        /// In a cold start over several layouts, the layout the pair belongs to.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        layout: Option<usize>,
    },
}

impl std::fmt::Display for Concern {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Concern::Offset { node, offset_ns, population_mean_ns, sigmas } => write!(
                f,
                "node {node}: o = {offset_ns:.3} ns lies {sigmas:.1} σ from the warm-start nodes' mean {population_mean_ns:.3} ns"
            ),
            Concern::Link { i, j, residual_m, sigmas, layout } => write!(
                f,
                "link {i}–{j}{}: residual {residual_m:+.3} m is {sigmas:.1} σ (NLOS the level gap did not show, or a faulty link)",
                layout.map_or(String::new(), |l| format!(" of layout {l}"))
            ),
        }
    }
}

/// The concerns a cold start raises against the model it used.
pub fn review(result: &ColdStartResult, model: &TrainedModel, cfg: &ReviewConfig) -> Vec<Concern> {
    let mut out = offset_concerns(&result.offsets_s, result.offsets_std_s.as_deref(), model, cfg);
    out.extend(link_concerns(&result.links, None, cfg));
    out
}

/// The concerns a cold start over several layouts raises: its offsets once, then every
/// layout's links, each naming its layout.
pub fn review_layouts(result: &LayoutsColdStart, model: &TrainedModel, cfg: &ReviewConfig) -> Vec<Concern> {
    let mut out = offset_concerns(&result.offsets_s, result.offsets_std_s.as_deref(), model, cfg);
    for (layout, links) in result.links.iter().enumerate() {
        out.extend(link_concerns(links, Some(layout), cfg));
    }
    out
}

fn offset_concerns(
    offsets_s: &[f64],
    offsets_std_s: Option<&[f64]>,
    model: &TrainedModel,
    cfg: &ReviewConfig,
) -> Vec<Concern> {
    let mut out = Vec::new();
    if let Some((mean, sd)) = super::population(&model.node_offsets_s) {
        for (node, o) in offsets_s.iter().enumerate() {
            let se = offsets_std_s.and_then(|s| s.get(node)).copied().unwrap_or(0.0);
            let spread = (sd * sd + se * se).sqrt();
            let sigmas = (o - mean).abs() / spread;
            if spread > 0.0 && sigmas > cfg.offset_sigmas {
                out.push(Concern::Offset { node, offset_ns: o * 1e9, population_mean_ns: mean * 1e9, sigmas });
            }
        }
    }
    out
}

fn link_concerns(links: &[LinkFit], layout: Option<usize>, cfg: &ReviewConfig) -> Vec<Concern> {
    links
        .iter()
        .filter(|l| !l.nlos)
        .filter_map(|l| {
            let sigmas = l.residual_m.abs() / l.sigma_m;
            (sigmas > cfg.residual_sigmas).then_some(Concern::Link {
                i: l.i,
                j: l.j,
                residual_m: l.residual_m,
                sigmas,
                layout,
            })
        })
        .collect()
}

#[cfg(all(test, feature = "train"))]
mod tests {
    use super::*;

    fn link(i: usize, j: usize, residual_m: f64, nlos: bool) -> LinkFit {
        LinkFit { i, j, count: 10, residual_m, sigma_m: 0.03, weight: 1.0, level_gap_db: None, nlos }
    }

    /// Population −1, 0, +1 ns (mean 0, sd 1 ns): an o of 6 ns with a 0.1 ns standard error is
    /// 6/√(1 + 0.01) = 5.97 σ out, one of 0.5 ns is not; a link 0.2 m off with σ 3 cm is
    /// 6.7 σ, one 5 cm off is 1.7 σ, and a screened NLOS link is not judged here.
    #[test]
    fn flags_far_offsets_and_unexplained_links_only() {
        let mut model = crate::calibrator::tests::small_model();
        model.node_offsets_s = vec![-1e-9, 0.0, 1e-9];
        let result = ColdStartResult {
            offsets_s: vec![0.5e-9, 6e-9],
            positions_m: vec![vec![0.0, 0.0], vec![1.0, 0.0]],
            dim: 2,
            residuals: Vec::new(),
            residuals_m: Vec::new(),
            links: vec![link(0, 1, 0.2, false), link(0, 2, 0.05, false), link(1, 2, -3.0, true)],
            nlos_pairs: 1,
            nlos_kept: 0,
            iterations: 1,
            cost: 0.0,
            converged: true,
            offsets_std_s: Some(vec![0.1e-9, 0.1e-9]),
        };
        let concerns = review(&result, &model, &ReviewConfig::default());
        assert_eq!(concerns.len(), 2, "{concerns:?}");
        match &concerns[0] {
            Concern::Offset { node, sigmas, .. } => {
                assert_eq!(*node, 1);
                assert!((sigmas - 6.0 / 1.01f64.sqrt()).abs() < 1e-9, "{sigmas}");
            }
            other => panic!("{other:?}"),
        }
        match &concerns[1] {
            Concern::Link { i: 0, j: 1, sigmas, .. } => assert!((sigmas - 0.2 / 0.03).abs() < 1e-9),
            other => panic!("{other:?}"),
        }
        // The same over two layouts: the offsets judged once, each layout's links under its
        // index (the second layout's bad link is 0–2 there).
        let layouts = LayoutsColdStart {
            offsets_s: result.offsets_s.clone(),
            offsets_std_s: result.offsets_std_s.clone(),
            positions_m: vec![result.positions_m.clone(); 2],
            links: vec![result.links.clone(), vec![link(0, 2, 0.2, false), link(1, 2, 0.05, false)]],
            dim: 2,
            nlos_pairs: 1,
            iterations: 1,
            converged: true,
        };
        let concerns = review_layouts(&layouts, &model, &ReviewConfig::default());
        assert_eq!(concerns.len(), 3, "{concerns:?}");
        assert!(matches!(concerns[0], Concern::Offset { node: 1, .. }));
        assert!(matches!(concerns[1], Concern::Link { i: 0, j: 1, layout: Some(0), .. }));
        assert!(matches!(concerns[2], Concern::Link { i: 0, j: 2, layout: Some(1), .. }));
        assert!(concerns[2].to_string().contains("link 0–2 of layout 1"), "{}", concerns[2]);
    }
}
