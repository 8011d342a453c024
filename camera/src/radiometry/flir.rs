//! FLIR FFF radiometric JPEGs (Zenmuse XT/XT2/XT R, Vue Pro R and Duo Pro R
//! stills, E-series and T-series handhelds).
//!
//! # Method
//! The FFF file is split over APP1 segments that start `FLIR\0`, a version
//! byte, the part number and the last part number; the parts are joined in
//! order. The FFF header (64 bytes, `FFF\0`) gives the record directory
//! (32-byte entries: type, subtype, version, id, offset, length, ...); its byte
//! order is the one in which the format version reads 100..199. Record type 1
//! (RawData) holds width and height at 16-bit words 1 and 2 and, from byte
//! 0x20, the raw image: little-endian 16-bit words (exiftool labels these
//! "TIFF" because it adds a TIFF header when extracting) or a 16-bit PNG whose
//! words most cameras write byte-swapped. Record type 0x20 (CameraInfo) holds
//! the object parameters and the Planck constants (offsets as documented in
//! exiftool's `FLIR.pm`; temperatures in kelvin, humidity as a fraction).
//!
//! Temperatures use the full model of Minkina & Dudzik, in the form of
//! Tattersall's `Thermimage::raw2temp` (also used by Flirpy and
//! thermal_parser): the raw signal is corrected for the emissivity, the
//! reflected radiation, the atmosphere's emission and transmission over the
//! object distance (humidity-dependent, FLIR's two-term model with
//! alpha1/2, beta1/2, X) and the IR window's emission and transmission; the
//! object signal is turned into a temperature with
//! `T = B / ln(R1 / (R2 (S + O)) + F)`.

use std::path::Path;

use serde::Serialize;

use crate::Error;
use crate::jpeg::Segments;

/// Planck constants of a FLIR camera's calibration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Planck {
    /// R1.
    pub r1: f64,
    /// R2.
    pub r2: f64,
    /// B (kelvin).
    pub b: f64,
    /// F.
    pub f: f64,
    /// O (raw counts offset).
    pub o: f64,
}

/// FLIR's atmospheric-transmission constants.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AtmosphericConstants {
    /// Alpha1.
    pub alpha1: f64,
    /// Alpha2.
    pub alpha2: f64,
    /// Beta1.
    pub beta1: f64,
    /// Beta2.
    pub beta2: f64,
    /// X (mix of the two terms).
    pub x: f64,
}

/// Everything the FLIR temperature model needs.
///
/// The object parameters (`emissivity`, `object_distance_m`,
/// `reflected_temp_c`, `atmospheric_temp_c`, `relative_humidity`) come from the
/// file, and the file's values are often defaults (E = 1.00 and a fixed
/// distance on Zenmuse XT2 stills): set them for the scene (leaf canopy
/// E ~ 0.95-0.98, the camera-to-canopy distance, the air temperature and
/// humidity, the sky/reflected temperature) with
/// [`super::RadiometryOptions`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlirModel {
    /// Planck constants.
    pub planck: Planck,
    /// Atmospheric-transmission constants.
    pub atmosphere: AtmosphericConstants,
    /// Object emissivity, 0 < E <= 1.
    pub emissivity: f64,
    /// Camera-to-object distance, metres.
    pub object_distance_m: f64,
    /// Reflected apparent temperature, deg C.
    pub reflected_temp_c: f64,
    /// Atmospheric temperature, deg C.
    pub atmospheric_temp_c: f64,
    /// IR window temperature, deg C.
    pub ir_window_temp_c: f64,
    /// IR window transmission, 0 < t <= 1 (1 = no window).
    pub ir_window_transmission: f64,
    /// Relative humidity as a fraction (0.5 = 50 %).
    pub relative_humidity: f64,
}

const KELVIN: f64 = 273.15;

impl FlirModel {
    /// Raw signal of a black body at `t_c` deg C.
    pub fn raw_of_blackbody(&self, t_c: f64) -> f64 {
        let p = &self.planck;
        p.r1 / (p.r2 * ((p.b / (t_c + KELVIN)).exp() - p.f)) - p.o
    }

    /// Atmospheric transmission over half the object distance (the window
    /// sits half-way, as in `raw2temp`).
    pub fn tau_half(&self) -> f64 {
        let a = &self.atmosphere;
        let t = self.atmospheric_temp_c;
        let h2o = self.relative_humidity
            * (1.5587 + 0.06939 * t - 0.00027816 * t * t + 0.00000068455 * t * t * t).exp();
        let d = (self.object_distance_m / 2.0).max(0.0).sqrt();
        let s = h2o.max(0.0).sqrt();
        a.x * (-d * (a.alpha1 + a.beta1 * s)).exp()
            + (1.0 - a.x) * (-d * (a.alpha2 + a.beta2 * s)).exp()
    }

    /// The affine map raw -> object signal: `S = gain * raw - offset`.
    fn object_signal_map(&self) -> (f64, f64) {
        let e = self.emissivity;
        let irt = self.ir_window_transmission;
        let tau1 = self.tau_half();
        let tau2 = tau1;
        let emiss_wind = 1.0 - irt;
        let refl_wind = 0.0; // anti-reflective window, as in raw2temp
        let raw_refl = self.raw_of_blackbody(self.reflected_temp_c);
        let raw_atm = self.raw_of_blackbody(self.atmospheric_temp_c);
        let raw_wind = self.raw_of_blackbody(self.ir_window_temp_c);
        let refl1 = (1.0 - e) / e * raw_refl;
        let atm1 = (1.0 - tau1) / e / tau1 * raw_atm;
        let wind = emiss_wind / e / tau1 / irt * raw_wind;
        let refl2 = refl_wind / e / tau1 / irt * raw_refl;
        let atm2 = (1.0 - tau2) / e / tau1 / irt / tau2 * raw_atm;
        let gain = 1.0 / e / tau1 / irt / tau2;
        (gain, refl1 + atm1 + wind + refl2 + atm2)
    }

    /// Object temperature in deg C for one raw value (NaN where the model has
    /// no solution, e.g. a raw value below the reflected/atmospheric signal).
    pub fn temperature_c(&self, raw: f64) -> f64 {
        let (gain, offset) = self.object_signal_map();
        self.signal_to_c(gain * raw - offset)
    }

    fn signal_to_c(&self, s: f64) -> f64 {
        let p = &self.planck;
        let arg = p.r1 / (p.r2 * (s + p.o)) + p.f;
        if arg.is_nan() || arg <= 0.0 || s + p.o <= 0.0 {
            return f64::NAN;
        }
        let t = p.b / arg.ln() - KELVIN;
        if t.is_finite() { t } else { f64::NAN }
    }

    /// Temperatures in deg C of a raw image (one `ln` per distinct raw value).
    pub fn temperatures_c(&self, raw: &[u16]) -> Vec<f32> {
        let (gain, offset) = self.object_signal_map();
        let (lo, hi) = raw
            .iter()
            .fold((u16::MAX, 0u16), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        if raw.is_empty() {
            return Vec::new();
        }
        let lut: Vec<f32> = (lo..=hi)
            .map(|v| self.signal_to_c(gain * f64::from(v) - offset) as f32)
            .collect();
        raw.iter().map(|&v| lut[usize::from(v - lo)]).collect()
    }

    /// Checks the parameters are physical.
    pub(crate) fn validate(&self) -> Result<(), String> {
        let checks = [
            (
                self.emissivity > 0.0 && self.emissivity <= 1.0,
                "emissivity must be in (0, 1]",
            ),
            (
                self.object_distance_m >= 0.0,
                "object distance must be >= 0",
            ),
            (
                self.ir_window_transmission > 0.0 && self.ir_window_transmission <= 1.0,
                "IR window transmission must be in (0, 1]",
            ),
            (
                (0.0..=1.0).contains(&self.relative_humidity),
                "relative humidity must be a fraction in [0, 1]",
            ),
            (
                self.planck.r2 != 0.0 && self.planck.b > 0.0,
                "Planck R2/B invalid",
            ),
        ];
        match checks.iter().find(|c| !c.0) {
            Some(c) => Err(c.1.to_string()),
            None => Ok(()),
        }
    }
}

/// Byte-order-aware reader of a byte slice.
#[derive(Clone, Copy)]
struct Rd<'a> {
    b: &'a [u8],
    be: bool,
}

impl Rd<'_> {
    fn bytes<const N: usize>(&self, at: usize) -> Option<[u8; N]> {
        self.b.get(at..at + N)?.try_into().ok()
    }
    fn u16(&self, at: usize) -> Option<u16> {
        let a = self.bytes::<2>(at)?;
        Some(if self.be {
            u16::from_be_bytes(a)
        } else {
            u16::from_le_bytes(a)
        })
    }
    fn u32(&self, at: usize) -> Option<u32> {
        let a = self.bytes::<4>(at)?;
        Some(if self.be {
            u32::from_be_bytes(a)
        } else {
            u32::from_le_bytes(a)
        })
    }
    fn i32(&self, at: usize) -> Option<i32> {
        self.u32(at).map(|v| v as i32)
    }
    fn f32(&self, at: usize) -> Option<f64> {
        self.u32(at).map(|v| f64::from(f32::from_bits(v)))
    }
    fn string(&self, at: usize, len: usize) -> Option<String> {
        let s = self.b.get(at..at + len)?;
        let end = s.iter().position(|&c| c == 0).unwrap_or(s.len());
        let t = String::from_utf8_lossy(&s[..end]).trim().to_string();
        (!t.is_empty()).then_some(t)
    }
}

/// What was read from a FLIR FFF file.
#[derive(Debug, Clone)]
pub struct FlirData {
    /// Raw image width.
    pub width: u32,
    /// Raw image height.
    pub height: u32,
    /// Raw 16-bit values, row-major.
    pub raw: Vec<u16>,
    /// How the raw image was stored: `"raw-le"`, `"raw-be"`, `"png"`, `"png-swapped"`.
    pub raw_storage: &'static str,
    /// The camera model (CameraInfo), when written.
    pub camera_model: Option<String>,
    /// The model built from the file's CameraInfo (before user overrides).
    pub model: Option<FlirModel>,
    /// Raw value median written by the camera, when present.
    pub raw_value_median: Option<u16>,
}

const FLIR_PREFIX: &[u8] = b"FLIR\0";

/// True when the JPEG carries FLIR FFF segments.
pub(crate) fn has_flir_segments(segs: &Segments<'_>) -> bool {
    segs.with_marker(0xE1).any(|d| d.starts_with(FLIR_PREFIX))
}

/// Joins the FLIR APP1 parts into the FFF file.
fn join_parts(segs: &Segments<'_>, path: &Path) -> Result<Vec<u8>, Error> {
    let mut parts: Vec<(u8, u8, &[u8])> = segs
        .with_marker(0xE1)
        .filter(|d| d.starts_with(FLIR_PREFIX) && d.len() >= 8)
        .map(|d| (d[6], d[7], &d[8..]))
        .collect();
    parts.sort_by_key(|p| p.0);
    let last = parts.iter().map(|p| p.1).max().unwrap_or(0);
    let n_expected = usize::from(last) + 1;
    let have: Vec<u8> = parts.iter().map(|p| p.0).collect();
    let missing = (0..=last).find(|k| !have.contains(k));
    if let Some(k) = missing {
        return Err(Error::Truncated {
            path: path.to_path_buf(),
            what: format!(
                "FLIR FFF part {k} of {n_expected} is missing ({} parts found)",
                parts.len()
            ),
        });
    }
    let mut fff = Vec::with_capacity(parts.iter().map(|p| p.2.len()).sum());
    let mut prev = None;
    for (k, _, d) in parts {
        if prev == Some(k) {
            continue; // a duplicated part
        }
        prev = Some(k);
        fff.extend_from_slice(d);
    }
    Ok(fff)
}

/// Reads the FFF file from the JPEG's segments.
///
/// # Errors
/// [`Error::Truncated`] when parts, records or the raw image are cut off,
/// [`Error::Invalid`] for a bad header, [`Error::NotRadiometric`] when the FFF
/// file has no raw-data record.
pub(crate) fn read(segs: &Segments<'_>, path: &Path) -> Result<FlirData, Error> {
    let fff = join_parts(segs, path)?;
    let invalid = |reason: String| Error::Invalid {
        path: path.to_path_buf(),
        what: "FLIR FFF",
        reason,
    };
    let truncated = |what: String| Error::Truncated {
        path: path.to_path_buf(),
        what,
    };
    if fff.len() < 0x40 {
        return Err(truncated(format!(
            "FLIR FFF header needs 64 bytes, {} found",
            fff.len()
        )));
    }
    if !(fff.starts_with(b"FFF\0") || fff.starts_with(b"AFF\0")) {
        return Err(invalid("no FFF\\0 magic".into()));
    }
    let mut hdr = Rd { b: &fff, be: true };
    let version_ok = |r: &Rd<'_>| r.u32(0x14).is_some_and(|v| (100..200).contains(&v));
    if !version_ok(&hdr) {
        hdr.be = false;
        if !version_ok(&hdr) {
            return Err(invalid(format!(
                "unsupported FFF version {:?}",
                Rd { b: &fff, be: true }.u32(0x14)
            )));
        }
    }
    let dir = hdr.u32(0x18).unwrap_or(0) as usize;
    let n = hdr.u32(0x1c).unwrap_or(0) as usize;
    if n > 4096 || dir.checked_add(n * 0x20).is_none_or(|e| e > fff.len()) {
        return Err(truncated(format!(
            "FLIR FFF record directory ({n} entries at byte {dir}) runs past the end ({} bytes)",
            fff.len()
        )));
    }
    let mut raw_rec = None;
    let mut info_rec = None;
    for i in 0..n {
        let e = dir + i * 0x20;
        let kind = hdr.u16(e).unwrap_or(0);
        if kind == 0 {
            continue;
        }
        let off = hdr.u32(e + 0x0c).unwrap_or(0) as usize;
        let len = hdr.u32(e + 0x10).unwrap_or(0) as usize;
        let Some(rec) = off.checked_add(len).and_then(|end| fff.get(off..end)) else {
            return Err(truncated(format!(
                "FLIR record type 0x{kind:02x} ({len} bytes at {off}) runs past the end of the FFF data ({} bytes)",
                fff.len()
            )));
        };
        match kind {
            1 if raw_rec.is_none() => raw_rec = Some(rec),
            0x20 if info_rec.is_none() => info_rec = Some(rec),
            _ => {}
        }
    }
    let Some(raw_rec) = raw_rec else {
        return Err(Error::NotRadiometric {
            path: path.to_path_buf(),
            reason: "the FLIR FFF data has no raw thermal image record".into(),
        });
    };
    let (width, height, raw, raw_storage) = read_raw(raw_rec, path)?;
    let (model, camera_model, raw_value_median) = match info_rec {
        Some(r) => read_camera_info(r),
        None => (None, None, None),
    };
    Ok(FlirData {
        width,
        height,
        raw,
        raw_storage,
        camera_model,
        model,
        raw_value_median,
    })
}

/// Sum of absolute differences between horizontal neighbours (a byte-swapped
/// image is far noisier than the right one).
fn roughness(v: &[u16], w: usize) -> u64 {
    v.chunks(w.max(1))
        .flat_map(|row| row.windows(2).map(|p| u64::from(p[0].abs_diff(p[1]))))
        .sum()
}

fn read_raw(rec: &[u8], path: &Path) -> Result<(u32, u32, Vec<u16>, &'static str), Error> {
    let truncated = |what: String| Error::Truncated {
        path: path.to_path_buf(),
        what,
    };
    let mut r = Rd { b: rec, be: false };
    if r.u16(0).is_none_or(|v| v >= 0x100) {
        r.be = true;
    }
    let (Some(w), Some(h)) = (r.u16(2), r.u16(4)) else {
        return Err(truncated("FLIR raw-data record header".into()));
    };
    let (w, h) = (u32::from(w), u32::from(h));
    if w == 0 || h == 0 {
        return Err(Error::Invalid {
            path: path.to_path_buf(),
            what: "FLIR raw-data record",
            reason: format!("raw image size {w}x{h}"),
        });
    }
    let data = rec.get(0x20..).unwrap_or(&[]);
    let n = (w * h) as usize;
    if data.starts_with(b"\x89PNG\r\n\x1a\n") {
        let img =
            image::load_from_memory_with_format(data, image::ImageFormat::Png).map_err(|e| {
                Error::Decode {
                    path: path.to_path_buf(),
                    format: "FLIR raw PNG",
                    message: e.to_string(),
                }
            })?;
        let v = img.to_luma16().into_raw();
        if v.len() != n {
            return Err(Error::Invalid {
                path: path.to_path_buf(),
                what: "FLIR raw PNG",
                reason: format!("{} pixels, the record says {w}x{h}", v.len()),
            });
        }
        let swapped: Vec<u16> = v.iter().map(|x| x.swap_bytes()).collect();
        return Ok(
            if roughness(&swapped, w as usize) < roughness(&v, w as usize) {
                (w, h, swapped, "png-swapped")
            } else {
                (w, h, v, "png")
            },
        );
    }
    if data.len() < n * 2 {
        return Err(truncated(format!(
            "FLIR raw image {w}x{h} needs {} bytes, {} present",
            n * 2,
            data.len()
        )));
    }
    let raw = data[..n * 2]
        .chunks_exact(2)
        .map(|c| {
            if r.be {
                u16::from_be_bytes([c[0], c[1]])
            } else {
                u16::from_le_bytes([c[0], c[1]])
            }
        })
        .collect();
    Ok((w, h, raw, if r.be { "raw-be" } else { "raw-le" }))
}

fn read_camera_info(rec: &[u8]) -> (Option<FlirModel>, Option<String>, Option<u16>) {
    let mut r = Rd { b: rec, be: false };
    if r.u16(0).is_none_or(|v| v >= 0x100) {
        r.be = true;
    }
    let k = |v: Option<f64>| v.map(|x| x - KELVIN);
    let model = (|| {
        let rh = r.f32(0x3c)?;
        Some(FlirModel {
            planck: Planck {
                r1: r.f32(0x58)?,
                r2: r.f32(0x30c)?,
                b: r.f32(0x5c)?,
                f: r.f32(0x60)?,
                o: f64::from(r.i32(0x308)?),
            },
            atmosphere: AtmosphericConstants {
                alpha1: r.f32(0x70)?,
                alpha2: r.f32(0x74)?,
                beta1: r.f32(0x78)?,
                beta2: r.f32(0x7c)?,
                x: r.f32(0x80)?,
            },
            emissivity: r.f32(0x20)?,
            object_distance_m: r.f32(0x24)?,
            reflected_temp_c: k(r.f32(0x28))?,
            atmospheric_temp_c: k(r.f32(0x2c))?,
            ir_window_temp_c: k(r.f32(0x30))?,
            ir_window_transmission: r.f32(0x34)?,
            // Some files write percent (exiftool: values > 2 are percent).
            relative_humidity: if rh > 2.0 { rh / 100.0 } else { rh },
        })
    })();
    (model, r.string(0xd4, 32), r.u16(0x338))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A model whose corrections vanish: E = 1, no distance, no window.
    fn ideal() -> FlirModel {
        FlirModel {
            planck: Planck {
                r1: 17096.453,
                r2: 0.046582058,
                b: 1428.0,
                f: 1.0,
                o: -267.0,
            },
            atmosphere: AtmosphericConstants {
                alpha1: 0.006569,
                alpha2: 0.012620,
                beta1: -0.002276,
                beta2: -0.006670,
                x: 1.9,
            },
            emissivity: 1.0,
            object_distance_m: 0.0,
            reflected_temp_c: 22.0,
            atmospheric_temp_c: 22.0,
            ir_window_temp_c: 22.0,
            ir_window_transmission: 1.0,
            relative_humidity: 0.5,
        }
    }

    #[test]
    fn planck_round_trip_is_exact_for_an_ideal_black_body() {
        let m = ideal();
        for t in [-20.0, 0.0, 25.0, 60.0, 120.0] {
            let raw = m.raw_of_blackbody(t);
            assert!((m.temperature_c(raw) - t).abs() < 1e-9, "{t}");
        }
    }

    #[test]
    fn object_at_reflected_temperature_reads_the_same_whatever_the_emissivity() {
        // An object at the reflected (= atmospheric) temperature emits and
        // reflects the same signal: the reading must not depend on E or tau.
        let mut m = ideal();
        m.object_distance_m = 30.0;
        let raw = m.raw_of_blackbody(22.0);
        for e in [0.5, 0.8, 0.95] {
            m.emissivity = e;
            assert!((m.temperature_c(raw) - 22.0).abs() < 1e-6, "E = {e}");
        }
    }

    #[test]
    fn lower_emissivity_reads_hotter_above_ambient() {
        let mut m = ideal();
        let raw = m.raw_of_blackbody(40.0);
        let t1 = m.temperature_c(raw);
        m.emissivity = 0.9;
        assert!(m.temperature_c(raw) > t1 + 1.0);
    }

    /// Builds a JPEG whose FLIR FFF (split over `parts` APP1 segments) holds a
    /// raw-data record with `raw_payload` and a big-endian CameraInfo record.
    fn synthetic_rjpeg(w: u16, h: u16, raw_payload: &[u8], parts: usize) -> Vec<u8> {
        let mut raw_rec = vec![0u8; 0x20];
        raw_rec[0..2].copy_from_slice(&2u16.to_le_bytes());
        raw_rec[2..4].copy_from_slice(&w.to_le_bytes());
        raw_rec[4..6].copy_from_slice(&h.to_le_bytes());
        raw_rec.extend_from_slice(raw_payload);
        let mut info = vec![0u8; 0x340];
        let put =
            |b: &mut Vec<u8>, at: usize, v: f32| b[at..at + 4].copy_from_slice(&v.to_be_bytes());
        info[0..2].copy_from_slice(&2u16.to_be_bytes());
        for (at, v) in [
            (0x20, 1.0f32),
            (0x24, 0.0),
            (0x28, 295.15),
            (0x2c, 295.15),
            (0x30, 295.15),
            (0x34, 1.0),
            (0x3c, 50.0), // percent: read as 0.5
            (0x58, 17096.453),
            (0x5c, 1428.0),
            (0x60, 1.0),
            (0x70, 0.006569),
            (0x74, 0.012620),
            (0x78, -0.002276),
            (0x7c, -0.006670),
            (0x80, 1.9),
            (0x30c, 0.046582058),
        ] {
            put(&mut info, at, v);
        }
        info[0x308..0x30c].copy_from_slice(&(-267i32).to_be_bytes());
        // FFF: header, directory of 2 entries, records.
        let dir = 0x40usize;
        let raw_off = dir + 2 * 0x20;
        let info_off = raw_off + raw_rec.len();
        let mut fff = vec![0u8; raw_off];
        fff[..4].copy_from_slice(b"FFF\0");
        fff[0x14..0x18].copy_from_slice(&100u32.to_be_bytes());
        fff[0x18..0x1c].copy_from_slice(&(dir as u32).to_be_bytes());
        fff[0x1c..0x20].copy_from_slice(&2u32.to_be_bytes());
        for (k, (kind, off, len)) in [(1u16, raw_off, raw_rec.len()), (0x20, info_off, info.len())]
            .into_iter()
            .enumerate()
        {
            let e = dir + k * 0x20;
            fff[e..e + 2].copy_from_slice(&kind.to_be_bytes());
            fff[e + 0x0c..e + 0x10].copy_from_slice(&(off as u32).to_be_bytes());
            fff[e + 0x10..e + 0x14].copy_from_slice(&(len as u32).to_be_bytes());
        }
        fff.extend_from_slice(&raw_rec);
        fff.extend_from_slice(&info);
        let mut jpeg = vec![0xFF, 0xD8];
        let chunk = fff.len().div_ceil(parts);
        for (k, c) in fff.chunks(chunk).enumerate() {
            let mut payload = b"FLIR\0\x01".to_vec();
            payload.push(k as u8);
            payload.push((parts - 1) as u8);
            payload.extend_from_slice(c);
            jpeg.extend_from_slice(&[0xFF, 0xE1]);
            jpeg.extend_from_slice(&((payload.len() + 2) as u16).to_be_bytes());
            jpeg.extend_from_slice(&payload);
        }
        jpeg.extend_from_slice(&[0xFF, 0xD9]);
        jpeg
    }

    #[test]
    fn byte_swapped_png_raw_and_big_endian_camera_info() -> Result<(), Box<dyn std::error::Error>> {
        // A smooth 8x4 ramp stored as FLIR does: each value byte-swapped, then PNG.
        let (w, h) = (8u16, 4u16);
        let truth: Vec<u16> = (0..32u16).map(|i| 5000 + 7 * i).collect();
        let swapped: Vec<u16> = truth.iter().map(|v| v.swap_bytes()).collect();
        let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(8, 4, swapped)
            .ok_or("buf")?;
        let mut png = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)?;
        let jpeg = synthetic_rjpeg(w, h, &png, 3);
        let path = Path::new("synthetic.jpg");
        let segs = crate::jpeg::segments(&jpeg, path)?;
        let d = read(&segs, path)?;
        assert_eq!((d.width, d.height, d.raw_storage), (8, 4, "png-swapped"));
        assert_eq!(d.raw, truth);
        let m = d.model.ok_or("model")?;
        assert!((m.relative_humidity - 0.5).abs() < 1e-6);
        assert!((m.reflected_temp_c - 22.0).abs() < 1e-4);
        assert_eq!(m.planck.o, -267.0);
        // Little-endian raw words, one part missing: a truncation error.
        let raw_le: Vec<u8> = truth.iter().flat_map(|v| v.to_le_bytes()).collect();
        let jpeg = synthetic_rjpeg(w, h, &raw_le, 2);
        let d = read(&crate::jpeg::segments(&jpeg, path)?, path)?;
        assert_eq!((d.raw_storage, &d.raw), ("raw-le", &truth));
        let mut cut = jpeg.clone();
        let second = cut.windows(5).rposition(|x| x == b"FLIR\0").ok_or("part")? - 4;
        cut.truncate(second);
        cut.extend_from_slice(&[0xFF, 0xD9]);
        let e = read(&crate::jpeg::segments(&cut, path)?, path);
        assert!(matches!(e, Err(Error::Truncated { .. })), "{e:?}");
        // Raw image shorter than width x height.
        let jpeg = synthetic_rjpeg(w, h, &raw_le[..40], 1);
        let e = read(&crate::jpeg::segments(&jpeg, path)?, path);
        assert!(matches!(e, Err(Error::Truncated { .. })), "{e:?}");
        Ok(())
    }
}
