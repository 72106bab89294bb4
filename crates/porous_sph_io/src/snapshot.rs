//! Reading a running `World` into the output contract: frame metrics and particle frames.

use crate::output::{BodyMetrics, FrameMetrics, OwnedFrame};
use bevy_ecs::prelude::*;
use porous_sph_core::Phase;
use porous_sph_ecs::components::{
    AbsorbedMass, Body, Mass, Particle, Porous, Position, Saturation, Velocity,
};
use porous_sph_ecs::resources::{SphConfig, SphLedger, SphState, SphStats};
use std::collections::BTreeMap;

/// What metrics need from the previous frame.
#[derive(Debug, Clone, Default)]
pub struct MetricsBaseline {
    /// Liquid mass (free + absorbed) at frame 0 (kg).
    pub liquid_mass0: f64,
    /// Body volumes at frame 0 by name (m³).
    pub volumes0: BTreeMap<String, f64>,
    /// Statistics at the previous frame (for per-frame Δt and stage times).
    pub stats: SphStats,
}

/// Per-body porous figures.
#[derive(Debug, Default, Clone)]
struct BodyAcc {
    n: u64,
    sat: f64,
    absorbed: f64,
    given: f64,
    porous: bool,
}

/// Computes the frame metrics of docs/design.md §5 from the world (components are the truth between
/// substeps; the density error comes from the last substep's arrays). On the first call pass
/// `None` and keep the returned baseline.
pub fn frame_metrics(
    world: &mut World,
    frame: u64,
    wall_s: f64,
    baseline: Option<&MetricsBaseline>,
) -> (FrameMetrics, MetricsBaseline) {
    let config = world.resource::<SphConfig>().clone();
    let g = config.fluid.gravity;
    let mut m = FrameMetrics {
        frame,
        wall_s,
        ..Default::default()
    };
    let mut bodies: BTreeMap<u32, BodyAcc> = BTreeMap::new();
    let mut nan = 0u64;
    let mut q = world.query::<(
        &Particle,
        &Position,
        &Velocity,
        &Mass,
        Option<&AbsorbedMass>,
        Option<&Saturation>,
        Option<&Porous>,
    )>();
    let mut seep_pending = 0.0;
    for (p, x, v, mass, absorbed, sat, porous) in q.iter(world) {
        if let Some(c) = porous {
            seep_pending += c.seep_pending;
            bodies.entry(p.body()).or_default().given += c.fixed_given;
        }
        if !x.0.is_finite() || !v.0.is_finite() {
            nan += 1;
            continue;
        }
        match p.phase() {
            Phase::Fluid => {
                m.fluid += 1;
                m.fluid_mass += mass.0;
                m.kinetic_energy += 0.5 * mass.0 * v.0.length_squared() as f64;
                m.potential_energy -= mass.0 * g.dot(x.0.into()) as f64;
                m.max_speed = m.max_speed.max(v.0.length() as f64);
            }
            Phase::Boundary => m.boundary += 1,
            Phase::Porous => m.porous += 1,
            Phase::Elastic => m.elastic += 1,
            Phase::Cloth => m.cloth += 1,
            Phase::Rigid => m.rigid += 1,
        }
        if p.phase() != Phase::Fluid {
            let b = bodies.entry(p.body()).or_default();
            b.n += 1;
            if let (Some(a), Some(s)) = (absorbed, sat) {
                b.porous = true;
                b.sat += s.0 as f64;
                b.absorbed += a.0;
                m.absorbed_mass += a.0;
            }
        }
    }
    m.nan_count = nan;
    // Liquid debited at a seepage face and not yet emitted is liquid too (emission.rs).
    m.liquid_mass = m.fluid_mass + m.absorbed_mass + seep_pending;
    let ledger = world.resource::<SphLedger>().clone();
    m.inflow_mass = ledger.inflow_mass;
    m.outflow_mass = ledger.outflow_mass;
    m.absorbed_particles = ledger.absorbed_particles;
    m.emitted_particles = ledger.emitted_particles;
    m.absorbed_momentum = ledger.absorbed_momentum;
    let state = world.resource::<SphState>();
    m.time = state.time;
    let rho0 = config.fluid.rest_density;
    let p = &state.particles;
    let fp = &config.fluid;
    m.internal_energy = porous_sph_core::fluid::internal_energy(p, fp);
    m.max_density_error = (0..p.len())
        .filter(|&i| p.phase[i] == Phase::Fluid)
        .map(|i| ((p.density[i] - rho0) / rho0).max(0.0) as f64)
        .fold(0.0, f64::max);
    let stats = world.resource::<SphStats>().clone();
    m.substeps = stats.substeps;
    let prev = baseline.map(|b| b.stats.clone()).unwrap_or_default();
    let steps = stats.substeps - prev.substeps;
    m.dt_mean = if steps > 0 {
        (stats.dt_sum - prev.dt_sum) / steps as f64
    } else {
        0.0
    };
    m.dt_min = stats.dt_min as f64;
    m.pressure_iterations = if steps > 0 {
        (stats.pressure_iterations - prev.pressure_iterations) as f64 / steps as f64
    } else {
        0.0
    };
    for ((name, now), (_, before)) in stats.total.named().iter().zip(prev.total.named().iter()) {
        m.stage_ms
            .insert((*name).to_string(), (*now - *before).as_secs_f64() * 1e3);
    }
    for &(name, now) in &stats.total.parts {
        let before = prev.total.part(name);
        m.stage_ms.insert(
            name.to_string(),
            now.saturating_sub(before).as_secs_f64() * 1e3,
        );
    }
    let v0 = config.nominal_volume();
    let mut names: BTreeMap<u32, String> = BTreeMap::new();
    let mut qb = world.query::<&Body>();
    for b in qb.iter(world) {
        names.insert(b.index(), b.name.clone());
    }
    let mut volumes = BTreeMap::new();
    for (idx, b) in &bodies {
        let name = names
            .get(idx)
            .cloned()
            .unwrap_or_else(|| format!("body_{idx}"));
        let volume = b.n as f64 * v0;
        volumes.insert(name.clone(), volume);
        if !b.porous {
            continue;
        }
        let vol0 = baseline
            .and_then(|bl| bl.volumes0.get(&name).copied())
            .unwrap_or(volume);
        m.bodies.push(BodyMetrics {
            name,
            saturation_mean: b.sat / b.n.max(1) as f64,
            volume,
            volume_rel_change: (volume - vol0) / vol0,
            absorbed_mass: b.absorbed,
            boundary_inflow: b.given,
        });
    }
    let liquid0 = baseline.map_or(m.liquid_mass, |b| b.liquid_mass0);
    // Relative to all liquid that has been in the scene (frame 0 plus inflow), so that a scene
    // starting dry (all liquid from an emitter) is measured too.
    let scale = liquid0 + m.inflow_mass;
    m.liquid_mass_rel_change = if scale > 0.0 {
        (m.liquid_mass - liquid0 - m.inflow_mass + m.outflow_mass) / scale
    } else {
        0.0
    };
    let new_baseline = MetricsBaseline {
        liquid_mass0: liquid0,
        volumes0: baseline.map_or(volumes, |b| b.volumes0.clone()),
        stats,
    };
    (m, new_baseline)
}

/// Copies every particle into an [`OwnedFrame`] sorted by stable id (so files do not depend on
/// the internal order). Wetness is Sφ0 ([LAD08] Eq. 13) for porous particles. Density,
/// pressure, smoothing length and body are left unknown ([`OwnedFrame::fill_unknown_fields`]):
/// the CLI's gatherer fills them.
pub fn particle_frame(world: &mut World, porosity_of: impl Fn(u16) -> f32) -> OwnedFrame {
    /// id, position, velocity, kind, saturation, wetness, mass.
    type Row = (u64, [f32; 3], [f32; 3], u8, f32, f32, f64);
    let mut rows: Vec<Row> = Vec::new();
    let mut q = world.query::<(
        &Particle,
        &Position,
        &Velocity,
        &Mass,
        Option<&Saturation>,
        Option<&Porous>,
    )>();
    for (p, x, v, m, s, po) in q.iter(world) {
        let sat = s.map_or(0.0, |s| s.0);
        let wet = po.map_or(0.0, |po| sat * porosity_of(po.material));
        rows.push((
            p.id(),
            x.0.to_array(),
            v.0.to_array(),
            p.phase() as u8,
            sat,
            wet,
            m.0,
        ));
    }
    rows.sort_by_key(|r| r.0);
    let mut f = OwnedFrame::with_capacity(rows.len());
    for r in rows {
        f.ids.push(r.0);
        f.positions.push(r.1);
        f.velocities.push(r.2);
        f.kinds.push(r.3);
        f.saturation.push(r.4);
        f.wetness.push(r.5);
        f.mass.push(r.6);
    }
    f.fill_unknown_fields();
    f
}
