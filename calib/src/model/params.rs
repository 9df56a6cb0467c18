//! The flat, unconstrained parameter vector the optimiser sees, and the chain rule back from
//! the model's own gradients.
//!
//! Per GP: log σ² (unless fixed), log ℓ (one per dimension, or one shared), Z, m, the lower
//! triangle of S with its diagonal as log S_ii (so S keeps a positive diagonal), and μ0 for
//! g; then the per-node offsets o.

use super::KernelKind;
use crate::gp::hetero::{HeteroGrad, HeteroSvgp};
use crate::gp::svgp::{Svgp, SvgpGrad};

fn pack_gp(gp: &Svgp, kind: KernelKind, with_mean0: bool, out: &mut Vec<f64>) {
    if kind == KernelKind::Ard {
        out.push(gp.kernel.variance.ln());
        out.extend(gp.kernel.lengthscales.iter().map(|l| l.ln()));
    } else {
        out.push(gp.kernel.lengthscales[0].ln());
    }
    for d in 0..gp.z.ncols() {
        for i in 0..gp.z.nrows() {
            out.push(gp.z[(i, d)]);
        }
    }
    out.extend_from_slice(&gp.m);
    for j in 0..gp.s.ncols() {
        for i in j..gp.s.nrows() {
            out.push(if i == j { gp.s[(i, i)].abs().max(1e-300).ln() } else { gp.s[(i, j)] });
        }
    }
    if with_mean0 {
        out.push(gp.mean0);
    }
}

fn unpack_gp(gp: &mut Svgp, kind: KernelKind, with_mean0: bool, v: &[f64], k: &mut usize) {
    let mut next = || {
        let x = v[*k];
        *k += 1;
        x
    };
    if kind == KernelKind::Ard {
        gp.kernel.variance = next().exp();
        for l in gp.kernel.lengthscales.iter_mut() {
            *l = next().exp();
        }
    } else {
        gp.kernel.variance = 1.0;
        let l = next().exp();
        gp.kernel.lengthscales.iter_mut().for_each(|x| *x = l);
    }
    for d in 0..gp.z.ncols() {
        for i in 0..gp.z.nrows() {
            gp.z[(i, d)] = next();
        }
    }
    for x in gp.m.iter_mut() {
        *x = next();
    }
    for j in 0..gp.s.ncols() {
        for i in j..gp.s.nrows() {
            let x = next();
            gp.s[(i, j)] = if i == j { x.exp() } else { x };
        }
    }
    if with_mean0 {
        gp.mean0 = next();
    }
}

fn pack_grad(gp: &Svgp, g: &SvgpGrad, kind: KernelKind, with_mean0: bool, out: &mut Vec<f64>) {
    // d/d log x = x · d/dx.
    if kind == KernelKind::Ard {
        out.push(g.kernel.variance * gp.kernel.variance);
        out.extend(g.kernel.lengthscales.iter().zip(&gp.kernel.lengthscales).map(|(d, l)| d * l));
    } else {
        out.push(g.kernel.lengthscales.iter().zip(&gp.kernel.lengthscales).map(|(d, l)| d * l).sum());
    }
    for d in 0..gp.z.ncols() {
        for i in 0..gp.z.nrows() {
            out.push(g.z[(i, d)]);
        }
    }
    out.extend_from_slice(&g.m);
    for j in 0..gp.s.ncols() {
        for i in j..gp.s.nrows() {
            out.push(if i == j { g.s[(i, i)] * gp.s[(i, i)] } else { g.s[(i, j)] });
        }
    }
    if with_mean0 {
        out.push(g.mean0);
    }
}

/// Which parameters are free.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layout {
    /// The kernel's free parameters.
    pub kernel: KernelKind,
    /// Optimise the per-node offsets (warm start) or hold them (per-ToA data with known o).
    pub learn_o: bool,
}

/// The free parameters as one vector (what Adam updates).
pub fn pack(model: &HeteroSvgp, o: &[f64], layout: Layout) -> Vec<f64> {
    let mut v = Vec::new();
    pack_gp(&model.b, layout.kernel, false, &mut v);
    pack_gp(&model.g, layout.kernel, true, &mut v);
    if layout.learn_o {
        v.extend_from_slice(o);
    }
    v
}

/// Write `v` back into the model and offsets.
pub fn unpack(model: &mut HeteroSvgp, o: &mut [f64], layout: Layout, v: &[f64]) {
    let mut k = 0;
    unpack_gp(&mut model.b, layout.kernel, false, v, &mut k);
    unpack_gp(&mut model.g, layout.kernel, true, v, &mut k);
    if layout.learn_o {
        o.copy_from_slice(&v[k..k + o.len()]);
    }
}

/// A gradient in `pack`'s order.
pub fn pack_gradient(model: &HeteroSvgp, grad: &HeteroGrad, layout: Layout) -> Vec<f64> {
    let mut v = Vec::new();
    pack_grad(&model.b, &grad.b, layout.kernel, false, &mut v);
    pack_grad(&model.g, &grad.g, layout.kernel, true, &mut v);
    if layout.learn_o {
        v.extend_from_slice(&grad.o);
    }
    v
}
