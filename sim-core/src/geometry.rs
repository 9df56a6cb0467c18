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
    /// Without `accel_mps2` the speed is constant and the velocity turns at a point in no
    /// time. With it the node stops at every point: it brakes at `accel_mps2` into the point,
    /// turns there and accelerates at `accel_mps2` out of it, as a ground robot following
    /// waypoints does (a segment too short to reach `speed_mps` peaks below it).
    Waypoints {
        /// The points, m.
        points_m: Vec<Vec3>,
        /// Speed along the path (the cruise speed with `accel_mps2`), m/s.
        speed_mps: f64,
        /// Start over after the last point.
        looped: bool,
        /// Acceleration and braking at every point, m/s²; `None`: constant speed throughout.
        accel_mps2: Option<f64>,
        /// Cumulative arc length at each point, metres (derived once in `waypoints`).
        cumulative_m: Vec<f64>,
        /// Time of arrival at each point from the first, s (derived once in `waypoints`).
        cumulative_s: Vec<f64>,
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
    #[error("consecutive waypoints {0} and {1} coincide")]
    /// Two consecutive waypoints coincide.
    RepeatedPoint(usize, usize),
}

impl Trajectory {
    /// Standing at `position_m`, heading 0.
    pub fn stationary(position_m: Vec3) -> Self {
        Trajectory::Static { position_m, yaw_rad: 0.0 }
    }

    /// Straight segments through `points_m`, at constant speed or, with `accel_mps2`, stopping
    /// at every point ([`Trajectory::Waypoints`]).
    ///
    /// Returns an error if there are fewer than two points, two consecutive points coincide, or
    /// the speed or the acceleration is not positive and finite.
    pub fn waypoints(
        points_m: Vec<Vec3>,
        speed_mps: f64,
        looped: bool,
        accel_mps2: Option<f64>,
    ) -> Result<Self, TrajectoryError> {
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
        let mut cumulative_s = vec![0.0];
        for w in cumulative_m.windows(2) {
            let len = w[1] - w[0];
            let duration = match accel_mps2 {
                None => len / speed_mps,
                Some(a) => SpeedRamp::new(len, speed_mps, a).duration_s(),
            };
            cumulative_s.push(cumulative_s.last().copied().unwrap_or(0.0) + duration);
        }
        Ok(Trajectory::Waypoints { points_m: path, speed_mps, looped, accel_mps2, cumulative_m, cumulative_s })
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
            Trajectory::Waypoints { points_m, speed_mps, looped, accel_mps2: Some(a), cumulative_m, cumulative_s } => {
                let n = points_m.len();
                let total_s = *cumulative_s.last().unwrap_or(&0.0);
                let mut t = secs.max(0.0);
                if *looped {
                    t %= total_s;
                } else if t >= total_s {
                    let dir = points_m[n - 1] - points_m[n - 2];
                    return pose(points_m[n - 1], dir.y.atan2(dir.x));
                }
                let k = cumulative_s.partition_point(|&c| c <= t).saturating_sub(1).min(n - 2);
                let len = cumulative_m[k + 1] - cumulative_m[k];
                let along = SpeedRamp::new(len, *speed_mps, *a).distance_m(t - cumulative_s[k]);
                let dir = points_m[k + 1] - points_m[k];
                pose(points_m[k] + dir * (along / len), dir.y.atan2(dir.x))
            }
            Trajectory::Waypoints { points_m, speed_mps, looped, accel_mps2: None, cumulative_m, .. } => {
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
            Trajectory::Waypoints { speed_mps, looped, accel_mps2: None, cumulative_m, .. } => {
                let s = speed_mps * secs;
                if *looped { s } else { s.min(*cumulative_m.last().unwrap_or(&0.0)) }
            }
            Trajectory::Waypoints { speed_mps, looped, accel_mps2: Some(a), cumulative_m, cumulative_s, .. } => {
                let (total_m, total_s) = (*cumulative_m.last().unwrap_or(&0.0), *cumulative_s.last().unwrap_or(&0.0));
                let (laps, t) = if *looped {
                    ((secs / total_s).floor(), secs.rem_euclid(total_s))
                } else if secs >= total_s {
                    return total_m;
                } else {
                    (0.0, secs)
                };
                let k = cumulative_s.partition_point(|&c| c <= t).saturating_sub(1).min(cumulative_s.len() - 2);
                let len = cumulative_m[k + 1] - cumulative_m[k];
                laps * total_m + cumulative_m[k] + SpeedRamp::new(len, *speed_mps, *a).distance_m(t - cumulative_s[k])
            }
        }
    }

    /// The body origin in the world at `t`.
    pub fn position_in_world(&self, t: SimTime) -> Point {
        self.world_from_body(t) * Point::origin()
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
        let once = Trajectory::waypoints(pts.clone(), 2.0, false, None).unwrap();
        assert!((once.position_in_world(at_s(1.0)) - Point::new(2.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((once.position_in_world(at_s(3.0)) - Point::new(4.0, 2.0, 0.0)).norm() < 1e-12);
        assert!((once.position_in_world(at_s(100.0)) - Point::new(4.0, 3.0, 0.0)).norm() < 1e-12);
        // Looped: perimeter 4 + 3 + 5 = 12 m, 6 s per lap; at 7 s we are 2 m into lap two.
        let looped = Trajectory::waypoints(pts, 2.0, true, None).unwrap();
        assert!((looped.position_in_world(at_s(7.0)) - Point::new(2.0, 0.0, 0.0)).norm() < 1e-9);
        // On the closing segment (4,3) -> (0,0) halfway: 9.5 s.
        assert!((looped.position_in_world(at_s(4.75)) - Point::new(2.0, 1.5, 0.0)).norm() < 1e-9);
    }

    #[test]
    fn stopping_waypoints_follow_the_ramps_closed_form() {
        // (0,0) → (10,0): ramps of 2 s and 2 m at a = 1, v = 2, cruise 6 m in 3 s, 7 s in
        // all. (10,0) → (10,1): too short for the cruise speed, a peak of √(a·L) = 1 m/s
        // after 1 s, 2 s in all.
        let pts = vec![Vec3::new(0.0, 0.0, 0.0), Vec3::new(10.0, 0.0, 0.0), Vec3::new(10.0, 1.0, 0.0)];
        let traj = Trajectory::waypoints(pts, 2.0, false, Some(1.0)).unwrap();
        for (t, x, y) in [(1.0, 0.5, 0.0), (2.0, 2.0, 0.0), (4.5, 7.0, 0.0), (6.0, 9.5, 0.0), (7.0, 10.0, 0.0)] {
            assert!((traj.position_in_world(at_s(t)) - Point::new(x, y, 0.0)).norm() < 1e-9, "{t}");
        }
        for (t, y) in [(7.5, 0.125), (8.0, 0.5), (8.5, 0.875), (20.0, 1.0)] {
            assert!((traj.position_in_world(at_s(t)) - Point::new(10.0, y, 0.0)).norm() < 1e-9, "{t}");
        }
        assert!((traj.distance_travelled_m(at_s(8.0)) - 10.5).abs() < 1e-9);
        assert!((traj.distance_travelled_m(at_s(100.0)) - 11.0).abs() < 1e-9);
        assert_eq!(
            Trajectory::waypoints(vec![Vec3::zeros(), Vec3::x()], 1.0, true, Some(0.0)),
            Err(TrajectoryError::BadAcceleration(0.0))
        );
    }

    /// Over about three laps of a looped path with a reversal (the 180° turn constant speed cannot
    /// take): the speed never exceeds the cruise speed, the acceleration never exceeds its
    /// bound, the node is at rest at every point, and the distance travelled is the path's.
    #[test]
    fn stopping_waypoints_keep_speed_and_acceleration_bounded() {
        let pts = vec![Vec3::new(0.0, 0.0, 1.0), Vec3::new(3.0, 0.0, 1.0), Vec3::new(3.0, 0.2, 1.0), Vec3::new(1.0, 0.0, 1.0)];
        let (speed, accel) = (0.8, 0.5);
        let traj = Trajectory::waypoints(pts.clone(), speed, true, Some(accel)).unwrap();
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
        let Trajectory::Waypoints { cumulative_s, .. } = &traj else { unreachable!() };
        let lap_s = cumulative_s[4];
        assert!(3.0 * lap_s > steps as f64 * dt - lap_s, "fewer than three laps: {lap_s} s each");
        for (q, t) in pts.iter().zip(&cumulative_s[..4]) {
            let at = |dt_s: f64| traj.position_in_world(at_s(2.0 * lap_s + t + dt_s)).coords;
            assert!((at(0.0) - q).norm() < 1e-9 && (at(1e-3) - q).norm() < 1e-6 && (at(-1e-3) - q).norm() < 1e-6, "{q:?}");
        }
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
        assert_eq!(Trajectory::waypoints(vec![Vec3::zeros()], 1.0, false, None), Err(TrajectoryError::TooFewPoints));
        assert_eq!(
            Trajectory::waypoints(vec![Vec3::zeros(); 2], 1.0, false, None),
            Err(TrajectoryError::RepeatedPoint(0, 1))
        );
        assert_eq!(Trajectory::circle(Vec3::zeros(), 1.0, -1.0, 0.0), Err(TrajectoryError::BadSpeed(-1.0)));
    }
}
