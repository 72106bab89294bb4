//! Range and consistency checks of a parsed [`Scene`].
//!
//! The walk follows the declaration order of the schema's fields, so the error reported for a
//! scene with several problems is always the same one: the first in that order. Each failure
//! names the path of the offending value (see [`locate`](super::locate) for the syntax) and
//! says what would be valid.

use std::collections::HashMap;

use super::locate::{field, index, key, last_field};
use super::schema::{
    Body, Boundary, BoundaryShape, Domain, Elasticity, Emitter, Eos, FluidBlock, FluidMaterial,
    Material, Motion, Output, ParticleShifting, Permeability, PermeabilityRegion, PorousMaterial,
    PressureSolver, Region, Scene, Shape, ShrinkPolicy, Sink, Solver, SCENE_VERSION,
};

/// A failed check: the path of the value and a message saying what is valid.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Invalid {
    /// Path of the offending value, `""` for the scene as a whole.
    pub path: String,
    /// What is wrong and what would be valid.
    pub message: String,
}

/// Result of one check.
pub(crate) type Check = Result<(), Invalid>;

/// Tolerance of the orthonormality test of permeability axes.
const ORTHONORMAL_TOLERANCE: f64 = 1e-6;

/// Largest permeability accepted, in m².
const MAX_PERMEABILITY: f64 = 1e-3;

/// Largest Coulomb friction coefficient accepted (dimensionless), the contact model's range.
pub const MAX_FRICTION: f64 = 10.0;

/// Smallest permeability accepted, in m² (granite's order): below it the Darcy speed
/// K ρ g / μ of water is under 1e-13 m/s, a body takes no liquid in any scene's duration, and
/// its transmissibilities sink to round-off against the other terms of the implicit solve.
pub const MIN_PERMEABILITY: f64 = 1e-20;

/// Smallest porosity accepted (dimensionless): the pore volume φ dx³ of a porous particle
/// is stored in single precision, and below 1e-3 the saturation m / (ρ φ dx³) no longer
/// agrees with the absorbed mass (1e-300 rounds φ to 0).
pub const MIN_POROSITY: f64 = 1e-3;

/// Smallest solid density accepted, in kg/m³ (aerogels are about 1 kg/m³): a porous
/// particle's mass ρ_s dx³ must not vanish in single precision.
pub const MIN_SOLID_DENSITY: f64 = 1.0;

/// Smallest pore-liquid viscosity accepted, in Pa·s (below any liquid's; liquid hydrogen is
/// 1.3e-5 Pa·s): the mobility K / μ stays below 1e2 m²/(Pa·s).
pub const MIN_LIQUID_VISCOSITY: f64 = 1e-5;

/// Smallest capillary exponent α accepted (dimensionless): 1/α is an exponent of the
/// capillary law, and beyond 100 the saturation's powers underflow.
pub const MIN_CAPILLARY_ALPHA: f64 = 1e-2;

/// Largest pore pressure stiffness accepted, in Pa (as the background pressure): beyond,
/// pressures overflow single precision at a few times the rest density.
pub const MAX_PORE_PRESSURE: f64 = 1e9;

/// The extent cap, in spacings: every position a scene writes (and every point its shapes
/// reach) lies within this many spacings of the origin on each axis. Single-precision
/// positions there still resolve 1/128 of a spacing (2^16 · 2^-23 = 2^-7); farther objects
/// would be coarsely placed, their lattices and neighbour grids huge, and their fall heights
/// would drive the first Δt towards zero.
pub const MAX_EXTENT_SPACINGS: f64 = 65536.0;

/// Largest speed of an object (fluid block, body, translating boundary), in m/s: the
/// automatic sound speed is 10× the largest speed and is capped at 1e4 m/s.
pub const MAX_OBJECT_SPEED: f64 = 1000.0;

/// Checks every value of `scene` against its documented range, in declaration order.
pub(crate) fn validate(scene: &Scene) -> Check {
    version(u64::from(scene.version))?;
    non_empty("name", &scene.name)?;
    range("duration", scene.duration, Excl(0.0), Incl(1e5), "s")?;
    range("frame_rate", scene.frame_rate, Excl(0.0), Incl(1e4), "1/s")?;
    range("spacing", scene.spacing, Incl(1e-5), Incl(10.0), "m")?;
    finite3("gravity", &scene.gravity)?;
    let g = norm(&scene.gravity);
    if g > 1000.0 {
        return fail(
            "gravity",
            format!(
                "gravity must have |g| <= 1000 m/s², got |g| = {}",
                approx(g)
            ),
        );
    }
    range(
        "gravity_ramp",
        scene.gravity_ramp,
        Incl(0.0),
        Incl(scene.duration),
        "s",
    )?;
    solver("solver", &scene.solver)?;
    fluid("fluid", &scene.fluid)?;
    for (name, material) in &scene.materials {
        let path = key("materials", name);
        if name.trim().is_empty() {
            return fail(path, "material names must not be empty");
        }
        match material {
            Material::Porous(porous) => {
                porous_material(&path, porous)?;
                representable(&field(&path, "permeability"), &porous.permeability, scene)?;
                if let Some(e) = &porous.elastic {
                    let e_path = field(&path, "elastic");
                    if e.density.is_some() {
                        return fail(
                            field(&e_path, "density"),
                            "a porous material's dry density is its `solid_density`; remove \
                             `density` from `elastic`",
                        );
                    }
                    elasticity(&e_path, e)?;
                }
            }
            Material::Elastic(e) => {
                if e.wet_youngs_modulus.is_some() {
                    return fail(
                        field(&path, "wet_youngs_modulus"),
                        "an impermeable elastic material holds no water; a wet modulus belongs \
                         to a porous material's `elastic`",
                    );
                }
                elasticity(&path, e)?
            }
        }
    }
    for (i, block) in scene.fluid_blocks.iter().enumerate() {
        fluid_block(&index("fluid_blocks", i), block)?;
    }
    // Names seen so far, with their first index (hash maps: a long list stays linear).
    let mut seen = HashMap::new();
    for (i, body) in scene.bodies.iter().enumerate() {
        let path = index("bodies", i);
        if let Some(&first) = seen.get(body.name.as_str()) {
            return fail(
                field(&path, "name"),
                format!(
                    "body name `{}` is already used by bodies[{first}]; body names must be unique",
                    body.name
                ),
            );
        }
        seen.insert(body.name.as_str(), i);
        self::body(&path, body, scene)?;
    }
    for (i, boundary) in scene.boundaries.iter().enumerate() {
        self::boundary(&index("boundaries", i), boundary)?;
    }
    let mut seen = HashMap::new();
    for (i, emitter) in scene.emitters.iter().enumerate() {
        let path = index("emitters", i);
        let name = emitter.name.as_deref();
        unique_name(&path, "emitter", name, "emitters", &mut seen, i)?;
        self::emitter(&path, emitter)?;
    }
    let mut seen = HashMap::new();
    for (i, sink) in scene.sinks.iter().enumerate() {
        let path = index("sinks", i);
        unique_name(&path, "sink", sink.name.as_deref(), "sinks", &mut seen, i)?;
        self::sink(&path, sink)?;
    }
    if let Some(domain) = &scene.domain {
        self::domain("domain", domain)?;
    }
    output("output", &scene.output)?;
    extents(scene)?;
    if let Some(domain) = &scene.domain {
        periodic_lengths(domain, scene)?;
    }
    if scene.fluid_blocks.is_empty()
        && scene.bodies.is_empty()
        && scene.boundaries.is_empty()
        && scene.emitters.is_empty()
    {
        return fail(
            "",
            "the scene has no particle source: add at least one fluid block, body, boundary or \
             emitter",
        );
    }
    Ok(())
}

/// Checks the schema version alone (also used before the full parse).
pub(crate) fn version(version: u64) -> Check {
    if version == u64::from(SCENE_VERSION) {
        Ok(())
    } else {
        fail(
            "version",
            format!(
                "version must be {SCENE_VERSION} (the scene schema this build reads), got \
                 {version}"
            ),
        )
    }
}

fn solver(path: &str, s: &Solver) -> Check {
    range(
        &field(path, "smoothing_ratio"),
        s.smoothing_ratio,
        Incl(0.8),
        Incl(3.0),
        "",
    )?;
    let c = s.sound_speed;
    if !(c.is_finite() && (0.0..=1e4).contains(&c)) {
        return fail(
            field(path, "sound_speed"),
            format!(
                "sound_speed must be 0 (automatic: 10 √(2 g H)) or in (0, 10000] m/s, got {}",
                num(c)
            ),
        );
    }
    match s.eos {
        Eos::Tait { gamma } => {
            range(
                &field(&field(path, "eos"), "gamma"),
                gamma,
                Incl(1.0),
                Incl(10.0),
                "",
            )?;
        }
        Eos::Linear => {}
    }
    range(&field(path, "cfl"), s.cfl, Excl(0.0), Incl(1.0), "")?;
    range(&field(path, "max_dt"), s.max_dt, Excl(0.0), Unbounded, "s")?;
    range(
        &field(path, "porous_dt"),
        s.porous_dt,
        Excl(0.0),
        Incl(1.0),
        "s",
    )?;
    range(
        &field(path, "volume_floor"),
        s.volume_floor,
        Excl(0.0),
        Incl(0.5),
        "",
    )?;
    match s.shrink {
        ShrinkPolicy::KeepNominalH => {}
        ShrinkPolicy::ClampH { min_ratio } => {
            let p = field(&field(path, "shrink"), "min_ratio");
            range(&p, min_ratio, Incl(0.1), Incl(1.0), "")?;
        }
    }
    if let PressureSolver::Incompressible {
        tolerance,
        max_iterations,
        consistency_sweeps,
    } = s.pressure_solver
    {
        let p = field(path, "pressure_solver");
        range(&field(&p, "tolerance"), tolerance, Excl(0.0), Incl(0.1), "")?;
        range(
            &field(&p, "max_iterations"),
            f64::from(max_iterations),
            Incl(1.0),
            Incl(10000.0),
            "",
        )?;
        range(
            &field(&p, "consistency_sweeps"),
            f64::from(consistency_sweeps),
            Incl(0.0),
            Incl(50.0),
            "",
        )?;
    }
    match s.particle_shifting {
        ParticleShifting::Off => {}
        ParticleShifting::DeltaPlus { mach } => {
            let p = field(&field(path, "particle_shifting"), "mach");
            range(&p, mach, Excl(0.0), Incl(1.0), "")?;
        }
    }
    Ok(())
}

fn fluid(path: &str, f: &FluidMaterial) -> Check {
    range(
        &field(path, "density"),
        f.density,
        Incl(1.0),
        Incl(1e5),
        "kg/m³",
    )?;
    let alpha = f.artificial_viscosity;
    range(
        &field(path, "artificial_viscosity"),
        alpha,
        Incl(0.0),
        Incl(1.0),
        "",
    )?;
    let nu = f.kinematic_viscosity;
    range(
        &field(path, "kinematic_viscosity"),
        nu,
        Incl(0.0),
        Incl(10.0),
        "m²/s",
    )?;
    range(
        &field(path, "cohesion"),
        f.cohesion,
        Incl(0.0),
        Incl(1e6),
        "1/s²",
    )?;
    let friction = f.boundary_friction;
    range(
        &field(path, "boundary_friction"),
        friction,
        Incl(0.0),
        Incl(1.0),
        "",
    )?;
    range(
        &field(path, "background_pressure"),
        f.background_pressure,
        Incl(0.0),
        Incl(1e9),
        "Pa",
    )?;
    Ok(())
}

fn porous_material(path: &str, m: &PorousMaterial) -> Check {
    range(
        &field(path, "porosity"),
        m.porosity,
        Excl(0.0),
        Excl(1.0),
        "",
    )?;
    if m.porosity < MIN_POROSITY {
        return fail(
            field(path, "porosity"),
            format!(
                "porosity must be at least {} (got {}): the pore volume φ dx³ is kept in single \
                 precision, and below that the saturation no longer agrees with the absorbed mass",
                num(MIN_POROSITY),
                num(m.porosity)
            ),
        );
    }
    permeability(&field(path, "permeability"), &m.permeability)?;
    let kc = m.capillary_pressure;
    range(
        &field(path, "capillary_pressure"),
        kc,
        Incl(0.0),
        Incl(1e8),
        "Pa",
    )?;
    let alpha = m.capillary_alpha;
    range(
        &field(path, "capillary_alpha"),
        alpha,
        Excl(0.0),
        Incl(1.0),
        "",
    )?;
    at_least(
        &field(path, "capillary_alpha"),
        alpha,
        MIN_CAPILLARY_ALPHA,
        "",
        "1/α is an exponent of the capillary law, and beyond 100 the saturation's powers \
         underflow",
    )?;
    range(&field(path, "beta"), m.beta, Excl(0.0), Incl(50.0), "")?;
    range(
        &field(path, "pore_pressure"),
        m.pore_pressure,
        Incl(0.0),
        Incl(MAX_PORE_PRESSURE),
        "Pa",
    )?;
    range(
        &field(path, "pore_gamma"),
        m.pore_gamma,
        Incl(1.0),
        Incl(10.0),
        "",
    )?;
    range(&field(path, "eta"), m.eta, Incl(0.0), Incl(1.0), "")?;
    range(
        &field(path, "darkening"),
        m.darkening,
        Excl(0.0),
        Excl(1.0),
        "",
    )?;
    let mu = m.liquid_viscosity;
    range(
        &field(path, "liquid_viscosity"),
        mu,
        Excl(0.0),
        Incl(1e3),
        "Pa·s",
    )?;
    at_least(
        &field(path, "liquid_viscosity"),
        mu,
        MIN_LIQUID_VISCOSITY,
        " Pa·s",
        "below any liquid's, the mobility K/μ would let a body exchange its pore volume \
         within a substep",
    )?;
    let rho = m.solid_density;
    range(
        &field(path, "solid_density"),
        rho,
        Excl(0.0),
        Incl(1e5),
        "kg/m³",
    )?;
    at_least(
        &field(path, "solid_density"),
        rho,
        MIN_SOLID_DENSITY,
        " kg/m³",
        "a porous particle's mass ρ_s dx³ would vanish in single precision (aerogels are about \
         1 kg/m³)",
    )?;
    Ok(())
}

/// Elastic parameters, in the ranges of `porous_sph_core::elastic::ElasticMaterial`.
fn elasticity(path: &str, e: &Elasticity) -> Check {
    use porous_sph_core::elastic::material::{DENSITY_RANGE, MAX_HOURGLASS, MAX_YOUNGS_MODULUS};
    range(
        &field(path, "youngs_modulus"),
        e.youngs_modulus,
        Excl(0.0),
        Incl(MAX_YOUNGS_MODULUS),
        "Pa",
    )?;
    range(
        &field(path, "poisson_ratio"),
        e.poisson_ratio,
        Excl(-1.0),
        Excl(0.5),
        "",
    )?;
    if let Some(rho) = e.density {
        range(
            &field(path, "density"),
            rho,
            Incl(DENSITY_RANGE.0),
            Incl(DENSITY_RANGE.1),
            "kg/m³",
        )?;
    }
    range(
        &field(path, "damping"),
        e.damping,
        Incl(0.0),
        Unbounded,
        "Pa·s",
    )?;
    range(
        &field(path, "hourglass"),
        e.hourglass,
        Incl(0.0),
        Incl(MAX_HOURGLASS),
        "",
    )?;
    if let Some(w) = e.wet_youngs_modulus {
        range(
            &field(path, "wet_youngs_modulus"),
            w,
            Excl(0.0),
            Incl(MAX_YOUNGS_MODULUS),
            "Pa",
        )?;
    }
    Ok(())
}

fn permeability(path: &str, p: &Permeability) -> Check {
    match p {
        Permeability::Isotropic(k) => {
            range(path, *k, Excl(0.0), Incl(MAX_PERMEABILITY), "m²")?;
            at_least(path, *k, MIN_PERMEABILITY, " m²", PERMEABILITY_FLOOR_WHY)?;
        }
        Permeability::Tensor { principal, axes } => {
            let valid = |k: &f64| k.is_finite() && *k > 0.0 && *k <= MAX_PERMEABILITY;
            if !principal.iter().all(valid) {
                return fail(
                    field(path, "principal"),
                    format!(
                        "principal permeabilities must each be in (0, {}] m² (a positive \
                         definite tensor), got {}",
                        num(MAX_PERMEABILITY),
                        vec3(principal)
                    ),
                );
            }
            for k in principal {
                at_least(
                    &field(path, "principal"),
                    *k,
                    MIN_PERMEABILITY,
                    " m²",
                    PERMEABILITY_FLOOR_WHY,
                )?;
            }
            let axes_path = field(path, "axes");
            for (i, axis) in axes.iter().enumerate() {
                finite3(&index(&axes_path, i), axis)?;
            }
            for i in 0..3 {
                for j in i..3 {
                    let d = dot(&axes[i], &axes[j]);
                    let expected = if i == j { 1.0 } else { 0.0 };
                    if (d - expected).abs() > ORTHONORMAL_TOLERANCE {
                        let what = if i == j {
                            format!("axes[{i}] has squared length {}", approx(d))
                        } else {
                            format!("axes[{i}] · axes[{j}] = {}", approx(d))
                        };
                        return fail(
                            axes_path,
                            format!(
                                "axes must be orthonormal within {} (unit length, mutually \
                                 perpendicular), but {what}",
                                num(ORTHONORMAL_TOLERANCE)
                            ),
                        );
                    }
                }
            }
        }
    }
    Ok(())
}

fn shape(path: &str, s: &Shape) -> Check {
    match s {
        Shape::Box { min, max } => box_order(path, min, max),
        Shape::Sphere { center, radius } => {
            finite3(&field(path, "center"), center)?;
            range(&field(path, "radius"), *radius, Excl(0.0), Unbounded, "m")
        }
        Shape::Cylinder { base, axis, radius } => {
            finite3(&field(path, "base"), base)?;
            non_zero3(&field(path, "axis"), axis)?;
            range(&field(path, "radius"), *radius, Excl(0.0), Unbounded, "m")
        }
        Shape::Mesh {
            path: file,
            scale,
            offset,
        } => {
            if file.trim().is_empty() {
                return fail(field(path, "path"), "path must name an OBJ file, got \"\"");
            }
            range(&field(path, "scale"), *scale, Excl(0.0), Unbounded, "")?;
            finite3(&field(path, "offset"), offset)
        }
    }
}

fn region(path: &str, r: &Region) -> Check {
    match r {
        Region::Box { min, max } => box_order(path, min, max),
        Region::Sphere { center, radius } => {
            finite3(&field(path, "center"), center)?;
            range(&field(path, "radius"), *radius, Excl(0.0), Unbounded, "m")
        }
        Region::Path { points, radius } => {
            let points_path = field(path, "points");
            if points.len() < 2 {
                return fail(
                    points_path,
                    format!("points must list at least 2 points, got {}", points.len()),
                );
            }
            for (i, p) in points.iter().enumerate() {
                finite3(&index(&points_path, i), p)?;
            }
            range(&field(path, "radius"), *radius, Excl(0.0), Unbounded, "m")
        }
    }
}

fn fluid_block(path: &str, b: &FluidBlock) -> Check {
    shape(&field(path, "shape"), &b.shape)?;
    speed(&field(path, "velocity"), &b.velocity)
}

/// A finite velocity no faster than [`MAX_OBJECT_SPEED`].
fn speed(path: &str, v: &[f64; 3]) -> Check {
    finite3(path, v)?;
    let s = norm(v);
    if s > MAX_OBJECT_SPEED {
        return fail(
            path,
            format!(
                "{} must have |v| <= {} m/s (the automatic sound speed, 10 |v|, is capped at \
                 1e4 m/s), got |v| = {} m/s",
                last_field(path),
                num(MAX_OBJECT_SPEED),
                approx(s)
            ),
        );
    }
    Ok(())
}

fn body(path: &str, b: &Body, scene: &Scene) -> Check {
    non_empty(&field(path, "name"), &b.name)?;
    shape(&field(path, "shape"), &b.shape)?;
    if !scene.materials.contains_key(&b.material) {
        let defined: Vec<String> = scene.materials.keys().map(|k| format!("`{k}`")).collect();
        let choice = if defined.is_empty() {
            "no materials are defined in `materials`".to_owned()
        } else {
            format!("defined materials: {}", defined.join(", "))
        };
        return fail(
            field(path, "material"),
            format!("material `{}` is not defined; {choice}", b.material),
        );
    }
    range(
        &field(path, "saturation"),
        b.saturation,
        Incl(0.0),
        Incl(1.0),
        "",
    )?;
    speed(&field(path, "velocity"), &b.velocity)?;
    finite3(&field(path, "angular_velocity"), &b.angular_velocity)?;
    let elastic = match scene.materials.get(&b.material) {
        Some(Material::Elastic(_)) => true,
        Some(Material::Porous(p)) => p.elastic.is_some(),
        None => false,
    };
    if b.angular_velocity != [0.0; 3] && !elastic {
        return fail(
            field(path, "angular_velocity"),
            "only elastic bodies are free to spin; give a rigid body a `motion: Rotate(..)`",
        );
    }
    if elastic && b.motion.is_some() {
        return fail(
            field(path, "motion"),
            "an elastic body moves by its forces; script a rigid body (a plate, a gripper) to push it instead",
        );
    }
    if let Some(m) = &b.motion {
        motion(&field(path, "motion"), m)?;
    }
    if let Some(level) = b.water_level {
        let level_path = field(path, "water_level");
        range(&level_path, level, Unbounded, Unbounded, "m")?;
        if !b.fixed_saturation || b.saturation != 1.0 {
            return fail(
                level_path,
                format!(
                    "a water level describes a reservoir: it needs `fixed_saturation: true` and \
                     `saturation: 1` (got fixed_saturation: {}, saturation: {})",
                    b.fixed_saturation, b.saturation
                ),
            );
        }
    }
    let porous = matches!(scene.materials.get(&b.material), Some(Material::Porous(_)));
    if let Some(r) = &b.fixed_saturation_region {
        let rp = field(path, "fixed_saturation_region");
        region(&rp, r)?;
        if !porous {
            return fail(rp, "only a porous body holds liquid to keep fixed");
        }
        if b.fixed_saturation {
            return fail(
                rp,
                "`fixed_saturation: true` already fixes the whole body; give one or the other",
            );
        }
    }
    if let Some(r) = &b.clamped_region {
        let rp = field(path, "clamped_region");
        region(&rp, r)?;
        if !elastic {
            return fail(
                rp,
                "only an elastic body has particles to clamp; a rigid body stays put already",
            );
        }
    }
    if let Some(load) = &b.load {
        let lp = field(path, "load");
        if !elastic {
            return fail(lp, "a load deforms an elastic body; this body is rigid");
        }
        let rp = field(&lp, "region");
        region(&rp, &load.region)?;
        if !matches!(load.region, Region::Box { .. }) {
            return fail(
                rp,
                "a load's region is a `Box(min: .., max: ..)` around the face",
            );
        }
        let tp = field(&lp, "traction");
        finite3(&tp, &load.traction)?;
        for (axis, &t) in ["x", "y", "z"].iter().zip(&load.traction) {
            range(
                &format!("{tp}.{axis}"),
                t,
                Incl(-MAX_TRACTION),
                Incl(MAX_TRACTION),
                "Pa",
            )?;
        }
        range(
            &field(&lp, "ramp_time"),
            load.ramp_time,
            Incl(0.0),
            Unbounded,
            "s",
        )?;
    }
    let regions_path = field(path, "permeability_regions");
    let mut seen = HashMap::new();
    for (i, r) in b.permeability_regions.iter().enumerate() {
        let region_path = index(&regions_path, i);
        let name = r.name.as_deref();
        unique_name(&region_path, "region", name, &regions_path, &mut seen, i)?;
        permeability_region(&region_path, r)?;
        representable(&field(&region_path, "permeability"), &r.permeability, scene)?;
    }
    Ok(())
}

/// Largest traction component a surface load may have (Pa): a GPa presses any sponge flat.
const MAX_TRACTION: f64 = 1e9;

/// Largest error of the anisotropic pair law's lattice moment accepted, relative to the
/// tensor's smallest principal value (dimensionless): beyond it the flux along that axis
/// would be off by more than this fraction.
const MAX_ANISOTROPY_MOMENT_ERROR: f64 = 0.01;

/// An anisotropic tensor must be representable by the positive pair weights of
/// `porous::anisotropy` on the scene's lattice (spacing, kernel, smoothing ratio): any
/// anisotropy whose axes are the lattice axes, about 10:1 in any orientation. Beyond, the two
/// point flux cannot be both monotone and consistent, and the run would carry the wrong flux.
fn representable(path: &str, p: &Permeability, scene: &Scene) -> Check {
    let Permeability::Tensor { principal, .. } = p else {
        return Ok(());
    };
    let kernel = crate::spawn::kernel_of(scene.solver.kernel);
    let dx = scene.spacing as f32;
    let h = (scene.solver.smoothing_ratio * scene.spacing) as f32;
    let tensor = porous_sph_core::porous::Permeability::new(p.matrix());
    let Some(fit) = tensor.fitted_to_lattice(kernel, h, dx).lattice_fit else {
        return Ok(());
    };
    let k_min = principal.iter().copied().fold(f64::INFINITY, f64::min);
    let error = fit.residual * fit.mean / k_min;
    if error > MAX_ANISOTROPY_MOMENT_ERROR {
        let k_max = principal.iter().copied().fold(0.0, f64::max);
        return fail(
            path,
            format!(
                "this tensor (anisotropy {}:1) is too anisotropic for its orientation on the \
                 particle lattice: the pair weights would carry the flux along its weakest \
                 axis {} % off (at most {} % is accepted). Turn its principal axes onto the \
                 x, y, z axes (any anisotropy works there) or keep the anisotropy below about \
                 10:1",
                approx(k_max / k_min),
                approx(100.0 * error),
                approx(100.0 * MAX_ANISOTROPY_MOMENT_ERROR)
            ),
        );
    }
    Ok(())
}

fn permeability_region(path: &str, r: &PermeabilityRegion) -> Check {
    region(&field(path, "region"), &r.region)?;
    permeability(&field(path, "permeability"), &r.permeability)
}

fn boundary(path: &str, b: &Boundary) -> Check {
    let shape_path = field(path, "shape");
    match &b.shape {
        BoundaryShape::Container { min, max, .. } => box_order(&shape_path, min, max)?,
        BoundaryShape::Solid { shape } => self::shape(&field(&shape_path, "shape"), shape)?,
        BoundaryShape::Plane {
            point,
            normal,
            half_extent,
        } => {
            finite3(&field(&shape_path, "point"), point)?;
            non_zero3(&field(&shape_path, "normal"), normal)?;
            let p = field(&shape_path, "half_extent");
            range(&p, *half_extent, Excl(0.0), Unbounded, "m")?;
        }
        BoundaryShape::Funnel {
            top_center,
            top_radius,
            bottom_radius,
            height,
        } => {
            finite3(&field(&shape_path, "top_center"), top_center)?;
            let p = field(&shape_path, "top_radius");
            range(&p, *top_radius, Excl(0.0), Unbounded, "m")?;
            let r = *bottom_radius;
            if !(r.is_finite() && r > 0.0 && r <= *top_radius) {
                return fail(
                    field(&shape_path, "bottom_radius"),
                    format!(
                        "bottom_radius must be in (0, top_radius] = (0, {}] m, got {}",
                        num(*top_radius),
                        num(r)
                    ),
                );
            }
            range(
                &field(&shape_path, "height"),
                *height,
                Excl(0.0),
                Unbounded,
                "m",
            )?;
        }
    }
    if !(1..=6).contains(&b.layers) {
        return fail(
            field(path, "layers"),
            format!("layers must be in 1..=6, got {}", b.layers),
        );
    }
    if let Some(m) = &b.motion {
        motion(&field(path, "motion"), m)?;
    }
    if let Some(mu) = b.friction {
        range(
            &field(path, "friction"),
            mu,
            Incl(0.0),
            Incl(MAX_FRICTION),
            "",
        )?;
    }
    Ok(())
}

fn motion(path: &str, m: &Motion) -> Check {
    match m {
        Motion::Translate {
            velocity,
            start,
            stop,
        } => {
            speed(&field(path, "velocity"), velocity)?;
            start_stop(path, *start, *stop)
        }
        Motion::Rotate {
            center,
            axis,
            angular_velocity,
            start,
            stop,
        } => {
            finite3(&field(path, "center"), center)?;
            non_zero3(&field(path, "axis"), axis)?;
            let p = field(path, "angular_velocity");
            range(&p, *angular_velocity, Unbounded, Unbounded, "rad/s")?;
            start_stop(path, *start, *stop)
        }
        Motion::Keyframes { times, positions } => {
            let times_path = field(path, "times");
            if times.len() < 2 {
                return fail(
                    times_path,
                    format!("times must list at least 2 key times, got {}", times.len()),
                );
            }
            for (i, t) in times.iter().enumerate() {
                range(&index(&times_path, i), *t, Unbounded, Unbounded, "s")?;
            }
            for i in 1..times.len() {
                if times[i] <= times[i - 1] {
                    return fail(
                        index(&times_path, i),
                        format!(
                            "times must be strictly increasing, but times[{i}] = {} s does not \
                             exceed times[{}] = {} s",
                            num(times[i]),
                            i - 1,
                            num(times[i - 1])
                        ),
                    );
                }
            }
            let positions_path = field(path, "positions");
            if positions.len() != times.len() {
                return fail(
                    positions_path,
                    format!(
                        "positions must have one entry per key time: {} times, {} positions",
                        times.len(),
                        positions.len()
                    ),
                );
            }
            for (i, p) in positions.iter().enumerate() {
                finite3(&index(&positions_path, i), p)?;
            }
            Ok(())
        }
    }
}

fn emitter(path: &str, e: &Emitter) -> Check {
    finite3(&field(path, "position"), &e.position)?;
    non_zero3(&field(path, "direction"), &e.direction)?;
    range(
        &field(path, "speed"),
        e.speed,
        Excl(0.0),
        Incl(200.0),
        "m/s",
    )?;
    range(&field(path, "radius"), e.radius, Excl(0.0), Unbounded, "m")?;
    start_stop(path, e.start, e.stop)
}

fn sink(path: &str, s: &Sink) -> Check {
    box_order(path, &s.min, &s.max)
}

fn domain(path: &str, d: &Domain) -> Check {
    box_order(path, &d.min, &d.max)
}

fn output(path: &str, o: &Output) -> Check {
    if o.every == 0 {
        return fail(field(path, "every"), "every must be >= 1, got 0");
    }
    let color = field(path, "body_color");
    for (a, &c) in o.body_color.iter().enumerate() {
        range(&index(&color, a), c, Incl(0.0), Incl(1.0), "")?;
    }
    if let Some(c) = &o.camera {
        let cam = field(path, "camera");
        finite3(&field(&cam, "position"), &c.position)?;
        finite3(&field(&cam, "target"), &c.target)?;
        let d = [0, 1, 2].map(|a| c.target[a] - c.position[a]);
        if norm(&d) <= 0.0 {
            return fail(
                field(&cam, "target"),
                "the camera's target must differ from its position",
            );
        }
        range(
            &field(&cam, "fov"),
            c.fov,
            Excl(0.0),
            Incl(170.0),
            "degrees",
        )?;
    }
    if let Some(s) = &o.section {
        let sec = field(path, "section");
        finite3(&field(&sec, "point"), &s.point)?;
        finite3(&field(&sec, "normal"), &s.normal)?;
        if norm(&s.normal) <= 0.0 {
            return fail(field(&sec, "normal"), "the section normal must be non-zero");
        }
    }
    Ok(())
}

/// `start` finite and ≥ 0; `stop`, when given, finite and > `start`.
fn start_stop(path: &str, start: f64, stop: Option<f64>) -> Check {
    range(&field(path, "start"), start, Incl(0.0), Unbounded, "s")?;
    if let Some(stop) = stop {
        if !(stop.is_finite() && stop > start) {
            return fail(
                field(path, "stop"),
                format!(
                    "stop must be finite and > start ({} s), got {}",
                    num(start),
                    num(stop)
                ),
            );
        }
    }
    Ok(())
}

/// `name` of element `i`, when given, is non-empty and differs from the names `seen` earlier
/// in the same list (which it joins).
fn unique_name<'a>(
    path: &str,
    what: &str,
    name: Option<&'a str>,
    list: &str,
    seen: &mut HashMap<&'a str, usize>,
    i: usize,
) -> Check {
    let Some(name) = name else {
        return Ok(());
    };
    let name_path = field(path, "name");
    non_empty(&name_path, name)?;
    if let Some(&first) = seen.get(name) {
        return fail(
            name_path,
            format!(
                "{what} name `{name}` is already used by {}; {what} names must be unique",
                index(list, first)
            ),
        );
    }
    seen.insert(name, i);
    Ok(())
}

fn non_empty(path: &str, value: &str) -> Check {
    if value.trim().is_empty() {
        fail(path, format!("{} must not be empty", last_field(path)))
    } else {
        Ok(())
    }
}

/// `min` < `max` on every axis, both finite; reported at `path.min` (or `path.max`).
fn box_order(path: &str, min: &[f64; 3], max: &[f64; 3]) -> Check {
    let min_path = field(path, "min");
    finite3(&min_path, min)?;
    finite3(&field(path, "max"), max)?;
    if min.iter().zip(max).all(|(a, b)| a < b) {
        Ok(())
    } else {
        fail(
            min_path,
            format!(
                "min must be < max on every axis, got min {} and max {}",
                vec3(min),
                vec3(max)
            ),
        )
    }
}

fn finite3(path: &str, v: &[f64; 3]) -> Check {
    if v.iter().all(|c| c.is_finite()) {
        Ok(())
    } else {
        fail(
            path,
            format!(
                "{} must have finite components, got {}",
                last_field(path),
                vec3(v)
            ),
        )
    }
}

fn non_zero3(path: &str, v: &[f64; 3]) -> Check {
    if v.iter().all(|c| c.is_finite()) && norm(v) > 0.0 {
        Ok(())
    } else {
        fail(
            path,
            format!(
                "{} must be a finite, non-zero vector, got {}",
                last_field(path),
                vec3(v)
            ),
        )
    }
}

const PERMEABILITY_FLOOR_WHY: &str = "below it no liquid moves in any scene's duration (a \
     Darcy speed under 1e-13 m/s) and the transmissibilities sink to round-off";

/// `value` (already range-checked) at least `floor`, with the reason in the message.
fn at_least(path: &str, value: f64, floor: f64, unit: &str, why: &str) -> Check {
    if value >= floor {
        return Ok(());
    }
    fail(
        path,
        format!(
            "{} must be at least {}{unit}, got {}: {why}",
            last_field(path),
            num(floor),
            num(value)
        ),
    )
}

/// Every position written in the scene, and every point its shapes reach, within the extent
/// cap ([`MAX_EXTENT_SPACINGS`] spacings of the origin on each axis).
fn extents(scene: &Scene) -> Check {
    let cap = MAX_EXTENT_SPACINGS * scene.spacing;
    let within = |path: &str, lo: [f64; 3], hi: [f64; 3]| -> Check {
        for a in 0..3 {
            let far = if lo[a].abs() > hi[a].abs() {
                lo[a]
            } else {
                hi[a]
            };
            if exceeds(far.abs(), cap) {
                return fail(
                    path,
                    format!(
                        "{} reaches {} = {} m, beyond the extent cap of {} spacings ({} m at \
                         spacing {} m): single-precision positions there resolve less than 1/128 \
                         of a spacing, and the lattices, neighbour grid and first Δt follow the \
                         extent; keep every object within {} m of the origin",
                        last_field(path),
                        ["x", "y", "z"][a],
                        num(far),
                        num(MAX_EXTENT_SPACINGS),
                        approx(cap),
                        num(scene.spacing),
                        approx(cap)
                    ),
                );
            }
        }
        Ok(())
    };
    let point = |path: &str, p: &[f64; 3]| within(path, *p, *p);
    let ball = |path: &str, c: &[f64; 3], r: f64| {
        within(
            path,
            [c[0] - r, c[1] - r, c[2] - r],
            [c[0] + r, c[1] + r, c[2] + r],
        )
    };
    let shape = |path: &str, s: &Shape| -> Check {
        match s {
            Shape::Box { min, max } => {
                point(&field(path, "min"), min)?;
                point(&field(path, "max"), max)
            }
            Shape::Sphere { center, radius } => {
                point(&field(path, "center"), center)?;
                ball(&field(path, "radius"), center, *radius)
            }
            Shape::Cylinder { base, axis, radius } => {
                point(&field(path, "base"), base)?;
                let top = [base[0] + axis[0], base[1] + axis[1], base[2] + axis[2]];
                point(&field(path, "axis"), &top)?;
                ball(&field(path, "radius"), base, *radius)?;
                ball(&field(path, "radius"), &top, *radius)
            }
            // Checked by `mesh_extents` once the file is read.
            Shape::Mesh { offset, .. } => point(&field(path, "offset"), offset),
        }
    };
    let motion = |path: &str, m: &Option<Motion>| -> Check {
        match m {
            Some(Motion::Rotate { center, .. }) => point(&field(path, "center"), center),
            Some(Motion::Keyframes { positions, .. }) => {
                let p = field(path, "positions");
                for (i, x) in positions.iter().enumerate() {
                    point(&index(&p, i), x)?;
                }
                Ok(())
            }
            _ => Ok(()),
        }
    };
    for (i, b) in scene.fluid_blocks.iter().enumerate() {
        shape(&field(&index("fluid_blocks", i), "shape"), &b.shape)?;
    }
    for (i, b) in scene.bodies.iter().enumerate() {
        let path = index("bodies", i);
        shape(&field(&path, "shape"), &b.shape)?;
        motion(&field(&path, "motion"), &b.motion)?;
    }
    for (i, b) in scene.boundaries.iter().enumerate() {
        let path = index("boundaries", i);
        let s = field(&path, "shape");
        let t = f64::from(b.layers) * scene.spacing;
        match &b.shape {
            BoundaryShape::Container { min, max, .. } => {
                point(&field(&s, "min"), &min.map(|x| x - t))?;
                point(&field(&s, "max"), &max.map(|x| x + t))?;
            }
            BoundaryShape::Solid { shape: inner } => shape(&field(&s, "shape"), inner)?,
            BoundaryShape::Plane {
                point: p,
                half_extent,
                ..
            } => {
                point(&field(&s, "point"), p)?;
                ball(&field(&s, "half_extent"), p, half_extent * 2f64.sqrt() + t)?;
            }
            BoundaryShape::Funnel {
                top_center,
                top_radius,
                height,
                ..
            } => {
                point(&field(&s, "top_center"), top_center)?;
                ball(&field(&s, "top_radius"), top_center, top_radius + t)?;
                let bottom = [top_center[0], top_center[1], top_center[2] - height];
                point(&field(&s, "height"), &bottom)?;
            }
        }
        motion(&field(&path, "motion"), &b.motion)?;
    }
    for (i, e) in scene.emitters.iter().enumerate() {
        let path = index("emitters", i);
        point(&field(&path, "position"), &e.position)?;
        ball(&field(&path, "radius"), &e.position, e.radius)?;
    }
    for (i, s) in scene.sinks.iter().enumerate() {
        let path = index("sinks", i);
        point(&field(&path, "min"), &s.min)?;
        point(&field(&path, "max"), &s.max)?;
    }
    if let Some(d) = &scene.domain {
        point("domain.min", &d.min)?;
        point("domain.max", &d.max)?;
    }
    Ok(())
}

/// Along each periodic axis the domain is at least one kernel support (2h) long: a thinner
/// periodic box makes a particle its own neighbour through the wrap.
fn periodic_lengths(d: &Domain, scene: &Scene) -> Check {
    let support = 2.0 * scene.solver.smoothing_ratio * scene.spacing;
    for a in 0..3 {
        let length = d.max[a] - d.min[a];
        if d.periodic[a] && length < support {
            return fail(
                index("domain.max", a),
                format!(
                    "the domain is periodic along {} but only {} m long there, less than the \
                     kernel support 2h = {} m: a particle would meet its own image; make it at \
                     least {} m long or turn that axis' periodicity off",
                    ["x", "y", "z"][a],
                    approx(length),
                    approx(support),
                    approx(support)
                ),
            );
        }
    }
    if d.periodic.iter().all(|&p| p) {
        for (i, b) in scene.boundaries.iter().enumerate() {
            if matches!(b.shape, BoundaryShape::Container { .. }) {
                return fail(
                    field(&index("boundaries", i), "shape"),
                    "a container keeps no wall when the domain is periodic along x, y and z (the \
                     walls normal to periodic axes are left out): remove it or make an axis \
                     non-periodic",
                );
            }
        }
    }
    Ok(())
}

/// The extents of the meshes of a loaded scene (mesh paths resolved) within the extent cap.
pub(crate) fn mesh_extents(scene: &Scene) -> Check {
    let cap = MAX_EXTENT_SPACINGS * scene.spacing;
    let check = |path: &str, s: &Shape| -> Check {
        let Shape::Mesh {
            path: file,
            scale,
            offset,
        } = s
        else {
            return Ok(());
        };
        let Ok(info) = crate::spawn::mesh_info(std::path::Path::new(file), *scale, *offset) else {
            return Ok(()); // reported by the mesh check itself
        };
        for a in 0..3 {
            let far = info.min[a].abs().max(info.max[a].abs());
            if exceeds(far, cap) {
                return fail(
                    field(path, "scale"),
                    format!(
                        "the mesh scaled by {} and offset by {} reaches {} = {} m, beyond the \
                         extent cap of {} spacings ({} m at spacing {} m); keep every object \
                         within {} m of the origin",
                        num(*scale),
                        vec3(offset),
                        ["x", "y", "z"][a],
                        approx(if info.min[a].abs() > info.max[a].abs() {
                            info.min[a]
                        } else {
                            info.max[a]
                        }),
                        num(MAX_EXTENT_SPACINGS),
                        approx(cap),
                        num(scene.spacing),
                        approx(cap)
                    ),
                );
            }
        }
        Ok(())
    };
    for (i, b) in scene.fluid_blocks.iter().enumerate() {
        check(&field(&index("fluid_blocks", i), "shape"), &b.shape)?;
    }
    for (i, b) in scene.bodies.iter().enumerate() {
        check(&field(&index("bodies", i), "shape"), &b.shape)?;
    }
    for (i, b) in scene.boundaries.iter().enumerate() {
        if let BoundaryShape::Solid { shape } = &b.shape {
            check(&field(&index("boundaries", i), "shape.shape"), shape)?;
        }
    }
    Ok(())
}

/// `x` above `cap`, or NaN.
fn exceeds(x: f64, cap: f64) -> bool {
    x.is_nan() || x > cap
}

/// One end of an interval.
#[derive(Debug, Clone, Copy)]
enum Bound {
    /// The value may equal the bound.
    Incl(f64),
    /// The value must differ from the bound.
    Excl(f64),
    /// No bound on this side (the value must still be finite).
    Unbounded,
}

use Bound::{Excl, Incl, Unbounded};

/// `value` finite and within (`lo`, `hi`); the message names the last field of `path`.
fn range(path: &str, value: f64, lo: Bound, hi: Bound, unit: &str) -> Check {
    let above = match lo {
        Incl(a) => value >= a,
        Excl(a) => value > a,
        Unbounded => true,
    };
    let below = match hi {
        Incl(b) => value <= b,
        Excl(b) => value < b,
        Unbounded => true,
    };
    if value.is_finite() && above && below {
        return Ok(());
    }
    let unit = if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    };
    let valid = match (parts(lo), parts(hi)) {
        (None, None) => format!("a finite number{unit}"),
        (Some((incl, a)), None) => {
            format!(
                "finite and {} {}{unit}",
                if incl { ">=" } else { ">" },
                num(a)
            )
        }
        (None, Some((incl, b))) => {
            format!(
                "finite and {} {}{unit}",
                if incl { "<=" } else { "<" },
                num(b)
            )
        }
        (Some((false, a)), Some((false, b))) => {
            format!("in ({}, {}){unit} exclusive", num(a), num(b))
        }
        (Some((lo_incl, a)), Some((hi_incl, b))) => format!(
            "in {}{}, {}{}{unit}",
            if lo_incl { '[' } else { '(' },
            num(a),
            num(b),
            if hi_incl { ']' } else { ')' }
        ),
    };
    fail(
        path,
        format!("{} must be {valid}, got {}", last_field(path), num(value)),
    )
}

/// Whether a bound is inclusive, and its number; `None` when unbounded.
fn parts(bound: Bound) -> Option<(bool, f64)> {
    match bound {
        Incl(a) => Some((true, a)),
        Excl(a) => Some((false, a)),
        Unbounded => None,
    }
}

fn fail(path: impl Into<String>, message: impl Into<String>) -> Check {
    Err(Invalid {
        path: path.into(),
        message: message.into(),
    })
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn norm(v: &[f64; 3]) -> f64 {
    dot(v, v).sqrt()
}

/// A number as a person would write it: `0.05`, `15000`, `1e-9`, `NaN`, `inf`.
pub(crate) fn num(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (1e-4..1e7).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A computed number, rounded to 6 significant digits: `1.21`, not `1.2100000000000002`.
fn approx(x: f64) -> String {
    let rounded = format!("{x:.5e}").parse::<f64>().unwrap_or(x);
    num(rounded)
}

/// A 3-vector as written in RON: `(0, 0, -9.81)`.
fn vec3(v: &[f64; 3]) -> String {
    format!("({}, {}, {})", num(v[0]), num(v[1]), num(v[2]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_naturally() {
        assert_eq!(num(0.05), "0.05");
        assert_eq!(num(15000.0), "15000");
        assert_eq!(num(1e-9), "1e-9");
        assert_eq!(num(-1e8), "-1e8");
        assert_eq!(num(f64::NAN), "NaN");
        assert_eq!(num(f64::INFINITY), "inf");
        assert_eq!(num(0.0), "0");
        assert_eq!(vec3(&[0.0, 0.0, -9.81]), "(0, 0, -9.81)");
    }

    #[test]
    fn range_messages_say_what_is_valid() {
        let msg = |r: Check| r.err().map(|e| e.message).unwrap_or_default();
        assert_eq!(
            msg(range("m.porosity", 1.2, Excl(0.0), Excl(1.0), "")),
            "porosity must be in (0, 1) exclusive, got 1.2"
        );
        assert_eq!(
            msg(range("spacing", -0.01, Incl(1e-5), Incl(10.0), "m")),
            "spacing must be in [1e-5, 10] m, got -0.01"
        );
        assert_eq!(
            msg(range("solver.cfl", 2.0, Excl(0.0), Incl(1.0), "")),
            "cfl must be in (0, 1], got 2"
        );
        assert_eq!(
            msg(range("max_dt", f64::INFINITY, Excl(0.0), Unbounded, "s")),
            "max_dt must be finite and > 0 s, got inf"
        );
        assert!(range("x", 0.5, Incl(0.0), Incl(1.0), "").is_ok());
        assert!(range("x", f64::NAN, Unbounded, Unbounded, "").is_err());
    }

    #[test]
    fn tensor_permeability_matrix_and_projection() {
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let p = Permeability::Tensor {
            principal: [4e-9, 1e-9, 2e-9],
            axes: [[s, s, 0.0], [-s, s, 0.0], [0.0, 0.0, 1.0]],
        };
        assert!(permeability("k", &p).is_ok());
        let m = p.matrix();
        assert!((m[0][0] - 2.5e-9).abs() < 1e-20);
        assert!((m[0][1] - 1.5e-9).abs() < 1e-20);
        assert!((m[2][2] - 2e-9).abs() < 1e-20);
        assert!((p.along([s, s, 0.0]) - 4e-9).abs() < 1e-20);
        assert!((Permeability::Isotropic(3e-9).along([0.0, 1.0, 0.0]) - 3e-9).abs() < 1e-24);
        let skew = Permeability::Tensor {
            principal: [1e-9; 3],
            axes: [[1.0, 0.0, 0.0], [0.1, 1.0, 0.0], [0.0, 0.0, 1.0]],
        };
        let err = permeability("k", &skew)
            .err()
            .map(|e| e.message)
            .unwrap_or_default();
        assert!(err.ends_with("but axes[0] · axes[1] = 0.1"), "{err}");
        let long = Permeability::Tensor {
            principal: [1e-9; 3],
            axes: [[1.0, 0.0, 0.0], [0.0, 1.1, 0.0], [0.0, 0.0, 1.0]],
        };
        let err = permeability("k", &long)
            .err()
            .map(|e| e.message)
            .unwrap_or_default();
        assert!(
            err.ends_with("but axes[1] has squared length 1.21"),
            "{err}"
        );
    }
}
