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
//! 1e-7 s at this resolution.

mod elastic_common;

use elastic_common::{lattice, rest_of_with, H_OVER_DX};
use glam::DVec3;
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

/// The static tip drop (m) of the beam at `ny` particles across under gravity `g` (m/s²),
/// by dynamic relaxation for `duration` (s). The tip is the beam's end x = L, half a spacing
/// beyond the last column's centre, found by extending the line through the centres of the
/// last two columns (the last centre alone under-reads the drop by θ dx/2: 0.8 % of a small
/// deflection at 8 across).
fn tip_drop(ny: usize, grad: GradientCorrection, g: f64, duration: f64) -> f64 {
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
    for (i, p) in pos.iter().enumerate() {
        if p.x < 0.0 {
            s.constraint[i] = Constraint::Fixed;
        }
    }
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
    println!(
        "  ny = {ny}, g = {g:.4} m/s²: KE at the end {:.1e} J",
        s.kinetic_energy()
    );
    -tip.y
}

/// Small deflection: the tip drop at `ny` across against Euler–Bernoulli, printed with the
/// Timoshenko shear term; returns (drop, Euler–Bernoulli).
fn sag(ny: usize, grad: GradientCorrection) -> (f64, f64) {
    let mat = material();
    let q = mat.density * G * H;
    let delta_eb = q * L.powi(4) / (8.0 * bending_stiffness(&mat));
    let delta_shear = q * L * L / (2.0 * 5.0 / 6.0 * mat.shear_modulus() * H);
    let defl = tip_drop(ny, grad, G, 0.6);
    println!(
        "cantilever {grad:?} ny = {ny}: tip deflection {defl:.5e} m vs Euler-Bernoulli {delta_eb:.5e} m ({:+.2} %), \
         with shear {:.5e} m ({:+.2} %)",
        100.0 * (defl / delta_eb - 1.0),
        delta_eb + delta_shear,
        100.0 * (defl / (delta_eb + delta_shear) - 1.0),
    );
    (defl, delta_eb)
}

/// Report rung: 4 and 8 across with the quadratic gradient, tip at x = L. Sanity bound: 10 %
/// at 8 across (measured figures in docs/validation.md).
#[test]
#[ignore = "report, minutes; run with cargo test --release -p porous_sph_core --test elastic_cantilever -- --ignored --nocapture"]
fn cantilever_sag_report() {
    sag(4, GradientCorrection::Quadratic);
    let (d, r) = sag(8, GradientCorrection::Quadratic);
    assert!((d / r - 1.0).abs() < 0.10, "deflection {d} vs {r}");
}

/// Finer rung of the small deflection: 16 across (about 20 minutes on one thread).
#[test]
#[ignore = "finer rung, about 20 minutes; run with cargo test --release -p porous_sph_core --test elastic_cantilever -- --ignored --nocapture sag_finer"]
fn cantilever_sag_finer_rung() {
    let (d, r) = sag(16, GradientCorrection::Quadratic);
    assert!((d / r - 1.0).abs() < 0.03, "deflection {d} vs {r}");
}

/// Heavy elastica: the large-deflection static tip drop of a cantilever under its own weight,
/// W = q L³/(E' I) (q = ρ g H): δ/L = 0.1235 at W = 1 and 0.6406 at W = 8 (issue 12's
/// reference values for the inextensible elastica; the linear theory's W/8 gives 0.125 and 1).
/// Printed at 4 and 8 across; asserted at 8 across within 10 % (the acceptance's 3 % and 5 %
/// need the finer rung, as the small deflection does; measured figures in docs/validation.md).
#[test]
#[ignore = "report, minutes; run with cargo test --release -p porous_sph_core --test elastic_cantilever -- --ignored --nocapture elastica"]
fn heavy_elastica_report() {
    let mat = material();
    for (w, reference) in [(1.0, 0.1235), (8.0, 0.6406)] {
        let g = w * bending_stiffness(&mat) / (mat.density * H * L.powi(3));
        let mut last = 0.0;
        for ny in [4, 8] {
            let drop = tip_drop(ny, GradientCorrection::Quadratic, g, 0.6) / L;
            println!(
                "elastica W = {w}: ny = {ny} tip drop / L = {drop:.4} vs {reference} ({:+.2} %)",
                100.0 * (drop / reference - 1.0)
            );
            last = drop;
        }
        assert!(
            (last / reference - 1.0).abs() < 0.10,
            "W = {w}: {last} vs {reference}"
        );
    }
}
