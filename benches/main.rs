//! Criterion benches (one binary): neighbour search (grid, kiddo, brute force, the bare
//! cell-list enumeration floor), the CSR build, the density and force passes, whole fluid
//! substeps at 10 k and 100 k particles, the porous stages and the deformable skeleton's
//! overhead (`porous_elastic`). Run with
//! `cargo bench --bench sph` (one group: `cargo bench --bench sph -- substep`).

use bevy_ecs::prelude::*;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use glam::{Vec3, Vec3A};
use porous_sph::core::fluid::{density, forces, FluidParams};
use porous_sph::core::kernel::SUPPORT_RATIO;
use porous_sph::core::neighbors::{brute_force, kd_tree, CellGrid};
use porous_sph::core::rng::SplitMix64;
use porous_sph::core::state::{ParticleArrays, NO_BODY};
use porous_sph::core::{Kernel, Periodicity, Phase};
use porous_sph::ecs::spawn::spawn_fluid;
use porous_sph::prelude::*;

const DX: f32 = 0.01;

/// A jittered cubic lattice of n³ points (±10 % of dx), h = 1.2 dx: about 58 neighbours.
fn lattice(n: usize) -> Vec<Vec3A> {
    let mut r = SplitMix64::new(1);
    let mut out = Vec::with_capacity(n * n * n);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let jitter = Vec3A::new(r.next_f32() - 0.5, r.next_f32() - 0.5, r.next_f32() - 0.5)
                    * (0.2 * DX);
                out.push(Vec3A::new(i as f32, j as f32, k as f32) * DX + jitter);
            }
        }
    }
    out
}

fn sorted(pos: &[Vec3A]) -> (CellGrid, Vec<Vec3A>, Vec<f32>) {
    let h = 1.2 * DX;
    let (grid, perm) = CellGrid::build(pos, SUPPORT_RATIO * h, &Periodicity::none());
    let sp: Vec<Vec3A> = perm.iter().map(|&k| pos[k as usize]).collect();
    (grid, sp, vec![h; pos.len()])
}

fn neighbor_search(c: &mut Criterion) {
    let mut g = c.benchmark_group("neighbors");
    g.sample_size(10);
    for n in [22usize, 46] {
        let pos = lattice(n);
        let (grid, sp, h) = sorted(&pos);
        let per = Periodicity::none();
        let count = n * n * n;
        g.bench_with_input(
            BenchmarkId::new("bare_enumeration", count),
            &count,
            |b, _| b.iter(|| grid.for_each_pair_count(&sp, &h, SUPPORT_RATIO, &per)),
        );
        g.bench_with_input(BenchmarkId::new("grid_csr", count), &count, |b, _| {
            b.iter(|| grid.neighbor_list(&sp, &h, SUPPORT_RATIO, &per))
        });
        g.bench_with_input(
            BenchmarkId::new("grid_sort_and_csr", count),
            &count,
            |b, _| {
                b.iter(|| {
                    let (grid, sp, h) = sorted(&pos);
                    grid.neighbor_list(&sp, &h, SUPPORT_RATIO, &per)
                })
            },
        );
        g.bench_with_input(BenchmarkId::new("kiddo", count), &count, |b, _| {
            b.iter(|| kd_tree(&sp, &h, SUPPORT_RATIO))
        });
    }
    let small = lattice(12);
    let (_, sp, h) = sorted(&small);
    g.bench_function("brute_force/1728", |b| {
        b.iter(|| brute_force(&sp, &h, SUPPORT_RATIO, &Periodicity::none()))
    });
    g.finish();
}

fn passes(c: &mut Criterion) {
    let mut g = c.benchmark_group("passes");
    g.sample_size(10);
    let n = 46;
    let pos = lattice(n);
    let (grid, sp, h) = sorted(&pos);
    let per = Periodicity::none();
    let nl = grid.neighbor_list(&sp, &h, SUPPORT_RATIO, &per);
    let kernel = Kernel::default();
    let mut p = ParticleArrays::default();
    let m = 1000.0 / kernel.lattice_sum(h[0], DX) as f64;
    for (i, x) in sp.iter().enumerate() {
        p.push(i as u64, Phase::Fluid, NO_BODY, *x, Vec3A::ZERO, m, h[0]);
    }
    let fp = FluidParams::default();
    density::fluid_density(&mut p, &nl, kernel, &per, 1000.0);
    g.bench_function("density/97336", |b| {
        b.iter(|| density::fluid_density(&mut p, &nl, kernel, &per, 1000.0))
    });
    g.bench_function("forces/97336", |b| {
        b.iter(|| forces::fluid_accelerations(&mut p, &nl, kernel, &per, &fp))
    });
    // The pipeline's Verlet list (skin 0.2 h, the default `verlet_skin_ratio`) and the
    // support list cut from it once a substep: what the cut costs and what it saves.
    let skin = 0.2 * h[0];
    let (vgrid, vperm) = CellGrid::build(&pos, SUPPORT_RATIO * h[0] + skin, &per);
    let vp: Vec<Vec3A> = vperm.iter().map(|&k| pos[k as usize]).collect();
    let verlet = vgrid.verlet_list(&vp, &h, SUPPORT_RATIO, skin, &per, None);
    let mut q = ParticleArrays::default();
    for (i, x) in vp.iter().enumerate() {
        q.push(i as u64, Phase::Fluid, NO_BODY, *x, Vec3A::ZERO, m, h[0]);
    }
    let mut cut = porous_sph::core::NeighborList::default();
    verlet.retain_within_into(&vp, &h, SUPPORT_RATIO, &per, |_| true, &mut cut);
    density::fluid_density(&mut q, &verlet, kernel, &per, 1000.0);
    g.bench_function("density_on_verlet_list/97336", |b| {
        b.iter(|| density::fluid_density(&mut q, &verlet, kernel, &per, 1000.0))
    });
    g.bench_function("support_cut/97336", |b| {
        b.iter(|| verlet.retain_within_into(&vp, &h, SUPPORT_RATIO, &per, |_| true, &mut cut))
    });
    g.bench_function("density_on_support_cut/97336", |b| {
        b.iter(|| density::fluid_density(&mut q, &cut, kernel, &per, 1000.0))
    });
    g.finish();
}

fn substep_world(n: usize) -> World {
    let mut w = World::new();
    install(&mut w);
    w.resource_mut::<SphConfig>().spacing = DX;
    w.resource_mut::<SphConfig>().fluid.gravity = Vec3A::ZERO;
    spawn_fluid(&mut w, &lattice(n), Vec3::ZERO);
    for _ in 0..3 {
        step(&mut w).expect("substep");
    }
    w
}

fn substeps(c: &mut Criterion) {
    let mut g = c.benchmark_group("substep");
    g.sample_size(10);
    for n in [22usize, 46] {
        let mut w = substep_world(n);
        g.bench_with_input(BenchmarkId::new("fluid_only", n * n * n), &n, |b, _| {
            b.iter(|| step(&mut w).expect("substep"))
        });
    }
    g.finish();
}

/// Loads a bench scene from `benches/scenes` and runs it to `t` seconds.
fn scene_world(name: &str, t: f64) -> World {
    scene_world_in("benches/scenes", name, t)
}

/// Loads scene `name` from `folder` (relative to the repository) and runs it to `t` seconds.
fn scene_world_in(folder: &str, name: &str, t: f64) -> World {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(folder);
    let scene = porous_sph::io::scene::load_scene(&dir.join(format!("{name}.ron")))
        .unwrap_or_else(|e| panic!("{e}"));
    let build = porous_sph::io::spawn::build_scene(&scene, &dir).unwrap_or_else(|e| panic!("{e}"));
    let mut w = World::new();
    install(&mut w);
    build.spawn_into(&mut w).unwrap_or_else(|e| panic!("{e}"));
    advance(&mut w, t).expect("warm-up");
    w
}

/// Mean stage times (ms per substep) since `before`, for the printed breakdown.
fn stage_breakdown(w: &World, before: &SphStats) -> String {
    let now = w.resource::<SphStats>();
    let n = (now.substeps - before.substeps).max(1) as f64;
    let mut out = Vec::new();
    let (a, b) = (now.total.named(), before.total.named());
    for ((name, t1), (_, t0)) in a.iter().zip(b.iter()) {
        out.push(format!("{name} {:.2}", (*t1 - *t0).as_secs_f64() * 1e3 / n));
    }
    for &(name, t1) in &now.total.parts {
        let t0 = before.total.part(name);
        out.push(format!(
            "{name} {:.2}",
            t1.saturating_sub(t0).as_secs_f64() * 1e3 / n
        ));
    }
    out.join(", ")
}

/// The porous overhead: whole substeps of the sponge pour (8000 porous particles, dx = 2.5 mm,
/// after 0.3 s of pouring: the stream has landed and soaks in) against the same scene with a
/// solid boundary cube instead of the sponge; the implicit porous–porous solve of that state on
/// the wet region (with the run's transmissibility cache, as the ECS runs it, and without) and
/// on the whole body; the explicit fluid–porous exchange alone.
fn porous(c: &mut Criterion) {
    use porous_sph::core::porous::darcy::{exchange_fluid, FluidArrays};
    use porous_sph::core::porous::implicit::{
        exchange_porous, exchange_porous_wet, exchange_porous_wet_cached,
    };
    use porous_sph::ecs::porous_stage::{PorousFlow, WET_REGION_RINGS};
    let mut g = c.benchmark_group("porous");
    g.sample_size(10);
    let mut worlds = Vec::new();
    for name in ["solid_pour", "porous_pour"] {
        let mut w = scene_world(name, 0.3);
        let before = w.resource::<SphStats>().clone();
        g.bench_function(BenchmarkId::new("substep", name), |b| {
            b.iter(|| step(&mut w).expect("substep"))
        });
        eprintln!("{name}: ms per substep: {}", stage_breakdown(&w, &before));
        worlds.push(w);
    }
    let w = worlds.pop().expect("porous world");
    let pf = w.resource::<PorousFlow>();
    let ps = w.resource::<porous_sph::ecs::PorousSettings>();
    let config = w.resource::<SphConfig>();
    let ctx = pf.zone.context(
        &config.periodic,
        config.kernel,
        config.fluid.gravity,
        config.fluid.rest_density as f64,
        &ps.materials,
    );
    eprintln!(
        "porous_pour at 0.3 s: zone {} particles, interface {}, last wet region {:?}, last implicit solve {:?}",
        pf.zone.len(),
        pf.interface.len(),
        pf.last_wet_region,
        pf.last_implicit
    );
    // As the ECS runs it: pair transmissibilities from the run's cache (valid: the sponge is
    // at rest), then without the cache.
    let mut cache = pf.transmissibilities.clone();
    g.bench_function("implicit_solve/wet_region", |b| {
        b.iter_batched(
            || pf.state.clone(),
            |mut st| {
                exchange_porous_wet_cached(
                    &ctx,
                    &mut st,
                    ps.porous_dt,
                    &ps.implicit,
                    WET_REGION_RINGS,
                    &pf.zone_ids,
                    &mut cache,
                )
            },
            criterion::BatchSize::LargeInput,
        )
    });
    eprintln!(
        "transmissibility cache builds: {} in the run, {} in the bench",
        pf.transmissibilities.builds(),
        cache.builds() - pf.transmissibilities.builds()
    );
    g.bench_function("implicit_solve/wet_region_uncached", |b| {
        b.iter_batched(
            || pf.state.clone(),
            |mut st| {
                exchange_porous_wet(&ctx, &mut st, ps.porous_dt, &ps.implicit, WET_REGION_RINGS)
            },
            criterion::BatchSize::LargeInput,
        )
    });
    g.bench_function("implicit_solve/whole_body", |b| {
        b.iter_batched(
            || pf.state.clone(),
            |mut st| exchange_porous(&ctx, &mut st, ps.porous_dt, &ps.implicit),
            criterion::BatchSize::LargeInput,
        )
    });
    let state = w.resource::<SphState>();
    let iz = &pf.interface;
    let global = pf.interface_slots();
    let ictx = iz.context(
        &config.periodic,
        config.kernel,
        config.fluid.gravity,
        config.fluid.rest_density as f64,
        &ps.materials,
    );
    let pressure: Vec<f32> = global
        .iter()
        .map(|&g| state.particles.pressure[g])
        .collect();
    let mass: Vec<f64> = global.iter().map(|&g| state.particles.mass[g]).collect();
    let nominal = config.nominal_fluid_mass();
    g.bench_function("fluid_exchange/interface", |b| {
        b.iter_batched(
            || (pf.state.select(&iz.slots), mass.clone()),
            |(mut sub, mut m)| {
                exchange_fluid(
                    &ictx,
                    &mut sub,
                    FluidArrays {
                        mass: &mut m,
                        pressure: &pressure,
                        nominal_mass: nominal,
                    },
                    1e-4,
                )
            },
            criterion::BatchSize::LargeInput,
        )
    });
    g.finish();
}

/// The deformable overhead: whole substeps of the T8 pour (a 5 cm sponge of 1000 porous
/// particles at dx = 5 mm under a 2 cm jet, after 0.25 s: the stream has soaked the top) on
/// the rigid sponge (`t8_pour_fixed_cube`) and on the same sponge made elastic with Eq 12's
/// pore term (`t8_pour_elastic_sponge`), per substep (the elastic one takes more of them:
/// its step follows the skeleton's P-wave speed). Issue 12's target: elastic ≤ 1.2 × rigid.
fn porous_elastic(c: &mut Criterion) {
    let mut g = c.benchmark_group("porous_elastic");
    g.sample_size(10)
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    for name in ["t8_pour_fixed_cube", "t8_pour_elastic_sponge"] {
        let mut w = scene_world_in("assets/scenes/validation", name, 0.25);
        // The same 100 substeps from the same state for both, stage by stage (criterion's
        // samples below run on from there: the rigid scene's state moves further on).
        let before = w.resource::<SphStats>().clone();
        let t0 = std::time::Instant::now();
        for _ in 0..100 {
            step(&mut w).expect("substep");
        }
        let ms = t0.elapsed().as_secs_f64() * 10.0;
        let n = w.query::<&Particle>().iter(&w).count();
        eprintln!(
            "{name} at 0.25 s: {n} particles, dt {:.2e} s; 100 substeps, {ms:.2} ms each: {}",
            w.resource::<SphState>().dt,
            stage_breakdown(&w, &before)
        );
        if let Some(pw) = w.get_resource::<porous_sph::ecs::PoreWater>() {
            eprintln!(
                "  pore-water solve (last): {} unknowns, {} iterations, residual {:.2e}",
                pw.last_unknowns, pw.last_iterations, pw.last_residual
            );
        }
        g.bench_function(BenchmarkId::new("substep", name), |b| {
            b.iter(|| step(&mut w).expect("substep"))
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    neighbor_search,
    passes,
    substeps,
    porous,
    porous_elastic
);
criterion_main!(benches);
