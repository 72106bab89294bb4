//! `porous-sph report`: the validation ladders (resolution and stiffness) of the fluid and
//! porous cases, written to `docs/report.md` with PNG plots of error against wall time.

use crate::plot::{plot_xy, Series};
use anyhow::Result;
use bevy_ecs::world::World;
use porous_sph_core::porous::DiffusionModel;
use porous_sph_core::Phase;
use porous_sph_ecs::components::{Fluid, Position, Velocity};
use porous_sph_ecs::resources::{SphState, SphStats};
use porous_sph_ecs::{advance, install};
use porous_sph_io::scene::{load_scene, Scene, Shape};
use porous_sph_io::spawn::build_scene;
use porous_sph_validation::analytic::poiseuille_start;
use porous_sph_validation::datasets::{koshizuka_oka_1996_after_release, koshizuka_oka_time};
use porous_sph_validation::ladders::{
    paper_t7_dt, CAPILLARY_COLUMN_SPACINGS, DAM_BREAK_ACROSS, DAM_BREAK_SOUND_FACTOR,
    DAM_BREAK_SOUND_FACTORS, DAM_BREAK_STIFFNESS_ACROSS, DARCY_COLUMN_SPACINGS, DARCY_TWO_LAYERS,
    DARCY_TWO_LAYERS_SPACING, IMBIBITION_FIT_RANGE, IMBIBITION_PAPER_SPACINGS, IMBIBITION_SPACINGS,
    PAPER_T6_DT, PAPER_T6_STEPS, PAPER_T7_END, POISEUILLE_ACROSS,
};
use porous_sph_validation::porous_cases::{
    capillary_column, darcy_column, imbibition, ColumnParams, DarcyColumnParams, ImbibitionParams,
};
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
    build.spawn_into(&mut w)?;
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
    let exact = |y: f64| poiseuille_start(y, 1.0, f, nu, l);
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
    let data = koshizuka_oka_1996_after_release();
    for &(tt, z_ref) in data {
        let t = koshizuka_oka_time(tt, l, 9.81);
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
        error: err / data.len() as f64,
        wall_s: t0.elapsed().as_secs_f64(),
        substeps: w.resource::<SphStats>().substeps,
        particles: p.phase.iter().filter(|x| **x == Phase::Fluid).count(),
    })
}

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

/// What the report collects while its sections run: the Markdown, the ladders plotted as error
/// against wall time, and the T6 profiles and T7 fronts plotted at the end.
#[derive(Default)]
struct Report {
    md: String,
    series: Vec<(&'static str, Vec<Rung>)>,
    t6_profiles: Vec<Series>,
    t7_fronts: Vec<Series>,
}

/// (x, y) points of two parallel columns.
fn points(x: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    x.iter().zip(y).map(|(&x, &y)| (x, y)).collect()
}

/// T3 Poiseuille resolution ladder.
fn poiseuille_section(r: &mut Report, dir: &Path) -> Result<()> {
    let pois: Vec<Rung> = POISEUILLE_ACROSS
        .iter()
        .map(|&n| poiseuille_rung(dir, n))
        .collect::<Result<_>>()?;
    table(
        &mut r.md,
        "T3 Poiseuille (Morris et al. 1997), steady max error / v0 at t = 1 s",
        "max error / v0",
        &pois,
    )?;
    r.series.push(("t3_poiseuille", pois));
    Ok(())
}

/// T2 dam break: the resolution ladder, then the stiffness ladder.
fn dam_break_section(r: &mut Report, dir: &Path) -> Result<()> {
    let db: Vec<Rung> = DAM_BREAK_ACROSS
        .iter()
        .map(|&n| dam_break_rung(dir, n, DAM_BREAK_SOUND_FACTOR))
        .collect::<Result<_>>()?;
    table(&mut r.md, "T2 dam break (Koshizuka & Oka 1996), mean relative front error for T ≤ 3.1, c = 10 √(2g·2L)", "mean rel. front error", &db)?;
    r.md.push_str("The T2 error plateaus near 11 %: it is dominated by the front running ahead of the experiment (gate removal), not by resolution.\n\n");
    r.series.push(("t2_dam_break", db));
    let stiff: Vec<Rung> = DAM_BREAK_SOUND_FACTORS
        .iter()
        .map(|&c| dam_break_rung(dir, DAM_BREAK_STIFFNESS_ACROSS, c))
        .collect::<Result<_>>()?;
    table(
        &mut r.md,
        "T2 stiffness ladder at L/20 (c = 10, 20, 40 × v_max)",
        "mean rel. front error",
        &stiff,
    )?;
    Ok(())
}

/// T6 capillary column with the `Darcy` model; the first rung also records the exact profile.
fn capillary_column_section(r: &mut Report) -> Result<()> {
    let mut t6 = Vec::new();
    for dx in CAPILLARY_COLUMN_SPACINGS {
        let t0 = Instant::now();
        let c = capillary_column(&ColumnParams {
            dx,
            ..Default::default()
        });
        if r.t6_profiles.is_empty() {
            r.t6_profiles.push(Series {
                label: "exact 1 − (ρgz/k_c)^(1/α)".into(),
                points: points(&c.z, &c.exact),
            });
        }
        r.t6_profiles.push(Series {
            label: format!("dx = {:.1} mm", dx * 1e3),
            points: points(&c.z, &c.saturation),
        });
        t6.push(Rung {
            label: format!(
                "dx = {:.1} mm, z(S = 0.5) = {:.5} m (exact {:.5})",
                dx * 1e3,
                c.z_half,
                c.z_half_exact
            ),
            dx,
            error: c.rms,
            wall_s: t0.elapsed().as_secs_f64(),
            substeps: c.steps as u64,
            particles: c.particles,
        });
    }
    table(
        &mut r.md,
        "T6 capillary column (`Darcy`), RMS(S − S_exact) at steady state (implicit steps as substeps)",
        "RMS",
        &t6,
    )?;
    r.md.push_str("The T6 error sits at the nonlinear solver's tolerance at every spacing (the two-point flux keeps the discrete capillary equilibrium exactly), so no order is meaningful.\n\n");
    r.series.push(("t6_capillary_column", t6));
    Ok(())
}

/// T7 horizontal imbibition with the `Darcy` model.
fn imbibition_section(r: &mut Report) -> Result<()> {
    let mut t7 = Vec::new();
    for dx in IMBIBITION_SPACINGS {
        let t0 = Instant::now();
        let c = imbibition(&ImbibitionParams {
            dx,
            ..Default::default()
        });
        r.t7_fronts.push(Series {
            label: format!("dx = {:.1} mm", dx * 1e3),
            points: c
                .times
                .iter()
                .zip(&c.fronts)
                .map(|(&t, &x)| (t.sqrt(), x))
                .collect(),
        });
        let (p, _) = c.exponent(IMBIBITION_FIT_RANGE.0, IMBIBITION_FIT_RANGE.1);
        t7.push(Rung {
            label: format!(
                "dx = {:.1} mm, front(t_end) = {:.4} m",
                dx * 1e3,
                c.fronts.last().copied().unwrap_or(0.0)
            ),
            dx,
            error: (p - 0.5).abs(),
            wall_s: t0.elapsed().as_secs_f64(),
            substeps: c.steps as u64,
            particles: c.particles,
        });
    }
    table(
        &mut r.md,
        "T7 horizontal imbibition (`Darcy`), deviation of the fitted front exponent from 0.5",
        "abs(p − 0.5)",
        &t7,
    )?;
    r.series.push(("t7_imbibition", t7));
    Ok(())
}

/// T6 with the `Paper` model (explicit; its Eq 8 is not a Darcy flux, so neither the exact T6
/// profile nor the √t law is its property: these rows say what it gives).
fn capillary_column_paper_section(r: &mut Report) -> Result<()> {
    let mut t6p = Vec::new();
    for dx in CAPILLARY_COLUMN_SPACINGS {
        let t0 = Instant::now();
        let c = capillary_column(&ColumnParams {
            dx,
            model: DiffusionModel::Paper,
            paper_dt: PAPER_T6_DT,
            paper_steps: PAPER_T6_STEPS,
            ..Default::default()
        });
        r.t6_profiles.push(Series {
            label: format!("Paper, dx = {:.1} mm, t = {:.0} s", dx * 1e3, c.time),
            points: points(&c.z, &c.saturation),
        });
        t6p.push(Rung {
            label: format!(
                "dx = {:.1} mm, t = {:.0} s, z(S = 0.5) = {:.4} m (exact {:.4}), wet to {:.4} m, steady: {}",
                dx * 1e3,
                c.time,
                c.z_half,
                c.z_half_exact,
                c.z_top_wet,
                c.steady
            ),
            dx,
            error: c.rms,
            wall_s: t0.elapsed().as_secs_f64(),
            substeps: c.steps as u64,
            particles: c.particles,
        });
    }
    table(
        &mut r.md,
        &format!(
            "T6 capillary column (`Paper`, explicit Δt = {PAPER_T6_DT:.0e} s), RMS(S − S_exact) after {:.0} s",
            PAPER_T6_DT * PAPER_T6_STEPS as f64
        ),
        "RMS",
        &t6p,
    )?;
    r.md.push_str("The `Paper` model's column has no capillary equilibrium at the exact profile: the sum-form gradient of Eq 3 is not zero for a constant P^c at the body's surface, and Eq 8 moves mass along the pore velocity of the donor, so the liquid climbs past z_max and the profile is flatter than the exact one.\n\n");
    r.series.push(("t6_capillary_column_paper", t6p));
    Ok(())
}

/// T7 with the `Paper` model (explicit, Δt ∝ dx²).
fn imbibition_paper_section(r: &mut Report) -> Result<()> {
    let mut t7p = Vec::new();
    for dx in IMBIBITION_PAPER_SPACINGS {
        let t0 = Instant::now();
        let paper_dt = paper_t7_dt(dx);
        let c = imbibition(&ImbibitionParams {
            dx,
            length: 0.1,
            t_end: PAPER_T7_END,
            profile_times: vec![],
            model: DiffusionModel::Paper,
            paper_dt,
            ..Default::default()
        });
        r.t7_fronts.push(Series {
            label: format!("Paper, dx = {:.1} mm", dx * 1e3),
            points: thin(&c.times, &c.fronts, 200),
        });
        let (p, decades) = c.exponent(2.0 * dx, IMBIBITION_FIT_RANGE.1);
        t7p.push(Rung {
            label: format!(
                "dx = {:.1} mm, Δt = {paper_dt:.1e} s, p = {p:.3} over {decades:.2} decades, front({PAPER_T7_END} s) = {:.4} m, S ∈ [{:.1e}, {:.6}]",
                dx * 1e3,
                c.fronts.last().copied().unwrap_or(f64::NAN),
                c.s_min,
                c.s_max
            ),
            dx,
            error: (p - 0.5).abs(),
            wall_s: t0.elapsed().as_secs_f64(),
            substeps: c.steps as u64,
            particles: c.particles,
        });
    }
    table(
        &mut r.md,
        "T7 horizontal imbibition (`Paper`, explicit), deviation of the fitted front exponent from 0.5",
        "abs(p − 0.5)",
        &t7p,
    )?;
    r.md.push_str("Below S0 = 0.01 ahead of the front (S_min in the rows) is the `Paper` model's Eq 8: a donor gives along its own pore velocity whatever its saturation, so the dry strip ahead of the front is drained towards it.\n\n");
    r.series.push(("t7_imbibition_paper", t7p));
    Ok(())
}

/// Steps a Darcy-column run takes with `model` (implicit steps or explicit `Paper` steps).
fn darcy_column_steps(params: &DarcyColumnParams) -> u64 {
    let steps = if params.model == DiffusionModel::Darcy {
        params.steps
    } else {
        params.paper_steps
    };
    steps as u64
}

/// The one-layer Darcy column, both models, at the ladder's spacings.
fn darcy_column_section(r: &mut Report) -> Result<()> {
    for model in [DiffusionModel::Darcy, DiffusionModel::Paper] {
        let mut dc = Vec::new();
        for dx in DARCY_COLUMN_SPACINGS {
            let t0 = Instant::now();
            let params = DarcyColumnParams {
                dx,
                model,
                ..Default::default()
            };
            let c = darcy_column(&params);
            dc.push(Rung {
                label: format!("q = {:.3e} m/s (Darcy {:.3e})", c.flux, c.expected),
                dx,
                error: c.rel_error.abs(),
                wall_s: t0.elapsed().as_secs_f64(),
                substeps: darcy_column_steps(&params),
                particles: c.particles,
            });
        }
        let title = format!("Darcy column, `{model:?}` model (one layer 0.1 m, K = 1e-9 m², μ = 0.01 Pa·s): relative flux error");
        table(&mut r.md, &title, "abs(q/q_Darcy − 1)", &dc)?;
        let name = if model == DiffusionModel::Darcy {
            "darcy_column_darcy"
        } else {
            "darcy_column_paper"
        };
        r.series.push((name, dc));
    }
    r.md.push_str("The `Paper` model's Eq 8 is not a Darcy flux: its column drains 12–25× faster than Darcy's law and does not approach it as dx shrinks.\n\n");
    Ok(())
}

/// The Darcy column with two layers in series, both models.
fn two_layer_section(r: &mut Report) -> Result<()> {
    let mut two = Vec::new();
    for model in [DiffusionModel::Darcy, DiffusionModel::Paper] {
        let t0 = Instant::now();
        let params = DarcyColumnParams {
            layers: DARCY_TWO_LAYERS.to_vec(),
            model,
            ..Default::default()
        };
        let c = darcy_column(&params);
        two.push(Rung {
            label: format!(
                "`{model:?}`: q = {:.3e} m/s (harmonic mean {:.3e}, min K_i ρg/μ {:.3e}), S ∈ [{:.4}, {:.4}]",
                c.flux,
                c.expected,
                1e-10 / 0.01 * 1000.0 * 9.81,
                c.s_min,
                c.s_max
            ),
            dx: DARCY_TWO_LAYERS_SPACING,
            error: c.rel_error.abs(),
            wall_s: t0.elapsed().as_secs_f64(),
            substeps: darcy_column_steps(&params),
            particles: c.particles,
        });
    }
    table(
        &mut r.md,
        "Darcy column, two layers in series (0.05 m of K = 1e-9 over 0.05 m of 1e-10 m²), both models: flux error against the harmonic mean",
        "abs(q/q_harmonic − 1)",
        &two,
    )?;
    r.md.push_str("With `Darcy` the pore-water pressure carries the head across the tight layer and the harmonic mean holds; the `Paper` model has no such pressure (its rows are not a resolution ladder).\n\n");
    Ok(())
}

/// The error-against-wall-time plots of every ladder, then the T6 profiles and T7 fronts.
fn plots_section(r: &mut Report, docs: &Path) -> Result<()> {
    for (name, rungs) in &r.series {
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
        writeln!(r.md, "![{name}](report_{name}.png)\n")?;
    }
    r.md.push_str("## Profiles\n\nT6: steady S(z) against the exact profile at the three spacings (z from the reservoir's free surface).\n\n");
    plot_xy(
        &docs.join("report_t6_profile.png"),
        "T6 steady saturation S(z)",
        "z (m)",
        "S",
        &r.t6_profiles,
        false,
        false,
    )?;
    r.md.push_str("![t6_profile](report_t6_profile.png)\n\n");
    r.md.push_str("T7: front depth (S = 0.5) against √t at the three spacings: straight lines through the origin are the Boltzmann similarity x ∝ √t.\n\n");
    plot_xy(
        &docs.join("report_t7_front.png"),
        "T7 imbibition front against sqrt(t)",
        "sqrt(t) (s^0.5)",
        "front (m)",
        &r.t7_fronts,
        false,
        false,
    )?;
    r.md.push_str("![t7_front](report_t7_front.png)\n\n");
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
    let mut r = Report {
        md: String::from("# porous-sph validation report\n\nGenerated by `cargo run --release -p porous_sph_cli -- report` on this machine (2 cores). Kernel Wendland C2, h = 1.2 dx, support 2h, in every case.\n\n"),
        ..Default::default()
    };
    poiseuille_section(&mut r, &dir)?;
    dam_break_section(&mut r, &dir)?;
    capillary_column_section(&mut r)?;
    imbibition_section(&mut r)?;
    capillary_column_paper_section(&mut r)?;
    imbibition_paper_section(&mut r)?;
    darcy_column_section(&mut r)?;
    two_layer_section(&mut r)?;
    plots_section(&mut r, &docs)?;
    std::fs::write(docs.join("report.md"), &r.md)?;
    Ok(r.md)
}
