//! Simulation time: integer picoseconds.
//!
//! `i64` picoseconds span ±106 days, so a 24-hour run uses under 1 % of the range. All
//! arithmetic is checked: an overflow is a logic error and panics with a message instead of
//! wrapping silently. Use the `checked_*` methods where an overflow is a recoverable
//! condition (e.g. a user-supplied duration).

use std::fmt;
use std::ops::{Add, AddAssign, Sub};

/// A point in simulated time, picoseconds since the start of the run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SimTime(i64);

/// A signed span of simulated time, in picoseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SimDuration(i64);

/// Picoseconds per second.
pub const PS_PER_S: i64 = 1_000_000_000_000;

impl SimTime {
    /// The start of a run.
    pub const ZERO: SimTime = SimTime(0);
    /// The latest representable time.
    pub const MAX: SimTime = SimTime(i64::MAX);

    /// From picoseconds.
    pub const fn from_ps(ps: i64) -> Self {
        SimTime(ps)
    }
    /// In picoseconds.
    pub const fn as_ps(self) -> i64 {
        self.0
    }
    /// Seconds as `f64`; exact to 1 ps only below ~2.5 hours (f64 has 53 bits), so use
    /// `as_ps` for arithmetic and this for reporting.
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 / PS_PER_S as f64
    }
    /// Nearest picosecond to `s` seconds; `None` when out of range or not finite.
    pub fn from_secs_f64(s: f64) -> Option<Self> {
        let ps = (s * PS_PER_S as f64).round();
        (ps.is_finite() && ps.abs() < i64::MAX as f64).then_some(SimTime(ps as i64))
    }
    /// `self + d`, `None` on overflow.
    pub fn checked_add(self, d: SimDuration) -> Option<Self> {
        self.0.checked_add(d.0).map(SimTime)
    }
    /// `self − d`, `None` on overflow.
    pub fn checked_sub(self, d: SimDuration) -> Option<Self> {
        self.0.checked_sub(d.0).map(SimTime)
    }
    /// `self − earlier`, `None` on overflow.
    pub fn checked_since(self, earlier: SimTime) -> Option<SimDuration> {
        self.0.checked_sub(earlier.0).map(SimDuration)
    }
}

impl SimDuration {
    /// No time.
    pub const ZERO: SimDuration = SimDuration(0);

    /// From picoseconds.
    pub const fn from_ps(ps: i64) -> Self {
        SimDuration(ps)
    }
    /// In picoseconds.
    pub const fn as_ps(self) -> i64 {
        self.0
    }
    /// In seconds.
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 / PS_PER_S as f64
    }
    /// Nearest picosecond to `s` seconds; `None` when out of range or not finite.
    pub fn from_secs_f64(s: f64) -> Option<Self> {
        SimTime::from_secs_f64(s).map(|t| SimDuration(t.0))
    }
    /// `k × self`, `None` on overflow.
    pub fn checked_mul(self, k: i64) -> Option<Self> {
        self.0.checked_mul(k).map(SimDuration)
    }
    /// `self + other`, `None` on overflow.
    pub fn checked_add(self, other: SimDuration) -> Option<Self> {
        self.0.checked_add(other.0).map(SimDuration)
    }
}

impl Add<SimDuration> for SimTime {
    type Output = SimTime;
    fn add(self, d: SimDuration) -> SimTime {
        self.checked_add(d).expect("SimTime overflow (beyond ±106 days)")
    }
}

impl AddAssign<SimDuration> for SimTime {
    fn add_assign(&mut self, d: SimDuration) {
        *self = *self + d;
    }
}

impl Sub<SimDuration> for SimTime {
    type Output = SimTime;
    fn sub(self, d: SimDuration) -> SimTime {
        self.checked_sub(d).expect("SimTime underflow (beyond ±106 days)")
    }
}

impl Sub for SimTime {
    type Output = SimDuration;
    fn sub(self, earlier: SimTime) -> SimDuration {
        self.checked_since(earlier).expect("SimTime difference overflow")
    }
}

impl Add for SimDuration {
    type Output = SimDuration;
    fn add(self, other: SimDuration) -> SimDuration {
        self.checked_add(other).expect("SimDuration overflow")
    }
}

impl fmt::Display for SimTime {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} ps", self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_day_fits_with_room() {
        let day = SimDuration::from_ps(86_400 * PS_PER_S);
        let t = SimTime::ZERO + day + day;
        assert_eq!(t.as_ps(), 2 * 86_400 * PS_PER_S);
    }

    #[test]
    fn overflow_is_reported_not_wrapped() {
        assert_eq!(SimTime::MAX.checked_add(SimDuration::from_ps(1)), None);
        let r = std::panic::catch_unwind(|| SimTime::MAX + SimDuration::from_ps(1));
        assert!(r.is_err());
    }

    #[test]
    fn seconds_round_to_nearest_picosecond() {
        assert_eq!(SimTime::from_secs_f64(1e-3).map(SimTime::as_ps), Some(1_000_000_000));
        assert_eq!(SimTime::from_secs_f64(1.4e-12).map(SimTime::as_ps), Some(1));
        assert_eq!(SimTime::from_secs_f64(f64::NAN), None);
        assert_eq!(SimTime::from_secs_f64(1e10), None);
    }
}
