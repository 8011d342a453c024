//! The bad-input suite (issue 16): one test per case family. Each asserts the
//! exit code (0 ok, 1 error, 2 usage, 3 completed with failed rows), the message,
//! that no input file changed (every file of the input folder compared byte for
//! byte before and after), and where relevant that the rest is right.
//! `RELIABILITY.md` lists the cases. Every case runs in well under a second
//! (no video is rendered here); `run_bounded` turns a hang into a failure.

use std::path::Path;
use std::process::Output;
use std::time::{Duration, Instant};

use crate::util;
use crate::util::snapshot;

/// Runs `orchard args`, killing it after `limit` (a hang fails the test).
fn run_bounded(args: &[&str], limit: Duration) -> Output {
    let mut child = util::orchard()
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the orchard binary runs");
    let t0 = Instant::now();
    loop {
        if child.try_wait().expect("wait").is_some() {
            return child.wait_with_output().expect("output");
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("orchard {args:?} still ran after {limit:?} (a hang)");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Asserts exit `code`, a stderr of at most `max_lines` lines containing every
/// needle, no panic; returns stderr.
fn expect(o: &Output, code: i32, needles: &[&str], max_lines: usize, what: &str) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(code), "{what}: {:?}\n{err}", o.status);
    for n in needles {
        assert!(err.contains(n), "{what}: stderr lacks {n:?}:\n{err}");
    }
    let lines = err.trim().lines().count();
    assert!(
        (1..=max_lines).contains(&lines),
        "{what}: {lines} lines:\n{err}"
    );
    assert!(!err.contains("panicked"), "{what}: {err}");
    err
}

/// Runs `args` (with `{}` replaced by `dir`), expects an error of exit 1 in one
/// line naming every needle, and checks that no file of `dir` changed.
// Used by the cases of the vision, route and camera features.
#[cfg_attr(
    not(any(feature = "vision", feature = "route", feature = "camera")),
    allow(dead_code)
)]
fn fails_cleanly(dir: &Path, args: &[&str], needles: &[&str]) -> String {
    let before = snapshot(dir);
    let d = dir.to_str().expect("utf-8 path");
    let args: Vec<String> = args.iter().map(|a| a.replace("{}", d)).collect();
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = run_bounded(&refs, Duration::from_secs(30));
    let err = expect(&o, 1, needles, 1, &format!("{refs:?}"));
    assert_eq!(before, snapshot(dir), "{refs:?}: an input changed");
    err
}

#[cfg(feature = "vision")]
const MANIFEST: &str = r#"
[camera]
hfov_deg = 45.0
palette = "white-hot"

[[row]]
id = "A"
emitter = "hadar-7110"
baseline = "A-baseline.mp4"
inspection = "A-inspection.mp4"
standoff_ft = 20.0
start_ft = 0.0

  [row.layout]
  first_ft = 3.0
  spacing_ft = 6.0
  count = 13
  prefix = "A"
"#;

/// Writes `MANIFEST` with `from` replaced by `to` into `dir/flight.toml`.
#[cfg(feature = "vision")]
fn manifest(dir: &Path, from: &str, to: &str) -> String {
    let text = MANIFEST.replacen(from, to, 1);
    assert_ne!(text, MANIFEST, "{from}");
    let p = dir.join("flight.toml");
    std::fs::write(&p, text).expect("write manifest");
    p.to_str().expect("utf-8").to_string()
}

// Manifest typos, NaN/inf, unit clashes, duplicate ids and positions, huge
// counts: one-line errors naming the field, before any video is opened.
#[cfg(feature = "vision")]
#[test]
fn bad_manifests_are_one_line_errors() {
    let dir = tempfile::tempdir().expect("tempdir");
    // --out lives apart, so the input folder's snapshot sees only the inputs.
    let out_root = tempfile::tempdir().expect("tempdir");
    let out = out_root.path().join("out");
    let o = out.to_str().expect("utf-8");
    for (from, to, needles) in [
        (
            "standoff_ft = 20.0",
            "standof_ft = 20.0",
            &["standof_ft"][..],
        ),
        (
            "standoff_ft = 20.0",
            "standoff_ft = nan",
            &["standoff", "finite"],
        ),
        ("first_ft = 3.0", "first_ft = inf", &["first", "finite"]),
        (
            "standoff_ft = 20.0",
            "standoff_ft = 20.0\nstandoff_m = 6.0",
            &["standoff_ft", "standoff_m"],
        ),
        ("hfov_deg = 45.0", "hfov_deg = 1e400", &["hfov_deg"]),
        // Used to abort: "memory allocation of 32000000000 bytes failed" (exit 134).
        (
            "count = 13",
            "count = 1000000000",
            &["count = 1000000000", "at most"],
        ),
        ("count = 13", "count = 100000000", &["at most"]),
        (
            "  [row.layout]\n  first_ft = 3.0\n  spacing_ft = 6.0\n  count = 13\n  prefix = \"A\"",
            "  [[row.emitters]]\n  id = \"A1\"\n  position_ft = 3.0\n  [[row.emitters]]\n  id = \"A2\"\n  position_ft = 3.0",
            &["\"A1\"", "\"A2\"", "duplicate position"],
        ),
    ] {
        let m = manifest(dir.path(), from, to);
        let t0 = Instant::now();
        fails_cleanly(dir.path(), &["inspect", &m, "--out", o], needles);
        assert!(t0.elapsed() < Duration::from_secs(10), "{to}: slow");
        assert!(
            !out.join("report.json").exists(),
            "{to}: a report was written"
        );
    }
    // Two rows with one id, and ids that differ only in case.
    let two = format!(
        "{MANIFEST}\n{}",
        &MANIFEST[MANIFEST.find("[[row]]").expect("row")..]
    );
    for (text, needle) in [
        (two.clone(), "duplicate row id"),
        (two.replacen("id = \"A\"", "id = \"a\"", 1), "letter case"),
    ] {
        std::fs::write(dir.path().join("flight.toml"), text).expect("write");
        let m = dir.path().join("flight.toml");
        fails_cleanly(
            dir.path(),
            &["inspect", m.to_str().expect("utf-8"), "--out", o],
            &[needle],
        );
    }
}

// Row ids that would collide as folder names ("A/1", "A_1"), or climb out of
// the report folder ("../x"), get folders of their own inside it.
#[cfg(feature = "vision")]
#[test]
fn colliding_and_traversing_row_ids_get_their_own_folders() {
    use orchard_pipeline::report::row_dir_name;
    let ids = [
        "A/1",
        "A_1",
        "A 1",
        "../A_1",
        "..",
        ".",
        "",
        "a/../../b",
        "A\\1",
    ];
    let names: Vec<String> = ids.iter().map(|i| row_dir_name(i)).collect();
    let distinct: std::collections::BTreeSet<&String> = names.iter().collect();
    assert_eq!(distinct.len(), ids.len(), "{names:?}");
    for n in &names {
        assert!(
            !n.contains('/') && !n.contains('\\') && n != ".." && n != "." && !n.is_empty(),
            "{n:?}"
        );
        assert!(
            n.chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_'),
            "{n:?}"
        );
    }
    // A plain id keeps its name (FORMATS.md section 7).
    assert_eq!(row_dir_name("A_1"), "A_1");
}

// Paths in a manifest are only read: a path climbing out of the manifest's
// folder names the file in its row's failure, nothing is written outside --out,
// and the other rows are judged on their own.
#[cfg(feature = "vision")]
#[test]
fn path_traversal_in_manifest_paths_writes_nothing_outside_out() {
    let root = tempfile::tempdir().expect("tempdir");
    let flights = root.path().join("flights");
    std::fs::create_dir_all(&flights).expect("mkdir");
    let text = MANIFEST
        .replacen("A-baseline.mp4", "../../../../../../etc/passwd", 1)
        .replacen("id = \"A\"", "id = \"../../escape\"", 1);
    let m = flights.join("flight.toml");
    std::fs::write(&m, text).expect("write");
    let out = root.path().join("out");
    let before_root: Vec<_> = std::fs::read_dir(root.path())
        .expect("ls")
        .flatten()
        .map(|e| e.file_name())
        .collect();
    let before = snapshot(&flights);
    let o = run_bounded(
        &[
            "inspect",
            m.to_str().expect("utf-8"),
            "--out",
            out.to_str().expect("utf-8"),
        ],
        Duration::from_secs(60),
    );
    // The row cannot be inspected (passwd is no video): an error or a failed row.
    let code = o.status.code();
    assert!(matches!(code, Some(1) | Some(3)), "{:?}", o.status);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(before, snapshot(&flights), "an input changed");
    // Nothing new beside the flights folder but --out itself.
    let mut after_root: Vec<_> = std::fs::read_dir(root.path())
        .expect("ls")
        .flatten()
        .map(|e| e.file_name())
        .filter(|n| n != "out")
        .collect();
    after_root.sort();
    let mut before_root = before_root;
    before_root.sort();
    assert_eq!(before_root, after_root);
    assert!(!root.path().join("escape").exists());
}

/// `orchard inline simulate` into `dir` (a small installation), returning the
/// paths of healthy.csv and flow.csv.
#[cfg(feature = "route")]
fn simulate_inline(dir: &Path) -> (String, String) {
    util::run_ok(&[
        "inline",
        "simulate",
        "--rows",
        "2",
        "--sections",
        "8",
        "--seed",
        "5",
        "--out",
        dir.to_str().expect("utf-8"),
    ]);
    let p = |f: &str| dir.join(f).to_str().expect("utf-8").to_string();
    (p("healthy.csv"), p("flow.csv"))
}

// `inline detect --out` onto one of its own inputs, however spelled, is refused
// and the input is untouched (it used to be overwritten with the alarms, exit 0).
#[cfg(feature = "route")]
#[test]
fn inline_detect_never_overwrites_its_input() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (healthy, flow) = simulate_inline(dir.path());
    let d = dir.path().to_str().expect("utf-8");
    #[cfg(unix)]
    std::os::unix::fs::symlink(dir.path().join("flow.csv"), dir.path().join("link.csv"))
        .expect("symlink");
    let spellings = [
        flow.clone(),
        format!("{d}/./flow.csv"),
        format!(
            "{d}/../{}/flow.csv",
            dir.path()
                .file_name()
                .and_then(|n| n.to_str())
                .expect("name")
        ),
        format!("{d}/link.csv"),
        healthy.clone(),
    ];
    for out in &spellings {
        if !Path::new(out).exists() {
            continue;
        }
        fails_cleanly(
            dir.path(),
            &[
                "inline",
                "detect",
                &flow,
                "--baseline",
                &healthy,
                "--out",
                out,
            ],
            &["--out", "would overwrite"],
        );
    }
    // A real output path still works, and the inputs are still unchanged.
    let before = snapshot(dir.path());
    let alarms = dir.path().join("alarms.csv");
    util::run_ok(&[
        "inline",
        "detect",
        &flow,
        "--baseline",
        &healthy,
        "--out",
        alarms.to_str().expect("utf-8"),
    ]);
    let after = snapshot(dir.path());
    for (p, bytes) in &before {
        assert_eq!(after.get(p), Some(bytes), "{}", p.display());
    }
    let text = std::fs::read_to_string(&alarms).expect("alarms");
    assert_eq!(text.lines().count(), 1 + 16, "{text}");
}

// Malformed CSVs for inline detect: one line naming the file and the problem.
#[cfg(feature = "route")]
#[test]
fn malformed_flow_csvs_are_one_line_errors() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (healthy, flow) = simulate_inline(dir.path());
    let bad = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).expect("write");
        p.to_str().expect("utf-8").to_string()
    };
    let out = dir.path().join("alarms.csv");
    let o = out.to_str().expect("utf-8").to_string();
    let header_only = bad("header-only.csv", "time_s,row,section,voltage_v\n");
    let empty = bad("empty.csv", "");
    let cases = [
        (
            bad("nan.csv", "time_s,row,section,voltage_v\n0,A,1,nan\n"),
            vec!["nan.csv", "line 2", "voltage_v"],
        ),
        (
            bad("inf.csv", "time_s,row,section,voltage_v\ninf,A,1,1\n"),
            vec!["inf.csv", "time_s"],
        ),
        (
            bad("cols.csv", "time_s,row,section\n0,A,1\n"),
            vec!["cols.csv", "voltage_v"],
        ),
        (
            bad(
                "extra.csv",
                "time_s,row,section,voltage_v,volts\n0,A,1,1,1\n",
            ),
            vec!["extra.csv", "volts"],
        ),
        (
            bad("short.csv", "time_s,row,section,voltage_v\n0,A,1\n"),
            vec!["short.csv", "line 2"],
        ),
        (
            bad("section.csv", "time_s,row,section,voltage_v\n0,A,0,1\n"),
            vec!["section.csv", "section"],
        ),
        (
            bad("binary.csv", "\u{0}\u{1}\u{2}\u{ff}garbage"),
            vec!["binary.csv"],
        ),
    ];
    for (file, needles) in &cases {
        let n: Vec<&str> = needles.iter().map(|s| s.as_ref()).collect();
        fails_cleanly(
            dir.path(),
            &[
                "inline",
                "detect",
                file,
                "--baseline",
                &healthy,
                "--out",
                &o,
            ],
            &n,
        );
    }
    // A header-only or empty baseline is an error, not "no_signal" everywhere.
    for b in [&header_only, &empty] {
        fails_cleanly(
            dir.path(),
            &["inline", "detect", &flow, "--baseline", b, "--out", &o],
            &[b.rsplit('/').next().unwrap_or(b)],
        );
    }
    fails_cleanly(
        dir.path(),
        &[
            "inline",
            "detect",
            &header_only,
            "--baseline",
            &healthy,
            "--out",
            &o,
        ],
        &["header-only.csv", "no samples"],
    );
    assert!(!out.exists(), "no alarms.csv for a failed run");
    // A negative threshold is taken as a value and refused by the detector.
    fails_cleanly(
        dir.path(),
        &[
            "inline",
            "detect",
            &flow,
            "--baseline",
            &healthy,
            "--out",
            &o,
            "--threshold",
            "-1",
        ],
        &["threshold"],
    );
}

// Huge, singular and degenerate plants and grids for shi: an answer or a
// one-line error within seconds, never a hang or a panic (the 1e40 and 1e100
// hangs and the grid budget are in tests/shi.rs, `r16_*`).
#[cfg(feature = "controls")]
#[test]
fn singular_and_degenerate_plants_end_promptly() {
    for tf in [
        "0/(s+1)",
        "(s+1)/(s+1)",
        "1/s^2",
        "1/(s^2+1e-300)",
        "1/(s-1e30)",
        "1e300/(s+1)",
    ] {
        for cmd in ["discretize", "zeros"] {
            let o = run_bounded(
                &[
                    "shi", cmd, "--tf", tf, "--hold", "zoshi", "--period", "0.3", "--json",
                ],
                Duration::from_secs(30),
            );
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(!err.contains("panicked"), "{tf} {cmd}: {err}");
            match o.status.code() {
                Some(0) => {
                    let v: serde_json::Value =
                        serde_json::from_slice(&o.stdout).expect("--json prints JSON");
                    assert!(v.is_object(), "{tf} {cmd}: {v}");
                }
                Some(1) => assert_eq!(err.trim().lines().count(), 1, "{tf} {cmd}: {err}"),
                c => panic!("{tf} {cmd}: exit {c:?}: {err}"),
            }
        }
    }
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, json) in [
        (
            "zero.json",
            r#"{"A": [[0, 0], [0, 0]], "B": [[1], [1]], "C": [[1, 1]]}"#,
        ),
        (
            "nonsquare.json",
            r#"{"A": [[1, 2]], "B": [[1]], "C": [[1]]}"#,
        ),
        ("empty.json", r#"{"A": [], "B": [], "C": []}"#),
    ] {
        std::fs::write(dir.path().join(name), json).expect("write");
        let p = dir.path().join(name);
        let o = run_bounded(
            &[
                "shi",
                "discretize",
                "--ss",
                p.to_str().expect("utf-8"),
                "--hold",
                "ftshi",
                "--period",
                "0.5",
                "--json",
            ],
            Duration::from_secs(30),
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!err.contains("panicked"), "{name}: {err}");
        assert!(
            matches!(o.status.code(), Some(0) | Some(1)),
            "{name}: {:?} {err}",
            o.status
        );
        if name != "zero.json" {
            expect(&o, 1, &[], 1, name);
        }
    }
}

// Zero-byte, random and truncated files given to the camera commands.
#[cfg(feature = "camera")]
#[test]
fn zero_byte_and_random_files_to_radiometry_and_telemetry() {
    let dir = tempfile::tempdir().expect("tempdir");
    // A fixed xorshift stream: the same "random" bytes on every run.
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let random: Vec<u8> = (0..4096)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 24) as u8
        })
        .collect();
    let files: [(&str, Vec<u8>); 6] = [
        ("zero.jpg", Vec::new()),
        ("zero.SRT", Vec::new()),
        ("random.jpg", random.clone()),
        ("random.tiff", random.clone()),
        ("random.SRT", random.clone()),
        (
            "truncated.jpg",
            vec![0xff, 0xd8, 0xff, 0xe1, 0x10, 0x00, b'E', b'x'],
        ),
    ];
    for (name, bytes) in &files {
        std::fs::write(dir.path().join(name), bytes).expect("write");
    }
    let out = dir.path().join("out.tiff");
    for (name, _) in &files {
        let p = dir.path().join(name);
        let p = p.to_str().expect("utf-8");
        let file_name = *name;
        if !name.ends_with(".SRT") {
            fails_cleanly(
                dir.path(),
                &[
                    "radiometry",
                    p,
                    "--out",
                    out.to_str().expect("utf-8"),
                    "--json",
                ],
                &[file_name],
            );
            assert!(!out.exists(), "{name}: an output was written");
        }
        fails_cleanly(dir.path(), &["telemetry", p, "--json"], &[file_name]);
    }
    // A folder and a missing file are named as what they are.
    fails_cleanly(
        dir.path(),
        &["telemetry", dir.path().to_str().expect("utf-8")],
        &[],
    );
    fails_cleanly(
        dir.path(),
        &["radiometry", "{}/missing.jpg", "--out", "{}/x.tiff"],
        &["missing.jpg"],
    );
}

// `dataset render --length-ft 1e9` is refused before anything is allocated.
#[cfg(feature = "vision")]
#[test]
fn huge_render_lengths_are_refused_at_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("flight");
    let t0 = Instant::now();
    for len in ["1e9", "5001", "nan", "-3"] {
        fails_cleanly(
            dir.path(),
            &[
                "dataset",
                "render",
                "--scenario",
                "clean",
                "--length-ft",
                len,
                "--out",
                out.to_str().expect("utf-8"),
            ],
            &["length"],
        );
    }
    assert!(t0.elapsed() < Duration::from_secs(10), "{:?}", t0.elapsed());
    assert!(!out.exists());
}

// Usage errors: exit 2 (clap's code) in at most two lines; help exits 0 on stdout.
#[test]
fn usage_errors_exit_2_in_two_lines() {
    for args in [
        &["no-such-command"][..],
        &["route", "plan"],
        &["route", "plan", "x.toml", "--out", "o", "--no-such-flag"],
        &["inline", "detect", "f.csv"],
        &[
            "shi",
            "discretize",
            "--tf",
            "1/(s+1)",
            "--hold",
            "nohold",
            "--period",
            "1",
        ],
        &["shi", "discretize", "--period", "abc"],
    ] {
        let o = run_bounded(args, Duration::from_secs(10));
        expect(&o, 2, &["error:"], 2, &format!("{args:?}"));
        assert!(o.stdout.is_empty(), "{args:?}: usage errors go to stderr");
    }
    let o = run_bounded(&["--help"], Duration::from_secs(10));
    assert_eq!(o.status.code(), Some(0));
    let help = String::from_utf8_lossy(&o.stdout);
    for line in ["0  success", "1  error", "2  usage error", "3  completed"] {
        assert!(help.contains(line), "--help lacks {line:?}:\n{help}");
    }
}

// A closed stdout ends every printing command quietly (SIGPIPE or exit 0, no
// panic, no "error"): `orchard ... | head -0`.
#[test]
fn a_closed_stdout_ends_quietly() {
    use std::process::Stdio;
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path().to_str().expect("utf-8");
    let mut cases: Vec<Vec<String>> = Vec::new();
    #[cfg(feature = "controls")]
    cases.extend(
        [
            vec!["shi", "zeros", "--tf", "1/((s+1)*(s+2))", "--json"],
            vec!["sysid", "prbs", "--order", "10", "--json"],
        ]
        .map(|v| v.into_iter().map(String::from).collect::<Vec<_>>()),
    );
    #[cfg(feature = "route")]
    cases.push(
        [
            "inline",
            "simulate",
            "--rows",
            "2",
            "--sections",
            "4",
            "--out",
            d,
        ]
        .map(String::from)
        .to_vec(),
    );
    let _ = d;
    cases.push(vec!["--help".to_string()]);
    for args in &cases {
        let mut child = util::orchard()
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn");
        drop(child.stdout.take());
        let o = child.wait_with_output().expect("wait");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            !err.contains("panicked") && !err.contains("error"),
            "{args:?}: {err}"
        );
        #[cfg(unix)]
        {
            use std::os::unix::process::ExitStatusExt;
            assert!(
                o.status.success() || o.status.signal() == Some(13),
                "{args:?}: {:?}",
                o.status
            );
        }
    }
}
