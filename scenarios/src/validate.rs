//! Semantic checks beyond types: ranges, units, cross-references. Each failure names the
//! dotted key it is about, so the loader can point at its line.

use crate::build::protocol_of;
use crate::schema::{MotionSpec, PlacementSpec, ProtocolKind, Scenario};

#[derive(Debug, Clone, PartialEq)]
pub struct ValidationError {
    pub key: String,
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

pub const MAX_NODES: u32 = 1024;
/// Longest simulated span, s (SimTime holds ±106 days; keep well inside).
pub const MAX_DURATION_S: f64 = 30.0 * 86_400.0;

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
    let n = s.nodes.count;
    if !(2..=MAX_NODES).contains(&n) {
        return fail("nodes.count", format!("must be between 2 and {MAX_NODES}, got {n}"));
    }
    let n = n as usize;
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
    match &s.nodes.placement {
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
        PlacementSpec::RandomBox { min_m, max_m } => {
            finite3("nodes.placement.min_m", min_m)?;
            finite3("nodes.placement.max_m", max_m)?;
            if min_m.iter().zip(max_m).any(|(lo, hi)| lo > hi) {
                return fail("nodes.placement.max_m", "must be ≥ min_m on every axis");
            }
        }
    }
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
            MotionSpec::Waypoints { points_m, speed_mps, .. } => {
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
            }
        }
    }
    let p = &s.protocol;
    if let Some(key) = p.foreign_keys().first() {
        let kind = match p.kind {
            ProtocolKind::Smnr => "smnr",
            ProtocolKind::DsTwr => "ds_twr",
        };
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
    }
    let rate_hz = p.rate_hz;
    positive("protocol.rate_hz", rate_hz, "Hz")?;
    if s.periods as f64 / rate_hz > MAX_DURATION_S {
        return fail(
            "periods",
            format!("{} periods at {rate_hz} Hz exceed the longest run ({MAX_DURATION_S} s)", s.periods),
        );
    }
    let protocol = protocol_of(&s.protocol).map_err(|message| ValidationError { key: "protocol".into(), message })?;
    protocol.validate(n).map_err(|e| ValidationError { key: "protocol".into(), message: e.to_string() })?;
    let c = &s.clocks;
    if !(0.0..1000.0).contains(&c.skew_ppm_max) {
        return fail("clocks.skew_ppm_max", format!("must be in [0, 1000) ppm, got {}", c.skew_ppm_max));
    }
    if !(c.skew_walk_ppm_per_sqrt_s >= 0.0 && c.skew_walk_ppm_per_sqrt_s.is_finite()) {
        return fail("clocks.skew_walk_ppm_per_sqrt_s", "must be ≥ 0 and finite (0 turns the walk off)");
    }
    positive("clocks.skew_walk_step_s", c.skew_walk_step_s, "s")?;
    Ok(())
}
