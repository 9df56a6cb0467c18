//! The layouts that grow with the node count (grid, ring, scatter) against their definitions
//! in scenarios/README.md, and their refusals.

use crate::common::parse_str;
use scenarios::scenario::build::placements;
use sim_core::{RngStreams, Vec3};

fn scenario(count: u32, placement: &str, seed: u64) -> scenarios::Scenario {
    let text =
        format!("name = \"t\"\nseed = {seed}\nperiods = 1\n\n[nodes]\ncount = {count}\nplacement = {placement}\n");
    parse_str(&text, &[]).unwrap()
}

fn placed(count: u32, placement: &str, seed: u64) -> Vec<Vec3> {
    let s = scenario(count, placement, seed);
    placements(&s, &RngStreams::new(s.seed))
}

#[test]
fn a_grid_fills_ceil_sqrt_n_columns_row_by_row() {
    // 5 nodes: ⌈√5⌉ = 3 columns, so two rows (3 + 2), 2 m apart, at z = 1.
    let p = placed(5, r#"{ kind = "grid", spacing_m = 2.0, z_m = 1.0 }"#, 0);
    let want = [(0.0, 0.0), (2.0, 0.0), (4.0, 0.0), (0.0, 2.0), (2.0, 2.0)];
    assert_eq!(p.len(), 5);
    for (q, (x, y)) in p.iter().zip(want) {
        assert_eq!((q.x, q.y, q.z), (x, y, 1.0));
    }
    // A square count is a full square: 16 nodes, 4 × 4.
    let p = placed(16, r#"{ kind = "grid", spacing_m = 3.0 }"#, 0);
    assert_eq!(p.last().map(|q| (q.x, q.y)), Some((9.0, 9.0)));
}

#[test]
fn a_ring_holds_its_nodes_at_the_grids_density_on_one_circle() {
    let (n, s) = (12u32, 3.0);
    let p = placed(n, r#"{ kind = "ring", spacing_m = 3.0 }"#, 0);
    // The disc of the ring holds n nodes at one per s²: π r² = n s².
    let r = (n as f64 * s * s / std::f64::consts::PI).sqrt();
    for (k, q) in p.iter().enumerate() {
        let a = std::f64::consts::TAU * k as f64 / n as f64;
        assert!((q.x - r * a.cos()).abs() < 1e-12 && (q.y - r * a.sin()).abs() < 1e-12, "node {k}: {q:?}");
    }
}

#[test]
fn a_scatter_stays_in_its_square_apart_and_follows_the_seed() {
    let (n, s) = (64u32, 3.0);
    let spec = r#"{ kind = "scatter", spacing_m = 3.0, min_separation_m = 2.0 }"#;
    let p = placed(n, spec, 7);
    let side = s * (n as f64).sqrt();
    assert!(p.iter().all(|q| (0.0..side).contains(&q.x) && (0.0..side).contains(&q.y) && q.z == 0.0));
    for (i, a) in p.iter().enumerate() {
        for b in &p[..i] {
            assert!((a - b).norm() >= 2.0, "{a:?} and {b:?} closer than 2 m");
        }
    }
    assert_eq!(p, placed(n, spec, 7), "same seed, same layout");
    assert_ne!(p, placed(n, spec, 8), "another seed, another layout");
    // The default separation is half the spacing.
    let d = placed(n, r#"{ kind = "scatter", spacing_m = 3.0 }"#, 7);
    let nearest = d
        .iter()
        .enumerate()
        .flat_map(|(i, a)| d[..i].iter().map(move |b| (a - b).norm()))
        .fold(f64::INFINITY, f64::min);
    assert!(nearest >= 1.5, "nearest pair {nearest} m");
}

#[test]
fn growing_layouts_refuse_bad_spacings_naming_the_key() {
    for (placement, key) in [
        (r#"{ kind = "grid", spacing_m = 0.0 }"#, "nodes.placement.spacing_m"),
        (r#"{ kind = "ring", spacing_m = -1.0 }"#, "nodes.placement.spacing_m"),
        (r#"{ kind = "scatter", spacing_m = 3.0, min_separation_m = 2.5 }"#, "nodes.placement.min_separation_m"),
        (r#"{ kind = "grid", spacing_m = 3.0, z_m = nan }"#, "nodes.placement.z_m"),
    ] {
        let text = format!("name = \"t\"\nperiods = 1\n\n[nodes]\ncount = 4\nplacement = {placement}\n");
        let m = parse_str(&text, &[]).expect_err(placement).to_string();
        assert!(m.contains(key), "{placement}: {m}");
    }
}
