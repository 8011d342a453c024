//! Per-frame canopy measurements from a row video, and the closed loop that
//! replays them through the gimbal simulation.
//!
//! # File format (written by an image measure of each frame, read here)
//! CSV with a header line naming the columns (any order, extra columns ignored):
//!
//! | column | unit | meaning |
//! |---|---|---|
//! | `t_s` | s | exposure time of the frame |
//! | `canopy_row_px` | px | image row of the canopy band's centre, 0 at the top edge; empty when the band was not found |
//! | `camera_tilt_down_deg` | deg | optional: the recording camera's downward tilt from level at exposure (0 when absent: a level camera) |
//! | `confidence` | 0..1 | optional: the image measure's confidence in the row (absent: trusted) |
//!
//! or JSON `{"image_height_px": H, "vfov_deg": V, "frames": [{"t_s": .., "canopy_row_px": .. or null, "camera_tilt_down_deg": .., "confidence": ..}, ..]}`
//! (the CSV form takes `H` and `V` from the caller). Times must increase.
//! `orchard_pipeline::canopy_track` writes this format from a row video, and
//! the dataset renderer's `R-canopy.csv` (the band's true row in each frame)
//! is a file of the same form, so it can stand as a perfect measurement or
//! as the ground truth a measured run is scored against
//! ([`super::track_frames_scored`]).
//!
//! # Method
//! A frame fixes the canopy band's elevation below the horizon in the world:
//! `e = tilt + atan((row - H/2) / f)`, `f = (H/2) / tan(V/2)` (pinhole). This
//! holds whatever the recording camera did (a hard-mounted camera writes the
//! drone's pitch as its tilt), so the recorded scene (height changes along
//! the row) can be replayed under any pointing: the simulated camera, at
//! pitch `c(t)` (down positive) on the simulated gimbal with its own flight
//! disturbances, sees the band at `H/2 + f tan(e(t) - c(t))` (`e` linearly
//! interpolated between frames). Each frame is delivered to the outer loop
//! after the processing latency to the loops of [`super::Strategy`]
//! ([`super::Strategy::Hold`]: the gimbal holds its initial pitch, no tracking).
//!
//! What closing the loop through a pre-recorded video means physically: the
//! video was filmed with the recording camera's pointing fixed (to the drone,
//! or by a gimbal that did not track), so its frames cannot show what a
//! tracking camera would have seen. What they do fix is the line of sight
//! from the drone to the band in the world, once the recording camera's own
//! attitude at exposure (the drone's or gimbal's attitude log: a measured
//! px offset `r - H/2` becomes the angle `atan((r - H/2) / f)` below the
//! boresight through the vertical field of view and the resolution) is added.
//! For the small pointing changes of tracking (a few degrees, the band stays
//! inside the frame and the drone's track is the recorded one) the band's
//! direction does not depend on where the camera points, so a simulated
//! camera that points elsewhere would see the same band at the offset above.
//! The simulated gimbal then brings its own dynamics and its own drone
//! disturbances (the flight profile: manoeuvres, 2 deg RMS gust attitude,
//! vibration), which it rejects imperfectly; the drone pitch that moved the
//! recorded band is removed by the attitude log and does not reach the
//! simulated camera (a gimbal isolates it). The residual is reported in px of
//! the simulated image. Limits: the simulated camera sees only the recorded
//! band's elevation, not a re-rendered image (a measure that fails on the
//! recorded frame fails in the replay too); the recording camera's roll and
//! the lens's distortion are ignored.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::Error;

/// One frame's measurement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CanopyFrame {
    /// Exposure time, s.
    pub t_s: f64,
    /// Row of the canopy band centre, px from the top (`None`: not found).
    pub canopy_row_px: Option<f64>,
    /// Downward tilt of the recording camera at exposure, deg (default 0).
    #[serde(default)]
    pub camera_tilt_down_deg: f64,
    /// Confidence of the image measure in `canopy_row_px`, 0..1 (`None`: trusted).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confidence: Option<f64>,
}

/// A source of per-frame canopy measurements (an image measure of a row
/// video, or a file written by one).
pub trait CanopyMeasurements {
    /// Image height, px.
    fn image_height_px(&self) -> f64;
    /// Vertical field of view, deg.
    fn vfov_deg(&self) -> f64;
    /// The frames, in time order.
    fn frames(&self) -> &[CanopyFrame];

    /// Focal length in pixels (pinhole).
    fn focal_px(&self) -> f64 {
        self.image_height_px() / 2.0 / (self.vfov_deg().to_radians() / 2.0).tan()
    }

    /// Elevation of the band below the horizon in frame `k`, rad (`None`:
    /// not found or no such frame).
    fn elevation_rad(&self, k: usize) -> Option<f64> {
        let fr = self.frames().get(k)?;
        let row = fr.canopy_row_px?;
        Some(
            fr.camera_tilt_down_deg.to_radians()
                + ((row - self.image_height_px() / 2.0) / self.focal_px()).atan(),
        )
    }
}

/// Frames read from a file (or built in memory).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameLog {
    /// Image height, px.
    pub image_height_px: f64,
    /// Vertical field of view, deg.
    pub vfov_deg: f64,
    /// The frames.
    pub frames: Vec<CanopyFrame>,
}

impl CanopyMeasurements for FrameLog {
    fn image_height_px(&self) -> f64 {
        self.image_height_px
    }
    fn vfov_deg(&self) -> f64 {
        self.vfov_deg
    }
    fn frames(&self) -> &[CanopyFrame] {
        &self.frames
    }
}

fn bad(location: impl Into<String>, message: impl Into<String>) -> Error {
    Error::Frames {
        location: location.into(),
        message: message.into(),
    }
}

impl FrameLog {
    /// Checks the geometry and that times are finite and increasing.
    ///
    /// # Errors
    /// [`Error::Frames`] naming the first bad value.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.image_height_px.is_finite() && self.image_height_px > 0.0) {
            return Err(bad("image_height_px", "must be positive"));
        }
        if !(self.vfov_deg.is_finite() && self.vfov_deg > 0.0 && self.vfov_deg < 170.0) {
            return Err(bad("vfov_deg", "must be within (0, 170) deg"));
        }
        if self.frames.len() < 2 {
            return Err(bad("frames", "need at least two frames"));
        }
        let mut prev = f64::NEG_INFINITY;
        for (k, f) in self.frames.iter().enumerate() {
            if !f.t_s.is_finite() || f.t_s <= prev {
                return Err(bad(
                    format!("frame {k}"),
                    "t_s must be finite and increasing",
                ));
            }
            prev = f.t_s;
            if f.canopy_row_px.is_some_and(|r| !r.is_finite())
                || !f.camera_tilt_down_deg.is_finite()
            {
                return Err(bad(format!("frame {k}"), "values must be finite"));
            }
            if f.confidence.is_some_and(|c| !(0.0..=1.0).contains(&c)) {
                return Err(bad(format!("frame {k}"), "confidence must be within 0..1"));
            }
        }
        if self.frames.iter().all(|f| f.canopy_row_px.is_none()) {
            return Err(bad("frames", "the canopy was not found in any frame"));
        }
        Ok(())
    }

    /// Parses the CSV form; `image_height_px` and `vfov_deg` describe the camera.
    ///
    /// # Errors
    /// [`Error::Frames`] naming the line of a missing column or a bad number,
    /// and the errors of [`FrameLog::validate`].
    pub fn from_csv(text: &str, image_height_px: f64, vfov_deg: f64) -> Result<Self, Error> {
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let (_, header) = lines.next().ok_or_else(|| bad("line 1", "empty file"))?;
        let cols: Vec<String> = header.split(',').map(|c| c.trim().to_lowercase()).collect();
        let find = |name: &str| cols.iter().position(|c| c == name);
        let i_t = find("t_s").ok_or_else(|| bad("line 1", "no `t_s` column"))?;
        let i_row =
            find("canopy_row_px").ok_or_else(|| bad("line 1", "no `canopy_row_px` column"))?;
        let i_tilt = find("camera_tilt_down_deg");
        let i_conf = find("confidence");
        let mut frames = Vec::new();
        for (n, line) in lines {
            let loc = format!("line {}", n + 1);
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            let num = |i: usize, name: &str| -> Result<Option<f64>, Error> {
                match cells.get(i).copied() {
                    None | Some("") => Ok(None),
                    Some(c) => c
                        .parse::<f64>()
                        .map(Some)
                        .map_err(|_| bad(loc.clone(), format!("`{name}`: not a number: {c:?}"))),
                }
            };
            let t_s = num(i_t, "t_s")?.ok_or_else(|| bad(loc.clone(), "`t_s` is empty"))?;
            let canopy_row_px = num(i_row, "canopy_row_px")?;
            let camera_tilt_down_deg = match i_tilt {
                Some(i) => num(i, "camera_tilt_down_deg")?.unwrap_or(0.0),
                None => 0.0,
            };
            let confidence = match i_conf {
                Some(i) => num(i, "confidence")?,
                None => None,
            };
            frames.push(CanopyFrame {
                t_s,
                canopy_row_px,
                camera_tilt_down_deg,
                confidence,
            });
        }
        let log = Self {
            image_height_px,
            vfov_deg,
            frames,
        };
        log.validate()?;
        Ok(log)
    }

    /// Parses the JSON form.
    ///
    /// # Errors
    /// [`Error::Frames`] for malformed JSON and the errors of [`FrameLog::validate`].
    pub fn from_json(text: &str) -> Result<Self, Error> {
        let log: Self = serde_json::from_str(text).map_err(|e| bad("json", e.to_string()))?;
        log.validate()?;
        Ok(log)
    }

    /// Reads a file: JSON when it ends in `.json`, CSV otherwise (with the
    /// given camera geometry).
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be read, and the parse errors.
    pub fn read(path: &Path, image_height_px: f64, vfov_deg: f64) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path)?;
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"))
        {
            Self::from_json(&text)
        } else {
            Self::from_csv(&text, image_height_px, vfov_deg)
        }
    }

    /// The CSV form of the log (a `confidence` column when any frame has one).
    pub fn to_csv(&self) -> String {
        let conf = self.frames.iter().any(|f| f.confidence.is_some());
        let mut s = String::from("t_s,canopy_row_px,camera_tilt_down_deg");
        s.push_str(if conf { ",confidence\n" } else { "\n" });
        for f in &self.frames {
            let row = f
                .canopy_row_px
                .map(|r| format!("{r:.3}"))
                .unwrap_or_default();
            s.push_str(&format!("{:.6},{row},{:.4}", f.t_s, f.camera_tilt_down_deg));
            if conf {
                let c = f.confidence.map(|c| format!("{c:.3}")).unwrap_or_default();
                s.push_str(&format!(",{c}"));
            }
            s.push('\n');
        }
        s
    }
}

/// A synthetic rendered row, for tests and demos: a hard-mounted recording
/// camera on a drone flying a row at `standoff_m` with the canopy band centre
/// `height_above_canopy_m(t)` below it and pitching by `pitch_deg(t)`
/// (down positive), measured at `frame_rate_hz` with `row_noise_px` RMS
/// (seeded). This is what an image measure of the dataset renderer's frames
/// returns for a scene with that truth.
#[derive(Debug, Clone)]
pub struct SyntheticRow {
    /// Duration, s.
    pub duration_s: f64,
    /// Frame rate, Hz.
    pub frame_rate_hz: f64,
    /// Standoff, m.
    pub standoff_m: f64,
    /// Image height, px.
    pub image_height_px: f64,
    /// Vertical field of view, deg.
    pub vfov_deg: f64,
    /// Measurement noise, px RMS.
    pub row_noise_px: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl SyntheticRow {
    /// The frames for a height profile and a pitch profile.
    pub fn render(
        &self,
        height_above_canopy_m: impl Fn(f64) -> f64,
        pitch_down_deg: impl Fn(f64) -> f64,
    ) -> FrameLog {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.seed);
        let h = self.image_height_px;
        let f = h / 2.0 / (self.vfov_deg.to_radians() / 2.0).tan();
        let n = (self.duration_s * self.frame_rate_hz).floor() as usize + 1;
        let frames = (0..n)
            .map(|k| {
                let t = k as f64 / self.frame_rate_hz;
                let e = (height_above_canopy_m(t) / self.standoff_m).atan();
                let tilt = pitch_down_deg(t);
                let noise: f64 = StandardNormal.sample(&mut rng);
                let row = h / 2.0 + f * (e - tilt.to_radians()).tan() + self.row_noise_px * noise;
                // A band outside the image is not found.
                let row = (0.0..h).contains(&row).then_some(row);
                CanopyFrame {
                    t_s: t,
                    canopy_row_px: row,
                    camera_tilt_down_deg: tilt,
                    confidence: None,
                }
            })
            .collect();
        FrameLog {
            image_height_px: h,
            vfov_deg: self.vfov_deg,
            frames,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trip_and_elevation_closed_form() -> Result<(), Error> {
        let text =
            "t_s,canopy_row_px,camera_tilt_down_deg\n0.0,128,0\n0.033,,1.5\n0.066,200.5,-2\n";
        let log = FrameLog::from_csv(text, 256.0, 35.0)?;
        assert_eq!(log.frames.len(), 3);
        assert_eq!(log.frames[1].canopy_row_px, None);
        // Row at the centre on a level camera: on the horizon.
        assert_eq!(log.elevation_rad(0), Some(0.0));
        assert_eq!(log.elevation_rad(1), None);
        // Pinhole: e = tilt + atan((row - H/2) / f), f = 128 / tan(17.5 deg).
        let f = 128.0 / 17.5f64.to_radians().tan();
        let want = -2f64.to_radians() + (72.5f64 / f).atan();
        assert!((log.elevation_rad(2).unwrap_or(0.0) - want).abs() < 1e-12);
        let again = FrameLog::from_csv(&log.to_csv(), 256.0, 35.0)?;
        assert_eq!(again.frames.len(), 3);
        assert!((again.frames[2].canopy_row_px.unwrap_or(0.0) - 200.5).abs() < 1e-9);
        Ok(())
    }

    #[test]
    fn bad_files_name_the_line() {
        for (text, needle) in [
            ("t_s,row\n0,1\n", "canopy_row_px"),
            ("t_s,canopy_row_px\n0,100\nx,100\n", "line 3"),
            ("t_s,canopy_row_px\n0,100\n0,100\n", "increasing"),
            ("t_s,canopy_row_px\n0,\n1,\n", "not found"),
        ] {
            match FrameLog::from_csv(text, 256.0, 35.0) {
                Ok(_) => panic!("{text:?} accepted"),
                Err(e) => assert!(e.to_string().contains(needle), "{text:?}: {e}"),
            }
        }
    }

    #[test]
    fn confidence_column_round_trips_and_is_checked() -> Result<(), Error> {
        let text = "t_s,canopy_row_px,confidence\n0,100,0.9\n0.1,101,\n";
        let log = FrameLog::from_csv(text, 256.0, 35.0)?;
        assert_eq!(log.frames[0].confidence, Some(0.9));
        assert_eq!(log.frames[1].confidence, None);
        let again = FrameLog::from_csv(&log.to_csv(), 256.0, 35.0)?;
        assert_eq!(again.frames[0].confidence, Some(0.9));
        let e = FrameLog::from_csv("t_s,canopy_row_px,confidence\n0,1,2\n1,1,0\n", 256.0, 35.0);
        assert!(e.is_err_and(|e| e.to_string().contains("confidence")));
        Ok(())
    }

    #[test]
    fn json_form_parses() -> Result<(), Error> {
        let log = FrameLog::from_json(
            r#"{"image_height_px": 512, "vfov_deg": 35, "frames": [
                {"t_s": 0, "canopy_row_px": 256}, {"t_s": 0.1, "canopy_row_px": null, "camera_tilt_down_deg": 1}]}"#,
        )?;
        assert_eq!(log.frames[1].camera_tilt_down_deg, 1.0);
        assert_eq!(log.elevation_rad(0), Some(0.0));
        Ok(())
    }

    #[test]
    fn a_hard_mounted_camera_recovers_the_world_elevation() {
        // The synthetic row with a pitching camera and no noise: the
        // elevation from each frame is atan(h / D) whatever the pitch.
        let row = SyntheticRow {
            duration_s: 2.0,
            frame_rate_hz: 30.0,
            standoff_m: 6.1,
            image_height_px: 512.0,
            vfov_deg: 35.0,
            row_noise_px: 0.0,
            seed: 1,
        };
        let log = row.render(|t| 1.0 + 0.2 * t, |t| 3.0 * (2.0 * t).sin());
        for (k, fr) in log.frames.iter().enumerate() {
            let want = ((1.0 + 0.2 * fr.t_s) / 6.1f64).atan();
            let got = log.elevation_rad(k).unwrap_or(f64::NAN);
            assert!((got - want).abs() < 1e-9, "frame {k}: {got} vs {want}");
        }
    }
}
