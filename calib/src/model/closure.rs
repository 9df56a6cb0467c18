//! The closure gate of a warm start (docs/cold-start.md, "When per-node offsets cannot serve").
//!
//! One o per node says every link's bias is ζ plus its two nodes' offsets. Around any 4-cycle
//! of links i–k–j–l the alternating sum of the links' mean residuals,
//!   c = r̄_ik − r̄_kj + r̄_jl − r̄_li,
//! cancels every o: (o_i + o_k) − (o_k + o_j) + (o_j + o_l) − (o_l + o_i) = 0. So c is the
//! part of the links' biases that no per-node offset explains; with known positions it is
//! measured, not fitted. A 2 × 2 bipartite layout's e₁₃ + e₂₄ − e₁₄ − e₂₃ is the smallest
//! case. Orientation-dependent antenna delays (up to about ±15 cm on DWM1000 units) break it.
//!
//! A link's σ is the cold start's (docs/cold-start.md): the noise averaged over its samples,
//! ζ's bias uncertainty, and the link's own static multipath (`link_sigma_m`), which do not
//! average; a cycle's σ is its four links' in quadrature.

use super::{PairSet, TrainedModel};
use crate::SPEED_OF_LIGHT_MPS;
use crate::gp::GpError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Thresholds of [`closure`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct ClosureConfig {
    /// A cycle does not close when its residual exceeds this many of its σ.
    pub sigmas: f64,
    /// Each link's own static multipath, m of range: the same every period, so it does not
    /// average (the cold start's `link_sigma_m`).
    pub link_sigma_m: f64,
}

impl Default for ClosureConfig {
    fn default() -> Self {
        // Four σ, as the cold start's review: under Gaussian errors one cycle in 16 000 passes
        // it by chance. 3 cm per link is the cold start's own default.
        ClosureConfig { sigmas: 4.0, link_sigma_m: 0.03 }
    }
}

/// One link's mean residual after the warm start: range error less ζ and both offsets.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinkResidual {
    /// The lower node.
    pub i: usize,
    /// The higher node.
    pub j: usize,
    /// Samples of the link.
    pub count: usize,
    /// Mean residual, m of range.
    pub residual_m: f64,
    /// Its σ, m.
    pub sigma_m: f64,
}

/// One 4-cycle i–k–j–l and its closure residual.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cycle {
    /// The nodes in order around the cycle: i, k, j, l.
    pub nodes: [usize; 4],
    /// r̄_ik − r̄_kj + r̄_jl − r̄_li, m.
    pub residual_m: f64,
    /// Its σ, m.
    pub sigma_m: f64,
}

impl Cycle {
    /// |residual| / σ.
    pub fn sigmas(&self) -> f64 {
        self.residual_m.abs() / self.sigma_m
    }
}

/// What the closure gate found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Closure {
    /// Every link's mean residual.
    pub links: Vec<LinkResidual>,
    /// 4-cycles checked.
    pub cycles: usize,
    /// Cycles whose residual exceeds the threshold.
    pub open: usize,
    /// The cycle of the largest residual in σ; `None` when the links hold no 4-cycle.
    pub worst: Option<Cycle>,
    /// The threshold, σ.
    pub sigmas: f64,
    /// The links in most open cycles, most first (at most three), with their count.
    pub suspects: Vec<((usize, usize), usize)>,
}

impl Closure {
    /// Whether every cycle closes within the threshold.
    pub fn closes(&self) -> bool {
        self.open == 0
    }
}

impl std::fmt::Display for Closure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let Some(w) = &self.worst else {
            return write!(f, "closure: no 4-cycle among {} links, nothing to check", self.links.len());
        };
        let [i, k, j, l] = w.nodes;
        let worst = format!(
            "cycle {i}–{k}–{j}–{l}: residual {:+.3} m against σ {:.3} m ({:.1} σ)",
            w.residual_m,
            w.sigma_m,
            w.sigmas()
        );
        if self.closes() {
            return write!(
                f,
                "closure: all {} 4-cycles close within {} σ; the worst is {worst}",
                self.cycles, self.sigmas
            );
        }
        write!(
            f,
            "closure: {} of {} 4-cycles do not close within {} σ; the worst is {worst}; links in most open cycles: {}. Per-node offsets cannot serve these links (orientation-dependent antenna delays, or NLOS the features do not show): they need per-pair calibration or antenna patterns",
            self.open,
            self.cycles,
            self.sigmas,
            self.suspects.iter().map(|((i, j), n)| format!("{i}–{j} ({n})")).collect::<Vec<_>>().join(", ")
        )
    }
}

/// The closure gate on a trained warm start: each link's mean residual on `set` (the samples
/// it was trained on, with known ToF errors) and every 4-cycle's closure.
///
/// Returns an error if a sample's features are not the model's.
pub fn closure(model: &TrainedModel, set: &PairSet, cfg: &ClosureConfig) -> Result<Closure, GpError> {
    Ok(close(link_residuals(model, set, cfg)?, cfg.sigmas))
}

/// Every 4-cycle of `links` and its closure against `sigmas`.
fn close(links: Vec<LinkResidual>, sigmas: f64) -> Closure {
    let index: BTreeMap<(usize, usize), usize> = links.iter().enumerate().map(|(k, l)| ((l.i, l.j), k)).collect();
    let link = |a: usize, b: usize| index.get(&(a.min(b), a.max(b))).map(|&k| &links[k]);
    let mut neighbours: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for l in &links {
        neighbours.entry(l.i).or_default().push(l.j);
        neighbours.entry(l.j).or_default().push(l.i);
    }
    let (mut cycles, mut open, mut worst): (usize, usize, Option<Cycle>) = (0, 0, None);
    let mut in_open: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    // Each 4-cycle once: i its least node, j opposite it (linked to i or not), k < l the two
    // linked to both.
    for (&i, around) in &neighbours {
        for &j in neighbours.keys().filter(|&&j| j > i) {
            let common: Vec<usize> =
                around.iter().copied().filter(|&k| k > i && k != j && link(k, j).is_some()).collect();
            for (a, &k) in common.iter().enumerate() {
                for &l in &common[a + 1..] {
                    let four = [link(i, k), link(k, j), link(j, l), link(l, i)];
                    let [Some(ik), Some(kj), Some(jl), Some(li)] = four else { continue };
                    let residual_m = ik.residual_m - kj.residual_m + jl.residual_m - li.residual_m;
                    let var: f64 = [ik, kj, jl, li].iter().map(|x| x.sigma_m * x.sigma_m).sum();
                    let c = Cycle { nodes: [i, k, j, l], residual_m, sigma_m: var.sqrt() };
                    cycles += 1;
                    if c.sigmas() > sigmas {
                        open += 1;
                        for (a, b) in [(i, k), (k, j), (j, l), (l, i)] {
                            *in_open.entry((a.min(b), a.max(b))).or_default() += 1;
                        }
                    }
                    if worst.as_ref().is_none_or(|w| c.sigmas() > w.sigmas()) {
                        worst = Some(c);
                    }
                }
            }
        }
    }
    let mut suspects: Vec<((usize, usize), usize)> = in_open.into_iter().collect();
    // Most open cycles first; ties in link order (the sort is stable).
    suspects.sort_by_key(|s| std::cmp::Reverse(s.1));
    suspects.truncate(3);
    Closure { links, cycles, open, worst, sigmas, suspects }
}

/// Every link's mean residual and σ, in (i, j) order.
fn link_residuals(model: &TrainedModel, set: &PairSet, cfg: &ClosureConfig) -> Result<Vec<LinkResidual>, GpError> {
    let c = SPEED_OF_LIGHT_MPS;
    let s = &set.samples;
    let mut rows: Vec<Vec<f64>> = Vec::with_capacity(3 * s.len());
    for p in s {
        rows.push(p.features_a.clone());
        rows.push(p.features_c.clone());
        // A second c of weight 0 is not in ε (`PairForm::weights`): left out here too.
        if let super::PairForm::TwoWay { second_c: Some((x, w)), .. } = &p.form
            && *w != 0.0
        {
            rows.push(x.clone());
        }
    }
    let z = model.predict(&rows)?;
    let o = |n: usize| model.node_offsets_s.get(n).copied().unwrap_or(0.0);
    // Per link: count, Σ residual, Σ noise variance, Σ bias variance (m, m²).
    let mut sums: BTreeMap<(usize, usize), (usize, f64, f64, f64)> = BTreeMap::new();
    let mut at = 0;
    for p in s {
        let w = p.form.weights();
        let receptions = if w[2] != 0.0 { 3 } else { 2 };
        let nodes = [p.i, p.j, p.j];
        let (mut mean, mut total, mut bias) = (0.0, 0.0, 0.0);
        for k in 0..receptions {
            let zk = &z[at + k];
            mean += w[k] * (zk.mean_s + o(nodes[k]));
            total += w[k] * w[k] * zk.var_s2;
            bias += w[k] * w[k] * zk.bias_var_s2;
        }
        at += receptions;
        let e = sums.entry((p.i.min(p.j), p.i.max(p.j))).or_default();
        e.0 += 1;
        e.1 += c * (p.tof_error_s - mean);
        e.2 += c * c * (total - bias).max(0.0);
        e.3 += c * c * bias;
    }
    Ok(sums
        .into_iter()
        .map(|((i, j), (count, r, noise, bias))| {
            let n = count as f64;
            let sigma_m = crate::metrics::link_variance_m2(noise, bias, n, cfg.link_sigma_m).sqrt();
            LinkResidual { i, j, count, residual_m: r / n, sigma_m }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Links of every pair of `nodes` with residual o_i + o_j + extra(i, j) and σ 3 cm.
    fn complete(nodes: usize, o: &[f64], extra: impl Fn(usize, usize) -> f64) -> Vec<LinkResidual> {
        let mut links = Vec::new();
        for i in 0..nodes {
            for j in i + 1..nodes {
                links.push(LinkResidual { i, j, count: 10, residual_m: o[i] + o[j] + extra(i, j), sigma_m: 0.03 });
            }
        }
        links
    }

    /// K_n holds 3·C(n, 4) 4-cycles (each four nodes close three ways).
    #[test]
    fn every_4_cycle_is_counted_once() {
        for (n, want) in [(3, 0), (4, 3), (5, 15), (6, 45)] {
            assert_eq!(close(complete(n, &[0.0; 6], |_, _| 0.0), 4.0).cycles, want, "K{n}");
        }
    }

    /// Offsets alone close every cycle, whatever their size; one link's extra bias opens the
    /// cycles through it, and the worst names it with e₁₃ + e₂₄ − e₁₄ − e₂₃ worked by hand.
    #[test]
    fn offsets_close_and_a_links_own_bias_does_not() {
        let o = [0.31, -0.12, 0.07, 0.55];
        let c = close(complete(4, &o, |_, _| 0.0), 4.0);
        assert!(c.closes());
        assert!(c.worst.unwrap().residual_m.abs() < 1e-12);
        // The 2 × 2 bipartite layout: nodes 0, 1 against 2, 3, link 0–2 biased by 0.5 m.
        let bipartite: Vec<LinkResidual> = complete(4, &o, |i, j| if (i, j) == (0, 2) { 0.5 } else { 0.0 })
            .into_iter()
            .filter(|l| l.i < 2 && l.j >= 2)
            .collect();
        let c = close(bipartite, 4.0);
        assert_eq!((c.cycles, c.open), (1, 1));
        let w = c.worst.clone().unwrap();
        assert_eq!(w.nodes, [0, 2, 1, 3]);
        assert!((w.residual_m - 0.5).abs() < 1e-12, "{w:?}");
        assert!((w.sigma_m - 0.06).abs() < 1e-12);
        assert!(c.to_string().contains("cycle 0–2–1–3: residual +0.500 m against σ 0.060 m"), "{c}");
        assert_eq!(c.suspects[0], ((0, 2), 1));
    }
}
