//! Runs written as logs in the outdoor static dataset's layout (`output.dataset =
//! "outdoor_static"`): one `LOS/height_<cm>cm/<m>m.csv` per cell of a `cells` placement, with
//! the dataset's header and 21 columns, valued as the device logs them. The tag (node 0)
//! initiates SS-TWR and logs; its row carries its reception of the anchor's response: the
//! registers, the levels from them, the four stamps as signed low 32 bits, and `Distance`
//! computed as Decawave's `ss_twr_init` does (`calib::ranging::ss_twr::decawave_distance_m`,
//! with the carrier integrator's reading of the clock offset). Lost exchanges log nothing and
//! are counted in summary.json.

use crate::scenario::build;
use crate::scenario::schema::{PlacementSpec, Scenario};
use crate::simulate::run::RunError;
use crate::simulate::summary::Summary;
use calib::ranging::ss_twr::{
    SsTwrTimestamps, clock_offset_ratio_from_integrator, decawave_distance_m, integrator_from_clock_offset_ratio,
    round_trip_ticks_u32,
};
use radio_model::{AnyRadio, Dw1000Radio, RxDiagnostics};
use rand::RngExt;
use sim_core::{Frame, FrameKind, Observer, RngStreams, RxRecord, TxTruth, key};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The dataset's header, as published.
pub const OUTDOOR_HEADER: &str = "timestamp,Transmission #,Reception #,maxNoise,Distance,Channel,FirstPathAmp1,\
FirstPathAmp2,FirstPathAmp3,Max Growth CIR,Rx Preamble Count,Standard Noise,RSSI(dBm),RSSI_fp(dBm),rtd_init,\
rtd_resp,resp_rx_ts,poll_tx_ts,resp_tx_ts,poll_rx_ts,anchor_id";

/// Seconds added to each cell's simulated time in the `timestamp` column (a Unix-like epoch;
/// the real logs are from 2024).
const EPOCH_S: f64 = 1_700_000_000.0;

/// The relative path of a cell's file: `LOS/height_<cm>cm/<m>m.csv`.
pub fn cell_path(anchor_height_m: f64, distance_m: f64) -> PathBuf {
    let d = if distance_m.fract() == 0.0 { format!("{distance_m:.0}") } else { format!("{distance_m}") };
    Path::new("LOS").join(format!("height_{:.1}cm", anchor_height_m * 100.0)).join(format!("{d}m.csv"))
}

/// One exchange as it is gathered from the frames.
#[derive(Default)]
struct Exchange {
    stamps: SsTwrTimestamps,
    response: Option<RxDiagnostics>,
    response_emission_s: f64,
}

/// Gathers each period's exchange and writes its row.
struct OutdoorLogger {
    centre_hz: f64,
    channel: u8,
    true_range_m: f64,
    current: Exchange,
    csv: String,
    transmissions: u64,
    receptions: u64,
    /// Receptions (poll at the anchor, response at the tag) the radio lost.
    lost: u64,
    errors_m: Vec<f64>,
}

fn reference_rx(
    receptions: &[RxRecord<crate::simulate::observe::Diag>],
    node: usize,
) -> Option<&RxRecord<crate::simulate::observe::Diag>> {
    receptions.iter().find(|r| r.receiver == node && r.antenna == 0)
}

impl Observer<crate::simulate::observe::Diag> for OutdoorLogger {
    fn on_frame(&mut self, frame: &Frame, tx: &TxTruth, receptions: &[RxRecord<crate::simulate::observe::Diag>]) {
        self.lost += receptions.iter().filter(|r| r.rx_timestamp.is_none()).count() as u64;
        match frame.kind {
            FrameKind::Poll { .. } => {
                self.current.stamps.poll_tx = Some(frame.tx_timestamp);
                self.current.stamps.poll_rx = reference_rx(receptions, 1).and_then(|r| r.rx_timestamp);
            }
            FrameKind::Response { .. } => {
                self.current.stamps.response_tx = Some(frame.tx_timestamp);
                let rx = reference_rx(receptions, 0);
                self.current.stamps.response_rx = rx.and_then(|r| r.rx_timestamp);
                self.current.response = rx.and_then(|r| r.diagnostics);
                self.current.response_emission_s = tx.emission.as_secs_f64();
            }
            _ => {}
        }
    }

    fn on_period_end(&mut self, _period: u64) {
        let ex = std::mem::take(&mut self.current);
        if ex.stamps.poll_tx.is_some() {
            self.transmissions += 1;
        }
        let (Some((rtd_init, rtd_resp)), Some(diag)) = (round_trip_ticks_u32(&ex.stamps), ex.response) else {
            return;
        };
        let Some(regs) = diag.registers else { return };
        let s = ex.stamps;
        self.receptions += 1;
        let integrator = integrator_from_clock_offset_ratio(diag.clock_offset_ratio, self.centre_hz);
        let ratio = clock_offset_ratio_from_integrator(integrator, self.centre_hz) as f32;
        let distance = decawave_distance_m(rtd_init, rtd_resp, ratio) as f32;
        self.errors_m.push(distance as f64 - self.true_range_m);
        let stamp = |t: Option<u64>| t.map_or(0, |t| t as u32 as i32);
        let _ = writeln!(
            self.csv,
            "{:.7},{},{},{},{},{:.1},{:.1},{:.1},{:.1},{:.1},{:.1},{:.1},{:.2},{:.2},{:.1},{:.1},{:.1},{:.1},{:.1},{:.1},1.0",
            EPOCH_S + ex.response_emission_s,
            self.transmissions,
            self.receptions,
            regs.max_noise,
            distance,
            self.channel as f64,
            regs.fp_ampl1 as f64,
            regs.fp_ampl2 as f64,
            regs.fp_ampl3 as f64,
            regs.cir_pwr as f64,
            regs.rxpacc as f64,
            regs.std_noise as f64,
            diag.rx_level_dbm,
            diag.fp_level_dbm,
            rtd_init as f64,
            rtd_resp as f64,
            stamp(s.response_rx) as f64,
            stamp(s.poll_tx) as f64,
            stamp(s.response_tx) as f64,
            stamp(s.poll_rx) as f64,
        );
    }
}

/// The streams of cell `cell`: its own channel and reception draws (the hardware, drawn from
/// the scenario's seed, is the same two devices in every cell, as in the real campaign).
fn cell_streams(seed: u64, cell: usize) -> RngStreams {
    RngStreams::new(RngStreams::new(seed).stream(&key!("cell", cell)).random::<u64>())
}

/// What a cell's simulation gave.
pub struct CellLog {
    /// Anchor height, m.
    pub anchor_height_m: f64,
    /// Horizontal distance, m.
    pub distance_m: f64,
    /// The file's text, header included.
    pub csv: String,
    /// Polls sent.
    pub exchanges: u64,
    /// Rows logged (exchanges whose response the tag decoded).
    pub rows: u64,
    /// Distance − true range of every row, m.
    pub errors_m: Vec<f64>,
    /// 40-bit counter wraps of both devices during the cell.
    pub counter_wraps: u64,
    /// Frames emitted.
    pub frames: u64,
    /// Receptions simulated.
    pub receptions: u64,
    /// Receptions lost.
    pub lost_receptions: u64,
}

/// Simulate every cell of a validated outdoor-layout scenario. Cells run on rayon; each draws
/// from its own streams, so the result does not depend on the thread count.
///
/// Returns an error if a cell cannot be built or its simulation fails.
pub fn simulate_cells(s: &Scenario) -> Result<Vec<CellLog>, RunError> {
    use rayon::prelude::*;
    let PlacementSpec::Cells { tag_m, anchor_heights_m, distances_m, mount_yaw_std_deg } = &s.nodes.placement else {
        return Ok(Vec::new());
    };
    let cells = build::cells(anchor_heights_m, distances_m);
    let base = RngStreams::new(s.seed);
    let protocol = build::protocol_of(&s.protocol)?;
    let duration_s = s.periods as f64 / s.protocol.rate_hz;
    let cfg = build::dw1000_config(s);
    let centre_hz = cfg.uwb_channel.centre_hz();
    let channel = cfg.uwb_channel.number();
    // The same two devices in every cell: their hardware depends on the seed, not the place.
    let hardware = match build::radio(s, &base, duration_s)? {
        AnyRadio::Dw1000(r) => r.hardware().to_vec(),
        AnyRadio::Ideal(r) => r.hardware().to_vec(),
    };
    // Each height is one mounting of the anchor: facing the tag (yaw 180°), off by a draw.
    let mount_yaw_deg: Vec<f64> = (0..anchor_heights_m.len())
        .map(|k| {
            let z: f64 = if *mount_yaw_std_deg > 0.0 {
                rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut base.stream(&key!("mount", k)))
            } else {
                0.0
            };
            180.0 + z * mount_yaw_std_deg
        })
        .collect();
    cells
        .par_iter()
        .enumerate()
        .map(|(t, &(h, d))| {
            let mut one = s.clone();
            let anchor = [tag_m[0] + d, tag_m[1], h];
            one.nodes.placement = PlacementSpec::Explicit { positions_m: vec![*tag_m, anchor] };
            one.nodes.headings_deg = Some(vec![0.0, mount_yaw_deg[t / distances_m.len()]]);
            let world = build::world(&one, &base)?;
            let mut radio = Dw1000Radio::new(cfg.clone(), hardware.clone(), cell_streams(s.seed, t));
            let dz = h - tag_m[2];
            let mut logger = OutdoorLogger {
                centre_hz,
                channel,
                true_range_m: (d * d + dz * dz).sqrt(),
                current: Exchange::default(),
                csv: format!("{OUTDOOR_HEADER}\n"),
                transmissions: 0,
                receptions: 0,
                lost: 0,
                errors_m: Vec::new(),
            };
            let stats = sim_core::run(&world, &mut radio, &protocol, s.periods, &mut logger)?;
            let counter_wraps = radio
                .hardware()
                .iter()
                .map(|hw| {
                    let at = |t| hw.clock.timestamp(radio_model::FineTime::exact(t)) / radio_model::COUNTER_MODULUS;
                    at(stats.end_time) - at(sim_core::SimTime::ZERO)
                })
                .sum();
            Ok(CellLog {
                counter_wraps,
                frames: stats.frames,
                receptions: stats.receptions,
                lost_receptions: logger.lost,
                anchor_height_m: h,
                distance_m: d,
                csv: logger.csv,
                exchanges: logger.transmissions,
                rows: logger.receptions,
                errors_m: logger.errors_m,
            })
        })
        .collect()
}

/// summary.json of an outdoor-layout run: the counts and the raw `Distance` error pooled
/// over the cells.
pub fn summary(s: &Scenario, cells: &[CellLog]) -> Summary {
    let errors: Vec<f64> = cells.iter().flat_map(|c| c.errors_m.iter().copied()).collect();
    let st = calib::metrics::error_stats(&errors);
    let exchanges: u64 = cells.iter().map(|c| c.exchanges).sum();
    let rows: u64 = cells.iter().map(|c| c.rows).sum();
    let method = |v: f64| BTreeMap::from([("raw".to_string(), v)]);
    Summary {
        scenario: s.name.clone(),
        seed: s.seed,
        nodes: s.nodes.count,
        periods: s.periods,
        protocol: s.protocol.kind.name(),
        radio: "dw1000",
        rng: sim_core::rng::STREAM_DERIVATION,
        frames: cells.iter().map(|c| c.frames).sum(),
        receptions: cells.iter().map(|c| c.receptions).sum(),
        lost_receptions: cells.iter().map(|c| c.lost_receptions).sum(),
        range_estimates: rows,
        missing_estimates: exchanges - rows,
        counter_wraps: cells.iter().map(|c| c.counter_wraps).sum(),
        ranging_rmse_m: method(st.rmse),
        ranging_mean_error_m: method(st.mean),
        ranging_max_abs_error_m: method(st.max_abs),
        trace: None,
        localization_rmse_m: BTreeMap::new(),
        bytes_per_node_per_period: None,
        curve: None,
        experiment: None,
    }
}
