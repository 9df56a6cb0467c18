//! `catoa dataset compare REAL TWIN`: real logs and a twin's logs of the same set-up, side by
//! side (calib::dataset::compare), split into the fitting heights and the held-out validation
//! heights. Writes OUT: summary.json, cells.csv, distances.csv and the plots
//! error-vs-distance.png, rssi-vs-distance.png, leading-edge-vs-distance.png and
//! by-height/height_<cm>cm.png.

use crate::plot::{PlotError, Series, line_chart};
use crate::twin::real_data::RealDataError;
use calib::dataset::compare::{BoundShares, Bounds, Ceiling, CellStats, Comparison, compare};
use calib::dataset::outdoor::{ImportReport, import_dir};
use plotters::style::RGBColor;
use serde::Serialize;
use std::fs;
use std::path::Path;

/// The anchor heights the twin's constants are fitted on (every other one of the 13, both
/// ends included); the other six are held out for validation.
pub const FITTING_HEIGHTS_M: [f64; 7] = [0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0];

/// Whether anchor height `h` (m) is one of the fitting heights.
pub fn is_fitting(h: f64) -> bool {
    FITTING_HEIGHTS_M.iter().any(|f| (f - h).abs() < 1e-6)
}

/// summary.json of a comparison.
#[derive(Clone, Debug, Serialize)]
pub struct CompareSummary {
    /// The real directory.
    pub real: String,
    /// The twin's directory.
    pub twin: String,
    /// Import report of the real logs.
    pub real_import: ImportReport,
    /// Import report of the twin's logs.
    pub twin_import: ImportReport,
    /// The bounds each cell is held to.
    pub bounds: Bounds,
    /// The fitting heights, m.
    pub fitting_heights_m: Vec<f64>,
    /// Shares within bounds on the fitting heights.
    pub fitting: BoundShares,
    /// On the held-out heights.
    pub validation: BoundShares,
    /// On all heights.
    pub all: BoundShares,
    /// The most a twin blind to what differs between heights could reach: on the fitting
    /// heights, the held-out ones, and all.
    pub ceiling: Ceilings,
    /// Cells only the real logs have, (height, distance).
    pub only_real: Vec<(f64, f64)>,
    /// Cells only the twin has.
    pub only_twin: Vec<(f64, f64)>,
}

/// [`Ceiling`]s on the fitting heights, the held-out ones, and all.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Ceilings {
    /// On the fitting heights.
    pub fitting: Ceiling,
    /// On the held-out heights.
    pub validation: Ceiling,
    /// On all heights.
    pub all: Ceiling,
}

/// Compare `real` with `twin` into `out` (staged, renamed into place).
///
/// Returns an error if either side does not import or has no rows, or a file cannot be
/// written.
pub fn compare_to_dir(real: &Path, twin: &Path, out: &Path) -> Result<(CompareSummary, Comparison), RealDataError> {
    if out.exists() && !out.join("summary.json").is_file() {
        return Err(RealDataError::NotOurs(out.to_path_buf()));
    }
    let (real_rows, real_import) = import_dir(real)?;
    let (twin_rows, twin_import) = import_dir(twin)?;
    for (dir, rows, rep) in [(real, &real_rows, &real_import), (twin, &twin_rows, &twin_import)] {
        if rows.is_empty() {
            return Err(RealDataError::NoRows(dir.to_path_buf(), format!("{:?}", rep.skipped)));
        }
    }
    let cmp = compare(&real_rows, &twin_rows);
    let bounds = Bounds::default();
    let summary = CompareSummary {
        real: real.display().to_string(),
        twin: twin.display().to_string(),
        real_import,
        twin_import,
        bounds,
        fitting_heights_m: FITTING_HEIGHTS_M.to_vec(),
        fitting: cmp.shares(bounds, |c| is_fitting(c.anchor_height_m)),
        validation: cmp.shares(bounds, |c| !is_fitting(c.anchor_height_m)),
        all: cmp.shares(bounds, |_| true),
        ceiling: Ceilings {
            fitting: cmp.ceiling(bounds, |c| is_fitting(c.anchor_height_m)),
            validation: cmp.ceiling(bounds, |c| !is_fitting(c.anchor_height_m)),
            all: cmp.ceiling(bounds, |_| true),
        },
        only_real: cmp.only_real.clone(),
        only_twin: cmp.only_twin.clone(),
    };
    crate::twin::real_data::write_staged(out, &summary, |staging, write| {
        write("cells.csv", cells_csv(&cmp))?;
        write("distances.csv", distances_csv(&cmp))?;
        plots(staging, &cmp)?;
        Ok(())
    })?;
    Ok((summary, cmp))
}

const STATS_HEADER: &str = "rows,mean_error_m,sd_error_m,mean_rssi_dbm,sd_rssi_db,mean_rssi_fp_dbm,sd_rssi_fp_db,\
mean_threshold_re_fp2_db,mean_fp3_re_fp2_db,sd_fp3_re_fp2_db,mean_fp1_re_fp2_db";

fn stats(s: &CellStats) -> String {
    format!(
        "{},{},{},{},{},{},{},{},{},{},{}",
        s.rows,
        s.mean_error_m,
        s.sd_error_m,
        s.mean_rssi_dbm,
        s.sd_rssi_db,
        s.mean_rssi_fp_dbm,
        s.sd_rssi_fp_db,
        s.mean_threshold_re_fp2_db,
        s.mean_fp3_re_fp2_db,
        s.sd_fp3_re_fp2_db,
        s.mean_fp1_re_fp2_db
    )
}

fn prefixed(prefix: &str) -> String {
    STATS_HEADER.split(',').map(|c| format!("{prefix}_{c}")).collect::<Vec<_>>().join(",")
}

fn cells_csv(cmp: &Comparison) -> String {
    let mut s = format!("anchor_height_m,horizontal_m,split,{},{},ks\n", prefixed("real"), prefixed("twin"));
    for c in &cmp.cells {
        let split = if is_fitting(c.anchor_height_m) { "fitting" } else { "validation" };
        s.push_str(&format!(
            "{},{},{split},{},{},{}\n",
            c.anchor_height_m,
            c.horizontal_m,
            stats(&c.real),
            stats(&c.twin),
            c.ks
        ));
    }
    s
}

fn distances_csv(cmp: &Comparison) -> String {
    let mut s = format!("horizontal_m,{},{}\n", prefixed("real"), prefixed("twin"));
    for (d, r, t) in cmp.by_distance() {
        s.push_str(&format!("{d},{},{}\n", stats(&r), stats(&t)));
    }
    s
}

const REAL_COLOR: RGBColor = RGBColor(0, 0, 0);
const TWIN_COLOR: RGBColor = RGBColor(31, 119, 180);

/// The pooled charts against distance, then one error chart per height.
fn plots(dir: &Path, cmp: &Comparison) -> Result<(), PlotError> {
    pooled_plots(dir, cmp)?;
    height_plots(&dir.join("by-height"), cmp)
}

/// Error, RSSI and the leading edge against distance, pooled over heights, real beside twin.
fn pooled_plots(dir: &Path, cmp: &Comparison) -> Result<(), PlotError> {
    let (real_color, twin_color) = (REAL_COLOR, TWIN_COLOR);
    let by_d = cmp.by_distance();
    let side = |name: &'static str,
                color,
                pick: fn(&(f64, CellStats, CellStats)) -> CellStats,
                y: fn(&CellStats) -> f64,
                band: bool| Series {
        name,
        points: by_d.iter().map(|row| (row.0, y(&pick(row)))).collect(),
        band: if band {
            by_d.iter()
                .map(|row| (row.0, y(&pick(row)) - pick(row).sd_error_m, y(&pick(row)) + pick(row).sd_error_m))
                .collect()
        } else {
            Vec::new()
        },
        color,
        markers: true,
    };
    // A quantity's real and twin curves, without bands.
    let pair = |names: [&'static str; 2], colors: [RGBColor; 2], y: fn(&CellStats) -> f64| {
        vec![side(names[0], colors[0], |r| r.1, y, false), side(names[1], colors[1], |r| r.2, y, false)]
    };
    let second = [RGBColor(127, 127, 127), RGBColor(255, 127, 14)];
    line_chart(
        &dir.join("error-vs-distance.png"),
        "raw ranging error against distance, pooled over heights (band ±1 sd)",
        "horizontal distance (m)",
        "Distance − true range (m)",
        &[
            side("real", real_color, |r| r.1, |s| s.mean_error_m, true),
            side("twin", twin_color, |r| r.2, |s| s.mean_error_m, true),
        ],
    )?;
    line_chart(
        &dir.join("rssi-vs-distance.png"),
        "logged RSSI and RSSI_fp against distance, pooled over heights",
        "horizontal distance (m)",
        "level (dBm)",
        &[
            pair(["real RSSI", "twin RSSI"], [real_color, twin_color], |s| s.mean_rssi_dbm),
            pair(["real RSSI_fp", "twin RSSI_fp"], second, |s| s.mean_rssi_fp_dbm),
        ]
        .into_iter()
        .flatten()
        .collect::<Vec<_>>(),
    )?;
    line_chart(
        &dir.join("leading-edge-vs-distance.png"),
        "the first path against FP_AMPL2: the detector's threshold, FP_AMPL3 and FP_AMPL1, pooled over heights",
        "horizontal distance (m)",
        "dB re FP_AMPL2",
        &[
            pair(["real threshold (maxNoise)", "twin threshold"], [real_color, twin_color], |s| {
                s.mean_threshold_re_fp2_db
            }),
            pair(["real FP_AMPL3", "twin FP_AMPL3"], second, |s| s.mean_fp3_re_fp2_db),
            pair(["real FP_AMPL1", "twin FP_AMPL1"], [RGBColor(44, 160, 44), RGBColor(214, 39, 40)], |s| {
                s.mean_fp1_re_fp2_db
            }),
        ]
        .into_iter()
        .flatten()
        .collect::<Vec<_>>(),
    )?;
    Ok(())
}

/// `height_<cm>cm.png` in `by_height`: each height's error against distance, real beside
/// twin, with ±1 sd bands.
fn height_plots(by_height: &Path, cmp: &Comparison) -> Result<(), PlotError> {
    fs::create_dir_all(by_height)
        .map_err(|e| PlotError { path: by_height.display().to_string(), message: e.to_string() })?;
    let mut heights: Vec<f64> = cmp.cells.iter().map(|c| c.anchor_height_m).collect();
    heights.dedup();
    for h in heights {
        let cells: Vec<_> = cmp.cells.iter().filter(|c| c.anchor_height_m == h).collect();
        let line = |name, color, pick: fn(&calib::dataset::compare::CellComparison) -> CellStats| Series {
            name,
            points: cells.iter().map(|c| (c.horizontal_m, pick(c).mean_error_m)).collect(),
            band: cells
                .iter()
                .map(|c| {
                    (
                        c.horizontal_m,
                        pick(c).mean_error_m - pick(c).sd_error_m,
                        pick(c).mean_error_m + pick(c).sd_error_m,
                    )
                })
                .collect(),
            color,
            markers: true,
        };
        let split = if is_fitting(h) { "fitting" } else { "validation" };
        line_chart(
            &by_height.join(format!("height_{:.1}cm.png", h * 100.0)),
            &format!("anchor at {:.1} cm ({split}): raw error against distance (band ±1 sd)", h * 100.0),
            "horizontal distance (m)",
            "Distance − true range (m)",
            &[line("real", REAL_COLOR, |c| c.real), line("twin", TWIN_COLOR, |c| c.twin)],
        )?;
    }
    Ok(())
}
