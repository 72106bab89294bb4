//! Deterministic Krylov building blocks shared by the implicit solves (the porous Newton
//! steps of [`crate::porous::implicit`] and the incompressible pressure of
//! [`crate::fluid::incompressible`]): chunked dot products and element-wise updates whose results never
//! depend on the thread count, and a Jacobi-preconditioned BiCGStab (van der Vorst 1992,
//! "Bi-CGSTAB: a fast and smoothly converging variant of Bi-CG", SIAM J. Sci. Stat. Comput.
//! 13(2), Alg. "preconditioned Bi-CGSTAB") over any matrix-free operator.

use crate::reduce;
use rayon::prelude::*;

/// Elements per parallel task of the element-wise vector updates.
const VECTOR_CHUNK: usize = 4096;

/// Shortest vector whose updates and dot products run in parallel: below it one pass (a few
/// µs) costs less than handing it to a second thread and back.
const PARALLEL_VECTOR: usize = 4 * VECTOR_CHUNK;

/// a·b, deterministic: [`reduce::sum_f64`], or the same chunked sum on this thread for short
/// vectors (bit-identical either way).
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len();
    if n >= PARALLEL_VECTOR {
        return reduce::sum_f64(n, |i| a[i] * b[i]);
    }
    let partial: Vec<f64> = (0..n.div_ceil(reduce::REDUCE_CHUNK))
        .map(|c| {
            let lo = c * reduce::REDUCE_CHUNK;
            let hi = (lo + reduce::REDUCE_CHUNK).min(n);
            let mut s = 0.0;
            for i in lo..hi {
                s += a[i] * b[i];
            }
            s
        })
        .collect();
    partial.iter().sum()
}

/// out_i = f(i, out_i) element-wise, in parallel chunks for long vectors.
pub fn update(out: &mut [f64], f: impl Fn(usize, f64) -> f64 + Sync) {
    if out.len() < PARALLEL_VECTOR {
        for (k, v) in out.iter_mut().enumerate() {
            *v = f(k, *v);
        }
        return;
    }
    out.par_chunks_mut(VECTOR_CHUNK)
        .enumerate()
        .for_each(|(c, chunk)| {
            for (k, v) in chunk.iter_mut().enumerate() {
                *v = f(c * VECTOR_CHUNK + k, *v);
            }
        });
}

/// b − A x, without the product when x is zero (`scratch` receives A x then).
fn initial_residual(
    matvec: &mut impl FnMut(&[f64], &mut Vec<f64>),
    b: &[f64],
    x: &[f64],
    scratch: &mut Vec<f64>,
) -> Vec<f64> {
    let mut r = b.to_vec();
    if x.iter().any(|&v| v != 0.0) {
        matvec(x, scratch);
        update(&mut r, |i, r| r - scratch[i]);
    }
    r
}

/// Solves A x = b for a symmetric positive (semi)definite A by conjugate gradients
/// preconditioned with `inv_diag` (Hestenes & Stiefel 1952; Saad, "Iterative Methods for
/// Sparse Linear Systems", 2003, Alg. 9.1), starting from `x` and stopping as soon as
/// `converged` accepts the residual b − A x or after `max_it` iterations; a direction of
/// non-positive curvature ends the solve with the last iterate. `matvec` and a zero `x` as in
/// [`bicgstab`]. Returns the iterations done.
pub fn pcg(
    mut matvec: impl FnMut(&[f64], &mut Vec<f64>),
    inv_diag: &[f64],
    b: &[f64],
    x: &mut [f64],
    max_it: usize,
    converged: impl Fn(&[f64]) -> bool,
) -> usize {
    let n = b.len();
    let mut ap = Vec::with_capacity(n);
    let mut r = initial_residual(&mut matvec, b, x, &mut ap);
    if converged(&r) {
        return 0;
    }
    let mut z: Vec<f64> = (0..n).map(|i| inv_diag[i] * r[i]).collect();
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    for it in 0..max_it {
        matvec(&p, &mut ap);
        let pap = dot(&p, &ap);
        if pap <= 0.0 || !pap.is_finite() {
            return it;
        }
        let alpha = rz / pap;
        update(x, |i, x| x + alpha * p[i]);
        update(&mut r, |i, r| r - alpha * ap[i]);
        if converged(&r) {
            return it + 1;
        }
        update(&mut z, |i, _| inv_diag[i] * r[i]);
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        update(&mut p, |i, p| z[i] + beta * p);
    }
    max_it
}

/// Solves A x = b by BiCGStab preconditioned with `inv_diag` (the inverse of A's diagonal, 0
/// on rows that are to stay fixed), starting from `x` and stopping as soon as `converged`
/// accepts the current residual b − A x (called with it after every half step) or after
/// `max_it` iterations. `matvec(v, out)` writes A v into `out` (resized by it to v's length).
/// A zero `x` costs no product for the first residual. Returns the iterations done (a
/// breakdown of the recurrence ends the solve early with the last iterate).
pub fn bicgstab(
    mut matvec: impl FnMut(&[f64], &mut Vec<f64>),
    inv_diag: &[f64],
    b: &[f64],
    x: &mut [f64],
    max_it: usize,
    converged: impl Fn(&[f64]) -> bool,
) -> usize {
    let n = b.len();
    let mut t = Vec::with_capacity(n);
    let mut r = initial_residual(&mut matvec, b, x, &mut t);
    if converged(&r) {
        return 0;
    }
    let r0 = r.clone();
    let (mut rho, mut alpha, mut omega) = (1.0f64, 1.0f64, 1.0f64);
    let mut v = vec![0.0; n];
    let mut p = vec![0.0; n];
    let mut y = vec![0.0; n];
    let mut z = vec![0.0; n];
    let mut s = vec![0.0; n];
    for it in 0..max_it {
        let rho_new = dot(&r0, &r);
        if rho_new == 0.0 || !rho_new.is_finite() {
            return it;
        }
        let beta = (rho_new / rho) * (alpha / omega);
        rho = rho_new;
        update(&mut p, |i, p| r[i] + beta * (p - omega * v[i]));
        update(&mut y, |i, _| inv_diag[i] * p[i]);
        matvec(&y, &mut v);
        let r0v = dot(&r0, &v);
        if r0v == 0.0 || !r0v.is_finite() {
            return it;
        }
        alpha = rho / r0v;
        update(&mut s, |i, _| r[i] - alpha * v[i]);
        if converged(&s) {
            update(x, |i, x| x + alpha * y[i]);
            return it + 1;
        }
        update(&mut z, |i, _| inv_diag[i] * s[i]);
        matvec(&z, &mut t);
        let tt = dot(&t, &t);
        omega = if tt > 0.0 { dot(&t, &s) / tt } else { 0.0 };
        update(x, |i, x| x + (alpha * y[i] + omega * z[i]));
        update(&mut r, |i, _| s[i] - omega * t[i]);
        if converged(&r) || omega == 0.0 {
            return it + 1;
        }
    }
    max_it
}

/// Power iterations of [`mprgp`]'s estimate of the scaled operator's largest eigenvalue.
const POWER_ITERATIONS: usize = 12;

/// Solves the bound-constrained quadratic program min ½ xᵀA x − bᵀx subject to x ≥ 0, for a
/// symmetric positive definite A, by MPRGP (modified proportioning with reduced gradient
/// projections; Dostál & Schöberl 2005, "Minimizing quadratic functions subject to bound
/// constraints with the rate of convergence and finite termination", Comput. Optim. Appl.
/// 30, Alg. 3.1, with Γ = 1). Its solution is the linear complementarity x ≥ 0, A x − b ≥ 0,
/// xᵀ(A x − b) = 0. A is scaled symmetrically by `inv_diag` (the inverse of its diagonal)
/// first, so the CG steps are Jacobi preconditioned. Starts from `x` (projected onto x ≥ 0)
/// and stops as soon as `converged` accepts the projected residual (b − A x on the free
/// variables, max(b − A x, 0) on those at the bound) or after `max_it` iterations. `matvec`
/// as in [`pcg`]. Returns the iterations done.
pub fn mprgp(
    mut matvec: impl FnMut(&[f64], &mut Vec<f64>),
    inv_diag: &[f64],
    b: &[f64],
    x: &mut [f64],
    max_it: usize,
    converged: impl Fn(&[f64]) -> bool,
) -> usize {
    let n = b.len();
    // Â = S A S, b̂ = S b, x = S y with S = diag(inv_diag)^½.
    let scale: Vec<f64> = inv_diag.iter().map(|&d| d.max(0.0).sqrt()).collect();
    let mut scaled_in = Vec::with_capacity(n);
    let mut apply = |v: &[f64], out: &mut Vec<f64>| {
        scaled_in.clear();
        scaled_in.extend(v.iter().zip(&scale).map(|(v, s)| v * s));
        matvec(&scaled_in, out);
        update(out, |i, o| o * scale[i]);
    };
    let bh: Vec<f64> = b.iter().zip(&scale).map(|(b, s)| b * s).collect();
    let mut y: Vec<f64> = x
        .iter()
        .zip(&scale)
        .map(|(&x, &s)| if s > 0.0 { (x / s).max(0.0) } else { 0.0 })
        .collect();
    // ᾱ = 1/λ_max(Â) (the method asks for ᾱ ≤ 2/‖Â‖), λ_max by power iterations from a
    // fixed start, run only when a step first needs ᾱ: a solve whose warm start already
    // converges, or that never meets the bound, does not pay for them, and one that does gets
    // the same ᾱ as if they had run first.
    let mut step: Option<f64> = None;
    let mut g = Vec::with_capacity(n);
    apply(&y, &mut g);
    update(&mut g, |i, g| g - bh[i]);
    let free_gradient = |y: &[f64], g: &[f64], out: &mut Vec<f64>| {
        out.clear();
        out.extend((0..n).map(|i| if y[i] > 0.0 { g[i] } else { 0.0 }));
    };
    let mut phi = Vec::with_capacity(n);
    free_gradient(&y, &g, &mut phi);
    let mut p = phi.clone();
    let mut ap = Vec::with_capacity(n);
    let mut residual = vec![0.0; n];
    for it in 0..max_it {
        // Projected residual in the caller's units, −ν/S, and the proportioning test
        // ‖β‖² ≤ Γ² φ̃ᵀφ (chopped gradient β, reduced free gradient φ̃).
        // φ̃_i = min(y_i/ᾱ, g_i) on free variables: whatever ᾱ, each term φ̃_i g_i is g_i²
        // where g_i < 0 and between 0 and g_i² elsewhere, so the test is decided without ᾱ
        // when it passes at the lower bound or fails at the upper one.
        let mut chopped2 = 0.0;
        let (mut reduced_low, mut reduced_high) = (0.0, 0.0);
        for i in 0..n {
            let nu = if y[i] > 0.0 {
                let g2 = g[i] * g[i];
                if g[i] < 0.0 {
                    reduced_low += g2;
                }
                reduced_high += g2;
                g[i]
            } else {
                let chopped = g[i].min(0.0);
                chopped2 += chopped * chopped;
                chopped
            };
            residual[i] = if scale[i] > 0.0 { -nu / scale[i] } else { 0.0 };
        }
        if converged(&residual) {
            write_back(x, &y, &scale);
            return it;
        }
        let proportional = chopped2 <= reduced_low
            || chopped2 <= reduced_high && {
                let step = *step.get_or_insert_with(|| largest_eigenvalue_step(&mut apply, n));
                let reduced: f64 = (0..n)
                    .filter(|&i| y[i] > 0.0)
                    .map(|i| (y[i] / step).min(g[i]) * g[i])
                    .sum();
                chopped2 <= reduced
            };
        if proportional {
            apply(&p, &mut ap);
            let pap = dot(&p, &ap);
            if pap <= 0.0 || !pap.is_finite() {
                write_back(x, &y, &scale);
                return it;
            }
            let alpha_cg = dot(&g, &p) / pap;
            let alpha_feasible = (0..n)
                .filter(|&i| p[i] > 0.0)
                .map(|i| y[i] / p[i])
                .fold(f64::INFINITY, f64::min);
            if alpha_cg <= alpha_feasible {
                // Conjugate gradient step.
                update(&mut y, |i, y| y - alpha_cg * p[i]);
                update(&mut g, |i, g| g - alpha_cg * ap[i]);
                free_gradient(&y, &g, &mut phi);
                let beta = dot(&phi, &ap) / pap;
                update(&mut p, |i, p| phi[i] - beta * p);
            } else {
                // Expansion step: to the bound, then a projected gradient step.
                update(&mut y, |i, y| (y - alpha_feasible * p[i]).max(0.0));
                update(&mut g, |i, g| g - alpha_feasible * ap[i]);
                free_gradient(&y, &g, &mut phi);
                let step = *step.get_or_insert_with(|| largest_eigenvalue_step(&mut apply, n));
                update(&mut y, |i, y| (y - step * phi[i]).max(0.0));
                apply(&y, &mut g);
                update(&mut g, |i, g| g - bh[i]);
                free_gradient(&y, &g, &mut phi);
                p.clone_from(&phi);
            }
        } else {
            // Proportioning step along the chopped gradient (frees variables at the bound).
            let d: Vec<f64> = (0..n)
                .map(|i| if y[i] > 0.0 { 0.0 } else { g[i].min(0.0) })
                .collect();
            apply(&d, &mut ap);
            let dad = dot(&d, &ap);
            if dad <= 0.0 || !dad.is_finite() {
                write_back(x, &y, &scale);
                return it;
            }
            let alpha = dot(&g, &d) / dad;
            update(&mut y, |i, y| (y - alpha * d[i]).max(0.0));
            update(&mut g, |i, g| g - alpha * ap[i]);
            free_gradient(&y, &g, &mut phi);
            p.clone_from(&phi);
        }
    }
    write_back(x, &y, &scale);
    max_it
}

/// ᾱ = 1/λ_max of the operator `apply` (n unknowns), λ_max by [`POWER_ITERATIONS`] power
/// iterations from the uniform unit vector.
fn largest_eigenvalue_step(mut apply: impl FnMut(&[f64], &mut Vec<f64>), n: usize) -> f64 {
    let mut v = vec![1.0 / (n.max(1) as f64).sqrt(); n];
    let mut av = Vec::with_capacity(n);
    let mut lambda = 1.0f64;
    for _ in 0..POWER_ITERATIONS {
        apply(&v, &mut av);
        let norm = dot(&av, &av).sqrt();
        if norm <= 0.0 || !norm.is_finite() {
            break;
        }
        lambda = norm;
        update(&mut v, |i, _| av[i] / norm);
    }
    1.0 / lambda
}

/// x = S y.
fn write_back(x: &mut [f64], y: &[f64], scale: &[f64]) {
    for ((x, y), s) in x.iter_mut().zip(y).zip(scale) {
        *x = y * s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The n × n operator `diagonal`·v_i − v_{i−1} − v_{i+1} (Dirichlet ends).
    fn tridiagonal(n: usize, diagonal: f64) -> impl Fn(&[f64], &mut Vec<f64>) + Copy {
        move |v: &[f64], out: &mut Vec<f64>| {
            out.clear();
            out.extend((0..n).map(|i| {
                let left = if i > 0 { v[i - 1] } else { 0.0 };
                let right = if i + 1 < n { v[i + 1] } else { 0.0 };
                diagonal * v[i] - left - right
            }));
        }
    }

    /// The 1-D Dirichlet Laplacian (n = 200, symmetric positive definite): CG meets
    /// ‖b − Ax‖ ≤ 1e-10 ‖b‖ within n iterations and x matches the exact solution to 1e-7.
    #[test]
    fn pcg_solves_a_laplacian() {
        let n = 200;
        let apply = tridiagonal(n, 2.0);
        let exact: Vec<f64> = (0..n).map(|i| (i as f64 * 0.05).cos()).collect();
        let mut b = Vec::new();
        apply(&exact, &mut b);
        let bnorm = dot(&b, &b).sqrt();
        let mut x = vec![0.0; n];
        let it = pcg(apply, &vec![0.5; n], &b, &mut x, 1000, |r| {
            dot(r, r).sqrt() <= 1e-10 * bnorm
        });
        assert!(it > 0 && it <= n, "{it} iterations");
        let err = x
            .iter()
            .zip(&exact)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-7, "max error {err}");
    }

    /// A nonsymmetric, diagonally dominant tridiagonal system (a 1-D advection–diffusion
    /// operator, n = 200): BiCGStab from a nonzero start meets ‖b − Ax‖ ≤ 1e-10 ‖b‖ and x
    /// matches the exact solution to 1e-8.
    #[test]
    fn bicgstab_solves_a_nonsymmetric_system() {
        let n = 200;
        let (lo, di, up) = (-1.3, 2.6, -1.1);
        let apply = |v: &[f64], out: &mut Vec<f64>| {
            out.clear();
            out.extend((0..n).map(|i| {
                let mut y = di * v[i];
                if i > 0 {
                    y += lo * v[i - 1];
                }
                if i + 1 < n {
                    y += up * v[i + 1];
                }
                y
            }));
        };
        let exact: Vec<f64> = (0..n).map(|i| (i as f64 * 0.1).sin() + 0.5).collect();
        let mut b = Vec::new();
        apply(&exact, &mut b);
        let bnorm = dot(&b, &b).sqrt();
        let mut x = vec![1.0; n];
        let inv = vec![1.0 / di; n];
        let it = bicgstab(apply, &inv, &b, &mut x, 1000, |r| {
            dot(r, r).sqrt() <= 1e-10 * bnorm
        });
        assert!(it > 0 && it < 1000, "{it} iterations");
        let err = x
            .iter()
            .zip(&exact)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-8, "max error {err}");
    }
    /// The obstacle problem −u'' = f with u ≥ 0 on a 1-D grid (n = 300, f changing sign):
    /// MPRGP's answer is feasible and complementary (u ≥ 0, r = A u − b ≥ −1e-9 ‖b‖,
    /// |u_i r_i| ≤ 1e-9), and it matches a projected Gauss–Seidel solve run to convergence
    /// to 1e-6, in far fewer iterations.
    #[test]
    fn mprgp_solves_an_obstacle_problem() {
        let n = 300;
        let apply = tridiagonal(n, 3.0);
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.07).sin()).collect();
        let bnorm = dot(&b, &b).sqrt();
        let mut x = vec![0.0; n];
        let tol = 1e-11 * bnorm;
        let it = mprgp(apply, &vec![1.0 / 3.0; n], &b, &mut x, 2000, |r| {
            r.iter().all(|r| r.abs() <= tol)
        });
        let mut ax = Vec::new();
        apply(&x, &mut ax);
        for i in 0..n {
            let r = ax[i] - b[i];
            assert!(x[i] >= 0.0, "x[{i}] = {}", x[i]);
            assert!(r >= -1e-9 * bnorm, "residual {r} at {i}");
            assert!((x[i] * r).abs() <= 1e-9, "not complementary at {i}");
        }
        // Projected Gauss–Seidel reference.
        let mut z = vec![0.0; n];
        for _ in 0..20_000 {
            for i in 0..n {
                let left = if i > 0 { z[i - 1] } else { 0.0 };
                let right = if i + 1 < n { z[i + 1] } else { 0.0 };
                z[i] = ((b[i] + left + right) / 3.0).max(0.0);
            }
        }
        let err = x
            .iter()
            .zip(&z)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-6, "max difference to PGS {err}");
        assert!(it < 300, "{it} iterations");
        assert!(x.contains(&0.0) && x.iter().any(|&v| v > 0.1));
    }

    /// A problem whose solution is interior (b > 0 on an M-matrix: x > 0 everywhere), started
    /// inside, never needs ᾱ: MPRGP runs pure CG, and the power iterations are not paid (one
    /// operator product for the initial gradient, one per CG step). Where the bound is
    /// active, an expansion step needs ᾱ: the estimate runs (once) and its products show.
    #[test]
    fn mprgp_runs_power_iterations_only_when_a_step_needs_them() {
        let n = 200;
        let op = tridiagonal(n, 3.0);
        let count = std::cell::Cell::new(0usize);
        let counted = |v: &[f64], out: &mut Vec<f64>| {
            count.set(count.get() + 1);
            op(v, out);
        };
        let tol = 1e-10;
        let converged = |r: &[f64]| r.iter().all(|r| r.abs() <= tol);
        let interior = vec![1.0; n];
        // Started inside, where every step is a CG step.
        let mut x = vec![0.5; n];
        let it = mprgp(
            counted,
            &vec![1.0 / 3.0; n],
            &interior,
            &mut x,
            2000,
            converged,
        );
        assert!(x.iter().all(|&v| v > 0.0));
        assert_eq!(count.get(), it + 1, "interior solve: {it} iterations");
        let mut ax = Vec::new();
        op(&x, &mut ax);
        let err = ax.iter().map(|a| (a - 1.0).abs()).fold(0.0, f64::max);
        assert!(err <= tol, "interior residual {err}");

        count.set(0);
        let obstacle: Vec<f64> = (0..n).map(|i| (i as f64 * 0.07).sin()).collect();
        let mut x = vec![0.0; n];
        let it = mprgp(
            counted,
            &vec![1.0 / 3.0; n],
            &obstacle,
            &mut x,
            2000,
            converged,
        );
        assert!(x.contains(&0.0));
        assert!(
            count.get() > it + POWER_ITERATIONS,
            "bound active: {} products in {it} iterations",
            count.get()
        );
    }
}
