//! Colour palettes of thermal cameras: detect which palette an 8-bit colour
//! frame was rendered with, and invert it to a monotonic scalar.
//!
//! # Method
//! Each palette is a 256-entry RGB ramp, cold (index 0) to hot (255):
//! - `grey` (white-hot): black to white.
//! - `ironred` (DJI "Ironred", FLIR "Iron"): black, indigo, purple, red,
//!   orange, yellow, near-white; a piecewise-linear ramp through those hues
//!   (DJI does not publish its table; this ramp is this crate's own).
//! - `rainbow`: the classic hue sweep blue, cyan, green, yellow, red.
//! - `turbo`: Google's Turbo colormap, from its published polynomial
//!   approximation (Mikhailov 2019).
//!
//! Detection: a frame whose pixels are almost all neutral (channel spread
//! <= 12 levels, JPEG chroma noise included) is grey. Otherwise every sampled
//! pixel is matched to its nearest ramp entry in each palette; the palette
//! with the smallest mean RGB distance wins if that distance is below
//! [`MAX_MEAN_ERROR`], else the frame is refused ([`Error::UnknownPalette`]).
//! Inversion maps each pixel to its nearest entry's index / 255 through a
//! 32x32x32 RGB lookup cube, so it is monotonic in the palette's scale
//! (hotter = larger), whatever the colours.

use std::sync::OnceLock;

use crate::Error;

/// A known palette.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Palette {
    /// White-hot grey.
    Grey,
    /// Iron / Ironred.
    IronRed,
    /// Blue-to-red hue sweep.
    Rainbow,
    /// Google Turbo.
    Turbo,
}

/// Largest mean colour distance (RGB levels) of a frame to its palette for
/// the palette to count as known. JPEG previews of the real ironred H20T
/// sample sit well below (see the crate README for the measured figure).
pub const MAX_MEAN_ERROR: f64 = 30.0;

/// Largest channel spread of a pixel that still counts as neutral grey.
const GREY_SPREAD: u8 = 12;

impl Palette {
    /// Every palette, in detection order.
    pub const ALL: [Palette; 4] = [
        Palette::Grey,
        Palette::IronRed,
        Palette::Rainbow,
        Palette::Turbo,
    ];

    /// The palette's name (`"grey"`, `"ironred"`, `"rainbow"`, `"turbo"`).
    pub fn name(self) -> &'static str {
        match self {
            Palette::Grey => "grey",
            Palette::IronRed => "ironred",
            Palette::Rainbow => "rainbow",
            Palette::Turbo => "turbo",
        }
    }

    /// Parses a name as written in a manifest (`white-hot` and `gray` are grey,
    /// `iron` is ironred).
    pub fn from_name(s: &str) -> Option<Palette> {
        match s.to_ascii_lowercase().as_str() {
            "grey" | "gray" | "white-hot" | "whitehot" => Some(Palette::Grey),
            "ironred" | "iron" | "iron-red" => Some(Palette::IronRed),
            "rainbow" => Some(Palette::Rainbow),
            "turbo" => Some(Palette::Turbo),
            _ => None,
        }
    }

    /// The 256-entry ramp, cold to hot.
    pub fn lut(self) -> &'static [[u8; 3]; 256] {
        static LUTS: OnceLock<[[[u8; 3]; 256]; 4]> = OnceLock::new();
        let all = LUTS.get_or_init(|| Palette::ALL.map(build_lut));
        &all[self as usize]
    }

    /// Colour of a value in [0, 1] (clamped).
    pub fn color(self, t: f64) -> [u8; 3] {
        self.lut()[(t.clamp(0.0, 1.0) * 255.0).round() as usize]
    }

    fn cube(self) -> &'static [u8] {
        static CUBES: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
        let all = CUBES.get_or_init(|| Palette::ALL.iter().map(|p| build_cube(p.lut())).collect());
        &all[self as usize]
    }
}

fn lerp_ramp(stops: &[(f64, [f64; 3])], t: f64) -> [u8; 3] {
    let k = stops
        .iter()
        .position(|s| s.0 >= t)
        .unwrap_or(stops.len() - 1)
        .max(1);
    let (t0, c0) = stops[k - 1];
    let (t1, c1) = stops[k];
    let u = if t1 > t0 {
        ((t - t0) / (t1 - t0)).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [0, 1, 2].map(|i| (c0[i] + (c1[i] - c0[i]) * u).round().clamp(0.0, 255.0) as u8)
}

fn build_lut(p: Palette) -> [[u8; 3]; 256] {
    let mut lut = [[0u8; 3]; 256];
    for (i, c) in lut.iter_mut().enumerate() {
        let t = i as f64 / 255.0;
        *c = match p {
            Palette::Grey => [i as u8; 3],
            Palette::IronRed => lerp_ramp(
                &[
                    (0.0, [0.0, 0.0, 0.0]),
                    (0.15, [40.0, 0.0, 110.0]),
                    (0.35, [140.0, 0.0, 160.0]),
                    (0.55, [220.0, 50.0, 60.0]),
                    (0.75, [250.0, 140.0, 0.0]),
                    (0.90, [255.0, 220.0, 50.0]),
                    (1.0, [255.0, 255.0, 240.0]),
                ],
                t,
            ),
            Palette::Rainbow => lerp_ramp(
                &[
                    (0.0, [0.0, 0.0, 255.0]),
                    (0.25, [0.0, 255.0, 255.0]),
                    (0.5, [0.0, 255.0, 0.0]),
                    (0.75, [255.0, 255.0, 0.0]),
                    (1.0, [255.0, 0.0, 0.0]),
                ],
                t,
            ),
            Palette::Turbo => turbo(t),
        };
    }
    lut
}

/// Turbo's polynomial approximation (Mikhailov, Google AI blog, 2019).
fn turbo(x: f64) -> [u8; 3] {
    let poly = |c: [f64; 6]| {
        let v = c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * (c[4] + x * c[5]))));
        (v.clamp(0.0, 1.0) * 255.0).round() as u8
    };
    [
        poly([
            0.13572138,
            4.61539260,
            -42.66032258,
            132.13108234,
            -152.94239396,
            59.28637943,
        ]),
        poly([
            0.09140261,
            2.19418839,
            4.84296658,
            -14.18503333,
            4.27729857,
            2.82956604,
        ]),
        poly([
            0.10667330,
            12.64194608,
            -60.58204836,
            110.36276771,
            -89.90310912,
            27.34824973,
        ]),
    ]
}

fn dist2(a: [u8; 3], b: [u8; 3]) -> u32 {
    (0..3)
        .map(|i| {
            let d = i32::from(a[i]) - i32::from(b[i]);
            (d * d) as u32
        })
        .sum()
}

fn nearest(lut: &[[u8; 3]; 256], c: [u8; 3]) -> (u8, u32) {
    let mut best = (0u8, u32::MAX);
    for (i, e) in lut.iter().enumerate() {
        let d = dist2(*e, c);
        if d < best.1 {
            best = (i as u8, d);
        }
    }
    best
}

const CUBE_BITS: u32 = 5;
const CUBE_N: usize = 1 << CUBE_BITS;

fn build_cube(lut: &[[u8; 3]; 256]) -> Vec<u8> {
    let step = 256 / CUBE_N;
    let mut cube = vec![0u8; CUBE_N * CUBE_N * CUBE_N];
    for r in 0..CUBE_N {
        for g in 0..CUBE_N {
            for b in 0..CUBE_N {
                let c = [r, g, b].map(|v| (v * step + step / 2) as u8);
                cube[(r * CUBE_N + g) * CUBE_N + b] = nearest(lut, c).0;
            }
        }
    }
    cube
}

/// Outcome of [`detect`].
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The palette found.
    pub palette: Palette,
    /// Mean RGB distance of the sampled pixels to the palette (levels).
    pub mean_error: f64,
    /// Fraction of neutral (grey) pixels.
    pub grey_fraction: f64,
    /// Mean error of every colour palette, for messages.
    pub errors: Vec<(Palette, f64)>,
}

/// Detects the palette of an interleaved 8-bit RGB frame.
///
/// # Errors
/// [`Error::UnknownPalette`] when the frame is in colour and no known palette
/// fits (mean colour error above [`MAX_MEAN_ERROR`]), or `rgb` is empty or
/// not a multiple of 3 bytes.
///
/// # Example
/// ```
/// use orchard_camera::palette::{detect, Palette};
/// let rgb: Vec<u8> = (0..=255u8).flat_map(|v| Palette::Turbo.color(f64::from(v) / 255.0)).collect();
/// assert_eq!(detect(&rgb)?.palette, Palette::Turbo);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn detect(rgb: &[u8]) -> Result<Detection, Error> {
    if rgb.is_empty() || !rgb.len().is_multiple_of(3) {
        return Err(Error::UnknownPalette {
            reason: format!("{} bytes is not an RGB frame", rgb.len()),
        });
    }
    let n = rgb.len() / 3;
    const SAMPLES: usize = 20_000;
    let stride = (n / SAMPLES).max(1);
    let px: Vec<[u8; 3]> = (0..n)
        .step_by(stride)
        .map(|i| [rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]])
        .collect();
    let neutral = px
        .iter()
        .filter(|c| {
            let (lo, hi) = (
                c.iter().min().copied().unwrap_or(0),
                c.iter().max().copied().unwrap_or(0),
            );
            hi - lo <= GREY_SPREAD
        })
        .count();
    let grey_fraction = neutral as f64 / px.len() as f64;
    let errors: Vec<(Palette, f64)> = Palette::ALL[1..]
        .iter()
        .map(|&p| {
            let lut = p.lut();
            let sum: f64 = px
                .iter()
                .map(|&c| f64::from(nearest(lut, c).1).sqrt())
                .sum();
            (p, sum / px.len() as f64)
        })
        .collect();
    if grey_fraction >= 0.98 {
        let sum: f64 = px
            .iter()
            .map(|&c| f64::from(nearest(Palette::Grey.lut(), c).1).sqrt())
            .sum();
        return Ok(Detection {
            palette: Palette::Grey,
            mean_error: sum / px.len() as f64,
            grey_fraction,
            errors,
        });
    }
    let (best, err) = errors
        .iter()
        .copied()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((Palette::IronRed, f64::INFINITY));
    if err > MAX_MEAN_ERROR {
        let list: Vec<String> = errors
            .iter()
            .map(|(p, e)| format!("{} {e:.1}", p.name()))
            .collect();
        return Err(Error::UnknownPalette {
            reason: format!(
                "a colour frame ({:.0} % of pixels in colour) that follows no known palette: mean colour error {} (limit {MAX_MEAN_ERROR}); record in a grey (white-hot) palette or a radiometric format",
                (1.0 - grey_fraction) * 100.0,
                list.join(", ")
            ),
        });
    }
    Ok(Detection {
        palette: best,
        mean_error: err,
        grey_fraction,
        errors,
    })
}

/// Inverts a frame rendered with `palette` to a scalar in [0, 1] per pixel,
/// monotonic in the palette's scale (0 = coldest colour, 1 = hottest).
///
/// # Panics
/// Never; a trailing partial pixel (`rgb.len() % 3 != 0`) is ignored.
pub fn invert(rgb: &[u8], palette: Palette) -> Vec<f32> {
    if palette == Palette::Grey {
        return rgb
            .chunks_exact(3)
            .map(|c| {
                (f32::from(c[0]) * 0.299 + f32::from(c[1]) * 0.587 + f32::from(c[2]) * 0.114)
                    / 255.0
            })
            .collect();
    }
    let cube = palette.cube();
    let q = |v: u8| usize::from(v >> (8 - CUBE_BITS));
    rgb.chunks_exact(3)
        .map(|c| f32::from(cube[(q(c[0]) * CUBE_N + q(c[1])) * CUBE_N + q(c[2])]) / 255.0)
        .collect()
}

/// Detects the palette and inverts it.
///
/// # Errors
/// As [`detect`].
pub fn to_scalar(rgb: &[u8]) -> Result<(Detection, Vec<f32>), Error> {
    let d = detect(rgb)?;
    let v = invert(rgb, d.palette);
    Ok((d, v))
}

/// Spearman rank correlation of two equally long samples (ties get their
/// mean rank). `None` when shorter than 2 or either is constant.
pub fn spearman(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() != b.len() || a.len() < 2 {
        return None;
    }
    let ra = ranks(a);
    let rb = ranks(b);
    let n = ra.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in ra.iter().zip(&rb) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    (saa > 0.0 && sbb > 0.0).then(|| sab / (saa * sbb).sqrt())
}

fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        let mean = (i + j) as f64 / 2.0 + 1.0;
        for &k in &idx[i..=j] {
            r[k] = mean;
        }
        i = j + 1;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn render(p: Palette, values: &[f64]) -> Vec<u8> {
        values.iter().flat_map(|&v| p.color(v)).collect()
    }

    #[test]
    fn each_palette_is_detected_and_inverts_monotonically() -> Result<(), Error> {
        let values: Vec<f64> = (0..2000).map(|i| f64::from(i) / 1999.0).collect();
        for p in Palette::ALL {
            let rgb = render(p, &values);
            let d = detect(&rgb)?;
            assert_eq!(d.palette, p, "{}", p.name());
            let inv = invert(&rgb, p);
            let inv: Vec<f64> = inv.iter().map(|&x| f64::from(x)).collect();
            let rho = spearman(&values, &inv).unwrap_or(0.0);
            assert!(rho > 0.999, "{}: rho {rho}", p.name());
            // Max error of the inversion: a few steps of 1/255 (the lookup cube).
            let worst = values
                .iter()
                .zip(&inv)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(worst < 0.05, "{}: worst {worst}", p.name());
        }
        Ok(())
    }

    #[test]
    fn unknown_colours_are_refused() {
        // A pink/green two-tone image: no palette holds both colours.
        let rgb: Vec<u8> = (0..1000)
            .flat_map(|i| {
                if i % 2 == 0 {
                    [255, 0, 255]
                } else {
                    [0, 128, 60]
                }
            })
            .collect();
        let e = detect(&rgb);
        assert!(matches!(e, Err(Error::UnknownPalette { .. })), "{e:?}");
    }

    #[test]
    fn spearman_known_values() {
        let a = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(spearman(&a, &[2.0, 4.0, 6.0, 8.0, 10.0]), Some(1.0));
        assert_eq!(spearman(&a, &[5.0, 4.0, 3.0, 2.0, 1.0]), Some(-1.0));
        // Textbook example: d^2 sum = 2 -> rho = 1 - 6*2/(5*24) = 0.9.
        let rho = spearman(&a, &[1.0, 3.0, 2.0, 4.0, 5.0]).unwrap_or(0.0);
        assert!((rho - 0.9).abs() < 1e-12);
        assert_eq!(spearman(&a, &[1.0; 5]), None);
    }
}
