//! Stage 5: the features of every emitter.
//!
//! # Method
//! - **Remaining effect** per zone: the mean inspection effect over the
//!   zone's wetted canopy pixels (baseline effect within
//!   [`ZONE_PIXEL_RANGE`] of the zone's median) divided by the mean baseline
//!   effect there, normalised by the median of the same ratio of the
//!   neighbouring emitters (so differences of air and water temperature
//!   between runs cancel). Its robust spread over the row is the row's noise.
//! - **Coverage**: the fraction of an emitter's canopy cell that every run
//!   films.
//! - **Extra water**: `inspection - baseline` effect, each in units of its
//!   run's typical effect, smoothed over [`SPOT_SMOOTH_FT`]; its peak near an
//!   emitter (between the top of the canopy and the ground) is the gusher
//!   evidence, kept only by the emitter with the strongest peak among its
//!   neighbours and compared with a threshold that adapts to the row's noise.
//!   Pixels within the two smoothing radii of a pixel some run did not film
//!   are not searched: the smoothing would carry one run's effect past the
//!   edge of what it filmed.

use ndarray::{Array2, Zip};
use orchard_common::stats::{Quantile::NearestRank, median};
use orchard_formats::Zone;

use super::band::{Band, CANOPY_MID_FT};
use super::filters::{box_mean, mad_sigma};
use super::locate::EmitterColumns;
use super::realign::EffectMaps;
use super::{ClassifierConfig, RowInput, TINY, ZoneGeometry, radius_px};

/// Margin kept inside a zone's band edges, feet.
const ZONE_EDGE_FT: f64 = 0.5;
/// Zone pixels used for the remaining-effect ratio: baseline effect within
/// this range of the zone's median (drops gaps, lines and hardware).
const ZONE_PIXEL_RANGE: (f64, f64) = (0.35, 2.0);
/// A zone needs more than this many such pixels for a ratio.
const MIN_ZONE_PIXELS: usize = 10;
/// A zone whose baseline effect is below this fraction of the row's typical
/// effect has too little sprayed canopy to judge.
const MIN_ZONE_EFFECT: f64 = 0.3;
/// Smoothing radius of the gusher (extra-water) map, feet.
const SPOT_SMOOTH_FT: f64 = 0.25;
/// The extra-water search stays this far below the top of the canopy band, feet
/// (the hardware and supply line at the top of a Spinner are wet in both runs).
const SPOT_TOP_MARGIN_FT: f64 = 1.0;
/// ... and above this height, feet.
const SPOT_LOWEST_FT: f64 = 0.7;
/// The gusher threshold is at least this many times the row's typical extra-water peak.
const GUSHER_NOISE_FACTOR: f64 = 1.8;
/// Without a clear run, pixels whose baseline effect is below minus this
/// fraction of the row's typical effect are left out of the extra-water map.
const FALLBACK_NOT_CANOPY: f32 = 0.3;
/// Without a clear run a gusher's spot must show at least this inspection
/// effect, as a fraction of the row's typical one.
const FALLBACK_SPOT_MIN_WET: f32 = 0.8;

/// Per-emitter features (for diagnostics and tuning).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EmitterFeatures {
    /// Column of the emitter on the panorama after the local search.
    pub x_px: f64,
    /// Remaining effect of the upper zone (Spinner: the whole tree).
    pub remaining_upper: Option<f64>,
    /// Remaining effect of the lower zone (Hadar only).
    pub remaining_lower: Option<f64>,
    /// Peak extra water near the emitter, fraction of the local spray contrast.
    pub excess_peak: f64,
    /// Height of that peak, feet.
    pub excess_height_ft: f64,
}

/// The heights a zone's remaining effect is measured over.
#[derive(Debug, Clone, Copy)]
pub(super) struct ZoneBand {
    /// Which zone.
    pub zone: Zone,
    /// Lowest height, feet.
    pub lo_ft: f64,
    /// Highest height, feet.
    pub hi_ft: f64,
}

/// The zones of an emitter type in the canopy `band`, upper first.
pub(super) fn zone_bands(geo: ZoneGeometry, band: &Band) -> Vec<ZoneBand> {
    let top_ft = band.height_ft(band.top_px) - ZONE_EDGE_FT;
    let bottom_ft = band.height_ft(band.bottom_px) + ZONE_EDGE_FT;
    match geo.split_ft {
        Some(split) => vec![
            ZoneBand {
                zone: Zone::Upper,
                lo_ft: split + ZONE_EDGE_FT,
                hi_ft: top_ft,
            },
            ZoneBand {
                zone: Zone::Lower,
                lo_ft: bottom_ft,
                hi_ft: split - ZONE_EDGE_FT,
            },
        ],
        None => vec![ZoneBand {
            zone: Zone::Whole,
            lo_ft: bottom_ft,
            hi_ft: top_ft,
        }],
    }
}

/// The mean (baseline, inspection) effect over one zone's wetted canopy pixels.
#[derive(Debug, Clone, Copy)]
struct ZoneMeans {
    baseline: f64,
    inspection: f64,
}

/// The remaining effect of every zone of every emitter.
#[derive(Debug, Clone)]
pub(super) struct RemainingEffect {
    /// `ratio[zone][emitter]`, normalised by the neighbours' (zones in
    /// [`zone_bands`] order); `None` where the zone has too little canopy.
    pub ratio: Vec<Vec<Option<f64>>>,
    /// The baseline's typical zone effect (median over zones), grey units.
    pub typical_baseline: f64,
    /// The inspection's typical zone effect, grey units (the baseline's when
    /// the inspection's is not positive).
    pub typical_inspection: f64,
    /// Robust spread (1.4826 x MAD) of all ratios, NaN when there are none.
    pub noise: f64,
}

impl RemainingEffect {
    /// Measures the zones' remaining effect on the re-aligned `maps`.
    pub fn measure(
        maps: &EffectMaps,
        zones: &[ZoneBand],
        band: &Band,
        xs: &[f64],
        geo: ZoneGeometry,
        cfg: &ClassifierConfig,
    ) -> Self {
        let raw = zone_means(maps, zones, band, xs, geo);
        // Typical effect of each run (median over zones) and normalised ratios.
        let mut all_b: Vec<f64> = raw.iter().flatten().flatten().map(|p| p.baseline).collect();
        let mut all_i: Vec<f64> = raw
            .iter()
            .flatten()
            .flatten()
            .map(|p| p.inspection)
            .collect();
        let k_b = median(&mut all_b, NearestRank).unwrap_or(1.0).max(TINY);
        let k_i = median(&mut all_i, NearestRank).unwrap_or(1.0);
        let k_i = if k_i > 0.0 { k_i } else { k_b };
        let ratio: Vec<Vec<Option<f64>>> = raw
            .iter()
            .map(|zr| {
                let rho: Vec<Option<f64>> = zr
                    .iter()
                    .map(|p| {
                        p.filter(|p| p.baseline > MIN_ZONE_EFFECT * k_b)
                            .map(|p| p.inspection / p.baseline)
                    })
                    .collect();
                (0..rho.len())
                    .map(|u| {
                        let r = rho[u]?;
                        let lo = u.saturating_sub(cfg.neighbourhood_units);
                        let hi = (u + cfg.neighbourhood_units + 1).min(rho.len());
                        let mut nb: Vec<f64> = (lo..hi).filter_map(|k| rho[k]).collect();
                        let m = median(&mut nb, NearestRank)
                            .filter(|m| *m > 0.0)
                            .unwrap_or(k_i / k_b);
                        Some(r / m)
                    })
                    .collect()
            })
            .collect();
        let all: Vec<f64> = ratio.iter().flatten().flatten().copied().collect();
        Self {
            ratio,
            typical_baseline: k_b,
            typical_inspection: k_i,
            noise: mad_sigma(&all).unwrap_or(f64::NAN),
        }
    }
}

/// `means[zone][emitter]` over each zone's wetted canopy pixels within the
/// core of each emitter's wetting (`None`: no baseline effect there; a zone
/// whose median baseline effect is not positive gets inspection 0).
fn zone_means(
    maps: &EffectMaps,
    zones: &[ZoneBand],
    band: &Band,
    xs: &[f64],
    geo: ZoneGeometry,
) -> Vec<Vec<Option<ZoneMeans>>> {
    let (eb, ei) = (&maps.baseline, &maps.inspection);
    let w = eb.ncols();
    let core = geo.core_half_ft / band.ft_per_px;
    let mut raw: Vec<Vec<Option<ZoneMeans>>> = vec![vec![None; xs.len()]; zones.len()];
    for (zi, z) in zones.iter().enumerate() {
        let (ya, yb) = (band.row_of(z.hi_ft) as usize, band.row_of(z.lo_ft) as usize);
        for (u, &xc) in xs.iter().enumerate() {
            let (xa, xb) = ((xc - core).max(0.0) as usize, ((xc + core) as usize).min(w));
            if xa >= xb || ya >= yb {
                continue;
            }
            let win_b = eb.slice(ndarray::s![ya..yb, xa..xb]);
            let win_i = ei.slice(ndarray::s![ya..yb, xa..xb]);
            let mut vb: Vec<f64> = win_b
                .iter()
                .filter(|v| v.is_finite())
                .map(|&v| f64::from(v))
                .collect();
            let Some(mb) = median(&mut vb, NearestRank) else {
                continue;
            };
            if mb <= 0.0 {
                raw[zi][u] = Some(ZoneMeans {
                    baseline: mb,
                    inspection: 0.0,
                });
                continue;
            }
            let (mut sb, mut si, mut n) = (0.0, 0.0, 0usize);
            Zip::from(&win_b).and(&win_i).for_each(|&b, &i| {
                let b = f64::from(b);
                if b.is_finite()
                    && i.is_finite()
                    && b >= ZONE_PIXEL_RANGE.0 * mb
                    && b <= ZONE_PIXEL_RANGE.1 * mb
                {
                    sb += b;
                    si += f64::from(i);
                    n += 1;
                }
            });
            if n > MIN_ZONE_PIXELS {
                raw[zi][u] = Some(ZoneMeans {
                    baseline: sb / n as f64,
                    inspection: si / n as f64,
                });
            }
        }
    }
    raw
}

/// Fraction of each emitter's canopy cell (the core of its wetting over the
/// band's `rows`) that every run covers.
pub(super) fn coverage(
    input: &RowInput<'_>,
    xs: &[f64],
    rows: (usize, usize),
    geo: ZoneGeometry,
) -> Vec<f64> {
    let (y_lo, y_hi) = rows;
    let w = input.inspection.ncols();
    let core = geo.core_half_ft / input.ft_per_px;
    xs.iter()
        .map(|&xc| {
            let (xa, xb) = ((xc - core).floor(), (xc + core).ceil());
            let total = ((xb - xa).max(0.0) as usize) * y_hi.saturating_sub(y_lo);
            if total == 0 {
                return 0.0;
            }
            let (xa, xb) = (xa.max(0.0) as usize, (xb.max(0.0) as usize).min(w));
            let mut n = 0usize;
            for y in y_lo..y_hi {
                for x in xa..xb {
                    if input.inspection[(y, x)].is_finite()
                        && input.baseline[(y, x)].is_finite()
                        && input.clear.is_none_or(|c| c[(y, x)].is_finite())
                    {
                        n += 1;
                    }
                }
            }
            n as f64 / total as f64
        })
        .collect()
}

/// The extra-water maps of a row.
#[derive(Debug, Clone)]
pub(super) struct ExcessMaps {
    /// Loss of spray effect, fraction of the local spray contrast (+ = less
    /// spray than the baseline), NaN uncovered: the report's difference image.
    pub difference: Array2<f32>,
    /// The extra water searched for gushers (smoothed; NaN within the two
    /// smoothing radii of a pixel some run did not film, and, without a clear
    /// run, where [`fallback_spot_map`] leaves pixels out).
    pub search: Array2<f32>,
}

impl ExcessMaps {
    /// The extra water of the inspection over the baseline, each in units of
    /// its run's typical effect.
    pub fn new(
        maps: &EffectMaps,
        remaining: &RemainingEffect,
        ft_per_px: f64,
        fallback: bool,
    ) -> Self {
        let nb_map = maps
            .baseline
            .mapv(|v| v / remaining.typical_baseline as f32);
        let ni_map = maps
            .inspection
            .mapv(|v| v / remaining.typical_inspection as f32);
        let mut excess = ni_map.clone();
        Zip::from(&mut excess)
            .and(&nb_map)
            .for_each(|e, &b| *e -= b);
        let r_spot = radius_px(SPOT_SMOOTH_FT, ft_per_px);
        let excess_s = box_mean(excess.view(), r_spot, r_spot);
        let difference = excess_s.mapv(|v| -v);
        let mut search = if fallback {
            fallback_spot_map(&excess_s, &nb_map, &ni_map, r_spot)
        } else {
            excess_s
        };
        // Only where the smoothing saw filmed pixels alone: near the edge of
        // what a run filmed, the NaN-aware smoothing carries the filmed side's
        // effect past the edge, where the other run's real effect differs, and
        // that difference looks like extra water (issue 16: a working emitter
        // at the end of a short inspection was called a gusher from it).
        let r_edge = r_spot + maps.r_smooth;
        let filmed = maps.filmed.mapv(|f| if f { 1.0f32 } else { 0.0 });
        let support = box_mean(filmed.view(), r_edge, r_edge);
        Zip::from(&mut search).and(&support).for_each(|e, &s| {
            if s < 1.0 {
                *e = f32::NAN;
            }
        });
        Self { difference, search }
    }
}

/// The extra-water map searched for gushers when the row has no clear run.
///
/// Without a clear run the dry texture stays in both effect maps and cancels
/// only as far as the two runs' spray contrasts agree, so two kinds of pixel
/// are left out: those near pixels the baseline shows against the spray
/// direction (lines, sunlit ground and trunks: no wet canopy), and those where
/// the inspection is not clearly wet (a soaked spot is at water temperature;
/// a residue of texture over dry canopy is not).
fn fallback_spot_map(
    excess_s: &Array2<f32>,
    nb_map: &Array2<f32>,
    ni_map: &Array2<f32>,
    r_spot: usize,
) -> Array2<f32> {
    let not_canopy = nb_map.mapv(|b| if b < -FALLBACK_NOT_CANOPY { 1.0 } else { 0.0 });
    let near_not_canopy = box_mean(not_canopy.view(), r_spot, r_spot);
    let wet_i = box_mean(ni_map.view(), r_spot, r_spot);
    let mut out = excess_s.clone();
    Zip::from(&mut out)
        .and(&near_not_canopy)
        .and(&wet_i)
        .for_each(|e, &n, &wi| {
            if n > 0.0 || wi.is_nan() || wi < FALLBACK_SPOT_MIN_WET {
                *e = f32::NAN;
            }
        });
    out
}

/// The features of every emitter: its column, its zones' remaining effect
/// and the peak of extra water within half a spacing of it.
pub(super) fn emitter_features(
    excess: &ExcessMaps,
    remaining: &RemainingEffect,
    zones: &[ZoneBand],
    band: &Band,
    columns: &EmitterColumns,
    geo: ZoneGeometry,
) -> Vec<EmitterFeatures> {
    let search = &excess.search;
    let (h, w) = search.dim();
    // Search rows: the canopy below its top down to just above the ground.
    let (ey_a, ey_b) = (
        band.row_of(band.height_ft(band.top_px) - SPOT_TOP_MARGIN_FT) as usize,
        (band.row_of(SPOT_LOWEST_FT) as usize).min(h),
    );
    let half_win = 0.5 * geo.spacing_ft / band.ft_per_px;
    let upper_idx = 0usize;
    let lower_idx = zones.iter().position(|z| z.zone == Zone::Lower);
    columns
        .x_px
        .iter()
        .enumerate()
        .map(|(u, &xc)| {
            let (xa, xb) = (
                (xc - half_win).max(0.0) as usize,
                ((xc + half_win) as usize).min(w),
            );
            let (mut pk, mut pk_y) = (f64::MIN, band.y(CANOPY_MID_FT));
            if xa < xb && ey_a < ey_b {
                for y in ey_a..ey_b {
                    for x in xa..xb {
                        let v = f64::from(search[(y, x)]);
                        if v.is_finite() && v > pk {
                            pk = v;
                            pk_y = y as f64;
                        }
                    }
                }
            }
            let pk = if pk == f64::MIN { 0.0 } else { pk };
            EmitterFeatures {
                x_px: xc,
                remaining_upper: remaining.ratio[upper_idx][u],
                remaining_lower: lower_idx.and_then(|li| remaining.ratio[li][u]),
                excess_peak: pk,
                excess_height_ft: band.height_ft(pk_y),
            }
        })
        .collect()
}

/// Who may be called a gusher, and from how much extra water on.
#[derive(Debug, Clone)]
pub(super) struct SpotEvidence {
    /// Per emitter: whether its extra-water peak is the strongest among its
    /// neighbours (a jet or its spot may spill into the next emitter's cell:
    /// only the strongest keeps it).
    pub owner: Vec<bool>,
    /// The extra-water peak above which an owner is a gusher: the
    /// configured minimum, raised to [`GUSHER_NOISE_FACTOR`] times the
    /// typical (median) emitter's peak, which is what misregistration and
    /// noise alone produce on this row.
    pub threshold: f64,
}

impl SpotEvidence {
    /// The spot evidence of a row's emitter `features`.
    pub fn of(features: &[EmitterFeatures], cfg: &ClassifierConfig) -> Self {
        let peaks: Vec<f64> = features.iter().map(|f| f.excess_peak).collect();
        let owner = (0..peaks.len())
            .map(|u| {
                let left = u.checked_sub(1).map_or(f64::MIN, |k| peaks[k]);
                let right = peaks.get(u + 1).copied().unwrap_or(f64::MIN);
                peaks[u] >= left && peaks[u] >= right
            })
            .collect();
        let mut pk_sorted = peaks;
        let typical_peak = median(&mut pk_sorted, NearestRank).unwrap_or(0.0);
        Self {
            owner,
            threshold: cfg
                .gusher_min_excess
                .max(GUSHER_NOISE_FACTOR * typical_peak),
        }
    }
}
