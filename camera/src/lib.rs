//! Readers for real thermal-camera files, pure Rust (no OpenCV, no FFmpeg).
//!
//! # Brief overview
//! - [`srt`]: DJI `.SRT` video telemetry to per-frame [`srt::Record`]s, every
//!   firmware dialect seen so far; [`srt::match_frames`] pairs frames with records.
//! - [`exif`]: GPS, altitude, gimbal attitude (DJI XMP), capture time and focal
//!   length of stills.
//! - [`radiometry`]: [`read_radiometric`] reads FLIR FFF and DJI radiometric
//!   JPEGs, 16-bit/float TIFF and 16-bit PNG into a [`RadiometricFrame`] of
//!   `f32` with its [`Unit`]; FLIR raw values become temperatures with the full
//!   Planck + atmosphere + window model.
//! - [`palette`]: detects colour-palette frames (ironred, rainbow, turbo, grey)
//!   and inverts a known palette to a monotonic scalar.
//! - [`stills`]: [`list_stills`] expands a folder, a glob or a `f%04d.tiff`
//!   pattern to an ordered list of files.
//!
//! ```
//! use orchard_camera::srt::{parse_srt, SrtOptions};
//! let srt = "1\n00:00:00,000 --> 00:00:00,033\n<font size=\"28\">FrameCnt: 1\n\
//!            [latitude: 45.607181] [longitude: 13.753860] [rel_alt: 0.000 abs_alt: 113.900]</font>\n";
//! let track = parse_srt(srt, std::path::Path::new("DJI_0001.SRT"), &SrtOptions::default())?;
//! assert_eq!(track.records[0].abs_alt_m, Some(113.9));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod error;
pub use error::Error;

pub mod exif;
mod jpeg;
pub mod palette;
pub mod radiometry;
pub mod srt;
pub mod stills;

pub use radiometry::{
    Format, RadiometricFrame, RadiometryOptions, Unit, read_radiometric, read_radiometric_with,
};
pub use stills::list_stills;
