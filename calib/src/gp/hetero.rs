//! The heteroscedastic ToA-error model ζ(P) = b(P) + v(P), v ~ N(0, exp g(P)) (eqs. 6–7),
//! its two variational bounds and its predictive distribution.
//!
//! Per-ToA bound (eq. 12), sample n received by node k(n) with known error w_n:
//!   Σ_n [ log N(w_n | μ_b + o_k, r_n) − σ²_g/4 − σ²_b/(2 r_n) ] − KL_b − KL_g,
//!   r_n = exp(μ_g − σ²_g/2).
//! Pairwise bound (eq. 8), pair p = (i, j) with ToA a received at i and c received at j:
//!   Σ_p [ log N(ε_p | (μ_b,a + o_i + μ_b,c + o_j)/2, (r_a + r_c)/4)
//!         − (σ²_g,a + σ²_g,c)/4 − (σ²_b,a/r_a + σ²_b,c/r_c)/2 ] − KL_b − KL_g.
//! Predictive (eq. 10): ζ ~ N(μ_b, σ²_b + exp(μ_g + σ²_g/2)).

use super::GpError;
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
#[derive(Default)]
pub struct BoundWorkspace {
    b: Workspace,
    g: Workspace,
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
        let (fb, fg) = (self.b.factors()?, self.g.factors()?);
        let n = data.w.len();
        let (mut mb, mut vb, mut mg, mut vg) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let (mut dmb, mut dvb, mut dmg, mut dvg) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        // Each data term, summed in order after the sweep (the same bits whatever the threads).
        let mut terms = vec![0.0; n];
        let chunks = n.div_ceil(CHUNK);
        let (chb, chg) = (ws.b.chunks(chunks), ws.g.chunks(chunks));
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
        let outs = ToaChunkOut::split([
            &mut mb, &mut vb, &mut mg, &mut vg, &mut dmb, &mut dvb, &mut dmg, &mut dvg, &mut terms,
        ]);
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
        let sums = |dm: &[f64], dv: &[f64]| (dm.iter().sum::<f64>(), dv.iter().sum::<f64>());
        self.b.backward_finish(&fb, chb, sums(&dmb, &dvb), -1.0, &mut grad.b);
        self.g.backward_finish(&fg, chg, sums(&dmg, &dvg), -1.0, &mut grad.g);
        Ok((value, grad))
    }

    /// Eq. (8) and its gradient (with data-term `weight` as for `toa_bound`).
    pub fn pair_bound(&self, o: &[f64], data: &PairData<'_>, weight: f64) -> Result<(f64, HeteroGrad), GpError> {
        self.pair_bound_with(o, data, weight, &mut BoundWorkspace::default())
    }

    /// `pair_bound` reusing `ws`.
    pub fn pair_bound_with(
        &self,
        o: &[f64],
        data: &PairData<'_>,
        weight: f64,
        ws: &mut BoundWorkspace,
    ) -> Result<(f64, HeteroGrad), GpError> {
        self.check(data.xa)?;
        self.check(data.xc)?;
        let p = data.eps.len();
        // Both ToAs of every pair through one set of marginals (KL counted once).
        let x = Mat::from_fn(2 * p, self.dim(), |r, d| if r < p { data.xa[(r, d)] } else { data.xc[(r - p, d)] });
        let mut fb = self.b.marginals_with(x.as_ref(), std::mem::take(&mut ws.b))?;
        let mut fg = self.g.marginals_with(x.as_ref(), std::mem::take(&mut ws.g))?;
        let mut grad = self.zero_grad(o.len());
        let (mut dmb, mut dvb, mut dmg, mut dvg) =
            (vec![0.0; 2 * p], vec![0.0; 2 * p], vec![0.0; 2 * p], vec![0.0; 2 * p]);
        let mut value = 0.0;
        for k in 0..p {
            let (a, c) = (k, k + p);
            let ra = (fg.mean[a] - 0.5 * fg.var[a]).exp();
            let rc = (fg.mean[c] - 0.5 * fg.var[c]).exp();
            let mean = 0.5 * (fb.mean[a] + o[data.i[k]] + fb.mean[c] + o[data.j[k]]);
            let v = 0.25 * (ra + rc);
            let e = data.eps[k] - mean;
            value += -0.5 * (LN_2PI + v.ln())
                - e * e / (2.0 * v)
                - 0.25 * (fg.var[a] + fg.var[c])
                - 0.5 * (fb.var[a] / ra + fb.var[c] / rc);
            let dmean = e / v;
            dmb[a] = weight * 0.5 * dmean;
            dmb[c] = weight * 0.5 * dmean;
            grad.o[data.i[k]] += weight * 0.5 * dmean;
            grad.o[data.j[k]] += weight * 0.5 * dmean;
            dvb[a] = -weight * 0.5 / ra;
            dvb[c] = -weight * 0.5 / rc;
            let dv = -0.5 / v + e * e / (2.0 * v * v);
            for (idx, r, vb) in [(a, ra, fb.var[a]), (c, rc, fb.var[c])] {
                let dr = 0.25 * dv + 0.5 * vb / (r * r);
                dmg[idx] = weight * r * dr;
                dvg[idx] = weight * (-0.5 * r * dr - 0.25);
            }
        }
        let value = weight * value - fb.kl - fg.kl;
        self.b.backward(x.as_ref(), &mut fb, &dmb, &dvb, -1.0, &mut grad.b);
        self.g.backward(x.as_ref(), &mut fg, &dmg, &dvg, -1.0, &mut grad.g);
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
