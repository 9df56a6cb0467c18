//! The heteroscedastic ToA-error model ζ(P) = b(P) + v(P), v ~ N(0, exp g(P)) (eqs. 6–7),
//! its two variational bounds and its predictive distribution.
//!
//! Per-ToA bound (eq. 12), sample n received by node k(n) with known error w_n:
//!   Σ_n [ log N(w_n | μ_b + o_k, r_n) − σ²_g/4 − σ²_b/(2 r_n) ] − KL_b − KL_g,
//!   r_n = exp(μ_g − σ²_g/2).
//! Pairwise bound (eq. 8), pair p = (i, j) with ToA a received at i and c received at j:
//!   Σ_p [ log N(ε_p | (μ_b,a + o_i + μ_b,c + o_j)/2, (r_a + r_c)/4)
//!         − (σ²_g,a + σ²_g,c)/4 − (σ²_b,a/r_a + σ²_b,c/r_c)/2 ] − KL_b − KL_g.
//! Weighted (two-way ranging, docs/physics.md §2a), receptions a at i and c, d at j with
//! weights w_a, w_c, w_d (eq. 8 is w = (½, ½, 0)):
//!   Σ_p [ log N(ε_p | Σ_k w_k (μ_b,k + o_k), Σ_k w_k² r_k)
//!         − Σ_{k: w_k ≠ 0} (σ²_g,k/4 + σ²_b,k/(2 r_k)) ] − KL_b − KL_g.
//! The penalties are eq. 8's per reception: the b term is the bound E[1/V] ≤ 1/(w_k² r_k)
//! eq. 8 takes, whatever the weight; a reception of weight 0 is not in ε and drops out.
//! Predictive (eq. 10): ζ ~ N(μ_b, σ²_b + exp(μ_g + σ²_g/2)).

use super::GpError;
use super::linalg::copy;
use super::svgp::{CHUNK, Chunk, Svgp, SvgpGrad, Workspace, chunk_rows};
use faer::{Mat, MatRef};
#[cfg(feature = "parallel")]
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

const LN_2PI: f64 = 1.837_877_066_409_345_5;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
/// The heteroscedastic model: b for the mean of the ToA error, g for its log-variance.
pub struct HeteroSvgp {
    /// The mean (bias) GP b.
    pub b: Svgp,
    /// The log-variance GP g (its `mean0` is μ0).
    pub g: Svgp,
}

/// Buffers of both GPs, reused across bound evaluations.
pub struct BoundWorkspace {
    b: Workspace,
    g: Workspace,
    /// Per-row vectors of a bound (marginals, upstream derivatives, data terms).
    rows: [Vec<f64>; 9],
    /// The pairwise bound's inputs, both ToAs of every pair.
    x: Mat<f64>,
}

impl Default for BoundWorkspace {
    fn default() -> Self {
        BoundWorkspace {
            b: Workspace::default(),
            g: Workspace::default(),
            rows: Default::default(),
            x: Mat::zeros(0, 0),
        }
    }
}

/// The per-row vectors at length `n`, their entries left as they were (every one a bound
/// reads, it writes first).
fn rows(rows: &mut [Vec<f64>; 9], n: usize) -> &mut [Vec<f64>; 9] {
    for v in rows.iter_mut() {
        v.resize(n, 0.0);
    }
    rows
}

#[derive(Clone, Debug, PartialEq)]
/// Gradients of a bound with respect to both GPs and the offsets.
pub struct HeteroGrad {
    /// With respect to b.
    pub b: SvgpGrad,
    /// With respect to g.
    pub g: SvgpGrad,
    /// With respect to each o.
    pub o: Vec<f64>,
}

/// Predictive moments at a set of inputs.
#[derive(Clone, Debug, PartialEq)]
pub struct Predictive {
    /// Mean of b.
    pub mean_b: Vec<f64>,
    /// Variance of b.
    pub var_b: Vec<f64>,
    /// Mean of g.
    pub mean_g: Vec<f64>,
    /// Variance of g.
    pub var_g: Vec<f64>,
    /// σ²_b + exp(μ_g + σ²_g/2): the variance of ζ.
    pub var_zeta: Vec<f64>,
}

/// The per-ToA training set: features (N × D), known ToA errors, receiving node.
pub struct ToaData<'a> {
    /// Standardised features.
    pub x: MatRef<'a, f64>,
    /// Known ToA errors, in the model's unit.
    pub w: &'a [f64],
    /// Receiving node of each.
    pub node: &'a [usize],
}

/// The pairwise training set: features of the two ToAs of each pair, the ToF error ε (s),
/// and the two nodes.
pub struct PairData<'a> {
    /// Features of ToA "a" (received at i).
    pub xa: MatRef<'a, f64>,
    /// Features of ToA "c" (received at j).
    pub xc: MatRef<'a, f64>,
    /// ToF errors, in the model's unit.
    pub eps: &'a [f64],
    /// First node of each pair.
    pub i: &'a [usize],
    /// Second node of each pair.
    pub j: &'a [usize],
    /// Each sample's weights on its receptions a, c and d; `None`: every sample is an SM-NR
    /// pair, (½, ½, 0).
    pub weights: Option<&'a [[f64; 3]]>,
    /// Features of a second reception at j (DS-TWR's final), one row per sample; rows of
    /// samples whose w_d is 0 are not read.
    pub xd: Option<MatRef<'a, f64>>,
}

/// One chunk's rows of every per-ToA vector of `toa_bound_with`'s sweep.
struct ToaChunkOut<'a> {
    mb: &'a mut [f64],
    vb: &'a mut [f64],
    mg: &'a mut [f64],
    vg: &'a mut [f64],
    dmb: &'a mut [f64],
    dvb: &'a mut [f64],
    dmg: &'a mut [f64],
    dvg: &'a mut [f64],
    terms: &'a mut [f64],
}

impl<'a> ToaChunkOut<'a> {
    /// The vectors (all of one length) cut into chunks of `CHUNK` rows, in order.
    fn split(vectors: [&'a mut Vec<f64>; 9]) -> Vec<Self> {
        let mut cut = vectors.map(|v| v.chunks_mut(CHUNK));
        let mut out = Vec::new();
        while let [Some(mb), Some(vb), Some(mg), Some(vg), Some(dmb), Some(dvb), Some(dmg), Some(dvg), Some(terms)] =
            cut.each_mut().map(|c| c.next())
        {
            out.push(ToaChunkOut { mb, vb, mg, vg, dmb, dvb, dmg, dvg, terms });
        }
        out
    }
}

impl HeteroSvgp {
    /// Features.
    pub fn dim(&self) -> usize {
        self.b.dim()
    }

    fn zero_grad(&self, nodes: usize) -> HeteroGrad {
        HeteroGrad {
            b: SvgpGrad::zeros(self.b.inducing(), self.dim()),
            g: SvgpGrad::zeros(self.g.inducing(), self.dim()),
            o: vec![0.0; nodes],
        }
    }

    fn check(&self, x: MatRef<'_, f64>) -> Result<(), GpError> {
        if x.ncols() != self.dim() {
            return Err(GpError::Dimension { expected: self.dim(), got: x.ncols() });
        }
        Ok(())
    }

    /// Every part of a training set as long as the first, and every node within the offsets.
    fn check_lengths(parts: &[(&'static str, usize)], nodes: &[&[usize]], offsets: usize) -> Result<(), GpError> {
        let expected = parts.first().map_or(0, |p| p.1);
        if let Some(&(what, got)) = parts.iter().find(|p| p.1 != expected) {
            return Err(GpError::Length { what, expected, got });
        }
        if let Some(&node) = nodes.iter().flat_map(|n| n.iter()).find(|&&n| n >= offsets) {
            return Err(GpError::Node { node, nodes: offsets });
        }
        Ok(())
    }

    /// Eq. (12) and its gradient. `weight` multiplies the data term (N_total / N_batch for
    /// minibatches; 1 for full batch).
    pub fn toa_bound(&self, o: &[f64], data: &ToaData<'_>, weight: f64) -> Result<(f64, HeteroGrad), GpError> {
        self.toa_bound_with(o, data, weight, &mut BoundWorkspace::default())
    }

    /// `toa_bound` reusing `ws` (no large allocations in a training loop).
    pub fn toa_bound_with(
        &self,
        o: &[f64],
        data: &ToaData<'_>,
        weight: f64,
        ws: &mut BoundWorkspace,
    ) -> Result<(f64, HeteroGrad), GpError> {
        self.check(data.x)?;
        let n = data.w.len();
        Self::check_lengths(&[("w", n), ("x", data.x.nrows()), ("node", data.node.len())], &[data.node], o.len())?;
        let (fb, fg) = (self.b.factors()?, self.g.factors()?);
        let chunks = n.div_ceil(CHUNK);
        let (chb, chg) = (ws.b.chunks(chunks), ws.g.chunks(chunks));
        // Marginals, upstream derivatives, and each data term (summed in order after the
        // sweep: the same bits whatever the threads).
        let [mb, vb, mg, vg, dmb, dvb, dmg, dvg, terms] = rows(&mut ws.rows, n);
        // One sweep over the data: per chunk both GPs' marginals, the eq. (12) terms and their
        // derivatives, then both GPs' backward passes while the chunk's K_mx are in cache.
        let per_chunk = |c: usize, (chb, chg): (&mut Chunk, &mut Chunk), out: ToaChunkOut<'_>| {
            let xc = chunk_rows(data.x, c);
            let start = c * CHUNK;
            self.b.forward_chunk(&fb, xc, chb, out.mb, out.vb);
            self.g.forward_chunk(&fg, xc, chg, out.mg, out.vg);
            for i in 0..xc.nrows() {
                let k = start + i;
                let r = (out.mg[i] - 0.5 * out.vg[i]).exp();
                let e = data.w[k] - out.mb[i] - o[data.node[k]];
                let q = e * e + out.vb[i];
                out.terms[i] = -0.5 * (LN_2PI + r.ln()) - q / (2.0 * r) - 0.25 * out.vg[i];
                out.dmb[i] = weight * e / r;
                out.dvb[i] = -weight / (2.0 * r);
                // ∂/∂ log r = −½ + q/(2r); log r = μ_g − σ²_g/2.
                let dlogr = -0.5 + q / (2.0 * r);
                out.dmg[i] = weight * dlogr;
                out.dvg[i] = weight * (-0.5 * dlogr - 0.25);
            }
            self.b.backward_chunk(&fb, xc, chb, out.dmb, out.dvb);
            self.g.backward_chunk(&fg, xc, chg, out.dmg, out.dvg);
        };
        let outs = ToaChunkOut::split([mb, vb, mg, vg, dmb, dvb, dmg, dvg, terms]);
        #[cfg(feature = "parallel")]
        chb.par_iter_mut()
            .zip(chg.par_iter_mut())
            .zip(outs)
            .enumerate()
            .for_each(|(c, (chs, out))| per_chunk(c, chs, out));
        #[cfg(not(feature = "parallel"))]
        chb.iter_mut().zip(chg.iter_mut()).zip(outs).enumerate().for_each(|(c, (chs, out))| per_chunk(c, chs, out));
        let mut grad = self.zero_grad(o.len());
        let mut value = 0.0;
        for k in 0..n {
            value += terms[k];
            grad.o[data.node[k]] += dmb[k];
        }
        let value = weight * value - fb.kl - fg.kl;
        self.b.backward_finish(&fb, chb, dmb, dvb, -1.0, &mut grad.b);
        self.g.backward_finish(&fg, chg, dmg, dvg, -1.0, &mut grad.g);
        Ok((value, grad))
    }

    /// Eq. (8) and its gradient (with data-term `weight` as for `toa_bound`).
    pub fn pair_bound(&self, o: &[f64], data: &PairData<'_>, weight: f64) -> Result<(f64, HeteroGrad), GpError> {
        self.pair_bound_with(o, data, weight, &mut BoundWorkspace::default())
    }

    /// Checks a pair set against the model and the offsets, and stacks every reception of
    /// every sample into `x` (a, then c, then d when given): one set of marginals for all,
    /// the KL counted once. Returns the receptions per sample.
    fn stack_receptions(&self, o: &[f64], data: &PairData<'_>, x: &mut Mat<f64>) -> Result<usize, GpError> {
        self.check(data.xa)?;
        self.check(data.xc)?;
        let p = data.eps.len();
        let mut parts = vec![("eps", p), ("xa", data.xa.nrows()), ("xc", data.xc.nrows())];
        parts.extend([("i", data.i.len()), ("j", data.j.len())]);
        if let Some(xd) = data.xd {
            self.check(xd)?;
            parts.push(("xd", xd.nrows()));
        }
        parts.extend(data.weights.map(|w| ("weights", w.len())));
        Self::check_lengths(&parts, &[data.i, data.j], o.len())?;
        if data.xd.is_none() && data.weights.is_some_and(|w| w.iter().any(|w| w[2] != 0.0)) {
            // A weight on the second c reception needs its features.
            return Err(GpError::Length { what: "xd", expected: p, got: 0 });
        }
        let receptions = if data.xd.is_some() { 3 } else { 2 };
        if x.nrows() != receptions * p || x.ncols() != self.dim() {
            *x = Mat::zeros(receptions * p, self.dim());
        }
        copy(x.as_mut().subrows_mut(0, p), data.xa);
        copy(x.as_mut().subrows_mut(p, p), data.xc);
        if let Some(xd) = data.xd {
            copy(x.as_mut().subrows_mut(2 * p, p), xd);
        }
        Ok(receptions)
    }

    /// `pair_bound` reusing `ws`.
    pub fn pair_bound_with(
        &self,
        o: &[f64],
        data: &PairData<'_>,
        weight: f64,
        ws: &mut BoundWorkspace,
    ) -> Result<(f64, HeteroGrad), GpError> {
        let receptions = self.stack_receptions(o, data, &mut ws.x)?;
        let p = data.eps.len();
        let x = ws.x.as_ref();
        let mut fb = self.b.marginals_with(x, std::mem::take(&mut ws.b))?;
        let mut fg = self.g.marginals_with(x, std::mem::take(&mut ws.g))?;
        let mut grad = self.zero_grad(o.len());
        let [dmb, dvb, dmg, dvg, ..] = rows(&mut ws.rows, receptions * p);
        let r = |idx: usize| (fg.mean[idx] - 0.5 * fg.var[idx]).exp();
        let mut value = 0.0;
        for k in 0..p {
            let (a, c, d) = (k, k + p, k + 2 * p);
            let (ra, rc) = (r(a), r(c));
            let w = data.weights.map_or([0.5, 0.5, 0.0], |w| w[k]);
            let rd = if w[2] != 0.0 { r(d) } else { 0.0 };
            let (mean, v) = match data.weights {
                // Eq. (8) as printed (the SM-NR bits).
                None => (0.5 * (fb.mean[a] + o[data.i[k]] + fb.mean[c] + o[data.j[k]]), 0.25 * (ra + rc)),
                Some(_) => {
                    let mut mean = w[0] * (fb.mean[a] + o[data.i[k]]) + w[1] * (fb.mean[c] + o[data.j[k]]);
                    let mut v = w[0] * w[0] * ra + w[1] * w[1] * rc;
                    if w[2] != 0.0 {
                        mean += w[2] * (fb.mean[d] + o[data.j[k]]);
                        v += w[2] * w[2] * rd;
                    }
                    (mean, v)
                }
            };
            let e = data.eps[k] - mean;
            let dmean = e / v;
            let dv = -0.5 / v + e * e / (2.0 * v * v);
            let fit = -0.5 * (LN_2PI + v.ln()) - e * e / (2.0 * v);
            let nodes = [data.i[k], data.j[k], data.j[k]];
            let mut penalty = 0.0;
            for (slot, (idx, rr)) in [(a, ra), (c, rc), (d, rd)].into_iter().enumerate().take(receptions) {
                if w[slot] == 0.0 {
                    // Not in ε: no data term, and its row's derivatives are zero.
                    (dmb[idx], dvb[idx], dmg[idx], dvg[idx]) = (0.0, 0.0, 0.0, 0.0);
                    continue;
                }
                penalty += 0.25 * fg.var[idx] + 0.5 * fb.var[idx] / rr;
                dmb[idx] = weight * w[slot] * dmean;
                grad.o[nodes[slot]] += weight * w[slot] * dmean;
                dvb[idx] = -weight * 0.5 / rr;
                let dr = w[slot] * w[slot] * dv + 0.5 * fb.var[idx] / (rr * rr);
                dmg[idx] = weight * rr * dr;
                dvg[idx] = weight * (-0.5 * rr * dr - 0.25);
            }
            value += match data.weights {
                None => fit - 0.25 * (fg.var[a] + fg.var[c]) - 0.5 * (fb.var[a] / ra + fb.var[c] / rc),
                Some(_) => fit - penalty,
            };
        }
        let value = weight * value - fb.kl - fg.kl;
        self.b.backward(x, &mut fb, dmb, dvb, -1.0, &mut grad.b)?;
        self.g.backward(x, &mut fg, dmg, dvg, -1.0, &mut grad.g)?;
        ws.b = fb.into_workspace();
        ws.g = fg.into_workspace();
        Ok((value, grad))
    }

    /// Eq. (10) at the rows of `x`.
    pub fn predictive(&self, x: MatRef<'_, f64>) -> Result<Predictive, GpError> {
        self.check(x)?;
        let fb = self.b.marginals(x)?;
        let fg = self.g.marginals(x)?;
        let var_zeta =
            fb.var.iter().zip(fg.mean.iter().zip(&fg.var)).map(|(vb, (mg, vg))| vb + (mg + 0.5 * vg).exp()).collect();
        Ok(Predictive { mean_b: fb.mean, var_b: fb.var, mean_g: fg.mean, var_g: fg.var, var_zeta })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gp::kernel::ArdRbf;

    fn gp(m: usize, d: usize, mean0: f64, seed: f64) -> Svgp {
        let u = |k: usize| ((k as f64 + 1.0) * seed).sin();
        Svgp {
            kernel: ArdRbf { variance: 0.7, lengthscales: (0..d).map(|k| 0.8 + 0.5 * u(k).abs()).collect() },
            z: Mat::from_fn(m, d, |i, j| u(i * d + j + 7)),
            m: (0..m).map(|k| 0.5 * u(k + 100)).collect(),
            s: Mat::from_fn(m, m, |i, j| match i.cmp(&j) {
                std::cmp::Ordering::Equal => 0.5,
                std::cmp::Ordering::Greater => 0.01 * u(i * m + j + 300),
                std::cmp::Ordering::Less => 0.0,
            }),
            mean0,
        }
    }

    fn model() -> HeteroSvgp {
        HeteroSvgp { b: gp(9, 3, 0.0, 0.37), g: gp(7, 3, -1.0, 0.61) }
    }

    /// Inputs for both bounds: x (and xc for the pairs' second ToAs), errors, two node lists.
    struct Set {
        x: Mat<f64>,
        xc: Mat<f64>,
        w: Vec<f64>,
        i: Vec<usize>,
        j: Vec<usize>,
    }

    fn data(n: usize, shift: f64) -> Set {
        Set {
            x: Mat::from_fn(n, 3, |i, d| ((i * 3 + d) as f64 * 0.77 + shift).sin() * 1.5),
            xc: Mat::from_fn(n, 3, |i, d| ((i * 5 + d) as f64 * 0.31 - shift).cos()),
            w: (0..n).map(|i| (i as f64 * 0.13 + shift).sin()).collect(),
            i: (0..n).map(|i| i % 4).collect(),
            j: (0..n).map(|i| (i + 1) % 4).collect(),
        }
    }

    fn bits(v: f64, g: &HeteroGrad) -> Vec<u64> {
        let mut out = vec![v.to_bits()];
        for s in [&g.b, &g.g] {
            out.push(s.mean0.to_bits());
            out.push(s.kernel.variance.to_bits());
            out.extend(s.kernel.lengthscales.iter().chain(&s.m).map(|x| x.to_bits()));
            out.extend(
                (0..s.z.ncols())
                    .flat_map(|j| (0..s.z.nrows()).map(move |i| (i, j)))
                    .map(|(i, j)| s.z[(i, j)].to_bits()),
            );
            out.extend(
                (0..s.s.ncols())
                    .flat_map(|j| (0..s.s.nrows()).map(move |i| (i, j)))
                    .map(|(i, j)| s.s[(i, j)].to_bits()),
            );
        }
        out.extend(g.o.iter().map(|x| x.to_bits()));
        out
    }

    /// The workspace's buffers are reused without being cleared: a bound after others of other
    /// sizes in the same workspace gives a fresh workspace's bits.
    #[test]
    fn a_reused_workspace_gives_a_fresh_ones_bits() {
        let (model, o) = (model(), [0.01, -0.02, 0.03, 0.0]);
        let mut ws = BoundWorkspace::default();
        // 1100 rows: three chunks, the last one part-full.
        for (n, shift) in [(1100, 0.0), (300, 0.5), (1100, 1.0), (40, 2.0), (1100, 0.25)] {
            let Set { x, xc, w, i, j } = data(n, shift);
            let toa = ToaData { x: x.as_ref(), w: &w, node: &i };
            let (v, g) = model.toa_bound_with(&o, &toa, 1.5, &mut ws).unwrap();
            let (vf, gf) = model.toa_bound(&o, &toa, 1.5).unwrap();
            assert_eq!(bits(v, &g), bits(vf, &gf), "per-ToA, {n} rows");
            let pairs = PairData { xa: x.as_ref(), xc: xc.as_ref(), eps: &w, i: &i, j: &j, weights: None, xd: None };
            let (v, g) = model.pair_bound_with(&o, &pairs, 1.5, &mut ws).unwrap();
            let (vf, gf) = model.pair_bound(&o, &pairs, 1.5).unwrap();
            assert_eq!(bits(v, &g), bits(vf, &gf), "pairwise, {n} pairs");
        }
    }

    #[test]
    fn parts_of_other_lengths_and_nodes_beyond_the_offsets_are_typed_errors() {
        let (model, o) = (model(), [0.0; 4]);
        let Set { x, xc, w, i, j } = data(20, 0.0);
        let short = &w[..19];
        let err = model.toa_bound(&o, &ToaData { x: x.as_ref(), w: short, node: &i }, 1.0).unwrap_err();
        assert_eq!(err, GpError::Length { what: "x", expected: 19, got: 20 });
        let err = model.toa_bound(&o[..3], &ToaData { x: x.as_ref(), w: &w, node: &i }, 1.0).unwrap_err();
        assert_eq!(err, GpError::Node { node: 3, nodes: 3 });
        let pairs = PairData { xa: x.as_ref(), xc: xc.subrows(0, 19), eps: &w, i: &i, j: &j, weights: None, xd: None };
        assert_eq!(
            model.pair_bound(&o, &pairs, 1.0).unwrap_err(),
            GpError::Length { what: "xc", expected: 20, got: 19 }
        );
        let pairs = PairData { xa: x.as_ref(), xc: xc.as_ref(), eps: &w, i: &i, j: &j, weights: None, xd: None };
        assert_eq!(model.pair_bound(&o[..3], &pairs, 1.0).unwrap_err(), GpError::Node { node: 3, nodes: 3 });
        // A weight on a second reception whose features are not given.
        let weights = vec![[0.5, 0.3, 0.2]; 20];
        let pairs = PairData { weights: Some(&weights), ..pairs };
        assert_eq!(
            model.pair_bound(&o, &pairs, 1.0).unwrap_err(),
            GpError::Length { what: "xd", expected: 20, got: 0 }
        );
        // One GP's backward pass with upstream derivatives for fewer rows than its marginals.
        let mut fwd = model.b.marginals(x.as_ref()).unwrap();
        let mut grad = SvgpGrad::zeros(model.b.inducing(), model.dim());
        let before = grad.clone();
        let err = model.b.backward(x.as_ref(), &mut fwd, &w, short, 1.0, &mut grad).unwrap_err();
        assert_eq!(err, GpError::Length { what: "dvar", expected: 20, got: 19 });
        assert_eq!(grad, before);
    }
}
