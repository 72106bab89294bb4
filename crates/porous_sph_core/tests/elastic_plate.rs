//! T5 oscillating plate (Gray, Monaghan & Swift 2001 [GMS01] §6.2; docs/validation.md):
//! a cantilevered plate in plane strain, made 3D with a thin periodic z axis, released with
//! the first bending mode's velocity profile. Measures the period against the thin-plate
//! value and the amplitude loss per period without physical damping.
//! Run the finer rung: cargo test --release -p porous_sph_core --test elastic_plate -- --ignored --nocapture
//!
//! Set-up (checked against [GMS01] as reproduced in SPHinXsys' oscillating-beam case):
//! plate length L = 0.2 m beyond the clamp, thickness H = 0.02 m, clamped over 0.06 m
//! (particles at x < 0 fixed, as ghosts that impose the clamp at its face x = 0,
//! `elastic::clamp`), E = 2e6 Pa, ν = 0.3975, ρ = 1000 kg/m³. Initial
//! velocity v_y(x) = V_f c0 f(x)/f(L) with c0 = sqrt(K/ρ) = 57.0 m/s (K the bulk modulus),
//! V_f = 0.01 (dimensionless: [GMS01] scales V_f by c0, so the tip starts at 0.57 m/s, not
//! 0.01 m/s), f(x) = M (cos kx − cosh kx) − N (sin kx − sinh kx), M = sin kL + sinh kL,
//! N = cos kL + cosh kL, kL = 1.875 (f(L)/Q = 1 with Q = 2(cos kL sinh kL − sin kL cosh kL)).
//! Reference period: ω² = E H² k⁴ / (12 ρ (1 − ν²)) (plane strain, E' = E/(1 − ν²)), which
//! gives T = 2π/ω = 0.2541 s.

mod elastic_common;

use elastic_common::{lattice, rest_of_with, H_OVER_DX};
use porous_sph_core::elastic::clamp::ClampMirror;
use porous_sph_core::elastic::stepper::{Constraint, Stepper};
use porous_sph_core::elastic::{ElasticMaterial, ElasticModel, GradientCorrection};
use porous_sph_core::{Periodicity, Vec3A};

const L: f64 = 0.2;
const H: f64 = 0.02;
const CLAMP: f64 = 0.06;
const KL: f64 = 1.875;
const VF: f64 = 0.01;
/// Periodic layers along z (the box must exceed twice the 2.4 dx support).
const NZ: usize = 5;
/// The reference period (s) of [GMS01] for the thick plate in plane strain.
pub const T_REF: f64 = 0.2541;

fn material(alpha: f64) -> ElasticMaterial {
    ElasticMaterial {
        youngs_modulus: 2.0e6,
        poisson_ratio: 0.3975,
        density: 1000.0,
        damping: 0.0,
        model: ElasticModel::Corotated,
        hourglass: alpha,
        wet_youngs_modulus: None,
    }
}

/// The reference period from the thin-plate formula (s).
fn reference_period(mat: &ElasticMaterial) -> f64 {
    let k = KL / L;
    let e_prime = mat.youngs_modulus / (1.0 - mat.poisson_ratio.powi(2));
    let omega = (e_prime * H * H * k.powi(4) / (12.0 * mat.density)).sqrt();
    2.0 * std::f64::consts::PI / omega
}

/// Tip-deflection history of the plate with `ny` particles across the thickness.
struct Run {
    period: f64,
    loss_per_period: f64,
    first_amplitude: f64,
    seconds: f64,
}

fn run_plate(ny: usize, alpha: f64, periods: f64, grad: GradientCorrection) -> Run {
    let started = std::time::Instant::now();
    let mat = material(alpha);
    let dx = (H / ny as f64) as f32;
    let nx = ((L + CLAMP) / dx as f64).round() as usize;
    let origin = Vec3A::new(-CLAMP as f32, -0.5 * H as f32, 0.0);
    let pos = lattice([nx, ny, NZ], dx, origin);
    let per = Periodicity::new(
        [false, false, true],
        Vec3A::new(-1.0, -1.0, 0.0),
        Vec3A::new(1.0, 1.0, NZ as f32 * dx),
    );
    let rest = rest_of_with(&pos, dx, &per, grad);
    let mut s = Stepper::new(&rest, &pos, mat.density);
    let c0 = (mat.bulk_modulus() / mat.density).sqrt();
    let (m, n) = (KL.sin() + KL.sinh(), KL.cos() + KL.cosh());
    let q = 2.0 * (KL.cos() * KL.sinh() - KL.sin() * KL.cosh());
    let shape = |x: f64| {
        let kx = KL * x / L;
        (m * (kx.cos() - kx.cosh()) - n * (kx.sin() - kx.sinh())) / q
    };
    let tip: Vec<usize> = (0..pos.len()).filter(|&i| i % nx == nx - 1).collect();
    let clamped: Vec<bool> = pos.iter().map(|p| p.x < 0.0).collect();
    for (i, p) in pos.iter().enumerate() {
        if clamped[i] {
            s.constraint[i] = Constraint::Fixed;
        } else {
            s.vel[i].y = VF * c0 * shape(p.x as f64);
        }
    }
    s.mirror = Some(ClampMirror::build(&rest, &pos, &clamped));
    let tip_y = |s: &Stepper| tip.iter().map(|&i| s.pos[i].y).sum::<f64>() / tip.len() as f64;
    let y0 = tip_y(&s);
    let dt = mat.max_time_step((H_OVER_DX * dx) as f64);
    let steps = (periods * T_REF / dt).ceil() as usize;
    // Zero crossings (interpolated times) and the extremum between consecutive ones.
    let mut crossings: Vec<f64> = Vec::new();
    let mut extrema: Vec<f64> = Vec::new();
    let mut cur_ext = 0.0f64;
    let mut prev = 0.0f64;
    for _ in 0..steps {
        s.step(&rest, &mat, dt).expect("plate step");
        let y = tip_y(&s) - y0;
        if y.abs() > cur_ext.abs() {
            cur_ext = y;
        }
        if prev != 0.0 && (prev < 0.0) != (y < 0.0) {
            let t = s.time - dt * y / (y - prev);
            crossings.push(t);
            extrema.push(cur_ext.abs());
            cur_ext = 0.0;
        }
        prev = y;
    }
    assert!(
        crossings.len() >= 2,
        "plate did not oscillate: crossings {crossings:?}"
    );
    // Half-period spacing of crossings; a period spans two.
    let halves: Vec<f64> = crossings.windows(2).map(|w| w[1] - w[0]).collect();
    let period = 2.0 * halves.iter().sum::<f64>() / halves.len() as f64;
    // Amplitude loss per period: extrema two apart (same sign), averaged.
    let losses: Vec<f64> = extrema.windows(3).map(|w| 1.0 - w[2] / w[0]).collect();
    let loss = if losses.is_empty() {
        f64::NAN
    } else {
        losses.iter().sum::<f64>() / losses.len() as f64
    };
    let seconds = started.elapsed().as_secs_f64();
    println!(
        "T5 {grad:?} ny = {ny} (dx = {:.2} mm, {} particles, {steps} steps, alpha = {alpha}): period {period:.4} s \
         ({:+.2} % vs {T_REF}), amplitude {:.4e} m, loss/period {:.2} %, crossings {crossings:.4?}, extrema {extrema:.4?}, {seconds:.1} s",
        dx * 1e3,
        pos.len(),
        100.0 * (period / T_REF - 1.0),
        extrema[0],
        100.0 * loss
    );
    Run {
        period,
        loss_per_period: loss,
        first_amplitude: extrema[0],
        seconds,
    }
}

/// The formula reproduces the quoted 0.2541 s (to 1e-4 s).
#[test]
fn reference_period_matches_literature() {
    let t = reference_period(&material(0.0));
    assert!((t - T_REF).abs() < 1e-4, "{t}");
}

/// CI rung: 4 particles across the thickness, quadratic gradient, 1.75 reference periods
/// (three zero crossings), the clamp imposed at its face (`elastic::clamp`). Measured
/// (session 18): period 0.2645 s (+4.09 %), loss 0.03 % a period; with the clamp particles
/// held at rest (session 17) 0.2750 s (+8.2 %). Bounds: period within 5 % of 0.2541 s,
/// amplitude loss < 5 % per period, first amplitude within 10 % of v_tip/ω (0.0230 m).
#[test]
fn t5_plate_ci_rung() {
    let r = run_plate(
        4,
        material_default_alpha(),
        1.75,
        GradientCorrection::Quadratic,
    );
    check(&r, 0.05);
}

/// Fine rung (issue 12 acceptance): 8 particles across, 2.5 periods: period within 5 %,
/// loss < 5 % per period. Measured (session 18): 0.2577 s (+1.42 %), loss −0.03 % a period,
/// 3.8 minutes on one thread (held clamp, session 17: 0.2629 s, +3.5 %).
#[test]
#[ignore = "minutes; run with cargo test --release -p porous_sph_core --test elastic_plate -- --ignored"]
fn t5_plate_fine_rung() {
    let r = run_plate(
        8,
        material_default_alpha(),
        2.5,
        GradientCorrection::Quadratic,
    );
    check(&r, 0.05);
}

/// Hourglass-coefficient sensitivity of the CI rung (report only).
#[test]
#[ignore = "report; run with cargo test --release -p porous_sph_core --test elastic_plate -- --ignored --nocapture"]
fn t5_plate_hourglass_sensitivity() {
    for alpha in [0.0, 0.05, 0.5, 1.0] {
        run_plate(4, alpha, 2.5, GradientCorrection::Quadratic);
    }
}

fn material_default_alpha() -> f64 {
    ElasticMaterial::default().hourglass
}

fn check(r: &Run, period_tol: f64) {
    let mat = material(0.0);
    let omega = 2.0 * std::f64::consts::PI / reference_period(&mat);
    let c0 = (mat.bulk_modulus() / mat.density).sqrt();
    let a_lin = VF * c0 / omega;
    assert!(
        (r.period / T_REF - 1.0).abs() < period_tol,
        "period {} s vs {T_REF}",
        r.period
    );
    assert!(
        r.loss_per_period.abs() < 0.05,
        "amplitude change {:.2} % per period",
        100.0 * r.loss_per_period
    );
    assert!(
        (r.first_amplitude / a_lin - 1.0).abs() < 0.10,
        "amplitude {} vs {a_lin}",
        r.first_amplitude
    );
    println!("checked in {:.1} s", r.seconds);
}

/// Resolution study of the period (report only): 4, 6, 8 across, both gradient
/// reconstructions, 1.5 reference periods.
#[test]
#[ignore = "report, minutes; run with cargo test --release -p porous_sph_core --test elastic_plate t5_plate_resolution -- --ignored --nocapture"]
fn t5_plate_resolution_study() {
    for grad in [GradientCorrection::Quadratic, GradientCorrection::Linear] {
        for ny in [4, 6, 8] {
            run_plate(ny, material_default_alpha(), 1.5, grad);
        }
    }
}
