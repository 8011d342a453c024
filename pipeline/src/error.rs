//! The crate's error type.

/// Everything that can go wrong in `orchard-pipeline`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    // ---- video, stitching, registration ----
    /// A video could not be opened, decoded or written (the message names the
    /// file: a missing path, a directory or device, a still image, a damaged
    /// file, no decodable frame, a frame size change, an encoder failure).
    #[error(transparent)]
    Video(#[from] orchard_video::Error),
    /// A still (R-JPEG, TIFF, PNG) or a still spec could not be read (the
    /// message names the file: truncated, not radiometric, a gap in a sequence, ...).
    #[error(transparent)]
    Camera(#[from] orchard_camera::Error),
    /// The stills or frames of a run cannot be used together, or their
    /// palette is unknown or not the one expected.
    #[error("{}: {reason}", path.display())]
    BadInput {
        /// The file or spec.
        path: std::path::PathBuf,
        /// Why.
        reason: String,
    },
    /// The video cannot be stitched with the given settings.
    #[error("video {}: {reason}", path.display())]
    BadVideo {
        /// The video.
        path: std::path::PathBuf,
        /// Why (e.g. too small, a resolution the configuration rejects).
        reason: String,
    },
    /// The frames of a run cannot be chained into one panorama (no overlap
    /// found between them: unrelated frames, a scene cut, a gap in the
    /// shots); no panorama is written.
    #[error("{}: frames {from_frame} and {to_frame} cannot be chained: {reason}", path.display())]
    CannotChain {
        /// The video or still spec.
        path: std::path::PathBuf,
        /// The last frame before the break (index among the decoded frames).
        from_frame: usize,
        /// The first frame after it.
        to_frame: usize,
        /// What was measured, and why the run is refused.
        reason: String,
    },
    /// A stitching or registration setting is out of range.
    #[error("invalid setting {name}: {reason}")]
    InvalidConfig {
        /// The setting.
        name: &'static str,
        /// Why it is invalid.
        reason: String,
    },
    /// Two panoramas could not be registered.
    #[error("registration failed: {reason}")]
    Registration {
        /// Why.
        reason: String,
    },
    /// An OpenCV call failed.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
    /// Writing an image failed.
    #[error("cannot write image {}: {reason}", path.display())]
    ImageWrite {
        /// The image.
        path: std::path::PathBuf,
        /// Why.
        reason: String,
    },
    /// Serialising JSON failed.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),

    // ---- classification, reports, inspect ----
    /// The flight manifest, truth or report file could not be read or is invalid.
    #[error("{0}")]
    Format(orchard_formats::Error),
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
    /// The output folder cannot take the outputs (checked before any work).
    #[error("--out {}: {message}", path.display())]
    OutputFolder {
        /// The folder.
        path: std::path::PathBuf,
        /// What is wrong with it.
        message: String,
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

    // ---- batch (sharding, resume, merge) ----
    /// A `--shard I/N` that is not `0 <= I < N`.
    #[error("invalid shard {spec:?}: {reason}")]
    InvalidShard {
        /// The shard as given.
        spec: String,
        /// What is wrong with it.
        reason: String,
    },
    /// `orchard batch merge` on a folder where no batch ran (no `plan.json`).
    #[error("{}: no batch plan; run `orchard batch INPUTS... --out DIR` (or its shards) first", path.display())]
    NoPlan {
        /// The plan file that is missing.
        path: std::path::PathBuf,
    },
    /// A batch file (plan, status) is not valid.
    #[error("{}: {message}", path.display())]
    Batch {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// Test support: the sweep renderer (`orchard_datasets::synth`, a
/// dev-dependency) reports its own errors.
#[cfg(test)]
impl From<orchard_datasets::Error> for Error {
    fn from(e: orchard_datasets::Error) -> Self {
        Error::InvalidConfig {
            name: "test sweep",
            reason: e.to_string(),
        }
    }
}
