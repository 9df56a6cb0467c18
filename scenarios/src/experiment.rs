//! Calibration experiments: simulate every topology of a scenario, pool the pair
//! measurements, split them, fit the methods on the training part and score them on the rest.

use crate::build;
use crate::oracle::TestMeanTruth;
use crate::run::{RunError, run_scenario};
use crate::schema::{ExperimentSpec, Scenario};
use calib::baselines::catoa::Catoa;
use calib::baselines::oracle::Oracle;
use calib::baselines::per_pair::PerPair;
use calib::baselines::raw::Raw;
use calib::baselines::shalaby2023::Shalaby2023;
use calib::baselines::{Calibration, FitError, PairMeasurement};
use calib::cold_start::SPEED_OF_LIGHT_MPS;
use calib::metrics::{ErrorStats, UncertaintyStats, error_stats, uncertainty_stats};
use calib::model::{AdamConfig, ModelConfig, PairSet, TrainError, TrainedModel, train_pairwise};
use rand::seq::SliceRandom;
use serde::Serialize;
use sim_core::RngStreams;

#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error(transparent)]
    Run(#[from] RunError),
    #[error("no pair measurement with diagnostics: every frame was lost, or the radio is not the DW1000")]
    NoData,
    #[error(transparent)]
    Fit(#[from] FitError),
    #[error("training the CATOA model failed: {0}")]
    Train(#[from] TrainError),
}

/// One method's test errors and their statistics.
#[derive(Clone, Debug, Serialize)]
pub struct MethodResult {
    pub name: String,
    #[serde(skip)]
    pub errors_m: Vec<f64>,
    pub stats: ErrorStats,
    /// For methods with a variance.
    pub uncertainty: Option<UncertaintyStats>,
    /// Test pairs the method could not correct.
    pub skipped: usize,
    pub parameters: usize,
}

#[derive(Clone, Debug)]
pub struct ExperimentResult {
    pub topologies: usize,
    pub train_pairs: usize,
    pub test_pairs: usize,
    pub methods: Vec<MethodResult>,
    pub model: Option<TrainedModel>,
    /// The summary of each topology's simulation.
    pub runs: Vec<crate::summary::Summary>,
}

fn model_config(e: &ExperimentSpec, seed: u64) -> ModelConfig {
    let m = &e.model;
    ModelConfig {
        inducing_b: m.inducing_b,
        inducing_g: m.inducing_g,
        kernel: m.kernel,
        adam: AdamConfig { learning_rate: m.learning_rate, max_iterations: m.iterations, ..AdamConfig::default() },
        batch_size: m.batch_size,
        seed,
        ..ModelConfig::default()
    }
}

fn pair_set(train: &[PairMeasurement], nodes: usize) -> PairSet {
    PairSet {
        features_a: train.iter().map(|m| m.features_a.clone()).collect(),
        features_c: train.iter().map(|m| m.features_c.clone()).collect(),
        tof_error_s: train.iter().map(|m| (m.raw_range_m - m.true_range_m) / SPEED_OF_LIGHT_MPS).collect(),
        i: train.iter().map(|m| m.i).collect(),
        j: train.iter().map(|m| m.j).collect(),
        nodes,
    }
}

fn score(method: &dyn Calibration, test: &[PairMeasurement]) -> MethodResult {
    let mut errors = Vec::with_capacity(test.len());
    let mut variances = Vec::new();
    let mut skipped = 0;
    for m in test {
        match method.correct(m) {
            Some(c) => {
                errors.push(c.range_m - m.true_range_m);
                if let Some(v) = c.variance_m2 {
                    variances.push(v);
                }
            }
            None => skipped += 1,
        }
    }
    let uncertainty =
        (!variances.is_empty() && variances.len() == errors.len()).then(|| uncertainty_stats(&errors, &variances));
    MethodResult {
        name: method.name().to_string(),
        stats: error_stats(&errors),
        errors_m: errors,
        uncertainty,
        skipped,
        parameters: method.parameters(),
    }
}

/// Run the experiment of a validated scenario that has one.
pub fn run_experiment(s: &Scenario, mut progress: impl FnMut(&str)) -> Result<ExperimentResult, ExperimentError> {
    let Some(e) = &s.experiment else { return Err(ExperimentError::NoData) };
    let streams = RngStreams::new(s.seed);
    let topologies = build::topologies(s, &streams).len();
    let mut data = Vec::new();
    let mut runs = Vec::with_capacity(topologies);
    for t in 0..topologies {
        progress(&format!("simulating topology {}/{topologies}", t + 1));
        let Some(one) = build::with_topology(s, &streams, t) else { break };
        let out = run_scenario(&one, None, false)?;
        runs.push(out.summary.clone());
        data.extend(out.samples.iter().filter_map(|smp| smp.measurement()));
    }
    if data.is_empty() {
        return Err(ExperimentError::NoData);
    }
    data.shuffle(&mut RngStreams::new(e.split_seed).stream(&sim_core::key!("split")));
    let cut = ((data.len() as f64 * e.train_fraction).round() as usize).clamp(1, data.len() - 1);
    let (train, test) = data.split_at(cut);
    let nodes = s.nodes.count as usize;
    let mut methods = Vec::new();
    let mut model = None;
    for name in &e.methods {
        progress(&format!("fitting {name}"));
        let result = match name.as_str() {
            "raw" => score(&Raw, test),
            "shalaby2023" => score(&Shalaby2023::fit(nodes, train)?, test),
            "per-pair" => score(&PerPair::fit(train)?, test),
            "oracle" => score(&Oracle { truth: TestMeanTruth::from_test(test) }, test),
            "catoa" => {
                let trained = train_pairwise(&model_config(e, s.seed), &pair_set(train, nodes), |_| {})?;
                let catoa = Catoa { offsets_s: trained.node_offsets_s.clone(), model: trained };
                let r = score(&catoa, test);
                model = Some(catoa.model);
                r
            }
            // Validation admits only the names above.
            _ => continue,
        };
        methods.push(result);
    }
    Ok(ExperimentResult { topologies, train_pairs: train.len(), test_pairs: test.len(), methods, model, runs })
}

/// What summary.json records of an experiment beside the per-method RMSE.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ExperimentSummary {
    pub kind: &'static str,
    pub topologies: usize,
    pub train_pairs: usize,
    pub test_pairs: usize,
    pub methods: Vec<MethodSummary>,
    /// catoa's RMSE over the oracle's, when both ran.
    pub catoa_over_oracle: Option<f64>,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct MethodSummary {
    pub name: String,
    pub stats: ErrorStats,
    pub uncertainty: Option<UncertaintyStats>,
    pub skipped: usize,
    pub parameters: usize,
}

impl ExperimentResult {
    pub fn summary(&self) -> ExperimentSummary {
        let rmse = |n: &str| self.methods.iter().find(|m| m.name == n).map(|m| m.stats.rmse);
        ExperimentSummary {
            kind: "warm_start",
            topologies: self.topologies,
            train_pairs: self.train_pairs,
            test_pairs: self.test_pairs,
            methods: self
                .methods
                .iter()
                .map(|m| MethodSummary {
                    name: m.name.clone(),
                    stats: m.stats.clone(),
                    uncertainty: m.uncertainty.clone(),
                    skipped: m.skipped,
                    parameters: m.parameters,
                })
                .collect(),
            catoa_over_oracle: rmse("catoa").zip(rmse("oracle")).map(|(c, o)| c / o),
        }
    }

    /// errors.csv: one row per (method, test pair).
    pub fn errors_csv(&self) -> String {
        let mut out = String::from("method,error_m\n");
        for m in &self.methods {
            for e in &m.errors_m {
                out.push_str(&format!("{},{e}\n", m.name));
            }
        }
        out
    }

    /// cdf.csv: |error| quantiles per method at 1 %, 2 %, …, 99 %.
    pub fn cdf_csv(&self) -> String {
        let mut out = String::from("method,fraction,abs_error_m\n");
        for m in &self.methods {
            let mut abs: Vec<f64> = m.errors_m.iter().map(|e| e.abs()).collect();
            abs.sort_by(f64::total_cmp);
            for q in 1..100 {
                out.push_str(&format!(
                    "{},{:.2},{}\n",
                    m.name,
                    q as f64 / 100.0,
                    calib::metrics::quantile_sorted(&abs, q as f64 / 100.0)
                ));
            }
        }
        out
    }
}
