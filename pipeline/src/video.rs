//! Frame extraction: the workspace's one video reader and writer
//! (`orchard-video`), re-exported so `crate::video::FrameReader` keeps its path.
//!
//! # Method
//! [`FrameReader`] streams 8-bit grey frames (the luma plane as stored, never
//! more than one decoded frame held), skips damaged packets, decodes a file cut
//! short up to the damage and then counts the lost frames in
//! [`FrameReader::warnings`]. It refuses what is not a video (a directory, a
//! device such as `/dev/zero`, an empty file, a still image, random bytes) with
//! one line naming the file. [`Mp4Writer`] writes test and bench fixtures.
//! Their errors reach the pipeline as [`crate::Error::Video`].
//!
//! # Example
//! ```no_run
//! use orchard_pipeline::video::FrameReader;
//! let mut reader = FrameReader::open("row.mp4")?;
//! while let Some(frame) = reader.next_frame()? {
//!     let _mean = frame.data.iter().map(|&v| v as f64).sum::<f64>() / frame.data.len() as f64;
//! }
//! for w in reader.warnings() {
//!     eprintln!("warning: {w}");
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub use orchard_video::{
    Error as VideoError, ErrorKind as VideoErrorKind, FrameKind, FrameReader, GrayFrame, Luma,
    Mp4Writer, ReaderConfig, VideoInfo, WriterConfig, count_frames,
};
