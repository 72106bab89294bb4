//! Contact between solid bodies, and between a body and a wall: the spring–dashpot particle
//! contact of Bell, Yu & Mucha 2005 ("Particle-based simulation of granular materials",
//! SCA 2005, §4) with Coulomb friction.
//!
//! Two solid particles i, j of different bodies (or a body particle and a wall particle)
//! overlap by ξ = d0 − r when their centres are closer than the contact distance d0 (one
//! particle spacing: particles are spheres of diameter dx). With n = (x_i − x_j)/r and the
//! relative velocity v_ij = v_i − v_j, split into v_n = (v_ij·n) n and v_t = v_ij − v_n:
//!
//!   F_n = max(0, k_n ξ − k_d (v_ij·n)) n            (repulsive only)
//!   F_t = −min(μ |F_n|, k_t |v_t|) v_t/|v_t|         (Coulomb, regularised at sticking)
//!
//! on i, and −(F_n + F_t) on j ([BYM05] Eq. 3–5). Stiffness from the softer body's Young's
//! modulus E over one particle's cross-section and spacing, k_n = [`CONTACT_STIFFNESS`]·E·d0
//! (N/m): a column of height H resting on a wall sinks into it by ξ = ρ g H d0 / E, 1e-4 m for
//! a 0.1 m sponge (ρ = 1000, E = 1e5 Pa, dx = 0.01 m), 1 % of a spacing. Its period
//! 2π√(m/k_n) = 2π d0 √(ρ/E) is longer than the elastic time-step bound's, so the contact
//! needs no step of its own. Damping k_d = 2ζ√(k_n m̄) with the pair's reduced mass m̄ and
//! the damping ratio ζ ([`ContactParams::damping_ratio`]); k_t = k_d.
//!
//! Each pair's force is antisymmetric (the same expression with i ↔ j negates n and v_ij), so
//! a contact between two free bodies conserves momentum to round-off; the force on a fixed or
//! kinematic particle is returned as an impulse for the ledger, not applied.

use crate::kernel::SUPPORT_RATIO;
use crate::neighbors::NeighborList;
use crate::periodic::Periodicity;
use crate::phase::DynamicsKind;
use crate::state::{ParticleArrays, NO_BODY};
use glam::Vec3A;
use rayon::prelude::*;

/// k_n / (E d0) (dimensionless): the contact spring of one particle is that of a cube of side
/// d0 of the softer material.
pub const CONTACT_STIFFNESS: f32 = 1.0;

/// Default Coulomb friction coefficient μ (dimensionless): rubber-like foam on a wall.
pub const DEFAULT_FRICTION: f32 = 0.5;

/// Default damping ratio ζ of the contact spring (dimensionless): 0.5 damps a bounce in
/// about one period without sticking.
pub const DEFAULT_CONTACT_DAMPING_RATIO: f32 = 0.5;

/// Contact parameters of a scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactParams {
    /// Contact distance d0 (m): one particle spacing.
    pub distance: f32,
    /// Coulomb friction coefficient μ (dimensionless). Default 0.5, range [0, 10].
    pub friction: f32,
    /// Damping ratio ζ of the normal spring (dimensionless). Default 0.5, range [0, 10].
    pub damping_ratio: f32,
}

impl ContactParams {
    /// Defaults for a particle spacing `dx` (m).
    pub fn for_spacing(dx: f32) -> Self {
        Self {
            distance: dx,
            friction: DEFAULT_FRICTION,
            damping_ratio: DEFAULT_CONTACT_DAMPING_RATIO,
        }
    }
}

/// The contact force on particle i from j (N) for the pair's stiffness `k_n` (N/m) and reduced
/// mass `m_bar` (kg); zero when they do not overlap.
#[inline]
pub fn pair_force(params: &ContactParams, d: Vec3A, v_ij: Vec3A, k_n: f32, m_bar: f32) -> Vec3A {
    let r2 = d.length_squared();
    let d0 = params.distance;
    if r2 >= d0 * d0 || r2 <= 0.0 {
        return Vec3A::ZERO;
    }
    let r = r2.sqrt();
    let n = d / r;
    let xi = d0 - r;
    let k_d = 2.0 * params.damping_ratio * (k_n * m_bar).sqrt();
    let vn = v_ij.dot(n);
    let fn_mag = (k_n * xi - k_d * vn).max(0.0);
    let vt = v_ij - n * vn;
    let vt_len = vt.length();
    let ft = if vt_len > 0.0 {
        -vt * ((params.friction * fn_mag).min(k_d * vt_len) / vt_len)
    } else {
        Vec3A::ZERO
    };
    n * fn_mag + ft
}

/// What [`add_contact_accelerations`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ContactReport {
    /// Pairs in contact (each counted from its free side).
    pub pairs: u64,
    /// Impulse (N s) given to fixed and kinematic solids by the free ones, per body index
    /// ([`NO_BODY`] for loose wall particles), for the momentum ledger.
    pub impulses: Vec<(u32, [f64; 3])>,
}

/// One particle's contact acceleration, pair count and the forces it gives non-free bodies.
type ParticleContacts = (Vec3A, u32, Vec<(u32, Vec3A)>);

/// Adds the contact acceleration to every free solid particle with a Young's modulus
/// (`modulus[i] > 0`, Pa) from the solid particles of other bodies (and walls) within d0.
/// A particle j without a modulus (a wall) contributes with i's. `inertia[i]` (kg) is the
/// particle's inertia where it is more than its mass (a soaked skeleton's dry plus absorbed
/// mass, [LAD08] Eq 11), 0 elsewhere: the spring's damping and the acceleration use it, so the
/// contact's period 2π√(m/k_n) stays the one the elastic time step was chosen for (divided by
/// the dry mass of a saturated sponge, 1/24 of its inertia, the contact rang at ω Δt ≈ 1 and
/// threw skeleton particles off a squeezing plate at metres per second; measured). Returns the
/// contact count and the impulse over `dt` (s) given to the non-free particles.
pub fn add_contact_accelerations(
    p: &mut ParticleArrays,
    nl: &NeighborList,
    per: &Periodicity,
    modulus: &[f32],
    inertia: &[f64],
    params: &ContactParams,
    dt: f32,
) -> ContactReport {
    let (pos, vel, phase, body, dynamics) = (&p.pos, &p.vel, &p.phase, &p.body, &p.dynamics);
    let mass = |i: usize| match inertia.get(i) {
        Some(&m) if m > p.mass[i] => m,
        _ => p.mass[i],
    };
    let d0 = params.distance;
    debug_assert!(d0 <= SUPPORT_RATIO * p.h.iter().copied().fold(f32::MAX, f32::min));
    let per_particle: Vec<ParticleContacts> = (0..p.len())
        .into_par_iter()
        .map(|i| {
            if dynamics[i] != DynamicsKind::Free
                || !phase[i].is_solid()
                || modulus[i] <= 0.0
                || nl.len() <= i
            {
                return (Vec3A::ZERO, 0, Vec::new());
            }
            let mut f = Vec3A::ZERO;
            let mut count = 0;
            let mut given = Vec::new();
            for &j in nl.of(i) {
                let j = j as usize;
                if !phase[j].is_solid() || (body[j] == body[i] && body[i] != NO_BODY) {
                    continue;
                }
                let d = per.delta(pos[i], pos[j]);
                if d.length_squared() >= d0 * d0 {
                    continue;
                }
                let free_j = dynamics[j] == DynamicsKind::Free;
                let e = if modulus[j] > 0.0 {
                    modulus[i].min(modulus[j])
                } else {
                    modulus[i]
                };
                let m_bar = if free_j {
                    let (mi, mj) = (mass(i) as f32, mass(j) as f32);
                    mi * mj / (mi + mj)
                } else {
                    mass(i) as f32
                };
                let fij = pair_force(
                    params,
                    d,
                    vel[i] - vel[j],
                    CONTACT_STIFFNESS * e * d0,
                    m_bar,
                );
                f += fij;
                count += 1;
                if !free_j {
                    given.push((body[j], -fij));
                }
            }
            (f / mass(i) as f32, count, given)
        })
        .collect();
    let mut report = ContactReport::default();
    for (i, (a, count, given)) in per_particle.into_iter().enumerate() {
        p.acc[i] += a;
        report.pairs += u64::from(count);
        for (b, f) in given {
            let imp = [
                f64::from(f.x * dt),
                f64::from(f.y * dt),
                f64::from(f.z * dt),
            ];
            match report.impulses.iter_mut().find(|(k, _)| *k == b) {
                Some((_, s)) => (0..3).for_each(|k| s[k] += imp[k]),
                None => report.impulses.push((b, imp)),
            }
        }
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::phase::Phase;

    fn params() -> ContactParams {
        ContactParams::for_spacing(0.01)
    }

    /// Antisymmetry: F(i←j) = −F(j←i) bit for bit (momentum to round-off).
    #[test]
    fn pair_force_is_antisymmetric() {
        let d = Vec3A::new(0.004, -0.003, 0.005);
        let v = Vec3A::new(-0.3, 0.2, 0.05);
        let (k, m) = (1e3, 1e-3);
        let a = pair_force(&params(), d, v, k, m);
        let b = pair_force(&params(), -d, -v, k, m);
        assert_eq!(a, -b);
        assert!(a.length() > 0.0);
    }

    /// Static overlap: |F| = k_n ξ along n (Hooke), zero beyond d0.
    #[test]
    fn static_overlap_is_hookean() {
        let k = 2.0e3;
        let d = Vec3A::new(0.0, 0.0, 0.009);
        let f = pair_force(&params(), d, Vec3A::ZERO, k, 1e-3);
        let expected = k * 0.001;
        assert!((f.z - expected).abs() < 1e-4 * expected, "{f}");
        assert_eq!(f.x, 0.0);
        let far = pair_force(
            &params(),
            Vec3A::new(0.0, 0.0, 0.0101),
            Vec3A::ZERO,
            k,
            1e-3,
        );
        assert_eq!(far, Vec3A::ZERO);
    }

    /// Coulomb: a sliding contact's tangential force is μ |F_n| and opposes the slip.
    #[test]
    fn sliding_friction_is_coulomb() {
        let k = 2.0e3;
        let d = Vec3A::new(0.0, 0.0, 0.009);
        let v = Vec3A::new(1.0, 0.0, 0.0);
        let f = pair_force(&params(), d, v, k, 1e-3);
        let fn_mag = f.z;
        assert!(
            (f.x + DEFAULT_FRICTION * fn_mag).abs() < 1e-6 * fn_mag,
            "{f}"
        );
    }

    /// Eq 11 inertia: a soaked particle resting 1 mm into a wall particle is accelerated by
    /// k_n ξ over its inertia (24× its dry mass here), not over its dry mass, to 1e-5.
    #[test]
    fn acceleration_uses_the_soaked_inertia() {
        let dx = 0.01;
        let (e, m) = (1e5f32, 1e-3f64);
        let run = |inertia: &[f64]| {
            let mut p = ParticleArrays::default();
            p.push(
                0,
                Phase::Boundary,
                NO_BODY,
                Vec3A::ZERO,
                Vec3A::ZERO,
                1.0,
                1.2 * dx,
            );
            let x = Vec3A::new(0.0, 0.0, 0.009);
            p.push(1, Phase::Porous, 0, x, Vec3A::ZERO, m, 1.2 * dx);
            p.dynamics[1] = DynamicsKind::Free;
            let nl =
                crate::neighbors::brute_force(&p.pos, &p.h, SUPPORT_RATIO, &Periodicity::none());
            let modulus = [0.0, e];
            add_contact_accelerations(
                &mut p,
                &nl,
                &Periodicity::none(),
                &modulus,
                inertia,
                &params(),
                1e-4,
            );
            p.acc[1].z as f64
        };
        let force = f64::from(CONTACT_STIFFNESS * e * dx) * 0.001;
        let dry = run(&[]);
        assert!((dry - force / m).abs() < 1e-5 * force / m, "dry: {dry}");
        let wet = run(&[0.0, 24.0 * m]);
        assert!(
            (wet - force / (24.0 * m)).abs() < 1e-5 * force / (24.0 * m),
            "wet: {wet}"
        );
    }

    /// Separating fast: the dashpot may not pull (no adhesion).
    #[test]
    fn no_adhesion() {
        let d = Vec3A::new(0.0, 0.0, 0.0099);
        let f = pair_force(&params(), d, Vec3A::new(0.0, 0.0, 50.0), 2e3, 1e-3);
        assert!(f.z >= 0.0);
    }
}
