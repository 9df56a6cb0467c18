//! The swarm's extended Kalman filter: every non-anchor node's 2-D position and velocity in
//! one state (ranges between two moving nodes couple them), a constant-velocity motion model
//! driven by white acceleration, and one scalar update per range.

use crate::localization::RangeObservation;

/// The tracker's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub struct TrackerConfig {
    /// Standard deviation of the white acceleration that drives the constant-velocity model
    /// (piecewise constant over a step: Bar-Shalom, Li and Kirubarajan 2001, §6.3.3), m/s².
    pub accel_std_mps2: f64,
    /// Initial position standard deviation per axis about the initial positions given, m.
    pub initial_position_std_m: f64,
    /// Initial velocity standard deviation per axis (the velocity starts at 0), m/s.
    pub initial_velocity_std_mps: f64,
    /// The standard deviation assumed for a range that comes without a variance (raw ranges:
    /// the DW1000 data sheet's ±10 cm), m.
    pub range_std_without_variance_m: f64,
    /// White error added to every range's variance, m; 0 adds nothing (the default). A term
    /// for links whose own bias ζ's variance does not hold: ζ's variance was fitted on the
    /// residuals of many links, and a moving end re-draws its link's channel every coherence
    /// distance, so a moving link's bias is already in it; a static link's is not (the robust
    /// cold start's link term, docs/cold-start.md).
    pub link_std_m: f64,
    /// Huber threshold on the normalised innovation r = ν/√S: a range with |r| > k is taken
    /// with its variance inflated by |r|/k, so that no range moves the state by more than a
    /// k-σ innovation would (Huber's M-estimator as an EKF update; Karlgaard and Schaub 2007).
    /// A gross detection error (a late first path, metres off) is kept from dragging the
    /// track, while a filter whose σ is too small still learns from every range instead of
    /// rejecting them all, as a hard gate would. `f64::INFINITY`: the plain EKF.
    pub huber_k: f64,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        TrackerConfig {
            accel_std_mps2: 0.5,
            initial_position_std_m: 0.5,
            initial_velocity_std_mps: 1.0,
            range_std_without_variance_m: 0.1,
            link_std_m: 0.0,
            huber_k: 3.0,
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
/// Why the tracker cannot start or take a range.
pub enum TrackError {
    #[error("tracker setting {0} must be positive and finite")]
    /// A setting that is not positive and finite.
    Setting(&'static str),
    #[error("anchor {0} names a node out of range, or twice")]
    /// An anchor out of range or repeated.
    BadAnchor(usize),
    #[error("{got} initial positions for {nodes} nodes")]
    /// Initial positions missing.
    Initial {
        /// Nodes tracked.
        nodes: usize,
        /// Positions given.
        got: usize,
    },
    #[error(
        "range between nodes {0} and {1}: a node out of range, a node with itself, a non-finite range or a non-positive variance"
    )]
    /// A range the filter cannot take.
    BadRange(usize, usize),
    #[error("the position covariance is not positive definite")]
    /// The covariance lost definiteness (NEES undefined).
    NotPositiveDefinite,
}

/// One scalar update's innovation ν, its variance S and NIS = ν²/S (χ²(1) when consistent).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Innovation {
    /// Range − predicted range, m.
    pub innovation_m: f64,
    /// Its predicted variance, m².
    pub variance_m2: f64,
    /// ν²/S.
    pub nis: f64,
    /// Whether the range was taken at its own variance (|ν|/√S within the Huber threshold);
    /// `false`: taken with its variance inflated.
    pub accepted: bool,
}

/// The swarm's EKF (2-D). Anchors have known, fixed positions and no state.
#[derive(Clone, Debug)]
pub struct SwarmEkf {
    cfg: TrackerConfig,
    /// Per node: its index among the tracked nodes, or its anchor position.
    role: Vec<Role>,
    /// Tracked nodes.
    tracked: usize,
    /// Whether the state ends with one range bias per node.
    biases: bool,
    /// [x, y, vx, vy] per tracked node, then (with biases) β per node: a range between i
    /// and j reads β_i + β_j too much (β = c·δo/2 for an error δo of the node's o).
    x: Vec<f64>,
    /// Covariance, row-major n × n.
    p: Vec<f64>,
}

#[derive(Clone, Copy, Debug)]
enum Role {
    Tracked(usize),
    Anchor([f64; 2]),
}

impl SwarmEkf {
    /// A filter over `nodes` nodes, the `anchors` fixed at their positions and every other
    /// node started at its `initial_m` position (indexed by node; anchors' entries ignored)
    /// at rest, with the configured initial uncertainty. With `bias_std_m` (one per node, m:
    /// c/2 × the standard error of the node's o, anchors included) the state also holds each
    /// node's range bias β, which the ranges then estimate jointly with the positions: an o
    /// error is constant for the run, not white.
    ///
    /// Returns an error if a setting is not positive, an anchor is out of range or repeated, an
    /// initial position is missing or not finite, or the bias standard deviations are not one
    /// non-negative finite value per node.
    pub fn new(
        nodes: usize,
        anchors: &[(usize, [f64; 2])],
        initial_m: &[[f64; 2]],
        bias_std_m: Option<&[f64]>,
        cfg: TrackerConfig,
    ) -> Result<Self, TrackError> {
        let settings = [
            ("accel_std_mps2", cfg.accel_std_mps2),
            ("initial_position_std_m", cfg.initial_position_std_m),
            ("initial_velocity_std_mps", cfg.initial_velocity_std_mps),
            ("range_std_without_variance_m", cfg.range_std_without_variance_m),
        ];
        if let Some((name, _)) = settings.iter().find(|(_, v)| !(*v > 0.0 && v.is_finite())) {
            return Err(TrackError::Setting(name));
        }
        if !(cfg.link_std_m >= 0.0 && cfg.link_std_m.is_finite()) {
            return Err(TrackError::Setting("link_std_m"));
        }
        if cfg.huber_k.is_nan() || cfg.huber_k <= 0.0 {
            return Err(TrackError::Setting("huber_k"));
        }
        if let Some(b) = bias_std_m
            && (b.len() != nodes || b.iter().any(|v| !(*v >= 0.0 && v.is_finite())))
        {
            return Err(TrackError::Setting("bias_std_m"));
        }
        if initial_m.len() != nodes || initial_m.iter().flatten().any(|v| !v.is_finite()) {
            return Err(TrackError::Initial { nodes, got: initial_m.len() });
        }
        let mut anchor_at = vec![None; nodes];
        for &(a, pos) in anchors {
            if a >= nodes || anchor_at[a].is_some() || pos.iter().any(|v| !v.is_finite()) {
                return Err(TrackError::BadAnchor(a));
            }
            anchor_at[a] = Some(pos);
        }
        let mut role = Vec::with_capacity(nodes);
        let mut x = Vec::new();
        for (node, anchor) in anchor_at.into_iter().enumerate() {
            match anchor {
                Some(pos) => role.push(Role::Anchor(pos)),
                None => {
                    role.push(Role::Tracked(x.len() / 4));
                    x.extend([initial_m[node][0], initial_m[node][1], 0.0, 0.0]);
                }
            }
        }
        let tracked = x.len() / 4;
        if let Some(b) = bias_std_m {
            x.extend(std::iter::repeat_n(0.0, b.len()));
        }
        let n = x.len();
        let mut p = vec![0.0; n * n];
        for k in 0..n {
            let std = match (k < 4 * tracked, k % 4 < 2) {
                (true, true) => cfg.initial_position_std_m,
                (true, false) => cfg.initial_velocity_std_mps,
                (false, _) => bias_std_m.map_or(0.0, |b| b[k - 4 * tracked]),
            };
            p[k * n + k] = std * std;
        }
        Ok(SwarmEkf { cfg, tracked, biases: bias_std_m.is_some(), role, x, p })
    }

    fn dim(&self) -> usize {
        self.x.len()
    }

    /// Every node's range bias estimate β (0 without bias states), m.
    pub fn biases_m(&self) -> Vec<f64> {
        let start = 4 * self.tracked;
        (0..self.role.len()).map(|k| if self.biases { self.x[start + k] } else { 0.0 }).collect()
    }

    /// Advance the state by `dt_s` (constant velocity; process noise
    /// σ_a²·[[dt⁴/4, dt³/2], [dt³/2, dt²]] per axis).
    pub fn predict(&mut self, dt_s: f64) {
        let (n, tracked) = (self.dim(), self.tracked);
        let (p, x) = (&mut self.p, &mut self.x);
        // F = I + dt·(position ← velocity): x ← F x, P ← F P Fᵀ + Q, by rows then columns.
        for t in 0..tracked {
            for axis in 0..2 {
                x[4 * t + axis] += dt_s * x[4 * t + 2 + axis];
            }
        }
        for t in 0..tracked {
            for axis in 0..2 {
                let (r, v) = (4 * t + axis, 4 * t + 2 + axis);
                for c in 0..n {
                    p[r * n + c] += dt_s * p[v * n + c];
                }
            }
        }
        for t in 0..tracked {
            for axis in 0..2 {
                let (r, v) = (4 * t + axis, 4 * t + 2 + axis);
                for row in 0..n {
                    p[row * n + r] += dt_s * p[row * n + v];
                }
            }
        }
        let q = self.cfg.accel_std_mps2.powi(2);
        for t in 0..tracked {
            for axis in 0..2 {
                let (r, v) = (4 * t + axis, 4 * t + 2 + axis);
                p[r * n + r] += q * dt_s.powi(4) / 4.0;
                p[r * n + v] += q * dt_s.powi(3) / 2.0;
                p[v * n + r] += q * dt_s.powi(3) / 2.0;
                p[v * n + v] += q * dt_s * dt_s;
            }
        }
    }

    fn position(&self, node: usize) -> [f64; 2] {
        match self.role[node] {
            Role::Anchor(p) => p,
            Role::Tracked(t) => [self.x[4 * t], self.x[4 * t + 1]],
        }
    }

    /// Take one range (its variance, or the configured σ if it has none, plus the link term)
    /// by a scalar EKF update, Huber-weighted beyond `huber_k`; returns its innovation and
    /// NIS (against the variance before any inflation). A range between two anchors changes
    /// nothing without bias states.
    ///
    /// Returns an error if the range names a node out of range or itself, is not finite, or
    /// has a non-positive variance.
    pub fn update(&mut self, obs: &RangeObservation) -> Result<Innovation, TrackError> {
        let (i, j) = (obs.i, obs.j);
        let bad = TrackError::BadRange(i, j);
        let nodes = self.role.len();
        let variance =
            obs.variance_m2.unwrap_or(self.cfg.range_std_without_variance_m.powi(2)) + self.cfg.link_std_m.powi(2);
        if i >= nodes || j >= nodes || i == j || !obs.range_m.is_finite() || !(variance > 0.0 && variance.is_finite()) {
            return Err(bad);
        }
        let (pi, pj) = (self.position(i), self.position(j));
        let (dx, dy) = (pi[0] - pj[0], pi[1] - pj[1]);
        let predicted = dx.hypot(dy).max(1e-9);
        let u = [dx / predicted, dy / predicted];
        // H has ±u at the tracked ends' position entries.
        let mut h: Vec<(usize, f64)> = Vec::with_capacity(4);
        if let Role::Tracked(t) = self.role[i] {
            h.extend([(4 * t, u[0]), (4 * t + 1, u[1])]);
        }
        if let Role::Tracked(t) = self.role[j] {
            h.extend([(4 * t, -u[0]), (4 * t + 1, -u[1])]);
        }
        let bias = |k: usize| 4 * self.tracked + k;
        let predicted = match self.biases {
            true => {
                h.extend([(bias(i), 1.0), (bias(j), 1.0)]);
                predicted + self.x[bias(i)] + self.x[bias(j)]
            }
            false => predicted,
        };
        let n = self.dim();
        let innovation_m = obs.range_m - predicted;
        if h.is_empty() {
            let nis = innovation_m.powi(2) / variance;
            return Ok(Innovation {
                innovation_m,
                variance_m2: variance,
                nis,
                accepted: nis.sqrt() <= self.cfg.huber_k,
            });
        }
        // P Hᵀ and S = H P Hᵀ + R.
        let pht: Vec<f64> = (0..n).map(|r| h.iter().map(|&(c, w)| self.p[r * n + c] * w).sum()).collect();
        let hph = h.iter().map(|&(r, w)| w * pht[r]).sum::<f64>();
        let s = hph + variance;
        let nis = innovation_m.powi(2) / s;
        let normalised = nis.sqrt();
        let accepted = normalised <= self.cfg.huber_k;
        // Huber: R ← R·|r|/k beyond the threshold.
        let s_used = if accepted { s } else { hph + variance * normalised / self.cfg.huber_k };
        // x ← x + K ν, P ← P − K S Kᵀ = P − (P Hᵀ)(P Hᵀ)ᵀ / S, kept symmetric.
        for r in 0..n {
            self.x[r] += pht[r] / s_used * innovation_m;
        }
        for r in 0..n {
            for c in r..n {
                let v = self.p[r * n + c] - pht[r] * pht[c] / s_used;
                self.p[r * n + c] = v;
                self.p[c * n + r] = v;
            }
        }
        Ok(Innovation { innovation_m, variance_m2: s, nis, accepted })
    }

    /// Every node's position estimate (anchors at theirs), m.
    pub fn positions_m(&self) -> Vec<[f64; 2]> {
        (0..self.role.len()).map(|n| self.position(n)).collect()
    }

    /// Every tracked node's velocity estimate (anchors: 0), m/s.
    pub fn velocities_mps(&self) -> Vec<[f64; 2]> {
        self.role
            .iter()
            .map(|r| match r {
                Role::Anchor(_) => [0.0; 2],
                Role::Tracked(t) => [self.x[4 * t + 2], self.x[4 * t + 3]],
            })
            .collect()
    }

    /// Position standard deviation per axis of each node (anchors: 0), m.
    pub fn position_std_m(&self) -> Vec<[f64; 2]> {
        let n = self.dim();
        self.role
            .iter()
            .map(|r| match r {
                Role::Anchor(_) => [0.0; 2],
                Role::Tracked(t) => [self.p[4 * t * (n + 1)].sqrt(), self.p[(4 * t + 1) * (n + 1)].sqrt()],
            })
            .collect()
    }

    /// Tracked nodes (its degrees of freedom in position: twice this).
    pub fn tracked(&self) -> usize {
        self.tracked
    }

    /// NEES of the tracked nodes' positions against `truth_m` (indexed by node):
    /// eᵀ P_pos⁻¹ e, χ²(2 × tracked) when the filter is consistent.
    ///
    /// Returns an error if the position covariance is not positive definite.
    pub fn position_nees(&self, truth_m: &[[f64; 2]]) -> Result<f64, TrackError> {
        let n = self.dim();
        let k = 2 * self.tracked;
        let idx: Vec<usize> = (0..4 * self.tracked).filter(|r| r % 4 < 2).collect();
        let mut e = Vec::with_capacity(k);
        for (node, r) in self.role.iter().enumerate() {
            if let Role::Tracked(t) = r {
                let truth =
                    truth_m.get(node).ok_or(TrackError::Initial { nodes: self.role.len(), got: truth_m.len() })?;
                e.extend([self.x[4 * t] - truth[0], self.x[4 * t + 1] - truth[1]]);
            }
        }
        let block = faer::Mat::from_fn(k, k, |a, b| self.p[idx[a] * n + idx[b]]);
        let chol = crate::gp::linalg::Cholesky::new(block.as_ref()).ok_or(TrackError::NotPositiveDefinite)?;
        let rhs = faer::Mat::from_fn(k, 1, |a, _| e[a]);
        let solved = chol.solve(rhs.as_ref());
        Ok((0..k).map(|a| e[a] * solved[(a, 0)]).sum())
    }
}
