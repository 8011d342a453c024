//! The crate's error type: every error names the file it concerns.

use std::path::{Path, PathBuf};

/// A video problem with the file it concerns; displays as one line,
/// `PATH: what went wrong`.
///
/// Match on [`Error::kind`] for the kind of problem.
#[derive(Debug, thiserror::Error)]
#[error("{}: {kind}", path.display())]
pub struct Error {
    path: PathBuf,
    kind: ErrorKind,
}

impl Error {
    /// An error about `path`.
    pub fn new(path: impl Into<PathBuf>, kind: ErrorKind) -> Self {
        Self {
            path: path.into(),
            kind,
        }
    }

    /// The video file the error concerns.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// What went wrong.
    pub fn kind(&self) -> &ErrorKind {
        &self.kind
    }
}

/// What went wrong with a video file (the [`Error`] adds the path).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ErrorKind {
    // ---- checks before FFmpeg sees the file ----
    /// Nothing exists at the path.
    #[error("no such file")]
    NotFound,
    /// The path is a directory.
    #[error("is a directory, not a video file")]
    Directory,
    /// The path is a device, pipe or socket (e.g. `/dev/zero`): never read,
    /// since such a source can block or never end.
    #[error("not a regular file (a device, pipe or socket), not a video file")]
    NotRegularFile,
    /// The file has no bytes.
    #[error("is empty (0 bytes), not a video")]
    Empty,
    /// The file's metadata cannot be read (e.g. permission denied).
    #[error("cannot read: {source}")]
    Io {
        /// The I/O error.
        source: std::io::Error,
    },

    // ---- reading ----
    /// The file is a single still image (PNG, JPEG, TIFF, ...), which FFmpeg
    /// would otherwise open as a one-frame video.
    #[error("is a still image ({format}), not a video")]
    StillImage {
        /// The image format, e.g. `PNG`.
        format: String,
    },
    /// FFmpeg cannot open the file as a container (not a video, or an MP4 cut
    /// short before its index).
    #[error("cannot open video: {reason}")]
    Open {
        /// FFmpeg's reason, with a hint.
        reason: String,
    },
    /// The container has no video stream (e.g. audio only).
    #[error("has no video stream")]
    NoVideoStream,
    /// The video stream's codec cannot be decoded (or its frames converted to grey).
    #[error("cannot decode video: {reason}")]
    Decoder {
        /// Why.
        reason: String,
    },
    /// The stream ended without a single decodable frame.
    #[error("no decodable frame: {reason}")]
    NoFrames {
        /// What was seen instead.
        reason: String,
    },
    /// The frame size changed in the middle of the stream.
    #[error("frame {index} is {}x{}, the stream started at {}x{}", found[0], found[1], expected[0], expected[1])]
    FrameSizeChanged {
        /// Index of the first frame with the new size.
        index: usize,
        /// `[width, height]` of the first frame.
        expected: [usize; 2],
        /// `[width, height]` of the frame at `index`.
        found: [usize; 2],
    },

    // ---- writing ----
    /// Writing the video failed (bad size or frame rate, a frame of the wrong
    /// length, no encoder, an I/O error).
    #[error("cannot write video: {reason}")]
    Write {
        /// Why.
        reason: String,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_is_one_line_starting_with_the_path() {
        let e = Error::new(
            "/data/row A.png",
            ErrorKind::StillImage {
                format: "PNG".into(),
            },
        );
        assert_eq!(
            e.to_string(),
            "/data/row A.png: is a still image (PNG), not a video"
        );
        assert_eq!(e.path(), Path::new("/data/row A.png"));
        let e = Error::new(
            "v.mp4",
            ErrorKind::FrameSizeChanged {
                index: 7,
                expected: [64, 48],
                found: [32, 24],
            },
        );
        assert_eq!(
            e.to_string(),
            "v.mp4: frame 7 is 32x24, the stream started at 64x48"
        );
    }
}
