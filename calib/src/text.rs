//! Error messages of bounded length: a message lists at most a few items and counts the
//! rest, so a log with a million bad nodes still gives one short line.

use std::fmt::Display;

/// Items listed in a message before the rest are counted.
pub const LISTED: usize = 10;

/// The first [`LISTED`] items joined by `, `, then `… and N more` when there are more.
///
/// ```
/// assert_eq!(calib::text::bounded_list(1..=3), "1, 2, 3");
/// assert_eq!(calib::text::bounded_list(0..1_000_000), "0, 1, 2, 3, 4, 5, 6, 7, 8, 9, … and 999990 more");
/// ```
pub fn bounded_list<T: Display>(items: impl IntoIterator<Item = T>) -> String {
    let mut out = String::new();
    let mut more = 0usize;
    for (k, item) in items.into_iter().enumerate() {
        if k < LISTED {
            if k > 0 {
                out.push_str(", ");
            }
            out.push_str(&item.to_string());
        } else {
            more += 1;
        }
    }
    if more > 0 {
        out.push_str(&format!(", … and {more} more"));
    }
    out
}

/// The first [`LISTED`] items one per line (indented as a continuation), then `… and N
/// more` when there are more.
pub fn bounded_lines<T: Display>(items: impl IntoIterator<Item = T>) -> String {
    let mut lines: Vec<String> = Vec::new();
    let mut more = 0usize;
    for item in items {
        match lines.len() < LISTED {
            true => lines.push(item.to_string()),
            false => more += 1,
        }
    }
    if more > 0 {
        lines.push(format!("… and {more} more"));
    }
    lines.join("\n  ")
}
