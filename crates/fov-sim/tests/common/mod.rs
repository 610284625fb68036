//! Helpers shared by the command-line tests.

use std::path::{Path, PathBuf};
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
#[allow(dead_code)]
pub fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text.trim())
        .unwrap_or_else(|e| panic!("not one JSON object ({e}): {text}"))
}

/// A fresh scratch folder for one test, removed when the test passes (kept when it fails).
#[allow(dead_code)]
pub struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A fresh folder `fov-<prefix>-<pid>-<name>` under the temp dir.
#[allow(dead_code)]
pub fn scratch_in(prefix: &str, name: &str) -> Scratch {
    let d = std::env::temp_dir().join(format!("fov-{prefix}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    Scratch(d)
}

/// `fov show NAME` with `edit` applied, written to `dir/file`.
#[allow(dead_code)]
pub fn builtin_with(
    dir: &Path,
    file: &str,
    name: &str,
    edit: impl Fn(String) -> String,
) -> PathBuf {
    let (code, text, err) = fov_in(dir, &["show", name]);
    assert_eq!(code, 0, "{err}");
    let path = dir.join(file);
    std::fs::write(&path, edit(text)).unwrap();
    path
}

/// Asserts a refusal: exit 1 within 20 s, nothing on stdout, no panic, every needle in the
/// message (returned).
#[allow(dead_code)]
pub fn refused(dir: &Path, args: &[&str], needles: &[&str]) -> String {
    let t0 = std::time::Instant::now();
    let (code, out, err) = fov_in(dir, args);
    assert_eq!(
        code, 1,
        "{args:?}: expected a refusal (exit 1), got {code}: {err}"
    );
    assert!(out.is_empty(), "{args:?}: nothing on stdout, found {out}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: expected `{n}` in: {err}");
    }
    assert!(
        t0.elapsed() < std::time::Duration::from_secs(20),
        "{args:?}: refused only after {:?}",
        t0.elapsed()
    );
    err
}

/// `script` in `sh` in `dir`, with `$FOV` the binary: (exit status, stdout, stderr).
#[allow(dead_code)]
pub fn sh(dir: &Path, script: &str) -> (i32, String, String) {
    let out = Command::new("sh")
        .arg("-c")
        .arg(script)
        .current_dir(dir)
        .env("FOV", env!("CARGO_BIN_EXE_fov"))
        .env("RUST_BACKTRACE", "1")
        .output()
        .expect("sh runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
