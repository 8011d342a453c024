//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong in `orchard-camera`.
///
/// Every variant that concerns a file names it, so a message printed on its
/// own ("`A/DJI_0001.JPG`: truncated ...") tells the user which input is bad.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The file ends before a structure it announces (a JPEG segment, a FLIR
    /// record, the raw thermal image) is complete.
    #[error("{}: truncated file: {what}", path.display())]
    Truncated {
        /// The file.
        path: PathBuf,
        /// What is cut off.
        what: String,
    },
    /// A JPEG that carries no radiometric data (no FLIR FFF segments, no DJI
    /// thermal segments): an ordinary photo or a screenshot of a palette.
    #[error("{}: not a radiometric image: {reason}", path.display())]
    NotRadiometric {
        /// The file.
        path: PathBuf,
        /// What was looked for and not found.
        reason: String,
    },
    /// The file is of a kind or layout this crate does not read.
    #[error("{}: unsupported format: {reason}", path.display())]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// What is not supported.
        reason: String,
    },
    /// The file's structure is invalid (a bad header, an impossible size).
    #[error("{}: invalid {what}: {reason}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The structure, e.g. "FLIR FFF header".
        what: &'static str,
        /// Why it is invalid.
        reason: String,
    },
    /// A telemetry file holds no usable record (an empty or foreign `.SRT`).
    #[error("{}: no telemetry: {reason}", path.display())]
    NoTelemetry {
        /// The file.
        path: PathBuf,
        /// Why no record came out.
        reason: String,
    },
    /// An image could not be decoded by the TIFF/PNG/JPEG decoder.
    #[error("{}: cannot decode {format}: {message}", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// The container format.
        format: &'static str,
        /// The decoder's message.
        message: String,
    },
    /// A colour frame whose colours do not follow any known palette.
    #[error("unknown colour palette: {reason}")]
    UnknownPalette {
        /// What was measured (best palette and its colour error).
        reason: String,
    },
    /// A still-folder spec (glob or `%0Nd` pattern) is malformed or matches nothing.
    #[error("{spec}: {reason}")]
    BadStillSpec {
        /// The spec as given.
        spec: String,
        /// What is wrong.
        reason: String,
    },
}

impl Error {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        Error::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}
