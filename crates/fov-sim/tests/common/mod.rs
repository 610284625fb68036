//! Helpers shared by the command-line tests.

use std::path::Path;
use std::process::Command;

/// Runs the `fov` binary in `cwd`: (exit status, stdout, stderr).
pub fn fov_in(cwd: &Path, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_fov"))
        .current_dir(cwd)
        .args(args)
        .output()
        .expect("the fov binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

/// Parses stdout that must be exactly one JSON object.
pub fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text.trim())
        .unwrap_or_else(|e| panic!("not one JSON object ({e}): {text}"))
}
