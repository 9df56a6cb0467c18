//! The settings a user trains with (CLI flags, Python keywords, a scenario's `[experiment.model]`),
//! and the optimiser configuration they map to.

use super::{AdamConfig, KernelKind, ModelConfig};

/// Training settings, with the defaults the CLI, the Python package and scenarios share.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub struct TrainSettings {
    /// Inducing points of b.
    pub inducing_b: usize,
    /// Inducing points of g.
    pub inducing_g: usize,
    /// Kernel family.
    pub kernel: KernelKind,
    /// Adam steps at most.
    pub iterations: usize,
    /// Adam's step size.
    pub learning_rate: f64,
    /// Minibatch size; `None` for full batch.
    pub batch_size: Option<usize>,
    /// Seeds the inducing-point initialisation and the minibatch shuffles.
    pub seed: u64,
}

impl Default for TrainSettings {
    fn default() -> Self {
        TrainSettings {
            inducing_b: 16,
            inducing_g: 8,
            kernel: KernelKind::Ard,
            iterations: 800,
            learning_rate: 0.02,
            batch_size: None,
            seed: 0,
        }
    }
}

/// A training setting out of its bounds.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{field} = {value}: {bound}")]
pub struct SettingsError {
    /// The setting (as the Python keyword and the scenario key name it; the CLI flag is the
    /// same with dashes).
    pub field: &'static str,
    /// Its value.
    pub value: String,
    /// What it must be.
    pub bound: String,
}

/// Adam steps a training may take at most.
pub const MAX_ITERATIONS: usize = 1_000_000;

impl TrainSettings {
    /// Check every setting's bounds.
    ///
    /// Returns an error naming the first setting out of bounds: an inducing count outside
    /// 1..=[`super::MAX_INDUCING`], iterations outside 1..=[`MAX_ITERATIONS`], a learning rate
    /// that is not a finite number above 0, or a batch size of 0.
    pub fn validate(&self) -> Result<(), SettingsError> {
        self.config().validate()
    }

    /// The optimiser configuration (Adam's other constants at their defaults).
    pub fn config(&self) -> ModelConfig {
        ModelConfig {
            inducing_b: self.inducing_b,
            inducing_g: self.inducing_g,
            kernel: self.kernel,
            adam: AdamConfig {
                learning_rate: self.learning_rate,
                max_iterations: self.iterations,
                ..AdamConfig::default()
            },
            batch_size: self.batch_size,
            seed: self.seed,
            ..ModelConfig::default()
        }
    }
}
