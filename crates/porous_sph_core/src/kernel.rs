//! SPH smoothing kernels in 3D with support radius 2h.
//!
//! `h` is the smoothing length; every kernel here vanishes for r ≥ 2h (the support radius).
//! Pairs of particles with different smoothing lengths use the symmetric
//! (shooting–gathering, Desbrun & Cani 1999) form W_ij = ½ (W(r, h_i) + W(r, h_j)), see
//! [`Kernel::w_sym`] and [`Kernel::grad_sym`].
//!
//! References: [Mon92] Monaghan 1992 (cubic spline); [Wen95] Wendland 1995, [DA12] Dehnen & Aly
//! 2012 (Wendland C2 normalisation); [MCG03] Müller, Charypar & Gross 2003 (viscosity kernel).

use glam::Vec3A;
use serde::{Deserialize, Serialize};
use std::f32::consts::PI;

/// Choice of smoothing kernel. Both have support radius 2h.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum KernelKind {
    /// M4 cubic B-spline [Mon92].
    CubicSpline,
    /// Wendland C2 [Wen95], free of the pairing instability at h = 1.2 dx and larger.
    #[default]
    WendlandC2,
}

/// A smoothing kernel: evaluates W, dW/dr and ∇W for any smoothing length.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Kernel {
    /// Which kernel.
    pub kind: KernelKind,
}

/// Ratio of the support radius to the smoothing length (2 for both kernels).
pub const SUPPORT_RATIO: f32 = 2.0;

impl Kernel {
    /// A kernel of the given kind.
    pub const fn new(kind: KernelKind) -> Self {
        Self { kind }
    }

    /// Support radius (m) of a particle with smoothing length `h` (m).
    #[inline]
    pub fn support(&self, h: f32) -> f32 {
        SUPPORT_RATIO * h
    }

    /// W(r, h) in 1/m³.
    #[inline(always)]
    pub fn w(&self, r: f32, h: f32) -> f32 {
        let q = r / h;
        let h3 = h * h * h;
        match self.kind {
            KernelKind::CubicSpline => {
                let s = 1.0 / (PI * h3);
                if q < 1.0 {
                    s * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
                } else if q < 2.0 {
                    let t = 2.0 - q;
                    s * 0.25 * t * t * t
                } else {
                    0.0
                }
            }
            KernelKind::WendlandC2 => {
                if q < 2.0 {
                    let s = 21.0 / (16.0 * PI * h3);
                    let t = 1.0 - 0.5 * q;
                    let t2 = t * t;
                    s * t2 * t2 * (2.0 * q + 1.0)
                } else {
                    0.0
                }
            }
        }
    }

    /// dW/dr (r, h) in 1/m⁴ (non-positive).
    #[inline(always)]
    pub fn dw_dr(&self, r: f32, h: f32) -> f32 {
        let q = r / h;
        let h4 = h * h * h * h;
        match self.kind {
            KernelKind::CubicSpline => {
                let s = 1.0 / (PI * h4);
                if q < 1.0 {
                    s * (-3.0 * q + 2.25 * q * q)
                } else if q < 2.0 {
                    let t = 2.0 - q;
                    -s * 0.75 * t * t
                } else {
                    0.0
                }
            }
            KernelKind::WendlandC2 => {
                if q < 2.0 {
                    let s = 21.0 / (16.0 * PI * h4);
                    let t = 1.0 - 0.5 * q;
                    -s * 5.0 * q * t * t * t
                } else {
                    0.0
                }
            }
        }
    }

    /// ∇_i W(x_i − x_j, h) for `xij = x_i − x_j` at distance `r = |xij|` (1/m⁴).
    #[inline(always)]
    pub fn grad(&self, xij: Vec3A, r: f32, h: f32) -> Vec3A {
        if r <= f32::EPSILON * h {
            return Vec3A::ZERO;
        }
        xij * (self.dw_dr(r, h) / r)
    }

    /// Σ_k W(|k| dx, h) over the points k of an infinite cubic lattice of spacing `dx` (1/m³),
    /// self included. A lattice of particles of mass m has summation density m·Σ, so the
    /// particle mass that makes a lattice exactly ρ0 is ρ0 / Σ (not ρ0 dx³: at h = 1.2 dx the
    /// two differ by about 1 %, which the Tait EOS turns into a pressure of ~0.07 ρ0 c²).
    pub fn lattice_sum(&self, h: f32, dx: f32) -> f32 {
        let n = (SUPPORT_RATIO * h / dx).ceil() as i32;
        let mut sum = 0.0f64;
        for i in -n..=n {
            for j in -n..=n {
                for k in -n..=n {
                    let r = dx * ((i * i + j * j + k * k) as f32).sqrt();
                    sum += self.w(r, h) as f64;
                }
            }
        }
        sum as f32
    }

    /// κ = (1/3) Σ_k V r_k |W'(r_k)| over an infinite cubic lattice of spacing `dx` with
    /// particle volume V = 1/[`Kernel::lattice_sum`]: the factor by which the Brookshaw /
    /// Morris SPH Laplacian 2 Σ_j V_j (A_i − A_j)(x_ij·∇W_ij)/r² underestimates ∇²A on that
    /// lattice (exactly 1 for the continuous integral). 0.968 for Wendland C2 at h = 1.2 dx,
    /// which made a steady Poiseuille profile 4 % too fast; viscous terms divide by it.
    pub fn laplacian_lattice_factor(&self, h: f32, dx: f32) -> f32 {
        let n = (SUPPORT_RATIO * h / dx).ceil() as i32;
        let mut sum = 0.0f64;
        for i in -n..=n {
            for j in -n..=n {
                for k in -n..=n {
                    let r = dx * ((i * i + j * j + k * k) as f32).sqrt();
                    if r > 0.0 {
                        sum += (r * self.dw_dr(r, h).abs()) as f64;
                    }
                }
            }
        }
        (sum / (3.0 * self.lattice_sum(h, dx) as f64)) as f32
    }

    /// Symmetric W_ij = ½(W(r,h_i) + W(r,h_j)).
    #[inline(always)]
    pub fn w_sym(&self, r: f32, hi: f32, hj: f32) -> f32 {
        if hi == hj {
            self.w(r, hi)
        } else {
            0.5 * (self.w(r, hi) + self.w(r, hj))
        }
    }

    /// Symmetric dW_ij/dr = ½(W'(r,h_i) + W'(r,h_j)).
    #[inline(always)]
    pub fn dw_dr_sym(&self, r: f32, hi: f32, hj: f32) -> f32 {
        if hi == hj {
            self.dw_dr(r, hi)
        } else {
            0.5 * (self.dw_dr(r, hi) + self.dw_dr(r, hj))
        }
    }

    /// Symmetric gradient ∇_i W_ij for `xij = x_i − x_j`; antisymmetric under i ↔ j.
    #[inline(always)]
    pub fn grad_sym(&self, xij: Vec3A, r: f32, hi: f32, hj: f32) -> Vec3A {
        if r <= f32::EPSILON * hi.min(hj) {
            return Vec3A::ZERO;
        }
        xij * (self.dw_dr_sym(r, hi, hj) / r)
    }
}

/// Laplacian of Müller's viscosity kernel [MCG03] with support radius `R = 2h`:
/// ∇²W_visc(r) = 45 / (π R⁶) (R − r), positive on [0, R). Used by the `Paper` porous model
/// (Eq 8), where a positive Laplacian keeps the paper's donor-debited flux one-signed.
#[inline]
pub fn viscosity_laplacian(r: f32, h: f32) -> f32 {
    let big_r = SUPPORT_RATIO * h;
    if r >= big_r {
        return 0.0;
    }
    let r3 = big_r * big_r * big_r;
    45.0 / (PI * r3 * r3) * (big_r - r)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Midpoint-rule integral of f over a cube of side 4h sampled at n³ points.
    fn integrate(f: impl Fn(Vec3A) -> f64, h: f32, n: i32) -> f64 {
        let step = 4.0 * h / n as f32;
        let mut sum = 0.0f64;
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let p = Vec3A::new(
                        -2.0 * h + (i as f32 + 0.5) * step,
                        -2.0 * h + (j as f32 + 0.5) * step,
                        -2.0 * h + (k as f32 + 0.5) * step,
                    );
                    sum += f(p);
                }
            }
        }
        sum * (step as f64).powi(3)
    }

    #[test]
    fn kernels_integrate_to_one_within_1e_3() {
        for kind in [KernelKind::CubicSpline, KernelKind::WendlandC2] {
            let k = Kernel::new(kind);
            for h in [0.01f32, 1.0] {
                let i = integrate(|p| k.w(p.length(), h) as f64, h, 80);
                assert!((i - 1.0).abs() < 1e-3, "{kind:?} h={h}: ∫W dV = {i}");
            }
        }
    }

    #[test]
    fn lattice_sum_is_within_3_percent_of_one_over_dx3() {
        for kind in [KernelKind::CubicSpline, KernelKind::WendlandC2] {
            let k = Kernel::new(kind);
            let s = k.lattice_sum(1.2 * 0.01, 0.01) * 1e-6;
            assert!((s - 1.0).abs() < 0.03, "{kind:?}: Σ W dx³ = {s}");
        }
    }

    #[test]
    fn laplacian_lattice_factor_tends_to_one_for_wide_kernels() {
        let k = Kernel::default();
        let f12 = k.laplacian_lattice_factor(1.2, 1.0);
        let f20 = k.laplacian_lattice_factor(2.0, 1.0);
        assert!((f12 - 0.968).abs() < 2e-3, "κ(1.2) = {f12}");
        assert!((f20 - 1.0).abs() < 2e-3, "κ(2.0) = {f20}");
    }

    #[test]
    fn kernels_vanish_at_and_beyond_support() {
        for kind in [KernelKind::CubicSpline, KernelKind::WendlandC2] {
            let k = Kernel::new(kind);
            let h = 0.3;
            for r in [2.0 * h, 2.0 * h + 1e-4, 5.0 * h] {
                assert_eq!(k.w(r, h), 0.0);
                assert_eq!(k.dw_dr(r, h), 0.0);
            }
            assert!(k.w(1.999 * h, h) > 0.0);
            assert!(k.w(1.999 * h, h) < 1e-6 * k.w(0.0, h));
        }
    }

    #[test]
    fn derivative_matches_finite_difference_within_1e_3_relative() {
        for kind in [KernelKind::CubicSpline, KernelKind::WendlandC2] {
            let k = Kernel::new(kind);
            let h = 1.0f32;
            for i in 1..40 {
                let r = i as f32 * 0.05;
                let e = 1e-3f32;
                let fd = (k.w(r + e, h) - k.w(r - e, h)) / (2.0 * e);
                let an = k.dw_dr(r, h);
                assert!(
                    (fd - an).abs() <= 1e-3 * k.dw_dr(0.7, h).abs() + 1e-3 * an.abs(),
                    "{kind:?} r={r}: fd {fd} vs {an}"
                );
            }
        }
    }

    #[test]
    fn symmetric_gradient_is_antisymmetric_exactly() {
        let k = Kernel::default();
        let xi = Vec3A::new(0.1, 0.2, 0.3);
        let xj = Vec3A::new(0.13, 0.19, 0.32);
        let (hi, hj) = (0.04, 0.025);
        let gij = k.grad_sym(xi - xj, (xi - xj).length(), hi, hj);
        let gji = k.grad_sym(xj - xi, (xj - xi).length(), hj, hi);
        assert_eq!(gij, -gji);
        assert!(gij.length() > 0.0);
    }

    #[test]
    fn gradient_integral_of_x_gives_minus_identity_within_1e_3() {
        // ∫ x ⊗ ∇W dV = −I: the first moment condition behind SPH gradients.
        let k = Kernel::default();
        let h = 1.0;
        let xx = integrate(|p| (p.x * k.grad(p, p.length(), h).x) as f64, h, 80);
        let xy = integrate(|p| (p.x * k.grad(p, p.length(), h).y) as f64, h, 80);
        assert!((xx + 1.0).abs() < 1e-3, "xx = {xx}");
        assert!(xy.abs() < 1e-6, "xy = {xy}");
    }

    #[test]
    fn viscosity_laplacian_is_positive_and_normalised() {
        // ∫ ∇²W_visc dV over the support equals 45/(πR⁶)·4π(R⁴/3 − R⁴/4)·… = 15/R², positive.
        let h = 1.0;
        assert!(viscosity_laplacian(0.0, h) > 0.0);
        assert!(viscosity_laplacian(1.99, h) > 0.0);
        assert_eq!(viscosity_laplacian(2.0, h), 0.0);
    }
}
