//! The same new nodes in several layouts (docs/cold-start.md, "Several layouts"). A node's o
//! is its hardware's, the same wherever it stands, while each layout leaves o weak along its
//! own directions: a node on one layout's hull corner trades its o against its position,
//! and in another layout it sits inside. One fit over every layout's pairs, a position per
//! node and layout and one o per node, pins each o by the layouts where it is well seen.

use super::fit::{self, PairTable, Prior, Sites};
use super::{ColdMeasurement, ColdStartConfig, ColdStartError, LinkFit};
use crate::model::TrainedModel;

/// One layout's measurements: their `i` and `j` index `nodes`, the node standing at each of
/// this layout's places.
#[derive(Clone, Copy, Debug)]
pub struct LayoutMeasurements<'a> {
    /// The node at each place (distinct, each below the fit's node count).
    pub nodes: &'a [usize],
    /// Its measurements, as for [`super::cold_start`] with `nodes.len()` nodes.
    pub data: &'a [ColdMeasurement],
}

/// The offsets of a cold start over several layouts, and each layout's positions.
#[derive(Clone, Debug, PartialEq)]
pub struct LayoutsColdStart {
    /// o per node, s.
    pub offsets_s: Vec<f64>,
    /// Standard error of each o, s, as in [`super::ColdStartResult::offsets_std_s`], over
    /// every layout's pairs; `None` when no degree of freedom is left.
    pub offsets_std_s: Option<Vec<f64>>,
    /// The share of each o's variance the prior holds, as in
    /// [`super::ColdStartResult::offsets_prior_share`], over every layout's pairs.
    pub offsets_prior_share: Option<Vec<f64>>,
    /// Per layout, per place, the position in that layout's own frame, m.
    pub positions_m: Vec<Vec<Vec<f64>>>,
    /// Per layout, its pairs' part in the fit (`i`, `j` index the layout's places).
    pub links: Vec<Vec<LinkFit>>,
    /// The dimension fitted (2 or 3).
    pub dim: usize,
    /// Pairs left out by the NLOS screen, over every layout.
    pub nlos_pairs: usize,
    /// Levenberg–Marquardt iterations, every layout's own start included.
    pub iterations: usize,
    /// Whether the joint fit's last solve converged.
    pub converged: bool,
}

/// Estimate `nodes` new nodes' o from measurements in several layouts: the robust fit of
/// [`super::cold_start`], with a position per node and layout and one o per node. Each layout
/// is first fitted alone (its positions start the joint fit, its offsets' mean over the
/// layouts the o); `Dimension::Auto` fits in 2-D.
///
/// Returns an error if there are no layouts, a layout names a node twice or one at or above
/// `nodes`, a node stands in no layout, or any layout alone is one [`super::cold_start`]
/// refuses (its error inside [`ColdStartError::Layout`]).
pub fn cold_start_layouts(
    model: &TrainedModel,
    nodes: usize,
    layouts: &[LayoutMeasurements],
    cfg: &ColdStartConfig,
) -> Result<LayoutsColdStart, ColdStartError> {
    cfg.validate()?;
    if layouts.is_empty() {
        return Err(ColdStartError::NoLayouts);
    }
    if !(4..=256).contains(&nodes) {
        return Err(ColdStartError::Nodes(nodes));
    }
    let mut seen = vec![false; nodes];
    for (l, layout) in layouts.iter().enumerate() {
        let mut here = vec![false; nodes];
        for &n in layout.nodes {
            if n >= nodes || here[n] {
                let message =
                    if n >= nodes { format!("node {n} is not below {nodes}") } else { format!("node {n} twice") };
                return Err(ColdStartError::LayoutNodes { layout: l, message });
            }
            here[n] = true;
            seen[n] = true;
        }
    }
    if let Some(n) = seen.iter().position(|s| !s) {
        return Err(ColdStartError::Unobserved(n));
    }
    let dim = super::first_dimension(cfg.dim);
    let prior = cfg.offset_prior_scale.and_then(|k| Prior::from_population(&model.node_offsets_s, k));
    let in_layout = |layout: usize| move |e: ColdStartError| ColdStartError::Layout { layout, source: Box::new(e) };
    // Each layout alone: its table, and the start it gives.
    let (mut table, mut site_node, mut bases) = (None::<PairTable>, Vec::new(), Vec::new());
    let (mut start_positions, mut o_sum, mut o_count) = (Vec::new(), vec![0.0; nodes], vec![0usize; nodes]);
    let mut iterations = 0;
    for (l, layout) in layouts.iter().enumerate() {
        let places = layout.nodes.len();
        if !(4..=256).contains(&places) {
            return Err(in_layout(l)(ColdStartError::Nodes(places)));
        }
        let per = fit::prepare(model, places, layout.data).map_err(in_layout(l))?;
        let t = PairTable::new(&per, layout.data, cfg);
        super::determined(&t, places, dim).map_err(in_layout(l))?;
        let alone = fit::fit(&t, prior, &Sites::single(places), dim, cfg, None);
        iterations += alone.iterations;
        start_positions.extend_from_slice(&alone.x[..places * dim]);
        for (k, &n) in layout.nodes.iter().enumerate() {
            o_sum[n] += alone.x[places * dim + k];
            o_count[n] += 1;
        }
        let base = site_node.len();
        bases.push(base);
        site_node.extend_from_slice(layout.nodes);
        match table.as_mut() {
            None => table = Some(t),
            Some(all) => all.append(&t, base),
        }
    }
    let table = table.ok_or(ColdStartError::NoLayouts)?;
    let sites = Sites { node: site_node, nodes, layouts: layouts.len() };
    let mut x = start_positions;
    x.extend(o_sum.iter().zip(&o_count).map(|(s, &n)| s / n as f64));
    let joint = fit::fit(&table, prior, &sites, dim, cfg, Some(&x));
    iterations += joint.iterations;
    let (nlos_pairs, converged) = (joint.nlos_pairs, joint.converged);
    let result = joint.into_result(None, &table, &sites);
    let mut positions_m = Vec::with_capacity(layouts.len());
    let mut links: Vec<Vec<LinkFit>> = vec![Vec::new(); layouts.len()];
    for (l, layout) in layouts.iter().enumerate() {
        positions_m.push(result.positions_m[bases[l]..bases[l] + layout.nodes.len()].to_vec());
    }
    for link in result.links {
        // The layout whose places hold site i (a pair never crosses layouts).
        let l = bases.partition_point(|&b| b <= link.i) - 1;
        links[l].push(LinkFit { i: link.i - bases[l], j: link.j - bases[l], ..link });
    }
    Ok(LayoutsColdStart {
        offsets_s: result.offsets_s,
        offsets_std_s: result.offsets_std_s,
        offsets_prior_share: result.offsets_prior_share,
        positions_m,
        links,
        dim,
        nlos_pairs,
        iterations,
        converged,
    })
}

#[cfg(all(test, feature = "train"))]
mod tests;
