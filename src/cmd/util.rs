//! Small helpers shared by the subcommands: JSON printing, atomic file writes,
//! progress bars.

#![allow(dead_code)] // not every feature combination uses every helper

use std::io::Write;
use std::path::Path;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

/// Exit code of a run that completed but where some rows or flights failed or
/// are missing (`inspect`, `batch`, `batch merge`): the outputs are written and
/// the failures named on stderr. 1 is an error that stopped the run, 2 a usage
/// error (clap's own code).
pub const EXIT_SOME_FAILED: u8 = 3;

/// Whether `a` and `b` name the same existing file: the same device and inode
/// on Unix (so `./x`, `dir/../x`, a symlink or a hard link to `x` are caught),
/// elsewhere the same canonical path. A path that does not exist is no file.
pub fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (std::fs::metadata(a), std::fs::metadata(b)) {
            (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        match (a.canonicalize(), b.canonicalize()) {
            (Ok(x), Ok(y)) => x == y,
            _ => false,
        }
    }
}

/// Prints one JSON object on stdout (the `--json` contract of FORMATS.md section 5).
pub fn print_json<T: serde::Serialize>(value: &T) -> anyhow::Result<()> {
    let s = serde_json::to_string_pretty(value).context("serialising JSON output")?;
    let mut out = std::io::stdout().lock();
    writeln!(out, "{s}").context("writing to stdout")?;
    Ok(())
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder,
/// then a rename, so a reader never sees a half-written file
/// ([`orchard_formats::write_atomic`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    orchard_formats::write_atomic(path, bytes)?;
    Ok(())
}

/// Makes the process behave as a Unix filter and never leave half-written output:
/// a closed stdout (`orchard ... | head`) ends the program quietly (SIGPIPE back
/// to its default action; Rust ignores it, which would turn every later print
/// into a panic), and SIGINT/SIGTERM remove the hidden staging folders of
/// unfinished output sets before exiting with 130.
pub fn install_signal_handlers() {
    #[cfg(unix)]
    #[allow(unsafe_code)]
    // SAFETY: `signal` with SIG_DFL installs no Rust code as a handler; it is
    // called once, at start-up, before any thread is spawned.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    #[cfg(feature = "vision")]
    let cleanup = orchard_pipeline::outdir::remove_all_staging;
    #[cfg(not(feature = "vision"))]
    let cleanup = || {};
    // A second handler cannot be installed only if one is already there; then
    // the default action (exit) applies, and staging folders stay hidden.
    let _ = ctrlc::set_handler(move || {
        cleanup();
        eprintln!("interrupted: unfinished outputs removed");
        std::process::exit(130);
    });
}

/// An indicatif bar as the libraries' [`orchard_common::Progress`]: each update
/// sets the bar's length (when known, i.e. non-zero, and changed) and position;
/// the bar is cleared when this drops.
pub struct BarProgress(pub ProgressBar);

impl orchard_common::Progress for BarProgress {
    fn update(&self, done: u64, total: u64) {
        if total > 0 && self.0.length() != Some(total) {
            self.0.set_length(total);
        }
        self.0.set_position(done);
    }
}

impl Drop for BarProgress {
    fn drop(&mut self) {
        self.0.finish_and_clear();
    }
}

/// A progress bar over `len` items with a message; hidden when stderr is not a terminal
/// is indicatif's own behaviour.
pub fn progress_bar(len: u64, msg: impl Into<String>) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{msg:>14} [{bar:40.cyan/blue}] {pos}/{len} ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb.set_message(msg.into());
    pb
}
