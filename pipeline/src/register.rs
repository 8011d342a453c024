//! Baseline registration: maps one run's panorama (e.g. the inspection) onto
//! another's (e.g. the baseline) with a global model plus a local refinement,
//! and reports the residual misalignment.
//!
//! # Method
//! 1. **Coarse track** along the row: wide tiles of the fixed panorama are
//!    phase-correlated with the moving panorama at the position predicted by the
//!    previous tile (so a scale difference between flights, which grows along
//!    the row, is followed).
//! 2. **Global model**, fitted robustly to the coarse shifts: `x_m = x_f * (1 + scale) + shift_x`,
//!    `y_m = y_f + shift_y + tilt * x_f` (flights differ by a standoff change and an offset of feet),
//!    plus an **along-row profile**: the coarse track's departures from that
//!    line, median-filtered and linear between the coarse tiles (two flights'
//!    vertical placement drifts apart by several pixels along a 300 ft row).
//! 3. **Local refinement**: a grid of small tiles, each phase-correlated at the
//!    global + profile prediction; outliers (weak peak, large jump, poorly covered tile)
//!    are dropped, the rest median-filtered into a displacement field (canopy
//!    sway, jitter the stitcher left in).
//! 4. **Residual**: the resampled moving panorama is correlated with the fixed
//!    one again on a grid offset by half a tile; the median and 95th percentile
//!    of those shifts (every tile with a clear peak, however large its shift)
//!    are the reported misalignment.
//! 5. **Grey levels**: each run's AGC leaves its own grey scale; [`Registration::grey`]
//!    is a robust affine fit from the moving run's units to the fixed run's,
//!    over every pixel both cover. [`Registration::resample`] does not apply it,
//!    [`Registration::resample_normalised`] does. A spray fault changes only a
//!    small part of the row, so the fit follows the AGC, not the faults; a
//!    classifier that wants its own normalisation can ignore it.

use orchard_common::stats::{Quantile, median, quantile};
use rayon::prelude::*;

use crate::Error;
use crate::correlate::phase_shift;
use crate::panorama::Panorama;
use crate::preprocess::{GreyMap, fit_grey_map};

/// Settings of [`register`].
#[derive(Debug, Clone, PartialEq)]
pub struct RegisterConfig {
    /// Largest offset between the runs the coarse track finds, pixels. By default 160
    /// (about 8 ft at 20 ft standoff on a 336 px camera).
    pub max_shift_px: usize,
    /// Width of the coarse tiles, pixels. By default 512.
    pub coarse_tile_px: usize,
    /// Side of the local-refinement tiles, pixels, for panoramas up to 300 px high
    /// (scaled with the height above that). By default 64.
    pub tile_px: usize,
    /// Step of the local-refinement grid, pixels. By default 32.
    pub tile_step_px: usize,
    /// A tile is used when at least this fraction of it is covered in both panoramas. By default 0.9.
    pub min_tile_coverage: f64,
    /// Radius of the median filter over the tile grid. By default 1 (3x3 tiles).
    pub median_radius: usize,
    /// Largest local correction to the global model, pixels. By default 6.
    pub max_local_px: f64,
}

impl Default for RegisterConfig {
    fn default() -> Self {
        Self {
            max_shift_px: 160,
            coarse_tile_px: 512,
            tile_px: 64,
            tile_step_px: 32,
            min_tile_coverage: 0.9,
            median_radius: 1,
            max_local_px: 6.0,
        }
    }
}

/// The global part of a registration: fixed `(x, y)` -> moving
/// `(x * (1 + scale_x) + shift_x, y + shift_y + tilt * x)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalModel {
    /// Relative x-scale difference (moving per fixed pixel, minus 1).
    pub scale_x: f64,
    /// x offset, pixels.
    pub shift_x: f64,
    /// y offset, pixels.
    pub shift_y: f64,
    /// y drift per fixed pixel along x.
    pub tilt: f64,
}

impl GlobalModel {
    /// Moving coordinates of fixed pixel `(x, y)`.
    pub fn map(&self, x: f64, y: f64) -> [f64; 2] {
        [
            x * (1.0 + self.scale_x) + self.shift_x,
            y + self.shift_y + self.tilt * x,
        ]
    }
}

/// A displacement field on a regular grid of tile centres, bilinear between them.
#[derive(Debug, Clone, PartialEq)]
pub struct DisplacementField {
    /// Fixed-panorama position of grid node (0, 0), pixels.
    pub origin: [f64; 2],
    /// Grid spacing, pixels.
    pub step: f64,
    /// Nodes along x.
    pub nx: usize,
    /// Nodes along y.
    pub ny: usize,
    /// Displacement `[dx, dy]` at each node, row-major (y then x), added to the global model.
    pub d: Vec<[f64; 2]>,
}

impl DisplacementField {
    /// Displacement at fixed position `(x, y)` (clamped at the grid's edges).
    pub fn at(&self, x: f64, y: f64) -> [f64; 2] {
        if self.nx == 0 || self.ny == 0 {
            return [0.0, 0.0];
        }
        let gx = ((x - self.origin[0]) / self.step).clamp(0.0, (self.nx - 1) as f64);
        let gy = ((y - self.origin[1]) / self.step).clamp(0.0, (self.ny - 1) as f64);
        let (x0, y0) = (gx as usize, gy as usize);
        let (x1, y1) = ((x0 + 1).min(self.nx - 1), (y0 + 1).min(self.ny - 1));
        let (fx, fy) = (gx - x0 as f64, gy - y0 as f64);
        let g = |xx: usize, yy: usize, k: usize| self.d[yy * self.nx + xx][k];
        let mut out = [0.0; 2];
        for (k, o) in out.iter_mut().enumerate() {
            *o = (g(x0, y0, k) * (1.0 - fx) + g(x1, y0, k) * fx) * (1.0 - fy)
                + (g(x0, y1, k) * (1.0 - fx) + g(x1, y1, k) * fx) * fy;
        }
        out
    }
}

/// A correction to the global model that varies along the row only: the
/// coarse track's departures from the global line (runs drift apart vertically
/// by several pixels over a row as the two flights' altitude and the stitches'
/// vertical placement wander), median-filtered, linear between the coarse tiles.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AlongRowProfile {
    /// `(fixed x, [dx, dy])` at the coarse tile centres, x increasing.
    pub nodes: Vec<(f64, [f64; 2])>,
}

impl AlongRowProfile {
    /// Correction at fixed column `x` (held constant beyond the first and last node).
    pub fn at(&self, x: f64) -> [f64; 2] {
        let n = &self.nodes;
        match n.len() {
            0 => [0.0, 0.0],
            _ if x <= n[0].0 => n[0].1,
            _ if x >= n[n.len() - 1].0 => n[n.len() - 1].1,
            _ => {
                let k = n.partition_point(|p| p.0 <= x).clamp(1, n.len() - 1);
                let (a, b) = (n[k - 1], n[k]);
                let t = (x - a.0) / (b.0 - a.0).max(1e-9);
                [
                    a.1[0] + t * (b.1[0] - a.1[0]),
                    a.1[1] + t * (b.1[1] - a.1[1]),
                ]
            }
        }
    }
}

/// The result of [`register`]: maps the fixed panorama's pixels into the moving one.
#[derive(Debug, Clone, PartialEq)]
pub struct Registration {
    /// `[width, height]` of the fixed panorama (the output frame of `resample`).
    pub fixed_size: [usize; 2],
    /// The global model.
    pub global: GlobalModel,
    /// The along-row correction on top of the global model.
    pub profile: AlongRowProfile,
    /// The local refinement on top of the global model and the profile.
    pub field: DisplacementField,
    /// Grey map from the moving panorama's units to the fixed one's.
    pub grey: GreyMap,
    /// Median residual misalignment after registration, pixels.
    pub residual_median_px: f64,
    /// 95th-percentile residual misalignment after registration, pixels.
    pub residual_p95_px: f64,
    /// Local tiles that passed the checks / tiles tried.
    pub tiles_used: [usize; 2],
    /// Residual tiles measured.
    pub residual_tiles: usize,
    /// Doubtful points (few tiles, a large residual).
    pub warnings: Vec<String>,
}

impl Registration {
    /// Moving-panorama coordinates of fixed pixel `(x, y)`.
    pub fn map(&self, x: f64, y: f64) -> [f64; 2] {
        let g = coarse_map(&self.global, &self.profile, x, y);
        let d = self.field.at(x, y);
        [g[0] + d[0], g[1] + d[1]]
    }

    /// The moving panorama resampled into the fixed one's frame (bilinear; NaN
    /// where the moving panorama does not cover), in the moving run's grey units.
    pub fn resample(&self, moving: &Panorama) -> Panorama {
        self.resample_with(moving, GreyMap::IDENTITY)
    }

    /// As [`resample`](Self::resample), converted to the fixed run's grey units with [`Registration::grey`].
    pub fn resample_normalised(&self, moving: &Panorama) -> Panorama {
        self.resample_with(moving, self.grey)
    }

    // Hand-written rather than imageproc's `warp_into_with`: that maps in f32
    // coordinates (a 6000 px panorama would lose sub-pixel precision at its
    // far end) and runs on one thread without imageproc's `rayon` feature;
    // the bilinear NaN rule is `Panorama::sample`'s.
    fn resample_with(&self, moving: &Panorama, grey: GreyMap) -> Panorama {
        let [w, h] = self.fixed_size;
        let mut data = vec![f32::NAN; w * h];
        data.par_chunks_mut(w.max(1))
            .enumerate()
            .for_each(|(y, row)| {
                for (x, out) in row.iter_mut().enumerate() {
                    let [mx, my] = self.map(x as f64, y as f64);
                    let v = moving.sample(mx, my);
                    if v.is_finite() {
                        *out = grey.apply(v as f64) as f32;
                    }
                }
            });
        Panorama {
            width: w,
            height: h,
            data,
        }
    }
}

/// Panorama height the tile settings of [`RegisterConfig`] are meant for (336x256 cameras), pixels;
/// taller panoramas scale the tiles and tolerances up.
const REFERENCE_HEIGHT_PX: f64 = 300.0;
/// Minimum phase-correlation peak of a tile.
const MIN_TILE_RESPONSE: f64 = 0.03;
/// Coarse tiles are downsampled by this factor.
const COARSE_FACTOR: usize = 2;
/// Coarse shifts off the robust global fit by more than this are outliers, pixels.
const GLOBAL_OUTLIER_PX: f64 = 3.0;
/// Fit-and-reject passes of the global model (it settles in two on the
/// rendered flights; the third catches an outlier the second pass exposed).
const GLOBAL_FIT_PASSES: usize = 3;
/// Fewest coarse shifts for a sloped line (scale, tilt); fewer give offsets only.
const MIN_GLOBAL_POINTS: usize = 3;
/// Smallest side of a tile, pixels ([`RegisterConfig::tile_px`] and the
/// coarse tiles after downsampling): phase correlation needs a few texture
/// cells in each direction.
const MIN_TILE_PX: usize = 16;
/// A coarse tile is correlated when at least this share of it is covered in
/// both panoramas (the coarse track only needs the peak, not a clean tile).
const MIN_COARSE_COVERAGE: f64 = 0.5;
/// With fewer than one local tile in this many matched, a warning says the
/// registration leans on the global model.
const FEW_TILES_DIVISOR: usize = 4;
/// The median filter of the tile grid widens its window by up to this many
/// tiles to fill a hole in the grid.
const MAX_MEDIAN_WIDENING: usize = 4;
/// Residual misalignment reported besides the median: this quantile of the
/// residual tiles' shifts.
const RESIDUAL_PERCENTILE: f64 = 0.95;
/// The grey-level fit between the runs samples every this many pixels of the
/// fixed panorama's pixel array.
const GREY_SAMPLE_STEP: usize = 3;

/// A standardised crop of `p` (NaN replaced by 0) and its coverage, sampled
/// at `(x0 + i * f, y0 + j * f)` with bilinear interpolation for real origins.
fn crop(p: &Panorama, x0: f64, y0: f64, w: usize, h: usize, f: usize) -> (Vec<f32>, f64) {
    let mut v = Vec::with_capacity(w * h);
    let mut covered = 0usize;
    let integral = x0.fract() == 0.0 && y0.fract() == 0.0 && f == 1;
    for j in 0..h {
        for i in 0..w {
            let (x, y) = (x0 + (i * f) as f64, y0 + (j * f) as f64);
            let s = if integral {
                if x >= 0.0 && y >= 0.0 && (x as usize) < p.width && (y as usize) < p.height {
                    p.at(x as usize, y as usize)
                } else {
                    f32::NAN
                }
            } else {
                p.sample(x, y)
            };
            if s.is_finite() {
                covered += 1;
            }
            v.push(s);
        }
    }
    let n = covered.max(1) as f64;
    let mean = v
        .iter()
        .filter(|s| s.is_finite())
        .map(|&s| s as f64)
        .sum::<f64>()
        / n;
    let var = v
        .iter()
        .filter(|s| s.is_finite())
        .map(|&s| (s as f64 - mean).powi(2))
        .sum::<f64>()
        / n;
    let inv = if var > 0.0 { 1.0 / var.sqrt() } else { 0.0 };
    for s in v.iter_mut() {
        *s = if s.is_finite() {
            ((*s as f64 - mean) * inv) as f32
        } else {
            0.0
        };
    }
    (v, covered as f64 / (w * h).max(1) as f64)
}

/// Border of the edge map left uncovered, pixels: the blur and the central
/// differences each need one neighbour on every side.
const EDGE_BORDER_PX: usize = 2;

/// The edge map of a panorama: gradient magnitude (central differences) of the
/// panorama after a 3x3 box blur, NaN where the 5x5 neighbourhood is not
/// fully covered. Thermal and visible-light views of a row share edges (canopy
/// outline, poles, wires, gaps) but not grey levels, which may even be
/// inverted between the two, so cross-modal registration correlates edges.
///
/// The filters are imageproc's separable correlations on `Luma<f32>`: a NaN
/// (uncovered) pixel turns every sum it enters into NaN, which is the
/// missing-data rule wanted here; imageproc pads the border by continuity, so
/// the `EDGE_BORDER_PX` border, where that padding would invent data, is set
/// to NaN afterwards.
pub fn edge_map(p: &Panorama) -> Panorama {
    use imageproc::filter::{horizontal_filter, separable_filter_equal, vertical_filter};
    let (w, h) = (p.width, p.height);
    let uncovered = || Panorama {
        width: w,
        height: h,
        data: vec![f32::NAN; w * h],
    };
    let (Ok(wu), Ok(hu)) = (u32::try_from(w), u32::try_from(h)) else {
        return uncovered();
    };
    let Some(img) =
        image::ImageBuffer::<image::Luma<f32>, Vec<f32>>::from_raw(wu, hu, p.data.clone())
    else {
        return uncovered();
    };
    if w <= 2 * EDGE_BORDER_PX || h <= 2 * EDGE_BORDER_PX {
        return uncovered();
    }
    let blur = separable_filter_equal(&img, &[1.0f32 / 3.0; 3]);
    let diff = [-0.5f32, 0.0, 0.5];
    let gx = horizontal_filter(&blur, &diff);
    let gy = vertical_filter(&blur, &diff);
    let mut data: Vec<f32> = gx
        .as_raw()
        .iter()
        .zip(gy.as_raw())
        .map(|(a, b)| a.hypot(*b))
        .collect();
    for (y, row) in data.chunks_exact_mut(w).enumerate() {
        if y < EDGE_BORDER_PX || y + EDGE_BORDER_PX >= h {
            row.fill(f32::NAN);
        } else {
            row[..EDGE_BORDER_PX].fill(f32::NAN);
            row[w - EDGE_BORDER_PX..].fill(f32::NAN);
        }
    }
    Panorama {
        width: w,
        height: h,
        data,
    }
}

/// Registers panoramas of different modalities (the visible-light panorama
/// onto a thermal one): [`register`] on their [`edge_map`]s. The result's grey
/// map relates edge strengths, not grey levels; use
/// [`Registration::resample`] on the moving panorama itself.
///
/// # Errors
/// As [`register`].
pub fn register_cross_modal(
    moving: &Panorama,
    fixed: &Panorama,
    config: &RegisterConfig,
) -> Result<Registration, Error> {
    let mut reg = register(&edge_map(moving), &edge_map(fixed), config)?;
    reg.grey = GreyMap::IDENTITY;
    Ok(reg)
}

/// Nearest-rank median (the upper middle of an even count), 0 when `v` is
/// empty (no tile: no displacement, no residual measured).
fn median_or_zero(v: &mut [f64]) -> f64 {
    median(v, Quantile::NearestRank).unwrap_or(0.0)
}

/// Shift of `moving` relative to `fixed` at a tile: returns `[dx, dy]` such
/// that fixed `(x, y)` matches moving `(x + dx, y + dy)`, given moving
/// coordinates `(mx, my)` predicted for the tile's corner `(fx, fy)`.
#[allow(clippy::too_many_arguments)]
fn tile_shift(
    fixed: &Panorama,
    moving: &Panorama,
    fx: f64,
    fy: f64,
    mx: f64,
    my: f64,
    tw: usize,
    th: usize,
    f: usize,
    min_cov: f64,
) -> Result<Option<([f64; 2], f64)>, Error> {
    let (a, ca) = crop(fixed, fx, fy, tw, th, f);
    let (b, cb) = crop(moving, mx, my, tw, th, f);
    if ca < min_cov || cb < min_cov {
        return Ok(None);
    }
    let s = phase_shift(&a, &b, tw, th)?;
    if s.response < MIN_TILE_RESPONSE {
        return Ok(None);
    }
    // Content at fixed crop (u, v) is at moving crop (u + s.dx, v + s.dy).
    Ok(Some((
        [mx + s.dx * f as f64 - fx, my + s.dy * f as f64 - fy],
        s.response,
    )))
}

/// Registers `moving` onto `fixed`.
///
/// # Errors
/// [`Error::Registration`] when the panoramas share too little or no tile matches;
/// [`Error::InvalidConfig`] for bad settings.
///
/// # Example
/// ```no_run
/// # use orchard_pipeline::{panorama::Panorama, register::{register, RegisterConfig}};
/// # let (inspection, baseline) = (Panorama::new_uncovered(8, 8), Panorama::new_uncovered(8, 8));
/// let reg = register(&inspection, &baseline, &RegisterConfig::default())?;
/// let aligned = reg.resample_normalised(&inspection);
/// println!("residual median {:.2} px, p95 {:.2} px", reg.residual_median_px, reg.residual_p95_px);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn register(
    moving: &Panorama,
    fixed: &Panorama,
    config: &RegisterConfig,
) -> Result<Registration, Error> {
    if config.tile_px < MIN_TILE_PX
        || config.tile_step_px == 0
        || config.coarse_tile_px < 2 * config.tile_px
    {
        return Err(Error::InvalidConfig {
            name: "RegisterConfig",
            reason: "tile_px >= 16, tile_step_px > 0 and coarse_tile_px >= 2 tile_px are needed"
                .into(),
        });
    }
    let mut warnings = Vec::new();
    let h = fixed.height.min(moving.height);
    if fixed.width < config.coarse_tile_px / 2 || h < config.tile_px {
        return Err(Error::Registration {
            reason: format!(
                "panoramas too small ({}x{} and {}x{})",
                fixed.width, fixed.height, moving.width, moving.height
            ),
        });
    }
    // 1. Coarse track, left to right.
    let f = COARSE_FACTOR;
    let ctw = (config.coarse_tile_px.min(fixed.width) / f).max(MIN_TILE_PX);
    let cth = (h / f).max(MIN_TILE_PX);
    // The coarse tiles span the panorama's full height from its top row.
    let y_off = 0.0;
    let mut pred = [0.0f64, 0.0f64];
    let mut coarse: Vec<(f64, [f64; 2], f64)> = Vec::new(); // (tile centre x, shift, response)
    let stride = ctw * f / 2;
    let mut x = 0usize;
    while x + ctw * f <= fixed.width + stride {
        let fx = x.min(fixed.width.saturating_sub(ctw * f)) as f64;
        let r = tile_shift(
            fixed,
            moving,
            fx,
            y_off,
            fx + pred[0],
            y_off + pred[1],
            ctw,
            cth,
            f,
            MIN_COARSE_COVERAGE,
        )?;
        if let Some((s, resp)) = r
            && (s[0] - pred[0]).abs() <= config.max_shift_px as f64
        {
            coarse.push((fx + (ctw * f) as f64 / 2.0, s, resp));
            pred = s;
        }
        if x + ctw * f >= fixed.width {
            break;
        }
        x += stride;
    }
    if coarse.is_empty() {
        return Err(Error::Registration {
            reason: "no coarse tile matched: the panoramas do not overlap or carry no texture"
                .into(),
        });
    }
    // 2. Global model by robust least squares, and the coarse track's
    //    departures from it along the row.
    let global = fit_global(&coarse);
    let profile = along_row_profile(&coarse, &global);
    // 3. Local refinement grid.
    // Tiles and tolerances are set for 336x256 cameras (panoramas ~300 px
    // high); a 640x512 camera sees the same canopy with twice the pixels.
    let res_scale = (h as f64 / REFERENCE_HEIGHT_PX).max(1.0);
    let tw = ((config.tile_px as f64 * res_scale).round() as usize).min(h);
    let step = (config.tile_step_px as f64 * res_scale).round() as usize;
    let max_local_px = config.max_local_px * res_scale;
    let nx = if fixed.width >= tw {
        (fixed.width - tw) / step + 1
    } else {
        0
    };
    let ny = if h >= tw { (h - tw) / step + 1 } else { 0 };
    let nodes: Vec<(usize, usize)> = (0..ny).flat_map(|j| (0..nx).map(move |i| (i, j))).collect();
    let local: Vec<Option<[f64; 2]>> = nodes
        .par_iter()
        .map(|&(i, j)| -> Result<Option<[f64; 2]>, Error> {
            let (fx, fy) = ((i * step) as f64, (j * step) as f64);
            let c = (fx + tw as f64 / 2.0, fy + tw as f64 / 2.0);
            let g = coarse_map(&global, &profile, c.0, c.1);
            let (mx, my) = (
                (g[0] - tw as f64 / 2.0).round(),
                (g[1] - tw as f64 / 2.0).round(),
            );
            let Some((s, _)) = tile_shift(
                fixed,
                moving,
                fx,
                fy,
                mx,
                my,
                tw,
                tw,
                1,
                config.min_tile_coverage,
            )?
            else {
                return Ok(None);
            };
            // s is the tile's displacement (one shift for the whole tile, i.e.
            // at its centre); the local correction is relative to the coarse
            // map at the centre, where the field node sits.
            let gc = coarse_map(&global, &profile, c.0, c.1);
            let d = [c.0 + s[0] - gc[0], c.1 + s[1] - gc[1]];
            if d[0].hypot(d[1]) > max_local_px {
                return Ok(None);
            }
            Ok(Some(d))
        })
        .collect::<Result<_, _>>()?;
    let used = local.iter().filter(|l| l.is_some()).count();
    if used * FEW_TILES_DIVISOR < nodes.len() {
        warnings.push(format!(
            "only {used} of {} local tiles matched; the registration leans on the global model",
            nodes.len()
        ));
    }
    let field = median_field(
        &local,
        nx,
        ny,
        config.median_radius,
        tw as f64 / 2.0,
        step as f64,
    );
    let mut reg = Registration {
        fixed_size: [fixed.width, fixed.height],
        global,
        profile,
        field,
        grey: GreyMap::IDENTITY,
        residual_median_px: 0.0,
        residual_p95_px: 0.0,
        tiles_used: [used, nodes.len()],
        residual_tiles: 0,
        warnings: Vec::new(),
    };
    // 4. Residual on a grid offset by half a step.
    let warped = reg.resample(moving);
    let half = step / 2;
    let rnodes: Vec<(usize, usize)> = nodes
        .iter()
        .map(|&(i, j)| (i * step + half, j * step + half))
        .filter(|&(x, y)| x + tw <= fixed.width && y + tw <= h)
        .collect();
    let mut resid: Vec<f64> = rnodes
        .par_iter()
        .map(|&(x, y)| -> Result<Option<f64>, Error> {
            let (fx, fy) = (x as f64, y as f64);
            Ok(tile_shift(
                fixed,
                &warped,
                fx,
                fy,
                fx,
                fy,
                tw,
                tw,
                1,
                config.min_tile_coverage,
            )?
            // Every matched tile counts, also a large miss the local
            // refinement could not correct.
            .map(|(s, _)| s[0].hypot(s[1])))
        })
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .flatten()
        .collect();
    reg.residual_tiles = resid.len();
    reg.residual_median_px = median_or_zero(&mut resid);
    reg.residual_p95_px =
        quantile(&mut resid, RESIDUAL_PERCENTILE, Quantile::NearestRank).unwrap_or(0.0);
    if reg.residual_tiles == 0 {
        warnings.push("no tile available to measure the residual misalignment".into());
    }
    // 5. Grey levels.
    let (from, to): (Vec<f32>, Vec<f32>) = warped
        .data
        .iter()
        .zip(&fixed.data)
        .step_by(GREY_SAMPLE_STEP)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .unzip();
    match fit_grey_map(&from, &to) {
        Some(g) => reg.grey = g,
        None => warnings.push("the grey levels of the two runs could not be matched".into()),
    }
    reg.warnings = warnings;
    Ok(reg)
}

/// The global model plus the along-row profile at fixed `(x, y)`.
fn coarse_map(global: &GlobalModel, profile: &AlongRowProfile, x: f64, y: f64) -> [f64; 2] {
    let g = global.map(x, y);
    let p = profile.at(x);
    [g[0] + p[0], g[1] + p[1]]
}

/// The coarse shifts minus the global model, median of each tile and its two
/// neighbours (one bad coarse tile inside the row does not bend the profile;
/// the end tiles are taken as measured).
fn along_row_profile(coarse: &[(f64, [f64; 2], f64)], global: &GlobalModel) -> AlongRowProfile {
    let dev: Vec<(f64, [f64; 2])> = coarse
        .iter()
        .map(|&(x, s, _)| {
            // The global model's shift at this column (its tilt depends on x only).
            let g = global.map(x, 0.0);
            (x, [s[0] - (g[0] - x), s[1] - g[1]])
        })
        .collect();
    let nodes = (0..dev.len())
        .map(|k| {
            if k == 0 || k + 1 == dev.len() {
                return dev[k];
            }
            let (lo, hi) = (k - 1, k + 2);
            let mut xs: Vec<f64> = dev[lo..hi].iter().map(|d| d.1[0]).collect();
            let mut ys: Vec<f64> = dev[lo..hi].iter().map(|d| d.1[1]).collect();
            (dev[k].0, [median_or_zero(&mut xs), median_or_zero(&mut ys)])
        })
        .collect();
    AlongRowProfile { nodes }
}

fn fit_global(coarse: &[(f64, [f64; 2], f64)]) -> GlobalModel {
    // Weighted LSQ of s = a + b x (for x and y), reject, refit.
    let fit = |pts: &[(f64, f64, f64)]| -> (f64, f64) {
        let sw: f64 = pts.iter().map(|p| p.2).sum();
        if pts.len() < MIN_GLOBAL_POINTS || sw <= 0.0 {
            let m = pts.iter().map(|p| p.1 * p.2).sum::<f64>() / sw.max(1e-12);
            return (m, 0.0);
        }
        let mx = pts.iter().map(|p| p.0 * p.2).sum::<f64>() / sw;
        let my = pts.iter().map(|p| p.1 * p.2).sum::<f64>() / sw;
        let sxx: f64 = pts.iter().map(|p| p.2 * (p.0 - mx).powi(2)).sum();
        let sxy: f64 = pts.iter().map(|p| p.2 * (p.0 - mx) * (p.1 - my)).sum();
        let b = if sxx > 1e-9 { sxy / sxx } else { 0.0 };
        (my - b * mx, b)
    };
    let mut keep: Vec<bool> = vec![true; coarse.len()];
    let mut model = ((0.0, 0.0), (0.0, 0.0));
    for _ in 0..GLOBAL_FIT_PASSES {
        let xs: Vec<(f64, f64, f64)> = coarse
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(c, _)| (c.0, c.1[0], c.2))
            .collect();
        let ys: Vec<(f64, f64, f64)> = coarse
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(c, _)| (c.0, c.1[1], c.2))
            .collect();
        model = (fit(&xs), fit(&ys));
        let mut changed = false;
        for (c, k) in coarse.iter().zip(keep.iter_mut()) {
            let ex = c.1[0] - (model.0.0 + model.0.1 * c.0);
            let ey = c.1[1] - (model.1.0 + model.1.1 * c.0);
            let ok = ex.hypot(ey) <= GLOBAL_OUTLIER_PX;
            if ok != *k {
                changed = true;
            }
            *k = ok;
        }
        if !changed || keep.iter().filter(|k| **k).count() < 2 {
            break;
        }
    }
    GlobalModel {
        scale_x: model.0.1,
        shift_x: model.0.0,
        shift_y: model.1.0,
        tilt: model.1.1,
    }
}

fn median_field(
    local: &[Option<[f64; 2]>],
    nx: usize,
    ny: usize,
    r: usize,
    origin: f64,
    step: f64,
) -> DisplacementField {
    let mut d = vec![[0.0; 2]; nx * ny];
    for j in 0..ny {
        for i in 0..nx {
            let mut xs = Vec::new();
            let mut ys = Vec::new();
            let mut radius = r;
            // Widen the window until something is found (holes in the grid).
            while xs.is_empty() && radius <= r + MAX_MEDIAN_WIDENING {
                for jj in j.saturating_sub(radius)..(j + radius + 1).min(ny) {
                    for ii in i.saturating_sub(radius)..(i + radius + 1).min(nx) {
                        if let Some(v) = local[jj * nx + ii] {
                            xs.push(v[0]);
                            ys.push(v[1]);
                        }
                    }
                }
                radius += 1;
            }
            d[j * nx + i] = [median_or_zero(&mut xs), median_or_zero(&mut ys)];
        }
    }
    DisplacementField {
        origin: [origin, origin],
        step,
        nx,
        ny,
        d,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(x: f64, y: f64) -> f32 {
        use orchard_datasets::synth::value_noise;
        let t = value_noise(x, y, 4.0, 1)
            + 0.8 * value_noise(x, y, 11.0, 2)
            + 0.6 * value_noise(x, y, 37.0, 3);
        (t * 40.0 + 120.0) as f32
    }

    /// A panorama seeing the scene through `to_scene(x, y)`.
    fn render(
        w: usize,
        h: usize,
        to_scene: impl Fn(f64, f64) -> (f64, f64),
        gain: f32,
        offset: f32,
    ) -> Panorama {
        let data = (0..w * h)
            .map(|i| {
                let (sx, sy) = to_scene((i % w) as f64, (i / w) as f64);
                gain * scene(sx, sy) + offset
            })
            .collect();
        Panorama {
            width: w,
            height: h,
            data,
        }
    }

    /// Median and 95th percentile of the registration's error against the
    /// truth (moving pixel -> scene point), away from the borders.
    fn true_misalignment(
        reg: &Registration,
        truth: impl Fn(f64, f64) -> (f64, f64),
        w: usize,
        h: usize,
    ) -> (f64, f64) {
        let mut errs = Vec::new();
        for x in (200..w - 200).step_by(50) {
            for y in (40..h - 40).step_by(40) {
                let [mx, my] = reg.map(x as f64, y as f64);
                let (sx, sy) = truth(mx, my);
                errs.push((sx - x as f64).hypot(sy - y as f64));
            }
        }
        (
            median_or_zero(&mut errs),
            quantile(&mut errs, 0.95, Quantile::NearestRank).unwrap_or(0.0),
        )
    }

    #[test]
    fn recovers_offset_scale_and_sway_with_subpixel_residual() -> Result<(), Error> {
        let (w, h) = (2400, 200);
        let fixed = render(w, h, |x, y| (x, y), 1.0, 0.0);
        // Moving run: 1.5 % larger scale, 23.4 px ahead, 3.2 px lower, a slow sway, other AGC.
        let sway = |x: f64| 1.5 * (x / 300.0).sin();
        let truth = |x: f64, y: f64| -> (f64, f64) {
            // moving pixel (mx, my) shows scene point:
            let sx = (x - 23.4) / 1.015;
            (sx, y - 3.2 - sway(sx))
        };
        let moving = render(w, h, truth, 0.7, 15.0);
        let reg = register(&moving, &fixed, &RegisterConfig::default())?;
        assert!(
            (reg.global.scale_x - 0.015).abs() < 0.002,
            "{:?}",
            reg.global
        );
        let (med, p95) = true_misalignment(&reg, truth, w, h);
        assert!(
            med < 0.5 && p95 < 1.0,
            "true misalignment median {med}, p95 {p95}"
        );
        assert!(
            reg.residual_median_px < 1.0 && reg.residual_p95_px < 2.0,
            "{reg:?}"
        );
        assert!((reg.grey.gain - 1.0 / 0.7).abs() < 0.05, "{:?}", reg.grey);
        let out = reg.resample_normalised(&moving);
        let (mut diff, mut n) = (0.0, 0);
        for y in 40..h - 40 {
            for x in 200..w - 200 {
                let i = y * w + x;
                if out.data[i].is_finite() {
                    diff += (out.data[i] - fixed.data[i]).abs() as f64;
                    n += 1;
                }
            }
        }
        assert!(
            diff / (n as f64) < 4.0,
            "mean abs grey difference {}",
            diff / n as f64
        );
        Ok(())
    }

    #[test]
    fn cross_modal_registration_follows_edges_not_grey_levels() -> Result<(), Error> {
        let (w, h) = (2000, 200);
        let fixed = render(w, h, |x, y| (x, y), 1.0, 0.0);
        // The other modality: inverted and squashed grey levels (a plain
        // correlation of grey levels peaks the wrong way), 14.3 px ahead,
        // 2.6 px lower, 0.4 % larger.
        let truth = |x: f64, y: f64| -> (f64, f64) { ((x - 14.3) / 1.004, y - 2.6) };
        let mut moving = render(w, h, truth, 1.0, 0.0);
        for v in &mut moving.data {
            *v = 255.0 - 0.004 * *v * *v;
        }
        let reg = register_cross_modal(&moving, &fixed, &RegisterConfig::default())?;
        let (med, p95) = true_misalignment(&reg, truth, w, h);
        assert!(
            med < 0.5 && p95 < 1.0,
            "true misalignment median {med}, p95 {p95}"
        );
        Ok(())
    }

    /// The naive edge map: a 3x3 box mean, then central differences, each
    /// written out per pixel; NaN on the 2-pixel border and wherever a sum
    /// meets an uncovered pixel.
    fn naive_edge_map(p: &Panorama) -> Vec<f32> {
        let (w, h) = (p.width, p.height);
        let px = |x: usize, y: usize| p.data[y * w + x];
        let blur = |x: usize, y: usize| -> f32 {
            let mut sum = 0.0f32;
            for yy in y - 1..=y + 1 {
                for xx in x - 1..=x + 1 {
                    sum += px(xx, yy);
                }
            }
            sum / 9.0
        };
        let mut out = vec![f32::NAN; w * h];
        for y in 2..h.saturating_sub(2) {
            for x in 2..w.saturating_sub(2) {
                let gx = blur(x + 1, y) - blur(x - 1, y);
                let gy = blur(x, y + 1) - blur(x, y - 1);
                out[y * w + x] = 0.5 * gx.hypot(gy);
            }
        }
        out
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]

        /// imageproc's separable filters give the naive edge map: the same
        /// NaN (uncovered) pixels and the same values to float rounding.
        #[test]
        fn edge_map_matches_the_naive_filter(
            w in 5usize..40,
            h in 5usize..30,
            seed in 0u64..1000,
            holes in proptest::collection::vec((0usize..40, 0usize..30), 0..6),
        ) {
            let mut p = render(w, h, |x, y| (x + seed as f64 * 7.1, y), 1.0, 0.0);
            for (hx, hy) in holes {
                if hx < w && hy < h {
                    p.data[hy * w + hx] = f32::NAN;
                }
            }
            let got = edge_map(&p);
            let want = naive_edge_map(&p);
            for (i, (g, n)) in got.data.iter().zip(&want).enumerate() {
                proptest::prop_assert_eq!(g.is_nan(), n.is_nan(), "pixel {}", i);
                if n.is_finite() {
                    proptest::prop_assert!((g - n).abs() <= 1e-3 + 1e-5 * n.abs(), "pixel {}: {} vs {}", i, g, n);
                }
            }
        }
    }

    #[test]
    fn disjoint_panoramas_fail_clearly() {
        let a = Panorama::new_uncovered(1024, 128);
        let b = Panorama::new_uncovered(1024, 128);
        assert!(matches!(
            register(&a, &b, &RegisterConfig::default()),
            Err(Error::Registration { .. })
        ));
    }
}
