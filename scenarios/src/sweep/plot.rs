//! A sweep's `[plot]`: each metric's mean over the seeds against one grid key, with its 95 %
//! interval as a band, one line per method, one chart per value of an optional second key.
//!
//! ```toml
//! [plot]
//! x = "nodes.count"                # a grid key with numeric values
//! series = "nodes.placement.kind"  # optional: one chart per value
//! metrics = ["ranging_rmse_m", "localization_rmse_m"]  # the default
//! ```
//!
//! Charts are `<metric>.png`, or `<metric>-<series value>.png`, beside aggregate.csv; a
//! metric that no run reports (localization outside cold starts) gets none.

use crate::plot::{PlotError, Series, line_chart};
use crate::sweep::aggregate::{Aggregate, PointAggregate};
use plotters::style::RGBColor;
use serde::Deserialize;
use std::path::Path;

/// The metrics charted when `metrics` is not given.
const DEFAULT_METRICS: [&str; 2] = ["ranging_rmse_m", "localization_rmse_m"];

/// Method colours, the experiment charts' (raw grey, then red, orange, blue, green).
const COLORS: [(u8, u8, u8); 5] = [(127, 127, 127), (214, 39, 40), (255, 127, 14), (31, 119, 180), (44, 160, 44)];

/// `[plot]` as written in a sweep file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlotSpec {
    /// The grid key on the x axis (numeric values).
    pub x: String,
    /// A grid key whose values each get their own chart.
    pub series: Option<String>,
    /// Metric families (`ranging_rmse_m`, `localization_rmse_m`): one line per method.
    pub metrics: Option<Vec<String>>,
}

impl PlotSpec {
    /// The metric families to chart.
    pub fn metrics(&self) -> Vec<String> {
        self.metrics.clone().unwrap_or_else(|| DEFAULT_METRICS.iter().map(|m| m.to_string()).collect())
    }

    /// Why this spec does not fit a grid of `axes` (key, values), as (the `plot` key at fault,
    /// message); `None` when it fits.
    pub fn check(&self, axes: &[(String, Vec<toml::Value>)]) -> Option<(&'static str, String)> {
        let keys: Vec<&str> = axes.iter().map(|a| a.0.as_str()).collect();
        let Some((_, xs)) = axes.iter().find(|a| a.0 == self.x) else {
            return Some(("x", format!("`{}` is not a grid key (the grid has: {})", self.x, keys.join(", "))));
        };
        if let Some(bad) = xs.iter().find(|v| as_f64(v).is_none()) {
            return Some(("x", format!("`{}` has the non-numeric value {bad}", self.x)));
        }
        if let Some(s) = &self.series
            && (!keys.contains(&s.as_str()) || *s == self.x)
        {
            return Some((
                "series",
                format!("`{s}` is not a grid key other than x (the grid has: {})", keys.join(", ")),
            ));
        }
        if let Some(other) = keys.iter().find(|k| **k != self.x && Some(**k) != self.series.as_deref()) {
            return Some((
                "x",
                format!("the grid key `{other}` is neither x nor series: a chart needs every other key fixed"),
            ));
        }
        match self.metrics() {
            m if m.is_empty() => Some(("metrics", "name at least one metric".into())),
            m => m
                .iter()
                .find(|m| !DEFAULT_METRICS.contains(&m.as_str()))
                .map(|bad| ("metrics", format!("unknown metric `{bad}` (known: {})", DEFAULT_METRICS.join(", ")))),
        }
    }
}

fn as_f64(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(f) => Some(*f),
        _ => None,
    }
}

/// A value as a file-name part: strings bare, others as TOML writes them.
fn label(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The `[plot]` of a sweep file's text, if it has one (the text was validated when loaded).
pub fn spec_of(sweep_text: &str) -> Option<PlotSpec> {
    let table: toml::Table = sweep_text.parse().ok()?;
    table.get("plot")?.clone().try_into().ok()
}

/// Draw the charts of `spec` from `points` into `dir`, titled after the sweep `name`.
///
/// Returns an error if a chart cannot be drawn or written.
pub fn draw(dir: &Path, name: &str, spec: &PlotSpec, points: &[PointAggregate]) -> Result<(), PlotError> {
    let mut groups: Vec<Option<toml::Value>> = Vec::new();
    for p in points {
        let g = spec.series.as_ref().and_then(|s| p.values.get(s).cloned());
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    for metric in spec.metrics() {
        let prefix = format!("{metric}.");
        for g in &groups {
            let mine: Vec<&PointAggregate> =
                points.iter().filter(|p| spec.series.as_ref().and_then(|s| p.values.get(s)) == g.as_ref()).collect();
            let mut methods: Vec<&str> = Vec::new();
            for p in &mine {
                for m in p.metrics.keys().filter_map(|k| k.strip_prefix(&prefix)) {
                    if !methods.contains(&m) {
                        methods.push(m);
                    }
                }
            }
            if methods.is_empty() {
                // No run reports this metric (localization RMSE outside cold starts).
                continue;
            }
            let series: Vec<Series<'_>> = methods
                .iter()
                .enumerate()
                .map(|(k, method)| {
                    let mut at: Vec<(f64, &Aggregate)> = mine
                        .iter()
                        .filter_map(|p| {
                            let x = p.values.get(&spec.x).and_then(as_f64)?;
                            Some((x, p.metrics.get(&format!("{prefix}{method}"))?))
                        })
                        .filter(|(_, a)| a.mean.is_finite())
                        .collect();
                    at.sort_by(|a, b| a.0.total_cmp(&b.0));
                    let (r, g, b) = COLORS[k % COLORS.len()];
                    Series {
                        name: method,
                        points: at.iter().map(|(x, a)| (*x, a.mean)).collect(),
                        band: at
                            .iter()
                            .filter(|(_, a)| a.ci95_low.is_finite())
                            .map(|(x, a)| (*x, a.ci95_low, a.ci95_high))
                            .collect(),
                        color: RGBColor(r, g, b),
                        markers: true,
                    }
                })
                .collect();
            let (file, title) = match (g, &spec.series) {
                (Some(v), Some(s)) => (
                    format!("{metric}-{}.png", label(v)),
                    format!("{name}: {metric}, {s} = {} (mean, 95 % interval)", label(v)),
                ),
                _ => (format!("{metric}.png"), format!("{name}: {metric} (mean, 95 % interval)")),
            };
            line_chart(&dir.join(file), &title, &spec.x, &metric, &series)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axes() -> Vec<(String, Vec<toml::Value>)> {
        vec![
            ("nodes.count".into(), vec![8.into(), 16.into()]),
            ("nodes.placement.kind".into(), vec!["grid".into(), "ring".into()]),
        ]
    }

    fn spec(x: &str, series: Option<&str>, metrics: Option<Vec<&str>>) -> PlotSpec {
        PlotSpec {
            x: x.into(),
            series: series.map(Into::into),
            metrics: metrics.map(|m| m.into_iter().map(Into::into).collect()),
        }
    }

    #[test]
    fn a_spec_must_name_grid_keys_and_known_metrics() {
        assert_eq!(spec("nodes.count", Some("nodes.placement.kind"), None).check(&axes()), None);
        assert_eq!(spec("seed", Some("nodes.placement.kind"), None).check(&axes()).map(|e| e.0), Some("x"));
        assert_eq!(spec("nodes.placement.kind", None, None).check(&axes()).map(|e| e.0), Some("x"));
        assert_eq!(spec("nodes.count", None, None).check(&axes()).map(|e| e.0), Some("x"));
        assert_eq!(spec("nodes.count", Some("nodes.count"), None).check(&axes()).map(|e| e.0), Some("series"));
        let bad = spec("nodes.count", Some("nodes.placement.kind"), Some(vec!["rmse"])).check(&axes());
        assert_eq!(bad.map(|e| e.0), Some("metrics"));
    }
}
