//! Distributed mode: each node, from what it heard, computes the same ranges as the central
//! estimator on the trace.

use crate::common::load;
use scenarios::run_scenario;
use std::collections::HashMap;

#[test]
fn per_node_estimates_equal_central_ones_bit_for_bit() {
    let s = load("scenarios/ideal-smnr.toml", &["output.trace=false", "periods=60"]);
    let out = run_scenario(&s, scenarios::RunOptions { distributed: true, ..Default::default() }).unwrap();
    let central: HashMap<(u64, usize, usize), f64> =
        out.samples.iter().map(|s| ((s.period, s.i, s.j), s.tof_s)).collect();
    let per_node = out.distributed.unwrap();
    // Period p closes when period p + 1's frames have arrived: 59 periods × 28 pairs × 2 ends.
    assert_eq!(per_node.len(), 59 * 28 * 2);
    for e in &per_node {
        let c = central[&(e.period, e.i, e.j)];
        assert_eq!(e.tof_s.to_bits(), c.to_bits(), "node {} period {} pair ({}, {})", e.node, e.period, e.i, e.j);
        assert!(e.node == e.i || e.node == e.j, "a node only computes its own pairs");
    }
}
