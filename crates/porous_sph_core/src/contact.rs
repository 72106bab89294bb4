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
//! Two particles of the same body touch the same way when they are not rest neighbours
//! ([`SelfContact`]): at rest they lie at least the kernel support (2.4 dx) apart, so they come
//! within d0 only where the body folds onto itself (a crease of a squeezed surface, a buckled
//! wall), and without it a fold passes through itself.
//!
//! Each pair's force is antisymmetric (the same expression with i ↔ j negates n and v_ij), so
//! a contact between two free bodies conserves momentum to round-off; the force on a fixed or
//! kinematic particle is returned as an impulse for the ledger, not applied.

use crate::elastic::RestState;
use crate::kernel::SUPPORT_RATIO;
use crate::neighbors::NeighborList;
use crate::periodic::Periodicity;
use crate::phase::DynamicsKind;
use crate::state::{ParticleArrays, NO_BODY};
use glam::Vec3A;
use rayon::prelude::*;
use smallvec::SmallVec;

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

/// Young's modulus (Pa) a contact between particles i and j is stiff by: the softer of the
/// two, or i's where j has none (a wall).
#[inline]
fn pair_modulus(modulus: &[f32], i: usize, j: usize) -> f32 {
    if modulus[j] > 0.0 {
        modulus[i].min(modulus[j])
    } else {
        modulus[i]
    }
}

/// Friction coefficient μ (dimensionless) of the contact of particles i and j: the smaller of
/// their surfaces' (`friction`, per particle; [`ContactParams::friction`] where empty), so a
/// smooth surface is slippery for everything that touches it.
#[inline]
fn pair_friction(friction: &[f32], default: f32, i: usize, j: usize) -> f32 {
    let of = |k: usize| friction.get(k).copied().unwrap_or(default);
    of(i).min(of(j))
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

/// Self-contact: which pairs of one body's particles touch like two bodies' particles. A pair
/// of rest neighbours is held by the elastic force; two particles of the same body that are not
/// rest neighbours (at rest at least the kernel support, 2.4 dx, apart) come within d0 only
/// where the body folds onto itself (a crease, a buckled wall), and repel there instead of
/// passing through each other.
#[derive(Debug, Clone, Copy)]
pub struct SelfContact<'a> {
    /// Rest index of each packed slot within its body's rest state (`u32::MAX`: none).
    pub rest_index: &'a [u32],
    /// Rest state of each body index (`None`: that body has no self-contact).
    pub rest: &'a [Option<&'a RestState>],
}

impl SelfContact<'_> {
    /// Whether slots `i` and `j` of body `b` touch as strangers: both in its rest state and
    /// not rest neighbours.
    fn strangers(&self, b: u32, i: usize, j: usize) -> bool {
        let Some(Some(rest)) = self.rest.get(b as usize) else {
            return false;
        };
        let (ri, rj) = (self.rest_index[i], self.rest_index[j]);
        if ri == u32::MAX || rj == u32::MAX {
            return false;
        }
        rest.neighbors[rest.range(ri as usize)]
            .binary_search(&rj)
            .is_err()
    }
}

/// The impulses one particle gives to other bodies: rarely more than two, kept inline so the
/// per-particle pass allocates nothing.
type Given = SmallVec<[(u32, Vec3A); 2]>;

/// One particle's contact acceleration, pair count and the forces it gives non-free bodies.
type ParticleContacts = (Vec3A, u32, Given);

/// Adds the contact acceleration to every free solid particle with a Young's modulus
/// (`modulus[i] > 0`, Pa) from the solid particles of other bodies (and walls) within d0.
/// A particle j without a modulus (a wall) contributes with i's. `inertia[i]` (kg) is the
/// particle's inertia where it is more than its mass (a soaked skeleton's dry plus absorbed
/// mass, [LAD08] Eq 11), 0 elsewhere: the spring's damping and the acceleration use it, so the
/// contact's period 2π√(m/k_n) stays the one the elastic time step was chosen for (divided by
/// the dry mass of a saturated sponge, 1/24 of its inertia, the contact rang at ω Δt ≈ 1 and
/// threw skeleton particles off a squeezing plate at metres per second; measured). With `own`,
/// particles of one body that are not rest neighbours touch too (self-contact). Returns the
/// contact count and the impulse over `dt` (s) given to the non-free particles.
#[expect(
    clippy::too_many_arguments,
    reason = "the packed arrays, the per-particle moduli, inertias and friction, and the body rest states"
)]
pub fn add_contact_accelerations(
    p: &mut ParticleArrays,
    nl: &NeighborList,
    per: &Periodicity,
    modulus: &[f32],
    inertia: &[f64],
    friction: &[f32],
    params: &ContactParams,
    dt: f32,
    own: Option<&SelfContact>,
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
                return (Vec3A::ZERO, 0, Given::new());
            }
            let mut f = Vec3A::ZERO;
            let mut count = 0;
            let mut given = Given::new();
            for &j in nl.of(i) {
                let j = j as usize;
                if !phase[j].is_solid() {
                    continue;
                }
                let same = body[j] == body[i] && body[i] != NO_BODY;
                if same && own.is_none() {
                    continue;
                }
                let d = per.delta(pos[i], pos[j]);
                if d.length_squared() >= d0 * d0 {
                    continue;
                }
                if same && !own.is_some_and(|sc| sc.strangers(body[i], i, j)) {
                    continue;
                }
                let free_j = dynamics[j] == DynamicsKind::Free;
                let e = pair_modulus(modulus, i, j);
                let m_bar = if free_j {
                    let (mi, mj) = (mass(i) as f32, mass(j) as f32);
                    mi * mj / (mi + mj)
                } else {
                    mass(i) as f32
                };
                let pair = ContactParams {
                    friction: pair_friction(friction, params.friction, i, j),
                    ..*params
                };
                let fij = pair_force(&pair, d, vel[i] - vel[j], CONTACT_STIFFNESS * e * d0, m_bar);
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

/// One free particle's contact constraint against the non-free solids (walls, kinematic
/// plates) it touches this substep: the mean normal of its contacts, weighted by overlap
/// (unit; zero when it touches none), and the body index of the partner it overlaps most
/// ([`NO_BODY`] for loose wall particles).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactConstraint {
    /// Unit contact normal, pointing from the partner to the particle (zero: no contact).
    pub normal: Vec3A,
    /// Body index of the partner that overlaps most.
    pub body: u32,
}

impl Default for ContactConstraint {
    fn default() -> Self {
        Self {
            normal: Vec3A::ZERO,
            body: NO_BODY,
        }
    }
}

/// What [`project_contact_velocities`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ProjectionReport {
    /// Particles whose approach was removed.
    pub projected: u64,
    /// Impulse (N s) given to fixed and kinematic solids, per body index (as
    /// [`ContactReport::impulses`]).
    pub impulses: Vec<(u32, [f64; 3])>,
    /// Constraint of every packed particle.
    pub constraints: Vec<ContactConstraint>,
}

/// Radius of the wall-normal estimate of [`project_contact_velocities`], in contact
/// distances (dimensionless): two spacings, so a particle on a flat lattice wall sees the
/// wall particles around the one it touches.
pub const NORMAL_RADIUS_RATIO: f32 = 2.0;

/// One particle's velocity change (m/s), its constraint and the impulses it gives.
type ParticleProjection = (Vec3A, ContactConstraint, Given);

/// Velocity-level contact of free solid particles (`modulus[i] > 0`) with the fixed and
/// kinematic solids of other bodies (walls, plates) within d0: with the predicted velocity
/// v* = v + Δt a, each contact whose relative velocity v* − v_j approaches (v_n < 0) loses that
/// approach, and friction takes min(μ |Δv_n|, |v_t|) of the slip (Coulomb with static stick;
/// μ the smaller of the two surfaces' coefficients in `friction`, per particle, or
/// [`ContactParams::friction`] where empty), a velocity-level Signorini step taken pair by
/// pair in the neighbour order. The change is added to
/// `acc` as Δv/Δt and its opposite, times the particle's inertia (`inertia`, as in
/// [`add_contact_accelerations`]), booked as the partner's impulse.
///
/// The spring of [`add_contact_accelerations`] alone holds a particle pressed by a plate only
/// while the stress σ is below E (its overlap is ξ = σ d0 / E); a squeezed sponge reaches that
/// from about 27 % strain and was then stopped by the wall guard, frictionless and after the
/// pore-water solve, which agitated the surface (2–3 m/s) and overfilled its pores (measured).
/// The spring stays (it pushes an overlap out); this step keeps the overlap from growing.
#[expect(
    clippy::too_many_arguments,
    reason = "the packed arrays and the per-particle moduli, inertias and friction coefficients"
)]
pub fn project_contact_velocities(
    p: &mut ParticleArrays,
    nl: &NeighborList,
    per: &Periodicity,
    modulus: &[f32],
    inertia: &[f64],
    friction: &[f32],
    params: &ContactParams,
    dt: f32,
) -> ProjectionReport {
    let (pos, vel, acc, phase, body, dynamics) =
        (&p.pos, &p.vel, &p.acc, &p.phase, &p.body, &p.dynamics);
    let mass = |i: usize| match inertia.get(i) {
        Some(&m) if m > p.mass[i] => m,
        _ => p.mass[i],
    };
    let d0 = params.distance;
    let big_r2 = (NORMAL_RADIUS_RATIO * d0).powi(2);
    let none = || (Vec3A::ZERO, ContactConstraint::default(), Given::new());
    let per_particle: Vec<ParticleProjection> = (0..p.len())
        .into_par_iter()
        .map(|i| {
            if dynamics[i] != DynamicsKind::Free
                || !phase[i].is_solid()
                || modulus.get(i).is_none_or(|&e| e <= 0.0)
                || nl.len() <= i
            {
                return none();
            }
            // Each touching body's surface normal at the particle, smoothed over that
            // body's particles within NORMAL_RADIUS_RATIO d0 (weights (1 − r²/R²)²): a flat
            // lattice wall has its true normal at every point, where the pair normals of a
            // sliding particle tilt against its motion at every bump (the union of spheres
            // of radius d0 at spacing dx has bumps of 0.13 dx), which held the Fig. 8 ball
            // in a funnel the spring lets through (measured). Per body, so a particle in the
            // corner of a floor and a jaw meets each with its own normal (one normal over
            // both tilted and lifted a squeezed bar off the floor, measured); the normal at
            // the touched particle instead (from its own neighbours) points the wrong way on
            // a curved shell of one or two layers and held the ball again (measured).
            // (body, normal sum, deepest overlap, its particle)
            let mut touching: SmallVec<[(u32, Vec3A, f32, usize); 4]> = SmallVec::new();
            for &j in nl.of(i) {
                let j = j as usize;
                if !phase[j].is_solid() || dynamics[j] == DynamicsKind::Free {
                    continue;
                }
                if body[j] == body[i] && body[i] != NO_BODY {
                    continue;
                }
                let d = per.delta(pos[i], pos[j]);
                let r2 = d.length_squared();
                if r2 >= big_r2 || r2 <= 0.0 {
                    continue;
                }
                let r = r2.sqrt();
                let q = 1.0 - r2 / big_r2;
                let xi = d0 - r;
                let k = match touching.iter().position(|t| t.0 == body[j]) {
                    Some(k) => k,
                    None => {
                        touching.push((body[j], Vec3A::ZERO, 0.0, usize::MAX));
                        touching.len() - 1
                    }
                };
                let t = &mut touching[k];
                t.1 += d * (q * q / r);
                if xi > t.2 {
                    (t.2, t.3) = (xi, j);
                }
            }
            let start = vel[i] + acc[i] * dt;
            let mut v = start;
            let m_i = mass(i) as f32;
            let (mut normal, mut deepest, mut partner) = (Vec3A::ZERO, 0.0f32, NO_BODY);
            let mut given = Given::new();
            for &(b, sum, xi, j) in &touching {
                if xi <= 0.0 {
                    continue;
                }
                let d = per.delta(pos[i], pos[j]);
                let n = match sum.try_normalize() {
                    Some(n) if n.dot(d) > 0.0 => n,
                    _ => d.normalize_or_zero(),
                };
                if xi > deepest {
                    (normal, deepest, partner) = (n, xi, b);
                }
                let v_rel = v - vel[j];
                let vn = v_rel.dot(n);
                if vn >= 0.0 {
                    continue;
                }
                let dv_n = -vn * n;
                let vt = v_rel - n * vn;
                let vt_len = vt.length();
                // Coulomb friction with static stick: the slip is removed up to μ |Δv_n|
                // (the normal impulse per unit mass), so a body pressed hard enough sticks
                // and a lightly pressed one slides. (The spring's viscous bound
                // k_d |v_t| of Bell et al. 2005, applied here before, let a held body creep:
                // a squeezed sponge spread under a held plate and regained 12 % of its pore
                // space, measured.)
                let mu = pair_friction(friction, params.friction, i, j);
                let dv_t = if vt_len > 0.0 {
                    -vt * (mu * -vn).min(vt_len) / vt_len
                } else {
                    Vec3A::ZERO
                };
                let dv = dv_n + dv_t;
                v += dv;
                given.push((b, -dv * m_i));
            }
            let constraint = ContactConstraint {
                normal,
                body: partner,
            };
            (v - start, constraint, given)
        })
        .collect();
    let mut report = ProjectionReport {
        constraints: Vec::with_capacity(p.len()),
        ..Default::default()
    };
    for (i, (dv, constraint, given)) in per_particle.into_iter().enumerate() {
        if !given.is_empty() {
            p.acc[i] += dv / dt;
            report.projected += 1;
        }
        report.constraints.push(constraint);
        for (b, imp) in given {
            let imp = [f64::from(imp.x), f64::from(imp.y), f64::from(imp.z)];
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

    /// Self-contact: two clusters of one body, 10 dx apart at rest (so not rest neighbours),
    /// folded until a particle of one sits 0.9 dx from a particle of the other, repel with
    /// k_n ξ (ξ = 0.1 dx) when the body's rest state is given, and pass through each other
    /// without it; two rest neighbours pushed to 0.9 dx feel no contact (the elastic force
    /// holds them).
    #[test]
    fn folded_body_repels_itself_but_not_its_rest_neighbours() {
        use crate::elastic::{
            build_rest_state_with, GradientCorrection, DEFAULT_MIN_REST_NEIGHBORS,
        };
        use crate::kernel::{Kernel, KernelKind};
        let dx = 0.01f32;
        let cluster = |x0: f32| -> Vec<Vec3A> {
            (0..27)
                .map(|k| {
                    Vec3A::new(
                        x0 + (k % 3) as f32 * dx,
                        (k / 3 % 3) as f32 * dx,
                        (k / 9) as f32 * dx,
                    )
                })
                .collect()
        };
        let rest_pos: Vec<Vec3A> = cluster(0.0).into_iter().chain(cluster(12.0 * dx)).collect();
        let n = rest_pos.len();
        let rest = build_rest_state_with(
            &rest_pos,
            &vec![(dx as f64).powi(3); n],
            &vec![1.2 * dx; n],
            Kernel::new(KernelKind::WendlandC2),
            &Periodicity::none(),
            DEFAULT_MIN_REST_NEIGHBORS,
            GradientCorrection::default(),
        )
        .expect("rest state");
        // Fold: the second cluster's first particle (27) 0.9 dx beyond the first's corner (2).
        let shift = rest_pos[2] + Vec3A::new(0.9 * dx, 0.0, 0.0) - rest_pos[27];
        let run = |pos: &[Vec3A], own: bool| -> Vec<Vec3A> {
            let mut p = ParticleArrays::default();
            for (i, &x) in pos.iter().enumerate() {
                p.push(i as u64, Phase::Elastic, 0, x, Vec3A::ZERO, 1e-3, 1.2 * dx);
                p.dynamics[i] = DynamicsKind::Free;
            }
            let nl =
                crate::neighbors::brute_force(&p.pos, &p.h, SUPPORT_RATIO, &Periodicity::none());
            let rest_index: Vec<u32> = (0..n as u32).collect();
            let rests = [Some(&rest)];
            let sc = SelfContact {
                rest_index: &rest_index,
                rest: &rests,
            };
            add_contact_accelerations(
                &mut p,
                &nl,
                &Periodicity::none(),
                &vec![1e5; n],
                &[],
                &[],
                &params(),
                1e-4,
                own.then_some(&sc),
            );
            p.acc
        };
        let folded: Vec<Vec3A> = rest_pos
            .iter()
            .enumerate()
            .map(|(i, &x)| if i >= 27 { x + shift } else { x })
            .collect();
        let acc = run(&folded, true);
        let expected = 1e5 * dx * 0.1 * dx / 1e-3;
        assert!(
            (acc[2].x + expected).abs() < 1e-3 * expected
                && (acc[27].x - expected).abs() < 1e-3 * expected,
            "folded pair: {} and {} against ∓{expected}",
            acc[2],
            acc[27]
        );
        assert!(
            run(&folded, false).iter().all(|a| *a == Vec3A::ZERO),
            "without self-contact"
        );
        // Rest neighbours 0 and 1 pushed to 0.9 dx apart: no contact.
        let mut squeezed = rest_pos.clone();
        squeezed[1].x -= 0.1 * dx;
        assert!(
            run(&squeezed, true).iter().all(|a| *a == Vec3A::ZERO),
            "rest neighbours"
        );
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
                &[],
                &params(),
                1e-4,
                None,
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

    /// Velocity-level contact: a particle 1 mm into a fixed wall particle, predicted to approach
    /// it while slipping, leaves with no approach and its slip reduced by min(μ |Δv_n|, |v_t|)
    /// (Coulomb with static stick): by μ·0.1 m/s approaching at 0.1 m/s, by μ·1 m/s at 1 m/s,
    /// to zero when the slip is below μ |Δv_n| (stick); with the wall's own μ = 0.1 (the
    /// smaller of the two surfaces') by 0.1·0.1 m/s. The impulse booked on the wall is the
    /// opposite of the particle's momentum change (to 1e-6), the constraint normal points out
    /// of the wall, and a separating particle is left alone.
    #[test]
    fn projection_removes_the_approach_with_coulomb_friction() {
        let dx = 0.01;
        let (m, dt) = (1e-3f64, 1e-4f32);
        let run_with = |v: Vec3A, friction: &[f32]| {
            let mut p = ParticleArrays::default();
            p.push(
                0,
                Phase::Boundary,
                7,
                Vec3A::ZERO,
                Vec3A::ZERO,
                1.0,
                1.2 * dx,
            );
            let x = Vec3A::new(0.0, 0.0, 0.009);
            p.push(1, Phase::Elastic, 0, x, v, m, 1.2 * dx);
            p.dynamics[1] = DynamicsKind::Free;
            let nl =
                crate::neighbors::brute_force(&p.pos, &p.h, SUPPORT_RATIO, &Periodicity::none());
            let report = project_contact_velocities(
                &mut p,
                &nl,
                &Periodicity::none(),
                &[0.0, 1e5],
                &[],
                friction,
                &params(),
                dt,
            );
            (p.vel[1] + p.acc[1] * dt, report)
        };
        let run = |v: Vec3A| run_with(v, &[]);
        let mu = DEFAULT_FRICTION;
        // Approaching slowly: slip reduced by μ |Δv_n| = 0.05 m/s.
        let (v, _) = run(Vec3A::new(1.0, 0.0, -0.1));
        assert!(v.z.abs() < 1e-6, "normal velocity after: {v}");
        assert!(
            (v.x - (1.0 - mu * 0.1)).abs() < 1e-5,
            "Coulomb slip after: {v}"
        );
        // A slip below μ |Δv_n| sticks.
        let (v, _) = run(Vec3A::new(0.01, 0.0, -0.1));
        assert!(v.x.abs() < 1e-7, "stuck slip after: {v}");
        // A smooth wall (μ = 0.1) slips by its own coefficient.
        let (v, _) = run_with(Vec3A::new(1.0, 0.0, -0.1), &[0.1, 0.5]);
        assert!((v.x - (1.0 - 0.1 * 0.1)).abs() < 1e-5, "smooth wall: {v}");
        // Approaching fast: μ |Δv_n| = 0.5 m/s of the 1 m/s slip.
        let (v, report) = run(Vec3A::new(1.0, 0.0, -1.0));
        assert!(v.z.abs() < 1e-5, "normal velocity after: {v}");
        assert!((v.x - (1.0 - mu)).abs() < 1e-5, "slip after: {v}");
        assert_eq!(report.projected, 1);
        assert_eq!(report.constraints[1].normal, Vec3A::Z);
        assert_eq!(report.constraints[1].body, 7);
        let (b, imp) = report.impulses[0];
        assert_eq!(b, 7);
        let dp = [(v.x - 1.0) as f64 * m, 0.0, (v.z + 1.0) as f64 * m];
        for k in 0..3 {
            assert!(
                (imp[k] + dp[k]).abs() < 1e-6 * m,
                "impulse {imp:?} against {dp:?}"
            );
        }
        let away = Vec3A::new(0.3, 0.0, 0.5);
        let (v, report) = run(away);
        assert_eq!((v, report.projected), (away, 0));
        assert!(report.impulses.is_empty());
    }

    /// A lattice wall is flat to the projection: a particle touching a two-layer wall beside
    /// the top of the particle it touches and sliding towards that top at 1 m/s, approaching
    /// at 0.1 m/s, without friction, loses its approach and keeps its slip to 1 % (the
    /// smoothed normal over a 5 × 5 patch tilts by 2e-3), where the pair normal (tilted by
    /// 18°) would have taken 0.13 m/s of slip and thrown it up at 0.29 m/s.
    #[test]
    fn projection_sees_a_lattice_wall_flat() {
        let dx = 0.01f32;
        let mut p = ParticleArrays::default();
        let mut id = 0;
        for layer in 0..2 {
            for a in -2..=2 {
                for b in -2..=2 {
                    let x = Vec3A::new(a as f32, b as f32, -(layer as f32)) * dx;
                    p.push(id, Phase::Boundary, 7, x, Vec3A::ZERO, 1.0, 1.2 * dx);
                    id += 1;
                }
            }
        }
        let v = Vec3A::new(1.0, 0.0, -0.1);
        let x = Vec3A::new(-0.3 * dx, 0.0, 0.9 * dx);
        p.push(id, Phase::Elastic, 0, x, v, 1e-3, 1.2 * dx);
        let i = p.len() - 1;
        p.dynamics[i] = DynamicsKind::Free;
        let nl = crate::neighbors::brute_force(&p.pos, &p.h, SUPPORT_RATIO, &Periodicity::none());
        let mut modulus = vec![0.0; p.len()];
        modulus[i] = 1e5;
        let params = ContactParams {
            friction: 0.0,
            ..params()
        };
        let dt = 1e-4;
        let report = project_contact_velocities(
            &mut p,
            &nl,
            &Periodicity::none(),
            &modulus,
            &[],
            &[],
            &params,
            dt,
        );
        let after = p.vel[i] + p.acc[i] * dt;
        assert!(
            (after - Vec3A::new(1.0, 0.0, 0.0)).length() < 1e-2,
            "after: {after}"
        );
        assert!((report.constraints[i].normal - Vec3A::Z).length() < 1e-2);
    }

    /// Separating fast: the dashpot may not pull (no adhesion).
    #[test]
    fn no_adhesion() {
        let d = Vec3A::new(0.0, 0.0, 0.0099);
        let f = pair_force(&params(), d, Vec3A::new(0.0, 0.0, 50.0), 2e3, 1e-3);
        assert!(f.z >= 0.0);
    }
}
