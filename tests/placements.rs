//! The layouts that grow with the node count (grid, ring, scatter, line, clusters, hull) against their definitions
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
        (r#"{ kind = "line", spacing_m = 3.0, width_m = 0.0 }"#, "nodes.placement.width_m"),
        (r#"{ kind = "clusters", spacing_m = 3.0, clusters = 5 }"#, "nodes.placement.clusters"),
        (r#"{ kind = "clusters", spacing_m = 3.0, clusters = 1 }"#, "nodes.placement.clusters"),
        (r#"{ kind = "hull", spacing_m = 0.0 }"#, "nodes.placement.spacing_m"),
    ] {
        let text = format!("name = \"t\"\nperiods = 1\n\n[nodes]\ncount = 4\nplacement = {placement}\n");
        let m = parse_str(&text, &[]).expect_err(placement).to_string();
        assert!(m.contains(key), "{placement}: {m}");
    }
}

#[test]
fn a_line_zigzags_along_its_corridor() {
    let p = placed(5, r#"{ kind = "line", spacing_m = 3.0, width_m = 2.0, z_m = 1.0 }"#, 0);
    let want = [(0.0, 0.0), (3.0, 2.0), (6.0, 0.0), (9.0, 2.0), (12.0, 0.0)];
    for (q, (x, y)) in p.iter().zip(want) {
        assert_eq!((q.x, q.y, q.z), (x, y, 1.0));
    }
    // The width defaults to the spacing.
    assert_eq!(placed(2, r#"{ kind = "line", spacing_m = 3.0 }"#, 0)[1], Vec3::new(3.0, 3.0, 0.0));
}

/// Node k of a cluster layout is in group k mod g, within its group's disc (one node per s²)
/// about a centre on the ring of the same n; nodes keep half the spacing apart.
#[test]
fn clusters_hold_their_nodes_in_discs_about_the_rings_points() {
    let (n, s, g) = (12usize, 3.0, 3usize);
    let p = placed(n as u32, r#"{ kind = "clusters", spacing_m = 3.0 }"#, 4);
    let centre_r = s * (n as f64 / std::f64::consts::PI).sqrt();
    let disc_r = s * ((n / g) as f64 / std::f64::consts::PI).sqrt();
    for (k, q) in p.iter().enumerate() {
        let a = std::f64::consts::TAU * (k % g) as f64 / g as f64;
        let d = ((q.x - centre_r * a.cos()).powi(2) + (q.y - centre_r * a.sin()).powi(2)).sqrt();
        assert!(d <= disc_r + 1e-12, "node {k} is {d} m from its centre, disc {disc_r} m");
    }
    for (i, a) in p.iter().enumerate() {
        assert!(p[..i].iter().all(|b| (a - b).norm() >= 0.5 * s), "node {i} too close");
    }
    assert_ne!(p, placed(n as u32, r#"{ kind = "clusters", spacing_m = 3.0 }"#, 5));
}

/// Three nodes in four of a hull layout lie within a tenth of the side of the square's edges.
#[test]
fn a_hull_layout_puts_three_in_four_nodes_at_the_edges() {
    let (n, s) = (40usize, 3.0);
    let p = placed(n as u32, r#"{ kind = "hull", spacing_m = 3.0 }"#, 2);
    let side = s * (n as f64).sqrt();
    let edge = |q: &Vec3| q.x.min(q.y).min(side - q.x).min(side - q.y);
    for (k, q) in p.iter().enumerate() {
        assert!((0.0..=side).contains(&q.x) && (0.0..=side).contains(&q.y), "node {k}: {q:?}");
        if k % 4 != 3 {
            assert!(edge(q) <= 0.1 * side, "node {k} is {} m from the edge", edge(q));
        }
    }
}
