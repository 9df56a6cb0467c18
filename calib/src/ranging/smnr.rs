//! SM-NR: signal-multiplexing network ranging (docs/physics.md §2).
//!
//! In one period node n transmits in slot n (n = 0..N−1) and node 0 again in slot N. Every
//! node timestamps every frame it hears, its own transmissions included (their TX
//! timestamps). With `t̂_s^(m)` node m's timestamp of the frame in slot s:
//!
//! - skew of node m relative to node 0 from node 0's two frames:
//!   `α_m = (t̂_N^(m) − t̂_0^(m)) / (t̂_N^(0) − t̂_0^(0))`, `α_0 = 1`;
//! - for i < j: `T̂_ij = ½ [ (t̂_j^(i) − t̂_i^(i)) / α_i − (t̂_j^(j) − t̂_i^(j)) / α_j ]` (eq. 1–2).
//!
//! The result is in node 0's time units (its skew scales every range by 1 + s_0, at most
//! 20 ppm, i.e. 0.2 mm at 10 m).

use crate::dw1000::{TICK_S, wrapping_delta};

/// The timestamps of one SM-NR period: `slots = N + 1` frames × `N` nodes, of type `T`.
/// A node's view (distributed mode) is the same table with only what it knows filled in.
#[derive(Clone, Debug, PartialEq)]
pub struct StampGrid<T> {
    nodes: usize,
    stamps: Vec<Option<T>>,
}

/// The 40-bit integer timestamps of one period, as frames carry them.
pub type SmnrPeriod = StampGrid<u64>;
/// Fractional ticks (modulo 2^40): calibrated RX stamps beside raw TX stamps, as nodes share
/// them after on-node calibration.
pub type SmnrPeriodF64 = StampGrid<f64>;

impl<T: Copy> StampGrid<T> {
    /// An empty table for `nodes` nodes (N + 1 slots).
    pub fn new(nodes: usize) -> Self {
        StampGrid { nodes, stamps: vec![None; nodes * (nodes + 1)] }
    }
    /// Nodes.
    pub fn nodes(&self) -> usize {
        self.nodes
    }
    /// The node that transmits in `slot`.
    pub fn sender(&self, slot: usize) -> usize {
        if slot == self.nodes { 0 } else { slot }
    }
    /// Record node `node`'s timestamp of the frame in `slot` (its TX timestamp if it sent it).
    /// Out-of-range indices are ignored and reported as false.
    pub fn set(&mut self, slot: usize, node: usize, timestamp: T) -> bool {
        if slot > self.nodes || node >= self.nodes {
            return false;
        }
        self.stamps[slot * self.nodes + node] = Some(timestamp);
        true
    }
    /// Node `node`'s stamp of the frame in `slot`, if recorded.
    pub fn get(&self, slot: usize, node: usize) -> Option<T> {
        if slot > self.nodes || node >= self.nodes {
            return None;
        }
        self.stamps[slot * self.nodes + node]
    }
    /// Forget every stamp.
    pub fn clear(&mut self) {
        self.stamps.fill(None);
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
/// How SM-NR estimates.
#[non_exhaustive]
pub struct SmnrOptions {
    /// Estimate each node's skew from node 0's two frames (true) or take α = 1 (false).
    pub skew_compensation: bool,
}

impl Default for SmnrOptions {
    fn default() -> Self {
        SmnrOptions { skew_compensation: true }
    }
}

/// One pair's ToF estimate, i < j.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairTof {
    /// The lower node.
    pub i: usize,
    /// The higher node.
    pub j: usize,
    /// The ToF estimate, s.
    pub tof_s: f64,
}

/// What the estimator needs of a timestamp table: the node count and the unwrapped
/// difference, in ticks, of two stamps (slot, node).
pub trait StampTable {
    /// Nodes.
    fn nodes(&self) -> usize;
    /// Stamp `later` − stamp `earlier` in ticks, unwrapped; `None` if either is missing.
    fn delta(&self, later: (usize, usize), earlier: (usize, usize)) -> Option<f64>;
}

impl StampTable for SmnrPeriod {
    fn nodes(&self) -> usize {
        self.nodes
    }
    fn delta(&self, later: (usize, usize), earlier: (usize, usize)) -> Option<f64> {
        Some(wrapping_delta(self.get(later.0, later.1)?, self.get(earlier.0, earlier.1)?) as f64)
    }
}

impl StampTable for SmnrPeriodF64 {
    fn nodes(&self) -> usize {
        self.nodes
    }
    fn delta(&self, later: (usize, usize), earlier: (usize, usize)) -> Option<f64> {
        let m = crate::dw1000::COUNTER_MODULUS as f64;
        let d = (self.get(later.0, later.1)? - self.get(earlier.0, earlier.1)?).rem_euclid(m);
        Some(if d > m / 2.0 { d - m } else { d })
    }
}

/// α_m, or `None` when a frame it needs is missing.
fn skew_ratio<T: StampTable + ?Sized>(p: &T, m: usize, opts: SmnrOptions) -> Option<f64> {
    if !opts.skew_compensation || m == 0 {
        return Some(1.0);
    }
    let n = p.nodes();
    let own = p.delta((n, m), (0, m))?;
    let reference = p.delta((n, 0), (0, 0))?;
    (reference != 0.0).then(|| own / reference)
}

/// T̂_ij in seconds for one pair (any order of i, j), or `None` if a timestamp is missing.
pub fn smnr_pair_tof_s<T: StampTable + ?Sized>(p: &T, i: usize, j: usize, opts: SmnrOptions) -> Option<f64> {
    let n = p.nodes();
    if i == j || i >= n || j >= n {
        return None;
    }
    let (i, j) = (i.min(j), i.max(j));
    let alpha_i = skew_ratio(p, i, opts)?;
    let alpha_j = skew_ratio(p, j, opts)?;
    // Slot of node m's frame is m.
    let round_i = p.delta((j, i), (i, i))?;
    let reply_j = p.delta((j, j), (i, j))?;
    Some(0.5 * (round_i / alpha_i - reply_j / alpha_j) * TICK_S)
}

/// Every pair i < j with an estimate, in (i, j) order.
pub fn smnr_tofs<T: StampTable + ?Sized>(p: &T, opts: SmnrOptions) -> Vec<PairTof> {
    let n = p.nodes();
    let mut out = Vec::with_capacity(n * n.saturating_sub(1) / 2);
    for i in 0..n {
        for j in i + 1..n {
            if let Some(tof_s) = smnr_pair_tof_s(p, i, j, opts) {
                out.push(PairTof { i, j, tof_s });
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dw1000::COUNTER_MODULUS;

    /// Hand-built timestamps. Node m's counter reads `θ_m + k_m·t` (t in ticks) with skews
    /// that are powers of two so every stamp is an exact integer: k = 1, 1 + 2^-16 (+15.3
    /// ppm), 1 − 2^-15 (−30.5 ppm). Emission of slot s at t = s·2^26 ticks (≈ 1.05 ms apart),
    /// static flight times τ_01 = 2^16, τ_02 = 2·2^16, τ_12 = 3·2^16 ticks. Node 1's offset
    /// sits just below the 40-bit wrap, so its stamps wrap inside the period.
    fn three_nodes() -> SmnrPeriod {
        let unit = 1u64 << 16;
        let tau = [[0, unit, 2 * unit], [unit, 0, 3 * unit], [2 * unit, 3 * unit, 0]];
        let theta = [1_000u64, COUNTER_MODULUS - (3 << 26), 77];
        // k_m · t = t + t·num/den with exact integer division (t is a multiple of 2^16).
        let skewed = |m: usize, t: u64| -> u64 {
            match m {
                0 => t,
                1 => t + (t >> 16),
                _ => t - (t >> 15),
            }
        };
        let mut p = SmnrPeriod::new(3);
        for slot in 0..=3usize {
            let sender = if slot == 3 { 0 } else { slot };
            let emit = (slot as u64) << 26;
            for m in 0..3 {
                let t = emit + tau[sender][m];
                p.set(slot, m, (theta[m] + skewed(m, t)) % COUNTER_MODULUS);
            }
        }
        p
    }

    #[test]
    fn recovers_flight_times_with_skew_and_wrap() {
        let p = three_nodes();
        let tofs = smnr_tofs(&p, SmnrOptions::default());
        let expect = [(0, 1, 1.0), (0, 2, 2.0), (1, 2, 3.0)];
        assert_eq!(tofs.len(), 3);
        for (est, (i, j, units)) in tofs.iter().zip(expect) {
            assert_eq!((est.i, est.j), (i, j));
            let truth = units * 65536.0 * TICK_S;
            assert!((est.tof_s - truth).abs() < 1e-6 * truth, "pair {i},{j}: {} vs {truth}", est.tof_s);
        }
    }

    #[test]
    fn without_skew_compensation_the_error_is_half_delta_times_skew_difference() {
        let p = three_nodes();
        let opts = SmnrOptions { skew_compensation: false };
        // Pair (1, 2): Δ = 2^26 ticks between slots 1 and 2. Node 1 measures its round trip
        // with k_1 and node 2 its reply with k_2, so T̂ − τ ≈ ½ Δ (k_1 − k_2) plus ½ τ (k_1 + k_2 − 2).
        let est = smnr_pair_tof_s(&p, 1, 2, opts).unwrap();
        let delta = (1u64 << 26) as f64;
        let k1 = 1.0 + 2f64.powi(-16);
        let k2 = 1.0 - 2f64.powi(-15);
        let tau = 3.0 * 65536.0;
        let expect = 0.5 * (k1 * (delta + tau) - k2 * (delta - tau)) * TICK_S;
        assert!((est - expect).abs() < 1e-18, "{est} vs {expect}");
    }

    #[test]
    fn a_missing_frame_removes_exactly_the_pairs_it_affects() {
        // Node 2 missed node 0's closing frame: α_2 is unknown, so (0,2) and (1,2) go; (0,1) stays.
        let mut p = three_nodes();
        let mut holes = SmnrPeriod::new(3);
        for slot in 0..=3 {
            for m in 0..3 {
                if (slot, m) != (3, 2) {
                    holes.set(slot, m, p.get(slot, m).unwrap());
                }
            }
        }
        let got: Vec<_> = smnr_tofs(&holes, SmnrOptions::default()).iter().map(|t| (t.i, t.j)).collect();
        assert_eq!(got, [(0, 1)]);
        // Node 1 missed node 2's frame: only (1, 2) goes.
        p.stamps[2 * 3 + 1] = None;
        let got: Vec<_> = smnr_tofs(&p, SmnrOptions::default()).iter().map(|t| (t.i, t.j)).collect();
        assert_eq!(got, [(0, 1), (0, 2)]);
        // Without node 0's own TX stamp of slot 0 no skew can be estimated: no pair survives.
        let mut q = three_nodes();
        q.stamps[0] = None; // node 0's own TX stamp of slot 0
        assert!(smnr_tofs(&q, SmnrOptions::default()).is_empty());
    }

    #[test]
    fn fractional_table_gives_the_integer_tables_ranges_and_unwraps() {
        let p = three_nodes();
        let mut f = SmnrPeriodF64::new(3);
        for slot in 0..=3 {
            for m in 0..3 {
                f.set(slot, m, p.get(slot, m).unwrap() as f64);
            }
        }
        for (a, b) in smnr_tofs(&p, SmnrOptions::default()).iter().zip(smnr_tofs(&f, SmnrOptions::default())) {
            assert_eq!(a.tof_s.to_bits(), b.tof_s.to_bits());
        }
        // Shifting one RX stamp by a quarter tick moves that pair's range by an eighth tick.
        let before = smnr_pair_tof_s(&f, 1, 2, SmnrOptions::default()).unwrap();
        f.set(2, 1, (p.get(2, 1).unwrap() as f64 + 0.25).rem_euclid(COUNTER_MODULUS as f64));
        let after = smnr_pair_tof_s(&f, 1, 2, SmnrOptions::default()).unwrap();
        let k1 = 1.0 + 2f64.powi(-16);
        assert!(((after - before) / TICK_S - 0.125 / k1).abs() < 1e-9, "{}", (after - before) / TICK_S);
    }

    #[test]
    fn out_of_range_indices_give_nothing() {
        let p = three_nodes();
        assert_eq!(smnr_pair_tof_s(&p, 1, 1, SmnrOptions::default()), None);
        assert_eq!(smnr_pair_tof_s(&p, 0, 5, SmnrOptions::default()), None);
        let mut q = SmnrPeriod::new(2);
        assert!(!q.set(3, 0, 1));
        assert!(!q.set(0, 2, 1));
    }
}
