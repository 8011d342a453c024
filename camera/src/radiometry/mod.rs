//! Radiometric stills: one entry point, [`read_radiometric`], for FLIR FFF and
//! DJI R-JPEGs, 16-bit and float TIFF, and 16-bit PNG.
//!
//! # Method
//! The kind is detected by content, never by file name: a JPEG with APP1
//! `FLIR\0` segments is FLIR FFF ([`flir`]), a DJI JPEG with APP3/APP4 thermal
//! segments is DJI ([`dji`]), `II*\0`/`MM\0*` is TIFF, `\x89PNG` is PNG.
//!
//! | input | unit of [`RadiometricFrame::data`] |
//! |---|---|
//! | FLIR FFF R-JPEG | deg C, from the full Planck/atmosphere/window model |
//! | DJI R-JPEG | raw counts (no validated model; see [`dji`]) |
//! | 16-bit TIFF/PNG | raw counts, or `gain * v + offset` in the unit of [`RadiometryOptions::scale`] |
//! | float TIFF | as stored: the unit written by `orchard radiometry` in the TIFF's ImageDescription (`unit=degF`), else [`RadiometryOptions::float_unit`] (default deg C) |
//! | 8-bit grey TIFF/PNG | grey levels |
//!
//! The scale of a 16-bit TIFF depends on the camera's export: FLIR radiometric
//! TIFFs in "TLinear" high resolution are 0.04 K per count
//! ([`LinearScale::FLIR_TLINEAR_HIGH_RES`]: `v * 0.04 - 273.15` deg C), in low
//! resolution 0.4 K per count ([`LinearScale::FLIR_TLINEAR_LOW_RES`]).
//! The file does not say which, so the caller chooses (the manifest does).

pub mod dji;
pub mod dji_sdk;
pub mod flir;

use std::io::Cursor;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::Error;
use crate::jpeg;

/// The unit of a frame's values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Unit {
    /// Degrees Celsius.
    #[serde(rename = "degC")]
    DegC,
    /// Degrees Fahrenheit.
    #[serde(rename = "degF")]
    DegF,
    /// Raw sensor counts, monotonic in radiance, no temperature model.
    #[serde(rename = "raw_counts")]
    RawCounts,
    /// Display grey levels (not radiometric).
    #[serde(rename = "grey")]
    Grey,
}

impl Unit {
    /// The unit's name as in `frames.json` (`"degC"`, `"degF"`, `"raw_counts"`, `"grey"`).
    pub fn name(self) -> &'static str {
        match self {
            Unit::DegC => "degC",
            Unit::DegF => "degF",
            Unit::RawCounts => "raw_counts",
            Unit::Grey => "grey",
        }
    }

    /// True for a temperature unit.
    pub fn is_temperature(self) -> bool {
        matches!(self, Unit::DegC | Unit::DegF)
    }
}

/// The container the frame came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Format {
    /// FLIR FFF radiometric JPEG.
    FlirFff,
    /// DJI radiometric JPEG.
    Dji,
    /// TIFF.
    Tiff,
    /// PNG.
    Png,
}

impl Format {
    /// The name used in JSON (`"flir-fff"`, `"dji"`, `"tiff"`, `"png"`).
    pub fn name(self) -> &'static str {
        match self {
            Format::FlirFff => "flir-fff",
            Format::Dji => "dji",
            Format::Tiff => "tiff",
            Format::Png => "png",
        }
    }
}

/// A linear map from stored values to a unit: `value = gain * stored + offset`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LinearScale {
    /// Units per stored count.
    pub gain: f64,
    /// Value of a stored 0.
    pub offset: f64,
    /// The unit of the result.
    pub unit: Unit,
}

impl LinearScale {
    /// FLIR radiometric TIFF, TLinear high resolution: 0.04 K per count.
    pub const FLIR_TLINEAR_HIGH_RES: LinearScale = LinearScale {
        gain: 0.04,
        offset: -273.15,
        unit: Unit::DegC,
    };
    /// FLIR radiometric TIFF, TLinear low resolution: 0.4 K per count.
    pub const FLIR_TLINEAR_LOW_RES: LinearScale = LinearScale {
        gain: 0.4,
        offset: -273.15,
        unit: Unit::DegC,
    };
}

/// Options of [`read_radiometric_with`]. Every `Option` field is unset by
/// default, which keeps the file's value.
///
/// For FLIR stills, set at least `emissivity` and `object_distance_m`: files
/// often carry E = 1.00 and a default distance (the Zenmuse XT2 sample here
/// says 20 m). On that sample, E 1.00 -> 0.95 raises the mean reading by
/// 0.5 deg C (scene ~31 deg C, reflected 22 deg C); the error grows with the
/// gap between the object and the reflected temperature.
/// `atmospheric_temp_c` and `relative_humidity` matter over long distances,
/// `reflected_temp_c` (the sky's apparent temperature outdoors) for low
/// emissivities.
#[derive(Debug, Clone, Default)]
pub struct RadiometryOptions {
    /// Object emissivity (0, 1].
    pub emissivity: Option<f64>,
    /// Camera-to-object distance, metres.
    pub object_distance_m: Option<f64>,
    /// Reflected apparent temperature, deg C.
    pub reflected_temp_c: Option<f64>,
    /// Air temperature, deg C.
    pub atmospheric_temp_c: Option<f64>,
    /// Relative humidity, fraction [0, 1].
    pub relative_humidity: Option<f64>,
    /// IR window temperature, deg C.
    pub ir_window_temp_c: Option<f64>,
    /// IR window transmission (0, 1].
    pub ir_window_transmission: Option<f64>,
    /// Scale of 16-bit TIFF/PNG counts. By default none: raw counts.
    pub scale: Option<LinearScale>,
    /// Unit of a float TIFF without an `orchard` unit tag. By default `None`,
    /// which means deg C (FLIR Thermal Studio, DJI Thermal Analysis Tool).
    pub float_unit: Option<Unit>,
}

/// Parameters of the conversion, as used (the file's values with the
/// options' overrides), for reports.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Parameters {
    /// Emissivity.
    pub emissivity: Option<f64>,
    /// Object distance, metres.
    pub object_distance_m: Option<f64>,
    /// Reflected apparent temperature, deg C.
    pub reflected_temp_c: Option<f64>,
    /// Atmospheric temperature, deg C.
    pub atmospheric_temp_c: Option<f64>,
    /// Relative humidity, fraction.
    pub relative_humidity: Option<f64>,
    /// IR window temperature, deg C.
    pub ir_window_temp_c: Option<f64>,
    /// IR window transmission.
    pub ir_window_transmission: Option<f64>,
    /// Planck constants (FLIR).
    pub planck: Option<flir::Planck>,
    /// Atmospheric constants (FLIR).
    pub atmosphere: Option<flir::AtmosphericConstants>,
    /// Atmospheric transmission over the object distance (FLIR model).
    pub atmospheric_transmission: Option<f64>,
    /// Linear scale applied (TIFF/PNG).
    pub scale: Option<LinearScale>,
    /// Size of the 8-bit preview JPEG, when different from the raw size.
    pub preview_size: Option<[u32; 2]>,
    /// How the raw image was stored in the file.
    pub raw_storage: Option<String>,
}

/// One radiometric frame.
#[derive(Debug, Clone, Serialize)]
pub struct RadiometricFrame {
    /// The file read.
    pub source: PathBuf,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Values row-major, in `unit` (NaN where undefined).
    #[serde(skip)]
    pub data: Vec<f32>,
    /// Raw 16-bit values when the file holds them (FLIR, DJI, 16-bit TIFF/PNG).
    #[serde(skip)]
    pub raw: Option<Vec<u16>>,
    /// Unit of `data`.
    pub unit: Unit,
    /// Container kind.
    pub format: Format,
    /// Camera model, when the file says.
    pub camera: Option<String>,
    /// Conversion parameters.
    pub parameters: Parameters,
    /// Problems found (each names the file).
    pub warnings: Vec<String>,
}

/// Min, max and mean of the finite values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stats {
    /// Smallest finite value.
    pub min: f64,
    /// Largest finite value.
    pub max: f64,
    /// Mean of the finite values.
    pub mean: f64,
    /// Number of finite values.
    pub finite: usize,
}

impl RadiometricFrame {
    /// Statistics of the finite values (`None` when there is none).
    pub fn stats(&self) -> Option<Stats> {
        let (mut lo, mut hi, mut sum, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize);
        for &v in &self.data {
            if v.is_finite() {
                let v = f64::from(v);
                lo = lo.min(v);
                hi = hi.max(v);
                sum += v;
                n += 1;
            }
        }
        (n > 0).then(|| Stats {
            min: lo,
            max: hi,
            mean: sum / n as f64,
            finite: n,
        })
    }

    /// Converts a temperature frame to another temperature unit in place.
    ///
    /// # Errors
    /// [`Error::Unsupported`] when the frame is not in a temperature unit
    /// (raw counts cannot become degrees without a model).
    pub fn convert_to(&mut self, unit: Unit) -> Result<(), Error> {
        match (self.unit, unit) {
            (a, b) if a == b => Ok(()),
            (Unit::DegC, Unit::DegF) => {
                self.data.iter_mut().for_each(|v| *v = *v * 1.8 + 32.0);
                self.unit = Unit::DegF;
                Ok(())
            }
            (Unit::DegF, Unit::DegC) => {
                self.data.iter_mut().for_each(|v| *v = (*v - 32.0) / 1.8);
                self.unit = Unit::DegC;
                Ok(())
            }
            (from, to) => Err(Error::Unsupported {
                path: self.source.clone(),
                reason: format!(
                    "cannot convert {} to {}: no validated temperature model for this camera",
                    from.name(),
                    to.name()
                ),
            }),
        }
    }

    fn check_constant(&mut self) {
        if let Some(s) = self.stats() {
            if s.max == s.min {
                self.warnings.push(format!(
                    "{}: constant image (every pixel is {}): no thermal contrast",
                    self.source.display(),
                    s.min
                ));
            }
        } else {
            self.warnings.push(format!(
                "{}: no finite value in the image",
                self.source.display()
            ));
        }
    }
}

/// Reads a radiometric still with the file's own parameters.
///
/// # Errors
/// See [`read_radiometric_with`].
///
/// # Example
/// ```no_run
/// let f = orchard_camera::read_radiometric(std::path::Path::new("DJI_0001_R.JPG"))?;
/// println!("{}x{} in {}", f.width, f.height, f.unit.name());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn read_radiometric(path: &Path) -> Result<RadiometricFrame, Error> {
    read_radiometric_with(path, &RadiometryOptions::default())
}

/// Reads a radiometric still, the kind detected by content.
///
/// # Errors
/// - [`Error::Io`]: the file cannot be read.
/// - [`Error::Truncated`]: a JPEG segment, FLIR record or raw image is cut off.
/// - [`Error::NotRadiometric`]: a JPEG with no FLIR or DJI thermal segments.
/// - [`Error::Unsupported`] / [`Error::Decode`] / [`Error::Invalid`]: other kinds or
///   broken structures; an override out of range ([`Error::Invalid`]).
pub fn read_radiometric_with(
    path: &Path,
    options: &RadiometryOptions,
) -> Result<RadiometricFrame, Error> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    read_radiometric_bytes(&bytes, path, options)
}

/// As [`read_radiometric_with`], on bytes already in memory (`path` names
/// them in messages).
///
/// # Errors
/// See [`read_radiometric_with`].
pub fn read_radiometric_bytes(
    bytes: &[u8],
    path: &Path,
    options: &RadiometryOptions,
) -> Result<RadiometricFrame, Error> {
    let mut frame = if jpeg::is_jpeg(bytes) {
        read_jpeg(bytes, path, options)?
    } else if bytes.starts_with(b"II*\0") || bytes.starts_with(b"MM\0*") {
        read_tiff(bytes, path, options)?
    } else if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        read_png(bytes, path, options)?
    } else if bytes.is_empty() {
        return Err(Error::Truncated {
            path: path.to_path_buf(),
            what: "the file is empty".into(),
        });
    } else {
        return Err(Error::Unsupported {
            path: path.to_path_buf(),
            reason: "not a JPEG, TIFF or PNG".into(),
        });
    };
    frame.check_constant();
    Ok(frame)
}

fn read_jpeg(
    bytes: &[u8],
    path: &Path,
    options: &RadiometryOptions,
) -> Result<RadiometricFrame, Error> {
    let segs = jpeg::segments(bytes, path)?;
    let mut warnings = Vec::new();
    if !segs.reached_sos {
        warnings.push(format!(
            "{}: the JPEG ends before its image data (truncated preview)",
            path.display()
        ));
    }
    let exif_camera = crate::exif::camera_from_segments(&segs);
    if flir::has_flir_segments(&segs) {
        let d = flir::read(&segs, path)?;
        let preview = dji::preview_size(&segs).filter(|&p| p != (d.width, d.height));
        let Some(mut model) = d.model else {
            return Err(Error::NotRadiometric {
                path: path.to_path_buf(),
                reason: "the FLIR FFF data has no CameraInfo record (no Planck constants)".into(),
            });
        };
        apply_overrides(&mut model, options);
        model.validate().map_err(|reason| Error::Invalid {
            path: path.to_path_buf(),
            what: "FLIR object parameters",
            reason,
        })?;
        let data = model.temperatures_c(&d.raw);
        let n_nan = data.iter().filter(|v| v.is_nan()).count();
        if n_nan > 0 {
            warnings.push(format!(
                "{}: {n_nan} pixels have no temperature (raw value below the modelled background)",
                path.display()
            ));
        }
        let camera = match (d.camera_model, exif_camera) {
            (Some(m), _) => Some(m),
            (None, Some(e)) => Some(e),
            (None, None) => None,
        };
        // Transmission over the whole distance: the two halves of the model.
        let tau = model.tau_half() * model.tau_half();
        return Ok(RadiometricFrame {
            source: path.to_path_buf(),
            width: d.width,
            height: d.height,
            data,
            raw: Some(d.raw),
            unit: Unit::DegC,
            format: Format::FlirFff,
            camera,
            parameters: Parameters {
                emissivity: Some(model.emissivity),
                object_distance_m: Some(model.object_distance_m),
                reflected_temp_c: Some(model.reflected_temp_c),
                atmospheric_temp_c: Some(model.atmospheric_temp_c),
                relative_humidity: Some(model.relative_humidity),
                ir_window_temp_c: Some(model.ir_window_temp_c),
                ir_window_transmission: Some(model.ir_window_transmission),
                planck: Some(model.planck),
                atmosphere: Some(model.atmosphere),
                atmospheric_transmission: Some(tau),
                scale: None,
                preview_size: preview.map(|(w, h)| [w, h]),
                raw_storage: Some(d.raw_storage.to_string()),
            },
            warnings,
        });
    }
    if dji::looks_dji(&segs, bytes.len()) {
        let d = dji::read(&segs, path)?;
        let sdk = std::env::var_os(dji::DJI_TSDK_ENV).map(PathBuf::from);
        let measured = match &sdk {
            Some(p) => match dji_sdk::temperatures_c(p, bytes, &d.raw, d.width, d.height) {
                Ok(t) => Some(t),
                Err(e) => {
                    warnings.push(format!(
                        "{}: {}={}: {e}; values are raw counts",
                        path.display(),
                        dji::DJI_TSDK_ENV,
                        p.display()
                    ));
                    None
                }
            },
            None => {
                warnings.push(format!(
                    "{}: DJI R-JPEG: values are raw counts (monotonic in radiance); set {} to DJI's Thermal SDK libdirp.so for temperatures",
                    path.display(),
                    dji::DJI_TSDK_ENV
                ));
                None
            }
        };
        let (data, unit) = match measured {
            Some(t) => (t, Unit::DegC),
            None => (
                d.raw.iter().map(|&v| f32::from(v)).collect(),
                Unit::RawCounts,
            ),
        };
        let preview = d.preview.filter(|&p| p != (d.width, d.height));
        return Ok(RadiometricFrame {
            source: path.to_path_buf(),
            width: d.width,
            height: d.height,
            data,
            raw: Some(d.raw),
            unit,
            format: Format::Dji,
            camera: exif_camera,
            parameters: Parameters {
                emissivity: d.params.map(|p| p.emissivity),
                object_distance_m: d.params.map(|p| p.object_distance_m),
                reflected_temp_c: d.params.map(|p| p.reflected_temp_c),
                atmospheric_temp_c: d.params.map(|p| p.ambient_temp_c),
                relative_humidity: d.params.map(|p| p.relative_humidity),
                preview_size: preview.map(|(w, h)| [w, h]),
                raw_storage: Some(format!("APP{} little-endian u16", d.app)),
                ..Parameters::default()
            },
            warnings,
        });
    }
    Err(Error::NotRadiometric {
        path: path.to_path_buf(),
        reason: "a JPEG without FLIR FFF (APP1 \"FLIR\") or DJI thermal (APP3) segments: an 8-bit picture, not radiometric data".into(),
    })
}

fn apply_overrides(m: &mut flir::FlirModel, o: &RadiometryOptions) {
    if let Some(v) = o.emissivity {
        m.emissivity = v;
    }
    if let Some(v) = o.object_distance_m {
        m.object_distance_m = v;
    }
    if let Some(v) = o.reflected_temp_c {
        m.reflected_temp_c = v;
    }
    if let Some(v) = o.atmospheric_temp_c {
        m.atmospheric_temp_c = v;
    }
    if let Some(v) = o.relative_humidity {
        m.relative_humidity = v;
    }
    if let Some(v) = o.ir_window_temp_c {
        m.ir_window_temp_c = v;
    }
    if let Some(v) = o.ir_window_transmission {
        m.ir_window_transmission = v;
    }
}

/// The `unit=...` tag `orchard` writes into a float TIFF's ImageDescription.
const UNIT_TAG: &str = "orchard unit=";

fn unit_from_description(s: &str) -> Option<Unit> {
    let rest = &s[s.find(UNIT_TAG)? + UNIT_TAG.len()..];
    let name: String = rest
        .chars()
        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
        .collect();
    [Unit::DegC, Unit::DegF, Unit::RawCounts, Unit::Grey]
        .into_iter()
        .find(|u| u.name() == name)
}

fn frame_from_counts(
    path: &Path,
    format: Format,
    (width, height): (u32, u32),
    raw: Vec<u16>,
    options: &RadiometryOptions,
) -> RadiometricFrame {
    let (data, unit) = match options.scale {
        Some(s) => (
            raw.iter()
                .map(|&v| (s.gain * f64::from(v) + s.offset) as f32)
                .collect(),
            s.unit,
        ),
        None => (raw.iter().map(|&v| f32::from(v)).collect(), Unit::RawCounts),
    };
    RadiometricFrame {
        source: path.to_path_buf(),
        width,
        height,
        data,
        raw: Some(raw),
        unit,
        format,
        camera: None,
        parameters: Parameters {
            scale: options.scale,
            ..Parameters::default()
        },
        warnings: Vec::new(),
    }
}

fn read_tiff(
    bytes: &[u8],
    path: &Path,
    options: &RadiometryOptions,
) -> Result<RadiometricFrame, Error> {
    use tiff::decoder::{Decoder, DecodingResult};
    let dec_err = |e: tiff::TiffError| {
        let message = e.to_string();
        if message.contains("end of file")
            || message.contains("UnexpectedEof")
            || message.contains("failed to fill")
        {
            Error::Truncated {
                path: path.to_path_buf(),
                what: format!("TIFF image data ({message})"),
            }
        } else {
            Error::Decode {
                path: path.to_path_buf(),
                format: "TIFF",
                message,
            }
        }
    };
    let mut dec = Decoder::new(Cursor::new(bytes)).map_err(dec_err)?;
    let (w, h) = dec.dimensions().map_err(dec_err)?;
    let ct = dec.colortype().map_err(dec_err)?;
    if !matches!(ct, tiff::ColorType::Gray(_)) {
        return Err(Error::Unsupported {
            path: path.to_path_buf(),
            reason: format!(
                "a {ct:?} TIFF: radiometric TIFFs have one grey band (a colour TIFF is a palette rendering)"
            ),
        });
    }
    let description = dec
        .get_tag_ascii_string(tiff::tags::Tag::ImageDescription)
        .ok();
    let img = dec.read_image().map_err(dec_err)?;
    let n = (w as usize) * (h as usize);
    let float_frame = |data: Vec<f32>| {
        let unit = description
            .as_deref()
            .and_then(unit_from_description)
            .or(options.float_unit)
            .unwrap_or(Unit::DegC);
        RadiometricFrame {
            source: path.to_path_buf(),
            width: w,
            height: h,
            data,
            raw: None,
            unit,
            format: Format::Tiff,
            camera: None,
            parameters: Parameters::default(),
            warnings: Vec::new(),
        }
    };
    let frame = match img {
        DecodingResult::U16(v) => frame_from_counts(path, Format::Tiff, (w, h), v, options),
        DecodingResult::U8(v) => {
            let mut f = frame_from_counts(
                path,
                Format::Tiff,
                (w, h),
                v.iter().map(|&x| u16::from(x)).collect(),
                &RadiometryOptions::default(),
            );
            f.unit = Unit::Grey;
            f.raw = None;
            f
        }
        DecodingResult::F32(v) => float_frame(v),
        DecodingResult::F64(v) => float_frame(v.iter().map(|&x| x as f32).collect()),
        other => {
            return Err(Error::Unsupported {
                path: path.to_path_buf(),
                reason: format!("TIFF sample type {:?}", std::mem::discriminant(&other)),
            });
        }
    };
    if frame.data.len() != n {
        return Err(Error::Invalid {
            path: path.to_path_buf(),
            what: "TIFF",
            reason: format!("{} samples for a {w}x{h} image", frame.data.len()),
        });
    }
    Ok(frame)
}

fn read_png(
    bytes: &[u8],
    path: &Path,
    options: &RadiometryOptions,
) -> Result<RadiometricFrame, Error> {
    let img = image::load_from_memory_with_format(bytes, image::ImageFormat::Png).map_err(|e| {
        let message = e.to_string();
        if message.to_ascii_lowercase().contains("eof") || message.contains("end of") {
            Error::Truncated {
                path: path.to_path_buf(),
                what: format!("PNG image data ({message})"),
            }
        } else {
            Error::Decode {
                path: path.to_path_buf(),
                format: "PNG",
                message,
            }
        }
    })?;
    let (w, h) = (img.width(), img.height());
    match img {
        image::DynamicImage::ImageLuma16(b) => Ok(frame_from_counts(
            path,
            Format::Png,
            (w, h),
            b.into_raw(),
            options,
        )),
        image::DynamicImage::ImageLuma8(b) => {
            let mut f = frame_from_counts(
                path,
                Format::Png,
                (w, h),
                b.into_raw().into_iter().map(u16::from).collect(),
                &RadiometryOptions::default(),
            );
            f.unit = Unit::Grey;
            f.raw = None;
            Ok(f)
        }
        other => Err(Error::Unsupported {
            path: path.to_path_buf(),
            reason: format!(
                "a {:?} PNG: radiometric PNGs are 16-bit grey (a colour PNG is a palette rendering: see the palette module)",
                other.color()
            ),
        }),
    }
}

/// Writes a frame as a one-band float32 TIFF whose ImageDescription carries
/// the unit (`orchard unit=degF`), so [`read_radiometric`] reads it back in
/// the same unit.
///
/// # Errors
/// [`Error::Io`] or [`Error::Decode`] (encoder error) when writing fails.
pub fn write_tiff_f32(path: &Path, frame: &RadiometricFrame) -> Result<(), Error> {
    use tiff::encoder::{TiffEncoder, colortype::Gray32Float};
    let enc_err = |e: tiff::TiffError| Error::Decode {
        path: path.to_path_buf(),
        format: "TIFF (writing)",
        message: e.to_string(),
    };
    let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = std::io::BufWriter::new(file);
    let mut enc = TiffEncoder::new(&mut w).map_err(enc_err)?;
    let mut img = enc
        .new_image::<Gray32Float>(frame.width, frame.height)
        .map_err(enc_err)?;
    let desc = format!(
        "{UNIT_TAG}{} source={}",
        frame.unit.name(),
        frame
            .source
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    );
    img.encoder()
        .write_tag(tiff::tags::Tag::ImageDescription, desc.as_str())
        .map_err(enc_err)?;
    img.write_data(&frame.data).map_err(enc_err)?;
    use std::io::Write;
    w.flush().map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_tag_round_trip() {
        assert_eq!(
            unit_from_description("orchard unit=degF source=a.jpg"),
            Some(Unit::DegF)
        );
        assert_eq!(
            unit_from_description("orchard unit=raw_counts"),
            Some(Unit::RawCounts)
        );
        assert_eq!(unit_from_description("FLIR"), None);
    }

    #[test]
    fn float_tiff_round_trip_keeps_the_unit() -> Result<(), Box<dyn std::error::Error>> {
        let dir = tempfile::tempdir()?;
        let p = dir.path().join("t.tiff");
        let frame = RadiometricFrame {
            source: p.clone(),
            width: 3,
            height: 2,
            data: vec![70.0, 71.5, 72.0, 80.25, 90.0, f32::NAN],
            raw: None,
            unit: Unit::DegF,
            format: Format::Tiff,
            camera: None,
            parameters: Parameters::default(),
            warnings: vec![],
        };
        write_tiff_f32(&p, &frame)?;
        let back = read_radiometric(&p)?;
        assert_eq!(back.unit, Unit::DegF);
        assert_eq!((back.width, back.height), (3, 2));
        assert_eq!(&back.data[..5], &frame.data[..5]);
        assert!(back.data[5].is_nan());
        Ok(())
    }

    #[test]
    fn sixteen_bit_png_with_flir_scale() -> Result<(), Box<dyn std::error::Error>> {
        let dir = tempfile::tempdir()?;
        let p = dir.path().join("t.png");
        // 300 K = 7500 counts at 0.04 K/count.
        let img =
            image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(2, 1, vec![7500, 7525])
                .ok_or("buffer")?;
        img.save(&p)?;
        let opts = RadiometryOptions {
            scale: Some(LinearScale::FLIR_TLINEAR_HIGH_RES),
            ..Default::default()
        };
        let f = read_radiometric_with(&p, &opts)?;
        assert_eq!(f.unit, Unit::DegC);
        assert!(
            (f.data[0] - 26.85).abs() < 1e-4 && (f.data[1] - 27.85).abs() < 1e-4,
            "{:?}",
            f.data
        );
        let raw = read_radiometric(&p)?;
        assert_eq!(raw.unit, Unit::RawCounts);
        assert_eq!(raw.data, vec![7500.0, 7525.0]);
        Ok(())
    }
}
