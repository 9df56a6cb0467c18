//! Deterministic specular reflections by the image method: a ground plane outdoors, the floor,
//! ceiling and walls of a box room indoors. Each reflection is one ray with the Fresnel
//! coefficient of its surface at its grazing angle, the extra spreading of its longer path
//! and the carrier phase of its extra delay; they add to the 802.15.4a diffuse part
//! (docs/physics.md §4a).
//!
//! Antennas are taken as vertically polarised: on horizontal surfaces the field lies in the
//! plane of incidence (Fresnel's parallel / TM coefficient), on vertical walls it is normal to
//! it (perpendicular / TE). Only first-order reflections are kept; higher orders are left to
//! the diffuse part.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use sim_core::Vec3;

/// Vacuum permittivity, F/m.
const EPSILON_0: f64 = 8.854_187_812_8e-12;

/// A reflecting material.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Relative permittivity ε_r.
    pub relative_permittivity: f64,
    /// Conductivity σ, S/m.
    pub conductivity_s_per_m: f64,
}

impl Material {
    /// Dry ground around 6 GHz (ITU-R P.527 gives ε_r ≈ 3–7, σ ≈ 0.001–0.1 S/m).
    pub const DRY_GROUND: Material = Material { relative_permittivity: 5.0, conductivity_s_per_m: 0.01 };
    /// Concrete around 4–6 GHz (ITU-R P.2040: ε_r 5.24, σ ≈ 0.0462·f_GHz^0.7822 S/m).
    pub const CONCRETE: Material = Material { relative_permittivity: 5.24, conductivity_s_per_m: 0.2 };

    /// The complex relative permittivity at `frequency_hz`: ε_r − jσ/(ωε₀).
    pub fn complex_permittivity(self, frequency_hz: f64) -> Complex64 {
        let omega = std::f64::consts::TAU * frequency_hz;
        Complex64::new(self.relative_permittivity, -self.conductivity_s_per_m / (omega * EPSILON_0))
    }

    /// Whether the values are physical (ε_r ≥ 1, σ ≥ 0, both finite).
    pub fn is_valid(self) -> bool {
        self.relative_permittivity >= 1.0
            && self.relative_permittivity.is_finite()
            && self.conductivity_s_per_m >= 0.0
            && self.conductivity_s_per_m.is_finite()
    }
}

/// How the field lies against the plane of incidence.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Polarisation {
    /// In the plane of incidence (TM): vertical antennas over a horizontal surface.
    Parallel,
    /// Normal to it (TE): vertical antennas against a vertical wall.
    Perpendicular,
}

/// Fresnel reflection coefficient at grazing angle `grazing_rad` (from the surface, not the
/// normal), with the sign convention that both tend to −1 at grazing incidence:
/// Γ∥ = (ε sin ψ − √(ε − cos² ψ)) / (ε sin ψ + √(ε − cos² ψ)),
/// Γ⊥ = (sin ψ − √(ε − cos² ψ)) / (sin ψ + √(ε − cos² ψ)).
pub fn fresnel(material: Material, frequency_hz: f64, grazing_rad: f64, polarisation: Polarisation) -> Complex64 {
    let eps = material.complex_permittivity(frequency_hz);
    let (s, c) = grazing_rad.sin_cos();
    let root = (eps - c * c).sqrt();
    match polarisation {
        Polarisation::Parallel => (eps * s - root) / (eps * s + root),
        Polarisation::Perpendicular => (s - root) / (s + root),
    }
}

/// The reflecting surfaces of a scene.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Surfaces {
    /// Free space: no deterministic reflection.
    #[default]
    None,
    /// An infinite horizontal ground plane at height `z_m`.
    Ground {
        /// Height of the plane, m.
        #[serde(default)]
        z_m: f64,
        /// Its material.
        material: Material,
    },
    /// An axis-aligned box room: floor at min z, ceiling at max z (optional), four walls.
    Room {
        /// Lower corner, m.
        min_m: [f64; 3],
        /// Upper corner, m.
        max_m: [f64; 3],
        /// The floor.
        floor: Material,
        /// The walls.
        walls: Material,
        /// The ceiling; none for an open hall.
        ceiling: Option<Material>,
    },
}

/// One specular path relative to the direct one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpecularPath {
    /// Extra path length over the direct path, m.
    pub excess_length_m: f64,
    /// Complex amplitude relative to the direct path's: Γ · d/d_r · e^{−j2π f Δτ}.
    pub relative_amplitude: Complex64,
    /// Direction the ray leaves the transmitter (unit, world frame).
    pub departure: Vec3,
    /// Direction the ray comes from, seen at the receiver (unit, world frame).
    pub arrival_from: Vec3,
}

struct Plane {
    /// Unit normal pointing into the scene.
    normal: Vec3,
    /// Offset: points p on the plane have normal · p = offset.
    offset: f64,
    material: Material,
    polarisation: Polarisation,
}

impl Surfaces {
    fn planes(&self) -> Vec<Plane> {
        match self {
            Surfaces::None => Vec::new(),
            Surfaces::Ground { z_m, material } => vec![Plane {
                normal: Vec3::z(),
                offset: *z_m,
                material: *material,
                polarisation: Polarisation::Parallel,
            }],
            Surfaces::Room { min_m, max_m, floor, walls, ceiling } => {
                let mut planes = vec![Plane {
                    normal: Vec3::z(),
                    offset: min_m[2],
                    material: *floor,
                    polarisation: Polarisation::Parallel,
                }];
                if let Some(c) = ceiling {
                    planes.push(Plane {
                        normal: -Vec3::z(),
                        offset: -max_m[2],
                        material: *c,
                        polarisation: Polarisation::Parallel,
                    });
                }
                for axis in 0..2 {
                    let mut n = Vec3::zeros();
                    n[axis] = 1.0;
                    for (normal, offset) in [(n, min_m[axis]), (-n, -max_m[axis])] {
                        planes.push(Plane {
                            normal,
                            offset,
                            material: *walls,
                            polarisation: Polarisation::Perpendicular,
                        });
                    }
                }
                planes
            }
        }
    }

    /// Whether the settings are physical (materials valid, the room's box not empty).
    pub fn is_valid(&self) -> bool {
        match self {
            Surfaces::None => true,
            Surfaces::Ground { z_m, material } => z_m.is_finite() && material.is_valid(),
            Surfaces::Room { min_m, max_m, floor, walls, ceiling } => {
                (0..3).all(|k| min_m[k].is_finite() && max_m[k].is_finite() && max_m[k] > min_m[k])
                    && floor.is_valid()
                    && walls.is_valid()
                    && ceiling.is_none_or(|c| c.is_valid())
            }
        }
    }

    /// The first-order specular paths from `tx` to `rx` at `frequency_hz`. A surface with
    /// either end on or behind it reflects nothing.
    pub fn paths(&self, tx: Vec3, rx: Vec3, frequency_hz: f64) -> Vec<SpecularPath> {
        let direct = (rx - tx).norm();
        let wavelength = crate::SPEED_OF_LIGHT_MPS / frequency_hz;
        let mut out = Vec::new();
        for p in self.planes() {
            let (ht, hr) = (p.normal.dot(&tx) - p.offset, p.normal.dot(&rx) - p.offset);
            if ht <= 0.0 || hr <= 0.0 {
                continue;
            }
            // The image of tx behind the plane; the reflected path is as long as image → rx.
            let image = tx - 2.0 * ht * p.normal;
            let path = rx - image;
            let length = path.norm();
            let grazing = (p.normal.dot(&path) / length).clamp(-1.0, 1.0).asin();
            let gamma = fresnel(p.material, frequency_hz, grazing, p.polarisation);
            let excess = length - direct;
            let phase = Complex64::from_polar(1.0, -std::f64::consts::TAU * excess / wavelength);
            // The ray leaves tx towards the reflection point, mirror of the image ray.
            let unit = path / length;
            let departure = unit - 2.0 * p.normal.dot(&unit) * p.normal;
            out.push(SpecularPath {
                excess_length_m: excess,
                relative_amplitude: gamma * phase * (direct.max(1e-9) / length),
                departure,
                arrival_from: -unit,
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_ray_delay_and_amplitude_match_the_geometry() {
        // h1 = 1.0 m, h2 = 0.5 m, d = 10 m over a ground plane at z = 0.
        let (h1, h2, d) = (1.0, 0.5, 10.0);
        let g = Surfaces::Ground { z_m: 0.0, material: Material::DRY_GROUND };
        let f = 6489.6e6;
        let paths = g.paths(Vec3::new(0.0, 0.0, h1), Vec3::new(d, 0.0, h2), f);
        assert_eq!(paths.len(), 1);
        let p = paths[0];
        let direct = (d * d + (h1 - h2) * (h1 - h2)).sqrt();
        let reflected = (d * d + (h1 + h2) * (h1 + h2)).sqrt();
        assert!((p.excess_length_m - (reflected - direct)).abs() < 1e-12);
        // ≈ 2 h1 h2 / d for d ≫ h.
        assert!((p.excess_length_m - 2.0 * h1 * h2 / d).abs() < 0.002);
        let grazing = ((h1 + h2) / reflected).asin();
        let gamma = fresnel(Material::DRY_GROUND, f, grazing, Polarisation::Parallel);
        assert!((p.relative_amplitude.norm() - gamma.norm() * direct / reflected).abs() < 1e-12);
        // The ray leaves downwards and arrives from below.
        assert!(p.departure.z < 0.0 && p.arrival_from.z < 0.0);
        assert!((p.departure.z / p.departure.norm() + grazing.sin()).abs() < 1e-12);
    }

    #[test]
    fn fresnel_limits_brewster_and_conductor() {
        let m = Material { relative_permittivity: 4.0, conductivity_s_per_m: 0.0 };
        let f = 4e9;
        // Grazing: both → −1.
        for pol in [Polarisation::Parallel, Polarisation::Perpendicular] {
            assert!((fresnel(m, f, 1e-9, pol) + 1.0).norm() < 1e-6);
        }
        // Normal incidence: Γ∥ = (√ε − 1)/(√ε + 1) = 1/3, Γ⊥ = −1/3.
        let normal = std::f64::consts::FRAC_PI_2;
        assert!((fresnel(m, f, normal, Polarisation::Parallel) - 1.0 / 3.0).norm() < 1e-12);
        assert!((fresnel(m, f, normal, Polarisation::Perpendicular) + 1.0 / 3.0).norm() < 1e-12);
        // Brewster: Γ∥ = 0 at grazing angle atan(1/√ε).
        let brewster = (1.0 / 2.0f64).atan();
        assert!(fresnel(m, f, brewster, Polarisation::Parallel).norm() < 1e-12);
        // A good conductor: Γ⊥ → −1 at every angle.
        let metal = Material { relative_permittivity: 1.0, conductivity_s_per_m: 1e7 };
        assert!((fresnel(metal, f, 0.7, Polarisation::Perpendicular) + 1.0).norm() < 1e-3);
    }

    #[test]
    fn a_room_gives_one_path_per_face_and_walls_mirror_correctly() {
        let room = Surfaces::Room {
            min_m: [0.0, 0.0, 0.0],
            max_m: [20.0, 10.0, 5.0],
            floor: Material::CONCRETE,
            walls: Material::CONCRETE,
            ceiling: Some(Material::CONCRETE),
        };
        let (tx, rx) = (Vec3::new(2.0, 3.0, 1.0), Vec3::new(8.0, 3.0, 1.0));
        let paths = room.paths(tx, rx, 4e9);
        assert_eq!(paths.len(), 6);
        // The wall at y = 0: both 3 m from it, 6 m apart → √(36 + 36) − 6.
        let wall = 72f64.sqrt() - 6.0;
        assert!(paths.iter().any(|p| (p.excess_length_m - wall).abs() < 1e-12));
        // Outside the room nothing reflects off the wall it stands behind.
        let outside = room.paths(Vec3::new(-1.0, 3.0, 1.0), rx, 4e9);
        assert_eq!(outside.len(), 5);
        assert!(
            !Surfaces::Room {
                min_m: [0.0; 3],
                max_m: [0.0, 1.0, 1.0],
                floor: Material::CONCRETE,
                walls: Material::CONCRETE,
                ceiling: None
            }
            .is_valid()
        );
    }
}
