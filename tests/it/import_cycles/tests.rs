//! The detector on small inputs: each arrow form, and each thing that is not an arrow.

use super::{circles, python, rust};
use std::collections::{BTreeMap, BTreeSet};

/// The files as the readers take them: path → text.
fn owned(files: &[(&str, &str)]) -> BTreeMap<String, String> {
    files
        .iter()
        .map(|(p, t)| (p.to_string(), t.to_string()))
        .collect()
}

/// The circles of a crate made of `files` (paths relative to `src`).
fn rust_files(files: &[(&str, &str)]) -> BTreeSet<Vec<String>> {
    circles(&rust::graph(&owned(files), ""))
}

/// The circles of a package made of `files` (file names).
fn python_files(files: &[(&str, &str)]) -> BTreeSet<Vec<String>> {
    circles(&python::graph(&owned(files), ""))
}

fn one(files: &[&str]) -> BTreeSet<Vec<String>> {
    BTreeSet::from([files.iter().map(|s| s.to_string()).collect()])
}

#[test]
fn a_two_file_cycle_is_found() {
    let found = rust_files(&[
        ("lib.rs", "mod a;\nmod b;\n"),
        ("a.rs", "use crate::b::B;\npub struct A;\n"),
        ("b.rs", "pub struct B(crate::a::A);\n"),
    ]);
    assert_eq!(found, one(&["a.rs", "b.rs"]));
}

#[test]
fn grouped_imports_and_super_paths_are_arrows() {
    // a/mod.rs → a/x.rs through a group; a/x.rs → a/mod.rs through super.
    let found = rust_files(&[
        ("lib.rs", "pub mod a;\n"),
        (
            "a/mod.rs",
            "mod x;\nmod y;\nuse self::{y::Y, x::{X, make}};\n",
        ),
        (
            "a/x.rs",
            "pub struct X;\npub fn make() -> super::Error { todo!() }\n",
        ),
        ("a/y.rs", "pub struct Y;\n"),
    ]);
    assert_eq!(found, one(&["a/mod.rs", "a/x.rs"]));
    // super::super from a/b/c.rs is a; a bare path (`b::c::C`) is not an arrow.
    let found = rust_files(&[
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
        let found = rust_files(&[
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
    let found = rust_files(&[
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
    let found = rust_files(&[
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
    let found = rust_files(&[
        ("lib.rs", "pub mod run;\n"),
        ("run.rs", "pub fn go() {}\n"),
        (
            "main.rs",
            "mod cmd;\nuse cmd::x;\nfn main() { crate::cmd::x(); }\n",
        ),
        ("cmd/mod.rs", "pub fn x() { let _ = crate::main_item; }\n"),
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
        let found = python_files(&[("a.py", a), ("b.py", b), ("x.py", "")]);
        assert_eq!(found, one(&["a.py", "b.py"]), "{a:?} / {b:?}");
    }
    // __init__.py re-exports everything: not an arrow. Comments and strings are not imports.
    let found = python_files(&[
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
    let found = rust_files(&[
        ("lib.rs", "mod a;\nmod b;\nmod c;\nmod d;\n"),
        ("a.rs", "use crate::b::B;\n"),
        ("b.rs", "use crate::c::C;\n"),
        ("c.rs", "use crate::a::A;\nuse crate::d::D;\n"),
        ("d.rs", "pub struct D;\n"),
    ]);
    assert_eq!(found, one(&["a.rs", "b.rs", "c.rs"]));
}
