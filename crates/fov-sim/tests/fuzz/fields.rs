//! Field paths in a parsed document

use toml::Value;

#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Seg {
    Key(String),
    Index(usize),
}

/// `faults[1].amplitude` → [Key(faults), Index(1), Key(amplitude)]; `.` is the root.
pub(crate) fn parse_field_path(p: &str) -> Option<Vec<Seg>> {
    if p == "." {
        return Some(Vec::new());
    }
    let mut segs = Vec::new();
    for part in p.split('.') {
        let (key, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if key.is_empty() {
            return None;
        }
        segs.push(Seg::Key(key.to_string()));
        while let Some(r) = rest.strip_prefix('[') {
            let end = r.find(']')?;
            segs.push(Seg::Index(r[..end].parse().ok()?));
            rest = &r[end + 1..];
        }
        if !rest.is_empty() {
            return None;
        }
    }
    Some(segs)
}

pub(crate) fn resolve<'a>(doc: &'a Value, segs: &[Seg]) -> Option<&'a Value> {
    let mut cur = doc;
    for s in segs {
        cur = match (s, cur) {
            (Seg::Key(k), Value::Table(t)) => t.get(k)?,
            (Seg::Index(i), Value::Array(a)) => a.get(*i)?,
            _ => return None,
        };
    }
    Some(cur)
}

/// Whether `path` names a value of `doc`, or (with `allow_absent`) an absent key of a table
/// that exists (a field required by another one's value, reported as found "nothing").
pub(crate) fn path_in_doc(doc: &Value, path: &str, allow_absent: bool) -> bool {
    let Some(segs) = parse_field_path(path) else {
        return false;
    };
    if resolve(doc, &segs).is_some() {
        return true;
    }
    allow_absent
        && matches!(segs.last(), Some(Seg::Key(_)))
        && matches!(resolve(doc, &segs[..segs.len() - 1]), Some(Value::Table(_)))
}

/// The path of a parse error's leading ``field `path`: `` (serde's location of the error).
pub(crate) fn leading_field(message: &str) -> Option<&str> {
    let rest = message.strip_prefix("field `")?;
    let end = rest.find("`: ")?;
    Some(&rest[..end])
}

pub(crate) fn names_a_line(message: &str) -> bool {
    message.contains("line ")
}
