//! DJI radiometric JPEGs (H20T/H20N/H30T, M2EA, M30T, M3T/M3TD, M4T; XT S).
//!
//! # Method
//! The raw thermal image is a run of little-endian 16-bit counts split over
//! APP3 segments (APP4 on the XT S), joined in file order. Its size is not
//! written next to it: it is the preview's size when the byte count fits
//! (640x512 on the H20T and M3T), else half the preview's size on each axis
//! (a 1280x1024 preview over a 640x512 raw), else one of the sensor sizes DJI
//! uses. The H20T's APP4 (`AA 55 12 06`) holds the measurement parameters
//! (distance, humidity, emissivity, reflected and ambient temperature), read
//! as in exiftool's `DJI.pm`.
//!
//! The counts are monotonic in scene radiance, but their calibration to
//! temperature lives in DJI's Thermal SDK (`libdirp`), which cannot be
//! shipped; without it the frame stays in raw counts. With the environment
//! variable [`DJI_TSDK_ENV`] naming the SDK's `libdirp.so`, the SDK is loaded
//! at run time and gives the temperatures ([`super::dji_sdk`]).

use std::path::Path;

use crate::Error;
use crate::jpeg::Segments;

/// Environment variable naming DJI's Thermal SDK library (`libdirp.so`,
/// with the `libv_*.so` it loads beside it), loaded at run time.
pub const DJI_TSDK_ENV: &str = "ORCHARD_DJI_TSDK";

/// Sensor sizes tried when the raw byte count matches neither the preview
/// nor half of it.
const SENSOR_SIZES: [(u32, u32); 5] =
    [(640, 512), (1280, 1024), (320, 256), (640, 480), (160, 120)];

/// Measurement parameters of an H20T-style APP4 block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DjiParams {
    /// Object distance, metres.
    pub object_distance_m: f64,
    /// Relative humidity, fraction.
    pub relative_humidity: f64,
    /// Emissivity.
    pub emissivity: f64,
    /// Reflected temperature, deg C.
    pub reflected_temp_c: f64,
    /// Ambient temperature, deg C.
    pub ambient_temp_c: f64,
}

/// What was read from a DJI R-JPEG.
#[derive(Debug, Clone)]
pub struct DjiData {
    /// Raw width.
    pub width: u32,
    /// Raw height.
    pub height: u32,
    /// Raw counts, row-major.
    pub raw: Vec<u16>,
    /// The APPn marker the counts came from (3 or 4).
    pub app: u8,
    /// Preview (JPEG) size.
    pub preview: Option<(u32, u32)>,
    /// Measurement parameters, when the layout is known.
    pub params: Option<DjiParams>,
}

/// The main image's size from its SOFn segment.
pub(crate) fn preview_size(segs: &Segments<'_>) -> Option<(u32, u32)> {
    segs.list
        .iter()
        .find(|s| matches!(s.marker, 0xC0..=0xC3 | 0xC5..=0xC7 | 0xC9..=0xCB | 0xCD..=0xCF))
        .and_then(|s| {
            let d = s.data;
            (d.len() >= 5).then(|| {
                (
                    u32::from(u16::from_be_bytes([d[3], d[4]])),
                    u32::from(u16::from_be_bytes([d[1], d[2]])),
                )
            })
        })
}

fn joined(segs: &Segments<'_>, marker: u8) -> Vec<u8> {
    segs.with_marker(marker).flatten().copied().collect()
}

/// True when the JPEG has APP3 segments (DJI thermal data) and says it is a DJI file.
pub(crate) fn looks_dji(segs: &Segments<'_>, bytes_total: usize) -> bool {
    let app3: usize = segs.with_marker(0xE3).map(<[u8]>::len).sum();
    let app4: usize = segs.with_marker(0xE4).map(<[u8]>::len).sum();
    let dji_exif = segs
        .with_marker(0xE1)
        .any(|d| d.starts_with(b"Exif\0\0") && d.windows(4).any(|w| w == b"DJI\0"));
    dji_exif && (app3 >= 160 * 120 * 2 || app4 >= 160 * 120 * 2) && bytes_total > 0
}

/// Reads the raw counts.
///
/// # Errors
/// [`Error::NotRadiometric`] without thermal segments, [`Error::Truncated`]
/// when the counts are fewer than the size they must have.
pub(crate) fn read(segs: &Segments<'_>, path: &Path) -> Result<DjiData, Error> {
    let mut app = 3u8;
    let mut data = joined(segs, 0xE3);
    if data.len() < 160 * 120 * 2 {
        app = 4;
        data = joined(segs, 0xE4);
    }
    if data.len() < 160 * 120 * 2 {
        return Err(Error::NotRadiometric {
            path: path.to_path_buf(),
            reason: "a DJI JPEG without thermal data in APP3/APP4 (a visible-light photo, or an R-JPEG whose thermal segments were stripped)".into(),
        });
    }
    let preview = preview_size(segs);
    let n = data.len() / 2;
    let mut candidates: Vec<(u32, u32)> = Vec::new();
    if let Some((w, h)) = preview {
        candidates.push((w, h));
        candidates.push((w / 2, h / 2));
    }
    candidates.extend(SENSOR_SIZES);
    let Some(&(width, height)) = candidates.iter().find(|(w, h)| (*w * *h) as usize == n) else {
        // Fewer bytes than the preview's raw needs: cut off.
        if let Some((w, h)) = preview {
            let need = (w * h) as usize;
            let half = need / 4;
            if n < need && n > half {
                return Err(Error::Truncated {
                    path: path.to_path_buf(),
                    what: format!(
                        "DJI thermal data has {} bytes, a {w}x{h} raw needs {}",
                        data.len(),
                        need * 2
                    ),
                });
            }
        }
        return Err(Error::Unsupported {
            path: path.to_path_buf(),
            reason: format!(
                "DJI thermal data of {} bytes fits no known raw size (preview {preview:?})",
                data.len()
            ),
        });
    };
    let raw = data[..n * 2]
        .chunks_exact(2)
        .map(|c| u16::from_le_bytes([c[0], c[1]]))
        .collect();
    let params = if app == 3 {
        segs.with_marker(0xE4).next().and_then(read_h20t_params)
    } else {
        None
    };
    Ok(DjiData {
        width,
        height,
        raw,
        app,
        preview,
        params,
    })
}

/// H20T APP4 block: magic `AA 55 12 06`, little-endian fields.
fn read_h20t_params(d: &[u8]) -> Option<DjiParams> {
    if !d.starts_with(&[0xAA, 0x55, 0x12, 0x06]) {
        return None;
    }
    let u16_at = |at: usize| -> Option<f64> {
        Some(f64::from(u16::from_le_bytes(
            d.get(at..at + 2)?.try_into().ok()?,
        )))
    };
    Some(DjiParams {
        object_distance_m: u16_at(0x44)?,
        relative_humidity: u16_at(0x46)? / 100.0,
        emissivity: u16_at(0x48)? / 100.0,
        reflected_temp_c: u16_at(0x4a)? / 10.0,
        ambient_temp_c: u16_at(0x4c)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(marker: u8, payload: &[u8]) -> Vec<u8> {
        let mut v = vec![0xFF, marker];
        v.extend_from_slice(&u16::try_from(payload.len() + 2).unwrap_or(0).to_be_bytes());
        v.extend_from_slice(payload);
        v
    }

    /// An XT S-style file: counts in APP4, a 320x240 preview over a 160x120 raw.
    #[test]
    fn app4_counts_under_a_double_size_preview() -> Result<(), Error> {
        let truth: Vec<u16> = (0..160u32 * 120).map(|i| (3000 + i % 977) as u16).collect();
        let bytes: Vec<u8> = truth.iter().flat_map(|v| v.to_le_bytes()).collect();
        let mut f = vec![0xFF, 0xD8];
        f.extend(seg(0xE1, b"Exif\0\0II*\0 Make DJI\0"));
        f.extend(seg(0xE4, &bytes));
        // SOF0: precision 8, height 240, width 320, 1 component.
        f.extend(seg(0xC0, &[8, 0, 240, 1, 64, 1, 1, 0x11, 0]));
        f.extend(seg(0xDA, &[1]));
        f.extend([0xFF, 0xD9]);
        let path = Path::new("xts.jpg");
        let segs = crate::jpeg::segments(&f, path)?;
        assert!(looks_dji(&segs, f.len()));
        let d = read(&segs, path)?;
        assert_eq!(
            (d.width, d.height, d.app, d.preview),
            (160, 120, 4, Some((320, 240)))
        );
        assert_eq!(d.raw, truth);
        assert!(d.params.is_none());
        // Without the thermal segments: not radiometric.
        let mut g = vec![0xFF, 0xD8];
        g.extend(seg(0xE1, b"Exif\0\0II*\0 Make DJI\0"));
        g.extend(seg(0xC0, &[8, 0, 240, 1, 64, 1, 1, 0x11, 0]));
        g.extend([0xFF, 0xD9]);
        let segs = crate::jpeg::segments(&g, path)?;
        assert!(matches!(
            read(&segs, path),
            Err(Error::NotRadiometric { .. })
        ));
        Ok(())
    }
}
