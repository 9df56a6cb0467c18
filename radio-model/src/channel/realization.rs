//! One Saleh–Valenzuela realisation as 802.15.4a defines it: clusters with Poisson arrivals,
//! rays with mixed-Poisson arrivals, exponential cluster and ray decays, log-normal cluster
//! shadowing, Nakagami-m ray amplitudes with log-normal m (in dB), uniform phases, and the
//! CM4 first-cluster rise.

use super::params::ChannelParams;
use num_complex::Complex64;
use rand::{Rng, RngExt};
use rand_distr::{Distribution, Exp, Gamma, Normal, Poisson};

#[derive(Clone, Copy, Debug, PartialEq)]
/// One multipath component.
pub struct Ray {
    /// Delay after the geometric (direct-path) arrival, ns.
    pub delay_ns: f64,
    /// Complex amplitude (energy-normalised realisation).
    pub amplitude: Complex64,
    /// The cluster it belongs to.
    pub cluster: u16,
}

/// What the generator drew for a cluster (kept for statistics tests).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cluster {
    /// Arrival T_l after the geometric arrival, ns.
    pub start_ns: f64,
    /// Ω_l: mean cluster energy, shadowing included, before normalisation.
    pub omega: f64,
    /// Its intra-cluster decay γ_l, ns.
    pub gamma_ns: f64,
}

#[derive(Clone, Debug, PartialEq)]
/// One drawn channel impulse response.
pub struct Realization {
    /// Sorted by delay.
    pub rays: Vec<Ray>,
    /// The clusters drawn.
    pub clusters: Vec<Cluster>,
    /// Σ|a|² of the rays as drawn (before `normalise`).
    pub energy: f64,
}

/// Rays are drawn out to this many intra-cluster decay constants (−30 dB).
pub const RAY_HORIZON_DECAYS: f64 = 7.0;

fn nakagami_m(params: &ChannelParams, rng: &mut impl Rng) -> f64 {
    // m is log-normal with mean m0 and std m̂0 in dB (the standard; taking m0 as linear is a
    // known flaw of some implementations). Nakagami needs m ≥ 1/2.
    let x = Normal::new(params.m0_db, params.m0_hat_db).map_or(params.m0_db, |d| d.sample(rng));
    10f64.powf(x / 10.0).max(0.5)
}

/// Draw one realisation. Amplitudes are as the standard's mean powers give them; call
/// [`Realization::normalise`] for unit energy.
pub fn realize(params: &ChannelParams, rng: &mut impl Rng) -> Realization {
    let l_count = Poisson::new(params.l_mean).map_or(1, |p| p.sample(rng) as usize).max(1);
    let cluster_gap = Exp::new(params.cluster_rate).ok();
    let ray_gap1 = Exp::new(params.lambda1).ok();
    let ray_gap2 = Exp::new(params.lambda2).ok();
    let shadow = Normal::new(0.0, params.sigma_cluster_db).ok();
    let norm = params.ray_normalisation();

    let gap = |d: &Option<Exp<f64>>, rng: &mut _| d.as_ref().map_or(f64::INFINITY, |e| e.sample(rng));
    let mut t_cluster = if params.first_cluster_delayed { gap(&cluster_gap, rng) } else { 0.0 };
    let mut rays = Vec::new();
    let mut clusters = Vec::with_capacity(l_count);
    for l in 0..l_count {
        if l > 0 {
            t_cluster += gap(&cluster_gap, rng);
        }
        let rise = if l == 0 { params.first_cluster_rise } else { None };
        let gamma = match rise {
            Some(r) => r.gamma1_ns,
            None => params.k_gamma * t_cluster + params.gamma0_ns,
        };
        let shadow_db = shadow.as_ref().map_or(0.0, |d| d.sample(rng));
        let omega = (-t_cluster / params.cluster_decay_ns).exp() * 10f64.powf(shadow_db / 10.0);
        clusters.push(Cluster { start_ns: t_cluster, omega, gamma_ns: gamma });
        let horizon = RAY_HORIZON_DECAYS * gamma.max(rise.map_or(0.0, |r| r.gamma_rise_ns));
        let mut tau = 0.0;
        let mut first = true;
        while tau < horizon {
            let mean_power = match rise {
                // eq. of the CM4 first cluster, normalised as the reference code does.
                Some(r) => {
                    omega
                        * (1.0 - r.chi * (-tau / r.gamma_rise_ns).exp())
                        * (-tau / r.gamma1_ns).exp()
                        * (r.gamma1_ns + r.gamma_rise_ns)
                        / (r.gamma1_ns * (r.gamma1_ns + r.gamma_rise_ns * (1.0 - r.chi)))
                        / norm
                }
                None => omega / (gamma * norm) * (-tau / gamma).exp(),
            };
            let m = match (first, params.first_ray_m) {
                (true, Some(m)) => m,
                _ => nakagami_m(params, rng),
            };
            let power = Gamma::new(m, mean_power / m).map_or(mean_power, |g| g.sample(rng));
            let phase = rng.random_range(0.0..std::f64::consts::TAU);
            rays.push(Ray {
                delay_ns: t_cluster + tau,
                amplitude: Complex64::from_polar(power.sqrt(), phase),
                cluster: l as u16,
            });
            first = false;
            let d = if rng.random::<f64>() < params.beta { &ray_gap1 } else { &ray_gap2 };
            tau += gap(d, rng);
        }
    }
    rays.sort_by(|a, b| a.delay_ns.total_cmp(&b.delay_ns));
    let energy = rays.iter().map(|r| r.amplitude.norm_sqr()).sum();
    Realization { rays, clusters, energy }
}

impl Realization {
    /// Scale to unit total energy and drop rays that carry less than `floor` of it or
    /// arrive after `max_delay_ns`.
    pub fn normalise(mut self, floor: f64, max_delay_ns: f64) -> Self {
        if self.energy > 0.0 {
            let scale = self.energy.sqrt().recip();
            for r in &mut self.rays {
                r.amplitude *= scale;
            }
        }
        self.rays.retain(|r| r.amplitude.norm_sqr() >= floor && r.delay_ns <= max_delay_ns);
        self.energy = 1.0;
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim_core::{RngStreams, key};

    /// Least-squares slope of y on x.
    fn slope(points: &[(f64, f64)]) -> f64 {
        let n = points.len() as f64;
        let (mx, my) = points.iter().fold((0.0, 0.0), |(a, b), (x, y)| (a + x / n, b + y / n));
        let sxy: f64 = points.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
        let sxx: f64 = points.iter().map(|(x, _)| (x - mx).powi(2)).sum();
        sxy / sxx
    }

    /// Statistics over 10^4 realisations against the parameters they were drawn with.
    fn check(name: &str, p: ChannelParams) {
        let mut rng = RngStreams::new(2024).stream(&key!("channel-statistics"));
        let count = 10_000;
        let (mut clusters, mut cluster_gaps, mut cluster_gap_sum) = (0usize, 0usize, 0.0);
        let (mut ray_time, mut ray_gaps) = (0.0, 0usize);
        let mut cluster_decay = Vec::new();
        let mut ray_decay = Vec::new();
        for _ in 0..count {
            let r = realize(&p, &mut rng);
            clusters += r.clusters.len();
            for w in r.clusters.windows(2) {
                cluster_gaps += 1;
                cluster_gap_sum += w[1].start_ns - w[0].start_ns;
            }
            for (l, c) in r.clusters.iter().enumerate() {
                cluster_decay.push((c.start_ns, c.omega.ln()));
                let rise = l == 0 && p.first_cluster_rise.is_some();
                let in_cluster: Vec<&Ray> = r.rays.iter().filter(|ray| ray.cluster as usize == l).collect();
                if !rise {
                    // Rays are observed from 0 to the horizon: events per unit time is the
                    // MLE of the arrival rate under this censoring.
                    ray_time += RAY_HORIZON_DECAYS * c.gamma_ns;
                    ray_gaps += in_cluster.len() - 1;
                    // The first ray may have a deterministic m (another intercept): skip it.
                    for ray in in_cluster.iter().skip(1) {
                        ray_decay.push((ray.delay_ns - c.start_ns, (ray.amplitude.norm_sqr() / c.omega).ln()));
                    }
                }
            }
        }
        let mean_clusters = clusters as f64 / count as f64;
        let expect_clusters = p.l_mean + (-p.l_mean).exp(); // E[max(1, Poisson(L̄))]
        let cluster_spacing = cluster_gap_sum / cluster_gaps as f64;
        let ray_spacing = ray_time / ray_gaps as f64;
        let big_gamma = -1.0 / slope(&cluster_decay);
        let small_gamma = -1.0 / slope(&ray_decay);
        let rel = |got: f64, want: f64| (got - want).abs() / want;
        println!(
            "{name}: clusters {mean_clusters:.3}/{expect_clusters:.3}, cluster spacing {cluster_spacing:.2}/{:.2} ns, \
             ray spacing {ray_spacing:.3}/{:.3} ns, Γ {big_gamma:.2}/{} ns, γ {small_gamma:.2}/{} ns",
            1.0 / p.cluster_rate,
            p.mean_ray_spacing_ns(),
            p.cluster_decay_ns,
            p.gamma0_ns
        );
        assert!(rel(mean_clusters, expect_clusters) < 0.10, "{name}: mean cluster count {mean_clusters}");
        assert!(rel(cluster_spacing, 1.0 / p.cluster_rate) < 0.10, "{name}: cluster spacing {cluster_spacing}");
        assert!(rel(ray_spacing, p.mean_ray_spacing_ns()) < 0.10, "{name}: ray spacing {ray_spacing}");
        assert!(rel(big_gamma, p.cluster_decay_ns) < 0.10, "{name}: Γ {big_gamma}");
        assert!(rel(small_gamma, p.gamma0_ns) < 0.10, "{name}: γ {small_gamma}");
    }

    #[test]
    fn cm1_statistics_match_parameters() {
        check("CM1", ChannelParams::CM1);
    }
    #[test]
    fn cm2_statistics_match_parameters() {
        check("CM2", ChannelParams::CM2);
    }
    #[test]
    fn cm3_statistics_match_parameters() {
        check("CM3", ChannelParams::CM3);
    }
    #[test]
    fn cm4_statistics_match_parameters() {
        check("CM4", ChannelParams::CM4);
    }

    #[test]
    fn cm4_first_cluster_rises_before_it_decays() {
        // Mean first-cluster power at τ = 0 is (1 − χ) of the rise-free value: the first
        // ray is weak, the cluster peaks later.
        let p = ChannelParams::CM4;
        let mut rng = RngStreams::new(3).stream(&key!("cm4-rise"));
        let (mut early, mut later) = (0.0, 0.0);
        for _ in 0..4000 {
            let r = realize(&p, &mut rng);
            let c = r.clusters[0];
            for ray in r.rays.iter().filter(|ray| ray.cluster == 0) {
                let tau = ray.delay_ns - c.start_ns;
                let power = ray.amplitude.norm_sqr() / c.omega;
                // The ray at τ = 0 is there in every cluster (not Poisson): leave it out.
                if tau > 0.0 && tau < 2.0 {
                    early += power;
                } else if (8.0..10.0).contains(&tau) {
                    later += power;
                }
            }
        }
        // Closed form ratio of mean powers (same bin width, same ray density):
        // (1 − χ e^{−τ/γr}) e^{−τ/γ1} at τ ≈ 1 vs τ ≈ 9 ns.
        let shape = |t: f64| (1.0 - p.first_cluster_rise.unwrap().chi * (-t / 15.21f64).exp()) * (-t / 11.84f64).exp();
        let want = shape(1.0) / shape(9.0);
        let got = early / later;
        assert!((got - want).abs() / want < 0.15, "early/later {got} vs {want}");
        assert!(got < 1.0, "the first cluster must rise");
    }

    #[test]
    fn normalised_realisation_has_unit_energy() {
        let mut rng = RngStreams::new(9).stream(&key!("norm"));
        let r = realize(&ChannelParams::CM3, &mut rng).normalise(0.0, f64::INFINITY);
        let e: f64 = r.rays.iter().map(|ray| ray.amplitude.norm_sqr()).sum();
        assert!((e - 1.0).abs() < 1e-12);
        assert!(r.rays.windows(2).all(|w| w[0].delay_ns <= w[1].delay_ns));
    }
}
