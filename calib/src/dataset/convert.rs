//! The outdoor dataset's layout as a catoa-log v2 (`catoa dataset convert`): each row one
//! SS-TWR exchange of tag 0 (the initiator, at 1.00 m) and anchor 1, with a `session` column
//! (the anchor height, m), and a positions file per period (the anchor moves from cell to
//! cell). docs/catoa-log.md, "Converting the outdoor dataset", says what each column holds.

use super::outdoor::{OutdoorRow, TAG_HEIGHT_M};
use crate::SPEED_OF_LIGHT_MPS;
use crate::dw1000::TICK_S;
use crate::log::header_comment;

/// The header the converted log has.
pub const LOG_HEADER: &str = "period,frame,kind,slot,tx_node,tx_antenna,tx_timestamp_ticks,rx_node,rx_antenna,rx_timestamp_ticks,fp_index,fp_ampl1,fp_ampl2,fp_ampl3,std_noise,max_noise,cir_pwr,rxpacc,clock_offset_ppm,session,source";

/// A converted log and its positions.
#[derive(Clone, Debug, PartialEq)]
pub struct ConvertedLog {
    /// The catoa-log v2 text.
    pub log_csv: String,
    /// The positions text (`period,node,x_m,y_m,z_m`).
    pub positions_csv: String,
    /// Exchanges written (one per row).
    pub exchanges: usize,
    /// Periods (cells: one file of the layout each).
    pub periods: usize,
}

/// The four stamps of `row` on one counter, ticks: the logged low 32 bits, the later stamp
/// of each interval lifted by 2³² where the counter wrapped in between (the high byte of the
/// 40-bit counter is not logged; intervals, all that ranging reads, are kept).
fn unwrapped_stamps(row: &OutdoorRow) -> [u64; 4] {
    let low = |t: i64| t.rem_euclid(1 << 32) as u64;
    let [poll_tx, poll_rx, resp_tx, resp_rx] = row.stamps_ticks.map(low);
    let after = |later: u64, earlier: u64| if later < earlier { later + (1 << 32) } else { later };
    [poll_tx, poll_rx, after(resp_tx, poll_rx), after(resp_rx, poll_tx)]
}

/// The clock offset the device applied, ppm: the r of T̂ = ½ [R_a − D_b (1 − r)] that gives
/// its own range (`Distance`). The dataset does not log the carrier integrator; this recovers
/// what the firmware used from its range, so the log's SS-TWR range is the device's.
fn device_clock_offset_ppm(row: &OutdoorRow, [poll_tx, poll_rx, resp_tx, resp_rx]: [u64; 4]) -> f64 {
    let ra = (resp_rx - poll_tx) as f64;
    let db = (resp_tx - poll_rx) as f64;
    let tof_ticks = row.device_range_m / SPEED_OF_LIGHT_MPS / TICK_S;
    (1.0 - (ra - 2.0 * tof_ticks) / db) * 1e6
}

/// Write `rows` (in import order) as one log: period k is the k-th file (cell), slot s its
/// s-th imported row; the poll row (tag → anchor) carries no diagnostics (the anchor's were
/// not logged), the response row (anchor → tag) the row's registers and the recovered clock
/// offset. `fp_index` is empty: the dataset does not log it. `source` is `file:line`.
pub fn outdoor_to_log(rows: &[OutdoorRow]) -> ConvertedLog {
    let mut log = header_comment(2, 64, 0);
    log.push_str("\n# converted from the outdoor static UWB dataset's layout by `catoa dataset convert`\n");
    log.push_str(LOG_HEADER);
    log.push('\n');
    let mut positions = String::from("period,node,x_m,y_m,z_m\n");
    positions.push_str(&format!(",0,0,0,{TAG_HEIGHT_M}\n"));
    let (mut period, mut slot) = (0usize, 0usize);
    for (k, r) in rows.iter().enumerate() {
        if k > 0 && r.file != rows[k - 1].file {
            (period, slot) = (period + 1, 0);
        }
        if slot == 0 {
            positions.push_str(&format!("{period},1,{},0,{}\n", r.horizontal_m, r.anchor_height_m));
        }
        let stamps = unwrapped_stamps(r);
        let [poll_tx, poll_rx, resp_tx, resp_rx] = stamps;
        let g = &r.registers;
        let common = |frame: usize, kind: &str, tx: usize, tx_ts: u64, rx: usize, rx_ts: u64| {
            format!("{period},{frame},{kind},{slot},{tx},0,{tx_ts},{rx},0,{rx_ts}")
        };
        let tail = format!("{},{}:{}", r.anchor_height_m, r.file, r.line);
        log.push_str(&format!("{},,,,,,,,,,{tail}\n", common(2 * k, "poll", 0, poll_tx, 1, poll_rx)));
        log.push_str(&format!(
            "{},,{},{},{},{},{},{},{},{},{tail}\n",
            common(2 * k + 1, "response", 1, resp_tx, 0, resp_rx),
            g.fp_ampl1,
            g.fp_ampl2,
            g.fp_ampl3,
            g.std_noise,
            g.max_noise,
            g.cir_pwr,
            g.rxpacc,
            device_clock_offset_ppm(r, stamps)
        ));
        slot += 1;
    }
    ConvertedLog {
        log_csv: log,
        positions_csv: positions,
        exchanges: rows.len(),
        periods: period + usize::from(!rows.is_empty()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::outdoor::{ImportReport, parse_file};
    use crate::log::{PairOptions, parse_log, parse_positions, read_group_column, twr_exchanges};
    use std::path::Path;

    const HEADER: &str = "timestamp,Transmission #,Reception #,maxNoise,Distance,Channel,FirstPathAmp1,FirstPathAmp2,FirstPathAmp3,Max Growth CIR,Rx Preamble Count,Standard Noise,RSSI(dBm),RSSI_fp(dBm),rtd_init,rtd_resp,resp_rx_ts,poll_tx_ts,resp_tx_ts,poll_rx_ts,anchor_id";
    // A real row (height 0.50 m, 10 m), and the same exchange moved so that the tag's counter
    // wraps between its poll and the response (poll_tx 100 ticks before 2³², stored signed).
    const ROW: &str = "1723710245.75672,6653,6648,1331,10.168694,5,14305,15276,14270.0,6491.0,230.0,52.0,-79.68,-80.71,72110385.0,72106024.0,-881874723.0,-953985108.0,-1783889797.0,-1855995821.0,12.0";
    const WRAPPED: &str = "1723710245.85672,6654,6649,1331,10.168694,5,14305,15276,14270.0,6491.0,230.0,52.0,-79.68,-80.71,72110385.0,72106024.0,72110285.0,-100.0,-1783889797.0,-1855995821.0,12.0";

    fn rows() -> Vec<OutdoorRow> {
        let mut report = ImportReport::default();
        let text = format!("{HEADER}\n{ROW}\n{WRAPPED}\n");
        parse_file(&text, Path::new("d/height_50.0cm/10m.csv"), "height_50.0cm/10m.csv", 0.5, 10.0, &mut report)
            .unwrap()
    }

    /// The converted log ranges each exchange to the device's `Distance` (to 1 nm: the
    /// recovered clock offset is a float), across the counter's wrap too; the positions give
    /// the dataset's truth, the session column the height, and the one-sided view the row's
    /// own features.
    #[test]
    fn a_converted_row_ranges_to_the_devices_distance_with_its_truth_and_features() {
        let rows = rows();
        assert_eq!(rows.len(), 2);
        let c = outdoor_to_log(&rows);
        assert_eq!((c.exchanges, c.periods), (2, 1));
        let log = parse_log(&c.log_csv, "converted.csv").unwrap();
        let positions = parse_positions(&c.positions_csv, "positions.csv").unwrap();
        let x = twr_exchanges(&log, Some(&positions), &PairOptions::default()).unwrap();
        assert_eq!((x.report.ranged, x.report.without_features), (2, 2));
        for (e, r) in x.exchanges.iter().zip(&rows) {
            assert!((e.raw_range_m - 10.168694).abs() < 1e-9, "{} against the logged 10.168694", e.raw_range_m);
            assert_eq!(e.true_range_m, r.true_range_m);
            let v = e.one_sided_view().unwrap();
            assert_eq!(
                (v.i, v.j, v.features_a.clone(), v.features_c.clone()),
                (0, 1, r.features.to_vec(), r.features.to_vec())
            );
            assert_eq!((v.rx_level_a_dbm, v.fp_power_c_dbm), (r.rx_level_dbm, r.fp_level_dbm));
        }
        // R_a = 72 110 385 ticks whether or not the tag's counter wrapped.
        let ra = |e: &crate::log::LogExchange| e.stamps.response_rx.unwrap() - e.stamps.poll_tx.unwrap();
        assert_eq!((ra(&x.exchanges[0]), ra(&x.exchanges[1])), (72_110_385, 72_110_385));
        let groups = read_group_column(&c.log_csv, "converted.csv", "session").unwrap();
        assert!(groups.values().all(|g| g == "0.5"), "{groups:?}");
        assert_eq!(groups.len(), 4, "two rows per exchange");
    }
}
