//! The CSV discipline both files share: fields split on commas and trimmed, a line with
//! another field count than the header refused, a field's error naming file, line and column.

use super::LogError;

/// A data line's fields.
///
/// Returns an error naming the line if it has another field count than the header.
pub(super) fn fields<'a>(file: &str, n: usize, line: &'a str, header: &[&str]) -> Result<Vec<&'a str>, LogError> {
    let f: Vec<&str> = line.split(',').map(str::trim).collect();
    if f.len() != header.len() {
        return Err(LogError::Line {
            file: file.into(),
            line: n,
            message: format!("{} fields, the header has {}", f.len(), header.len()),
        });
    }
    Ok(f)
}

/// The error of field `k` of line `n`.
pub(super) fn field_error(file: &str, n: usize, header: &[&str], k: usize, message: String) -> LogError {
    LogError::Field { file: file.into(), line: n, column: header[k].to_string(), message }
}
