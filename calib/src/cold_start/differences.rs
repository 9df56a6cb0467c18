//! The all-antenna cold start's data: a reception's stamps on its other antennas against its
//! reference antenna's, one [`AntennaDifference`] per antenna. The simulator's observer and
//! the log reader both form them here.

use crate::dw1000::TICK_S;
use crate::features::{AntennaRegisters, FeatureSet, Prf, frame_features, stamping_antenna_first};

/// One frame as node `rx` stamped it on antenna `antenna`, against its reference antenna.
#[derive(Clone, Debug, PartialEq)]
pub struct AntennaDifference {
    /// The node that heard the frame.
    pub rx: usize,
    /// The node that sent it, from its reference antenna.
    pub tx: usize,
    /// The receiving antenna (not the reference).
    pub antenna: usize,
    /// The stamp on `antenna` minus the reference antenna's stamp of the same frame, s.
    pub stamp_difference_s: f64,
    /// ζ's input for the stamp on `antenna` ([`crate::features::stamping_antenna_first`]).
    pub features_antenna: Vec<f64>,
    /// ζ's input for the reference antenna's stamp (the pair measurement's features).
    pub features_reference: Vec<f64>,
}

/// One antenna's part of a reception.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AntennaStamp {
    /// Its RX stamp, ticks of the 40-bit counter; `None` if it lost the frame.
    pub stamp_ticks: Option<u64>,
    /// Its diagnostics; `None` if the radio gave none.
    pub registers: Option<AntennaRegisters>,
}

/// The DW1000's stamp counter is 40 bits wide: differences wrap at 2⁴⁰ ticks.
const STAMP_BITS: u32 = 40;

/// a − b of two stamps of one counter, in ticks, across its wrap.
pub fn stamp_difference_ticks(a: u64, b: u64) -> i64 {
    let m = 1u64 << STAMP_BITS;
    let d = a.wrapping_sub(b) & (m - 1);
    if d >= m / 2 { d as i64 - m as i64 } else { d as i64 }
}

/// Append to `out` the differences of node `rx`'s reception of `tx`'s frame, `antennas[a]`
/// being antenna a's part, ζ's inputs formed under `set` (the model's), and return how many
/// non-reference antennas gave none: all of them when the reference antenna lost the frame or
/// some antenna's features cannot be formed (ζ reads every antenna's), else those that lost
/// it.
pub fn reception_differences(
    rx: usize,
    tx: usize,
    antennas: &[AntennaStamp],
    reference: usize,
    prf: Prf,
    set: FeatureSet,
    out: &mut Vec<AntennaDifference>,
) -> usize {
    let others = antennas.len().saturating_sub(1);
    let regs: Option<Vec<AntennaRegisters>> = antennas.iter().map(|a| a.registers).collect();
    let mut features = vec![0.0; set.per_antenna() * antennas.len()];
    let formed = regs.is_some_and(|g| frame_features(&g, prf, set, &mut features).is_ok());
    let Some(reference_ticks) = antennas.get(reference).and_then(|a| a.stamp_ticks).filter(|_| formed) else {
        return others;
    };
    let mut missing = 0;
    for (antenna, a) in antennas.iter().enumerate().filter(|(k, _)| *k != reference) {
        let (Some(ticks), Some(features_antenna)) =
            (a.stamp_ticks, stamping_antenna_first(&features, set.per_antenna(), antenna, reference))
        else {
            missing += 1;
            continue;
        };
        out.push(AntennaDifference {
            rx,
            tx,
            antenna,
            stamp_difference_s: stamp_difference_ticks(ticks, reference_ticks) as f64 * TICK_S,
            features_antenna,
            features_reference: features.clone(),
        });
    }
    missing
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamp_differences_cross_the_counter_wrap() {
        let m = 1u64 << 40;
        assert_eq!(stamp_difference_ticks(5, 3), 2);
        assert_eq!(stamp_difference_ticks(3, 5), -2);
        assert_eq!(stamp_difference_ticks(1, m - 2), 3);
        assert_eq!(stamp_difference_ticks(m - 2, 1), -3);
    }

    #[test]
    fn a_reception_gives_one_difference_per_antenna_that_heard_it() {
        let regs = AntennaRegisters {
            cir_pwr: 6000.0,
            rxpacc: 120.0,
            fp_ampl2: 15000.0,
            std_noise: 50.0,
            fp_ampl1: 9000.0,
            fp_ampl3: 12000.0,
            max_noise: 400.0,
        };
        let heard = |t: u64| AntennaStamp { stamp_ticks: Some(t), registers: Some(regs) };
        let lost = AntennaStamp { stamp_ticks: None, registers: Some(regs) };
        let mut out = Vec::new();
        let missing = reception_differences(
            2,
            5,
            &[heard(1000), heard(1064), lost, heard(990)],
            0,
            Prf::Mhz64,
            FeatureSet::Paper,
            &mut out,
        );
        assert_eq!(missing, 1);
        assert_eq!(out.iter().map(|d| d.antenna).collect::<Vec<_>>(), [1, 3]);
        assert!((out[0].stamp_difference_s - 64.0 * TICK_S).abs() < 1e-21);
        assert!((out[1].stamp_difference_s + 10.0 * TICK_S).abs() < 1e-21);
        assert_eq!((out[0].rx, out[0].tx), (2, 5));
        assert_eq!(out[0].features_reference.len(), 8);
        // Under a richer set ζ's inputs are that set's, rotated by whole antennas.
        let mut rich = Vec::new();
        reception_differences(
            2,
            5,
            &[heard(1000), heard(1064), lost, heard(990)],
            0,
            Prf::Mhz64,
            FeatureSet::All,
            &mut rich,
        );
        assert_eq!(rich[0].features_reference.len(), 24);
        assert_eq!(rich[0].features_antenna[..6], rich[0].features_reference[6..12]);
        // The reference antenna lost it: nothing, every other antenna counted.
        out.clear();
        assert_eq!(
            reception_differences(
                2,
                5,
                &[lost, heard(1), heard(2), heard(3)],
                0,
                Prf::Mhz64,
                FeatureSet::Paper,
                &mut out
            ),
            3
        );
        assert!(out.is_empty());
        // An antenna without registers: ζ cannot read the frame, nothing.
        let blind = AntennaStamp { stamp_ticks: Some(7), registers: None };
        assert_eq!(
            reception_differences(
                2,
                5,
                &[heard(1), blind, heard(2), heard(3)],
                0,
                Prf::Mhz64,
                FeatureSet::Paper,
                &mut out
            ),
            3
        );
        assert!(out.is_empty());
    }
}
