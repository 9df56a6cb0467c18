//! DS-TWR exchanges as the calibration methods see them: the six stamps, and for each of the
//! three receptions the receiver's features and levels. A model trained on SM-NR serves
//! DS-TWR because both protocols stamp the same receptions: `catoa` corrects each RX stamp on
//! its receiver (μ_b(P) + o, eq. 10) and runs ADS-TWR on the corrected stamps; the range-level
//! methods (shalaby2023, the oracle) see the exchange as a pair ([`TwrMeasurement::pair_view`]).

use super::PairMeasurement;
use super::shalaby2023::lifted;
use crate::SPEED_OF_LIGHT_MPS;
use crate::ranging::{DsTwrTimestamps, SsTwrTimestamps, ads_twr_tof_s};

/// What a receiver reports of one reception: the model's features (all its antennas) and its
/// reference antenna's levels.
#[derive(Clone, Debug, PartialEq)]
pub struct TwrReception {
    /// Model features (P_R, P_F per antenna).
    pub features: Vec<f64>,
    /// First-path level, dBm.
    pub fp_power_dbm: f64,
    /// Received level, dBm.
    pub rx_level_dbm: f64,
}

/// One DS-TWR exchange: initiator A polls, responder B responds, A sends the final.
#[derive(Clone, Debug, PartialEq)]
pub struct TwrMeasurement {
    /// A.
    pub initiator: usize,
    /// B.
    pub responder: usize,
    /// The six stamps (40-bit ticks).
    pub stamps: DsTwrTimestamps,
    /// B's reception of the poll.
    pub poll: TwrReception,
    /// A's reception of the response.
    pub response: TwrReception,
    /// B's reception of the final.
    pub final_: TwrReception,
    /// Reference distance; NaN where unknown.
    pub true_range_m: f64,
}

impl TwrMeasurement {
    /// c × the uncalibrated ADS-TWR ToF, m; `None` if a stamp is missing or the intervals are
    /// degenerate.
    pub fn raw_range_m(&self) -> Option<f64> {
        ads_twr_tof_s(&self.stamps).map(|t| t * SPEED_OF_LIGHT_MPS)
    }

    /// The exchange as a pair measurement (i < j) for the methods that correct ranges, not
    /// stamps: the raw ADS-TWR range; the initiator's side is its reception of the response,
    /// the responder's its two receptions (the poll's features; first-path power whose lifted
    /// value f(P) = 10^((P + 82)/10) is the mean of the poll's and the final's, as
    /// shalaby2023's x averages lifted powers; RX level the mean in mW).
    ///
    /// Returns `None` if the raw range cannot be formed.
    pub fn pair_view(&self) -> Option<PairMeasurement> {
        let raw_range_m = self.raw_range_m()?;
        let mean_lifted = 0.5 * (lifted(self.poll.fp_power_dbm) + lifted(self.final_.fp_power_dbm));
        let mw = |dbm: f64| 10f64.powf(dbm / 10.0);
        let responder_side = (
            self.poll.features.clone(),
            10.0 * mean_lifted.log10() - 82.0,
            10.0 * (0.5 * (mw(self.poll.rx_level_dbm) + mw(self.final_.rx_level_dbm))).log10(),
        );
        let initiator_side = (self.response.features.clone(), self.response.fp_power_dbm, self.response.rx_level_dbm);
        let (i, j, a, c) = match self.initiator < self.responder {
            true => (self.initiator, self.responder, initiator_side, responder_side),
            false => (self.responder, self.initiator, responder_side, initiator_side),
        };
        Some(PairMeasurement {
            i,
            j,
            raw_range_m,
            features_a: a.0,
            features_c: c.0,
            fp_power_a_dbm: a.1,
            fp_power_c_dbm: c.1,
            rx_level_a_dbm: a.2,
            rx_level_c_dbm: c.2,
            true_range_m: self.true_range_m,
        })
    }
}

/// One SS-TWR exchange: initiator A polls, responder B responds; A's carrier integrator
/// gives B's clock offset.
#[derive(Clone, Debug, PartialEq)]
pub struct SsTwrMeasurement {
    /// A.
    pub initiator: usize,
    /// B.
    pub responder: usize,
    /// The four stamps (40-bit ticks).
    pub stamps: SsTwrTimestamps,
    /// B's clock rate over A's, less one (0 when not measured).
    pub clock_offset_ratio: f64,
    /// B's reception of the poll.
    pub poll: TwrReception,
    /// A's reception of the response.
    pub response: TwrReception,
    /// Reference distance; NaN where unknown.
    pub true_range_m: f64,
}

/// A two-way exchange as the calibration methods take it.
#[derive(Clone, Debug, PartialEq)]
pub enum TwrExchange {
    /// SS-TWR.
    Single(SsTwrMeasurement),
    /// DS-TWR.
    Double(TwrMeasurement),
}

impl TwrExchange {
    /// The exchange as a pair measurement (i < j) for the methods that correct ranges, not
    /// stamps ([`TwrMeasurement::pair_view`]; SS-TWR: the initiator's side its reception of
    /// the response, the responder's its reception of the poll).
    ///
    /// Returns `None` if the raw range cannot be formed.
    pub fn pair_view(&self) -> Option<PairMeasurement> {
        let m = match self {
            TwrExchange::Double(m) => return m.pair_view(),
            TwrExchange::Single(m) => m,
        };
        let raw_range_m = crate::ranging::ss_twr_tof_s(&m.stamps, m.clock_offset_ratio)? * SPEED_OF_LIGHT_MPS;
        let (a, c) = match m.initiator < m.responder {
            true => (&m.response, &m.poll),
            false => (&m.poll, &m.response),
        };
        Some(PairMeasurement {
            i: m.initiator.min(m.responder),
            j: m.initiator.max(m.responder),
            raw_range_m,
            features_a: a.features.clone(),
            features_c: c.features.clone(),
            fp_power_a_dbm: a.fp_power_dbm,
            fp_power_c_dbm: c.fp_power_dbm,
            rx_level_a_dbm: a.rx_level_dbm,
            rx_level_c_dbm: c.rx_level_dbm,
            true_range_m: m.true_range_m,
        })
    }

    /// The reference range; NaN where unknown.
    pub fn true_range_m(&self) -> f64 {
        match self {
            TwrExchange::Single(m) => m.true_range_m,
            TwrExchange::Double(m) => m.true_range_m,
        }
    }

    /// Its protocol.
    pub fn protocol(&self) -> crate::ranging::Protocol {
        match self {
            TwrExchange::Single(_) => crate::ranging::Protocol::SsTwr,
            TwrExchange::Double(_) => crate::ranging::Protocol::DsTwr,
        }
    }

    /// The exchange as a warm-start sample (docs/physics.md §2a): ToA "a" the initiator's
    /// reception of the response, "c" the responder's of the poll and, in DS-TWR, the
    /// responder's of the final as the second c; each weighted by ∂T̂/∂ε, and ε = T̂ − d/c.
    ///
    /// Returns `None` if the stamps give no ToF or the reference range is unknown (NaN).
    #[cfg(feature = "train")]
    pub fn training_sample(&self) -> Option<crate::model::PairSample> {
        use crate::model::{PairForm, PairSample};
        let c = SPEED_OF_LIGHT_MPS;
        let (i, j, tof_s, true_range_m, form, features_a, features_c) = match self {
            TwrExchange::Single(m) => {
                let t = crate::ranging::ss_twr_corrected_tof_s(&m.stamps, m.clock_offset_ratio, 0.0, 0.0)?;
                let [weight_c, weight_a] = t.weights;
                let form = PairForm::TwoWay { weight_a, weight_c, second_c: None };
                (m.initiator, m.responder, t.tof_s, m.true_range_m, form, &m.response, &m.poll)
            }
            TwrExchange::Double(m) => {
                let t = crate::ranging::ads_twr_corrected_tof_s(&m.stamps, &Default::default())?;
                let [weight_c, weight_a, w_final] = t.weights;
                let form =
                    PairForm::TwoWay { weight_a, weight_c, second_c: Some((m.final_.features.clone(), w_final)) };
                (m.initiator, m.responder, t.tof_s, m.true_range_m, form, &m.response, &m.poll)
            }
        };
        if !true_range_m.is_finite() {
            return None;
        }
        Some(PairSample {
            i,
            j,
            features_a: features_a.features.clone(),
            features_c: features_c.features.clone(),
            tof_error_s: tof_s - true_range_m / c,
            form,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reception(fp_power_dbm: f64, rx_level_dbm: f64, f: f64) -> TwrReception {
        TwrReception { features: vec![f, f + 1.0], fp_power_dbm, rx_level_dbm }
    }

    /// The pair view orders the nodes, keeps the raw range, and averages the responder's two
    /// receptions as lifted powers (hand-worked: f = 1 and 3 average to 2, i.e. −82 + 10 lg 2).
    #[test]
    fn pair_view_orders_nodes_and_averages_the_responders_levels() {
        let stamps = DsTwrTimestamps {
            poll_tx: Some(0),
            poll_rx: Some(1000),
            response_tx: Some(33_000),
            response_rx: Some(32_200),
            final_tx: Some(96_200),
            final_rx: Some(97_000),
        };
        let m = TwrMeasurement {
            initiator: 5,
            responder: 2,
            stamps,
            poll: reception(-82.0, -80.0, 1.0),
            response: reception(-90.0, -85.0, 7.0),
            final_: reception(-82.0 + 10.0 * 3f64.log10(), -70.0, 2.0),
            true_range_m: 4.0,
        };
        let p = m.pair_view().unwrap();
        assert_eq!((p.i, p.j), (2, 5));
        assert_eq!(p.raw_range_m, m.raw_range_m().unwrap());
        assert!((p.fp_power_a_dbm - (-82.0 + 10.0 * 2f64.log10())).abs() < 1e-12, "{}", p.fp_power_a_dbm);
        assert_eq!((p.fp_power_c_dbm, p.rx_level_c_dbm), (-90.0, -85.0));
        // −80 and −70 dBm: 1e-8 and 1e-7 mW average to 5.5e-8 mW.
        assert!((p.rx_level_a_dbm - 10.0 * 5.5e-8f64.log10()).abs() < 1e-12);
        assert_eq!((p.features_a.clone(), p.features_c.clone()), (vec![1.0, 2.0], vec![7.0, 8.0]));
    }
}
