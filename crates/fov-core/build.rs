//! Links the system OpenBLAS for Clarabel's PSD cones (feature `sdp`).
//!
//! OpenBLAS is found with pkg-config. Where its static archive sits beside the shared library
//! (Debian's `libopenblas-dev` ships both), the archive is linked: a dynamically linked OpenBLAS
//! makes the loader resolve about 14 000 symbol relocations at every process start, some 8 M
//! instructions, a twentieth of a whole `fov run paper-nominal`. `FOV_OPENBLAS=dynamic` links the
//! shared library instead; `FOV_OPENBLAS=static` fails the build when no archive is found.

use std::env;
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-env-changed=FOV_OPENBLAS");
    println!("cargo:rerun-if-env-changed=PKG_CONFIG_PATH");
    if env::var_os("CARGO_FEATURE_SDP").is_none() || env::var_os("DOCS_RS").is_some() {
        return;
    }
    let mode = env::var("FOV_OPENBLAS").unwrap_or_default();
    if !matches!(mode.as_str(), "" | "static" | "dynamic") {
        panic!("FOV_OPENBLAS: expected `static` or `dynamic`, found `{mode}`");
    }
    let found = pkg_config::Config::new()
        .cargo_metadata(false)
        .probe("openblas");
    let dirs: Vec<PathBuf> = match &found {
        Ok(lib) => lib.link_paths.clone(),
        Err(_) => Vec::new(),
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
    // The archive's own dependencies (its LAPACK is Fortran): libgfortran, which distributions
    // often install as `libgfortran.so.5` alone (the unversioned name comes with the compiler).
    let gfortran = archive_dir.and_then(|_| shared_library("gfortran", &dirs));
    let (Some(dir), Some(gfortran)) = (archive_dir, gfortran) else {
        if archive_dir.is_some() {
            if mode == "static" {
                panic!("FOV_OPENBLAS=static: libopenblas.a needs libgfortran, which was not found");
            }
            println!("cargo:warning=libgfortran not found: linking the shared OpenBLAS");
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
    };
    println!("cargo:rustc-link-search=native={}", dir.display());
    // Not bundled into this crate's rlib: the archive is read at the final link.
    println!("cargo:rustc-link-lib=static:-bundle=openblas");
    println!("cargo:rustc-link-search=native={}", gfortran.0.display());
    println!("cargo:rustc-link-lib=dylib{}", gfortran.1);
    println!("cargo:rustc-link-lib=dylib=pthread");
    println!("cargo:rustc-link-lib=dylib=m");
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
