//! The H.264 MP4 writer.
//!
//! # Method
//! Frames go to libx264 (or FFmpeg's other H.264 encoder when libx264 is
//! missing) as yuv420p, preset `veryfast`, constant rate factor `crf`, one
//! encoder thread, no B-frames:
//! - [`FrameKind::Grey`]: the grey image in Y, mapped to the limited range
//!   16-235 as cameras record (`16 + round(v * 219 / 255)`), neutral chroma
//!   (128), tagged limited range;
//! - [`FrameKind::GreyFullRange`]: the grey bytes stored unchanged in Y and
//!   tagged full range, so a reader gets exact grey levels back (up to coding
//!   noise);
//! - [`FrameKind::Rgb`]: RGB24 converted to yuv420p by swscale (BT.601,
//!   bilinear chroma subsampling).
//!
//! Why these choices: without B-frames every packet decodes to exactly one
//! frame in order and the MP4 needs no edit list (with B-frames a demuxer can
//! drop the first frame, which would break one truth entry per frame). Every
//! packet gets a duration of one frame, or the track would end at the last
//! frame's start and demuxers would discard that frame. One encoder thread,
//! because libx264's frame threads gave different bitstreams for identical
//! input within one process. The index (`moov`) is moved to the front
//! (`movflags=+faststart`), so a file cut short still opens and decodes up to
//! the damage, as a camera's recording does.

use std::path::{Path, PathBuf};

use ffmpeg::{Dictionary, Packet, Rational, codec, encoder, format, frame};
use ffmpeg_next as ffmpeg;

use crate::error::{Error, ErrorKind};

/// Frames per second of [`Mp4Writer::create`] (the FLIR Vue Pro's NTSC rate,
/// the rate of every rendered flight).
pub const DEFAULT_FPS: u32 = 30;

/// libx264 constant rate factor of [`Mp4Writer::create`] (a camera's own
/// H.264 recording is of about this quality).
pub const DEFAULT_CRF: u8 = 17;

/// libx264's largest constant rate factor; larger values are clamped to it.
pub const MAX_CRF: u8 = 51;

/// What the frames handed to [`Mp4Writer::push`] are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrameKind {
    /// 8-bit grey, `width * height` bytes a frame (stored in the limited
    /// 16-235 range of Y, as cameras record). By default.
    #[default]
    Grey,
    /// 8-bit grey stored unchanged in Y and tagged full range (0-255): exact
    /// grey levels, for the stitcher's sweep tests.
    GreyFullRange,
    /// 8-bit RGB, `3 * width * height` bytes a frame.
    Rgb,
}

impl FrameKind {
    /// Bytes per pixel of the frames handed to [`Mp4Writer::push`].
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            FrameKind::Grey | FrameKind::GreyFullRange => 1,
            FrameKind::Rgb => 3,
        }
    }
}

/// Settings of an [`Mp4Writer`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WriterConfig {
    /// What the frames are; by default [`FrameKind::Grey`].
    pub kind: FrameKind,
    /// libx264 constant rate factor, 0 (lossless) to 51 (lower is better;
    /// larger values are clamped to 51); by default [`DEFAULT_CRF`] (17).
    pub crf: u8,
    /// Frames per second (the stream's time base is `1 / fps`); by default
    /// [`DEFAULT_FPS`] (30).
    pub fps: u32,
}

impl Default for WriterConfig {
    fn default() -> Self {
        Self {
            kind: FrameKind::Grey,
            crf: DEFAULT_CRF,
            fps: DEFAULT_FPS,
        }
    }
}

/// An H.264 MP4 writer (see the [module docs](self) for the encoding).
///
/// # Example
/// ```no_run
/// use orchard_video::{FrameKind, Mp4Writer};
/// let mut w = Mp4Writer::create("out.mp4".as_ref(), 64, 48, FrameKind::Grey)?;
/// w.push(&vec![128u8; 64 * 48])?;
/// let frames = w.finish()?;
/// assert_eq!(frames, 1);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Mp4Writer {
    path: PathBuf,
    octx: format::context::Output,
    enc: encoder::Video,
    frame: frame::Video,
    rgb_frame: Option<frame::Video>,
    scaler: Option<ffmpeg::software::scaling::Context>,
    kind: FrameKind,
    width: u32,
    height: u32,
    index: i64,
    enc_tb: Rational,
    stream_tb: Rational,
}

impl Mp4Writer {
    /// Creates `path` for `width` x `height` frames at [`DEFAULT_FPS`] and
    /// [`DEFAULT_CRF`].
    ///
    /// # Errors
    /// [`ErrorKind::Write`] when the size is odd or zero, or FFmpeg cannot
    /// create the file or open the encoder.
    pub fn create(path: &Path, width: u32, height: u32, kind: FrameKind) -> Result<Self, Error> {
        Self::create_with(
            path,
            width,
            height,
            &WriterConfig {
                kind,
                ..WriterConfig::default()
            },
        )
    }

    /// As [`Mp4Writer::create`] with libx264's constant rate factor `crf`
    /// (0 lossless .. 51; lower is better).
    ///
    /// # Errors
    /// As [`Mp4Writer::create`].
    pub fn create_with_crf(
        path: &Path,
        width: u32,
        height: u32,
        kind: FrameKind,
        crf: u8,
    ) -> Result<Self, Error> {
        Self::create_with(
            path,
            width,
            height,
            &WriterConfig {
                kind,
                crf,
                ..WriterConfig::default()
            },
        )
    }

    /// Creates `path` for `width` x `height` frames with the settings `config`.
    /// The container follows the extension (`.mp4`, `.mov`; others as FFmpeg
    /// knows them).
    ///
    /// # Errors
    /// [`ErrorKind::Write`] when the size is odd or zero (yuv420p needs even
    /// sizes), the frame rate is zero, or FFmpeg cannot create the file or
    /// open the encoder.
    pub fn create_with(
        path: &Path,
        width: u32,
        height: u32,
        config: &WriterConfig,
    ) -> Result<Self, Error> {
        crate::init_ffmpeg();
        let fail = |reason: String| Error::new(path, ErrorKind::Write { reason });
        let err = |e: ffmpeg::Error| fail(e.to_string());
        if width == 0 || height == 0 || !width.is_multiple_of(2) || !height.is_multiple_of(2) {
            return Err(fail(format!(
                "frame size {width}x{height} must be even and non-zero (yuv420p)"
            )));
        }
        let fps = i32::try_from(config.fps)
            .ok()
            .filter(|&f| f > 0)
            .ok_or_else(|| fail(format!("frame rate {} must be positive", config.fps)))?;
        let kind = config.kind;
        let tb = Rational(1, fps);
        let mut octx = format::output(&path).map_err(err)?;
        let global_header = octx.format().flags().contains(format::Flags::GLOBAL_HEADER);
        let codec = encoder::find_by_name("libx264")
            .or_else(|| encoder::find(codec::Id::H264))
            .ok_or_else(|| fail("no H.264 encoder in this FFmpeg".into()))?;
        let mut ost = octx.add_stream(codec).map_err(err)?;
        let mut enc = codec::context::Context::new_with_codec(codec)
            .encoder()
            .video()
            .map_err(err)?;
        enc.set_width(width);
        enc.set_height(height);
        enc.set_format(format::Pixel::YUV420P);
        enc.set_time_base(tb);
        enc.set_frame_rate(Some(Rational(fps, 1)));
        enc.set_color_range(if kind == FrameKind::GreyFullRange {
            ffmpeg::color::Range::JPEG
        } else {
            ffmpeg::color::Range::MPEG
        });
        // No B-frames: one packet, one frame, in order (module docs).
        enc.set_max_b_frames(0);
        if global_header {
            enc.set_flags(codec::Flags::GLOBAL_HEADER);
        }
        let mut opts = Dictionary::new();
        opts.set("preset", "veryfast");
        opts.set("crf", &config.crf.min(MAX_CRF).to_string());
        // One encoder thread: a repeatable bitstream (module docs).
        opts.set("threads", "1");
        let enc = enc.open_with(opts).map_err(err)?;
        ost.set_parameters(&enc);
        ost.set_time_base(tb);
        // The index (moov) at the front: a file cut short still decodes.
        let mut header_opts = Dictionary::new();
        header_opts.set("movflags", "+faststart");
        octx.write_header_with(header_opts).map_err(err)?;
        let stream_tb = octx.stream(0).map(|s| s.time_base()).unwrap_or(tb);
        let mut frame = frame::Video::new(format::Pixel::YUV420P, width, height);
        // Neutral chroma for grey frames.
        for plane in [1, 2] {
            frame.data_mut(plane).fill(128);
        }
        let (rgb_frame, scaler) = match kind {
            FrameKind::Grey | FrameKind::GreyFullRange => (None, None),
            FrameKind::Rgb => (
                Some(frame::Video::new(format::Pixel::RGB24, width, height)),
                Some(
                    ffmpeg::software::scaling::Context::get(
                        format::Pixel::RGB24,
                        width,
                        height,
                        format::Pixel::YUV420P,
                        width,
                        height,
                        ffmpeg::software::scaling::Flags::BILINEAR,
                    )
                    .map_err(err)?,
                ),
            ),
        };
        Ok(Mp4Writer {
            path: path.to_path_buf(),
            octx,
            enc,
            frame,
            rgb_frame,
            scaler,
            kind,
            width,
            height,
            index: 0,
            enc_tb: tb,
            stream_tb,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends one frame (`width * height` grey bytes, or RGB triplets for
    /// [`FrameKind::Rgb`]; rows top to bottom, no padding).
    ///
    /// # Errors
    /// [`ErrorKind::Write`] on a wrong buffer size or an encoder failure.
    pub fn push(&mut self, pixels: &[u8]) -> Result<(), Error> {
        let (w, h) = (self.width as usize, self.height as usize);
        let expected = w * h * self.kind.bytes_per_pixel();
        if pixels.len() != expected {
            return Err(self.write_error(format!(
                "frame has {} bytes, expected {expected} ({w}x{h} {:?})",
                pixels.len(),
                self.kind
            )));
        }
        // A fresh frame each time: the encoder may still hold a reference to
        // the previous one (FFmpeg frames are reference-counted).
        self.frame = frame::Video::new(format::Pixel::YUV420P, self.width, self.height);
        if self.kind != FrameKind::Rgb {
            for plane in [1, 2] {
                self.frame.data_mut(plane).fill(128);
            }
        }
        match (self.kind, &mut self.rgb_frame, &mut self.scaler) {
            (FrameKind::Rgb, Some(rgb), Some(scaler)) => {
                let stride = rgb.stride(0);
                let data = rgb.data_mut(0);
                for (r, src) in pixels.chunks_exact(3 * w).enumerate() {
                    data[r * stride..r * stride + 3 * w].copy_from_slice(src);
                }
                if let Err(e) = scaler.run(rgb, &mut self.frame) {
                    return Err(self.write_error(e.to_string()));
                }
            }
            (FrameKind::GreyFullRange, _, _) => {
                let stride = self.frame.stride(0);
                let data = self.frame.data_mut(0);
                for (r, src) in pixels.chunks_exact(w).enumerate() {
                    data[r * stride..r * stride + w].copy_from_slice(src);
                }
            }
            _ => {
                let stride = self.frame.stride(0);
                let data = self.frame.data_mut(0);
                for (r, src) in pixels.chunks_exact(w).enumerate() {
                    // Full-range grey to the limited 16-235 range of Y.
                    for (d, &s) in data[r * stride..r * stride + w].iter_mut().zip(src) {
                        *d = (16 + (u32::from(s) * 219 + 127) / 255) as u8;
                    }
                }
            }
        }
        self.frame.set_pts(Some(self.index));
        self.index += 1;
        if let Err(e) = self.enc.send_frame(&self.frame) {
            return Err(self.write_error(e.to_string()));
        }
        self.drain()
    }

    fn write_error(&self, reason: String) -> Error {
        Error::new(&self.path, ErrorKind::Write { reason })
    }

    /// Writes every packet the encoder has ready.
    fn drain(&mut self) -> Result<(), Error> {
        let mut packet = Packet::empty();
        while self.enc.receive_packet(&mut packet).is_ok() {
            packet.set_stream(0);
            // Without a duration the MP4 track ends at the last frame's start
            // and demuxers discard that frame.
            packet.set_duration(1);
            packet.rescale_ts(self.enc_tb, self.stream_tb);
            if let Err(e) = packet.write_interleaved(&mut self.octx) {
                return Err(self.write_error(e.to_string()));
            }
        }
        Ok(())
    }

    /// Flushes the encoder and closes the file; returns the number of frames written.
    ///
    /// # Errors
    /// [`ErrorKind::Write`] when flushing or writing the trailer fails.
    pub fn finish(mut self) -> Result<u64, Error> {
        if let Err(e) = self.enc.send_eof() {
            return Err(self.write_error(e.to_string()));
        }
        self.drain()?;
        if let Err(e) = self.octx.write_trailer() {
            return Err(self.write_error(e.to_string()));
        }
        Ok(self.index as u64)
    }
}
