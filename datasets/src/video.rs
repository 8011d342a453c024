//! The renderer's videos: the workspace's one H.264 MP4 writer and one reader
//! (`orchard-video`), re-exported so `crate::video::Mp4Writer` keeps its path.
//!
//! # Method
//! Thermal frames are written with [`FrameKind::Grey`] (the grey image in Y,
//! limited range 16-235 as cameras record, neutral chroma), sweep videos with
//! [`FrameKind::GreyFullRange`], the visible-light pass with [`FrameKind::Rgb`];
//! all at [`FPS`] and libx264 CRF [`RENDER_CRF`] unless said otherwise, no
//! B-frames, the index at the front. [`FrameReader`] reads them back;
//! with [`Luma::FullRange`] it returns full-range grey (0-255) as the renderer
//! produced it. Video errors become [`Error::Video`] with the file and FFmpeg's
//! message.

pub use orchard_video::{
    FrameKind, FrameReader, GrayFrame, Luma, Mp4Writer, ReaderConfig, VideoInfo, WriterConfig,
    count_frames,
};

use crate::Error;

/// Frames per second of every rendered video (the Vue Pro's NTSC rate).
pub const FPS: u32 = orchard_video::DEFAULT_FPS;

/// libx264 constant rate factor of rendered flights (a camera's own H.264
/// recording is of about this quality).
pub const RENDER_CRF: u8 = orchard_video::DEFAULT_CRF;

impl From<orchard_video::Error> for Error {
    fn from(e: orchard_video::Error) -> Self {
        Error::Video {
            path: e.path().to_path_buf(),
            message: e.kind().to_string(),
        }
    }
}
