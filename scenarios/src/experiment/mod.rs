//! Calibration experiments: simulate every topology of a scenario, pool the pair
//! measurements, split them, fit the methods on the training part and score them on the rest.

mod cold_start;
pub mod method_result;
pub mod online_refinement;
pub mod tools;
pub mod tracking;

pub use crate::experiment::method_result::MethodResult;
use crate::experiment::method_result::{Inherited, tally};
use crate::scenario::build;
use crate::scenario::schema::{ExperimentSpec, Scenario};
use crate::simulate::oracle::TestMeanTruth;
use crate::simulate::run::{RunError, RunOptions, run_scenario};
use crate::simulate::summary::{Curve, ExperimentSummary, MethodSummary, ResultKind};
use calib::baselines::catoa::Catoa;
use calib::baselines::oracle::Oracle;
use calib::baselines::per_pair::PerPair;
use calib::baselines::raw::Raw;
use calib::baselines::shalaby2023::Shalaby2023;
use calib::baselines::twr::TwrExchange;
use calib::baselines::{Calibration, Corrected, FitError, Method, PairMeasurement, Skip};
use calib::model::{DataDescription, ModelConfig, PairSet, TrainError, TrainedModel, train_pairwise};
use rand::seq::SliceRandom;
use sim_core::RngStreams;

#[derive(Debug, thiserror::Error)]
/// Why an experiment cannot be run.
pub enum ExperimentError {
    #[error(transparent)]
    /// A topology's simulation failed.
    Run(#[from] RunError),
    #[error("no pair measurement with diagnostics: every frame was lost, or the radio is not the DW1000")]
    /// No pair measurement.
    NoData,
    #[error(transparent)]
    /// A baseline could not be fitted.
    Fit(#[from] FitError),
    #[error("training the CATOA model failed")]
    /// CATOA could not be trained.
    Train(#[from] TrainError),
    #[error("warm-start scenario")]
    /// The warm-start scenario does not load.
    WarmScenario(#[from] crate::scenario::load::ScenarioError),
    #[error("{0}: not a warm-start experiment")]
    /// The named warm-start scenario is not a warm start.
    NotWarmStart(std::path::PathBuf),
    #[error("the warm-start scenario's methods must include {0}")]
    /// The warm start lacks a method the cold start needs.
    WarmStartLacks(Method),
    #[error("cold start failed")]
    /// The cold start (eq. 9) failed.
    ColdStart(#[from] calib::cold_start::ColdStartError),
    #[error("cold start failed")]
    /// The cold start (eq. 9) through calib's pipeline failed.
    Pipeline(#[from] calib::pipeline::PipelineError),
    #[error(transparent)]
    /// The tracking experiment failed.
    Tracking(#[from] crate::experiment::tracking::TrackingError),
    #[error("{0} (the default cold start, whose o this method takes)")]
    /// The default cold start failed, and a method takes its o (catoa, shalaby2023, catoa-online).
    DefaultColdStartFailed(String),
    #[error("{method}: no test period could be localized ({periods} failed)")]
    /// No test period could be localized.
    Localization {
        /// The method.
        method: String,
        /// Test periods that failed.
        periods: usize,
    },
}

#[derive(Clone, Debug)]
/// An experiment's results, before they are written.
pub struct ExperimentResult {
    /// Topologies simulated.
    pub topologies: usize,
    /// Training pairs.
    pub train_pairs: usize,
    /// Test pairs.
    pub test_pairs: usize,
    /// Per method.
    pub methods: Vec<MethodResult>,
    /// The trained CATOA model, when catoa ran.
    pub model: Option<TrainedModel>,
    /// The summary of each topology's simulation.
    pub runs: Vec<crate::simulate::summary::Summary>,
    /// The fitted shalaby2023 (a cold start inherits its bias spline).
    pub shalaby: Option<Shalaby2023>,
    /// Mean localization RMSE per method (cold start), m.
    pub localization: Vec<(String, f64)>,
    /// Test periods whose localization failed, per method (cold start).
    pub localization_failures: Vec<(String, usize)>,
    /// Which experiment ran.
    pub kind: ResultKind,
    /// Training-periods experiments: cold-start RMSE per method against the count.
    pub curve: Option<Curve>,
    /// Cold start: per topology, the standard error of each new node's o from eq. (9), s.
    pub offsets_std_s: Vec<Vec<f64>>,
    /// Cold start: ranging RMSE per method and topology, m.
    pub topology_rmse_m: std::collections::BTreeMap<String, Vec<f64>>,
    /// Cold start with `catoa-online`: the o error against the periods used.
    pub online: Option<crate::simulate::summary::OnlineCurve>,
    /// Tracking: each method's track.
    pub tracks: Vec<crate::experiment::tracking::Track>,
    /// Cold start: the methods whose fit failed on some topology (not scored there).
    pub fit_failures: Vec<crate::simulate::summary::FitFailure>,
}

/// An error and its sources, one line: "outer: inner: innermost".
pub(crate) fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}

fn model_config(e: &ExperimentSpec, seed: u64) -> ModelConfig {
    e.model.settings(seed).config()
}

/// The warm-start training set of pair measurements with known ranges.
pub fn pair_set(train: &[PairMeasurement], nodes: usize) -> PairSet {
    PairMeasurement::training_set(train, nodes)
}

fn score(method: &dyn Calibration, test: &[TestMeasurement]) -> MethodResult {
    let correct = |m: &TestMeasurement| match m {
        TestMeasurement::Pair(p) => method.correct(p),
        TestMeasurement::Twr(x, _) => method.correct_exchange(x),
    };
    tally(method.name(), method.parameters(), test.iter().map(|m| (m.pair().true_range_m, correct(m))))
}

/// An experiment's measurement: an SM-NR pair, or an SS-TWR or DS-TWR exchange (a warm start
/// on a two-way network; a cold start's DS-TWR test periods, its training periods by SM-NR).
enum TestMeasurement {
    Pair(PairMeasurement),
    Twr(Box<TwrExchange>, PairMeasurement),
}

impl TestMeasurement {
    /// The exchange with its pair view (the range-level methods' and the oracle's), if it has
    /// a raw range.
    fn twr(m: TwrExchange) -> Option<Self> {
        let view = m.pair_view()?;
        Some(TestMeasurement::Twr(Box::new(m), view))
    }
    /// The measurement as a pair: itself, or the exchange's pair view.
    fn pair(&self) -> &PairMeasurement {
        match self {
            TestMeasurement::Pair(m) | TestMeasurement::Twr(_, m) => m,
        }
    }
}

/// A method as a cold start scores it: the same calibration for every test period, or
/// (`catoa-online`) each period with the o of the periods before it, and its parameter count.
enum Scored<'m> {
    Fixed(Box<dyn Calibration + 'm>),
    Online(crate::experiment::online_refinement::PerPeriod<'m>, usize),
}

impl Scored<'_> {
    fn name(&self) -> &'static str {
        match self {
            Scored::Fixed(c) => c.name(),
            Scored::Online(..) => Method::CatoaOnline.name(),
        }
    }
    fn parameters(&self) -> usize {
        match self {
            Scored::Fixed(c) => c.parameters(),
            Scored::Online(_, parameters) => *parameters,
        }
    }
    fn correct(&self, period: u64, m: &TestMeasurement) -> Result<Corrected, Skip> {
        match (self, m) {
            (Scored::Fixed(c), TestMeasurement::Pair(m)) => c.correct(m),
            (Scored::Fixed(c), TestMeasurement::Twr(m, _)) => c.correct_exchange(m),
            (Scored::Online(per_period, _), TestMeasurement::Pair(m)) => per_period.correct(period, m),
            // Validation refuses catoa-online for DS-TWR.
            (Scored::Online(..), TestMeasurement::Twr(..)) => Err(Skip::NotForTwr(Method::CatoaOnline)),
        }
    }
}

/// Run the experiment of a validated scenario that has one; `base_dir` resolves the paths it
/// names (its own directory).
pub fn run_experiment(
    s: &Scenario,
    base_dir: &std::path::Path,
    mut progress: impl FnMut(&str),
) -> Result<ExperimentResult, ExperimentError> {
    let Some(e) = &s.experiment else { return Err(ExperimentError::NoData) };
    match e.kind {
        crate::scenario::schema::ExperimentKind::ColdStart => return cold_start(s, e, base_dir, &mut progress),
        crate::scenario::schema::ExperimentKind::Tracking => return tracking(s, e, base_dir, &mut progress),
        crate::scenario::schema::ExperimentKind::WarmStart => {}
    }
    warm_start(s, e, &mut progress)
}

/// Warm start: every topology simulated, its measurements (SM-NR pairs, or SS-TWR or DS-TWR
/// exchanges) shuffled and split into training and held-out test measurements, each method
/// fitted on the first and scored on the second.
fn warm_start(
    s: &Scenario,
    e: &ExperimentSpec,
    progress: &mut impl FnMut(&str),
) -> Result<ExperimentResult, ExperimentError> {
    let streams = RngStreams::new(s.seed);
    let topologies = build::topologies(s, &streams).len();
    let mut data = Vec::new();
    let mut runs = Vec::with_capacity(topologies);
    for t in 0..topologies {
        progress(&format!("simulating topology {}/{topologies}", t + 1));
        let Some(one) = build::with_topology(s, &streams, t) else { break };
        let out = run_scenario(&one, RunOptions { features: e.model.features, ..Default::default() })?;
        runs.push(out.summary.clone());
        data.extend(out.samples.iter().filter_map(|smp| match smp.measurement() {
            Some(m) => Some(TestMeasurement::Pair(m)),
            None => smp.twr_exchange().and_then(TestMeasurement::twr),
        }));
    }
    if data.is_empty() {
        return Err(ExperimentError::NoData);
    }
    data.shuffle(&mut RngStreams::new(e.split_seed).stream(&sim_core::key!("split")));
    let cut = ((data.len() as f64 * e.train_fraction).round() as usize).clamp(1, data.len() - 1);
    let (train, test) = data.split_at(cut);
    let views: Vec<PairMeasurement> = train.iter().map(|m| m.pair().clone()).collect();
    let test_views: Vec<PairMeasurement> = test.iter().map(|m| m.pair().clone()).collect();
    let nodes = s.nodes.count as usize;
    let mut methods = Vec::new();
    let (mut model, mut shalaby_fit) = (None, None);
    for method in &e.methods {
        progress(&format!("fitting {method}"));
        let result = match method {
            Method::Raw => score(&Raw, test),
            Method::Shalaby2023 => {
                let fit = Shalaby2023::fit(nodes, &views)?;
                let r = score(&fit, test);
                shalaby_fit = Some(fit);
                r
            }
            Method::PerPair => score(&PerPair::fit(&views)?, test),
            Method::Constant => score(&calib::baselines::constant::Constant::fit(&views), test),
            Method::PerNode => score(&calib::baselines::per_node::PerNode::fit(nodes, &views)?, test),
            Method::Oracle => score(&Oracle { truth: TestMeanTruth::from_test(&test_views) }, test),
            Method::Catoa => {
                let catoa = train_catoa(s, e, train, progress)?;
                let r = score(&catoa, test);
                model = Some(catoa.model);
                r
            }
            Method::CatoaEq9 // validation refuses these: cold starts only
            | Method::CatoaOnline
            | Method::CatoaAntennas
            | Method::CatoaLayouts
            | Method::CatoaNoPrior
            | Method::CatoaNoScreen
            | Method::CatoaSquared
            | Method::CatoaNoLink => continue,
        };
        methods.push(result);
    }
    Ok(ExperimentResult {
        topologies,
        train_pairs: train.len(),
        test_pairs: test.len(),
        methods,
        model,
        runs,
        shalaby: shalaby_fit,
        localization: Vec::new(),
        localization_failures: Vec::new(),
        kind: ResultKind::WarmStart,
        curve: None,
        offsets_std_s: Vec::new(),
        topology_rmse_m: Default::default(),
        online: None,
        tracks: Vec::new(),
        fit_failures: Vec::new(),
    })
}

/// The warm start's catoa (eq. 8): pairs as [`PairMeasurement::training_set`] takes them,
/// exchanges with their receptions' weights ([`TwrExchange::training_sample`]).
fn train_catoa(
    s: &Scenario,
    e: &ExperimentSpec,
    train: &[TestMeasurement],
    progress: &mut impl FnMut(&str),
) -> Result<Catoa, ExperimentError> {
    let nodes = s.nodes.count as usize;
    let mut protocols = Vec::new();
    let mut samples = Vec::with_capacity(train.len());
    for m in train {
        match m {
            TestMeasurement::Pair(p) => {
                protocols.push(calib::ranging::Protocol::Smnr);
                samples.push(p.training_sample());
            }
            TestMeasurement::Twr(x, _) => {
                protocols.push(x.protocol());
                samples.extend(x.training_sample());
            }
        }
    }
    let steps = e.model.iterations;
    let mut trained = train_pairwise(&model_config(e, s.seed), &PairSet { samples, nodes }, |p| {
        if p.iteration % 20 == 0 {
            progress(&format!("training catoa: Adam step {}/{steps}", p.iteration));
        }
    })?;
    let data = DataDescription::dw1000(crate::scenario::build::prf(s), s.nodes.antennas_m.len(), e.model.features);
    trained.data = Some(data.trained_on(protocols));
    Ok(Catoa { offsets_s: trained.node_offsets_s.clone(), offsets_std_s: None, model: trained })
}

impl ExperimentResult {
    /// What summary.json records of it.
    pub fn summary(&self) -> ExperimentSummary {
        let rmse = |n: &str| self.methods.iter().find(|m| m.name == n).map(|m| m.stats.rmse);
        ExperimentSummary {
            kind: self.kind,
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
                    skipped_by_reason: m.skipped_by_reason.clone(),
                    parameters: m.parameters,
                })
                .collect(),
            catoa_over_oracle: rmse("catoa").zip(rmse("oracle")).map(|(c, o)| c / o),
            localization_rmse_m: self.localization.clone(),
            localization_failures: self.localization_failures.clone(),
            offsets_std_ns: self.offsets_std_s.iter().map(|t| t.iter().map(|s| s * 1e9).collect()).collect(),
            topology_rmse_m: self.topology_rmse_m.clone(),
            online: self.online.clone(),
            tracking: self.tracks.iter().map(|t| t.summary.clone()).collect(),
            fit_failures: self.fit_failures.clone(),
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

/// Cold start: new nodes (this scenario's own hardware draws), ζ and the shalaby2023 spline
/// inherited from the warm-start scenario, o of the new nodes from the first
/// `training_periods` periods of each topology by eq. (9), then `periods` test periods.
fn cold_start(
    s: &Scenario,
    e: &ExperimentSpec,
    base_dir: &std::path::Path,
    progress: &mut dyn FnMut(&str),
) -> Result<ExperimentResult, ExperimentError> {
    let warm = inherit(e, base_dir, progress)?;
    if let Some(counts) = &e.training_periods_curve {
        // One warm start; every count trains on the `count` periods just before the same
        // test periods, so the curve differs only in the training data.
        let end = counts.iter().copied().max().unwrap_or(0).max(e.training_periods);
        let mut curve = Curve { training_periods: counts.clone(), ranging_rmse_m: std::collections::BTreeMap::new() };
        for &c in counts {
            progress(&format!("training periods {c}"));
            let r = cold_start::cold_start_once(
                s,
                e,
                &warm,
                Window { training_periods: c, end, localization: false },
                progress,
            )?;
            for m in &r.methods {
                curve.ranging_rmse_m.entry(m.name.clone()).or_default().push(m.stats.rmse);
            }
        }
        let window = Window { training_periods: e.training_periods, end, localization: e.localization };
        let mut main = cold_start::cold_start_once(s, e, &warm, window, progress)?;
        main.curve = Some(curve);
        main.kind = ResultKind::TrainingPeriods;
        return Ok(main);
    }
    let window = Window { training_periods: e.training_periods, end: e.training_periods, localization: e.localization };
    cold_start::cold_start_once(s, e, &warm, window, progress)
}

/// The tracking experiment (`crate::experiment::tracking`) with its warm start.
fn tracking(
    s: &Scenario,
    e: &ExperimentSpec,
    base_dir: &std::path::Path,
    progress: &mut dyn FnMut(&str),
) -> Result<ExperimentResult, ExperimentError> {
    let warm = inherit(e, base_dir, progress)?;
    progress("tracking");
    let r = crate::experiment::tracking::run(s, e, &warm)?;
    Ok(ExperimentResult {
        topologies: 1,
        train_pairs: r.pairs.0,
        test_pairs: r.pairs.1,
        methods: r.methods,
        model: Some(warm.model.clone()),
        runs: r.runs,
        shalaby: warm.spline.clone(),
        localization: Vec::new(),
        localization_failures: Vec::new(),
        kind: ResultKind::Tracking,
        curve: None,
        offsets_std_s: vec![r.offsets_std_s],
        topology_rmse_m: Default::default(),
        online: None,
        tracks: r.tracks,
        fit_failures: Vec::new(),
    })
}

/// Periods `end − training_periods .. end` of each topology estimate o; the scenario's
/// `periods` after `end` test.
#[derive(Clone, Copy)]
struct Window {
    training_periods: u64,
    end: u64,
    /// Also localize every test period.
    localization: bool,
}

/// Warm starts already run in this process, by [`warm_start_key`]: the runs of a sweep
/// share their warm start instead of each training it again. A warm start is a function of
/// its scenario (file text and overrides) alone, so a reused one is the one a fresh run would
/// train, bit for bit. No lock is held while one trains: training runs on rayon, and a
/// worker waiting inside it may pick up another run that needs the same warm start (a sweep
/// trains them first, in order, with [`train_warm_start`]).
type WarmStarts = std::sync::Mutex<std::collections::HashMap<String, std::sync::Arc<Inherited>>>;

static WARM_STARTS: std::sync::OnceLock<WarmStarts> = std::sync::OnceLock::new();

/// What a warm start's result depends on: its file (path and text) and its overrides.
fn warm_start_key(file: &std::path::Path, text: &str, overrides: &[String]) -> String {
    let path = std::fs::canonicalize(file).unwrap_or_else(|_| file.to_path_buf());
    format!("{}\n{}\n{}", path.display(), overrides.join("\n"), text)
}

/// Train the warm start a cold-start scenario inherits, if this process has not yet, so that
/// the runs that follow reuse it. Does nothing for other scenarios.
///
/// Returns an error if the warm start cannot be loaded or trained.
pub fn train_warm_start(
    s: &Scenario,
    base_dir: &std::path::Path,
    mut progress: impl FnMut(&str),
) -> Result<(), ExperimentError> {
    match &s.experiment {
        Some(e) if e.kind == crate::scenario::schema::ExperimentKind::ColdStart => {
            inherit(e, base_dir, &mut progress).map(drop)
        }
        _ => Ok(()),
    }
}

/// ζ and the shalaby2023 fit of the warm-start scenario a cold start names (trained once per
/// process and scenario: see [`WARM_STARTS`]).
fn inherit(
    e: &ExperimentSpec,
    base_dir: &std::path::Path,
    progress: &mut dyn FnMut(&str),
) -> Result<std::sync::Arc<Inherited>, ExperimentError> {
    let warm_file = base_dir.join(e.warm_start.as_deref().unwrap_or_default());
    let overrides =
        e.warm_start_set.iter().map(|a| crate::scenario::load::Override::parse(a)).collect::<Result<Vec<_>, _>>()?;
    let warm_s = crate::scenario::load::load(&warm_file, &overrides)?;
    if warm_s.experiment.as_ref().map(|w| w.kind) != Some(crate::scenario::schema::ExperimentKind::WarmStart) {
        return Err(ExperimentError::NotWarmStart(warm_file));
    }
    // `load` has just read the file; should a second read fail, the key only misses.
    let text = std::fs::read_to_string(&warm_file).unwrap_or_default();
    let key = warm_start_key(&warm_file, &text, &e.warm_start_set);
    let cache = WARM_STARTS.get_or_init(Default::default);
    if let Some(done) = cache.lock().unwrap_or_else(|p| p.into_inner()).get(&key) {
        return Ok(done.clone());
    }
    progress("warm start");
    let warm_dir = warm_file.parent().unwrap_or(std::path::Path::new("."));
    let warm = run_experiment(&warm_s, warm_dir, &mut *progress)?;
    let model = warm.model.ok_or(ExperimentError::WarmStartLacks(Method::Catoa))?;
    let inherited = std::sync::Arc::new(Inherited { model, spline: warm.shalaby });
    // Two runs may have trained it at once; both trainings are the same, keep the first.
    Ok(cache.lock().unwrap_or_else(|p| p.into_inner()).entry(key).or_insert(inherited).clone())
}
