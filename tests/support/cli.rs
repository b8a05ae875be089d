//! Running the `spintol` binary from an integration test.

use assert_cmd::Command;
use serde_json::Value;

/// Runs `spintol ARGS` and returns its output.
pub fn spintol(args: &[&str]) -> std::process::Output {
    Command::cargo_bin("spintol").expect("binary").args(args).output().expect("run spintol")
}

/// Runs `spintol ARGS` (which must succeed) and parses its standard output as JSON.
pub fn json(args: &[&str]) -> Value {
    let out = spintol(args);
    assert!(out.status.success(), "spintol {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("spintol {args:?}: invalid JSON ({e}): {}", String::from_utf8_lossy(&out.stdout)))
}
