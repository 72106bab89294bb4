//! Whole-file writes that a kill cannot truncate.
//!
//! [`write_atomically`] writes `NAME.tmp` beside the target ([`tmp_path`]), flushes it and
//! renames it onto `NAME`. A rename within one directory replaces the target in one step, so a
//! reader (or a run killed at any instant) sees either the previous file, no file, or the
//! complete new one, never a truncated frame; a kill can at worst leave a `NAME.tmp` behind,
//! which the next `porous-sph run --overwrite` clears. On a write error the temporary file is
//! removed and the error names it.
//!
//! The file is not `fsync`ed before the rename: this protects against a killed process, which
//! is what a run meets (Ctrl-C, `kill`, a job scheduler's time limit), not against a power
//! loss, which would cost a disk flush per frame.

use std::ffi::OsString;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::OutputError;

/// Suffix of the temporary file a frame is written to before it is renamed into place.
pub const TMP_SUFFIX: &str = ".tmp";

/// Buffer size of the writer handed to the closure of [`write_atomically`], in bytes.
const BUFFER_BYTES: usize = 1 << 16;

/// The temporary name of `path`: the same folder and file name with [`TMP_SUFFIX`] appended.
///
/// ```
/// use porous_sph_io::output::tmp_path;
/// use std::path::Path;
/// assert_eq!(tmp_path(Path::new("out/frames/frame_00001.ply")), Path::new("out/frames/frame_00001.ply.tmp"));
/// ```
pub fn tmp_path(path: &Path) -> PathBuf {
    let mut name = OsString::from(path.as_os_str());
    name.push(TMP_SUFFIX);
    PathBuf::from(name)
}

/// Writes a file through its temporary name: creates [`tmp_path`]`(path)`, hands a buffered
/// writer to `write`, flushes and closes it, then renames it onto `path` (replacing an existing
/// file). The folder must exist.
///
/// # Errors
/// [`OutputError::Io`] naming the temporary file and what was being done when creating or
/// writing it fails (the temporary file is removed), or naming `path` when the rename fails.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<(), OutputError> {
    let tmp = tmp_path(path);
    let result = write_then_rename(path, &tmp, write);
    if result.is_err() {
        // Best effort: the error already names the file; a leftover would be cleared by the
        // next `--overwrite`.
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn write_then_rename(
    path: &Path,
    tmp: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<(), OutputError> {
    let file = File::create(tmp).map_err(|e| OutputError::io(tmp, "creating", e))?;
    let mut out = BufWriter::with_capacity(BUFFER_BYTES, file);
    write(&mut out)
        .and_then(|()| out.flush())
        .map_err(|e| OutputError::io(tmp, "writing", e))?;
    drop(out);
    std::fs::rename(tmp, path).map_err(|e| {
        OutputError::io(
            path,
            format!(
                "renaming {} onto",
                tmp.file_name().map_or_else(
                    || tmp.display().to_string(),
                    |n| n.to_string_lossy().into_owned()
                )
            ),
            e,
        )
    })
}

/// Writes `bytes` to `path` with [`write_atomically`].
///
/// # Errors
/// As [`write_atomically`].
pub fn write_bytes_atomically(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    write_atomically(path, |out| out.write_all(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_the_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.bin");
        std::fs::write(&path, b"old").unwrap();
        write_bytes_atomically(&path, b"new contents").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new contents");
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![OsString::from("a.bin")]);
    }

    #[test]
    fn failed_write_keeps_the_old_file_removes_the_temporary_and_names_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("frame.ply");
        std::fs::write(&path, b"complete old frame").unwrap();
        let err = write_atomically(&path, |out| {
            out.write_all(b"half a fr")?;
            Err(std::io::Error::other("disk full"))
        })
        .unwrap_err();
        let message = err.to_string();
        assert!(message.contains("writing"), "{message}");
        assert!(message.contains("frame.ply.tmp"), "{message}");
        assert!(message.contains("disk full"), "{message}");
        assert_eq!(std::fs::read(&path).unwrap(), b"complete old frame");
        assert!(!tmp_path(&path).exists());
    }

    #[test]
    fn missing_folder_is_an_error_naming_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("no_such_folder").join("frame.ply");
        let message = write_bytes_atomically(&path, b"x").unwrap_err().to_string();
        assert!(message.contains("creating"), "{message}");
        assert!(message.contains("no_such_folder"), "{message}");
    }
}
