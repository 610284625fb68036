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

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Circles that exist today, each as its files sorted. Remove when fixed: the test fails as
/// soon as one of them no longer exists, so the list cannot go stale.
const KNOWN_CIRCLES: &[&[&str]] = &[
    &[
        "crates/fov-core/src/detector.rs",
        "crates/fov-core/src/kernel/mod.rs",
        "crates/fov-core/src/swarm/mod.rs",
    ],
    &[
        "crates/fov-core/src/kernel/fused/mod.rs",
        "crates/fov-core/src/kernel/next.rs",
    ],
    &["python/fov/_cli.py", "python/fov/figures.py"],
];

/// Files (repository-relative, `/`-separated) → the files they import.
type Graph = BTreeMap<String, BTreeSet<String>>;

// ------------------------------------------------------------------------------------------
// Rust

/// A token of Rust code once comments are gone and literals are blanked.
#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    /// `::`
    Path,
    Punct(char),
}

/// Whether a raw string (`r"`, `r#"`, `br"`, ...) starts at `c[i]`: the length of its prefix
/// (`r` or `br`) and its number of `#`.
fn raw_string_at(c: &[char], i: usize) -> Option<(usize, usize)> {
    let prefix = match (c[i], c.get(i + 1)) {
        ('r', _) => 1,
        ('b', Some('r')) => 2,
        _ => return None,
    };
    if i > 0 && (c[i - 1].is_alphanumeric() || c[i - 1] == '_') {
        return None;
    }
    let hashes = c[i + prefix..].iter().take_while(|&&ch| ch == '#').count();
    (c.get(i + prefix + hashes) == Some(&'"')).then_some((prefix, hashes))
}

/// The code of `src` without comments, every string and character literal reduced to `""`.
fn strip_rust(src: &str) -> String {
    let c: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    while i < c.len() {
        let at = |k: usize| c.get(k).copied().unwrap_or('\0');
        if c[i] == '/' && at(i + 1) == '/' {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if c[i] == '/' && at(i + 1) == '*' {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && at(i + 1) == '*' {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && at(i + 1) == '/' {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
            out.push(' ');
        } else if let Some((prefix, hashes)) = raw_string_at(&c, i) {
            // A raw string: r"..", r#".."#, br"..".
            i += prefix + hashes + 1;
            while i < c.len() {
                if c[i] == '"' && (1..=hashes).all(|h| at(i + h) == '#') {
                    i += 1 + hashes;
                    break;
                }
                i += 1;
            }
            out.push_str("\"\"");
        } else if c[i] == '"' {
            i += 1;
            while i < c.len() && c[i] != '"' {
                i += if c[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else if c[i] == '\'' && (at(i + 1) == '\\' || (at(i + 2) == '\'' && at(i + 1) != '\'')) {
            // A character literal (a lifetime `'a` has no closing quote).
            i += 1;
            while i < c.len() && c[i] != '\'' {
                i += if c[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

fn tokens(code: &str) -> Vec<Tok> {
    let c: Vec<char> = code.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < c.len() {
        if c[i].is_alphabetic() || c[i] == '_' {
            let start = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            out.push(Tok::Ident(c[start..i].iter().collect()));
        } else if c[i].is_numeric() {
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            out.push(Tok::Punct('0'));
        } else if c[i] == ':' && c.get(i + 1) == Some(&':') {
            out.push(Tok::Path);
            i += 2;
        } else if c[i].is_whitespace() {
            i += 1;
        } else {
            out.push(Tok::Punct(c[i]));
            i += 1;
        }
    }
    out
}

fn is_ident(t: Option<&Tok>, name: &str) -> bool {
    matches!(t, Some(Tok::Ident(s)) if s == name)
}

/// Index of the token after the group that opens at `open` (`{`, `(` or `[`).
fn after_group(t: &[Tok], open: usize) -> usize {
    let (mut depth, mut k) = (0usize, open);
    while k < t.len() {
        match t[k] {
            Tok::Punct('{' | '(' | '[') => depth += 1,
            Tok::Punct('}' | ')' | ']') => {
                depth -= 1;
                if depth == 0 {
                    return k + 1;
                }
            }
            _ => {}
        }
        k += 1;
    }
    t.len()
}

/// What one Rust file says: the paths it imports, and its `mod` declarations.
#[derive(Debug, Default)]
struct RustFile {
    /// Import paths starting with `crate`, `super` or `self` (segments).
    paths: Vec<Vec<String>>,
    /// Child modules declared with `mod x;`, each with whether it is test-only.
    mods: Vec<(String, bool)>,
}

/// The leaves of the use tree starting at `t[*i]`, each prefixed by `prefix`.
fn use_tree(t: &[Tok], i: &mut usize, prefix: Vec<String>, out: &mut Vec<Vec<String>>) {
    let mut segs = prefix;
    loop {
        match t.get(*i) {
            Some(Tok::Path) => *i += 1,
            Some(Tok::Punct('{')) => {
                *i += 1;
                while *i < t.len() && t[*i] != Tok::Punct('}') {
                    let before = *i;
                    use_tree(t, i, segs.clone(), out);
                    // Past the comma, or past a token no leaf starts with.
                    if t.get(*i) == Some(&Tok::Punct(',')) || *i == before {
                        *i += 1;
                    }
                }
                *i += 1;
                return;
            }
            Some(Tok::Punct('*')) => {
                *i += 1;
                out.push(segs);
                return;
            }
            Some(Tok::Ident(s)) => {
                segs.push(s.clone());
                *i += 1;
                if t.get(*i) == Some(&Tok::Path) {
                    continue;
                }
                if is_ident(t.get(*i), "as") {
                    *i += 2;
                }
                out.push(segs);
                return;
            }
            _ => return,
        }
    }
}

fn read_rust(src: &str) -> RustFile {
    let t = tokens(&strip_rust(src));
    let mut f = RustFile::default();
    let mut i = 0;
    let mut test_attr = false;
    while i < t.len() {
        // `#[cfg(test)]` before the next item.
        if t[i] == Tok::Punct('#') && t.get(i + 1) == Some(&Tok::Punct('[')) {
            let end = after_group(&t, i + 1);
            let attr = t.get(i + 2..end.saturating_sub(1)).unwrap_or(&[]);
            if attr.len() == 4
                && is_ident(attr.first(), "cfg")
                && attr[1] == Tok::Punct('(')
                && is_ident(attr.get(2), "test")
                && attr[3] == Tok::Punct(')')
            {
                test_attr = true;
            }
            i = end;
            continue;
        }
        // Visibility: `pub`, `pub(crate)`, `pub(in path)`.
        let mut public = false;
        let mut k = i;
        if is_ident(t.get(k), "pub") {
            public = true;
            k += 1;
            if t.get(k) == Some(&Tok::Punct('(')) {
                k = after_group(&t, k);
            }
        }
        if is_ident(t.get(k), "mod")
            && let Some(Tok::Ident(name)) = t.get(k + 1)
        {
            match t.get(k + 2) {
                Some(Tok::Punct(';')) => {
                    f.mods.push((name.clone(), test_attr));
                    i = k + 3;
                }
                Some(Tok::Punct('{')) if test_attr => i = after_group(&t, k + 2),
                _ => i = k + 2,
            }
            test_attr = false;
            continue;
        }
        if is_ident(t.get(k), "use") {
            let mut j = k + 1;
            let mut leaves = Vec::new();
            use_tree(&t, &mut j, Vec::new(), &mut leaves);
            while j < t.len() && t[j] != Tok::Punct(';') {
                j += 1;
            }
            if !public && !test_attr {
                f.paths.extend(leaves.into_iter().filter(|p| {
                    matches!(
                        p.first().map(String::as_str),
                        Some("crate" | "super" | "self")
                    )
                }));
            }
            i = j + 1;
            test_attr = false;
            continue;
        }
        if public {
            test_attr = false;
            i = k;
            continue;
        }
        if let Tok::Ident(s) = &t[i]
            && matches!(s.as_str(), "crate" | "super" | "self")
            && t.get(i + 1) == Some(&Tok::Path)
        {
            let mut path = vec![s.clone()];
            let mut j = i + 1;
            while t.get(j) == Some(&Tok::Path) {
                match t.get(j + 1) {
                    Some(Tok::Ident(n)) => path.push(n.clone()),
                    _ => break,
                }
                j += 2;
            }
            f.paths.push(path);
            i = j;
            continue;
        }
        if matches!(t[i], Tok::Punct(';' | '{' | '}')) {
            test_attr = false;
        }
        i += 1;
    }
    f
}

/// The module a path names from module `here`: the longest prefix of its resolution that is a
/// module of `modules`.
fn resolve(
    modules: &BTreeMap<Vec<String>, String>,
    here: &[String],
    path: &[String],
) -> Option<String> {
    let (mut base, rest) = match path.first()?.as_str() {
        "crate" => (Vec::new(), &path[1..]),
        "self" => (here.to_vec(), &path[1..]),
        _ => (here.to_vec(), path),
    };
    let mut rest = rest;
    while rest.first().map(String::as_str) == Some("super") {
        base.pop()?;
        rest = &rest[1..];
    }
    let mut full = base;
    full.extend(rest.iter().filter(|s| *s != "self").cloned());
    (0..=full.len())
        .rev()
        .find_map(|k| modules.get(&full[..k]))
        .cloned()
}

/// The arrows between the files of one crate. `files` maps paths (relative to `src`, `/`-
/// separated) to their text; the crate roots are `lib.rs` and `main.rs`. Nodes are `prefix`
/// joined with the file's path.
fn rust_graph(files: &BTreeMap<String, String>, prefix: &str) -> Graph {
    let mut graph = Graph::new();
    for root in ["lib.rs", "main.rs"] {
        if !files.contains_key(root) {
            continue;
        }
        // Module path → file, following `mod` declarations from the root.
        let mut modules: BTreeMap<Vec<String>, String> = BTreeMap::new();
        let mut read: BTreeMap<String, RustFile> = BTreeMap::new();
        let mut todo = vec![(Vec::<String>::new(), root.to_string())];
        while let Some((module, file)) = todo.pop() {
            let parsed = read_rust(&files[&file]);
            // Children of `a/b.rs` live in `a/b/`, of `a/mod.rs`, `lib.rs`, `main.rs` beside it.
            let dir = match file.rsplit_once('/') {
                _ if module.is_empty() => String::new(),
                Some((d, "mod.rs")) => format!("{d}/"),
                _ => format!("{}/", file.trim_end_matches(".rs")),
            };
            for (name, test_only) in &parsed.mods {
                let one = format!("{dir}{name}.rs");
                let nested = format!("{dir}{name}/mod.rs");
                let child = [one, nested].into_iter().find(|p| files.contains_key(p));
                if let Some(child) = child
                    && !test_only
                    && !child.ends_with("/tests.rs")
                    && child != "tests.rs"
                {
                    let mut m = module.clone();
                    m.push(name.clone());
                    todo.push((m, child));
                }
            }
            modules.insert(module, file.clone());
            read.insert(file, parsed);
        }
        for (module, file) in &modules {
            let node = format!("{prefix}{file}");
            let out = graph.entry(node).or_default();
            for path in &read[file].paths {
                if let Some(target) = resolve(&modules, module, path)
                    && &target != file
                {
                    out.insert(format!("{prefix}{target}"));
                }
            }
        }
    }
    graph
}

// ------------------------------------------------------------------------------------------
// Python

/// The code of `src` without comments, every string literal reduced to `''`.
fn strip_python(src: &str) -> String {
    let c: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    while i < c.len() {
        if c[i] == '#' {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if c[i] == '"' || c[i] == '\'' {
            let q = c[i];
            let triple = c.get(i + 1) == Some(&q) && c.get(i + 2) == Some(&q);
            i += if triple { 3 } else { 1 };
            while i < c.len() {
                if c[i] == '\\' {
                    i += 2;
                } else if c[i] == q
                    && (!triple || (c.get(i + 1) == Some(&q) && c.get(i + 2) == Some(&q)))
                {
                    i += if triple { 3 } else { 1 };
                    break;
                } else if c[i] == '\n' && !triple {
                    break;
                } else {
                    i += 1;
                }
            }
            out.push_str("''");
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

/// The modules of the package (`fov`) that one file imports, by name.
fn python_imports(src: &str) -> BTreeSet<String> {
    let code = strip_python(src);
    // One logical line per statement: parenthesised import lists joined.
    let mut lines: Vec<String> = Vec::new();
    let mut open = 0i32;
    for raw in code.lines() {
        let raw = raw.trim_end_matches('\\');
        if open > 0 {
            let last = lines.last_mut().unwrap();
            last.push(' ');
            last.push_str(raw);
        } else {
            lines.push(raw.to_string());
        }
        open += raw.matches('(').count() as i32 - raw.matches(')').count() as i32;
        open = open.max(0);
    }
    let names = |list: &str| -> Vec<String> {
        list.replace(['(', ')'], " ")
            .split(',')
            .filter_map(|n| n.split_whitespace().next().map(str::to_string))
            .collect()
    };
    let mut out = BTreeSet::new();
    for line in lines {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["from", module, "import", ..] => {
                let list = line.split_once(" import ").map_or("", |p| p.1);
                let module = *module;
                if module == "." || module == "fov" {
                    out.extend(names(list));
                } else if let Some(m) = module
                    .strip_prefix("fov.")
                    .or_else(|| module.strip_prefix('.').filter(|m| !m.starts_with('.')))
                {
                    out.insert(m.split('.').next().unwrap_or(m).to_string());
                }
            }
            ["import", ..] => {
                for n in names(line.trim_start().trim_start_matches("import")) {
                    if let Some(m) = n.strip_prefix("fov.") {
                        out.insert(m.split('.').next().unwrap_or(m).to_string());
                    }
                }
            }
            _ => {}
        }
    }
    out
}

/// The arrows between the files of a package: `files` maps file names (`x.py`) to their text;
/// nodes are `prefix` joined with the name. Arrows out of `__init__.py` are dropped.
fn python_graph(files: &BTreeMap<String, String>, prefix: &str) -> Graph {
    let mut graph = Graph::new();
    for (name, text) in files {
        let out = graph.entry(format!("{prefix}{name}")).or_default();
        if name == "__init__.py" {
            continue;
        }
        for m in python_imports(text) {
            let target = format!("{m}.py");
            if files.contains_key(&target) && &target != name {
                out.insert(format!("{prefix}{target}"));
            }
        }
    }
    graph
}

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
        found.extend(circles(&rust_graph(&files, &format!("crates/{name}/src/"))));
    }
    let package = root.join("python/fov");
    if package.is_dir() {
        let files = read_tree(&package, ".py", false);
        found.extend(circles(&python_graph(&files, "python/fov/")));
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

// ------------------------------------------------------------------------------------------
// The detector on small inputs

fn rust(files: &[(&str, &str)]) -> BTreeSet<Vec<String>> {
    let files = files
        .iter()
        .map(|(p, t)| (p.to_string(), t.to_string()))
        .collect();
    circles(&rust_graph(&files, ""))
}

fn python(files: &[(&str, &str)]) -> BTreeSet<Vec<String>> {
    let files = files
        .iter()
        .map(|(p, t)| (p.to_string(), t.to_string()))
        .collect();
    circles(&python_graph(&files, ""))
}

fn one(files: &[&str]) -> BTreeSet<Vec<String>> {
    BTreeSet::from([files.iter().map(|s| s.to_string()).collect()])
}

#[test]
fn a_two_file_cycle_is_found() {
    let found = rust(&[
        ("lib.rs", "mod a;\nmod b;\n"),
        ("a.rs", "use crate::b::B;\npub struct A;\n"),
        ("b.rs", "pub struct B(crate::a::A);\n"),
    ]);
    assert_eq!(found, one(&["a.rs", "b.rs"]));
}

#[test]
fn grouped_imports_and_super_paths_are_arrows() {
    // a/mod.rs → a/x.rs through a group; a/x.rs → a/mod.rs through super.
    let found = rust(&[
        ("lib.rs", "pub mod a;\n"),
        (
            "a/mod.rs",
            "mod x;\nmod y;\nuse self::{y::Y, x::{X, helper}};\n",
        ),
        (
            "a/x.rs",
            "pub struct X;\npub fn helper() -> super::Error { todo!() }\n",
        ),
        ("a/y.rs", "pub struct Y;\n"),
    ]);
    assert_eq!(found, one(&["a/mod.rs", "a/x.rs"]));
    // super::super from a/b/c.rs is a; a bare path (`b::c::C`) is not an arrow.
    let found = rust(&[
        ("lib.rs", "mod a;\nfn f(_: a::b::c::C) {}\n"),
        (
            "a.rs",
            "pub mod b;\nuse self::b::c::C;\nuse b::c::C as D;\n",
        ),
        ("a/b.rs", "pub mod c;\nuse c::C;\n"),
        (
            "a/b/c.rs",
            "pub struct C;\nfn g() -> super::super::Root { todo!() }\n",
        ),
    ]);
    assert_eq!(found, one(&["a.rs", "a/b/c.rs"]));
}

#[test]
fn a_re_export_is_not_an_arrow() {
    // The same path by `use` makes the circle, by a re-export it does not.
    for (import, circle) in [
        ("use", true),
        ("pub use", false),
        ("pub(crate) use", false),
        ("pub(super) use", false),
    ] {
        let found = rust(&[
            ("lib.rs", "mod a;\nmod b;\n"),
            ("a.rs", &format!("{import} crate::b::B;\npub struct A;\n")),
            ("b.rs", "use crate::a::A;\npub struct B;\n"),
        ]);
        let want = if circle {
            one(&["a.rs", "b.rs"])
        } else {
            BTreeSet::new()
        };
        assert_eq!(found, want, "{import}");
    }
}

#[test]
fn test_modules_comments_and_strings_are_ignored() {
    let found = rust(&[
        ("lib.rs", "mod a;\nmod b;\n#[cfg(test)]\nmod checks;\n"),
        (
            "a.rs",
            "use crate::b::B;\n#[cfg(test)]\nmod tests {\n    use crate::a::A;\n    fn f() { let _ = crate::b::B; }\n}\n",
        ),
        (
            "b.rs",
            "// use crate::a::A;\n/* crate::a::A /* nested */ crate::a::A */\nconst S: &str = \"crate::a::A\";\nconst R: &str = r#\"use crate::a::A;\"#;\nconst C: char = '\\'';\nfn f<'x>(_: &'x str) {}\n#[cfg(test)]\nmod tests;\npub struct B;\n",
        ),
        ("b/tests.rs", "use crate::a::A;\n"),
        ("checks.rs", "use crate::a::A;\nuse crate::b::B;\n"),
        ("tests.rs", "use crate::a::A;\n"),
    ]);
    assert!(found.is_empty(), "{found:?}");
    // Outside the test module the same path is an arrow.
    let found = rust(&[
        ("lib.rs", "mod a;\nmod b;\n"),
        ("a.rs", "use crate::b::B;\n"),
        (
            "b.rs",
            "#[cfg(test)]\nmod tests {}\nfn f() { let _ = crate::a::A; }\npub struct B;\n",
        ),
    ]);
    assert_eq!(found, one(&["a.rs", "b.rs"]));
}

#[test]
fn a_binary_root_has_its_own_module_tree() {
    // main.rs declares `cmd`; cmd's `crate::` is main.rs, not lib.rs.
    let found = rust(&[
        ("lib.rs", "pub mod run;\n"),
        ("run.rs", "pub fn go() {}\n"),
        (
            "main.rs",
            "mod cmd;\nuse cmd::x;\nfn main() { crate::cmd::x(); }\n",
        ),
        ("cmd/mod.rs", "pub fn x() { let _ = crate::main_helper; }\n"),
    ]);
    assert_eq!(found, one(&["cmd/mod.rs", "main.rs"]));
}

#[test]
fn python_imports_of_every_form_are_arrows_except_out_of_init() {
    for (a, b) in [
        ("from .b import f\n", "from .a import g\n"),
        ("from fov.b import f\n", "import fov.a as a\n"),
        (
            "from . import b\n",
            "from fov import (\n    x,\n    a,\n)\n",
        ),
    ] {
        let found = python(&[("a.py", a), ("b.py", b), ("x.py", "")]);
        assert_eq!(found, one(&["a.py", "b.py"]), "{a:?} / {b:?}");
    }
    // __init__.py re-exports everything: not an arrow. Comments and strings are not imports.
    let found = python(&[
        ("__init__.py", "from .a import f\nfrom .b import g\n"),
        ("a.py", "from . import b\n"),
        (
            "b.py",
            "# from .a import f\n\"\"\"\nfrom .a import f\n\"\"\"\nx = 'from .a import f'\n",
        ),
    ]);
    assert!(found.is_empty(), "{found:?}");
}

#[test]
fn every_circle_of_three_files_is_one_component() {
    let found = rust(&[
        ("lib.rs", "mod a;\nmod b;\nmod c;\nmod d;\n"),
        ("a.rs", "use crate::b::B;\n"),
        ("b.rs", "use crate::c::C;\n"),
        ("c.rs", "use crate::a::A;\nuse crate::d::D;\n"),
        ("d.rs", "pub struct D;\n"),
    ]);
    assert_eq!(found, one(&["a.rs", "b.rs", "c.rs"]));
}
