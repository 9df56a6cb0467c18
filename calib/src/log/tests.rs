//! The reader's errors and counts on hand-made logs; the pairs against eq. (1)–(2) worked by
//! hand.

use super::*;

const HEADER: &str = "period,frame,kind,slot,tx_node,tx_antenna,tx_timestamp_ticks,rx_node,rx_antenna,rx_timestamp_ticks,fp_index,fp_ampl1,fp_ampl2,fp_ampl3,std_noise,max_noise,cir_pwr,rxpacc";
const REGS: &str = "47680,9000,9500,8800,60,900,400000,1000";

/// Two nodes, node 1's clock 10⁶ ticks ahead, no skew, ToF 640 ticks; `period` twice.
fn two_node_log() -> String {
    let mut s = format!("# catoa-log v1 prf_mhz=64\n{HEADER}\n");
    for p in 0..2u64 {
        let base = p * 10_000_000;
        let (t0, t1, t2) = (base + 1_000_000, base + 2_500_000, base + 3_000_000);
        s += &format!("{p},{},smnr,0,0,0,{t0},1,0,{},{REGS}\n", 3 * p, t0 + 1_000_640);
        s += &format!("{p},{},smnr,1,1,0,{t1},0,0,{},{REGS}\n", 3 * p + 1, t1 - 1_000_000 + 640);
        s += &format!("{p},{},smnr,2,0,0,{t2},1,0,{},{REGS}\n", 3 * p + 2, t2 + 1_000_640);
    }
    s
}

#[test]
fn a_good_log_gives_its_pairs_and_ranges() {
    let log = parse_log(&two_node_log(), "two.csv").unwrap();
    assert_eq!((log.nodes, log.antennas.clone(), log.report.rows, log.report.received), (2, vec![1, 1], 6, 6));
    let pos = parse_positions("node,x_m,y_m,z_m\n0,0,0,0\n1,3,4,0\n", "pos.csv").unwrap();
    let p = smnr_pairs(&log, Some(&pos), &PairOptions::default()).unwrap();
    assert_eq!(p.pairs.len(), 2);
    let m = &p.pairs[1].measurement;
    // 640 ticks × c / (128 × 499.2 MHz).
    let want = 640.0 * crate::SPEED_OF_LIGHT_MPS / (128.0 * 499.2e6);
    assert!((m.raw_range_m - want).abs() < 1e-9, "{} vs {want}", m.raw_range_m);
    assert_eq!(m.true_range_m, 5.0);
    assert_eq!((p.pairs[1].period, m.i, m.j), (1, 0, 1));
    // P_R = 10 log10(400 000 · 2^17 / 1000²) − 121.74, P_F = 20 log10(9500 / 60).
    let p_r = 10.0 * (400_000.0f64 * 131_072.0 / 1e6).log10() - 121.74;
    assert!(
        (m.features_a[0] - p_r).abs() < 1e-12 && (m.features_a[1] - 20.0 * (9500.0f64 / 60.0).log10()).abs() < 1e-12
    );
}

fn err(text: &str) -> String {
    parse_log(text, "bad.csv").unwrap_err().to_string()
}

#[test]
fn a_missing_column_is_named_with_the_header_line() {
    let text = two_node_log().replace(",std_noise", ",noise");
    assert_eq!(err(&text), "bad.csv: the header (line 2) lacks the column `std_noise`");
}

#[test]
fn a_non_numeric_stamp_names_line_and_column() {
    let text = two_node_log().replacen(",2000640,", ",2000x640,", 1);
    assert_eq!(err(&text), "bad.csv:3: column `rx_timestamp_ticks`: `2000x640` is not a non-negative integer");
    let text = two_node_log().replacen(",1000000,1,0,", ",-5,1,0,", 1);
    assert_eq!(err(&text), "bad.csv:3: column `tx_timestamp_ticks`: `-5` is not a non-negative integer");
}

#[test]
fn other_malformed_lines_are_refused() {
    assert_eq!(
        err(&two_node_log().replacen("smnr", "beacon", 1)),
        "bad.csv:3: column `kind`: `beacon` is none of smnr, poll, response, final"
    );
    assert_eq!(
        err(&two_node_log().replacen(",400000,", ",,", 1)),
        "bad.csv:3: column `cir_pwr`: empty while 6 of the 7 diagnostics the features read are given"
    );
    // FP_INDEX may be left out (no feature reads it); alone it is half a group.
    let log = parse_log(&two_node_log().replacen(",47680,", ",,", 1), "ok.csv").unwrap();
    assert_eq!(log.rows[0].registers.map(|g| (g.fp_index, g.cir_pwr)), Some((None, 400000.0)));
    assert_eq!(log.rows[1].registers.and_then(|g| g.fp_index), Some(47680.0));
    let text = two_node_log().replacen(",9000,9500,8800,60,900,400000,1000\n", ",,,,,,,\n", 1);
    assert_eq!(
        err(&text),
        "bad.csv:3: column `fp_ampl1`: empty while 0 of the 7 diagnostics the features read are given"
    );
    assert_eq!(
        err(&two_node_log().replacen(",400000,", ",inf,", 1)),
        "bad.csv:3: column `cir_pwr`: `inf` is not a finite number"
    );
    assert_eq!(err(&two_node_log().replacen(",1000\n", ",1000,7\n", 1)), "bad.csv:3: 19 fields, the header has 18");
    assert_eq!(
        err(&two_node_log().replace("prf_mhz=64", "prf_mhz=32")),
        "bad.csv:1: prf_mhz = 32: the DW1000 has 16 or 64"
    );
    assert_eq!(
        err(&two_node_log().replace(" v1 ", " v3 ")),
        "bad.csv:1: `catoa-log` version v3 is not one this catoa reads (v1 to v2)"
    );
    // v2 reads every v1 file.
    assert!(parse_log(&two_node_log().replace(" v1 ", " v2 "), "v2.csv").is_ok());
    assert!(err(&two_node_log().replace("# catoa-log v1 prf_mhz=64\n", "")).contains("the PRF is given nowhere"));
    assert!(err(&format!("# catoa-log v1 prf_mhz=64\n{HEADER}\n")).contains("no data line"));
}

#[test]
fn a_prf_column_works_and_must_agree() {
    let text = two_node_log().replace("# catoa-log v1 prf_mhz=64\n", "").replace(",rxpacc\n", ",rxpacc,prf_mhz\n");
    let text: String =
        text.lines().enumerate().map(|(k, l)| if k == 0 { format!("{l}\n") } else { format!("{l},16\n") }).collect();
    assert_eq!(parse_log(&text, "c.csv").unwrap().prf, crate::features::Prf::Mhz16);
    let mixed = format!("{},64\n", text.strip_suffix(",16\n").unwrap());
    assert_eq!(
        parse_log(&mixed, "c.csv").unwrap_err().to_string(),
        "c.csv:7: column `prf_mhz`: Mhz64 differs from the PRF given before (Mhz16)"
    );
}

#[test]
fn a_frame_without_any_tx_stamp_is_counted_by_line() {
    // Node 1's slot-1 frame of period 0 is logged by its receiver only, without the TX stamp.
    let text = two_node_log().replacen(",smnr,1,1,0,2500000,", ",smnr,1,1,0,,", 1);
    let log = parse_log(&text, "t.csv").unwrap();
    let p = smnr_pairs(&log, None, &PairOptions::default()).unwrap();
    assert_eq!((p.report.frames_without_tx, p.report.frames_without_tx_lines.clone()), (1, vec![4]));
    assert_eq!((p.pairs.len(), p.report.missing_estimates), (1, 1));
    assert!(p.pairs[0].measurement.true_range_m.is_nan());
    // A TX-only row restores it.
    let fixed = text.replacen("\n1,3,smnr", "\n0,1,smnr,1,1,0,2500000,,,,,,,,,,,\n1,3,smnr", 1);
    let log = parse_log(&fixed, "t.csv").unwrap();
    assert_eq!(log.report.tx_only, 1);
    assert_eq!(smnr_pairs(&log, None, &PairOptions::default()).unwrap().pairs.len(), 2);
}

#[test]
fn inconsistent_frames_are_refused() {
    let text = two_node_log().replacen("\n1,3,smnr", "\n0,1,smnr,1,1,0,2500001,,,,,,,,,,,\n1,3,smnr", 1);
    let log = parse_log(&text, "t.csv").unwrap();
    assert_eq!(
        smnr_pairs(&log, None, &PairOptions::default()).unwrap_err().to_string(),
        "t.csv:6: period 0 slot 1: TX stamp 2500001 differs from 2500000 on line 4"
    );
    let text = two_node_log().replacen(",smnr,1,1,", ",smnr,1,0,", 1);
    let log = parse_log(&text, "t.csv").unwrap();
    assert!(
        smnr_pairs(&log, None, &PairOptions::default())
            .unwrap_err()
            .to_string()
            .starts_with("t.csv:4: SM-NR slot 1 is sent by node 0")
    );
}

#[test]
fn lost_and_undiagnosed_receptions_are_counted() {
    let text = two_node_log().replacen(",2000640,", ",,", 1).replacen(&format!(",{REGS}\n1,3"), ",,,,,,,,\n1,3", 1);
    let log = parse_log(&text, "t.csv").unwrap();
    assert_eq!((log.report.lost, log.report.without_diagnostics), (1, 1));
    let p = smnr_pairs(&log, None, &PairOptions::default()).unwrap();
    // Period 0 lost a stamp; period 1's last frame has no diagnostics, but the pair's ToAs
    // are slots 0 and 1: both still have features.
    assert_eq!((p.pairs.len(), p.report.missing_estimates, p.report.without_features), (1, 1, 0));
}

#[test]
fn a_node_without_a_position_is_named() {
    let log = parse_log(&two_node_log(), "two.csv").unwrap();
    let pos = parse_positions("node,x_m,y_m,z_m\n0,0,0,0\n", "pos.csv").unwrap();
    assert_eq!(
        smnr_pairs(&log, Some(&pos), &PairOptions::default()).unwrap_err().to_string(),
        "pos.csv: node 1 (in two.csv, first on line 3) has no position"
    );
}

#[test]
fn positions_files_are_checked() {
    let e = |t: &str| parse_positions(t, "p.csv").unwrap_err().to_string();
    assert_eq!(e("node,x_m,y_m\n0,0,0\n"), "p.csv: the header (line 1) lacks the column `z_m`");
    assert_eq!(e("node,x_m,y_m,z_m\n0,0,0,abc\n"), "p.csv:2: column `z_m`: `abc` is not a finite number");
    assert_eq!(
        e("node,x_m,y_m,z_m\n0,0,0,0\n0,1,1,1\n"),
        "p.csv:3: column `node`: node 0 is given twice (for the same period)"
    );
    let p = parse_positions("period,node,x_m,y_m,z_m\n,0,0,0,0\n,1,1,0,0\n5,1,2,0,0\n", "p.csv").unwrap();
    assert_eq!((p.range_m(4, 0, 1), p.range_m(5, 0, 1)), (Some(1.0), Some(2.0)));
}
