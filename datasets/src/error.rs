//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong in `orchard-datasets`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    // ---- formats (manifest, report, truth) ----
    /// The manifest is not valid TOML or has unknown/missing fields (the message names them).
    #[error("manifest: {message}")]
    ManifestSyntax {
        /// The TOML parser's message.
        message: String,
    },
    /// The manifest parses but a value makes no sense.
    #[error("manifest: {message}")]
    InvalidManifest {
        /// What is wrong, naming the row and field.
        message: String,
    },
    /// A JSON input file (report, truth) could not be parsed.
    #[error("{}: {message}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// Serialising an output failed.
    #[error("serialising: {message}")]
    Serialize {
        /// The serialiser's message.
        message: String,
    },
    /// Reading a file failed.
    #[error("reading {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// An error with the file it concerns.
    #[error("{}: {source}", path.display())]
    WithPath {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: Box<Error>,
    },

    // ---- rendering ----
    /// `--scenario` names no built-in scenario.
    #[error("unknown scenario {name:?}; known scenarios: {known}")]
    UnknownScenario {
        /// The name given.
        name: String,
        /// The known names, comma-separated.
        known: String,
    },
    /// A render option makes no sense (the message names it and its value).
    #[error("{message}")]
    InvalidOption {
        /// What is wrong.
        message: String,
    },
    /// Encoding or decoding a video failed.
    #[error("video {}: {message}", path.display())]
    Video {
        /// The video file.
        path: PathBuf,
        /// FFmpeg's message.
        message: String,
    },
    /// Reading or writing a file failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// An interchange file (manifest, report, truth) was invalid or could not be read or written.
    #[error(transparent)]
    Format(#[from] orchard_formats::Error),
}
