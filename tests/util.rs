//! Helpers shared by the end-to-end tests.

#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A `Command` for the `orchard` binary under test.
pub fn orchard() -> Command {
    Command::new(env!("CARGO_BIN_EXE_orchard"))
}

/// Runs `orchard` with `args`, returning its output (never panics on a failing exit code).
pub fn run(args: &[&str]) -> Output {
    orchard()
        .args(args)
        .output()
        .expect("the orchard binary runs")
}

/// Runs `orchard` with `args` and asserts success, returning stdout as a string.
pub fn run_ok(args: &[&str]) -> String {
    let out = run(args);
    assert!(
        out.status.success(),
        "orchard {args:?} failed with {:?}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("stdout is UTF-8")
}

/// `orchard dataset render --scenario SCENARIO --seed SEED --length-ft LENGTH
/// --out DIR` plus `extra` options, asserting success.
pub fn render(scenario: &str, seed: u64, length_ft: f64, dir: &std::path::Path, extra: &[&str]) {
    let (seed, length) = (seed.to_string(), length_ft.to_string());
    let mut args = vec![
        "dataset",
        "render",
        "--scenario",
        scenario,
        "--seed",
        &seed,
        "--length-ft",
        &length,
        "--out",
        dir.to_str().expect("utf-8 path"),
    ];
    args.extend_from_slice(extra);
    run_ok(&args);
}

/// Every file under `dir` with its bytes (to check that a run changed no input).
pub fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("read_dir").flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let bytes = std::fs::read(&p).expect("read");
                out.insert(p, bytes);
            }
        }
    }
    out
}
