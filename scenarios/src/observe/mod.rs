//! Observers of a simulation run: ranging estimators fed by what the run reports, and the
//! trace writer.

pub mod central;
pub mod distributed;
pub mod trace_csv;

use sim_core::{SimTime, World};

/// What every radio model reports per reception in this crate: DW1000 diagnostics, or
/// nothing for the ideal radio.
pub type Diag = Option<radio_model::RxDiagnostics>;

/// One range estimate beside its truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeSample {
    pub period: u64,
    pub i: usize,
    pub j: usize,
    pub tof_s: f64,
    /// Distance between the two reference antennas at `truth_time`.
    pub true_range_m: f64,
    /// SM-NR: midpoint of the two nodes' emissions; DS-TWR: the response's emission.
    pub truth_time: SimTime,
}

impl RangeSample {
    pub fn range_m(&self) -> f64 {
        self.tof_s * radio_model::SPEED_OF_LIGHT_MPS
    }
    pub fn error_m(&self) -> f64 {
        self.range_m() - self.true_range_m
    }
}

/// True distance between two nodes' reference antennas at `t`.
pub fn true_range_m(world: &World, i: usize, j: usize, t: SimTime) -> f64 {
    (world.reference_in_world(i, t) - world.reference_in_world(j, t)).norm()
}

/// The midpoint of two times, to the picosecond (rounded down).
pub fn midpoint(a: SimTime, b: SimTime) -> SimTime {
    SimTime::from_ps(a.as_ps() + (b.as_ps() - a.as_ps()).div_euclid(2))
}
