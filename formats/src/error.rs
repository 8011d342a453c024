//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong reading, validating or writing an interchange file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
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
    /// Writing a file (or its folder) failed.
    #[error("writing {}: {source}", path.display())]
    Write {
        /// The file or folder.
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
}
