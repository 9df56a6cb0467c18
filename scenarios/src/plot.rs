//! PNG line charts with plotters, text in an embedded DejaVu Sans (no system fonts needed).

use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

#[derive(Debug, thiserror::Error)]
#[error("{path}: cannot draw the chart: {message}")]
/// A chart that could not be drawn.
pub struct PlotError {
    /// The file.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

/// One curve: points, an optional ±band around them, a colour.
pub struct Series<'a> {
    /// Legend label.
    pub name: &'a str,
    /// (x, y).
    pub points: Vec<(f64, f64)>,
    /// (x, low, high) for a shaded band.
    pub band: Vec<(f64, f64, f64)>,
    /// Colour.
    pub color: RGBColor,
    /// Draw markers at the points as well as the line.
    pub markers: bool,
}

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        // A failure leaves plotters without a font: text is skipped, the chart still draws.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    });
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if lo.is_finite() && hi > lo {
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    } else {
        (0.0, 1.0)
    }
}

/// Draw `series` to a 1000 × 640 PNG at `path`.
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
) -> Result<(), PlotError> {
    register_font();
    let err = |e: &dyn std::fmt::Display| PlotError { path: path.display().to_string(), message: e.to_string() };
    // Drawn to a hidden sibling, then written whole over `path` (never a half-drawn PNG).
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let drawing = dir.join(format!(".{}.drawing.png", path.file_name().unwrap_or_default().to_string_lossy()));
    let drawn = draw(&drawing, title, x_label, y_label, series).map_err(|e| err(&e));
    let bytes = drawn.and_then(|()| std::fs::read(&drawing).map_err(|e| err(&e)));
    let _ = std::fs::remove_file(&drawing);
    crate::staged::write_file(path, &bytes?).map_err(|(p, e)| err(&format!("{}: {e}", p.display())))
}

fn draw(path: &Path, title: &str, x_label: &str, y_label: &str, series: &[Series<'_>]) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let xs = series.iter().flat_map(|s| s.points.iter().map(|p| p.0).chain(s.band.iter().map(|b| b.0)));
    let ys = series.iter().flat_map(|s| s.points.iter().map(|p| p.1).chain(s.band.iter().flat_map(|b| [b.1, b.2])));
    let (x0, x1) = range(xs);
    let (y0, y1) = range(ys);
    let root = BitMapBackend::new(path, (1000, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .draw()
        .map_err(|e| err(&e))?;
    for s in series {
        if !s.band.is_empty() {
            let mut polygon: Vec<(f64, f64)> = s.band.iter().map(|b| (b.0, b.2)).collect();
            polygon.extend(s.band.iter().rev().map(|b| (b.0, b.1)));
            chart.draw_series(std::iter::once(Polygon::new(polygon, s.color.mix(0.18)))).map_err(|e| err(&e))?;
        }
        let color = s.color;
        chart
            .draw_series(LineSeries::new(s.points.iter().copied(), color.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(s.name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        if s.markers {
            chart.draw_series(s.points.iter().map(|&p| Circle::new(p, 3, color.filled()))).map_err(|e| err(&e))?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
