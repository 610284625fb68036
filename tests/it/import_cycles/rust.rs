//! The arrows of a Rust crate: its files' `use` statements and `crate::`/`super::`/`self::`
//! paths, resolved over the module tree of each crate root.

use super::Graph;
use std::collections::BTreeMap;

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
pub(super) fn graph(files: &BTreeMap<String, String>, prefix: &str) -> Graph {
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
