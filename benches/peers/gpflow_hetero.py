"""The peer of `cargo bench -p calib --bench bounds` (per-ToA, N = 10^4, M = 100, D = 8) in
GPflow 2.11: the same heteroscedastic SVGP (two latent GPs, b the ToA error's mean and g its
log-variance, each with its own ARD squared-exponential kernel and M inducing points,
whitened, full-rank q), the same data sizes, full batch, analytic variational expectations
(no quadrature, as in catoa: E_q[log N(y | f_b, exp f_g)] in closed form).

One timed unit = one Adam step, i.e. the bound, its gradient with respect to every parameter
and the update (the update is O(M^2), negligible). The step is compiled once by tf.function
and warmed up; the median over `--steps` steps is printed as `median_ms <value>`.

Run by benches/peers/run.sh, which pins the versions; not part of CI.
"""

import argparse
import os
import statistics
import time

# GPflow 2.11 trains with tf-keras's optimisers (Keras 3's Adam has no `minimize`).
os.environ.setdefault("TF_USE_LEGACY_KERAS", "1")

import numpy as np
import tensorflow as tf
import gpflow
from gpflow.likelihoods import MultiLatentLikelihood


class AnalyticHeteroscedasticGaussian(MultiLatentLikelihood):
    """y ~ N(f_b, exp(f_g)); two latent GPs, analytic variational expectations."""

    def __init__(self):
        super().__init__(latent_dim=2)

    def _log_prob(self, X, F, Y):
        mu, log_var = F[:, :1], F[:, 1:]
        return tf.reduce_sum(
            -0.5 * np.log(2 * np.pi) - 0.5 * log_var - 0.5 * tf.square(Y - mu) * tf.exp(-log_var), axis=-1
        )

    def _variational_expectations(self, X, Fmu, Fvar, Y):
        mb, mg = Fmu[:, :1], Fmu[:, 1:]
        vb, vg = Fvar[:, :1], Fvar[:, 1:]
        # E[exp(-g)] = exp(-mg + vg / 2) for g ~ N(mg, vg).
        inv = tf.exp(-mg + 0.5 * vg)
        return tf.reduce_sum(
            -0.5 * np.log(2 * np.pi) - 0.5 * mg - 0.5 * (tf.square(Y - mb) + vb) * inv, axis=-1
        )

    def _predict_mean_and_var(self, X, Fmu, Fvar):
        raise NotImplementedError

    def _predict_log_density(self, X, Fmu, Fvar, Y):
        raise NotImplementedError


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=10_000)
    p.add_argument("--m", type=int, default=100)
    p.add_argument("--d", type=int, default=8)
    p.add_argument("--steps", type=int, default=30)
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args()

    rng = np.random.default_rng(a.seed)
    X = rng.uniform(-1, 1, (a.n, a.d))
    Y = (0.3 * np.sin(3 * X[:, :1]) + 0.1 * rng.standard_normal((a.n, 1))).astype(np.float64)
    kernel = gpflow.kernels.SeparateIndependent(
        [gpflow.kernels.SquaredExponential(lengthscales=np.ones(a.d)) for _ in range(2)]
    )
    Z = [rng.uniform(-1, 1, (a.m, a.d)) for _ in range(2)]
    iv = gpflow.inducing_variables.SeparateIndependentInducingVariables(
        [gpflow.inducing_variables.InducingPoints(z) for z in Z]
    )
    model = gpflow.models.SVGP(
        kernel=kernel,
        likelihood=AnalyticHeteroscedasticGaussian(),
        inducing_variable=iv,
        num_latent_gps=2,
        whiten=True,
        q_diag=False,
    )
    data = (tf.constant(X), tf.constant(Y))
    loss = model.training_loss_closure(data, compile=False)
    opt = tf.optimizers.Adam(0.01)

    @tf.function
    def step():
        opt.minimize(loss, model.trainable_variables)

    for _ in range(3):
        step()
    times = []
    for _ in range(a.steps):
        t = time.perf_counter()
        step()
        times.append(time.perf_counter() - t)
    print(f"gpflow {gpflow.__version__} tensorflow {tf.__version__} threads {tf.config.threading.get_intra_op_parallelism_threads()}")
    print(f"median_ms {1e3 * statistics.median(times):.2f}")
    print(f"min_ms {1e3 * min(times):.2f} max_ms {1e3 * max(times):.2f} steps {a.steps}")


if __name__ == "__main__":
    main()
