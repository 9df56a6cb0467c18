"""How far an f32 on-node calibrator would move the calibrated stamp from the f64 one.

Reference check for results/perf/README.md (issue: an f32 or mixed-precision option only if
its error against f64 stays below 0.1 ps). Takes a saved model (default: the committed
warm-start model), draws 20 000 inputs around its inducing points, and compares b's
predictive mean mu_b = k(Z, x)^T alpha in f64 with three reduced-precision variants.
Usage: python3 scripts/f32_calibrator_error.py [MODEL.json]
"""

import json
import sys

import numpy as np

path = sys.argv[1] if len(sys.argv) > 1 else "results/warm-start/model.json"
m = json.load(open(path))
gp = m["gp"]["b"]
z = np.array(gp["z"])
ls = np.array(gp["kernel"]["lengthscales"])
v = gp["kernel"]["variance"]
M, D = z.shape
K = v * np.exp(-0.5 * (((z[:, None, :] - z[None, :, :]) / ls) ** 2).sum(-1)) + 1e-6 * np.eye(M)
L = np.linalg.cholesky(K)
alpha = np.linalg.solve(L.T, np.array(gp["m"]))
rng = np.random.default_rng(0)
x = z[rng.integers(0, M, 20000)] + 0.3 * rng.standard_normal((20000, D))
d2 = (((x[:, None, :] - z[None, :, :]) / ls) ** 2).sum(-1)
exact = (v * np.exp(-0.5 * d2)) @ alpha
f32 = np.float32
variants = {
    "everything in f32": ((v * np.exp(-0.5 * d2.astype(f32))).astype(f32) @ alpha.astype(f32)).astype(float),
    "kernel values in f32, sums in f64": (v * np.exp(-0.5 * d2.astype(f32))).astype(f32).astype(float) @ alpha,
    "distances in f32, exp and sums in f64": (v * np.exp(-0.5 * d2.astype(f32).astype(float))) @ alpha,
}
print(f"{path}: M = {M}, D = {D}, max |alpha| = {abs(alpha).max():.1f}")
for name, got in variants.items():
    e_ps = abs(got - exact) * m["unit_s"] * 1e12
    print(f"{name:>40}: max {e_ps.max():.4f} ps, 99.9 % {np.quantile(e_ps, 0.999):.4f} ps")
