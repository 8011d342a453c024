//! Frame extraction with ffmpeg-next: a streaming reader of 8-bit grey frames
//! and a small grey-video writer (test fixtures, benches, synthetic inputs).
//!
//! [`FrameReader`] never holds more than one decoded frame. Damaged packets are
//! skipped; a stream that ends early (a truncated file) decodes up to the damage
//! and [`FrameReader::warnings`] then counts the frames that were lost against
//! the container's frame count.

use std::path::{Path, PathBuf};
use std::sync::Once;

use ffmpeg::format::Pixel;
use ffmpeg::media::Type;
use ffmpeg::software::scaling;
use ffmpeg_next as ffmpeg;

use crate::Error;

/// One decoded frame as 8-bit grey (the luma plane, or the frame converted to
/// `GRAY8` when the pixel format has no 8-bit luma plane).
#[derive(Debug, Clone, PartialEq)]
pub struct GrayFrame {
    /// 0-based index among the decoded frames.
    pub index: usize,
    /// Presentation time since the first frame, seconds.
    pub t_s: f64,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Row-major pixels, `width * height` bytes, no padding.
    pub data: Vec<u8>,
}

impl GrayFrame {
    /// The pixel at column `x`, row `y`.
    ///
    /// # Panics
    /// When `(x, y)` lies outside the frame.
    pub fn at(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.width + x]
    }
}

static FFMPEG_INIT: Once = Once::new();

/// Initialises FFmpeg once and silences its own logging: a library must not
/// print, and every problem FFmpeg reports reaches the caller as an [`Error`]
/// or a warning.
fn init_ffmpeg() {
    FFMPEG_INIT.call_once(|| {
        // `init` only registers devices/network in FFmpeg >= 4; it cannot fail in a way we could act on.
        let _ = ffmpeg::init();
        ffmpeg::util::log::set_level(ffmpeg::util::log::Level::Quiet);
    });
}

/// Pixel formats whose plane 0 is 8-bit luma, copied without conversion.
fn has_8bit_luma_plane(format: Pixel) -> bool {
    matches!(
        format,
        Pixel::GRAY8
            | Pixel::YUV420P
            | Pixel::YUVJ420P
            | Pixel::YUV422P
            | Pixel::YUVJ422P
            | Pixel::YUV444P
            | Pixel::YUVJ444P
            | Pixel::YUV440P
            | Pixel::YUVJ440P
            | Pixel::YUV411P
            | Pixel::YUV410P
            | Pixel::NV12
            | Pixel::NV21
    )
}

/// The most decode errors in a row before the reader gives up on the stream.
const MAX_CONSECUTIVE_DECODE_ERRORS: usize = 64;

/// A streaming reader of grey frames from a video file (MP4/MOV/MKV/AVI; H.264,
/// H.265, MPEG-4, ...; yuv420p, gray, ...).
///
/// # Example
/// ```no_run
/// use orchard_pipeline::video::FrameReader;
/// let mut reader = FrameReader::open("row.mp4")?;
/// println!("{}x{} at {} fps", reader.width(), reader.height(), reader.fps());
/// while let Some(frame) = reader.next_frame()? {
///     let _mean = frame.data.iter().map(|&v| v as f64).sum::<f64>() / frame.data.len() as f64;
/// }
/// for w in reader.warnings() {
///     eprintln!("warning: {w}");
/// }
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct FrameReader {
    path: PathBuf,
    input: ffmpeg::format::context::Input,
    decoder: ffmpeg::decoder::Video,
    stream_index: usize,
    time_base_s: f64,
    fps: f64,
    width: usize,
    height: usize,
    frame_count_hint: Option<u64>,
    scaler: Option<scaling::Context>,
    decoded: ffmpeg::frame::Video,
    first_pts: Option<i64>,
    next_index: usize,
    eof_sent: bool,
    finished: bool,
    read_error: Option<String>,
    bad_packets: usize,
    consecutive_errors: usize,
    warnings: Vec<String>,
}

impl FrameReader {
    /// Opens `path` and prepares the decoder of its best video stream.
    ///
    /// # Errors
    /// [`Error::VideoOpen`] when the file is missing or not a readable container
    /// (e.g. an MP4 truncated before its index), [`Error::NoVideoStream`],
    /// [`Error::VideoDecoder`] when the codec is unsupported.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, Error> {
        init_ffmpeg();
        let path = path.as_ref().to_path_buf();
        if !path.is_file() {
            return Err(Error::VideoOpen {
                path,
                reason: "no such file".into(),
            });
        }
        let input = ffmpeg::format::input(&path).map_err(|e| Error::VideoOpen {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        let stream = input
            .streams()
            .best(Type::Video)
            .ok_or_else(|| Error::NoVideoStream { path: path.clone() })?;
        let stream_index = stream.index();
        let tb = stream.time_base();
        let time_base_s = if tb.denominator() != 0 {
            f64::from(tb.numerator()) / f64::from(tb.denominator())
        } else {
            0.0
        };
        let rate = {
            let avg = stream.avg_frame_rate();
            if avg.numerator() > 0 && avg.denominator() > 0 {
                avg
            } else {
                stream.rate()
            }
        };
        let fps = if rate.numerator() > 0 && rate.denominator() > 0 {
            f64::from(rate.numerator()) / f64::from(rate.denominator())
        } else {
            0.0
        };
        let frame_count_hint = u64::try_from(stream.frames()).ok().filter(|&n| n > 0);
        let context = ffmpeg::codec::context::Context::from_parameters(stream.parameters())
            .map_err(|e| Error::VideoDecoder {
                path: path.clone(),
                reason: e.to_string(),
            })?;
        let decoder = context.decoder().video().map_err(|e| Error::VideoDecoder {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        let (width, height) = (decoder.width() as usize, decoder.height() as usize);
        if width == 0 || height == 0 {
            return Err(Error::VideoDecoder {
                path,
                reason: "the video stream has no frame size".into(),
            });
        }
        Ok(Self {
            path,
            input,
            decoder,
            stream_index,
            time_base_s,
            fps,
            width,
            height,
            frame_count_hint,
            scaler: None,
            decoded: ffmpeg::frame::Video::empty(),
            first_pts: None,
            next_index: 0,
            eof_sent: false,
            finished: false,
            read_error: None,
            bad_packets: 0,
            consecutive_errors: 0,
            warnings: Vec::new(),
        })
    }

    /// The video's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Frame width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Frame height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Frames per second from the container (average rate); 0 when unknown.
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// The number of frames the container announces, when it does (MP4/MOV do).
    pub fn frame_count(&self) -> Option<u64> {
        self.frame_count_hint
    }

    /// Frames decoded so far.
    pub fn frames_decoded(&self) -> usize {
        self.next_index
    }

    /// Problems met so far (skipped packets, frames lost to damage or truncation).
    /// Complete once [`next_frame`](Self::next_frame) has returned `Ok(None)`.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Decodes the next frame, or `Ok(None)` at the end of the stream.
    ///
    /// # Errors
    /// [`Error::NoFrames`] when the stream ends without a single decodable frame;
    /// [`Error::FrameSizeChanged`] when the frame size changes mid-stream.
    pub fn next_frame(&mut self) -> Result<Option<GrayFrame>, Error> {
        let mut frame = GrayFrame {
            index: 0,
            t_s: 0.0,
            width: self.width,
            height: self.height,
            data: Vec::new(),
        };
        if self.next_frame_into(&mut frame)? {
            Ok(Some(frame))
        } else {
            Ok(None)
        }
    }

    /// Decodes the next frame into `frame`, reusing its buffer; `Ok(false)` at
    /// the end of the stream. See [`next_frame`](Self::next_frame).
    ///
    /// # Errors
    /// As [`next_frame`](Self::next_frame).
    pub fn next_frame_into(&mut self, frame: &mut GrayFrame) -> Result<bool, Error> {
        if self.finished {
            return Ok(false);
        }
        loop {
            // Drain the decoder first.
            match self.decoder.receive_frame(&mut self.decoded) {
                Ok(()) => {
                    self.consecutive_errors = 0;
                    self.convert(frame)?;
                    return Ok(true);
                }
                Err(ffmpeg::Error::Eof) => {
                    self.finish()?;
                    return Ok(false);
                }
                Err(ffmpeg::Error::Other { errno }) if errno == ffmpeg::util::error::EAGAIN => {}
                Err(_) => {
                    // A frame the decoder could not reconstruct.
                    self.bad_packets += 1;
                    self.consecutive_errors += 1;
                    if self.consecutive_errors > MAX_CONSECUTIVE_DECODE_ERRORS {
                        self.finish()?;
                        return Ok(false);
                    }
                }
            }
            if self.eof_sent {
                // receive_frame returned EAGAIN after EOF: nothing more will come.
                self.finish()?;
                return Ok(false);
            }
            self.feed()?;
        }
    }

    /// Reads packets until one of our stream reaches the decoder, or sends EOF.
    fn feed(&mut self) -> Result<(), Error> {
        loop {
            let mut packet = ffmpeg::Packet::empty();
            match packet.read(&mut self.input) {
                Ok(()) => {
                    if packet.stream() != self.stream_index {
                        continue;
                    }
                    match self.decoder.send_packet(&packet) {
                        Ok(()) => return Ok(()),
                        Err(ffmpeg::Error::Other { errno })
                            if errno == ffmpeg::util::error::EAGAIN =>
                        {
                            return Ok(());
                        }
                        Err(_) => {
                            self.bad_packets += 1;
                            self.consecutive_errors += 1;
                            if self.consecutive_errors > MAX_CONSECUTIVE_DECODE_ERRORS {
                                self.send_eof();
                                return Ok(());
                            }
                        }
                    }
                }
                Err(ffmpeg::Error::Eof) => {
                    self.send_eof();
                    return Ok(());
                }
                Err(ffmpeg::Error::InvalidData) => {
                    // The demuxer can resync past a corrupt packet.
                    self.bad_packets += 1;
                    self.consecutive_errors += 1;
                    if self.consecutive_errors > MAX_CONSECUTIVE_DECODE_ERRORS {
                        self.send_eof();
                        return Ok(());
                    }
                }
                Err(e) => {
                    // I/O errors are latched: the stream ends here (e.g. truncation).
                    self.read_error = Some(e.to_string());
                    self.send_eof();
                    return Ok(());
                }
            }
        }
    }

    fn send_eof(&mut self) {
        // Sending EOF twice is harmless; an error here only means the decoder is already flushed.
        let _ = self.decoder.send_eof();
        self.eof_sent = true;
    }

    /// End of stream: collect the warnings; no frame at all is an error.
    fn finish(&mut self) -> Result<(), Error> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        if self.next_index == 0 {
            let mut reason = String::from("no decodable frame");
            if let Some(e) = &self.read_error {
                reason.push_str(&format!(" (read error: {e})"));
            }
            if self.bad_packets > 0 {
                reason.push_str(&format!(" ({} damaged packets)", self.bad_packets));
            }
            return Err(Error::NoFrames {
                path: self.path.clone(),
                reason,
            });
        }
        let decoded = self.next_index as u64;
        let lost = self
            .frame_count_hint
            .map_or(0, |n| n.saturating_sub(decoded));
        if lost > 0 || self.bad_packets > 0 || self.read_error.is_some() {
            let mut w = format!("{}: decoded {decoded} frames", self.path.display());
            if let Some(n) = self.frame_count_hint {
                w.push_str(&format!(" of {n}; {lost} frames lost"));
            }
            if self.bad_packets > 0 {
                w.push_str(&format!("; {} damaged packets skipped", self.bad_packets));
            }
            if let Some(e) = &self.read_error {
                w.push_str(&format!("; stream ended early ({e})"));
            }
            self.warnings.push(w);
        }
        Ok(())
    }

    /// Copies (or converts) the decoder's current frame into `out`.
    fn convert(&mut self, out: &mut GrayFrame) -> Result<(), Error> {
        let (w, h) = (
            self.decoded.width() as usize,
            self.decoded.height() as usize,
        );
        if w != self.width || h != self.height {
            return Err(Error::FrameSizeChanged {
                path: self.path.clone(),
                index: self.next_index,
                expected: [self.width, self.height],
                found: [w, h],
            });
        }
        out.width = w;
        out.height = h;
        out.data.resize(w * h, 0);
        let format = self.decoded.format();
        if has_8bit_luma_plane(format) {
            copy_plane(&self.decoded, 0, w, h, &mut out.data);
        } else {
            if self.scaler.is_none() {
                let ctx = scaling::Context::get(
                    format,
                    w as u32,
                    h as u32,
                    Pixel::GRAY8,
                    w as u32,
                    h as u32,
                    scaling::Flags::BILINEAR,
                )
                .map_err(|e| Error::VideoDecoder {
                    path: self.path.clone(),
                    reason: format!("cannot convert {format:?} to grey: {e}"),
                })?;
                self.scaler = Some(ctx);
            }
            let mut grey = ffmpeg::frame::Video::empty();
            if let Some(scaler) = self.scaler.as_mut() {
                scaler
                    .run(&self.decoded, &mut grey)
                    .map_err(|e| Error::VideoDecoder {
                        path: self.path.clone(),
                        reason: format!("cannot convert {format:?} to grey: {e}"),
                    })?;
            }
            copy_plane(&grey, 0, w, h, &mut out.data);
        }
        let pts = self.decoded.timestamp().or(self.decoded.pts());
        out.index = self.next_index;
        out.t_s = match (pts, self.time_base_s > 0.0) {
            (Some(p), true) => {
                let first = *self.first_pts.get_or_insert(p);
                (p - first) as f64 * self.time_base_s
            }
            _ if self.fps > 0.0 => self.next_index as f64 / self.fps,
            _ => 0.0,
        };
        self.next_index += 1;
        Ok(())
    }
}

impl Iterator for FrameReader {
    type Item = Result<GrayFrame, Error>;

    fn next(&mut self) -> Option<Self::Item> {
        self.next_frame().transpose()
    }
}

fn copy_plane(frame: &ffmpeg::frame::Video, plane: usize, w: usize, h: usize, out: &mut [u8]) {
    let stride = frame.stride(plane);
    let data = frame.data(plane);
    for (y, dst) in out.chunks_exact_mut(w).take(h).enumerate() {
        dst.copy_from_slice(&data[y * stride..y * stride + w]);
    }
}

/// Decodes every frame of `path` and returns how many there were (the
/// decode-only reference the stitching speed is compared with).
///
/// # Errors
/// As [`FrameReader::open`] and [`FrameReader::next_frame`].
pub fn count_frames(path: impl AsRef<Path>) -> Result<usize, Error> {
    let mut reader = FrameReader::open(path)?;
    let mut frame = GrayFrame {
        index: 0,
        t_s: 0.0,
        width: 0,
        height: 0,
        data: Vec::new(),
    };
    while reader.next_frame_into(&mut frame)? {}
    Ok(reader.frames_decoded())
}

/// Codec choice of [`VideoWriter`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum VideoCodec {
    /// H.264 (libx264 when FFmpeg has it), yuv420p. By default.
    #[default]
    H264,
    /// MPEG-4 part 2, yuv420p (always built into FFmpeg).
    Mpeg4,
}

/// Writes 8-bit grey frames as a yuv420p video (MP4 written with the index
/// first, so a truncated file still opens and decodes up to the cut).
///
/// # Example
/// ```no_run
/// use orchard_pipeline::video::{VideoCodec, VideoWriter};
/// let mut w = VideoWriter::create("out.mp4", 64, 48, 30.0, VideoCodec::H264)?;
/// w.write(&vec![128u8; 64 * 48])?;
/// w.finish()?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct VideoWriter {
    path: PathBuf,
    output: ffmpeg::format::context::Output,
    encoder: ffmpeg::encoder::Video,
    frame: ffmpeg::frame::Video,
    width: usize,
    height: usize,
    encoder_time_base: ffmpeg::Rational,
    stream_time_base: ffmpeg::Rational,
    next_pts: i64,
    finished: bool,
}

/// Frame-rate denominator used to express non-integer rates exactly enough.
const FPS_DENOMINATOR: i32 = 1000;

impl VideoWriter {
    /// Creates `path` (the container follows the extension: .mp4, .mov, .mkv, .avi).
    /// Width and height must be even (yuv420p).
    ///
    /// # Errors
    /// [`Error::VideoWrite`] when the size is odd, the codec is missing or the file cannot be created.
    pub fn create(
        path: impl AsRef<Path>,
        width: usize,
        height: usize,
        fps: f64,
        codec: VideoCodec,
    ) -> Result<Self, Error> {
        init_ffmpeg();
        let path = path.as_ref().to_path_buf();
        let err = |reason: String| Error::VideoWrite {
            path: path.clone(),
            reason,
        };
        if width == 0 || height == 0 || !width.is_multiple_of(2) || !height.is_multiple_of(2) {
            return Err(err(format!(
                "frame size {width}x{height} must be even and non-zero"
            )));
        }
        if !(fps > 0.0 && fps.is_finite()) {
            return Err(err(format!("frame rate {fps} must be positive")));
        }
        let mut output = ffmpeg::format::output(&path).map_err(|e| err(e.to_string()))?;
        let codec_id = match codec {
            VideoCodec::H264 => ffmpeg::codec::Id::H264,
            VideoCodec::Mpeg4 => ffmpeg::codec::Id::MPEG4,
        };
        let found = ffmpeg::encoder::find(codec_id)
            .or_else(|| ffmpeg::encoder::find(ffmpeg::codec::Id::MPEG4))
            .ok_or_else(|| err("no H.264 or MPEG-4 encoder in this FFmpeg".into()))?;
        let global_header = output
            .format()
            .flags()
            .contains(ffmpeg::format::Flags::GLOBAL_HEADER);
        let mut ost = output.add_stream(found).map_err(|e| err(e.to_string()))?;
        let stream_index = ost.index();
        let mut enc = ffmpeg::codec::context::Context::new_with_codec(found)
            .encoder()
            .video()
            .map_err(|e| err(e.to_string()))?;
        let rate = ffmpeg::Rational::new(
            (fps * f64::from(FPS_DENOMINATOR)).round() as i32,
            FPS_DENOMINATOR,
        );
        let time_base = ffmpeg::Rational::new(rate.denominator(), rate.numerator());
        enc.set_width(width as u32);
        enc.set_height(height as u32);
        enc.set_format(Pixel::YUV420P);
        enc.set_frame_rate(Some(rate));
        enc.set_time_base(time_base);
        enc.set_gop(30);
        enc.set_max_b_frames(0);
        if global_header {
            enc.set_flags(ffmpeg::codec::Flags::GLOBAL_HEADER);
        }
        let mut opts = ffmpeg::Dictionary::new();
        if codec_id == ffmpeg::codec::Id::H264 {
            opts.set("preset", "veryfast");
            opts.set("crf", "12");
        } else {
            opts.set("qscale", "2");
        }
        let encoder = enc.open_with(opts).map_err(|e| err(e.to_string()))?;
        ost.set_parameters(&encoder);
        ost.set_time_base(time_base);
        let _ = stream_index;
        let mut header_opts = ffmpeg::Dictionary::new();
        header_opts.set("movflags", "+faststart");
        output
            .write_header_with(header_opts)
            .map_err(|e| err(e.to_string()))?;
        let stream_time_base = output.stream(0).map(|s| s.time_base()).unwrap_or(time_base);
        let mut frame = ffmpeg::frame::Video::new(Pixel::YUV420P, width as u32, height as u32);
        // Neutral chroma: a grey palette.
        for plane in 1..3 {
            frame.data_mut(plane).fill(128);
        }
        Ok(Self {
            path,
            output,
            encoder,
            frame,
            width,
            height,
            encoder_time_base: time_base,
            stream_time_base,
            next_pts: 0,
            finished: false,
        })
    }

    /// Appends one frame of `width * height` grey bytes (full range 0-255 is stored as is).
    ///
    /// # Errors
    /// [`Error::VideoWrite`] on a wrong buffer size or an encoder failure.
    pub fn write(&mut self, grey: &[u8]) -> Result<(), Error> {
        if grey.len() != self.width * self.height {
            return Err(Error::VideoWrite {
                path: self.path.clone(),
                reason: format!(
                    "frame has {} bytes, expected {}x{}",
                    grey.len(),
                    self.width,
                    self.height
                ),
            });
        }
        let stride = self.frame.stride(0);
        let w = self.width;
        let data = self.frame.data_mut(0);
        for (y, src) in grey.chunks_exact(w).enumerate() {
            data[y * stride..y * stride + w].copy_from_slice(src);
        }
        self.frame.set_pts(Some(self.next_pts));
        self.next_pts += 1;
        self.encoder
            .send_frame(&self.frame)
            .map_err(|e| Error::VideoWrite {
                path: self.path.clone(),
                reason: e.to_string(),
            })?;
        self.drain()
    }

    fn drain(&mut self) -> Result<(), Error> {
        let mut packet = ffmpeg::Packet::empty();
        while self.encoder.receive_packet(&mut packet).is_ok() {
            packet.set_stream(0);
            if packet.duration() <= 0 {
                packet.set_duration(1);
            }
            packet.rescale_ts(self.encoder_time_base, self.stream_time_base);
            packet
                .write_interleaved(&mut self.output)
                .map_err(|e| Error::VideoWrite {
                    path: self.path.clone(),
                    reason: e.to_string(),
                })?;
        }
        Ok(())
    }

    /// Flushes the encoder and writes the container's trailer.
    ///
    /// # Errors
    /// [`Error::VideoWrite`] on an encoder or I/O failure.
    pub fn finish(mut self) -> Result<(), Error> {
        self.finish_inner()
    }

    fn finish_inner(&mut self) -> Result<(), Error> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        self.encoder.send_eof().map_err(|e| Error::VideoWrite {
            path: self.path.clone(),
            reason: e.to_string(),
        })?;
        self.drain()?;
        self.output.write_trailer().map_err(|e| Error::VideoWrite {
            path: self.path.clone(),
            reason: e.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pattern(w: usize, h: usize, k: usize) -> Vec<u8> {
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                (((x + 2 * k) / 4 + y / 4) % 2 * 160 + 40) as u8
            })
            .collect()
    }

    #[test]
    fn writes_and_reads_back_grey_frames() -> Result<(), Error> {
        let dir = tempfile::tempdir()?;
        for (codec, ext) in [(VideoCodec::H264, "mp4"), (VideoCodec::Mpeg4, "mov")] {
            let path = dir.path().join(format!("v.{ext}"));
            let mut w = VideoWriter::create(&path, 64, 48, 30.0, codec)?;
            for k in 0..20 {
                w.write(&pattern(64, 48, k))?;
            }
            w.finish()?;
            let mut r = FrameReader::open(&path)?;
            assert_eq!((r.width(), r.height()), (64, 48));
            assert!((r.fps() - 30.0).abs() < 1e-6, "{codec:?} fps {}", r.fps());
            let mut n = 0;
            while let Some(f) = r.next_frame()? {
                assert_eq!(f.index, n);
                assert!((f.t_s - n as f64 / 30.0).abs() < 1e-3, "t {} at {n}", f.t_s);
                let want = pattern(64, 48, n);
                let mae = f
                    .data
                    .iter()
                    .zip(&want)
                    .map(|(&a, &b)| (a as f64 - b as f64).abs())
                    .sum::<f64>()
                    / want.len() as f64;
                assert!(mae < 6.0, "{codec:?} frame {n}: mean abs error {mae}");
                n += 1;
            }
            assert_eq!(n, 20);
            assert!(r.warnings().is_empty(), "{:?}", r.warnings());
        }
        Ok(())
    }

    #[test]
    fn missing_and_garbage_files_are_clear_errors() -> Result<(), Error> {
        let dir = tempfile::tempdir()?;
        let missing = FrameReader::open(dir.path().join("nope.mp4"));
        assert!(matches!(missing, Err(Error::VideoOpen { .. })));
        let junk = dir.path().join("junk.mp4");
        std::fs::write(&junk, vec![0x5a_u8; 10_000])?;
        match FrameReader::open(&junk) {
            Err(e) => assert!(e.to_string().contains("junk.mp4"), "{e}"),
            Ok(mut r) => assert!(matches!(r.next_frame(), Err(Error::NoFrames { .. }))),
        }
        Ok(())
    }

    #[test]
    fn truncated_file_decodes_up_to_the_damage_and_counts_lost_frames() -> Result<(), Error> {
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("full.mp4");
        let mut w = VideoWriter::create(&path, 64, 48, 30.0, VideoCodec::H264)?;
        for k in 0..90 {
            w.write(&pattern(64, 48, k))?;
        }
        w.finish()?;
        let bytes = std::fs::read(&path)?;
        let cut = dir.path().join("cut.mp4");
        std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10])?;
        let mut r = FrameReader::open(&cut)?;
        assert_eq!(r.frame_count(), Some(90));
        let mut n = 0;
        while r.next_frame()?.is_some() {
            n += 1;
        }
        assert!(n > 20 && n < 90, "decoded {n}");
        let warn = r.warnings().join("\n");
        assert!(warn.contains(&format!("{} frames lost", 90 - n)), "{warn}");
        Ok(())
    }
}
