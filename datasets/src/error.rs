//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong in `orchard-datasets`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Serialising an output failed.
    #[error("serialising: {message}")]
    Serialize {
        /// The serialiser's message.
        message: String,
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
