//! Links the system OpenBLAS for Clarabel's PSD cones (feature `sdp`).
//!
//! OpenBLAS is found with pkg-config. Where its static archive sits beside the shared library
//! (Debian's `libopenblas-dev` ships both), the archive is linked: a dynamically linked OpenBLAS
//! makes the loader resolve about 14 000 symbol relocations at every process start, some 8 M
//! instructions, a twentieth of a whole `fov run paper-nominal`. The archive's own dependencies
//! are those of `pkg-config --static` (libgfortran; libgomp for an OpenMP build), linked shared.
//! `FOV_OPENBLAS=dynamic` links the shared library instead; `FOV_OPENBLAS=static` fails the build
//! when no archive, or one of its dependencies, is found; otherwise a missing one falls back to
//! the shared library with a warning.

use std::env;
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-env-changed=FOV_OPENBLAS");
    if env::var_os("CARGO_FEATURE_SDP").is_none() || env::var_os("DOCS_RS").is_some() {
        return;
    }
    let mode = env::var("FOV_OPENBLAS").unwrap_or_default();
    if !matches!(mode.as_str(), "" | "static" | "dynamic") {
        panic!("FOV_OPENBLAS: expected `static` or `dynamic`, found `{mode}`");
    }
    // `--static`: the libraries the archive itself needs come with it (Libs.private).
    let found = pkg_config::Config::new()
        .cargo_metadata(false)
        .statik(true)
        .probe("openblas");
    let (dirs, private): (Vec<PathBuf>, Vec<String>) = match &found {
        Ok(lib) => {
            let mut private: Vec<String> = Vec::new();
            for name in &lib.libs {
                if name != "openblas" && !private.contains(name) {
                    private.push(name.clone());
                }
            }
            if private.is_empty() {
                // A .pc file without Libs.private: what OpenBLAS's own build needs.
                private = ["m", "pthread", "gfortran"].map(String::from).to_vec();
            }
            (lib.link_paths.clone(), private)
        }
        Err(_) => (Vec::new(), Vec::new()),
    };
    let archive_dir = dirs.iter().find(|d| d.join("libopenblas.a").is_file());
    let archive_dir = match (mode.as_str(), archive_dir) {
        ("dynamic", _) => None,
        ("static", None) => panic!(
            "FOV_OPENBLAS=static: no libopenblas.a in the directories pkg-config names for \
             openblas ({dirs:?}); install the static library or unset FOV_OPENBLAS"
        ),
        (_, found) => found,
    };
    // The archive's own dependencies, linked shared: its LAPACK is Fortran (libgfortran, which
    // distributions often install as `libgfortran.so.5` alone: the unversioned name comes with
    // the compiler), an OpenMP build needs libgomp. The C library's own (libm, libpthread) are
    // left to the linker.
    let mut missing = None;
    let mut links = Vec::new();
    if archive_dir.is_some() {
        for name in &private {
            if matches!(name.as_str(), "m" | "pthread" | "dl" | "rt" | "c") {
                links.push((None, format!("={name}")));
            } else if let Some((dir, tail)) = shared_library(name, &dirs) {
                links.push((Some(dir), tail));
            } else {
                missing = Some(name.clone());
                break;
            }
        }
    }
    let dir = match (archive_dir, &missing) {
        (Some(dir), None) => dir,
        _ => {
            if let Some(name) = &missing {
                if mode == "static" {
                    panic!(
                        "FOV_OPENBLAS=static: libopenblas.a needs lib{name}, which was not found"
                    );
                }
                println!("cargo:warning=lib{name} not found: linking the shared OpenBLAS");
            }
            if found.is_err() {
                println!(
                    "cargo:warning=pkg-config found no openblas; linking -lopenblas from the default path"
                );
            }
            for d in &dirs {
                println!("cargo:rustc-link-search=native={}", d.display());
            }
            println!("cargo:rustc-link-lib=dylib=openblas");
            return;
        }
    };
    println!("cargo:rustc-link-search=native={}", dir.display());
    // Not bundled into this crate's rlib: the archive is read at the final link.
    println!("cargo:rustc-link-lib=static:-bundle=openblas");
    for (dir, tail) in links {
        if let Some(dir) = dir {
            println!("cargo:rustc-link-search=native={}", dir.display());
        }
        println!("cargo:rustc-link-lib=dylib{tail}");
    }
}

/// The directory holding the shared library `lib{name}.so` or, failing that, a versioned
/// `lib{name}.so.N`, and the link directive's tail for it (`=name` or `:+verbatim=lib….so.N`).
fn shared_library(name: &str, dirs: &[PathBuf]) -> Option<(PathBuf, String)> {
    let arch = env::var("CARGO_CFG_TARGET_ARCH").unwrap_or_default();
    let os = env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    let multiarch = format!("{arch}-{os}-gnu");
    let mut search: Vec<PathBuf> = dirs.to_vec();
    for d in [
        format!("/usr/lib/{multiarch}"),
        format!("/lib/{multiarch}"),
        "/usr/lib64".into(),
        "/usr/lib".into(),
        "/lib64".into(),
    ] {
        search.push(PathBuf::from(d));
    }
    let plain = format!("lib{name}.so");
    if let Some(d) = search.iter().find(|d| d.join(&plain).exists()) {
        return Some((d.clone(), format!("={name}")));
    }
    for d in &search {
        let Ok(entries) = std::fs::read_dir(d) else {
            continue;
        };
        let mut versioned: Vec<String> = entries
            .filter_map(|e| e.ok()?.file_name().into_string().ok())
            .filter(|f| {
                f.strip_prefix(&plain)
                    .and_then(|v| v.strip_prefix('.'))
                    .is_some_and(|v| !v.is_empty() && v.chars().all(|c| c.is_ascii_digit()))
            })
            .collect();
        versioned.sort();
        if let Some(file) = versioned.pop() {
            return Some((d.clone(), format!(":+verbatim={file}")));
        }
    }
    None
}
