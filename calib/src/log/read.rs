//! Reading a `catoa-log` v1 file: header comment, columns by name, one typed row per line.
//!
//! Policy (docs/catoa-log.md): what makes the file unreadable as a whole (a missing column, a
//! field that is not what its column holds, a line with another field count) is an error
//! naming file, line and column, and nothing is returned. What a real log legitimately holds
//! (lost receptions, receptions without diagnostics, TX-only rows) is data, counted in
//! [`LogReport`]. Nothing is coerced: an empty field is `None` only where the format allows it.

use super::{LOG_FORMAT, LOG_VERSION, Log, LogError};
use crate::features::Prf;
use std::collections::BTreeMap;
use std::path::Path;

/// What kind of frame a row is about (the `kind` column; `slot` is its index).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum LogFrameKind {
    /// SM-NR, transmitted in slot `slot`.
    Smnr,
    /// DS-TWR / SS-TWR poll of exchange `slot`.
    Poll,
    /// Its response.
    Response,
    /// DS-TWR final.
    Final,
}

impl LogFrameKind {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "smnr" => LogFrameKind::Smnr,
            "poll" => LogFrameKind::Poll,
            "response" => LogFrameKind::Response,
            "final" => LogFrameKind::Final,
            _ => return None,
        })
    }
}

/// One reception's DW1000 diagnostic registers, as logged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LogRegisters {
    /// FP_INDEX (10.6 fixed point, as the register holds it); `None` when the logger did not
    /// keep it (no feature reads it).
    pub fp_index: Option<f64>,
    /// FP_AMPL1.
    pub fp_ampl1: f64,
    /// FP_AMPL2.
    pub fp_ampl2: f64,
    /// FP_AMPL3.
    pub fp_ampl3: f64,
    /// STD_NOISE.
    pub std_noise: f64,
    /// MAX_NOISE.
    pub max_noise: f64,
    /// CIR_PWR.
    pub cir_pwr: f64,
    /// RXPACC.
    pub rxpacc: f64,
}

impl LogRegisters {
    /// The registers the model's features need.
    pub fn antenna_registers(&self) -> crate::features::AntennaRegisters {
        crate::features::AntennaRegisters {
            cir_pwr: self.cir_pwr,
            rxpacc: self.rxpacc,
            fp_ampl2: self.fp_ampl2,
            std_noise: self.std_noise,
            fp_ampl1: self.fp_ampl1,
            fp_ampl3: self.fp_ampl3,
            max_noise: self.max_noise,
        }
    }
}

/// One line of a log.
#[derive(Clone, Debug, PartialEq)]
pub struct LogRow {
    /// The line in the file (1-based).
    pub line: usize,
    /// Period (SM-NR) or round of exchanges.
    pub period: u64,
    /// Frame id.
    pub frame: u64,
    /// Kind of frame.
    pub kind: LogFrameKind,
    /// SM-NR slot or TWR exchange index.
    pub slot: usize,
    /// The sender.
    pub tx_node: usize,
    /// The sender's antenna.
    pub tx_antenna: usize,
    /// The sender's TX stamp, ticks (40-bit), if this row knows it.
    pub tx_timestamp_ticks: Option<u64>,
    /// The receiver and its antenna; `None` on a TX-only row.
    pub rx: Option<(usize, usize)>,
    /// The receiver's stamp, ticks; `None` if the antenna lost the frame.
    pub rx_timestamp_ticks: Option<u64>,
    /// Diagnostics; `None` if the radio reported none.
    pub registers: Option<LogRegisters>,
    /// v2's optional `clock_offset_ppm`: the sender's clock rate over the receiver's, less
    /// one, in ppm, as the receiver's carrier integrator measured it (SS-TWR's correction).
    pub clock_offset_ppm: Option<f64>,
}

/// What a read found, beside the rows.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct LogReport {
    /// Data lines (comments and blank lines are not rows).
    pub rows: usize,
    /// Rows with a reception stamp.
    pub received: usize,
    /// Receptions the antenna lost (empty `rx_timestamp_ticks`).
    pub lost: usize,
    /// Received rows without diagnostics.
    pub without_diagnostics: usize,
    /// TX-only rows (empty `rx_node`).
    pub tx_only: usize,
    /// Rows per frame kind.
    pub by_kind: BTreeMap<String, usize>,
    /// Columns read by nobody (truth columns of a simulated trace, a user's extras).
    pub unused_columns: Vec<String>,
}

const REQUIRED: [&str; 10] = [
    "period",
    "frame",
    "kind",
    "slot",
    "tx_node",
    "tx_antenna",
    "tx_timestamp_ticks",
    "rx_node",
    "rx_antenna",
    "rx_timestamp_ticks",
];
const REGISTERS: [&str; 8] =
    ["fp_index", "fp_ampl1", "fp_ampl2", "fp_ampl3", "std_noise", "max_noise", "cir_pwr", "rxpacc"];

/// Read a log file.
///
/// Returns an error if the file cannot be read or is not a valid `catoa-log` v1 (see
/// [`parse_log`]).
pub fn read_log(path: &Path) -> Result<Log, LogError> {
    let text = std::fs::read_to_string(path).map_err(|e| LogError::Io { path: path.to_path_buf(), source: e })?;
    parse_log(&text, &path.display().to_string())
}

/// What the comment lines before the header say.
#[derive(Default)]
struct HeaderComment {
    prf: Option<(Prf, usize)>,
    reference_antenna: Option<usize>,
}

fn prf_of(mhz: &str) -> Option<Prf> {
    match mhz {
        "16" => Some(Prf::Mhz16),
        "64" => Some(Prf::Mhz64),
        _ => None,
    }
}

/// `# catoa-log v1 prf_mhz=64 reference_antenna=0`; other comments are free text.
fn header_comment(line: &str, n: usize, file: &str, h: &mut HeaderComment) -> Result<(), LogError> {
    let body = line.trim_start_matches('#').trim();
    let mut words = body.split_whitespace();
    if words.next() != Some(LOG_FORMAT) {
        return Ok(());
    }
    let bad = |message: String| LogError::Line { file: file.into(), line: n, message };
    match words.next() {
        Some(v) if (1..=LOG_VERSION).any(|k| v == format!("v{k}")) => {}
        other => {
            return Err(bad(format!(
                "`{LOG_FORMAT}` version {} is not one this catoa reads (v1 to v{LOG_VERSION})",
                other.unwrap_or("(none)")
            )));
        }
    }
    for w in words {
        let Some((k, v)) = w.split_once('=') else {
            return Err(bad(format!("`{w}`: expected key=value")));
        };
        match k {
            "prf_mhz" => {
                let prf = prf_of(v).ok_or_else(|| bad(format!("prf_mhz = {v}: the DW1000 has 16 or 64")))?;
                h.prf = Some((prf, n));
            }
            "reference_antenna" => {
                h.reference_antenna =
                    Some(v.parse().map_err(|_| bad(format!("reference_antenna = {v}: not an antenna index")))?);
            }
            _ => return Err(bad(format!("unknown key `{k}` (known: prf_mhz, reference_antenna)"))),
        }
    }
    Ok(())
}

/// Parse a log's text; `source` names it in messages.
///
/// Returns an error naming file, line and column if a required column is missing, a field
/// is not what its column holds (a stamp that is not a non-negative integer, a kind that is
/// none of smnr/poll/response/final, a node id or antenna index above the limits, a register
/// that is not a finite number, a diagnostics group half filled), a line has another field
/// count than the header, the header comment is malformed or of another version, the PRF is
/// given nowhere or twice differently, or the log has no data line.
pub fn parse_log(text: &str, source: &str) -> Result<Log, LogError> {
    let file = source.to_string();
    let mut comment = HeaderComment::default();
    let mut lines = text.lines().enumerate().map(|(k, l)| (k + 1, l.trim_end_matches('\r')));
    let (header_line, header) = loop {
        match lines.next() {
            None => return Err(LogError::File { file, message: "no header line".into() }),
            Some((n, l)) if l.trim().starts_with('#') => header_comment(l, n, &file, &mut comment)?,
            Some((_, l)) if l.trim().is_empty() => {}
            Some((n, l)) => break (n, l.split(',').map(str::trim).collect::<Vec<&str>>()),
        }
    };
    let cols = Columns::find(&header, &file, header_line)?;
    let mut report = LogReport { unused_columns: cols.unused(&header), ..LogReport::default() };
    let mut rows = Vec::new();
    let mut prf = comment.prf.map(|(p, _)| p);
    for (n, line) in lines {
        if line.trim().is_empty() || line.trim_start().starts_with('#') {
            continue;
        }
        let f = super::csv::fields(&file, n, line, &header)?;
        let (row, row_prf) = cols.row(&f, &file, n, &header, prf)?;
        prf = row_prf.or(prf);
        report.count(&row, f[cols.required[2]]);
        rows.push(row);
    }
    finish(file, rows, prf, comment, report)
}

/// Where the columns are.
struct Columns {
    /// `REQUIRED`'s, in its order.
    required: Vec<usize>,
    /// `REGISTERS`', in its order.
    registers: Vec<usize>,
    /// The optional `prf_mhz`.
    prf: Option<usize>,
    /// The optional `clock_offset_ppm` (v2).
    clock_offset: Option<usize>,
}

impl Columns {
    /// Find every column by name in `header` (on line `line`).
    ///
    /// Returns an error naming the first required column missing.
    fn find(header: &[&str], file: &str, line: usize) -> Result<Self, LogError> {
        let col = |name: &'static str| {
            header.iter().position(|h| *h == name).ok_or(LogError::MissingColumn {
                file: file.into(),
                line,
                column: name,
            })
        };
        Ok(Columns {
            required: REQUIRED.iter().map(|c| col(c)).collect::<Result<_, _>>()?,
            registers: REGISTERS.iter().map(|c| col(c)).collect::<Result<_, _>>()?,
            prf: header.iter().position(|h| *h == "prf_mhz"),
            clock_offset: header.iter().position(|h| *h == "clock_offset_ppm"),
        })
    }

    /// The header's columns nobody reads.
    fn unused(&self, header: &[&str]) -> Vec<String> {
        let mut used: Vec<usize> = self.required.iter().chain(&self.registers).copied().collect();
        used.extend(self.prf);
        used.extend(self.clock_offset);
        header.iter().enumerate().filter(|(k, _)| !used.contains(k)).map(|(_, h)| h.to_string()).collect()
    }

    /// Line `n`'s row from its fields, and its PRF when the log has the column (`known`: the
    /// PRF given before).
    ///
    /// Returns an error naming the line and column of the first field that is not what its
    /// column holds, or of a PRF other than `known`.
    fn row(
        &self,
        f: &[&str],
        file: &str,
        n: usize,
        header: &[&str],
        known: Option<Prf>,
    ) -> Result<(LogRow, Option<Prf>), LogError> {
        let field = |k: usize, message: String| super::csv::field_error(file, n, header, k, message);
        let int = |k: usize| -> Result<Option<u64>, LogError> {
            let v = f[k];
            if v.is_empty() {
                return Ok(None);
            }
            v.parse::<u64>().map(Some).map_err(|_| field(k, format!("`{v}` is not a non-negative integer")))
        };
        let need = |k: usize| -> Result<u64, LogError> { int(k)?.ok_or_else(|| field(k, "empty".into())) };
        // Ids are bounded so that a mistyped one cannot make the per-node tables huge.
        let index = |k: usize, limit: usize, what: &str| -> Result<usize, LogError> {
            let v = need(k)?;
            usize::try_from(v)
                .ok()
                .filter(|&x| x < limit)
                .ok_or_else(|| field(k, format!("{v} is not a {what} (at most {}: docs/catoa-log.md)", limit - 1)))
        };
        let node = |k: usize| index(k, super::MAX_NODES, "node id");
        let antenna = |k: usize| index(k, super::MAX_ANTENNAS, "antenna index");
        let prf = match self.prf {
            Some(pc) => {
                let p = prf_of(f[pc]).ok_or_else(|| field(pc, format!("`{}`: the DW1000 has 16 or 64 MHz", f[pc])))?;
                if let Some(q) = known.filter(|q| *q != p) {
                    return Err(field(pc, format!("{p:?} differs from the PRF given before ({q:?})")));
                }
                Some(p)
            }
            None => None,
        };
        let req = &self.required;
        let kind = LogFrameKind::parse(f[req[2]])
            .ok_or_else(|| field(req[2], format!("`{}` is none of smnr, poll, response, final", f[req[2]])))?;
        let rx = if f[req[7]].is_empty() {
            if !f[req[8]].is_empty() || !f[req[9]].is_empty() {
                return Err(field(req[7], "empty while rx_antenna or rx_timestamp_ticks is given".into()));
            }
            None
        } else {
            Some((node(req[7])?, antenna(req[8])?))
        };
        let rx_timestamp_ticks = int(req[9])?;
        let registers = self.registers(f, &field)?;
        let clock_offset_ppm = match self.clock_offset.filter(|&k| !f[k].is_empty()) {
            Some(k) => Some(
                f[k].parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| field(k, format!("`{}` is not a finite number of ppm", f[k])))?,
            ),
            None => None,
        };
        let row = LogRow {
            line: n,
            period: need(req[0])?,
            frame: need(req[1])?,
            kind,
            slot: index(req[3], super::MAX_NODES + 1, "slot")?,
            tx_node: node(req[4])?,
            tx_antenna: antenna(req[5])?,
            tx_timestamp_ticks: int(req[6])?,
            rx,
            rx_timestamp_ticks,
            registers,
            clock_offset_ppm,
        };
        Ok((row, prf))
    }

    /// The diagnostics: the seven the features read, or none; `fp_index` beside them or empty.
    ///
    /// Returns an error naming the column of a register that is not a finite number, or of
    /// an empty one while others are given.
    fn registers(
        &self,
        f: &[&str],
        field: &dyn Fn(usize, String) -> LogError,
    ) -> Result<Option<LogRegisters>, LogError> {
        let regs = &self.registers;
        let number = |k: usize| {
            f[k].parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| field(k, format!("`{}` is not a finite number", f[k])))
        };
        let filled = regs[1..].iter().filter(|&&k| !f[k].is_empty()).count();
        match filled {
            0 if f[regs[0]].is_empty() => Ok(None),
            7 => {
                let mut v = [0.0; 7];
                for (slot, &k) in v.iter_mut().zip(&regs[1..]) {
                    *slot = number(k)?;
                }
                let fp_index = if f[regs[0]].is_empty() { None } else { Some(number(regs[0])?) };
                Ok(Some(LogRegisters {
                    fp_index,
                    fp_ampl1: v[0],
                    fp_ampl2: v[1],
                    fp_ampl3: v[2],
                    std_noise: v[3],
                    max_noise: v[4],
                    cir_pwr: v[5],
                    rxpacc: v[6],
                }))
            }
            _ => {
                let empty = regs[1..].iter().find(|&&k| f[k].is_empty()).copied().unwrap_or(regs[1]);
                Err(field(empty, format!("empty while {filled} of the 7 diagnostics the features read are given")))
            }
        }
    }
}

impl LogReport {
    /// Count one row (`kind` as written).
    fn count(&mut self, row: &LogRow, kind: &str) {
        self.rows += 1;
        *self.by_kind.entry(kind.to_string()).or_default() += 1;
        match (row.rx, row.rx_timestamp_ticks) {
            (None, _) => self.tx_only += 1,
            (Some(_), None) => self.lost += 1,
            (Some(_), Some(_)) => {
                self.received += 1;
                if row.registers.is_none() {
                    self.without_diagnostics += 1;
                }
            }
        }
    }
}

/// The log from its rows: nodes and antennas from the ids used.
///
/// Returns an error if there is no row or no PRF.
fn finish(
    file: String,
    rows: Vec<LogRow>,
    prf: Option<Prf>,
    comment: HeaderComment,
    report: LogReport,
) -> Result<Log, LogError> {
    if rows.is_empty() {
        return Err(LogError::File { file, message: "no data line after the header".into() });
    }
    let Some(prf) = prf else {
        return Err(LogError::File {
            file,
            message: format!(
                "the PRF is given nowhere: start the file with `# {LOG_FORMAT} v{LOG_VERSION} prf_mhz=64` (or 16), or add a prf_mhz column"
            ),
        });
    };
    let nodes = rows.iter().map(|r| r.tx_node.max(r.rx.map_or(0, |x| x.0)) + 1).max().unwrap_or(0);
    let mut antennas = vec![0usize; nodes];
    for r in &rows {
        antennas[r.tx_node] = antennas[r.tx_node].max(r.tx_antenna + 1);
        if let Some((node, a)) = r.rx {
            antennas[node] = antennas[node].max(a + 1);
        }
    }
    Ok(Log {
        source: file,
        prf,
        reference_antenna: comment.reference_antenna.unwrap_or(0),
        nodes,
        antennas,
        rows,
        report,
    })
}
