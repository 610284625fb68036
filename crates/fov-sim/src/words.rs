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
            let found = found
                .trim_start_matches("integer ")
                .trim_start_matches("floating point ")
                .trim_start_matches("string ")
                .trim_matches('`');
            out = format!("expected {}, found {found}", words(expected));
            return out;
        }
    }
    if let Some(i) = out.find("expected ") {
        let (a, b) = out.split_at(i + "expected ".len());
        out = format!("{a}{}", words(b));
    }
    out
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
            plain("missing field `spacing_m`"),
            "missing field `spacing_m`"
        );
    }
}
