//! A sweep's `[plot]`: each metric's mean over the seeds against one grid key, with its 95 %
//! interval as a band, one line per method, one chart per value of the optional other keys.
//!
//! ```toml
//! [plot]
//! x = "nodes.count"                # a grid key with numeric values
//! series = "nodes.placement.kind"  # optional: one chart per value (or a list of keys:
//!                                  # one chart per combination of their values)
//! metrics = ["ranging_rmse_m", "localization_rmse_m"]  # the default
//! methods = ["catoa", "oracle"]    # optional: these lines only (default: every method)
//! ```
//!
//! Charts are `<metric>.png`, or `<metric>-<series value>[-<value>...].png`, beside
//! aggregate.csv; a metric that no run reports (localization outside cold starts) gets none.

use crate::plot::{PlotError, Series, line_chart};
use crate::sweep::aggregate::{Aggregate, PointAggregate};
use plotters::style::RGBColor;
use serde::Deserialize;
use std::path::Path;

/// The metrics charted when `metrics` is not given.
const DEFAULT_METRICS: [&str; 2] = ["ranging_rmse_m", "localization_rmse_m"];

/// Method colours, the experiment charts' (raw grey, then red, orange, blue, green), then the
/// rest of the Tableau 10 palette.
const COLORS: [(u8, u8, u8); 10] = [
    (127, 127, 127),
    (214, 39, 40),
    (255, 127, 14),
    (31, 119, 180),
    (44, 160, 44),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (188, 189, 34),
    (23, 190, 207),
];

/// One grid key, or several.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum Keys {
    /// One key.
    One(String),
    /// Several keys.
    Many(Vec<String>),
}

/// `[plot]` as written in a sweep file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlotSpec {
    /// The grid key on the x axis (numeric values).
    pub x: String,
    /// Grid keys whose values (each combination of them) get their own chart.
    pub series: Option<Keys>,
    /// Metric families (`ranging_rmse_m`, `localization_rmse_m`): one line per method.
    pub metrics: Option<Vec<String>>,
    /// The methods drawn (every method when absent).
    pub methods: Option<Vec<String>>,
}

impl PlotSpec {
    /// The keys that split the charts, in order.
    pub fn series(&self) -> Vec<&str> {
        match &self.series {
            None => Vec::new(),
            Some(Keys::One(k)) => vec![k.as_str()],
            Some(Keys::Many(ks)) => ks.iter().map(String::as_str).collect(),
        }
    }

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
        let series = self.series();
        if let Some(s) =
            series.iter().enumerate().find(|(k, s)| !keys.contains(s) || **s == self.x || series[..*k].contains(s))
        {
            return Some((
                "series",
                format!("`{}` is not a grid key other than x, named once (the grid has: {})", s.1, keys.join(", ")),
            ));
        }
        if self.methods.as_ref().is_some_and(Vec::is_empty) {
            return Some(("methods", "name at least one method, or leave `methods` out".into()));
        }
        if let Some(other) = keys.iter().find(|k| **k != self.x && !series.contains(k)) {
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
    let keys = spec.series();
    let group_of =
        |p: &PointAggregate| -> Vec<Option<toml::Value>> { keys.iter().map(|k| p.values.get(*k).cloned()).collect() };
    let mut groups: Vec<Vec<Option<toml::Value>>> = Vec::new();
    for p in points {
        let g = group_of(p);
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    let drawn = |m: &str| spec.methods.as_ref().is_none_or(|ms| ms.iter().any(|x| x == m));
    for metric in spec.metrics() {
        let prefix = format!("{metric}.");
        for g in &groups {
            let mine: Vec<&PointAggregate> = points.iter().filter(|p| group_of(p) == *g).collect();
            let mut methods: Vec<&str> = Vec::new();
            for p in &mine {
                for m in p.metrics.keys().filter_map(|k| k.strip_prefix(&prefix)).filter(|m| drawn(m)) {
                    if !methods.contains(&m) {
                        methods.push(m);
                    }
                }
            }
            // The order written in `methods` (its first line grey), else first seen.
            if let Some(order) = &spec.methods {
                methods.sort_by_key(|m| order.iter().position(|o| o == m));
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
            let (file, title) = chart_names(name, &metric, &keys, g);
            line_chart(&dir.join(file), &title, &spec.x, &metric, &series)?;
        }
    }
    Ok(())
}

/// A chart's file name and title: `<metric>-<value>-….png`, the series keys' values named.
fn chart_names(name: &str, metric: &str, keys: &[&str], group: &[Option<toml::Value>]) -> (String, String) {
    let values: Vec<String> = group.iter().map(|v| v.as_ref().map(label).unwrap_or_default()).collect();
    if keys.is_empty() {
        return (format!("{metric}.png"), format!("{name}: {metric} (mean, 95 % interval)"));
    }
    // With several keys, a key's last segment names it (`nodes.placement.kind` as `kind`).
    let short = |k: &str| if keys.len() > 1 { k.rsplit('.').next().unwrap_or(k) } else { k }.to_string();
    let at: Vec<String> = keys.iter().zip(&values).map(|(k, v)| format!("{} = {v}", short(k))).collect();
    (format!("{metric}-{}.png", values.join("-")), format!("{name}: {metric}, {} (mean, 95 % interval)", at.join(", ")))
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
            series: series.map(|s| Keys::One(s.into())),
            metrics: metrics.map(|m| m.into_iter().map(Into::into).collect()),
            methods: None,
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

    #[test]
    fn a_list_of_series_keys_splits_charts_by_every_combination() {
        let mut axes = axes();
        axes.push(("radio.channel.nlos_probability".into(), vec![0.0.into(), 0.1.into()]));
        let two = |keys: &[&str]| PlotSpec {
            series: Some(Keys::Many(keys.iter().map(|k| k.to_string()).collect())),
            ..spec("nodes.count", None, None)
        };
        assert_eq!(two(&["nodes.placement.kind", "radio.channel.nlos_probability"]).check(&axes), None);
        // One key left out, named twice, or x itself: refused.
        assert_eq!(two(&["nodes.placement.kind"]).check(&axes).map(|e| e.0), Some("x"));
        assert_eq!(two(&["nodes.placement.kind", "nodes.placement.kind"]).check(&axes).map(|e| e.0), Some("series"));
        assert_eq!(two(&["nodes.count", "nodes.placement.kind"]).check(&axes).map(|e| e.0), Some("series"));
        let g = [Some(toml::Value::from("ring")), Some(toml::Value::from(0.1))];
        let (file, title) =
            chart_names("s", "ranging_rmse_m", &["nodes.placement.kind", "radio.channel.nlos_probability"], &g);
        assert_eq!(file, "ranging_rmse_m-ring-0.1.png");
        assert!(title.contains("kind = ring, nlos_probability = 0.1"), "{title}");
        let none = PlotSpec { methods: Some(Vec::new()), ..spec("nodes.count", Some("nodes.placement.kind"), None) };
        assert_eq!(none.check(&axes[..2]).map(|e| e.0), Some("methods"));
    }
}
