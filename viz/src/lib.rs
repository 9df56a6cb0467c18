#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

#[cfg(feature = "rerun")]
pub mod logger;
#[cfg(feature = "rerun")]
pub mod watch;

/// `world/nodes/<id>/truth`
pub fn node_truth(node: usize) -> String {
    format!("world/nodes/{node}/truth")
}

/// `world/nodes/<id>/estimate/<method>`
pub fn node_estimate(node: usize, method: &str) -> String {
    format!("world/nodes/{node}/estimate/{method}")
}

/// `world/nodes/<id>/track/<method>`: a tracking experiment's EKF estimate.
pub fn node_track(node: usize, method: &str) -> String {
    format!("world/nodes/{node}/track/{method}")
}

/// `world/nodes/<id>/trajectory`
pub fn node_trajectory(node: usize) -> String {
    format!("world/nodes/{node}/trajectory")
}

/// `metrics/range_sigma/<method>/<i>-<j>` with i < j: the method's predicted σ, m.
pub fn range_sigma(method: &str, a: usize, b: usize) -> String {
    format!("metrics/range_sigma/{method}/{}-{}", a.min(b), a.max(b))
}

/// `world/ranges/<i>-<j>` with i < j whatever the argument order.
pub fn range_edge(a: usize, b: usize) -> String {
    format!("world/ranges/{}-{}", a.min(b), a.max(b))
}

/// `metrics/range_error/<method>/<i>-<j>` with i < j.
pub fn range_error(method: &str, a: usize, b: usize) -> String {
    format!("metrics/range_error/{method}/{}-{}", a.min(b), a.max(b))
}

#[cfg(test)]
mod tests {
    #[test]
    fn pair_paths_do_not_depend_on_argument_order() {
        assert_eq!(super::range_edge(3, 1), "world/ranges/1-3");
        assert_eq!(super::range_error("raw", 5, 2), super::range_error("raw", 2, 5));
        assert_eq!(super::node_estimate(4, "catoa"), "world/nodes/4/estimate/catoa");
    }
}
