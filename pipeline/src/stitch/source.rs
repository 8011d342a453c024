//! Stage 0, the frame source: a video or a list of stills, one frame at a
//! time, in float.
//!
//! # Method
//! - **What a path is.** A folder, a glob (`"A/*.jpg"`) or a sequence pattern
//!   (`f%04d.tiff`) is a run of stills ([`orchard_camera::list_stills`]: capture
//!   time, else name order; a gap in a numbered sequence is an error naming
//!   the missing file). A single file that starts like a JPEG, TIFF or PNG is
//!   a one-still run. Anything else is a video ([`FrameReader`]).
//! - **Stills** are read by [`orchard_camera::read_radiometric_with`] (by content: FLIR
//!   FFF and DJI R-JPEGs, 16-bit and float TIFF, 16-bit PNG). FLIR
//!   temperatures (and float TIFFs in deg C) are converted to deg F, DJI and
//!   unscaled 16-bit files stay raw counts, 8-bit grey stays grey. A JPEG,
//!   PNG or TIFF that is not radiometric is an 8-bit picture: a grey one is
//!   used as grey, a colour one must follow a known palette
//!   ([`orchard_camera::palette`]), which is inverted to a monotonic grey
//!   scale; an unknown palette is an error. Every still of a run must have the
//!   first one's size and unit.
//! - **Videos** are the luma plane (8-bit grey). When the run is expected in a
//!   colour palette, or [`SourceOptions::check_video_palette`] is set, the
//!   first frame's colours are checked against the expectation too; a video
//!   in a known colour palette is then read in RGB and every frame inverted
//!   through that palette (its luma is not monotonic in temperature).
//! - **Working scale.** The stitcher's stages treat values at or below 2 and at or
//!   above 253 as clipped (the AGC's ends). Grey inputs keep their grey levels.
//!   Radiometric values are mapped by one affine map per run (the first
//!   frame's 1st-99th percentile onto 107.5-147.5, so a value must lie about
//!   three such spans outside the first frame's range to be taken as
//!   clipped) and mapped back onto the panorama: no 8-bit cut, the panorama
//!   is in the input's units. Pixels without a value (NaN) become 0 (clipped).

use std::path::{Path, PathBuf};

pub use orchard_camera::RadiometryOptions;
use orchard_camera::palette;
pub use orchard_camera::palette::Palette;
pub use orchard_camera::radiometry::LinearScale;
use orchard_camera::{Unit, read_radiometric_with};
use orchard_common::stats::{Quantile, finite_quantile};

use crate::Error;
use crate::video::{FrameReader, GrayFrame};

/// The units a panorama's float values carry (`frames.json` `"units"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum Units {
    /// Degrees Fahrenheit, from a validated temperature model (FLIR) or a
    /// temperature file.
    #[serde(rename = "degF")]
    DegF,
    /// Radiometric counts (monotonic in radiance), no validated temperature model (DJI).
    #[serde(rename = "raw_counts")]
    RawCounts,
    /// Display grey levels (video, 8-bit stills, inverted palettes).
    #[default]
    #[serde(rename = "grey")]
    Grey,
}

impl Units {
    /// The name written into `frames.json` and `report.json`.
    pub fn name(self) -> &'static str {
        match self {
            Units::DegF => "degF",
            Units::RawCounts => "raw_counts",
            Units::Grey => "grey",
        }
    }

    /// Whether the values are radiometric (absolute: no automatic-gain model applies).
    pub fn is_radiometric(self) -> bool {
        self != Units::Grey
    }
}

/// How the stills of a run are read and which palette the run must be in.
#[derive(Debug, Clone, Default)]
pub struct SourceOptions {
    /// Object parameters of FLIR stills and the scale of 16-bit TIFF/PNG
    /// counts (by default the files' own parameters and raw counts).
    pub radiometry: RadiometryOptions,
    /// The palette the run must be rendered in, when known (e.g. from the
    /// manifest): `Some(Palette::Grey)` refuses colour input, `Some(IronRed)`
    /// refuses anything else. `None` (the default) accepts grey and any
    /// known palette (a warning names a colour palette).
    pub expected_palette: Option<Palette>,
    /// Also check the first video frame's colours (by default only when
    /// `expected_palette` is a colour palette; a grey video's luma is used as it is).
    pub check_video_palette: bool,
}

/// One frame in the stitcher's working scale.
pub(super) struct Frame {
    /// 0-based index among the frames read.
    pub(super) index: usize,
    /// Time since the first frame, seconds (stills: their index).
    pub(super) t_s: f64,
    /// Row-major values in the working scale, `w * h`.
    pub(super) data: Vec<f32>,
}

/// The affine map from the input's units to the working scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct WorkingScale {
    gain: f64,
    offset: f64,
}

impl WorkingScale {
    const IDENTITY: WorkingScale = WorkingScale {
        gain: 1.0,
        offset: 0.0,
    };
    /// Working value of the first frame's 1st percentile.
    const LOW: f64 = 107.5;
    /// Working value of the first frame's 99th percentile.
    const HIGH: f64 = 147.5;

    /// The map of a radiometric run from its first frame.
    fn of_first_frame(data: &[f32]) -> Self {
        let q = |p| finite_quantile(data.iter().map(|&v| f64::from(v)), p, Quantile::NearestRank);
        let (Some(lo), Some(hi)) = (q(0.01), q(0.99)) else {
            return Self::IDENTITY;
        };
        let mid = (Self::LOW + Self::HIGH) / 2.0;
        let span = hi - lo;
        if span <= 1e-9 * lo.abs().max(1.0) {
            // A constant first frame: centre it, one unit per grey level.
            return Self {
                gain: 1.0,
                offset: mid - lo,
            };
        }
        let gain = (Self::HIGH - Self::LOW) / span;
        Self {
            gain,
            offset: mid - gain * (lo + hi) / 2.0,
        }
    }

    /// Input value to working value (NaN and out-of-range to clipped values).
    fn to_working(self, v: f32) -> f32 {
        if v.is_nan() {
            return 0.0;
        }
        (self.gain * f64::from(v) + self.offset).clamp(0.0, 255.0) as f32
    }

    /// Working value back to the input's units.
    pub(super) fn to_units(self, w: f32) -> f32 {
        if self == Self::IDENTITY {
            return w;
        }
        ((f64::from(w) - self.offset) / self.gain) as f32
    }
}

enum Kind {
    Video {
        // Boxed: the reader is ~600 bytes, the stills variant a few words.
        reader: Box<FrameReader>,
        grey: GrayFrame,
        /// A colour palette the frames are inverted through (`None`: luma).
        colour: Option<Palette>,
    },
    Stills {
        files: Vec<PathBuf>,
        next: usize,
        /// The first still, read at open.
        first: Option<Vec<f32>>,
        options: SourceOptions,
    },
}

/// A run's frames: a video or stills.
pub(super) struct FrameSource {
    path: PathBuf,
    kind: Kind,
    w: usize,
    h: usize,
    units: Units,
    scale: WorkingScale,
    warnings: Vec<String>,
}

/// Whether `path` names stills (a folder, glob, sequence pattern or one
/// still file) rather than a video.
pub fn is_stills(path: &Path) -> bool {
    let Some(s) = path.to_str() else {
        return false;
    };
    if orchard_camera::stills::is_still_spec(s) {
        return true;
    }
    if !path.is_file() {
        return false;
    }
    let mut head = [0u8; 8];
    let n = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .unwrap_or(0);
    let head = &head[..n];
    head.starts_with(&[0xFF, 0xD8, 0xFF])
        || head.starts_with(b"II*\0")
        || head.starts_with(b"MM\0*")
        || head.starts_with(b"\x89PNG")
}

/// One still in its run's units: values, size, units, palette, warnings.
struct Still {
    data: Vec<f32>,
    w: usize,
    h: usize,
    units: Units,
    palette: Palette,
    warnings: Vec<String>,
}

/// Reads one still (see the module docs).
fn read_still(path: &Path, options: &SourceOptions) -> Result<Still, Error> {
    match read_radiometric_with(path, &options.radiometry) {
        Ok(mut f) => {
            let units = match f.unit {
                Unit::DegC | Unit::DegF => {
                    f.convert_to(Unit::DegF)?;
                    Units::DegF
                }
                Unit::RawCounts => Units::RawCounts,
                Unit::Grey => Units::Grey,
            };
            if units.is_radiometric()
                && let Some(p) = options.expected_palette
                && p != Palette::Grey
            {
                return Err(Error::BadInput {
                    path: path.to_path_buf(),
                    reason: format!(
                        "a radiometric still ({}), but the run is expected in the {} palette",
                        units.name(),
                        p.name()
                    ),
                });
            }
            Ok(Still {
                data: f.data,
                w: f.width as usize,
                h: f.height as usize,
                units,
                palette: Palette::Grey,
                warnings: f.warnings,
            })
        }
        Err(
            e @ (orchard_camera::Error::NotRadiometric { .. }
            | orchard_camera::Error::Unsupported { .. }),
        ) => {
            let mut still = read_picture(path, options, &e.to_string())?;
            still.warnings.insert(
                0,
                format!("{e}; its 8-bit picture is used as display grey (no radiometry)"),
            );
            Ok(still)
        }
        Err(e) => Err(e.into()),
    }
}

/// Warnings `"FILE: problem"` of the stills `files`, the same problem of
/// several files kept once, on its first file, with `" (and N more stills of
/// this run)"`; other warnings unchanged, in their order.
fn collapse_per_file(warnings: &[String], files: &[PathBuf]) -> Vec<String> {
    let names: std::collections::HashSet<String> =
        files.iter().map(|f| f.display().to_string()).collect();
    let split = |w: &str| -> Option<(usize, String)> {
        // The file is the prefix up to a ": " whose left side is a still of the run.
        w.match_indices(": ")
            .map(|(i, _)| i)
            .find(|&i| names.contains(&w[..i]))
            .map(|i| (i, w[i + 2..].to_string()))
    };
    let mut out: Vec<String> = Vec::new();
    let mut seen: std::collections::HashMap<String, (usize, usize)> =
        std::collections::HashMap::new();
    for w in warnings {
        match split(w) {
            Some((_, problem)) => match seen.get_mut(&problem) {
                Some((_, more)) => *more += 1,
                None => {
                    seen.insert(problem, (out.len(), 0));
                    out.push(w.clone());
                }
            },
            None => out.push(w.clone()),
        }
    }
    for (at, more) in seen.into_values() {
        if more > 0 {
            out[at].push_str(&format!(" (and {more} more stills of this run)"));
        }
    }
    out
}

/// An 8-bit picture (grey or a colour palette) to grey levels.
fn read_picture(path: &Path, options: &SourceOptions, why: &str) -> Result<Still, Error> {
    let img = image::open(path).map_err(|e| Error::BadInput {
        path: path.to_path_buf(),
        reason: format!("{why}; nor is it a readable picture ({e})"),
    })?;
    let rgb = img.to_rgb8();
    let (w, h) = (rgb.width() as usize, rgb.height() as usize);
    let (palette, data, warnings) = scalar_of_rgb(path, rgb.as_raw(), options.expected_palette)?;
    Ok(Still {
        data,
        w,
        h,
        units: Units::Grey,
        palette,
        warnings,
    })
}

/// Detects the palette of an RGB frame, checks it against `expected` and
/// inverts it to grey levels 0-255 (hotter = brighter for colour palettes).
fn scalar_of_rgb(
    path: &Path,
    rgb: &[u8],
    expected: Option<Palette>,
) -> Result<(Palette, Vec<f32>, Vec<String>), Error> {
    let bad = |reason: String| Error::BadInput {
        path: path.to_path_buf(),
        reason,
    };
    let detection = palette::detect(rgb).map_err(|e| bad(format!("palette problem: {e}")))?;
    let found = detection.palette;
    if let Some(want) = expected
        && want != found
    {
        return Err(bad(format!(
            "palette mismatch: the frames are in the {} palette (mean colour error {:.1}), the run is expected in {}",
            found.name(),
            detection.mean_error,
            want.name()
        )));
    }
    let mut warnings = Vec::new();
    if found != Palette::Grey {
        warnings.push(format!(
            "{}: colour palette {} inverted to a monotonic grey scale (mean colour error {:.1}); a radiometric file is better",
            path.display(),
            found.name(),
            detection.mean_error
        ));
    }
    let data = palette::invert(rgb, found)
        .into_iter()
        .map(|v| v * 255.0)
        .collect();
    Ok((found, data, warnings))
}

impl FrameSource {
    /// Opens a video or a run of stills (see the module docs).
    ///
    /// # Errors
    /// [`Error::Video`] for a video that cannot be opened, [`Error::Camera`] for a
    /// still spec or the first still, [`Error::BadInput`] for a palette problem.
    pub(super) fn open(path: &Path, options: &SourceOptions) -> Result<Self, Error> {
        if is_stills(path) {
            Self::open_stills(path, options)
        } else {
            Self::open_video(path, options)
        }
    }

    fn open_video(path: &Path, options: &SourceOptions) -> Result<Self, Error> {
        let reader = FrameReader::open(path)?;
        let (w, h) = (reader.width(), reader.height());
        let mut warnings = Vec::new();
        let colour_expected = options.expected_palette.is_some_and(|p| p != Palette::Grey);
        let mut colour = None;
        if colour_expected || options.check_video_palette {
            let rgb = orchard_video::first_frame_rgb(path)?;
            let (palette, _, w) = scalar_of_rgb(path, &rgb.data, options.expected_palette)?;
            warnings.extend(w);
            if palette != Palette::Grey {
                colour = Some(palette);
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            kind: Kind::Video {
                reader: Box::new(reader),
                grey: GrayFrame::empty(),
                colour,
            },
            w,
            h,
            units: Units::Grey,
            scale: WorkingScale::IDENTITY,
            warnings,
        })
    }

    fn open_stills(path: &Path, options: &SourceOptions) -> Result<Self, Error> {
        let spec = path.to_str().ok_or_else(|| Error::BadInput {
            path: path.to_path_buf(),
            reason: "the path is not valid UTF-8".into(),
        })?;
        let files = orchard_camera::list_stills(spec)?;
        let first_path = files.first().cloned().ok_or_else(|| Error::BadInput {
            path: path.to_path_buf(),
            reason: "no still".into(),
        })?;
        let first = read_still(&first_path, options)?;
        let scale = if first.units.is_radiometric() {
            WorkingScale::of_first_frame(&first.data)
        } else {
            WorkingScale::IDENTITY
        };
        Ok(Self {
            path: path.to_path_buf(),
            w: first.w,
            h: first.h,
            units: first.units,
            scale,
            warnings: first.warnings,
            kind: Kind::Stills {
                files,
                next: 0,
                first: Some(first.data),
                options: SourceOptions {
                    expected_palette: options.expected_palette.or(Some(first.palette)),
                    ..options.clone()
                },
            },
        })
    }

    /// The path opened (the video, or the still spec).
    pub(super) fn path(&self) -> &Path {
        &self.path
    }

    /// Frame width, pixels.
    pub(super) fn width(&self) -> usize {
        self.w
    }

    /// Frame height, pixels.
    pub(super) fn height(&self) -> usize {
        self.h
    }

    /// The units of the input (and of the panorama).
    pub(super) fn units(&self) -> Units {
        self.units
    }

    /// The map from the input's units to the working scale.
    pub(super) fn scale(&self) -> WorkingScale {
        self.scale
    }

    /// Whether every working value is an integer grey level (8-bit input):
    /// the small frames are then rounded to whole levels as the 8-bit
    /// stitcher always did.
    pub(super) fn integer_levels(&self) -> bool {
        self.scale == WorkingScale::IDENTITY
    }

    /// Frames per second (0 for stills, whose times are their indices).
    pub(super) fn fps(&self) -> f64 {
        match &self.kind {
            Kind::Video { reader, .. } => reader.fps(),
            Kind::Stills { .. } => 0.0,
        }
    }

    /// The number of frames, when known before reading them.
    pub(super) fn frame_count(&self) -> Option<u64> {
        match &self.kind {
            Kind::Video { reader, .. } => reader.frame_count(),
            Kind::Stills { files, .. } => Some(files.len() as u64),
        }
    }

    /// Problems met so far (lost video frames, still warnings), each naming the
    /// file; the same problem of many stills of a run is one warning naming
    /// the first still and how many more have it.
    pub(super) fn warnings(&self) -> Vec<String> {
        let mut w = match &self.kind {
            Kind::Stills { files, .. } => collapse_per_file(&self.warnings, files),
            Kind::Video { .. } => self.warnings.clone(),
        };
        if let Kind::Video { reader, .. } = &self.kind {
            w.extend(reader.warnings().iter().cloned());
        }
        w
    }

    /// Reads the next frame into `frame`; `false` at the end.
    ///
    /// # Errors
    /// Video errors, or a still that cannot be read or differs from the
    /// first one in size, unit or palette ([`Error::BadInput`], naming the file).
    pub(super) fn next_frame_into(&mut self, frame: &mut Frame) -> Result<bool, Error> {
        let scale = self.scale;
        match &mut self.kind {
            Kind::Video {
                reader,
                grey,
                colour: None,
            } => {
                if !reader.next_frame_into(grey)? {
                    return Ok(false);
                }
                frame.index = grey.index;
                frame.t_s = grey.t_s;
                frame.data.clear();
                frame.data.extend(grey.data.iter().map(|&v| f32::from(v)));
                Ok(true)
            }
            Kind::Video {
                reader,
                colour: Some(p),
                ..
            } => {
                let Some(rgb) = reader.next_rgb_frame()? else {
                    return Ok(false);
                };
                frame.index = rgb.index;
                frame.t_s = rgb.t_s;
                frame.data.clear();
                frame.data.extend(
                    palette::invert(&rgb.data, *p)
                        .into_iter()
                        .map(|v| v * 255.0),
                );
                Ok(true)
            }
            Kind::Stills {
                files,
                next,
                first,
                options,
            } => {
                let Some(file) = files.get(*next).cloned() else {
                    return Ok(false);
                };
                let data = match first.take() {
                    Some(d) => d,
                    None => {
                        let s = read_still(&file, options)?;
                        let reason = if (s.w, s.h) != (self.w, self.h) {
                            Some(format!(
                                "a {}x{} still in a run of {}x{} stills",
                                s.w, s.h, self.w, self.h
                            ))
                        } else if s.units != self.units {
                            Some(format!(
                                "a still in {} in a run in {}",
                                s.units.name(),
                                self.units.name()
                            ))
                        } else {
                            None
                        };
                        if let Some(reason) = reason {
                            return Err(Error::BadInput { path: file, reason });
                        }
                        self.warnings.extend(s.warnings);
                        s.data
                    }
                };
                frame.index = *next;
                frame.t_s = *next as f64;
                frame.data.clear();
                frame.data.extend(data.iter().map(|&v| scale.to_working(v)));
                *next += 1;
                Ok(true)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn working_scale_round_trips_and_keeps_the_first_frame_unclipped() {
        let data: Vec<f32> = (0..1000).map(|i| 3000.0 + i as f32 * 0.7).collect();
        let s = WorkingScale::of_first_frame(&data);
        for &v in &data {
            let w = s.to_working(v);
            assert!(w > 90.0 && w < 165.0, "{v} -> {w}");
            let back = s.to_units(w);
            assert!((back - v).abs() < 1e-3 * v.abs(), "{v} -> {w} -> {back}");
        }
        // 1st and 99th percentiles land on the documented working values.
        assert!((s.to_working(3000.0 + 10.0 * 0.7) - 107.5).abs() < 1e-3);
        assert_eq!(s.to_working(f32::NAN), 0.0);
        let c = WorkingScale::of_first_frame(&[5.0; 16]);
        assert_eq!(c.to_working(5.0), 127.5);
        assert_eq!(c.to_units(127.5), 5.0);
    }

    #[test]
    fn the_same_problem_of_many_stills_is_one_warning() {
        let files: Vec<PathBuf> = (0..4)
            .map(|k| PathBuf::from(format!("run/f{k}.png")))
            .collect();
        let w = vec![
            "run/f0.png: no radiometry".to_string(),
            "run/f1.png: no radiometry".to_string(),
            "run/f1.png: constant image".to_string(),
            "something else: no radiometry".to_string(),
            "run/f3.png: no radiometry".to_string(),
        ];
        assert_eq!(
            collapse_per_file(&w, &files),
            [
                "run/f0.png: no radiometry (and 2 more stills of this run)",
                "run/f1.png: constant image",
                "something else: no radiometry",
            ]
        );
    }
}
