//! An experiment's figures: the CDF and histogram of each method's ranging error (the paper's
//! Fig. 7), the tracked nodes' position error, and catoa-online's o error.

use crate::experiment::MethodResult;
use crate::experiment::tracking::Track;
use crate::plot::{PlotError, Series, line_chart};
use crate::simulate::summary::OnlineCurve;
use plotters::style::RGBColor;
use std::path::Path;

const COLORS: [(u8, u8, u8); 5] = [(127, 127, 127), (214, 39, 40), (255, 127, 14), (31, 119, 180), (44, 160, 44)];

fn color(k: usize) -> RGBColor {
    let (r, g, b) = COLORS[k % COLORS.len()];
    RGBColor(r, g, b)
}

/// cdf.png: each method's CDF of |ranging error| at the percentiles.
pub(super) fn cdf(path: &Path, name: &str, methods: &[MethodResult]) -> Result<(), PlotError> {
    let series: Vec<Series<'_>> = methods
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let mut abs: Vec<f64> = m.errors_m.iter().map(|e| e.abs()).collect();
            abs.sort_by(f64::total_cmp);
            let points = (0..=100)
                .map(|q| (calib::metrics::quantile_sorted(&abs, q as f64 / 100.0), q as f64 / 100.0))
                .collect();
            Series { name: &m.name, points, band: Vec::new(), color: color(k), markers: false }
        })
        .collect();
    let title = format!("{name}: CDF of |ranging error|");
    line_chart(path, &title, "|error| (m)", "fraction of test pairs", &series)
}

/// histogram.png: each method's error density, over the central 98 % of all methods' errors
/// in 60 bins.
pub(super) fn histogram(path: &Path, name: &str, methods: &[MethodResult]) -> Result<(), PlotError> {
    let mut all: Vec<f64> = methods.iter().flat_map(|m| m.errors_m.iter().copied()).collect();
    all.sort_by(f64::total_cmp);
    let (lo, hi) = (calib::metrics::quantile_sorted(&all, 0.01), calib::metrics::quantile_sorted(&all, 0.99));
    let bins = 60;
    let width = ((hi - lo) / bins as f64).max(1e-9);
    let series: Vec<Series<'_>> = methods
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let mut counts = vec![0usize; bins];
            for e in &m.errors_m {
                let b = ((e - lo) / width).floor();
                if b >= 0.0 && (b as usize) < bins {
                    counts[b as usize] += 1;
                }
            }
            let n = m.errors_m.len().max(1) as f64;
            let points = counts
                .iter()
                .enumerate()
                .map(|(b, c)| (lo + (b as f64 + 0.5) * width, *c as f64 / n / width))
                .collect();
            Series { name: &m.name, points, band: Vec::new(), color: color(k), markers: false }
        })
        .collect();
    line_chart(path, &format!("{name}: ranging error"), "error (m)", "density (1/m)", &series)
}

/// tracking.png: per method, the RMS over the tracked nodes of the horizontal position error
/// at each test period.
pub(super) fn tracking(path: &Path, name: &str, tracks: &[Track]) -> Result<(), PlotError> {
    let series: Vec<Series<'_>> = tracks
        .iter()
        .enumerate()
        .map(|(k, t)| {
            let mut per: std::collections::BTreeMap<u64, (f64, f64)> = Default::default();
            for p in &t.points {
                let e = per.entry(p.period).or_default();
                e.0 += (p.position_m[0] - p.truth_m[0]).powi(2) + (p.position_m[1] - p.truth_m[1]).powi(2);
                e.1 += 1.0;
            }
            let points = per.iter().map(|(p, (sq, n))| (*p as f64, (sq / n).sqrt())).collect();
            Series { name: &t.summary.name, points, band: Vec::new(), color: color(k), markers: false }
        })
        .collect();
    let title = format!("{name}: position error of the tracked nodes (RMS over nodes)");
    line_chart(path, &title, "test period", "m", &series)
}

/// online.png: catoa-online's o error and its standard error against the periods used.
pub(super) fn online(path: &Path, name: &str, online: &OnlineCurve) -> Result<(), PlotError> {
    let at = |values: &[f64]| online.periods.iter().zip(values).map(|(p, v)| (*p as f64, *v)).collect();
    let series = [
        Series {
            name: "o error (RMS over nodes)",
            points: at(&online.offsets_error_ns),
            band: Vec::new(),
            color: color(3),
            markers: true,
        },
        Series {
            name: "its standard error (mean over nodes)",
            points: at(&online.offsets_std_ns),
            band: Vec::new(),
            color: color(0),
            markers: true,
        },
    ];
    let title = format!("{name}: catoa-online, o against the o of the true positions");
    line_chart(path, &title, "periods used (training, then test)", "ns", &series)
}
