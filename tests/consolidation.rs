//! T11, Terzaghi's one-dimensional consolidation (issue 12; docs/validation.md): the implicit
//! pore-water solve of a deforming saturated skeleton against the analytic series.
//!
//! A saturated porous elastic column H = 0.1 m tall, periodic in x and y, at dx = H/(N + ½):
//! a clamped base layer centred at −dx/2 (rigid, the clamp imposed at its face z = 0;
//! permeability 1e-20 m², so the base is impermeable at that face), N coupled layers at
//! dx/2 … H − dx, and the drained face at z = H (fixed saturation at P^w = 0, the column's
//! permeability), which carries the load q = 1 kPa, ramped in 5 ms; no gravity. E = 1e5 Pa,
//! ν = 0.25 (E_oed = 1.2e5 Pa), K = 1e-10 m², μ = 1e-3 Pa·s, φ0 = 0.7, dry density 600 kg/m³,
//! η = 1, k_p = 0: c_v = K E_oed/μ = 0.012 m²/s, T_v = c_v t/H². Degree of consolidation (the
//! drained layer's settlement over q H/E_oed = 0.833 mm) U = 1 − Σ 2/M² exp(−M² T_v),
//! M = (2m + 1)π/2; pore pressure u/q = Σ (2/M) sin(M z'/H) exp(−M² T_v), z' = H − z the
//! depth below the drained face, read at the lowest coupled layer.

use crate::common::*;
use bevy_ecs::prelude::*;
use glam::Vec3A;
use porous_sph::core::fluid::FluidParams;
use porous_sph::core::porous::Permeability;
use porous_sph::core::sampling::fill_box;
use porous_sph::core::Periodicity;
use porous_sph::prelude::*;
use std::collections::HashMap;

/// Permeability of the clamped base layer (m²), the smallest a scene accepts: its pairs with
/// the column take the harmonic mean 2e-20 m², so the base is impermeable at its face.
const BASE_PERMEABILITY: f64 = 1e-20;

/// Column height H (m): the clamp's face to the drained layer's centre.
const HEIGHT: f64 = 0.1;
/// Load q (Pa).
const LOAD: f64 = 1e3;
/// Oedometric modulus E(1 − ν)/((1 + ν)(1 − 2ν)) (Pa) at E = 1e5 Pa, ν = 0.25.
const OEDOMETRIC_MODULUS: f64 = 1.2e5;
/// Consolidation coefficient c_v = K E_oed/μ (m²/s).
const CV: f64 = 1e-10 * OEDOMETRIC_MODULUS / 1e-3;

/// Terzaghi's degree of consolidation U(T_v).
fn degree(tv: f64) -> f64 {
    1.0 - (0..200)
        .map(|m| {
            let big = (2 * m + 1) as f64 * std::f64::consts::FRAC_PI_2;
            2.0 / (big * big) * (-big * big * tv).exp()
        })
        .sum::<f64>()
}

/// Terzaghi's excess pore pressure u/q at depth `depth` below the drained face.
fn pore_pressure(tv: f64, depth: f64) -> f64 {
    (0..200)
        .map(|m| {
            let big = (2 * m + 1) as f64 * std::f64::consts::FRAC_PI_2;
            2.0 / big * (big * depth / HEIGHT).sin() * (-big * big * tv).exp()
        })
        .sum()
}

/// One sample of the run: (T_v, U, base u/q).
struct Sample {
    tv: f64,
    degree: f64,
    base_pressure: f64,
}

/// Runs the column with `layers` coupled layers below the drained one, `across` particles
/// periodic in x and y, and samples it at `times` (T_v).
fn consolidate(layers: u32, across: u32, times: &[f64]) -> (Vec<Sample>, f64) {
    let dx = (HEIGHT / (f64::from(layers) + 0.5)) as f32;
    let width = across as f32 * dx;
    let mut cfg = SphConfig {
        spacing: dx,
        fluid: FluidParams {
            gravity: Vec3A::ZERO,
            ..Default::default()
        },
        ..Default::default()
    };
    cfg.periodic = Periodicity::new(
        [true, true, false],
        Vec3A::ZERO,
        Vec3A::new(width, width, 1.0),
    );
    let mut w = world_with(cfg);
    let floor = fill_box(
        Vec3A::new(0.0, 0.0, -4.0 * dx),
        Vec3A::new(width, width, -dx),
        dx,
    );
    BodyBuilder::new("base", Phase::Boundary, &floor)
        .spawn(&mut w)
        .expect("a wall");
    {
        let mut ps = w.resource_mut::<PorousSettings>();
        ps.materials.push(PorousMaterial {
            porosity: 0.7,
            permeability: Permeability::isotropic(1e-10),
            liquid_viscosity: 1e-3,
            pore_pressure_stiffness: 0.0,
            effective_stress_factor: 1.0,
            solid_density: 600.0,
            ..Default::default()
        });
        ps.deformable = true;
    }
    // Layer centres at −dx/2 (clamped, its face at the base z = 0), dx/2, …, H − dx (coupled)
    // and H (drained, loaded): dx = H/(layers + 1/2).
    let column = fill_box(
        Vec3A::new(0.0, 0.0, -dx),
        Vec3A::new(width, width, HEIGHT as f32 + 0.5 * dx),
        dx,
    );
    let drained = HEIGHT as f32;
    let in_drained: Vec<bool> = column.iter().map(|p| p.z > drained - 0.25 * dx).collect();
    let clamped: Vec<bool> = column.iter().map(|p| p.z < 0.0).collect();
    let k = |base: bool| {
        let k = if base { BASE_PERMEABILITY } else { 1e-10 };
        [[k, 0.0, 0.0], [0.0, k, 0.0], [0.0, 0.0, k]]
    };
    let permeability: Vec<[[f64; 3]; 3]> = clamped.iter().map(|&c| k(c)).collect();
    let mat = ElasticMaterial {
        youngs_modulus: 1e5,
        poisson_ratio: 0.25,
        density: 600.0,
        damping: 5.0,
        ..Default::default()
    };
    let body = BodyBuilder::new("column", Phase::Porous, &column)
        .material(0)
        .saturation(1.0)
        .permeability(&permeability)
        .fixed_saturation_where(&in_drained)
        .clamped(&clamped)
        .elastic(ElasticBody::new(mat))
        .spawn(&mut w)
        .expect("registered material");
    let band = Vec3A::new(0.0, 0.0, 0.25 * dx);
    w.entity_mut(body).insert(SurfaceLoad::new(
        Vec3A::new(-1.0, -1.0, drained) - band,
        Vec3A::new(1.0, 1.0, drained) + band,
        Vec3A::new(0.0, 0.0, -LOAD as f32),
        0.005,
    ));
    measure(&mut w, dx, times)
}

/// Samples a prepared T11 world (spacing `dx`, drained layer centre at H, clamped base layer
/// centre at −dx/2, lowest coupled layer at dx/2) at `times` (T_v); returns the samples and
/// the last U.
fn measure(w: &mut World, dx: f32, times: &[f64]) -> (Vec<Sample>, f64) {
    let drained = HEIGHT as f32;
    let mut z0: HashMap<u64, f32> = HashMap::new();
    {
        let mut q = w.query::<(&Particle, &Position)>();
        for (p, x) in q.iter(w) {
            z0.insert(p.id(), x.0.z);
        }
    }
    // Held liquid: absorbed plus what waits at a seepage face (none here: the base is a wall).
    let liquid = |w: &mut World| {
        let mut q = w.query::<(&AbsorbedMass, &Porous)>();
        q.iter(w).map(|(m, c)| m.0 + c.seep_pending).sum::<f64>()
    };
    let liquid0 = liquid(w);
    let (bottom, lowest) = (-0.5 * dx, 0.5 * dx);
    let layer_mean = |w: &mut World, z: f32| {
        let mut q = w.query::<(&Particle, &Position)>();
        let v: Vec<f64> = q
            .iter(w)
            .filter(|(p, _)| {
                z0.get(&p.id())
                    .is_some_and(|&zi| (zi - z).abs() < 0.25 * dx)
            })
            .map(|(_, x)| f64::from(x.0.z))
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    let span0 = layer_mean(w, drained) - layer_mean(w, bottom);
    let final_compression = LOAD * HEIGHT / OEDOMETRIC_MODULUS;
    let mut out = Vec::new();
    let mut compression = 0.0;
    for &tv in times {
        let t = tv * HEIGHT * HEIGHT / CV;
        let now = w.resource::<SphState>().time;
        advance(w, t - now).expect("consolidation run");
        compression = span0 - (layer_mean(w, drained) - layer_mean(w, bottom));
        let mut q = w.query::<&ElasticRest>();
        let rest = q.single(w).expect("one elastic body");
        let base: Vec<f64> = rest
            .ids()
            .iter()
            .zip(rest.pore_water())
            .filter(|(id, _)| z0.get(id).is_some_and(|&z| (z - lowest).abs() < 0.25 * dx))
            .map(|(_, &p)| p)
            .collect();
        let base_pressure = base.iter().sum::<f64>() / base.len() as f64 / LOAD;
        if std::env::var("T11_PROFILE").is_ok() {
            let mut prof: std::collections::BTreeMap<i64, (f64, usize)> = Default::default();
            for (id, &p) in rest.ids().iter().zip(rest.pore_water()) {
                let k = (f64::from(z0[id]) / f64::from(dx)).floor() as i64;
                let e = prof.entry(k).or_default();
                e.0 += p;
                e.1 += 1;
            }
            let tvn = w.resource::<SphState>().time * CV / (HEIGHT * HEIGHT);
            for (k, (sum, c)) in prof {
                let z = (k as f64 + 0.5) * f64::from(dx);
                println!(
                    "  layer {k}: u/q {:.4} analytic {:.4}",
                    sum / c as f64 / LOAD,
                    pore_pressure(tvn, HEIGHT - z)
                );
            }
        }
        out.push(Sample {
            tv: w.resource::<SphState>().time * CV / (HEIGHT * HEIGHT),
            degree: compression / final_compression,
            base_pressure,
        });
    }
    let st = w.resource::<SphStats>();
    for (name, d) in st.total.named() {
        println!("  stage {name}: {:.3} s", d.as_secs_f64());
    }
    println!("  substeps {}", st.substeps);
    let pw = w.resource::<PoreWater>();
    println!(
        "T11 dx {dx} m: last solve {} unknowns, {} CG iterations, residual {:.2e} (saturation)",
        pw.last_unknowns, pw.last_iterations, pw.last_residual
    );
    // Liquid: what the body holds changes by what the drained face took (booked as negative
    // inflow), to round-off; and with incompressible grains the water expelled is the
    // column's volume loss, ρ_f A × compression (the area is the periodic cross-section).
    let held = liquid(w) - liquid0;
    let booked = w.resource::<SphLedger>().inflow_mass;
    let cfg = w.resource::<SphConfig>().clone();
    let area = f64::from(cfg.periodic.length.x * cfg.periodic.length.y);
    let expelled = -booked / (f64::from(cfg.fluid.rest_density) * area * compression);
    println!(
        "T11 liquid: held {held:.6e} kg, booked {booked:.6e} kg (balance {:.2e} of the liquid), \
         expelled / (ρ A compression) = {expelled:.4}",
        (held - booked).abs() / liquid0
    );
    assert!(
        (held - booked).abs() < 1e-9 * liquid0,
        "liquid balance: held {held:.6e} vs booked {booked:.6e}"
    );
    assert!(
        (expelled - 1.0).abs() < 0.02,
        "expelled water {expelled:.4} of the column's volume loss"
    );
    (out, compression / final_compression)
}

/// The T_v of the acceptance.
const TIMES: [f64; 4] = [0.1, 0.2, 0.5, 1.0];

/// T11 at the CI rung, the shipped scene `t11_terzaghi.ron` (20.5 layers, dx = 4.88 mm): U within
/// 0.03 and the base pore pressure within 0.05 q of Terzaghi's series at T_v = 0.1, 0.2, 0.5, 1;
/// the liquid the body holds changes by what the drained face took, to 1e-9 of it; the water
/// expelled is the column's volume loss ρ_f A Δh within 2 % (incompressible grains).
#[test]
fn terzaghi_consolidation_follows_the_analytic_series() {
    let (scene, _, mut w) = load_validation("t11_terzaghi");
    let dx = scene.spacing as f32;
    assert!(
        (HEIGHT / scene.spacing - 20.5).abs() < 1e-9,
        "the scene is the 20-layer rung"
    );
    let (samples, _) = measure(&mut w, dx, &TIMES);
    assert_close_to_terzaghi(&samples, scene.spacing);
}

/// T11 at the finer rung (40.5 layers, dx = 2.47 mm), same tolerances; about ten minutes.
#[test]
#[ignore = "finer rung: cargo test --release --test integration -- --ignored terzaghi"]
fn terzaghi_consolidation_finer_rung() {
    let (samples, _) = consolidate(40, 6, &TIMES);
    assert_close_to_terzaghi(&samples, HEIGHT / 40.0);
}

fn assert_close_to_terzaghi(samples: &[Sample], dx: f64) {
    for s in samples {
        let u = degree(s.tv);
        let p = pore_pressure(s.tv, HEIGHT - 0.5 * dx);
        println!(
            "T11 T_v {:.3}: U {:.4} (Terzaghi {u:.4}), base u/q {:.4} (Terzaghi {p:.4})",
            s.tv, s.degree, s.base_pressure
        );
    }
    for s in samples {
        let u = degree(s.tv);
        let p = pore_pressure(s.tv, HEIGHT - 0.5 * dx);
        assert!(
            (s.degree - u).abs() < 0.03,
            "T_v {:.3}: U {:.4} vs {u:.4}",
            s.tv,
            s.degree
        );
        assert!(
            (s.base_pressure - p).abs() < 0.05,
            "T_v {:.3}: base u/q {:.4} vs {p:.4}",
            s.tv,
            s.base_pressure
        );
    }
}
