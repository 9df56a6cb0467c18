//! Real logs against simulated ones of the same set-up: per (anchor height, distance) cell and
//! per distance, the raw error's mean and spread, the logged levels, and a two-sample
//! Kolmogorov–Smirnov statistic of the raw error; and the share of cells within the bounds a
//! digital twin is held to (results/twin/README.md).

use super::outdoor::OutdoorRow;
use serde::Serialize;
use std::collections::BTreeMap;

/// What one cell's rows show.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CellStats {
    /// Rows.
    pub rows: usize,
    /// Mean raw error (Distance − true range), m.
    pub mean_error_m: f64,
    /// Its standard deviation, m.
    pub sd_error_m: f64,
    /// Mean logged RSSI, dBm.
    pub mean_rssi_dbm: f64,
    /// Standard deviation of the logged RSSI, dB.
    pub sd_rssi_db: f64,
    /// Mean logged RSSI_fp, dBm.
    pub mean_rssi_fp_dbm: f64,
    /// Standard deviation of the logged RSSI_fp, dB: how much the first path's level moves
    /// from frame to frame.
    pub sd_rssi_fp_db: f64,
    /// Mean of 20 lg((MAX_NOISE + 1)/(FP_AMPL2 + 1)), dB: where the detector's threshold
    /// (LDE_THRESH, logged as `maxNoise`) sits below the first path.
    pub mean_threshold_re_fp2_db: f64,
    /// Mean of 20 lg((FP_AMPL3 + 1)/(FP_AMPL2 + 1)), dB: how far up the leading edge the first
    /// tap the detector accepts already is.
    pub mean_fp3_re_fp2_db: f64,
    /// The within-cell standard deviation of that ratio, dB: how much the edge's samples move
    /// from frame to frame.
    pub sd_fp3_re_fp2_db: f64,
    /// Mean of 20 lg((FP_AMPL1 + 1)/(FP_AMPL2 + 1)), dB: the tap after FP_AMPL2, where the
    /// first path falls again.
    pub mean_fp1_re_fp2_db: f64,
}

/// One cell, real and twin.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CellComparison {
    /// Anchor height, m.
    pub anchor_height_m: f64,
    /// Horizontal distance, m.
    pub horizontal_m: f64,
    /// The real rows.
    pub real: CellStats,
    /// The twin's rows.
    pub twin: CellStats,
    /// sup |F_real − F_twin| of the raw error.
    pub ks: f64,
}

impl CellComparison {
    /// Twin − real of the first path's shape, dB: the threshold, FP_AMPL3 and FP_AMPL1, each
    /// against FP_AMPL2 (cell means).
    pub fn edge_differences_db(&self) -> [f64; 3] {
        let (t, r) = (&self.twin, &self.real);
        [
            t.mean_threshold_re_fp2_db - r.mean_threshold_re_fp2_db,
            t.mean_fp3_re_fp2_db - r.mean_fp3_re_fp2_db,
            t.mean_fp1_re_fp2_db - r.mean_fp1_re_fp2_db,
        ]
    }
}

/// The bounds a twin cell must meet.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Bounds {
    /// |mean_twin − mean_real| of the raw error at most this, m.
    pub mean_error_m: f64,
    /// sd_twin / sd_real within this range.
    pub sd_ratio: (f64, f64),
    /// |RSSI_twin − RSSI_real| at most this, dB.
    pub rssi_db: f64,
    /// The first path's shape (threshold, FP_AMPL3 and FP_AMPL1 against FP_AMPL2, cell means)
    /// within this of the real one, dB.
    pub edge_db: f64,
}

impl Default for Bounds {
    fn default() -> Self {
        Bounds { mean_error_m: 0.03, sd_ratio: (0.7, 1.4), rssi_db: 2.0, edge_db: 3.0 }
    }
}

/// Shares of cells within each bound.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BoundShares {
    /// Cells compared.
    pub cells: usize,
    /// Share with the mean raw error within bounds.
    pub mean_error: f64,
    /// Share with the sd ratio within bounds.
    pub sd_ratio: f64,
    /// Share with the mean RSSI within bounds.
    pub rssi: f64,
    /// Share with the first path's shape within bounds: threshold, FP_AMPL3 and FP_AMPL1
    /// against FP_AMPL2, all three.
    pub edge: f64,
    /// Median KS statistic.
    pub median_ks: f64,
    /// RMS of the mean-error differences, m.
    pub rms_mean_error_difference_m: f64,
}

/// The most of the real cells any twin whose cell values depend on the distance alone can put
/// within each bound: per distance, the best placed window of the bound's width over the real
/// cells' values (the sd ratio's window in log space). A twin that cannot know what differs
/// between the real heights (one session each) at one distance cannot beat these shares.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Ceiling {
    /// Cells counted.
    pub cells: usize,
    /// Best share of mean raw errors within ± the bound.
    pub mean_error: f64,
    /// Best share of sds within the ratio range.
    pub sd_ratio: f64,
    /// Best share of mean RSSIs within ± the bound.
    pub rssi: f64,
}

/// The most of `values` one window of width `width` covers (ends included).
fn best_window(values: &[f64], width: f64) -> usize {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let mut best = 0;
    let mut lo = 0;
    for hi in 0..v.len() {
        while v[hi] - v[lo] > width {
            lo += 1;
        }
        best = best.max(hi + 1 - lo);
    }
    best
}

/// 20 lg((a + 1)/(b + 1)), dB (the + 1 keeps a zero register finite, as the feature sets do).
fn ratio_db(a: f64, b: f64) -> f64 {
    20.0 * ((a + 1.0) / (b + 1.0)).log10()
}

/// Statistics of a set of rows.
pub fn cell_stats(rows: &[&OutdoorRow]) -> CellStats {
    let n = rows.len();
    let mean = |f: &dyn Fn(&OutdoorRow) -> f64| rows.iter().map(|r| f(r)).sum::<f64>() / n as f64;
    // Sample standard deviation about `m`.
    let sd = |f: &dyn Fn(&OutdoorRow) -> f64, m: f64| {
        if n > 1 { (rows.iter().map(|r| (f(r) - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt() } else { 0.0 }
    };
    let fp3 = |r: &OutdoorRow| ratio_db(r.registers.fp_ampl3, r.registers.fp_ampl2);
    let mean_error_m = mean(&|r| r.error_m());
    let mean_fp3_re_fp2_db = mean(&fp3);
    let mean_rssi_dbm = mean(&|r| r.logged_rssi_dbm);
    let mean_rssi_fp_dbm = mean(&|r| r.logged_rssi_fp_dbm);
    CellStats {
        rows: n,
        mean_error_m,
        sd_error_m: sd(&|r| r.error_m(), mean_error_m),
        mean_rssi_dbm,
        sd_rssi_db: sd(&|r| r.logged_rssi_dbm, mean_rssi_dbm),
        mean_rssi_fp_dbm,
        sd_rssi_fp_db: sd(&|r| r.logged_rssi_fp_dbm, mean_rssi_fp_dbm),
        mean_threshold_re_fp2_db: mean(&|r| ratio_db(r.registers.max_noise, r.registers.fp_ampl2)),
        mean_fp3_re_fp2_db,
        sd_fp3_re_fp2_db: sd(&fp3, mean_fp3_re_fp2_db),
        mean_fp1_re_fp2_db: mean(&|r| ratio_db(r.registers.fp_ampl1, r.registers.fp_ampl2)),
    }
}

/// The two-sample Kolmogorov–Smirnov statistic sup_x |F_a(x) − F_b(x)| (1 when either
/// sample is empty).
pub fn ks_statistic(a: &[f64], b: &[f64]) -> f64 {
    if a.is_empty() || b.is_empty() {
        return 1.0;
    }
    let mut a = a.to_vec();
    let mut b = b.to_vec();
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    let (mut i, mut j, mut d) = (0usize, 0usize, 0.0f64);
    while i < a.len() && j < b.len() {
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        d = d.max((i as f64 / a.len() as f64 - j as f64 / b.len() as f64).abs());
    }
    d
}

/// Cell key in millimetres (height, distance), so float names compare.
fn key(r: &OutdoorRow) -> (i64, i64) {
    ((r.anchor_height_m * 1000.0).round() as i64, (r.horizontal_m * 1000.0).round() as i64)
}

/// The comparison of every cell both sides have, in (height, distance) order, and the cells
/// only one side has.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Comparison {
    /// Cells in both.
    pub cells: Vec<CellComparison>,
    /// (height, distance) of cells only the real logs have.
    pub only_real: Vec<(f64, f64)>,
    /// Cells only the twin has.
    pub only_twin: Vec<(f64, f64)>,
}

/// Compare real and twin rows cell by cell.
pub fn compare(real: &[OutdoorRow], twin: &[OutdoorRow]) -> Comparison {
    let group = |rows: &[OutdoorRow]| {
        let mut m: BTreeMap<(i64, i64), Vec<usize>> = BTreeMap::new();
        for (k, r) in rows.iter().enumerate() {
            m.entry(key(r)).or_default().push(k);
        }
        m
    };
    let (gr, gt) = (group(real), group(twin));
    let mut cells = Vec::new();
    let mut only_real = Vec::new();
    for (k, ri) in &gr {
        let h = real[ri[0]].anchor_height_m;
        let d = real[ri[0]].horizontal_m;
        let Some(ti) = gt.get(k) else {
            only_real.push((h, d));
            continue;
        };
        let rr: Vec<&OutdoorRow> = ri.iter().map(|&i| &real[i]).collect();
        let tr: Vec<&OutdoorRow> = ti.iter().map(|&i| &twin[i]).collect();
        let e = |rows: &[&OutdoorRow]| rows.iter().map(|r| r.error_m()).collect::<Vec<f64>>();
        cells.push(CellComparison {
            anchor_height_m: h,
            horizontal_m: d,
            real: cell_stats(&rr),
            twin: cell_stats(&tr),
            ks: ks_statistic(&e(&rr), &e(&tr)),
        });
    }
    let only_twin = gt
        .iter()
        .filter(|(k, _)| !gr.contains_key(k))
        .map(|(_, v)| (twin[v[0]].anchor_height_m, twin[v[0]].horizontal_m))
        .collect();
    Comparison { cells, only_real, only_twin }
}

impl Comparison {
    /// Shares of the cells `keep` selects that meet `bounds`.
    pub fn shares(&self, bounds: Bounds, keep: impl Fn(&CellComparison) -> bool) -> BoundShares {
        let cells: Vec<&CellComparison> = self.cells.iter().filter(|c| keep(c)).collect();
        let n = cells.len();
        let share = |f: &dyn Fn(&CellComparison) -> bool| {
            if n == 0 { 0.0 } else { cells.iter().filter(|c| f(c)).count() as f64 / n as f64 }
        };
        let mut ks: Vec<f64> = cells.iter().map(|c| c.ks).collect();
        ks.sort_by(f64::total_cmp);
        let diffs: Vec<f64> = cells.iter().map(|c| c.twin.mean_error_m - c.real.mean_error_m).collect();
        BoundShares {
            cells: n,
            mean_error: share(&|c| (c.twin.mean_error_m - c.real.mean_error_m).abs() <= bounds.mean_error_m),
            sd_ratio: share(&|c| {
                let r = c.twin.sd_error_m / c.real.sd_error_m;
                r >= bounds.sd_ratio.0 && r <= bounds.sd_ratio.1
            }),
            rssi: share(&|c| (c.twin.mean_rssi_dbm - c.real.mean_rssi_dbm).abs() <= bounds.rssi_db),
            edge: share(&|c| c.edge_differences_db().iter().all(|d| d.abs() <= bounds.edge_db)),
            median_ks: if n == 0 { f64::NAN } else { ks[n / 2] },
            rms_mean_error_difference_m: if n == 0 {
                f64::NAN
            } else {
                (diffs.iter().map(|d| d * d).sum::<f64>() / n as f64).sqrt()
            },
        }
    }

    /// The [`Ceiling`] of the cells `keep` selects: what a height-blind twin could reach.
    pub fn ceiling(&self, bounds: Bounds, keep: impl Fn(&CellComparison) -> bool) -> Ceiling {
        let mut by_d: BTreeMap<i64, Vec<&CellStats>> = BTreeMap::new();
        for c in self.cells.iter().filter(|c| keep(c)) {
            by_d.entry((c.horizontal_m * 1000.0).round() as i64).or_default().push(&c.real);
        }
        let n: usize = by_d.values().map(Vec::len).sum();
        let share = |f: &dyn Fn(&CellStats) -> f64, width: f64| {
            let hits: usize =
                by_d.values().map(|v| best_window(&v.iter().map(|s| f(s)).collect::<Vec<_>>(), width)).sum();
            if n == 0 { 0.0 } else { hits as f64 / n as f64 }
        };
        // twin/real in [a, b] ⇔ ln real in [ln twin − ln b, ln twin − ln a]: a window of ln(b/a).
        let sd_width = (bounds.sd_ratio.1 / bounds.sd_ratio.0).ln();
        Ceiling {
            cells: n,
            mean_error: share(&|s| s.mean_error_m, 2.0 * bounds.mean_error_m),
            sd_ratio: share(&|s| s.sd_error_m.ln(), sd_width),
            rssi: share(&|s| s.mean_rssi_dbm, 2.0 * bounds.rssi_db),
        }
    }

    /// Per distance, pooled over the heights both sides have: (distance, real, twin) stats
    /// of all rows, weighted by rows (the spreads of the levels and of the leading edge within
    /// cells only).
    pub fn by_distance(&self) -> Vec<(f64, CellStats, CellStats)> {
        let mut m: BTreeMap<i64, Vec<&CellComparison>> = BTreeMap::new();
        for c in &self.cells {
            m.entry((c.horizontal_m * 1000.0).round() as i64).or_default().push(c);
        }
        let pool = |cells: &[&CellComparison], side: fn(&CellComparison) -> CellStats| {
            let rows: usize = cells.iter().map(|c| side(c).rows).sum();
            let w = |f: fn(&CellStats) -> f64| {
                cells.iter().map(|c| f(&side(c)) * side(c).rows as f64).sum::<f64>() / rows.max(1) as f64
            };
            let mean = w(|s| s.mean_error_m);
            // Pooled variance: within-cell plus between-cell parts.
            let var = cells
                .iter()
                .map(|c| {
                    let s = side(c);
                    s.rows as f64 * (s.sd_error_m.powi(2) + (s.mean_error_m - mean).powi(2))
                })
                .sum::<f64>()
                / rows.max(1) as f64;
            CellStats {
                rows,
                mean_error_m: mean,
                sd_error_m: var.sqrt(),
                mean_rssi_dbm: w(|s| s.mean_rssi_dbm),
                sd_rssi_db: w(|s| s.sd_rssi_db.powi(2)).sqrt(),
                mean_rssi_fp_dbm: w(|s| s.mean_rssi_fp_dbm),
                sd_rssi_fp_db: w(|s| s.sd_rssi_fp_db.powi(2)).sqrt(),
                mean_threshold_re_fp2_db: w(|s| s.mean_threshold_re_fp2_db),
                mean_fp3_re_fp2_db: w(|s| s.mean_fp3_re_fp2_db),
                // The spreads of the levels and the edge within cells only (RMS of the cells'):
                // the frame-to-frame movement, not the differences between heights.
                sd_fp3_re_fp2_db: w(|s| s.sd_fp3_re_fp2_db.powi(2)).sqrt(),
                mean_fp1_re_fp2_db: w(|s| s.mean_fp1_re_fp2_db),
            }
        };
        m.values().map(|cells| (cells[0].horizontal_m, pool(cells, |c| c.real), pool(cells, |c| c.twin))).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ks_matches_hand_computed_values() {
        // Identical samples: 0. Disjoint: 1. {1,2,3,4} vs {3,4,5,6}: at x = 2, 2/4 − 0 = ½.
        assert_eq!(ks_statistic(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0]), 0.0);
        assert_eq!(ks_statistic(&[1.0, 2.0], &[3.0, 4.0]), 1.0);
        assert_eq!(ks_statistic(&[1.0, 2.0, 3.0, 4.0], &[3.0, 4.0, 5.0, 6.0]), 0.5);
        // Unequal sizes: {0} vs {0, 1}: at x = 0, 1 − ½.
        assert_eq!(ks_statistic(&[0.0], &[0.0, 1.0]), 0.5);
        assert_eq!(ks_statistic(&[], &[1.0]), 1.0);
    }

    fn cell(h: f64, d: f64, mean_error_m: f64, sd_error_m: f64, mean_rssi_dbm: f64) -> CellComparison {
        let s = CellStats {
            rows: 10,
            mean_error_m,
            sd_error_m,
            mean_rssi_dbm,
            sd_rssi_db: 0.3,
            mean_rssi_fp_dbm: mean_rssi_dbm,
            sd_rssi_fp_db: 0.5,
            mean_threshold_re_fp2_db: -20.0,
            mean_fp3_re_fp2_db: -1.0,
            sd_fp3_re_fp2_db: 1.0,
            mean_fp1_re_fp2_db: -5.0,
        };
        CellComparison { anchor_height_m: h, horizontal_m: d, real: s, twin: s, ks: 0.0 }
    }

    /// The leading edge's statistics by hand: FP_AMPL3 + 1 at 10 and 1000 against
    /// FP_AMPL2 + 1 at 100 gives −20 and +20 dB (mean 0, sample sd 20√2); the threshold + 1
    /// at 10 against 100 gives −20 dB, and FP_AMPL1 + 1 at 1 gives −40 dB.
    #[test]
    fn leading_edge_statistics_by_hand() {
        let row = |fp3: f64| OutdoorRow {
            file: String::new(),
            line: 1,
            timestamp_s: 0.0,
            anchor_height_m: 1.0,
            horizontal_m: 2.0,
            true_range_m: 2.0,
            device_range_m: 2.0,
            registers: crate::features::AntennaRegisters {
                cir_pwr: 1000.0,
                rxpacc: 100.0,
                fp_ampl2: 99.0,
                std_noise: 1.0,
                fp_ampl1: 0.0,
                fp_ampl3: fp3,
                max_noise: 9.0,
            },
            rx_level_dbm: -80.0,
            fp_level_dbm: -81.0,
            logged_rssi_dbm: -80.0,
            logged_rssi_fp_dbm: -81.0,
            features: [-80.0, -81.0],
            stamps_ticks: [0; 4],
        };
        let (a, b) = (row(9.0), row(999.0));
        let s = cell_stats(&[&a, &b]);
        assert!((s.mean_threshold_re_fp2_db + 20.0).abs() < 1e-12, "{}", s.mean_threshold_re_fp2_db);
        assert!(s.mean_fp3_re_fp2_db.abs() < 1e-12, "{}", s.mean_fp3_re_fp2_db);
        assert!((s.sd_fp3_re_fp2_db - 20.0 * 2f64.sqrt()).abs() < 1e-12, "{}", s.sd_fp3_re_fp2_db);
        assert!((s.mean_fp1_re_fp2_db + 40.0).abs() < 1e-12, "{}", s.mean_fp1_re_fp2_db);
    }

    #[test]
    fn ceiling_is_the_best_window_per_distance() {
        // At 2 m: means 0, 5, 6, 20 cm — a 6 cm window covers {0, 5, 6} (3 of 4). sds 2, 2.7,
        // 4.1, 8 cm — [c/1.4, c/0.7] spans a factor 2: {2, 2.7, 4} fit at c = 2.8 but 4.1 not
        // with 2 (4.1/2 > 2), so the best is 2 of 4 ({2, 2.7} or {2.7, 4.1}). RSSI −80, −81,
        // −84.5, −90: ±2 dB covers {−80, −81} (2 of 4).
        // At 4 m: one cell, always covered. Total: means 4/5, sds 3/5, RSSI 3/5.
        let cmp = Comparison {
            cells: vec![
                cell(0.5, 2.0, 0.00, 0.020, -80.0),
                cell(1.0, 2.0, 0.05, 0.027, -81.0),
                cell(1.5, 2.0, 0.06, 0.041, -84.5),
                cell(2.0, 2.0, 0.20, 0.080, -90.0),
                cell(0.5, 4.0, 0.30, 0.050, -70.0),
            ],
            only_real: vec![],
            only_twin: vec![],
        };
        let c = cmp.ceiling(Bounds::default(), |_| true);
        assert_eq!(c.cells, 5);
        assert!((c.mean_error - 0.8).abs() < 1e-12, "{c:?}");
        assert!((c.sd_ratio - 0.6).abs() < 1e-12, "{c:?}");
        assert!((c.rssi - 0.6).abs() < 1e-12, "{c:?}");
        assert_eq!(cmp.ceiling(Bounds::default(), |c| c.horizontal_m > 3.0).mean_error, 1.0);
    }
}
