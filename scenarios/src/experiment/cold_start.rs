//! One cold start of every topology over one window of periods, in three stages: simulate
//! every topology ([`simulate`]), fit each method's offsets through calib's pipeline
//! ([`fit_methods`]: the same [`calib::pipeline::calibrate_pairs`] and
//! [`calib::pipeline::calibrate_layouts`] that `catoa calibrate` and Python call), then score
//! each method once per test measurement, ranging and localization from the same corrections
//! ([`score`]).

use super::{ExperimentError, ExperimentResult, Scored, TestMeasurement, Window};
use crate::experiment::method_result::{Inherited, MethodResult, Named};
use crate::scenario::build;
use crate::scenario::schema::{ExperimentSpec, Method, Scenario};
use crate::simulate::oracle::TestMeanTruth;
use crate::simulate::run::{RunOptions, run_scenario};
use calib::SPEED_OF_LIGHT_MPS;
use calib::baselines::catoa::Catoa;
use calib::baselines::oracle::Oracle;
use calib::baselines::raw::Raw;
use calib::baselines::{Corrected, PairMeasurement, Skip};
use calib::cold_start::{ColdMeasurement, ColdStartConfig};
use calib::localization::{RangeObservation, aligned_rmse};
use calib::metrics::{error_stats, uncertainty_stats};
use calib::pipeline::{AntennaData, CalibrateOptions, NamedLayout, PeriodRanges, calibrate_layouts, calibrate_pairs};
use sim_core::RngStreams;
use std::collections::BTreeMap;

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
    cold: Vec<ColdMeasurement>,
    /// Every antenna's stamp differences (catoa-antennas only).
    antennas: Option<crate::simulate::observe::antennas::AntennaDifferences>,
}

/// Offsets and their standard errors, s.
type Offsets = (Vec<f64>, Option<Vec<f64>>);

/// A cold start of one topology's training window with these options (and the antennas').
type FitOffsets<'a> = dyn Fn(&CalibrateOptions, Option<AntennaData>) -> Result<Offsets, ExperimentError> + 'a;

/// One method's test results pooled over topologies, localization included.
struct Pooled {
    name: String,
    errors: Vec<f64>,
    variances: Vec<f64>,
    skipped: usize,
    skipped_by_reason: BTreeMap<&'static str, usize>,
    parameters: usize,
    /// Aligned position RMSE summed over the periods localized, their count, and the
    /// periods that failed.
    localization: (f64, usize, usize),
}

/// What every topology adds to the experiment beside the methods' results.
#[derive(Default)]
struct Extras {
    offsets_std_s: Vec<Vec<f64>>,
    online_checkpoints: Vec<Vec<(u64, f64, f64)>>,
    topology_rmse_m: BTreeMap<String, Vec<f64>>,
    failures: Vec<crate::simulate::summary::FitFailure>,
}

impl Extras {
    /// Count one topology on which `method`'s fit failed, keeping the first reason.
    fn fail(&mut self, method: &str, error: String) {
        match self.failures.iter_mut().find(|f| f.method == method) {
            Some(f) => f.topologies += 1,
            None => self.failures.push(crate::simulate::summary::FitFailure {
                method: method.to_string(),
                topologies: 1,
                error,
            }),
        }
    }
}

/// One cold start of every topology over one window of periods.
pub(super) fn cold_start_once(
    s: &Scenario,
    e: &ExperimentSpec,
    warm: &Inherited,
    window: Window,
    progress: &mut dyn FnMut(&str),
) -> Result<ExperimentResult, ExperimentError> {
    let robust = CalibrateOptions::with_cold_start(e.cold_start.clone().unwrap_or_default());
    let antennas = e.methods.contains(&Method::CatoaAntennas);
    let by_protocol = e.train_by == crate::scenario::schema::TrainBy::Protocol;
    let (simulated, runs) = simulate(s, &warm.model, window, (antennas, by_protocol), progress)?;
    let (train_pairs, test_pairs) = simulated.iter().fold((0, 0), |(a, b), t| (a + t.train.len(), b + t.test.len()));
    let layouts = layouts_offsets(s, e, &warm.model, &simulated, &robust)?;
    let mut pooled: Vec<Pooled> = Vec::new();
    let mut extras = Extras::default();
    for t in &simulated {
        let methods = fit_methods(s, e, warm, t, &layouts, window, &robust, &mut extras)?;
        for method in &methods {
            let p = score(method, t, s.nodes.count as usize, window.localization);
            extras.topology_rmse_m.entry(p.name.clone()).or_default().push(error_stats(&p.errors).rmse);
            pool(&mut pooled, p);
        }
    }
    let counts = (simulated.len(), train_pairs, test_pairs);
    finish(pooled, extras, counts, window.localization, runs, warm)
}

/// Simulate every topology: its training window (SM-NR, or with `by_protocol` the
/// scenario's two-way exchanges) and its test periods (SM-NR, or a two-way run of the same
/// nodes); with `collect_antennas`, every antenna's stamp differences.
fn simulate(
    s: &Scenario,
    model: &calib::model::TrainedModel,
    window: Window,
    (collect_antennas, by_protocol): (bool, bool),
    progress: &mut dyn FnMut(&str),
) -> Result<(Vec<Simulated>, Vec<crate::simulate::summary::Summary>), ExperimentError> {
    let Window { training_periods: count, end, .. } = window;
    let streams = RngStreams::new(s.seed);
    let topologies = build::topologies(s, &streams).len();
    let (mut simulated, mut runs) = (Vec::with_capacity(topologies), Vec::new());
    for t in 0..topologies {
        progress(&format!("cold start, topology {}/{topologies}", t + 1));
        let Some(mut one) = build::with_topology(s, &streams, t) else { break };
        if by_protocol {
            one.periods = end + s.periods;
            let out = run_scenario(&one, RunOptions { features: model.feature_set(), ..Default::default() })?;
            runs.push(out.summary.clone());
            simulated.push(two_way_window(&out, s.nodes.count as usize, (count, end)));
            continue;
        }
        let twr = one.protocol.kind == crate::scenario::schema::ProtocolKind::DsTwr;
        let test_run = match twr {
            // The same nodes (hardware is drawn per node from the seed, whatever the protocol)
            // range by DS-TWR for the test; the training periods before it are SM-NR's, whose
            // every pair and both directions eq. (9) needs.
            true => Some(run_scenario(&one, RunOptions { features: model.feature_set(), ..Default::default() })?),
            false => None,
        };
        one.periods = if twr { end } else { end + s.periods };
        if twr {
            one.protocol = crate::scenario::schema::ProtocolSpec { rate_hz: s.protocol.rate_hz, ..Default::default() };
        }
        // The all-antenna cold start reads every antenna's stamps of the training periods.
        let (out, antennas) = crate::simulate::run::run_collecting(&one, model.feature_set(), collect_antennas)?;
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
                .filter_map(|smp| smp.twr_exchange().and_then(TestMeasurement::twr).map(|m| (smp.period, m)))
                .collect(),
            None => smnr_test.iter().map(|(p, m)| (*p, TestMeasurement::Pair(m.clone()))).collect(),
        };
        let cold: Vec<ColdMeasurement> = train.iter().map(|(_, m)| ColdMeasurement::from(m)).collect();
        let truth = reference_positions(&out, s.nodes.count as usize);
        simulated.push(Simulated { truth, train, smnr_test, test, cold, antennas });
    }
    Ok((simulated, runs))
}

/// The reference antennas' positions in the plane: ranges are between reference antennas, so
/// those are the positions localization finds (a node's heading turns its antenna about the
/// body origin).
fn reference_positions(out: &crate::simulate::run::RunOutput, nodes: usize) -> Vec<Vec<f64>> {
    (0..nodes).map(|n| out.world.reference_in_world(n, sim_core::SimTime::ZERO)).map(|p| vec![p.x, p.y]).collect()
}

/// A two-way run as a cold start takes it: the exchanges of periods `end − count .. end`
/// train (eq. 9 on their ranges, each reception weighted: `ColdMeasurement::from_ds_twr` and
/// `from_ss_twr`), those from `end` on are the test.
fn two_way_window(out: &crate::simulate::run::RunOutput, nodes: usize, (count, end): (u64, u64)) -> Simulated {
    let (mut train, mut test, mut cold) = (Vec::new(), Vec::new(), Vec::new());
    for smp in &out.samples {
        let Some(x) = smp.twr_exchange() else { continue };
        if smp.period >= end {
            test.extend(TestMeasurement::twr(x).map(|m| (smp.period, m)));
            continue;
        }
        if smp.period + count < end {
            continue;
        }
        let c = match &x {
            calib::baselines::twr::TwrExchange::Single(m) => ColdMeasurement::from_ss_twr(m),
            calib::baselines::twr::TwrExchange::Double(m) => ColdMeasurement::from_ds_twr(m),
        };
        if let (Some(c), Some(view)) = (c, x.pair_view()) {
            cold.push(c);
            train.push((smp.period, view));
        }
    }
    let truth = reference_positions(out, nodes);
    Simulated { truth, train, smnr_test: Vec::new(), test, cold, antennas: None }
}

/// catoa-layouts' offsets: one cold start over every topology's training window, when the
/// method is asked for and every topology has one.
fn layouts_offsets(
    s: &Scenario,
    e: &ExperimentSpec,
    model: &calib::model::TrainedModel,
    simulated: &[Simulated],
    options: &CalibrateOptions,
) -> Result<Option<Offsets>, ExperimentError> {
    if !e.methods.contains(&Method::CatoaLayouts) || simulated.iter().any(|t| t.cold.is_empty()) {
        return Ok(None);
    }
    let every: Vec<usize> = (0..s.nodes.count as usize).collect();
    let names: Vec<String> = (0..simulated.len()).map(|t| format!("topology {t}")).collect();
    let each: Vec<NamedLayout> =
        simulated.iter().zip(&names).map(|(t, name)| NamedLayout { name, nodes: &every, data: &t.cold }).collect();
    let f = calibrate_layouts(model, &each, options)?;
    Ok(Some((f.offsets_s, f.offsets_std_s)))
}

/// Every method of the experiment, fitted on one topology's training window, and the methods
/// whose cold start failed on it (a layout can leave an o undetermined: a node in no
/// measurement, too few pairs); those are recorded in `extras.failures`, not scored.
///
/// Returns an error only for what no layout changes: a warm start that lacks a method.
#[allow(clippy::too_many_arguments)]
fn fit_methods<'m>(
    s: &Scenario,
    e: &ExperimentSpec,
    warm: &'m Inherited,
    t: &Simulated,
    layouts: &Option<Offsets>,
    window: Window,
    robust: &CalibrateOptions,
    extras: &mut Extras,
) -> Result<Vec<Scored<'m>>, ExperimentError> {
    let (model, nodes) = (&warm.model, s.nodes.count as usize);
    let fitted = |options: &CalibrateOptions, antennas: Option<AntennaData>| -> Result<Offsets, ExperimentError> {
        let f = calibrate_pairs(model, nodes, &t.cold, antennas, options)?;
        Ok((f.offsets_s, f.offsets_std_s))
    };
    let main = match t.cold.is_empty() {
        true => Ok((vec![0.0; nodes], None)),
        false => fitted(robust, None).map_err(|e| super::error_chain(&e)),
    };
    if let Ok(o) = &main
        && !t.cold.is_empty()
    {
        extras.offsets_std_s.push(o.1.clone().unwrap_or_default());
    }
    let fit = Fit { s, warm, t, layouts, window, robust, main: &main, fitted: &fitted };
    let mut methods: Vec<Scored> = Vec::new();
    for method in &e.methods {
        match fit.method(*method, extras) {
            Ok(Some(scored)) => methods.push(scored),
            Ok(None) => {}
            Err(e @ ExperimentError::WarmStartLacks(_)) => return Err(e),
            Err(e) => extras.fail(method.name(), super::error_chain(&e)),
        }
    }
    Ok(methods)
}

/// What every method's fit on one topology reads.
struct Fit<'a, 'm> {
    s: &'a Scenario,
    warm: &'m Inherited,
    t: &'a Simulated,
    layouts: &'a Option<Offsets>,
    window: Window,
    robust: &'a CalibrateOptions,
    /// The default cold start's o, or why it failed.
    main: &'a Result<Offsets, String>,
    fitted: &'a FitOffsets<'a>,
}

impl<'m> Fit<'_, 'm> {
    /// One method fitted (`None` for a method a cold start does not score).
    ///
    /// Returns an error if its cold start fails, or the default one it builds on failed.
    fn method(&self, method: Method, extras: &mut Extras) -> Result<Option<Scored<'m>>, ExperimentError> {
        let (model, nodes, t) = (&self.warm.model, self.s.nodes.count as usize, self.t);
        let none = || (vec![0.0; nodes], None);
        // Each cold start's o carries its standard errors into the ranges' σ.
        let catoa = |(offsets_s, offsets_std_s): Offsets| Catoa { model: model.clone(), offsets_s, offsets_std_s };
        let main = || self.main.clone().map_err(ExperimentError::DefaultColdStartFailed);
        // A variant's o: the cold start of the same window under another configuration.
        let with_config = |cfg: ColdStartConfig| match t.cold.is_empty() {
            true => Ok(none()),
            false => (self.fitted)(&CalibrateOptions::with_cold_start(cfg), None),
        };
        let named = |m: Method, o: Offsets| Scored::Fixed(Box::new(Named(m, catoa(o))));
        Ok(Some(match method {
            Method::Raw => Scored::Fixed(Box::new(Raw)),
            Method::Shalaby2023 => {
                let Some(sp) = &self.warm.spline else {
                    return Err(ExperimentError::WarmStartLacks(Method::Shalaby2023));
                };
                // Its delay model is a range bias ½(d_i + d_j); eq. (9)'s is c·½(o_i + o_j).
                let delays_m = main()?.0.iter().map(|o| o * SPEED_OF_LIGHT_MPS).collect();
                Scored::Fixed(Box::new(sp.with_delays(delays_m)))
            }
            Method::Catoa => Scored::Fixed(Box::new(catoa(main()?))),
            Method::Oracle => {
                let test_only: Vec<PairMeasurement> = t.test.iter().map(|(_, m)| m.pair().clone()).collect();
                Scored::Fixed(Box::new(Oracle { truth: TestMeanTruth::from_test(&test_only) }))
            }
            Method::CatoaEq9 => named(Method::CatoaEq9, with_config(ColdStartConfig::eq9())?),
            Method::CatoaAntennas => {
                named(Method::CatoaAntennas, antennas_offsets(self.s, t, self.window, self.robust, self.fitted)?)
            }
            Method::CatoaLayouts => named(Method::CatoaLayouts, self.layouts.clone().unwrap_or_else(none)),
            m @ (Method::CatoaNoPrior | Method::CatoaNoScreen | Method::CatoaSquared | Method::CatoaNoLink) => {
                let Some(a) = calib::cold_start::Ablation::of(m) else { return Ok(None) };
                named(m, with_config(a.apply(&self.robust.cold_start))?)
            }
            Method::CatoaOnline if t.cold.is_empty() => named(Method::CatoaOnline, none()),
            Method::CatoaOnline => {
                let o = main()?;
                let r = crate::experiment::online_refinement::refine(
                    model,
                    nodes,
                    &self.robust.cold_start,
                    &t.train,
                    &t.smnr_test,
                )?;
                extras.online_checkpoints.push(r.checkpoints);
                let parameters = calib::baselines::Calibration::parameters(&catoa((o.0, None)));
                Scored::Online(r.per_period, parameters)
            }
            // Validation refuses both for a cold start.
            Method::PerPair | Method::Constant | Method::PerNode => return Ok(None),
        }))
    }
}
/// catoa-antennas' offsets: the all-antenna cold start on the training window's stamp
/// differences (zeros without a training window or differences).
fn antennas_offsets(
    s: &Scenario,
    t: &Simulated,
    window: Window,
    robust: &CalibrateOptions,
    fitted: &FitOffsets,
) -> Result<Offsets, ExperimentError> {
    let Window { training_periods: count, end, .. } = window;
    match (t.cold.is_empty(), &t.antennas) {
        (false, Some(a)) => {
            let differences: Vec<_> =
                a.differences.iter().filter(|(p, _)| *p < end && *p + count >= end).map(|(_, d)| d.clone()).collect();
            let antennas_m: Vec<[f64; 2]> = s.nodes.antennas_m.iter().map(|a| [a[0], a[1]]).collect();
            let data = AntennaData {
                differences: &differences,
                missing: a.missing as usize,
                antennas_m: &antennas_m,
                node_antennas: s.nodes.antennas_m.len(),
                reference: s.nodes.reference_antenna,
            };
            fitted(robust, Some(data))
        }
        _ => Ok((vec![0.0; s.nodes.count as usize], None)),
    }
}

/// One method on one topology's test measurements: each corrected once, the ranging errors
/// and variances, and with `localization` every test period localized from the same ranges.
fn score(method: &Scored, t: &Simulated, nodes: usize, localization: bool) -> Pooled {
    let corrections: Vec<Result<Corrected, Skip>> = t.test.iter().map(|(p, m)| method.correct(*p, m)).collect();
    let r: MethodResult = crate::experiment::method_result::tally(
        method.name(),
        method.parameters(),
        t.test.iter().zip(&corrections).map(|((_, m), c)| (m.pair().true_range_m, c.clone())),
    );
    let variances: Vec<f64> = corrections.iter().filter_map(|c| c.as_ref().ok().and_then(|c| c.variance_m2)).collect();
    let localization = match localization {
        true => localize(t, &corrections, nodes),
        false => (0.0, 0, 0),
    };
    Pooled {
        name: r.name,
        errors: r.errors_m,
        variances,
        skipped: r.skipped,
        skipped_by_reason: r.skipped_by_reason,
        parameters: r.parameters,
        localization,
    }
}

/// Every test period localized (calib's [`calib::pipeline::localize_periods`]) and aligned
/// to the truth: the RMSE summed over the periods localized, their count, and the failures.
fn localize(t: &Simulated, corrections: &[Result<Corrected, Skip>], nodes: usize) -> (f64, usize, usize) {
    let mut by_period = PeriodRanges::new();
    for ((p, m), c) in t.test.iter().zip(corrections) {
        if let Ok(c) = c {
            let obs = RangeObservation { i: m.pair().i, j: m.pair().j, range_m: c.range_m, variance_m2: c.variance_m2 };
            by_period.entry(*p).or_default().push(obs);
        }
    }
    let fixes = calib::pipeline::localize_periods(nodes, 2, &by_period);
    let (mut sum, mut count, mut failed) = (0.0, 0usize, fixes.failures.len());
    for (_, l) in &fixes.fixes {
        match aligned_rmse(&l.positions_m, &t.truth) {
            Ok(err) => {
                sum += err;
                count += 1;
            }
            Err(_) => failed += 1,
        }
    }
    (sum, count, failed)
}

/// Add one topology's results of a method to its pool (methods in first-seen order).
fn pool(pooled: &mut Vec<Pooled>, r: Pooled) {
    match pooled.iter_mut().find(|p| p.name == r.name) {
        Some(p) => {
            p.errors.extend(r.errors);
            p.variances.extend(r.variances);
            p.skipped += r.skipped;
            for (k, v) in r.skipped_by_reason {
                *p.skipped_by_reason.entry(k).or_insert(0) += v;
            }
            p.localization.0 += r.localization.0;
            p.localization.1 += r.localization.1;
            p.localization.2 += r.localization.2;
        }
        None => pooled.push(r),
    }
}

/// The experiment's result from the pooled methods.
///
/// Returns an error if localization was asked for and a method localized no period.
fn finish(
    pooled: Vec<Pooled>,
    extras: Extras,
    (topologies, train_pairs, test_pairs): (usize, usize, usize),
    localized: bool,
    runs: Vec<crate::simulate::summary::Summary>,
    warm: &Inherited,
) -> Result<ExperimentResult, ExperimentError> {
    if localized && let Some(p) = pooled.iter().find(|p| p.localization.1 == 0) {
        return Err(ExperimentError::Localization { method: p.name.clone(), periods: p.localization.2 });
    }
    let loc: Vec<(String, f64, usize, usize)> = match localized {
        true => pooled.iter().map(|p| (p.name.clone(), p.localization.0, p.localization.1, p.localization.2)).collect(),
        false => Vec::new(),
    };
    let methods = pooled
        .into_iter()
        .map(|p| {
            let uncertainty = (!p.variances.is_empty() && p.variances.len() == p.errors.len())
                .then(|| uncertainty_stats(&p.errors, &p.variances));
            MethodResult {
                name: p.name,
                stats: error_stats(&p.errors),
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
        model: Some(warm.model.clone()),
        runs,
        shalaby: warm.spline.clone(),
        localization: loc.iter().map(|(n, s, c, _)| (n.clone(), s / *c as f64)).collect(),
        localization_failures: loc.iter().map(|(n, _, _, f)| (n.clone(), *f)).collect(),
        kind: crate::simulate::summary::ResultKind::ColdStart,
        curve: None,
        offsets_std_s: extras.offsets_std_s,
        topology_rmse_m: extras.topology_rmse_m,
        fit_failures: extras.failures,
        online: crate::simulate::summary::OnlineCurve::of(&extras.online_checkpoints),
        tracks: Vec::new(),
    })
}
