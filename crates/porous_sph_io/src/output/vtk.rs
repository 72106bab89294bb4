//! Legacy VTK (binary, big endian) particle frames for ParaView and VisIt.
//!
//! A `POLYDATA` data set: the particles as `POINTS`, one `VERTICES` cell per point (so that
//! ParaView shows them without a glyph filter) and `POINT_DATA` arrays `velocity` (vector),
//! `kind` (`unsigned_char`), `saturation`, `wetness` (`float`), `mass` (`double`) and `id`
//! (`unsigned_int`, the low 32 bits of the particle id). Every binary block is followed by a
//! newline, as VTK's own writer does.

use std::io::Write;
use std::path::Path;

use super::{write_atomically, FrameView, OutputError};

/// Largest particle count whose `VERTICES` list (2 entries per point) fits 32-bit integers.
const MAX_PARTICLES: usize = (i32::MAX / 2) as usize;

/// Writes `frame` to `path` as a legacy binary VTK `POLYDATA` file (layout in the module doc),
/// replacing an existing file through `path.tmp` and a rename ([`write_atomically`]).
///
/// # Errors
/// [`OutputError::LengthMismatch`] when the frame's slices differ in length,
/// [`OutputError::Format`] when the frame has more than `i32::MAX / 2` particles (the legacy
/// format's cell list uses 32-bit integers), [`OutputError::Io`] naming the file when it cannot be created, written or renamed.
pub fn write_vtk(path: &Path, frame: &FrameView) -> Result<(), OutputError> {
    frame.validate()?;
    let n = frame.len();
    if n > MAX_PARTICLES {
        return Err(OutputError::format(
            path,
            format!("{n} particles exceed the legacy VTK cell list limit of {MAX_PARTICLES}"),
        ));
    }
    write_atomically(path, |out| write_body(out, frame))
}

fn write_body(out: &mut impl Write, frame: &FrameView) -> std::io::Result<()> {
    let n = frame.len();
    writeln!(out, "# vtk DataFile Version 3.0")?;
    writeln!(out, "porous-sph particle frame")?;
    writeln!(out, "BINARY")?;
    writeln!(out, "DATASET POLYDATA")?;
    writeln!(out, "POINTS {n} float")?;
    for p in frame.positions {
        for c in p {
            out.write_all(&c.to_be_bytes())?;
        }
    }
    writeln!(out, "\nVERTICES {n} {}", 2 * n)?;
    for i in 0..n {
        out.write_all(&1i32.to_be_bytes())?;
        // n <= MAX_PARTICLES is checked by the caller.
        out.write_all(&(i as i32).to_be_bytes())?;
    }

    writeln!(out, "\nPOINT_DATA {n}\nVECTORS velocity float")?;
    for v in frame.velocities {
        for c in v {
            out.write_all(&c.to_be_bytes())?;
        }
    }
    writeln!(out, "\nSCALARS kind unsigned_char 1\nLOOKUP_TABLE default")?;
    out.write_all(frame.kinds)?;
    writeln!(out, "\nSCALARS saturation float 1\nLOOKUP_TABLE default")?;
    for s in frame.saturation {
        out.write_all(&s.to_be_bytes())?;
    }
    writeln!(out, "\nSCALARS wetness float 1\nLOOKUP_TABLE default")?;
    for w in frame.wetness {
        out.write_all(&w.to_be_bytes())?;
    }
    writeln!(out, "\nSCALARS mass double 1\nLOOKUP_TABLE default")?;
    for m in frame.mass {
        out.write_all(&m.to_be_bytes())?;
    }
    writeln!(out, "\nSCALARS id unsigned_int 1\nLOOKUP_TABLE default")?;
    for &id in frame.ids {
        // Legacy VTK's 64-bit integer support varies by reader: keep the low 32 bits.
        out.write_all(&(id as u32).to_be_bytes())?;
    }
    writeln!(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::test_util::sample_frame;

    /// A minimal reader of the layout above: splits ASCII lines and binary blocks of known size.
    struct Cursor<'a> {
        bytes: &'a [u8],
        at: usize,
    }

    impl<'a> Cursor<'a> {
        fn line(&mut self) -> &'a str {
            let end = self.bytes[self.at..]
                .iter()
                .position(|&b| b == b'\n')
                .expect("newline")
                + self.at;
            let line = std::str::from_utf8(&self.bytes[self.at..end]).expect("ASCII header");
            self.at = end + 1;
            line
        }

        fn block(&mut self, len: usize) -> &'a [u8] {
            let block = &self.bytes[self.at..self.at + len];
            self.at += len;
            assert_eq!(self.bytes[self.at], b'\n', "newline after binary block");
            self.at += 1;
            block
        }
    }

    fn be_f32(bytes: &[u8]) -> Vec<f32> {
        bytes
            .chunks_exact(4)
            .map(|c| f32::from_be_bytes(c.try_into().unwrap()))
            .collect()
    }

    #[test]
    fn vtk_header_sections_and_size_match_the_layout() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("frame_00000.vtk");
        let n = 1001;
        let frame = sample_frame(n);
        write_vtk(&path, &frame.view()).unwrap();
        let bytes = std::fs::read(&path).unwrap();

        // Size from the layout: ASCII lines plus binary blocks each followed by '\n'.
        let text = [
            "# vtk DataFile Version 3.0\n".to_string(),
            "porous-sph particle frame\n".into(),
            "BINARY\n".into(),
            "DATASET POLYDATA\n".into(),
            format!("POINTS {n} float\n"),
            format!("VERTICES {n} {}\n", 2 * n),
            format!("POINT_DATA {n}\n"),
            "VECTORS velocity float\n".into(),
            "SCALARS kind unsigned_char 1\n".into(),
            "SCALARS saturation float 1\n".into(),
            "SCALARS wetness float 1\n".into(),
            "SCALARS mass double 1\n".into(),
            "SCALARS id unsigned_int 1\n".into(),
            "LOOKUP_TABLE default\n".repeat(5),
        ]
        .concat()
        .len();
        let blocks = [12 * n, 8 * n, 12 * n, n, 4 * n, 4 * n, 8 * n, 4 * n];
        let expected = text + blocks.iter().sum::<usize>() + blocks.len();
        assert_eq!(bytes.len(), expected);

        let mut c = Cursor {
            bytes: &bytes,
            at: 0,
        };
        assert_eq!(c.line(), "# vtk DataFile Version 3.0");
        assert!(
            c.line().len() <= 256,
            "title line is at most 256 characters"
        );
        assert_eq!(c.line(), "BINARY");
        assert_eq!(c.line(), "DATASET POLYDATA");
        assert_eq!(c.line(), format!("POINTS {n} float"));
        let points = be_f32(c.block(12 * n));
        assert_eq!(&points[3..6], &frame.positions[1]);
        assert_eq!(c.line(), format!("VERTICES {n} {}", 2 * n));
        let cells = c.block(8 * n);
        assert_eq!(&cells[8 * 7..8 * 8], &[0, 0, 0, 1, 0, 0, 0, 7]);
        assert_eq!(c.line(), format!("POINT_DATA {n}"));
        assert_eq!(c.line(), "VECTORS velocity float");
        let velocities = be_f32(c.block(12 * n));
        assert_eq!(&velocities[3 * 9..3 * 10], &frame.velocities[9]);
        assert_eq!(c.line(), "SCALARS kind unsigned_char 1");
        assert_eq!(c.line(), "LOOKUP_TABLE default");
        assert_eq!(c.block(n), frame.kinds.as_slice());
        assert_eq!(c.line(), "SCALARS saturation float 1");
        assert_eq!(c.line(), "LOOKUP_TABLE default");
        assert_eq!(be_f32(c.block(4 * n)), frame.saturation);
        assert_eq!(c.line(), "SCALARS wetness float 1");
        assert_eq!(c.line(), "LOOKUP_TABLE default");
        assert_eq!(be_f32(c.block(4 * n)), frame.wetness);
        assert_eq!(c.line(), "SCALARS mass double 1");
        assert_eq!(c.line(), "LOOKUP_TABLE default");
        let mass: Vec<f64> = c
            .block(8 * n)
            .chunks_exact(8)
            .map(|b| f64::from_be_bytes(b.try_into().unwrap()))
            .collect();
        assert_eq!(mass, frame.mass);
        assert_eq!(c.line(), "SCALARS id unsigned_int 1");
        assert_eq!(c.line(), "LOOKUP_TABLE default");
        let ids: Vec<u64> = c
            .block(4 * n)
            .chunks_exact(4)
            .map(|b| u64::from(u32::from_be_bytes(b.try_into().unwrap())))
            .collect();
        assert_eq!(ids, frame.ids);
        assert_eq!(c.at, bytes.len());
    }

    #[test]
    fn vtk_rejects_mismatched_lengths() {
        let dir = tempfile::tempdir().unwrap();
        let mut frame = sample_frame(3);
        frame.kinds.push(0);
        let err = write_vtk(&dir.path().join("bad.vtk"), &frame.view()).unwrap_err();
        assert!(matches!(
            err,
            OutputError::LengthMismatch { field: "kinds", .. }
        ));
    }
}
