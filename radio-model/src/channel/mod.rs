//! The IEEE 802.15.4a channel: path loss with shadowing, and Saleh–Valenzuela multipath.

pub mod band;
pub mod params;
pub mod realization;
pub mod specular;

pub use band::{BadChannel, UwbChannel};
pub use params::{ChannelParams, FirstClusterRise};
pub use realization::{Cluster, Ray, Realization, realize};
pub use specular::{Material, Polarisation, SpecularPath, Surfaces, fresnel};

/// Path loss at distance `d_m`, dB: `PL0 + 10 n log10(d / 1 m)`, distances below 0.1 m
/// clamped (the far-field formula means nothing closer).
pub fn path_loss_db(pl0_db: f64, n: f64, d_m: f64) -> f64 {
    pl0_db + 10.0 * n * d_m.max(0.1).log10()
}
