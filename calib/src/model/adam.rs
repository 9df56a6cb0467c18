//! Adam (Kingma & Ba 2015) ascending a bound, stopping when it stops improving.

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
/// Adam's settings and the stopping rule.
#[non_exhaustive]
pub struct AdamConfig {
    /// Step size.
    pub learning_rate: f64,
    /// Decay of the first moment.
    pub beta1: f64,
    /// Decay of the second moment.
    pub beta2: f64,
    /// Added to the second moment's root.
    pub epsilon: f64,
    /// Steps at most.
    pub max_iterations: usize,
    /// Stop when the mean bound over the last `window` iterations beats the window before it
    /// by less than `tolerance` × |bound|.
    pub window: usize,
    /// See `window`.
    pub tolerance: f64,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            learning_rate: 0.01,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
            max_iterations: 2000,
            window: 50,
            tolerance: 1e-4,
        }
    }
}

/// What the optimiser reports after each iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// Steps so far.
    pub iteration: usize,
    /// The bound at this step.
    pub bound: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
/// How an optimisation ended.
pub struct OptimisationSummary {
    /// Steps taken.
    pub iterations: usize,
    /// The last bound.
    pub final_bound: f64,
    /// Whether the stopping rule (not the step limit) ended it.
    pub converged: bool,
}

#[cfg(feature = "train")]
/// Maximise `f` from `x`. `f(x, iteration)` returns the bound and its gradient (it may
/// change its minibatch with the iteration); an error stops the run.
pub fn maximise<E>(
    x: &mut [f64],
    cfg: &AdamConfig,
    mut f: impl FnMut(&[f64], usize) -> Result<(f64, Vec<f64>), E>,
    mut progress: impl FnMut(Progress),
) -> Result<OptimisationSummary, E> {
    let n = x.len();
    let (mut m, mut v) = (vec![0.0; n], vec![0.0; n]);
    let mut history: Vec<f64> = Vec::with_capacity(cfg.max_iterations);
    let mut converged = false;
    for t in 0..cfg.max_iterations {
        let (value, grad) = f(x, t)?;
        history.push(value);
        progress(Progress { iteration: t, bound: value });
        let (b1t, b2t) = (1.0 - cfg.beta1.powi(t as i32 + 1), 1.0 - cfg.beta2.powi(t as i32 + 1));
        for k in 0..n {
            let g = if grad[k].is_finite() { grad[k] } else { 0.0 };
            m[k] = cfg.beta1 * m[k] + (1.0 - cfg.beta1) * g;
            v[k] = cfg.beta2 * v[k] + (1.0 - cfg.beta2) * g * g;
            x[k] += cfg.learning_rate * (m[k] / b1t) / ((v[k] / b2t).sqrt() + cfg.epsilon);
        }
        let w = cfg.window;
        if w > 0 && history.len() >= 2 * w && history.len().is_multiple_of(w) {
            let recent: f64 = history[history.len() - w..].iter().sum::<f64>() / w as f64;
            let before: f64 = history[history.len() - 2 * w..history.len() - w].iter().sum::<f64>() / w as f64;
            if recent - before < cfg.tolerance * recent.abs().max(1.0) {
                converged = true;
                break;
            }
        }
    }
    Ok(OptimisationSummary {
        iterations: history.len(),
        final_bound: history.last().copied().unwrap_or(f64::NAN),
        converged,
    })
}

#[cfg(all(test, feature = "train"))]
mod tests {
    use super::*;

    #[test]
    fn finds_the_maximum_of_a_quadratic() {
        let mut x = vec![3.0, -2.0];
        let cfg = AdamConfig { learning_rate: 0.05, max_iterations: 5000, ..AdamConfig::default() };
        let s = maximise(
            &mut x,
            &cfg,
            |x, _| {
                Ok::<_, ()>((
                    -(x[0] - 1.0).powi(2) - 2.0 * (x[1] + 0.5).powi(2),
                    vec![-2.0 * (x[0] - 1.0), -4.0 * (x[1] + 0.5)],
                ))
            },
            |_| {},
        )
        .unwrap();
        assert!((x[0] - 1.0).abs() < 1e-2 && (x[1] + 0.5).abs() < 1e-2, "{x:?} after {s:?}");
    }
}
