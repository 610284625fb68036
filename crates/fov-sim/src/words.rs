//! Messages in the user's words: the deserializer names Rust types (`u64`, `usize`, `f64`,
//! "string or map"); [`plain`] says what a file may hold instead.

/// The largest value of a `u64` field (a seed, a step count).
const U64_MAX: &str = "18446744073709551615";

/// Rewrites the deserializer's type names in `msg` as what a TOML or JSON file may hold:
/// `invalid value: integer `-5`, expected u64` becomes `expected a whole number from 0 to
/// 18446744073709551615, found -5`, `expected f64` becomes `expected a number`, and so on.
pub fn plain(msg: &str) -> String {
    let mut out = msg.to_string();
    // "invalid value: integer `X`, expected T" and "invalid type: K `X`, expected T":
    // "expected <words>, found X".
    for head in ["invalid value: ", "invalid type: "] {
        if let Some(rest) = out.strip_prefix(head)
            && let Some((found, expected)) = rest.split_once(", expected ")
        {
            // An integer beyond 64 bits is `integer `X` as i128`.
            let found = found
                .trim_start_matches("integer ")
                .trim_start_matches("floating point ")
                .trim_start_matches("string ")
                .trim_end_matches(" as i128")
                .trim_matches('`');
            out = format!("expected {}, found {found}", words(expected));
            return out;
        }
    }
    if let Some((head, list)) = out.split_once(", expected one of ") {
        return format!("{head}, expected {}", one_of(head, list));
    }
    if let Some(i) = out.find("expected ") {
        let (a, b) = out.split_at(i + "expected ".len());
        out = format!("{a}{}", words(b));
    }
    out
}

/// Longest list of names a message spells out in full.
const LIST_CHARS: usize = 60;

/// Most names a shortened list suggests.
const SUGGESTIONS: usize = 3;

/// `one of `a`, `b`` for serde's list of the names a table may hold, kept short: a long list
/// (the 25 top-level fields of a scenario) becomes the number of names and the (at most three)
/// closest to the unknown one in `head` (``unknown field `x` ``).
fn one_of(head: &str, list: &str) -> String {
    // serde_json's position (` at line L column C`) stays at the end.
    let (list, at) = match list.rfind(" at line ") {
        Some(i) => list.split_at(i),
        None => (list, ""),
    };
    if list.len() <= LIST_CHARS {
        return format!("one of {list}{at}");
    }
    let names: Vec<&str> = list.split(", ").map(|n| n.trim_matches('`')).collect();
    let unknown = head
        .rsplit_once(" `")
        .map_or("", |(_, u)| u.trim_end_matches('`'));
    let mut close: Vec<(usize, &str)> = names
        .iter()
        .filter_map(|n| distance_if_close(unknown, n).map(|d| (d, *n)))
        .collect();
    // Closest first; equally close ones in the table's order.
    close.sort_by_key(|(d, _)| *d);
    let close: Vec<String> = close
        .iter()
        .take(SUGGESTIONS)
        .map(|(_, n)| format!("`{n}`"))
        .collect();
    if close.is_empty() {
        format!("one of {} names (none close to it){at}", names.len())
    } else {
        format!(
            "one of {} names, such as {}{at}",
            names.len(),
            close.join(", ")
        )
    }
}

/// The names of `names` close to `unknown` (one holds the other, the shorter having at least 3
/// letters, or their edit distance is at most a third of the longer's letters), closest first
/// (equally close ones in the order of `names`).
pub fn close_names<'a>(unknown: &str, names: &[&'a str]) -> Vec<&'a str> {
    let mut close: Vec<(usize, &str)> = names
        .iter()
        .filter_map(|n| distance_if_close(unknown, n).map(|d| (d, *n)))
        .collect();
    close.sort_by_key(|(d, _)| *d);
    close.into_iter().map(|(_, n)| n).collect()
}

/// The edit distance of two names when they are close: one holds the other (and the shorter
/// has at least 3 letters), or they differ by at most a third of their letters.
fn distance_if_close(a: &str, b: &str) -> Option<usize> {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.iter().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let next = (prev + usize::from(ca != cb))
                .min(row[j] + 1)
                .min(row[j + 1] + 1);
            prev = row[j + 1];
            row[j + 1] = next;
        }
    }
    let d = row[b.len()];
    let (short, long) = if a.len() <= b.len() {
        (&a, &b)
    } else {
        (&b, &a)
    };
    let holds = short.len() >= 3 && long.windows(short.len()).any(|w| w == short.as_slice());
    (holds || d <= long.len() / 3).then_some(d)
}

/// The words for the deserializer's description of an expected type (the rest of the text kept).
fn words(expected: &str) -> String {
    let table: [(&str, String); 12] = [
        ("u64", format!("a whole number from 0 to {U64_MAX}")),
        ("usize", format!("a whole number from 0 to {U64_MAX}")),
        ("u32", "a whole number from 0 to 4294967295".into()),
        ("u16", "a whole number from 0 to 65535".into()),
        ("u8", "a whole number from 0 to 255".into()),
        ("i128", format!("a whole number from 0 to {U64_MAX}")),
        ("i64", "a whole number".into()),
        ("i32", "a whole number".into()),
        ("f64", "a number".into()),
        ("f32", "a number".into()),
        ("a string or map", "a name or a table".into()),
        ("string or map", "a name or a table".into()),
    ];
    for (rust, plain) in &table {
        if let Some(rest) = expected.strip_prefix(rust)
            && !rest.starts_with(|c: char| c.is_alphanumeric() || c == '_')
        {
            return format!("{plain}{rest}");
        }
    }
    expected.to_string()
}

#[cfg(test)]
mod tests {
    use super::plain;

    #[test]
    fn rust_type_names_become_what_a_file_may_hold() {
        assert_eq!(
            plain("invalid value: integer `-5`, expected u64"),
            "expected a whole number from 0 to 18446744073709551615, found -5"
        );
        assert_eq!(
            plain("invalid value: integer `-1`, expected usize"),
            "expected a whole number from 0 to 18446744073709551615, found -1"
        );
        assert_eq!(
            plain("invalid type: string \"x\", expected f64"),
            "expected a number, found \"x\""
        );
        assert_eq!(
            plain("invalid type: floating point `1.5`, expected u64"),
            "expected a whole number from 0 to 18446744073709551615, found 1.5"
        );
        assert_eq!(
            plain("data did not match: expected string or map"),
            "data did not match: expected a name or a table"
        );
        // Other messages are kept.
        assert_eq!(
            plain("unknown field `x`, expected one of `a`, `b`"),
            "unknown field `x`, expected one of `a`, `b`"
        );
        assert_eq!(
            plain("invalid type: integer `18446744073709551616` as i128, expected a sequence"),
            "expected a sequence, found 18446744073709551616"
        );
        // A long list of names becomes those close to the unknown one.
        let fields = "`name`, `description`, `dt_s`, `t_final_s`, `steps`, `max_steps`, \
                      `integrator`, `fov`, `potentials`, `control`, `robots`, `formation`, \
                      `monitor`, `threads`, `kernel`, `edges`";
        assert_eq!(
            plain(&format!("unknown field `step`, expected one of {fields}")),
            "unknown field `step`, expected one of 16 names, such as `steps`, `max_steps`"
        );
        assert_eq!(
            plain(&format!(
                "unknown field `robot_s`, expected one of {fields}"
            )),
            "unknown field `robot_s`, expected one of 16 names, such as `robots`"
        );
        assert_eq!(
            plain(&format!("unknown field `zzz`, expected one of {fields}")),
            "unknown field `zzz`, expected one of 16 names (none close to it)"
        );
        // A letter is close to no name; a long name to at most three.
        assert_eq!(
            plain(&format!("unknown field `s`, expected one of {fields}")),
            "unknown field `s`, expected one of 16 names (none close to it)"
        );
        assert_eq!(
            plain(&format!(
                "unknown field `stepsteps_t_final_s`, expected one of {fields}"
            )),
            "unknown field `stepsteps_t_final_s`, expected one of 16 names, such as `t_final_s`, `steps`"
        );
        assert_eq!(
            plain(&format!(
                "unknown field `zzz`, expected one of {fields} at line 1 column 9"
            )),
            "unknown field `zzz`, expected one of 16 names (none close to it) at line 1 column 9"
        );
        assert_eq!(
            plain("missing field `spacing_m`"),
            "missing field `spacing_m`"
        );
    }
}
