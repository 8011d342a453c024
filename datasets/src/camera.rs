//! The pinhole camera model and the canopy-plane homography of a frame.
//!
//! # Conventions
//! - World: `X` along the row (row position, feet), `Y` up (height above the
//!   ground, feet), `Z` horizontal from the drone toward the row. The canopy
//!   plane is `Z = 0`; the camera centre is at `(cx, height_ft, -standoff_ft)`.
//! - Camera axes: `x` right, `y` up, `z` forward (the optical axis). At zero
//!   angles they coincide with the world axes: the camera looks
//!   perpendicularly at the row, row position growing to the right of the image.
//! - Rotation (camera to world): `R = R_yaw(Y) * R_pitch(X) * R_roll(Z)`.
//!   Positive yaw turns the optical axis toward growing row position, positive
//!   pitch tilts it up, positive roll lowers the camera's right side (its
//!   `x` axis turns toward world `-Y`, as an aircraft's right wing dips), so
//!   the image content turns counterclockwise.
//! - Pixels: OpenCV's convention: pixel `(i, j)` (column, row) has its centre
//!   at `(i, j)`; `u` grows right, `v` grows down; the principal point is
//!   `((W - 1) / 2, (H - 1) / 2)`; square pixels with focal length
//!   `f = (W / 2) / tan(hfov / 2)`.
//! - A frame's [`FrameTruth`]: `row_ft` is where the optical axis meets the
//!   canopy plane, `height_ft` the camera centre's height above the ground,
//!   `roll_deg`/`pitch_deg`/`yaw_deg` the angles above.
//!
//! ```
//! use orchard_datasets::camera::CameraModel;
//! use orchard_datasets::formats::FrameTruth;
//! let cam = CameraModel::vue_pro_336();
//! let f = FrameTruth { t: 0.0, row_ft: 10.0, height_ft: 6.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0 };
//! let (u, v) = cam.project(&f, 20.0, 10.0, 6.0).expect("in front of the camera");
//! assert!((u - 167.5).abs() < 1e-9 && (v - 127.5).abs() < 1e-9);
//! ```

use crate::formats::FrameTruth;

/// A pinhole thermal camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
}

/// A 3x3 matrix, row-major.
pub type Mat3 = [[f64; 3]; 3];

fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

fn transpose(a: &Mat3) -> Mat3 {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[j][i];
        }
    }
    m
}

/// The inverse of a 3x3 matrix by its adjugate, `None` when singular.
pub fn invert(m: &Mat3) -> Option<Mat3> {
    let c = |i: usize, j: usize| {
        let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
        let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
        m[i1][j1] * m[i2][j2] - m[i1][j2] * m[i2][j1]
    };
    let det = m[0][0] * c(0, 0) + m[0][1] * c(0, 1) + m[0][2] * c(0, 2);
    if det.abs() < 1e-300 || !det.is_finite() {
        return None;
    }
    let mut inv = [[0.0; 3]; 3];
    for (i, row) in inv.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = c(j, i) / det;
        }
    }
    Some(inv)
}

/// Applies a homography to `(x, y)`; `None` at infinity.
pub fn apply(h: &Mat3, x: f64, y: f64) -> Option<(f64, f64)> {
    let w = h[2][0] * x + h[2][1] * y + h[2][2];
    if w.abs() < 1e-12 {
        return None;
    }
    Some((
        (h[0][0] * x + h[0][1] * y + h[0][2]) / w,
        (h[1][0] * x + h[1][1] * y + h[1][2]) / w,
    ))
}

/// The camera-to-world rotation of a frame's angles (see the module conventions).
pub fn rotation(roll_deg: f64, pitch_deg: f64, yaw_deg: f64) -> Mat3 {
    let (sr, cr) = roll_deg.to_radians().sin_cos();
    let (sp, cp) = pitch_deg.to_radians().sin_cos();
    let (sy, cy) = yaw_deg.to_radians().sin_cos();
    // Positive roll: the camera x axis maps to (cos, -sin, 0) in the world.
    let rz = [[cr, sr, 0.0], [-sr, cr, 0.0], [0.0, 0.0, 1.0]];
    let rx = [[1.0, 0.0, 0.0], [0.0, cp, sp], [0.0, -sp, cp]];
    let ry = [[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]];
    mul(&ry, &mul(&rx, &rz))
}

impl CameraModel {
    /// The FLIR Vue Pro R 336 (336x256, 45 deg): the study's camera.
    pub fn vue_pro_336() -> Self {
        CameraModel {
            width: 336,
            height: 256,
            hfov_deg: 45.0,
        }
    }

    /// The FLIR Vue Pro R 640 (640x512, 45 deg).
    pub fn vue_pro_640() -> Self {
        CameraModel {
            width: 640,
            height: 512,
            hfov_deg: 45.0,
        }
    }

    /// Focal length, pixels.
    pub fn focal_px(&self) -> f64 {
        0.5 * f64::from(self.width) / (0.5 * self.hfov_deg.to_radians()).tan()
    }

    /// The principal point `(u0, v0)`, pixels.
    pub fn principal_point(&self) -> (f64, f64) {
        (
            0.5 * (f64::from(self.width) - 1.0),
            0.5 * (f64::from(self.height) - 1.0),
        )
    }

    /// Feet of canopy per pixel at `standoff_ft` on the optical axis.
    pub fn ft_per_px(&self, standoff_ft: f64) -> f64 {
        standoff_ft / self.focal_px()
    }

    /// The camera centre's row position for a frame (the optical axis meets
    /// the canopy plane at `frame.row_ft`).
    pub fn centre_row_ft(frame: &FrameTruth, standoff_ft: f64) -> f64 {
        let r = rotation(frame.roll_deg, frame.pitch_deg, frame.yaw_deg);
        // Optical axis in the world: the third column of R.
        let (dx, dz) = (r[0][2], r[2][2]);
        frame.row_ft - standoff_ft * dx / dz
    }

    /// The homography mapping canopy-plane points `(row_ft, height_ft)` to
    /// pixels `(u, v)` in a frame, row-major.
    pub fn canopy_to_pixel(&self, frame: &FrameTruth, standoff_ft: f64) -> Mat3 {
        let r = rotation(frame.roll_deg, frame.pitch_deg, frame.yaw_deg);
        let c = [
            Self::centre_row_ft(frame, standoff_ft),
            frame.height_ft,
            -standoff_ft,
        ];
        // Camera coordinates of plane point (X, Y, 0): R^T [e1 e2 -C] (X, Y, 1).
        let m = [[1.0, 0.0, -c[0]], [0.0, 1.0, -c[1]], [0.0, 0.0, -c[2]]];
        let f = self.focal_px();
        let (u0, v0) = self.principal_point();
        let k = [[f, 0.0, u0], [0.0, -f, v0], [0.0, 0.0, 1.0]];
        mul(&k, &mul(&transpose(&r), &m))
    }

    /// The inverse: pixels `(u, v)` to canopy-plane points `(row_ft, height_ft)`.
    pub fn pixel_to_canopy(&self, frame: &FrameTruth, standoff_ft: f64) -> Option<Mat3> {
        invert(&self.canopy_to_pixel(frame, standoff_ft))
    }

    /// Where the canopy-plane point `(row_ft, height_ft)` appears in a frame,
    /// `None` when it is behind the camera.
    pub fn project(
        &self,
        frame: &FrameTruth,
        standoff_ft: f64,
        row_ft: f64,
        height_ft: f64,
    ) -> Option<(f64, f64)> {
        let h = self.canopy_to_pixel(frame, standoff_ft);
        let w = h[2][0] * row_ft + h[2][1] * height_ft + h[2][2];
        if w <= 0.0 {
            return None;
        }
        apply(&h, row_ft, height_ft)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn frame(roll: f64, pitch: f64, yaw: f64) -> FrameTruth {
        FrameTruth {
            t: 0.0,
            row_ft: 50.0,
            height_ft: 6.0,
            roll_deg: roll,
            pitch_deg: pitch,
            yaw_deg: yaw,
        }
    }

    #[test]
    fn image_centre_is_row_ft_whatever_the_angles() {
        let cam = CameraModel::vue_pro_336();
        for (r, p, y) in [(0.0, 0.0, 0.0), (0.7, -0.4, 0.9), (-1.0, 1.0, -1.0)] {
            let f = frame(r, p, y);
            let hinv = cam.pixel_to_canopy(&f, 20.0).expect("invertible");
            let (u0, v0) = cam.principal_point();
            let (x, _) = apply(&hinv, u0, v0).expect("finite");
            assert_relative_eq!(x, 50.0, epsilon = 1e-9);
        }
    }

    #[test]
    fn field_of_view_and_signs() {
        let cam = CameraModel::vue_pro_336();
        // 45 deg across 336 px at 20 ft: 2 * 20 * tan(22.5 deg) = 16.57 ft.
        let f = frame(0.0, 0.0, 0.0);
        let (ul, _) = cam
            .project(&f, 20.0, 50.0 - 8.284_271, 6.0)
            .expect("visible");
        let (ur, _) = cam
            .project(&f, 20.0, 50.0 + 8.284_271, 6.0)
            .expect("visible");
        assert_relative_eq!(ur - ul, 336.0, epsilon = 1e-4);
        // Higher points are nearer the top of the image.
        let (_, v_up) = cam.project(&f, 20.0, 50.0, 8.0).expect("visible");
        assert!(v_up < 127.5);
        // Pitching up moves the content down in the image.
        let (_, v_pitched) = cam
            .project(&frame(0.0, 1.0, 0.0), 20.0, 50.0, 8.0)
            .expect("visible");
        assert!(v_pitched > v_up);
        // Positive roll turns content counterclockwise: a point right of centre moves up.
        let (_, v_r0) = cam.project(&f, 20.0, 55.0, 6.0).expect("visible");
        let (_, v_r1) = cam
            .project(&frame(1.0, 0.0, 0.0), 20.0, 55.0, 6.0)
            .expect("visible");
        assert!(v_r1 < v_r0, "{v_r1} vs {v_r0}");
    }

    #[test]
    fn inverse_round_trips() {
        let cam = CameraModel::vue_pro_640();
        let f = frame(0.3, -0.8, 0.5);
        let h = cam.canopy_to_pixel(&f, 20.0);
        let hinv = invert(&h).expect("invertible");
        let (u, v) = apply(&h, 47.3, 3.1).expect("finite");
        let (x, y) = apply(&hinv, u, v).expect("finite");
        assert_relative_eq!(x, 47.3, epsilon = 1e-9);
        assert_relative_eq!(y, 3.1, epsilon = 1e-9);
    }
}
