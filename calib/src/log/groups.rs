//! One column of a log read as each row's group (`catoa eval --group-by`): a session, a
//! height, a day. The reader of the rows ([`super::read_log`]) ignores columns it does not
//! know; this reads one of them, by the same CSV rules, for the rows the reader keeps.

use super::{Log, LogError, LogFrameKind};
use std::collections::BTreeMap;

/// The value of `column` on every data line of `text`, by line (1-based).
///
/// Returns an error naming the file if the header lacks the column, or naming the line if a
/// line has another field count than the header or the column is empty on it.
pub fn read_group_column(text: &str, source: &str, column: &str) -> Result<BTreeMap<usize, String>, LogError> {
    let mut lines = text.lines().enumerate().map(|(k, l)| (k + 1, l.trim_end_matches('\r')));
    let skip = |l: &str| l.trim().is_empty() || l.trim_start().starts_with('#');
    let Some((header_line, header)) = lines.find(|(_, l)| !skip(l)) else {
        return Err(LogError::File { file: source.into(), message: "no header line".into() });
    };
    let header: Vec<&str> = header.split(',').map(str::trim).collect();
    let Some(k) = header.iter().position(|h| *h == column) else {
        return Err(LogError::File {
            file: source.into(),
            message: format!("the header (line {header_line}) has no column `{column}` to group by"),
        });
    };
    let mut out = BTreeMap::new();
    for (n, line) in lines.filter(|(_, l)| !skip(l)) {
        let f = super::csv::fields(source, n, line, &header)?;
        if f[k].is_empty() {
            return Err(super::csv::field_error(source, n, &header, k, "empty: every row needs its group".into()));
        }
        out.insert(n, f[k].to_string());
    }
    Ok(out)
}

/// Where a row's measurement lives: an SM-NR period, or a two-way exchange (period, slot).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum GroupKey {
    /// Every SM-NR row of the period.
    Period(u64),
    /// Every row of the exchange.
    Exchange(u64, usize),
}

/// The group of every SM-NR period and every exchange of `log`, from its rows' values
/// (`by_line`, from [`read_group_column`] on the same text).
///
/// Returns an error naming the line and column of a row whose group differs from an earlier
/// row of its period or exchange, or of a row the column gave no value for.
pub fn groups_of(
    log: &Log,
    column: &str,
    by_line: &BTreeMap<usize, String>,
) -> Result<BTreeMap<GroupKey, String>, LogError> {
    let mut out: BTreeMap<GroupKey, (String, usize)> = BTreeMap::new();
    for r in &log.rows {
        let key = match r.kind {
            LogFrameKind::Smnr => GroupKey::Period(r.period),
            _ => GroupKey::Exchange(r.period, r.slot),
        };
        let field = |message: String| LogError::Field {
            file: log.source.clone(),
            line: r.line,
            column: column.to_string(),
            message,
        };
        let value = by_line.get(&r.line).ok_or_else(|| field("no value".into()))?;
        match out.get(&key) {
            Some((first, line)) if first != value => {
                let what = match key {
                    GroupKey::Period(p) => format!("period {p}"),
                    GroupKey::Exchange(p, s) => format!("period {p} exchange {s}"),
                };
                return Err(field(format!("`{value}` differs from `{first}` on line {line}, in the same {what}")));
            }
            Some(_) => {}
            None => {
                out.insert(key, (value.clone(), r.line));
            }
        }
    }
    Ok(out.into_iter().map(|(k, (v, _))| (k, v)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::parse_log;

    const HEAD: &str = "# catoa-log v2 prf_mhz=64\nperiod,frame,kind,slot,tx_node,tx_antenna,tx_timestamp_ticks,rx_node,rx_antenna,rx_timestamp_ticks,fp_index,fp_ampl1,fp_ampl2,fp_ampl3,std_noise,max_noise,cir_pwr,rxpacc,session\n";
    const REGS: &str = "47680,9000,9500,8800,60,900,400000,1000";

    /// Two exchanges of period 0 and one SM-NR period, with the sessions given.
    fn text(sessions: [&str; 5]) -> String {
        let [a, b, c, d, e] = sessions;
        format!(
            "{HEAD}0,0,poll,0,0,0,10000,1,0,50200,{REGS},{a}\n0,1,response,0,1,0,51200,0,0,11400,{REGS},{b}\n\
             # a comment line between rows\n0,2,poll,1,0,0,90000,1,0,130200,{REGS},{c}\n\
             1,3,smnr,0,0,0,1000000,1,0,2000640,{REGS},{d}\n1,4,smnr,1,1,0,2500000,0,0,1500640,{REGS},{e}\n"
        )
    }

    #[test]
    fn each_exchange_and_period_takes_its_rows_group() {
        let t = text(["day 1", "day 1", "day 2", "day 3", "day 3"]);
        let by_line = read_group_column(&t, "g.csv", "session").unwrap();
        assert_eq!(by_line.keys().copied().collect::<Vec<_>>(), vec![3, 4, 6, 7, 8], "comments are not rows");
        let g = groups_of(&parse_log(&t, "g.csv").unwrap(), "session", &by_line).unwrap();
        let want =
            [(GroupKey::Period(1), "day 3"), (GroupKey::Exchange(0, 0), "day 1"), (GroupKey::Exchange(0, 1), "day 2")];
        assert_eq!(g, want.iter().map(|(k, v)| (*k, v.to_string())).collect());
    }

    #[test]
    fn a_missing_column_an_empty_group_and_two_groups_in_one_exchange_are_refused() {
        let t = text(["a", "a", "b", "c", "c"]);
        let e = read_group_column(&t, "g.csv", "day").unwrap_err().to_string();
        assert_eq!(e, "g.csv: the header (line 2) has no column `day` to group by");
        let e = read_group_column(&text(["a", "", "b", "c", "c"]), "g.csv", "session").unwrap_err().to_string();
        assert_eq!(e, "g.csv:4: column `session`: empty: every row needs its group");
        let t = text(["a", "b", "b", "c", "c"]);
        let by_line = read_group_column(&t, "g.csv", "session").unwrap();
        let e = groups_of(&parse_log(&t, "g.csv").unwrap(), "session", &by_line).unwrap_err().to_string();
        assert_eq!(e, "g.csv:4: column `session`: `b` differs from `a` on line 3, in the same period 0 exchange 0");
        let t = text(["a", "a", "b", "c", "d"]);
        let by_line = read_group_column(&t, "g.csv", "session").unwrap();
        let e = groups_of(&parse_log(&t, "g.csv").unwrap(), "session", &by_line).unwrap_err().to_string();
        assert_eq!(e, "g.csv:8: column `session`: `d` differs from `c` on line 7, in the same period 1");
    }
}
