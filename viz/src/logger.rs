//! Streams a run to rerun while the simulation advances: an observer beside the run's own,
//! with its own central ranging (the same estimator on the same reports), so logging reads
//! the simulation and never feeds back into it.

use crate::{node_estimate, node_track, node_trajectory, node_truth, range_error, range_sigma};
use calib::baselines::Calibration;
use calib::baselines::catoa::Catoa;
use calib::localization::{RangeObservation, kabsch, localize};
use radio_model::{CapturedCir, CirProbe};
use rerun::{Color, LineStrips2D, LineStrips3D, Points2D, Points3D, RecordingStream, Scalars, TextDocument};
use scenarios::simulate::observe::Diag;
use scenarios::simulate::observe::central::CentralRanging;
use sim_core::{Frame, NodeId, Observer, Protocol, RxRecord, SimDuration, SimTime, TxTruth, World};
use std::path::PathBuf;

/// Where the recording goes.
#[derive(Clone, Debug, PartialEq)]
pub enum Sink {
    /// `save=PATH.rrd`
    Save(PathBuf),
    /// `spawn`: start a viewer (`rerun` on PATH) and stream to it.
    Spawn,
    /// `connect=URL` (e.g. `rerun+http://127.0.0.1:9876/proxy`), or `connect` for the default.
    Connect(Option<String>),
}

#[derive(Debug, thiserror::Error)]
/// Why a run cannot be watched.
pub enum VizError {
    #[error("--rerun {0}: expected save=PATH.rrd, spawn or connect[=URL]")]
    /// A `--rerun` sink that is not save=, spawn or connect.
    BadSink(String),
    #[error("--rerun-cir {0}: expected TX,RX (two different node ids below {1})")]
    /// A `--rerun-cir` link that is not two node ids below the count.
    BadLink(String, usize),
    #[error("rerun: {0}")]
    /// The rerun SDK failed.
    Rerun(String),
    #[error("tracks.csv line {0}: {1}")]
    /// A tracking experiment's tracks.csv that does not parse.
    Tracks(usize, String),
}

impl std::str::FromStr for Sink {
    type Err = VizError;
    fn from_str(s: &str) -> Result<Self, VizError> {
        match s.split_once('=') {
            Some(("save", p)) if !p.is_empty() => Ok(Sink::Save(PathBuf::from(p))),
            Some(("connect", u)) if !u.is_empty() => Ok(Sink::Connect(Some(u.to_string()))),
            None if s == "spawn" => Ok(Sink::Spawn),
            None if s == "connect" => Ok(Sink::Connect(None)),
            _ => Err(VizError::BadSink(s.to_string())),
        }
    }
}

/// `TX,RX` → (tx, rx), both below `nodes` and different.
pub fn parse_link(s: &str, nodes: usize) -> Result<(NodeId, NodeId), VizError> {
    let bad = || VizError::BadLink(s.to_string(), nodes);
    let (a, b) = s.split_once(',').ok_or_else(bad)?;
    let (a, b): (usize, usize) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
    if a == b || a >= nodes || b >= nodes {
        return Err(bad());
    }
    Ok((a, b))
}

/// The CIR view: taps before the true first path, taps in all, height of the peak.
const CIR_BEFORE: usize = 16;
const CIR_WINDOW: usize = 64;
const CIR_HEIGHT: f64 = 32.0;

fn rr(e: impl std::fmt::Display) -> VizError {
    VizError::Rerun(e.to_string())
}

/// A recording with a stable id, no wall-clock timeline and no start time, so two runs of
/// the same scenario and seed record the same data.
pub fn recording(name: &str, seed: u64, sink: &Sink) -> Result<RecordingStream, VizError> {
    // A file gets chunks cut by size only (no wall-clock flush tick), so the same data is
    // chunked the same way every time; a live viewer gets low latency.
    let batching = match sink {
        Sink::Save(_) => rerun::log::ChunkBatcherConfig {
            flush_tick: std::time::Duration::MAX,
            flush_num_bytes: 4 * 1024 * 1024,
            flush_num_rows: u64::MAX,
            ..rerun::log::ChunkBatcherConfig::DEFAULT
        },
        _ => rerun::log::ChunkBatcherConfig::LOW_LATENCY,
    };
    let builder = rerun::RecordingStreamBuilder::new("catoa")
        .recording_id(format!("catoa-{name}-seed-{seed}"))
        .recording_name(format!("{name} (seed {seed})"))
        .send_properties(false)
        .batcher_config(batching)
        .with_default_blueprint(layout());
    let rec = match sink {
        Sink::Save(path) => builder.save(path).map_err(rr)?,
        Sink::Spawn => builder.spawn().map_err(rr)?,
        Sink::Connect(None) => builder.connect_grpc().map_err(rr)?,
        Sink::Connect(Some(url)) => builder.connect_grpc_opts(url.clone()).map_err(rr)?,
    };
    rec.set_log_time_enabled(false);
    rec.set_log_tick_enabled(false);
    Ok(rec)
}

/// The viewer's default layout: the world in 3-D beside the scenario text, the per-pair
/// errors and σ as time series, the CIR in 2-D.
fn layout() -> rerun::blueprint::Blueprint {
    use rerun::blueprint::{
        Blueprint, Horizontal, Spatial2DView, Spatial3DView, TextDocumentView, TimeSeriesView, Vertical,
    };
    let left = Vertical::new([
        Spatial3DView::new("world: truth, estimates, range graph").with_origin("/world").into(),
        TextDocumentView::new("scenario").with_origin("/scenario").into(),
    ])
    .with_row_shares([3.0, 1.0]);
    let right = Vertical::new([
        TimeSeriesView::new("ranging error (m)").with_origin("/metrics/range_error").into(),
        TimeSeriesView::new("predicted σ (m)").with_origin("/metrics/range_sigma").into(),
        Spatial2DView::new("CIR around the first path").with_origin("/cir").into(),
    ]);
    Blueprint::new(Horizontal::new([left.into(), right.into()])).with_auto_views(false)
}

const TRUTH_RGB: (u8, u8, u8) = (230, 230, 230);
const METHOD_RGB: [(&str, (u8, u8, u8)); 2] = [("raw", (214, 39, 40)), ("catoa", (31, 119, 180))];

fn rgb(c: (u8, u8, u8)) -> Color {
    Color::from_rgb(c.0, c.1, c.2)
}

/// |error| 0 → green, ≥ 0.5 m → red.
fn error_color(e_m: f64) -> Color {
    let t = (e_m.abs() / 0.5).clamp(0.0, 1.0);
    Color::from_rgb((40.0 + 200.0 * t) as u8, (200.0 - 160.0 * t) as u8, 60)
}

/// One pair's range under one method this period.
struct PairRange {
    i: usize,
    j: usize,
    range_m: f64,
    /// The method's predicted σ, m, where it has one.
    sigma_m: Option<f64>,
    true_range_m: f64,
}

impl PairRange {
    fn error_m(&self) -> f64 {
        self.range_m - self.true_range_m
    }
}

/// The extra observer that streams a run to rerun (it reads the simulation, never feeds back).
pub struct RerunLogger<'w> {
    rec: RecordingStream,
    world: &'w World,
    central: CentralRanging<'w>,
    /// Samples of `central` already logged.
    logged: usize,
    period: SimDuration,
    catoa: Option<Catoa>,
    probe: Option<CirProbe>,
    /// 2 when every node starts at one height (localize in the plane), else 3.
    dim: usize,
    /// The first logging error; later calls are skipped and `finish` returns it.
    error: Option<VizError>,
}

impl<'w> RerunLogger<'w> {
    /// Logs the scenario text and the trajectories (static), then follows the run.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        rec: RecordingStream,
        world: &'w World,
        protocol: &Protocol,
        central: CentralRanging<'w>,
        periods: u64,
        scenario_toml: &str,
        catoa: Option<Catoa>,
        probe: Option<CirProbe>,
    ) -> Result<Self, VizError> {
        let period = protocol.period();
        rec.log_static("scenario", &TextDocument::from_markdown(format!("```toml\n{scenario_toml}\n```")))
            .map_err(rr)?;
        // The simulator's z is up.
        rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP()).map_err(rr)?;
        let end = SimTime::ZERO
            .checked_add(period.checked_mul(periods as i64).unwrap_or(SimDuration::ZERO))
            .unwrap_or(SimTime::ZERO);
        for k in 0..world.len() {
            // 200 samples over the run (a static node gives a single point).
            let steps = 200;
            let mut path: Vec<[f32; 3]> = (0..=steps)
                .map(|s| {
                    let t = SimTime::from_ps(end.as_ps() / steps * s);
                    let p = world.reference_in_world(k, t);
                    [p.x as f32, p.y as f32, p.z as f32]
                })
                .collect();
            path.dedup();
            rec.log_static(node_trajectory(k), &LineStrips3D::new([path]).with_colors([rgb(TRUTH_RGB)])).map_err(rr)?;
        }
        let z0 = world.reference_in_world(0, SimTime::ZERO).z;
        let flat = (0..world.len()).all(|k| (world.reference_in_world(k, SimTime::ZERO).z - z0).abs() < 1e-9);
        Ok(RerunLogger {
            rec,
            world,
            central,
            logged: 0,
            period,
            catoa,
            probe,
            dim: if flat { 2 } else { 3 },
            error: None,
        })
    }

    fn try_log(&mut self, f: impl FnOnce(&Self) -> Result<(), VizError>) {
        if self.error.is_none()
            && let Err(e) = f(self)
        {
            self.error = Some(e);
        }
    }

    fn log_cir(&self, c: &CapturedCir, t: SimTime) -> Result<(), VizError> {
        self.rec.set_duration_secs("sim_time", t.as_secs_f64());
        self.rec.set_time_sequence("period", c.period as i64);
        let base = format!("cir/{}-{}", c.tx, c.rx);
        // CIR_WINDOW taps around the true first path; magnitudes scaled so the window's peak
        // is CIR_HEIGHT units high and drawn upwards (2-D views point y down).
        let lo = (c.true_first_path_tap.floor() as usize).saturating_sub(CIR_BEFORE).max(c.first_tap);
        let hi = (lo + CIR_WINDOW).min(c.first_tap + c.magnitude.len());
        let window = &c.magnitude[lo - c.first_tap..hi - c.first_tap];
        let peak = window.iter().copied().fold(c.threshold, f64::max).max(f64::MIN_POSITIVE);
        let y = |m: f64| (-CIR_HEIGHT * m / peak) as f32;
        let strip: Vec<[f32; 2]> = window.iter().enumerate().map(|(k, m)| [(lo + k) as f32, y(*m)]).collect();
        self.rec.log(format!("{base}/magnitude"), &LineStrips2D::new([strip])).map_err(rr)?;
        let (x0, x1) = (lo as f32, hi as f32);
        let th = y(c.threshold);
        self.rec
            .log(
                format!("{base}/threshold"),
                &LineStrips2D::new([[[x0, th], [x1, th]]]).with_colors([Color::from_rgb(127, 127, 127)]),
            )
            .map_err(rr)?;
        // |CIR| at a fractional tap, interpolated as the detector does.
        let at = |tap: f64| {
            let x = tap - c.first_tap as f64;
            let k = x.floor().max(0.0) as usize;
            let (a, b) = (c.magnitude.get(k).copied().unwrap_or(0.0), c.magnitude.get(k + 1).copied().unwrap_or(0.0));
            y(a + (b - a) * (x - k as f64).clamp(0.0, 1.0))
        };
        let mut points = vec![[c.true_first_path_tap as f32, at(c.true_first_path_tap)]];
        let mut labels = vec!["true first path".to_string()];
        let mut colors = vec![Color::from_rgb(44, 160, 44)];
        if let Some(d) = c.detected_first_path_tap {
            points.push([d as f32, at(d)]);
            labels.push("detected first path".into());
            colors.push(Color::from_rgb(214, 39, 40));
        }
        self.rec
            .log(
                format!("{base}/first_path"),
                &Points2D::new(points).with_labels(labels).with_colors(colors).with_radii([0.6]),
            )
            .map_err(rr)
    }

    fn log_period(&self, period: u64, from: usize) -> Result<(), VizError> {
        let t = SimTime::ZERO
            .checked_add(self.period.checked_mul(period as i64).unwrap_or(SimDuration::ZERO))
            .unwrap_or(SimTime::ZERO);
        self.rec.set_duration_secs("sim_time", t.as_secs_f64());
        self.rec.set_time_sequence("period", period as i64);
        let n = self.world.len();
        let truth: Vec<Vec<f64>> = (0..n)
            .map(|k| {
                let p = self.world.reference_in_world(k, t);
                vec![p.x, p.y, p.z]
            })
            .collect();
        let point = |p: &[f64]| [p[0] as f32, p[1] as f32, p[2] as f32];
        for (k, p) in truth.iter().enumerate() {
            let truth_points = Points3D::new([point(p)])
                .with_labels([format!("node {k}")])
                .with_colors([rgb(TRUTH_RGB)])
                .with_radii([0.08]);
            self.rec.log(node_truth(k), &truth_points).map_err(rr)?;
        }
        let samples = &self.central.samples[from..];
        let raw = samples
            .iter()
            .map(|s| PairRange { i: s.i, j: s.j, range_m: s.range_m(), sigma_m: None, true_range_m: s.true_range_m })
            .collect();
        let mut by_method: Vec<(&str, Vec<PairRange>)> = vec![("raw", raw)];
        if let Some(c) = &self.catoa {
            let corrected = samples
                .iter()
                .filter_map(|s| {
                    let r = c.correct(&s.measurement()?).ok()?;
                    Some(PairRange {
                        i: s.i,
                        j: s.j,
                        range_m: r.range_m,
                        sigma_m: r.variance_m2.map(f64::sqrt),
                        true_range_m: s.true_range_m,
                    })
                })
                .collect();
            by_method.push(("catoa", corrected));
        }
        for (method, ranges) in &by_method {
            for r in ranges {
                self.rec.log(range_error(method, r.i, r.j), &Scalars::single(r.error_m())).map_err(rr)?;
                if let Some(s) = r.sigma_m {
                    self.rec.log(range_sigma(method, r.i, r.j), &Scalars::single(s)).map_err(rr)?;
                }
            }
            if let Some(positions) = self.estimate(ranges, &truth) {
                let color = rgb(METHOD_RGB.iter().find(|c| c.0 == *method).map_or(TRUTH_RGB, |c| c.1));
                for (k, p) in positions.iter().enumerate() {
                    let est = Points3D::new([point(p)])
                        .with_labels([format!("{k} {method}")])
                        .with_colors([color])
                        .with_radii([0.05]);
                    self.rec.log(node_estimate(k, method), &est).map_err(rr)?;
                }
            }
        }
        // The range graph between the true positions, coloured by the last (best) method's error.
        let Some((best, ranges)) = by_method.last() else { return Ok(()) };
        let strips: Vec<[[f32; 3]; 2]> = ranges.iter().map(|r| [point(&truth[r.i]), point(&truth[r.j])]).collect();
        let colors: Vec<Color> = ranges.iter().map(|r| error_color(r.error_m())).collect();
        let labels: Vec<String> =
            ranges.iter().map(|r| format!("{}-{} {best} {:+.3} m", r.i, r.j, r.error_m())).collect();
        self.rec
            .log(
                "world/ranges",
                &LineStrips3D::new(strips)
                    .with_colors(colors)
                    .with_radii([0.01])
                    .with_labels(labels)
                    .with_show_labels(false),
            )
            .map_err(rr)
    }

    /// Positions from one method's ranges of a period, aligned to the truth (a rigid motion,
    /// or a reflection if it fits better: ranges cannot tell).
    fn estimate(&self, ranges: &[PairRange], truth: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
        let n = self.world.len();
        let dim = self.dim;
        let obs: Vec<RangeObservation> = ranges
            .iter()
            .filter(|r| r.range_m.is_finite() && r.range_m > 0.0)
            .map(|r| RangeObservation { i: r.i, j: r.j, range_m: r.range_m, variance_m2: r.sigma_m.map(|s| s * s) })
            .collect();
        let l = localize(n, dim, &obs, &[], &calib::localization::LmConfig::default()).ok()?;
        let target: Vec<Vec<f64>> = truth.iter().map(|p| p[..dim].to_vec()).collect();
        let mirror: Vec<Vec<f64>> = l
            .positions_m
            .iter()
            .map(|p| p.iter().enumerate().map(|(d, v)| if d == 0 { -v } else { *v }).collect())
            .collect();
        let fit = |est: &[Vec<f64>]| -> Option<(f64, Vec<Vec<f64>>)> {
            let r = kabsch(est, &target).ok()?;
            let moved: Vec<Vec<f64>> = est.iter().map(|p| r.apply(p)).collect();
            let sse = moved
                .iter()
                .zip(&target)
                .map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>())
                .sum();
            Some((sse, moved))
        };
        let (a, b) = (fit(&l.positions_m)?, fit(&mirror)?);
        let best = if b.0 < a.0 { b.1 } else { a.1 };
        Some(best.into_iter().zip(truth).map(|(p, t)| if dim == 2 { vec![p[0], p[1], t[2]] } else { p }).collect())
    }

    /// Flush the recording; the first logging error, if any.
    pub fn finish(self) -> Result<(), VizError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        self.rec.flush_blocking().map_err(rr)
    }
}

impl Observer<Diag> for RerunLogger<'_> {
    fn on_frame(&mut self, frame: &Frame, tx: &TxTruth, rx: &[RxRecord<Diag>]) {
        self.central.on_frame(frame, tx, rx);
        if let Some(probe) = &self.probe {
            for c in probe.take() {
                self.try_log(|me| me.log_cir(&c, tx.emission));
            }
        }
    }
    fn on_deliver(&mut self, receiver: NodeId, frame: &Frame, ts: u64) {
        self.central.on_deliver(receiver, frame, ts);
    }
    fn on_period_end(&mut self, period: u64) {
        self.central.on_period_end(period);
        let from = self.logged;
        self.logged = self.central.samples.len();
        self.try_log(|me| me.log_period(period, from));
    }
}

/// Log a tracking experiment's tracks (its `tracks.csv`, as `scenarios::experiment::tracking`
/// writes it) on the `period` timeline: each tracked node's truth at `world/nodes/<i>/truth`
/// and each method's estimate at `world/nodes/<i>/track/<method>`, a point whose radius is
/// its position σ (the mean of the two axes'), then flush. Returns the rows logged.
///
/// Returns an error if a line does not parse or the SDK fails.
pub fn log_tracks(rec: &RecordingStream, tracks_csv: &str) -> Result<usize, VizError> {
    rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP()).map_err(rr)?;
    let mut rows = 0;
    let mut truth_logged = std::collections::BTreeSet::new();
    for (k, line) in tracks_csv.lines().enumerate().skip(1) {
        let bad = |what: &str| VizError::Tracks(k + 1, what.to_string());
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 9 {
            return Err(bad("expected 9 fields: method,period,node,x_m,y_m,std_x_m,std_y_m,true_x_m,true_y_m"));
        }
        let num = |i: usize| f[i].parse::<f64>().map_err(|_| bad(&format!("field {} is not a number", i + 1)));
        let period: i64 = f[1].parse().map_err(|_| bad("period is not an integer"))?;
        let node: usize = f[2].parse().map_err(|_| bad("node is not an integer"))?;
        let (x, y, sx, sy, tx, ty) = (num(3)?, num(4)?, num(5)?, num(6)?, num(7)?, num(8)?);
        rec.set_time_sequence("period", period);
        let color = METHOD_RGB.iter().find(|(m, _)| *m == f[0]).map_or((255, 127, 14), |(_, c)| *c);
        let est = Points3D::new([[x as f32, y as f32, 0.0]])
            .with_labels([format!("{} {node}", f[0])])
            .with_colors([rgb(color)])
            .with_radii([(0.5 * (sx + sy)).max(0.01) as f32]);
        rec.log(node_track(node, f[0]), &est).map_err(rr)?;
        if truth_logged.insert((period, node)) {
            let truth = Points3D::new([[tx as f32, ty as f32, 0.0]])
                .with_labels([format!("node {node}")])
                .with_colors([rgb(TRUTH_RGB)])
                .with_radii([0.05]);
            rec.log(node_truth(node), &truth).map_err(rr)?;
        }
        rows += 1;
    }
    rec.flush_blocking().map_err(rr)?;
    Ok(rows)
}
