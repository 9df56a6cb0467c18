//! Free-space propagation geometry: the light-time equation between moving antennas.

use crate::clock::FineTime;
use sim_core::{Emission, NodeId, SimTime, World};

/// Speed of light in vacuum, m/s (the radio travels in air; the 0.03 % difference is part of
/// what calibration absorbs, as in the paper).
pub const SPEED_OF_LIGHT_MPS: f64 = 299_792_458.0;
const C_M_PER_PS: f64 = SPEED_OF_LIGHT_MPS * 1e-12;

/// Arrival at antenna `antenna` of `receiver` of a wave emitted at `emission`: the time `t`
/// with `‖p_rx(t) − p_tx(t_e)‖ = c (t − t_e)`. Three fixed-point steps: each multiplies the
/// error by v/c ≈ 1e-8, so the result is exact to far below a picosecond.
pub fn arrival_time(world: &World, emission: &Emission, receiver: NodeId, antenna: usize) -> FineTime {
    let te = emission.tx.emission;
    let p_tx = emission.tx.antenna_in_world;
    let mut tau_ps = (world.antenna_in_world(receiver, antenna, te) - p_tx).norm() / C_M_PER_PS;
    if !world.nodes[receiver].trajectory.is_static() {
        for _ in 0..3 {
            // Position at the nearest whole ps: the sub-ps rest moves a robot by < 1e-11 m.
            let t = SimTime::from_ps(te.as_ps() + tau_ps.round() as i64);
            tau_ps = (world.antenna_in_world(receiver, antenna, t) - p_tx).norm() / C_M_PER_PS;
        }
    }
    let whole = tau_ps.floor();
    FineTime { t: SimTime::from_ps(te.as_ps() + whole as i64), sub_ps: tau_ps - whole }
}
