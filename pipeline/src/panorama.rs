//! A float panorama (NaN where nothing covers) and its PNG/TIFF files.

use std::io::{BufReader, BufWriter};
use std::path::Path;

use orchard_common::stats::{Quantile, quantile};

use crate::Error;

/// A single-band float image in the video's relative grey units after gain
/// compensation; `NaN` marks pixels that no frame covers.
#[derive(Debug, Clone, PartialEq)]
pub struct Panorama {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Row-major pixels, `width * height` values.
    pub data: Vec<f32>,
}

/// Lower/upper percentiles of the covered pixels mapped to 0/255 in the 8-bit view.
const VIEW_PERCENTILES: (f64, f64) = (0.005, 0.995);

impl Panorama {
    /// A `width x height` panorama with every pixel uncovered (NaN).
    pub fn new_uncovered(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![f32::NAN; width * height],
        }
    }

    /// Wraps existing pixels.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] when `data.len() != width * height`.
    pub fn from_data(width: usize, height: usize, data: Vec<f32>) -> Result<Self, Error> {
        if data.len() != width * height {
            return Err(Error::InvalidConfig {
                name: "panorama data",
                reason: format!("{} values for {width}x{height}", data.len()),
            });
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// The pixel at column `x`, row `y` (NaN when uncovered).
    ///
    /// # Panics
    /// When `(x, y)` lies outside the panorama.
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Bilinear sample at real coordinates; NaN outside or next to an uncovered pixel.
    pub fn sample(&self, x: f64, y: f64) -> f32 {
        if !(x >= 0.0 && y >= 0.0) {
            return f32::NAN;
        }
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        if x0 + 1 >= self.width || y0 + 1 >= self.height {
            // Exactly on the last column/row.
            if x0 < self.width && y0 < self.height && x.fract() == 0.0 && y.fract() == 0.0 {
                return self.at(x0, y0);
            }
            return f32::NAN;
        }
        let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
        let i = y0 * self.width + x0;
        let (a, b) = (self.data[i], self.data[i + 1]);
        let (c, d) = (self.data[i + self.width], self.data[i + self.width + 1]);
        (a * (1.0 - fx) + b * fx) * (1.0 - fy) + (c * (1.0 - fx) + d * fx) * fy
    }

    /// Fraction of pixels covered (finite).
    pub fn coverage(&self) -> f64 {
        if self.data.is_empty() {
            return 0.0;
        }
        self.data.iter().filter(|v| v.is_finite()).count() as f64 / self.data.len() as f64
    }

    /// Robust display range: the 0.5 % and 99.5 % percentiles of the covered pixels.
    pub fn display_range(&self) -> Option<(f32, f32)> {
        let mut v: Vec<f64> = self
            .data
            .iter()
            .filter(|v| v.is_finite())
            .map(|&v| f64::from(v))
            .collect();
        // Lower rank: the clip points are pixels of the panorama (exact in f32).
        let lo = quantile(&mut v, VIEW_PERCENTILES.0, Quantile::LowerRank)? as f32;
        let hi = quantile(&mut v, VIEW_PERCENTILES.1, Quantile::LowerRank)? as f32;
        Some((lo, if hi > lo { hi } else { lo + 1.0 }))
    }

    /// The 8-bit view as grey + alpha (alpha 0 where uncovered), contrast
    /// stretched over [`display_range`](Self::display_range).
    pub fn to_gray_alpha(&self) -> Vec<u8> {
        let (lo, hi) = self.display_range().unwrap_or((0.0, 1.0));
        let scale = 255.0 / (hi - lo);
        let mut out = Vec::with_capacity(self.data.len() * 2);
        for &v in &self.data {
            if v.is_finite() {
                out.push(((v - lo) * scale).round().clamp(0.0, 255.0) as u8);
                out.push(255);
            } else {
                out.push(0);
                out.push(0);
            }
        }
        out
    }

    /// Writes the 8-bit view (RGBA, uncovered pixels transparent) as PNG.
    ///
    /// # Errors
    /// [`Error::ImageWrite`].
    pub fn write_png(&self, path: impl AsRef<Path>) -> Result<(), Error> {
        let path = path.as_ref();
        let ga = self.to_gray_alpha();
        let rgba: Vec<u8> = ga
            .chunks_exact(2)
            .flat_map(|p| [p[0], p[0], p[0], p[1]])
            .collect();
        image::save_buffer(
            path,
            &rgba,
            self.width as u32,
            self.height as u32,
            image::ExtendedColorType::Rgba8,
        )
        .map_err(|e| Error::ImageWrite {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })
    }

    /// Writes the float panorama as a one-band 32-bit float TIFF (NaN kept).
    ///
    /// # Errors
    /// [`Error::ImageWrite`].
    pub fn write_tiff(&self, path: impl AsRef<Path>) -> Result<(), Error> {
        let path = path.as_ref();
        let err = |reason: String| Error::ImageWrite {
            path: path.to_path_buf(),
            reason,
        };
        let file = std::fs::File::create(path).map_err(|e| err(e.to_string()))?;
        let mut enc = tiff::encoder::TiffEncoder::new(BufWriter::new(file))
            .map_err(|e| err(e.to_string()))?;
        enc.write_image::<tiff::encoder::colortype::Gray32Float>(
            self.width as u32,
            self.height as u32,
            &self.data,
        )
        .map_err(|e| err(e.to_string()))
    }

    /// Reads a one-band 32-bit float TIFF written by [`write_tiff`](Self::write_tiff).
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be opened, [`Error::InvalidConfig`] when it is not one float band.
    pub fn read_tiff(path: impl AsRef<Path>) -> Result<Self, Error> {
        let path = path.as_ref();
        let bad = |reason: String| Error::InvalidConfig {
            name: "panorama TIFF",
            reason: format!("{}: {reason}", path.display()),
        };
        let file = std::fs::File::open(path)?;
        let mut dec =
            tiff::decoder::Decoder::new(BufReader::new(file)).map_err(|e| bad(e.to_string()))?;
        let (w, h) = dec.dimensions().map_err(|e| bad(e.to_string()))?;
        match dec.read_image().map_err(|e| bad(e.to_string()))? {
            tiff::decoder::DecodingResult::F32(data) => {
                Self::from_data(w as usize, h as usize, data)
            }
            _ => Err(bad("not a 32-bit float image".into())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiff_round_trip_keeps_nan_and_values() -> Result<(), Error> {
        let dir = tempfile::tempdir()?;
        let mut p = Panorama::new_uncovered(5, 3);
        p.data[1] = 1.5;
        p.data[7] = -2.25;
        let path = dir.path().join("p.tiff");
        p.write_tiff(&path)?;
        let q = Panorama::read_tiff(&path)?;
        assert_eq!((q.width, q.height), (5, 3));
        for (a, b) in p.data.iter().zip(&q.data) {
            assert!(a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()));
        }
        p.write_png(dir.path().join("p.png"))?;
        let img = image::open(dir.path().join("p.png"))
            .map_err(|e| Error::InvalidConfig {
                name: "png",
                reason: e.to_string(),
            })?
            .to_rgba8();
        assert_eq!(img.get_pixel(0, 0)[3], 0, "uncovered is transparent");
        assert_eq!(img.get_pixel(1, 0)[3], 255);
        assert!(img.get_pixel(1, 0)[0] > img.get_pixel(2, 1)[0]);
        Ok(())
    }

    #[test]
    fn bilinear_sample_interpolates() -> Result<(), Error> {
        let p = Panorama::from_data(2, 2, vec![0.0, 1.0, 2.0, 3.0])?;
        assert!((p.sample(0.5, 0.5) - 1.5).abs() < 1e-6);
        assert!(p.sample(-0.1, 0.0).is_nan());
        assert_eq!(p.sample(1.0, 1.0), 3.0);
        Ok(())
    }
}
