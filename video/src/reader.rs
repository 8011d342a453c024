//! The streaming reader of 8-bit grey frames.
//!
//! # Method
//! 1. **Checks before FFmpeg.** The path must be a non-empty regular file:
//!    a directory, a device such as `/dev/zero`, a pipe or a socket is refused
//!    with its own message (a device or pipe could block or never end, so it is
//!    never handed to FFmpeg's probe).
//! 2. **Open and probe.** FFmpeg probes the container (at most its default
//!    probe size, 5 MB of a regular file). A still image (FFmpeg's `image2`
//!    and `*_pipe` image demuxers would open a PNG, JPEG or TIFF as a one-frame
//!    video) is refused, and so is a container recognised only with a low
//!    probe score (below 25 of 100, FFmpeg's own "misdetection possible"
//!    threshold), which is how random bytes usually look.
//! 3. **Streaming decode.** Packets of the best video stream are decoded one
//!    at a time; the reader never holds more than one decoded frame. Plane 0
//!    is copied when it is 8-bit luma (yuv420p, nv12, gray, ...); other pixel
//!    formats are converted to `GRAY8` by swscale. With [`Luma::FullRange`],
//!    limited-range luma (16-235) is stretched to 0-255 as swscale would.
//! 4. **Damage tolerance.** A packet the decoder rejects is skipped and
//!    counted; after more than 64 failures in a row the stream is given up.
//!    A read error (a file cut short) ends the stream at the damage. At the end,
//!    [`FrameReader::warnings`] says how many frames were decoded of the
//!    container's announced count, how many packets were skipped, and why the
//!    stream ended early. No frame at all is an [`ErrorKind::NoFrames`] error.

use std::path::{Path, PathBuf};

use ffmpeg::format::Pixel;
use ffmpeg::media::Type;
use ffmpeg::software::scaling;
use ffmpeg_next as ffmpeg;

use crate::error::{Error, ErrorKind};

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
    /// An empty frame, for [`FrameReader::next_frame_into`] to fill.
    pub fn empty() -> Self {
        Self {
            index: 0,
            t_s: 0.0,
            width: 0,
            height: 0,
            data: Vec::new(),
        }
    }

    /// The pixel at column `x`, row `y`.
    ///
    /// # Panics
    /// When `(x, y)` lies outside the frame.
    pub fn at(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.width + x]
    }
}

/// Which grey levels the reader returns for 8-bit luma.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Luma {
    /// The Y values as the file stores them (a camera's limited-range 16-235
    /// recording stays 16-235). By default: the stitcher and the classifier
    /// were designed on these values.
    #[default]
    AsStored,
    /// Limited-range luma stretched to 0-255 (`(Y - 16) * 255 / 219`, rounded
    /// and clamped); full-range (JPEG-range) streams and grey pixel formats
    /// are returned as stored.
    FullRange,
}

/// Settings of a [`FrameReader`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ReaderConfig {
    /// Grey levels returned; by default [`Luma::AsStored`].
    pub luma: Luma,
}

/// The size, rate and frame count of a video, from [`FrameReader::info`].
#[derive(Debug, Clone, PartialEq)]
pub struct VideoInfo {
    /// Frame width, pixels.
    pub width: usize,
    /// Frame height, pixels.
    pub height: usize,
    /// Frames per second (the container's average rate); 0 when unknown.
    pub fps: f64,
    /// Frames decoded so far: all of them once the reader reached the end.
    pub frames: u64,
}

/// The most decode errors in a row before the reader gives up on the stream.
const MAX_CONSECUTIVE_DECODE_ERRORS: usize = 64;

/// FFmpeg's `AVPROBE_SCORE_RETRY`: below this probe score FFmpeg itself warns
/// "misdetection possible" (a real MP4/MOV/MKV/AVI scores 100; a raw stream
/// known only by its extension about 50).
const MIN_PROBE_SCORE: i32 = 25;

/// The largest frame accepted, pixels (8K UHD is 33 million): bounds the
/// memory a damaged or hostile header can make the reader allocate.
const MAX_FRAME_PIXELS: usize = 64 << 20;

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

/// Whether plane 0 of a frame of `format` and `range` holds limited-range
/// (16-235) luma. The `YUVJ*` formats and grey are full range by definition;
/// an unspecified range of a YUV format means limited, as in swscale.
fn is_limited_range(format: Pixel, range: ffmpeg::color::Range) -> bool {
    let full_format = matches!(
        format,
        Pixel::GRAY8 | Pixel::YUVJ420P | Pixel::YUVJ422P | Pixel::YUVJ444P | Pixel::YUVJ440P
    );
    !full_format && range != ffmpeg::color::Range::JPEG
}

/// Limited-range Y (16-235) to full range (0-255), rounded, clamped outside.
pub(crate) fn full_range_lut() -> [u8; 256] {
    let mut lut = [0u8; 256];
    for (y, v) in lut.iter_mut().enumerate() {
        let y = y.clamp(16, 235) - 16;
        // y <= 219, so the result is at most 255.
        *v = ((y * 255 + 109) / 219) as u8;
    }
    lut
}

/// The refusal of paths that are not a non-empty regular file.
fn check_regular_file(path: &Path) -> Result<(), Error> {
    let meta = std::fs::metadata(path).map_err(|e| {
        let kind = if e.kind() == std::io::ErrorKind::NotFound {
            ErrorKind::NotFound
        } else {
            ErrorKind::Io { source: e }
        };
        Error::new(path, kind)
    })?;
    if meta.is_dir() {
        return Err(Error::new(path, ErrorKind::Directory));
    }
    if !meta.is_file() {
        return Err(Error::new(path, ErrorKind::NotRegularFile));
    }
    if meta.len() == 0 {
        return Err(Error::new(path, ErrorKind::Empty));
    }
    Ok(())
}

/// The image format a still-image demuxer opened, e.g. `PNG`, when `demuxer`
/// is one (`image2`, `image2pipe`, `png_pipe`, `jpeg_pipe`, `tiff_pipe`, ...).
fn still_image_format(demuxer: &str, codec: Option<ffmpeg::codec::Id>) -> Option<String> {
    let is_image = demuxer == "image2" || demuxer == "image2pipe" || demuxer.ends_with("_pipe");
    if !is_image {
        return None;
    }
    let name = match codec {
        Some(ffmpeg::codec::Id::MJPEG | ffmpeg::codec::Id::JPEGLS | ffmpeg::codec::Id::LJPEG) => {
            "jpeg"
        }
        Some(id) if id != ffmpeg::codec::Id::None => id.name(),
        _ => demuxer.trim_end_matches("_pipe"),
    };
    Some(name.to_uppercase())
}

/// A streaming reader of grey frames from a video file (MP4/MOV/MKV/AVI; H.264,
/// H.265, MPEG-4, ...; yuv420p, gray, ...). See the [module docs](self) for
/// the method.
///
/// # Example
/// ```no_run
/// use orchard_video::FrameReader;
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
    full_range: Option<[u8; 256]>,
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
    /// Opens `path` and prepares the decoder of its best video stream, with
    /// the default [`ReaderConfig`] (luma as stored).
    ///
    /// # Errors
    /// [`ErrorKind::NotFound`], [`ErrorKind::Directory`],
    /// [`ErrorKind::NotRegularFile`], [`ErrorKind::Empty`] or [`ErrorKind::Io`]
    /// when the path is not a readable non-empty file; [`ErrorKind::StillImage`]
    /// for a PNG, JPEG, TIFF, ... still; [`ErrorKind::Open`] when it is not a
    /// container FFmpeg recognises (e.g. random bytes, an MP4 truncated before
    /// its index); [`ErrorKind::NoVideoStream`]; [`ErrorKind::Decoder`] when
    /// the codec is unsupported or the frame size is zero or too large.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, Error> {
        Self::open_with(path, &ReaderConfig::default())
    }

    /// As [`FrameReader::open`] with the settings `config`.
    ///
    /// # Errors
    /// As [`FrameReader::open`].
    pub fn open_with(path: impl AsRef<Path>, config: &ReaderConfig) -> Result<Self, Error> {
        crate::init_ffmpeg();
        let path = path.as_ref().to_path_buf();
        check_regular_file(&path)?;
        let input = ffmpeg::format::input(&path).map_err(|e| {
            let reason = match e {
                ffmpeg::Error::InvalidData => format!(
                    "not a video FFmpeg can read, or an MP4 cut short before its index ({e})"
                ),
                _ => e.to_string(),
            };
            Error::new(&path, ErrorKind::Open { reason })
        })?;
        let demuxer = input.format().name().to_string();
        let best_codec = input
            .streams()
            .best(Type::Video)
            .map(|s| s.parameters().id());
        if let Some(format) = still_image_format(&demuxer, best_codec) {
            return Err(Error::new(&path, ErrorKind::StillImage { format }));
        }
        let score = input.probe_score();
        if score < MIN_PROBE_SCORE {
            return Err(Error::new(
                &path,
                ErrorKind::Open {
                    reason: format!(
                        "not a recognised video container (FFmpeg's best guess, {demuxer}, \
                         scored {score} of 100)"
                    ),
                },
            ));
        }
        // A container whose index is cut short lists no stream, or only
        // streams of unknown type (the MP4 track's handler was not read).
        let known_streams = input
            .streams()
            .filter(|s| matches!(s.parameters().medium(), Type::Video | Type::Audio))
            .count();
        if known_streams == 0 {
            return Err(Error::new(
                &path,
                ErrorKind::Open {
                    reason: format!(
                        "the {demuxer} container lists no audio or video stream (cut short \
                         before its index, or not a video)"
                    ),
                },
            ));
        }
        let stream = input
            .streams()
            .best(Type::Video)
            .ok_or_else(|| Error::new(&path, ErrorKind::NoVideoStream))?;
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
        let decoder_err = |reason: String| Error::new(&path, ErrorKind::Decoder { reason });
        let context = ffmpeg::codec::context::Context::from_parameters(stream.parameters())
            .map_err(|e| decoder_err(e.to_string()))?;
        let decoder = context
            .decoder()
            .video()
            .map_err(|e| decoder_err(e.to_string()))?;
        let (width, height) = (decoder.width() as usize, decoder.height() as usize);
        if width == 0 || height == 0 {
            return Err(decoder_err("the video stream has no frame size".into()));
        }
        if width.saturating_mul(height) > MAX_FRAME_PIXELS {
            return Err(decoder_err(format!(
                "frame size {width}x{height} is over the limit of {MAX_FRAME_PIXELS} pixels"
            )));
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
            full_range: (config.luma == Luma::FullRange).then(full_range_lut),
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

    /// Size, rate and the frames decoded so far.
    pub fn info(&self) -> VideoInfo {
        VideoInfo {
            width: self.width,
            height: self.height,
            fps: self.fps,
            frames: self.next_index as u64,
        }
    }

    /// Problems met so far (skipped packets, frames lost to damage or truncation).
    /// Complete once [`next_frame`](Self::next_frame) has returned `Ok(None)`.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Decodes the next frame, or `Ok(None)` at the end of the stream.
    ///
    /// # Errors
    /// [`ErrorKind::NoFrames`] when the stream ends without a single decodable
    /// frame; [`ErrorKind::FrameSizeChanged`] when the frame size changes
    /// mid-stream; [`ErrorKind::Decoder`] when a frame cannot be converted to grey.
    pub fn next_frame(&mut self) -> Result<Option<GrayFrame>, Error> {
        let mut frame = GrayFrame {
            width: self.width,
            height: self.height,
            ..GrayFrame::empty()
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
        if !self.next_decoded()? {
            return Ok(false);
        }
        self.convert(frame)?;
        Ok(true)
    }

    /// Decodes the next frame in colour (RGB, 8 bits per channel, converted
    /// by swscale from the stream's pixel format), or `Ok(None)` at the end.
    /// For palette checks: a grey video gives R = G = B.
    ///
    /// # Errors
    /// As [`next_frame`](Self::next_frame); [`ErrorKind::Decoder`] when the
    /// frame cannot be converted to RGB.
    pub fn next_rgb_frame(&mut self) -> Result<Option<RgbFrame>, Error> {
        if !self.next_decoded()? {
            return Ok(None);
        }
        let (w, h) = (
            self.decoded.width() as usize,
            self.decoded.height() as usize,
        );
        self.check_size(w, h)?;
        let format = self.decoded.format();
        let convert_err = |e: ffmpeg::Error| {
            Error::new(
                &self.path,
                ErrorKind::Decoder {
                    reason: format!("cannot convert {format:?} to RGB: {e}"),
                },
            )
        };
        let mut scaler = scaling::Context::get(
            format,
            w as u32,
            h as u32,
            Pixel::RGB24,
            w as u32,
            h as u32,
            scaling::Flags::BILINEAR,
        )
        .map_err(convert_err)?;
        let mut rgb = ffmpeg::frame::Video::empty();
        scaler.run(&self.decoded, &mut rgb).map_err(convert_err)?;
        let mut data = vec![0u8; w * h * 3];
        copy_plane(&rgb, 0, w * 3, h, &mut data);
        let (index, t_s) = self.stamp();
        Ok(Some(RgbFrame {
            index,
            t_s,
            width: w,
            height: h,
            data,
        }))
    }

    /// Runs the decoder until it gives a frame (in `self.decoded`); `false` at the end.
    fn next_decoded(&mut self) -> Result<bool, Error> {
        if self.finished {
            return Ok(false);
        }
        loop {
            // Drain the decoder first.
            match self.decoder.receive_frame(&mut self.decoded) {
                Ok(()) => {
                    self.consecutive_errors = 0;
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
            self.feed();
        }
    }

    /// Reads packets until one of our stream reaches the decoder, or sends EOF.
    fn feed(&mut self) {
        loop {
            let mut packet = ffmpeg::Packet::empty();
            match packet.read(&mut self.input) {
                Ok(()) => {
                    if packet.stream() != self.stream_index {
                        continue;
                    }
                    match self.decoder.send_packet(&packet) {
                        Ok(()) => return,
                        Err(ffmpeg::Error::Other { errno })
                            if errno == ffmpeg::util::error::EAGAIN =>
                        {
                            return;
                        }
                        Err(_) => {
                            if self.count_bad_packet() {
                                return;
                            }
                        }
                    }
                }
                Err(ffmpeg::Error::Eof) => {
                    self.send_eof();
                    return;
                }
                Err(ffmpeg::Error::InvalidData) => {
                    // The demuxer can resync past a corrupt packet.
                    if self.count_bad_packet() {
                        return;
                    }
                }
                Err(e) => {
                    // I/O errors are latched: the stream ends here (e.g. truncation).
                    self.read_error = Some(e.to_string());
                    self.send_eof();
                    return;
                }
            }
        }
    }

    /// Counts a rejected packet; `true` (and EOF sent) when too many came in a row.
    fn count_bad_packet(&mut self) -> bool {
        self.bad_packets += 1;
        self.consecutive_errors += 1;
        if self.consecutive_errors > MAX_CONSECUTIVE_DECODE_ERRORS {
            self.send_eof();
            return true;
        }
        false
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
            let mut reason = String::from("the stream ended before the first frame");
            if let Some(e) = &self.read_error {
                reason.push_str(&format!(" (read error: {e})"));
            }
            if self.bad_packets > 0 {
                reason.push_str(&format!(" ({} damaged packets)", self.bad_packets));
            }
            return Err(Error::new(&self.path, ErrorKind::NoFrames { reason }));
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
        self.check_size(w, h)?;
        out.width = w;
        out.height = h;
        out.data.resize(w * h, 0);
        let format = self.decoded.format();
        if has_8bit_luma_plane(format) {
            copy_plane(&self.decoded, 0, w, h, &mut out.data);
            if let Some(lut) = &self.full_range
                && is_limited_range(format, self.decoded.color_range())
            {
                for v in &mut out.data {
                    *v = lut[usize::from(*v)];
                }
            }
        } else {
            let convert_err = |e: ffmpeg::Error| {
                Error::new(
                    &self.path,
                    ErrorKind::Decoder {
                        reason: format!("cannot convert {format:?} to grey: {e}"),
                    },
                )
            };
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
                .map_err(convert_err)?;
                self.scaler = Some(ctx);
            }
            let mut grey = ffmpeg::frame::Video::empty();
            if let Some(scaler) = self.scaler.as_mut() {
                scaler.run(&self.decoded, &mut grey).map_err(convert_err)?;
            }
            copy_plane(&grey, 0, w, h, &mut out.data);
        }
        (out.index, out.t_s) = self.stamp();
        Ok(())
    }

    /// The frame-size check of every decoded frame.
    fn check_size(&self, w: usize, h: usize) -> Result<(), Error> {
        if w != self.width || h != self.height {
            return Err(Error::new(
                &self.path,
                ErrorKind::FrameSizeChanged {
                    index: self.next_index,
                    expected: [self.width, self.height],
                    found: [w, h],
                },
            ));
        }
        Ok(())
    }

    /// Index and presentation time of the decoded frame; counts it.
    fn stamp(&mut self) -> (usize, f64) {
        let pts = self.decoded.timestamp().or(self.decoded.pts());
        let index = self.next_index;
        let t_s = match (pts, self.time_base_s > 0.0) {
            (Some(p), true) => {
                let first = *self.first_pts.get_or_insert(p);
                (p - first) as f64 * self.time_base_s
            }
            _ if self.fps > 0.0 => self.next_index as f64 / self.fps,
            _ => 0.0,
        };
        self.next_index += 1;
        (index, t_s)
    }
}

/// One decoded frame in colour, from [`FrameReader::next_rgb_frame`].
#[derive(Debug, Clone, PartialEq)]
pub struct RgbFrame {
    /// 0-based index among the decoded frames.
    pub index: usize,
    /// Presentation time since the first frame, seconds.
    pub t_s: f64,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Row-major interleaved RGB, `width * height * 3` bytes, no padding.
    pub data: Vec<u8>,
}

/// The first frame of the video at `path` in colour (for a palette check).
///
/// # Errors
/// As [`FrameReader::open`] and [`FrameReader::next_rgb_frame`];
/// [`ErrorKind::NoFrames`] when the stream holds no decodable frame.
pub fn first_frame_rgb(path: impl AsRef<Path>) -> Result<RgbFrame, Error> {
    let mut reader = FrameReader::open(path)?;
    match reader.next_rgb_frame()? {
        Some(f) => Ok(f),
        None => Err(Error::new(
            &reader.path,
            ErrorKind::NoFrames {
                reason: "the stream ended before the first frame".into(),
            },
        )),
    }
}

impl Iterator for FrameReader {
    type Item = Result<GrayFrame, Error>;

    fn next(&mut self) -> Option<Self::Item> {
        self.next_frame().transpose()
    }
}

/// Copies `h` rows of `w` bytes of `plane` (stride-padded) into `out`.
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
    let mut frame = GrayFrame::empty();
    while reader.next_frame_into(&mut frame)? {}
    Ok(reader.frames_decoded())
}
