//! The crate's error type.

/// Everything that can go wrong in `orchard-pipeline`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    // ---- video, stitching, registration ----

    // ---- classification, reports, inspect ----
    /// The flight manifest, truth or report file could not be read or is invalid.
    #[error("{0}")]
    Format(orchard_datasets::Error),
    /// The panoramas handed to the classifier do not fit together.
    #[error("row {row}: {message}")]
    BadPanoramas {
        /// Row id.
        row: String,
        /// What does not fit.
        message: String,
    },
    /// Encoding a report image failed.
    #[error("encoding {}: {message}", path.display())]
    Image {
        /// The image file.
        path: std::path::PathBuf,
        /// The encoder's message.
        message: String,
    },
    /// Writing the CSV or JSON report failed.
    #[error("writing {}: {message}", path.display())]
    Report {
        /// The report file.
        path: std::path::PathBuf,
        /// What went wrong.
        message: String,
    },
    /// An I/O error with the file it concerns.
    #[error("{}: {source}", path.display())]
    File {
        /// The file or folder.
        path: std::path::PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// `orchard batch` was given a folder without any `*.toml` manifest.
    #[error("{}: no flight manifest (*.toml) found", path.display())]
    NoManifest {
        /// The folder.
        path: std::path::PathBuf,
    },


    /// Reading or writing a file failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}
