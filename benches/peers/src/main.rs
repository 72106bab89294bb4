//! Side-by-side of porous-sph (WCSPH) and salva3d (DFSPH) on the docs/validation.md T2 dam break
//! (Koshizuka & Oka 1996) as a thin slab with walls on all sides: wall time per simulated
//! second, density error by one estimator applied to both codes' particle positions, and the
//! surge front against the experiment.
//!
//! Run with `cargo run --release --manifest-path benches/peers/Cargo.toml -- [options]`
//! (`--help` lists them). The table goes to stdout and to `benches/peers/RESULTS.md`.

use bevy_ecs::prelude::*;
use glam::Vec3A;
use porous_sph::core::fluid::{IncompressibleSettings, PressureSolver};
use porous_sph::core::{Kernel, KernelKind};
use porous_sph::io::scene::{BoundaryShape, Domain, Shape};
use porous_sph::prelude::*;
use rayon::prelude::*;
use salva3d::kernel::{CubicSplineKernel, Kernel as SalvaKernel};
use salva3d::object::interaction_groups::InteractionGroups;
use salva3d::object::{Boundary as SalvaBoundary, Fluid as SalvaFluid};
use salva3d::solver::{ArtificialViscosity, DFSPHSolver};
use salva3d::LiquidWorld;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Column width L (m).
const L: f64 = 0.146;
/// Gravity (m/s²).
const G: f64 = 9.81;
/// Rest density (kg/m³).
const RHO0: f32 = 1000.0;
/// Koshizuka & Oka 1996 front data (T, Z) used as the sanity check.
const KO96: [(f64, f64); 2] = [(1.537, 1.892), (2.323, 2.615)];

/// Command-line options.
#[derive(Debug, Clone)]
struct Args {
    /// Particle spacing (m).
    dx: f64,
    /// Simulated time (s).
    duration: f64,
    /// Fluid layers across the slab (walls on both sides).
    layers: u32,
    /// Thread counts to run with.
    threads: Vec<usize>,
    /// DFSPH average density error tolerances (fractions) to run salva with.
    salva_tol: Vec<f32>,
    /// CFL number of salva's time step Δt = cfl·dx/v_max.
    salva_cfl: f64,
    /// Largest salva Δt (s).
    salva_max_dt: f64,
    /// Density sampling rate (Hz).
    sample_rate: f64,
    /// Where the markdown goes.
    out: PathBuf,
    /// Which codes to run.
    codes: Vec<String>,
    /// porous-sph pressure solvers to run: `wcsph`, `incompressible`.
    porous_solvers: Vec<String>,
    /// porous-sph IISPH mean density error tolerances (fractions).
    inc_tol: Vec<f32>,
    /// CFL numbers of the porous-sph incompressible runs (Δt = cfl·h/v_max).
    inc_cfl: Vec<f32>,
    /// Wall layers given to salva (1: the layer next to the fluid, Akinci's single-layer
    /// sampling that salva's boundary volumes are made for; 3: the same walls as porous-sph).
    salva_wall_layers: u32,
}

impl Default for Args {
    fn default() -> Self {
        Self {
            dx: L / 20.0,
            duration: 0.3,
            layers: 5,
            threads: vec![1, 2],
            salva_tol: vec![0.05, 0.001],
            salva_cfl: 0.4,
            salva_max_dt: 0.005,
            sample_rate: 500.0,
            out: Path::new(env!("CARGO_MANIFEST_DIR")).join("RESULTS.md"),
            codes: vec!["porous-sph".into(), "salva3d".into()],
            porous_solvers: vec!["wcsph".into(), "incompressible".into()],
            inc_tol: vec![0.001],
            inc_cfl: vec![0.5],
            salva_wall_layers: 1,
        }
    }
}

const HELP: &str = "porous_sph_peers: porous-sph vs salva3d on the T2 dam break

Options:
  --dx M             particle spacing in m (default L/20 = 0.0073; L/40 = 0.00365 is T2's CI rung)
  --duration S       simulated time in s (default 0.3)
  --layers N         fluid layers across the walled slab (default 5)
  --threads A,B      rayon thread counts (default 1,2)
  --salva-tol A,B    DFSPH average density error tolerances, fractions (default 0.05,0.001)
  --salva-cfl X      salva time step dt = X dx / v_max (default 0.4)
  --salva-max-dt S   largest time step of salva and of porous-sph's incompressible runs, s (default 0.005)
  --sample-rate HZ   density/front sampling rate (default 500)
  --salva-wall-layers N  wall layers given to salva: 1 (default) or 3 (porous-sph's walls)
  --codes A,B        which codes to run (default porous-sph,salva3d)
  --porous-solvers A,B  porous-sph pressure solvers: wcsph, incompressible (default both)
  --inc-tol A,B      porous-sph incompressible mean density error tolerances (default 0.001)
  --inc-cfl A,B      porous-sph incompressible CFL numbers, dt = X h / v_max (default 0.5)
  --out PATH         markdown output (default benches/peers/RESULTS.md)";

fn parse_list<T: std::str::FromStr>(s: &str) -> Result<Vec<T>, String> {
    s.split(',')
        .map(|v| v.trim().parse().map_err(|_| format!("bad list item {v:?}")))
        .collect()
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args::default();
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        if k == "--help" || k == "-h" {
            println!("{HELP}");
            std::process::exit(0);
        }
        let v = it.next().ok_or_else(|| format!("{k} needs a value"))?;
        let num = |v: &str| {
            v.parse::<f64>()
                .map_err(|_| format!("{k}: bad number {v:?}"))
        };
        match k.as_str() {
            "--dx" => a.dx = num(&v)?,
            "--duration" => a.duration = num(&v)?,
            "--layers" => a.layers = num(&v)? as u32,
            "--threads" => a.threads = parse_list(&v)?,
            "--salva-tol" => a.salva_tol = parse_list(&v)?,
            "--salva-cfl" => a.salva_cfl = num(&v)?,
            "--salva-max-dt" => a.salva_max_dt = num(&v)?,
            "--sample-rate" => a.sample_rate = num(&v)?,
            "--out" => a.out = PathBuf::from(v),
            "--codes" => a.codes = parse_list(&v)?,
            "--porous-solvers" => a.porous_solvers = parse_list(&v)?,
            "--inc-tol" => a.inc_tol = parse_list(&v)?,
            "--inc-cfl" => a.inc_cfl = parse_list(&v)?,
            "--salva-wall-layers" => a.salva_wall_layers = num(&v)? as u32,
            _ => return Err(format!("unknown option {k}\n\n{HELP}")),
        }
    }
    Ok(a)
}

/// The shared geometry: fluid and wall particle positions, from the project's T2 scene with
/// the periodic axis closed by walls.
struct Geometry {
    build: porous_sph::io::spawn::SceneBuild,
    fluid: Vec<Vec3A>,
    walls: Vec<Vec3A>,
    /// The walls' first `salva_wall_layers` layers next to the fluid.
    salva_walls: Vec<Vec3A>,
    sound_speed: f32,
    artificial_viscosity: f32,
}

fn geometry(args: &Args) -> Geometry {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/validation");
    let mut scene = porous_sph::io::scene::load_scene(&dir.join("t2_dam_break.ron"))
        .unwrap_or_else(|e| panic!("{e}"));
    let w = args.layers as f64 * args.dx;
    scene.spacing = args.dx;
    for b in &mut scene.fluid_blocks {
        if let Shape::Box { max, .. } = &mut b.shape {
            max[1] = w;
        }
    }
    for b in &mut scene.boundaries {
        if let BoundaryShape::Container { max, .. } = &mut b.shape {
            max[1] = w;
        }
    }
    let d = scene.domain.clone().expect("T2 has a domain");
    scene.domain = Some(Domain {
        min: [d.min[0], -0.05, d.min[2]],
        max: [d.max[0], w + 0.05, d.max[2]],
        periodic: [false; 3],
    });
    let build = porous_sph::io::spawn::build_scene(&scene, &dir).unwrap_or_else(|e| panic!("{e}"));
    let fluid: Vec<Vec3A> = build.fluid.iter().flat_map(|f| f.0.clone()).collect();
    let walls: Vec<Vec3A> = build.boundaries.iter().flat_map(|b| b.1.clone()).collect();
    let (lo, hi) = scene
        .boundaries
        .iter()
        .find_map(|b| match &b.shape {
            BoundaryShape::Container { min, max, .. } => Some((*min, *max)),
            _ => None,
        })
        .expect("T2 has a container");
    let (lo, hi) = (
        Vec3A::new(lo[0] as f32, lo[1] as f32, lo[2] as f32),
        Vec3A::new(hi[0] as f32, hi[1] as f32, hi[2] as f32),
    );
    let salva_walls = if args.salva_wall_layers == 3 {
        walls.clone()
    } else {
        akinci_sheet_walls(lo, hi, args.dx as f32, 2.0 * build.config.smoothing_ratio)
    };
    Geometry {
        salva_walls,
        sound_speed: build.config.fluid.sound_speed,
        artificial_viscosity: build.config.fluid.artificial_viscosity,
        build,
        fluid,
        walls,
    }
}

/// Salva's single-layer [Akinci 2012] walls: one sheet of spacing dx on each face of the
/// open-top box `lo..hi`, set back from the face so that a fluid lattice filling the box is at
/// exactly ρ0 next to a flat wall in salva's own density (its boundary volumes 1/Σ_b W over the
/// sheet). A sheet at the lattice's own next layer (0.5 dx outside the face) over-counts the
/// wall by ~15 % at support 2.4 dx, which salva's DFSPH turns into a burst at t = 0.
fn akinci_sheet_walls(lo: Vec3A, hi: Vec3A, dx: f32, support_ratio: f32) -> Vec<Vec3A> {
    let support = support_ratio * dx;
    let w = |r: f32| CubicSplineKernel::scalar_apply(r, support);
    let n = support_ratio.ceil() as i32 + 1;
    let sheet = |d: f32| -> f32 {
        let mut s = 0.0;
        for i in -n..=n {
            for j in -n..=n {
                s += w(dx * ((i * i + j * j) as f32 + d * d).sqrt());
            }
        }
        s
    };
    let s0 = sheet(0.0);
    let mut lattice = 0.0;
    let mut half = 0.0;
    for i in -n..=n {
        for j in -n..=n {
            for k in -n..=n {
                let r = dx * ((i * i + j * j + k * k) as f32).sqrt();
                lattice += w(r);
                if k >= 0 {
                    half += w(r);
                }
            }
        }
    }
    // Distance d (in dx) from the first fluid layer to the sheet: half-space fluid sum plus
    // the sheet's contribution equals the full lattice sum.
    let (mut a, mut b) = (1.0f32, support_ratio);
    for _ in 0..50 {
        let m = 0.5 * (a + b);
        if half / lattice + sheet(m) / s0 > 1.0 {
            a = m;
        } else {
            b = m;
        }
    }
    let off = (0.5 * (a + b) - 0.5) * dx;
    let (wlo, whi) = (lo - Vec3A::splat(off), hi + Vec3A::splat(off));
    // Coordinates along an axis: the lattice (i + ½) dx inside [lo, hi] plus the two edges.
    let line = |ax: usize, top_open: bool| -> Vec<f32> {
        let k = ((hi[ax] - lo[ax]) / dx).round() as i32;
        let mut v: Vec<f32> = (0..k).map(|i| lo[ax] + (i as f32 + 0.5) * dx).collect();
        v.push(wlo[ax]);
        if !top_open {
            v.push(whi[ax]);
        }
        v
    };
    let mut out = Vec::new();
    let mut seen = std::collections::HashSet::new();
    let mut push = |p: Vec3A, out: &mut Vec<Vec3A>| {
        let q = (p / (0.01 * dx)).round();
        if seen.insert([q.x as i64, q.y as i64, q.z as i64]) {
            out.push(p);
        }
    };
    for ax in 0..3 {
        let (b1, b2) = ((ax + 1) % 3, (ax + 2) % 3);
        let sides: &[f32] = if ax == 2 {
            &[wlo[2]]
        } else {
            &[wlo[ax], whi[ax]]
        };
        for &c in sides {
            for u in line(b1, b1 == 2) {
                for v in line(b2, b2 == 2) {
                    let mut p = Vec3A::ZERO;
                    p[ax] = c;
                    p[b1] = u;
                    p[b2] = v;
                    push(p, &mut out);
                }
            }
        }
    }
    out
}

/// Uniform-grid neighbour search over a fixed point set (cell = support radius).
struct Grid {
    cell: f32,
    cells: HashMap<[i32; 3], Vec<u32>>,
}

impl Grid {
    fn new(points: &[Vec3A], cell: f32) -> Self {
        let mut cells: HashMap<[i32; 3], Vec<u32>> = HashMap::new();
        for (i, p) in points.iter().enumerate() {
            cells.entry(key(*p, cell)).or_default().push(i as u32);
        }
        Self { cell, cells }
    }

    fn for_each_near(&self, p: Vec3A, mut f: impl FnMut(u32)) {
        let k = key(p, self.cell);
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(v) = self.cells.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) {
                        v.iter().for_each(|&j| f(j));
                    }
                }
            }
        }
    }
}

fn key(p: Vec3A, cell: f32) -> [i32; 3] {
    [
        (p.x / cell).floor() as i32,
        (p.y / cell).floor() as i32,
        (p.z / cell).floor() as i32,
    ]
}

/// One density estimator: a kernel with smoothing length `h`, the fluid mass that puts the
/// initial lattice at exactly ρ0, and wall volumes V_b = min(1/Σ_b W, V_lattice) (as
/// porous-sph does; fixed walls, so computed once).
struct Estimator {
    name: &'static str,
    kernel: Kernel,
    h: f32,
    mass: f32,
    wall_volume: Vec<f32>,
}

impl Estimator {
    fn new(name: &'static str, kind: KernelKind, h: f32, dx: f32, walls: &[Vec3A]) -> Self {
        let kernel = Kernel::new(kind);
        let lattice = kernel.lattice_sum(h, dx);
        let grid = Grid::new(walls, kernel.support(h));
        let wall_volume = walls
            .par_iter()
            .map(|&p| {
                let mut s = 0.0;
                grid.for_each_near(p, |j| {
                    s += kernel.w((p - walls[j as usize]).length(), h);
                });
                (1.0 / s).min(1.0 / lattice)
            })
            .collect();
        Self {
            name,
            kernel,
            h,
            mass: RHO0 / lattice,
            wall_volume,
        }
    }

    /// ρ_i/ρ0 − 1 of every fluid particle.
    fn errors(&self, fluid: &[Vec3A], walls: &[Vec3A], wall_grid: &Grid) -> Vec<f32> {
        let fgrid = Grid::new(fluid, self.kernel.support(self.h));
        let r2 = self.kernel.support(self.h).powi(2);
        fluid
            .par_iter()
            .map(|&p| {
                let mut rho = 0.0f32;
                fgrid.for_each_near(p, |j| {
                    let d2 = (p - fluid[j as usize]).length_squared();
                    if d2 < r2 {
                        rho += self.mass * self.kernel.w(d2.sqrt(), self.h);
                    }
                });
                wall_grid.for_each_near(p, |j| {
                    let d2 = (p - walls[j as usize]).length_squared();
                    if d2 < r2 {
                        rho +=
                            RHO0 * self.wall_volume[j as usize] * self.kernel.w(d2.sqrt(), self.h);
                    }
                });
                rho / RHO0 - 1.0
            })
            .collect()
    }
}

/// Density error statistics, maxed over the samples of a run.
#[derive(Debug, Clone, Copy, Default)]
struct DensityStats {
    /// Largest compression max_i (ρ_i/ρ0 − 1)⁺ over particles and samples.
    max_compression: f32,
    /// Largest mean over particles of (ρ_i/ρ0 − 1)⁺ (the quantity DFSPH bounds).
    max_mean_compression: f32,
    /// Time average of that mean.
    avg_mean_compression: f64,
    /// Largest max_i |ρ_i/ρ0 − 1| over all fluid particles (dominated by the free surface,
    /// where a summation density is short of ρ0 by construction).
    max_abs: f32,
    /// Largest mean over particles of |ρ_i/ρ0 − 1|.
    max_mean_abs: f32,
    samples: u32,
}

impl DensityStats {
    fn add(&mut self, e: &[f32]) {
        let pos = |x: f32| x.max(0.0);
        let max_c = e.iter().copied().map(pos).fold(0.0, f32::max);
        let mean_c = e.iter().copied().map(pos).sum::<f32>() / e.len().max(1) as f32;
        let abs_max = e.iter().map(|x| x.abs()).fold(0.0, f32::max);
        let abs_mean = e.iter().map(|x| x.abs()).sum::<f32>() / e.len().max(1) as f32;
        self.max_compression = self.max_compression.max(max_c);
        self.max_mean_compression = self.max_mean_compression.max(mean_c);
        self.avg_mean_compression += mean_c as f64;
        self.max_abs = self.max_abs.max(abs_max);
        self.max_mean_abs = self.max_mean_abs.max(abs_mean);
        self.samples += 1;
    }

    fn finish(mut self) -> Self {
        self.avg_mean_compression /= self.samples.max(1) as f64;
        self
    }
}

/// The result of one run.
#[derive(Debug, Clone)]
struct RunResult {
    code: String,
    solver: String,
    threads: usize,
    fluid: usize,
    walls: usize,
    substeps: u64,
    dt_mean: f64,
    dt_min: f64,
    wall: Duration,
    simulated: f64,
    /// One per estimator.
    density: Vec<DensityStats>,
    /// The code's own density, where it exposes one.
    own: Option<DensityStats>,
    /// Z at the KO96 times.
    front: Vec<f64>,
}

impl RunResult {
    fn wall_per_sim_s(&self) -> f64 {
        self.wall.as_secs_f64() / self.simulated
    }
}

/// A simulator under test: advance to a time, report fluid positions.
trait Sim {
    fn advance_to(&mut self, t: f64);
    fn positions(&mut self) -> Vec<Vec3A>;
    fn own_density_errors(&mut self) -> Option<Vec<f32>>;
    fn substeps(&self) -> (u64, f64, f64);
}

struct PorousSph {
    world: World,
}

impl PorousSph {
    fn new(g: &Geometry, solver: PressureSolver, cfl: f32, max_dt: f32) -> Self {
        let mut world = World::new();
        install(&mut world);
        g.build.spawn_into(&mut world).expect("the bench geometry spawns");
        let mut config = world.resource_mut::<SphConfig>();
        config.fluid.pressure_solver = solver;
        config.timestep.cfl = cfl;
        if !solver.is_wcsph() {
            // The incompressible solve gets salva's largest step; the weakly compressible
            // one is bounded by its sound speed long before.
            config.timestep.max_dt = max_dt;
        }
        Self { world }
    }
}

impl Sim for PorousSph {
    fn advance_to(&mut self, t: f64) {
        let now = self.world.resource::<SphState>().time;
        if t > now {
            advance(&mut self.world, t - now).expect("porous-sph run stays finite");
        }
    }

    fn positions(&mut self) -> Vec<Vec3A> {
        let mut q = self.world.query_filtered::<&Position, With<Fluid>>();
        q.iter(&self.world).map(|p| Vec3A::from(p.0)).collect()
    }

    fn own_density_errors(&mut self) -> Option<Vec<f32>> {
        let p = &self.world.resource::<SphState>().particles;
        let rho0 = self.world.resource::<SphConfig>().fluid.rest_density;
        Some(
            (0..p.len())
                .filter(|&i| p.phase[i] == porous_sph::core::Phase::Fluid)
                .map(|i| p.density[i] / rho0 - 1.0)
                .collect(),
        )
    }

    fn substeps(&self) -> (u64, f64, f64) {
        let s = self.world.resource::<SphStats>();
        let n = s.substeps;
        let stages: Vec<String> = s
            .total
            .named()
            .iter()
            .map(|(name, d)| format!("{name} {:.2}", d.as_secs_f64() * 1e3 / n.max(1) as f64))
            .collect();
        eprintln!(
            "porous-sph ms per substep: {}; pressure iterations per substep {:.1}",
            stages.join(", "),
            s.pressure_iterations as f64 / n.max(1) as f64
        );
        (n, s.dt_sum / n.max(1) as f64, s.dt_min as f64)
    }
}

struct Salva {
    world: LiquidWorld,
    time: f64,
    cfl: f64,
    max_dt: f64,
    dx: f64,
    substeps: u64,
    dt_min: f64,
}

impl Salva {
    fn new(g: &Geometry, dx: f32, tol: f32, cfl: f64, max_dt: f64) -> Self {
        let mut solver: DFSPHSolver<CubicSplineKernel, CubicSplineKernel> = DFSPHSolver::new();
        solver.max_density_error = tol;
        // Support radius = particle_radius · smoothing_factor · 2 = 2.4 dx, porous-sph's 2h at
        // h = 1.2 dx.
        let radius = 0.5 * dx;
        let ratio = g.build.config.smoothing_ratio;
        let support = 2.0 * ratio * dx;
        let mut world = LiquidWorld::new(solver, radius, 2.0 * ratio, 1.0);
        let v = |p: &Vec3A| nalgebra::Vector3::new(p.x, p.y, p.z);
        let mut fluid = SalvaFluid::new(
            g.fluid.iter().map(v).collect(),
            radius,
            RHO0,
            InteractionGroups::default(),
        );
        // Particle volume that puts the initial lattice at exactly ρ0 under salva's own kernel
        // (its default, 0.8 dx³, would start the column at ~0.8 ρ0 and let it settle).
        let n = (support / dx).ceil() as i32;
        let mut lattice = 0.0f32;
        for i in -n..=n {
            for j in -n..=n {
                for k in -n..=n {
                    let r = dx * ((i * i + j * j + k * k) as f32).sqrt();
                    lattice += CubicSplineKernel::scalar_apply(r, support);
                }
            }
        }
        fluid.volumes.iter_mut().for_each(|x| *x = 1.0 / lattice);
        // Monaghan artificial viscosity matching porous-sph's α at the same sound speed: salva
        // writes μ with the support radius 2h where porous-sph uses h, hence the ½.
        let mut visc = ArtificialViscosity::new(0.5 * g.artificial_viscosity, 0.0);
        visc.alpha = 1.0;
        visc.beta = 0.0;
        visc.speed_of_sound = g.sound_speed;
        fluid.nonpressure_forces.push(Box::new(visc));
        let _ = world.add_fluid(fluid);
        let _ = world.add_boundary(SalvaBoundary::new(
            g.salva_walls.iter().map(v).collect(),
            InteractionGroups::default(),
        ));
        Self {
            world,
            time: 0.0,
            cfl,
            max_dt,
            dx: dx as f64,
            substeps: 0,
            dt_min: f64::MAX,
        }
    }
}

impl Sim for Salva {
    fn advance_to(&mut self, t: f64) {
        let gravity = nalgebra::Vector3::new(0.0, 0.0, -G as f32);
        while t - self.time > 1e-9 {
            let vmax = self
                .world
                .fluids()
                .iter()
                .flat_map(|(_, f)| f.velocities.iter())
                .map(|v| v.norm_squared())
                .fold(0.0f32, f32::max)
                .sqrt() as f64;
            let dt_cfl = (self.cfl * self.dx / vmax.max(1e-6)).min(self.max_dt);
            let remaining = t - self.time;
            let dt = remaining / (remaining / dt_cfl).ceil();
            self.world.step(dt as f32, &gravity);
            self.time += dt;
            self.substeps += 1;
            self.dt_min = self.dt_min.min(dt);
        }
        self.time = t;
    }

    fn positions(&mut self) -> Vec<Vec3A> {
        self.world
            .fluids()
            .iter()
            .flat_map(|(_, f)| f.positions.iter())
            .map(|p| Vec3A::new(p.x, p.y, p.z))
            .collect()
    }

    fn own_density_errors(&mut self) -> Option<Vec<f32>> {
        None
    }

    fn substeps(&self) -> (u64, f64, f64) {
        (
            self.substeps,
            self.time / self.substeps.max(1) as f64,
            self.dt_min,
        )
    }
}

/// Times at which the state is sampled: every 1/rate and the KO96 times.
fn sample_times(args: &Args) -> Vec<f64> {
    let t_of = |tt: f64| tt / (2.0 * G / L).sqrt();
    let mut ts: Vec<f64> = (1..)
        .map(|k| k as f64 / args.sample_rate)
        .take_while(|&t| t < args.duration - 1e-9)
        .collect();
    ts.push(args.duration);
    for (tt, _) in KO96 {
        if t_of(tt) <= args.duration {
            ts.push(t_of(tt));
        }
    }
    ts.sort_by(f64::total_cmp);
    ts.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    ts
}

#[allow(
    clippy::too_many_arguments,
    reason = "one call site, all plain settings"
)]
fn run(
    sim: &mut dyn Sim,
    code: &str,
    solver: String,
    threads: usize,
    g: &Geometry,
    ests: &[Estimator],
    wall_grid: &Grid,
    args: &Args,
) -> RunResult {
    let t_of = |tt: f64| tt / (2.0 * G / L).sqrt();
    let mut stats = vec![DensityStats::default(); ests.len()];
    let mut own = DensityStats::default();
    let mut has_own = false;
    let mut front = vec![f64::NAN; KO96.len()];
    let mut wall = Duration::ZERO;
    let mut next_print = args.duration / 10.0;
    for t in sample_times(args) {
        let t0 = Instant::now();
        sim.advance_to(t);
        wall += t0.elapsed();
        let pos = sim.positions();
        assert!(
            pos.iter().all(|p| p.is_finite()),
            "{code}: non-finite position at t = {t}"
        );
        for (s, e) in stats.iter_mut().zip(ests) {
            let err = e.errors(&pos, &g.walls, wall_grid);
            if std::env::var_os("PEERS_DEBUG").is_some() {
                let (k, m) =
                    err.iter()
                        .enumerate()
                        .fold((0, f32::MIN), |a, (k, &x)| if x > a.1 { (k, x) } else { a });
                eprintln!("    {code} t={t:.4} {}: max {m:.4} at {:?}", e.name, pos[k]);
            }
            s.add(&err);
        }
        if let Some(e) = sim.own_density_errors() {
            own.add(&e);
            has_own = true;
        }
        for (k, (tt, _)) in KO96.iter().enumerate() {
            if (t - t_of(*tt)).abs() < 1e-9 {
                let xf = pos.iter().map(|p| p.x).fold(f32::MIN, f32::max) as f64 + 0.5 * args.dx;
                front[k] = xf / L;
            }
        }
        if t >= next_print {
            eprintln!(
                "  {code} ({threads} thr): t = {t:.3} s, wall {:.1} s, max compression {:.4}",
                wall.as_secs_f64(),
                stats[0].max_compression
            );
            next_print += args.duration / 10.0;
        }
    }
    let (substeps, dt_mean, dt_min) = sim.substeps();
    RunResult {
        code: code.to_string(),
        solver,
        threads,
        fluid: g.fluid.len(),
        walls: g.walls.len(),
        substeps,
        dt_mean,
        dt_min,
        wall,
        simulated: args.duration,
        density: stats.into_iter().map(DensityStats::finish).collect(),
        own: has_own.then(|| own.finish()),
        front,
    }
}

fn pct(x: f64) -> String {
    format!("{:.2} %", 100.0 * x)
}

fn table(results: &[RunResult], ests: &[Estimator]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| code | solver | threads | fluid / wall particles | substeps | Δt mean (min) | wall s per sim s | max ρ err ({}) | mean ρ err ({}) | max ρ err ({}) | own max ρ err | Z at T={} (exp {}) | Z at T={} (exp {}) |",
        ests[0].name, ests[0].name, ests[1].name, KO96[0].0, KO96[0].1, KO96[1].0, KO96[1].1
    );
    let _ = writeln!(
        s,
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
    );
    for r in results {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} / {} | {} | {:.2e} ({:.2e}) s | {:.1} | {} | {} | {} | {} | {:.3} | {:.3} |",
            r.code,
            r.solver,
            r.threads,
            r.fluid,
            r.walls,
            r.substeps,
            r.dt_mean,
            r.dt_min,
            r.wall_per_sim_s(),
            pct(r.density[0].max_compression as f64),
            pct(r.density[0].max_mean_compression as f64),
            pct(r.density[1].max_compression as f64),
            r.own
                .map(|o| pct(o.max_compression as f64))
                .unwrap_or_else(|| "n/a".into()),
            r.front[0],
            r.front[1],
        );
    }
    s
}

fn detail_table(results: &[RunResult], ests: &[Estimator]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| code | solver | threads | estimator | max (ρ/ρ0−1)⁺ | max mean (ρ/ρ0−1)⁺ | time-avg mean (ρ/ρ0−1)⁺ | max \\|ρ/ρ0−1\\| | max mean \\|ρ/ρ0−1\\| |"
    );
    let _ = writeln!(s, "|---|---|---:|---|---:|---:|---:|---:|---:|");
    for r in results {
        let rows = ests
            .iter()
            .map(|e| e.name.to_string())
            .zip(r.density.iter().copied())
            .chain(r.own.map(|o| ("own".to_string(), o)));
        for (name, d) in rows {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                r.code,
                r.solver,
                r.threads,
                name,
                pct(d.max_compression as f64),
                pct(d.max_mean_compression as f64),
                pct(d.avg_mean_compression),
                pct(d.max_abs as f64),
                pct(d.max_mean_abs as f64),
            );
        }
    }
    s
}

fn main() {
    let args = parse_args().unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2);
    });
    let g = geometry(&args);
    let dx = args.dx as f32;
    let h = g.build.config.smoothing_ratio * dx;
    let ests = [
        Estimator::new("Wendland C2", KernelKind::WendlandC2, h, dx, &g.walls),
        Estimator::new("cubic spline", KernelKind::CubicSpline, h, dx, &g.walls),
    ];
    let wall_grid = Grid::new(&g.walls, 2.0 * h);
    eprintln!(
        "T2 dam break, walled slab: dx = {:.5} m (L/{:.0}), {} fluid + {} wall particles, {} layers across, {} s simulated",
        args.dx,
        L / args.dx,
        g.fluid.len(),
        g.walls.len(),
        args.layers,
        args.duration
    );
    let mut results = Vec::new();
    let total = Instant::now();
    for &threads in &args.threads {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        pool.install(|| {
            let mut variants = Vec::new();
            for s in &args.porous_solvers {
                match s.as_str() {
                    "wcsph" => variants.push((
                        PressureSolver::Wcsph,
                        g.build.config.timestep.cfl,
                        format!(
                            "WCSPH Tait γ=7, c={:.1} m/s, CFL {}, Wendland C2 h=1.2dx",
                            g.sound_speed, g.build.config.timestep.cfl
                        ),
                    )),
                    "incompressible" => {
                        for &tol in &args.inc_tol {
                            for &cfl in &args.inc_cfl {
                                variants.push((
                                    PressureSolver::Incompressible(IncompressibleSettings {
                                        tolerance: tol,
                                        ..IncompressibleSettings::default()
                                    }),
                                    cfl,
                                    format!(
                                        "incompressible, tol {} (mean), CFL {cfl}, Wendland C2 h=1.2dx",
                                        pct(tol as f64),
                                    ),
                                ));
                            }
                        }
                    }
                    other => panic!("unknown porous-sph solver {other:?} (wcsph, incompressible)"),
                }
            }
            if args.codes.iter().any(|c| c == "porous-sph") {
                for (pressure, cfl, solver) in &variants {
                    let mut ps = PorousSph::new(&g, *pressure, *cfl, args.salva_max_dt as f32);
                    results.push(run(
                        &mut ps,
                        "porous-sph",
                        solver.clone(),
                        threads,
                        &g,
                        &ests,
                        &wall_grid,
                        &args,
                    ));
                }
            }
            let salva_tols: &[f32] = if args.codes.iter().any(|c| c == "salva3d") {
                &args.salva_tol
            } else {
                &[]
            };
            for &tol in salva_tols {
                let solver = format!(
                    "DFSPH tol {} (avg), CFL {}, cubic spline 2.4dx",
                    pct(tol as f64),
                    args.salva_cfl
                );
                let mut sv = Salva::new(&g, dx, tol, args.salva_cfl, args.salva_max_dt);
                let mut r = run(
                    &mut sv, "salva3d", solver, threads, &g, &ests, &wall_grid, &args,
                );
                r.walls = g.salva_walls.len();
                results.push(r);
            }
        });
    }
    let command = format!(
        "cargo run --release --manifest-path benches/peers/Cargo.toml --{}",
        std::env::args()
            .skip(1)
            .map(|a| format!(" {a}"))
            .collect::<String>()
    );
    let nproc = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let mut md = String::new();
    let _ = writeln!(md, "# porous-sph vs salva3d: T2 dam break\n");
    let _ = writeln!(md, "Command: `{command}`\n");
    let _ = writeln!(
        md,
        "Machine: {nproc} cores (available_parallelism); rayon thread counts {:?}; porous-sph {} (this tree), salva3d 0.11.0, rustc from the toolchain in use; release profile. Whole run {:.0} s.\n",
        args.threads,
        env!("CARGO_PKG_VERSION"),
        total.elapsed().as_secs_f64()
    );
    let _ = writeln!(
        md,
        "Case: column L = {L} m × 2L, tank 4L, walled slab {} layers thick (walls in y; porous-sph: 3 wall layers, Akinci volumes capped at the lattice volume; salva: {}; open top), dx = {:.5} m (L/{:.0}), {} s simulated, sampled at {} Hz.\n",
        args.layers,
        if args.salva_wall_layers == 3 {
            "the same 3 layers"
        } else {
            "one Akinci sheet per face, set back so the initial lattice is at ρ0 in its own density"
        },
        args.dx,
        L / args.dx,
        args.duration,
        args.sample_rate
    );
    let _ = writeln!(md, "{}", table(&results, &ests));
    let _ = writeln!(md, "Density errors by estimator:\n");
    let _ = writeln!(md, "{}", detail_table(&results, &ests));
    print!("{md}");
    if let Err(e) = std::fs::write(&args.out, &md) {
        eprintln!("cannot write {}: {e}", args.out.display());
    }
}
