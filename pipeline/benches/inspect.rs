//! Whole-flight inspection time next to the decode-only time of the same
//! videos (a bench binary, `harness = false`).
//!
//! ```sh
//! cargo bench -p orchard-pipeline --bench inspect
//! # another flight:
//! ORCHARD_BENCH_MANIFEST=flight/flight.toml cargo bench -p orchard-pipeline --bench inspect
//! ```
//! The built-in input is the `mixed-long` scenario (a 300 ft Hadar row; clear,
//! baseline and inspection runs of about 6000 frames each at 1.5 ft/s and
//! 30 fps), rendered once and cached in `target/bench-data/`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use orchard_datasets::eval::evaluate;
use orchard_datasets::formats::Manifest;
use orchard_pipeline::inspect::{InspectConfig, inspect_manifest};
use orchard_pipeline::video::count_frames;

type BoxResult<T> = Result<T, Box<dyn std::error::Error>>;

/// Timed repetitions; the minimum is reported.
const REPEATS: usize = 2;
/// The built-in flight.
const SCENARIO: &str = "mixed-long";
const SEED: u64 = 42;
const LENGTH_FT: f64 = 300.0;

fn builtin_flight() -> BoxResult<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../target/bench-data")
        .join(format!("inspect-{SCENARIO}-{SEED}"));
    let manifest = dir.join("flight.toml");
    if !manifest.is_file() {
        eprintln!(
            "rendering {SCENARIO} seed {SEED} ({LENGTH_FT} ft) into {} ...",
            dir.display()
        );
        let scenario = orchard_datasets::Scenario::by_name(SCENARIO)?;
        let cfg = orchard_datasets::RenderConfig {
            length_ft: Some(LENGTH_FT),
            ..Default::default()
        };
        orchard_datasets::render_flight(&scenario, SEED, &dir, &cfg, &|_: u64, _: u64| {})?;
    }
    Ok(manifest)
}

fn main() -> BoxResult<()> {
    // `cargo test --benches` runs bench binaries with `--bench` absent; keep that quick.
    if !std::env::args().any(|a| a == "--bench") {
        println!("inspect bench: run with `cargo bench -p orchard-pipeline --bench inspect`");
        return Ok(());
    }
    let manifest_path = match std::env::var_os("ORCHARD_BENCH_MANIFEST") {
        Some(p) => PathBuf::from(p),
        None => builtin_flight()?,
    };
    let manifest = Manifest::load(&manifest_path)?;
    let videos: Vec<PathBuf> = manifest
        .rows
        .iter()
        .flat_map(|r| {
            let mut v = vec![r.inspection.clone(), r.baseline.clone()];
            v.extend(r.clear.clone());
            v
        })
        .map(|v| Manifest::resolve(&manifest_path, &v))
        .collect();
    let threads = rayon::current_num_threads();
    println!(
        "flight {} ({} videos, rayon threads {threads})",
        manifest_path.display(),
        videos.len()
    );

    let mut decode_s = f64::MAX;
    let mut frames = 0usize;
    for _ in 0..REPEATS {
        let t = Instant::now();
        frames = 0;
        for v in &videos {
            frames += count_frames(v)?;
        }
        decode_s = decode_s.min(t.elapsed().as_secs_f64());
    }
    println!(
        "decode only        {decode_s:7.2} s  ({frames} frames, {:.0} frames/s, the videos in turn)",
        frames as f64 / decode_s
    );
    // The videos decoded side by side, one thread each, as `inspect` stitches them.
    let mut decode_par_s = f64::MAX;
    for _ in 0..REPEATS {
        let t = Instant::now();
        let counts: Vec<usize> = std::thread::scope(|scope| {
            let handles: Vec<_> = videos
                .iter()
                .map(|v| scope.spawn(move || count_frames(v)))
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().map_err(|_| "decode thread panicked".to_string()))
                .collect::<Result<Vec<_>, _>>()
        })?
        .into_iter()
        .collect::<Result<_, _>>()?;
        debug_assert_eq!(counts.iter().sum::<usize>(), frames);
        decode_par_s = decode_par_s.min(t.elapsed().as_secs_f64());
    }
    println!("decode side by side {decode_par_s:6.2} s");

    let mut inspect_s = f64::MAX;
    let mut out = None;
    for _ in 0..REPEATS {
        let t = Instant::now();
        let o = inspect_manifest(
            &manifest_path,
            &InspectConfig::default(),
            &orchard_common::NoProgress,
        )?;
        inspect_s = inspect_s.min(t.elapsed().as_secs_f64());
        out = Some(o);
    }
    println!(
        "orchard inspect    {inspect_s:7.2} s  ({:.2} x decode-only in turn, {:.2} x side by side; report files not written)",
        inspect_s / decode_s,
        inspect_s / decode_par_s
    );
    if let Some(o) = out {
        let truth = manifest_path.with_file_name("truth.json");
        if let Ok(t) = orchard_datasets::formats::Truth::load(&truth) {
            let e = evaluate(&t, &o.report);
            println!(
                "accuracy           F1 {:.3}, tp {} fp {} fn {}, id shifts {}",
                e.any_fault.f1,
                e.any_fault.true_positives,
                e.any_fault.false_positives,
                e.any_fault.false_negatives,
                e.id_shifts
            );
        }
    }
    Ok(())
}
