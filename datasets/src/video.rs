//! H.264 MP4 writing and reading through ffmpeg-next.
//!
//! Thermal frames are written as yuv420p with the grey image in Y (limited
//! range 16-235, as cameras record) and neutral chroma; RGB frames are
//! converted to yuv420p. [`read_luma`] decodes any video back to 8-bit grey
//! (full range 0-255).

use std::path::{Path, PathBuf};

use ffmpeg::{Dictionary, Packet, Rational, codec, encoder, format, frame, media};
use ffmpeg_next as ffmpeg;

use crate::Error;

/// Frames per second of every rendered video (the Vue Pro's NTSC rate).
pub const FPS: i32 = 30;

fn video_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Video {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn init(path: &Path) -> Result<(), Error> {
    ffmpeg::init().map_err(|e| video_err(path, e))?;
    ffmpeg::log::set_level(ffmpeg::log::Level::Error);
    Ok(())
}

/// What the frames are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameKind {
    /// 8-bit grey, `width * height` bytes a frame (stored in the limited
    /// 16-235 range of Y, as cameras record).
    Grey,
    /// 8-bit grey stored unchanged in Y and tagged full range (0-255): exact
    /// grey levels, for the stitcher's sweep tests.
    GreyFullRange,
    /// 8-bit RGB, `3 * width * height` bytes a frame.
    Rgb,
}

/// libx264 constant rate factor of rendered flights (a camera's own H.264
/// recording is of about this quality).
pub const RENDER_CRF: u8 = 17;

/// An H.264 MP4 writer.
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
    stream_tb: Rational,
}

impl Mp4Writer {
    /// Creates `path` for `width` x `height` frames at [`FPS`], at the
    /// renderer's quality ([`RENDER_CRF`]).
    ///
    /// # Errors
    /// [`Error::Video`] when FFmpeg cannot create the file or open libx264.
    pub fn create(path: &Path, width: u32, height: u32, kind: FrameKind) -> Result<Self, Error> {
        Self::create_with_crf(path, width, height, kind, RENDER_CRF)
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
        init(path)?;
        let err = |e: ffmpeg::Error| video_err(path, e);
        let mut octx = format::output(&path).map_err(err)?;
        let global_header = octx.format().flags().contains(format::Flags::GLOBAL_HEADER);
        let codec = encoder::find_by_name("libx264")
            .or_else(|| encoder::find(codec::Id::H264))
            .ok_or_else(|| video_err(path, "no H.264 encoder in this FFmpeg"))?;
        let mut ost = octx.add_stream(codec).map_err(err)?;
        let mut enc = codec::context::Context::new_with_codec(codec)
            .encoder()
            .video()
            .map_err(err)?;
        enc.set_width(width);
        enc.set_height(height);
        enc.set_format(format::Pixel::YUV420P);
        enc.set_time_base(Rational(1, FPS));
        enc.set_frame_rate(Some(Rational(FPS, 1)));
        enc.set_color_range(if kind == FrameKind::GreyFullRange {
            ffmpeg::color::Range::JPEG
        } else {
            ffmpeg::color::Range::MPEG
        });
        // No B-frames: every packet decodes to exactly one frame in order, and
        // the MP4 needs no edit list (with B-frames a demuxer could drop the
        // first frame, breaking the one-truth-entry-per-frame contract).
        enc.set_max_b_frames(0);
        if global_header {
            enc.set_flags(codec::Flags::GLOBAL_HEADER);
        }
        let mut opts = Dictionary::new();
        opts.set("preset", "veryfast");
        opts.set("crf", &crf.min(51).to_string());
        // One encoder thread: libx264's frame threads gave different bitstreams
        // for identical input within one process; the renderer keeps the other
        // core busy anyway.
        opts.set("threads", "1");
        let enc = enc.open_with(opts).map_err(err)?;
        ost.set_parameters(&enc);
        ost.set_time_base(Rational(1, FPS));
        // The index (moov) at the front: a file cut short still opens and
        // decodes up to the damage, as a camera's recording does.
        let mut header_opts = Dictionary::new();
        header_opts.set("movflags", "+faststart");
        octx.write_header_with(header_opts).map_err(err)?;
        let stream_tb = octx
            .stream(0)
            .map(|s| s.time_base())
            .unwrap_or(Rational(1, FPS));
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
            stream_tb,
        })
    }

    /// Appends one frame (`width * height` grey bytes, or RGB triplets for
    /// [`FrameKind::Rgb`]; rows top to bottom).
    ///
    /// # Errors
    /// [`Error::Video`] on a wrong buffer size or an encoder failure.
    pub fn push(&mut self, pixels: &[u8]) -> Result<(), Error> {
        let (w, h) = (self.width as usize, self.height as usize);
        let bpp = match self.kind {
            FrameKind::Grey | FrameKind::GreyFullRange => 1,
            FrameKind::Rgb => 3,
        };
        if pixels.len() != w * h * bpp {
            return Err(video_err(
                &self.path,
                format!("frame has {} bytes, expected {}", pixels.len(), w * h * bpp),
            ));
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
                for r in 0..h {
                    data[r * stride..r * stride + 3 * w]
                        .copy_from_slice(&pixels[r * 3 * w..(r + 1) * 3 * w]);
                }
                scaler
                    .run(rgb, &mut self.frame)
                    .map_err(|e| video_err(&self.path, e))?;
            }
            _ if self.kind == FrameKind::GreyFullRange => {
                let stride = self.frame.stride(0);
                let data = self.frame.data_mut(0);
                for r in 0..h {
                    data[r * stride..r * stride + w].copy_from_slice(&pixels[r * w..(r + 1) * w]);
                }
            }
            _ => {
                let stride = self.frame.stride(0);
                let data = self.frame.data_mut(0);
                for r in 0..h {
                    // Full-range grey to the limited 16-235 range of Y.
                    for (d, &s) in data[r * stride..r * stride + w]
                        .iter_mut()
                        .zip(&pixels[r * w..(r + 1) * w])
                    {
                        *d = (16 + (u32::from(s) * 219 + 127) / 255) as u8;
                    }
                }
            }
        }
        self.frame.set_pts(Some(self.index));
        self.index += 1;
        self.enc
            .send_frame(&self.frame)
            .map_err(|e| video_err(&self.path, e))?;
        self.drain()
    }

    fn drain(&mut self) -> Result<(), Error> {
        let mut packet = Packet::empty();
        while self.enc.receive_packet(&mut packet).is_ok() {
            packet.set_stream(0);
            // Without a duration the MP4 track ends at the last frame's start
            // and demuxers discard that frame.
            packet.set_duration(1);
            packet.rescale_ts(Rational(1, FPS), self.stream_tb);
            packet
                .write_interleaved(&mut self.octx)
                .map_err(|e| video_err(&self.path, e))?;
        }
        Ok(())
    }

    /// Flushes the encoder and closes the file; returns the number of frames written.
    ///
    /// # Errors
    /// [`Error::Video`] when flushing or writing the trailer fails.
    pub fn finish(mut self) -> Result<u64, Error> {
        self.enc.send_eof().map_err(|e| video_err(&self.path, e))?;
        self.drain()?;
        self.octx
            .write_trailer()
            .map_err(|e| video_err(&self.path, e))?;
        Ok(self.index as u64)
    }
}

/// What [`read_luma`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoInfo {
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// Frame rate, frames per second.
    pub fps: f64,
    /// Frames decoded.
    pub frames: u64,
}

/// Decodes every frame of `path` to 8-bit full-range grey and hands each to
/// `on_frame(index, width, height, pixels)` (rows top to bottom, no padding).
///
/// # Errors
/// [`Error::Video`] when the file cannot be opened or decoded.
pub fn read_luma(
    path: &Path,
    mut on_frame: impl FnMut(u64, u32, u32, &[u8]),
) -> Result<VideoInfo, Error> {
    init(path)?;
    let err = |e: ffmpeg::Error| video_err(path, e);
    let mut ictx = format::input(&path).map_err(err)?;
    let stream = ictx
        .streams()
        .best(media::Type::Video)
        .ok_or_else(|| video_err(path, "no video stream"))?;
    let index = stream.index();
    // The nominal rate (ffprobe's r_frame_rate); the average rate of a short
    // clip is skewed by the last frame's duration.
    let rate = stream.rate();
    let fps = if rate.denominator() != 0 {
        f64::from(rate.numerator()) / f64::from(rate.denominator())
    } else {
        0.0
    };
    let mut dec = codec::context::Context::from_parameters(stream.parameters())
        .map_err(err)?
        .decoder()
        .video()
        .map_err(err)?;
    let (w, h) = (dec.width(), dec.height());
    let mut scaler = ffmpeg::software::scaling::Context::get(
        dec.format(),
        w,
        h,
        format::Pixel::GRAY8,
        w,
        h,
        ffmpeg::software::scaling::Flags::POINT,
    )
    .map_err(err)?;
    let mut decoded = frame::Video::empty();
    let mut grey = frame::Video::empty();
    let mut buf = vec![0u8; (w * h) as usize];
    let mut count = 0u64;
    let mut receive = |dec: &mut ffmpeg::decoder::Video, count: &mut u64| -> Result<(), Error> {
        while dec.receive_frame(&mut decoded).is_ok() {
            scaler.run(&decoded, &mut grey).map_err(err)?;
            let stride = grey.stride(0);
            let data = grey.data(0);
            for r in 0..h as usize {
                buf[r * w as usize..(r + 1) * w as usize]
                    .copy_from_slice(&data[r * stride..r * stride + w as usize]);
            }
            on_frame(*count, w, h, &buf);
            *count += 1;
        }
        Ok(())
    };
    for (s, packet) in ictx.packets() {
        if s.index() == index {
            dec.send_packet(&packet).map_err(err)?;
            receive(&mut dec, &mut count)?;
        }
    }
    dec.send_eof().map_err(err)?;
    receive(&mut dec, &mut count)?;
    Ok(VideoInfo {
        width: w,
        height: h,
        fps,
        frames: count,
    })
}
