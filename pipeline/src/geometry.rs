//! Row geometry: feet per panorama pixel from the standoff and the field of
//! view, and the panorama column of every row position (FORMATS.md sections 1-2).
//!
//! The stitcher orients every panorama so that x grows with row position
//! whatever the flight direction ([`crate::stitch::StitchConfig::direction`]),
//! so `panorama_x(position_ft) = x0_px + position_ft / ft_per_px`.

use crate::Error;

/// Scale and origin of a panorama along the row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowGeometry {
    /// Row length covered by one panorama pixel, feet (pinhole camera, canopy plane at the standoff).
    pub ft_per_px: f64,
    /// Panorama column of row position 0 ft.
    pub x0_px: f64,
}

/// Feet per pixel at the canopy for a pinhole camera: the horizontal field of
/// view spans `2 * standoff * tan(hfov / 2)` feet over `width_px` pixels.
///
/// # Errors
/// [`Error::InvalidConfig`] when the standoff or the field of view is out of range.
pub fn ft_per_px(standoff_ft: f64, hfov_deg: f64, width_px: usize) -> Result<f64, Error> {
    if !(standoff_ft > 0.0 && standoff_ft.is_finite()) {
        return Err(Error::InvalidConfig {
            name: "standoff_ft",
            reason: format!("{standoff_ft} must be positive"),
        });
    }
    if !(hfov_deg > 0.0 && hfov_deg < 180.0) {
        return Err(Error::InvalidConfig {
            name: "hfov_deg",
            reason: format!("{hfov_deg} must be in (0, 180)"),
        });
    }
    if width_px == 0 {
        return Err(Error::InvalidConfig {
            name: "width_px",
            reason: "the frame width is zero".into(),
        });
    }
    Ok(2.0 * standoff_ft * (hfov_deg.to_radians() / 2.0).tan() / width_px as f64)
}

impl RowGeometry {
    /// The geometry of a panorama whose first frame (the first frame of the
    /// video, whose image centre is at row position `start_ft`) has its centre
    /// at panorama column `first_centre_x_px`.
    ///
    /// `first_centre_x_px` is [`crate::stitch::StitchResult::first_centre_x_px`];
    /// the stitcher has already applied the flight direction.
    ///
    /// # Errors
    /// As [`ft_per_px`].
    pub fn new(
        standoff_ft: f64,
        hfov_deg: f64,
        frame_width_px: usize,
        first_centre_x_px: f64,
        start_ft: f64,
    ) -> Result<Self, Error> {
        let ft_per_px = ft_per_px(standoff_ft, hfov_deg, frame_width_px)?;
        Ok(Self {
            ft_per_px,
            x0_px: first_centre_x_px - start_ft / ft_per_px,
        })
    }

    /// Panorama column of row position `row_ft`.
    pub fn panorama_x(&self, row_ft: f64) -> f64 {
        self.x0_px + row_ft / self.ft_per_px
    }

    /// Row position of panorama column `x_px` (the inverse of [`panorama_x`](Self::panorama_x)).
    pub fn row_ft(&self, x_px: f64) -> f64 {
        (x_px - self.x0_px) * self.ft_per_px
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn ft_per_px_closed_form() -> Result<(), Error> {
        // 90 degrees at 10 ft spans 20 ft.
        assert_relative_eq!(ft_per_px(10.0, 90.0, 200)?, 0.1, epsilon = 1e-12);
        // FLIR Vue Pro R 336, 45 degrees at 20 ft: 16.57 ft over 336 px.
        assert_relative_eq!(ft_per_px(20.0, 45.0, 336)?, 0.049_311_14, epsilon = 1e-8);
        assert!(ft_per_px(0.0, 45.0, 336).is_err());
        assert!(ft_per_px(20.0, 190.0, 336).is_err());
        Ok(())
    }

    #[test]
    fn row_positions_round_trip() -> Result<(), Error> {
        let g = RowGeometry::new(10.0, 90.0, 200, 100.0, 5.0)?;
        assert_relative_eq!(g.panorama_x(5.0), 100.0, epsilon = 1e-9);
        assert_relative_eq!(g.x0_px, 50.0, epsilon = 1e-9);
        assert_relative_eq!(g.row_ft(g.panorama_x(17.3)), 17.3, epsilon = 1e-9);
        Ok(())
    }
}
