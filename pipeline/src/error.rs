//! The crate's error type.

/// Everything that can go wrong in `orchard-pipeline`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    // ---- video, stitching, registration ----
    /// A video file could not be opened as a container.
    #[error("cannot open video {}: {reason}", path.display())]
    VideoOpen {
        /// The video.
        path: std::path::PathBuf,
        /// FFmpeg's reason.
        reason: String,
    },
    /// The file has no video stream.
    #[error("{} has no video stream", path.display())]
    NoVideoStream {
        /// The file.
        path: std::path::PathBuf,
    },
    /// The video stream's codec cannot be decoded.
    #[error("cannot decode video {}: {reason}", path.display())]
    VideoDecoder {
        /// The video.
        path: std::path::PathBuf,
        /// Why.
        reason: String,
    },
    /// The stream ended without a single decodable frame.
    #[error("video {} has no decodable frame: {reason}", path.display())]
    NoFrames {
        /// The video.
        path: std::path::PathBuf,
        /// What was seen instead.
        reason: String,
    },
    /// The frame size changed in the middle of a stream.
    #[error("video {}: frame {index} is {}x{}, the stream started at {}x{}", path.display(), found[0], found[1], expected[0], expected[1])]
    FrameSizeChanged {
        /// The video.
        path: std::path::PathBuf,
        /// Index of the first frame with the new size.
        index: usize,
        /// `[width, height]` of the first frame.
        expected: [usize; 2],
        /// `[width, height]` of the frame at `index`.
        found: [usize; 2],
    },
    /// Writing a video failed.
    #[error("cannot write video {}: {reason}", path.display())]
    VideoWrite {
        /// The video.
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
