//! The porous-only acceptance cases (T6, T7, the Darcy column) as scene files run through the
//! whole pipeline (scene → plugin schedule → components), against their closed-form
//! references. The same cases on the bare core solver (self-similar time steps, three
//! spacings) are in `crates/porous_sph_validation/tests/porous_cases.rs` and the report.

use crate::common::*;
use bevy_ecs::prelude::*;
use porous_sph::io::scene::{Material, Region, Shape};
use porous_sph::io::snapshot::frame_metrics;
use porous_sph::prelude::*;
use porous_sph_validation::analytic::{
    capillary_equilibrium_saturation, capillary_half_height, capillary_rise_height,
    darcy_ponded_flux,
};

/// (coordinate along `axis`, S) of every particle of the porous body `name`.
fn body_saturation(w: &mut World, name: &str, axis: usize) -> Vec<(f64, f64)> {
    let index = w
        .query::<&Body>()
        .iter(w)
        .find(|b| b.name == name)
        .unwrap_or_else(|| panic!("no body `{name}`"))
        .index();
    w.query::<(&Particle, &Position, &Saturation)>()
        .iter(w)
        .filter(|(p, _, _)| p.body() == index)
        .map(|(_, x, s)| (x.0[axis] as f64, s.0 as f64))
        .collect()
}

/// Layer means of `points` in bins of width `dx` starting at `origin`: (bin centre, mean S).
fn layer_means(points: &[(f64, f64)], origin: f64, dx: f64) -> Vec<(f64, f64)> {
    let mut bins: std::collections::BTreeMap<i64, (f64, usize)> = Default::default();
    for &(x, s) in points {
        let e = bins.entry(((x - origin) / dx).floor() as i64).or_default();
        e.0 += s;
        e.1 += 1;
    }
    bins.into_iter()
        .map(|(k, (s, n))| (origin + (k as f64 + 0.5) * dx, s / n as f64))
        .collect()
}

/// |g| of the scene (m/s²).
fn gravity(scene: &porous_sph::io::scene::Scene) -> f64 {
    scene.gravity.iter().map(|c| c * c).sum::<f64>().sqrt()
}

/// RMS over the layers of (S − exact(z)).
fn rms_against(profile: &[(f64, f64)], exact: impl Fn(f64) -> f64) -> f64 {
    (profile
        .iter()
        .map(|&(z, s)| (s - exact(z)).powi(2))
        .sum::<f64>()
        / profile.len() as f64)
        .sqrt()
}

/// First position where the layer profile crosses `level` going along the axis (linear).
fn crossing(profile: &[(f64, f64)], level: f64) -> Option<f64> {
    profile.windows(2).find_map(|w| {
        let ((x0, s0), (x1, s1)) = (w[0], w[1]);
        ((s0 - level) * (s1 - level) <= 0.0 && s0 != s1)
            .then(|| x0 + (level - s0) / (s1 - s0) * (x1 - x0))
    })
}

/// T6 through the pipeline: the column standing in its reservoir (`water_level` z = 0) rises
/// to the exact capillary equilibrium S(z) = 1 − (ρgz/k_c)^(1/α). Tolerances (docs/validation.md
/// T6): RMS(S − S_exact) < 0.03, z(S = 0.5) within one dx of 0.072 m, steady (the mean
/// saturation changes by < 1e-4 over the last 20 s), liquid conserved to 1e-9 relative.
#[test]
fn t6_scene_reaches_the_capillary_equilibrium_profile() {
    let (scene, _, mut w) = load_validation("t6_capillary_column");
    let (_, base) = frame_metrics(&mut w, 0, 0.0, None);
    let dx = scene.spacing;
    let column = scene
        .bodies
        .iter()
        .find(|b| b.name == "column")
        .expect("column");
    let Material::Porous(mat) = &scene.materials[&column.material] else {
        panic!("a porous material")
    };
    let (rho, kc, alpha) = (
        scene.fluid.density,
        mat.capillary_pressure,
        mat.capillary_alpha,
    );
    let g = gravity(&scene);
    advance(&mut w, scene.duration - 20.0).expect("T6 run");
    let before = frame_metrics(&mut w, 1, 0.0, Some(&base)).0.bodies[0].saturation_mean;
    advance(&mut w, 20.0).expect("T6 run");
    let (m, _) = frame_metrics(&mut w, 2, 0.0, Some(&base));
    let profile = layer_means(&body_saturation(&mut w, "column", 2), 0.0, dx);
    let z_max = capillary_rise_height(kc, rho, g);
    let exact = |z: f64| capillary_equilibrium_saturation(z, z_max, alpha);
    let rms = rms_against(&profile, exact);
    let z_half = crossing(&profile, 0.5).expect("S = 0.5 inside the column");
    let column = &m.bodies[0];
    println!(
        "T6 scene: RMS {rms:.3e}, z(S=0.5) {z_half:.4} m (exact {:.4}), S̄ {:.5} (Δ over 20 s {:.1e}), liquid Δ {:.1e}",
        capillary_half_height(z_max, alpha),
        column.saturation_mean,
        column.saturation_mean - before,
        m.liquid_mass_rel_change
    );
    assert_eq!(column.name, "column");
    assert!(rms < 0.03, "RMS(S − S_exact) = {rms}");
    assert!(
        (z_half - capillary_half_height(z_max, alpha)).abs() < dx,
        "z(S = 0.5) = {z_half} m"
    );
    assert!(
        (column.saturation_mean - before).abs() < 1e-4,
        "not steady: S̄ {before} → {}",
        column.saturation_mean
    );
    assert!(
        m.liquid_mass_rel_change.abs() < 1e-9,
        "liquid changed by {:e}",
        m.liquid_mass_rel_change
    );
}

/// T7 through the pipeline: the front x(S = 0.5) of the strip fed by its fixed S = 1 source
/// follows x ∝ √t. Tolerances (docs/validation.md T7): fitted exponent 0.50 ± 0.03 over ≥ 1.5
/// decades of t; profiles at t, 4t, 16t collapse against x/√t within 0.05 (mean |ΔS|); front
/// monotone; S ∈ [0, 1 + 1e-6]; the front 0.057 √t m of the 1D finite-volume solution within
/// 15 % (a magnitude check); liquid conserved to 1e-9 relative.
#[test]
fn t7_scene_front_grows_as_sqrt_t_and_profiles_collapse() {
    let (scene, _, mut w) = load_validation("t7_imbibition");
    let (_, base) = frame_metrics(&mut w, 0, 0.0, None);
    let dx = scene.spacing;
    let mut record: Vec<(f64, f64)> = Vec::new();
    let mut profiles = Vec::new();
    let mut t = 0.0;
    // Sample times: geometric (×1.1) from 5 ms, plus the collapse times 0.04, 0.16, 0.64 s.
    let mut times: Vec<f64> = std::iter::successors(Some(5e-3), |t| Some(t * 1.1))
        .take_while(|&t| t < scene.duration)
        .chain([0.04, 0.16, 0.64, scene.duration])
        .collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    let (mut s_min, mut s_max) = (f64::INFINITY, f64::NEG_INFINITY);
    for &target in &times {
        advance(&mut w, target - t).expect("T7 run");
        t = target;
        let strip = body_saturation(&mut w, "strip", 0);
        for &(_, s) in &strip {
            s_min = s_min.min(s);
            s_max = s_max.max(s);
        }
        let profile = layer_means(&strip, 0.0, dx);
        if let Some(x) = crossing(&profile, 0.5) {
            record.push((t, x));
        }
        if [0.04, 0.16, 0.64].contains(&target) {
            profiles.push((t, profile));
        }
    }
    let (m, _) = frame_metrics(&mut w, 1, 0.0, Some(&base));
    println!("T7 stage ms: {:?}, substeps {}", m.stage_ms, m.substeps);
    // Least-squares slope of log x against log t over fronts in [5 dx, 0.05 m].
    let fit: Vec<(f64, f64)> = record
        .iter()
        .filter(|&&(_, x)| x >= 5.0 * dx && x <= 0.05)
        .map(|&(t, x)| (t.ln(), x.ln()))
        .collect();
    let k = fit.len() as f64;
    let (mx, my) = (
        fit.iter().map(|p| p.0).sum::<f64>() / k,
        fit.iter().map(|p| p.1).sum::<f64>() / k,
    );
    let slope = fit.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
        / fit.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    let decades = (fit.last().expect("fit").0 - fit[0].0) / std::f64::consts::LN_10;
    let (t_last, x_last) = *record.last().expect("a front");
    let c = x_last / t_last.sqrt();
    // Collapse: mean |S_a(ξ) − S_b(ξ)| on ξ = x/√t ∈ [0, 0.08] m/√s.
    let at = |p: &(f64, Vec<(f64, f64)>), xi: f64| -> f64 {
        let x = xi * p.0.sqrt();
        let v = &p.1;
        if x <= v[0].0 {
            return v[0].1;
        }
        v.windows(2)
            .find(|w| x >= w[0].0 && x <= w[1].0)
            .map(|w| w[0].1 + (x - w[0].0) / (w[1].0 - w[0].0) * (w[1].1 - w[0].1))
            .unwrap_or(v[v.len() - 1].1)
    };
    let collapse = |a: usize, b: usize| -> f64 {
        (0..=400)
            .map(|q| {
                let xi = 0.08 * q as f64 / 400.0;
                (at(&profiles[a], xi) - at(&profiles[b], xi)).abs()
            })
            .sum::<f64>()
            / 401.0
    };
    let collapses = [collapse(0, 1), collapse(1, 2), collapse(0, 2)];
    println!(
        "T7 scene: exponent {slope:.4} over {decades:.2} decades ({} fronts), front {c:.4} √t m at t = {t_last}, collapse {collapses:.4?}, S ∈ [{s_min}, {s_max}], liquid Δ {:.1e}",
        fit.len(),
        m.liquid_mass_rel_change
    );
    assert!((slope - 0.5).abs() < 0.03, "front exponent {slope}");
    assert!(decades >= 1.5, "fit spans {decades} decades");
    assert!((c - 0.057).abs() < 0.15 * 0.057, "front {c} √t");
    assert!(
        record.windows(2).all(|w| w[1].1 >= w[0].1),
        "front not monotone"
    );
    for (i, d) in collapses.iter().enumerate() {
        assert!(*d < 0.05, "profiles {i}: mean difference {d}");
    }
    assert!(
        s_min >= 0.0 && s_max <= 1.0 + 1e-6,
        "S in [{s_min}, {s_max}]"
    );
    assert!(
        m.liquid_mass_rel_change.abs() < 1e-9,
        "liquid changed by {:e}",
        m.liquid_mass_rel_change
    );
}

/// Runs a Darcy-column scene and returns (measured flux, expected flux) in m/s: the flux is the
/// sink body's intake (`boundary_inflow`, negative) over the second half of the run, divided
/// by ρ_f, the cross-section and the time.
fn darcy_scene_flux(name: &str) -> (f64, f64) {
    let (scene, _, mut w) = load_validation(name);
    let expected = darcy_expected_flux(&scene);
    let (_, base) = frame_metrics(&mut w, 0, 0.0, None);
    let half = 0.5 * scene.duration;
    advance(&mut w, half).expect("Darcy column run");
    let (m1, _) = frame_metrics(&mut w, 1, 0.0, Some(&base));
    advance(&mut w, half).expect("Darcy column run");
    let (m2, _) = frame_metrics(&mut w, 2, 0.0, Some(&base));
    let taken = |m: &porous_sph::io::output::FrameMetrics| {
        -m.bodies
            .iter()
            .find(|b| b.name == "outflow")
            .expect("outflow body")
            .boundary_inflow
    };
    let Shape::Box { min, max } = &scene.bodies[0].shape else {
        panic!("the column is a box")
    };
    let area = (max[0] - min[0]) * (max[1] - min[1]);
    let q = (taken(&m2) - taken(&m1)) / (scene.fluid.density * area * half);
    let s_min = body_saturation(&mut w, "column", 2)
        .iter()
        .map(|p| p.1)
        .fold(f64::INFINITY, f64::min);
    println!(
        "{name}: q = {q:.5e} m/s, expected {expected:.5e} (error {:.2} %), column S_min {s_min:.6}, liquid Δ {:.1e}",
        100.0 * (q / expected - 1.0),
        m2.liquid_mass_rel_change
    );
    assert!(
        m2.liquid_mass_rel_change.abs() < 1e-9,
        "{name}: liquid changed by {:e}",
        m2.liquid_mass_rel_change
    );
    assert!(
        s_min > 0.999,
        "{name}: the column desaturated (S_min {s_min})"
    );
    (q, expected)
}

/// Darcy's law for the scene's column (body 0, a box, vertical): K_eff = ΣL_i/Σ(L_i/K_i) over
/// its horizontal layers (the material's K, overridden by box permeability regions, sampled
/// on the particle lattice), head h_p = pond water level − top face:
/// q = (K_eff/μ) ρ g (1 + h_p/L) (m/s).
fn darcy_expected_flux(scene: &porous_sph::io::scene::Scene) -> f64 {
    let column = &scene.bodies[0];
    let Material::Porous(mat) = &scene.materials[&column.material] else {
        panic!("a porous material")
    };
    let Shape::Box { min, max } = &column.shape else {
        panic!("the column is a box")
    };
    let dx = scene.spacing;
    let layers = ((max[2] - min[2]) / dx).round() as usize;
    let resistance: f64 = (0..layers)
        .map(|k| {
            let z = min[2] + (k as f64 + 0.5) * dx;
            let mut kz = mat.permeability.matrix()[2][2];
            for r in &column.permeability_regions {
                if let Region::Box { min, max } = &r.region {
                    if z >= min[2] && z <= max[2] {
                        kz = r.permeability.matrix()[2][2];
                    }
                }
            }
            dx / kz
        })
        .sum();
    let length = layers as f64 * dx;
    let k_eff = length / resistance;
    let pond = scene
        .bodies
        .iter()
        .find(|b| b.name == "pond")
        .expect("pond");
    let head = pond.water_level.expect("pond water level") - max[2];
    let g = gravity(scene);
    darcy_ponded_flux(
        k_eff,
        mat.liquid_viscosity,
        scene.fluid.density,
        g,
        head,
        length,
    )
}

/// Darcy column with a ponded head (one layer) through the pipeline: q = (K/μ) ρ g (1 + h_p/L)
/// within 2 % (docs/validation.md), liquid conserved to 1e-9, the column saturated.
#[test]
fn darcy_column_scene_with_ponded_head_flux_within_2_percent() {
    let (q, expected) = darcy_scene_flux("darcy_column");
    assert!(
        (expected - 1.4715e-3).abs() < 1e-7,
        "expected flux {expected}"
    );
    assert!(
        (q / expected - 1.0).abs() < 0.02,
        "q = {q}, expected {expected}"
    );
}

/// Two layers in series through the pipeline: the harmonic mean K_eff = ΣL_i/Σ(L_i/K_i) holds
/// with the `Darcy` model within 5 % (docs/validation.md).
#[test]
fn darcy_column_scene_two_layers_harmonic_mean_within_5_percent() {
    let (q, expected) = darcy_scene_flux("darcy_column_two_layers");
    assert!(
        (expected - 1.7836e-4).abs() < 1e-8,
        "expected flux {expected}"
    );
    assert!(
        (q / expected - 1.0).abs() < 0.05,
        "q = {q}, expected {expected}"
    );
}

/// An anisotropic, rotated permeability (principal 1e-9, 1e-9, 1e-10 m² on axes turned 0.5 rad
/// about x) through the pipeline: the vertical flux is Darcy's with K_zz (3.0686e-10 m²) within
/// 2 %, as the isotropic column (docs/validation.md). The pair law is the lattice fit of
/// `porous::anisotropy`; the projection nᵀKn gives 1.77× in the continuum.
#[test]
fn darcy_column_scene_anisotropic_rotated_k_flux_within_2_percent() {
    let (q, expected) = darcy_scene_flux("darcy_column_anisotropic");
    assert!(
        (expected - 4.5155e-4).abs() < 1e-7,
        "expected flux {expected}"
    );
    assert!(
        (q / expected - 1.0).abs() < 0.02,
        "q = {q}, expected {expected}"
    );
}

/// A saturated sponge held in air drains through its bottom face (seepage emission) to the
/// capillary equilibrium above that face, S(z) = 1 − (ρ g (z − z_face)/k_c)^(1/α), zero above
/// z_max = k_c/(ρg) (docs/validation.md: a sponge drains only below z_max). Tolerances as T6: RMS of
/// the layer means against the exact profile < 0.03; steady (S̄ changes < 1e-3 over the last
/// second); liquid (held + droplets + pending seepage + outflow) conserved to 1e-9 relative; what left is what
/// the sponge lost.
#[test]
fn sponge_drain_scene_reaches_the_capillary_equilibrium_above_its_face() {
    let (scene, _, mut w) = load_validation("sponge_drain_equilibrium");
    let (m0, base) = frame_metrics(&mut w, 0, 0.0, None);
    let sponge = &scene.bodies[0];
    let Material::Porous(mat) = &scene.materials[&sponge.material] else {
        panic!("a porous material")
    };
    let Shape::Box { min, .. } = &sponge.shape else {
        panic!("the sponge is a box")
    };
    let (rho, kc, alpha) = (
        scene.fluid.density,
        mat.capillary_pressure,
        mat.capillary_alpha,
    );
    let g = gravity(&scene);
    advance(&mut w, scene.duration - 1.0).expect("drain run");
    let before = frame_metrics(&mut w, 1, 0.0, Some(&base)).0.bodies[0].saturation_mean;
    advance(&mut w, 1.0).expect("drain run");
    let (m, _) = frame_metrics(&mut w, 2, 0.0, Some(&base));
    let profile = layer_means(&body_saturation(&mut w, "sponge", 2), min[2], scene.spacing);
    let z_max = capillary_rise_height(kc, rho, g);
    let exact = |z: f64| capillary_equilibrium_saturation(z - min[2], z_max, alpha);
    let rms = rms_against(&profile, exact);
    let s_mean = m.bodies[0].saturation_mean;
    let pending: f64 = w.query::<&Porous>().iter(&w).map(|p| p.seep_pending).sum();
    let lost = m0.bodies[0].absorbed_mass - m.bodies[0].absorbed_mass;
    println!(
        "drain: RMS {rms:.4}, S̄ {s_mean:.4} (Δ over 1 s {:.1e}), bottom layer S {:.4} (exact {:.4}), lost {lost:.5e} kg, outflow {:.5e} kg + in flight {:.3e} kg + pending {pending:.2e} kg, {} droplets, liquid Δ {:.1e}",
        s_mean - before,
        profile[0].1,
        exact(profile[0].0),
        m.outflow_mass,
        m.fluid_mass,
        m.emitted_particles,
        m.liquid_mass_rel_change
    );
    assert!(rms < 0.03, "RMS(S − S_exact) = {rms}");
    assert!(
        (s_mean - before).abs() < 1e-3,
        "not steady: {before} → {s_mean}"
    );
    assert!(
        m.liquid_mass_rel_change.abs() < 1e-9,
        "liquid changed by {:e}",
        m.liquid_mass_rel_change
    );
    assert!(
        (lost - m.outflow_mass - m.fluid_mass - pending).abs() < 1e-9 * m0.liquid_mass,
        "lost {lost} ≠ outflow {} + droplets {} + pending {pending}",
        m.outflow_mass,
        m.fluid_mass
    );
}
