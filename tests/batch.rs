//! End-to-end tests of `orchard batch` at scale (issue 15): deterministic
//! shards, resume and `--force`, `batch merge` naming failed and missing
//! flights, and outputs that survive SIGKILL at any moment.
//!
//! The rendered flights are short (20 ft) and rendered once per test process
//! into `CARGO_TARGET_TMPDIR`.

use std::collections::BTreeSet;
use std::hash::{BuildHasher, Hasher};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::util::{orchard, run, run_ok};

/// The flights every test here uses: `(scenario, seed)`.
const FLIGHTS: [(&str, u64); 3] = [("hadar-hot", 21), ("spinner-cold", 22), ("clean", 23)];
/// Row length of the rendered flights, feet.
const LENGTH_FT: &str = "20";

/// The folder holding the rendered flights (one sub-folder per flight).
fn flights() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("batch-flights");
        // Rendered afresh by each test process, so a changed renderer is never stale.
        let _ = std::fs::remove_dir_all(&dir);
        for (scenario, seed) in FLIGHTS {
            let out = dir.join(format!("{scenario}-{seed}"));
            run_ok(&[
                "dataset",
                "render",
                "--scenario",
                scenario,
                "--seed",
                &seed.to_string(),
                "--length-ft",
                LENGTH_FT,
                "--out",
                s(&out),
            ]);
        }
        dir
    })
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn json(p: &Path) -> Value {
    serde_json::from_str(&read(p)).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A single-process batch of [`flights`], computed once: the reference output.
fn reference() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("batch-reference");
        let _ = std::fs::remove_dir_all(&out);
        run_ok(&["batch", s(flights()), "--out", s(&out)]);
        out
    })
}

/// FNV-1a 64 from its definition (offset basis 0xcbf29ce484222325, prime
/// 0x100000001b3), independent of the crate the CLI uses.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// `orchard batch --list` lines `(name, shard, manifest)`.
fn list(inputs: &[&Path], shard: Option<&str>) -> Vec<(String, u64, String)> {
    let mut args = vec!["batch", "--list"];
    args.extend(inputs.iter().map(|p| s(p)));
    args.extend(["--out", "unused"]);
    if let Some(sh) = shard {
        args.extend(["--shard", sh]);
    }
    run_ok(&args)
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split('\t').collect();
            assert_eq!(f.len(), 3, "{l}");
            (f[0].into(), f[1].parse().expect("shard"), f[2].into())
        })
        .collect()
}

#[test]
fn shards_are_deterministic_and_cover_every_flight_exactly_once() {
    let tmp = tempfile::tempdir().expect("tempdir");
    // 12 empty manifests in two trees; listing reads no manifest.
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    for i in 0..12 {
        let root = if i % 2 == 0 { &a } else { &b };
        let d = root.join(format!("row-{i}"));
        std::fs::create_dir_all(&d).expect("mkdir");
        std::fs::write(d.join("flight.toml"), "").expect("write");
    }
    // Two manifests of the same folder name: x and x-2, whatever the order.
    for r in [&a, &b] {
        std::fs::create_dir_all(r.join("x")).expect("mkdir");
        std::fs::write(r.join("x/flight.toml"), "").expect("write");
    }
    let all = list(&[&a, &b], None);
    assert_eq!(all.len(), 14);
    assert_eq!(
        all,
        list(&[&b, &a], None),
        "the order of INPUTS changed the flights"
    );
    let x: Vec<&(String, u64, String)> = all.iter().filter(|f| f.0.starts_with('x')).collect();
    assert_eq!(x.len(), 2);
    assert!(
        x[0].0 == "x" && x[0].2.ends_with("a/x/flight.toml"),
        "{x:?}"
    );
    assert!(
        x[1].0 == "x-2" && x[1].2.ends_with("b/x/flight.toml"),
        "{x:?}"
    );

    for n in [1u64, 2, 3, 5] {
        let mut seen = BTreeSet::new();
        for i in 0..n {
            let spec = format!("{i}/{n}");
            let mine = list(&[&a, &b], Some(&spec));
            assert_eq!(
                mine,
                list(&[&b, &a], Some(&spec)),
                "shard {spec} depends on the order"
            );
            for (name, shard, _) in &mine {
                assert_eq!(*shard, i);
                assert_eq!(fnv1a(name.as_bytes()) % n, i, "{name} in shard {spec}");
                assert!(seen.insert(name.clone()), "{name} is in two shards of {n}");
            }
        }
        let names: BTreeSet<String> = all.iter().map(|f| f.0.clone()).collect();
        assert_eq!(seen, names, "the {n} shards do not cover every flight");
    }
}

#[test]
fn usage_errors_exit_2_and_help_exits_0() {
    for args in [
        vec!["batch", "--shard", "3/3", "x", "--out", "o"],
        vec!["batch", "--shard", "1", "x", "--out", "o"],
        vec!["batch", "x"],
        vec!["batch", "--no-such-flag"],
        vec!["batch", "merge"],
        vec!["no-such-command"],
    ] {
        let out = run(&args);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    // A missing input is a setup error, not a failed flight.
    let out = run(&[
        "batch",
        "/no/such/flights",
        "--out",
        "/tmp/unused-orchard-batch",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let help = run(&["batch", "--help"]);
    assert_eq!(help.status.code(), Some(0));
    let text = String::from_utf8_lossy(&help.stdout);
    assert!(
        text.contains("Exit status") && text.contains("3  the run finished"),
        "{text}"
    );
    assert_eq!(run(&["--version"]).status.code(), Some(0));
}

/// Inode of a path (a re-published flight folder is a new directory).
fn inode(p: &Path) -> u64 {
    std::fs::metadata(p).map(|m| m.ino()).expect("metadata")
}

#[test]
fn a_rerun_skips_complete_flights_and_force_redoes_them() {
    let reference = reference();
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("out");
    let first = run_ok(&["batch", s(flights()), "--out", s(&out)]);
    assert_eq!(
        read(&out.join("report.csv")),
        read(&reference.join("report.csv"))
    );
    let names: Vec<String> = FLIGHTS
        .iter()
        .map(|(sc, seed)| format!("{sc}-{seed}"))
        .collect();
    let before: Vec<(u64, String)> = names
        .iter()
        .map(|n| (inode(&out.join(n)), read(&out.join(n).join("status.json"))))
        .collect();
    assert!(!first.contains("skip"), "{first}");

    let again = run_ok(&["batch", s(flights()), "--out", s(&out)]);
    for (n, (ino, status)) in names.iter().zip(&before) {
        assert!(
            again.contains(&format!("skip  {n}")),
            "{n} not skipped:\n{again}"
        );
        assert_eq!(inode(&out.join(n)), *ino, "{n} was republished");
        assert_eq!(&read(&out.join(n).join("status.json")), status);
    }

    let forced = run_ok(&["batch", s(flights()), "--out", s(&out), "--force"]);
    assert!(!forced.contains("skip"), "{forced}");
    for (n, (ino, _)) in names.iter().zip(&before) {
        assert_ne!(inode(&out.join(n)), *ino, "{n} was not redone");
        assert_eq!(
            read(&out.join(n).join("report.csv")),
            read(&reference.join(n).join("report.csv"))
        );
    }
    assert_eq!(
        read(&out.join("report.csv")),
        read(&reference.join("report.csv"))
    );
    // Nothing unfinished left behind.
    let hidden: Vec<String> = std::fs::read_dir(&out)
        .expect("read_dir")
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "{hidden:?}");
}

#[test]
fn merge_names_missing_and_failed_flights_and_exits_3() {
    let reference = reference();
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("out");
    let flights = flights();
    // Shards of 3; run all but the shard of the first listed flight.
    let all = list(&[flights], Some("0/1"));
    let skipped = fnv1a(all[0].0.as_bytes()) % 3;
    let missing: Vec<&str> = all
        .iter()
        .filter(|f| fnv1a(f.0.as_bytes()) % 3 == skipped)
        .map(|f| f.0.as_str())
        .collect();
    for i in (0..3).filter(|&i| i != skipped) {
        run_ok(&[
            "batch",
            s(flights),
            "--out",
            s(&out),
            "--shard",
            &format!("{i}/3"),
        ]);
    }
    let merge = run(&["batch", "merge", s(&out)]);
    assert_eq!(
        merge.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&merge.stderr)
    );
    let stderr = String::from_utf8_lossy(&merge.stderr);
    for m in &missing {
        assert!(
            stderr.contains(&format!("{m} (missing)")),
            "{m} not named:\n{stderr}"
        );
    }
    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["flights_missing"], missing.len());
    assert_eq!(summary["flights_ok"], all.len() - missing.len());

    // The missing shard runs later; the merge is then complete and equals one process.
    run_ok(&[
        "batch",
        s(flights),
        "--out",
        s(&out),
        "--shard",
        &format!("{skipped}/3"),
    ]);
    run_ok(&["batch", "merge", s(&out)]);
    assert_eq!(
        read(&out.join("report.csv")),
        read(&reference.join("report.csv"))
    );
    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["flights_ok"], all.len());

    // A flight whose manifest is invalid is recorded as failed, with its reason.
    let bad = tmp.path().join("bad");
    std::fs::create_dir_all(&bad).expect("mkdir");
    std::fs::write(bad.join("flight.toml"), "[camera]\nhfov_deg = 45.0\n").expect("write");
    let out2 = tmp.path().join("out2");
    let r = run(&["batch", s(flights), s(&bad), "--out", s(&out2)]);
    assert_eq!(r.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&r.stderr).contains("bad (failed)"));
    let status = json(&out2.join("bad/status.json"));
    assert_eq!(status["state"], "failed");
    assert!(
        status["error"].as_str().is_some_and(|e| !e.is_empty()),
        "{status:#}"
    );
    // The good flights are unaffected: the merged CSV is the reference's.
    assert_eq!(
        read(&out2.join("report.csv")),
        read(&reference.join("report.csv"))
    );
    // Merge of a folder where no batch ran is a setup error.
    assert_eq!(
        run(&["batch", "merge", s(tmp.path())]).status.code(),
        Some(1)
    );
}

/// Checks that every entry of `out` is a finished, valid flight folder, a
/// hidden unfinished one, or a batch file; returns the finished flights.
fn check_no_half_written_flight(out: &Path, reference: &Path, trial: &str) -> usize {
    let mut finished = 0;
    let Ok(rd) = std::fs::read_dir(out) else {
        return 0;
    };
    for e in rd.filter_map(Result::ok) {
        let name = e.file_name().to_string_lossy().into_owned();
        let path = e.path();
        if name.starts_with('.') {
            continue; // unfinished attempts and temporary files: marked by their name
        }
        match name.as_str() {
            "plan.json" | "summary.json" => {
                json(&path); // written atomically: always whole
                continue;
            }
            "report.csv" => continue,
            _ => {}
        }
        let status = path.join("status.json");
        assert!(
            status.is_file(),
            "{trial}: {name} has no status.json: half-written"
        );
        let st = json(&status);
        assert_eq!(st["state"], "complete", "{trial}: {name}: {st:#}");
        for f in ["report.json", "report.html"] {
            assert!(path.join(f).is_file(), "{trial}: {name}/{f} missing");
        }
        json(&path.join("report.json"));
        assert_eq!(
            read(&path.join("report.csv")),
            read(&reference.join(&name).join("report.csv")),
            "{trial}: {name}/report.csv"
        );
        finished += 1;
    }
    finished
}

/// A small xorshift generator seeded from the process' random hasher keys.
struct Rng(u64);

impl Rng {
    fn new() -> Self {
        let seed = std::collections::hash_map::RandomState::new()
            .build_hasher()
            .finish()
            | 1;
        Rng(seed)
    }
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn sigkill_at_any_moment_leaves_no_half_written_flight_and_a_rerun_completes() {
    let reference = reference();
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("out");
    // The time of a whole run here, to spread the kills over it.
    let t0 = Instant::now();
    run_ok(&[
        "batch",
        s(flights()),
        "--out",
        s(&tmp.path().join("timing")),
    ]);
    let full_s = t0.elapsed().as_secs_f64();
    let mut rng = Rng::new();
    let seed = rng.0;
    const TRIALS: usize = 20;
    for trial in 0..TRIALS {
        // Odd trials redo everything (--force), so kills also land while a
        // complete folder is being replaced.
        let force = trial % 2 == 1;
        let delay_s = rng.unit() * full_s * 1.1;
        let mut cmd = orchard();
        cmd.args(["batch", s(flights()), "--out", s(&out)]);
        if force {
            cmd.arg("--force");
        }
        let mut child = cmd
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn");
        std::thread::sleep(Duration::from_secs_f64(delay_s));
        let _ = child.kill(); // SIGKILL; fails only if it had already exited
        let _ = child.wait();
        let label = format!(
            "trial {trial} (seed {seed:#x}, kill at {delay_s:.2} s of {full_s:.2} s, force {force})"
        );
        check_no_half_written_flight(&out, reference, &label);
    }
    // A run to the end completes every flight, identical to one clean run.
    run_ok(&["batch", s(flights()), "--out", s(&out)]);
    assert_eq!(
        check_no_half_written_flight(&out, reference, "final"),
        FLIGHTS.len()
    );
    assert_eq!(
        read(&out.join("report.csv")),
        read(&reference.join("report.csv"))
    );
    let hidden: Vec<String> = std::fs::read_dir(&out)
        .expect("read_dir")
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(
        hidden.is_empty(),
        "leftovers after the final run: {hidden:?}"
    );
}
