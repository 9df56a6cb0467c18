//! The tracking experiment (`experiment.kind = "tracking"`): robots that move, tracked by
//! `calib::tracking::SwarmEkf` from each method's calibrated ranges, with k anchors.
//!
//! 1. ζ and the shalaby2023 spline come from the warm start, as in a cold start.
//! 2. The robots stand still at their placements for `training_periods` SM-NR periods (the
//!    scenario with its motion removed: the same nodes and hardware), and their o comes from
//!    the robust eq. (9) on those periods.
//! 3. Then they move for `periods` periods. Each method corrects every range. Its own EKF
//!    starts from a localization of the first test period with the anchors, then takes the
//!    ranges in the order they were made (predicting to each one's time), one scalar update
//!    each with the method's variance (or the tracker's σ for methods without one) plus the
//!    tracker's link term. The methods whose o comes from the cold start (catoa, catoa-eq9,
//!    shalaby2023) carry each node's o error as a bias in the filter's state, its prior the
//!    cold start's standard error (`tracker.node_biases`).
//! 4. Per method: the ranging errors, the position RMSE of the tracked nodes against the
//!    simulator's truth (their reference antennas, at the time of each period's last range),
//!    and the filter's consistency (NEES per period, NIS per range).

use crate::experiment::method_result::{Inherited, MethodResult, Named, tally};
use crate::scenario::schema::{ExperimentSpec, Scenario};
use crate::simulate::observe::RangeSample;
use crate::simulate::run::{RunError, RunOptions, run_scenario};
pub use crate::simulate::summary::TrackSummary;
use calib::SPEED_OF_LIGHT_MPS;
use calib::baselines::catoa::Catoa;
use calib::baselines::oracle::Oracle;
use calib::baselines::raw::Raw;
use calib::baselines::{Calibration, Corrected, Method, PairMeasurement, Skip};
use calib::cold_start::{ColdMeasurement, ColdStartConfig, ColdStartError, cold_start as estimate};
use calib::localization::{RangeObservation, localize};
use calib::tracking::{ConsistencyTally, SwarmEkf, TrackError};
use sim_core::SimTime;

/// One row of tracks.csv.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackPoint {
    /// The period.
    pub period: u64,
    /// The node.
    pub node: usize,
    /// Estimate, m.
    pub position_m: [f64; 2],
    /// Its standard deviation per axis, m.
    pub std_m: [f64; 2],
    /// The truth, m.
    pub truth_m: [f64; 2],
}

/// A method's track: its summary and every tracked node's estimate per period.
#[derive(Clone, Debug)]
pub struct Track {
    /// What summary.json records.
    pub summary: TrackSummary,
    /// tracks.csv's rows.
    pub points: Vec<TrackPoint>,
}

#[derive(Debug, thiserror::Error)]
/// Why a tracking run fails.
pub enum TrackingError {
    #[error(transparent)]
    /// A run failed.
    Run(#[from] RunError),
    #[error("cold start of the robots at rest failed")]
    /// The cold start failed.
    ColdStart(#[from] ColdStartError),
    #[error("the warm-start scenario's methods must include shalaby2023")]
    /// shalaby2023 asked for, and the warm start has none.
    NoSpline,
    #[error("{method}: the first test period could not be localized with the anchors")]
    /// No start for the filter.
    Start {
        /// The method.
        method: String,
    },
    #[error("{method}: tracker")]
    /// The filter refused a setting, an anchor or a range.
    Filter {
        /// The method.
        method: String,
        /// What it refused.
        #[source]
        source: TrackError,
    },
}

/// What the experiment hands back to `run_experiment`.
pub struct TrackingResult {
    /// Per method, its ranging errors.
    pub methods: Vec<MethodResult>,
    /// Per method, its track.
    pub tracks: Vec<Track>,
    /// The runs: the test run, then the training run.
    pub runs: Vec<crate::simulate::summary::Summary>,
    /// Training and test pair measurements.
    pub pairs: (usize, usize),
    /// The o standard errors of the cold start, s.
    pub offsets_std_s: Vec<f64>,
}

fn xy(p: sim_core::Point) -> [f64; 2] {
    [p.x, p.y]
}

/// Run the tracking experiment of a validated scenario with ζ inherited from `warm`.
///
/// Returns an error if a run, the cold start or a tracker fails.
pub(crate) fn run(s: &Scenario, e: &ExperimentSpec, warm: &Inherited) -> Result<TrackingResult, TrackingError> {
    let nodes = s.nodes.count as usize;
    let (model, spline) = (&warm.model, &warm.spline);
    // Training: the robots at rest at their placements.
    let mut still = s.clone();
    still.nodes.motion.clear();
    still.periods = e.training_periods;
    let features = RunOptions { features: model.feature_set(), ..Default::default() };
    let trained = run_scenario(&still, features)?;
    let cold: Vec<ColdMeasurement> =
        trained.samples.iter().filter_map(RangeSample::measurement).map(|m| ColdMeasurement::from(&m)).collect();
    let robust = e.cold_start.clone().unwrap_or_default();
    let fit = estimate(model, nodes, &cold, &robust)?;
    let offsets_s = fit.offsets_s;
    let offsets_std_s = fit.offsets_std_s.unwrap_or_default();
    // An o error δo reads c·δo/2 in every range of the node: the filter's bias prior.
    let bias_std = |std_s: &[f64]| {
        (std_s.len() == nodes && e.tracker.unwrap_or_default().node_biases)
            .then(|| std_s.iter().map(|s| 0.5 * SPEED_OF_LIGHT_MPS * s).collect::<Vec<f64>>())
    };
    let test = run_scenario(s, RunOptions { features: model.feature_set(), ..Default::default() })?;
    let world = &test.world;
    let samples: Vec<(&RangeSample, PairMeasurement)> =
        test.samples.iter().filter_map(|smp| smp.measurement().map(|m| (smp, m))).collect();
    let oracle_truth = crate::simulate::oracle::SystematicTruth::from_run(&test.samples, &test.hardware, world);
    // The tracker carries the offsets' uncertainty as bias states, not in the ranges' σ.
    let catoa = |o: Vec<f64>| Catoa { model: model.clone(), offsets_s: o, offsets_std_s: None };
    let mut methods = Vec::new();
    let mut tracks = Vec::new();
    for method in &e.methods {
        // The methods whose o comes from a cold start carry its uncertainty as bias states;
        // raw has no o and the oracle no error left to carry.
        let (calibration, biases): (Box<dyn Calibration>, Option<Vec<f64>>) = match method {
            Method::Raw => (Box::new(Raw), None),
            Method::Shalaby2023 => {
                let sp = spline.as_ref().ok_or(TrackingError::NoSpline)?;
                let delays_m = offsets_s.iter().map(|o| o * SPEED_OF_LIGHT_MPS).collect();
                (Box::new(sp.with_delays(delays_m)), bias_std(&offsets_std_s))
            }
            Method::Catoa => (Box::new(catoa(offsets_s.clone())), bias_std(&offsets_std_s)),
            Method::CatoaEq9 => {
                let eq9 = estimate(model, nodes, &cold, &ColdStartConfig::eq9())?;
                let biases = bias_std(eq9.offsets_std_s.as_deref().unwrap_or_default());
                (Box::new(Named(Method::CatoaEq9, catoa(eq9.offsets_s))), biases)
            }
            Method::Oracle => (Box::new(Oracle { truth: SystematicTruthRef(&oracle_truth) }), None),
            // Validation refuses the others for tracking.
            _ => continue,
        };
        let corrected: Vec<Result<Corrected, Skip>> = samples.iter().map(|(_, m)| calibration.correct(m)).collect();
        methods.push(tally(
            calibration.name(),
            calibration.parameters(),
            samples.iter().zip(&corrected).map(|((_, m), c)| (m.true_range_m, c.clone())),
        ));
        tracks.push(track(s, e, world, &samples, &corrected, biases.as_deref(), calibration.name())?);
    }
    Ok(TrackingResult {
        methods,
        tracks,
        runs: vec![test.summary.clone(), trained.summary.clone()],
        pairs: (cold.len(), samples.len()),
        offsets_std_s,
    })
}

/// The oracle's truth by reference (the truth is built once for every method's run).
struct SystematicTruthRef<'t>(&'t crate::simulate::oracle::SystematicTruth);

impl calib::baselines::oracle::OracleTruth for SystematicTruthRef<'_> {
    fn systematic_error_m(&self, m: &PairMeasurement) -> Option<f64> {
        self.0.systematic_error_m(m)
    }
}

/// One method's EKF through the test run.
fn track(
    s: &Scenario,
    e: &ExperimentSpec,
    world: &sim_core::World,
    samples: &[(&RangeSample, PairMeasurement)],
    corrected: &[Result<Corrected, Skip>],
    bias_std_m: Option<&[f64]>,
    name: &str,
) -> Result<Track, TrackingError> {
    let nodes = s.nodes.count as usize;
    let filter = |source: TrackError| TrackingError::Filter { method: name.to_string(), source };
    let anchors: Vec<(usize, [f64; 2])> =
        e.anchors.iter().map(|&a| (a, xy(world.reference_in_world(a, SimTime::ZERO)))).collect();
    let mut by_period: std::collections::BTreeMap<u64, Vec<(SimTime, RangeObservation)>> = Default::default();
    let mut skipped = 0;
    for ((smp, m), c) in samples.iter().zip(corrected) {
        match c {
            Ok(c) => by_period.entry(smp.period).or_default().push((
                smp.truth_time,
                RangeObservation { i: m.i, j: m.j, range_m: c.range_m, variance_m2: c.variance_m2 },
            )),
            Err(_) => skipped += 1,
        }
    }
    let Some(first) = by_period.values().next() else {
        return Err(TrackingError::Start { method: name.to_string() });
    };
    let obs: Vec<RangeObservation> = first.iter().map(|(_, o)| *o).collect();
    let anchor_vecs: Vec<(usize, Vec<f64>)> = anchors.iter().map(|(a, p)| (*a, p.to_vec())).collect();
    let start = localize(nodes, 2, &obs, &anchor_vecs, &calib::localization::LmConfig::default())
        .map_err(|_| TrackingError::Start { method: name.to_string() })?;
    let initial: Vec<[f64; 2]> = start.positions_m.iter().map(|p| [p[0], p[1]]).collect();
    let cfg = e.tracker.unwrap_or_default();
    let cfg = cfg.filter();
    let mut ekf = SwarmEkf::new(nodes, &anchors, &initial, bias_std_m, cfg).map_err(filter)?;
    let mut tally = ConsistencyTally::new(2 * ekf.tracked());
    let tracked: Vec<usize> = (0..nodes).filter(|n| !e.anchors.contains(n)).collect();
    let (mut sq, mut count) = (0.0, 0usize);
    let mut points = Vec::new();
    let mut clock: Option<SimTime> = None;
    for (period, mut ranges) in by_period {
        // In the order the ranges were made; each predicts the state to its own time.
        ranges.sort_by_key(|(t, o)| (*t, o.i, o.j));
        for (t, o) in &ranges {
            if let Some(before) = clock {
                ekf.predict((t.as_ps() - before.as_ps()) as f64 * 1e-12);
            }
            clock = Some(*t);
            tally.innovation(&ekf.update(o).map_err(filter)?);
        }
        let Some(at) = clock else { continue };
        let truth: Vec<[f64; 2]> = (0..nodes).map(|n| xy(world.reference_in_world(n, at))).collect();
        tally.nees(ekf.position_nees(&truth).map_err(filter)?);
        let (est, std) = (ekf.positions_m(), ekf.position_std_m());
        for &n in &tracked {
            sq += (est[n][0] - truth[n][0]).powi(2) + (est[n][1] - truth[n][1]).powi(2);
            count += 1;
            points.push(TrackPoint { period, node: n, position_m: est[n], std_m: std[n], truth_m: truth[n] });
        }
    }
    Ok(Track {
        summary: TrackSummary {
            name: name.to_string(),
            position_rmse_m: (sq / count.max(1) as f64).sqrt(),
            consistency: tally.summary(),
            skipped,
        },
        points,
    })
}

/// tracks.csv: every tracked node's estimate per period and method, beside the truth.
pub fn tracks_csv(tracks: &[Track]) -> String {
    let mut out = String::from("method,period,node,x_m,y_m,std_x_m,std_y_m,true_x_m,true_y_m\n");
    for t in tracks {
        for p in &t.points {
            out.push_str(&format!(
                "{},{},{},{},{},{},{},{},{}\n",
                t.summary.name,
                p.period,
                p.node,
                p.position_m[0],
                p.position_m[1],
                p.std_m[0],
                p.std_m[1],
                p.truth_m[0],
                p.truth_m[1]
            ));
        }
    }
    out
}
