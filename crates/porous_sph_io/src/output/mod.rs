//! Output files of a run: particle frames, metrics lines and PNG previews.
//!
//! `porous-sph run SCENE.ron --out DIR` writes (see `docs/design.md` §5 "Output contract"):
//!
//! | file | writer | content |
//! | --- | --- | --- |
//! | `DIR/metrics.jsonl` ([`METRICS_FILE`]) | [`MetricsWriter`] | one [`FrameMetrics`] JSON object per line, one line per frame, then one closing [`RunEnd`] line |
//! | `DIR/frames/frame_00000.ply` ([`FRAMES_DIR`]) | [`write_ply`] | binary little-endian PLY: position, velocity, kind, saturation, wetness, mass, id |
//! | `DIR/frames/frame_00000.vtk` (on request) | [`write_vtk`] | legacy binary VTK `POLYDATA` with the same point data |
//! | `DIR/previews/frame_00000.png` ([`PREVIEWS_DIR`]) | [`render_preview`] + [`write_png`] | orthographic splat, fluid by speed, bodies by saturation |
//!
//! File names come from [`frame_file_name`] (five digits, zero padded, wider when needed). The
//! writers do not create directories; the caller creates `frames/` and `previews/` once.
//!
//! A kill never leaves a truncated file: frames and previews are written to `NAME.tmp` and
//! renamed onto `NAME` ([`write_atomically`]); metrics lines are appended whole, one
//! `write(2)` each, and the readers skip an incomplete last line ([`MetricsWriter`]). Every I/O
//! error names the file and what was being done ([`OutputError::Io`]).
//!
//! Every writer takes a [`FrameView`]: borrowed, equally long per-particle slices gathered by the
//! caller. Nothing here knows the simulation; porosity in particular is unknown, which is why the
//! view carries `wetness` (saturation × porosity) next to `saturation`.

use std::path::{Path, PathBuf};

mod files;
mod metrics;
mod ply;
mod preview;
mod vtk;

pub use files::{tmp_path, write_atomically, write_bytes_atomically, TMP_SUFFIX};
pub use metrics::{
    read_metrics, read_run, BodyMetrics, FrameMetrics, MetricsWriter, RunEnd, RunStatus,
};
pub use ply::{read_ply, write_ply, PLY_RECORD_BYTES};
pub use preview::{
    framing_bounds, render_preview, saturation_ramp, viridis, write_png, PreviewColor,
    PreviewSettings, View, PREVIEW_BACKGROUND,
};
pub use vtk::write_vtk;

/// Name of the metrics file inside the output directory.
pub const METRICS_FILE: &str = "metrics.jsonl";
/// Name of the particle frame directory inside the output directory.
pub const FRAMES_DIR: &str = "frames";
/// Name of the preview image directory inside the output directory.
pub const PREVIEWS_DIR: &str = "previews";

/// File name of frame `frame` with the given extension (without dot), for example
/// `frame_00042.ply`.
///
/// ```
/// use porous_sph_io::output::frame_file_name;
/// assert_eq!(frame_file_name(42, "ply"), "frame_00042.ply");
/// assert_eq!(frame_file_name(123_456, "png"), "frame_123456.png");
/// ```
pub fn frame_file_name(frame: u64, extension: &str) -> String {
    format!("frame_{frame:05}.{extension}")
}

/// Particle kind codes as stored in the `kind` column of every output format.
pub mod kind {
    /// Free liquid particle.
    pub const FLUID: u8 = 0;
    /// Static boundary (wall) particle.
    pub const BOUNDARY: u8 = 1;
    /// Particle of a porous body that is neither elastic, cloth nor rigid (a fixed sponge).
    pub const POROUS: u8 = 2;
    /// Particle of an elastic (deformable) body, porous or not.
    pub const ELASTIC: u8 = 3;
    /// Particle of a cloth (thin shell) body, porous or not.
    pub const CLOTH: u8 = 4;
    /// Particle of a moving rigid body, porous or not.
    pub const RIGID: u8 = 5;

    /// Human-readable name of a kind code, `"unknown"` for codes outside 0..=5.
    ///
    /// ```
    /// use porous_sph_io::output::kind;
    /// assert_eq!(kind::name(kind::CLOTH), "cloth");
    /// ```
    pub fn name(kind: u8) -> &'static str {
        match kind {
            FLUID => "fluid",
            BOUNDARY => "boundary",
            POROUS => "porous",
            ELASTIC => "elastic",
            CLOTH => "cloth",
            RIGID => "rigid",
            _ => "unknown",
        }
    }
}

/// One frame of particles, borrowed from the caller's gathered arrays.
///
/// All slices are indexed by particle and must have the same length as `positions`; the writers
/// check this and return [`OutputError::LengthMismatch`] otherwise.
#[derive(Debug, Clone, Copy)]
pub struct FrameView<'a> {
    /// Positions in m.
    pub positions: &'a [[f32; 3]],
    /// Velocities in m/s.
    pub velocities: &'a [[f32; 3]],
    /// Kind codes, see [`kind`].
    pub kinds: &'a [u8],
    /// Saturation (pore volume fraction filled with liquid), 0..=1; 0 for fluid and boundary.
    pub saturation: &'a [f32],
    /// Wetness for display: saturation × porosity, 0..=1; 0 for fluid and boundary.
    pub wetness: &'a [f32],
    /// Particle mass in kg (for porous particles: solid plus absorbed liquid, as the caller
    /// defines it).
    pub mass: &'a [f64],
    /// Stable particle ids.
    pub ids: &'a [u64],
}

impl FrameView<'_> {
    /// Number of particles (length of `positions`).
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether the frame has no particles.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Checks that every slice is as long as `positions`.
    ///
    /// # Errors
    /// [`OutputError::LengthMismatch`] naming the first slice of a different length.
    pub fn validate(&self) -> Result<(), OutputError> {
        let expected = self.positions.len();
        let lengths = [
            ("velocities", self.velocities.len()),
            ("kinds", self.kinds.len()),
            ("saturation", self.saturation.len()),
            ("wetness", self.wetness.len()),
            ("mass", self.mass.len()),
            ("ids", self.ids.len()),
        ];
        for (field, found) in lengths {
            if found != expected {
                return Err(OutputError::LengthMismatch {
                    field,
                    expected,
                    found,
                });
            }
        }
        Ok(())
    }
}

/// A frame that owns its arrays, as returned by [`read_ply`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OwnedFrame {
    /// Positions in m.
    pub positions: Vec<[f32; 3]>,
    /// Velocities in m/s.
    pub velocities: Vec<[f32; 3]>,
    /// Kind codes, see [`kind`].
    pub kinds: Vec<u8>,
    /// Saturation, 0..=1.
    pub saturation: Vec<f32>,
    /// Wetness (saturation × porosity), 0..=1.
    pub wetness: Vec<f32>,
    /// Particle mass in kg.
    pub mass: Vec<f64>,
    /// Particle ids (as stored: PLY keeps only the low 32 bits).
    pub ids: Vec<u64>,
}

impl OwnedFrame {
    /// An empty frame with room for `n` particles in every array.
    pub fn with_capacity(n: usize) -> Self {
        Self {
            positions: Vec::with_capacity(n),
            velocities: Vec::with_capacity(n),
            kinds: Vec::with_capacity(n),
            saturation: Vec::with_capacity(n),
            wetness: Vec::with_capacity(n),
            mass: Vec::with_capacity(n),
            ids: Vec::with_capacity(n),
        }
    }

    /// Borrows the arrays as a [`FrameView`].
    pub fn view(&self) -> FrameView<'_> {
        FrameView {
            positions: &self.positions,
            velocities: &self.velocities,
            kinds: &self.kinds,
            saturation: &self.saturation,
            wetness: &self.wetness,
            mass: &self.mass,
            ids: &self.ids,
        }
    }
}

/// Errors of the output writers and readers. Every file error names its path.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// Creating, writing, renaming or reading a file failed.
    #[error("I/O error {action} {}: {source}", path.display())]
    Io {
        /// What was being done, for example `"writing"` or `"creating the folder"`.
        action: String,
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Encoding or writing an image failed.
    #[error("image error on {}: {source}", path.display())]
    Image {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: image::ImageError,
    },
    /// A metrics line could not be encoded or decoded.
    #[error("JSON error in {}, line {line}: {source}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// 1-based line number (0 when encoding).
        line: usize,
        /// The underlying error.
        #[source]
        source: serde_json::Error,
    },
    /// A file does not have the layout this module writes.
    #[error("unexpected format in {}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What was wrong.
        message: String,
    },
    /// A metrics value is NaN or infinite; JSON cannot represent it.
    #[error("metrics field `{field}` is not finite")]
    NonFinite {
        /// Path of the field, for example `bodies[1].volume` or `stage_ms.density`.
        field: String,
    },
    /// A [`FrameView`] slice differs in length from `positions`.
    #[error("frame slice `{field}` has {found} entries, expected {expected}")]
    LengthMismatch {
        /// Name of the slice.
        field: &'static str,
        /// Length of `positions`.
        expected: usize,
        /// Length of the named slice.
        found: usize,
    },
}

impl OutputError {
    /// An [`OutputError::Io`] on `path` while doing `action` (a verb phrase that reads before
    /// the path: `"writing"`, `"creating the folder"`).
    pub fn io(path: &Path, action: impl Into<String>, source: std::io::Error) -> Self {
        Self::Io {
            action: action.into(),
            path: path.to_path_buf(),
            source,
        }
    }

    pub(crate) fn format(path: &Path, message: impl Into<String>) -> Self {
        Self::Format {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }
}

#[cfg(test)]
pub(crate) mod test_util {
    use super::OwnedFrame;

    /// A small deterministic frame with every kind and awkward values.
    pub(crate) fn sample_frame(n: usize) -> OwnedFrame {
        let mut f = OwnedFrame::with_capacity(n);
        for i in 0..n {
            let t = i as f32;
            f.positions
                .push([0.01 * t, -0.5 + 0.003 * t, 1.0e-3 * (t * 0.7).sin()]);
            f.velocities
                .push([(t * 0.3).cos(), -9.81 * 0.01 * t, 1.0e-7]);
            f.kinds.push((i % 6) as u8);
            f.saturation.push((i as f32 / n.max(1) as f32).min(1.0));
            f.wetness.push(0.4 * (i as f32 / n.max(1) as f32));
            f.mass
                .push(1.0e-3 + 1.0e-9 * i as f64 + std::f64::consts::PI * 1e-12);
            f.ids.push(i as u64 * 7 + 3);
        }
        f
    }
}
