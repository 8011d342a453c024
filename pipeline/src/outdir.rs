//! Whole-folder atomic output: a report folder appears complete or not at all.
//!
//! # Method
//! [`check_out_dir`] runs before any work: `--out` must be a folder that can be
//! created and written, and when it exists it must be empty or an earlier
//! `orchard` output (it holds [`MARKER`]); anything else is refused, so a rerun
//! never deletes a user's own files. [`Staging::new`] then makes a hidden
//! sibling folder (`.<name>.partial-<pid>`) on the same file system; everything
//! is written there; [`Staging::publish`] renames the old output aside, renames
//! the staging folder into place and deletes the old one. A reader sees the old
//! complete set, briefly nothing, or the new complete set: never a mix, and no
//! stale file from an earlier run survives. A staging folder that is dropped
//! unpublished (an error) is removed; [`remove_all_staging`] removes the ones
//! still open, for a SIGINT/SIGTERM handler; hidden siblings of processes that
//! are gone (SIGKILL) are removed by the next [`Staging::new`].

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::Error;

/// The file that marks a folder as `orchard` output (written last, inside the
/// staging folder, before it is published).
pub const MARKER: &str = ".orchard-output";

/// Staging folders currently open in this process (for the signal handler).
static OPEN: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::File {
        path: path.to_path_buf(),
        source,
    }
}

fn bad_out(path: &Path, message: &str) -> Error {
    Error::OutputFolder {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

/// Checks, before any work, that `out` can receive an output set.
///
/// # Errors
/// [`Error::OutputFolder`] when `out` is a file, an existing folder that is
/// neither empty nor an earlier `orchard` output, or when its parent cannot be
/// created or written.
pub fn check_out_dir(out: &Path) -> Result<(), Error> {
    if out.exists() && !out.is_dir() {
        return Err(bad_out(out, "exists and is not a folder"));
    }
    if out.is_dir() {
        let mut entries = std::fs::read_dir(out).map_err(io_err(out))?;
        let empty = entries.next().is_none();
        if !empty && !out.join(MARKER).is_file() {
            return Err(bad_out(
                out,
                "exists and is not an orchard output folder (it has other files); \
                 choose a new or empty folder",
            ));
        }
    }
    let parent = parent_of(out);
    std::fs::create_dir_all(&parent).map_err(|e| {
        bad_out(
            out,
            &format!(
                "its parent folder {} cannot be created: {e}",
                parent.display()
            ),
        )
    })?;
    // A probe file proves the parent is writable (permissions, read-only mounts).
    let probe = parent.join(format!(".orchard-probe-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| {
        bad_out(
            out,
            &format!(
                "its parent folder {} is not writable: {e}",
                parent.display()
            ),
        )
    })?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

fn parent_of(out: &Path) -> PathBuf {
    match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

fn sibling(out: &Path, tag: &str) -> PathBuf {
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    parent_of(out).join(format!(".{name}.{tag}-{}", std::process::id()))
}

/// Removes the hidden siblings of `out` (`.<name>.partial-<pid>`,
/// `.<name>.old-<pid>`) left by processes that are gone (killed with
/// SIGKILL, or a signal that came while a file was being written), so that
/// a rerun leaves nothing stale beside the output either. A process counts
/// as gone when `/proc/<pid>` does not exist; where there is no `/proc`,
/// nothing is removed. Best effort: a sibling that cannot be removed stays
/// hidden and is never read.
fn remove_dead_siblings(out: &Path) {
    let Some(name) = out.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return;
    };
    let proc_fs = Path::new("/proc/self");
    if !proc_fs.exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(parent_of(out)) else {
        return;
    };
    for e in entries.flatten() {
        let file = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = file.strip_prefix(&format!(".{name}.")) else {
            continue;
        };
        let pid = rest
            .strip_prefix("partial-")
            .or_else(|| rest.strip_prefix("old-"))
            .and_then(|p| p.parse::<u32>().ok());
        if let Some(pid) = pid
            && pid != std::process::id()
            && !Path::new(&format!("/proc/{pid}")).exists()
        {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// A hidden staging folder beside the final output folder.
#[derive(Debug)]
pub struct Staging {
    out: PathBuf,
    dir: PathBuf,
    published: bool,
}

impl Staging {
    /// Creates the staging folder for `out` (removing a leftover of this
    /// process id).
    ///
    /// # Errors
    /// [`Error::File`] when the folder cannot be created.
    pub fn new(out: &Path) -> Result<Self, Error> {
        remove_dead_siblings(out);
        let dir = sibling(out, "partial");
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(io_err(&dir))?;
        }
        std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
        if let Ok(mut open) = OPEN.lock() {
            open.push(dir.clone());
        }
        Ok(Self {
            out: out.to_path_buf(),
            dir,
            published: false,
        })
    }

    /// Where to write the outputs.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Moves the complete set into place (see the module docs).
    ///
    /// # Errors
    /// [`Error::File`] when a rename or the removal of the old set fails; the
    /// old set is restored when the new one could not be moved in.
    pub fn publish(mut self) -> Result<(), Error> {
        let marker = self.dir.join(MARKER);
        std::fs::write(&marker, b"orchard output folder\n").map_err(io_err(&marker))?;
        let old = sibling(&self.out, "old");
        let had_old = self.out.exists();
        if had_old {
            if old.exists() {
                std::fs::remove_dir_all(&old).map_err(io_err(&old))?;
            }
            std::fs::rename(&self.out, &old).map_err(io_err(&self.out))?;
        }
        if let Err(source) = std::fs::rename(&self.dir, &self.out) {
            if had_old {
                let _ = std::fs::rename(&old, &self.out);
            }
            return Err(Error::File {
                path: self.out.clone(),
                source,
            });
        }
        self.published = true;
        forget(&self.dir);
        if had_old {
            std::fs::remove_dir_all(&old).map_err(io_err(&old))?;
        }
        Ok(())
    }
}

fn forget(dir: &Path) {
    if let Ok(mut open) = OPEN.lock() {
        open.retain(|d| d != dir);
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.published {
            let _ = std::fs::remove_dir_all(&self.dir);
            forget(&self.dir);
        }
    }
}

/// Removes every staging folder this process still has open (call it from a
/// SIGINT/SIGTERM handler before exiting).
pub fn remove_all_staging() {
    let dirs: Vec<PathBuf> = match OPEN.lock() {
        Ok(mut open) => std::mem::take(&mut *open),
        Err(_) => return,
    };
    for d in dirs {
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn publish_replaces_the_whole_set() -> Result<(), Box<dyn std::error::Error>> {
        let tmp = tempfile::tempdir()?;
        let out = tmp.path().join("report");
        check_out_dir(&out)?;
        let s = Staging::new(&out)?;
        std::fs::write(s.path().join("a.txt"), "1")?;
        std::fs::write(s.path().join("stale.txt"), "old")?;
        s.publish()?;
        assert_eq!(std::fs::read_to_string(out.join("a.txt"))?, "1");
        // A rerun: the stale file of the first run must not survive.
        check_out_dir(&out)?;
        let s = Staging::new(&out)?;
        std::fs::write(s.path().join("a.txt"), "2")?;
        s.publish()?;
        assert_eq!(std::fs::read_to_string(out.join("a.txt"))?, "2");
        assert!(!out.join("stale.txt").exists());
        // Nothing hidden is left beside it.
        let leftovers: Vec<_> = std::fs::read_dir(tmp.path())?
            .filter_map(Result::ok)
            .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
        Ok(())
    }

    #[test]
    fn an_unpublished_staging_folder_disappears() -> Result<(), Box<dyn std::error::Error>> {
        let tmp = tempfile::tempdir()?;
        let out = tmp.path().join("report");
        let dir = {
            let s = Staging::new(&out)?;
            std::fs::write(s.path().join("half.txt"), "x")?;
            s.path().to_path_buf()
        };
        assert!(!dir.exists() && !out.exists());
        let s = Staging::new(&out)?;
        let p = s.path().to_path_buf();
        remove_all_staging();
        assert!(!p.exists());
        drop(s);
        Ok(())
    }

    #[test]
    fn leftovers_of_dead_processes_are_removed() -> Result<(), Box<dyn std::error::Error>> {
        let tmp = tempfile::tempdir()?;
        let out = tmp.path().join("report");
        // pid 0 is never a process with a /proc entry; our parent is alive.
        let dead = tmp.path().join(".report.partial-0");
        let old = tmp.path().join(".report.old-0");
        let alive = tmp.path().join(format!(
            ".report.partial-{}",
            std::os::unix::process::parent_id()
        ));
        let other = tmp.path().join(".other.partial-0");
        for d in [&dead, &old, &alive, &other] {
            std::fs::create_dir(d)?;
        }
        let s = Staging::new(&out)?;
        s.publish()?;
        if Path::new("/proc/self").exists() {
            assert!(!dead.exists() && !old.exists());
        }
        assert!(alive.exists() && other.exists());
        Ok(())
    }

    #[test]
    fn foreign_or_file_outputs_are_refused() -> Result<(), Box<dyn std::error::Error>> {
        let tmp = tempfile::tempdir()?;
        let file = tmp.path().join("f");
        std::fs::write(&file, "x")?;
        let e = check_out_dir(&file).expect_err("a file is no folder");
        assert!(e.to_string().contains("not a folder"), "{e}");
        let mine = tmp.path().join("mine");
        std::fs::create_dir(&mine)?;
        std::fs::write(mine.join("thesis.tex"), "precious")?;
        let e = check_out_dir(&mine).expect_err("a user's folder is not overwritten");
        assert!(e.to_string().contains("not an orchard output"), "{e}");
        assert!(mine.join("thesis.tex").exists());
        Ok(())
    }
}
