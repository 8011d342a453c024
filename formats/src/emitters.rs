//! Physical geometry of the two emitter types (product knowledge).
//!
//! This is what a grower or the installer knows about the hardware, not about
//! its faults: where the emitters hang, which band of the canopy each one wets
//! and how far along the row its spray reaches. The renderer uses exactly these
//! numbers, and a classifier may use them to decide where to look.
//!
//! Heights are feet above the ground, positions feet along the row, measured in
//! the canopy plane the drone films (thesis chapter 5: trees 3 ft apart,
//! canopy up to about 11 ft, Hadar 7110 triangle manifolds every 6 ft,
//! one Spinner over each tree).
//!
//! ```
//! use orchard_formats::emitters::geometry;
//! use orchard_formats::EmitterKind;
//! let g = geometry(EmitterKind::Hadar7110);
//! assert_eq!(g.spacing_ft, 6.0);
//! assert!(g.upper_band.low_ft >= g.lower_band.expect("hadar has a lower emitter").high_ft - 1e-9);
//! ```

use crate::kinds::{EmitterKind, Zone};

/// Distance between trees along the row, feet.
pub const TREE_SPACING_FT: f64 = 3.0;
/// Row position of the first tree, feet.
pub const FIRST_TREE_FT: f64 = 1.5;
/// Nominal top of the canopy, feet (trees vary around it by about a foot).
pub const CANOPY_TOP_FT: f64 = 10.8;
/// Nominal bottom of the foliage, feet (the trunks show below it).
pub const CANOPY_BOTTOM_FT: f64 = 1.4;

/// A band of heights, feet above the ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    /// Lower edge, feet.
    pub low_ft: f64,
    /// Upper edge, feet.
    pub high_ft: f64,
}

impl Band {
    /// Whether `height_ft` lies in the band.
    pub fn contains(&self, height_ft: f64) -> bool {
        (self.low_ft..=self.high_ft).contains(&height_ft)
    }

    /// The middle of the band, feet.
    pub fn centre_ft(&self) -> f64 {
        0.5 * (self.low_ft + self.high_ft)
    }
}

/// How the spray leaves an emitter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SprayForm {
    /// A fine mist (Hadar 7110): a soft plume, smooth wetting.
    Mist,
    /// Large droplets (Spinner): speckled wetting, little plume.
    Droplets,
}

/// One nozzle of an emitter unit: where it sits and what it wets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nozzle {
    /// The zone a fault of this nozzle is reported in.
    pub zone: Zone,
    /// Offset along the row from the unit's position, feet.
    pub offset_ft: f64,
    /// Mount height, feet.
    pub height_ft: f64,
    /// The band of canopy heights this nozzle wets.
    pub band: Band,
    /// Nominal flow, US gallons per hour.
    pub flow_gal_h: f64,
}

/// The geometry of one emitter type.
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    /// Emitter type.
    pub kind: EmitterKind,
    /// Distance between emitter units (manifolds or Spinners) along the row, feet.
    pub spacing_ft: f64,
    /// Row position of the first unit, feet.
    pub first_ft: f64,
    /// Height of the supply (water) line the units hang from, feet.
    pub water_line_ft: f64,
    /// Height of the air line, feet.
    pub air_line_ft: f64,
    /// The nozzles of one unit (Hadar: two upper and one lower; Spinner: one).
    pub nozzles: Vec<Nozzle>,
    /// The band wet by the upper nozzle(s) (Spinner: the whole tree).
    pub upper_band: Band,
    /// The band wet by the lower nozzle, if the unit has one.
    pub lower_band: Option<Band>,
    /// Half the along-row extent of one unit's wetting, feet: beyond
    /// `position_ft ± half_extent_ft` its spray is negligible.
    pub half_extent_ft: f64,
    /// Flat-top width parameter of the along-row wetting profile
    /// `exp(-(|dx| / profile_width_ft)^4)`, feet.
    pub profile_width_ft: f64,
    /// Mist or droplets.
    pub form: SprayForm,
    /// Nominal flow of one nozzle, US gallons per hour (thesis 5.2.1).
    pub flow_per_nozzle_gal_h: f64,
}

impl Geometry {
    /// The band wet by the nozzles of `zone` (`Whole`: all of them).
    pub fn band(&self, zone: Zone) -> Band {
        match (zone, self.lower_band) {
            (Zone::Upper, _) | (Zone::Lower, None) => self.upper_band,
            (Zone::Lower, Some(l)) => l,
            (Zone::Whole, Some(l)) => Band {
                low_ft: l.low_ft,
                high_ft: self.upper_band.high_ft,
            },
            (Zone::Whole, None) => self.upper_band,
        }
    }

    /// Row positions of the units of a row section `0..length_ft`: every unit
    /// whose position is at most `length_ft - spacing_ft / 2`.
    pub fn positions_ft(&self, length_ft: f64) -> Vec<f64> {
        let mut out = Vec::new();
        let mut p = self.first_ft;
        while p <= length_ft - 0.5 * self.spacing_ft + 1e-9 {
            out.push(p);
            p += self.spacing_ft;
        }
        out
    }
}

const HADAR_FLOW_GAL_H: f64 = 8.7;
const SPINNER_FLOW_GAL_H: f64 = 26.4;

/// The geometry of an emitter type.
pub fn geometry(kind: EmitterKind) -> Geometry {
    match kind {
        EmitterKind::Hadar7110 => {
            let upper = Band {
                low_ft: 5.6,
                high_ft: 11.2,
            };
            let lower = Band {
                low_ft: 0.9,
                high_ft: 5.6,
            };
            let nozzle = |zone, offset_ft, height_ft, band| Nozzle {
                zone,
                offset_ft,
                height_ft,
                band,
                flow_gal_h: HADAR_FLOW_GAL_H,
            };
            Geometry {
                kind,
                spacing_ft: 6.0,
                first_ft: 3.0,
                water_line_ft: 5.5,
                air_line_ft: 7.6,
                // The triangle: two upper nozzles either side, one lower below.
                nozzles: vec![
                    nozzle(Zone::Upper, -0.25, 6.0, upper),
                    nozzle(Zone::Upper, 0.25, 6.0, upper),
                    nozzle(Zone::Lower, 0.0, 5.1, lower),
                ],
                upper_band: upper,
                lower_band: Some(lower),
                half_extent_ft: 3.6,
                profile_width_ft: 2.6,
                form: SprayForm::Mist,
                flow_per_nozzle_gal_h: HADAR_FLOW_GAL_H,
            }
        }
        EmitterKind::Spinner => {
            let whole = Band {
                low_ft: 0.9,
                high_ft: 10.6,
            };
            Geometry {
                kind,
                spacing_ft: TREE_SPACING_FT,
                first_ft: FIRST_TREE_FT,
                water_line_ft: 11.2,
                air_line_ft: 11.8,
                nozzles: vec![Nozzle {
                    zone: Zone::Whole,
                    offset_ft: 0.0,
                    height_ft: 10.6,
                    band: whole,
                    flow_gal_h: SPINNER_FLOW_GAL_H,
                }],
                upper_band: whole,
                lower_band: None,
                half_extent_ft: 2.2,
                profile_width_ft: 1.3,
                form: SprayForm::Droplets,
                flow_per_nozzle_gal_h: SPINNER_FLOW_GAL_H,
            }
        }
    }
}

/// The along-row wetting profile of a unit at distance `dx_ft` from it, in `[0, 1]`.
pub fn along_row_profile(g: &Geometry, dx_ft: f64) -> f64 {
    if dx_ft.abs() > g.half_extent_ft {
        return 0.0;
    }
    let r = dx_ft.abs() / g.profile_width_ft;
    (-(r * r) * (r * r)).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_layout() {
        let h = geometry(EmitterKind::Hadar7110);
        assert_eq!(h.nozzles.len(), 3, "triangle manifold of three emitters");
        assert_eq!(h.positions_ft(78.0).len(), 13, "hadar-hot: 13 manifolds");
        assert_eq!(h.positions_ft(78.0)[12], 75.0);
        let s = geometry(EmitterKind::Spinner);
        assert_eq!(s.nozzles.len(), 1);
        assert_eq!(s.nozzles[0].flow_gal_h, 26.4);
        assert_eq!(s.positions_ft(12.0), vec![1.5, 4.5, 7.5, 10.5]);
    }

    #[test]
    fn neighbour_units_barely_overlap_at_their_centres() {
        for kind in [EmitterKind::Hadar7110, EmitterKind::Spinner] {
            let g = geometry(kind);
            assert!(along_row_profile(&g, 0.0) == 1.0);
            assert!(along_row_profile(&g, g.spacing_ft) < 0.05, "{kind:?}");
            // Half-way between units both contribute, so a working row is wet throughout.
            assert!(along_row_profile(&g, 0.5 * g.spacing_ft) > 0.1, "{kind:?}");
        }
    }
}
