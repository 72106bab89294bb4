//! Resources: configuration, the packed per-substep state, statistics, request queues.

use bevy_ecs::prelude::*;
use glam::Vec3A;
use porous_sph_core::fluid::FluidParams;
use porous_sph_core::integrate::TimestepParams;
use porous_sph_core::neighbors::CellGrid;
use porous_sph_core::state::ParticleArrays;
use porous_sph_core::{Kernel, NeighborList, Periodicity, Phase};
use std::time::Duration;

/// How neighbours are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NeighborSearch {
    /// Uniform grid with counting sort (default).
    #[default]
    Grid,
    /// kiddo k-d tree (not periodic).
    KdTree,
    /// O(N²) oracle, for tests.
    BruteForce,
}

/// Solver configuration, read by every stage.
#[derive(Resource, Debug, Clone)]
pub struct SphConfig {
    /// Smoothing kernel (support 2h).
    pub kernel: Kernel,
    /// Liquid parameters.
    pub fluid: FluidParams,
    /// Time-step controls.
    pub timestep: TimestepParams,
    /// Neighbour search method.
    pub neighbor_search: NeighborSearch,
    /// Periodic axes.
    pub periodic: Periodicity,
    /// Particles leaving this box on a non-periodic axis are removed as outflow (m).
    pub domain: Option<(Vec3A, Vec3A)>,
    /// Particle spacing dx (m) of the scene; nominal fluid particle mass is ρ0 dx³.
    pub spacing: f32,
    /// h / dx (dimensionless), default 1.2.
    pub smoothing_ratio: f32,
    /// Seed of all randomness (keyed further by particle id and step).
    pub seed: u64,
    /// Most substeps one call of [`crate::advance`] may take before it reports an error.
    pub max_substeps_per_advance: u32,
    /// Verlet skin as a fraction of the nominal h (dimensionless, default 0.2, 0 disables):
    /// the grid neighbour list is built with radius 2h + skin and kept over substeps until a
    /// particle has moved skin/2, or particles were spawned or despawned.
    pub verlet_skin_ratio: f32,
    /// Gravity ramped in from zero over the first `gravity_ramp` seconds with
    /// ½(sin((t/T − ½)π) + 1) (docs/validation.md T1; Adami, Hu & Adams 2012), so a column at rest
    /// does not start with an impulse; 0 (the default) applies it at once. `fluid.gravity` is
    /// then the ramped value and [`SphConfig::full_gravity`] the target.
    pub gravity_ramp: f64,
    /// The gravity that `fluid.gravity` ramps to (m/s²); used only with `gravity_ramp > 0`.
    pub full_gravity: Vec3A,
    /// Run the wall guard after the drift ([`porous_sph_core::wall_guard`]): no fluid centre
    /// enters a solid particle's sphere. Default `true`; turning it off leaves the walls'
    /// pressure as the only barrier (for measurements of what the guard changes).
    pub wall_guard: bool,
    /// Smallest Δt (s) a substep may take before the run stops with
    /// [`SphError::TimestepCollapsed`] instead of grinding on. Default [`DEFAULT_MIN_DT`].
    pub min_dt: f32,
}

/// Default of [`SphConfig::min_dt`] (s): below it a simulated second needs more than 10⁷
/// substeps (days of wall time at this code's speed); the scene loader refuses scenes whose
/// first Δt is below the same floor.
pub const DEFAULT_MIN_DT: f32 = 1e-7;

/// Number of recent Δt kept for [`SphError::TimestepCollapsed`].
pub const DT_HISTORY_LEN: usize = 8;

impl Default for SphConfig {
    fn default() -> Self {
        Self {
            kernel: Kernel::default(),
            fluid: FluidParams::default(),
            timestep: TimestepParams::default(),
            neighbor_search: NeighborSearch::Grid,
            periodic: Periodicity::none(),
            domain: None,
            spacing: 0.01,
            smoothing_ratio: 1.2,
            seed: 0,
            max_substeps_per_advance: 1_000_000,
            verlet_skin_ratio: 0.2,
            gravity_ramp: 0.0,
            full_gravity: Vec3A::new(0.0, 0.0, -9.81),
            wall_guard: true,
            min_dt: DEFAULT_MIN_DT,
        }
    }
}

impl SphConfig {
    /// Gravity ramp factor ½(sin((t/T − ½)π) + 1) at time `t` (s) for a ramp of `duration`
    /// seconds (1 from `duration` on, and for no ramp).
    pub fn gravity_ramp_factor(duration: f64, t: f64) -> f64 {
        if duration <= 0.0 || t >= duration {
            1.0
        } else {
            0.5 * ((t / duration - 0.5) * std::f64::consts::PI).sin() + 0.5
        }
    }

    /// Nominal smoothing length h = ratio · dx (m).
    pub fn nominal_h(&self) -> f32 {
        self.smoothing_ratio * self.spacing
    }

    /// The grid search's Verlet skin `verlet_skin_ratio` · h (m): its lists hold pairs within
    /// support + skin, and are reused while no particle has moved half of it.
    pub fn verlet_skin(&self) -> f32 {
        self.verlet_skin_ratio * self.nominal_h()
    }

    /// The first substep's Δt (s), before any particle state exists: the bounds of
    /// [`porous_sph_core::integrate::choose_dt`] ([`porous_sph_core::integrate::dt_bound`])
    /// at the nominal h for liquid at rest under gravity: the weakly compressible solver's
    /// sound and force bounds, the incompressible solver's gravity bound, the viscous bound,
    /// capped by `max_dt`.
    pub fn first_dt(&self) -> f32 {
        let fp = &self.fluid;
        // At rest, the only acceleration is gravity's.
        porous_sph_core::integrate::dt_bound(
            self.nominal_h(),
            0.0,
            fp.gravity.length(),
            fp,
            &self.timestep,
        )
    }

    /// Nominal fluid particle mass (kg): ρ0 / Σ_lattice W, the mass that gives a particle of
    /// a cubic lattice of spacing dx exactly the rest density (see
    /// [`Kernel::lattice_sum`]); within about 1 % of ρ0 dx³.
    pub fn nominal_fluid_mass(&self) -> f64 {
        self.fluid.rest_density as f64
            / self.kernel.lattice_sum(self.nominal_h(), self.spacing) as f64
    }

    /// Nominal fluid particle volume m/ρ0 (m³).
    pub fn nominal_volume(&self) -> f64 {
        self.nominal_fluid_mass() / self.fluid.rest_density as f64
    }
}

/// The packed state of the current substep.
///
/// Between `Gather` and `Scatter` these arrays are the truth: systems inserted in that window
/// read and change `particles` (see [`porous_sph_core::state::ParticleArrays`] for the fields
/// and [`crate::SphStepSystems`] for what is valid after which set); find a particle's slot by
/// its stable id with [`SphState::slot_of`]. Outside that window use the components.
#[derive(Resource, Debug, Default)]
pub struct SphState {
    /// Packed per-particle arrays, sorted by grid cell.
    pub particles: ParticleArrays,
    /// Entity of each slot.
    pub entities: Vec<Entity>,
    /// CSR neighbour list of this substep (valid after `Neighbors`): a Verlet list, the
    /// pairs within the kernel support plus a skin (`SphConfig::verlet_skin_ratio`), kept
    /// valid while particles move, so the passes after the drift (shifting, wall guard) and
    /// contacts read it.
    pub neighbors: NeighborList,
    /// The fluid particles' pairs of `neighbors` inside the kernel support at this
    /// substep's positions (valid from `Neighbors` until the drift; other particles' rows are
    /// empty): the list the fluid's density, forces and incompressible solve run over,
    /// bit-identical to running them on `neighbors` (the skin's pairs add exact zeros) and
    /// faster (docs/design.md §2). Passes over solid rows (volumes, wall extrapolation,
    /// reactions) read `neighbors`.
    pub support_neighbors: NeighborList,
    /// Grid of this substep.
    pub(crate) grid: CellGrid,
    /// Slot of each particle id (`u32::MAX` if absent), valid after `Gather`.
    pub(crate) slot_by_id: Vec<u32>,
    /// Entities in query order at the last list build (reuse needs the same set and order).
    pub(crate) query_entities: Vec<Entity>,
    /// Query order → sorted order of the last list build.
    pub(crate) perm: Vec<u32>,
    /// Positions (sorted order) at the last list build.
    pub(crate) ref_pos: Vec<Vec3A>,
    /// The neighbour list must be rebuilt in this substep.
    pub(crate) rebuild: bool,
    /// Sorted slot of each query index at the last list build (inverse of `perm`).
    pub(crate) inv_perm: Vec<u32>,
    /// Solid volumes ([AIS12] Eq. 4) by particle id (NaN: unknown), each valid while
    /// neither its particle nor a solid neighbour has left the position it was computed at
    /// (`solid_volume_pos_by_id`) and the set of solids is unchanged.
    pub(crate) solid_volume_by_id: Vec<f32>,
    /// Position (m) of each solid when its volume in `solid_volume_by_id` was computed.
    pub(crate) solid_volume_pos_by_id: Vec<Vec3A>,
    /// Whether each solid had a neighbour row of its own when its volume was stored: a wall
    /// the list builder left without one (far from every fluid, porous and free particle)
    /// has a volume that holds only until it gets a row.
    pub(crate) solid_volume_row_by_id: Vec<bool>,
    /// `list_builds` when the rows were last checked against `solid_volume_row_by_id` (rows
    /// change only when the list is built).
    pub(crate) solid_volume_rows_checked: u64,
    /// Number of solid particles when `solid_volume_by_id` was filled.
    pub(crate) solid_volume_count: usize,
    /// Fluid pressure of the last incompressible solve by particle id: its warm start, whatever
    /// reordering or respawning happened since.
    pub(crate) pressure_by_id: Vec<f32>,
    /// Solids with a fluid particle in their list (wall extrapolation rows).
    pub(crate) wall_rows: Vec<u32>,
    /// `list_builds` when `wall_rows` was computed.
    pub(crate) wall_rows_build: u64,
    /// Particle count when `wall_rows` was computed.
    pub(crate) wall_rows_len: usize,
    /// Neighbour lists built so far (diagnostics).
    pub list_builds: u64,
    /// Δt of the current substep (s), valid after `Timestep`.
    pub dt: f32,
    /// Simulated time at the start of the current substep (s).
    pub time: f64,
    /// Substeps taken so far.
    pub step: u64,
    /// The driver's target time: Δt is shortened to land on it (s).
    pub target_time: Option<f64>,
    /// This substep lands exactly on `target_time`.
    pub(crate) landing: bool,
    /// Positions (sorted order) before this substep's drift: the start of each particle's
    /// motion for the wall guard ([`porous_sph_core::wall_guard`]).
    pub(crate) prev_pos: Vec<Vec3A>,
    /// This substep's wall-guard corrections of free body particles, `(slot, δ)` (m):
    /// displacements their velocities did not make (cleared by the drift).
    pub(crate) guard_body_shifts: Vec<(u32, Vec3A)>,
    /// The last [`DT_HISTORY_LEN`] substeps' Δt (s), oldest first.
    pub(crate) dt_history: std::collections::VecDeque<f32>,
}

impl SphState {
    /// Forces a full re-sort and neighbour list build in the next substep (call after changing
    /// positions or smoothing lengths outside the pipeline).
    pub fn invalidate_neighbors(&mut self) {
        self.query_entities.clear();
        self.solid_volume_by_id.clear();
    }

    fn rebuild_forced_impl(&self) -> bool {
        self.query_entities.is_empty()
    }

    /// True when the next substep must rebuild the list regardless of motion.
    pub(crate) fn rebuild_forced(&self) -> bool {
        self.rebuild_forced_impl()
    }

    /// Slot of the particle with stable id `id` in the packed arrays, if it is there.
    pub fn slot_of(&self, id: u64) -> Option<usize> {
        self.slot_by_id
            .get(id as usize)
            .copied()
            .filter(|&s| s != u32::MAX)
            .map(|s| s as usize)
    }

    /// Number of particles of a phase in the arrays.
    pub fn count(&self, phase: Phase) -> usize {
        self.particles.phase.iter().filter(|p| **p == phase).count()
    }
}

/// Allocator of stable particle ids (sequential from 0).
#[derive(Resource, Debug, Default)]
pub struct ParticleIds {
    next: u64,
}

impl ParticleIds {
    /// A fresh id.
    pub fn allocate(&mut self) -> u64 {
        let id = self.next;
        self.next += 1;
        id
    }
}

/// A particle to spawn in `Topology`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpawnParticle {
    /// Position (m).
    pub position: Vec3A,
    /// Velocity (m/s).
    pub velocity: Vec3A,
    /// Mass (kg).
    pub mass: f64,
    /// Smoothing length (m).
    pub h: f32,
}

/// Spawn and despawn requests that `Topology` applies (as commands) at the end of the substep.
/// Despawned particles' mass is counted as outflow unless `absorbed` says it went elsewhere.
#[derive(Resource, Debug, Default)]
pub struct SphRequests {
    /// Fluid particles to spawn; their mass counts as inflow.
    pub spawn: Vec<SpawnParticle>,
    /// Ids of particles to remove; their mass counts as outflow.
    pub despawn: Vec<u64>,
    /// Ids of fluid particles to remove whose mass has already been moved elsewhere (absorbed
    /// or merged); not counted as outflow.
    pub despawn_emptied: Vec<u64>,
    /// Fluid particles to spawn whose mass was taken from the porous bodies (emission); not
    /// counted as inflow.
    pub spawn_emitted: Vec<SpawnParticle>,
}

/// Mass bookkeeping across the run (kg, f64).
#[derive(Resource, Debug, Default, Clone)]
pub struct SphLedger {
    /// Mass that entered through emitters, requests and fixed-saturation sources (kg).
    pub inflow_mass: f64,
    /// Mass that left through sinks, the domain, requests and fixed-saturation sources (kg).
    pub outflow_mass: f64,
    /// Fluid particles removed because they were absorbed.
    pub absorbed_particles: u64,
    /// Fluid particles spawned by emission.
    pub emitted_particles: u64,
    /// Momentum carried into porous bodies by absorbed liquid (kg·m/s).
    pub absorbed_momentum: [f64; 3],
    /// Momentum the wall guard's corrections gave each body (kg·m/s), indexed by the body
    /// index of `ParticleArrays::body` (the opposite of what the fluid lost, so fluid plus
    /// bodies conserve momentum).
    pub guard_impulse_by_body: Vec<[f64; 3]>,
    /// Momentum the wall guard's corrections gave solids without a body (kg·m/s).
    pub guard_impulse_walls: [f64; 3],
    /// Momentum free bodies' contacts gave fixed and kinematic bodies (kg·m/s), indexed by
    /// body index (`porous_sph_core::contact`); the free bodies lost as much.
    pub contact_impulse_by_body: Vec<[f64; 3]>,
    /// Momentum free bodies' contacts gave solids without a body (kg·m/s).
    pub contact_impulse_walls: [f64; 3],
}

/// Adds an impulse (kg·m/s) to body `body`'s entry of `by_body` (grown as needed), or to
/// `walls` for [`porous_sph_core::state::NO_BODY`].
pub(crate) fn book_impulse(
    by_body: &mut Vec<[f64; 3]>,
    walls: &mut [f64; 3],
    body: u32,
    imp: [f64; 3],
) {
    let slot = if body == porous_sph_core::state::NO_BODY {
        walls
    } else {
        let b = body as usize;
        if by_body.len() <= b {
            by_body.resize(b + 1, [0.0; 3]);
        }
        &mut by_body[b]
    };
    (0..3).for_each(|k| slot[k] += imp[k]);
}

/// Upper bounds on Δt (s) that physics plugins register beside the fluid's
/// ([`porous_sph_core::integrate::choose_dt`]); `ChooseDt` takes the smallest. A plugin sets
/// its bound in [`crate::StageSystems::StepLimits`] (for example the elastic wave-speed bound
/// C h / c_p) and removes it when it no longer applies.
#[derive(Resource, Debug, Default, Clone)]
pub struct StepLimits {
    bounds: Vec<(&'static str, f32)>,
}

impl StepLimits {
    /// Sets (or replaces) the bound named `name` (s); a non-positive or non-finite value
    /// removes it.
    pub fn set(&mut self, name: &'static str, dt: f32) {
        self.bounds.retain(|(n, _)| *n != name);
        if dt.is_finite() && dt > 0.0 {
            self.bounds.push((name, dt));
        }
    }

    /// The smallest bound and its name, if any.
    pub fn min(&self) -> Option<(&'static str, f32)> {
        self.bounds
            .iter()
            .copied()
            .fold(None, |best, b| match best {
                Some((_, d)) if d <= b.1 => best,
                _ => Some(b),
            })
    }
}

/// Per-stage wall time of the last substep and accumulated, plus counters (docs/design.md §7: one
/// diagnostics resource with a `Duration` per stage).
#[derive(Resource, Debug, Default, Clone)]
pub struct SphStats {
    /// Wall time of each stage in the last substep.
    pub last: StageTimes,
    /// Wall time of each stage summed over all substeps.
    pub total: StageTimes,
    /// Substeps taken.
    pub substeps: u64,
    /// Smallest Δt taken (s).
    pub dt_min: f32,
    /// Sum of Δt (s) (for the mean).
    pub dt_sum: f64,
    /// Directed neighbour pairs in the last substep.
    pub pairs: u64,
    /// Largest fluid speed of the last substep (m/s).
    pub max_speed: f32,
    /// Conjugate-gradient iterations of the incompressible pressure solve summed over all
    /// substeps (0 with the equation of state).
    pub pressure_iterations: u64,
    /// Mean predicted density error at the end of the last incompressible pressure solve.
    pub last_density_error: f32,
    /// Fluid particles the wall guard stopped on a solid's surface, summed over all substeps
    /// ([`porous_sph_core::wall_guard`]: the wall pressure alone would have let them in).
    pub guard_hits: u64,
    /// Fluid particles the wall guard found inside a solid and pushed out, summed.
    pub guard_pushed_out: u64,
    /// Displacements the wall guard shortened to the neighbour list's reach, summed.
    pub guard_clamped: u64,
}

impl SphStats {
    /// Registers the part timer `name` (`"stage.part"`, a `&'static str` the plugin's systems
    /// pass to [`StageTimes::add_part`]) so it is reported, zero or not, in this order.
    pub fn register_part(&mut self, name: &'static str) {
        self.last.add_part(name, Duration::ZERO);
        self.total.add_part(name, Duration::ZERO);
    }
}

/// One `Duration` per pipeline stage, and the parts of stages that plugins time on their
/// own.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct StageTimes {
    /// `Timestep`.
    pub timestep: Duration,
    /// `Gather`.
    pub gather: Duration,
    /// `Neighbors`.
    pub neighbors: Duration,
    /// `Density`.
    pub density: Duration,
    /// `Pressure`.
    pub pressure: Duration,
    /// `PorousFlow`.
    pub porous_flow: Duration,
    /// `Forces`.
    pub forces: Duration,
    /// `Integrate`.
    pub integrate: Duration,
    /// Particle shifting (in `Integrate`, after the drift; zero when disabled).
    pub shifting: Duration,
    /// `Scatter`.
    pub scatter: Duration,
    /// `Topology`.
    pub topology: Duration,
    /// Timers the plugins register for their own systems ([`SphStats::register_part`]), in
    /// registration order: `"stage.part"` and its time, also counted in `stage` (for example
    /// `"forces.elastic"`, the elastic plugin's share of `forces`).
    pub parts: Vec<(&'static str, Duration)>,
}

impl StageTimes {
    /// (name, duration) of every stage, in pipeline order.
    pub fn named(&self) -> [(&'static str, Duration); 11] {
        [
            ("timestep", self.timestep),
            ("gather", self.gather),
            ("neighbors", self.neighbors),
            ("density", self.density),
            ("pressure", self.pressure),
            ("porous_flow", self.porous_flow),
            ("forces", self.forces),
            ("integrate", self.integrate),
            ("shifting", self.shifting),
            ("scatter", self.scatter),
            ("topology", self.topology),
        ]
    }

    /// Adds another set of times.
    pub fn add(&mut self, o: &StageTimes) {
        self.timestep += o.timestep;
        self.gather += o.gather;
        self.neighbors += o.neighbors;
        self.density += o.density;
        self.pressure += o.pressure;
        self.porous_flow += o.porous_flow;
        self.forces += o.forces;
        self.integrate += o.integrate;
        self.shifting += o.shifting;
        self.scatter += o.scatter;
        self.topology += o.topology;
        for &(name, d) in &o.parts {
            self.add_part(name, d);
        }
    }

    /// Adds `d` to the part timer `name` (registering it when new).
    pub fn add_part(&mut self, name: &'static str, d: Duration) {
        match self.parts.iter_mut().find(|(n, _)| *n == name) {
            Some((_, t)) => *t += d,
            None => self.parts.push((name, d)),
        }
    }

    /// The time of part timer `name` (zero when it is not registered).
    pub fn part(&self, name: &str) -> Duration {
        self.parts
            .iter()
            .find(|(n, _)| *n == name)
            .map_or(Duration::ZERO, |&(_, d)| d)
    }

    /// Sets every part timer to zero (the start of a substep), keeping their order.
    pub fn clear_parts(&mut self) {
        for (_, d) in &mut self.parts {
            *d = Duration::ZERO;
        }
    }
}

/// A failure found between stages.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SphError {
    /// A non-finite value appeared.
    #[error(
        "non-finite {quantity} after stage {stage} at particle id {particle} (substep {step})"
    )]
    NonFinite {
        /// The stage after which it was found.
        stage: &'static str,
        /// The quantity.
        quantity: &'static str,
        /// Stable particle id.
        particle: u64,
        /// Substep index.
        step: u64,
    },
    /// Δt fell below [`SphConfig::min_dt`]: the bound that set it, the particle that set the
    /// bound and the recent Δt history.
    #[error(
        "time step collapsed to {dt:.3e} s (below {min_dt:.1e} s) at substep {step}, t = {time:.6} s: \
         {bound} bound set by particle id {particle} ({quantity} = {value:.4e}); last steps {history:?} s"
    )]
    TimestepCollapsed {
        /// The Δt that would have been taken (s).
        dt: f32,
        /// The floor (s).
        min_dt: f32,
        /// Which bound of `choose_dt` set it: "CFL", "force", "viscous" or "gravity".
        bound: &'static str,
        /// The quantity behind the bound ("speed" m/s, "acceleration" m/s², "h" m).
        quantity: &'static str,
        /// Its value at the particle.
        value: f32,
        /// Stable id of the particle that set the bound.
        particle: u64,
        /// Substep index.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// The previous substeps' Δt (s), oldest first.
        history: Vec<f32>,
    },
    /// A particle the pipeline cannot use (for example a porous particle whose material is
    /// not registered).
    #[error("particle id {particle} refused in stage {stage}: {reason}")]
    InvalidParticle {
        /// Stable particle id.
        particle: u64,
        /// The stage that found it.
        stage: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The driver needed more substeps than allowed.
    #[error("more than {0} substeps for one advance: the time step collapsed")]
    TooManySubsteps(u32),
}

/// The first error a stage found in this substep (the driver returns it).
#[derive(Resource, Debug, Default)]
pub struct SphFault(pub Option<SphError>);

#[cfg(test)]
mod ramp_tests {
    use super::SphConfig;

    /// The T1 ramp ½(sin((t/T − ½)π) + 1): 0 at the start, ½ halfway, 1 from T on; no ramp
    /// is 1 throughout.
    #[test]
    fn gravity_ramp_factor_goes_from_zero_to_one() {
        let f = |t| SphConfig::gravity_ramp_factor(1.0, t);
        assert!(f(0.0).abs() < 1e-12);
        assert!((f(0.5) - 0.5).abs() < 1e-12);
        assert!(f(0.25) < f(0.5) && f(0.5) < f(0.75));
        assert_eq!(f(1.0), 1.0);
        assert_eq!(f(3.0), 1.0);
        assert_eq!(SphConfig::gravity_ramp_factor(0.0, 0.0), 1.0);
    }
}
