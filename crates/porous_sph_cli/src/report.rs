//! `porous-sph report`: the validation ladders (resolution and stiffness) of the fluid and
//! porous cases, written to `docs/report.md` with PNG plots of error against wall time.

use crate::plot::{plot_xy, Series};
use anyhow::Result;
use bevy_ecs::world::World;
use porous_sph_core::porous::cases::{
    capillary_column, darcy_column, imbibition, ColumnParams, DarcyColumnParams, ImbibitionParams,
};
use porous_sph_core::porous::DiffusionModel;
use porous_sph_core::Phase;
use porous_sph_ecs::components::{Fluid, Position, Velocity};
use porous_sph_ecs::resources::{SphState, SphStats};
use porous_sph_ecs::{advance, install};
use porous_sph_io::scene::{load_scene, Scene, Shape};
use porous_sph_io::spawn::build_scene;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// One rung of a ladder.
#[derive(Debug, Clone)]
pub struct Rung {
    /// Label (e.g. "dx = L/40").
    pub label: String,
    /// Spacing (m).
    pub dx: f64,
    /// Case metric (an error; smaller is better).
    pub error: f64,
    /// Wall time (s).
    pub wall_s: f64,
    /// Substeps (or implicit steps).
    pub substeps: u64,
    /// Particles.
    pub particles: usize,
}

fn world_of(scene: &Scene, dir: &Path) -> Result<World> {
    let build = build_scene(scene, dir)?;
    let mut w = World::new();
    install(&mut w);
    build.spawn_into(&mut w);
    Ok(w)
}

fn fluid_rows(w: &mut World) -> Vec<(glam::Vec3, glam::Vec3)> {
    let mut q = w.query_filtered::<(&Position, &Velocity), bevy_ecs::query::With<Fluid>>();
    q.iter(w).map(|(p, v)| (p.0, v.0)).collect()
}

fn scale_box(shape: &mut Shape, f: impl Fn([f64; 3]) -> [f64; 3]) {
    if let Shape::Box { min, max } = shape {
        *min = f(*min);
        *max = f(*max);
    }
}

/// T3 Poiseuille at `n` particles across: max steady error (fraction of v0) at t = 1 s.
fn poiseuille_rung(dir: &Path, n: usize) -> Result<Rung> {
    let mut scene = load_scene(&dir.join("t3_poiseuille.ron"))?;
    let l = 1e-3;
    let dx = l / n as f64;
    scene.spacing = dx;
    let width = 6.0 * dx;
    scene.fluid_blocks[0].shape = Shape::Box {
        min: [0.0; 3],
        max: [width, width, l],
    };
    if let porous_sph_io::scene::BoundaryShape::Solid { shape } = &mut scene.boundaries[0].shape {
        *shape = Shape::Box {
            min: [0.0, 0.0, -3.0 * dx],
            max: [width, width, 0.0],
        };
    }
    if let porous_sph_io::scene::BoundaryShape::Solid { shape } = &mut scene.boundaries[1].shape {
        *shape = Shape::Box {
            min: [0.0, 0.0, l],
            max: [width, width, l + 3.0 * dx],
        };
    }
    if let Some(d) = &mut scene.domain {
        d.max = [width, width, 2e-3];
    }
    let mut w = world_of(&scene, dir)?;
    let t0 = Instant::now();
    advance(&mut w, 1.0)?;
    let (f, nu) = (1e-4, 1e-6);
    let v0 = f * l * l / (8.0 * nu);
    let exact = |y: f64| {
        let mut v = f / (2.0 * nu) * y * (l - y);
        for k in 0..200 {
            let k = (2 * k + 1) as f64;
            let pi = std::f64::consts::PI;
            v -= 4.0 * f * l * l / (nu * pi.powi(3) * k.powi(3))
                * (pi * y * k / l).sin()
                * (-(k * k) * pi * pi * nu / (l * l)).exp();
        }
        v
    };
    let rows = fluid_rows(&mut w);
    let error = rows
        .iter()
        .map(|(x, v)| (v.x as f64 - exact(x.z as f64)).abs() / v0)
        .fold(0.0, f64::max);
    Ok(Rung {
        label: format!("{n} across"),
        dx,
        error,
        wall_s: t0.elapsed().as_secs_f64(),
        substeps: w.resource::<SphStats>().substeps,
        particles: w.resource::<SphState>().particles.len(),
    })
}

const KO96: [(f64, f64); 8] = [
    (0.381, 1.111),
    (0.769, 1.252),
    (1.153, 1.505),
    (1.537, 1.892),
    (1.935, 2.241),
    (2.323, 2.615),
    (2.719, 3.003),
    (3.096, 3.624),
];

/// T2 at L/`n` with sound speed `c_factor` × √(2 g 2L): mean relative front error.
fn dam_break_rung(dir: &Path, n: usize, c_factor: f64) -> Result<Rung> {
    let mut scene = load_scene(&dir.join("t2_dam_break.ron"))?;
    let l = 0.146;
    let dx = l / n as f64;
    scene.spacing = dx;
    scene.solver.sound_speed = c_factor * (2.0 * 9.81 * 2.0 * l).sqrt();
    let ly = 5.0 * dx;
    scale_box(&mut scene.fluid_blocks[0].shape, |v| {
        [v[0], if v[1] > 0.0 { ly } else { 0.0 }, v[2]]
    });
    if let porous_sph_io::scene::BoundaryShape::Container { max, .. } =
        &mut scene.boundaries[0].shape
    {
        max[1] = ly;
    }
    if let Some(d) = &mut scene.domain {
        d.max[1] = ly;
    }
    let mut w = world_of(&scene, dir)?;
    let t0 = Instant::now();
    let mut err = 0.0;
    for (tt, z_ref) in KO96 {
        let t = tt / (2.0 * 9.81 / l).sqrt();
        let now = w.resource::<SphState>().time;
        advance(&mut w, t - now)?;
        let front = fluid_rows(&mut w)
            .iter()
            .map(|r| r.0.x)
            .fold(f32::MIN, f32::max) as f64
            + 0.5 * dx;
        err += ((front / l - z_ref) / z_ref).abs();
    }
    let p = &w.resource::<SphState>().particles;
    Ok(Rung {
        label: format!("L/{n}, c = {c_factor} v"),
        dx,
        error: err / KO96.len() as f64,
        wall_s: t0.elapsed().as_secs_f64(),
        substeps: w.resource::<SphStats>().substeps,
        particles: p.phase.iter().filter(|x| **x == Phase::Fluid).count(),
    })
}

/// Explicit step of the `Paper` model on T6 (s). Measured at dx = 5 mm: halving it changes the
/// 4 s profile by at most 0.011 in S (RMS against the exact profile 0.152 vs 0.154), a
/// first-order time error small beside the model's own deviation.
const PAPER_T6_DT: f64 = 2e-4;
/// Steps of the `Paper` model on T6 (4 s of simulated time).
const PAPER_T6_STEPS: usize = 20_000;
/// Explicit step of the `Paper` model on T7 at dx = 1 mm (s), scaled with dx².
const PAPER_T7_DT_AT_1MM: f64 = 5e-6;
/// End time of the `Paper` T7 runs (s).
const PAPER_T7_END: f64 = 0.05;

/// At most about `n` points of (√t, x) from a long record (every k-th), for plots.
fn thin(times: &[f64], xs: &[f64], n: usize) -> Vec<(f64, f64)> {
    let k = (times.len() / n).max(1);
    times
        .iter()
        .zip(xs)
        .step_by(k)
        .filter(|(_, x)| x.is_finite())
        .map(|(&t, &x)| (t.sqrt(), x))
        .collect()
}

fn order(rungs: &[Rung]) -> Option<f64> {
    let (a, b) = (rungs.first()?, rungs.last()?);
    (a.error > 0.0 && b.error > 0.0 && a.dx != b.dx)
        .then(|| (a.error / b.error).ln() / (a.dx / b.dx).ln())
}

fn table(out: &mut String, title: &str, metric: &str, rungs: &[Rung]) -> Result<()> {
    writeln!(out, "### {title}\n")?;
    writeln!(
        out,
        "| rung | dx (m) | {metric} | wall (s) | substeps | particles |\n|---|---|---|---|---|---|"
    )?;
    for r in rungs {
        writeln!(
            out,
            "| {} | {:.3e} | {:.4e} | {:.1} | {} | {} |",
            r.label, r.dx, r.error, r.wall_s, r.substeps, r.particles
        )?;
    }
    if let Some(p) = order(rungs) {
        writeln!(
            out,
            "\nObserved order between the coarsest and finest rung: p = {p:.2}."
        )?;
    }
    writeln!(out)?;
    Ok(())
}

/// Runs every ladder and writes `docs/report.md` and `docs/report_*.png` under `root`.
///
/// # Errors
/// A scene that does not load or a run that fails.
pub fn report(root: &Path) -> Result<String> {
    let dir = root.join("assets/scenes/validation");
    let docs = root.join("docs");
    std::fs::create_dir_all(&docs)?;
    let mut md = String::from("# porous-sph validation report\n\nGenerated by `cargo run --release -p porous_sph_cli -- report` on this machine (2 cores). Kernel Wendland C2, h = 1.2 dx, support 2h, in every case.\n\n");
    let mut series = Vec::new();

    let pois: Vec<Rung> = [20usize, 28, 40]
        .iter()
        .map(|&n| poiseuille_rung(&dir, n))
        .collect::<Result<_>>()?;
    table(
        &mut md,
        "T3 Poiseuille (Morris et al. 1997), steady max error / v0 at t = 1 s",
        "max error / v0",
        &pois,
    )?;
    series.push(("t3_poiseuille", pois));

    let db: Vec<Rung> = [20usize, 28, 40]
        .iter()
        .map(|&n| dam_break_rung(&dir, n, 10.0))
        .collect::<Result<_>>()?;
    table(&mut md, "T2 dam break (Koshizuka & Oka 1996), mean relative front error for T ≤ 3.1, c = 10 √(2g·2L)", "mean rel. front error", &db)?;
    md.push_str("The T2 error plateaus near 11 %: it is dominated by the front running ahead of the experiment (gate removal), not by resolution.\n\n");
    series.push(("t2_dam_break", db));
    let stiff: Vec<Rung> = [10.0f64, 20.0, 40.0]
        .iter()
        .map(|&c| dam_break_rung(&dir, 20, c))
        .collect::<Result<_>>()?;
    table(
        &mut md,
        "T2 stiffness ladder at L/20 (c = 10, 20, 40 × v_max)",
        "mean rel. front error",
        &stiff,
    )?;

    let mut t6 = Vec::new();
    let mut t6_profiles = Vec::new();
    for dx in [5e-3, 3.5e-3, 2.5e-3] {
        let t0 = Instant::now();
        let r = capillary_column(&ColumnParams {
            dx,
            ..Default::default()
        });
        if t6_profiles.is_empty() {
            t6_profiles.push(Series {
                label: "exact 1 − (ρgz/k_c)^(1/α)".into(),
                points: r.z.iter().zip(&r.exact).map(|(&z, &s)| (z, s)).collect(),
            });
        }
        t6_profiles.push(Series {
            label: format!("dx = {:.1} mm", dx * 1e3),
            points: r
                .z
                .iter()
                .zip(&r.saturation)
                .map(|(&z, &s)| (z, s))
                .collect(),
        });
        t6.push(Rung {
            label: format!(
                "dx = {:.1} mm, z(S = 0.5) = {:.5} m (exact {:.5})",
                dx * 1e3,
                r.z_half,
                r.z_half_exact
            ),
            dx,
            error: r.rms,
            wall_s: t0.elapsed().as_secs_f64(),
            substeps: r.steps as u64,
            particles: r.particles,
        });
    }
    table(
        &mut md,
        "T6 capillary column (`Darcy`), RMS(S − S_exact) at steady state (implicit steps as substeps)",
        "RMS",
        &t6,
    )?;
    md.push_str("The T6 error sits at the nonlinear solver's tolerance at every spacing (the two-point flux keeps the discrete capillary equilibrium exactly), so no order is meaningful.\n\n");
    series.push(("t6_capillary_column", t6));

    let mut t7 = Vec::new();
    let mut t7_fronts = Vec::new();
    for dx in [2e-3, 1.4e-3, 1e-3] {
        let t0 = Instant::now();
        let r = imbibition(&ImbibitionParams {
            dx,
            ..Default::default()
        });
        t7_fronts.push(Series {
            label: format!("dx = {:.1} mm", dx * 1e3),
            points: r
                .times
                .iter()
                .zip(&r.fronts)
                .map(|(&t, &x)| (t.sqrt(), x))
                .collect(),
        });
        let (p, _) = r.exponent(0.005, 0.05);
        t7.push(Rung {
            label: format!(
                "dx = {:.1} mm, front(t_end) = {:.4} m",
                dx * 1e3,
                r.fronts.last().copied().unwrap_or(0.0)
            ),
            dx,
            error: (p - 0.5).abs(),
            wall_s: t0.elapsed().as_secs_f64(),
            substeps: r.steps as u64,
            particles: r.particles,
        });
    }
    table(
        &mut md,
        "T7 horizontal imbibition (`Darcy`), deviation of the fitted front exponent from 0.5",
        "abs(p − 0.5)",
        &t7,
    )?;
    series.push(("t7_imbibition", t7));

    // The `Paper` model on T6 and T7 (explicit; its Eq 8 is not a Darcy flux, so neither the
    // exact T6 profile nor the √t law is its property: these rows say what it gives).
    let mut t6p = Vec::new();
    for dx in [5e-3, 3.5e-3, 2.5e-3] {
        let t0 = Instant::now();
        let r = capillary_column(&ColumnParams {
            dx,
            model: DiffusionModel::Paper,
            paper_dt: PAPER_T6_DT,
            paper_steps: PAPER_T6_STEPS,
            ..Default::default()
        });
        t6_profiles.push(Series {
            label: format!("Paper, dx = {:.1} mm, t = {:.0} s", dx * 1e3, r.time),
            points: r
                .z
                .iter()
                .zip(&r.saturation)
                .map(|(&z, &s)| (z, s))
                .collect(),
        });
        t6p.push(Rung {
            label: format!(
                "dx = {:.1} mm, t = {:.0} s, z(S = 0.5) = {:.4} m (exact {:.4}), wet to {:.4} m, steady: {}",
                dx * 1e3,
                r.time,
                r.z_half,
                r.z_half_exact,
                r.z_top_wet,
                r.steady
            ),
            dx,
            error: r.rms,
            wall_s: t0.elapsed().as_secs_f64(),
            substeps: r.steps as u64,
            particles: r.particles,
        });
    }
    table(
        &mut md,
        &format!(
            "T6 capillary column (`Paper`, explicit Δt = {PAPER_T6_DT:.0e} s), RMS(S − S_exact) after {:.0} s",
            PAPER_T6_DT * PAPER_T6_STEPS as f64
        ),
        "RMS",
        &t6p,
    )?;
    md.push_str("The `Paper` model's column has no capillary equilibrium at the exact profile: the sum-form gradient of Eq 3 is not zero for a constant P^c at the body's surface, and Eq 8 moves mass along the pore velocity of the donor, so the liquid climbs past z_max and the profile is flatter than the exact one.\n\n");
    series.push(("t6_capillary_column_paper", t6p));

    let mut t7p = Vec::new();
    for dx in [2e-3, 1.4e-3] {
        let t0 = Instant::now();
        // Explicit diffusion: Δt ∝ dx² (5e−6 s at 1 mm, docs/validation.md T7).
        let paper_dt = PAPER_T7_DT_AT_1MM * (dx / 1e-3) * (dx / 1e-3);
        let r = imbibition(&ImbibitionParams {
            dx,
            length: 0.1,
            t_end: PAPER_T7_END,
            profile_times: vec![],
            model: DiffusionModel::Paper,
            paper_dt,
            ..Default::default()
        });
        t7_fronts.push(Series {
            label: format!("Paper, dx = {:.1} mm", dx * 1e3),
            points: thin(&r.times, &r.fronts, 200),
        });
        let (p, decades) = r.exponent(2.0 * dx, 0.05);
        t7p.push(Rung {
            label: format!(
                "dx = {:.1} mm, Δt = {paper_dt:.1e} s, p = {p:.3} over {decades:.2} decades, front({PAPER_T7_END} s) = {:.4} m, S ∈ [{:.1e}, {:.6}]",
                dx * 1e3,
                r.fronts.last().copied().unwrap_or(f64::NAN),
                r.s_min,
                r.s_max
            ),
            dx,
            error: (p - 0.5).abs(),
            wall_s: t0.elapsed().as_secs_f64(),
            substeps: r.steps as u64,
            particles: r.particles,
        });
    }
    table(
        &mut md,
        "T7 horizontal imbibition (`Paper`, explicit), deviation of the fitted front exponent from 0.5",
        "abs(p − 0.5)",
        &t7p,
    )?;
    md.push_str("Below S0 = 0.01 ahead of the front (S_min in the rows) is the `Paper` model's Eq 8: a donor gives along its own pore velocity whatever its saturation, so the dry strip ahead of the front is drained towards it.\n\n");
    series.push(("t7_imbibition_paper", t7p));

    for model in [DiffusionModel::Darcy, DiffusionModel::Paper] {
        let mut dc = Vec::new();
        for dx in [5e-3, 2.5e-3] {
            let t0 = Instant::now();
            let params = DarcyColumnParams {
                dx,
                model,
                ..Default::default()
            };
            let r = darcy_column(&params);
            dc.push(Rung {
                label: format!("q = {:.3e} m/s (Darcy {:.3e})", r.flux, r.expected),
                dx,
                error: r.rel_error.abs(),
                wall_s: t0.elapsed().as_secs_f64(),
                substeps: if model == DiffusionModel::Darcy {
                    params.steps
                } else {
                    params.paper_steps
                } as u64,
                particles: r.particles,
            });
        }
        let title = format!("Darcy column, `{model:?}` model (one layer 0.1 m, K = 1e-9 m², μ = 0.01 Pa·s): relative flux error");
        table(&mut md, &title, "abs(q/q_Darcy − 1)", &dc)?;
        let name = if model == DiffusionModel::Darcy {
            "darcy_column_darcy"
        } else {
            "darcy_column_paper"
        };
        series.push((name, dc));
    }
    md.push_str("The `Paper` model's Eq 8 is not a Darcy flux: its column drains 12–25× faster than Darcy's law and does not approach it as dx shrinks.\n\n");
    let mut two = Vec::new();
    for model in [DiffusionModel::Darcy, DiffusionModel::Paper] {
        let t0 = Instant::now();
        let layers = vec![(0.05, 1e-9), (0.05, 1e-10)];
        let params = DarcyColumnParams {
            layers,
            model,
            ..Default::default()
        };
        let r = darcy_column(&params);
        two.push(Rung {
            label: format!(
                "`{model:?}`: q = {:.3e} m/s (harmonic mean {:.3e}, min K_i ρg/μ {:.3e}), S ∈ [{:.4}, {:.4}]",
                r.flux,
                r.expected,
                1e-10 / 0.01 * 1000.0 * 9.81,
                r.s_min,
                r.s_max
            ),
            dx: 2.5e-3,
            error: r.rel_error.abs(),
            wall_s: t0.elapsed().as_secs_f64(),
            substeps: if model == DiffusionModel::Darcy {
                params.steps
            } else {
                params.paper_steps
            } as u64,
            particles: r.particles,
        });
    }
    table(
        &mut md,
        "Darcy column, two layers in series (0.05 m of K = 1e-9 over 0.05 m of 1e-10 m²), both models: flux error against the harmonic mean",
        "abs(q/q_harmonic − 1)",
        &two,
    )?;
    md.push_str("With `Darcy` the pore-water pressure carries the head across the tight layer and the harmonic mean holds; the `Paper` model has no such pressure (its rows are not a resolution ladder).\n\n");

    for (name, rungs) in &series {
        let path = docs.join(format!("report_{name}.png"));
        plot_xy(
            &path,
            name,
            "wall time (s)",
            "error",
            &[Series {
                label: name.to_string(),
                points: rungs.iter().map(|r| (r.wall_s, r.error)).collect(),
            }],
            true,
            true,
        )?;
        writeln!(md, "![{name}](report_{name}.png)\n")?;
    }
    md.push_str("## Profiles\n\nT6: steady S(z) against the exact profile at the three spacings (z from the reservoir's free surface).\n\n");
    plot_xy(
        &docs.join("report_t6_profile.png"),
        "T6 steady saturation S(z)",
        "z (m)",
        "S",
        &t6_profiles,
        false,
        false,
    )?;
    md.push_str("![t6_profile](report_t6_profile.png)\n\n");
    md.push_str("T7: front depth (S = 0.5) against √t at the three spacings: straight lines through the origin are the Boltzmann similarity x ∝ √t.\n\n");
    plot_xy(
        &docs.join("report_t7_front.png"),
        "T7 imbibition front against sqrt(t)",
        "sqrt(t) (s^0.5)",
        "front (m)",
        &t7_fronts,
        false,
        false,
    )?;
    md.push_str("![t7_front](report_t7_front.png)\n\n");
    std::fs::write(docs.join("report.md"), &md)?;
    Ok(md)
}
