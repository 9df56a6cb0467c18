//! Nodes (bodies carrying antennas) and the world they move in.

use crate::geometry::{Point, Trajectory};
use crate::time::SimTime;

/// Node index, 0-based. Node 0 is the paper's "node 1": it opens and closes each SM-NR period.
pub type NodeId = usize;

#[derive(Clone, Debug, PartialEq)]
/// One robot: antennas on a body that moves.
pub struct Node {
    /// Antenna positions in the body frame, metres.
    pub antennas_in_body: Vec<Point>,
    /// The antenna whose timestamps the node's protocol uses (and transmits from).
    pub reference_antenna: usize,
    /// How the body moves.
    pub trajectory: Trajectory,
}

impl Node {
    /// A node with one antenna at the body origin.
    pub fn single_antenna(trajectory: Trajectory) -> Self {
        Node { antennas_in_body: vec![Point::origin()], reference_antenna: 0, trajectory }
    }

    /// Antenna `antenna` in the world at `t`.
    pub fn antenna_in_world(&self, antenna: usize, t: SimTime) -> Point {
        self.trajectory.world_from_body(t) * self.antennas_in_body[antenna]
    }
}

/// All nodes of a run, indexed by `NodeId`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct World {
    /// The nodes, by id.
    pub nodes: Vec<Node>,
}

impl World {
    /// A world of these nodes.
    pub fn new(nodes: Vec<Node>) -> Self {
        World { nodes }
    }
    /// Nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }
    /// No nodes.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
    /// Antenna `antenna` of `node` in the world at `t`.
    pub fn antenna_in_world(&self, node: NodeId, antenna: usize, t: SimTime) -> Point {
        self.nodes[node].antenna_in_world(antenna, t)
    }
    /// Position of a node's reference antenna.
    pub fn reference_in_world(&self, node: NodeId, t: SimTime) -> Point {
        let n = &self.nodes[node];
        n.antenna_in_world(n.reference_antenna, t)
    }
}
