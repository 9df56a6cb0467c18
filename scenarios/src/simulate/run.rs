//! Running one scenario: build, simulate, estimate, summarise.

use crate::scenario::build;
use crate::scenario::schema::{ProtocolKind, RadioKind, Scenario};
use crate::simulate::observe::central::CentralRanging;
use crate::simulate::observe::distributed::{DistributedSmnr, NodeEstimate};
use crate::simulate::observe::trace_csv::TraceCsv;
use crate::simulate::observe::{Diag, RangeSample};
use crate::simulate::summary::Summary;
use calib::ranging::SmnrOptions;
use radio_model::{COUNTER_MODULUS, FineTime, NodeHardware};
use sim_core::{Frame, NodeId, Observer, RngStreams, RunStats, RxRecord, SimTime, TxTruth, World};
use std::collections::BTreeMap;
use std::io::Write;

#[derive(Debug, thiserror::Error)]
/// Why a run fails.
pub enum RunError {
    #[error("cannot build the scenario")]
    /// The scenario cannot be built.
    Build(#[from] crate::scenario::build::BuildError),
    #[error("simulation failed")]
    /// The simulation stopped.
    Sim(#[from] sim_core::SimError),
    #[error("writing the trace failed")]
    /// trace.csv could not be written.
    Trace(#[from] std::io::Error),
}

/// What a run produced.
pub struct RunOutput {
    /// summary.json's content.
    pub summary: Summary,
    /// Every central estimate with its truth.
    pub samples: Vec<RangeSample>,
    /// Per-node estimates (distributed mode), when asked for.
    pub distributed: Option<Vec<NodeEstimate>>,
    /// The world simulated.
    pub world: World,
    /// The nodes' drawn hardware.
    pub hardware: Vec<NodeHardware>,
    /// The engine's counts.
    pub stats: RunStats,
}

/// Fan one run's reports out to several observers, in order.
struct Fanout<'a>(Vec<&'a mut dyn Observer<Diag>>);

impl Observer<Diag> for Fanout<'_> {
    fn on_frame(&mut self, frame: &Frame, tx: &TxTruth, rx: &[RxRecord<Diag>]) {
        self.0.iter_mut().for_each(|o| o.on_frame(frame, tx, rx));
    }
    fn on_deliver(&mut self, receiver: NodeId, frame: &Frame, ts: u64) {
        self.0.iter_mut().for_each(|o| o.on_deliver(receiver, frame, ts));
    }
    fn on_period_end(&mut self, period: u64) {
        self.0.iter_mut().for_each(|o| o.on_period_end(period));
    }
}

/// The SM-NR estimator's settings of a scenario.
pub fn smnr_options(s: &Scenario) -> SmnrOptions {
    let mut options = SmnrOptions::default();
    options.skew_compensation = s.protocol.skew_compensation();
    options
}

/// What a run does beyond the central estimates. Only `features` changes a result: the
/// features its samples carry.
#[derive(Default)]
pub struct RunOptions<'t, 'o> {
    /// The features each ToA's sample carries per antenna: the model's that will read them
    /// (`TrainedModel::feature_set`), or, for a warm start, the one it will train.
    pub features: calib::features::FeatureSet,
    /// Receives trace.csv.
    pub trace: Option<&'t mut dyn Write>,
    /// Also run every node's own SM-NR estimator (`RunOutput::distributed`).
    pub distributed: bool,
    /// One more observer of the run.
    pub observer: Option<&'o mut dyn Observer<Diag>>,
    /// The scenario's world, when the caller has built it already (for an observer that
    /// borrows it): it must be `build::world` of this scenario with its seed's streams. The
    /// run then simulates this one instead of building its own.
    pub world: Option<&'o World>,
    /// The DW1000 radio copies one link's CIR here (for visualisation); other radios ignore it.
    pub cir_probe: Option<radio_model::CirProbe>,
}

/// Run a validated scenario.
///
/// Returns an error if the scenario cannot be built into a simulation, the simulation fails,
/// or the trace cannot be written.
pub fn run_scenario(s: &Scenario, options: RunOptions<'_, '_>) -> Result<RunOutput, RunError> {
    let RunOptions { features, trace, distributed, observer: extra, cir_probe, world: given } = options;
    let streams = RngStreams::new(s.seed);
    let protocol = build::protocol_of(&s.protocol)?;
    let built;
    let world = match given {
        Some(w) => w,
        None => {
            built = build::world(s, &streams)?;
            &built
        }
    };
    let duration_s = protocol.period().as_secs_f64() * s.periods as f64;
    let mut radio = build::radio(s, &streams, duration_s).map_err(RunError::Build)?;
    if let radio_model::AnyRadio::Dw1000(r) = &mut radio {
        r.set_cir_probe(cir_probe);
    }

    let options = smnr_options(s);
    let mut central = CentralRanging::new(world, &protocol, options, build::prf(s), features);
    // SM-NR traces are catoa-log v1; two-way exchanges are v2's.
    let version = if s.protocol.kind == crate::scenario::schema::ProtocolKind::Smnr { 1 } else { 2 };
    let mut trace_csv = trace.map(|w| TraceCsv::new(w, version, build::prf(s), s.nodes.reference_antenna));
    let mut per_node =
        (distributed && s.protocol.kind == ProtocolKind::Smnr).then(|| DistributedSmnr::new(world.len(), options));
    let stats = {
        let mut observers: Vec<&mut dyn Observer<Diag>> = vec![&mut central];
        if let Some(t) = trace_csv.as_mut() {
            observers.push(t);
        }
        if let Some(d) = per_node.as_mut() {
            observers.push(d);
        }
        if let Some(x) = extra {
            observers.push(x);
        }
        sim_core::run(world, &mut radio, &protocol, s.periods, &mut Fanout(observers))?
    };
    let trace_written = match trace_csv {
        Some(t) => {
            t.finish()?;
            true
        }
        None => false,
    };
    let hardware = radio.hardware().to_vec();
    let counter_wraps = hardware
        .iter()
        .map(|hw| {
            let start = hw.clock.timestamp(FineTime::exact(SimTime::ZERO)) / COUNTER_MODULUS;
            let end = hw.clock.timestamp(FineTime::exact(stats.end_time)) / COUNTER_MODULUS;
            end - start
        })
        .sum();
    let errors: Vec<f64> = central.samples.iter().map(RangeSample::error_m).collect();
    let error = calib::metrics::error_stats(&errors);
    let (rmse, mean, max) = (error.rmse, error.mean, error.max_abs);
    let method = |v: f64| BTreeMap::from([("raw".to_string(), v)]);
    let summary = Summary {
        scenario: s.name.clone(),
        seed: s.seed,
        nodes: s.nodes.count,
        periods: s.periods,
        protocol: s.protocol.kind.name(),
        radio: match s.radio.kind {
            RadioKind::Ideal => "ideal",
            RadioKind::Dw1000 => "dw1000",
        },
        rng: sim_core::rng::STREAM_DERIVATION,
        frames: stats.frames,
        receptions: stats.receptions,
        lost_receptions: central.lost,
        range_estimates: central.samples.len() as u64,
        missing_estimates: central.missing,
        counter_wraps,
        ranging_rmse_m: method(rmse),
        ranging_mean_error_m: method(mean),
        ranging_max_abs_error_m: method(max),
        trace: trace_written.then(|| "trace.csv".to_string()),
        localization_rmse_m: BTreeMap::new(),
        bytes_per_node_per_period: None,
        curve: None,
        experiment: None,
    };
    Ok(RunOutput {
        summary,
        samples: central.samples,
        distributed: per_node.map(|d| d.estimates),
        world: world.clone(),
        hardware,
        stats,
    })
}

/// Run the validated scenario `s` with features under `features`, and with `collect` collect
/// its antenna differences (the all-antenna cold start's data).
///
/// Returns an error if the run fails.
pub fn run_collecting(
    s: &Scenario,
    features: calib::features::FeatureSet,
    collect: bool,
) -> Result<(RunOutput, Option<crate::simulate::observe::antennas::AntennaDifferences>), RunError> {
    let mut collector = collect.then(|| {
        crate::simulate::observe::antennas::AntennaDifferences::new(
            s.nodes.count as usize,
            s.nodes.reference_antenna,
            build::prf(s),
            features,
        )
    });
    let options = RunOptions {
        features,
        observer: collector.as_mut().map(|c| c as &mut dyn Observer<Diag>),
        ..RunOptions::default()
    };
    let out = run_scenario(s, options)?;
    Ok((out, collector))
}
