//! Reading a scenario: TOML text → `--set` overrides → typed [`Scenario`] → validation.
//!
//! Every error names the file and the dotted key, with the line and column where the key is
//! in the file, or the `--set` argument that supplied it.

use crate::scenario::schema::Scenario;
use crate::scenario::validate::validate;
use std::path::{Path, PathBuf};
use toml::de::{DeTable, DeValue};

#[derive(Debug, thiserror::Error)]
/// Why a scenario cannot be loaded: each names the file (or argument), line and key.
pub enum ScenarioError {
    #[error("{file}: cannot read scenario")]
    /// The file cannot be read.
    Io {
        /// The file.
        file: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    #[error("{file}:{line}:{column}: TOML syntax error: {message}")]
    /// Not TOML.
    Syntax {
        /// The file.
        file: PathBuf,
        /// Its 1-based line.
        line: usize,
        /// Its 1-based column.
        column: usize,
        /// What is wrong.
        message: String,
    },
    #[error("{location}: key `{key}`: {message}")]
    /// A key with a wrong value or type.
    Invalid {
        /// File:line:column or `--set ARG`.
        location: String,
        /// The key.
        key: String,
        /// What is wrong.
        message: String,
    },
    #[error("{origin}: {message}")]
    /// A `--set` that cannot be applied.
    BadOverride {
        /// Where it came from.
        origin: String,
        /// What is wrong.
        message: String,
    },
}

/// One `--set key.path=value` override, value in TOML syntax.
#[derive(Clone, Debug, PartialEq)]
pub struct Override {
    /// Where the override came from, as errors name it: `--set ARG`, or a sweep file's line.
    pub origin: String,
    /// The dotted key, split.
    pub path: Vec<String>,
    /// The value.
    pub value: toml::Value,
}

impl Override {
    /// Parse `key.path=value`. Strings need TOML quotes: `name="x"`.
    pub fn parse(arg: &str) -> Result<Self, ScenarioError> {
        let bad =
            |message: &str| ScenarioError::BadOverride { origin: format!("--set {arg}"), message: message.to_string() };
        let (key, raw) = arg.split_once('=').ok_or_else(|| bad("expected key.path=value"))?;
        let path: Vec<String> = key.trim().split('.').map(|s| s.trim().to_string()).collect();
        if path.iter().any(String::is_empty) {
            return Err(bad("empty key segment"));
        }
        let doc: toml::Table = format!("v = {raw}")
            .parse()
            .map_err(|_| bad(&format!("`{raw}` is not a TOML value (strings need quotes, e.g. name=\"x\")")))?;
        let value = doc.get("v").cloned().ok_or_else(|| bad("missing value"))?;
        Ok(Override { origin: format!("--set {arg}"), path, value })
    }

    /// An override of the dotted key `path` from elsewhere (a sweep file); `origin` names it.
    pub fn at(origin: String, path: &str, value: toml::Value) -> Result<Self, ScenarioError> {
        let segments: Vec<String> = path.split('.').map(|s| s.trim().to_string()).collect();
        if segments.iter().any(String::is_empty) {
            return Err(ScenarioError::BadOverride { origin, message: format!("`{path}`: empty key segment") });
        }
        Ok(Override { origin, path: segments, value })
    }

    fn apply(&self, root: &mut toml::Table) -> Result<(), ScenarioError> {
        let mut doc = toml::Value::Table(std::mem::take(root));
        let result = set_in(&mut doc, &self.path, 0, &self.value);
        if let toml::Value::Table(t) = doc {
            *root = t;
        }
        result.map_err(|message| ScenarioError::BadOverride { origin: self.origin.clone(), message })
    }
}

/// Set `path[depth..]` under `node` to `value`, creating tables on the way.
fn set_in(node: &mut toml::Value, path: &[String], depth: usize, value: &toml::Value) -> Result<(), String> {
    let Some(seg) = path.get(depth) else {
        *node = value.clone();
        return Ok(());
    };
    let here = || path[..depth].join(".");
    let child = match node {
        toml::Value::Table(t) => t.entry(seg.clone()).or_insert_with(|| toml::Value::Table(Default::default())),
        toml::Value::Array(items) => {
            let len = items.len();
            let index: usize = seg.parse().map_err(|_| format!("`{}` is an array: use a numeric index", here()))?;
            items.get_mut(index).ok_or_else(|| format!("`{}` has {len} items, no index {index}", here()))?
        }
        _ => return Err(format!("`{}` is a value, not a table", here())),
    };
    set_in(child, path, depth + 1, value)
}

/// Where a key sits in the source text (1-based line and column).
struct Located {
    line: usize,
    column: usize,
}

fn line_col(text: &str, offset: usize) -> Located {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    Located { line, column }
}

/// Parse a serde_path_to_error path (`a.b[2].c`) into segments.
fn path_segments(path: &str) -> Vec<String> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let mut rest = part;
        if let Some(i) = rest.find('[') {
            if i > 0 {
                out.push(rest[..i].to_string());
            }
            rest = &rest[i..];
            while let Some(end) = rest.find(']') {
                out.push(rest[1..end].to_string());
                rest = &rest[end + 1..];
            }
        } else if !rest.is_empty() && rest != "?" {
            out.push(rest.to_string());
        }
    }
    out
}

/// Byte span of the deepest existing key along `segments` (the key for table entries, the
/// element for array items), and whether the whole path was found.
fn locate(root: &DeTable<'_>, segments: &[String]) -> Option<(std::ops::Range<usize>, bool)> {
    let mut found: Option<std::ops::Range<usize>> = None;
    let mut table = Some(root);
    let mut array: Option<&toml::de::DeArray<'_>> = None;
    for seg in segments {
        let value = if let Some(t) = table.take() {
            let (k, v) = t.iter().find(|(k, _)| k.get_ref().as_ref() == seg.as_str())?;
            found = Some(k.span());
            v
        } else if let Some(a) = array.take() {
            let item = a.get(seg.parse::<usize>().ok()?)?;
            found = Some(item.span());
            item
        } else {
            return found.map(|s| (s, false));
        };
        match value.get_ref() {
            DeValue::Table(t) => table = Some(t),
            DeValue::Array(a) => array = Some(a),
            _ => {}
        }
    }
    found.map(|s| (s, true))
}

/// Read, override and validate a scenario file.
pub fn load(file: &Path, overrides: &[Override]) -> Result<Scenario, ScenarioError> {
    let text =
        std::fs::read_to_string(file).map_err(|source| ScenarioError::Io { file: file.to_path_buf(), source })?;
    parse(&text, file, overrides)
}

/// `file:line:column` of the key at dotted `key` (a serde_path_to_error path) in `text`.
pub(crate) fn location_of(text: &str, spanned: &DeTable<'_>, file: &Path, key: &str) -> String {
    location_of_segments(text, spanned, file, &path_segments(key))
}

/// `file:line:column` of the key at TOML key `segments` (each one table key, dots and all).
pub(crate) fn location_of_segments(text: &str, spanned: &DeTable<'_>, file: &Path, segments: &[String]) -> String {
    match locate(spanned, segments) {
        Some((span, exact)) => {
            let at = line_col(text, span.start);
            let note = if exact { "" } else { " (in this table; the key itself is absent)" };
            format!("{}:{}:{}{note}", file.display(), at.line, at.column)
        }
        None => format!("{} (key absent, default used)", file.display()),
    }
}

/// Parse TOML text twice: with spans (for error locations) and as a plain table.
pub(crate) fn parse_toml<'t>(
    text: &'t str,
    file: &Path,
) -> Result<(toml::Spanned<DeTable<'t>>, toml::Table), ScenarioError> {
    let spanned = DeTable::parse(text).map_err(|e| {
        let at = line_col(text, e.span().map_or(0, |s| s.start));
        ScenarioError::Syntax {
            file: file.to_path_buf(),
            line: at.line,
            column: at.column,
            message: e.message().to_string(),
        }
    })?;
    let table: toml::Table = text.parse().map_err(|e: toml::de::Error| ScenarioError::Syntax {
        file: file.to_path_buf(),
        line: 1,
        column: 1,
        message: e.message().to_string(),
    })?;
    Ok((spanned, table))
}

/// Parse scenario text; `file` names it in errors.
pub fn parse(text: &str, file: &Path, overrides: &[Override]) -> Result<Scenario, ScenarioError> {
    let (spanned, mut table) = parse_toml(text, file)?;
    for o in overrides {
        o.apply(&mut table)?;
    }
    let invalid = |key: &str, message: String| -> ScenarioError {
        let segments = path_segments(key);
        // The last override that wrote at or above this key is responsible for it.
        if let Some(o) = overrides.iter().rev().find(|o| segments.starts_with(&o.path) || o.path.starts_with(&segments))
        {
            return ScenarioError::Invalid { location: o.origin.clone(), key: key.to_string(), message };
        }
        ScenarioError::Invalid {
            location: location_of(text, spanned.get_ref(), file, key),
            key: key.to_string(),
            message,
        }
    };
    let scenario: Scenario = serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
        let key = e.path().to_string();
        let message = e.inner().message().to_string();
        invalid(&key, message)
    })?;
    validate(&scenario).map_err(|v| invalid(&v.key, v.message))?;
    Ok(scenario)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_of_serde_paths() {
        assert_eq!(path_segments("nodes.motion[1].speed_mps"), ["nodes", "motion", "1", "speed_mps"]);
        assert_eq!(path_segments("seed"), ["seed"]);
        assert_eq!(path_segments("."), Vec::<String>::new());
    }

    #[test]
    fn line_and_column_are_one_based() {
        let text = "a = 1\nbb = 2\n";
        let at = line_col(text, text.find("bb").unwrap());
        assert_eq!((at.line, at.column), (2, 1));
    }
}
