//! `catoa-log` (v1, and v2 with two-way exchanges): the one log format catoa trains,
//! calibrates and ranges from (docs/catoa-log.md).
//!
//! A CSV file, one row per (frame, receiving antenna), columns found by name in the header:
//!
//! - required: `period, frame, kind, slot, tx_node, tx_antenna, tx_timestamp_ticks, rx_node,
//!   rx_antenna, rx_timestamp_ticks` and the DW1000 diagnostics `fp_index, fp_ampl1, fp_ampl2,
//!   fp_ampl3, std_noise, max_noise, cir_pwr, rxpacc`;
//! - the PRF: a first line `# catoa-log v1 prf_mhz=64` (optionally `reference_antenna=K`), or a
//!   `prf_mhz` column;
//! - empty `rx_timestamp_ticks`: the antenna lost the frame; empty diagnostics: the radio gave
//!   none; empty `rx_node`: a TX-only row (firmware that logs its own transmissions apart);
//!   empty `tx_timestamp_ticks`: the receiver does not know it (another row of the frame does);
//! - any other column (the simulator's truth columns) is read by nobody and allowed.
//!
//! A simulated trace.csv is such a log. [`read_log`] parses one with a counted skip report;
//! [`smnr_pairs`] turns its SM-NR periods into the pair measurements every calibration method
//! takes; [`twr_exchanges`] ranges its SS-TWR and DS-TWR exchanges (v2); [`Positions`]
//! gives their reference ranges for a warm start.
//!
//! ```
//! use calib::log::{parse_log, smnr_pairs, PairOptions};
//! // Two nodes, one period: node 0 in slot 0, node 1 in slot 1, node 0 again in slot 2.
//! let text = "\
//! ## catoa-log v1 prf_mhz=64
//! period,frame,kind,slot,tx_node,tx_antenna,tx_timestamp_ticks,rx_node,rx_antenna,rx_timestamp_ticks,fp_index,fp_ampl1,fp_ampl2,fp_ampl3,std_noise,max_noise,cir_pwr,rxpacc
//! 0,0,smnr,0,0,0,1000000,1,0,2000640,47680,9000,9500,8800,60,900,400000,1000
//! 0,1,smnr,1,1,0,2500000,0,0,1500640,47680,9000,9500,8800,60,900,400000,1000
//! 0,2,smnr,2,0,0,3000000,1,0,4000640,47680,9000,9500,8800,60,900,400000,1000
//! ";
//! let log = parse_log(&text, "example.csv").unwrap();
//! assert_eq!((log.nodes, log.rows.len()), (2, 3));
//! let pairs = smnr_pairs(&log, None, &PairOptions::default()).unwrap();
//! assert_eq!(pairs.pairs.len(), 1);
//! // Node 1's skew (4 000 640 − 2 000 640) / (3 000 000 − 1 000 000) = 1; eq. (1):
//! // ½[(1 500 640 − 1 000 000) − (2 500 000 − 2 000 640)] = 640 ticks ≈ 10.0 ns ≈ 3.0 m.
//! assert!((pairs.pairs[0].measurement.raw_range_m - 3.0).abs() < 0.01);
//! ```

mod csv;
mod differences;
mod groups;
mod model_data;
mod pairs;
mod periods;
mod positions;
mod read;
mod twr;
#[cfg(feature = "train")]
mod warm;

pub use differences::{LogDifferences, smnr_differences};
pub use groups::{GroupKey, groups_of, read_group_column};
pub use model_data::{WarmStartError, common_antennas, model_exchanges, model_pairs};
pub use pairs::{LogPair, PairOptions, PairReport, SmnrPairs, smnr_pairs};
pub use periods::PeriodRange;
pub use positions::{Positions, parse_positions, read_positions};
pub use read::{LogFrameKind, LogRegisters, LogReport, LogRow, parse_log, read_log};
pub use twr::{LogExchange, TwrExchange, TwrExchanges, TwrForm, TwrReport, twr_exchanges};
#[cfg(feature = "train")]
pub use warm::{TrainedOn, train_warm};

use std::path::PathBuf;

/// The format name in a log's first line.
pub const LOG_FORMAT: &str = "catoa-log";
/// The newest version this reader reads (it reads every one before): v2 ranges the two-way
/// exchanges' rows and adds the optional `clock_offset_ppm`.
pub const LOG_VERSION: u32 = 2;

/// Node ids a log may use: `0..MAX_NODES` (a larger id is refused by line and column, so
/// that a mistyped one cannot make every per-node table a million entries long).
pub const MAX_NODES: usize = 4096;
/// Antenna indices a log may use: `0..MAX_ANTENNAS`.
pub const MAX_ANTENNAS: usize = 64;

/// The first line the simulator writes to a trace (and users may write to their logs):
/// `version` 1 for SM-NR alone, 2 for two-way exchanges.
pub fn header_comment(version: u32, prf_mhz: u32, reference_antenna: usize) -> String {
    format!("# {LOG_FORMAT} v{version} prf_mhz={prf_mhz} reference_antenna={reference_antenna}")
}

/// A log as read: its rows, what it says of itself, and what was skipped.
#[derive(Clone, Debug, PartialEq)]
pub struct Log {
    /// Where it came from (for messages).
    pub source: String,
    /// The receivers' PRF.
    pub prf: crate::features::Prf,
    /// The antenna whose stamps range (the header's `reference_antenna`, else 0).
    pub reference_antenna: usize,
    /// Nodes: one more than the highest node id in the log.
    pub nodes: usize,
    /// Antennas of each node: one more than the highest antenna it received on.
    pub antennas: Vec<usize>,
    /// The rows, in file order.
    pub rows: Vec<LogRow>,
    /// Lines read and skipped.
    pub report: LogReport,
}

/// Why a log or positions file cannot be used. Each names the file, and where it applies the
/// line (1-based, as an editor shows it) and the column.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("{}", path.display())]
    /// The file could not be read.
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    #[error("{file}: the header (line {line}) lacks the column `{column}`")]
    /// A required column is missing.
    MissingColumn {
        /// The file.
        file: String,
        /// The header's line.
        line: usize,
        /// The column.
        column: &'static str,
    },
    #[error("{file}:{line}: column `{column}`: {message}")]
    /// A field cannot be read.
    Field {
        /// The file.
        file: String,
        /// The line.
        line: usize,
        /// The column.
        column: String,
        /// What is wrong, with the value.
        message: String,
    },
    #[error("{file}:{line}: {message}")]
    /// A line as a whole cannot be read (field count, header comment, conflicting rows).
    Line {
        /// The file.
        file: String,
        /// The line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    #[error("{file}: {message}")]
    /// The file as a whole cannot be used (no rows, no PRF, nodes missing from positions).
    File {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
}

#[cfg(test)]
mod tests;
