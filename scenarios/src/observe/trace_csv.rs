//! trace.csv: one row per (frame, receiving antenna), documented in scenarios/README.md.

use sim_core::{Frame, Observer, RxRecord, TxTruth};
use std::io::Write;

pub const TRACE_HEADER: &str = "period,frame,kind,slot,tx_node,tx_antenna,tx_timestamp_ticks,tx_true_ps,tx_x_m,tx_y_m,tx_z_m,\
rx_node,rx_antenna,rx_timestamp_ticks,rx_true_ps,rx_x_m,rx_y_m,rx_z_m";

/// Streams the trace to `out`. An I/O error stops writing and is kept for `finish`.
pub struct TraceCsv<W: Write> {
    out: W,
    error: Option<std::io::Error>,
    pub rows: u64,
}

impl<W: Write> TraceCsv<W> {
    pub fn new(mut out: W) -> Self {
        let error = writeln!(out, "{TRACE_HEADER}").err();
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

    fn row(&mut self, frame: &Frame, tx: &TxTruth, r: &RxRecord) -> std::io::Result<()> {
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
        writeln!(self.out, ",{},{},{},{}", r.arrival.as_ps(), q.x, q.y, q.z)
    }
}

impl<W: Write> Observer for TraceCsv<W> {
    fn on_frame(&mut self, frame: &Frame, tx: &TxTruth, receptions: &[RxRecord]) {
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
