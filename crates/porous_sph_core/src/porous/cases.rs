//! Porous-only validation cases (docs/validation.md: T6 capillary column, T7 horizontal imbibition,
//! Darcy column), reusable by the integration tests and the report. Each builds a simple cubic
//! lattice (h = 1.2 dx, Wendland C2), fixed S = 1 source/sink layers as reservoirs, and runs the
//! implicit `Darcy` solve ([`super::implicit::exchange_porous`]) alone.

use super::implicit::{exchange_porous, ImplicitSettings};
use super::material::{Permeability, PorousMaterial};
use super::state::{
    pore_velocity, rest_solid_density, transmissibility, update_density, update_pressures,
    PorousContext, PorousState,
};
use crate::kernel::{Kernel, KernelKind};
use crate::neighbors::{brute_force, NeighborList};
use crate::periodic::Periodicity;
use crate::phase::Phase;
use glam::Vec3A;

/// h / dx of every case.
pub const SMOOTHING_RATIO: f32 = 1.2;

/// Dry solid density of the case bodies (kg/m³ of bulk volume); it only sets m_i = ρ dx³.
pub const CASE_SOLID_DENSITY: f64 = 300.0;

/// An owned porous-only scene: particle arrays, neighbour list and porous state.
#[derive(Debug, Clone)]
pub struct PorousScene {
    /// Positions (m).
    pub pos: Vec<Vec3A>,
    /// Velocities (m/s).
    pub vel: Vec<Vec3A>,
    /// Smoothing lengths (m).
    pub h: Vec<f32>,
    /// Phases.
    pub phase: Vec<Phase>,
    /// Body indices.
    pub body: Vec<u32>,
    /// Neighbour list (brute force; the scenes are small).
    pub neighbors: NeighborList,
    /// Periodic axes.
    pub periodic: Periodicity,
    /// Kernel (Wendland C2).
    pub kernel: Kernel,
    /// Gravity (m/s²).
    pub gravity: Vec3A,
    /// Liquid rest density (kg/m³).
    pub fluid_density: f64,
    /// Materials.
    pub materials: Vec<PorousMaterial>,
    /// Porous state.
    pub state: PorousState,
}

impl PorousScene {
    /// Builds a scene of particles at `pos` (phases, bodies, material indices given), spacing
    /// `dx`; computes the neighbour list, solid masses, rest densities and volumes.
    #[expect(
        clippy::too_many_arguments,
        reason = "a plain constructor of a test scene"
    )]
    pub fn new(
        pos: Vec<Vec3A>,
        phase: Vec<Phase>,
        body: Vec<u32>,
        material: Vec<u16>,
        materials: Vec<PorousMaterial>,
        dx: f32,
        periodic: Periodicity,
        gravity: Vec3A,
    ) -> Self {
        let n = pos.len();
        let h = vec![SMOOTHING_RATIO * dx; n];
        let neighbors = brute_force(&pos, &h, 2.0, &periodic);
        let kernel = Kernel::new(KernelKind::WendlandC2);
        let mut state = PorousState::new(n);
        for i in 0..n {
            if phase[i] == Phase::Porous {
                state.solid_mass[i] = CASE_SOLID_DENSITY * (dx as f64).powi(3);
                state.rest_volume[i] = (dx as f64).powi(3);
                state.material[i] = material[i];
                state.permeability[i] = materials[material[i] as usize]
                    .permeability
                    .fitted_to_lattice(kernel, h[i], dx);
            }
        }
        let mut scene = Self {
            pos,
            vel: vec![Vec3A::ZERO; n],
            h,
            phase,
            body,
            neighbors,
            periodic,
            kernel,
            gravity,
            fluid_density: 1000.0,
            materials,
            state,
        };
        let (ctx, st) = scene.split();
        st.rest_solid_density = rest_solid_density(&ctx, &st.solid_mass);
        update_density(&ctx, st);
        update_pressures(&ctx, st);
        scene
    }

    /// The read-only context and the mutable state, borrowed together.
    pub fn split(&mut self) -> (PorousContext<'_>, &mut PorousState) {
        (
            PorousContext {
                pos: &self.pos,
                vel: &self.vel,
                h: &self.h,
                phase: &self.phase,
                body: &self.body,
                neighbors: &self.neighbors,
                periodic: &self.periodic,
                kernel: self.kernel,
                gravity: self.gravity,
                fluid_density: self.fluid_density,
                materials: &self.materials,
            },
            &mut self.state,
        )
    }
}

/// Cell centres origin + (i + ½, j + ½, k + ½) dx of an nx × ny × nz lattice.
pub fn lattice(n: [usize; 3], dx: f32, origin: Vec3A) -> Vec<Vec3A> {
    let mut out = Vec::with_capacity(n[0] * n[1] * n[2]);
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                out.push(origin + Vec3A::new(i as f32 + 0.5, j as f32 + 0.5, k as f32 + 0.5) * dx);
            }
        }
    }
    out
}

/// Layer index along `axis` of lattice positions: round((x − origin)/dx − ½).
fn layer_of(p: Vec3A, axis: usize, origin: f32, dx: f32) -> i64 {
    ((p[axis] - origin) / dx - 0.5).round() as i64
}

/// Mean saturation per layer along `axis` over free porous particles: (layer centre, mean S).
fn layer_means(
    scene: &PorousScene,
    axis: usize,
    origin: f32,
    dx: f32,
    layers: usize,
) -> Vec<(f64, f64)> {
    let mut sum = vec![0.0; layers];
    let mut cnt = vec![0usize; layers];
    for i in 0..scene.pos.len() {
        if scene.phase[i] != Phase::Porous || scene.state.fixed[i] {
            continue;
        }
        let l = layer_of(scene.pos[i], axis, origin, dx);
        if l >= 0 && (l as usize) < layers {
            sum[l as usize] += scene.state.saturation[i];
            cnt[l as usize] += 1;
        }
    }
    (0..layers)
        .filter(|&l| cnt[l] > 0)
        .map(|l| ((l as f64 + 0.5) * dx as f64, sum[l] / cnt[l] as f64))
        .collect()
}

/// First position where a decreasing profile crosses `level`, linearly interpolated.
fn crossing(profile: &[(f64, f64)], level: f64) -> Option<f64> {
    for w in profile.windows(2) {
        let ((x0, s0), (x1, s1)) = (w[0], w[1]);
        if s0 >= level && s1 < level {
            return Some(x0 + (s0 - level) / (s0 - s1) * (x1 - x0));
        }
    }
    None
}

/// One porous–porous step of `model` over `dt` on a porous-only scene: the implicit `Darcy`
/// solve, or one explicit `Paper` step (no fluid particles). Returns (boundary inflow (kg),
/// nonlinear iterations, Krylov iterations, final residual).
fn model_step(
    scene: &mut PorousScene,
    model: super::DiffusionModel,
    dt: f64,
    settings: &ImplicitSettings,
) -> (f64, usize, usize, f64) {
    let (ctx, st) = scene.split();
    match model {
        super::DiffusionModel::Darcy => {
            let s = exchange_porous(&ctx, st, dt, settings);
            (s.boundary_inflow, s.iterations, s.cg_iterations, s.residual)
        }
        super::DiffusionModel::Paper => {
            let mut no_fluid = vec![0.0; ctx.len()];
            let s = super::paper::step(
                &ctx,
                st,
                super::darcy::FluidArrays {
                    mass: &mut no_fluid,
                    pressure: &[],
                    nominal_mass: 0.0,
                },
                dt,
            );
            (s.boundary_inflow, 0, 0, 0.0)
        }
    }
}

/// Parameters of T6, the capillary equilibrium column (docs/validation.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColumnParams {
    /// Column width in x and y (m), default 0.02.
    pub width: f64,
    /// Column height above the reservoir surface (m), default 0.12.
    pub height: f64,
    /// Spacing (m), default 2.5e−3.
    pub dx: f64,
    /// Layers of fixed S = 1 reservoir particles below the column, default 3.
    pub source_layers: usize,
    /// Permeability (m²), default 1e−8.
    pub permeability: f64,
    /// Liquid viscosity (Pa·s), default 0.01.
    pub viscosity: f64,
    /// k_c (Pa), default 1000.
    pub capillary_pressure: f64,
    /// α, default 0.5.
    pub capillary_exponent: f64,
    /// β, default 1.
    pub relative_permeability_exponent: f64,
    /// φ0, default 0.7.
    pub porosity: f64,
    /// |g| (m/s²), default 9.81.
    pub gravity: f64,
    /// First implicit time step (s), default 0.01; grows by `dt_growth` each step.
    pub dt_first: f64,
    /// Growth factor of the step, default 1.5.
    pub dt_growth: f64,
    /// Largest step (s), default 50.
    pub dt_max: f64,
    /// Steady when max |ΔS| over a step is below this, default 1e−7 (for `Paper`: when
    /// max |ΔS|/Δt is below `steady_tolerance / dt_max`, the same rate).
    pub steady_tolerance: f64,
    /// Step cap, default 400.
    pub max_steps: usize,
    /// Porous-flow model, default `Darcy` (implicit, growing steps); `Paper` runs
    /// [`super::paper::step`] explicitly with `paper_dt` for at most `paper_steps`.
    pub model: super::DiffusionModel,
    /// Explicit step of the `Paper` model (s), default 1e−4.
    pub paper_dt: f64,
    /// Step cap of the `Paper` model, default 200 000 (20 s).
    pub paper_steps: usize,
}

impl Default for ColumnParams {
    fn default() -> Self {
        Self {
            width: 0.02,
            height: 0.12,
            dx: 2.5e-3,
            source_layers: 3,
            permeability: 1e-8,
            viscosity: 0.01,
            capillary_pressure: 1000.0,
            capillary_exponent: 0.5,
            relative_permeability_exponent: 1.0,
            porosity: 0.7,
            gravity: 9.81,
            dt_first: 0.01,
            dt_growth: 1.5,
            dt_max: 50.0,
            steady_tolerance: 1e-7,
            max_steps: 400,
            model: super::DiffusionModel::Darcy,
            paper_dt: 1e-4,
            paper_steps: 200_000,
        }
    }
}

/// Result of [`capillary_column`].
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnResult {
    /// Height of each layer centre above the reservoir surface (m).
    pub z: Vec<f64>,
    /// Mean saturation of the layer.
    pub saturation: Vec<f64>,
    /// S_exact(z) = max(0, 1 − (ρ g z / k_c)^{1/α}).
    pub exact: Vec<f64>,
    /// RMS(S − S_exact) over the layers.
    pub rms: f64,
    /// Height where S = 0.5 (m), interpolated.
    pub z_half: f64,
    /// Exact height where S = 0.5: z_max (1 − 0.5)^α... = z_max · 0.5^α (m).
    pub z_half_exact: f64,
    /// Height of the highest layer with S > 0.01 (m).
    pub z_top_wet: f64,
    /// z_max = k_c / (ρ g) (m).
    pub z_max: f64,
    /// max |v^p| over wet particles at the end (m/s).
    pub max_pore_speed: f64,
    /// K ρ g / (φ μ) (m/s).
    pub pore_speed_scale: f64,
    /// Steps taken and simulated time (s).
    pub steps: usize,
    /// Simulated time (s).
    pub time: f64,
    /// Nonlinear iterations summed over the steps.
    pub iterations: usize,
    /// True when the steady criterion was met.
    pub steady: bool,
    /// |liquid in body − boundary inflow| / liquid in body at the end.
    pub mass_error: f64,
    /// Particles (column and reservoir).
    pub particles: usize,
}

/// T6: a dry column standing in a reservoir (fixed S = 1 layers with hydrostatic pore pressure
/// below a free surface at the top face of the source layers, z = 0), run with growing implicit
/// steps to steady state. z is measured from that surface: the reservoir imposes
/// Ψ = ρ g z_surface, so the discrete equilibrium is S(z) = 1 − (ρ g z/k_c)^{1/α} at the
/// particle heights z.
pub fn capillary_column(p: &ColumnParams) -> ColumnResult {
    let dx = p.dx as f32;
    let nxy = (p.width / p.dx).round() as usize;
    let nz_col = (p.height / p.dx).round() as usize;
    let ns = p.source_layers;
    let origin = Vec3A::new(0.0, 0.0, -(ns as f32) * dx);
    let pos = lattice([nxy, nxy, nz_col + ns], dx, origin);
    let n = pos.len();
    let mat = PorousMaterial {
        porosity: p.porosity,
        permeability: Permeability::isotropic(p.permeability),
        capillary_pressure: p.capillary_pressure,
        capillary_exponent: p.capillary_exponent,
        relative_permeability_exponent: p.relative_permeability_exponent,
        liquid_viscosity: p.viscosity,
        pore_pressure_stiffness: 0.0,
        ..PorousMaterial::default()
    };
    let mut scene = PorousScene::new(
        pos,
        vec![Phase::Porous; n],
        vec![0; n],
        vec![0; n],
        vec![mat],
        dx,
        Periodicity::none(),
        Vec3A::new(0.0, 0.0, -p.gravity as f32),
    );
    let rho = scene.fluid_density;
    for i in 0..n {
        let z = scene.pos[i].z as f64;
        if z < 0.0 {
            scene.state.fixed[i] = true;
            // Hydrostatic reservoir below its free surface z = 0.
            scene.state.fixed_pressure[i] = rho * p.gravity * (0.0 - z);
            let pv = scene.state.pore_volume(i);
            scene.state.absorbed_mass[i] = rho * pv;
        }
    }
    let settings = ImplicitSettings::default();
    let paper = p.model == super::DiffusionModel::Paper;
    let (mut dt, dt_max, max_steps) = if paper {
        (p.paper_dt, p.paper_dt, p.paper_steps)
    } else {
        (p.dt_first, p.dt_max, p.max_steps)
    };
    let steady_rate = p.steady_tolerance / p.dt_max;
    let mut time = 0.0;
    let mut steps = 0;
    let mut iterations = 0;
    let mut steady = false;
    let mut inflow = 0.0;
    let mut before = scene.state.saturation.clone();
    while steps < max_steps {
        before.copy_from_slice(&scene.state.saturation);
        let (given, its, _, _) = model_step(&mut scene, p.model, dt, &settings);
        inflow += given;
        iterations += its;
        time += dt;
        steps += 1;
        let st = &scene.state;
        let change = (0..n)
            .map(|i| (st.saturation[i] - before[i]).abs())
            .fold(0.0, f64::max);
        if change < steady_rate * dt && dt >= dt_max {
            steady = true;
            break;
        }
        dt = (dt * p.dt_growth).min(dt_max);
    }
    let (ctx, st) = scene.split();
    pore_velocity(&ctx, st);
    let held = st.absorbed_total(&ctx);
    let mass_error = if held > 0.0 {
        (held - inflow).abs() / held
    } else {
        0.0
    };
    let profile = layer_means(&scene, 2, 0.0, dx, nz_col);
    let z_max = p.capillary_pressure / (rho * p.gravity);
    let exact_at = |z: f64| (1.0 - (z / z_max).powf(1.0 / p.capillary_exponent)).max(0.0);
    let z: Vec<f64> = profile.iter().map(|q| q.0).collect();
    let saturation: Vec<f64> = profile.iter().map(|q| q.1).collect();
    let exact: Vec<f64> = z.iter().map(|&z| exact_at(z)).collect();
    let rms = (saturation
        .iter()
        .zip(&exact)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        / z.len() as f64)
        .sqrt();
    let z_half = crossing(&profile, 0.5).unwrap_or(f64::NAN);
    let z_top_wet = profile
        .iter()
        .filter(|q| q.1 > 0.01)
        .map(|q| q.0)
        .fold(0.0, f64::max);
    let mut max_pore_speed = 0.0f64;
    for i in 0..n {
        if scene.phase[i] == Phase::Porous
            && !scene.state.fixed[i]
            && scene.state.saturation[i] > 0.01
        {
            max_pore_speed = max_pore_speed.max(scene.state.pore_velocity[i].length() as f64);
        }
    }
    ColumnResult {
        z,
        saturation,
        exact,
        rms,
        z_half,
        z_half_exact: z_max * 0.5f64.powf(p.capillary_exponent),
        z_top_wet,
        z_max,
        max_pore_speed,
        pore_speed_scale: p.permeability * rho * p.gravity / (p.porosity * p.viscosity),
        steps,
        time,
        iterations,
        steady,
        mass_error,
        particles: n,
    }
}

/// Parameters of T7, horizontal imbibition (docs/validation.md).
#[derive(Debug, Clone, PartialEq)]
pub struct ImbibitionParams {
    /// Strip length (m), default 0.2.
    pub length: f64,
    /// Spacing (m), default 1e−3.
    pub dx: f64,
    /// Layers across (y and z, periodic; ≥ 5 so the periodic box exceeds two supports), default 5.
    pub cross_layers: usize,
    /// Fixed S = 1 feed layers at x < 0, default 3.
    pub source_layers: usize,
    /// φ0, default 0.7.
    pub porosity: f64,
    /// K (m²), default 1e−9.
    pub permeability: f64,
    /// μ (Pa·s), default 0.01.
    pub viscosity: f64,
    /// α, default 0.1.
    pub capillary_exponent: f64,
    /// k_c (Pa), default 15 000.
    pub capillary_pressure: f64,
    /// β, default 7.
    pub relative_permeability_exponent: f64,
    /// Initial saturation, default 0.01.
    pub initial_saturation: f64,
    /// First step (s), default 1e−3.
    pub dt_first: f64,
    /// Step as a fraction of the current time once t > dt_first / fraction, default 0.05.
    pub dt_fraction: f64,
    /// End time (s), default 3.2.
    pub t_end: f64,
    /// Times (s) at which profiles are recorded (hit exactly), default [0.1, 0.4, 1.6].
    pub profile_times: Vec<f64>,
    /// Implicit solver settings.
    pub solver: ImplicitSettings,
    /// Porous-flow model, default `Darcy` (implicit, Δt = `dt_fraction` t); `Paper` runs
    /// [`super::paper::step`] explicitly with the fixed step `paper_dt`.
    pub model: super::DiffusionModel,
    /// Explicit step of the `Paper` model (s), default 5e−6 (docs/validation.md: the singular
    /// diffusivity at α = 0.1 needs about that at dx = 1 mm).
    pub paper_dt: f64,
}

impl Default for ImbibitionParams {
    fn default() -> Self {
        Self {
            length: 0.2,
            dx: 1e-3,
            cross_layers: 5,
            source_layers: 3,
            porosity: 0.7,
            permeability: 1e-9,
            viscosity: 0.01,
            capillary_exponent: 0.1,
            capillary_pressure: 15_000.0,
            relative_permeability_exponent: 7.0,
            initial_saturation: 0.01,
            dt_first: 1e-3,
            dt_fraction: 0.05,
            t_end: 3.2,
            profile_times: vec![0.1, 0.4, 1.6],
            solver: ImplicitSettings::default(),
            model: super::DiffusionModel::Darcy,
            paper_dt: 5e-6,
        }
    }
}

/// Result of [`imbibition`].
#[derive(Debug, Clone, PartialEq)]
pub struct ImbibitionResult {
    /// Times (s) after each step.
    pub times: Vec<f64>,
    /// Position of the S = 0.5 front from the fed face x = 0 (m), NaN before it forms.
    pub fronts: Vec<f64>,
    /// Profiles (t, [(x, mean S)]) at the requested times.
    pub profiles: Vec<(f64, Vec<(f64, f64)>)>,
    /// Smallest and largest saturation of any free particle over the run.
    pub s_min: f64,
    /// Largest saturation of any free particle over the run.
    pub s_max: f64,
    /// Largest decrease of any particle's saturation between steps (monotonicity check).
    pub max_decrease: f64,
    /// Nonlinear iterations summed over the steps.
    pub iterations: usize,
    /// CG iterations summed over the steps.
    pub cg_iterations: usize,
    /// Steps taken.
    pub steps: usize,
    /// Largest final residual of any step (saturation units).
    pub max_residual: f64,
    /// Relative liquid-balance error at the end (body liquid vs boundary inflow).
    pub mass_error: f64,
    /// Particles (strip and source).
    pub particles: usize,
}

impl ImbibitionResult {
    /// Least-squares exponent n of front = a tᴺ over the fronts within [x_lo, x_hi] (m), with
    /// the t range spanned (decades).
    pub fn exponent(&self, x_lo: f64, x_hi: f64) -> (f64, f64) {
        let pts: Vec<(f64, f64)> = self
            .times
            .iter()
            .zip(&self.fronts)
            .filter(|(_, &x)| x.is_finite() && x >= x_lo && x <= x_hi)
            .map(|(&t, &x)| (t.ln(), x.ln()))
            .collect();
        let k = pts.len() as f64;
        if pts.len() < 2 {
            return (f64::NAN, 0.0);
        }
        let (mx, my) = (
            pts.iter().map(|p| p.0).sum::<f64>() / k,
            pts.iter().map(|p| p.1).sum::<f64>() / k,
        );
        let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        let sxx: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
        let decades = (pts.last().map(|p| p.0).unwrap_or(0.0) - pts[0].0) / std::f64::consts::LN_10;
        (sxy / sxx, decades)
    }

    /// Front at time `t` (m), linearly interpolated in the record.
    pub fn front_at(&self, t: f64) -> f64 {
        for w in 0..self.times.len().saturating_sub(1) {
            let (t0, t1) = (self.times[w], self.times[w + 1]);
            if t0 <= t && t <= t1 {
                let a = (t - t0) / (t1 - t0);
                return self.fronts[w] * (1.0 - a) + self.fronts[w + 1] * a;
            }
        }
        f64::NAN
    }
}

/// T7: a strip, periodic across, fed at x = 0 by fixed S = 1 layers (Ψ = 0, no gravity),
/// initially at S0; backward-Euler steps growing with t (Δt = fraction · t), so the discrete
/// solution stays close to self-similar. x is measured from the fed face (the boundary between
/// the fixed layers and the strip).
pub fn imbibition(p: &ImbibitionParams) -> ImbibitionResult {
    let dx = p.dx as f32;
    let nx = (p.length / p.dx).round() as usize;
    let nc = p.cross_layers;
    let ns = p.source_layers;
    let origin = Vec3A::new(-(ns as f32) * dx, 0.0, 0.0);
    let pos = lattice([nx + ns, nc, nc], dx, origin);
    let n = pos.len();
    let mat = PorousMaterial {
        porosity: p.porosity,
        permeability: Permeability::isotropic(p.permeability),
        capillary_pressure: p.capillary_pressure,
        capillary_exponent: p.capillary_exponent,
        relative_permeability_exponent: p.relative_permeability_exponent,
        liquid_viscosity: p.viscosity,
        pore_pressure_stiffness: 0.0,
        ..PorousMaterial::default()
    };
    let side = nc as f32 * dx;
    let periodic = Periodicity::new(
        [false, true, true],
        Vec3A::new(-1.0, 0.0, 0.0),
        Vec3A::new(1.0, side, side),
    );
    let mut scene = PorousScene::new(
        pos,
        vec![Phase::Porous; n],
        vec![0; n],
        vec![0; n],
        vec![mat],
        dx,
        periodic,
        Vec3A::ZERO,
    );
    let rho = scene.fluid_density;
    for i in 0..n {
        if scene.pos[i].x < 0.0 {
            scene.state.fixed[i] = true;
            scene.state.set_saturation(i, 1.0, rho);
        } else {
            scene.state.set_saturation(i, p.initial_saturation, rho);
        }
    }
    {
        let (ctx, st) = scene.split();
        update_pressures(&ctx, st);
    }
    let settings = p.solver;
    let mut out = ImbibitionResult {
        particles: n,
        times: Vec::new(),
        fronts: Vec::new(),
        profiles: Vec::new(),
        s_min: f64::INFINITY,
        s_max: f64::NEG_INFINITY,
        max_decrease: 0.0,
        iterations: 0,
        cg_iterations: 0,
        steps: 0,
        max_residual: 0.0,
        mass_error: 0.0,
    };
    let initial = {
        let (ctx, st) = scene.split();
        st.absorbed_total(&ctx)
    };
    let mut inflow = 0.0;
    let mut t = 0.0;
    let mut next_profile = 0;
    while t < p.t_end * (1.0 - 1e-12) {
        let mut dt = if p.model == super::DiffusionModel::Paper {
            p.paper_dt
        } else {
            (p.dt_fraction * t).max(p.dt_first)
        }
        .min(p.t_end - t);
        if let Some(&tp) = p.profile_times.get(next_profile) {
            if t + dt > tp {
                dt = tp - t;
            }
        }
        let before = scene.state.saturation.clone();
        let (given, iterations, cg_iterations, residual) =
            model_step(&mut scene, p.model, dt, &settings);
        let st = &scene.state;
        inflow += given;
        out.iterations += iterations;
        out.cg_iterations += cg_iterations;
        out.steps += 1;
        out.max_residual = out.max_residual.max(residual);
        t += dt;
        for i in 0..n {
            if !st.fixed[i] {
                let s = st.saturation[i];
                out.s_min = out.s_min.min(s);
                out.s_max = out.s_max.max(s);
                out.max_decrease = out.max_decrease.max(before[i] - s);
            }
        }
        let profile = layer_means(&scene, 0, 0.0, dx, nx);
        out.times.push(t);
        out.fronts.push(crossing(&profile, 0.5).unwrap_or(f64::NAN));
        if let Some(&tp) = p.profile_times.get(next_profile) {
            if (t - tp).abs() <= 1e-12 * tp.max(1.0) {
                out.profiles.push((t, profile));
                next_profile += 1;
            }
        }
    }
    let (ctx, st) = scene.split();
    let held = st.absorbed_total(&ctx);
    out.mass_error = (held - initial - inflow).abs() / held.max(f64::MIN_POSITIVE);
    out
}

/// Parameters of the Darcy column (docs/validation.md).
#[derive(Debug, Clone, PartialEq)]
pub struct DarcyColumnParams {
    /// Layers from the top down: (thickness (m), K (m²)). Default one layer 0.1 m of 1e−9.
    pub layers: Vec<(f64, f64)>,
    /// Spacing (m), default 2.5e−3.
    pub dx: f64,
    /// Layers across (x and y, periodic), default 5.
    pub cross_layers: usize,
    /// Fixed reservoir layers above and below, default 3.
    pub reservoir_layers: usize,
    /// Ponded head h_p above the top face (m), default 0.
    pub ponded_head: f64,
    /// μ (Pa·s), default 0.01.
    pub viscosity: f64,
    /// φ0, default 0.7.
    pub porosity: f64,
    /// k_c (Pa), default 1000; α default 0.5 (the column stays saturated, P^c = 0).
    pub capillary_pressure: f64,
    /// |g| (m/s²), default 9.81.
    pub gravity: f64,
    /// Permeability of the fixed reservoir particles relative to the adjacent layer,
    /// default 1000: the reservoirs stand for free water, which has no flow resistance, so the
    /// pairs crossing the face get the harmonic mean 2K of the column side.
    pub reservoir_permeability_ratio: f64,
    /// Porous-flow model, default `Darcy` (implicit); `Paper` runs [`super::paper::step`]
    /// explicitly with `paper_dt` for `paper_steps` and measures the sink inflow over the last
    /// quarter of the run.
    pub model: super::DiffusionModel,
    /// Explicit step of the `Paper` model (s), default 1e−3.
    pub paper_dt: f64,
    /// Steps of the `Paper` model, default 20 000.
    pub paper_steps: usize,
    /// Implicit step (s), default 10.
    pub dt: f64,
    /// Steps, default 10.
    pub steps: usize,
}

impl Default for DarcyColumnParams {
    fn default() -> Self {
        Self {
            layers: vec![(0.1, 1e-9)],
            dx: 2.5e-3,
            cross_layers: 5,
            reservoir_layers: 3,
            ponded_head: 0.0,
            viscosity: 0.01,
            porosity: 0.7,
            capillary_pressure: 1000.0,
            gravity: 9.81,
            reservoir_permeability_ratio: 1000.0,
            model: super::DiffusionModel::Darcy,
            paper_dt: 1e-3,
            paper_steps: 20_000,
            dt: 10.0,
            steps: 10,
        }
    }
}

/// Result of [`darcy_column`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DarcyColumnResult {
    /// Measured steady flux q (m/s): liquid volume per area and time into the bottom sink.
    pub flux: f64,
    /// (K_eff/μ) ρ g (1 + h_p/L), K_eff the harmonic mean ΣL_i / Σ(L_i/K_i) (m/s).
    pub expected: f64,
    /// |flux − expected| / expected.
    pub rel_error: f64,
    /// Largest saturation of a free particle at the end.
    pub s_max: f64,
    /// Smallest saturation of a free particle at the end.
    pub s_min: f64,
    /// Final residual of the last implicit step (saturation units).
    pub residual: f64,
    /// Nonlinear iterations of the last implicit step.
    pub iterations: usize,
    /// Particles (column and reservoirs).
    pub particles: usize,
}

/// Darcy column: a saturated column between a ponded reservoir on top (fixed layers with
/// hydrostatic P^w below a surface h_p above the top face) and a free outflow at the bottom
/// (fixed layers with P = 0 at the bottom face, hydrostatic below it). The steady flux is
/// measured as the pair fluxes into the bottom sink divided by ρ_f and the cross-section.
pub fn darcy_column(p: &DarcyColumnParams) -> DarcyColumnResult {
    let dx = p.dx as f32;
    let nc = p.cross_layers;
    let nr = p.reservoir_layers;
    let layer_n: Vec<usize> = p
        .layers
        .iter()
        .map(|l| (l.0 / p.dx).round() as usize)
        .collect();
    let ncol: usize = layer_n.iter().sum();
    let length = ncol as f64 * p.dx;
    // z = 0 at the bottom face, column up to z = L.
    let origin = Vec3A::new(0.0, 0.0, -(nr as f32) * dx);
    let pos = lattice([nc, nc, ncol + 2 * nr], dx, origin);
    let n = pos.len();
    let mut materials = Vec::new();
    for l in &p.layers {
        materials.push(PorousMaterial {
            porosity: p.porosity,
            permeability: Permeability::isotropic(l.1),
            capillary_pressure: p.capillary_pressure,
            capillary_exponent: 0.5,
            relative_permeability_exponent: 1.0,
            liquid_viscosity: p.viscosity,
            pore_pressure_stiffness: 0.0,
            ..PorousMaterial::default()
        });
    }
    // Material of a height z (top layer first); reservoirs take the adjacent layer's.
    let mat_of = |z: f64| -> u16 {
        let mut top = length;
        for (k, &m) in layer_n.iter().enumerate() {
            let bottom = top - m as f64 * p.dx;
            if z >= bottom || k + 1 == layer_n.len() {
                return k as u16;
            }
            top = bottom;
        }
        0
    };
    let material: Vec<u16> = pos.iter().map(|q| mat_of(q.z as f64)).collect();
    let side = nc as f32 * dx;
    let periodic = Periodicity::new(
        [true, true, false],
        Vec3A::ZERO,
        Vec3A::new(side, side, 1.0),
    );
    let mut scene = PorousScene::new(
        pos,
        vec![Phase::Porous; n],
        vec![0; n],
        material,
        materials,
        dx,
        periodic,
        Vec3A::new(0.0, 0.0, -p.gravity as f32),
    );
    let rho = scene.fluid_density;
    let g = p.gravity;
    let mut sink = vec![false; n];
    for i in 0..n {
        let z = scene.pos[i].z as f64;
        scene.state.set_saturation(i, 1.0, rho);
        if z > length || z < 0.0 {
            let k = scene.materials[scene.state.material[i] as usize].permeability;
            let mut big = k.tensor;
            for row in big.iter_mut() {
                for v in row.iter_mut() {
                    *v *= p.reservoir_permeability_ratio;
                }
            }
            scene.state.permeability[i] =
                Permeability::new(big).fitted_to_lattice(scene.kernel, scene.h[i], dx);
        }
        if z > length {
            scene.state.fixed[i] = true;
            scene.state.fixed_pressure[i] = rho * g * (length + p.ponded_head - z);
        } else if z < 0.0 {
            scene.state.fixed[i] = true;
            scene.state.fixed_pressure[i] = rho * g * (0.0 - z);
            sink[i] = true;
        }
    }
    if p.model == super::DiffusionModel::Paper {
        return paper_darcy_column(p, &mut scene, &sink, length, side as f64);
    }
    let settings = ImplicitSettings::default();
    let mut last = Default::default();
    for _ in 0..p.steps {
        let (ctx, st) = scene.split();
        last = exchange_porous(&ctx, st, p.dt, &settings);
    }
    let last: super::implicit::ImplicitStats = last;
    let (ctx, st) = scene.split();
    update_pressures(&ctx, st);
    // Mass rate into the sink: Σ over sink i, free j of T_ij k_r (Ψ_j − Ψ_i).
    let mut rate = 0.0;
    for i in 0..n {
        if !sink[i] {
            continue;
        }
        for &j in ctx.neighbors.of(i) {
            let j = j as usize;
            if st.fixed[j] {
                continue;
            }
            let (mi, mj) = (
                &ctx.materials[st.material[i] as usize],
                &ctx.materials[st.material[j] as usize],
            );
            let t = transmissibility(
                &ctx,
                i,
                j,
                &st.permeability[i],
                &st.permeability[j],
                mi.liquid_viscosity,
                mj.liquid_viscosity,
                st.volume[i],
                st.volume[j],
                &st.second_moment[i],
                &st.second_moment[j],
            );
            let up = if st.potential[j] > st.potential[i] {
                j
            } else {
                i
            };
            let kr = super::constitutive::relative_permeability(st.saturation[up], 1.0);
            rate += t * kr * (st.potential[j] - st.potential[i]);
        }
    }
    let area = (side as f64) * (side as f64);
    let flux = rate / (rho * area);
    let k_eff =
        p.layers.iter().map(|l| l.0).sum::<f64>() / p.layers.iter().map(|l| l.0 / l.1).sum::<f64>();
    let expected = k_eff / p.viscosity * rho * g * (1.0 + p.ponded_head / length);
    let (mut s_min, mut s_max) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..n {
        if !st.fixed[i] {
            s_min = s_min.min(st.saturation[i]);
            s_max = s_max.max(st.saturation[i]);
        }
    }
    DarcyColumnResult {
        flux,
        expected,
        rel_error: (flux - expected).abs() / expected,
        s_max,
        s_min,
        residual: last.residual,
        iterations: last.iterations,
        particles: n,
    }
}

/// Harmonic-mean K_eff = ΣL_i / Σ(L_i/K_i) of the column and the expected Darcy flux (m/s).
fn expected_darcy_flux(p: &DarcyColumnParams, length: f64, rho: f64) -> f64 {
    let k_eff =
        p.layers.iter().map(|l| l.0).sum::<f64>() / p.layers.iter().map(|l| l.0 / l.1).sum::<f64>();
    k_eff / p.viscosity * rho * p.gravity * (1.0 + p.ponded_head / length)
}

/// The Darcy column with the `Paper` model (explicit; no fluid particles).
fn paper_darcy_column(
    p: &DarcyColumnParams,
    scene: &mut PorousScene,
    sink: &[bool],
    length: f64,
    side: f64,
) -> DarcyColumnResult {
    let n = scene.pos.len();
    let rho = scene.fluid_density;
    let mut no_fluid = vec![0.0; n];
    let window = (p.paper_steps / 4).max(1);
    let mut received = 0.0;
    for step in 0..p.paper_steps {
        let (ctx, st) = scene.split();
        let stats = super::paper::step(
            &ctx,
            st,
            super::darcy::FluidArrays {
                mass: &mut no_fluid,
                pressure: &[],
                nominal_mass: 0.0,
            },
            p.paper_dt,
        );
        if step + window >= p.paper_steps {
            received += (0..n)
                .filter(|&i| sink[i])
                .map(|i| stats.mass_delta[i])
                .sum::<f64>();
        }
    }
    let flux = received / (window as f64 * p.paper_dt) / (rho * side * side);
    let expected = expected_darcy_flux(p, length, rho);
    let (mut s_min, mut s_max) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..n {
        if !scene.state.fixed[i] {
            s_min = s_min.min(scene.state.saturation[i]);
            s_max = s_max.max(scene.state.saturation[i]);
        }
    }
    DarcyColumnResult {
        flux,
        expected,
        rel_error: (flux - expected).abs() / expected,
        s_max,
        s_min,
        residual: 0.0,
        iterations: 0,
        particles: n,
    }
}
