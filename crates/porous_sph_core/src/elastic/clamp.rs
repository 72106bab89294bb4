//! A clamp that imposes its face: the fixed (clamped) particles of an elastic body near the
//! free ones act as ghosts whose displacement is the odd reflection of the free field across
//! the clamp's face, u(X_g) = −u(X_m) with X_m the mirror of X_g.
//!
//! Why: held at zero displacement, the clamped particles are not the continuation of the
//! body's field, so the SPH deformation gradient of the particles near the face averages the
//! strain's jump there, and the fixed particles' own stresses (from their free neighbours'
//! displacement) make the clamp compliant. Measured on the T5 beam
//! (`tests/elastic_cantilever.rs`): the clamp acted 0.81 and 0.72 particle spacings behind its
//! face at 4 and 8 particles across, +16.6 % and +6.5 % on the tip's sag. The odd reflection
//! of a field that vanishes on the face is continuous with a continuous gradient across it
//! (the reflected gradient equals the free one on the face), so the particles on both sides
//! see a smooth field that is zero at the face: the Dirichlet condition of a clamp, imposed
//! the way ghost particles impose Dirichlet values in SPH (Libersky et al. 1993's ghost
//! particles for solids; Morris, Fox & Zhu 1997 mirror the velocity the same way for a
//! no-slip wall).
//!
//! The face is found from the particles alone (any clamp shape, no plane to give): each
//! clamped particle with a free rest neighbour puts a face point halfway to its nearest free
//! neighbour, with the direction to it as the face normal; every clamped particle within two
//! kernel supports of the face (the depth at which it can still reach a free particle's
//! stress) mirrors across its nearest face point. The displacement at the mirror point is
//! the free particle there (on a lattice whose face lies between particle layers) or a linear
//! moving-least-squares fit over the free particles around it (first-order consistent: exact
//! for an affine field). A clamped particle whose mirror point is not covered by the body
//! (kernel coverage below [`MIN_COVERAGE`]) keeps its rest position.

use super::rest::{rest_neighbors, RestState};
use crate::kernel::SUPPORT_RATIO;
use crate::periodic::Periodicity;
use glam::{DMat4, DVec4, Vec3A};
use rayon::prelude::*;

/// A free particle closer than this fraction of its smoothing length to a mirror point is
/// the mirror point's value (dimensionless).
pub const NODE_TOLERANCE: f32 = 1e-3;

/// Relative tolerance within which two rest distances are the same (dimensionless).
const TIE_TOLERANCE: f32 = 1e-3;

/// Least kernel coverage Σ_j V_j W(X_m − X_j) of a mirror point by free particles
/// (dimensionless; 1 in the bulk, about 0.5 on a flat free surface) for a clamped particle to
/// mirror it.
pub const MIN_COVERAGE: f64 = 0.5;

/// Smallest determinant of the linear fit's moment matrix, normalised by the kernel sum and
/// the smoothing length, below which the fit falls back to Shepard's constant one
/// (dimensionless).
const MIN_FIT_CONDITION: f64 = 1e-6;

/// The ghost displacements of one body's clamp: for each mirrored clamped particle, the free
/// particles and weights whose displacement it reflects.
#[derive(Debug, Clone, Default)]
pub struct ClampMirror {
    /// Clamp flag of every particle of the body (empty when the body has no clamp).
    clamped: Vec<bool>,
    /// Index of each mirrored clamped particle.
    ghost: Vec<u32>,
    /// Its rest position (m).
    ghost_rest: Vec<Vec3A>,
    /// CSR offsets into the source arrays, length ghosts + 1.
    offsets: Vec<u32>,
    /// Free particle of each source.
    source: Vec<u32>,
    /// The source's rest position (m).
    source_rest: Vec<Vec3A>,
    /// Its weight in the displacement at the mirror point (dimensionless; the weights of a
    /// ghost sum to 1).
    weight: Vec<f32>,
}

impl ClampMirror {
    /// The mirror of the particles flagged `clamped` of the body at rest positions
    /// `rest_pos` (m) with rest state `rest` (its neighbours, smoothing lengths, kernel and
    /// seams). Empty when no particle is clamped or none is free.
    pub fn build(rest: &RestState, rest_pos: &[Vec3A], clamped: &[bool]) -> Self {
        let n = rest.len();
        assert_eq!(rest_pos.len(), n, "one rest position per particle");
        assert_eq!(clamped.len(), n, "one clamp flag per particle");
        let per = &rest.periodic;
        // Face points and normals: halfway from a clamped particle to its nearest free one,
        // across pairs that are also the free particle's nearest clamped one (a clamped
        // particle a layer deeper reaches free ones too, and would put the face too deep).
        let nearest = |i: usize, want_clamped: bool| {
            rest.range(i)
                .filter(|&k| clamped[rest.neighbors[k] as usize] == want_clamped)
                .map(|k| rest.rest_offset[k].length())
                .fold(f32::INFINITY, f32::min)
        };
        let free_gap: Vec<f32> = (0..n)
            .map(|f| {
                if clamped[f] {
                    f32::INFINITY
                } else {
                    nearest(f, true)
                }
            })
            .collect();
        let face: Vec<(Vec3A, Vec3A)> = (0..n)
            .filter(|&g| clamped[g])
            .filter_map(|g| {
                rest.range(g)
                    .filter(|&k| {
                        let f = rest.neighbors[k] as usize;
                        !clamped[f]
                            && rest.rest_offset[k].length() <= free_gap[f] * (1.0 + TIE_TOLERANCE)
                    })
                    .map(|k| rest.rest_offset[k])
                    .min_by(|a, b| a.length_squared().total_cmp(&b.length_squared()))
                    .map(|off| (rest_pos[g] + 0.5 * off, off.normalize()))
            })
            .collect();
        if face.is_empty() {
            return Self {
                clamped: clamped.to_vec(),
                offsets: vec![0],
                ..Self::default()
            };
        }
        // Mirror points of the clamped particles within two supports of the face.
        let mirrors: Vec<(u32, Vec3A)> = (0..n)
            .into_par_iter()
            .filter(|&g| clamped[g])
            .filter_map(|g| {
                let x = rest_pos[g];
                let (p, nrm) = face.iter().min_by(|a, b| {
                    per.delta(a.0, x)
                        .length_squared()
                        .total_cmp(&per.delta(b.0, x).length_squared())
                })?;
                let depth = per.delta(*p, x).dot(*nrm);
                let reach = 2.0 * SUPPORT_RATIO * rest.h[g];
                (depth > 0.0 && depth <= reach)
                    .then(|| (g as u32, per.wrap(x + 2.0 * depth * *nrm)))
            })
            .collect();
        // Free particles around each mirror point: one neighbour search over both sets.
        let free: Vec<u32> = (0..n as u32).filter(|&i| !clamped[i as usize]).collect();
        let mut pts: Vec<Vec3A> = free.iter().map(|&i| rest_pos[i as usize]).collect();
        let mut hs: Vec<f32> = free.iter().map(|&i| rest.h[i as usize]).collect();
        pts.extend(mirrors.iter().map(|m| m.1));
        hs.extend(mirrors.iter().map(|m| rest.h[m.0 as usize]));
        let (nbrs, _) = rest_neighbors(&pts, &hs, per);
        let nf = free.len();
        let fits: Vec<Option<Vec<(u32, f32)>>> = mirrors
            .par_iter()
            .enumerate()
            .map(|(m, &(_, xm))| {
                let around: Vec<(u32, Vec3A)> = nbrs[nf + m]
                    .iter()
                    .filter(|&&k| (k as usize) < nf)
                    .map(|&k| {
                        let i = free[k as usize];
                        (i, per.delta(rest_pos[i as usize], xm))
                    })
                    .collect();
                fit_at(rest, &around)
            })
            .collect();
        let mut out = Self {
            clamped: clamped.to_vec(),
            offsets: vec![0],
            ..Self::default()
        };
        for (&(g, _), fit) in mirrors.iter().zip(fits) {
            let Some(sources) = fit else { continue };
            out.ghost.push(g);
            out.ghost_rest.push(rest_pos[g as usize]);
            for (i, w) in sources {
                out.source.push(i);
                out.source_rest.push(rest_pos[i as usize]);
                out.weight.push(w);
            }
            out.offsets.push(out.source.len() as u32);
        }
        out
    }

    /// Number of mirrored clamped particles.
    pub fn len(&self) -> usize {
        self.ghost.len()
    }

    /// True when no clamped particle is mirrored.
    pub fn is_empty(&self) -> bool {
        self.ghost.is_empty()
    }

    /// Writes the clamp flags (one per particle) into `out`, as the force pass's rigid mask.
    pub fn rigid_flags(&self, out: &mut Vec<bool>) {
        out.clear();
        out.extend_from_slice(&self.clamped);
    }

    /// Moves each ghost's force f_g (N) to the free particles it reflects: f_s −= w_s f_g
    /// (the chain rule of x_g = X_g − Σ_s w_s (x_s − X_s)). The ghost keeps its force (the
    /// clamp's reaction).
    pub fn transfer(&self, forces: &mut [Vec3A]) {
        for (k, &g) in self.ghost.iter().enumerate() {
            let f = forces[g as usize];
            for s in self.offsets[k] as usize..self.offsets[k + 1] as usize {
                forces[self.source[s] as usize] -= self.weight[s] * f;
            }
        }
    }

    /// Writes the ghosts' positions X_g − u(X_m) (m) into `pos` and velocities −v(X_m)
    /// (m/s) into `vel` (when not empty) from the free particles' current values there.
    /// Indices are the rest state's.
    pub fn apply(&self, periodic: &Periodicity, pos: &mut [Vec3A], vel: &mut [Vec3A]) {
        for (k, &g) in self.ghost.iter().enumerate() {
            let r = self.offsets[k] as usize..self.offsets[k + 1] as usize;
            let (mut u, mut v) = (Vec3A::ZERO, Vec3A::ZERO);
            for s in r {
                let i = self.source[s] as usize;
                u += self.weight[s] * periodic.delta(pos[i], self.source_rest[s]);
                if !vel.is_empty() {
                    v += self.weight[s] * vel[i];
                }
            }
            pos[g as usize] = periodic.wrap(self.ghost_rest[k] - u);
            if !vel.is_empty() {
                vel[g as usize] = -v;
            }
        }
    }
}

/// The weights of the displacement at a mirror point from the free particles `around` it
/// (index, rest offset from the mirror point): the free particle at the point if there is
/// one, else a linear moving-least-squares fit with the kernel as weight; `None` when the
/// body does not cover the point.
fn fit_at(rest: &RestState, around: &[(u32, Vec3A)]) -> Option<Vec<(u32, f32)>> {
    if let Some(&(i, _)) = around
        .iter()
        .find(|(i, d)| d.length() < NODE_TOLERANCE * rest.h[*i as usize])
    {
        return Some(vec![(i, 1.0)]);
    }
    let w: Vec<f64> = around
        .iter()
        .map(|&(i, d)| f64::from(rest.kernel.w(d.length(), rest.h[i as usize])))
        .collect();
    let coverage: f64 = around
        .iter()
        .zip(&w)
        .map(|(&(i, _), &w)| rest.volume[i as usize] * w)
        .sum();
    if coverage < MIN_COVERAGE {
        return None;
    }
    let sum: f64 = w.iter().sum();
    // Offsets in units of the smoothing length keep the moment matrix of order one.
    let h = f64::from(rest.h[around[0].0 as usize]);
    let basis = |d: Vec3A| {
        let d = d.as_dvec3() / h;
        DVec4::new(1.0, d.x, d.y, d.z)
    };
    let mut a = DMat4::ZERO;
    for (&(_, d), &w) in around.iter().zip(&w) {
        let p = basis(d);
        a += DMat4::from_cols(p * p.x, p * p.y, p * p.z, p * p.w) * (w / sum);
    }
    let weights: Vec<f64> = if a.determinant() > MIN_FIT_CONDITION {
        // φ_j = W_j e₁ᵀ A⁻¹ p_j: reproduces constant and linear fields exactly.
        let row = a.inverse().transpose().x_axis;
        around
            .iter()
            .zip(&w)
            .map(|(&(_, d), &w)| w / sum * row.dot(basis(d)))
            .collect()
    } else {
        w.iter().map(|&w| w / sum).collect()
    };
    Some(
        around
            .iter()
            .zip(weights)
            .filter(|(_, w)| *w != 0.0)
            .map(|(&(i, _), w)| (i, w as f32))
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::elastic::rest::{build_rest_state, DEFAULT_MIN_REST_NEIGHBORS};
    use crate::kernel::{Kernel, KernelKind};

    fn block(n: [usize; 3], dx: f32, shift: f32) -> Vec<Vec3A> {
        let mut out = Vec::new();
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    out.push(Vec3A::new(i as f32 + shift, j as f32 + 0.5, k as f32 + 0.5) * dx);
                }
            }
        }
        out
    }

    /// The rest state of lattice `pos` (volumes dx³, h = 1.2 dx, Wendland C2).
    fn rest_of(pos: &[Vec3A], dx: f32) -> RestState {
        build_rest_state(
            pos,
            &vec![f64::from(dx).powi(3); pos.len()],
            &vec![1.2 * dx; pos.len()],
            Kernel::new(KernelKind::WendlandC2),
            &Periodicity::none(),
            DEFAULT_MIN_REST_NEIGHBORS,
        )
        .expect("rest state")
    }

    /// Clamped below x = 3 dx; a displacement field vanishing on the face (u = (x − x_f)·c,
    /// affine in the distance to it) is continued by the ghosts as −u(mirror), i.e. the same
    /// affine field, so every ghost lands where the field's continuation puts it. Checked
    /// with the lattice centred on the face and shifted against it.
    #[test]
    fn ghosts_continue_a_field_that_vanishes_on_the_face() {
        let dx = 0.01f32;
        for shift in [0.5f32, 0.2] {
            let pos = block([12, 6, 6], dx, shift);
            let rest = rest_of(&pos, dx);
            let clamped: Vec<bool> = pos.iter().map(|p| p.x < 3.0 * dx).collect();
            // The face lies halfway between the last clamped layer and the first free one.
            let face = (2.5 + shift) * dx;
            let mirror = ClampMirror::build(&rest, &pos, &clamped);
            assert!(!mirror.is_empty());
            let field = |p: Vec3A| Vec3A::new(0.02, -0.03, 0.01) * ((p.x - face) / dx) * dx;
            let mut cur: Vec<Vec3A> = pos
                .iter()
                .zip(&clamped)
                .map(|(&p, &c)| if c { p } else { p + field(p) })
                .collect();
            let mut vel = Vec::new();
            mirror.apply(&Periodicity::none(), &mut cur, &mut vel);
            let mut worst = 0.0f32;
            for &g in &mirror.ghost {
                let p = pos[g as usize];
                worst = worst.max((cur[g as usize] - (p + field(p))).length() / dx);
            }
            assert!(
                worst < 1e-4,
                "shift {shift}: ghost off the field's continuation by {worst} dx"
            );
        }
    }

    /// Off the lattice the fit's weights reproduce an affine field exactly (the moving
    /// least squares of degree one), at a point inside the body and at one a spacing from
    /// its free surface; a point outside the body is refused (coverage below the bound).
    #[test]
    fn fit_reproduces_affine_fields_and_refuses_uncovered_points() {
        let dx = 0.01f32;
        let pos = block([8, 8, 8], dx, 0.5);
        let rest = rest_of(&pos, dx);
        let field = |p: Vec3A| Vec3A::new(0.3 * p.x - 0.1 * p.y + 0.002, 0.2 * p.z, -0.4 * p.x);
        let support = SUPPORT_RATIO * 1.2 * dx;
        for (x, covered) in [
            (Vec3A::new(3.37, 4.21, 3.93) * dx, true),
            (Vec3A::new(3.61, 1.12, 4.48) * dx, true),
            (Vec3A::new(3.5, -1.0, 4.0) * dx, false),
        ] {
            let around: Vec<(u32, Vec3A)> = pos
                .iter()
                .enumerate()
                .filter(|(_, p)| (**p - x).length() < support)
                .map(|(i, p)| (i as u32, *p - x))
                .collect();
            let fit = fit_at(&rest, &around);
            assert_eq!(fit.is_some(), covered, "coverage at {x}");
            if let Some(w) = fit {
                let got: Vec3A = w.iter().map(|&(i, w)| w * field(pos[i as usize])).sum();
                let err = (got - field(x)).length() / (0.5 * dx);
                assert!(err < 1e-4, "fit at {x} off by {err} of the field over dx/2");
            }
        }
    }
}
