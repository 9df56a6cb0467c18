//! CATOA: one shared ToA-error model ζ and one offset per node. The range correction of a
//! pair is c·ΔT = c·(μ_b(P_a) + μ_b(P_c) + o_i + o_j)/2 with variance
//! c²(σ²_a + σ²_c + s²_i + s²_j)/4, s the offsets' standard errors where they were estimated
//! by a cold start (warm-start offsets are trained with ζ and taken as known).
//! A DS-TWR exchange has each of its three RX stamps corrected on its receiver instead
//! ([`calibrated_twr_range`]): the same ζ and o, whichever protocol trained them.

use super::twr::{SsTwrMeasurement, TwrExchange, TwrMeasurement};
use super::{Calibration, Corrected, Method, PairMeasurement, Skip};
use crate::SPEED_OF_LIGHT_MPS;
use crate::model::TrainedModel;
use crate::ranging::{RxCorrections, ads_twr_corrected_tof_s, ss_twr_corrected_tof_s};

/// CATOA: the shared ToA-error model ζ and one offset per node.
pub struct Catoa {
    /// The trained ζ.
    pub model: TrainedModel,
    /// o per node, s (from warm-start training or a cold start).
    pub offsets_s: Vec<f64>,
    /// Standard error of each o, s (a cold start's); `None`: the offsets are taken as known.
    pub offsets_std_s: Option<Vec<f64>>,
}

/// The offsets' variance of node `n`, s² (0 without standard errors).
///
/// Returns an error (a [`Skip`]) if there are standard errors but not for `n`.
fn offset_var_s2(std_s: Option<&[f64]>, n: usize) -> Result<f64, Skip> {
    std_s.map_or(Ok(0.0), |s| s.get(n).map(|v| v * v).ok_or(Skip::UnknownNode(n)))
}

/// Node `n`'s offset, s, and its variance, s² (0 without standard errors).
///
/// Returns an error (a [`Skip`]) if `n` has no offset, or no standard error when they are given.
fn offset(offsets_s: &[f64], offsets_std_s: Option<&[f64]>, n: usize) -> Result<(f64, f64), Skip> {
    let o = *offsets_s.get(n).ok_or(Skip::UnknownNode(n))?;
    Ok((o, offset_var_s2(offsets_std_s, n)?))
}

/// The range of `m` calibrated by ζ of `model` and the nodes' `offsets_s` (the correction
/// above), with ζ's variance and, given `offsets_std_s`, the offsets'.
///
/// Returns an error (a [`Skip`]) if a node has no offset (or no standard error, when they are
/// given) or ζ cannot be evaluated on the features.
pub fn calibrated_range(
    model: &TrainedModel,
    offsets_s: &[f64],
    offsets_std_s: Option<&[f64]>,
    m: &PairMeasurement,
) -> Result<Corrected, Skip> {
    let oi = offsets_s.get(m.i).ok_or(Skip::UnknownNode(m.i))?;
    let oj = offsets_s.get(m.j).ok_or(Skip::UnknownNode(m.j))?;
    let offsets_var_s2 = offset_var_s2(offsets_std_s, m.i)? + offset_var_s2(offsets_std_s, m.j)?;
    let z = model.predict(&[m.features_a.clone(), m.features_c.clone()])?;
    let c = SPEED_OF_LIGHT_MPS;
    let delta = 0.5 * (z[0].mean_s + z[1].mean_s + oi + oj);
    let variance_m2 = c * c * 0.25 * (z[0].var_s2 + z[1].var_s2 + offsets_var_s2);
    Ok(Corrected { range_m: m.raw_range_m - c * delta, variance_m2: Some(variance_m2) })
}

/// The range of DS-TWR exchange `m` from its RX stamps each corrected on its receiver by
/// μ_b(P) + o (eq. 10) and ADS-TWR on the corrected stamps, with the variance
/// c² Σ w² σ²_ζ over the three stamps' weights ([`ads_twr_corrected_tof_s`]) and, given
/// `offsets_std_s`, the offsets': B's o corrects the poll and the final alike, so its error
/// enters with (w_poll + w_final)², A's with w²_response.
///
/// Returns an error (a [`Skip`]) if a node has no offset (or no standard error, when they are
/// given), ζ cannot be evaluated on the features, or the corrected stamps give no ToF.
pub fn calibrated_twr_range(
    model: &TrainedModel,
    offsets_s: &[f64],
    offsets_std_s: Option<&[f64]>,
    m: &TwrMeasurement,
) -> Result<Corrected, Skip> {
    let ((oa, var_a), (ob, var_b)) =
        (offset(offsets_s, offsets_std_s, m.initiator)?, offset(offsets_s, offsets_std_s, m.responder)?);
    let z = model.predict(&[m.poll.features.clone(), m.response.features.clone(), m.final_.features.clone()])?;
    let corrections =
        RxCorrections { poll_rx_s: z[0].mean_s + ob, response_rx_s: z[1].mean_s + oa, final_rx_s: z[2].mean_s + ob };
    let t = ads_twr_corrected_tof_s(&m.stamps, &corrections).ok_or(Skip::Exchange)?;
    let c = SPEED_OF_LIGHT_MPS;
    let w = t.weights;
    let offsets_var_s2 = (w[0] + w[2]).powi(2) * var_b + w[1] * w[1] * var_a;
    let variance_s2: f64 = w.iter().zip(&z).map(|(w, p)| w * w * p.var_s2).sum::<f64>() + offsets_var_s2;
    Ok(Corrected { range_m: c * t.tof_s, variance_m2: Some(c * c * variance_s2) })
}

/// The range of SS-TWR exchange `m` from its two RX stamps each corrected on its receiver by
/// μ_b(P) + o (eq. 10), with the variance c² Σ w² (σ²_ζ + s²_o) over the stamps' weights
/// ½(1 − r) and ½ ([`ss_twr_corrected_tof_s`]).
///
/// Returns an error (a [`Skip`]) if a node has no offset (or no standard error, when they are
/// given), ζ cannot be evaluated on the features, or the corrected stamps give no ToF.
pub fn calibrated_ss_twr_range(
    model: &TrainedModel,
    offsets_s: &[f64],
    offsets_std_s: Option<&[f64]>,
    m: &SsTwrMeasurement,
) -> Result<Corrected, Skip> {
    let ((oa, var_a), (ob, var_b)) =
        (offset(offsets_s, offsets_std_s, m.initiator)?, offset(offsets_s, offsets_std_s, m.responder)?);
    let z = model.predict(&[m.poll.features.clone(), m.response.features.clone()])?;
    let t = ss_twr_corrected_tof_s(&m.stamps, m.clock_offset_ratio, z[0].mean_s + ob, z[1].mean_s + oa)
        .ok_or(Skip::Exchange)?;
    let [w_poll, w_response] = t.weights;
    let variance_s2 = w_poll * w_poll * (z[0].var_s2 + var_b) + w_response * w_response * (z[1].var_s2 + var_a);
    let c = SPEED_OF_LIGHT_MPS;
    Ok(Corrected { range_m: c * t.tof_s, variance_m2: Some(c * c * variance_s2) })
}

impl Calibration for Catoa {
    fn method(&self) -> Method {
        Method::Catoa
    }
    fn correct(&self, m: &PairMeasurement) -> Result<Corrected, Skip> {
        calibrated_range(&self.model, &self.offsets_s, self.offsets_std_s.as_deref(), m)
    }
    fn correct_exchange(&self, m: &TwrExchange) -> Result<Corrected, Skip> {
        let (o, s) = (&self.offsets_s, self.offsets_std_s.as_deref());
        match m {
            TwrExchange::Single(m) => calibrated_ss_twr_range(&self.model, o, s, m),
            TwrExchange::Double(m) => calibrated_twr_range(&self.model, o, s, m),
        }
    }
    fn parameters(&self) -> usize {
        // One o per node; ζ is shared, its size independent of the node count.
        self.offsets_s.len() + zeta_parameters(&self.model)
    }
}

/// ζ's parameters: per GP, Z, m, the lower triangle of S and the kernel's hyperparameters;
/// g also has its prior mean.
pub fn zeta_parameters(model: &TrainedModel) -> usize {
    let kernel = |g: &crate::gp::svgp::Svgp| match model.kernel {
        crate::model::KernelKind::Ard => g.dim() + 1,
        crate::model::KernelKind::IsotropicUnit => 1,
    };
    let gp =
        |g: &crate::gp::svgp::Svgp| g.inducing() * (g.dim() + 1) + g.inducing() * (g.inducing() + 1) / 2 + kernel(g);
    gp(&model.gp.b) + gp(&model.gp.g) + 1
}

#[cfg(all(test, feature = "train"))]
mod tests {
    use super::*;
    use crate::baselines::twr::TwrReception;

    /// CATOA's parameter count is the length of the vector its optimiser updates: every GP
    /// parameter and one o per node, for any node count.
    #[test]
    fn parameters_are_the_optimisers_vector() {
        let model = crate::calibrator::tests::small_model();
        for nodes in [1usize, 3, 17] {
            let offsets_s = vec![0.0; nodes];
            let layout = crate::model::params::Layout { kernel: model.kernel, learn_o: true };
            let fitted = crate::model::params::pack(&model.gp, &offsets_s, layout).len();
            let catoa = Catoa { model: model.clone(), offsets_s, offsets_std_s: None };
            assert_eq!(catoa.parameters(), fitted, "{nodes} nodes");
        }
    }
    use crate::dw1000::TICK_S;
    use crate::ranging::{DsTwrTimestamps, ads_twr_tof_s};

    /// Stamps whose RX errors are exactly μ_b + o of their receivers (o chosen so that each is
    /// a whole number of ticks): the calibrated range is the clean exchange's, and the variance
    /// follows the closed-form weights of asymmetric DS-TWR.
    #[test]
    fn twr_stamps_carrying_exactly_the_modelled_errors_give_the_clean_range() {
        let model = crate::calibrator::tests::small_model();
        let (fb, fa) = (vec![-88.0, 23.0], vec![-80.0, 26.0]);
        let z = model.predict(&[fb.clone(), fa.clone()]).unwrap();
        let (e_b, e_a) = (37u64, 81u64);
        let (a, b) = (0usize, 2usize);
        let mut offsets_s = vec![0.0; 3];
        offsets_s[b] = e_b as f64 * TICK_S - z[0].mean_s;
        offsets_s[a] = e_a as f64 * TICK_S - z[1].mean_s;
        // The hand-computed exchange of ranging::ads_twr's tests: B's clock 1 + 2⁻¹⁴ fast.
        use crate::ranging::ads_twr::tests::{REPLY_D, REPLY_R, TAU, skewed_exchange};
        let (tau, r, d) = (TAU, REPLY_R, REPLY_D);
        let clean = skewed_exchange();
        let stamps = DsTwrTimestamps {
            poll_rx: clean.poll_rx.map(|t| t + e_b),
            response_rx: clean.response_rx.map(|t| t + e_a),
            final_rx: clean.final_rx.map(|t| t + e_b),
            ..clean
        };
        let reception =
            |features: &Vec<f64>| TwrReception { features: features.clone(), fp_power_dbm: -85.0, rx_level_dbm: -80.0 };
        let m = TwrMeasurement {
            initiator: a,
            responder: b,
            stamps,
            poll: reception(&fb),
            response: reception(&fa),
            final_: reception(&fb),
            true_range_m: f64::NAN,
        };
        let got = calibrated_twr_range(&model, &offsets_s, None, &m).unwrap();
        let c = SPEED_OF_LIGHT_MPS;
        let expect_m = ads_twr_tof_s(&clean).unwrap() * c;
        assert!((got.range_m - expect_m).abs() < 1e-6 * TICK_S * c, "{} vs {expect_m}", got.range_m);
        // w_poll = (D + T)/S, w_response = k/(1 + k), w_final = (2τ + R − T)/S with
        // S = (1 + k)(2τ + R + D) (ranging::ads_twr), T ≈ τ.
        let k = 1.0 + 2f64.powi(-14);
        let (tau, r, d) = (tau as f64, r as f64, d as f64);
        let s = (1.0 + k) * (2.0 * tau + r + d);
        let w = [(d + tau) / s, k / (1.0 + k), (2.0 * tau + r - tau) / s];
        let expect_var = c * c * (w[0] * w[0] * z[0].var_s2 + w[1] * w[1] * z[1].var_s2 + w[2] * w[2] * z[0].var_s2);
        let v = got.variance_m2.unwrap();
        assert!((v - expect_var).abs() < 1e-3 * expect_var, "{v} vs {expect_var}");
        // A node without an offset is a skip, not a guess.
        assert_eq!(calibrated_twr_range(&model, &offsets_s[..1], None, &m), Err(Skip::UnknownNode(b)));
        // The offsets' standard errors: B's o corrects the poll and the final alike.
        let std_s: Vec<f64> = (0..3).map(|n| 0.1e-9 * (n + 1) as f64).collect();
        let with = calibrated_twr_range(&model, &offsets_s, Some(&std_s), &m).unwrap().variance_m2.unwrap();
        let added = c * c * ((w[0] + w[2]).powi(2) * std_s[b].powi(2) + w[1] * w[1] * std_s[a].powi(2));
        assert!((with - v - added).abs() < 1e-3 * added, "{} vs {added}", with - v);
        // The same from offsets drawn with those errors (Monte Carlo, 4000 draws).
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(8);
        let ranges: Vec<f64> = (0..4000)
            .map(|_| {
                let mut o = offsets_s.clone();
                for (n, on) in o.iter_mut().enumerate() {
                    *on += std_s[n] * Distribution::<f64>::sample(&StandardNormal, &mut rng);
                }
                calibrated_twr_range(&model, &o, None, &m).unwrap().range_m
            })
            .collect();
        let mean = ranges.iter().sum::<f64>() / ranges.len() as f64;
        let spread = ranges.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (ranges.len() - 1) as f64;
        assert!((spread / added - 1.0).abs() < 0.1, "Monte Carlo {spread} vs {added}");
        assert_eq!(calibrated_twr_range(&model, &offsets_s, Some(&std_s[..2]), &m), Err(Skip::UnknownNode(b)));
    }

    /// A pair's σ² gains c²(s²_i + s²_j)/4 from its nodes' offset errors: the variance of the
    /// calibrated range over offsets drawn with those errors (Monte Carlo).
    #[test]
    fn offset_errors_enter_a_pairs_variance() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let model = crate::calibrator::tests::small_model();
        let m = PairMeasurement {
            i: 0,
            j: 1,
            raw_range_m: 5.0,
            features_a: vec![-85.0, 24.0],
            features_c: vec![-83.0, 25.0],
            fp_power_a_dbm: -86.0,
            fp_power_c_dbm: -84.0,
            rx_level_a_dbm: -85.0,
            rx_level_c_dbm: -83.0,
            true_range_m: f64::NAN,
        };
        let (offsets_s, std_s) = (vec![1e-9, -2e-9], vec![0.2e-9, 0.4e-9]);
        let plain = calibrated_range(&model, &offsets_s, None, &m).unwrap().variance_m2.unwrap();
        let with = calibrated_range(&model, &offsets_s, Some(&std_s), &m).unwrap().variance_m2.unwrap();
        let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(3);
        let ranges: Vec<f64> = (0..4000)
            .map(|_| {
                let o: Vec<f64> = offsets_s
                    .iter()
                    .zip(&std_s)
                    .map(|(o, s)| o + s * Distribution::<f64>::sample(&StandardNormal, &mut rng))
                    .collect();
                calibrated_range(&model, &o, None, &m).unwrap().range_m
            })
            .collect();
        let mean = ranges.iter().sum::<f64>() / ranges.len() as f64;
        let spread = ranges.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (ranges.len() - 1) as f64;
        assert!(((with - plain) / spread - 1.0).abs() < 0.1, "added {} vs Monte Carlo {spread}", with - plain);
    }
}
