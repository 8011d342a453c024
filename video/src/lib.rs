//! The one video reader and the one video writer of the workspace, both on
//! FFmpeg (ffmpeg-next): the pipeline reads row videos with them, the
//! synthetic-flight renderer writes its videos with them.
//!
//! # Brief overview
//! - [`FrameReader`]: a streaming reader of 8-bit grey frames ([`GrayFrame`])
//!   that tolerates damage (a file cut short decodes up to the cut, and
//!   [`FrameReader::warnings`] counts what was lost); [`count_frames`] decodes
//!   a whole file. It refuses, with one line naming the file, what is not a
//!   video: a missing path, a directory, a device or pipe (`/dev/zero`), an
//!   empty file, a still image (PNG/JPEG/TIFF), random bytes.
//! - [`Mp4Writer`]: an H.264 MP4 writer of grey or RGB frames ([`FrameKind`]),
//!   with its constant rate factor and the index at the front of the file.
//! - [`Error`]: every error names the file; [`ErrorKind`] says what is wrong.
//!
//! # Method
//! The reader's checks, probe and damage tolerance are described in
//! [`reader`], the writer's encoding settings (and why) in [`writer`].
//! FFmpeg's own logging is switched off once per process: a library does not
//! print, and every problem reaches the caller as an [`Error`] or a warning.
//!
//! # Example
//! ```no_run
//! use orchard_video::{FrameKind, FrameReader, Mp4Writer};
//! let path = std::path::Path::new("grey.mp4");
//! let mut w = Mp4Writer::create(path, 64, 48, FrameKind::GreyFullRange)?;
//! for k in 0..10u8 {
//!     w.push(&vec![20 * k; 64 * 48])?;
//! }
//! w.finish()?;
//! let mut r = FrameReader::open(path)?;
//! while let Some(frame) = r.next_frame()? {
//!     println!("frame {} at {:.3} s: {}", frame.index, frame.t_s, frame.at(0, 0));
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::sync::Once;

use ffmpeg_next as ffmpeg;

pub mod error;
pub mod reader;
pub mod writer;

pub use error::{Error, ErrorKind};
pub use reader::{
    FrameReader, GrayFrame, Luma, ReaderConfig, RgbFrame, VideoInfo, count_frames, first_frame_rgb,
};
pub use writer::{DEFAULT_CRF, DEFAULT_FPS, FrameKind, MAX_CRF, Mp4Writer, WriterConfig};

static FFMPEG_INIT: Once = Once::new();

/// Initialises FFmpeg once and silences its own logging.
fn init_ffmpeg() {
    FFMPEG_INIT.call_once(|| {
        // `init` only registers devices/network in FFmpeg >= 4; it cannot fail
        // in a way we could act on (a later open reports any real problem).
        let _ = ffmpeg::init();
        ffmpeg::util::log::set_level(ffmpeg::util::log::Level::Quiet);
    });
}

#[cfg(test)]
mod tests;
