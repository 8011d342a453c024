//! Atomic file output: the one helper every crate uses to write a file a reader
//! may open at any moment (a report, a panorama, a manifest).
//!
//! # Method
//! The bytes go to a hidden temporary file in the destination's folder (same
//! file system, so the rename is atomic on POSIX), are flushed to disk, and the
//! temporary file is renamed over the destination. A reader sees the old file
//! or the new one, never half of one; on failure the temporary file is removed.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::Error;

/// Writes `bytes` to `path` atomically (temporary sibling + rename), creating
/// the parent folder when needed.
///
/// ```
/// let dir = tempfile::tempdir()?;
/// let p = dir.path().join("sub").join("a.txt");
/// orchard_formats::write_atomic(&p, b"hello")?;
/// assert_eq!(std::fs::read(&p)?, b"hello");
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # Errors
/// [`Error::Write`] naming the folder or file when creating the folder,
/// writing, syncing or renaming fails.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let werr = |p: &Path| {
        let p: PathBuf = p.to_path_buf();
        move |source| Error::Write { path: p, source }
    };
    std::fs::create_dir_all(dir).map_err(werr(dir))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    })();
    if let Err(source) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::Write { path: tmp, source });
    }
    std::fs::rename(&tmp, path).map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        Error::Write {
            path: path.to_path_buf(),
            source,
        }
    })
}
