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
    /// Straight segments through `points_m` at constant `speed_mps`, yaw along the segment.
    /// After the last point the node stops there, or starts over from the first point
    /// (through the closing segment) when `looped`.
    Waypoints {
        /// The points, m.
        points_m: Vec<Vec3>,
        /// Speed along the path, m/s.
        speed_mps: f64,
        /// Start over after the last point.
        looped: bool,
        /// Cumulative arc length at each point, metres (derived once in `waypoints`).
        cumulative_m: Vec<f64>,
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
    #[error("consecutive waypoints {0} and {1} coincide")]
    /// Two consecutive waypoints coincide.
    RepeatedPoint(usize, usize),
}

impl Trajectory {
    /// Standing at `position_m`, heading 0.
    pub fn stationary(position_m: Vec3) -> Self {
        Trajectory::Static { position_m, yaw_rad: 0.0 }
    }

    /// Straight segments through `points_m`.
    ///
    /// Returns an error if there are fewer than two points, two consecutive points coincide, or
    /// the speed is not positive and finite.
    pub fn waypoints(points_m: Vec<Vec3>, speed_mps: f64, looped: bool) -> Result<Self, TrajectoryError> {
        if points_m.len() < 2 {
            return Err(TrajectoryError::TooFewPoints);
        }
        if !(speed_mps > 0.0 && speed_mps.is_finite()) {
            return Err(TrajectoryError::BadSpeed(speed_mps));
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
        Ok(Trajectory::Waypoints { points_m: path, speed_mps, looped, cumulative_m })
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
            Trajectory::Waypoints { points_m, speed_mps, looped, cumulative_m } => {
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
            Trajectory::Waypoints { speed_mps, looped, cumulative_m, .. } => {
                let s = speed_mps * secs;
                if *looped { s } else { s.min(*cumulative_m.last().unwrap_or(&0.0)) }
            }
        }
    }

    /// The body origin in the world at `t`.
    pub fn position_in_world(&self, t: SimTime) -> Point {
        self.world_from_body(t) * Point::origin()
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
        let once = Trajectory::waypoints(pts.clone(), 2.0, false).unwrap();
        assert!((once.position_in_world(at_s(1.0)) - Point::new(2.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((once.position_in_world(at_s(3.0)) - Point::new(4.0, 2.0, 0.0)).norm() < 1e-12);
        assert!((once.position_in_world(at_s(100.0)) - Point::new(4.0, 3.0, 0.0)).norm() < 1e-12);
        // Looped: perimeter 4 + 3 + 5 = 12 m, 6 s per lap; at 7 s we are 2 m into lap two.
        let looped = Trajectory::waypoints(pts, 2.0, true).unwrap();
        assert!((looped.position_in_world(at_s(7.0)) - Point::new(2.0, 0.0, 0.0)).norm() < 1e-9);
        // On the closing segment (4,3) -> (0,0) halfway: 9.5 s.
        assert!((looped.position_in_world(at_s(4.75)) - Point::new(2.0, 1.5, 0.0)).norm() < 1e-9);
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
        assert_eq!(Trajectory::waypoints(vec![Vec3::zeros()], 1.0, false), Err(TrajectoryError::TooFewPoints));
        assert_eq!(
            Trajectory::waypoints(vec![Vec3::zeros(); 2], 1.0, false),
            Err(TrajectoryError::RepeatedPoint(0, 1))
        );
        assert_eq!(Trajectory::circle(Vec3::zeros(), 1.0, -1.0, 0.0), Err(TrajectoryError::BadSpeed(-1.0)));
    }
}
