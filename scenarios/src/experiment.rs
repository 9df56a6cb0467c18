//! Calibration experiments: simulate every topology of a scenario, pool the pair
//! measurements, split them, fit the methods on the training part and score them on the rest.

use crate::build;
pub use crate::method_result::MethodResult;
use crate::method_result::{Inherited, Named, tally};
use crate::oracle::TestMeanTruth;
use crate::run::{RunError, RunOptions, run_scenario};
use crate::schema::{ExperimentSpec, Scenario};
use crate::summary::{Curve, ExperimentSummary, MethodSummary};
use calib::SPEED_OF_LIGHT_MPS;
use calib::baselines::catoa::Catoa;
use calib::baselines::oracle::Oracle;
use calib::baselines::per_pair::PerPair;
use calib::baselines::raw::Raw;
use calib::baselines::shalaby2023::Shalaby2023;
use calib::baselines::twr::TwrMeasurement;
use calib::baselines::{Calibration, Corrected, FitError, Method, PairMeasurement, Skip};
use calib::metrics::{error_stats, uncertainty_stats};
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
    WarmScenario(#[from] crate::load::ScenarioError),
    #[error("{0}: not a warm-start experiment")]
    /// The named warm-start scenario is not a warm start.
    NotWarmStart(std::path::PathBuf),
    #[error("the warm-start scenario's methods must include {0}")]
    /// The warm start lacks a method the cold start needs.
    WarmStartLacks(Method),
    #[error("cold start failed")]
    /// The cold start (eq. 9) failed.
    ColdStart(#[from] calib::cold_start::ColdStartError),
    #[error(transparent)]
    /// The tracking experiment failed.
    Tracking(#[from] crate::tracking_experiment::TrackingError),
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
    pub runs: Vec<crate::summary::Summary>,
    /// The fitted shalaby2023 (a cold start inherits its bias spline).
    pub shalaby: Option<Shalaby2023>,
    /// Mean localization RMSE per method (cold start), m.
    pub localization: Vec<(String, f64)>,
    /// Test periods whose localization failed, per method (cold start).
    pub localization_failures: Vec<(String, usize)>,
    /// "warm_start", "cold_start" or "training_periods".
    pub kind: &'static str,
    /// Training-periods experiments: cold-start RMSE per method against the count.
    pub curve: Option<Curve>,
    /// Cold start: per topology, the standard error of each new node's o from eq. (9), s.
    pub offsets_std_s: Vec<Vec<f64>>,
    /// Cold start: ranging RMSE per method and topology, m.
    pub topology_rmse_m: std::collections::BTreeMap<String, Vec<f64>>,
    /// Cold start with `catoa-online`: the o error against the periods used.
    pub online: Option<crate::summary::OnlineCurve>,
    /// Tracking: each method's track.
    pub tracks: Vec<crate::tracking_experiment::Track>,
}

fn model_config(e: &ExperimentSpec, seed: u64) -> ModelConfig {
    let m = &e.model;
    calib::model::TrainSettings {
        inducing_b: m.inducing_b,
        inducing_g: m.inducing_g,
        kernel: m.kernel,
        iterations: m.iterations,
        learning_rate: m.learning_rate,
        batch_size: m.batch_size,
        seed,
    }
    .config()
}

/// The warm-start training set of pair measurements with known ranges.
pub fn pair_set(train: &[PairMeasurement], nodes: usize) -> PairSet {
    PairMeasurement::training_set(train, nodes)
}

fn score(method: &dyn Calibration, test: &[PairMeasurement]) -> MethodResult {
    tally(method.name(), method.parameters(), test.iter().map(|m| (m.true_range_m, method.correct(m))))
}

/// A cold start's test measurement: an SM-NR pair, or a DS-TWR exchange (`protocol.kind =
/// "ds_twr"`: the test periods range by DS-TWR, the training periods by SM-NR).
enum TestMeasurement {
    Pair(PairMeasurement),
    Twr(Box<TwrMeasurement>, PairMeasurement),
}

impl TestMeasurement {
    /// The exchange with its pair view (the range-level methods' and the oracle's), if it has
    /// a raw range.
    fn twr(m: TwrMeasurement) -> Option<Self> {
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
    Online(crate::online_refinement::PerPeriod<'m>, usize),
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
            (Scored::Fixed(c), TestMeasurement::Twr(m, _)) => c.correct_twr(m),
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
        crate::schema::ExperimentKind::ColdStart => return cold_start(s, e, base_dir, &mut progress),
        crate::schema::ExperimentKind::Tracking => return tracking(s, e, base_dir, &mut progress),
        crate::schema::ExperimentKind::WarmStart => {}
    }
    let streams = RngStreams::new(s.seed);
    let topologies = build::topologies(s, &streams).len();
    let mut data = Vec::new();
    let mut runs = Vec::with_capacity(topologies);
    for t in 0..topologies {
        progress(&format!("simulating topology {}/{topologies}", t + 1));
        let Some(one) = build::with_topology(s, &streams, t) else { break };
        let out = run_scenario(&one, RunOptions { features: e.model.features, ..Default::default() })?;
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
    let mut shalaby_fit = None;
    for method in &e.methods {
        progress(&format!("fitting {method}"));
        let result = match method {
            Method::Raw => score(&Raw, test),
            Method::Shalaby2023 => {
                let fit = Shalaby2023::fit(nodes, train)?;
                let r = score(&fit, test);
                shalaby_fit = Some(fit);
                r
            }
            Method::PerPair => score(&PerPair::fit(train)?, test),
            Method::Oracle => score(&Oracle { truth: TestMeanTruth::from_test(test) }, test),
            Method::Catoa => {
                let steps = e.model.iterations;
                let mut trained = train_pairwise(&model_config(e, s.seed), &pair_set(train, nodes), |p| {
                    if p.iteration % 20 == 0 {
                        progress(&format!("training catoa: Adam step {}/{steps}", p.iteration));
                    }
                })?;
                trained.data =
                    Some(DataDescription::dw1000(crate::build::prf(s), s.nodes.antennas_m.len(), e.model.features));
                let catoa = Catoa { offsets_s: trained.node_offsets_s.clone(), offsets_std_s: None, model: trained };
                let r = score(&catoa, test);
                model = Some(catoa.model);
                r
            }
            // Validation refuses these: real-data cross-validation only, and cold starts only.
            Method::Constant
            | Method::CatoaEq9
            | Method::CatoaOnline
            | Method::CatoaAntennas
            | Method::CatoaLayouts => continue,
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
        kind: "warm_start",
        curve: None,
        offsets_std_s: Vec::new(),
        topology_rmse_m: Default::default(),
        online: None,
        tracks: Vec::new(),
    })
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

/// One method's test results pooled over topologies.
struct Pooled {
    name: String,
    errors: Vec<f64>,
    variances: Vec<f64>,
    skipped: usize,
    skipped_by_reason: std::collections::BTreeMap<&'static str, usize>,
    parameters: usize,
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
            let r = cold_start_once(s, e, &warm, Window { training_periods: c, end, localization: false }, progress)?;
            for m in &r.methods {
                curve.ranging_rmse_m.entry(m.name.clone()).or_default().push(m.stats.rmse);
            }
        }
        let window = Window { training_periods: e.training_periods, end, localization: e.localization };
        let mut main = cold_start_once(s, e, &warm, window, progress)?;
        main.curve = Some(curve);
        main.kind = "training_periods";
        return Ok(main);
    }
    let window = Window { training_periods: e.training_periods, end: e.training_periods, localization: e.localization };
    cold_start_once(s, e, &warm, window, progress)
}

/// The tracking experiment (`crate::tracking_experiment`) with its warm start.
fn tracking(
    s: &Scenario,
    e: &ExperimentSpec,
    base_dir: &std::path::Path,
    progress: &mut dyn FnMut(&str),
) -> Result<ExperimentResult, ExperimentError> {
    let warm = inherit(e, base_dir, progress)?;
    progress("tracking");
    let r = crate::tracking_experiment::run(s, e, &warm)?;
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
        kind: "tracking",
        curve: None,
        offsets_std_s: vec![r.offsets_std_s],
        topology_rmse_m: Default::default(),
        online: None,
        tracks: r.tracks,
    })
}

/// Periods `end − training_periods .. end` of each topology estimate o; the scenario's
/// `periods` after `end` test.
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
        Some(e) if e.kind == crate::schema::ExperimentKind::ColdStart => inherit(e, base_dir, &mut progress).map(drop),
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
    let overrides = e.warm_start_set.iter().map(|a| crate::load::Override::parse(a)).collect::<Result<Vec<_>, _>>()?;
    let warm_s = crate::load::load(&warm_file, &overrides)?;
    if warm_s.experiment.as_ref().map(|w| w.kind) != Some(crate::schema::ExperimentKind::WarmStart) {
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

/// One topology's simulation, as the cold start reads it.
struct Simulated {
    /// The reference antennas' positions, m (what localization finds).
    truth: Vec<Vec<f64>>,
    /// The training window's pair measurements, by period.
    train: Vec<(u64, PairMeasurement)>,
    /// SM-NR's test periods (catoa-online refines o on them).
    smnr_test: Vec<(u64, PairMeasurement)>,
    /// The test measurements (SM-NR or DS-TWR), by period.
    test: Vec<(u64, TestMeasurement)>,
    /// The training window as the cold start takes it.
    cold: Vec<calib::cold_start::ColdMeasurement>,
    /// Every antenna's stamp differences (catoa-antennas only).
    antennas: Option<crate::observe::antennas::AntennaDifferences>,
}

/// One cold start of every topology over one window of periods.
fn cold_start_once(
    s: &Scenario,
    e: &ExperimentSpec,
    warm: &Inherited,
    window: Window,
    progress: &mut dyn FnMut(&str),
) -> Result<ExperimentResult, ExperimentError> {
    let Window { training_periods: count, end, localization } = window;
    let robust = e.cold_start.clone().unwrap_or_default();
    let (model, spline) = (&warm.model, &warm.spline);
    use calib::cold_start::{ColdMeasurement, ColdStartConfig, cold_start as estimate};
    use calib::localization::{RangeObservation, aligned_rmse, localize};
    let nodes = s.nodes.count as usize;
    let streams = RngStreams::new(s.seed);
    let topologies = build::topologies(s, &streams).len();
    // Per method over all topologies; localization as (name, sum, successes, failures).
    let mut pooled: Vec<Pooled> = Vec::new();
    let mut loc: Vec<(String, f64, usize, usize)> = Vec::new();
    let (mut runs, mut train_pairs, mut test_pairs) = (Vec::new(), 0, 0);
    let mut offsets_std_s = Vec::new();
    let mut online_checkpoints = Vec::new();
    let mut topology_rmse_m: std::collections::BTreeMap<String, Vec<f64>> = Default::default();
    // Every topology simulated first: catoa-layouts fits all their training periods at once.
    let mut simulated: Vec<Simulated> = Vec::with_capacity(topologies);
    for t in 0..topologies {
        progress(&format!("cold start, topology {}/{topologies}", t + 1));
        let Some(mut one) = build::with_topology(s, &streams, t) else { break };
        let twr = one.protocol.kind == crate::schema::ProtocolKind::DsTwr;
        let test_run = match twr {
            // The same nodes (hardware is drawn per node from the seed, whatever the protocol)
            // range by DS-TWR for the test; the training periods before it are SM-NR's, whose
            // every pair and both directions eq. (9) needs.
            true => Some(run_scenario(&one, RunOptions { features: model.feature_set(), ..Default::default() })?),
            false => None,
        };
        one.periods = if twr { end } else { end + s.periods };
        if twr {
            one.protocol = crate::schema::ProtocolSpec { rate_hz: s.protocol.rate_hz, ..Default::default() };
        }
        // The all-antenna cold start reads every antenna's stamps of the training periods.
        let (out, antennas) =
            crate::run::run_collecting(&one, model.feature_set(), e.methods.contains(&Method::CatoaAntennas))?;
        // Ranges are between reference antennas: those are the positions localization finds
        // (a node's heading turns its antenna about the body origin).
        let truth: Vec<Vec<f64>> = (0..nodes)
            .map(|n| out.world.reference_in_world(n, sim_core::SimTime::ZERO))
            .map(|p| vec![p.x, p.y])
            .collect();
        // The test run first: the summary's protocol is the first run's.
        runs.extend(test_run.iter().map(|r| r.summary.clone()));
        runs.push(out.summary.clone());
        let with: Vec<(u64, PairMeasurement)> =
            out.samples.iter().filter_map(|smp| smp.measurement().map(|m| (smp.period, m))).collect();
        let (train, smnr_test): (Vec<_>, Vec<_>) = with.into_iter().partition(|(p, _)| *p < end);
        let train: Vec<_> = train.into_iter().filter(|(p, _)| *p + count >= end).collect();
        let test: Vec<(u64, TestMeasurement)> = match &test_run {
            Some(r) => r
                .samples
                .iter()
                .filter_map(|smp| smp.twr_measurement().and_then(TestMeasurement::twr).map(|m| (smp.period, m)))
                .collect(),
            None => smnr_test.iter().map(|(p, m)| (*p, TestMeasurement::Pair(m.clone()))).collect(),
        };
        train_pairs += train.len();
        test_pairs += test.len();
        let cold: Vec<ColdMeasurement> = train.iter().map(|(_, m)| ColdMeasurement::from(m)).collect();
        simulated.push(Simulated { truth, train, smnr_test, test, cold, antennas });
    }
    let layouts = match e.methods.contains(&Method::CatoaLayouts) && simulated.iter().all(|t| !t.cold.is_empty()) {
        true => {
            let every: Vec<usize> = (0..nodes).collect();
            let each: Vec<calib::cold_start::LayoutMeasurements> = simulated
                .iter()
                .map(|t| calib::cold_start::LayoutMeasurements { nodes: &every, data: &t.cold })
                .collect();
            let f = calib::cold_start::cold_start_layouts(model, nodes, &each, &robust)?;
            Some((f.offsets_s, f.offsets_std_s))
        }
        false => None,
    };
    for Simulated { truth, train, smnr_test, test, cold, antennas } in simulated {
        let (offsets_s, fit_std_s) = if cold.is_empty() {
            (vec![0.0; nodes], None)
        } else {
            let fit = estimate(model, nodes, &cold, &robust)?;
            offsets_std_s.push(fit.offsets_std_s.clone().unwrap_or_default());
            (fit.offsets_s, fit.offsets_std_s)
        };
        let test_only: Vec<PairMeasurement> = test.iter().map(|(_, m)| m.pair().clone()).collect();
        let mut methods: Vec<Scored> = Vec::new();
        for method in &e.methods {
            // Each cold start's o carries its standard errors into the ranges' σ.
            let catoa = |offsets_s: Vec<f64>, offsets_std_s: Option<Vec<f64>>| Catoa {
                model: model.clone(),
                offsets_s,
                offsets_std_s,
            };
            match method {
                Method::Raw => methods.push(Scored::Fixed(Box::new(Raw))),
                Method::Shalaby2023 => {
                    let Some(sp) = &spline else {
                        return Err(ExperimentError::WarmStartLacks(Method::Shalaby2023));
                    };
                    // Its delay model is a range bias ½(d_i + d_j); eq. (9)'s is c·½(o_i + o_j).
                    let delays_m = offsets_s.iter().map(|o| o * SPEED_OF_LIGHT_MPS).collect();
                    methods.push(Scored::Fixed(Box::new(sp.with_delays(delays_m))));
                }
                Method::Catoa => methods.push(Scored::Fixed(Box::new(catoa(offsets_s.clone(), fit_std_s.clone())))),
                Method::Oracle => {
                    methods.push(Scored::Fixed(Box::new(Oracle { truth: TestMeanTruth::from_test(&test_only) })))
                }
                Method::CatoaEq9 => {
                    let (o, std) = match cold.is_empty() {
                        true => (vec![0.0; nodes], None),
                        false => {
                            let f = estimate(model, nodes, &cold, &ColdStartConfig::eq9())?;
                            (f.offsets_s, f.offsets_std_s)
                        }
                    };
                    methods.push(Scored::Fixed(Box::new(Named(Method::CatoaEq9, catoa(o, std)))));
                }
                Method::CatoaAntennas => {
                    let (o, std) = match (cold.is_empty(), &antennas) {
                        (false, Some(a)) => {
                            let differences: Vec<_> = a
                                .differences
                                .iter()
                                .filter(|(p, _)| *p < end && *p + count >= end)
                                .map(|(_, d)| d.clone())
                                .collect();
                            let layout = calib::cold_start::AntennaLayout {
                                antennas_m: s.nodes.antennas_m.iter().map(|a| [a[0], a[1]]).collect(),
                                reference: s.nodes.reference_antenna,
                            };
                            let f = calib::cold_start::cold_start_antennas(
                                model,
                                nodes,
                                &cold,
                                &differences,
                                &layout,
                                &robust,
                            )?
                            .fit;
                            (f.offsets_s, f.offsets_std_s)
                        }
                        _ => (vec![0.0; nodes], None),
                    };
                    methods.push(Scored::Fixed(Box::new(Named(Method::CatoaAntennas, catoa(o, std)))));
                }
                Method::CatoaLayouts => {
                    let (o, std) = layouts.clone().unwrap_or_else(|| (vec![0.0; nodes], None));
                    methods.push(Scored::Fixed(Box::new(Named(Method::CatoaLayouts, catoa(o, std)))));
                }
                Method::CatoaOnline if cold.is_empty() => {
                    methods.push(Scored::Fixed(Box::new(Named(Method::CatoaOnline, catoa(vec![0.0; nodes], None)))))
                }
                Method::CatoaOnline => {
                    let r = crate::online_refinement::refine(model, nodes, &robust, &train, &smnr_test)?;
                    online_checkpoints.push(r.checkpoints);
                    let parameters = catoa(offsets_s.clone(), None).parameters();
                    methods.push(Scored::Online(r.per_period, parameters));
                }
                // Validation refuses both for a cold start.
                Method::PerPair | Method::Constant => {}
            }
        }
        for method in &methods {
            let r = tally(
                method.name(),
                method.parameters(),
                test.iter().map(|(p, m)| (m.pair().true_range_m, method.correct(*p, m))),
            );
            topology_rmse_m.entry(r.name.clone()).or_default().push(r.stats.rmse);
            let variances: Vec<f64> =
                test.iter().filter_map(|(p, m)| method.correct(*p, m).ok().and_then(|c| c.variance_m2)).collect();
            match pooled.iter_mut().find(|p| p.name == r.name) {
                Some(p) => {
                    p.errors.extend(r.errors_m);
                    p.variances.extend(variances);
                    p.skipped += r.skipped;
                    for (k, v) in r.skipped_by_reason {
                        *p.skipped_by_reason.entry(k).or_insert(0) += v;
                    }
                }
                None => pooled.push(Pooled {
                    name: r.name,
                    errors: r.errors_m,
                    variances,
                    skipped: r.skipped,
                    skipped_by_reason: r.skipped_by_reason,
                    parameters: r.parameters,
                }),
            }
            if localization {
                let mut by_period: std::collections::BTreeMap<u64, Vec<RangeObservation>> =
                    std::collections::BTreeMap::new();
                for (p, m) in &test {
                    if let Ok(c) = method.correct(*p, m) {
                        by_period.entry(*p).or_default().push(RangeObservation {
                            i: m.pair().i,
                            j: m.pair().j,
                            range_m: c.range_m,
                            variance_m2: c.variance_m2,
                        });
                    }
                }
                let (mut sum, mut count, mut failed) = (0.0, 0usize, 0usize);
                for obs in by_period.values() {
                    let located = localize(nodes, 2, obs, &[], &calib::lm::LmConfig::default());
                    match located.map(|l| aligned_rmse(&l.positions_m, &truth)) {
                        Ok(Ok(err)) => {
                            sum += err;
                            count += 1;
                        }
                        _ => failed += 1,
                    }
                }
                match loc.iter_mut().find(|l| l.0 == method.name()) {
                    Some(l) => {
                        l.1 += sum;
                        l.2 += count;
                        l.3 += failed;
                    }
                    None => loc.push((method.name().to_string(), sum, count, failed)),
                }
            }
        }
    }
    if let Some((name, _, _, failed)) = loc.iter().find(|l| l.2 == 0) {
        return Err(ExperimentError::Localization { method: name.clone(), periods: *failed });
    }
    let methods = pooled
        .into_iter()
        .map(|p| {
            let uncertainty = (!p.variances.is_empty() && p.variances.len() == p.errors.len())
                .then(|| uncertainty_stats(&p.errors, &p.variances));
            let stats = error_stats(&p.errors);
            MethodResult {
                name: p.name,
                stats,
                errors_m: p.errors,
                uncertainty,
                skipped: p.skipped,
                skipped_by_reason: p.skipped_by_reason,
                parameters: p.parameters,
            }
        })
        .collect();
    Ok(ExperimentResult {
        topologies,
        train_pairs,
        test_pairs,
        methods,
        model: Some(model.clone()),
        runs,
        shalaby: spline.clone(),
        localization: loc.iter().map(|(n, s, c, _)| (n.clone(), s / *c as f64)).collect(),
        localization_failures: loc.iter().map(|(n, _, _, f)| (n.clone(), *f)).collect(),
        kind: "cold_start",
        curve: None,
        offsets_std_s,
        topology_rmse_m,
        online: crate::summary::OnlineCurve::of(&online_checkpoints),
        tracks: Vec::new(),
    })
}
