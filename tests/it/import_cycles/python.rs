//! The arrows of a Python package: its files' imports of one another.

use super::Graph;
use std::collections::{BTreeMap, BTreeSet};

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
pub(super) fn graph(files: &BTreeMap<String, String>, prefix: &str) -> Graph {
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
