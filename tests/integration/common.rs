//! Helpers shared by the integration tests.

#![allow(dead_code)] // each test module uses a different subset

use std::path::PathBuf;
use std::process::{Command, Output};

/// The `octosim` binary built for this test run.
pub fn octosim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_octosim"))
}

/// Runs `octosim` with `args` and returns its output.
pub fn run(args: &[&str]) -> Output {
    octosim().args(args).output().expect("octosim runs")
}

/// A fresh temporary folder for one test.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("octosim-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// Path of a file in the repository.
pub fn repo_path(relative: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(relative)
}
