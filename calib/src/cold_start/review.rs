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
    /// An offset is not pinned when its standard error exceeds this, ns: 1 ns is ±15 cm on
    /// each of the node's ranges, 4 × the oracle's ranging error. Over the defaults study's
    /// 5 727 fitted offsets the median standard error is 0.23 ns and 8.6 % pass 1 ns; an
    /// 8-node corridor's two end nodes sit at 0.7–1.8 ns, its inner nodes at 0.04–0.4
    /// (docs/cold-start.md).
    pub unpinned_ns: f64,
    /// An offset is not pinned either when the population prior holds more than this share of
    /// its variance (`ColdStartResult::offsets_prior_share`): the layout's pairs do not halve
    /// what the prior alone says. o's standard error scales the prior's variance by the
    /// residuals' s² with the pairs', so where links fit better than their 3 cm term it
    /// understates an o the prior holds (0.8 ns at a 7-node corridor's ends, whose pairs
    /// leave nearly all of the prior's 2.5 ns); the share does not depend on s².
    pub unpinned_prior_share: f64,
}

impl Default for ReviewConfig {
    fn default() -> Self {
        // Four σ: under Gaussian errors about one link in 16 000 passes it by chance.
        ReviewConfig { offset_sigmas: 4.0, residual_sigmas: 4.0, unpinned_ns: 1.0, unpinned_prior_share: 0.5 }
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
    /// An offset the layout cannot pin: its standard error is large, typically a node at the
    /// hull's far end, which sees every other node within a narrow angle and trades its o
    /// against its distance. A second layout, with the node elsewhere, pins it.
    Unpinned {
        /// The node.
        node: usize,
        /// Its offset's standard error, ns.
        std_ns: f64,
        /// The smallest angle, seen from the node's fitted position, that holds every other
        /// node, degrees (in the plane).
        sector_deg: f64,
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
            Concern::Unpinned { node, std_ns, sector_deg } => write!(
                f,
                "node {node}: o's standard error is {std_ns:.2} ns (±{:.0} cm on each of its ranges), and it sees every other node within {sector_deg:.0}°: this layout cannot pin its o; log a second layout with the nodes moved and calibrate both at once (catoa calibrate MODEL --log A --log B)",
                0.5 * std_ns * 1e-9 * crate::SPEED_OF_LIGHT_MPS * 100.0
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
    let (std, share) = (result.offsets_std_s.as_deref(), result.offsets_prior_share.as_deref());
    out.extend(unpinned_concerns(std, share, std::slice::from_ref(&result.positions_m), cfg));
    out.extend(link_concerns(&result.links, None, cfg));
    out
}

/// The concerns a cold start over several layouts raises: its offsets once, then every
/// layout's links, each naming its layout.
pub fn review_layouts(result: &LayoutsColdStart, model: &TrainedModel, cfg: &ReviewConfig) -> Vec<Concern> {
    let mut out = offset_concerns(&result.offsets_s, result.offsets_std_s.as_deref(), model, cfg);
    let (std, share) = (result.offsets_std_s.as_deref(), result.offsets_prior_share.as_deref());
    out.extend(unpinned_concerns(std, share, &result.positions_m, cfg));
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

/// The nodes whose o's standard error passes `cfg.unpinned_ns`, or whose variance the prior
/// holds more than `cfg.unpinned_prior_share` of, with the angle in which each sees the
/// others (the widest over the layouts).
fn unpinned_concerns(
    offsets_std_s: Option<&[f64]>,
    prior_share: Option<&[f64]>,
    layouts: &[Vec<Vec<f64>>],
    cfg: &ReviewConfig,
) -> Vec<Concern> {
    let Some(std_s) = offsets_std_s else { return Vec::new() };
    let widest = |node: usize| layouts.iter().map(|p| sector_deg(p, node)).fold(f64::NAN, f64::max);
    let held = |node: usize| prior_share.and_then(|s| s.get(node)).is_some_and(|s| *s > cfg.unpinned_prior_share);
    std_s
        .iter()
        .enumerate()
        .filter(|(node, se)| **se * 1e9 > cfg.unpinned_ns || held(*node))
        .map(|(node, se)| Concern::Unpinned { node, std_ns: se * 1e9, sector_deg: widest(node) })
        .collect()
}

/// The smallest angle at `node` that holds the directions to every other node, degrees: 360°
/// less the widest gap between consecutive directions (in the x–y plane).
pub fn sector_deg(positions_m: &[Vec<f64>], node: usize) -> f64 {
    let Some(p) = positions_m.get(node).filter(|p| p.len() >= 2) else { return f64::NAN };
    let mut angles: Vec<f64> = positions_m
        .iter()
        .enumerate()
        .filter(|(k, q)| *k != node && q.len() >= 2 && (q[0] != p[0] || q[1] != p[1]))
        .map(|(_, q)| (q[1] - p[1]).atan2(q[0] - p[0]).to_degrees())
        .collect();
    if angles.is_empty() {
        return f64::NAN;
    }
    angles.sort_by(f64::total_cmp);
    let wrap = angles[0] + 360.0 - angles[angles.len() - 1];
    let widest = angles.windows(2).map(|w| w[1] - w[0]).fold(wrap, f64::max);
    360.0 - widest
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
            offsets_prior_share: None,
            link_sigma_m: 0.03,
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
            offsets_prior_share: None,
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

    /// Closed forms: a line's end sees the rest within 0°, a square's corner within 90°, its
    /// centre within 270° (directions 90° apart).
    #[test]
    fn the_sector_a_node_sees_the_others_within() {
        let line: Vec<Vec<f64>> = (0..5).map(|k| vec![3.0 * k as f64, 0.0]).collect();
        assert!(sector_deg(&line, 0).abs() < 1e-9);
        assert!((sector_deg(&line, 2) - 180.0).abs() < 1e-9, "an inner node sees both ways");
        let square = vec![vec![0.0, 0.0], vec![2.0, 0.0], vec![2.0, 2.0], vec![0.0, 2.0], vec![1.0, 1.0]];
        assert!((sector_deg(&square, 0) - 90.0).abs() < 1e-9);
        assert!((sector_deg(&square, 4) - 270.0).abs() < 1e-9);
        assert!(sector_deg(&[vec![0.0, 0.0]], 0).is_nan(), "no other node");
    }

    /// A corridor's end node with a 1.5 ns standard error is named, with its ±22 cm and its 0°
    /// sector, and the advice to log a second layout; 0.5 ns is not.
    /// An o the prior holds 0.9 of is not pinned, whatever its standard error (0.4 ns here,
    /// under 1 ns); one the prior holds 0.3 of, or 0.5 exactly, is.
    #[test]
    fn an_offset_the_prior_holds_is_not_pinned() {
        let positions_m: Vec<Vec<f64>> = (0..3).map(|k| vec![3.0 * k as f64, (k % 2) as f64]).collect();
        let (std, share) = ([0.4e-9, 0.4e-9, 0.4e-9], [0.9, 0.3, 0.5]);
        let concerns = unpinned_concerns(Some(&std), Some(&share), &[positions_m], &ReviewConfig::default());
        let named: Vec<usize> =
            concerns.iter().map(|c| if let Concern::Unpinned { node, .. } = c { *node } else { 99 }).collect();
        assert_eq!(named, [0], "{concerns:?}");
    }

    #[test]
    fn flags_an_offset_the_layout_cannot_pin_and_advises_a_second_layout() {
        let model = crate::calibrator::tests::small_model();
        let positions_m: Vec<Vec<f64>> = (0..4).map(|k| vec![3.0 * k as f64, 0.0]).collect();
        let result = ColdStartResult {
            offsets_s: vec![0.0; 4],
            positions_m,
            dim: 2,
            residuals: Vec::new(),
            residuals_m: Vec::new(),
            links: Vec::new(),
            nlos_pairs: 0,
            nlos_kept: 0,
            iterations: 1,
            cost: 0.0,
            converged: true,
            offsets_std_s: Some(vec![0.05e-9, 0.5e-9, 0.3e-9, 1.5e-9]),
            offsets_prior_share: None,
            link_sigma_m: 0.03,
        };
        let concerns = review(&result, &model, &ReviewConfig::default());
        assert_eq!(concerns.len(), 1, "{concerns:?}");
        let Concern::Unpinned { node: 3, std_ns, sector_deg } = concerns[0] else { panic!("{concerns:?}") };
        assert!((std_ns - 1.5).abs() < 1e-9 && sector_deg.abs() < 1e-9);
        let text = concerns[0].to_string();
        // c · 1.5 ns / 2 = 22.5 cm on each of its ranges.
        assert!(text.starts_with("node 3: o's standard error is 1.50 ns (±22 cm"), "{text}");
        assert!(text.contains("--log A --log B"), "{text}");
    }
}
