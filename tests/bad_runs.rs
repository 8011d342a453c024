//! Runs that do not belong together, and output sets under stress (issue 16):
//! `orchard inspect` on a video of another row, a reversed video, another
//! camera resolution, a missing optional clear video, colliding row ids, an
//! interrupted run, a rerun, a bad `--out`, a flight whose every row fails,
//! and `orchard batch` on a folder with an `ORCHARD.toml` beside the flights.
//!
//! The run-mismatch cases share one flight (rendered once, 24 ft rows): its
//! manifest has a good row and a row per case, so one `inspect` covers them
//! and every case also checks that the good rows are reported normally.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;

use serde_json::Value;

use crate::util::{self, orchard, run, snapshot};

/// Row length of the rendered flights, feet (short: the module must stay fast).
const LENGTH_FT: f64 = 24.0;

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// The shared flight: renders and one `inspect` of the mixed manifest.
struct Fixture {
    /// Keeps the folder alive.
    _tmp: tempfile::TempDir,
    root: PathBuf,
    /// The rendered flight whose runs the good rows use.
    flight: PathBuf,
    /// Every input file with its bytes before the run.
    inputs: BTreeMap<PathBuf, Vec<u8>>,
    out: PathBuf,
    output: Output,
    report: Value,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let tmp = tempfile::tempdir().expect("tempdir");
        let root = tmp.path().to_path_buf();
        let flight = root.join("a");
        // The row itself; another row (another seed); the same row flown
        // backwards; the same row filmed at 640x512.
        util::render("clean", 11, LENGTH_FT, &flight, &[]);
        util::render("clean", 12, LENGTH_FT, &root.join("other"), &["--no-clear"]);
        util::render(
            "clean",
            11,
            LENGTH_FT,
            &root.join("rev"),
            &["--reverse", "--no-clear"],
        );
        util::render(
            "clean",
            11,
            LENGTH_FT,
            &root.join("hires"),
            &["--resolution", "640x512", "--no-clear"],
        );
        let text = std::fs::read_to_string(flight.join("flight.toml")).expect("manifest");
        // The rendered manifest's only row, as a template.
        let at = text.find("[[row]]").expect("a row");
        let (head, row) = text.split_at(at);
        let with_id = |id: &str| row.replacen("id = \"A\"", &format!("id = {id:?}"), 1);
        let with = |id: &str, key: &str, value: &str| -> String {
            let mut r = with_id(id);
            let line = r
                .lines()
                .find(|l| l.starts_with(&format!("{key} = ")))
                .unwrap_or_else(|| panic!("{key} in {row}"))
                .to_string();
            r = r.replacen(&line, &format!("{key} = {value:?}"), 1);
            r
        };
        let insp = |dir: &str| s(&root.join(dir).join("A-inspection.mp4")).to_string();
        let rows = [
            with_id("A/1"),
            with("A_1", "clear", "no-such-clear.mp4"),
            with("other-row", "inspection", &insp("other")),
            with("reversed", "inspection", &insp("rev")),
            with("hires", "inspection", &insp("hires")),
        ];
        let manifest = flight.join("cases.toml");
        std::fs::write(&manifest, format!("{head}{}", rows.concat())).expect("write");
        let inputs = snapshot(&root);
        let out = root.join("out");
        let output = run(&["inspect", s(&manifest), "--out", s(&out)]);
        let report = read_json(&out.join("report.json"));
        Fixture {
            _tmp: tmp,
            root,
            flight,
            inputs,
            out,
            output,
            report,
        }
    })
}

fn assert_unchanged(inputs: &BTreeMap<PathBuf, Vec<u8>>) {
    for (p, bytes) in inputs {
        assert_eq!(
            &std::fs::read(p).unwrap_or_default(),
            bytes,
            "{} changed",
            p.display()
        );
    }
}

fn read_json(p: &Path) -> Value {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).expect("JSON")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn row<'a>(report: &'a Value, id: &str) -> &'a Value {
    report["rows"]
        .as_array()
        .and_then(|rows| rows.iter().find(|r| r["id"] == id))
        .unwrap_or_else(|| panic!("row {id} in {report:#}"))
}

fn warnings(row: &Value) -> Vec<String> {
    row["warnings"]
        .as_array()
        .map(|w| {
            w.iter()
                .filter_map(|w| w.as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default()
}

/// The checks every mismatch case shares: exit 3 (some rows failed), the
/// row failed with a reason naming the inspection video and `why`, no fault
/// called on it, the good rows reported, the inputs untouched.
fn assert_inspection_mismatch(id: &str, video_dir: &str, why: &str) {
    let f = fixture();
    assert_eq!(f.output.status.code(), Some(3), "{}", stderr(&f.output));
    let r = row(&f.report, id);
    assert_eq!(r["emitters"].as_array().map(Vec::len), Some(0), "{r:#}");
    let w = warnings(r);
    let reason = w.first().map(String::as_str).unwrap_or("");
    let video = f.root.join(video_dir).join("A-inspection.mp4");
    assert!(
        reason.starts_with(&format!(
            "the inspection video {} does not match the baseline",
            video.display()
        )) && reason.contains(why),
        "{reason}"
    );
    // The baseline and clear runs are not blamed.
    assert!(!reason.contains("the baseline video"), "{reason}");
    // Named on stderr too.
    assert!(stderr(&f.output).contains(&format!("row {id}: warning: the inspection video")));
    assert_good_rows(f);
    assert_unchanged(&f.inputs);
}

/// The two good rows: reported with every emitter, none a fault (a clean row).
fn assert_good_rows(f: &Fixture) {
    for id in ["A/1", "A_1"] {
        let r = row(&f.report, id);
        let emitters = r["emitters"].as_array().expect("emitters");
        assert_eq!(emitters.len(), 4, "{id}: {r:#}");
        assert!(
            emitters
                .iter()
                .all(|e| e["status"] == "ok" || e["status"] == "inconclusive"),
            "{id}: {r:#}"
        );
    }
}

// An inspection video of another (fault-free) row: no faults, the row fails
// with the registration's figures (before: two plugs at 1.00 and 0.95).
#[test]
fn an_inspection_of_another_row_is_a_mismatch_not_faults() {
    assert_inspection_mismatch("other-row", "other", "% of tiles register (need 60 %)");
    // The figures behind it, beside the row's (empty) images.
    let reg = read_json(&fixture().out.join("other-row/registration.json"));
    let share = reg[0]["matched_tile_share"].as_f64().expect("share");
    assert!(share < 0.6, "{reg:#}");
    assert_eq!(reg[0]["run"], "baseline");
}

// The same row flown the other way, declared forward: named as reversed.
#[test]
fn a_reversed_inspection_is_named_as_such() {
    assert_inspection_mismatch("reversed", "rev", "runs the other way along the row");
}

// The same row filmed at another resolution.
#[test]
fn an_inspection_at_another_resolution_is_named_as_such() {
    assert_inspection_mismatch(
        "hires",
        "hires",
        "frames are 640x512, the baseline's 336x256",
    );
}

// A missing optional clear video: the row falls back to the no-clear method,
// with the warning in view, and is reported.
#[test]
fn a_missing_clear_video_falls_back_to_the_no_clear_method() {
    let f = fixture();
    let r = row(&f.report, "A_1");
    let w = warnings(r);
    assert!(
        w.iter()
            .any(|w| w.starts_with("no clear run: clear video no-such-clear.mp4")),
        "{w:?}"
    );
    assert_eq!(r["panorama"]["clear"], Value::Null, "{r:#}");
    let html = std::fs::read_to_string(f.out.join("report.html")).expect("html");
    assert!(html.contains("no-such-clear.mp4"));
    assert_good_rows(f);
}

// Row ids that make the same folder name: each keeps its own folder.
#[test]
fn colliding_row_ids_keep_their_own_folders() {
    let f = fixture();
    let a = row(&f.report, "A/1")["panorama"]["inspection"]
        .as_str()
        .expect("A/1 panorama")
        .to_string();
    let b = row(&f.report, "A_1")["panorama"]["inspection"]
        .as_str()
        .expect("A_1 panorama")
        .to_string();
    assert_ne!(a, b);
    assert_eq!(b, "A_1/inspection.png");
    for p in [&a, &b] {
        assert!(f.out.join(p).is_file(), "{p}");
    }
    // A/1 ran with its clear video and A_1 without: their folders differ.
    assert!(
        Path::new(&f.out.join(&a))
            .with_file_name("clear.png")
            .is_file()
    );
    assert!(!f.out.join("A_1/clear.png").exists());
    // Each row folder has its registration figures.
    let reg = read_json(&f.out.join(&a).with_file_name("registration.json"));
    let share = reg[0]["matched_tile_share"].as_f64().expect("share");
    assert!(share >= 0.6, "{reg:#}");
}

// A rerun into the same --out leaves no row folder of the earlier run.
#[test]
fn a_rerun_leaves_no_stale_row_folder() {
    let f = fixture();
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("out");
    // First run: the fixture's output copied (rows A/1, A_1, ...).
    copy_dir(&f.out, &out);
    assert!(out.join("A_1").is_dir());
    // Second run: a manifest whose rows all fail at once (no videos).
    let m = tmp.path().join("flight.toml");
    std::fs::write(&m, manifest_with_missing_videos(&["Z"])).expect("write");
    let o = run(&["inspect", s(&m), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let names: Vec<String> = std::fs::read_dir(&out)
        .expect("out")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert!(!names.iter().any(|n| n.starts_with("A")), "{names:?}");
    assert!(names.contains(&"report.json".to_string()), "{names:?}");
    // Nothing hidden beside it.
    assert_eq!(hidden_siblings(tmp.path()), Vec::<String>::new());
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("read_dir").flatten() {
        let dst = to.join(e.file_name());
        if e.path().is_dir() {
            copy_dir(&e.path(), &dst);
        } else {
            std::fs::copy(e.path(), dst).expect("copy");
        }
    }
}

fn hidden_siblings(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .expect("read_dir")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".out"))
        .collect()
}

/// A manifest whose rows name videos that do not exist.
fn manifest_with_missing_videos(ids: &[&str]) -> String {
    let mut m = String::from("[camera]\nhfov_deg = 45.0\npalette = \"white-hot\"\n");
    for id in ids {
        m += &format!(
            "[[row]]\nid = \"{id}\"\nemitter = \"spinner\"\nbaseline = \"{id}-b.mp4\"\n\
             inspection = \"{id}-i.mp4\"\nstandoff_ft = 20.0\n[row.layout]\nfirst_ft = 1.5\n\
             spacing_ft = 3.0\ncount = 4\nprefix = \"{id}\"\n"
        );
    }
    m
}

// Every row failed: exit 3 (not 0 with "0 fault(s)"), each row named.
#[test]
fn a_flight_whose_every_row_failed_exits_3() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let m = tmp.path().join("flight.toml");
    let text = manifest_with_missing_videos(&["A", "B"]);
    std::fs::write(&m, &text).expect("write");
    let out = tmp.path().join("out");
    let o = run(&["inspect", s(&m), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(!stdout.contains("0 fault(s)"), "{stdout}");
    assert!(
        stdout.contains("none of its 2 row(s) could be inspected"),
        "{stdout}"
    );
    let err = stderr(&o);
    assert!(
        err.contains("2 of 2 row(s) could not be inspected: A, B"),
        "{err}"
    );
    assert!(
        err.contains("row A: warning: inspection video A-i.mp4"),
        "{err}"
    );
    // The report is written all the same, with the reasons.
    let report = read_json(&out.join("report.json"));
    assert_eq!(report["rows"].as_array().map(Vec::len), Some(2));
    assert_eq!(std::fs::read_to_string(&m).expect("manifest"), text);
}

// A bad --out is refused before any work (before the manifest is even read),
// and nothing is written.
#[test]
fn a_bad_out_is_refused_before_any_work() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let m = tmp.path().join("flight.toml");
    // Not a manifest: reading it would fail with another message.
    std::fs::write(&m, "not toml [").expect("write");
    let file = tmp.path().join("a-file");
    std::fs::write(&file, "precious").expect("write");
    let mine = tmp.path().join("mine");
    std::fs::create_dir(&mine).expect("mkdir");
    std::fs::write(mine.join("thesis.tex"), "precious").expect("write");
    for (out, why) in [
        (&file, "exists and is not a folder"),
        (&mine, "is not an orchard output folder"),
    ] {
        let o = run(&["inspect", s(&m), "--out", s(out)]);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        let err = stderr(&o);
        assert!(
            err.contains(&format!("--out {}", out.display())) && err.contains(why),
            "{err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
    assert_eq!(std::fs::read_to_string(&file).expect("file"), "precious");
    assert_eq!(
        std::fs::read_to_string(mine.join("thesis.tex")).expect("file"),
        "precious"
    );
    let names: Vec<_> = std::fs::read_dir(tmp.path())
        .expect("read_dir")
        .flatten()
        .map(|e| e.file_name())
        .collect();
    assert_eq!(names.len(), 3, "{names:?}");
}

// SIGINT (and SIGTERM) in the middle of a run: no output folder, nothing
// hidden left, inputs untouched; exit 130.
#[test]
fn an_interrupted_run_leaves_nothing() {
    let f = fixture();
    for signal in ["-INT", "-TERM"] {
        let tmp = tempfile::tempdir().expect("tempdir");
        let out = tmp.path().join("out");
        let child = orchard()
            .args([
                "inspect",
                s(&f.flight.join("flight.toml")),
                "--out",
                s(&out),
            ])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("spawn");
        // Wait for the staging folder: the run has started its work.
        let t0 = std::time::Instant::now();
        while hidden_siblings(tmp.path()).is_empty() {
            assert!(t0.elapsed().as_secs() < 60, "no staging folder appeared");
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let status = std::process::Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .expect("kill");
        assert!(status.success());
        let o = child.wait_with_output().expect("wait");
        assert_eq!(o.status.code(), Some(130), "{signal}: {}", stderr(&o));
        assert!(stderr(&o).contains("interrupted"), "{}", stderr(&o));
        assert!(!out.exists(), "{signal}");
        assert_eq!(
            hidden_siblings(tmp.path()),
            Vec::<String>::new(),
            "{signal}"
        );
    }
    assert_unchanged(&f.inputs);
}

// An ORCHARD.toml (the orchard map) beside the flights of a batch folder is
// not a flight: the batch is ok.
#[test]
fn an_orchard_toml_in_a_batch_folder_is_not_a_flight() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let flights = tmp.path().join("flights");
    std::fs::create_dir_all(flights.join("f1")).expect("mkdir");
    std::fs::write(
        flights.join("ORCHARD.toml"),
        std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/ORCHARD.toml"),
        )
        .expect("examples/ORCHARD.toml"),
    )
    .expect("write");
    let m = flights.join("f1/flight.toml");
    std::fs::write(&m, manifest_with_missing_videos(&["A"])).expect("write");
    let out = tmp.path().join("out");
    let o = run(&["batch", "--list", s(&flights), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let list = String::from_utf8_lossy(&o.stdout);
    assert_eq!(list.lines().count(), 1, "{list}");
    assert!(list.starts_with("f1\t"), "{list}");
    // The whole batch: its one flight has a failed row, named on stderr (exit 3),
    // and no flight called ORCHARD.
    let o = run(&["batch", s(&flights), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("f1: rows A failed"), "{err}");
    assert!(!err.to_lowercase().contains("orchard ("), "{err}");
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(
        summary["flights"].as_array().map(Vec::len),
        Some(1),
        "{summary:#}"
    );
}
