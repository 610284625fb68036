//! No import circles between the files of a crate or of the Python package.
//!
//! Every Rust crate under `crates/*/src` and the package `python/fov` is read as a graph of
//! files. A file is a module (`a/b.rs` or `a/b/mod.rs` is `a::b`; the tree of each crate root,
//! `lib.rs` or `main.rs`, is followed through its `mod` declarations). An arrow A → B is
//!
//! * in Rust, a `use` statement, or a path `crate::x::y`, `super::x` or `self::x` anywhere in
//!   the code, that names B's module (the longest prefix of the path that is a module; grouped
//!   imports `use a::{b, c::{d, e}}` give one path per leaf). Re-exports (`pub use`,
//!   `pub(crate) use`, any `pub(..) use`) and `mod` declarations are not arrows; comments,
//!   string literals, `#[cfg(test)] mod x { .. }` blocks, files declared by `#[cfg(test)] mod x;`
//!   and files named `tests.rs` are not read;
//! * in Python, `from .x import ..`, `from fov.x import ..`, `from . import x`,
//!   `from fov import x` and `import fov.x`, where x is a file of the package; arrows out of
//!   `__init__.py` (the package's re-exports) are dropped.
//!
//! A circle is a strongly connected component of more than one file. The test fails on every
//! circle not in [`KNOWN_CIRCLES`], and on every entry of that list that no longer exists.
//!
//! Files: `rust` and `python` read the sources into a [`Graph`], this file finds its circles and
//! walks the repository, `tests` runs the detector on small inputs.

mod python;
mod rust;
#[cfg(test)]
mod tests;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Circles that exist today, each as its files sorted. Remove when fixed: the test fails as
/// soon as one of them no longer exists, so the list cannot go stale.
const KNOWN_CIRCLES: &[&[&str]] = &[];

/// Files (repository-relative, `/`-separated) → the files they import.
type Graph = BTreeMap<String, BTreeSet<String>>;

// ------------------------------------------------------------------------------------------
// Strongly connected components

/// The strongly connected components of more than one node, each sorted (Tarjan).
fn circles(graph: &Graph) -> BTreeSet<Vec<String>> {
    struct State<'a> {
        graph: &'a Graph,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        on_stack: BTreeSet<&'a str>,
        out: BTreeSet<Vec<String>>,
    }
    fn visit<'a>(s: &mut State<'a>, v: &'a str) {
        let n = s.index.len();
        s.index.insert(v, n);
        s.low.insert(v, n);
        s.stack.push(v);
        s.on_stack.insert(v);
        let graph = s.graph;
        for w in graph.get(v).into_iter().flatten() {
            let w = w.as_str();
            if !s.index.contains_key(w) {
                visit(s, w);
                let lw = s.low[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if s.on_stack.contains(w) {
                let iw = s.index[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = Vec::new();
            loop {
                let w = s.stack.pop().unwrap();
                s.on_stack.remove(w);
                comp.push(w.to_string());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                s.out.insert(comp);
            }
        }
    }
    let mut s = State {
        graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        out: BTreeSet::new(),
    };
    for v in graph.keys() {
        if !s.index.contains_key(v.as_str()) {
            visit(&mut s, v);
        }
    }
    s.out
}

// ------------------------------------------------------------------------------------------
// The repository

/// Every file under `dir` whose name ends with `ext`, by path relative to `dir` (`/`-separated).
fn read_tree(dir: &Path, ext: &str, recurse: bool) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let mut todo = vec![PathBuf::new()];
    while let Some(rel) = todo.pop() {
        let entries = std::fs::read_dir(dir.join(&rel))
            .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.join(&rel).display()));
        for entry in entries {
            let entry = entry.unwrap();
            let name = entry.file_name().to_string_lossy().into_owned();
            let path = rel.join(&name);
            if entry.file_type().unwrap().is_dir() {
                if recurse {
                    todo.push(path);
                }
            } else if name.ends_with(ext) {
                let key = path
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy())
                    .collect::<Vec<_>>()
                    .join("/");
                let text = std::fs::read_to_string(dir.join(&path)).unwrap();
                out.insert(key, text);
            }
        }
    }
    out
}

/// The circles of the repository at `root`.
fn repository_circles(root: &Path) -> BTreeSet<Vec<String>> {
    let mut found = BTreeSet::new();
    let mut crates: Vec<_> = std::fs::read_dir(root.join("crates"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("src").is_dir())
        .collect();
    crates.sort();
    for krate in crates {
        let name = krate.file_name().unwrap().to_string_lossy().into_owned();
        let files = read_tree(&krate.join("src"), ".rs", true);
        found.extend(circles(&rust::graph(
            &files,
            &format!("crates/{name}/src/"),
        )));
    }
    let package = root.join("python/fov");
    if package.is_dir() {
        let files = read_tree(&package, ".py", false);
        found.extend(circles(&python::graph(&files, "python/fov/")));
    }
    found
}

#[test]
fn no_import_circles_beyond_the_known_ones() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let found = repository_circles(root);
    let known: BTreeSet<Vec<String>> = KNOWN_CIRCLES
        .iter()
        .map(|c| {
            let mut c: Vec<String> = c.iter().map(|s| s.to_string()).collect();
            c.sort();
            c
        })
        .collect();
    let show = |set: &BTreeSet<Vec<String>>| {
        if set.is_empty() {
            return "  none".to_string();
        }
        set.iter()
            .map(|c| format!("  {}", c.join(", ")))
            .collect::<Vec<_>>()
            .join("\n")
    };
    let new: BTreeSet<_> = found.difference(&known).cloned().collect();
    let gone: BTreeSet<_> = known.difference(&found).cloned().collect();
    assert!(
        new.is_empty() && gone.is_empty(),
        "import circles (files that import each other, directly or through others):\n\
         new ones:\n{}\nknown ones that no longer exist (remove them from KNOWN_CIRCLES):\n{}",
        show(&new),
        show(&gone)
    );
}
