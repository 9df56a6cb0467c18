//! IEEE 802.15.4a channel parameter sets (docs/physics.md §4; the MATLAB reference code
//! `uwb_sv_params_15_4a.m`). Rates in 1/ns, times in ns.

use serde::{Deserialize, Serialize};

/// Office-NLOS (CM4) first-cluster rise: `Ω(1 − χ e^{−τ/γ_rise}) e^{−τ/γ1}`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FirstClusterRise {
    /// γ_rise, ns.
    pub gamma_rise_ns: f64,
    /// γ1, ns.
    pub gamma1_ns: f64,
    /// χ.
    pub chi: f64,
}

/// One parameter set of the 802.15.4a Saleh–Valenzuela model plus its path loss.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelParams {
    /// Path loss at 1 m, dB.
    pub pl0_db: f64,
    /// Path-loss exponent.
    pub n: f64,
    /// Log-normal shadowing std, dB.
    pub sigma_s_db: f64,
    /// Mean number of clusters L̄ (L ~ max(1, Poisson(L̄))).
    pub l_mean: f64,
    /// Cluster arrival rate Λ, 1/ns.
    pub cluster_rate: f64,
    /// Ray arrival rates λ1, λ2 (1/ns) and the mixing probability β of λ1.
    pub lambda1: f64,
    /// λ2, 1/ns.
    pub lambda2: f64,
    /// β: the probability of λ1.
    pub beta: f64,
    /// Cluster decay Γ, ns.
    pub cluster_decay_ns: f64,
    /// Intra-cluster decay γ_l = k_γ T_l + γ0, ns.
    pub gamma0_ns: f64,
    /// k_γ.
    pub k_gamma: f64,
    /// Cluster shadowing std σ_cl, dB.
    pub sigma_cluster_db: f64,
    /// Nakagami m-factor: log-normal, mean m0 and std m̂0 in dB (m = 10^(X/10)).
    pub m0_db: f64,
    /// m̂0, dB.
    pub m0_hat_db: f64,
    /// A deterministic m for the first ray of each cluster (CM3: 3), if any.
    pub first_ray_m: Option<f64>,
    /// CM4's first-cluster rise, if any.
    pub first_cluster_rise: Option<FirstClusterRise>,
    /// CM2: the first cluster arrives after an exponential delay (rate Λ) past the
    /// geometric delay (the direct path is blocked).
    #[serde(default)]
    pub first_cluster_delayed: bool,
}

impl ChannelParams {
    /// CM1, residential LOS.
    pub const CM1: ChannelParams = ChannelParams {
        pl0_db: 43.9,
        n: 1.79,
        sigma_s_db: 2.22,
        l_mean: 3.0,
        cluster_rate: 0.047,
        lambda1: 1.54,
        lambda2: 0.15,
        beta: 0.095,
        cluster_decay_ns: 22.61,
        gamma0_ns: 12.53,
        k_gamma: 0.0,
        sigma_cluster_db: 2.75,
        m0_db: 0.67,
        m0_hat_db: 0.28,
        first_ray_m: None,
        first_cluster_rise: None,
        first_cluster_delayed: false,
    };
    /// CM2, residential NLOS.
    pub const CM2: ChannelParams = ChannelParams {
        pl0_db: 48.7,
        n: 4.58,
        sigma_s_db: 3.51,
        l_mean: 3.5,
        cluster_rate: 0.12,
        lambda1: 1.77,
        lambda2: 0.15,
        beta: 0.045,
        cluster_decay_ns: 26.27,
        gamma0_ns: 17.5,
        k_gamma: 0.0,
        sigma_cluster_db: 2.93,
        m0_db: 0.69,
        m0_hat_db: 0.32,
        first_ray_m: None,
        first_cluster_rise: None,
        first_cluster_delayed: true,
    };
    /// CM3, office LOS (PL0 36.6 dB; one source gives 35.4).
    pub const CM3: ChannelParams = ChannelParams {
        pl0_db: 36.6,
        n: 1.63,
        sigma_s_db: 1.9,
        l_mean: 5.4,
        cluster_rate: 0.016,
        lambda1: 0.19,
        lambda2: 2.97,
        beta: 0.0184,
        cluster_decay_ns: 14.6,
        gamma0_ns: 6.4,
        k_gamma: 0.0,
        sigma_cluster_db: 3.0,
        m0_db: 0.42,
        m0_hat_db: 0.31,
        first_ray_m: Some(3.0),
        first_cluster_rise: None,
        first_cluster_delayed: false,
    };
    /// CM4, office NLOS (PL0 51.4 dB, χ 0.78; other sources give 57.9 dB and 0.86).
    pub const CM4: ChannelParams = ChannelParams {
        pl0_db: 51.4,
        n: 3.07,
        sigma_s_db: 3.9,
        l_mean: 3.1,
        cluster_rate: 0.19,
        lambda1: 0.11,
        lambda2: 2.09,
        beta: 0.0096,
        cluster_decay_ns: 19.8,
        gamma0_ns: 11.2,
        k_gamma: 0.0,
        sigma_cluster_db: 3.0,
        m0_db: 0.50,
        m0_hat_db: 0.25,
        first_ray_m: None,
        first_cluster_rise: Some(FirstClusterRise { gamma_rise_ns: 15.21, gamma1_ns: 11.84, chi: 0.78 }),
        first_cluster_delayed: false,
    };

    /// A named 802.15.4a set: "cm1" … "cm4"; `None` for any other name.
    pub fn preset(name: &str) -> Option<ChannelParams> {
        match name {
            "cm1" => Some(Self::CM1),
            "cm2" => Some(Self::CM2),
            "cm3" => Some(Self::CM3),
            "cm4" => Some(Self::CM4),
            _ => None,
        }
    }

    /// Mean ray inter-arrival time within a cluster, ns (mixture of the two rates).
    pub fn mean_ray_spacing_ns(&self) -> f64 {
        self.beta / self.lambda1 + (1.0 - self.beta) / self.lambda2
    }

    /// The standard's ray-power normalisation `γ_l [(1−β)λ1 + βλ2 + 1]` without γ_l.
    pub fn ray_normalisation(&self) -> f64 {
        (1.0 - self.beta) * self.lambda1 + self.beta * self.lambda2 + 1.0
    }

    /// Problems with a (custom) set, for validation.
    pub fn check(&self) -> Result<(), String> {
        let positive = [
            ("l_mean", self.l_mean),
            ("cluster_rate", self.cluster_rate),
            ("lambda1", self.lambda1),
            ("lambda2", self.lambda2),
            ("cluster_decay_ns", self.cluster_decay_ns),
            ("gamma0_ns", self.gamma0_ns),
        ];
        for (k, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(format!("{k} must be positive, got {v}"));
            }
        }
        if !(0.0..=1.0).contains(&self.beta) {
            return Err(format!("beta must be in [0, 1], got {}", self.beta));
        }
        for (k, v) in [
            ("sigma_s_db", self.sigma_s_db),
            ("sigma_cluster_db", self.sigma_cluster_db),
            ("m0_hat_db", self.m0_hat_db),
            ("k_gamma", self.k_gamma),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(format!("{k} must be ≥ 0, got {v}"));
            }
        }
        if !(self.n > 0.0 && self.pl0_db.is_finite() && self.m0_db.is_finite()) {
            return Err("n must be positive and pl0_db, m0_db finite".into());
        }
        if let Some(r) = self.first_cluster_rise
            && !(r.gamma_rise_ns > 0.0 && r.gamma1_ns > 0.0 && (0.0..1.0).contains(&r.chi))
        {
            return Err("first_cluster_rise needs positive decays and chi in [0, 1)".into());
        }
        if self.first_ray_m.is_some_and(|m| m < 0.5) {
            return Err("first_ray_m must be ≥ 0.5 (Nakagami)".into());
        }
        Ok(())
    }
}
