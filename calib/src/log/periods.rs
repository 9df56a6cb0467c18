//! Which periods of a log a step takes.

use super::{Log, LogError};

/// Which periods of a log a step takes: `start..end` (end excluded); all by default.
///
/// ```
/// use calib::log::PeriodRange;
/// let r = PeriodRange::parse("10..20").unwrap();
/// assert!(r.contains(10) && r.contains(19) && !r.contains(20));
/// assert!(PeriodRange::parse("20..10").is_err());
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PeriodRange {
    /// First period taken.
    pub start: Option<u64>,
    /// First period not taken.
    pub end: Option<u64>,
}

impl PeriodRange {
    /// Parse `A..B`, `A..` or `..B`.
    ///
    /// Returns an error naming the text if it is none of these or A ≥ B.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = || format!("`{text}`: expected A..B, A.. or ..B (period numbers, B excluded)");
        let (a, b) = text.split_once("..").ok_or_else(bad)?;
        let num = |v: &str| if v.is_empty() { Ok(None) } else { v.parse::<u64>().map(Some).map_err(|_| bad()) };
        let r = PeriodRange { start: num(a)?, end: num(b)? };
        match (r.start, r.end) {
            (Some(a), Some(b)) if a >= b => Err(bad()),
            _ => Ok(r),
        }
    }

    /// Whether `period` is taken.
    pub fn contains(&self, period: u64) -> bool {
        self.start.is_none_or(|a| period >= a) && self.end.is_none_or(|b| period < b)
    }
}

impl std::fmt::Display for PeriodRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let show = |v: Option<u64>| v.map_or(String::new(), |v| v.to_string());
        write!(f, "{}..{}", show(self.start), show(self.end))
    }
}

impl Log {
    /// Whether the log has SM-NR rows.
    pub fn has_smnr(&self) -> bool {
        self.rows.iter().any(|r| r.kind == super::LogFrameKind::Smnr)
    }

    /// Whether the log has two-way rows (poll, response, final).
    pub fn has_two_way(&self) -> bool {
        self.rows.iter().any(|r| r.kind != super::LogFrameKind::Smnr)
    }

    /// Keep only the rows of the periods `periods` takes.
    ///
    /// Returns an error naming the file if no row is left.
    pub fn keep_periods(&mut self, periods: PeriodRange) -> Result<(), LogError> {
        self.rows.retain(|r| periods.contains(r.period));
        if self.rows.is_empty() {
            return Err(LogError::File {
                file: self.source.clone(),
                message: format!("no row in the periods {periods}"),
            });
        }
        Ok(())
    }
}
