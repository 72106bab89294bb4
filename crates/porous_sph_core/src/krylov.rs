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

#[cfg(test)]
mod tests {
    use super::*;

    /// The 1-D Dirichlet Laplacian (n = 200, symmetric positive definite): CG meets
    /// ‖b − Ax‖ ≤ 1e-10 ‖b‖ within n iterations and x matches the exact solution to 1e-7.
    #[test]
    fn pcg_solves_a_laplacian() {
        let n = 200;
        let apply = |v: &[f64], out: &mut Vec<f64>| {
            out.clear();
            out.extend((0..n).map(|i| {
                let left = if i > 0 { v[i - 1] } else { 0.0 };
                let right = if i + 1 < n { v[i + 1] } else { 0.0 };
                2.0 * v[i] - left - right
            }));
        };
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
}
