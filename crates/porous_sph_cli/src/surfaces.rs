//! Surface meshes per frame (`--surface`): the fluid's surface reconstructed by splashsurf and
//! each body's mesh embedded in its particles, coloured by Eq. 13–14, written to `surfaces/`.

use anyhow::{Context, Result};
use porous_sph_io::output::{
    frame_file_name, kind, srgb_to_linear, write_mesh_obj, write_mesh_ply, OwnedFrame, TriMesh,
};
use porous_sph_io::scene::{Material, MeshFormat, Scene};
use porous_sph_io::surface::skin::wet_color;
use porous_sph_io::surface::{
    reconstruct_fluid_surface, shape_mesh, SkinnedMesh, SurfaceParameters,
};
use std::path::{Path, PathBuf};

/// Name of the surface mesh folder inside the output folder.
pub const SURFACES_DIR: &str = "surfaces";
/// File stem of the fluid surface sequence (`surfaces/fluid_00000.ply`).
pub const FLUID_STEM: &str = "fluid";
/// Support radius of the body skinning, in spacings.
pub const SKIN_SUPPORT_SPACINGS: f64 = 2.0;
/// Darkening δ of bodies whose material has none (dimensionless; the scene default).
pub const DEFAULT_DARKENING: f32 = 0.5;

/// One body's embedded mesh and colours.
struct BodySurface {
    /// File stem (`body_<name>`).
    stem: String,
    /// Particle ids in the order the skin addresses them.
    ids: Vec<u64>,
    skin: SkinnedMesh,
    /// Dry colour, linear RGB.
    dry: [f32; 3],
    darkening: f32,
}

/// A body's mesh in one frame, with its wet colours (linear RGB) and wetness per vertex.
#[derive(Debug, Clone)]
pub struct ColoredMesh {
    /// The body's name.
    pub name: String,
    /// The deformed mesh.
    pub mesh: TriMesh,
    /// Linear RGB per vertex.
    pub colors: Vec<[f32; 3]>,
    /// Sφ per vertex.
    pub wetness: Vec<f32>,
}

/// The surfaces of one frame.
#[derive(Debug, Clone, Default)]
pub struct FrameSurfaces {
    /// The fluid's surface.
    pub fluid: TriMesh,
    /// Each body's mesh.
    pub bodies: Vec<ColoredMesh>,
}

/// Binds the body meshes once and writes every frame's surfaces.
pub struct SurfaceOutput {
    dir: PathBuf,
    params: SurfaceParameters,
    format: MeshFormat,
    names: Vec<String>,
    bodies: Vec<BodySurface>,
}

/// `name` with every character other than ASCII letters, digits, `-` and `_` replaced by `_`.
pub fn file_safe(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

impl SurfaceOutput {
    /// Binds each of the scene's bodies (matched by name with `body_names`, the world's
    /// `(index, name)` of every body) to its particles in `rest` (the frame-0 particles) and
    /// prepares writing into `out/surfaces/` (`write_files`: false only computes meshes).
    ///
    /// # Errors
    /// A body mesh that cannot be read or does not fit its particles; the message names the
    /// body.
    pub fn new(
        scene: &Scene,
        scene_dir: &Path,
        rest: &OwnedFrame,
        body_names: &[(u32, String)],
        out: &Path,
        format: MeshFormat,
    ) -> Result<Self> {
        let spacing = scene.spacing;
        let dry = scene.output.body_color.map(|c| srgb_to_linear(c as f32));
        let mut bodies = Vec::new();
        for body in &scene.bodies {
            let Some(&(index, _)) = body_names.iter().find(|(_, n)| *n == body.name) else {
                continue;
            };
            let (ids, points): (Vec<u64>, Vec<[f32; 3]>) = (0..rest.len())
                .filter(|&i| {
                    rest.body[i] == index
                        && rest.kinds[i] != kind::FLUID
                        && rest.kinds[i] != kind::BOUNDARY
                })
                .map(|i| (rest.ids[i], rest.positions[i]))
                .unzip();
            if points.is_empty() {
                continue;
            }
            let mesh = shape_mesh(&body.shape, spacing, scene_dir)
                .map_err(anyhow::Error::msg)
                .with_context(|| format!("building the surface of body {:?}", body.name))?;
            let skin = SkinnedMesh::bind(mesh, &points, SKIN_SUPPORT_SPACINGS * spacing)
                .map_err(anyhow::Error::msg)
                .with_context(|| format!("embedding the surface of body {:?}", body.name))?;
            let darkening = match scene.materials.get(&body.material) {
                Some(Material::Porous(m)) => m.darkening as f32,
                // Impermeable: never wet (δ = 1 leaves the dry colour at any S).
                Some(Material::Elastic(_)) => 1.0,
                None => DEFAULT_DARKENING,
            };
            bodies.push(BodySurface {
                stem: format!("body_{}", file_safe(&body.name)),
                ids,
                skin,
                dry,
                darkening,
            });
        }
        let names = scene
            .bodies
            .iter()
            .filter(|b| body_names.iter().any(|(_, n)| *n == b.name))
            .map(|b| b.name.clone())
            .collect();
        Ok(Self {
            dir: out.join(SURFACES_DIR),
            params: SurfaceParameters::from_spacing(spacing as f32),
            format,
            names,
            bodies,
        })
    }

    /// The surfaces of `frame` (particles sorted by id, as `particle_frame` returns them).
    ///
    /// # Errors
    /// A failure of the fluid reconstruction.
    pub fn compute(&self, frame: &OwnedFrame) -> Result<FrameSurfaces> {
        let fluid_points: Vec<[f32; 3]> = (0..frame.len())
            .filter(|&i| frame.kinds[i] == kind::FLUID)
            .map(|i| frame.positions[i])
            .collect();
        let fluid =
            reconstruct_fluid_surface(&fluid_points, &self.params).map_err(anyhow::Error::msg)?;
        let mut bodies = Vec::with_capacity(self.bodies.len());
        for (b, name) in self.bodies.iter().zip(&self.names) {
            let mut current = Vec::with_capacity(b.ids.len());
            let mut wet = Vec::with_capacity(b.ids.len());
            for id in &b.ids {
                match frame.ids.binary_search(id) {
                    Ok(row) => {
                        current.push(frame.positions[row]);
                        wet.push(frame.wetness[row]);
                    }
                    Err(_) => {
                        current.push([f32::NAN; 3]);
                        wet.push(f32::NAN);
                    }
                }
            }
            let wetness = b.skin.wetness(&wet);
            let colors = wetness
                .iter()
                .map(|&w| wet_color(b.dry, w, b.darkening))
                .collect();
            bodies.push(ColoredMesh {
                name: name.clone(),
                mesh: b.skin.deformed(&current),
                colors,
                wetness,
            });
        }
        Ok(FrameSurfaces { fluid, bodies })
    }

    /// Writes `surfaces` of frame `frame` as `surfaces/fluid_NNNNN.ply|obj` and
    /// `surfaces/body_<name>_NNNNN.ply|obj`.
    ///
    /// # Errors
    /// A file that cannot be written (the message names it).
    pub fn write(&self, frame: u64, surfaces: &FrameSurfaces) -> Result<()> {
        let fluid_normals = surfaces.fluid.normals();
        self.write_mesh(
            &format!("{FLUID_STEM}_{}", frame_stem(frame)),
            &surfaces.fluid,
            &fluid_normals,
            None,
            None,
        )?;
        for (b, m) in self.bodies.iter().zip(&surfaces.bodies) {
            let normals = m.mesh.normals();
            self.write_mesh(
                &format!("{}_{}", b.stem, frame_stem(frame)),
                &m.mesh,
                &normals,
                Some(&m.colors),
                Some(&m.wetness),
            )?;
        }
        Ok(())
    }

    fn write_mesh(
        &self,
        stem: &str,
        mesh: &TriMesh,
        normals: &[[f32; 3]],
        colors: Option<&[[f32; 3]]>,
        wetness: Option<&[f32]>,
    ) -> Result<()> {
        let extras: Vec<(&str, &[f32])> = wetness.map(|w| ("wetness", w)).into_iter().collect();
        if matches!(self.format, MeshFormat::Ply | MeshFormat::Both) {
            write_mesh_ply(
                &self.dir.join(format!("{stem}.ply")),
                mesh,
                Some(normals),
                colors,
                &extras,
            )?;
        }
        if matches!(self.format, MeshFormat::Obj | MeshFormat::Both) {
            write_mesh_obj(
                &self.dir.join(format!("{stem}.obj")),
                mesh,
                Some(normals),
                colors,
            )?;
        }
        Ok(())
    }

    /// Vertex influences of all body skins (cost measure).
    pub fn influence_count(&self) -> usize {
        self.bodies.iter().map(|b| b.skin.influence_count()).sum()
    }
}

/// The zero-padded frame number of [`frame_file_name`] without its prefix and extension.
fn frame_stem(frame: u64) -> String {
    frame_file_name(frame, "x")
        .trim_start_matches("frame_")
        .trim_end_matches(".x")
        .to_owned()
}
