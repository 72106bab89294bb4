//! Elastic bodies in the pipeline (issue 12): free fall, rest on a wall, spin, and the
//! two-way exchange of momentum with the liquid. Kernels are tested alone in
//! `crates/porous_sph_core/tests/elastic_*.rs`; these tests check the ECS wiring (masses,
//! rest volumes, dynamics, the Δt bound, contacts and the fluid's reaction).

use crate::common::*;
use bevy_ecs::prelude::*;
use glam::{DVec3, Vec3, Vec3A};
use porous_sph::core::fluid::density::solid_volumes;
use porous_sph::core::fluid::FluidParams;
use porous_sph::core::sampling::fill_box;
use porous_sph::core::Periodicity;
use porous_sph::prelude::*;

const DX: f32 = 0.01;

fn config(gravity: f32) -> SphConfig {
    SphConfig {
        spacing: DX,
        fluid: FluidParams {
            gravity: Vec3A::new(0.0, 0.0, -gravity),
            ..Default::default()
        },
        ..Default::default()
    }
}

fn soft() -> ElasticMaterial {
    ElasticMaterial {
        youngs_modulus: 1e5,
        poisson_ratio: 0.3,
        density: 1000.0,
        ..Default::default()
    }
}

/// A cube of `n`³ particles with its lowest corner's particle at `min`.
fn cube(min: Vec3A, n: u32) -> Vec<Vec3A> {
    let lo = min - Vec3A::splat(0.5 * DX);
    fill_box(lo, lo + Vec3A::splat(n as f32 * DX), DX)
}

/// (Σ m, Σ m x, Σ m v, Σ m x × v) of the particles with component `T`.
fn moments<T: Component>(w: &mut World) -> (f64, DVec3, DVec3, DVec3) {
    let mut q = w.query_filtered::<(&Position, &Velocity, &Mass), With<T>>();
    let mut out = (0.0, DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
    for (x, v, m) in q.iter(w) {
        let (x, v) = (x.0.as_dvec3(), v.0.as_dvec3());
        out.0 += m.0;
        out.1 += x * m.0;
        out.2 += v * m.0;
        out.3 += x.cross(v) * m.0;
    }
    out
}

fn largest_strain(w: &mut World) -> f32 {
    let mut q = w.query::<&ElasticRest>();
    q.iter(w)
        .flat_map(|r| r.deformation().iter())
        .map(|f| {
            // Rotation-free measure: |FᵀF − I| (Frobenius).
            let c = f.transpose() * *f - glam::Mat3A::IDENTITY;
            (c.x_axis.length_squared() + c.y_axis.length_squared() + c.z_axis.length_squared())
                .sqrt()
        })
        .fold(0.0, f32::max)
}

/// Free fall of an elastic cube: its centre of mass follows z0 − ½ g t² (the internal forces
/// sum to zero) within 1e-3 of the drop, and it does not deform (|FᵀF − I| < 1e-4; the f32
/// rounding of positions near z = 0.1 m is 7e-9 m, 7e-7 of a spacing, per step). The Δt of
/// the substeps is the elastic bound 0.3 h / c_p.
#[test]
fn elastic_cube_falls_freely_without_deforming() {
    let mut w = world_with(config(9.81));
    let pts = cube(Vec3A::new(0.0, 0.0, 0.1), 6);
    BodyBuilder::new("cube", Phase::Elastic, &pts)
        .elastic(ElasticBody::new(soft()))
        .spawn(&mut w)
        .expect("valid material");
    let (m, mx0, _, _) = moments::<Elastic>(&mut w);
    let t = 0.1;
    let substeps = advance(&mut w, t).expect("free fall");
    let (_, mx, mv, _) = moments::<Elastic>(&mut w);
    let drop = (mx0.z - mx.z) / m;
    // Symplectic Euler (kick, then drift) at a constant Δt drops ½ g t (t + Δt).
    let dt = soft().max_time_step(f64::from(1.2 * DX));
    let exact = 0.5 * 9.81 * t * (t + dt);
    assert!(
        ((drop - exact) / exact).abs() < 1e-3,
        "centre-of-mass drop {drop:.6e} m vs ½gt(t + Δt) = {exact:.6e} m"
    );
    assert!(
        ((mv.z / m) + 9.81 * t).abs() < 1e-3 * 9.81 * t,
        "v_z {}",
        mv.z / m
    );
    let strain = largest_strain(&mut w);
    println!(
        "free fall: drop {drop:.6e} m vs {exact:.6e} m, strain {strain:.3e}, {substeps} substeps"
    );
    assert!(strain < 1e-4, "largest |FᵀF − I| = {strain:.3e}");
    // Elastic bound: c_p = √((λ + 2μ)/ρ) = 11.6 m/s, Δt = 0.3 · 0.012 / 11.6 = 3.1e-4 s.
    let expected = (t / dt).ceil() as u32;
    assert!(
        substeps >= expected && substeps <= expected + 2,
        "{substeps} substeps, the elastic bound gives {expected}"
    );
}

/// A spinning free body (no gravity): angular momentum about its centre kept to 1e-5 over
/// 0.2 s (f32 positions; the f64 kernel test keeps it to 1e-8) and its shape undeformed
/// beyond the centrifugal strain ρ ω² r² / E ≈ 2e-5.
#[test]
fn spinning_elastic_body_keeps_its_angular_momentum() {
    let mut w = world_with(config(0.0));
    let pts = cube(Vec3A::new(0.0, 0.0, 0.0), 6);
    BodyBuilder::new("spinner", Phase::Elastic, &pts)
        .elastic(ElasticBody::new(soft()))
        .angular_velocity(Vec3::new(0.0, 3.0, 4.0))
        .spawn(&mut w)
        .expect("valid material");
    let angular = |w: &mut World| {
        let (m, mx, mv, l) = moments::<Elastic>(w);
        // About the centre of mass: L − X × P.
        l - (mx / m).cross(mv)
    };
    let l0 = angular(&mut w);
    advance(&mut w, 0.2).expect("spin");
    let l1 = angular(&mut w);
    let drift = (l1 - l0).length() / l0.length();
    println!("spin: angular momentum drift {drift:.3e}");
    assert!(
        drift < 1e-5,
        "angular momentum drift {drift:.3e} ({l0} → {l1})"
    );
    let strain = largest_strain(&mut w);
    assert!(strain < 2e-3, "largest |FᵀF − I| = {strain:.3e}");
}

/// An elastic cube released touching a wall floor (centres one spacing d0 apart), with
/// Kelvin–Voigt damping: it comes to rest on the floor without sinking into it (the
/// velocity-level contact keeps every centre at d0 from the floor's: lowest particle above
/// −1 % of a spacing), and its centre of mass sits lower than at spawn by the self-weight
/// compression of the lattice column, within 25 %: the lowest layer stands on the floor and
/// the weight of the k layers above gap k compresses it by k ρ g d0² / E, so the centre of
/// mass drops by (ρ g d0² / E)/n Σ_layers Σ_gaps below (uniaxial, laterally free; the
/// continuum ρ g H²/(3E) also counts the half cell under the lowest centres, which the floor
/// holds rigid). Measured: 7.22e-5 m against 8.99e-5 m at n = 6 (−20 %), 2.42e-4 against
/// 2.80e-4 at n = 10 (−13 %): friction at the floor holds the lowest layer's Poisson
/// spreading.
#[test]
fn elastic_cube_comes_to_rest_on_a_wall() {
    let mut w = world_with(config(9.81));
    let n = 6;
    let mut mat = soft();
    mat.damping = 20.0;
    let pts = cube(Vec3A::ZERO, n);
    BodyBuilder::new("cube", Phase::Elastic, &pts)
        .elastic(ElasticBody::new(mat))
        .spawn(&mut w)
        .expect("valid material");
    // Two layers at z = −dx, −2dx on the cube's lattice.
    let floor = cube(Vec3A::new(-4.0 * DX, -4.0 * DX, -2.0 * DX), 14)
        .into_iter()
        .filter(|p| p.z < -0.5 * DX)
        .collect::<Vec<_>>();
    spawn_boundary(&mut w, "floor", &floor);
    let (m, mx0, _, _) = moments::<Elastic>(&mut w);
    advance(&mut w, 0.5).expect("settle");
    let (_, mx, mv, _) = moments::<Elastic>(&mut w);
    let speed = mv.length() / m;
    assert!(speed < 1e-3, "still moving at {speed:.3e} m/s");
    let mut q = w.query_filtered::<&Position, With<Elastic>>();
    let lowest = q.iter(&w).map(|p| p.0.z).fold(f32::MAX, f32::min);
    assert!(
        lowest > -0.01 * DX,
        "lowest particle at z = {lowest:.4e} m (spawned at 0, one spacing above the floor)"
    );
    let sag = (mx0.z - mx.z) / m;
    let (rho, g, e) = (1000.0, 9.81, 1e5);
    let unit = rho * g * f64::from(DX * DX) / e;
    // Layer k (k = 0 lowest) drops by the compression of the gaps below it; gap i carries
    // the n − 1 − i layers above it.
    let chain: f64 = (0..n)
        .map(|k| (0..k).map(|i| f64::from(n - 1 - i)).sum::<f64>())
        .sum();
    let expected = unit * chain / f64::from(n);
    println!(
        "rest: sag {sag:.4e} m vs {expected:.4e} m, lowest {lowest:.3e} m, speed {speed:.2e} m/s"
    );
    assert!(
        ((sag - expected) / expected).abs() < 0.25,
        "sag {sag:.4e} m vs {expected:.4e} m"
    );
}

/// What [`compare_solid_volumes`] found: substeps checked, solid volumes compared, and the
/// ones that differed from a full recomputation.
#[derive(Resource, Default)]
struct VolumeCheck {
    substeps: u32,
    compared: u64,
    differing: u64,
}

/// Recomputes every solid volume ([AIS12] Eq. 4) from scratch on the state `Density` left
/// and counts the entries of the solids with a neighbour row that differ, bit for bit, from
/// the ones the stage kept or recomputed.
fn compare_solid_volumes(
    config: Res<SphConfig>,
    state: Res<SphState>,
    mut check: ResMut<VolumeCheck>,
) {
    let mut full = state.particles.clone();
    let v_lattice = 1.0
        / config
            .kernel
            .lattice_sum(config.nominal_h(), config.spacing);
    solid_volumes(
        &mut full,
        &state.neighbors,
        config.kernel,
        &config.periodic,
        v_lattice,
    );
    check.substeps += 1;
    for i in 0..full.len() {
        // A wall the list builder left without a row is read by nobody until it gets one.
        if full.phase[i].is_solid() && !state.neighbors.of(i).is_empty() {
            check.compared += 1;
            if full.volume[i].to_bits() != state.particles.volume[i].to_bits() {
                check.differing += 1;
            }
        }
    }
}

/// The density stage recomputes a solid's volume only where it or a solid in its list moved
/// since the cached value (a floor under a falling, deforming body keeps most of its volumes).
/// Quantity: every solid volume after `Density` on every substep, against a full
/// recomputation at the same positions with the same list. Reference: that recomputation.
/// Tolerance: bit-identical (the same sums in the same order). Run with the default Verlet
/// skin and with none (a list rebuilt every substep without skin no longer holds a pair
/// that has just left the support, so the cache must not trust it).
#[test]
fn cached_solid_volumes_equal_a_full_recomputation_beside_a_moving_body() {
    for skin_ratio in [0.2, 0.0] {
        let mut cfg = config(9.81);
        cfg.verlet_skin_ratio = skin_ratio;
        let mut w = world_with(cfg);
        let mut mat = soft();
        mat.damping = 20.0;
        BodyBuilder::new("cube", Phase::Elastic, &cube(Vec3A::ZERO, 5))
            .elastic(ElasticBody::new(mat))
            .velocity(Vec3::new(2.0, 0.0, -0.3))
            .spawn(&mut w)
            .expect("valid material");
        // A floor sampled finer than the spacing: its volumes stay below the lattice volume
        // that caps [AIS12] Eq. 4, so every solid neighbour it gains or loses shows in them.
        let fine = 0.7 * DX;
        let floor = fill_box(
            Vec3A::new(-4.0 * DX, -4.0 * DX, -2.5 * DX),
            Vec3A::new(10.0 * DX, 10.0 * DX, -DX),
            fine,
        );
        spawn_boundary(&mut w, "floor", &floor);
        w.init_resource::<VolumeCheck>();
        w.schedule_scope(SphSchedule, |_, s| {
            s.add_systems(
                compare_solid_volumes
                    .after(SphStepSystems::Density)
                    .before(SphStepSystems::Pressure),
            );
        });
        advance(&mut w, 0.05).expect("falling cube");
        let c = w.resource::<VolumeCheck>();
        println!(
            "skin {skin_ratio}: {} substeps, {} volumes compared, {} differ",
            c.substeps, c.compared, c.differing
        );
        assert!(c.substeps > 10, "only {} substeps checked", c.substeps);
        assert_eq!(
            c.differing, 0,
            "cached solid volumes differ (skin {skin_ratio})"
        );
        // The elastic plugin's part timers are reported and lie within their stage.
        let t = &w.resource::<SphStats>().total;
        let forces_parts: std::time::Duration = t
            .parts
            .iter()
            .filter(|(n, _)| n.starts_with("forces."))
            .map(|&(_, d)| d)
            .sum();
        assert!(t.part("forces.elastic") > std::time::Duration::ZERO);
        assert!(
            forces_parts <= t.forces,
            "{:?} > forces {:?}",
            t.parts,
            t.forces
        );
    }
}

/// Two-way coupling in a periodic box (no walls, no gravity): an elastic cube moving through
/// still liquid at 0.5 m/s slows down and the liquid takes up its momentum; the total
/// momentum Σ m v of liquid plus body stays at its initial value to 1e-4 of it (f32 sums of
/// the two sides' pair forces), and the body has given a measurable part (> 1 %) away.
#[test]
fn fluid_and_free_body_exchange_momentum_without_loss() {
    let (mut w, pts) = liquid_box();
    BodyBuilder::new("cube", Phase::Elastic, &pts)
        .elastic(ElasticBody::new(soft()))
        .velocity(Vec3::new(0.5, 0.0, 0.0))
        .spawn(&mut w)
        .expect("valid material");
    let p0 = moments::<Elastic>(&mut w).2 + moments::<Fluid>(&mut w).2;
    let body0 = moments::<Elastic>(&mut w).2;
    advance(&mut w, 0.03).expect("coupled run");
    let body = moments::<Elastic>(&mut w).2;
    let p1 = body + moments::<Fluid>(&mut w).2;
    let err = (p1 - p0).length() / p0.length();
    assert!(err < 1e-4, "momentum {p0} → {p1} (relative {err:.3e})");
    let given = (body0.x - body.x) / body0.x;
    println!("coupling: momentum error {err:.3e}, body gave {given:.3e}");
    assert!(given > 0.01, "the body gave {given:.3e} of its momentum");
}

/// The momentum tests' world: a fully periodic 0.16 m box of still liquid (no gravity) with a
/// hole for a 6³ cube whose lowest particle sits at 0.055 m, and the cube's lattice points.
fn liquid_box() -> (World, Vec<Vec3A>) {
    let l = 0.16;
    let mut cfg = config(0.0);
    cfg.periodic = Periodicity::new([true; 3], Vec3A::ZERO, Vec3A::splat(l));
    cfg.fluid.sound_speed = 20.0;
    cfg.fluid.artificial_viscosity = 0.05;
    cfg.fluid.boundary_friction = 0.05;
    let mut w = world_with(cfg);
    let body_min = Vec3A::splat(0.055);
    let body_max = body_min + Vec3A::splat(5.0 * DX);
    let fluid: Vec<Vec3A> = fill_box(Vec3A::ZERO, Vec3A::splat(l), DX)
        .into_iter()
        .filter(|p| {
            p.cmplt(body_min - Vec3A::splat(0.5 * DX)).any()
                || p.cmpgt(body_max + Vec3A::splat(0.5 * DX)).any()
        })
        .collect();
    porous_sph::ecs::spawn::spawn_fluid(&mut w, &fluid, Vec3::ZERO);
    (w, cube(body_min, 6))
}

/// Floating (issue 12, coarse CI rung): a stiff elastic block of density 500 kg/m³ in a
/// water layer (periodic in x and y, weakly compressible liquid) comes to rest with its
/// immersed fraction ρ_b/ρ_w = 0.5 within 10 % at dx = 1 cm (6 layers high; the acceptance's
/// 5 % is for the finer rungs). The immersed depth is the still surface's height far from
/// the block (mean top of the liquid plus dx/2) minus the block's bottom face (its lowest
/// particles minus dx/2). Its buoyancy is the reaction of the liquid's wall pressure
/// (two-way coupling): without it the block sinks to the floor.
#[test]
fn light_elastic_block_floats_half_immersed() {
    floats_half_immersed(None);
}

/// [`light_elastic_block_floats_half_immersed`] in an incompressible liquid: the buoyancy is
/// the reaction of the solve's ghost wall pressures. Open: after 1 s the block still bobs
/// (5e-2 m/s) at an immersed fraction of 0.39 (measured); it floats, but the run is not
/// settled, so it is not a CI check yet.
#[test]
#[ignore = "not settled after 1 s (immersed fraction 0.39, 5e-2 m/s); run by name"]
fn light_elastic_block_floats_half_immersed_in_incompressible_liquid() {
    floats_half_immersed(Some(Default::default()));
}

fn floats_half_immersed(incompressible: Option<porous_sph::core::fluid::IncompressibleSettings>) {
    let mut cfg = config(9.81);
    if let Some(settings) = incompressible {
        cfg.fluid.pressure_solver =
            porous_sph::core::fluid::PressureSolver::Incompressible(settings);
    }
    let (mut w, block) = floating_tank(cfg);
    let mut mat = soft();
    mat.density = 500.0;
    mat.damping = 20.0;
    BodyBuilder::new("block", Phase::Elastic, &block)
        .elastic(ElasticBody::new(mat))
        .spawn(&mut w)
        .expect("valid material");
    advance(&mut w, 1.0).expect("floating");
    let (m, _, mv, _) = moments::<Elastic>(&mut w);
    let (fraction, surface, bottom) = immersion::<Elastic>(&mut w);
    println!(
        "floating ({}): immersed fraction {fraction:.4} (surface {surface:.4} m, bottom {bottom:.4} m), \
         block speed {:.2e} m/s",
        if incompressible.is_some() { "incompressible" } else { "WCSPH" },
        mv.length() / m
    );
    assert!(
        (fraction - 0.5).abs() < 0.05,
        "immersed fraction {fraction:.4} vs ρ_b/ρ_w = 0.5"
    );
}

/// Side (m) of the floating tests' periodic tank, depth (m) of its water layer and particles
/// along a side of their cubic block.
const TANK: (f32, f32, u32) = (0.12, 0.08, 6);

/// The floating tests' tank with `cfg` (periodic in x and y): a water layer on a floor, and
/// the lattice points of a block centred in it with its bottom at the still surface (it sinks
/// in and settles).
fn floating_tank(mut cfg: SphConfig) -> (World, Vec<Vec3A>) {
    let ((l, depth, n_b), dx) = (TANK, DX);
    cfg.periodic = Periodicity::new([true, true, false], Vec3A::ZERO, Vec3A::new(l, l, 1.0));
    cfg.fluid.sound_speed = 20.0;
    cfg.fluid.artificial_viscosity = 0.1;
    cfg.fluid.boundary_friction = 0.1;
    let mut w = world_with(cfg);
    let hb = n_b as f32 * dx;
    let lo = Vec3A::new(
        0.5 * l - 0.5 * hb + 0.5 * dx,
        0.5 * l - 0.5 * hb + 0.5 * dx,
        depth + 0.5 * dx,
    );
    let fluid = fill_box(Vec3A::ZERO, Vec3A::new(l, l, depth), dx);
    porous_sph::ecs::spawn::spawn_fluid(&mut w, &fluid, Vec3::ZERO);
    let floor = fill_box(Vec3A::new(0.0, 0.0, -3.0 * dx), Vec3A::new(l, l, 0.0), dx);
    spawn_boundary(&mut w, "floor", &floor);
    (w, cube(lo, n_b))
}

/// (immersed fraction, still surface (m), bottom face (m)) of the floating block made of the
/// particles with `T`: the surface is the mean top of the liquid far from the block plus
/// dx/2, the bottom face its lowest particles minus dx/2.
fn immersion<T: Component>(w: &mut World) -> (f32, f32, f32) {
    let ((l, _, n_b), dx) = (TANK, DX);
    let hb = n_b as f32 * dx;
    let mut q = w.query_filtered::<&Position, With<T>>();
    let bottom = q.iter(w).map(|p| p.0.z).fold(f32::MAX, f32::min) - 0.5 * dx;
    let centre = q.iter(w).map(|p| Vec3A::from(p.0)).sum::<Vec3A>() / n_b.pow(3) as f32;
    // Surface far from the block: the highest liquid particles of the far columns, averaged.
    let mut q = w.query_filtered::<&Position, With<Fluid>>();
    let far: Vec<f32> = q
        .iter(w)
        .filter(|p| {
            let dxy = Vec3A::from(p.0) - centre;
            dxy.x.abs().min(l - dxy.x.abs()) > 0.5 * hb + 2.0 * dx
                || dxy.y.abs().min(l - dxy.y.abs()) > 0.5 * hb + 2.0 * dx
        })
        .map(|p| p.0.z)
        .collect();
    let top = far.iter().copied().fold(f32::MIN, f32::max);
    let skin: Vec<f32> = far.into_iter().filter(|z| *z > top - 0.5 * dx).collect();
    let surface = skin.iter().sum::<f32>() / skin.len() as f32 + 0.5 * dx;
    ((surface - bottom) / hb, surface, bottom)
}

/// [LAD08] Eq. 12 in the pipeline: a saturated porous elastic cube (fixed saturation S = 1,
/// no gravity, the paper's diffusion model, so its pore pressure is k_p S) swells freely by
/// ΔV/V = 3(1 − 2ν) η k_p / E: the interior's mean J − 1 within 5 % of it, for η = 1 and
/// η = 0.5 (the Biot coefficient scales it).
#[test]
fn saturated_porous_elastic_cube_swells_by_the_effective_stress() {
    for eta in [1.0, 0.5] {
        let mut w = world_with(config(0.0));
        let porous = PorousMaterial {
            pore_pressure_stiffness: 100.0,
            effective_stress_factor: eta,
            solid_density: 500.0,
            ..Default::default()
        };
        {
            let mut ps = w.resource_mut::<PorousSettings>();
            ps.materials.push(porous);
            ps.model = porous_sph::core::porous::DiffusionModel::Paper;
            ps.deformable = true;
        }
        let n = 8;
        let pts = cube(Vec3A::ZERO, n);
        let mat = ElasticMaterial {
            youngs_modulus: 1e5,
            poisson_ratio: 0.3,
            density: 500.0,
            damping: 20.0,
            ..Default::default()
        };
        BodyBuilder::new("sponge", Phase::Porous, &pts)
            .material(0)
            .saturation(1.0)
            .fixed_saturation(None)
            .elastic(ElasticBody::new(mat))
            .spawn(&mut w)
            .expect("registered material");
        advance(&mut w, 0.3).expect("swelling");
        let mut q = w.query::<&ElasticRest>();
        let rest = q.single(&w).expect("one elastic body");
        let interior: Vec<f64> = rest
            .deformation()
            .iter()
            .zip(&pts)
            .filter(|(_, p)| {
                let c = **p / DX;
                [c.x, c.y, c.z]
                    .iter()
                    .all(|&k| k > 1.5 && k < n as f32 - 2.5)
            })
            .map(|(f, _)| f64::from(f.determinant()) - 1.0)
            .collect();
        let got = interior.iter().sum::<f64>() / interior.len() as f64;
        let expected = 3.0 * (1.0 - 2.0 * 0.3) * eta * 100.0 / 1e5;
        println!("swelling η = {eta}: ΔV/V {got:.5e} vs {expected:.5e}");
        assert!(
            ((got - expected) / expected).abs() < 0.05,
            "η = {eta}: ΔV/V {got:.4e} vs {expected:.4e}"
        );
    }
}

/// Eq 11's momentum (issue 12): a dry porous elastic cube moving at 0.5 m/s through still
/// liquid in a fully periodic box absorbs liquid (to saturation at K = 1e-9 m²) and takes up
/// its momentum. Liquid plus body (each skeleton particle's dry plus absorbed mass times its
/// velocity) keep Σ m v to 1e-4 of it (measured 1.9e-8 at K = 1e-10 m², 1.6e-5 at 1e-9),
/// while the body absorbs more than its dry mass: a body that absorbed liquid at rest without
/// taking up its momentum would gain 0.5 m/s times the absorbed mass. Before, liquid moved by
/// the Darcy fluxes inside the body and forces acting on the inertia before the pore-water
/// solve's move changed the total by 1 % at 1e-9 (measured).
#[test]
fn porous_body_takes_up_the_momentum_of_the_liquid_it_absorbs() {
    for permeability in [1e-10, 1e-9] {
        let (err, absorbed) = absorb_while_moving(permeability);
        println!("absorbed momentum: K {permeability:.0e}, error {err:.3e}, absorbed {absorbed:.3} of the dry mass");
        assert!(
            absorbed > 1.0,
            "K {permeability:.0e}: absorbed only {absorbed:.4} of the dry mass"
        );
        assert!(err < 1e-4, "K {permeability:.0e}: momentum error {err:.3e}");
    }
}

/// Runs the cube of [`porous_body_takes_up_the_momentum_of_the_liquid_it_absorbs`] for
/// 0.03 s: (relative momentum error, liquid absorbed over the dry mass).
fn absorb_while_moving(permeability: f64) -> (f64, f64) {
    let (mut w, pts) = liquid_box();
    {
        let mut ps = w.resource_mut::<PorousSettings>();
        ps.materials.push(PorousMaterial {
            solid_density: 200.0,
            liquid_viscosity: 1e-3,
            ..PorousMaterial::with_scalar_permeability(permeability)
        });
        ps.deformable = true;
    }
    let mat = ElasticMaterial {
        density: 200.0,
        ..soft()
    };
    BodyBuilder::new("sponge", Phase::Porous, &pts)
        .material(0)
        .saturation(0.01)
        .elastic(ElasticBody::new(mat))
        .velocity(Vec3::new(0.5, 0.0, 0.0))
        .spawn(&mut w)
        .expect("registered material");
    // (Σ (dry + held) v, dry mass, held liquid) of the sponge.
    let body = |w: &mut World| -> (DVec3, f64, f64) {
        let mut q = w.query::<(&Velocity, &Mass, &AbsorbedMass, &Porous)>();
        q.iter(w)
            .fold((DVec3::ZERO, 0.0, 0.0), |(p, dry, wet), (v, m, a, c)| {
                let held = a.0 + c.seep_pending;
                (p + v.0.as_dvec3() * (m.0 + held), dry + m.0, wet + held)
            })
    };
    let (b0, dry, held0) = body(&mut w);
    let p0 = b0 + moments::<Fluid>(&mut w).2;
    advance(&mut w, 0.03).expect("coupled run");
    let (b1, _, held1) = body(&mut w);
    let p1 = b1 + moments::<Fluid>(&mut w).2;
    ((p1 - p0).length() / p0.length(), (held1 - held0) / dry)
}

/// Floating porous body (issue 12, coarse CI rung): a porous elastic block (φ = 0.7, dry
/// density 400 kg/m³) in a water layer floats dry, its immersed fraction within 0.05 of
/// ρ_dry/ρ_w = 0.4 (K = 1e-14 m²: it takes up no liquid in the run; measured 0.362, the same
/// 2 mm (0.2 dx) depth deficit as the 500 kg/m³ elastic block's 0.467 at this rung), and sinks
/// to the floor once saturated (bulk density 400 + 0.7 × 1000 = 1100 kg/m³; measured bottom
/// face 3 mm into the floor's contact skin): Eq 11's absorbed liquid adds to the weight, while
/// the liquid's reaction acts on the wet inertia.
#[test]
fn porous_block_floats_dry_and_sinks_saturated() {
    let dry = float_porous_block(0.0);
    println!(
        "porous floating: dry immersed fraction {:.4}, bottom {:.4} m",
        dry.0, dry.1
    );
    assert!(
        (dry.0 - 0.4).abs() < 0.05,
        "dry immersed fraction {:.4} vs ρ_dry/ρ_w = 0.4",
        dry.0
    );
    let wet = float_porous_block(1.0);
    println!("porous floating: saturated bottom {:.4} m", wet.1);
    assert!(
        wet.1 < DX,
        "the saturated block's bottom {:.4} m is not on the floor",
        wet.1
    );
}

/// Runs a porous block of saturation `s` spawned with its bottom at the still surface for
/// 1 s: (immersed fraction, bottom face height above the floor (m)).
fn float_porous_block(s: f64) -> (f32, f32) {
    let (mut w, block) = floating_tank(config(9.81));
    {
        let mut ps = w.resource_mut::<PorousSettings>();
        ps.materials.push(PorousMaterial {
            solid_density: 400.0,
            liquid_viscosity: 1e-3,
            ..PorousMaterial::with_scalar_permeability(1e-14)
        });
        ps.deformable = true;
    }
    let mat = ElasticMaterial {
        density: 400.0,
        damping: 20.0,
        ..soft()
    };
    BodyBuilder::new("block", Phase::Porous, &block)
        .material(0)
        .saturation(s)
        .elastic(ElasticBody::new(mat))
        .spawn(&mut w)
        .expect("registered material");
    advance(&mut w, 1.0).expect("floating");
    let (fraction, _, bottom) = immersion::<Porous>(&mut w);
    (fraction, bottom)
}

/// A body's surface friction: a negative or non-finite coefficient is refused at spawn with
/// the body's name; a valid one lands on the body entity as `SurfaceFriction`.
#[test]
fn surface_friction_is_checked_and_stored() {
    let mut w = world_with(SphConfig::default());
    let pts = [Vec3A::ZERO, Vec3A::new(0.01, 0.0, 0.0)];
    for bad in [-0.1f32, f32::NAN] {
        let e = BodyBuilder::new("plate", Phase::Boundary, &pts)
            .friction(bad)
            .spawn(&mut w)
            .expect_err("refused");
        assert!(e.to_string().contains("plate"), "{e}");
        assert!(e.to_string().contains("friction"), "{e}");
    }
    let body = BodyBuilder::new("plate", Phase::Boundary, &pts)
        .friction(0.2)
        .spawn(&mut w)
        .expect("spawned");
    assert_eq!(w.get::<SurfaceFriction>(body), Some(&SurfaceFriction(0.2)));
}
