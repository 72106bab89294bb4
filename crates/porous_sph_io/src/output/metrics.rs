//! Per-frame metrics as JSON lines (`metrics.jsonl`).
//!
//! One [`FrameMetrics`] object per line, in frame order, written by [`MetricsWriter`] and read
//! back by [`read_metrics`]. JSON has no NaN or infinity, so every `f64` must be finite: the
//! caller guarantees it (a non-finite simulation is reported through `nan_count`, not through
//! NaN figures), and [`MetricsWriter::write`] refuses a line with a non-finite value with
//! [`OutputError::NonFinite`] naming the field.
//!
//! Floats are printed with the shortest representation that reads back to the same `f64`, but
//! serde_json's default (fast) parser reads arbitrary values back only to within a few units in
//! the last place (measured here: 15 % of random values off, by at most 2 ULP); simple decimal
//! values come back exactly. serde_json's `float_roundtrip` feature makes every value exact.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::OutputError;

/// Figures of one body (a sponge, a cloth, a wall) at the end of a frame.
#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct BodyMetrics {
    /// Body name from the scene.
    pub name: String,
    /// Mean saturation of the body's particles, 0..=1.
    pub saturation_mean: f64,
    /// Body volume in m³ (sum of particle volumes).
    pub volume: f64,
    /// (volume − volume at frame 0) / volume at frame 0.
    pub volume_rel_change: f64,
    /// Liquid mass held in the body's pores in kg.
    pub absorbed_mass: f64,
    /// Liquid the body's fixed-saturation particles have given since the start, in kg
    /// (negative: taken in — a sink's outflow); 0 for a body without fixed particles. Part of
    /// the frame's `inflow_mass`.
    #[serde(default)]
    pub boundary_inflow: f64,
}

/// Figures of one output frame; one line of `metrics.jsonl`.
///
/// Masses in kg, energies in J, speeds in m/s, times in s unless a field says otherwise.
#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct FrameMetrics {
    /// Output frame index, from 0.
    pub frame: u64,
    /// Simulated time in s.
    pub time: f64,
    /// Substeps since the start of the run (cumulative).
    pub substeps: u64,
    /// Smallest substep Δt during this frame in s.
    pub dt_min: f64,
    /// Mean substep Δt during this frame in s.
    pub dt_mean: f64,
    /// Wall-clock time since the start of the run in s.
    pub wall_s: f64,
    /// Number of fluid particles.
    pub fluid: u64,
    /// Number of porous particles.
    pub porous: u64,
    /// Number of elastic particles.
    pub elastic: u64,
    /// Number of cloth particles.
    pub cloth: u64,
    /// Number of rigid-body particles.
    pub rigid: u64,
    /// Number of boundary particles.
    pub boundary: u64,
    /// Mass of free liquid (fluid particles).
    pub fluid_mass: f64,
    /// Liquid mass held in pores of all bodies.
    pub absorbed_mass: f64,
    /// `fluid_mass + absorbed_mass` plus liquid debited at seepage faces and not yet emitted.
    pub liquid_mass: f64,
    /// (liquid_mass − liquid_mass at frame 0 − inflow_mass + outflow_mass) / liquid_mass at
    /// frame 0: the conservation error.
    pub liquid_mass_rel_change: f64,
    /// Liquid mass added by emitters since the start (cumulative).
    pub inflow_mass: f64,
    /// Liquid mass removed by drains and domain exits since the start (cumulative).
    pub outflow_mass: f64,
    /// Fluid particles absorbed (despawned into pores) since the start (cumulative).
    pub absorbed_particles: u64,
    /// Fluid particles emitted from saturated pores since the start (cumulative).
    pub emitted_particles: u64,
    /// Momentum carried into bodies by absorbed particles since the start in kg·m/s.
    pub absorbed_momentum: [f64; 3],
    /// Kinetic energy of all moving particles.
    pub kinetic_energy: f64,
    /// Gravitational potential energy of all moving particles, relative to the reference height
    /// the caller chose (constant over a run).
    pub potential_energy: f64,
    /// Compression energy of the weakly compressible fluid, Σ m e(ρ) in J
    /// ([`porous_sph_core::fluid::Eos::internal_energy`]): kinetic + potential + internal is
    /// what the fluid conserves (at an impact kinetic energy is stored in compression).
    #[serde(default)]
    pub internal_energy: f64,
    /// Largest particle speed.
    pub max_speed: f64,
    /// Largest relative fluid density error (ρ − ρ₀) / ρ₀.
    pub max_density_error: f64,
    /// Mean conjugate-gradient iterations of the incompressible pressure solve per substep
    /// during this frame (0 with the weakly compressible equation of state).
    #[serde(default)]
    pub pressure_iterations: f64,
    /// Per-body figures, in scene order.
    pub bodies: Vec<BodyMetrics>,
    /// Number of non-finite values found by the diagnostics during this frame.
    pub nan_count: u64,
    /// Wall-clock milliseconds spent per pipeline stage during this frame, by stage name.
    pub stage_ms: BTreeMap<String, f64>,
}

impl FrameMetrics {
    /// Checks that every `f64` (including bodies, momentum and stage times) is finite.
    ///
    /// # Errors
    /// [`OutputError::NonFinite`] naming the first non-finite field.
    pub fn check_finite(&self) -> Result<(), OutputError> {
        let scalars = [
            ("time", self.time),
            ("dt_min", self.dt_min),
            ("dt_mean", self.dt_mean),
            ("wall_s", self.wall_s),
            ("fluid_mass", self.fluid_mass),
            ("absorbed_mass", self.absorbed_mass),
            ("liquid_mass", self.liquid_mass),
            ("liquid_mass_rel_change", self.liquid_mass_rel_change),
            ("inflow_mass", self.inflow_mass),
            ("outflow_mass", self.outflow_mass),
            ("absorbed_momentum[0]", self.absorbed_momentum[0]),
            ("absorbed_momentum[1]", self.absorbed_momentum[1]),
            ("absorbed_momentum[2]", self.absorbed_momentum[2]),
            ("kinetic_energy", self.kinetic_energy),
            ("potential_energy", self.potential_energy),
            ("internal_energy", self.internal_energy),
            ("max_speed", self.max_speed),
            ("max_density_error", self.max_density_error),
            ("pressure_iterations", self.pressure_iterations),
        ];
        let non_finite = |field: String| Err(OutputError::NonFinite { field });
        for (field, value) in scalars {
            if !value.is_finite() {
                return non_finite(field.to_owned());
            }
        }
        for (i, body) in self.bodies.iter().enumerate() {
            let values = [
                ("saturation_mean", body.saturation_mean),
                ("volume", body.volume),
                ("volume_rel_change", body.volume_rel_change),
                ("absorbed_mass", body.absorbed_mass),
            ];
            for (field, value) in values {
                if !value.is_finite() {
                    return non_finite(format!("bodies[{i}].{field}"));
                }
            }
        }
        for (stage, ms) in &self.stage_ms {
            if !ms.is_finite() {
                return non_finite(format!("stage_ms.{stage}"));
            }
        }
        Ok(())
    }
}

/// How a run ended, as told by the closing line of `metrics.jsonl` ([`RunEnd`]).
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// Every requested frame was simulated and written.
    Completed,
    /// A stop was requested (SIGINT, SIGTERM); the frame in progress was finished first.
    Interrupted,
    /// The run stopped on an error (a non-finite value, an unwritable file); `message` says which.
    Failed,
}

/// The closing line of `metrics.jsonl`: written once, after the last frame's line, when a run
/// ends by itself (completed, interrupted or failed). A file without it comes from a run that
/// is still going or was killed (SIGKILL, power loss).
///
/// Its first key is `end`, which no [`FrameMetrics`] line has: [`read_metrics`] skips it and
/// [`read_run`] returns it.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct RunEnd {
    /// How the run ended.
    pub end: RunStatus,
    /// Index of the last frame whose metrics line was written (`None`: none was).
    pub last_frame: Option<u64>,
    /// Simulated time of that frame in s (0 when none was written).
    pub time: f64,
    /// Substeps since the start of the run at that frame.
    pub substeps: u64,
    /// Wall-clock time since the start of the run in s.
    pub wall_s: f64,
    /// Why the run stopped (empty when it completed).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub message: String,
}

/// Start of every closing line as [`MetricsWriter::finish`] writes it.
const END_LINE_PREFIX: &str = "{\"end\":";

/// Appends [`FrameMetrics`] lines, then one [`RunEnd`] line, to a `metrics.jsonl` file.
///
/// Each line is encoded in memory and handed to the file in a single `write_all` on the
/// unbuffered file (one `write(2)` of about 1 KiB), so the file is readable (for example with
/// `tail -f`) while a run is going and keeps every finished frame if the run is killed. This
/// appends instead of rewriting the file through a temporary name (which would cost O(n²) for
/// n frames). A write that fails part way (disk full) is undone by cutting the file back to its
/// previous length, so the file never ends in a partial line from an error; only a SIGKILL or a
/// power loss landing inside that one system call could cut the last line, and the readers skip
/// an incomplete last line (one without its newline).
pub struct MetricsWriter {
    path: PathBuf,
    out: File,
    /// Bytes in the file (everything written so far is whole lines).
    len: u64,
    line: Vec<u8>,
}

impl MetricsWriter {
    /// Creates (or truncates) the metrics file at `path`.
    ///
    /// # Errors
    /// [`OutputError::Io`] naming the file when it cannot be created.
    pub fn create(path: &Path) -> Result<Self, OutputError> {
        let file = File::create(path).map_err(|e| OutputError::io(path, "creating", e))?;
        Ok(Self {
            path: path.to_path_buf(),
            out: file,
            len: 0,
            line: Vec::with_capacity(LINE_CAPACITY),
        })
    }

    /// The file this writer appends to.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes `metrics` as one JSON line.
    ///
    /// # Errors
    /// [`OutputError::NonFinite`] (nothing is written) when a value is NaN or infinite,
    /// [`OutputError::Json`] when encoding fails, [`OutputError::Io`] when writing fails (the
    /// file is cut back to its previous whole lines).
    pub fn write(&mut self, metrics: &FrameMetrics) -> Result<(), OutputError> {
        metrics.check_finite()?;
        self.write_line(metrics)
    }

    /// Writes the closing [`RunEnd`] line. Call it once, after the last frame.
    ///
    /// # Errors
    /// [`OutputError::NonFinite`] when `time` or `wall_s` is not finite, otherwise as
    /// [`write`](Self::write).
    pub fn finish(&mut self, end: &RunEnd) -> Result<(), OutputError> {
        for (field, value) in [("time", end.time), ("wall_s", end.wall_s)] {
            if !value.is_finite() {
                return Err(OutputError::NonFinite {
                    field: field.to_owned(),
                });
            }
        }
        self.write_line(end)
    }

    fn write_line(&mut self, value: &impl Serialize) -> Result<(), OutputError> {
        self.line.clear();
        serde_json::to_writer(&mut self.line, value).map_err(|source| OutputError::Json {
            path: self.path.clone(),
            line: 0,
            source,
        })?;
        self.line.push(b'\n');
        match self.out.write_all(&self.line) {
            Ok(()) => {
                self.len += self.line.len() as u64;
                Ok(())
            }
            Err(e) => {
                // Undo a partial line; if even that fails the readers skip it.
                let _ = self.out.set_len(self.len);
                Err(OutputError::io(&self.path, "appending a line to", e))
            }
        }
    }

    /// Flushes written lines to the file (they are not buffered: this is a no-op kept for
    /// callers that flush explicitly).
    ///
    /// # Errors
    /// [`OutputError::Io`] when flushing fails.
    pub fn flush(&mut self) -> Result<(), OutputError> {
        self.out
            .flush()
            .map_err(|e| OutputError::io(&self.path, "flushing", e))
    }
}

/// Capacity of the line buffer of [`MetricsWriter`] in bytes (a line is about 1 KiB).
const LINE_CAPACITY: usize = 4096;

/// Reads every [`FrameMetrics`] line of a `metrics.jsonl` file (blank lines, the closing
/// [`RunEnd`] line and an incomplete last line without its newline are skipped).
///
/// # Errors
/// [`OutputError::Io`] when the file cannot be read, [`OutputError::Json`] with the 1-based line
/// number when a complete line is not a [`FrameMetrics`] object.
pub fn read_metrics(path: &Path) -> Result<Vec<FrameMetrics>, OutputError> {
    read_run(path).map(|(frames, _)| frames)
}

/// Reads a `metrics.jsonl` file: its [`FrameMetrics`] lines and its closing [`RunEnd`] line
/// (`None` for a run that is still going or was killed). Blank lines and an incomplete last
/// line (no newline: a write cut by a kill) are skipped.
///
/// # Errors
/// As [`read_metrics`].
pub fn read_run(path: &Path) -> Result<(Vec<FrameMetrics>, Option<RunEnd>), OutputError> {
    let text = std::fs::read_to_string(path).map_err(|e| OutputError::io(path, "reading", e))?;
    let complete = match text.rfind('\n') {
        Some(last_newline) => &text[..last_newline],
        None => "",
    };
    let mut frames = Vec::new();
    let mut end = None;
    for (index, line) in complete.split('\n').enumerate() {
        let json_error = |source| OutputError::Json {
            path: path.to_path_buf(),
            line: index + 1,
            source,
        };
        if line.trim().is_empty() {
            continue;
        }
        if line.starts_with(END_LINE_PREFIX) {
            end = Some(serde_json::from_str(line).map_err(json_error)?);
        } else {
            frames.push(serde_json::from_str(line).map_err(json_error)?);
        }
    }
    Ok((frames, end))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(frame: u64) -> FrameMetrics {
        let t = frame as f64;
        FrameMetrics {
            frame,
            time: 0.04 * t,
            substeps: 17 * frame,
            dt_min: 1.25e-4,
            dt_mean: 2.5e-4,
            wall_s: 0.5 * t,
            fluid: 1000 - frame,
            porous: 500,
            elastic: 3,
            cloth: 4,
            rigid: 5,
            boundary: 6000,
            fluid_mass: 1.0 - 0.125 * t,
            absorbed_mass: 0.125 * t,
            liquid_mass: 1.0,
            liquid_mass_rel_change: -3.0e-7 * t,
            inflow_mass: 0.0,
            outflow_mass: 0.0,
            absorbed_particles: frame * 2,
            emitted_particles: frame,
            absorbed_momentum: [0.0, -1.5e-3 * t, 2.0],
            kinetic_energy: 0.75,
            potential_energy: -12.5,
            internal_energy: 0.0,
            max_speed: 3.5,
            max_density_error: 0.0125,
            pressure_iterations: 0.0,
            bodies: vec![BodyMetrics {
                name: "sponge".into(),
                saturation_mean: 0.25 * t,
                volume: 1.0e-3,
                volume_rel_change: 0.0625,
                absorbed_mass: 0.125 * t,
                boundary_inflow: -0.0625 * t,
            }],
            nan_count: 0,
            stage_ms: [("density".to_owned(), 1.5), ("forces".to_owned(), 2.25)]
                .into_iter()
                .collect(),
        }
    }

    #[test]
    fn metrics_round_trip_line_per_frame() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.jsonl");
        let frames: Vec<_> = (0..3).map(sample).collect();
        {
            let mut writer = MetricsWriter::create(&path).unwrap();
            for m in &frames {
                writer.write(m).unwrap();
            }
            // Each line is on disk before the writer is dropped.
            assert_eq!(read_metrics(&path).unwrap(), frames);
        }
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 3);
        assert!(text.lines().all(|l| l.starts_with("{\"frame\":")));
        assert_eq!(read_metrics(&path).unwrap(), frames);
    }

    #[test]
    fn metrics_arbitrary_floats_round_trip_within_4_ulp() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.jsonl");
        let mut m = sample(7);
        let values = [
            1.0 / 3.0,
            std::f64::consts::PI * 1e-7,
            0.1 + 0.2,
            6.02214076e23,
        ];
        m.time = values[0];
        m.dt_min = values[1];
        m.kinetic_energy = values[2];
        m.potential_energy = -values[3];
        MetricsWriter::create(&path).unwrap().write(&m).unwrap();
        let back = read_metrics(&path).unwrap().remove(0);
        let got = [
            back.time,
            back.dt_min,
            back.kinetic_energy,
            -back.potential_energy,
        ];
        for (want, got) in values.into_iter().zip(got) {
            let ulps = want.to_bits().abs_diff(got.to_bits());
            assert!(ulps <= 4, "{want} read back as {got} ({ulps} ULP)");
        }
        assert_eq!(back.frame, 7);
        assert_eq!(back.bodies, m.bodies);
    }

    #[test]
    fn metrics_line_has_the_contract_keys() {
        let value = serde_json::to_value(sample(1)).unwrap();
        for key in [
            "frame",
            "time",
            "substeps",
            "dt_min",
            "wall_s",
            "fluid",
            "porous",
            "elastic",
            "cloth",
            "rigid",
            "boundary",
            "fluid_mass",
            "absorbed_mass",
            "liquid_mass",
            "liquid_mass_rel_change",
            "kinetic_energy",
            "max_speed",
            "max_density_error",
            "nan_count",
        ] {
            assert!(value.get(key).is_some(), "missing key {key}");
        }
        let body = &value["bodies"][0];
        for key in ["saturation_mean", "volume", "volume_rel_change"] {
            assert!(body.get(key).is_some(), "missing body key {key}");
        }
    }

    #[test]
    fn metrics_refuse_non_finite_values_and_name_the_field() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.jsonl");
        let mut writer = MetricsWriter::create(&path).unwrap();

        let mut m = sample(0);
        m.max_speed = f64::NAN;
        let err = writer.write(&m).unwrap_err();
        assert!(matches!(&err, OutputError::NonFinite { field } if field == "max_speed"));

        let mut m = sample(0);
        m.bodies[0].volume = f64::INFINITY;
        let err = writer.write(&m).unwrap_err();
        assert!(matches!(&err, OutputError::NonFinite { field } if field == "bodies[0].volume"));

        let mut m = sample(0);
        m.stage_ms.insert("pressure".into(), f64::NEG_INFINITY);
        let err = writer.write(&m).unwrap_err();
        assert!(matches!(&err, OutputError::NonFinite { field } if field == "stage_ms.pressure"));

        drop(writer);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "");
    }

    #[test]
    fn closing_line_is_read_back_apart_from_the_frames() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.jsonl");
        let frames: Vec<_> = (0..2).map(sample).collect();
        let end = RunEnd {
            end: RunStatus::Interrupted,
            last_frame: Some(1),
            time: 0.04,
            substeps: 17,
            wall_s: 0.5,
            message: "interrupted by a signal".into(),
        };
        let mut writer = MetricsWriter::create(&path).unwrap();
        for m in &frames {
            writer.write(m).unwrap();
        }
        writer.finish(&end).unwrap();
        drop(writer);
        let text = std::fs::read_to_string(&path).unwrap();
        let last = text.lines().last().unwrap();
        assert!(last.starts_with("{\"end\":\"interrupted\""), "{last}");
        assert_eq!(read_metrics(&path).unwrap(), frames);
        assert_eq!(read_run(&path).unwrap(), (frames, Some(end)));
    }

    #[test]
    fn an_incomplete_last_line_is_skipped() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.jsonl");
        let good = serde_json::to_string(&sample(0)).unwrap();
        let cut = &serde_json::to_string(&sample(1)).unwrap()[..40];
        std::fs::write(&path, format!("{good}\n{cut}")).unwrap();
        assert_eq!(read_run(&path).unwrap(), (vec![sample(0)], None));
    }

    #[test]
    fn read_metrics_reports_the_bad_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.jsonl");
        let good = serde_json::to_string(&sample(0)).unwrap();
        std::fs::write(&path, format!("{good}\n\n{{\"frame\": 1}}\n")).unwrap();
        let err = read_metrics(&path).unwrap_err();
        assert!(matches!(&err, OutputError::Json { line: 3, .. }), "{err}");
    }
}
