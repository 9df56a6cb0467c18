//! Scenario → simulator inputs: world, protocol, hardware.

use crate::scenario::schema::{MotionSpec, PlacementSpec, ProtocolKind, ProtocolSpec, RadioKind, Scenario};
use radio_model::channel::ChannelParams;
use radio_model::receiver::{LdeParams, Prf, PulseShape};
use radio_model::{
    AnyRadio, ClockConfig, Dw1000Config, Dw1000Radio, HardwareSpread, IdealRadio, LinkStates, NodeHardware,
};
use rand::RngExt;
use sim_core::{
    DsTwrSchedule, Node, Point, Protocol, RngStreams, SimDuration, SmnrSchedule, SsTwrSchedule, Trajectory, Vec3,
    World, key,
};

/// The receivers' PRF as calib's features know it.
pub fn prf(s: &Scenario) -> calib::features::Prf {
    if s.radio.prf_mhz == Some(16) { calib::features::Prf::Mhz16 } else { calib::features::Prf::Mhz64 }
}

/// Why a validated scenario still cannot be built into a simulation.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BuildError {
    /// A time that is zero, negative or beyond the simulation clock.
    #[error("{what} = {seconds} s is not a usable duration")]
    Duration {
        /// Which setting.
        what: &'static str,
        /// Its value, s.
        seconds: f64,
    },
    /// A node's motion cannot be followed.
    #[error("node {node}: bad trajectory")]
    Trajectory {
        /// The node.
        node: usize,
        /// Why.
        #[source]
        source: sim_core::geometry::TrajectoryError,
    },
    /// A node's clock or hardware cannot be drawn.
    #[error("node {node}: bad hardware")]
    Hardware {
        /// The node.
        node: usize,
        /// Why.
        #[source]
        source: radio_model::hardware::HardwareError,
    },
}

fn duration(seconds: f64, what: &'static str) -> Result<SimDuration, BuildError> {
    SimDuration::from_secs_f64(seconds).filter(|d| d.as_ps() > 0).ok_or(BuildError::Duration { what, seconds })
}

/// The sim-core protocol for a protocol spec.
pub fn protocol_of(spec: &ProtocolSpec) -> Result<Protocol, BuildError> {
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
        ProtocolKind::SsTwr => Protocol::SsTwr(SsTwrSchedule {
            pairs: spec.pairs.iter().flatten().map(|p| (p[0], p[1])).collect(),
            exchange_spacing: duration(spec.exchange_spacing_s(), "exchange_spacing_s")?,
            response_delay: duration(spec.response_delay_s(), "response_delay_s")?,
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
        PlacementSpec::Rectangles { .. } | PlacementSpec::Topologies { .. } | PlacementSpec::Cells { .. } => {
            topologies(s, streams).into_iter().next().unwrap_or_default()
        }
        PlacementSpec::Rectangle { width_m, height_m, z_m } => {
            vec![
                Vec3::new(0.0, 0.0, *z_m),
                Vec3::new(*width_m, 0.0, *z_m),
                Vec3::new(*width_m, *height_m, *z_m),
                Vec3::new(0.0, *height_m, *z_m),
            ]
        }
        PlacementSpec::Grid { spacing_m, z_m } => {
            let columns = (n as f64).sqrt().ceil().max(1.0) as usize;
            (0..n)
                .map(|k| Vec3::new((k % columns) as f64 * spacing_m, (k / columns) as f64 * spacing_m, *z_m))
                .collect()
        }
        PlacementSpec::Ring { spacing_m, z_m } => {
            let radius_m = spacing_m * (n as f64 / std::f64::consts::PI).sqrt();
            (0..n)
                .map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / n as f64;
                    Vec3::new(radius_m * a.cos(), radius_m * a.sin(), *z_m)
                })
                .collect()
        }
        PlacementSpec::Scatter { spacing_m, min_separation_m, z_m } => {
            scatter(n, *spacing_m, min_separation_m.unwrap_or(0.5 * spacing_m), *z_m, streams)
        }
        PlacementSpec::Line { spacing_m, width_m, z_m } => (0..n)
            .map(|k| Vec3::new(k as f64 * spacing_m, (k % 2) as f64 * width_m.unwrap_or(*spacing_m), *z_m))
            .collect(),
        PlacementSpec::Clusters { spacing_m, clusters, z_m } => {
            let groups = clusters.unwrap_or(3);
            let centre_radius_m = spacing_m * (n as f64 / std::f64::consts::PI).sqrt();
            // Each group's disc holds its share of the nodes at one per spacing².
            let disc_m = spacing_m * ((n as f64 / groups as f64) / std::f64::consts::PI).sqrt();
            let draw = |k: usize, rng: &mut sim_core::rng::StreamRng| {
                let a = std::f64::consts::TAU * (k % groups) as f64 / groups as f64;
                let (r, t) =
                    (disc_m * rng.random_range(0.0f64..1.0).sqrt(), rng.random_range(0.0..std::f64::consts::TAU));
                Vec3::new(centre_radius_m * a.cos() + r * t.cos(), centre_radius_m * a.sin() + r * t.sin(), *z_m)
            };
            separated(n, 0.5 * spacing_m, streams, draw)
        }
        PlacementSpec::Hull { spacing_m, z_m } => {
            let side_m = spacing_m * (n as f64).sqrt();
            let band_m = 0.1 * side_m;
            let draw = |k: usize, rng: &mut sim_core::rng::StreamRng| {
                let (u, v) = (rng.random_range(0.0..side_m), rng.random_range(0.0..band_m));
                if k % 4 == 3 {
                    return Vec3::new(u, rng.random_range(0.0..side_m), *z_m);
                }
                // One of the four edges' bands, then along it.
                match rng.random_range(0..4u32) {
                    0 => Vec3::new(u, v, *z_m),
                    1 => Vec3::new(u, side_m - v, *z_m),
                    2 => Vec3::new(v, u, *z_m),
                    _ => Vec3::new(side_m - v, u, *z_m),
                }
            };
            separated(n, 0.5 * spacing_m, streams, draw)
        }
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

/// Draws per node before a `scatter` placement takes its best draw (the one farthest from
/// the earlier nodes) instead: never reached at the densities validation allows.
const SCATTER_DRAWS: usize = 10_000;

/// A `scatter` placement: node k uniform in the square of side spacing·√n from stream
/// ("placement", k), redrawn until it is `min_separation_m` from every earlier node.
fn scatter(n: usize, spacing_m: f64, min_separation_m: f64, z_m: f64, streams: &RngStreams) -> Vec<Vec3> {
    let side_m = spacing_m * (n as f64).sqrt();
    separated(n, min_separation_m, streams, |_, rng| {
        Vec3::new(rng.random_range(0.0..side_m), rng.random_range(0.0..side_m), z_m)
    })
}

/// Node k drawn by `draw(k, rng)` from stream ("placement", k), redrawn until it is
/// `min_separation_m` from every earlier node (after `SCATTER_DRAWS`, the draw farthest from
/// them).
fn separated(
    n: usize,
    min_separation_m: f64,
    streams: &RngStreams,
    draw: impl Fn(usize, &mut sim_core::rng::StreamRng) -> Vec3,
) -> Vec<Vec3> {
    let mut placed: Vec<Vec3> = Vec::with_capacity(n);
    for node in 0..n {
        let mut rng = streams.stream(&key!("placement", node));
        let mut best = (f64::NEG_INFINITY, Vec3::zeros());
        for _ in 0..SCATTER_DRAWS {
            let p = draw(node, &mut rng);
            let nearest_m = placed.iter().map(|q| (p - q).norm()).fold(f64::INFINITY, f64::min);
            if nearest_m > best.0 {
                best = (nearest_m, p);
            }
            if nearest_m >= min_separation_m {
                break;
            }
        }
        placed.push(best.1);
    }
    placed
}

/// Every topology of a scenario (one for the single placements).
pub fn topologies(s: &Scenario, streams: &RngStreams) -> Vec<Vec<Vec3>> {
    let corners = |w: f64, h: f64, z: f64| {
        vec![Vec3::new(0.0, 0.0, z), Vec3::new(w, 0.0, z), Vec3::new(w, h, z), Vec3::new(0.0, h, z)]
    };
    match &s.nodes.placement {
        PlacementSpec::Rectangles { base_m, k, aspect, z_m } => {
            k.iter().map(|&k| corners(k as f64 * base_m, aspect * k as f64 * base_m, *z_m)).collect()
        }
        PlacementSpec::Topologies { positions_m } => {
            positions_m.iter().map(|list| list.iter().map(vec3).collect()).collect()
        }
        PlacementSpec::Cells { tag_m, anchor_heights_m, distances_m, .. } => cells(anchor_heights_m, distances_m)
            .into_iter()
            .map(|(h, d)| vec![vec3(tag_m), Vec3::new(tag_m[0] + d, tag_m[1], h)])
            .collect(),
        _ => vec![placements(s, streams)],
    }
}

/// The (anchor height, distance) of every cell of a `cells` placement, heights outer.
pub fn cells(anchor_heights_m: &[f64], distances_m: &[f64]) -> Vec<(f64, f64)> {
    anchor_heights_m.iter().flat_map(|&h| distances_m.iter().map(move |&d| (h, d))).collect()
}

/// The scenario with topology `t` as its (explicit) placement.
pub fn with_topology(s: &Scenario, streams: &RngStreams, t: usize) -> Option<Scenario> {
    let list = topologies(s, streams).into_iter().nth(t)?;
    let mut one = s.clone();
    one.nodes.placement = PlacementSpec::Explicit { positions_m: list.iter().map(|p| [p.x, p.y, p.z]).collect() };
    Some(one)
}

/// The world of a validated scenario.
pub fn world(s: &Scenario, streams: &RngStreams) -> Result<World, BuildError> {
    let positions = placements(s, streams);
    let antennas: Vec<Point> = s.nodes.antennas_m.iter().map(|a| Point::from(vec3(a))).collect();
    let heading =
        |node: usize| s.nodes.headings_deg.as_ref().and_then(|h| h.get(node)).copied().unwrap_or(0.0).to_radians();
    let mut nodes: Vec<Node> = positions
        .iter()
        .enumerate()
        .map(|(node, p)| Node {
            antennas_in_body: antennas.clone(),
            reference_antenna: s.nodes.reference_antenna,
            trajectory: Trajectory::Static { position_m: *p, yaw_rad: heading(node) },
        })
        .collect();
    for m in &s.nodes.motion {
        let node = m.node();
        let trajectory = match m {
            MotionSpec::Circle { center_m, radius_m, speed_mps, phase_rad, .. } => {
                let center = center_m.as_ref().map_or(positions[node], vec3);
                Trajectory::circle(center, *radius_m, *speed_mps, *phase_rad)
            }
            MotionSpec::Waypoints { points_m, speed_mps, looped, accel_mps2, turn_rate_dps, .. } => {
                let options = sim_core::WaypointOptions {
                    speed_mps: *speed_mps,
                    looped: *looped,
                    accel_mps2: *accel_mps2,
                    turn_rate_rad_s: turn_rate_dps.map(f64::to_radians),
                };
                Trajectory::waypoints(points_m.iter().map(vec3).collect(), options)
            }
        };
        nodes[node].trajectory = trajectory.map_err(|source| BuildError::Trajectory { node, source })?;
    }
    Ok(World::new(nodes))
}

/// The clock settings of a scenario.
pub fn clock_config(s: &Scenario) -> ClockConfig {
    ClockConfig {
        skew_ppm_max: s.clocks.skew_ppm_max,
        random_offset: s.clocks.random_offset,
        skew_walk_ppm_per_sqrt_s: s.clocks.skew_walk_ppm_per_sqrt_s,
        skew_walk_step_s: s.clocks.skew_walk_step_s,
        temperature: s.temperature,
    }
}

/// Each antenna's boresight as a body-frame yaw, rad: as given, or outward along its offset.
pub fn antenna_boresights_rad(s: &Scenario) -> Vec<f64> {
    match &s.nodes.antenna_boresight_deg {
        Some(deg) => deg.iter().map(|d| d.to_radians()).collect(),
        None => {
            s.nodes.antennas_m.iter().map(|a| if a[0] == 0.0 && a[1] == 0.0 { 0.0 } else { a[1].atan2(a[0]) }).collect()
        }
    }
}

/// The DW1000 configuration of a validated scenario (defaults for absent keys).
pub fn dw1000_config(s: &Scenario) -> Dw1000Config {
    let r = &s.radio;
    let d = Dw1000Config::default();
    // With a channel number, the hall set's free-space loss is at that carrier.
    let hall = || {
        let mut h = radio_model::dw1000::hall_los();
        if let Some(ch) = r.uwb_channel {
            h.pl0_db = ch.free_space_pl0_db();
        }
        h
    };
    let set = |name: Option<&str>, custom: Option<ChannelParams>, fallback: ChannelParams| match name {
        Some("hall") => hall(),
        Some("custom") => custom.unwrap_or(fallback),
        Some(cm) => ChannelParams::preset(cm).unwrap_or(fallback),
        None => fallback,
    };
    let c = r.channel.clone().unwrap_or_default();
    let pairs = |v: &[[usize; 2]]| v.iter().map(|p| (p[0], p[1])).collect();
    Dw1000Config {
        prf: if r.prf_mhz == Some(16) { Prf::Mhz16 } else { Prf::Mhz64 },
        rxpacc: r.rxpacc.unwrap_or(d.rxpacc),
        cir: r.cir.unwrap_or(d.cir),
        bias_model: r.bias_model.unwrap_or(d.bias_model),
        tx_power_dbm: r.tx_power_dbm.unwrap_or(d.tx_power_dbm),
        antenna_gain_dbi: r.antenna_gain_dbi.unwrap_or(d.antenna_gain_dbi),
        noise_dbm: r.noise_dbm.unwrap_or(d.noise_dbm),
        lde: LdeParams {
            ntm: r.ntm.unwrap_or(d.lde.ntm),
            pmult: r.pmult.unwrap_or(d.lde.pmult),
            search_back_taps: r.search_back_taps.unwrap_or(d.lde.search_back_taps),
        },
        extra_loss_probability: r.extra_loss_probability.unwrap_or(d.extra_loss_probability),
        coherence_distance_m: r.coherence_distance_m.unwrap_or(d.coherence_distance_m),
        los: set(c.los.as_deref(), c.custom_los, if r.uwb_channel.is_some() { hall() } else { d.los }),
        nlos: set(c.nlos.as_deref(), c.custom_nlos, d.nlos),
        los_k_factor_db: r.los_k_factor_db.or(d.los_k_factor_db),
        links: LinkStates {
            nlos_probability: c.nlos_probability,
            nlos_pairs: pairs(&c.nlos_pairs),
            los_pairs: pairs(&c.los_pairs),
        },
        lde_reference_level_dbm: r.lde_reference_level_dbm.unwrap_or(d.lde_reference_level_dbm),
        pulse: r.pulse.unwrap_or_else(|| {
            r.uwb_channel.map_or(d.pulse, |ch| PulseShape::CosSquared { half_width_s: ch.pulse_half_width_s() })
        }),
        uwb_channel: r.uwb_channel.unwrap_or(d.uwb_channel),
        surfaces: r.surfaces.clone().unwrap_or_default(),
        agc: r.agc,
        pattern: r.antenna.unwrap_or_default(),
        antenna_boresight_rad: antenna_boresights_rad(s),
        carrier_offset_noise_ppm: r.carrier_offset_noise_ppm.unwrap_or(d.carrier_offset_noise_ppm),
        sampling_phase_taps: r.sampling_phase_taps.or(d.sampling_phase_taps),
        stamp_jitter_s: r.stamp_jitter_s.unwrap_or(d.stamp_jitter_s),
        fp_ampl_noise_db: r.fp_ampl_noise_db.unwrap_or(d.fp_ampl_noise_db),
        cir_pwr_noise_db: r.cir_pwr_noise_db.unwrap_or(d.cir_pwr_noise_db),
    }
}

/// The hardware spread of a scenario (none when `hardware.spread` is false).
pub fn hardware_spread(s: &Scenario) -> HardwareSpread {
    let h = s.hardware.clone().unwrap_or_default();
    if !h.spread {
        return HardwareSpread { configured_delay_ticks: h.configured_delay_ticks, ..HardwareSpread::none() };
    }
    HardwareSpread {
        antenna_delay_mean_s: h.antenna_delay_mean_s,
        antenna_delay_std_s: h.antenna_delay_std_s,
        rx_gain_std_db: h.rx_gain_std_db,
        ntm_std: h.ntm_std,
        configured_delay_ticks: h.configured_delay_ticks,
    }
}

/// The radio of a validated scenario, with every node's hardware drawn from its streams.
pub fn radio(s: &Scenario, streams: &RngStreams, duration_s: f64) -> Result<AnyRadio, BuildError> {
    let cfg = clock_config(s);
    let antennas = s.nodes.antennas_m.len();
    let spread = hardware_spread(s);
    let mut hardware = Vec::with_capacity(s.nodes.count as usize);
    for node in 0..s.nodes.count as usize {
        let hardware_error = |source| BuildError::Hardware { node, source };
        let (clock, skew) = cfg.draw(streams, node, duration_s).map_err(hardware_error)?;
        hardware.push(match s.radio.kind {
            RadioKind::Ideal => NodeHardware::ideal(clock, skew, antennas),
            RadioKind::Dw1000 => {
                let mut hw = spread.draw(streams, node, antennas, clock, skew).map_err(hardware_error)?;
                if let Some(t) = &s.temperature {
                    hw.apply_temperature(t, t.node(streams, node));
                }
                hw
            }
        });
    }
    Ok(match s.radio.kind {
        RadioKind::Ideal => AnyRadio::Ideal(IdealRadio::new(hardware)),
        RadioKind::Dw1000 => AnyRadio::Dw1000(Box::new(Dw1000Radio::new(dw1000_config(s), hardware, *streams))),
    })
}
