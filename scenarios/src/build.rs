//! Scenario → simulator inputs: world, protocol, hardware.

use crate::schema::{MotionSpec, PlacementSpec, ProtocolKind, ProtocolSpec, Scenario};
use radio_model::{ClockConfig, NodeHardware};
use rand::RngExt;
use sim_core::{
    DsTwrSchedule, Node, Point, Protocol, RngStreams, SimDuration, SmnrSchedule, Trajectory, Vec3, World, key,
};

fn duration(s: f64, what: &str) -> Result<SimDuration, String> {
    SimDuration::from_secs_f64(s)
        .filter(|d| d.as_ps() > 0)
        .ok_or_else(|| format!("{what} = {s} s is not a usable duration"))
}

/// The sim-core protocol for a protocol spec.
pub fn protocol_of(spec: &ProtocolSpec) -> Result<Protocol, String> {
    let period = duration(1.0 / spec.rate_hz, "1 / rate_hz")?;
    Ok(match spec.kind {
        ProtocolKind::Smnr => Protocol::Smnr(SmnrSchedule { slot: duration(spec.slot_s(), "slot_s")?, period }),
        ProtocolKind::DsTwr => Protocol::DsTwr(DsTwrSchedule {
            pairs: spec.pairs.iter().flatten().map(|p| (p[0], p[1])).collect(),
            exchange_spacing: duration(spec.exchange_spacing_s(), "exchange_spacing_s")?,
            response_delay: duration(spec.response_delay_s(), "response_delay_s")?,
            final_delay: duration(spec.final_delay_s(), "final_delay_s")?,
            period,
        }),
    })
}

fn vec3(a: &[f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

/// Initial node positions (from stream ("placement", node) for random placements).
pub fn placements(s: &Scenario, streams: &RngStreams) -> Vec<Vec3> {
    let n = s.nodes.count as usize;
    match &s.nodes.placement {
        PlacementSpec::Explicit { positions_m } => positions_m.iter().map(vec3).collect(),
        PlacementSpec::RandomBox { min_m, max_m } => (0..n)
            .map(|node| {
                let mut rng = streams.stream(&key!("placement", node));
                let mut axis = |k: usize| {
                    if max_m[k] > min_m[k] { rng.random_range(min_m[k]..max_m[k]) } else { min_m[k] }
                };
                let (x, y, z) = (axis(0), axis(1), axis(2));
                Vec3::new(x, y, z)
            })
            .collect(),
    }
}

/// The world of a validated scenario.
pub fn world(s: &Scenario, streams: &RngStreams) -> Result<World, String> {
    let positions = placements(s, streams);
    let antennas: Vec<Point> = s.nodes.antennas_m.iter().map(|a| Point::from(vec3(a))).collect();
    let mut nodes: Vec<Node> = positions
        .iter()
        .map(|p| Node {
            antennas_in_body: antennas.clone(),
            reference_antenna: s.nodes.reference_antenna,
            trajectory: Trajectory::stationary(*p),
        })
        .collect();
    for m in &s.nodes.motion {
        let node = m.node();
        let trajectory = match m {
            MotionSpec::Circle { center_m, radius_m, speed_mps, phase_rad, .. } => {
                let center = center_m.as_ref().map_or(positions[node], vec3);
                Trajectory::circle(center, *radius_m, *speed_mps, *phase_rad)
            }
            MotionSpec::Waypoints { points_m, speed_mps, looped, .. } => {
                Trajectory::waypoints(points_m.iter().map(vec3).collect(), *speed_mps, *looped)
            }
        };
        nodes[node].trajectory = trajectory.map_err(|e| format!("node {node}: {e}"))?;
    }
    Ok(World::new(nodes))
}

pub fn clock_config(s: &Scenario) -> ClockConfig {
    ClockConfig {
        skew_ppm_max: s.clocks.skew_ppm_max,
        random_offset: s.clocks.random_offset,
        skew_walk_ppm_per_sqrt_s: s.clocks.skew_walk_ppm_per_sqrt_s,
        skew_walk_step_s: s.clocks.skew_walk_step_s,
    }
}

/// Each node's hardware for the ideal radio.
pub fn hardware(s: &Scenario, streams: &RngStreams, duration_s: f64) -> Result<Vec<NodeHardware>, String> {
    let cfg = clock_config(s);
    (0..s.nodes.count as usize)
        .map(|node| {
            let (clock, skew) = cfg.draw(streams, node, duration_s).map_err(|e| e.to_string())?;
            Ok(NodeHardware::ideal(clock, skew, s.nodes.antennas_m.len()))
        })
        .collect()
}
