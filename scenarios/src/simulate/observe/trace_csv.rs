//! trace.csv: one row per (frame, receiving antenna), documented in scenarios/README.md: a
//! `catoa-log` (docs/catoa-log.md: v1 for SM-NR, v2 for two-way exchanges) with the
//! simulator's truth columns.

use super::Diag;
use sim_core::{Frame, Observer, RxRecord, TxTruth};
use std::io::Write;

/// trace.csv's header (scenarios/README.md documents each column).
pub const TRACE_HEADER: &str = "period,frame,kind,slot,tx_node,tx_antenna,tx_timestamp_ticks,tx_true_ps,tx_x_m,tx_y_m,tx_z_m,\
rx_node,rx_antenna,rx_timestamp_ticks,rx_true_ps,rx_x_m,rx_y_m,rx_z_m,\
fp_index,fp_ampl1,fp_ampl2,fp_ampl3,std_noise,max_noise,cir_pwr,rxpacc,rx_level_dbm,fp_level_dbm,\
los,rx_power_true_dbm,fp_snr_true_db,antenna_delay_error_s,detection_bias_s,detection_noise_s,\
pattern_delay_s,agc_delay_s,clock_offset_ppm";

/// Streams the trace to `out`. An I/O error stops writing and is kept for `finish`.
pub struct TraceCsv<W: Write> {
    out: W,
    error: Option<std::io::Error>,
    /// Rows written.
    pub rows: u64,
}

impl<W: Write> TraceCsv<W> {
    /// Write trace.csv to `out`: a `catoa-log` of `version` (calib::log: 1 for SM-NR, 2 for
    /// two-way exchanges) whose first line gives the receivers' PRF and the nodes' reference
    /// antenna.
    pub fn new(mut out: W, version: u32, prf: calib::features::Prf, reference_antenna: usize) -> Self {
        let mhz = match prf {
            calib::features::Prf::Mhz16 => 16,
            calib::features::Prf::Mhz64 => 64,
        };
        let comment = calib::log::header_comment(version, mhz, reference_antenna);
        let error = writeln!(out, "{comment}\n{TRACE_HEADER}").err();
        TraceCsv { out, error, rows: 0 }
    }

    /// Flush and return the writer, or the first I/O error.
    pub fn finish(mut self) -> std::io::Result<W> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.out.flush()?;
        Ok(self.out)
    }

    fn row(&mut self, frame: &Frame, tx: &TxTruth, r: &RxRecord<Diag>) -> std::io::Result<()> {
        let p = &tx.antenna_in_world;
        let q = &r.antenna_in_world;
        write!(
            self.out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},",
            frame.period,
            frame.id,
            frame.kind.name(),
            frame.kind.index(),
            frame.sender,
            tx.antenna,
            frame.tx_timestamp,
            tx.emission.as_ps(),
            p.x,
            p.y,
            p.z,
            r.receiver,
            r.antenna
        )?;
        if let Some(ts) = r.rx_timestamp {
            write!(self.out, "{ts}")?;
        }
        write!(self.out, ",{},{},{},{}", r.arrival.as_ps(), q.x, q.y, q.z)?;
        match &r.diagnostics {
            None => writeln!(self.out, ",,,,,,,,,,,,,,,,,,,"),
            Some(d) => {
                match &d.registers {
                    Some(g) => write!(
                        self.out,
                        ",{},{},{},{},{},{},{},{},{},{}",
                        g.fp_index,
                        g.fp_ampl1,
                        g.fp_ampl2,
                        g.fp_ampl3,
                        g.std_noise,
                        g.max_noise,
                        g.cir_pwr,
                        g.rxpacc,
                        d.rx_level_dbm,
                        d.fp_level_dbm
                    )?,
                    None => write!(self.out, ",,,,,,,,,,")?,
                }
                let t = &d.truth;
                let opt = |x: f64| if x.is_finite() { format!("{x:e}") } else { String::new() };
                writeln!(
                    self.out,
                    ",{},{},{},{},{},{},{},{},{}",
                    u8::from(t.los),
                    t.rx_power_dbm,
                    t.fp_snr_db,
                    opt(t.antenna_delay_error_s),
                    opt(t.detection_bias_s),
                    opt(t.detection_noise_s),
                    t.pattern_delay_s,
                    t.agc_delay_s,
                    opt(d.clock_offset_ratio * 1e6)
                )
            }
        }
    }
}

impl<W: Write> Observer<Diag> for TraceCsv<W> {
    fn on_frame(&mut self, frame: &Frame, tx: &TxTruth, receptions: &[RxRecord<Diag>]) {
        if self.error.is_some() {
            return;
        }
        for r in receptions {
            if let Err(e) = self.row(frame, tx, r) {
                self.error = Some(e);
                return;
            }
            self.rows += 1;
        }
    }
}
