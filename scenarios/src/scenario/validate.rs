//! Semantic checks beyond types: ranges, units, cross-references. Each failure names the
//! dotted key it is about, so the loader can point at its line.

use crate::scenario::build::protocol_of;
use crate::scenario::schema::{Method, MotionSpec, PlacementSpec, ProtocolKind, RadioKind, Scenario};

#[derive(Debug, Clone, PartialEq)]
/// A scenario that parses but cannot run: the key and why.
pub struct ValidationError {
    /// The dotted key.
    pub key: String,
    /// Why.
    pub message: String,
}

fn fail<T>(key: impl Into<String>, message: impl Into<String>) -> Result<T, ValidationError> {
    Err(ValidationError { key: key.into(), message: message.into() })
}

fn finite3(key: &str, v: &[f64; 3]) -> Result<(), ValidationError> {
    if v.iter().all(|x| x.is_finite()) { Ok(()) } else { fail(key, "coordinates must be finite") }
}

fn positive(key: &str, x: f64, unit: &str) -> Result<(), ValidationError> {
    if x > 0.0 && x.is_finite() { Ok(()) } else { fail(key, format!("must be positive and finite ({unit}), got {x}")) }
}

/// Most nodes a scenario may have.
pub const MAX_NODES: u32 = 1024;
/// Longest simulated span, s (SimTime holds ±106 days; keep well inside).
pub const MAX_DURATION_S: f64 = 30.0 * 86_400.0;

/// Check a parsed scenario, one validator per section, in file order.
///
/// Returns an error naming the first key whose value cannot run.
pub fn validate(s: &Scenario) -> Result<(), ValidationError> {
    if s.name.is_empty() || s.name.contains(['/', '\\']) || s.name.starts_with('.') {
        return fail(
            "name",
            "must be a non-empty name without slashes or a leading dot (it names the output directory)",
        );
    }
    if s.periods == 0 {
        return fail("periods", "must be at least 1");
    }
    let n = validate_nodes(s)?;
    validate_placement(&s.nodes.placement, n)?;
    validate_headings(s, n)?;
    validate_motion(s, n)?;
    validate_protocol(s, n)?;
    validate_radio(s)?;
    validate_experiment(s)?;
    validate_temperature(s)?;
    validate_dataset_output(s)?;
    validate_clocks(&s.clocks)
}

/// `nodes`: the count, antennas and reference antenna; the node count.
fn validate_nodes(s: &Scenario) -> Result<usize, ValidationError> {
    let n = s.nodes.count;
    if !(2..=MAX_NODES).contains(&n) {
        return fail("nodes.count", format!("must be between 2 and {MAX_NODES}, got {n}"));
    }
    if s.nodes.antennas_m.is_empty() || s.nodes.antennas_m.len() > 8 {
        return fail("nodes.antennas_m", "needs 1 to 8 antenna offsets");
    }
    for (k, a) in s.nodes.antennas_m.iter().enumerate() {
        finite3(&format!("nodes.antennas_m[{k}]"), a)?;
    }
    if s.nodes.reference_antenna >= s.nodes.antennas_m.len() {
        return fail(
            "nodes.reference_antenna",
            format!("must index nodes.antennas_m (0..{})", s.nodes.antennas_m.len()),
        );
    }
    Ok(n as usize)
}

/// `nodes.placement` for `n` nodes.
fn validate_placement(placement: &PlacementSpec, n: usize) -> Result<(), ValidationError> {
    match placement {
        PlacementSpec::Explicit { positions_m } => {
            if positions_m.len() != n {
                return fail(
                    "nodes.placement.positions_m",
                    format!("has {} positions for {n} nodes", positions_m.len()),
                );
            }
            for (k, p) in positions_m.iter().enumerate() {
                finite3(&format!("nodes.placement.positions_m[{k}]"), p)?;
            }
        }
        PlacementSpec::Rectangles { base_m, k, aspect, z_m } => {
            if n != 4 {
                return fail("nodes.count", format!("a rectangle family places 4 nodes, got {n}"));
            }
            positive("nodes.placement.base_m", *base_m, "m")?;
            positive("nodes.placement.aspect", *aspect, "height / width")?;
            if k.is_empty() || k.contains(&0) {
                return fail("nodes.placement.k", "needs one or more positive multiples of base_m");
            }
            finite_z(*z_m)?;
        }
        PlacementSpec::Topologies { positions_m } => validate_topologies(positions_m, n)?,
        PlacementSpec::Rectangle { width_m, height_m, z_m } => {
            if n != 4 {
                return fail("nodes.count", format!("a rectangle placement places 4 nodes, got {n}"));
            }
            positive("nodes.placement.width_m", *width_m, "m")?;
            positive("nodes.placement.height_m", *height_m, "m")?;
            finite_z(*z_m)?;
        }
        PlacementSpec::Cells { tag_m, anchor_heights_m, distances_m, mount_yaw_std_deg } => {
            validate_cells(n, tag_m, anchor_heights_m, distances_m, *mount_yaw_std_deg)?;
        }
        PlacementSpec::Grid { spacing_m, z_m }
        | PlacementSpec::Ring { spacing_m, z_m }
        | PlacementSpec::Hull { spacing_m, z_m } => {
            positive("nodes.placement.spacing_m", *spacing_m, "m")?;
            finite_z(*z_m)?;
        }
        PlacementSpec::Scatter { spacing_m, min_separation_m, z_m } => {
            positive("nodes.placement.spacing_m", *spacing_m, "m")?;
            finite_z(*z_m)?;
            // Random sequential placement of discs stalls near 55 % cover; at 0.7 spacing
            // the discs cover 38 %, so a free spot is always found.
            if let Some(d) = min_separation_m
                && !(*d >= 0.0 && *d <= 0.7 * spacing_m)
            {
                return fail(
                    "nodes.placement.min_separation_m",
                    format!("must be in [0, 0.7 × spacing_m = {} m], got {d} m", 0.7 * spacing_m),
                );
            }
        }
        PlacementSpec::Line { spacing_m, width_m, z_m } => {
            positive("nodes.placement.spacing_m", *spacing_m, "m")?;
            width_m.map_or(Ok(()), |w| positive("nodes.placement.width_m", w, "m"))?;
            finite_z(*z_m)?;
        }
        PlacementSpec::Clusters { spacing_m, clusters, z_m } => {
            positive("nodes.placement.spacing_m", *spacing_m, "m")?;
            if let Some(c) = clusters
                && !(2..=n).contains(c)
            {
                return fail("nodes.placement.clusters", format!("must be 2 to nodes.count = {n}, got {c}"));
            }
            finite_z(*z_m)?;
        }
        PlacementSpec::RandomBox { min_m, max_m } => {
            finite3("nodes.placement.min_m", min_m)?;
            finite3("nodes.placement.max_m", max_m)?;
            if min_m.iter().zip(max_m).any(|(lo, hi)| lo > hi) {
                return fail("nodes.placement.max_m", "must be ≥ min_m on every axis");
            }
        }
    }
    Ok(())
}

/// A placement's height: finite.
fn finite_z(z_m: f64) -> Result<(), ValidationError> {
    if !z_m.is_finite() {
        return fail("nodes.placement.z_m", "must be finite");
    }
    Ok(())
}

/// `nodes.placement` of kind "topologies": at least one list, each of `n` finite positions.
fn validate_topologies(positions_m: &[Vec<[f64; 3]>], n: usize) -> Result<(), ValidationError> {
    if positions_m.is_empty() {
        return fail("nodes.placement.positions_m", "needs at least one topology");
    }
    for (t, list) in positions_m.iter().enumerate() {
        if list.len() != n {
            return fail(
                format!("nodes.placement.positions_m[{t}]"),
                format!("has {} positions for {n} nodes", list.len()),
            );
        }
        for (k, p) in list.iter().enumerate() {
            finite3(&format!("nodes.placement.positions_m[{t}][{k}]"), p)?;
        }
    }
    Ok(())
}

/// `nodes.placement` of kind "cells": a tag and an anchor, finite heights, positive distances.
fn validate_cells(
    n: usize,
    tag_m: &[f64; 3],
    anchor_heights_m: &[f64],
    distances_m: &[f64],
    mount_yaw_std_deg: f64,
) -> Result<(), ValidationError> {
    if !(mount_yaw_std_deg >= 0.0 && mount_yaw_std_deg.is_finite()) {
        return fail("nodes.placement.mount_yaw_std_deg", "must be ≥ 0 and finite");
    }
    if n != 2 {
        return fail("nodes.count", format!("a cells placement places 2 nodes (tag, anchor), got {n}"));
    }
    finite3("nodes.placement.tag_m", tag_m)?;
    if anchor_heights_m.is_empty() || anchor_heights_m.iter().any(|h| !h.is_finite()) {
        return fail("nodes.placement.anchor_heights_m", "needs one or more finite heights");
    }
    if distances_m.is_empty() || distances_m.iter().any(|d| !(*d > 0.0 && d.is_finite())) {
        return fail("nodes.placement.distances_m", "needs one or more positive, finite distances");
    }
    Ok(())
}

/// `nodes.headings_deg` and `nodes.antenna_boresight_deg`.
fn validate_headings(s: &Scenario, n: usize) -> Result<(), ValidationError> {
    if let Some(h) = &s.nodes.headings_deg {
        if h.len() != n {
            return fail("nodes.headings_deg", format!("has {} headings for {n} nodes", h.len()));
        }
        if h.iter().any(|x| !x.is_finite()) {
            return fail("nodes.headings_deg", "headings must be finite");
        }
        if let Some(m) = s.nodes.motion.first() {
            return fail(
                "nodes.headings_deg",
                format!("node {} moves and takes its heading from its path; give headings for static scenes", m.node()),
            );
        }
    }
    if let Some(b) = &s.nodes.antenna_boresight_deg
        && (b.len() != s.nodes.antennas_m.len() || b.iter().any(|x| !x.is_finite()))
    {
        return fail(
            "nodes.antenna_boresight_deg",
            format!("needs one finite yaw per antenna ({}), got {}", s.nodes.antennas_m.len(), b.len()),
        );
    }
    Ok(())
}

/// `nodes.motion`: one motion per node at most, each well formed.
fn validate_motion(s: &Scenario, n: usize) -> Result<(), ValidationError> {
    let mut moving = vec![false; n];
    for (k, m) in s.nodes.motion.iter().enumerate() {
        let key = |field: &str| format!("nodes.motion[{k}].{field}");
        let node = m.node();
        if node >= n {
            return fail(key("node"), format!("node {node} does not exist (0..{n})"));
        }
        if std::mem::replace(&mut moving[node], true) {
            return fail(key("node"), format!("node {node} already has a motion"));
        }
        match m {
            MotionSpec::Circle { center_m, radius_m, speed_mps, phase_rad, .. } => {
                if let Some(c) = center_m {
                    finite3(&key("center_m"), c)?;
                }
                positive(&key("radius_m"), *radius_m, "m")?;
                positive(&key("speed_mps"), *speed_mps, "m/s")?;
                if !phase_rad.is_finite() {
                    return fail(key("phase_rad"), "must be finite");
                }
            }
            MotionSpec::Waypoints { points_m, speed_mps, accel_mps2, turn_rate_dps, .. } => {
                if points_m.len() < 2 {
                    return fail(key("points_m"), "needs at least two points");
                }
                for (j, p) in points_m.iter().enumerate() {
                    finite3(&format!("nodes.motion[{k}].points_m[{j}]"), p)?;
                }
                if points_m.windows(2).any(|w| w[0] == w[1]) {
                    return fail(key("points_m"), "consecutive points must differ");
                }
                positive(&key("speed_mps"), *speed_mps, "m/s")?;
                if let Some(a) = accel_mps2 {
                    positive(&key("accel_mps2"), *a, "m/s²")?;
                }
                if let Some(w) = turn_rate_dps {
                    positive(&key("turn_rate_dps"), *w, "°/s")?;
                    if accel_mps2.is_none() {
                        return fail(
                            key("turn_rate_dps"),
                            "needs accel_mps2: a node turns in place only where it stops",
                        );
                    }
                }
            }
        }
    }
    Ok(())
}

/// `protocol` and the run's length.
fn validate_protocol(s: &Scenario, n: usize) -> Result<(), ValidationError> {
    let p = &s.protocol;
    if let Some(key) = p.foreign_keys().first() {
        let kind = p.kind.name();
        return fail(format!("protocol.{key}"), format!("does not apply to protocol kind \"{kind}\""));
    }
    match p.kind {
        ProtocolKind::Smnr => positive("protocol.slot_s", p.slot_s(), "s")?,
        ProtocolKind::DsTwr => {
            if p.pairs.as_ref().is_none_or(Vec::is_empty) {
                return fail("protocol.pairs", "DS-TWR needs at least one [initiator, responder] pair");
            }
            positive("protocol.exchange_spacing_s", p.exchange_spacing_s(), "s")?;
            positive("protocol.response_delay_s", p.response_delay_s(), "s")?;
            positive("protocol.final_delay_s", p.final_delay_s(), "s")?;
        }
        ProtocolKind::SsTwr => {
            if p.pairs.as_ref().is_none_or(Vec::is_empty) {
                return fail("protocol.pairs", "SS-TWR needs at least one [initiator, responder] pair");
            }
            positive("protocol.exchange_spacing_s", p.exchange_spacing_s(), "s")?;
            positive("protocol.response_delay_s", p.response_delay_s(), "s")?;
        }
    }
    let rate_hz = p.rate_hz;
    positive("protocol.rate_hz", rate_hz, "Hz")?;
    if s.periods as f64 / rate_hz > MAX_DURATION_S {
        return fail(
            "periods",
            format!("{} periods at {rate_hz} Hz exceed the longest run ({MAX_DURATION_S} s)", s.periods),
        );
    }
    let protocol =
        protocol_of(&s.protocol).map_err(|e| ValidationError { key: "protocol".into(), message: e.to_string() })?;
    protocol.validate(n).map_err(|e| ValidationError { key: "protocol".into(), message: e.to_string() })?;
    Ok(())
}

/// `temperature`.
fn validate_temperature(s: &Scenario) -> Result<(), ValidationError> {
    if let Some(t) = &s.temperature {
        if s.radio.kind == RadioKind::Ideal {
            return fail("temperature", "applies to radio kind \"dw1000\" only");
        }
        if !t.is_valid() {
            return fail("temperature", "every value must be finite and node_std_c ≥ 0");
        }
    }
    Ok(())
}

/// `output.dataset`: the outdoor layout's requirements.
fn validate_dataset_output(s: &Scenario) -> Result<(), ValidationError> {
    if s.output.dataset.is_some() {
        if s.radio.kind != RadioKind::Dw1000 {
            return fail("output.dataset", "the dataset layout logs DW1000 registers: needs radio kind \"dw1000\"");
        }
        if s.protocol.kind != ProtocolKind::SsTwr || s.protocol.pairs.as_deref() != Some(&[[0, 1]]) {
            return fail(
                "output.dataset",
                "the outdoor layout logs SS-TWR: needs protocol kind \"ss_twr\" with pairs = [[0, 1]]",
            );
        }
        if !matches!(s.nodes.placement, PlacementSpec::Cells { .. }) {
            return fail("output.dataset", "the outdoor layout needs a \"cells\" placement (one file per cell)");
        }
        if s.nodes.antennas_m.len() != 1 {
            return fail("output.dataset", "the outdoor layout logs one antenna per node");
        }
    }
    Ok(())
}

/// `clocks`.
fn validate_clocks(c: &crate::scenario::schema::ClocksSpec) -> Result<(), ValidationError> {
    if !(0.0..1000.0).contains(&c.skew_ppm_max) {
        return fail("clocks.skew_ppm_max", format!("must be in [0, 1000) ppm, got {}", c.skew_ppm_max));
    }
    if !(c.skew_walk_ppm_per_sqrt_s >= 0.0 && c.skew_walk_ppm_per_sqrt_s.is_finite()) {
        return fail("clocks.skew_walk_ppm_per_sqrt_s", "must be ≥ 0 and finite (0 turns the walk off)");
    }
    positive("clocks.skew_walk_step_s", c.skew_walk_step_s, "s")?;
    Ok(())
}

/// `radio` (the DW1000's receiver settings, its channel) and `hardware`.
fn validate_radio(s: &Scenario) -> Result<(), ValidationError> {
    let r = &s.radio;
    if r.kind == RadioKind::Ideal {
        if let Some(key) = r.dw1000_keys().first() {
            return fail(format!("radio.{key}"), "applies to radio kind \"dw1000\" only");
        }
        if s.hardware.is_some() {
            return fail("hardware", "applies to radio kind \"dw1000\" only (the ideal radio has no hardware spread)");
        }
        return Ok(());
    }
    if let Some(prf) = r.prf_mhz
        && prf != 16
        && prf != 64
    {
        return fail("radio.prf_mhz", format!("must be 16 or 64, got {prf}"));
    }
    if r.rxpacc.is_some_and(|n| !(8..=4096).contains(&n)) {
        return fail("radio.rxpacc", "must be between 8 and 4096 preamble symbols");
    }
    for (key, v) in [
        ("tx_power_dbm", r.tx_power_dbm),
        ("antenna_gain_dbi", r.antenna_gain_dbi),
        ("noise_dbm", r.noise_dbm),
        ("lde_reference_level_dbm", r.lde_reference_level_dbm),
        ("los_k_factor_db", r.los_k_factor_db),
    ] {
        if v.is_some_and(|x| !x.is_finite()) {
            return fail(format!("radio.{key}"), "must be finite");
        }
    }
    if let Some(x) = r.ntm {
        positive("radio.ntm", x, "noise-std multiples")?;
    }
    if r.pmult.is_some_and(|x| !(x >= 0.0 && x.is_finite())) {
        return fail("radio.pmult", "must be ≥ 0");
    }
    if r.search_back_taps.is_some_and(|k| k == 0 || k > 256) {
        return fail("radio.search_back_taps", "must be between 1 and 256");
    }
    if r.extra_loss_probability.is_some_and(|p| !(0.0..=1.0).contains(&p)) {
        return fail("radio.extra_loss_probability", "must be in [0, 1]");
    }
    if let Some(d) = r.coherence_distance_m {
        positive("radio.coherence_distance_m", d, "m")?;
    }
    if r.surfaces.as_ref().is_some_and(|x| !x.is_valid()) {
        return fail(
            "radio.surfaces",
            "materials need relative_permittivity ≥ 1 and conductivity_s_per_m ≥ 0; a room needs max_m > min_m",
        );
    }
    if r.agc.is_some_and(|a| !a.is_valid()) {
        return fail("radio.agc", "needs a finite knee_dbm, slope in [0, 1] and softness_db > 0");
    }
    if r.antenna.is_some_and(|a| !a.is_valid()) {
        return fail("radio.antenna", "values must be finite; spreads and losses ≥ 0");
    }
    if r.pulse.is_some_and(|p| !p.is_valid()) {
        return fail(
            "radio.pulse",
            "the widths (half_width_s, or sigma_s and fall_sigma_s) must be between 0.1 and 20 ns (in s)",
        );
    }
    if r.carrier_offset_noise_ppm.is_some_and(|x| !(x >= 0.0 && x.is_finite())) {
        return fail("radio.carrier_offset_noise_ppm", "must be ≥ 0 and finite");
    }
    if r.sampling_phase_taps.is_some_and(|x| !(0.0..1.0).contains(&x)) {
        return fail("radio.sampling_phase_taps", "must be in [0, 1) (a fraction of a tap)");
    }
    if r.stamp_jitter_s.is_some_and(|x| !(0.0..=1e-9).contains(&x)) {
        return fail("radio.stamp_jitter_s", "must be between 0 and 1 ns (in s)");
    }
    for (key, value) in [("radio.fp_ampl_noise_db", r.fp_ampl_noise_db), ("radio.cir_pwr_noise_db", r.cir_pwr_noise_db)]
    {
        if value.is_some_and(|x| !(0.0..=20.0).contains(&x)) {
            return fail(key, "must be between 0 and 20 dB");
        }
    }
    if let Some(c) = &r.channel {
        validate_channel(c, s.nodes.count as usize)?;
    }
    if let Some(h) = &s.hardware {
        validate_hardware(h)?;
    }
    Ok(())
}

/// `radio.channel` for `n` nodes.
fn validate_channel(c: &crate::scenario::schema::ChannelSpec, n: usize) -> Result<(), ValidationError> {
    for (key, name, custom) in [("los", &c.los, &c.custom_los), ("nlos", &c.nlos, &c.custom_nlos)] {
        match name.as_deref() {
            None | Some("hall" | "cm1" | "cm2" | "cm3" | "cm4") => {}
            Some("custom") => match custom {
                None => {
                    return fail(
                        format!("radio.channel.{key}"),
                        format!("\"custom\" needs radio.channel.custom_{key}"),
                    );
                }
                Some(p) => {
                    p.check().map_err(|m| ValidationError { key: format!("radio.channel.custom_{key}"), message: m })?
                }
            },
            Some(other) => {
                return fail(
                    format!("radio.channel.{key}"),
                    format!("unknown set \"{other}\": expected hall, cm1, cm2, cm3, cm4 or custom"),
                );
            }
        }
        if name.as_deref() == Some("hall") && key == "nlos" {
            return fail("radio.channel.nlos", "\"hall\" is a LOS set");
        }
    }
    if !(0.0..=1.0).contains(&c.nlos_probability) {
        return fail("radio.channel.nlos_probability", "must be in [0, 1]");
    }
    for (key, pairs) in [("nlos_pairs", &c.nlos_pairs), ("los_pairs", &c.los_pairs)] {
        if let Some(p) = pairs.iter().find(|p| p[0] >= n || p[1] >= n || p[0] == p[1]) {
            return fail(
                format!("radio.channel.{key}"),
                format!("pair [{}, {}] is not two distinct nodes of 0..{n}", p[0], p[1]),
            );
        }
    }
    Ok(())
}

/// `hardware`: the spread of the units.
fn validate_hardware(h: &crate::scenario::schema::HardwareSpec) -> Result<(), ValidationError> {
    for (key, v) in [
        ("antenna_delay_mean_s", h.antenna_delay_mean_s),
        ("antenna_delay_std_s", h.antenna_delay_std_s),
        ("rx_gain_std_db", h.rx_gain_std_db),
        ("ntm_std", h.ntm_std),
    ] {
        if !(v >= 0.0 && v.is_finite()) {
            return fail(format!("hardware.{key}"), "must be finite and ≥ 0");
        }
    }
    if h.antenna_delay_mean_s > 1e-6 {
        return fail("hardware.antenna_delay_mean_s", "is in seconds: a DW1000 antenna delay is ≈ 257e-9");
    }
    Ok(())
}

/// The estimator's settings, checked by calib (`ColdStartConfig::validate`).
fn validate_cold_start(c: &calib::cold_start::ColdStartConfig) -> Result<(), ValidationError> {
    c.validate().map_err(|e| ValidationError { key: format!("experiment.cold_start.{}", e.field), message: e.message })
}

/// A tracking experiment's anchors, tracker, methods and layout.
fn validate_tracking(s: &Scenario, e: &crate::scenario::schema::ExperimentSpec) -> Result<(), ValidationError> {
    let n = s.nodes.count as usize;
    if e.anchors.len() < 3 {
        return fail("experiment.anchors", "tracking needs at least 3 anchors (nodes at known positions)");
    }
    for (k, &a) in e.anchors.iter().enumerate() {
        if a >= n || e.anchors[..k].contains(&a) {
            return fail(format!("experiment.anchors[{k}]"), format!("node {a} is out of range (0..{n}) or repeated"));
        }
        if s.nodes.motion.iter().any(|m| m.node() == a) {
            return fail(format!("experiment.anchors[{k}]"), format!("node {a} moves; an anchor stands still"));
        }
    }
    if e.anchors.len() == n {
        return fail("experiment.anchors", "every node is an anchor: nothing to track");
    }
    if let Some(t) = &e.tracker {
        let keys = [
            ("accel_std_mps2", t.accel_std_mps2),
            ("initial_position_std_m", t.initial_position_std_m),
            ("initial_velocity_std_mps", t.initial_velocity_std_mps),
            ("range_std_without_variance_m", t.range_std_without_variance_m),
        ];
        for (key, v) in keys {
            positive(&format!("experiment.tracker.{key}"), v, "")?;
        }
        if !(t.link_std_m >= 0.0 && t.link_std_m.is_finite()) {
            return fail("experiment.tracker.link_std_m", "must be ≥ 0 and finite (m; 0: no link term)");
        }
        if t.huber_k.is_nan() || t.huber_k <= 0.0 {
            return fail("experiment.tracker.huber_k", "must be positive (inf: the plain EKF)");
        }
    }
    if let Some(k) = e.methods.iter().position(|m| {
        matches!(
            m,
            Method::CatoaOnline
                | Method::PerPair
                | Method::CatoaAntennas
                | Method::CatoaLayouts
                | Method::Constant
                | Method::PerNode
        ) || calib::cold_start::Ablation::of(*m).is_some()
    }) {
        return fail(format!("experiment.methods[{k}]"), format!("{} is not offered for tracking", e.methods[k]));
    }
    if matches!(s.nodes.placement, crate::scenario::schema::PlacementSpec::Topologies { .. }) {
        return fail("nodes.placement", "tracking runs one layout (the robots' start), not a list of topologies");
    }
    if e.training_periods_curve.is_some() {
        return fail("experiment.training_periods_curve", "applies to cold-start experiments only");
    }
    Ok(())
}

/// `experiment`, one check per concern: tracking's keys, the cold start's or the warm
/// start's methods, the curve and split, the method names, radio and protocol, the model.
fn validate_experiment(s: &Scenario) -> Result<(), ValidationError> {
    let Some(e) = &s.experiment else { return Ok(()) };
    use crate::scenario::schema::ExperimentKind;
    if e.kind == ExperimentKind::Tracking {
        validate_tracking(s, e)?;
    } else if !e.anchors.is_empty() {
        return fail("experiment.anchors", "applies to tracking experiments only");
    } else if e.tracker.is_some() {
        return fail("experiment.tracker", "applies to tracking experiments only");
    }
    match e.kind {
        ExperimentKind::WarmStart => validate_warm_methods(e)?,
        _ => validate_inheriting(s, e)?,
    }
    if let Some(curve) = &e.training_periods_curve {
        if e.kind != ExperimentKind::ColdStart {
            return fail("experiment.training_periods_curve", "applies to cold-start experiments only");
        }
        if curve.is_empty() || curve.iter().any(|&c| c > 100_000) {
            return fail("experiment.training_periods_curve", "needs one or more counts of at most 100000 periods");
        }
    }
    if !(e.train_fraction > 0.0 && e.train_fraction < 1.0) {
        return fail(
            "experiment.train_fraction",
            format!("must be strictly between 0 and 1, got {}", e.train_fraction),
        );
    }
    validate_method_names(e)?;
    validate_experiment_radio(s, e)?;
    validate_model(e)
}

/// A cold start or tracking run: its warm start, node count and methods.
fn validate_inheriting(s: &Scenario, e: &crate::scenario::schema::ExperimentSpec) -> Result<(), ValidationError> {
    use crate::scenario::schema::ExperimentKind;
    if e.warm_start.is_none() {
        return fail("experiment.warm_start", "a cold start names the warm-start scenario it inherits ζ from");
    }
    if let Some(k) = e.methods.iter().position(|m| matches!(m, Method::PerPair | Method::Constant | Method::PerNode)) {
        return fail(
            format!("experiment.methods[{k}]"),
            format!("{} has no model for new nodes (it needs known ranges): warm starts only", e.methods[k]),
        );
    }
    if s.nodes.count < 4 {
        return fail("nodes.count", "a cold start needs at least 4 nodes");
    }
    if e.kind == ExperimentKind::Tracking && e.training_periods == 0 {
        return fail("experiment.training_periods", "the robots' o needs at least 1 period at rest");
    }
    if let Some(c) = &e.cold_start {
        validate_cold_start(c)?;
    }
    if let Some(k) = e.methods.iter().position(|m| *m == Method::CatoaLayouts) {
        let layouts = match &s.nodes.placement {
            crate::scenario::schema::PlacementSpec::Topologies { positions_m } => positions_m.len(),
            _ => 1,
        };
        if layouts < 2 {
            return fail(
                format!("experiment.methods[{k}]"),
                "catoa-layouts pools the topologies' training periods: it needs a placement of 2 or more topologies",
            );
        }
    }
    if let Some(k) = e.methods.iter().position(|m| *m == Method::CatoaAntennas) {
        if s.nodes.antennas_m.len() < 2 {
            return fail(format!("experiment.methods[{k}]"), "catoa-antennas needs nodes with 2 or more antennas");
        }
        if e.cold_start.as_ref().is_some_and(|c| c.dim != calib::cold_start::Dimension::Two) {
            return fail("experiment.cold_start.dim", "catoa-antennas fits in 2-D (headings are yaws): set \"two\"");
        }
    }
    Ok(())
}

/// A warm start takes neither cold-start settings nor the methods that estimate new nodes' o.
fn validate_warm_methods(e: &crate::scenario::schema::ExperimentSpec) -> Result<(), ValidationError> {
    if e.cold_start.is_some() {
        return fail("experiment.cold_start", "applies to cold-start experiments only");
    } else if let Some(k) = e.methods.iter().position(|m| m.estimates_new_nodes()) {
        return fail(
            format!("experiment.methods[{k}]"),
            format!("{} estimates new nodes' o: cold-start experiments only", e.methods[k]),
        );
    }
    Ok(())
}

/// At least one method (every method is an experiment's; which kinds take it is checked by
/// kind).
fn validate_method_names(e: &crate::scenario::schema::ExperimentSpec) -> Result<(), ValidationError> {
    if e.methods.is_empty() {
        let names: Vec<&str> = crate::scenario::schema::METHODS.iter().map(|m| m.name()).collect();
        return fail("experiment.methods", format!("name at least one of {names:?}"));
    }
    Ok(())
}

/// The DW1000 radio, and a protocol the experiment can range by.
fn validate_experiment_radio(s: &Scenario, e: &crate::scenario::schema::ExperimentSpec) -> Result<(), ValidationError> {
    use crate::scenario::schema::ExperimentKind;
    if s.radio.kind != RadioKind::Dw1000 {
        return fail(
            "radio.kind",
            "a calibration experiment needs the \"dw1000\" radio (its diagnostics are the model's features)",
        );
    }
    let cold = e.kind == ExperimentKind::ColdStart;
    validate_train_by(s, e)?;
    let by_protocol = e.train_by == crate::scenario::schema::TrainBy::Protocol;
    match s.protocol.kind {
        ProtocolKind::Smnr => {}
        ProtocolKind::DsTwr if cold => {
            if let Some(k) = e.methods.iter().position(|m| *m == Method::CatoaOnline) {
                return fail(
                    format!("experiment.methods[{k}]"),
                    "catoa-online refines o from SM-NR test periods; a DS-TWR cold start has none",
                );
            }
        }
        ProtocolKind::DsTwr | ProtocolKind::SsTwr if e.kind == ExperimentKind::Tracking => {
            return fail("protocol.kind", "tracking ranges by SM-NR");
        }
        ProtocolKind::SsTwr if cold && !by_protocol => {
            return fail(
                "protocol.kind",
                "a cold start trains on SM-NR and tests SM-NR or DS-TWR; an SS-TWR cold start trains by its own exchanges (experiment.train_by = \"protocol\")",
            );
        }
        // A warm start trains on and tests either two-way form (docs/physics.md §2a).
        ProtocolKind::DsTwr | ProtocolKind::SsTwr => {}
    }
    Ok(())
}

/// `experiment.train_by = "protocol"`: a cold start of a two-way network, without the methods
/// that read SM-NR training periods.
fn validate_train_by(s: &Scenario, e: &crate::scenario::schema::ExperimentSpec) -> Result<(), ValidationError> {
    use crate::scenario::schema::{ExperimentKind, TrainBy};
    if e.train_by == TrainBy::Smnr {
        return Ok(());
    }
    if e.kind != ExperimentKind::ColdStart || s.protocol.kind == ProtocolKind::Smnr {
        return fail("experiment.train_by", "\"protocol\" applies to cold starts of DS-TWR or SS-TWR networks");
    }
    if let Some(k) = e.methods.iter().position(|m| matches!(m, Method::CatoaAntennas | Method::CatoaOnline)) {
        return fail(
            format!("experiment.methods[{k}]"),
            format!("{} reads SM-NR periods; a cold start trained by two-way exchanges has none", e.methods[k]),
        );
    }
    Ok(())
}

/// `experiment.model`: calib's training bounds, and the feature set's owner.
fn validate_model(e: &crate::scenario::schema::ExperimentSpec) -> Result<(), ValidationError> {
    use crate::scenario::schema::ExperimentKind;
    let m = &e.model;
    // calib's bounds, named as the scenario names them.
    m.settings(0).validate().map_err(|e| ValidationError {
        key: format!("experiment.model.{}", e.field),
        message: format!("must be {}, got {}", e.bound, e.value),
    })?;
    if e.kind != ExperimentKind::WarmStart && !m.features.is_paper() {
        return fail(
            "experiment.model.features",
            "this experiment forms its features under its warm start's model's set; set it in the warm start (or here: warm_start_set = [\"experiment.model.features=\\\"all\\\"\"])",
        );
    }
    Ok(())
}
