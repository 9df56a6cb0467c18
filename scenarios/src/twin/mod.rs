//! Real DW1000 logs and their twins: runs written in the outdoor dataset's layout
//! (`outdoor_log`), real against twin (`compare`), the twin's constants fitted to real logs
//! (`fit`), and the grouped cross-validation of a directory of logs (`real_data`) or of any
//! catoa-log (`log_eval`; the importer and the statistics are calib's).

pub mod compare;
pub mod fit;
pub mod log_eval;
pub mod outdoor_log;
pub mod real_data;
