//! Features from DW1000 diagnostics (eqs. 4–5), per antenna, concatenated across antennas,
//! and the standardisation fitted on training data.

use serde::{Deserialize, Serialize};

/// The registers the features read from one antenna's reception: the paper's four (eqs.
/// 4–5), and the three the richer [`FeatureSet`]s read as well.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AntennaRegisters {
    /// CIR_PWR.
    pub cir_pwr: f64,
    /// RXPACC (preamble symbols accumulated).
    pub rxpacc: f64,
    /// FP_AMPL2.
    pub fp_ampl2: f64,
    /// STD_NOISE.
    pub std_noise: f64,
    /// FP_AMPL1 (the magnitude 3 taps after ⌊FP_INDEX⌋; read by `LeadingEdge`, `LevelGap`,
    /// `All`).
    pub fp_ampl1: f64,
    /// FP_AMPL3 (1 tap after ⌊FP_INDEX⌋; read by the same sets).
    pub fp_ampl3: f64,
    /// MAX_NOISE as Decawave's driver reports it: the LDE_THRESH register, the threshold the
    /// leading-edge detector used (read by `Noise` and `All`).
    pub max_noise: f64,
}

/// Pulse repetition frequency: sets the constant A of eq. (4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Prf {
    /// 16 MHz.
    Mhz16,
    /// 64 MHz.
    Mhz64,
}

impl Prf {
    /// The constant A of the level formulas, dB (docs/physics.md §3).
    pub fn a_db(self) -> f64 {
        match self {
            Prf::Mhz16 => 113.77,
            Prf::Mhz64 => 121.74,
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
/// Why registers give no features.
pub enum FeatureError {
    #[error("antenna {antenna}: {field} = {value} cannot be used (must be positive and finite)")]
    /// A register the features need is not positive and finite.
    BadRegister {
        /// The antenna.
        antenna: usize,
        /// The register.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    #[error("an antenna's features are {expected} numbers under this set; room was made for {got}")]
    /// The output has room for another number of one antenna's features.
    Width {
        /// The set's features per antenna.
        expected: usize,
        /// The room given.
        got: usize,
    },
    #[error("expected {expected} antennas, got {got}")]
    /// The output has room for another number of antennas.
    Antennas {
        /// What was expected.
        expected: usize,
        /// What was given.
        got: usize,
    },
}

/// P_R = 10 log10(C · 2^17 / N²) − A (eq. 4) and P_F = 10 log10(F2² / σ²) (eq. 5), dB.
pub fn antenna_features(r: &AntennaRegisters, prf: Prf, antenna: usize) -> Result<[f64; 2], FeatureError> {
    for (field, value) in
        [("CIR_PWR", r.cir_pwr), ("RXPACC", r.rxpacc), ("FP_AMPL2", r.fp_ampl2), ("STD_NOISE", r.std_noise)]
    {
        if !(value > 0.0 && value.is_finite()) {
            return Err(FeatureError::BadRegister { antenna, field, value });
        }
    }
    let p_r = rx_level_dbm(r.cir_pwr, r.rxpacc, prf);
    let p_f = 20.0 * (r.fp_ampl2 / r.std_noise).log10();
    Ok([p_r, p_f])
}

/// Received level from CIR_PWR and RXPACC, dBm (the DW1000 user manual §4.7.2; it is P_R).
pub fn rx_level_dbm(cir_pwr: f64, rxpacc: f64, prf: Prf) -> f64 {
    10.0 * (cir_pwr * 131_072.0 / (rxpacc * rxpacc)).log10() - prf.a_db()
}

/// First-path level from FP_AMPL1..3 and RXPACC, dBm (user manual §4.7.1).
pub fn fp_level_dbm(fp_ampl: [f64; 3], rxpacc: f64, prf: Prf) -> f64 {
    let power: f64 = fp_ampl.iter().map(|a| a * a).sum();
    10.0 * (power / (rxpacc * rxpacc)).log10() - prf.a_db()
}

/// The feature vector of one received frame under `set`: antenna 0's features, then antenna
/// 1's, …, written into `out` (length `set.per_antenna()` × antennas) without allocating.
///
/// Returns an error if `out` has room for another number of antennas, or a register the set
/// reads is unusable ([`FeatureSet::antenna`]).
pub fn frame_features(
    antennas: &[AntennaRegisters],
    prf: Prf,
    set: FeatureSet,
    out: &mut [f64],
) -> Result<(), FeatureError> {
    let per = set.per_antenna();
    if out.len() != per * antennas.len() {
        return Err(FeatureError::Antennas { expected: out.len() / per, got: antennas.len() });
    }
    for (k, (r, out)) in antennas.iter().zip(out.chunks_exact_mut(per)).enumerate() {
        set.antenna(r, prf, k, out)?;
    }
    Ok(())
}

/// ζ's input for the stamp of another antenna of the same reception: `features`
/// (`per_antenna` values per antenna, in antenna order) rotated so that `antenna`'s sit where
/// the reference antenna's do. ζ is trained on the reference antennas' stamps; this reads it
/// for `antenna`'s, which is sound where a node's antennas are alike (one pattern, the layout
/// symmetric under the rotation), as the paper's four antennas on a square are.
///
/// Returns `None` if `features` is not a whole number of antennas or either antenna is not
/// one of them.
pub fn stamping_antenna_first(
    features: &[f64],
    per_antenna: usize,
    antenna: usize,
    reference: usize,
) -> Option<Vec<f64>> {
    let antennas = features.len().checked_div(per_antenna)?;
    if features.len() != antennas * per_antenna || antenna >= antennas || reference >= antennas {
        return None;
    }
    let shift = (antenna + antennas - reference) % antennas;
    let mut out = features.to_vec();
    out.rotate_left(shift * per_antenna);
    Some(out)
}

/// The features a model sees per antenna. `Paper` (the default) is eqs. 4–5; the others add,
/// after P_R and P_F:
/// - `LeadingEdge`: the leading edge's shape, 20 lg((F1 + 1)/F2) and 20 lg((F3 + 1)/F2), dB
///   (how steeply the first path rises around the detected tap);
/// - `LevelGap`: RX level − first-path level (user manual §4.7), dB, the NLOS indicator;
/// - `Noise`: 20 lg((MAX_NOISE + 1)/STD_NOISE), dB: the detector's threshold (MAX_NOISE as
///   Decawave's driver reports it is LDE_THRESH) over the noise's spread;
/// - `All`: all of these (6 per antenna).
///
/// The + 1 keeps a zero register (an LSB) finite. FP_INDEX's fractional part is not offered:
/// the outdoor logs this selection runs on do not record it. A model records its set
/// (in its data description), and everything that forms its inputs reads it there.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FeatureSet {
    /// P_R, P_F.
    #[default]
    Paper,
    /// P_R, P_F, the leading edge's two shape ratios.
    LeadingEdge,
    /// P_R, P_F, RX − first-path level.
    LevelGap,
    /// P_R, P_F, peak over spread of the noise.
    Noise,
    /// All six.
    All,
}

impl FeatureSet {
    /// Every set, the default first.
    pub const ALL: [FeatureSet; 5] =
        [FeatureSet::Paper, FeatureSet::LeadingEdge, FeatureSet::LevelGap, FeatureSet::Noise, FeatureSet::All];

    /// The name in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            FeatureSet::Paper => "paper",
            FeatureSet::LeadingEdge => "leading-edge",
            FeatureSet::LevelGap => "level-gap",
            FeatureSet::Noise => "noise",
            FeatureSet::All => "all",
        }
    }

    /// The set of a name.
    ///
    /// Returns `None` for a name that is no set's.
    pub fn from_name(name: &str) -> Option<FeatureSet> {
        FeatureSet::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The features per antenna, by name.
    pub fn columns(self) -> &'static [&'static str] {
        match self {
            FeatureSet::Paper => &["p_r_db", "p_f_db"],
            FeatureSet::LeadingEdge => &["p_r_db", "p_f_db", "f1_over_f2_db", "f3_over_f2_db"],
            FeatureSet::LevelGap => &["p_r_db", "p_f_db", "rx_minus_fp_level_db"],
            FeatureSet::Noise => &["p_r_db", "p_f_db", "max_over_std_noise_db"],
            FeatureSet::All => {
                &["p_r_db", "p_f_db", "f1_over_f2_db", "f3_over_f2_db", "rx_minus_fp_level_db", "max_over_std_noise_db"]
            }
        }
    }

    /// Features per antenna.
    pub fn per_antenna(self) -> usize {
        self.columns().len()
    }

    /// Whether this is the paper's set (what a model file without a set means).
    pub fn is_paper(&self) -> bool {
        *self == FeatureSet::Paper
    }

    /// One antenna's features under this set, into `out` (`per_antenna()` long).
    ///
    /// Returns an error if `out` is not `per_antenna()` long, or a register the set reads is
    /// unusable: the paper's four must be positive and finite, FP_AMPL1, FP_AMPL3 and
    /// MAX_NOISE (where read) finite and ≥ 0.
    pub fn antenna(self, r: &AntennaRegisters, prf: Prf, antenna: usize, out: &mut [f64]) -> Result<(), FeatureError> {
        let n = self.per_antenna();
        if out.len() != n {
            return Err(FeatureError::Width { expected: n, got: out.len() });
        }
        let [p_r, p_f] = antenna_features(r, prf, antenna)?;
        let usable = |field: &'static str, value: f64| {
            if value >= 0.0 && value.is_finite() {
                Ok(value)
            } else {
                Err(FeatureError::BadRegister { antenna, field, value })
            }
        };
        let shape = || -> Result<[f64; 2], FeatureError> {
            let (f1, f3) = (usable("FP_AMPL1", r.fp_ampl1)?, usable("FP_AMPL3", r.fp_ampl3)?);
            Ok([20.0 * ((f1 + 1.0) / r.fp_ampl2).log10(), 20.0 * ((f3 + 1.0) / r.fp_ampl2).log10()])
        };
        let gap = || -> Result<f64, FeatureError> {
            let (f1, f3) = (usable("FP_AMPL1", r.fp_ampl1)?, usable("FP_AMPL3", r.fp_ampl3)?);
            Ok(p_r - fp_level_dbm([f1, r.fp_ampl2, f3], r.rxpacc, prf))
        };
        let noise = || -> Result<f64, FeatureError> {
            Ok(20.0 * ((usable("MAX_NOISE", r.max_noise)? + 1.0) / r.std_noise).log10())
        };
        // In `columns()` order; the first `per_antenna()` are this set's.
        let mut all = [p_r, p_f, 0.0, 0.0, 0.0, 0.0];
        match self {
            FeatureSet::Paper => {}
            FeatureSet::LeadingEdge => [all[2], all[3]] = shape()?,
            FeatureSet::LevelGap => all[2] = gap()?,
            FeatureSet::Noise => all[2] = noise()?,
            FeatureSet::All => {
                [all[2], all[3]] = shape()?;
                [all[4], all[5]] = [gap()?, noise()?];
            }
        }
        out.copy_from_slice(&all[..n]);
        Ok(())
    }
}

/// A name that is no [`FeatureSet`]'s.
#[derive(Debug)]
pub struct UnknownFeatureSet(pub String);

impl std::fmt::Display for UnknownFeatureSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: Vec<&str> = FeatureSet::ALL.iter().map(|s| s.name()).collect();
        write!(f, "unknown feature set {:?}: the sets are {}", self.0, names.join(", "))
    }
}

impl std::error::Error for UnknownFeatureSet {}

impl std::str::FromStr for FeatureSet {
    type Err = UnknownFeatureSet;

    /// The set of a name ([`FeatureSet::name`]).
    fn from_str(name: &str) -> Result<Self, Self::Err> {
        FeatureSet::from_name(name).ok_or_else(|| UnknownFeatureSet(name.to_string()))
    }
}

impl std::fmt::Display for FeatureSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Per-feature affine standardisation x' = (x − mean) / std, fitted on training data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Standardizer {
    /// Per-feature mean.
    pub mean: Vec<f64>,
    /// Per-feature standard deviation (1 for a constant feature).
    pub std: Vec<f64>,
}

impl Standardizer {
    /// Fit on rows (each of the same length). A constant feature gets std 1.
    pub fn fit<R: AsRef<[f64]>>(rows: &[R]) -> Self {
        let d = rows.first().map_or(0, |r| r.as_ref().len());
        let n = rows.len().max(1) as f64;
        let mean: Vec<f64> = (0..d).map(|k| rows.iter().map(|r| r.as_ref()[k]).sum::<f64>() / n).collect();
        let std = (0..d)
            .map(|k| {
                let v = rows.iter().map(|r| (r.as_ref()[k] - mean[k]).powi(2)).sum::<f64>() / n;
                if v > 0.0 { v.sqrt() } else { 1.0 }
            })
            .collect();
        Standardizer { mean, std }
    }

    /// Features.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Feature `d`'s value `v`, standardised: (v − mean) / std. A model's batch prediction
    /// and training's full batch and minibatches all go through it; the on-node calibrator
    /// folds 1/std into its lengthscales instead (within 1e-9 of the batch predictive, tested).
    #[inline]
    pub fn standardise(&self, d: usize, v: f64) -> f64 {
        (v - self.mean[d]) / self.std[d]
    }

    /// Standardise `x` in place.
    #[inline]
    pub fn apply(&self, x: &mut [f64]) {
        for (d, v) in x.iter_mut().enumerate().take(self.dim()) {
            *v = self.standardise(d, *v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One antenna's registers: F1 = 999, F3 = 1999, MAX_NOISE 399.
    const REGS: AntennaRegisters = AntennaRegisters {
        cir_pwr: 10_000.0,
        rxpacc: 120.0,
        fp_ampl2: 4000.0,
        std_noise: 40.0,
        fp_ampl1: 999.0,
        fp_ampl3: 1999.0,
        max_noise: 399.0,
    };

    #[test]
    fn features_by_hand() {
        let r = REGS;
        let [p_r, p_f] = antenna_features(&r, Prf::Mhz64, 0).unwrap();
        assert!((p_r - (-72.1485)).abs() < 1e-3);
        assert!((p_f - 40.0).abs() < 1e-12);
        let bad = AntennaRegisters { std_noise: 0.0, ..r };
        assert!(matches!(
            antenna_features(&bad, Prf::Mhz64, 2),
            Err(FeatureError::BadRegister { antenna: 2, field: "STD_NOISE", .. })
        ));
        // Two antennas land in order: [P_R, P_F] of the first, then of the second. The second
        // by hand: 10 log10(20 000 · 2¹⁷ / 200²) − 121.74 = 10 log10(65 536) − 121.74, and
        // 20 log10(3000 / 60).
        let r2 = AntennaRegisters { cir_pwr: 20_000.0, rxpacc: 200.0, fp_ampl2: 3000.0, std_noise: 60.0, ..REGS };
        let mut out = [0.0; 4];
        frame_features(&[r, r2], Prf::Mhz64, FeatureSet::Paper, &mut out).unwrap();
        let want = [-72.1485, 40.0, 10.0 * 65_536f64.log10() - 121.74, 20.0 * 50f64.log10()];
        for (k, (got, want)) in out.iter().zip(want).enumerate() {
            assert!((got - want).abs() < 1e-3, "feature {k}: {got} vs {want}");
        }
    }

    /// Each set's extra features by hand: F1 = 999, F3 = 1999 against F2 = 4000 give
    /// 20 lg(1000/4000) and 20 lg(2000/4000); the first-path level from F1..F3 and RXPACC 120,
    /// 10 lg((999² + 4000² + 1999²)/120²) − 121.74, subtracted from P_R; MAX_NOISE 399 over
    /// STD_NOISE 40, 20 lg(400/40) = 20 dB.
    #[test]
    fn feature_sets_by_hand() {
        let r = REGS;
        let row = |set: FeatureSet| {
            let mut out = vec![0.0; set.per_antenna()];
            set.antenna(&r, Prf::Mhz64, 0, &mut out).unwrap();
            out
        };
        let p_r = -72.1485;
        let fp = 10.0 * ((999f64.powi(2) + 4000f64.powi(2) + 1999f64.powi(2)) / 14_400.0).log10() - 121.74;
        let shape = [20.0 * 0.25f64.log10(), 20.0 * 0.5f64.log10()];
        let expect = [
            (FeatureSet::Paper, vec![p_r, 40.0]),
            (FeatureSet::LeadingEdge, vec![p_r, 40.0, shape[0], shape[1]]),
            (FeatureSet::LevelGap, vec![p_r, 40.0, p_r - fp]),
            (FeatureSet::Noise, vec![p_r, 40.0, 20.0]),
            (FeatureSet::All, vec![p_r, 40.0, shape[0], shape[1], p_r - fp, 20.0]),
        ];
        for (set, want) in expect {
            let got = row(set);
            assert_eq!(got.len(), set.columns().len(), "{set}");
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() < 1e-3, "{set}: {got:?} vs {want:?}");
            }
            assert_eq!(FeatureSet::from_name(set.name()), Some(set));
        }
        let bad = AntennaRegisters { max_noise: f64::NAN, ..r };
        let err = FeatureSet::Noise.antenna(&bad, Prf::Mhz64, 1, &mut [0.0; 3]);
        assert!(matches!(err, Err(FeatureError::BadRegister { antenna: 1, field: "MAX_NOISE", .. })));
        // The paper's set does not read the extra registers.
        assert!(FeatureSet::Paper.antenna(&bad, Prf::Mhz64, 1, &mut [0.0; 2]).is_ok());
        assert!(matches!(
            FeatureSet::All.antenna(&r, Prf::Mhz64, 0, &mut [0.0; 2]),
            Err(FeatureError::Width { expected: 6, got: 2 })
        ));
        // A frame: each antenna's set of features in antenna order.
        let r2 = AntennaRegisters { fp_ampl1: 1999.0, fp_ampl3: 999.0, ..r };
        let mut frame = [0.0; 12];
        frame_features(&[r, r2], Prf::Mhz64, FeatureSet::All, &mut frame).unwrap();
        assert_eq!(frame[..6], row(FeatureSet::All)[..]);
        assert!((frame[8] - shape[1]).abs() < 1e-12 && (frame[9] - shape[0]).abs() < 1e-12);
        assert!(frame_features(&[r, r2], Prf::Mhz64, FeatureSet::All, &mut [0.0; 8]).is_err());
    }

    #[test]
    fn standardisation_centres_and_scales() {
        let rows: Vec<Vec<f64>> = vec![vec![1.0, 5.0], vec![3.0, 5.0]];
        let refs: Vec<&[f64]> = rows.iter().map(Vec::as_slice).collect();
        let s = Standardizer::fit(&refs);
        let mut x = [3.0, 5.0];
        s.apply(&mut x);
        assert_eq!(x, [1.0, 0.0]);
    }
}
