//! Importer for the outdoor static UWB dataset layout (ADIP lab, Hanyang University;
//! "Comprehensive outdoor UWB dataset", Zenodo 10.5281/zenodo.15226105):
//! `height_<anchor height>cm/<horizontal distance>m.csv`, one single-sided TWR exchange per
//! row, the tag (initiator, node 0 here) at 1.00 m, the anchor (node 1) at the folder's height.
//!
//! Every row must parse completely: a row with a wrong number of fields, an empty field, a
//! field that is not a number (e.g. `12anchor_id: 12`), a non-finite value or a register
//! the features cannot use is skipped and counted by reason and file. Nothing is coerced.
//!
//! Assumption for the other side: each row carries the diagnostics of one reception only
//! (the initiator's, of the response). The CATOA pair model needs both ToAs' features; we
//! assume a reciprocal channel and equal receivers, so the responder's reception of the poll
//! is given the same features (`features_c = features_a`). Its noise is still modelled as
//! independent: only the channel, not the receiver noise, is taken as shared.

use crate::baselines::PairMeasurement;
use crate::features::{AntennaRegisters, FeatureSet, Prf, antenna_features, fp_level_dbm, rx_level_dbm};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The tag's antenna height, m (the dataset's analysis script).
pub const TAG_HEIGHT_M: f64 = 1.0;
/// The logs' PRF: the RSSI column equals eq. (4) with A = 121.74 dB, the 64 MHz constant.
pub const PRF: Prf = Prf::Mhz64;

/// The columns the importer reads, by header name (order in the file does not matter).
pub const COLUMNS: [&str; 21] = [
    "timestamp",
    "Transmission #",
    "Reception #",
    "maxNoise",
    "Distance",
    "Channel",
    "FirstPathAmp1",
    "FirstPathAmp2",
    "FirstPathAmp3",
    "Max Growth CIR",
    "Rx Preamble Count",
    "Standard Noise",
    "RSSI(dBm)",
    "RSSI_fp(dBm)",
    "rtd_init",
    "rtd_resp",
    "resp_rx_ts",
    "poll_tx_ts",
    "resp_tx_ts",
    "poll_rx_ts",
    "anchor_id",
];

/// One imported exchange.
#[derive(Clone, Debug, PartialEq)]
pub struct OutdoorRow {
    /// File, relative to the imported directory, and 1-based line.
    pub file: String,
    /// Its 1-based line.
    pub line: usize,
    /// The logger's timestamp, s.
    pub timestamp_s: f64,
    /// Anchor height from the folder name, m.
    pub anchor_height_m: f64,
    /// Horizontal distance from the file name, m.
    pub horizontal_m: f64,
    /// √(d_h² + (h_anchor − 1.00 m)²).
    pub true_range_m: f64,
    /// The device's own range (`Distance`), m.
    pub device_range_m: f64,
    /// CIR_PWR, RXPACC, FP_AMPL1–3, STD_NOISE, MAX_NOISE.
    pub registers: AntennaRegisters,
    /// Levels from the registers by the user manual's formulas, dBm.
    pub rx_level_dbm: f64,
    /// First-path level from the registers, dBm.
    pub fp_level_dbm: f64,
    /// The levels as logged, dBm.
    pub logged_rssi_dbm: f64,
    /// RSSI_fp as logged, dBm.
    pub logged_rssi_fp_dbm: f64,
    /// [P_R, P_F] (eqs. 4–5), by the same function as simulated frames.
    pub features: [f64; 2],
    /// The SS-TWR stamps as logged (the low 32 bits of the DW1000's 40-bit counter, stored
    /// signed), ticks: `poll_tx_ts`, `poll_rx_ts`, `resp_tx_ts`, `resp_rx_ts`.
    pub stamps_ticks: [i64; 4],
}

impl OutdoorRow {
    /// Device range − true range, m.
    pub fn error_m(&self) -> f64 {
        self.device_range_m - self.true_range_m
    }

    /// This row's features under `set` (`FeatureSet::Paper`: `features`).
    pub fn features_of(&self, set: FeatureSet) -> Vec<f64> {
        let mut out = vec![0.0; set.per_antenna()];
        // The importer keeps only rows whose registers give features and whose extra registers
        // are finite and ≥ 0, so for an imported row this cannot fail.
        match set.antenna(&self.registers, PRF, 0, &mut out) {
            Ok(()) => out,
            Err(_) => vec![f64::NAN; set.columns().len()],
        }
    }

    /// The calib view: tag = node 0, anchor = node 1, both ToAs with this row's features
    /// under `set` (the reciprocal-channel assumption above).
    pub fn measurement(&self, set: FeatureSet) -> PairMeasurement {
        let features = match set {
            FeatureSet::Paper => self.features.to_vec(),
            _ => self.features_of(set),
        };
        PairMeasurement {
            i: 0,
            j: 1,
            raw_range_m: self.device_range_m,
            features_a: features.clone(),
            features_c: features,
            fp_power_a_dbm: self.fp_level_dbm,
            fp_power_c_dbm: self.fp_level_dbm,
            rx_level_a_dbm: self.rx_level_dbm,
            rx_level_c_dbm: self.rx_level_dbm,
            true_range_m: self.true_range_m,
        }
    }
}

/// Why a row was skipped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum SkipReason {
    /// Not as many fields as the header (e.g. the `Distance Mean,…` summary lines at the end).
    FieldCount,
    /// A field is empty.
    EmptyField,
    /// A field is not a number (e.g. `12anchor_id: 12`: two fields glued together).
    NotANumber,
    /// A field is ±inf or NaN.
    NonFinite,
    /// A register the features need is not positive (e.g. STD_NOISE = 0).
    BadRegister,
    /// A timestamp is not a whole number of ticks within the 32 bits the logger keeps.
    BadStamp,
}

impl SkipReason {
    /// The name in skip reports.
    pub fn as_str(self) -> &'static str {
        match self {
            SkipReason::FieldCount => "field_count",
            SkipReason::EmptyField => "empty_field",
            SkipReason::NotANumber => "not_a_number",
            SkipReason::NonFinite => "non_finite",
            SkipReason::BadRegister => "bad_register",
            SkipReason::BadStamp => "bad_stamp",
        }
    }
}

/// What an import read and skipped.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ImportReport {
    /// CSV files read.
    pub files: usize,
    /// Files with a header and no data line.
    pub empty_files: Vec<String>,
    /// Data lines read (blank lines are not rows).
    pub rows_read: usize,
    /// Rows that became `OutdoorRow`s.
    pub rows_imported: usize,
    /// Skipped rows by reason.
    pub skipped: BTreeMap<String, usize>,
    /// Skipped rows by file, then reason.
    pub skipped_by_file: BTreeMap<String, BTreeMap<String, usize>>,
    /// Files in a height folder whose name is not `<metres>m.csv` (not read).
    pub ignored_files: Vec<String>,
}

impl ImportReport {
    fn skip(&mut self, file: &str, reason: SkipReason) {
        *self.skipped.entry(reason.as_str().into()).or_default() += 1;
        *self.skipped_by_file.entry(file.into()).or_default().entry(reason.as_str().into()).or_default() += 1;
    }

    /// Rows skipped, all reasons.
    pub fn skipped_total(&self) -> usize {
        self.skipped.values().sum()
    }
}

#[derive(Debug, thiserror::Error)]
/// Why a directory cannot be imported.
pub enum DatasetError {
    #[error("{path}")]
    /// A file or directory could not be read.
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    #[error(
        "{0}: not the outdoor-static layout: expected folders `height_<cm>cm/` holding `<m>m.csv` files (directly or one level down, e.g. LOS/)"
    )]
    /// The directory is not in the dataset's layout.
    NotTheLayout(PathBuf),
    #[error("{file}: header lacks the column `{column}` (is this the outdoor-static format?)")]
    /// A file's header lacks a needed column.
    MissingColumn {
        /// The file.
        file: PathBuf,
        /// The missing column.
        column: &'static str,
    },
}

/// `height_137.5cm` → 1.375 m.
fn height_of(name: &str) -> Option<f64> {
    let cm: f64 = name.strip_prefix("height_")?.strip_suffix("cm")?.parse().ok()?;
    (cm.is_finite() && cm >= 0.0).then_some(cm / 100.0)
}

/// `42m.csv` → 42 m.
fn distance_of(name: &str) -> Option<f64> {
    let m: f64 = name.strip_suffix("m.csv")?.parse().ok()?;
    (m.is_finite() && m > 0.0).then_some(m)
}

fn read_dir_sorted(dir: &Path) -> Result<Vec<PathBuf>, DatasetError> {
    let io = |source| DatasetError::Io { path: dir.to_path_buf(), source };
    let mut out: Vec<PathBuf> =
        std::fs::read_dir(dir).map_err(io)?.map(|e| e.map(|e| e.path())).collect::<Result<_, _>>().map_err(io)?;
    out.sort();
    Ok(out)
}

/// The height folders under `dir`: its own `height_*cm` children, or those one level down.
fn height_dirs(dir: &Path) -> Result<Vec<(PathBuf, f64)>, DatasetError> {
    let direct = |d: &Path| -> Result<Vec<(PathBuf, f64)>, DatasetError> {
        Ok(read_dir_sorted(d)?
            .into_iter()
            .filter(|p| p.is_dir())
            .filter_map(|p| p.file_name().and_then(|n| n.to_str()).and_then(height_of).map(|h| (p.clone(), h)))
            .collect())
    };
    let mut found = direct(dir)?;
    if found.is_empty() {
        for sub in read_dir_sorted(dir)?.into_iter().filter(|p| p.is_dir()) {
            found.extend(direct(&sub)?);
        }
    }
    if found.is_empty() {
        return Err(DatasetError::NotTheLayout(dir.to_path_buf()));
    }
    Ok(found)
}

/// Import every `height_<cm>cm/<m>m.csv` under `dir`, in path order.
pub fn import_dir(dir: &Path) -> Result<(Vec<OutdoorRow>, ImportReport), DatasetError> {
    if !dir.is_dir() {
        return Err(DatasetError::Io {
            path: dir.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "not a directory"),
        });
    }
    let mut report = ImportReport::default();
    let mut rows = Vec::new();
    let mut files = Vec::new();
    for (hdir, h) in height_dirs(dir)? {
        for f in read_dir_sorted(&hdir)?.into_iter().filter(|p| p.is_file()) {
            let rel = f.strip_prefix(dir).unwrap_or(&f).to_string_lossy().replace('\\', "/");
            match f.file_name().and_then(|n| n.to_str()).and_then(distance_of) {
                Some(d) => files.push((f, rel, h, d)),
                None => report.ignored_files.push(rel),
            }
        }
    }
    // Numeric order (2 m before 10 m), heights first.
    files.sort_by(|a, b| a.2.total_cmp(&b.2).then(a.3.total_cmp(&b.3)).then(a.1.cmp(&b.1)));
    if files.is_empty() {
        return Err(DatasetError::NotTheLayout(dir.to_path_buf()));
    }
    for (path, rel, h, d) in files {
        let bytes = std::fs::read(&path).map_err(|source| DatasetError::Io { path: path.clone(), source })?;
        let text = String::from_utf8_lossy(&bytes);
        rows.extend(parse_file(&text, &path, &rel, h, d, &mut report)?);
    }
    report.rows_imported = rows.len();
    Ok((rows, report))
}

/// Parse one file's text (`path` for errors, `rel` for the report and rows).
///
/// Returns an error if the header lacks a column the rows need; rows that cannot be used are
/// counted in `report` by reason.
pub fn parse_file(
    text: &str,
    path: &Path,
    rel: &str,
    anchor_height_m: f64,
    horizontal_m: f64,
    report: &mut ImportReport,
) -> Result<Vec<OutdoorRow>, DatasetError> {
    report.files += 1;
    let mut lines = text.lines().enumerate().map(|(k, l)| (k + 1, l.trim_end_matches('\r')));
    let Some((_, header)) = lines.next() else {
        // Not even a header: as empty as a header-only file.
        report.empty_files.push(rel.to_string());
        return Ok(Vec::new());
    };
    let header: Vec<&str> = header.trim_start_matches('\u{feff}').split(',').map(str::trim).collect();
    let at = Columns::locate(&header, path)?;
    let cell = Cell { rel, anchor_height_m, horizontal_m };
    let mut rows = Vec::new();
    let mut data_lines = 0;
    for (line, l) in lines.filter(|(_, l)| !l.trim().is_empty()) {
        data_lines += 1;
        report.rows_read += 1;
        match values(l, header.len()).and_then(|v| at.row(&v, &cell, line)) {
            Ok(row) => rows.push(row),
            Err(reason) => report.skip(rel, reason),
        }
    }
    if data_lines == 0 {
        report.empty_files.push(rel.to_string());
    }
    Ok(rows)
}

/// A row's fields as numbers, or why it cannot be read.
fn values(line: &str, columns: usize) -> Result<Vec<f64>, SkipReason> {
    let fields: Vec<&str> = line.split(',').map(str::trim).collect();
    if fields.len() != columns {
        return Err(SkipReason::FieldCount);
    }
    if fields.iter().any(|f| f.is_empty()) {
        return Err(SkipReason::EmptyField);
    }
    fields
        .iter()
        .map(|f| match f.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(_) => Err(SkipReason::NonFinite),
            Err(_) => Err(SkipReason::NotANumber),
        })
        .collect()
}

/// The file a row comes from: its path in the report, and its cell's geometry.
struct Cell<'a> {
    rel: &'a str,
    anchor_height_m: f64,
    horizontal_m: f64,
}

/// Where the fields the rows need sit in one file, looked up once.
struct Columns {
    timestamp: usize,
    max_noise: usize,
    distance: usize,
    fp: [usize; 3],
    cir_pwr: usize,
    rxpacc: usize,
    std_noise: usize,
    rssi: usize,
    rssi_fp: usize,
    stamps: [usize; 4],
}

impl Columns {
    /// Returns an error naming the first of [`COLUMNS`] the header lacks.
    fn locate(header: &[&str], path: &Path) -> Result<Self, DatasetError> {
        let col = |column: &'static str| {
            header
                .iter()
                .position(|h| *h == column)
                .ok_or(DatasetError::MissingColumn { file: path.to_path_buf(), column })
        };
        for column in COLUMNS {
            col(column)?;
        }
        Ok(Columns {
            timestamp: col("timestamp")?,
            max_noise: col("maxNoise")?,
            distance: col("Distance")?,
            fp: [col("FirstPathAmp1")?, col("FirstPathAmp2")?, col("FirstPathAmp3")?],
            cir_pwr: col("Max Growth CIR")?,
            rxpacc: col("Rx Preamble Count")?,
            std_noise: col("Standard Noise")?,
            rssi: col("RSSI(dBm)")?,
            rssi_fp: col("RSSI_fp(dBm)")?,
            stamps: [col("poll_tx_ts")?, col("poll_rx_ts")?, col("resp_tx_ts")?, col("resp_rx_ts")?],
        })
    }

    /// One row from its values, or why its registers cannot give the features.
    fn row(&self, v: &[f64], cell: &Cell<'_>, line: usize) -> Result<OutdoorRow, SkipReason> {
        let [fp1, fp2, fp3] = self.fp.map(|k| v[k]);
        let registers = AntennaRegisters {
            cir_pwr: v[self.cir_pwr],
            rxpacc: v[self.rxpacc],
            fp_ampl2: fp2,
            std_noise: v[self.std_noise],
            fp_ampl1: fp1,
            fp_ampl3: fp3,
            max_noise: v[self.max_noise],
        };
        let features = antenna_features(&registers, PRF, 0).map_err(|_| SkipReason::BadRegister)?;
        let fp_level = fp_level_dbm([fp1, fp2, fp3], registers.rxpacc, PRF);
        // The richer feature sets read FP_AMPL1, FP_AMPL3 and MAX_NOISE too (unsigned registers).
        if !fp_level.is_finite() || [fp1, fp3, registers.max_noise].iter().any(|x| *x < 0.0) {
            return Err(SkipReason::BadRegister);
        }
        let stamps = self.stamps.map(|k| v[k]);
        if stamps.iter().any(|t| t.fract() != 0.0 || t.abs() >= 2f64.powi(32)) {
            return Err(SkipReason::BadStamp);
        }
        let (h, d) = (cell.anchor_height_m, cell.horizontal_m);
        Ok(OutdoorRow {
            file: cell.rel.to_string(),
            line,
            timestamp_s: v[self.timestamp],
            anchor_height_m: h,
            horizontal_m: d,
            true_range_m: (d.powi(2) + (h - TAG_HEIGHT_M).powi(2)).sqrt(),
            device_range_m: v[self.distance],
            registers,
            rx_level_dbm: rx_level_dbm(registers.cir_pwr, registers.rxpacc, PRF),
            fp_level_dbm: fp_level,
            logged_rssi_dbm: v[self.rssi],
            logged_rssi_fp_dbm: v[self.rssi_fp],
            features,
            stamps_ticks: stamps.map(|t| t as i64),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "timestamp,Transmission #,Reception #,maxNoise,Distance,Channel,FirstPathAmp1,FirstPathAmp2,FirstPathAmp3,Max Growth CIR,Rx Preamble Count,Standard Noise,RSSI(dBm),RSSI_fp(dBm),rtd_init,rtd_resp,resp_rx_ts,poll_tx_ts,resp_tx_ts,poll_rx_ts,anchor_id";
    const GOOD: &str = "1723710245.75672,6653,6648,1331,10.168694,5,14305,15276,14270.0,6491.0,230.0,52.0,-79.68,-80.71,72110385.0,72106024.0,-881874723.0,-953985108.0,-1783889797.0,-1855995821.0,12.0";

    fn parse(text: &str) -> (Vec<OutdoorRow>, ImportReport) {
        let mut report = ImportReport::default();
        let rows = parse_file(text, Path::new("x.csv"), "x.csv", 0.5, 10.0, &mut report).unwrap();
        (rows, report)
    }

    #[test]
    fn non_finite_and_bad_registers_are_skipped_by_reason() {
        let inf = GOOD.replace("-79.68", "-inf");
        let zero_noise = GOOD.replace(",52.0,", ",0.0,");
        let text = format!("{HEADER}\n{GOOD}\n{inf}\n{zero_noise}\n\nDistance Mean,10.07\n");
        let (rows, report) = parse(&text);
        assert_eq!(rows.len(), 1);
        assert_eq!(report.rows_read, 4, "the blank line is not a row");
        assert_eq!(report.skipped["non_finite"], 1);
        assert_eq!(report.skipped["bad_register"], 1);
        assert_eq!(report.skipped["field_count"], 1);
        // Truth: tag at 1.00 m, anchor at 0.50 m, 10 m apart horizontally.
        assert!((rows[0].true_range_m - (100.0f64 + 0.25).sqrt()).abs() < 1e-12);
        assert_eq!(rows[0].line, 2);
    }

    #[test]
    fn a_zero_byte_file_is_listed_as_empty() {
        let (rows, report) = parse("");
        assert!(rows.is_empty());
        assert_eq!((report.files, report.rows_read, report.empty_files.len()), (1, 0, 1));
    }

    #[test]
    fn a_file_without_a_needed_column_is_an_error() {
        let mut report = ImportReport::default();
        let text = format!("{}\n{GOOD}\n", HEADER.replace("Standard Noise", "Std Noise"));
        let e = parse_file(&text, Path::new("d/x.csv"), "x.csv", 0.5, 10.0, &mut report).unwrap_err();
        assert!(e.to_string().contains("d/x.csv") && e.to_string().contains("Standard Noise"), "{e}");
    }

    #[test]
    fn names_of_the_layout() {
        assert_eq!(height_of("height_137.5cm"), Some(1.375));
        assert_eq!(height_of("height_x"), None);
        assert_eq!(distance_of("42m.csv"), Some(42.0));
        assert_eq!(distance_of("notes.csv"), None);
    }
}
