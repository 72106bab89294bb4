//! Rest neighbourhoods of an elastic body: the CSR list of rest neighbours within the kernel
//! support, rest offsets X_ij, rest volumes V0_j, kernel gradients and the Bonet–Lok
//! correction matrices, all fixed at creation (total Lagrangian SPH).
//!
//! Notation (used throughout [`crate::elastic`]): X are rest positions, x current ones,
//! X_ij = X_j − X_i, x_ij = x_j − x_i (minimum image across periodic seams, via
//! [`Periodicity::delta`]), ∇W_ij = ∇_i W(X_i − X_j) the symmetric kernel gradient with respect
//! to particle i at rest ([`Kernel::grad_sym`]).
//!
//! Bonet & Lok 1999 ([BL99], corrected kernel gradient): the SPH gradient ∇u_i ≈ Σ_j V0_j u_ij ⊗ ∇W_ij is
//! exact for linear fields once ∇W_ij is replaced by L_i ∇W_ij with
//! L_i = (Σ_j V0_j ∇W_ij ⊗ X_ij)⁻¹ (so Σ_j V0_j X_ij ⊗ L_i∇W_ij = I).

use crate::kernel::{Kernel, SUPPORT_RATIO};
use crate::neighbors::CellGrid;
use crate::periodic::Periodicity;
use glam::{DMat3, DVec3, Mat3A, Vec3A};
use std::fmt;

/// Default minimum number of rest neighbours (within the support 2h) a particle must have;
/// fewer and its correction matrix L_i is ill-conditioned or undefined (a corner particle
/// of a cubic lattice at h = 1.2 dx has 19).
pub const DEFAULT_MIN_REST_NEIGHBORS: usize = 6;

/// Smallest accepted det(M_i) / (tr(M_i)/3)³ for M_i = Σ_j V0_j ∇W_ij ⊗ X_ij
/// (dimensionless, 1 for an isotropic neighbourhood): below it L_i = M_i⁻¹ is refused as
/// singular (neighbours nearly coplanar or collinear).
pub const MIN_CORRECTION_CONDITION: f64 = 1e-4;

/// How the deformation gradient is reconstructed from the rest neighbourhood.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GradientCorrection {
    /// Bonet & Lok 1999: c_ij = V0_j L_i ∇W_ij, exact for linear (affine) fields. Near a free
    /// surface the one-sided neighbourhood evaluates a linearly varying strain at its
    /// centroid, shifted into the body, so thin bodies bend too softly: T5 period +24 %,
    /// +12 %, +7.4 % at 4, 6, 8 particles across (tests/elastic_plate.rs).
    #[default]
    Linear,
    /// Quadratic moving-least-squares fit (Liu, Jun & Zhang 1995 RKPM / Dilts 1999 MLS-SPH,
    /// complete second-order basis): per particle, the weighted fit
    /// min Σ_j V0_j W_ij (x_ij − a·p(X_ij))² over p = (X, Y, Z, X², Y², Z², XY, YZ, ZX) gives
    /// c_ij = V0_j W_ij [A_i⁻¹ p(X_ij)]_{1..3} with A_i = Σ_j V0_j W_ij p pᵀ: exact for
    /// quadratic fields, so pure bending is exact at every particle, surfaces included
    /// (T5 period +8.6 %, +5.1 %, +3.6 % at 4, 6, 8 across; what is left is mostly the
    /// particle quadrature of the bending energy, Σ V y² = (1 − 1/n²) H³/12, and shear).
    /// Costs a 9 × 9 Cholesky per particle at rest only; the passes are unchanged, but its
    /// larger coefficients raise the f32 rounding floor about 4× (1.1e-6 E dx² for a
    /// rotated 6³ block against 3e-7 E dx²). Falls back to [`GradientCorrection::Linear`]
    /// for a particle whose A_i is singular.
    Quadratic,
}

/// Smallest accepted pivot of the quadratic fit's Cholesky factorisation relative to the
/// largest diagonal entry of A_i (dimensionless); below it the particle falls back to the
/// linear correction.
pub const MIN_QUADRATIC_PIVOT: f64 = 1e-8;

/// Why a rest state could not be built.
#[derive(Debug, Clone, PartialEq)]
pub enum RestError {
    /// Two per-particle inputs have different lengths.
    LengthMismatch {
        /// Which input.
        what: &'static str,
        /// Number of positions.
        expected: usize,
        /// Its length.
        got: usize,
    },
    /// A rest volume or smoothing length is not a positive finite number.
    NonPositive {
        /// Which input.
        what: &'static str,
        /// Particle index.
        particle: usize,
        /// The value.
        value: f64,
    },
    /// A particle has fewer rest neighbours than required.
    TooFewNeighbors {
        /// Particle index.
        particle: usize,
        /// Its neighbour count.
        count: usize,
        /// The required minimum.
        min: usize,
    },
    /// The correction matrix of a particle is singular (neighbours coplanar).
    SingularCorrection {
        /// Particle index.
        particle: usize,
        /// det(M)/(tr(M)/3)³, below [`MIN_CORRECTION_CONDITION`].
        condition: f64,
    },
    /// A periodic box is too short for one image per neighbour: length ≤ 2 × support.
    PeriodicBoxTooSmall {
        /// Axis (0 = x).
        axis: usize,
        /// Box length on that axis (m).
        length: f32,
        /// Largest kernel support 2h (m).
        support: f32,
    },
}

impl fmt::Display for RestError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::LengthMismatch {
                what,
                expected,
                got,
            } => {
                write!(
                    f,
                    "elastic rest state: {what} has {got} entries, expected {expected}"
                )
            }
            Self::NonPositive {
                what,
                particle,
                value,
            } => write!(
                f,
                "elastic rest state: particle {particle} has {what} = {value} (must be > 0)"
            ),
            Self::TooFewNeighbors {
                particle,
                count,
                min,
            } => write!(
                f,
                "elastic rest state: particle {particle} has {count} rest neighbours \
                 within the kernel support, fewer than the minimum {min}"
            ),
            Self::SingularCorrection {
                particle,
                condition,
            } => write!(
                f,
                "elastic rest state: particle {particle} has a singular kernel-gradient \
                 correction (condition {condition:.3e} < {MIN_CORRECTION_CONDITION:e}; \
                 neighbours nearly coplanar)"
            ),
            Self::PeriodicBoxTooSmall {
                axis,
                length,
                support,
            } => write!(
                f,
                "elastic rest state: periodic axis {axis} is {length} m long, which must \
                 exceed twice the kernel support {support} m"
            ),
        }
    }
}

impl std::error::Error for RestError {}

/// The rest configuration of one or more elastic bodies, indexed like the position arrays
/// it was built from. Pair arrays are CSR: particle i's pairs are `offsets[i]..offsets[i+1]`.
#[derive(Debug, Clone)]
pub struct RestState {
    /// CSR offsets, length N + 1.
    pub offsets: Vec<u32>,
    /// Rest neighbour j of each pair, sorted by index within a particle.
    pub neighbors: Vec<u32>,
    /// X_ij = X_j − X_i per pair (m), minimum image.
    pub rest_offset: Vec<Vec3A>,
    /// c_ij per pair (1/m): F_i = Σ_j x_ij ⊗ c_ij. Linear: c_ij = V0_j L_i ∇W_ij;
    /// quadratic: the gradient row of the quadratic least-squares fit ([`GradientCorrection`]).
    pub coeff: Vec<Vec3A>,
    /// V0_j c_ji per pair (m²): the reverse coefficient the force pass needs
    /// (f_a = V0_a P_a s_a − Σ_j P_j V0_j c_ja).
    pub reverse_coeff: Vec<Vec3A>,
    /// Index of the reverse pair (j, i) of every pair (i, j) (the lists are symmetric).
    pub reverse_pair: Vec<u32>,
    /// V0_j W_ij / |X_ij|² per pair (1/m²), the weight of the hourglass term.
    pub hourglass_weight: Vec<f32>,
    /// Rest volume V0_i (m³).
    pub volume: Vec<f64>,
    /// Bonet–Lok correction L_i (dimensionless).
    pub correction: Vec<Mat3A>,
    /// s_i = Σ_j c_ij (1/m): zero in the bulk of a regular lattice, the surface normal's scale
    /// at a free surface.
    pub coeff_sum: Vec<Vec3A>,
    /// Gradient reconstruction the coefficients were built with.
    pub gradient: GradientCorrection,
    /// Particles whose quadratic fit was singular and fell back to the linear correction.
    pub quadratic_fallbacks: usize,
    /// Smoothing lengths h_i (m).
    pub h: Vec<f32>,
    /// The kernel.
    pub kernel: Kernel,
    /// Periodic seams the offsets were taken across.
    pub periodic: Periodicity,
}

impl RestState {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.volume.len()
    }

    /// True when the state holds no particle.
    pub fn is_empty(&self) -> bool {
        self.volume.is_empty()
    }

    /// Pair range of particle `i` in the pair arrays.
    #[inline]
    pub fn range(&self, i: usize) -> std::ops::Range<usize> {
        self.offsets[i] as usize..self.offsets[i + 1] as usize
    }

    /// Rest neighbour count of particle `i`.
    pub fn neighbor_count(&self, i: usize) -> usize {
        self.range(i).len()
    }
}

/// Rest volumes V0_i = m_i / ρ0 (m³) from masses (kg) and the rest density ρ0 (kg/m³).
pub fn volumes_from_mass(mass: &[f64], rest_density: f64) -> Vec<f64> {
    mass.iter().map(|m| m / rest_density).collect()
}

/// Rest volumes from the kernel sum V0_i = 1 / Σ_j W_ij (self included, m³): the SPH number
/// density's inverse. Larger than the lattice volume at a free surface (the kernel is
/// truncated there), so prefer [`volumes_from_mass`] for sampled bodies.
pub fn volumes_from_kernel_sum(
    pos: &[Vec3A],
    h: &[f32],
    kernel: Kernel,
    periodic: &Periodicity,
) -> Vec<f64> {
    let (nbrs, _) = rest_neighbors(pos, h, periodic);
    (0..pos.len())
        .map(|i| {
            let mut s = kernel.w(0.0, h[i]) as f64;
            for &j in &nbrs[i] {
                let d = periodic.delta(pos[i], pos[j as usize]);
                s += kernel.w_sym(d.length(), h[i], h[j as usize]) as f64;
            }
            1.0 / s
        })
        .collect()
}

/// Per original particle, its neighbours (sorted by index) within 2 max(h_i, h_j), and the
/// wrapped positions.
pub(super) fn rest_neighbors(
    pos: &[Vec3A],
    h: &[f32],
    periodic: &Periodicity,
) -> (Vec<Vec<u32>>, Vec<Vec3A>) {
    let wrapped: Vec<Vec3A> = pos.iter().map(|&p| periodic.wrap(p)).collect();
    let h_max = h.iter().copied().fold(0.0f32, f32::max);
    let (grid, perm) = CellGrid::build(&wrapped, SUPPORT_RATIO * h_max, periodic);
    let sp: Vec<Vec3A> = perm.iter().map(|&k| wrapped[k as usize]).collect();
    let sh: Vec<f32> = perm.iter().map(|&k| h[k as usize]).collect();
    let list = grid.neighbor_list(&sp, &sh, SUPPORT_RATIO, periodic);
    let mut out = vec![Vec::new(); pos.len()];
    for (k, &orig) in perm.iter().enumerate() {
        let mut v: Vec<u32> = list.of(k).iter().map(|&m| perm[m as usize]).collect();
        v.sort_unstable();
        out[orig as usize] = v;
    }
    (out, wrapped)
}

/// Builds the rest state from rest positions `pos` (m), rest volumes `volume` (m³) and
/// smoothing lengths `h` (m) with the Bonet–Lok correction ([`GradientCorrection::Linear`]).
/// Refuses particles with fewer than `min_neighbors` rest neighbours
/// ([`DEFAULT_MIN_REST_NEIGHBORS`]) or a singular correction matrix.
pub fn build_rest_state(
    pos: &[Vec3A],
    volume: &[f64],
    h: &[f32],
    kernel: Kernel,
    periodic: &Periodicity,
    min_neighbors: usize,
) -> Result<RestState, RestError> {
    build_rest_state_with(
        pos,
        volume,
        h,
        kernel,
        periodic,
        min_neighbors,
        GradientCorrection::Linear,
    )
}

/// [`build_rest_state`] with a choice of gradient reconstruction.
pub fn build_rest_state_with(
    pos: &[Vec3A],
    volume: &[f64],
    h: &[f32],
    kernel: Kernel,
    periodic: &Periodicity,
    min_neighbors: usize,
    gradient: GradientCorrection,
) -> Result<RestState, RestError> {
    let n = pos.len();
    for (what, got) in [("volume", volume.len()), ("h", h.len())] {
        if got != n {
            return Err(RestError::LengthMismatch {
                what,
                expected: n,
                got,
            });
        }
    }
    for i in 0..n {
        if !(volume[i].is_finite() && volume[i] > 0.0) {
            return Err(RestError::NonPositive {
                what: "rest volume",
                particle: i,
                value: volume[i],
            });
        }
        if !(h[i].is_finite() && h[i] > 0.0) {
            return Err(RestError::NonPositive {
                what: "smoothing length",
                particle: i,
                value: h[i] as f64,
            });
        }
    }
    let h_max = h.iter().copied().fold(0.0f32, f32::max);
    for axis in 0..3 {
        let support = SUPPORT_RATIO * h_max;
        if periodic.active[axis] && periodic.length[axis] <= 2.0 * support {
            return Err(RestError::PeriodicBoxTooSmall {
                axis,
                length: periodic.length[axis],
                support,
            });
        }
    }
    let (nbrs, x0) = rest_neighbors(pos, h, periodic);
    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0u32);
    let total: usize = nbrs.iter().map(Vec::len).sum();
    let mut neighbors = Vec::with_capacity(total);
    let mut rest_offset = Vec::with_capacity(total);
    let mut weighted_grad: Vec<DVec3> = Vec::with_capacity(total);
    let mut hourglass_weight = Vec::with_capacity(total);
    let mut correction = Vec::with_capacity(n);
    let mut coeff: Vec<DVec3> = Vec::with_capacity(total);
    let mut fallbacks = 0usize;
    for i in 0..n {
        let list = &nbrs[i];
        if list.len() < min_neighbors {
            return Err(RestError::TooFewNeighbors {
                particle: i,
                count: list.len(),
                min: min_neighbors,
            });
        }
        // M_i = Σ_j V0_j ∇W_ij ⊗ X_ij, accumulated in f64 ([BL99]).
        let mut m = DMat3::ZERO;
        for &j in list {
            let j = j as usize;
            // X_ij = X_j − X_i; the gradient wants x_i − x_j = −X_ij.
            let xij = periodic.delta(x0[j], x0[i]);
            let r = xij.length();
            let g = kernel.grad_sym(-xij, r, h[i], h[j]).as_dvec3() * volume[j];
            m += outer(g, xij.as_dvec3());
            neighbors.push(j as u32);
            rest_offset.push(xij);
            weighted_grad.push(g);
            let w = kernel.w_sym(r, h[i], h[j]) as f64;
            hourglass_weight.push((volume[j] * w / (r as f64 * r as f64)) as f32);
        }
        let tr = (m.x_axis.x + m.y_axis.y + m.z_axis.z) / 3.0;
        let condition = if tr > 0.0 {
            m.determinant() / (tr * tr * tr)
        } else {
            0.0
        };
        if condition.is_nan() || condition < MIN_CORRECTION_CONDITION {
            return Err(RestError::SingularCorrection {
                particle: i,
                condition,
            });
        }
        // With c = L g: Σ_j X_ij ⊗ L g_ij = (Σ_j X_ij ⊗ g_ij) Lᵀ = Mᵀ Lᵀ = I ⇔ L = M⁻¹ with
        // M as above (outer(g, X) = g Xᵀ).
        let l = m.inverse();
        correction.push(Mat3A::from(l.as_mat3()));
        let lo = *offsets.last().unwrap_or(&0) as usize;
        let quad = match gradient {
            GradientCorrection::Quadratic => {
                quadratic_coefficients(&rest_offset[lo..], &neighbors[lo..], volume, kernel, h, i)
            }
            GradientCorrection::Linear => None,
        };
        match quad {
            Some(c) => coeff.extend(c),
            None => {
                if gradient == GradientCorrection::Quadratic {
                    fallbacks += 1;
                }
                coeff.extend(weighted_grad[lo..].iter().map(|g| l * *g));
            }
        }
        offsets.push(neighbors.len() as u32);
    }
    // Reverse coefficients V0_j c_ji (the pair lists are symmetric and sorted by index).
    let mut reverse_coeff = Vec::with_capacity(total);
    let mut reverse_pair = Vec::with_capacity(total);
    let mut coeff_sum = Vec::with_capacity(n);
    for i in 0..n {
        let (a, b) = (offsets[i] as usize, offsets[i + 1] as usize);
        let mut s = DVec3::ZERO;
        for k in a..b {
            s += coeff[k];
            let j = neighbors[k] as usize;
            let (ja, jb) = (offsets[j] as usize, offsets[j + 1] as usize);
            let pos_in_j = neighbors[ja..jb]
                .binary_search(&(i as u32))
                .expect("rest neighbour lists are symmetric");
            reverse_coeff.push((coeff[ja + pos_in_j] * volume[j]).as_vec3a());
            reverse_pair.push((ja + pos_in_j) as u32);
        }
        coeff_sum.push(s.as_vec3a());
    }
    Ok(RestState {
        offsets,
        neighbors,
        rest_offset,
        coeff: coeff.iter().map(|c| c.as_vec3a()).collect(),
        reverse_coeff,
        reverse_pair,
        hourglass_weight,
        volume: volume.to_vec(),
        correction,
        coeff_sum,
        gradient,
        quadratic_fallbacks: fallbacks,
        h: h.to_vec(),
        kernel,
        periodic: *periodic,
    })
}

/// Number of terms of the complete quadratic basis without the constant.
const QUAD_TERMS: usize = 9;

/// c_ij of particle i's quadratic fit ([`GradientCorrection::Quadratic`]), for its pairs'
/// rest offsets `x0` (m) and neighbour indices; `None` when the moment matrix is singular.
/// Offsets are scaled by 1/h_i for conditioning.
fn quadratic_coefficients(
    x0: &[Vec3A],
    nbrs: &[u32],
    volume: &[f64],
    kernel: Kernel,
    h: &[f32],
    i: usize,
) -> Option<Vec<DVec3>> {
    let hi = h[i] as f64;
    let basis = |d: Vec3A| -> [f64; QUAD_TERMS] {
        let (x, y, z) = (d.x as f64 / hi, d.y as f64 / hi, d.z as f64 / hi);
        [x, y, z, x * x, y * y, z * z, x * y, y * z, z * x]
    };
    let mut a = [[0.0f64; QUAD_TERMS]; QUAD_TERMS];
    let mut w = Vec::with_capacity(nbrs.len());
    for (d, &j) in x0.iter().zip(nbrs) {
        let j = j as usize;
        let wj = volume[j] * kernel.w_sym(d.length(), h[i], h[j]) as f64;
        let p = basis(*d);
        for r in 0..QUAD_TERMS {
            for c in 0..QUAD_TERMS {
                a[r][c] += wj * p[r] * p[c];
            }
        }
        w.push(wj);
    }
    // Cholesky A = G Gᵀ.
    let dmax = (0..QUAD_TERMS).fold(0.0f64, |m, k| m.max(a[k][k]));
    let mut g = [[0.0f64; QUAD_TERMS]; QUAD_TERMS];
    for r in 0..QUAD_TERMS {
        for c in 0..=r {
            let sum = a[r][c] - (0..c).map(|k| g[r][k] * g[c][k]).sum::<f64>();
            if r == c {
                if sum.is_nan() || sum <= MIN_QUADRATIC_PIVOT * dmax {
                    return None;
                }
                g[r][r] = sum.sqrt();
            } else {
                g[r][c] = sum / g[c][c];
            }
        }
    }
    let solve = |b: [f64; QUAD_TERMS]| -> [f64; QUAD_TERMS] {
        let mut y = b;
        for r in 0..QUAD_TERMS {
            for k in 0..r {
                y[r] -= g[r][k] * y[k];
            }
            y[r] /= g[r][r];
        }
        for r in (0..QUAD_TERMS).rev() {
            for k in r + 1..QUAD_TERMS {
                y[r] -= g[k][r] * y[k];
            }
            y[r] /= g[r][r];
        }
        y
    };
    // The gradient rows of A⁻¹ (A symmetric: rows = columns): e_k for k = 0, 1, 2.
    let rows: Vec<[f64; QUAD_TERMS]> = (0..3)
        .map(|k| {
            let mut e = [0.0; QUAD_TERMS];
            e[k] = 1.0;
            solve(e)
        })
        .collect();
    Some(
        x0.iter()
            .zip(&w)
            .map(|(d, &wj)| {
                let p = basis(*d);
                let dot = |r: &[f64; QUAD_TERMS]| r.iter().zip(&p).map(|(a, b)| a * b).sum::<f64>();
                DVec3::new(dot(&rows[0]), dot(&rows[1]), dot(&rows[2])) * (wj / hi)
            })
            .collect(),
    )
}

/// a ⊗ b = a bᵀ.
#[inline]
pub(crate) fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

/// a ⊗ b = a bᵀ in f32.
#[inline]
pub(crate) fn outer_f32(a: Vec3A, b: Vec3A) -> Mat3A {
    Mat3A::from_cols(a * b.x, a * b.y, a * b.z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::KernelKind;

    /// A 6³ cubic lattice of spacing 0.01 m, jittered by ±5 % dx (deterministic).
    fn block() -> (Vec<Vec3A>, f32) {
        let dx = 0.01f32;
        let mut rng = crate::rng::SplitMix64::new(11);
        let mut pos = Vec::new();
        for k in 0..6 {
            for j in 0..6 {
                for i in 0..6 {
                    let mut jit = || (rng.next_f32() - 0.5) * 0.1 * dx;
                    pos.push(Vec3A::new(
                        i as f32 * dx + jit(),
                        j as f32 * dx + jit(),
                        k as f32 * dx + jit(),
                    ));
                }
            }
        }
        (pos, dx)
    }

    fn state(grad: GradientCorrection) -> (RestState, Vec<Vec3A>) {
        let (pos, dx) = block();
        let n = pos.len();
        let rest = build_rest_state_with(
            &pos,
            &vec![(dx as f64).powi(3); n],
            &vec![1.2 * dx; n],
            Kernel::new(KernelKind::WendlandC2),
            &Periodicity::none(),
            DEFAULT_MIN_REST_NEIGHBORS,
            grad,
        )
        .unwrap();
        (rest, pos)
    }

    /// Both reconstructions: Σ_j X_ij ⊗ c_ij = I on every particle, surfaces and corners
    /// included (to 1e-5, f32 storage); the reverse coefficient of pair (i, j) is V0_j times
    /// the coefficient of (j, i).
    #[test]
    fn coefficients_reproduce_linear_fields() {
        for grad in [GradientCorrection::Linear, GradientCorrection::Quadratic] {
            let (rest, _) = state(grad);
            assert_eq!(rest.quadratic_fallbacks, 0);
            for i in 0..rest.len() {
                let mut m = Mat3A::ZERO;
                for k in rest.range(i) {
                    m += outer_f32(rest.rest_offset[k], rest.coeff[k]);
                    let j = rest.neighbors[k] as usize;
                    let back = rest
                        .range(j)
                        .find(|&q| rest.neighbors[q] as usize == i)
                        .unwrap();
                    let want = rest.coeff[back] * rest.volume[j] as f32;
                    assert!(
                        (rest.reverse_coeff[k] - want).length() <= 1e-6 * want.length().max(1e-12)
                    );
                }
                let err = (m - Mat3A::IDENTITY)
                    .to_cols_array()
                    .iter()
                    .fold(0.0f32, |a, x| a.max(x.abs()));
                assert!(err < 1e-5, "{grad:?} particle {i}: {err}");
            }
        }
    }

    /// The quadratic fit gives the exact gradient of a quadratic field at every particle
    /// (relative 1e-4, f32), where the Bonet–Lok gradient errs at the surface by O(h).
    #[test]
    fn quadratic_fit_is_exact_for_quadratic_fields() {
        let field = |p: Vec3A| {
            Vec3A::new(
                p.x * p.y * 30.0,
                p.z * p.z * 20.0 - p.x * p.x * 10.0,
                p.y * p.z * 40.0,
            )
        };
        let grad_exact = |p: Vec3A| {
            Mat3A::from_cols(
                Vec3A::new(30.0 * p.y, -20.0 * p.x, 0.0),
                Vec3A::new(30.0 * p.x, 0.0, 40.0 * p.z),
                Vec3A::new(0.0, 40.0 * p.z, 40.0 * p.y),
            )
        };
        let mut worst = [0.0f32; 2];
        for (g, grad) in [GradientCorrection::Linear, GradientCorrection::Quadratic]
            .into_iter()
            .enumerate()
        {
            let (rest, pos) = state(grad);
            let x: Vec<Vec3A> = pos.iter().map(|&p| field(p)).collect();
            for (i, p) in pos.iter().enumerate() {
                let f = super::super::deformation::deformation_gradient(&rest, &x, i);
                let e = grad_exact(*p);
                let err = (f - e)
                    .to_cols_array()
                    .iter()
                    .fold(0.0f32, |a, v| a.max(v.abs()));
                worst[g] = worst[g].max(err);
            }
        }
        // Gradient entries are O(2): 1e-4 relative.
        assert!(worst[1] < 2e-4, "quadratic: {}", worst[1]);
        assert!(
            worst[0] > 100.0 * worst[1],
            "linear {} vs quadratic {}",
            worst[0],
            worst[1]
        );
    }

    /// Kernel-sum volumes: an interior particle of a regular lattice gets 1/Σ_lattice W
    /// ([`Kernel::lattice_sum`], relative 1e-5); a corner one more (truncated sum). Mass
    /// volumes are m/ρ0.
    #[test]
    fn rest_volumes() {
        let dx = 0.01f32;
        let mut pos = Vec::new();
        for k in 0..7 {
            for j in 0..7 {
                for i in 0..7 {
                    pos.push(Vec3A::new(i as f32, j as f32, k as f32) * dx);
                }
            }
        }
        let h = vec![1.2 * dx; pos.len()];
        let kernel = Kernel::new(KernelKind::WendlandC2);
        let v = volumes_from_kernel_sum(&pos, &h, kernel, &Periodicity::none());
        let centre = 3 + 7 * (3 + 7 * 3);
        let want = 1.0 / kernel.lattice_sum(h[0], dx) as f64;
        assert!(
            (v[centre] / want - 1.0).abs() < 1e-5,
            "{} vs {want}",
            v[centre]
        );
        assert!(v[0] > 1.5 * want);
        assert_eq!(volumes_from_mass(&[2.0, 4.0], 1000.0), vec![0.002, 0.004]);
    }
}
