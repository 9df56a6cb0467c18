//! Poses and trajectories. A trajectory gives the exact pose of a node's body at any SimTime.
//!
//! Bodies rotate about the world z axis only (yaw): enough for ground robots and for antenna
//! offsets to move with the body. Positions are metres in the world frame.

use crate::time::{PS_PER_S, SimTime};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// A vector in metres.
pub type Vec3 = Vector3<f64>;
/// A point in the world frame, metres.
pub type Point = Point3<f64>;

/// The pose of a body: `world_from_body * point_in_body = point_in_world`.
pub type Pose = Isometry3<f64>;

fn pose(position: Vec3, yaw_rad: f64) -> Pose {
    Isometry3::from_parts(Translation3::from(position), UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_rad))
}

#[derive(Clone, Debug, PartialEq)]
/// How a node moves: `world_from_body` at any time.
pub enum Trajectory {
    /// Standing still.
    Static {
        /// Position, m.
        position_m: Vec3,
        /// Heading about z, rad.
        yaw_rad: f64,
    },
    /// Straight segments through `points_m` at `speed_mps`, yaw along the segment. After the
    /// last point the node stops there, or starts over from the first point (through the
    /// closing segment) when `looped`.
    ///
    /// Without `stops` the speed is constant, and the velocity and the heading turn at a
    /// point in no time. With them the node stops at every point as a ground robot following
    /// waypoints does ([`Stops`]).
    Waypoints {
        /// The points, m.
        points_m: Vec<Vec3>,
        /// Speed along the path (the cruise speed with `stops`), m/s.
        speed_mps: f64,
        /// Start over after the last point.
        looped: bool,
        /// Cumulative arc length at each point, metres (derived once in `waypoints`).
        cumulative_m: Vec<f64>,
        /// How the node stops at every point; `None`: constant speed throughout.
        stops: Option<Stops>,
    },
    /// A horizontal circle about `center_m`, counter-clockwise at `speed_mps`, starting at
    /// angle `phase_rad`; yaw along the tangent.
    Circle {
        /// Centre, m.
        center_m: Vec3,
        /// Radius, m.
        radius_m: f64,
        /// Speed along the circle, m/s.
        speed_mps: f64,
        /// Angle of the start on the circle, rad.
        phase_rad: f64,
    },
}

#[derive(Debug, thiserror::Error, PartialEq)]
/// Why a trajectory cannot be built.
pub enum TrajectoryError {
    #[error("a waypoint trajectory needs at least two points")]
    /// Fewer than two waypoints.
    TooFewPoints,
    #[error("speed must be positive and finite, got {0} m/s")]
    /// A speed that is not positive and finite.
    BadSpeed(f64),
    #[error("radius must be positive and finite, got {0} m")]
    /// A radius that is not positive and finite.
    BadRadius(f64),
    #[error("acceleration must be positive and finite, got {0} m/s²")]
    /// An acceleration that is not positive and finite.
    BadAcceleration(f64),
    #[error("turn rate must be positive and finite, got {0} rad/s")]
    /// A turn rate that is not positive and finite.
    BadTurnRate(f64),
    #[error("a turn in place needs the node to stop at the points: set an acceleration")]
    /// A turn rate without an acceleration.
    TurnWithoutStops,
    #[error("consecutive waypoints {0} and {1} coincide")]
    /// Two consecutive waypoints coincide.
    RepeatedPoint(usize, usize),
}

impl Trajectory {
    /// Standing at `position_m`, heading 0.
    pub fn stationary(position_m: Vec3) -> Self {
        Trajectory::Static { position_m, yaw_rad: 0.0 }
    }

    /// Straight segments through `points_m`, at constant speed or stopping at every point
    /// ([`Trajectory::Waypoints`], [`WaypointOptions`]).
    ///
    /// Returns an error if there are fewer than two points, two consecutive points coincide,
    /// the speed, the acceleration or the turn rate is not positive and finite, or a turn rate
    /// comes without an acceleration.
    pub fn waypoints(points_m: Vec<Vec3>, options: WaypointOptions) -> Result<Self, TrajectoryError> {
        let WaypointOptions { speed_mps, looped, accel_mps2, turn_rate_rad_s } = options;
        if points_m.len() < 2 {
            return Err(TrajectoryError::TooFewPoints);
        }
        if !(speed_mps > 0.0 && speed_mps.is_finite()) {
            return Err(TrajectoryError::BadSpeed(speed_mps));
        }
        if let Some(a) = accel_mps2
            && !(a > 0.0 && a.is_finite())
        {
            return Err(TrajectoryError::BadAcceleration(a));
        }
        if let Some(w) = turn_rate_rad_s {
            if !(w > 0.0 && w.is_finite()) {
                return Err(TrajectoryError::BadTurnRate(w));
            }
            if accel_mps2.is_none() {
                return Err(TrajectoryError::TurnWithoutStops);
            }
        }
        let mut path = points_m.clone();
        if looped {
            path.push(points_m[0]);
        }
        let mut cumulative_m = vec![0.0];
        for (k, w) in path.windows(2).enumerate() {
            let len = (w[1] - w[0]).norm();
            if len == 0.0 {
                return Err(TrajectoryError::RepeatedPoint(k, (k + 1) % points_m.len()));
            }
            cumulative_m.push(cumulative_m[k] + len);
        }
        let stops = accel_mps2.map(|a| Stops::new(&path, &cumulative_m, speed_mps, a, turn_rate_rad_s, looped));
        Ok(Trajectory::Waypoints { points_m: path, speed_mps, looped, cumulative_m, stops })
    }

    /// A horizontal circle.
    ///
    /// Returns an error if the radius or the speed is not positive and finite.
    pub fn circle(center_m: Vec3, radius_m: f64, speed_mps: f64, phase_rad: f64) -> Result<Self, TrajectoryError> {
        if !(radius_m > 0.0 && radius_m.is_finite()) {
            return Err(TrajectoryError::BadRadius(radius_m));
        }
        if !(speed_mps > 0.0 && speed_mps.is_finite()) {
            return Err(TrajectoryError::BadSpeed(speed_mps));
        }
        Ok(Trajectory::Circle { center_m, radius_m, speed_mps, phase_rad })
    }

    /// True while the body can move (used to decide whether links are static).
    pub fn is_static(&self) -> bool {
        matches!(self, Trajectory::Static { .. })
    }

    /// Exact pose at `t`.
    pub fn world_from_body(&self, t: SimTime) -> Pose {
        // Split seconds into whole + fractional parts so a long run keeps ps resolution.
        let ps = t.as_ps();
        let secs = (ps / PS_PER_S) as f64 + (ps % PS_PER_S) as f64 / PS_PER_S as f64;
        match self {
            Trajectory::Static { position_m, yaw_rad } => pose(*position_m, *yaw_rad),
            Trajectory::Circle { center_m, radius_m, speed_mps, phase_rad } => {
                let angle = phase_rad + speed_mps / radius_m * secs;
                let (s, c) = angle.sin_cos();
                let position = center_m + Vec3::new(radius_m * c, radius_m * s, 0.0);
                pose(position, angle + std::f64::consts::FRAC_PI_2)
            }
            Trajectory::Waypoints { points_m, speed_mps, looped, cumulative_m, stops: Some(stops) } => {
                let n = points_m.len();
                let Some(((k, tau), _)) = stops.locate(secs, *looped) else {
                    let dir = points_m[n - 1] - points_m[n - 2];
                    return pose(points_m[n - 1], dir.y.atan2(dir.x));
                };
                let len = cumulative_m[k + 1] - cumulative_m[k];
                let dir = points_m[k + 1] - points_m[k];
                let heading = dir.y.atan2(dir.x);
                if tau < stops.move_s[k] {
                    let along = SpeedRamp::new(len, *speed_mps, stops.accel_mps2).distance_m(tau);
                    pose(points_m[k] + dir * (along / len), heading)
                } else {
                    // The turn in place: yaw rate ∝ sin(πu), from rest to rest.
                    let u =
                        if stops.turn_s[k] > 0.0 { ((tau - stops.move_s[k]) / stops.turn_s[k]).min(1.0) } else { 1.0 };
                    let turned = stops.turn_rad[k] * 0.5 * (1.0 - (std::f64::consts::PI * u).cos());
                    pose(points_m[k + 1], heading + turned)
                }
            }
            Trajectory::Waypoints { points_m, speed_mps, looped, cumulative_m, stops: None } => {
                let total = *cumulative_m.last().unwrap_or(&0.0);
                let mut s = speed_mps * secs.max(0.0);
                if *looped {
                    s %= total;
                } else if s >= total {
                    let n = points_m.len();
                    let dir = points_m[n - 1] - points_m[n - 2];
                    return pose(points_m[n - 1], dir.y.atan2(dir.x));
                }
                // Segment k spans cumulative_m[k]..cumulative_m[k+1].
                let k = cumulative_m.partition_point(|&c| c <= s).saturating_sub(1).min(points_m.len() - 2);
                let dir = points_m[k + 1] - points_m[k];
                let frac = (s - cumulative_m[k]) / (cumulative_m[k + 1] - cumulative_m[k]);
                pose(points_m[k] + dir * frac, dir.y.atan2(dir.x))
            }
        }
    }

    /// Path length travelled since t = 0, m (0 for a static body).
    pub fn distance_travelled_m(&self, t: SimTime) -> f64 {
        let secs = t.as_ps().max(0) as f64 / PS_PER_S as f64;
        match self {
            Trajectory::Static { .. } => 0.0,
            Trajectory::Circle { speed_mps, .. } => speed_mps * secs,
            Trajectory::Waypoints { speed_mps, looped, cumulative_m, stops: None, .. } => {
                let s = speed_mps * secs;
                if *looped { s } else { s.min(*cumulative_m.last().unwrap_or(&0.0)) }
            }
            Trajectory::Waypoints { speed_mps, looped, cumulative_m, stops: Some(stops), .. } => {
                let total_m = *cumulative_m.last().unwrap_or(&0.0);
                let Some(((k, tau), laps)) = stops.locate(secs, *looped) else { return total_m };
                let len = cumulative_m[k + 1] - cumulative_m[k];
                let along = if tau < stops.move_s[k] {
                    SpeedRamp::new(len, *speed_mps, stops.accel_mps2).distance_m(tau)
                } else {
                    len
                };
                laps * total_m + cumulative_m[k] + along
            }
        }
    }

    /// The body origin in the world at `t`.
    pub fn position_in_world(&self, t: SimTime) -> Point {
        self.world_from_body(t) * Point::origin()
    }
}

/// How a node follows its waypoints ([`Trajectory::waypoints`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaypointOptions {
    /// Speed along the path (the cruise speed when stopping), m/s.
    pub speed_mps: f64,
    /// Start over after the last point.
    pub looped: bool,
    /// Stop at every point, braking into it and accelerating out of it at this rate, m/s²;
    /// `None`: constant speed throughout.
    pub accel_mps2: Option<f64>,
    /// Turn in place at a stop with this peak yaw rate, rad/s; `None`: the heading turns in
    /// no time. Needs `accel_mps2`.
    pub turn_rate_rad_s: Option<f64>,
}

impl WaypointOptions {
    /// Constant speed, no stops.
    pub fn constant_speed(speed_mps: f64, looped: bool) -> Self {
        WaypointOptions { speed_mps, looped, accel_mps2: None, turn_rate_rad_s: None }
    }
}

/// Stops at every waypoint: the node brakes at `accel_mps2` into a point, turns in place to
/// the next segment's heading and accelerates at `accel_mps2` out of it, as a ground robot
/// following waypoints does (a segment too short to reach the cruise speed peaks below it).
/// Its position and its antennas (which sit off the body's origin) then move without jumps.
/// The turn's yaw rate rises and falls as sin(πu) over u ∈ [0, 1], peaking at
/// `turn_rate_rad_s`: a turn by Δψ takes |Δψ|·π/(2ω).
#[derive(Clone, Debug, PartialEq)]
pub struct Stops {
    /// Acceleration and braking, m/s².
    pub accel_mps2: f64,
    /// When each segment starts, s from the first point; one more entry for the end of the
    /// path (or of a lap).
    pub start_s: Vec<f64>,
    /// Each segment's time on the move, s.
    pub move_s: Vec<f64>,
    /// The turn at each segment's end, to the next segment's heading, rad in (−π, π] (0 at
    /// the end of a path that is not looped).
    pub turn_rad: Vec<f64>,
    /// That turn's time, s.
    pub turn_s: Vec<f64>,
}

impl Stops {
    fn new(
        path: &[Vec3],
        cumulative_m: &[f64],
        speed_mps: f64,
        accel_mps2: f64,
        turn_rate: Option<f64>,
        looped: bool,
    ) -> Self {
        let segments = path.len() - 1;
        let heading = |k: usize| {
            let d = path[k + 1] - path[k];
            d.y.atan2(d.x)
        };
        let (mut start_s, mut move_s, mut turn_rad, mut turn_s) = (vec![0.0], vec![], vec![], vec![]);
        for k in 0..segments {
            let moving = SpeedRamp::new(cumulative_m[k + 1] - cumulative_m[k], speed_mps, accel_mps2).duration_s();
            let next = if k + 1 < segments {
                Some(k + 1)
            } else if looped {
                Some(0)
            } else {
                None
            };
            let turn = next.map_or(0.0, |m| {
                let d = (heading(m) - heading(k)).rem_euclid(std::f64::consts::TAU);
                if d > std::f64::consts::PI { d - std::f64::consts::TAU } else { d }
            });
            let turning = turn_rate.map_or(0.0, |w| turn.abs() * std::f64::consts::FRAC_PI_2 / w);
            move_s.push(moving);
            turn_rad.push(turn);
            turn_s.push(turning);
            start_s.push(start_s[k] + moving + turning);
        }
        Stops { accel_mps2, start_s, move_s, turn_rad, turn_s }
    }

    /// The segment and the time into it at `secs`, and the laps completed before; `None`
    /// past the end of a path that is not looped.
    fn locate(&self, secs: f64, looped: bool) -> Option<((usize, f64), f64)> {
        let total_s = *self.start_s.last().unwrap_or(&0.0);
        let secs = secs.max(0.0);
        let (laps, t) = if looped {
            ((secs / total_s).floor(), secs.rem_euclid(total_s))
        } else if secs >= total_s {
            return None;
        } else {
            (0.0, secs)
        };
        let k = self.start_s.partition_point(|&c| c <= t).saturating_sub(1).min(self.move_s.len() - 1);
        Some(((k, t - self.start_s[k]), laps))
    }
}

/// One segment's speed profile from rest to rest: accelerate at `accel_mps2` to the peak,
/// cruise, brake at `accel_mps2`. The peak is the cruise speed, or √(a·L) on a segment shorter
/// than the two ramps' v²/a.
struct SpeedRamp {
    len_m: f64,
    accel_mps2: f64,
    peak_mps: f64,
}

impl SpeedRamp {
    fn new(len_m: f64, speed_mps: f64, accel_mps2: f64) -> Self {
        SpeedRamp { len_m, accel_mps2, peak_mps: speed_mps.min((accel_mps2 * len_m).sqrt()) }
    }

    /// Time of one ramp, s.
    fn ramp_s(&self) -> f64 {
        self.peak_mps / self.accel_mps2
    }

    /// Distance of one ramp, m: v²/(2a).
    fn ramp_m(&self) -> f64 {
        0.5 * self.peak_mps * self.ramp_s()
    }

    /// Time from one point to the next, s.
    fn duration_s(&self) -> f64 {
        2.0 * self.ramp_s() + (self.len_m - 2.0 * self.ramp_m()).max(0.0) / self.peak_mps
    }

    /// Distance from the segment's start `t_s` after leaving it, m, within [0, len].
    fn distance_m(&self, t_s: f64) -> f64 {
        let (ramp_s, total_s, a) = (self.ramp_s(), self.duration_s(), self.accel_mps2);
        let d = if t_s <= ramp_s {
            0.5 * a * t_s * t_s
        } else if t_s < total_s - ramp_s {
            self.ramp_m() + self.peak_mps * (t_s - ramp_s)
        } else {
            let left = (total_s - t_s).max(0.0);
            self.len_m - 0.5 * a * left * left
        };
        d.clamp(0.0, self.len_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at_s(s: f64) -> SimTime {
        SimTime::from_secs_f64(s).unwrap()
    }

    #[test]
    fn waypoints_move_at_speed_and_stop_or_loop() {
        let pts = vec![Vec3::new(0.0, 0.0, 0.0), Vec3::new(4.0, 0.0, 0.0), Vec3::new(4.0, 3.0, 0.0)];
        let once = Trajectory::waypoints(pts.clone(), WaypointOptions::constant_speed(2.0, false)).unwrap();
        assert!((once.position_in_world(at_s(1.0)) - Point::new(2.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((once.position_in_world(at_s(3.0)) - Point::new(4.0, 2.0, 0.0)).norm() < 1e-12);
        assert!((once.position_in_world(at_s(100.0)) - Point::new(4.0, 3.0, 0.0)).norm() < 1e-12);
        // Looped: perimeter 4 + 3 + 5 = 12 m, 6 s per lap; at 7 s we are 2 m into lap two.
        let looped = Trajectory::waypoints(pts, WaypointOptions::constant_speed(2.0, true)).unwrap();
        assert!((looped.position_in_world(at_s(7.0)) - Point::new(2.0, 0.0, 0.0)).norm() < 1e-9);
        // On the closing segment (4,3) -> (0,0) halfway: 9.5 s.
        assert!((looped.position_in_world(at_s(4.75)) - Point::new(2.0, 1.5, 0.0)).norm() < 1e-9);
    }

    fn stopping(speed_mps: f64, looped: bool, accel_mps2: f64) -> WaypointOptions {
        WaypointOptions { accel_mps2: Some(accel_mps2), ..WaypointOptions::constant_speed(speed_mps, looped) }
    }

    #[test]
    fn stopping_waypoints_follow_the_ramps_closed_form() {
        // (0,0) → (10,0): ramps of 2 s and 2 m at a = 1, v = 2, cruise 6 m in 3 s, 7 s in
        // all. (10,0) → (10,1): too short for the cruise speed, a peak of √(a·L) = 1 m/s
        // after 1 s, 2 s in all.
        let pts = vec![Vec3::new(0.0, 0.0, 0.0), Vec3::new(10.0, 0.0, 0.0), Vec3::new(10.0, 1.0, 0.0)];
        let traj = Trajectory::waypoints(pts, stopping(2.0, false, 1.0)).unwrap();
        for (t, x, y) in [(1.0, 0.5, 0.0), (2.0, 2.0, 0.0), (4.5, 7.0, 0.0), (6.0, 9.5, 0.0), (7.0, 10.0, 0.0)] {
            assert!((traj.position_in_world(at_s(t)) - Point::new(x, y, 0.0)).norm() < 1e-9, "{t}");
        }
        for (t, y) in [(7.5, 0.125), (8.0, 0.5), (8.5, 0.875), (20.0, 1.0)] {
            assert!((traj.position_in_world(at_s(t)) - Point::new(10.0, y, 0.0)).norm() < 1e-9, "{t}");
        }
        assert!((traj.distance_travelled_m(at_s(8.0)) - 10.5).abs() < 1e-9);
        assert!((traj.distance_travelled_m(at_s(100.0)) - 11.0).abs() < 1e-9);
        assert_eq!(
            Trajectory::waypoints(vec![Vec3::zeros(), Vec3::x()], stopping(1.0, true, 0.0)),
            Err(TrajectoryError::BadAcceleration(0.0))
        );
    }

    /// Over about three laps of a looped path with a reversal (the 180° turn constant speed cannot
    /// take): the speed never exceeds the cruise speed, the acceleration never exceeds its
    /// bound, the node is at rest at every point, and the distance travelled is the path's.
    #[test]
    fn stopping_waypoints_keep_speed_and_acceleration_bounded() {
        let pts = vec![
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(3.0, 0.0, 1.0),
            Vec3::new(3.0, 0.2, 1.0),
            Vec3::new(1.0, 0.0, 1.0),
        ];
        let (speed, accel) = (0.8, 0.5);
        let traj = Trajectory::waypoints(pts.clone(), stopping(speed, true, accel)).unwrap();
        let dt = 1e-3;
        let p = |k: usize| traj.position_in_world(at_s(k as f64 * dt)).coords;
        let mut path_m = 0.0;
        let steps = 40_000;
        for k in 1..steps {
            let (v0, v1) = ((p(k) - p(k - 1)) / dt, (p(k + 1) - p(k)) / dt);
            assert!(v1.norm() <= speed + 1e-6, "speed {} at {k}", v1.norm());
            // A turn at a point happens at rest, so the velocity's change is the ramp's alone.
            assert!((v1 - v0).norm() / dt <= accel * (1.0 + 1e-6) + 1e-6, "acceleration at {k}");
            path_m += (p(k) - p(k - 1)).norm();
        }
        assert!((path_m - traj.distance_travelled_m(at_s((steps - 1) as f64 * dt))).abs() < 1e-6, "{path_m}");
        // At each point, on the third lap: there, at rest (within 1 ms either side, a ramp
        // moves ½·a·t² = 0.25 µm).
        let Trajectory::Waypoints { stops: Some(stops), .. } = &traj else { unreachable!() };
        let cumulative_s = &stops.start_s;
        let lap_s = cumulative_s[4];
        assert!(3.0 * lap_s > steps as f64 * dt - lap_s, "fewer than three laps: {lap_s} s each");
        for (q, t) in pts.iter().zip(&cumulative_s[..4]) {
            let at = |dt_s: f64| traj.position_in_world(at_s(2.0 * lap_s + t + dt_s)).coords;
            assert!(
                (at(0.0) - q).norm() < 1e-9 && (at(1e-3) - q).norm() < 1e-6 && (at(-1e-3) - q).norm() < 1e-6,
                "{q:?}"
            );
        }
    }

    /// A turn in place at a stop: its time is |Δψ|·π/(2ω), its yaw halfway is halfway, its
    /// yaw rate never exceeds ω, and an antenna off the body's origin moves without a jump
    /// (at most ω times its lever arm), where without a turn rate it jumps.
    #[test]
    fn turns_in_place_take_their_closed_form_time_and_move_antennas_smoothly() {
        // A square, counter-clockwise: +90° at every corner, and back to +x after the lap.
        let pts = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(2.0, 2.0, 0.0),
            Vec3::new(0.0, 2.0, 0.0),
        ];
        let w = 1.0;
        let options = WaypointOptions { turn_rate_rad_s: Some(w), ..stopping(0.5, true, 0.5) };
        let traj = Trajectory::waypoints(pts.clone(), options).unwrap();
        let Trajectory::Waypoints { stops: Some(stops), .. } = &traj else { unreachable!() };
        let quarter = std::f64::consts::FRAC_PI_2;
        for k in 0..4 {
            assert!((stops.turn_rad[k] - quarter).abs() < 1e-12, "{k}");
            assert!((stops.turn_s[k] - quarter * std::f64::consts::FRAC_PI_2 / w).abs() < 1e-12);
        }
        // Segment 0: ramps of 1 s and 0.25 m, cruise 1.5 m in 3 s: 5 s on the move, then the
        // turn at (2, 0).
        assert!((stops.move_s[0] - 5.0).abs() < 1e-12);
        let mid = traj.world_from_body(at_s(5.0 + 0.5 * stops.turn_s[0]));
        assert!((mid.translation.vector - pts[1]).norm() < 1e-12);
        assert!((mid.rotation.angle() - 0.5 * quarter).abs() < 1e-9);
        // A quarter of the way in time, (1 − cos(π/4))/2 of the way in angle: the turn starts
        // from rest.
        let early = traj.world_from_body(at_s(5.0 + 0.25 * stops.turn_s[0]));
        let expect = 0.5 * quarter * (1.0 - std::f64::consts::FRAC_PI_4.cos());
        assert!((early.rotation.angle() - expect).abs() < 1e-9, "{}", early.rotation.angle());
        let antenna = Point::new(0.1, 0.1, 0.0);
        let dt = 1e-3;
        let lever = antenna.coords.norm();
        for with_turns in [true, false] {
            let options = if with_turns { options } else { stopping(0.5, true, 0.5) };
            let traj = Trajectory::waypoints(pts.clone(), options).unwrap();
            let at = |k: usize| traj.world_from_body(at_s(k as f64 * dt));
            let fastest = (1..30_000).map(|k| (at(k) * antenna - at(k - 1) * antenna).norm() / dt).fold(0.0, f64::max);
            let yaw_rate = (1..30_000).map(|k| at(k).rotation.angle_to(&at(k - 1).rotation) / dt).fold(0.0, f64::max);
            if with_turns {
                assert!(fastest <= 0.5 + w * lever + 1e-6, "antenna at {fastest} m/s");
                assert!(yaw_rate <= w * (1.0 + 1e-6), "yaw rate {yaw_rate}");
            } else {
                assert!(fastest * dt > 0.1, "no jump without a turn rate: {fastest}");
            }
        }
        assert_eq!(
            Trajectory::waypoints(
                pts.clone(),
                WaypointOptions { turn_rate_rad_s: Some(1.0), ..WaypointOptions::constant_speed(1.0, true) }
            ),
            Err(TrajectoryError::TurnWithoutStops)
        );
        assert_eq!(
            Trajectory::waypoints(pts, WaypointOptions { turn_rate_rad_s: Some(-1.0), ..options }),
            Err(TrajectoryError::BadTurnRate(-1.0))
        );
    }

    #[test]
    fn antenna_offsets_turn_with_the_body() {
        let traj = Trajectory::circle(Vec3::zeros(), 1.0, std::f64::consts::FRAC_PI_2, 0.0).unwrap();
        // After 1 s the body is at (0, 1) heading -x; an antenna 0.1 m ahead is at (-0.1, 1).
        let antenna_in_body = Point::new(0.1, 0.0, 0.0);
        let antenna_in_world = traj.world_from_body(at_s(1.0)) * antenna_in_body;
        assert!((antenna_in_world - Point::new(-0.1, 1.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn bad_trajectories_are_rejected() {
        assert_eq!(
            Trajectory::waypoints(vec![Vec3::zeros()], WaypointOptions::constant_speed(1.0, false)),
            Err(TrajectoryError::TooFewPoints)
        );
        assert_eq!(
            Trajectory::waypoints(vec![Vec3::zeros(); 2], WaypointOptions::constant_speed(1.0, false)),
            Err(TrajectoryError::RepeatedPoint(0, 1))
        );
        assert_eq!(Trajectory::circle(Vec3::zeros(), 1.0, -1.0, 0.0), Err(TrajectoryError::BadSpeed(-1.0)));
    }
}
