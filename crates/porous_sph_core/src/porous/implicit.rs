//! Porous–porous exchange of the `Darcy` model: backward Euler on the potential Ψ with
//! positions frozen, in the mass-conservative mixed form \[CBZ90\] (module docs of
//! [`crate::porous`] give the derivation).
//!
//! Unknown Ψ_i of every free porous particle; fixed particles are Dirichlet nodes. Residual
//!
//! R_i(Ψ) = ρ_f φ_iV_i (S_i(Ψ_i) − S^n_i) + Δt Σ_j T_ij λ_ij (Ψ_i − Ψ_j),
//!
//! T_ij the two-point transmissibility ([`super::state::transmissibility`]), λ_ij = S^β of the
//! upwind particle, S_i(Ψ) the inverse state law. Each iteration solves J δ = −R with
//! J = diag(ρ_f φV dS/dΨ) + Δt L_λ (+ the upwind dk_r/dΨ terms in Newton mode), by
//! Jacobi-preconditioned BiCGStab (Newton in k_r, default) or CG (Picard, k_r lagged,
//! symmetric positive definite), with a backtracking line search on max_i |R_i|/(ρ_f φ_iV_i).
//! The final update applies the limited, antisymmetric pair fluxes at the last iterate, so mass
//! is exact whatever the residual.

use super::constitutive as law;
use super::limiter;
use super::state::{transmissibility, update_pressures, PorousContext, PorousState};
use crate::reduce;
use rayon::prelude::*;

/// Settings of the implicit porous–porous solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImplicitSettings {
    /// Largest number of nonlinear (Picard/Newton) iterations, default 60.
    pub max_iterations: usize,
    /// Convergence: max_i |R_i| / (ρ_f φ_i V_i), in saturation units, default 1e−7.
    pub tolerance: f64,
    /// Convergence also needs max_i |R_i| / (ρ_f φ_i V_i dS/dΨ) below this (Pa), default 1:
    /// the potential error, which in saturated zones is K_w times the saturation residual.
    pub potential_tolerance: f64,
    /// Largest number of CG iterations per linear solve, default 2000.
    pub max_cg_iterations: usize,
    /// CG stops at ‖r‖₂ ≤ `cg_tolerance` ‖b‖₂, default 1e−4: an inexact Newton step
    /// \[Eisenstat & Walker 1996\] — the nonlinear tolerances above decide the accuracy, the
    /// final mass update is exact whatever the iterate, and a tighter linear solve only costs
    /// Krylov iterations (measured: T6/T7 results unchanged at 1e−4 and 1e−9, 15–20 % faster).
    pub cg_tolerance: f64,
    /// Halvings of the step in the line search, default 6.
    pub line_search_steps: usize,
    /// Newton also in k_r (upwind derivative in the Jacobian, BiCGStab), default true; false:
    /// Picard with k_r lagged (symmetric Jacobian, CG). Quadratic instead of linear
    /// convergence at a sharp front (β = 7: about 5 instead of 25 iterations a step).
    pub newton_relative_permeability: bool,
}

impl Default for ImplicitSettings {
    fn default() -> Self {
        Self {
            max_iterations: 60,
            tolerance: 1e-7,
            potential_tolerance: 1.0,
            max_cg_iterations: 2000,
            cg_tolerance: 1e-4,
            line_search_steps: 6,
            newton_relative_permeability: true,
        }
    }
}

/// What one implicit step did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ImplicitStats {
    /// Nonlinear iterations performed.
    pub iterations: usize,
    /// CG iterations summed over the nonlinear iterations.
    pub cg_iterations: usize,
    /// Final max_i |R_i| / (ρ_f φ_i V_i) (saturation units).
    pub residual: f64,
    /// Final max_i |R_i| / (ρ_f φ_i V_i dS/dΨ) (Pa).
    pub potential_residual: f64,
    /// True when both residuals met their tolerances.
    pub converged: bool,
    /// Net liquid mass given by fixed particles to the body (kg; negative: taken out).
    pub boundary_inflow: f64,
    /// Particles whose fluxes the limiter scaled down.
    pub limited_particles: usize,
}

struct System<'a> {
    ctx: &'a PorousContext<'a>,
    active: Vec<bool>,
    node: Vec<bool>,
    /// ρ_f φ V of active particles (kg).
    pore_mass: Vec<f64>,
    s_old: Vec<f64>,
    t: Vec<f64>,
    dt: f64,
}

impl System<'_> {
    fn n(&self) -> usize {
        self.active.len()
    }

    fn saturation(&self, st: &PorousState, psi: &[f64]) -> Vec<f64> {
        (0..self.n())
            .into_par_iter()
            .map(|i| {
                if self.active[i] {
                    st.saturation_at_potential(self.ctx, i, psi[i])
                } else {
                    st.saturation[i]
                }
            })
            .collect()
    }

    /// Upwind relative permeability per edge, from the current iterate.
    fn lambda(&self, st: &PorousState, psi: &[f64], s: &[f64]) -> Vec<f64> {
        let ctx = self.ctx;
        let kr: Vec<f64> = (0..self.n())
            .into_par_iter()
            .map(|i| {
                if self.node[i] {
                    let beta =
                        ctx.materials[st.material[i] as usize].relative_permeability_exponent;
                    law::relative_permeability(s[i], beta)
                } else {
                    0.0
                }
            })
            .collect();
        limiter::per_edge(ctx.neighbors, |i, j| {
            if psi[i] > psi[j] {
                kr[i]
            } else if psi[j] > psi[i] {
                kr[j]
            } else {
                kr[i].max(kr[j])
            }
        })
    }

    /// R_i / 1 (kg) for active particles.
    fn residual(&self, psi: &[f64], s: &[f64], lam: &[f64]) -> Vec<f64> {
        let nl = self.ctx.neighbors;
        (0..self.n())
            .into_par_iter()
            .map(|i| {
                if !self.active[i] {
                    return 0.0;
                }
                let (a, b) = (nl.offsets[i] as usize, nl.offsets[i + 1] as usize);
                let mut flux = 0.0;
                for e in a..b {
                    if self.t[e] != 0.0 {
                        let j = nl.indices[e] as usize;
                        flux += self.t[e] * lam[e] * (psi[i] - psi[j]);
                    }
                }
                self.pore_mass[i] * (s[i] - self.s_old[i]) + self.dt * flux
            })
            .collect()
    }

    fn norm(&self, r: &[f64]) -> f64 {
        let m: Vec<f64> = (0..self.n())
            .into_par_iter()
            .map(|i| {
                if self.active[i] {
                    (r[i] / self.pore_mass[i]).abs()
                } else {
                    0.0
                }
            })
            .collect();
        m.iter().copied().fold(0.0, f64::max)
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    reduce::sum_f64(a.len(), |i| a[i] * b[i])
}

/// Jacobi-preconditioned CG for (diag + Δt L) x = b on the active set. Returns iterations.
fn pcg(
    sys: &System,
    diag: &[f64],
    coef: &[f64],
    b: &[f64],
    x: &mut [f64],
    max_it: usize,
    tol: f64,
) -> usize {
    let nl = sys.ctx.neighbors;
    let n = sys.n();
    let matvec = |v: &[f64], out: &mut Vec<f64>| {
        (0..n)
            .into_par_iter()
            .map(|i| {
                if !sys.active[i] {
                    return 0.0;
                }
                let (a, bb) = (nl.offsets[i] as usize, nl.offsets[i + 1] as usize);
                let mut y = diag[i] * v[i];
                for e in a..bb {
                    let j = nl.indices[e] as usize;
                    if coef[e] != 0.0 && sys.active[j] {
                        y -= coef[e] * v[j];
                    }
                }
                y
            })
            .collect_into_vec(out);
    };
    x.iter_mut().for_each(|v| *v = 0.0);
    let mut r = b.to_vec();
    let bnorm = dot(b, b).sqrt();
    if bnorm == 0.0 {
        return 0;
    }
    let inv: Vec<f64> = (0..n)
        .map(|i| {
            if sys.active[i] && diag[i] > 0.0 {
                1.0 / diag[i]
            } else {
                0.0
            }
        })
        .collect();
    let mut z: Vec<f64> = (0..n).map(|i| inv[i] * r[i]).collect();
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let mut ap = Vec::with_capacity(n);
    for it in 0..max_it {
        matvec(&p, &mut ap);
        let pap = dot(&p, &ap);
        if pap <= 0.0 || !pap.is_finite() {
            return it;
        }
        let alpha = rz / pap;
        x.par_iter_mut()
            .zip(p.par_iter())
            .for_each(|(x, p)| *x += alpha * p);
        r.par_iter_mut()
            .zip(ap.par_iter())
            .for_each(|(r, a)| *r -= alpha * a);
        if dot(&r, &r).sqrt() <= tol * bnorm {
            return it + 1;
        }
        z.par_iter_mut()
            .zip(r.par_iter())
            .zip(inv.par_iter())
            .for_each(|((z, r), d)| *z = d * r);
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        p.par_iter_mut()
            .zip(z.par_iter())
            .for_each(|(p, z)| *p = z + beta * *p);
    }
    max_it
}

/// Jacobi-preconditioned BiCGStab for the (nonsymmetric) Newton Jacobian
/// diag − offdiag on the active set. Returns iterations.
fn bicgstab(
    sys: &System,
    diag: &[f64],
    off: &[f64],
    b: &[f64],
    x: &mut [f64],
    max_it: usize,
    tol: f64,
) -> usize {
    let nl = sys.ctx.neighbors;
    let n = sys.n();
    let matvec = |v: &[f64], out: &mut Vec<f64>| {
        (0..n)
            .into_par_iter()
            .map(|i| {
                if !sys.active[i] {
                    return 0.0;
                }
                let (a, bb) = (nl.offsets[i] as usize, nl.offsets[i + 1] as usize);
                let mut y = diag[i] * v[i];
                for e in a..bb {
                    let j = nl.indices[e] as usize;
                    if off[e] != 0.0 && sys.active[j] {
                        y -= off[e] * v[j];
                    }
                }
                y
            })
            .collect_into_vec(out);
    };
    x.iter_mut().for_each(|v| *v = 0.0);
    let bnorm = dot(b, b).sqrt();
    if bnorm == 0.0 {
        return 0;
    }
    let inv: Vec<f64> = (0..n)
        .map(|i| {
            if sys.active[i] && diag[i] > 0.0 {
                1.0 / diag[i]
            } else {
                0.0
            }
        })
        .collect();
    let mut r = b.to_vec();
    let r0 = r.clone();
    let (mut rho, mut alpha, mut omega) = (1.0f64, 1.0f64, 1.0f64);
    let mut v = vec![0.0; n];
    let mut p = vec![0.0; n];
    let mut y = vec![0.0; n];
    let mut z = vec![0.0; n];
    let mut s = vec![0.0; n];
    let mut t = Vec::with_capacity(n);
    for it in 0..max_it {
        let rho_new = dot(&r0, &r);
        if rho_new == 0.0 || !rho_new.is_finite() {
            return it;
        }
        let beta = (rho_new / rho) * (alpha / omega);
        rho = rho_new;
        p.par_iter_mut()
            .zip(r.par_iter())
            .zip(v.par_iter())
            .for_each(|((p, r), v)| *p = r + beta * (*p - omega * v));
        y.par_iter_mut()
            .zip(p.par_iter())
            .zip(inv.par_iter())
            .for_each(|((y, p), d)| *y = d * p);
        matvec(&y, &mut v);
        let r0v = dot(&r0, &v);
        if r0v == 0.0 || !r0v.is_finite() {
            return it;
        }
        alpha = rho / r0v;
        s.par_iter_mut()
            .zip(r.par_iter())
            .zip(v.par_iter())
            .for_each(|((s, r), v)| *s = r - alpha * v);
        if dot(&s, &s).sqrt() <= tol * bnorm {
            x.par_iter_mut()
                .zip(y.par_iter())
                .for_each(|(x, y)| *x += alpha * y);
            return it + 1;
        }
        z.par_iter_mut()
            .zip(s.par_iter())
            .zip(inv.par_iter())
            .for_each(|((z, s), d)| *z = d * s);
        matvec(&z, &mut t);
        let tt = dot(&t, &t);
        omega = if tt > 0.0 { dot(&t, &s) / tt } else { 0.0 };
        x.par_iter_mut()
            .zip(y.par_iter())
            .zip(z.par_iter())
            .for_each(|((x, y), z)| *x += alpha * y + omega * z);
        r.par_iter_mut()
            .zip(s.par_iter())
            .zip(t.par_iter())
            .for_each(|((r, s), t)| *r = s - omega * t);
        if dot(&r, &r).sqrt() <= tol * bnorm || omega == 0.0 {
            return it + 1;
        }
    }
    max_it
}

/// One backward-Euler step of porous–porous Darcy exchange over `dt` (s) (multi-rate: the
/// caller passes k·Δt every k fluid substeps). Refreshes the pressures before and after;
/// call [`super::state::update_density`] first when positions changed.
pub fn exchange_porous(
    ctx: &PorousContext,
    st: &mut PorousState,
    dt: f64,
    settings: &ImplicitSettings,
) -> ImplicitStats {
    update_pressures(ctx, st);
    let n = ctx.len();
    let rho = ctx.fluid_density;
    let node: Vec<bool> = (0..n).map(|i| ctx.is_porous(i)).collect();
    let active: Vec<bool> = (0..n).map(|i| node[i] && !st.fixed[i]).collect();
    let pore_mass: Vec<f64> = (0..n)
        .map(|i| {
            if node[i] {
                rho * st.pore_volume(i)
            } else {
                0.0
            }
        })
        .collect();
    let t = {
        let st = &*st;
        limiter::per_edge(ctx.neighbors, |i, j| {
            if node[i] && node[j] && (active[i] || active[j]) {
                let (mi, mj) = (
                    &ctx.materials[st.material[i] as usize],
                    &ctx.materials[st.material[j] as usize],
                );
                transmissibility(
                    ctx,
                    i,
                    j,
                    &st.permeability[i],
                    &st.permeability[j],
                    mi.liquid_viscosity,
                    mj.liquid_viscosity,
                    st.volume[i],
                    st.volume[j],
                    &st.second_moment[i],
                    &st.second_moment[j],
                )
            } else {
                0.0
            }
        })
    };
    let sys = System {
        ctx,
        active,
        node,
        pore_mass,
        s_old: st.saturation.clone(),
        t,
        dt,
    };
    let mut psi = st.potential.clone();
    let mut stats = ImplicitStats::default();
    let mut s = sys.saturation(st, &psi);
    let mut lam = sys.lambda(st, &psi, &s);
    let nl = ctx.neighbors;
    let mut delta = vec![0.0; n];
    let mut r = sys.residual(&psi, &s, &lam);
    let mut norm = sys.norm(&r);
    let beta: Vec<f64> = (0..n)
        .map(|i| {
            if sys.node[i] {
                ctx.materials[st.material[i] as usize].relative_permeability_exponent
            } else {
                0.0
            }
        })
        .collect();
    for it in 0..=settings.max_iterations {
        // dS/dΨ of every active particle at the iterate.
        let slope: Vec<f64> = (0..n)
            .into_par_iter()
            .map(|i| {
                if !sys.active[i] {
                    return 0.0;
                }
                let m = &ctx.materials[st.material[i] as usize];
                let p = psi[i] - ctx.gravity_potential(i) - st.pore_pressure[i];
                law::saturation_slope(
                    p,
                    m.capillary_pressure,
                    m.capillary_exponent,
                    m.pore_water_modulus,
                )
            })
            .collect();
        // Residual as a potential error |R_i| / (ρ_f φV dS/dΨ) (Pa): in saturated zones a
        // saturation residual δS is a pressure error K_w δS.
        let norm_psi = (0..n)
            .filter(|&i| sys.active[i])
            .map(|i| (r[i] / (sys.pore_mass[i] * slope[i])).abs())
            .fold(0.0, f64::max);
        stats.residual = norm;
        stats.potential_residual = norm_psi;
        stats.iterations = it;
        if norm <= settings.tolerance && norm_psi <= settings.potential_tolerance {
            stats.converged = true;
            break;
        }
        if it == settings.max_iterations {
            break;
        }
        // dk_r/dΨ of the upwind particle (Newton in k_r), 0 in Picard mode.
        let dkr: Vec<f64> = (0..n)
            .into_par_iter()
            .map(|i| {
                if !sys.active[i]
                    || !settings.newton_relative_permeability
                    || s[i] >= 1.0
                    || s[i] <= 0.0
                {
                    return 0.0;
                }
                beta[i] * s[i].powf(beta[i] - 1.0) * slope[i]
            })
            .collect();
        // Off-diagonal a_e (J_ij = −a_e) and the diagonal.
        let offdiag: Vec<f64> = limiter::per_edge_indexed(nl, |i, e, j| {
            let t = sys.t[e];
            if t == 0.0 {
                return 0.0;
            }
            let base = dt * t * lam[e];
            if psi[j] > psi[i] {
                base + dt * t * (psi[j] - psi[i]) * dkr[j]
            } else {
                base
            }
        });
        let diag: Vec<f64> = (0..n)
            .into_par_iter()
            .map(|i| {
                if !sys.active[i] {
                    return 0.0;
                }
                let (a, b) = (nl.offsets[i] as usize, nl.offsets[i + 1] as usize);
                let mut d = sys.pore_mass[i] * slope[i];
                for e in a..b {
                    if sys.t[e] == 0.0 {
                        continue;
                    }
                    let j = nl.indices[e] as usize;
                    d += dt * sys.t[e] * lam[e];
                    if psi[i] > psi[j] {
                        d += dt * sys.t[e] * (psi[i] - psi[j]) * dkr[i];
                    }
                }
                d
            })
            .collect();
        let rhs: Vec<f64> = r.iter().map(|v| -v).collect();
        stats.cg_iterations += if settings.newton_relative_permeability {
            bicgstab(
                &sys,
                &diag,
                &offdiag,
                &rhs,
                &mut delta,
                settings.max_cg_iterations,
                settings.cg_tolerance,
            )
        } else {
            pcg(
                &sys,
                &diag,
                &offdiag,
                &rhs,
                &mut delta,
                settings.max_cg_iterations,
                settings.cg_tolerance,
            )
        };
        // Backtracking line search on the residual.
        let mut omega = 1.0;
        let mut trial = psi.clone();
        let mut accepted = None;
        for k in 0..=settings.line_search_steps {
            for i in 0..n {
                trial[i] = if sys.active[i] {
                    psi[i] + omega * delta[i]
                } else {
                    psi[i]
                };
            }
            let s_t = sys.saturation(st, &trial);
            let lam_t = sys.lambda(st, &trial, &s_t);
            let r_t = sys.residual(&trial, &s_t, &lam_t);
            let norm_t = sys.norm(&r_t);
            if norm_t < norm || norm_t <= settings.tolerance || k == settings.line_search_steps {
                accepted = Some((s_t, lam_t, r_t, norm_t));
                break;
            }
            omega *= 0.5;
        }
        let Some((s_t, lam_t, r_t, norm_t)) = accepted else {
            break;
        };
        psi.copy_from_slice(&trial);
        s = s_t;
        lam = lam_t;
        r = r_t;
        norm = norm_t;
    }
    // Final mass update from the antisymmetric pair fluxes at the last iterate.
    let flow: Vec<f64> = (0..n)
        .into_par_iter()
        .flat_map_iter(|i| {
            let (a, b) = (nl.offsets[i] as usize, nl.offsets[i + 1] as usize);
            let (sys, psi, lam) = (&sys, &psi, &lam);
            (a..b).map(move |e| {
                if sys.t[e] == 0.0 {
                    0.0
                } else {
                    let j = nl.indices[e] as usize;
                    dt * (sys.t[e] * lam[e]) * (psi[i] - psi[j])
                }
            })
        })
        .collect();
    let lo: Vec<f64> = (0..n)
        .map(|i| {
            if sys.active[i] {
                0.0
            } else {
                f64::NEG_INFINITY
            }
        })
        .collect();
    let hi: Vec<f64> = (0..n)
        .map(|i| {
            if sys.active[i] {
                st.capacity(i, rho)
            } else {
                f64::INFINITY
            }
        })
        .collect();
    let lim = limiter::limit(nl, &flow, &st.absorbed_mass, &lo, &hi);
    let dm = limiter::apply(nl, &flow, &lim.factor);
    stats.limited_particles = lim.limited_particles;
    stats.boundary_inflow = -reduce::sum_f64(n, |i| {
        if sys.node[i] && !sys.active[i] {
            dm[i]
        } else {
            0.0
        }
    });
    for i in 0..n {
        if sys.active[i] {
            st.absorbed_mass[i] += dm[i];
        } else if sys.node[i] {
            st.fixed_given[i] -= dm[i];
        }
    }
    update_pressures(ctx, st);
    stats
}

/// Saturation below which a particle of the outer ring counts as still dry after a
/// wet-region solve ([`exchange_porous_wet`]): its upwind k_r = S^β towards the excluded dry
/// particles is then at most 1e−9^β, negligible against every retained flux.
pub const DRY_SATURATION: f64 = 1e-9;

/// What [`exchange_porous_wet`] did besides the solve.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WetRegion {
    /// Porous particles in the solved region.
    pub solved: usize,
    /// Porous particles in the context.
    pub porous: usize,
    /// The region had to be widened to the whole body (the front crossed the outer ring).
    pub widened: bool,
}

/// [`exchange_porous`] restricted to the wet region: porous particles with S ≥
/// [`DRY_SATURATION`] (or fixed sources) and `rings` rings of porous neighbours around them;
/// the rest of the body is dry (S below that) and has only such neighbours, so every pair flux
/// it would take part in carries k_r ≤ DRY_SATURATION^β and it is left unchanged (an implicit
/// step spreads vanishing amounts, 1e−30 and less, over the whole body: they are not a wet
/// region). Exact as long as the outermost ring stays dry
/// (S < [`DRY_SATURATION`]); otherwise the step is redone on the whole context. Mass is
/// conserved either way (only pair fluxes inside the region move liquid). The solve runs on a
/// compact porous-only copy of the region with only its interacting pairs.
pub fn exchange_porous_wet(
    ctx: &PorousContext,
    st: &mut PorousState,
    dt: f64,
    settings: &ImplicitSettings,
    rings: usize,
) -> (ImplicitStats, WetRegion) {
    use super::zone::Zone;
    let n = ctx.len();
    let nl = ctx.neighbors;
    let porous = (0..n).filter(|&i| ctx.is_porous(i)).count();
    // Ring index of every porous particle: 0 = wet seed, k = k-th ring, MAX = outside.
    let mut ring = vec![usize::MAX; n];
    let mut frontier: Vec<usize> = (0..n)
        .filter(|&i| ctx.is_porous(i) && (st.fixed[i] || st.saturation[i] >= DRY_SATURATION))
        .collect();
    for &i in &frontier {
        ring[i] = 0;
    }
    for k in 1..=rings {
        let mut next = Vec::new();
        for &i in &frontier {
            for &j in nl.of(i) {
                let j = j as usize;
                if ctx.is_porous(j) && ring[j] == usize::MAX {
                    ring[j] = k;
                    next.push(j);
                }
            }
        }
        frontier = next;
    }
    let region: Vec<u32> = (0..n as u32)
        .filter(|&i| ring[i as usize] != usize::MAX)
        .collect();
    // The solve runs on a compact porous-only system: members of the region, pairs that
    // interact (dW/dr ≠ 0: the Verlet list's skin pairs and the non-porous neighbours dropped).
    let solve = |members: Vec<u32>, st: &PorousState| {
        let zone = Zone::build(ctx.as_zone_parent(), members, |i, j| {
            ctx.is_porous(j) && {
                let r = ctx.delta(i, j).1;
                ctx.kernel.dw_dr_sym(r, ctx.h[i], ctx.h[j]) != 0.0
            }
        });
        let sub_ctx = zone.context(
            ctx.periodic,
            ctx.kernel,
            ctx.gravity,
            ctx.fluid_density,
            ctx.materials,
        );
        let mut sub = st.select(&zone.slots);
        let stats = exchange_porous(&sub_ctx, &mut sub, dt, settings);
        (zone, sub, stats)
    };
    let whole_region = region.len() == porous;
    let (zone, sub, stats) = solve(region, st);
    let crossed = !whole_region
        && zone
            .slots
            .iter()
            .enumerate()
            .any(|(k, &i)| ring[i as usize] == rings && sub.saturation[k] >= DRY_SATURATION);
    if crossed {
        let all = (0..n as u32)
            .filter(|&i| ctx.is_porous(i as usize))
            .collect();
        let (zone, sub, stats) = solve(all, st);
        st.assign_exchanged(&sub, &zone.slots);
        return (
            stats,
            WetRegion {
                solved: zone.len(),
                porous,
                widened: true,
            },
        );
    }
    st.assign_exchanged(&sub, &zone.slots);
    (
        stats,
        WetRegion {
            solved: zone.len(),
            porous,
            widened: false,
        },
    )
}
