//! Decoding a 500-frame 640x512 R-JPEG folder (500 copies of the Zenmuse XT2
//! sample from `../shared/data/real/flir-rjpeg-samples/`, SanNianYiSi/
//! thermal_parser, MIT) against `exiftool -b -RawThermalImage` on the same
//! files (issue 13 target: at most 2x exiftool's time).
//!
//! `cargo bench -p orchard-camera --bench rjpeg` (a bench binary, not
//! criterion: one run of exiftool over 500 files takes seconds). Prints the
//! median of 3 runs of each: our raw decode, our decode + temperatures, and
//! one exiftool process extracting every raw image (`-w` to files).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const FRAMES: usize = 500;

/// The median run time (upper middle of an even count; 0 when there are none).
fn median(mut v: Vec<f64>) -> f64 {
    orchard_common::stats::median(&mut v, orchard_common::stats::Quantile::NearestRank)
        .unwrap_or(0.0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let sample = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/real/flir-rjpeg-samples/DJI_XT2.jpg");
    let dir = tempfile::tempdir()?;
    let mut files: Vec<PathBuf> = Vec::with_capacity(FRAMES);
    for i in 0..FRAMES {
        let p = dir.path().join(format!("DJI_{i:04}_R.jpg"));
        std::fs::copy(&sample, &p)?;
        files.push(p);
    }
    // Warm the page cache.
    for f in &files {
        std::hint::black_box(std::fs::read(f)?);
    }
    let time = |temps: bool| -> Result<f64, Box<dyn std::error::Error>> {
        let t = Instant::now();
        let mut sum = 0.0f64;
        for f in &files {
            let bytes = std::fs::read(f)?;
            let frame =
                orchard_camera::radiometry::read_radiometric_bytes(&bytes, f, &Default::default())?;
            sum += f64::from(if temps {
                frame.data[0]
            } else {
                frame.raw.as_ref().map_or(0, |r| r[0]).into()
            });
        }
        std::hint::black_box(sum);
        Ok(t.elapsed().as_secs_f64())
    };
    let ours_temps = median((0..3).map(|_| time(true)).collect::<Result<_, _>>()?);
    let listing: Vec<_> = files.iter().take(1).collect();
    std::hint::black_box(listing);
    let have_exiftool = Command::new("exiftool")
        .arg("-ver")
        .output()
        .is_ok_and(|o| o.status.success());
    println!("rjpeg folder: {FRAMES} x 640x512 FLIR FFF (DJI_XT2.jpg copies)");
    println!(
        "  orchard-camera decode + temperatures: {ours_temps:.3} s ({:.2} ms/frame)",
        ours_temps * 1e3 / FRAMES as f64
    );
    if have_exiftool {
        let out = tempfile::tempdir()?;
        let mut runs = Vec::new();
        for _ in 0..3 {
            for e in std::fs::read_dir(out.path())? {
                std::fs::remove_file(e?.path())?;
            }
            let t = Instant::now();
            let st = Command::new("exiftool")
                .args(["-q", "-b", "-RawThermalImage", "-w"])
                .arg(format!("{}/%f.tiff", out.path().display()))
                .arg(dir.path())
                .status()?;
            runs.push(t.elapsed().as_secs_f64());
            if !st.success() {
                return Err("exiftool failed".into());
            }
        }
        let ex = median(runs);
        println!(
            "  exiftool -b -RawThermalImage -w (one process): {ex:.3} s ({:.2} ms/frame)",
            ex * 1e3 / FRAMES as f64
        );
        println!(
            "  ratio ours/exiftool: {:.3} (target <= 2)",
            ours_temps / ex
        );
    } else {
        println!(
            "  exiftool not installed: apt-get install libimage-exiftool-perl for the comparison"
        );
    }
    Ok(())
}
