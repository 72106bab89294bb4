//! The last line of wall impermeability: no fluid particle's centre ever enters a solid, and no
//! free body particle's centre enters a wall or scripted solid of another body.
//!
//! The first line is the wall pressure of the fluid pass ([AHA12] extrapolated pressure on
//! [AIS12] wall volumes). It is a force, so nothing bounds how far one substep carries a particle
//! into the wall: it stops a particle only if the pressure's work over the remaining distance
//! exceeds the particle's kinetic energy, which fails for fast impacts, for particles pressed
//! by a crowd behind them, and for particles whose smoothing length is smaller than the walls'
//! (absorption remnants with a shrunk h see the wall through a shorter, weaker kernel).
//!
//! This pass is purely kinematic and cannot lose. The solids (walls, porous, elastic, cloth and
//! rigid particles) define a smooth colour field φ(x) = Σ_b V_b W(x − x_b, h_b) (their [AIS12]
//! volumes, so it does not depend on how densely a wall is sampled), and no fluid centre may
//! reach φ = [`WALL_GUARD_LEVEL`], a level set that lies on the wall's surface (dx/2 outside the
//! first layer), is flat along it to 2 % (no bumps between particles to trip over or climb, which
//! an exclusion sphere per particle has) and closes even a single layer.
//!
//! For each fluid particle, the motion of this substep (from the position saved before the drift
//! to the position after the drift and any shifting) is sampled every dx/4 for φ, in each solid's
//! own frame (the solids may move), and the first crossing is located by bisection (continuous
//! collision detection). At the contact the particle stops, the normal part of its velocity
//! relative to the solids (normal −∇φ/|∇φ|) is removed when it points inward, the tangential
//! part is kept and the rest of the motion slides along the surface (the collision response of
//! Bell, Yu & Mucha 2005 with zero restitution); the impulse taken from the particle is booked to
//! the solids' bodies in proportion to their share of φ, so the momentum of fluid plus bodies is
//! conserved. A particle found inside at the end (placed there from outside the pipeline, or
//! reached by a solid that moved) is pushed out by Newton steps along −∇φ.
//!
//! The sweep uses the substep's neighbour list, which holds every pair within 2 max(h_i, h_b) of
//! the positions before the drift; a motion longer than `reach` (2 h minus a spacing) could leave
//! it, so a displacement longer than that is shortened to `reach` (counted; the CFL step keeps
//! motions below 0.4 h, so this only acts when a step is far beyond the CFL condition).
//!
//! Citation keys: [BYM05] Bell, Yu & Mucha 2005, *Particle-based simulation of granular
//! materials* (SCA), §4 (collision response); [AHA12] Adami, Hu & Adams 2012; [AIS12] Akinci et
//! al. 2012.

use crate::kernel::Kernel;
use crate::neighbors::NeighborList;
use crate::periodic::Periodicity;
use crate::phase::{DynamicsKind, Phase};
use crate::state::ParticleArrays;
use glam::Vec3A;
use rayon::prelude::*;

/// Level of the solids' colour field φ(x) = Σ_b V_b W(x − x_b, h_b) that fluid centres may not
/// reach (dimensionless; φ = 1 deep inside a solid of lattice volumes, 0 far from it). On a
/// lattice wall at h = 1.2 dx (Wendland C2) φ = 0.45 lies 0.46–0.50 dx above the first layer's
/// centres for one layer and 0.52–0.55 dx for three (across the surface it varies by 2 %, so the
/// barrier is flat), i.e. on the wall's surface; φ at the rest distance of fluid (1 dx) is 0.19,
/// so resting fluid is never touched, and inside one layer φ ≥ 0.6 > 0.45, so a single layer is
/// closed.
pub const WALL_GUARD_LEVEL: f32 = 0.45;

/// Longest step between samples of φ along a motion, as a fraction of dx (dimensionless): the
/// band where one layer's φ exceeds the level is 0.9 dx wide, so no crossing hides between two
/// samples.
const SAMPLE_STEP_RATIO: f32 = 0.25;

/// Bisection steps that locate the contact between two samples (2⁻¹⁰ of a sample step).
const BISECTIONS: u32 = 10;

/// Most Newton push-outs for a particle found inside (φ ≥ level) at the end of a pass.
const MAX_PUSHES: usize = 4;

/// Relative margin below the level that a push-out aims for (dimensionless).
const PUSH_MARGIN: f32 = 0.02;

/// What the guard did in one pass.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GuardReport {
    /// Fluid particles stopped on the solids' surface by the sweep.
    pub hits: u64,
    /// Fluid particles found inside (placed there from outside, or reached by a moving solid)
    /// and pushed out along the field's gradient.
    pub pushed_out: u64,
    /// Displacements shortened to the neighbour list's reach.
    pub clamped: u64,
    /// Momentum given to each body by the corrections (kg·m/s), `(body index, impulse)`;
    /// solids without a body are booked under [`crate::state::NO_BODY`].
    pub impulses: Vec<(u32, [f64; 3])>,
    /// Position corrections of free body particles, `(slot, x_guarded − x_drifted)` (m): the
    /// part of their motion that their velocity did not make. A skeleton whose volume is
    /// integrated from velocities adds it (`consolidation::add_displacement_volume`).
    pub body_shifts: Vec<(u32, Vec3A)>,
}

/// One particle's correction.
struct Correction {
    slot: usize,
    pos: Vec3A,
    /// x − x_drifted (m), before wrapping.
    shift: Vec3A,
    vel: Vec3A,
    hit: bool,
    pushes: u32,
    clamped: bool,
    impulses: Vec<(u32, Vec3A)>,
}

/// The solids' colour field at `x` from the solid neighbours `list` of one particle: (φ, ∇φ,
/// Σ V W v_b) with the solids at `pos`.
#[expect(clippy::too_many_arguments, reason = "the packed arrays a field reads")]
#[inline]
fn field(
    x: Vec3A,
    list: &[u32],
    pos: &[Vec3A],
    vel: &[Vec3A],
    h: &[f32],
    vol: &[f32],
    obstacle: impl Fn(usize) -> bool,
    kernel: Kernel,
    per: &Periodicity,
) -> (f32, Vec3A, Vec3A) {
    let (mut phi, mut grad, mut vw) = (0.0f32, Vec3A::ZERO, Vec3A::ZERO);
    for &j in list {
        let j = j as usize;
        if !obstacle(j) {
            continue;
        }
        let d = per.delta(x, pos[j]);
        let r = d.length();
        let w = vol[j] * kernel.w(r, h[j]);
        phi += w;
        vw += vel[j] * w;
        grad += kernel.grad(d, r, h[j]) * vol[j];
    }
    (phi, grad, vw)
}

/// Applies the guard to every fluid particle of `p` (module doc): `prev` holds every
/// particle's position before this substep's drift, `level` the barrier level of φ
/// ([`WALL_GUARD_LEVEL`]), `dx` the spacing (m), `reach` the longest displacement the neighbour
/// list covers (m). Solid volumes (`p.volume`) must be those of this substep. Solids are not
/// moved.
#[expect(
    clippy::too_many_arguments,
    reason = "state, list and the guard's parameters"
)]
pub fn guard_fluid(
    p: &mut ParticleArrays,
    kernel: Kernel,
    prev: &[Vec3A],
    nl: &NeighborList,
    per: &Periodicity,
    level: f32,
    dx: f32,
    reach: f32,
) -> GuardReport {
    let n = p.len();
    debug_assert_eq!(prev.len(), n);
    let guard = Guard {
        pos: &p.pos,
        vel: &p.vel,
        phase: &p.phase,
        mass: &p.mass,
        body: &p.body,
        h: &p.h,
        vol: &p.volume,
        dynamics: &p.dynamics,
        prev,
        nl,
        per,
        kernel,
        level,
        dx,
        reach,
    };
    let fixes: Vec<Correction> = (0..n)
        .into_par_iter()
        .filter_map(|i| guard.correct(i))
        .collect();
    let mut report = GuardReport::default();
    for f in fixes {
        if p.phase[f.slot] != Phase::Fluid {
            report.body_shifts.push((f.slot as u32, f.shift));
        }
        p.pos[f.slot] = f.pos;
        p.vel[f.slot] = f.vel;
        report.hits += u64::from(f.hit);
        report.pushed_out += u64::from(f.pushes > 0);
        report.clamped += u64::from(f.clamped);
        for (b, imp) in f.impulses {
            let imp = [imp.x as f64, imp.y as f64, imp.z as f64];
            match report.impulses.iter_mut().find(|(k, _)| *k == b) {
                Some((_, acc)) => (0..3).for_each(|k| acc[k] += imp[k]),
                None => report.impulses.push((b, imp)),
            }
        }
    }
    report
}

/// What the guard reads in one pass: the packed arrays before the correction, the
/// positions before the drift, the list and the guard's parameters ([`guard_fluid`]).
struct Guard<'a> {
    pos: &'a [Vec3A],
    vel: &'a [Vec3A],
    phase: &'a [Phase],
    mass: &'a [f64],
    body: &'a [u32],
    h: &'a [f32],
    vol: &'a [f32],
    dynamics: &'a [DynamicsKind],
    prev: &'a [Vec3A],
    nl: &'a NeighborList,
    per: &'a Periodicity,
    kernel: Kernel,
    level: f32,
    dx: f32,
    reach: f32,
}

/// One guarded particle's motion over the substep.
struct Motion<'a> {
    /// Slot.
    i: usize,
    /// A fluid particle (else a free body particle).
    fluid: bool,
    /// Its neighbour row.
    list: &'a [u32],
    /// Displacement x − x⁰ (m), shortened to the list's reach.
    step: Vec3A,
}

impl Guard<'_> {
    /// Whether solid `j` is an obstacle to `m`'s particle. A fluid particle is kept out of
    /// every solid; a free body particle out of the walls and scripted solids of other
    /// bodies (its own body and other free bodies are its contact forces' business).
    #[inline]
    fn obstacle(&self, m: &Motion, j: usize) -> bool {
        self.phase[j].is_solid()
            && (m.fluid
                || (self.dynamics[j] != DynamicsKind::Free && self.body[j] != self.body[m.i]))
    }

    /// The correction of particle `i`, or None when its motion stays clear of the solids.
    fn correct(&self, i: usize) -> Option<Correction> {
        let (pos, prev, per) = (self.pos, self.prev, self.per);
        let fluid = self.phase[i] == Phase::Fluid;
        let free_body = self.phase[i].is_solid() && self.dynamics[i] == DynamicsKind::Free;
        if !(fluid || free_body) {
            return None;
        }
        let mut step = per.delta(pos[i], prev[i]);
        let mut clamped = false;
        let len = step.length();
        if len > self.reach {
            step *= self.reach / len;
            clamped = true;
        }
        let m = Motion {
            i,
            fluid,
            list: self.nl.of(i),
            step,
        };
        let sweep = self.sweep(&m)?;
        if sweep.phi_upper < self.level && !clamped {
            return None;
        }
        let samples = ((sweep.longest / (SAMPLE_STEP_RATIO * self.dx)).ceil() as u32).clamp(1, 64);
        let contact = self.first_contact(&m, samples);
        let mut x = prev[i] + step;
        let mut v = self.vel[i];
        let mut impulses: Vec<(u32, Vec3A)> = Vec::new();
        let hit = contact.is_some();
        if let Some(s) = contact {
            // Stop at the contact (riding with the solids for the rest of the substep),
            // then slide the rest of the motion along the surface if that stays outside.
            x = prev[i] + step * s + sweep.wall_shift * (1.0 - s);
            let nrm = self.respond(&m, &mut v, x, &mut impulses);
            let rest = (step - sweep.wall_shift) * (1.0 - s);
            let slide = x + (rest - nrm * rest.dot(nrm));
            if self.at(&m, slide).0 < self.level {
                x = slide;
            }
        }
        let pushes = self.push_out(&m, &mut x);
        if pushes > 0 {
            self.respond(&m, &mut v, x, &mut impulses);
        }
        if !hit && pushes == 0 && !clamped {
            return None;
        }
        Some(Correction {
            slot: i,
            pos: per.wrap(x),
            shift: x - (prev[i] + per.delta(pos[i], prev[i])),
            vel: v,
            hit,
            pushes,
            clamped,
            impulses,
        })
    }

    /// One pass over the obstacles of `m` (None: it has none): an upper bound of φ over the
    /// whole motion (each solid at its closest possible distance |d0| − |dd|; W decreases
    /// with r), the longest relative motion, and the solids' W-weighted mean displacement.
    /// Below the level, nothing is to be done: the common case (fluid at rest or in the
    /// bulk) costs this one pass.
    fn sweep(&self, m: &Motion) -> Option<Sweep> {
        let (pos, prev, per, vol, h) = (self.pos, self.prev, self.per, self.vol, self.h);
        let mut any_solid = false;
        let mut longest = m.step.length();
        let mut wall_shift = Vec3A::ZERO;
        let mut wall_w = 0.0f32;
        let mut phi_upper = 0.0f32;
        for &j in m.list {
            let j = j as usize;
            if self.obstacle(m, j) {
                any_solid = true;
                let dj = per.delta(pos[j], prev[j]);
                let dd = m.step - dj;
                longest = longest.max(dd.length());
                let r0 = per.delta(prev[m.i], prev[j]).length();
                let w = vol[j] * self.kernel.w(r0, h[j]);
                phi_upper += vol[j] * self.kernel.w((r0 - dd.length()).max(0.0), h[j]);
                wall_shift += dj * w;
                wall_w += w;
            }
        }
        if !any_solid {
            return None;
        }
        let wall_shift = if wall_w > 0.0 {
            wall_shift / wall_w
        } else {
            Vec3A::ZERO
        };
        Some(Sweep {
            longest,
            wall_shift,
            phi_upper,
        })
    }

    /// φ along the motion, in each solid's own frame (solids may move), at fraction `s`:
    /// φ(s) = Σ_b V_b W(d0_b + s dd_b), d0_b = x_i⁰ − x_b⁰, dd_b = Δx_i − Δx_b.
    fn phi_path(&self, m: &Motion, s: f32) -> f32 {
        let (pos, prev, per) = (self.pos, self.prev, self.per);
        let mut phi = 0.0;
        for &j in m.list {
            let j = j as usize;
            if self.obstacle(m, j) {
                let d0 = per.delta(prev[m.i], prev[j]);
                let dd = m.step - per.delta(pos[j], prev[j]);
                phi += self.vol[j] * self.kernel.w((d0 + dd * s).length(), self.h[j]);
            }
        }
        phi
    }

    /// The fraction of the motion at which φ first reaches the level (`samples` even
    /// samples, then bisection), None when it starts inside or never reaches it.
    fn first_contact(&self, m: &Motion, samples: u32) -> Option<f32> {
        if self.phi_path(m, 0.0) >= self.level {
            return None;
        }
        let mut lo = 0.0f32;
        for k in 1..=samples {
            let s = k as f32 / samples as f32;
            if self.phi_path(m, s) >= self.level {
                let mut hi = s;
                for _ in 0..BISECTIONS {
                    let mid = 0.5 * (lo + hi);
                    if self.phi_path(m, mid) >= self.level {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                return Some(lo);
            }
            lo = s;
        }
        None
    }

    /// The obstacles' field of `m` at `x` ([`field`]).
    fn at(&self, m: &Motion, x: Vec3A) -> (f32, Vec3A, Vec3A) {
        field(
            x,
            m.list,
            self.pos,
            self.vel,
            self.h,
            self.vol,
            |j| self.obstacle(m, j),
            self.kernel,
            self.per,
        )
    }

    /// Zero-restitution response of the velocity `v` at `x` along the field's normal
    /// −∇φ/|∇φ|, relative to the solids' local velocity; the impulse goes to the bodies in
    /// proportion to their share of φ (into `impulses`). Returns the normal (zero: none).
    fn respond(
        &self,
        m: &Motion,
        v: &mut Vec3A,
        x: Vec3A,
        impulses: &mut Vec<(u32, Vec3A)>,
    ) -> Vec3A {
        let (phi, grad, vw) = self.at(m, x);
        let Some(nrm) = (-grad).try_normalize() else {
            return Vec3A::ZERO;
        };
        if phi <= 0.0 {
            return nrm;
        }
        let vn = (*v - vw / phi).dot(nrm);
        if vn < 0.0 {
            *v -= nrm * vn;
            let imp = nrm * (self.mass[m.i] as f32 * vn);
            for &j in m.list {
                let j = j as usize;
                if !self.obstacle(m, j) {
                    continue;
                }
                let w = self.vol[j]
                    * self
                        .kernel
                        .w(self.per.delta(x, self.pos[j]).length(), self.h[j])
                    / phi;
                if w > 0.0 {
                    match impulses.iter_mut().find(|(b, _)| *b == self.body[j]) {
                        Some((_, acc)) => *acc += imp * w,
                        None => impulses.push((self.body[j], imp * w)),
                    }
                }
            }
        }
        nrm
    }

    /// Inside at the end (started inside, or a solid moved onto it): Newton steps of `x`
    /// along the gradient to just below the level. Returns the steps taken.
    fn push_out(&self, m: &Motion, x: &mut Vec3A) -> u32 {
        let mut pushes = 0u32;
        for _ in 0..MAX_PUSHES {
            let (phi, grad, _) = self.at(m, *x);
            if phi < self.level {
                break;
            }
            let g2 = grad.length_squared();
            if g2 <= 0.0 {
                break;
            }
            let target = self.level * (1.0 - PUSH_MARGIN);
            // Step along −∇φ by (φ − target)/|∇φ|, at least a small fraction of dx.
            let dist = ((phi - target) / g2.sqrt()).max(0.01 * self.dx);
            *x -= grad / g2.sqrt() * dist;
            pushes += 1;
        }
        pushes
    }
}

/// What [`Guard::sweep`] found.
struct Sweep {
    longest: f32,
    wall_shift: Vec3A,
    phi_upper: f32,
}

/// φ of the solids among `candidates` at `x` ([`WALL_GUARD_LEVEL`]), optionally leaving out the
/// solids of body `skip`.
#[expect(clippy::too_many_arguments, reason = "the packed arrays a field reads")]
pub fn solid_field(
    x: Vec3A,
    candidates: &[u32],
    pos: &[Vec3A],
    h: &[f32],
    vol: &[f32],
    phase: &[Phase],
    body: &[u32],
    skip: Option<u32>,
    kernel: Kernel,
    per: &Periodicity,
) -> f32 {
    candidates
        .iter()
        .map(|&j| j as usize)
        .filter(|&j| phase[j].is_solid() && skip.is_none_or(|b| body[j] != b))
        .map(|j| vol[j] * kernel.w(per.delta(x, pos[j]).length(), h[j]))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbors::brute_force;
    use crate::sampling::fill_box;

    /// `layers` lattice layers of wall below z = 0 (surface at z = 0, first layer at −dx/2),
    /// 9 × 9 wide, with lattice volumes, and one fluid particle at `x` moving at `v`.
    fn wall_and_fluid(dx: f32, layers: u32, x: Vec3A, v: Vec3A) -> (ParticleArrays, Vec<Vec3A>) {
        let kernel = Kernel::default();
        let vol = 1.0 / kernel.lattice_sum(1.2 * dx, dx);
        let mut p = ParticleArrays::default();
        let wall = fill_box(
            Vec3A::new(-4.5 * dx, -4.5 * dx, -(layers as f32) * dx),
            Vec3A::new(4.5 * dx, 4.5 * dx, 0.0),
            dx,
        );
        for (k, w) in wall.iter().enumerate() {
            p.push(k as u64, Phase::Boundary, 0, *w, Vec3A::ZERO, 1.0, 1.2 * dx);
        }
        p.volume.iter_mut().for_each(|v| *v = vol);
        p.push(
            999,
            Phase::Fluid,
            crate::state::NO_BODY,
            x,
            v,
            0.5,
            1.2 * dx,
        );
        let prev = p.pos.clone();
        (p, prev)
    }

    fn run(p: &mut ParticleArrays, prev: &[Vec3A], dx: f32) -> GuardReport {
        // The list holds the pairs of the positions before the drift.
        let nl = brute_force(prev, &p.h, 2.0, &Periodicity::none());
        let reach = 2.4 * dx - dx;
        guard_fluid(
            p,
            Kernel::default(),
            prev,
            &nl,
            &Periodicity::none(),
            WALL_GUARD_LEVEL,
            dx,
            reach,
        )
    }

    /// A particle thrown straight at one or three wall layers, at 1 to 1000 m/s, over a wall
    /// particle or over the gap between four, stops on the surface: its centre stays above the
    /// first layer's plane by at least 0.4 dx (docs/validation.md's rule allows 0), no inward normal
    /// velocity is left (0.5 %), the tangential velocity is kept (25 %: the normal tilts), and the impulse it lost is
    /// booked to the wall's body.
    #[test]
    fn a_fast_particle_never_crosses_one_or_three_wall_layers() {
        let dx = 0.01;
        for layers in [1, 3] {
            for speed in [1.0f32, 10.0, 100.0, 1000.0] {
                for offset in [Vec3A::ZERO, Vec3A::new(0.5 * dx, 0.5 * dx, 0.0)] {
                    let x0 = Vec3A::new(0.0, 0.0, 0.8 * dx) + offset;
                    let v = Vec3A::new(0.1 * speed, 0.0, -speed);
                    let (mut p, prev) = wall_and_fluid(dx, layers, x0, v);
                    let i = p.len() - 1;
                    // A motion as long as the list's reach allows (1.4 dx): the whole layer.
                    let dt = 1.4 * dx / v.length();
                    p.pos[i] += v * dt;
                    let rep = run(&mut p, &prev, dx);
                    let case = format!("{layers} layers, {speed} m/s, offset {offset}");
                    assert_eq!(rep.hits, 1, "{case}: {rep:?}");
                    let z = p.pos[i].z + 0.5 * dx;
                    assert!(z >= 0.4 * dx, "{case}: centre {z} above the first layer");
                    // The field's normal tilts by up to ~0.02 rad across the lattice, so up to
                    // 2 % of the normal speed turns tangential; the speed never grows.
                    assert!(
                        p.vel[i].z >= -5e-3 * speed,
                        "{case}: inward velocity {}",
                        p.vel[i]
                    );
                    assert!(
                        p.vel[i].length() <= v.length() * (1.0 + 1e-6),
                        "{case}: faster"
                    );
                    let vt = p.vel[i].x / (0.1 * speed);
                    assert!((vt - 1.0).abs() < 0.25, "{case}: tangential {}", p.vel[i]);
                    let imp = rep.impulses[0].1;
                    let taken = 0.5 * (v - p.vel[i]);
                    assert!(
                        (imp[2] - taken.z as f64).abs() < 1e-5 * speed as f64,
                        "{case}: impulse {imp:?} vs {taken}"
                    );
                }
            }
        }
    }

    /// A particle placed inside a wall is pushed out to the barrier (φ below the level).
    #[test]
    fn a_particle_inside_a_wall_is_pushed_out() {
        let dx = 0.01;
        let (mut p, prev) =
            wall_and_fluid(dx, 3, Vec3A::new(0.1 * dx, 0.0, -0.3 * dx), Vec3A::ZERO);
        let rep = run(&mut p, &prev, dx);
        let i = p.len() - 1;
        assert_eq!(rep.pushed_out, 1);
        assert!(p.pos[i].z > 0.0, "pushed above the surface: {}", p.pos[i]);
    }

    /// Fluid at rest one spacing from a wall (its lattice position) is never touched, whatever
    /// its motion along the wall.
    #[test]
    fn fluid_at_rest_beside_a_wall_is_untouched() {
        let dx = 0.01;
        let (mut p, prev) = wall_and_fluid(dx, 3, Vec3A::new(0.0, 0.0, 0.5 * dx), Vec3A::X);
        let i = p.len() - 1;
        p.pos[i] += Vec3A::new(0.3 * dx, 0.0, -0.1 * dx);
        let before = (p.pos[i], p.vel[i]);
        let rep = run(&mut p, &prev, dx);
        assert_eq!(rep, GuardReport::default());
        assert_eq!((p.pos[i], p.vel[i]), before);
    }
}
