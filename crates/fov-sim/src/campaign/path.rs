//! Field paths (`faults[0].slope_per_s`): parsing, printing and setting in a JSON value.

use serde_json::Value;
use std::fmt::Write as _;

/// One step of a field path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) enum Seg {
    /// A table key.
    Key(String),
    /// A list index (0-based).
    Index(usize),
}

/// Parses a field path; the error says what was expected and what was found.
pub(super) fn parse_path(path: &str) -> Result<Vec<Seg>, String> {
    let bad = |why: &str| {
        format!("expected a field path like `faults[0].slope_per_s`, found `{path}` ({why})")
    };
    let b = path.as_bytes();
    let mut segs = Vec::new();
    let mut k = 0;
    let ident = |k: &mut usize| -> Option<String> {
        let start = *k;
        while *k < b.len() && (b[*k].is_ascii_alphanumeric() || b[*k] == b'_') {
            *k += 1;
        }
        (*k > start && !b[start].is_ascii_digit()).then(|| path[start..*k].to_string())
    };
    segs.push(Seg::Key(
        ident(&mut k).ok_or_else(|| bad("it must start with a field name"))?,
    ));
    while k < b.len() {
        match b[k] {
            b'.' => {
                k += 1;
                segs.push(Seg::Key(
                    ident(&mut k).ok_or_else(|| bad("a field name must follow `.`"))?,
                ));
            }
            b'[' => {
                k += 1;
                let start = k;
                while k < b.len() && b[k].is_ascii_digit() {
                    k += 1;
                }
                if k == start || k >= b.len() || b[k] != b']' {
                    return Err(bad("`[` must be followed by an index and `]`"));
                }
                let idx = path[start..k].parse().map_err(|_| bad("index too large"))?;
                k += 1;
                segs.push(Seg::Index(idx));
            }
            _ => return Err(bad("unexpected character")),
        }
    }
    Ok(segs)
}

/// The text of a (partial) path.
pub(super) fn path_text(segs: &[Seg]) -> String {
    let mut s = String::new();
    for (k, seg) in segs.iter().enumerate() {
        match seg {
            Seg::Key(name) if k == 0 => s.push_str(name),
            Seg::Key(name) => {
                s.push('.');
                s.push_str(name);
            }
            Seg::Index(i) => {
                let _ = write!(s, "[{i}]");
            }
        }
    }
    s
}

/// Sets `segs` in `root` to `new`. Missing tables are created and a missing last key added; list
/// indices must exist.
pub(super) fn set_path(root: &mut Value, segs: &[Seg], new: Value) -> Result<(), String> {
    let mut cur = root;
    for (k, seg) in segs.iter().enumerate() {
        let last = k + 1 == segs.len();
        let here = path_text(&segs[..k]);
        match seg {
            Seg::Key(name) => {
                let Value::Object(obj) = cur else {
                    return Err(format!("`{here}` is not a table"));
                };
                if last {
                    obj.insert(name.clone(), new);
                    return Ok(());
                }
                let missing = obj.get(name).is_none_or(Value::is_null);
                if missing {
                    if matches!(segs[k + 1], Seg::Index(_)) {
                        return Err(format!(
                            "the base scenario has no `{}` list",
                            path_text(&segs[..=k])
                        ));
                    }
                    obj.insert(name.clone(), Value::Object(serde_json::Map::new()));
                }
                cur = obj.get_mut(name).expect("present");
            }
            Seg::Index(i) => {
                let Value::Array(arr) = cur else {
                    return Err(format!("`{here}` is not a list"));
                };
                let len = arr.len();
                let Some(slot) = arr.get_mut(*i) else {
                    return Err(format!(
                        "`{here}` has {len} entr{} in the base scenario, so index {i} does not exist",
                        if len == 1 { "y" } else { "ies" }
                    ));
                };
                if last {
                    *slot = new;
                    return Ok(());
                }
                cur = slot;
            }
        }
    }
    Ok(())
}

/// Removes the field `segs` names from `root`. A field (or a table on the way) that is absent
/// or null is left as it is; a list index on the way must exist, and the last step must be a
/// table key (list entries are not removed: set the list instead).
pub(super) fn remove_path(root: &mut Value, segs: &[Seg]) -> Result<(), String> {
    let mut cur = root;
    for (k, seg) in segs.iter().enumerate() {
        let last = k + 1 == segs.len();
        let here = path_text(&segs[..k]);
        match seg {
            Seg::Key(name) => {
                let Value::Object(obj) = cur else {
                    return Err(format!("`{here}` is not a table"));
                };
                if last {
                    obj.remove(name);
                    return Ok(());
                }
                match obj.get_mut(name) {
                    None | Some(Value::Null) => return Ok(()),
                    Some(next) => cur = next,
                }
            }
            Seg::Index(i) => {
                if last {
                    return Err(format!(
                        "`{}` is a list entry: only table fields can be removed (set the list `{here}` instead)",
                        path_text(segs)
                    ));
                }
                let Value::Array(arr) = cur else {
                    return Err(format!("`{here}` is not a list"));
                };
                let len = arr.len();
                let Some(slot) = arr.get_mut(*i) else {
                    return Err(format!(
                        "`{here}` has {len} entr{} in the base scenario, so index {i} does not exist",
                        if len == 1 { "y" } else { "ies" }
                    ));
                };
                cur = slot;
            }
        }
    }
    Ok(())
}

/// Whether `a` is `b` or a field inside it.
pub(super) fn within(a: &[Seg], b: &[Seg]) -> bool {
    a.len() >= b.len() && a[..b.len()] == *b
}

/// A JSON number (null for a non-finite value).
pub(super) fn number(x: f64) -> Value {
    serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn paths_parse_print_and_reject_malformed_text() {
        let p = parse_path("robots[2].position_m[1]").unwrap();
        assert_eq!(
            p,
            vec![
                Seg::Key("robots".into()),
                Seg::Index(2),
                Seg::Key("position_m".into()),
                Seg::Index(1)
            ]
        );
        assert_eq!(path_text(&p), "robots[2].position_m[1]");
        for bad in ["", "faults[0].", "[0]", "a[", "a[x]", "a-b", "1a"] {
            let e = parse_path(bad).unwrap_err();
            assert!(e.contains(&format!("found `{bad}`")), "{e}");
        }
    }

    #[test]
    fn setting_creates_tables_but_not_list_entries() {
        let mut v = json!({"faults": [{"a": 1}], "control": {"k_p": 1.0}});
        set_path(&mut v, &parse_path("observer.f").unwrap(), json!(3.0)).unwrap();
        assert_eq!(v["observer"]["f"], json!(3.0));
        set_path(&mut v, &parse_path("faults[0].a").unwrap(), json!(2)).unwrap();
        assert_eq!(v["faults"][0]["a"], json!(2));
        let e = set_path(&mut v, &parse_path("faults[3].a").unwrap(), json!(2)).unwrap_err();
        assert!(e.contains("1 entry") && e.contains("index 3"), "{e}");
        let e = set_path(&mut v, &parse_path("leaders[0].x").unwrap(), json!(2)).unwrap_err();
        assert!(e.contains("no `leaders` list"), "{e}");
        let e = set_path(&mut v, &parse_path("control.k_p.x").unwrap(), json!(2)).unwrap_err();
        assert!(e.contains("`control.k_p` is not a table"), "{e}");
        assert_eq!(number(f64::NAN), Value::Null);
    }

    #[test]
    fn removing_drops_fields_leaves_absent_ones_and_refuses_list_entries() {
        let mut v = json!({"faults": [{"a": 1, "b": 2}], "observer": {"f": 2.0}, "x": null});
        remove_path(&mut v, &parse_path("observer").unwrap()).unwrap();
        assert!(v.get("observer").is_none());
        remove_path(&mut v, &parse_path("faults[0].b").unwrap()).unwrap();
        assert_eq!(v["faults"][0], json!({"a": 1}));
        // Absent fields and tables: nothing to do.
        remove_path(&mut v, &parse_path("observer.f").unwrap()).unwrap();
        remove_path(&mut v, &parse_path("x.y").unwrap()).unwrap();
        remove_path(&mut v, &parse_path("nothing").unwrap()).unwrap();
        let e = remove_path(&mut v, &parse_path("faults[0]").unwrap()).unwrap_err();
        assert!(
            e.contains("list entry") && e.contains("set the list `faults`"),
            "{e}"
        );
        let e = remove_path(&mut v, &parse_path("faults[2].a").unwrap()).unwrap_err();
        assert!(e.contains("index 2"), "{e}");
        let e = remove_path(&mut v, &parse_path("faults[0].a.z").unwrap()).unwrap_err();
        assert!(e.contains("`faults[0].a` is not a table"), "{e}");
        let (a, b) = (
            parse_path("faults[0].a").unwrap(),
            parse_path("faults").unwrap(),
        );
        assert!(within(&a, &b) && within(&b, &b) && !within(&b, &a));
    }
}
