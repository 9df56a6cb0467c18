//! Observers of a simulation run: ranging estimators fed by what the run reports, and the
//! trace writer.

pub mod antennas;
pub mod calibrated;
pub mod central;
pub mod distributed;
pub mod trace_csv;

use sim_core::{SimTime, World};

/// What every radio model reports per reception in this crate: DW1000 diagnostics, or
/// nothing for the ideal radio.
pub type Diag = Option<radio_model::RxDiagnostics>;

/// The registers calib's features need, from one antenna's reception (`None` if it lost
/// the frame or the radio reports no diagnostics).
pub fn antenna_registers(d: &Diag) -> Option<calib::features::AntennaRegisters> {
    let g = d.as_ref()?.registers?;
    Some(calib::features::AntennaRegisters {
        cir_pwr: g.cir_pwr as f64,
        rxpacc: g.rxpacc as f64,
        fp_ampl2: g.fp_ampl2 as f64,
        std_noise: g.std_noise as f64,
        fp_ampl1: g.fp_ampl1 as f64,
        fp_ampl3: g.fp_ampl3 as f64,
        max_noise: g.max_noise as f64,
    })
}

/// What the two ToAs of a pair estimate report (DW1000 radio only): model features
/// (P_R, P_F per antenna of the receiving node), first-path power and RX level (reference
/// antenna), and the truth of each reception.
#[derive(Clone, Debug, PartialEq)]
pub struct PairDiagnostics {
    /// Features of ToA "a".
    pub features_a: Vec<f64>,
    /// Features of ToA "c".
    pub features_c: Vec<f64>,
    /// First-path level of ToA "a", dBm.
    pub fp_power_a_dbm: f64,
    /// First-path level of ToA "c", dBm.
    pub fp_power_c_dbm: f64,
    /// Received level of ToA "a", dBm.
    pub rx_level_a_dbm: f64,
    /// Received level of ToA "c", dBm.
    pub rx_level_c_dbm: f64,
    /// The truth of ToA "a".
    pub truth_a: radio_model::RxTruth,
    /// The truth of ToA "c".
    pub truth_c: radio_model::RxTruth,
}

/// What a two-way exchange reports (DW1000 radio, every reception heard on every antenna):
/// its stamps, and the receiver's view and the truth of the poll, the response and (DS-TWR)
/// the final.
#[derive(Clone, Debug, PartialEq)]
pub struct TwrDiagnostics {
    /// The initiator A.
    pub initiator: usize,
    /// The responder B.
    pub responder: usize,
    /// The six stamps.
    pub stamps: calib::ranging::DsTwrTimestamps,
    /// B's reception of the poll.
    pub poll: calib::baselines::twr::TwrReception,
    /// A's reception of the response.
    pub response: calib::baselines::twr::TwrReception,
    /// B's reception of the final; `None` in SS-TWR.
    pub final_: Option<calib::baselines::twr::TwrReception>,
    /// The truth of the poll's, the response's and (DS-TWR) the final's reception.
    pub truths: [Option<radio_model::RxTruth>; 3],
    /// SS-TWR: B's clock rate over A's less one, as A's carrier integrator measured it.
    pub clock_offset_ratio: Option<f64>,
}

/// One range estimate beside its truth.
#[derive(Clone, Debug, PartialEq)]
pub struct RangeSample {
    /// The period.
    pub period: u64,
    /// The lower node.
    pub i: usize,
    /// The higher node.
    pub j: usize,
    /// The ToF estimate, s.
    pub tof_s: f64,
    /// Distance between the two reference antennas at `truth_time`.
    pub true_range_m: f64,
    /// SM-NR: midpoint of the two nodes' emissions; DS-TWR: the response's emission.
    pub truth_time: SimTime,
    /// ToA "a" is node i's reception of j's frame, "c" node j's of i's (SM-NR, DW1000 radio,
    /// every antenna detected); `None` otherwise.
    pub diagnostics: Option<PairDiagnostics>,
    /// Two-way ranging with the DW1000 radio, every reception heard on every antenna; `None`
    /// otherwise.
    pub exchange: Option<Box<TwrDiagnostics>>,
}

impl RangeSample {
    /// The calib view of this sample (for fitting and applying calibration methods).
    pub fn measurement(&self) -> Option<calib::baselines::PairMeasurement> {
        let d = self.diagnostics.as_ref()?;
        Some(calib::baselines::PairMeasurement {
            i: self.i,
            j: self.j,
            raw_range_m: self.range_m(),
            features_a: d.features_a.clone(),
            features_c: d.features_c.clone(),
            fp_power_a_dbm: d.fp_power_a_dbm,
            fp_power_c_dbm: d.fp_power_c_dbm,
            rx_level_a_dbm: d.rx_level_a_dbm,
            rx_level_c_dbm: d.rx_level_c_dbm,
            true_range_m: self.true_range_m,
        })
    }

    /// The calib view of a DS-TWR sample's exchange.
    pub fn twr_measurement(&self) -> Option<calib::baselines::twr::TwrMeasurement> {
        match self.twr_exchange()? {
            calib::baselines::twr::TwrExchange::Double(m) => Some(m),
            calib::baselines::twr::TwrExchange::Single(_) => None,
        }
    }

    /// The calib view of a two-way sample's exchange, as its trace's rows give it (the clock
    /// offset through ppm, the trace's unit).
    pub fn twr_exchange(&self) -> Option<calib::baselines::twr::TwrExchange> {
        use calib::baselines::twr::{SsTwrMeasurement, TwrExchange, TwrMeasurement};
        let x = self.exchange.as_ref()?;
        let (initiator, responder, true_range_m) = (x.initiator, x.responder, self.true_range_m);
        Some(match (&x.final_, x.clock_offset_ratio) {
            (Some(final_), _) => TwrExchange::Double(TwrMeasurement {
                initiator,
                responder,
                stamps: x.stamps,
                poll: x.poll.clone(),
                response: x.response.clone(),
                final_: final_.clone(),
                true_range_m,
            }),
            (None, ratio) => TwrExchange::Single(SsTwrMeasurement {
                initiator,
                responder,
                stamps: calib::ranging::SsTwrTimestamps {
                    poll_tx: x.stamps.poll_tx,
                    poll_rx: x.stamps.poll_rx,
                    response_tx: x.stamps.response_tx,
                    response_rx: x.stamps.response_rx,
                },
                clock_offset_ratio: ratio.map_or(0.0, |r| r * 1e6 * 1e-6),
                poll: x.poll.clone(),
                response: x.response.clone(),
                true_range_m,
            }),
        })
    }

    /// c × the ToF estimate, m.
    pub fn range_m(&self) -> f64 {
        self.tof_s * radio_model::SPEED_OF_LIGHT_MPS
    }
    /// Estimated − true range, m.
    pub fn error_m(&self) -> f64 {
        self.range_m() - self.true_range_m
    }
}

/// True distance between two nodes' reference antennas at `t`.
pub fn true_range_m(world: &World, i: usize, j: usize, t: SimTime) -> f64 {
    (world.reference_in_world(i, t) - world.reference_in_world(j, t)).norm()
}

/// The midpoint of two times, to the picosecond (rounded down).
pub fn midpoint(a: SimTime, b: SimTime) -> SimTime {
    SimTime::from_ps(a.as_ps() + (b.as_ps() - a.as_ps()).div_euclid(2))
}
