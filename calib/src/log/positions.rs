//! Known positions for a warm start: `node,x_m,y_m,z_m`, or `period,node,x_m,y_m,z_m` for
//! nodes that move. A position is that of the node's reference antenna (the one whose stamps
//! range), so the reference range of a pair is the distance between two rows. Columns are
//! found by name; others are allowed (the simulator's nodes.csv is a positions file).

use super::LogError;
use std::collections::BTreeMap;
use std::path::Path;

/// Reference-antenna positions, static or per period.
#[derive(Clone, Debug, PartialEq)]
pub struct Positions {
    /// Where they came from.
    pub source: String,
    /// node → position, m (static rows).
    fixed: BTreeMap<usize, [f64; 3]>,
    /// (period, node) → position, m.
    per_period: BTreeMap<(u64, usize), [f64; 3]>,
}

impl Positions {
    /// Static positions of nodes 0, 1, … (reference antennas), m.
    pub fn fixed(source: &str, positions_m: &[[f64; 3]]) -> Self {
        Positions {
            source: source.into(),
            fixed: positions_m.iter().copied().enumerate().collect(),
            per_period: BTreeMap::new(),
        }
    }

    /// Node `node`'s position in `period`: the period's row if there is one, else its static
    /// row.
    pub fn at(&self, period: u64, node: usize) -> Option<[f64; 3]> {
        self.per_period.get(&(period, node)).or_else(|| self.fixed.get(&node)).copied()
    }

    /// Whether node `node` has a position in any period.
    pub fn knows(&self, node: usize) -> bool {
        self.fixed.contains_key(&node) || self.per_period.keys().any(|&(_, n)| n == node)
    }

    /// The reference range of nodes `i`, `j` in `period`, m.
    pub fn range_m(&self, period: u64, i: usize, j: usize) -> Option<f64> {
        let (a, b) = (self.at(period, i)?, self.at(period, j)?);
        let (dx, dy, dz) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
        // The same sum, in the same order, as the simulator's `(a - b).norm()`.
        Some((dx * dx + dy * dy + dz * dz).sqrt())
    }
}

/// Read a positions file.
///
/// Returns an error if it cannot be read or parsed (see [`parse_positions`]).
pub fn read_positions(path: &Path) -> Result<Positions, LogError> {
    let text = std::fs::read_to_string(path).map_err(|e| LogError::Io { path: path.to_path_buf(), source: e })?;
    parse_positions(&text, &path.display().to_string())
}

/// Parse a positions file's text; `source` names it in messages.
///
/// Returns an error naming file, line and column if `node`, `x_m`, `y_m` or `z_m` is missing
/// from the header, a field does not parse or is not finite, a line has another field count,
/// a node (or a node in a period) is given twice, or there is no data line.
pub fn parse_positions(text: &str, source: &str) -> Result<Positions, LogError> {
    let file = source.to_string();
    let mut lines = text.lines().enumerate().map(|(k, l)| (k + 1, l.trim_end_matches('\r'))).filter(|(_, l)| {
        let t = l.trim();
        !t.is_empty() && !t.starts_with('#')
    });
    let Some((header_line, header)) = lines.next() else {
        return Err(LogError::File { file, message: "no header line".into() });
    };
    let header: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |name: &'static str| {
        header.iter().position(|h| *h == name).ok_or(LogError::MissingColumn {
            file: file.clone(),
            line: header_line,
            column: name,
        })
    };
    let (node, x, y, z) = (col("node")?, col("x_m")?, col("y_m")?, col("z_m")?);
    let period = header.iter().position(|h| *h == "period");
    let mut out = Positions { source: file.clone(), fixed: BTreeMap::new(), per_period: BTreeMap::new() };
    for (n, line) in lines {
        let f = super::csv::fields(&file, n, line, &header)?;
        let field = |k: usize, message: String| super::csv::field_error(&file, n, &header, k, message);
        let num = |k: usize| {
            f[k].parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| field(k, format!("`{}` is not a finite number", f[k])))
        };
        let id: usize = f[node].parse().map_err(|_| field(node, format!("`{}` is not a node index", f[node])))?;
        let p = [num(x)?, num(y)?, num(z)?];
        let dup = match period.map(|k| (k, f[k])).filter(|(_, v)| !v.is_empty()) {
            Some((k, v)) => {
                let t: u64 = v.parse().map_err(|_| field(k, format!("`{v}` is not a period")))?;
                out.per_period.insert((t, id), p).is_some()
            }
            None => out.fixed.insert(id, p).is_some(),
        };
        if dup {
            return Err(field(node, format!("node {id} is given twice (for the same period)")));
        }
    }
    if out.fixed.is_empty() && out.per_period.is_empty() {
        return Err(LogError::File { file, message: "no data line after the header".into() });
    }
    Ok(out)
}
