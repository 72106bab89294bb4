//! Cantilever sag under gravity in plane strain (issue 12 acceptance, report rung): the T5
//! plate's geometry and material under a body load, relaxed to a static state.
//! Run: cargo test --release -p porous_sph_core --test elastic_cantilever -- --ignored --nocapture
//!
//! Also the heavy elastica (large deflection under the same load, scaled by g).
//!
//! Reference: Euler–Bernoulli tip deflection δ = q L⁴ / (8 E' I) with q = ρ g H (N/m per unit
//! depth), I = H³/12 and E' = E/(1 − ν²) (plane strain). Timoshenko's shear term adds
//! q L² / (2 κ G H) (κ = 5/6), +1.3 % here. Static state by dynamic relaxation: the stepper's
//! mass-proportional drag at twice the first bending frequency (critical for that mode), as
//! Kelvin–Voigt damping strong enough to damp the first mode would need Δt ~ ρ dx²/η, about
//! 1e-7 s at this resolution. The clamp (x < 0) is imposed at its face by ghost particles
//! that mirror the beam's displacement (`elastic::clamp`).

mod elastic_common;

use elastic_common::{lattice, rest_of_with, H_OVER_DX};
use glam::DVec3;
use porous_sph_core::elastic::clamp::ClampMirror;
use porous_sph_core::elastic::stepper::{Constraint, Stepper};
use porous_sph_core::elastic::{ElasticMaterial, ElasticModel, GradientCorrection};
use porous_sph_core::{Periodicity, Vec3A};

const L: f64 = 0.2;
const H: f64 = 0.02;
const CLAMP: f64 = 0.06;
const NZ: usize = 5;
/// Gravity (m/s²), chosen for a small deflection (1.3 % of L).
const G: f64 = 1.0;

/// The beam's material: the T5 plate's.
fn material() -> ElasticMaterial {
    ElasticMaterial {
        youngs_modulus: 2.0e6,
        poisson_ratio: 0.3975,
        density: 1000.0,
        model: ElasticModel::Corotated,
        ..Default::default()
    }
}

/// Plane-strain bending stiffness E' I per unit depth (N m).
fn bending_stiffness(mat: &ElasticMaterial) -> f64 {
    mat.youngs_modulus / (1.0 - mat.poisson_ratio.powi(2)) * H.powi(3) / 12.0
}

/// The relaxed beam: its tip drop and its deflection profile.
struct Beam {
    /// Spacing (m).
    dx: f64,
    /// Tip drop at x = L (m), half a spacing beyond the last column's centre, found by
    /// extending the line through the centres of the last two columns (the last centre alone
    /// under-reads the drop by θ dx/2: 0.8 % of a small deflection at 8 across).
    tip: f64,
    /// (rest x of the column (m), mean downward displacement of its particles (m)) of every
    /// free column.
    profile: Vec<(f64, f64)>,
}

/// The static beam at `ny` particles across under gravity `g` (m/s²), by dynamic relaxation
/// for `duration` (s).
fn relax(ny: usize, grad: GradientCorrection, g: f64, duration: f64) -> Beam {
    let mat = material();
    let dx = (H / ny as f64) as f32;
    let nx = ((L + CLAMP) / dx as f64).round() as usize;
    let pos = lattice(
        [nx, ny, NZ],
        dx,
        Vec3A::new(-CLAMP as f32, -0.5 * H as f32, 0.0),
    );
    let per = Periodicity::new(
        [false, false, true],
        Vec3A::new(-1.0, -1.0, 0.0),
        Vec3A::new(1.0, 1.0, NZ as f32 * dx),
    );
    let rest = rest_of_with(&pos, dx, &per, grad);
    let mut s = Stepper::new(&rest, &pos, mat.density);
    let clamped: Vec<bool> = pos.iter().map(|p| p.x < 0.0).collect();
    for (i, &c) in clamped.iter().enumerate() {
        if c {
            s.constraint[i] = Constraint::Fixed;
        }
    }
    s.mirror = Some(ClampMirror::build(&rest, &pos, &clamped));
    s.gravity = DVec3::new(0.0, -g, 0.0);
    // Drag critical for the first bending mode (k L = 1.875).
    let k = 1.875 / L;
    let omega1 = (bending_stiffness(&mat) * k.powi(4) / (mat.density * H)).sqrt();
    s.drag = 2.0 * omega1;
    let dt = mat.max_time_step((H_OVER_DX * dx) as f64);
    let steps = (duration / dt).ceil() as usize;
    for _ in 0..steps {
        s.step(&rest, &mat, dt).expect("cantilever step");
    }
    let column = |c: usize| {
        let idx: Vec<usize> = (0..pos.len()).filter(|&i| i % nx == c).collect();
        idx.iter().map(|&i| s.pos[i]).sum::<DVec3>() / idx.len() as f64
    };
    let (last, before) = (column(nx - 1), column(nx - 2));
    let tip = last + (last - before).normalize() * (0.5 * dx as f64);
    let profile = (0..nx)
        .filter(|&c| pos[c].x > 0.0)
        .map(|c| {
            let rest_y = (0..ny).map(|j| pos[j * nx + c].y as f64).sum::<f64>() / ny as f64;
            (pos[c].x as f64, rest_y - column(c).y)
        })
        .collect();
    println!(
        "  ny = {ny}, g = {g:.4} m/s²: KE at the end {:.1e} J",
        s.kinetic_energy()
    );
    Beam {
        dx: dx as f64,
        tip: -tip.y,
        profile,
    }
}

/// Timoshenko's deflection (m) at x of a cantilever of length `len` clamped at x = 0 under
/// q (N/m), with bending stiffness `ei` (N m) and shear stiffness `kga` (N):
/// q x² (6 len² − 4 len x + x²)/(24 EI) + q (len x − x²/2)/(κ G A).
fn timoshenko(x: f64, len: f64, q: f64, ei: f64, kga: f64) -> f64 {
    q * x * x * (6.0 * len * len - 4.0 * len * x + x * x) / (24.0 * ei)
        + q * (len * x - 0.5 * x * x) / kga
}

/// What the deflection profile says about the discrete beam: fitted to Timoshenko's beam
/// (small deflection) with its bending compliance scaled by `softness` and its clamp moved
/// `clamp_offset` (m) behind the face x = 0 (the beam then `L + offset` long).
struct ProfileFit {
    /// Fitted bending compliance over 1/(E' I) (dimensionless).
    softness: f64,
    /// Fitted distance of the effective clamp behind the clamp face (m).
    clamp_offset: f64,
    /// Root-mean-square residual of the fit over the largest deflection (dimensionless).
    residual: f64,
}

/// Least-squares fit of [`ProfileFit`] to a beam's profile: for each offset on a grid of
/// dx/1000 from −dx (a clamp in front of its face) to 3 dx, the softness that fits best (linear least squares), and the offset of
/// the smallest residual.
fn fit_profile(beam: &Beam, q: f64, ei: f64, kga: f64) -> ProfileFit {
    let max = beam.profile.iter().map(|p| p.1).fold(0.0, f64::max);
    let mut best: Option<ProfileFit> = None;
    for step in -1000..=3000 {
        let x0 = beam.dx * step as f64 / 1000.0;
        let len = L + x0;
        // w = s·bending + shear: s minimising Σ (s b + t − w)².
        let (mut bb, mut bw) = (0.0, 0.0);
        for &(x, w) in &beam.profile {
            let b = timoshenko(x + x0, len, q, ei, f64::INFINITY);
            let t = timoshenko(x + x0, len, q, f64::INFINITY, kga);
            bb += b * b;
            bw += b * (w - t);
        }
        let s = bw / bb;
        let rss: f64 = beam
            .profile
            .iter()
            .map(|&(x, w)| {
                let b = timoshenko(x + x0, len, q, ei, f64::INFINITY);
                let t = timoshenko(x + x0, len, q, f64::INFINITY, kga);
                (s * b + t - w).powi(2)
            })
            .sum();
        let residual = (rss / beam.profile.len() as f64).sqrt() / max;
        if best.as_ref().is_none_or(|b| residual < b.residual) {
            best = Some(ProfileFit {
                softness: s,
                clamp_offset: x0,
                residual,
            });
        }
    }
    best.expect("a fit")
}

/// Small deflection at `ny` across: the tip drop against Euler–Bernoulli (printed with the
/// Timoshenko shear term) and the profile fit; returns (drop, Euler–Bernoulli, fit).
fn sag(ny: usize, grad: GradientCorrection) -> (f64, f64, ProfileFit) {
    let mat = material();
    let q = mat.density * G * H;
    let ei = bending_stiffness(&mat);
    let kga = 5.0 / 6.0 * mat.shear_modulus() * H;
    let delta_eb = q * L.powi(4) / (8.0 * ei);
    let delta_t = timoshenko(L, L, q, ei, kga);
    let beam = relax(ny, grad, G, 0.6);
    let defl = beam.tip;
    let fit = fit_profile(&beam, q, ei, kga);
    let midpoint = 1.0 / (1.0 - (beam.dx / H).powi(2));
    println!(
        "cantilever {grad:?} ny = {ny}: tip deflection {defl:.5e} m vs Euler-Bernoulli {delta_eb:.5e} m ({:+.2} %), \
         with shear {delta_t:.5e} m ({:+.2} %); profile fit: bending compliance {:.4} of 1/(E'I) \
         (one-point quadrature of the section, 1/(1 - dx²/H²) = {midpoint:.4}), clamp {:.3} dx behind \
         its face, residual {:.1e}",
        100.0 * (defl / delta_eb - 1.0),
        100.0 * (defl / delta_t - 1.0),
        fit.softness,
        fit.clamp_offset / beam.dx,
        fit.residual,
    );
    (defl, delta_eb, fit)
}

/// CI rung (4 across, about 30 s in release): the bulk of the beam bends as Timoshenko's
/// beam with the section's moment of inertia summed over the particle rows (the one-point
/// quadrature of ∫ y² dA: I (1 − dx²/H²)), and the clamp acts at its face (its particles are
/// ghosts that mirror the beam's displacement, `elastic::clamp`). Measured (session 18):
/// compliance 1.0626 against 1.0667, clamp 0.022 dx behind the face, residual 2.0e-4; at 8
/// across 1.0098 against 1.0159 (`cantilever_sag_report`). With the clamp particles held at
/// rest instead (session 17) the clamp acted 0.810 and 0.720 dx behind the face. Bounds:
/// compliance within 1 % of the quadrature's, residual below 2e-3 of the largest deflection
/// (the shape is the beam's), the clamp within 0.1 dx of its face. Each fails if the elastic
/// force bent the beam wrongly or the clamp let the root turn.
#[test]
fn cantilever_bulk_bends_as_the_discrete_beam() {
    let (_, _, fit) = sag(4, GradientCorrection::Quadratic);
    let dx = H / 4.0;
    let midpoint = 1.0 / (1.0 - (dx / H).powi(2));
    assert!(
        (fit.softness / midpoint - 1.0).abs() < 0.01,
        "bending compliance {} vs {midpoint}",
        fit.softness
    );
    assert!(fit.residual < 2e-3, "profile residual {}", fit.residual);
    assert!(
        fit.clamp_offset.abs() < 0.1 * dx,
        "clamp offset {} dx",
        fit.clamp_offset / dx
    );
}

/// Report rung (issue 12 acceptance): 4 and 8 across with the quadratic gradient, tip at
/// x = L; 8 across within 3 % of Euler–Bernoulli's q L⁴/(8 E′I). Measured (session 18, face
/// clamp): +7.79 % and +2.36 % (the section quadrature dx²/H² and Timoshenko's shear,
/// +1.3 %; 3.7 minutes on one thread).
#[test]
#[ignore = "report, minutes; run with cargo test --release -p porous_sph_core --test elastic_cantilever -- --ignored --nocapture"]
fn cantilever_sag_report() {
    sag(4, GradientCorrection::Quadratic);
    let (d, r, _) = sag(8, GradientCorrection::Quadratic);
    assert!((d / r - 1.0).abs() < 0.03, "deflection {d} vs {r}");
}

/// Finer rung of the small deflection: 16 across (about 30 minutes on one thread; 8 across
/// takes 3.3), within 3 %. Measured (session 18, face clamp): +0.95 % against
/// Euler–Bernoulli, −0.37 % against Timoshenko.
#[test]
#[ignore = "finer rung, about 30 minutes; run with cargo test --release -p porous_sph_core --test elastic_cantilever -- --ignored --nocapture sag_finer"]
fn cantilever_sag_finer_rung() {
    let (d, r, _) = sag(16, GradientCorrection::Quadratic);
    assert!((d / r - 1.0).abs() < 0.03, "deflection {d} vs {r}");
}

/// Heavy elastica: the large-deflection static tip drop of a cantilever under its own weight,
/// W = q L³/(E' I) (q = ρ g H): δ/L = 0.1235 at W = 1 and 0.6406 at W = 8 (issue 12's
/// reference values for the inextensible elastica; the linear theory's W/8 gives 0.125 and 1).
/// Printed at 4 and 8 across; asserted at 8 across within the acceptance's 3 % (W = 1) and
/// 5 % (W = 8). Measured (session 18, face clamp): W = 1 +7.63 % and +2.34 % at 4 and 8
/// across, W = 8 +4.65 % and +2.24 % (6.6 minutes on one thread; docs/validation.md).
#[test]
#[ignore = "report, minutes; run with cargo test --release -p porous_sph_core --test elastic_cantilever -- --ignored --nocapture elastica"]
fn heavy_elastica_report() {
    let mat = material();
    for (w, reference, tolerance) in [(1.0, 0.1235, 0.03), (8.0, 0.6406, 0.05)] {
        let g = w * bending_stiffness(&mat) / (mat.density * H * L.powi(3));
        let mut last = 0.0;
        for ny in [4, 8] {
            let drop = relax(ny, GradientCorrection::Quadratic, g, 0.6).tip / L;
            println!(
                "elastica W = {w}: ny = {ny} tip drop / L = {drop:.4} vs {reference} ({:+.2} %)",
                100.0 * (drop / reference - 1.0)
            );
            last = drop;
        }
        assert!(
            (last / reference - 1.0).abs() < tolerance,
            "W = {w}: {last} vs {reference}"
        );
    }
}
