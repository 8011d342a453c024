//! End-to-end tests of `orchard dataset render` (the synthetic flight renderer).

use crate::util;

/// A short hadar-hot flight: manifest, three videos that decode at the size and
/// frame count the truth lists, and the same bytes from a second run of the CLI.
#[test]
fn render_writes_manifest_videos_and_truth_deterministically() {
    let a = tempfile::tempdir().expect("tempdir");
    let b = tempfile::tempdir().expect("tempdir");
    for dir in [&a, &b] {
        let out = dir.path().to_string_lossy().into_owned();
        let stdout = util::run_ok(&[
            "dataset",
            "render",
            "--scenario",
            "hadar-hot",
            "--seed",
            "3",
            "--out",
            &out,
            "--length-ft",
            "9",
            "--json",
        ]);
        let summary: serde_json::Value = serde_json::from_str(&stdout).expect("JSON summary");
        assert_eq!(summary["emitters"], 1);
    }
    let dir = a.path();
    let manifest = orchard_datasets::formats::Manifest::load(&dir.join("flight.toml"))
        .expect("the manifest validates");
    assert_eq!(manifest.rows[0].emitter_positions().len(), 1);
    let truth = orchard_datasets::formats::Truth::load(&dir.join("truth.json")).expect("truth");
    let runs = &truth.rows[0].runs;
    for (name, run) in [
        ("A-clear.mp4", runs.clear.as_ref().expect("clear run")),
        ("A-baseline.mp4", &runs.baseline),
        ("A-inspection.mp4", &runs.inspection),
    ] {
        let mut reader = orchard_datasets::video::FrameReader::open(dir.join(name)).expect("opens");
        while reader.next_frame().expect("decodes").is_some() {}
        let info = reader.info();
        assert_eq!((info.width, info.height), (336, 256), "{name}");
        assert!((info.fps - 30.0).abs() < 1e-9, "{name}");
        assert_eq!(info.frames as usize, run.frames.len(), "{name}");
    }
    for f in [
        "flight.toml",
        "truth.json",
        "A-clear.mp4",
        "A-baseline.mp4",
        "A-inspection.mp4",
    ] {
        let x = std::fs::read(a.path().join(f)).expect("file");
        let y = std::fs::read(b.path().join(f)).expect("file");
        assert!(x == y, "{f} differs between two runs with one seed");
    }
}

/// Bad input: one line on stderr naming the problem, a non-zero exit, no panic.
#[test]
fn bad_input_gives_a_one_line_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("x").to_string_lossy().into_owned();
    for (args, needle) in [
        (vec!["--scenario", "hadar-warm"], "unknown scenario"),
        (
            vec!["--scenario", "hadar-hot", "--length-ft", "0"],
            "--length-ft",
        ),
        (
            vec!["--scenario", "hadar-hot", "--length-ft", "-5"],
            "--length-ft",
        ),
        (
            vec!["--scenario", "spinner-cold", "--length-ft", "1"],
            "too short",
        ),
    ] {
        let mut all = vec!["dataset", "render", "--seed", "1", "--out", &out];
        all.extend(args.iter().copied());
        let o = util::run(&all);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}
