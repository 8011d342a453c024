//! Helpers shared by the end-to-end tests.

#![allow(dead_code)]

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
