//! Grouped K-fold cross-validation of the calibration methods on real logs: every
//! measurement carries a group (a session, an anchor height), and no group is in both a
//! fold's training and test measurements.
//!
//! The data ([`CvData`]) is any mix of SM-NR pairs and two-way exchanges of one log
//! ([`CvData::from_log`], `catoa eval`), or the rows of the outdoor dataset's layout
//! ([`CvData::from_outdoor`], `catoa dataset eval`: the same rows as a converted log give the
//! same numbers). Methods: `raw` (the device's range), `constant` (one offset: the training
//! measurements' mean error, with their variance), `per-node` (one offset per node, no level
//! bias), `shalaby2023` (spline against the lifted first-path power, rolling-std σ) and
//! `catoa`:
//! - on pairs and exchanges whose receivers all logged diagnostics, the warm start (the
//!   pairwise bound, eq. 8, weighted for two-way exchanges) and its correction of each
//!   reception;
//! - on exchanges of which one side logged diagnostics (the outdoor data logs only the
//!   initiator's reception of the response), [`OneSidedCatoa`]: each exchange one observation
//!   of ζ at the logged reception's features, its ToF error the target (eq. 12), one offset per
//!   link. A reciprocal channel is assumed: the other reception saw the same channel.

use super::outdoor::OutdoorRow;
use crate::baselines::catoa::Catoa;
use crate::baselines::constant::Constant;
use crate::baselines::per_node::PerNode;
use crate::baselines::shalaby2023::Shalaby2023;
use crate::baselines::twr::TwrExchange;
use crate::baselines::{Calibration, Corrected, FitError, Method, PairMeasurement, Skip};
use crate::features::FeatureSet;
use crate::metrics::{error_stats, uncertainty_stats};
use crate::model::{ModelConfig, PairSet, ToaSet, TrainError, TrainedModel, train_pairwise, train_toa};
use serde::Serialize;

/// One measurement a cross-validation scores.
#[derive(Clone, Debug)]
pub enum CvMeasurement {
    /// An SM-NR pair.
    Pair(PairMeasurement),
    /// A two-way exchange every reception of which has features, with its pair view.
    Exchange(Box<TwrExchange>, PairMeasurement),
    /// A two-way exchange with one side's diagnostics: its pair view, the logged reception's
    /// features and levels on both sides (a reciprocal channel).
    OneSided(PairMeasurement),
}

impl CvMeasurement {
    /// The measurement as a pair (the range-level methods' view).
    pub fn pair(&self) -> &PairMeasurement {
        match self {
            CvMeasurement::Pair(m) | CvMeasurement::Exchange(_, m) | CvMeasurement::OneSided(m) => m,
        }
    }

    fn correct(&self, method: &dyn Calibration) -> Result<Corrected, Skip> {
        match self {
            CvMeasurement::Exchange(x, _) => method.correct_exchange(x),
            CvMeasurement::Pair(m) | CvMeasurement::OneSided(m) => method.correct(m),
        }
    }
}

/// A measurement and its group.
#[derive(Clone, Debug)]
pub struct CvSample {
    /// The measurement, with its reference range.
    pub measurement: CvMeasurement,
    /// The group it belongs to (the folds never split one).
    pub group: String,
}

/// The measurements a cross-validation takes.
#[derive(Clone, Debug)]
pub struct CvData {
    /// Nodes (ids below this).
    pub nodes: usize,
    /// What the groups are (a column's name; `anchor_height_m` for the outdoor rows).
    pub grouped_by: String,
    /// The measurements, in log order.
    pub samples: Vec<CvSample>,
}

impl CvData {
    /// The outdoor rows as one-sided exchanges of tag 0 and anchor 1 ([`OutdoorRow::measurement`]
    /// with catoa's features `set`), grouped by anchor height (its decimal form, m).
    pub fn from_outdoor(rows: &[OutdoorRow], set: FeatureSet) -> CvData {
        let samples = rows
            .iter()
            .map(|r| CvSample {
                measurement: CvMeasurement::OneSided(r.measurement(set)),
                group: r.anchor_height_m.to_string(),
            })
            .collect();
        CvData { nodes: 2, grouped_by: "anchor_height_m".into(), samples }
    }
}

/// CATOA on one-sided exchanges: each one observation of ζ at its logged reception's
/// features, its ToF error the target (eq. 12 with one offset o per link, which takes the
/// constant part b's zero-mean prior leaves). The corrected range is raw − c (μ_b + o) with
/// variance c² (σ²_b + exp(μ_g + σ²_g/2)): on one link exactly what `catoa.train_toa` and
/// `Model.predict` give in Python.
pub struct OneSidedCatoa {
    /// ζ and one offset per link (the model's "nodes" are the links).
    pub model: TrainedModel,
    /// The links (i < j), in the order of the model's offsets.
    pub links: Vec<(usize, usize)>,
}

impl OneSidedCatoa {
    /// Train on one-sided measurements with reference ranges (their `features_a`).
    ///
    /// Returns an error if training fails (no measurements, non-finite features).
    pub fn fit(cfg: &ModelConfig, train: &[&PairMeasurement]) -> Result<Self, TrainError> {
        let mut links: Vec<(usize, usize)> = train.iter().map(|m| (m.i, m.j)).collect();
        links.sort_unstable();
        links.dedup();
        let link = |m: &PairMeasurement| links.binary_search(&(m.i, m.j)).unwrap_or(0);
        let set = ToaSet {
            features: train.iter().map(|m| m.features_a.clone()).collect(),
            error_s: train.iter().map(|m| (m.raw_range_m - m.true_range_m) / crate::SPEED_OF_LIGHT_MPS).collect(),
            node: train.iter().map(|m| link(m)).collect(),
            nodes: links.len(),
        };
        let model = train_toa(cfg, &set, |_| {})?;
        Ok(OneSidedCatoa { model, links })
    }
}

impl Calibration for OneSidedCatoa {
    fn method(&self) -> Method {
        Method::Catoa
    }
    fn correct(&self, m: &PairMeasurement) -> Result<Corrected, Skip> {
        let link = self.links.binary_search(&(m.i, m.j)).map_err(|_| Skip::UnseenPair(m.i, m.j))?;
        let z = self.model.predict(std::slice::from_ref(&m.features_a))?;
        let c = crate::SPEED_OF_LIGHT_MPS;
        let o = self.model.node_offsets_s.get(link).copied().unwrap_or(0.0);
        Ok(Corrected { range_m: m.raw_range_m - c * (z[0].mean_s + o), variance_m2: Some(c * c * z[0].var_s2) })
    }
    fn correct_exchange(&self, _: &TwrExchange) -> Result<Corrected, Skip> {
        // A one-sided model knows one reception per exchange: it corrects the pair view.
        Err(Skip::NotForTwr(Method::Catoa))
    }
    fn parameters(&self) -> usize {
        self.links.len() + crate::baselines::catoa::zeta_parameters(&self.model)
    }
}

/// The methods a cross-validation scores, in this order.
pub const METHODS: [Method; 5] = [Method::Raw, Method::Constant, Method::PerNode, Method::Shalaby2023, Method::Catoa];

#[derive(Debug, thiserror::Error)]
/// Why a cross-validation cannot be run.
pub enum CvError {
    #[error("{folds} folds need at least {folds} groups of `{grouped_by}`; the data has {groups}")]
    /// Fewer groups than folds.
    TooFewGroups {
        /// Folds asked for.
        folds: usize,
        /// Groups in the data.
        groups: usize,
        /// What the groups are.
        grouped_by: String,
    },
    #[error("at least 2 folds, got {0}")]
    /// Fewer than two folds.
    Folds(usize),
    #[error(
        "fold {fold}: the training data mixes exchanges with one side's diagnostics ({one_sided}) and pairs or exchanges with both ({both}); catoa trains on one kind"
    )]
    /// catoa's training data mixes one-sided and two-sided measurements.
    MixedSides {
        /// The fold.
        fold: usize,
        /// One-sided training measurements.
        one_sided: usize,
        /// The others.
        both: usize,
    },
    #[error("fold {fold}")]
    /// A baseline could not be fitted on a fold.
    Fit {
        /// The fold.
        fold: usize,
        /// The cause.
        source: FitError,
    },
    #[error("fold {fold}: training the CATOA model failed")]
    /// CATOA could not be trained on a fold.
    Train {
        /// The fold.
        fold: usize,
        /// The cause.
        source: TrainError,
    },
    #[error("fold {fold}: {method} could not correct test measurement {sample} (group {group}): {skip}")]
    /// A method could not correct a test measurement.
    Uncorrected {
        /// The fold.
        fold: usize,
        /// The method.
        method: &'static str,
        /// Its index in the data.
        sample: usize,
        /// Its group.
        group: String,
        /// Why it was skipped.
        skip: Skip,
    },
}

/// One test measurement's result under one method.
#[derive(Clone, Debug, Serialize)]
pub struct Prediction {
    /// Index into the data's samples.
    pub row: usize,
    /// The fold it was tested in.
    pub fold: usize,
    /// The method.
    pub method: &'static str,
    /// The correction subtracted from the device range, m (its fitted bias).
    pub correction_m: f64,
    /// Predicted σ of the corrected range, m (methods with a variance).
    pub sigma_m: Option<f64>,
    /// Corrected − true range, m.
    pub error_m: f64,
}

/// Per fold and method, or pooled over folds.
#[derive(Clone, Debug, Serialize)]
pub struct Score {
    /// The method.
    pub method: &'static str,
    /// Measurements scored.
    pub rows: usize,
    /// RMSE of the corrected ranges, m.
    pub rmse_m: f64,
    /// Mean corrected − true range, m.
    pub mean_error_m: f64,
    /// Mean Gaussian negative log-likelihood (methods with a variance).
    pub nll: Option<f64>,
    /// Share of errors within ±1.96 σ (methods with a variance).
    pub coverage_95: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
/// One fold: its test groups and the scores.
pub struct Fold {
    /// Its index.
    pub fold: usize,
    /// The groups held out.
    pub test_groups: Vec<String>,
    /// Training measurements.
    pub train_rows: usize,
    /// Test measurements.
    pub test_rows: usize,
    /// One score per method.
    pub scores: Vec<Score>,
}

#[derive(Clone, Debug)]
/// A cross-validation's results.
pub struct CvResult {
    /// Per fold.
    pub folds: Vec<Fold>,
    /// Over every measurement (each is tested once).
    pub pooled: Vec<Score>,
    /// Every test measurement under every method.
    pub predictions: Vec<Prediction>,
}

/// The CATOA settings for two features and a few ten thousand measurements.
pub fn default_model_config() -> ModelConfig {
    ModelConfig {
        inducing_b: 16,
        inducing_g: 8,
        adam: crate::model::AdamConfig { max_iterations: 800, learning_rate: 0.02, ..Default::default() },
        batch_size: Some(4096),
        ..ModelConfig::default()
    }
}

/// The fold of each distinct group: groups sorted (as numbers when every one is a number,
/// else as text), the k-th to fold k mod `folds`.
///
/// Returns an error if `folds` < 2 or there are fewer groups than folds.
pub fn fold_of_groups(data: &CvData, folds: usize) -> Result<Vec<(String, usize)>, CvError> {
    if folds < 2 {
        return Err(CvError::Folds(folds));
    }
    let mut groups: Vec<&str> = data.samples.iter().map(|s| s.group.as_str()).collect();
    groups.sort_unstable();
    groups.dedup();
    let numbers: Option<Vec<f64>> = groups.iter().map(|g| g.parse::<f64>().ok()).collect();
    if let Some(x) = numbers {
        let mut order: Vec<usize> = (0..groups.len()).collect();
        order.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
        groups = order.into_iter().map(|k| groups[k]).collect();
    }
    if groups.len() < folds {
        return Err(CvError::TooFewGroups { folds, groups: groups.len(), grouped_by: data.grouped_by.clone() });
    }
    Ok(groups.into_iter().enumerate().map(|(k, g)| (g.to_string(), k % folds)).collect())
}

fn score(method: &'static str, preds: &[&Prediction]) -> Score {
    let errors: Vec<f64> = preds.iter().map(|p| p.error_m).collect();
    let st = error_stats(&errors);
    let variances: Option<Vec<f64>> = preds.iter().map(|p| p.sigma_m.map(|s| s * s)).collect();
    let u = variances.filter(|v| !v.is_empty()).map(|v| uncertainty_stats(&errors, &v));
    Score {
        method,
        rows: errors.len(),
        rmse_m: st.rmse,
        mean_error_m: st.mean,
        nll: u.as_ref().map(|u| u.nll),
        coverage_95: u.as_ref().map(|u| u.coverage_95),
    }
}

/// catoa on a fold's training measurements: [`OneSidedCatoa`] when every one is one-sided,
/// else the warm start (eq. 8; exchanges weighted, [`TwrExchange::training_sample`]).
///
/// Returns an error if training fails.
fn fit_catoa(
    model: &ModelConfig,
    nodes: usize,
    train: &[&CvMeasurement],
    fold: usize,
) -> Result<Box<dyn Calibration>, CvError> {
    let train_err = |source| CvError::Train { fold, source };
    let one_sided: Vec<&PairMeasurement> = train
        .iter()
        .filter_map(|m| match m {
            CvMeasurement::OneSided(p) => Some(p),
            _ => None,
        })
        .collect();
    if !one_sided.is_empty() {
        return Ok(Box::new(OneSidedCatoa::fit(model, &one_sided).map_err(train_err)?));
    }
    let samples = train
        .iter()
        .filter_map(|m| match m {
            CvMeasurement::Pair(p) => Some(p.training_sample()),
            CvMeasurement::Exchange(x, _) => x.training_sample(),
            CvMeasurement::OneSided(_) => None,
        })
        .collect();
    let trained = train_pairwise(model, &PairSet { samples, nodes }, |_| {}).map_err(train_err)?;
    Ok(Box::new(Catoa { offsets_s: trained.node_offsets_s.clone(), offsets_std_s: None, model: trained }))
}

/// Every method of [`METHODS`] fitted on one fold's training measurements.
///
/// Returns an error if one-sided exchanges are mixed with other measurements (catoa trains
/// on one kind), a baseline cannot be fitted or catoa cannot be trained.
fn fit_methods(
    data: &CvData,
    train: &[usize],
    model: &ModelConfig,
    fold: usize,
    progress: &mut impl FnMut(&str),
) -> Result<Vec<Box<dyn Calibration>>, CvError> {
    let measurements: Vec<&CvMeasurement> = train.iter().map(|&k| &data.samples[k].measurement).collect();
    let one_sided = measurements.iter().filter(|m| matches!(m, CvMeasurement::OneSided(_))).count();
    if one_sided > 0 && one_sided < measurements.len() {
        return Err(CvError::MixedSides { fold, one_sided, both: measurements.len() - one_sided });
    }
    let views: Vec<PairMeasurement> = measurements.iter().map(|m| m.pair().clone()).collect();
    let fit_err = |source| CvError::Fit { fold, source };
    let mut methods: Vec<Box<dyn Calibration>> = Vec::new();
    for method in METHODS {
        methods.push(match method {
            Method::Raw => Box::new(crate::baselines::raw::Raw),
            Method::Constant => Box::new(Constant::fit(&views)),
            Method::PerNode => Box::new(PerNode::fit(data.nodes, &views).map_err(fit_err)?),
            Method::Shalaby2023 => Box::new(Shalaby2023::fit(data.nodes, &views).map_err(fit_err)?),
            Method::Catoa => {
                progress(&format!("fold {}: training catoa", fold + 1));
                fit_catoa(model, data.nodes, &measurements, fold)?
            }
            // Not in METHODS: per-pair offsets have no test data of their own when the groups
            // are links' sessions, the oracle needs the simulator's truth, and the cold-start
            // variants of catoa need new nodes.
            Method::PerPair
            | Method::Oracle
            | Method::CatoaEq9
            | Method::CatoaOnline
            | Method::CatoaAntennas
            | Method::CatoaLayouts
            | Method::CatoaNoPrior
            | Method::CatoaNoScreen
            | Method::CatoaSquared
            | Method::CatoaNoLink => continue,
        });
    }
    Ok(methods)
}

/// Run the grouped cross-validation of [`METHODS`] on `data` (catoa with `model`);
/// `progress` gets a line per step.
///
/// Returns an error if there are fewer groups than folds, a method cannot be fitted on a
/// fold, or cannot correct one of its test measurements.
pub fn grouped_cv(
    data: &CvData,
    folds: usize,
    model: &ModelConfig,
    mut progress: impl FnMut(&str),
) -> Result<CvResult, CvError> {
    let assignment = fold_of_groups(data, folds)?;
    let fold_of: std::collections::BTreeMap<&str, usize> = assignment.iter().map(|(g, f)| (g.as_str(), *f)).collect();
    let mut out = CvResult { folds: Vec::new(), pooled: Vec::new(), predictions: Vec::new() };
    for fold in 0..folds {
        let (test, train): (Vec<usize>, Vec<usize>) =
            (0..data.samples.len()).partition(|&k| fold_of[data.samples[k].group.as_str()] == fold);
        progress(&format!(
            "fold {}/{folds}: {} training measurements, {} test ones",
            fold + 1,
            train.len(),
            test.len()
        ));
        let methods = fit_methods(data, &train, model, fold, &mut progress)?;
        let start = out.predictions.len();
        for method in &methods {
            for &k in &test {
                let s = &data.samples[k];
                let m = s.measurement.pair();
                let c = s.measurement.correct(method.as_ref()).map_err(|skip| CvError::Uncorrected {
                    fold,
                    method: method.name(),
                    sample: k,
                    group: s.group.clone(),
                    skip,
                })?;
                out.predictions.push(Prediction {
                    row: k,
                    fold,
                    method: method.name(),
                    correction_m: m.raw_range_m - c.range_m,
                    sigma_m: c.variance_m2.map(f64::sqrt),
                    error_m: c.range_m - m.true_range_m,
                });
            }
        }
        let mine = &out.predictions[start..];
        let scores = METHODS
            .iter()
            .map(|m| score(m.name(), &mine.iter().filter(|p| p.method == m.name()).collect::<Vec<_>>()))
            .collect();
        let test_groups = assignment.iter().filter(|a| a.1 == fold).map(|a| a.0.clone()).collect();
        out.folds.push(Fold { fold, test_groups, train_rows: train.len(), test_rows: test.len(), scores });
    }
    out.pooled = METHODS
        .iter()
        .map(|m| score(m.name(), &out.predictions.iter().filter(|p| p.method == m.name()).collect::<Vec<_>>()))
        .collect();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair(i: usize, j: usize, error_m: f64) -> PairMeasurement {
        PairMeasurement {
            i,
            j,
            raw_range_m: 5.0 + error_m,
            features_a: vec![-80.0, 40.0],
            features_c: vec![-80.0, 40.0],
            fp_power_a_dbm: -82.0,
            fp_power_c_dbm: -82.0,
            rx_level_a_dbm: -80.0,
            rx_level_c_dbm: -80.0,
            true_range_m: 5.0,
        }
    }

    fn data(groups: &[&str], one_sided: &[bool]) -> CvData {
        let samples = groups
            .iter()
            .zip(one_sided)
            .enumerate()
            .map(|(k, (g, one))| {
                let p = pair(0, 1 + k % 2, 0.1);
                let measurement = if *one { CvMeasurement::OneSided(p) } else { CvMeasurement::Pair(p) };
                CvSample { measurement, group: g.to_string() }
            })
            .collect();
        CvData { nodes: 3, grouped_by: "session".into(), samples }
    }

    /// Numbers sort as numbers (9 before 10 before 100), text as text.
    #[test]
    fn groups_are_assigned_to_folds_in_their_natural_order() {
        let d = data(&["100", "9", "10", "9"], &[true; 4]);
        let f = fold_of_groups(&d, 2).unwrap();
        assert_eq!(f, [("9".to_string(), 0), ("10".to_string(), 1), ("100".to_string(), 0)]);
        let d = data(&["b", "a10", "a9"], &[true; 3]);
        let f: Vec<String> = fold_of_groups(&d, 3).unwrap().into_iter().map(|x| x.0).collect();
        assert_eq!(f, ["a10", "a9", "b"]);
        let e = fold_of_groups(&d, 4).unwrap_err().to_string();
        assert_eq!(e, "4 folds need at least 4 groups of `session`; the data has 3");
        assert_eq!(fold_of_groups(&d, 1).unwrap_err().to_string(), "at least 2 folds, got 1");
    }

    /// catoa cannot train on one-sided exchanges beside two-sided measurements: refused by
    /// fold, with the counts.
    #[test]
    fn one_sided_and_two_sided_training_data_are_not_mixed() {
        let d = data(&["1", "1", "2", "2", "3", "3"], &[true, false, true, true, true, false]);
        let mut cfg = default_model_config();
        cfg.adam.max_iterations = 5;
        let e = grouped_cv(&d, 3, &cfg, |_| {}).unwrap_err().to_string();
        assert_eq!(
            e,
            "fold 0: the training data mixes exchanges with one side's diagnostics (3) and pairs or exchanges with both (1); catoa trains on one kind"
        );
    }
}
