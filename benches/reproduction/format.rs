//! How the generated tables write numbers: a typographic minus, `0` for an exact zero, `—` for
//! a value that was not measured.

use serde_json::Value;

/// `text` with a leading `-` written as the minus sign `−`.
pub fn minus(text: String) -> String {
    match text.strip_prefix('-') {
        Some(rest) => format!("−{rest}"),
        None => text,
    }
}

/// `v` with `decimals` digits after the point; `—` when it is not finite.
pub fn fixed(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        minus(format!("{v:.decimals$}"))
    } else {
        "—".into()
    }
}

/// `0` for an exact zero, otherwise [`fixed`].
pub fn fixed_or_zero(v: f64, decimals: usize) -> String {
    if v == 0.0 {
        "0".into()
    } else {
        fixed(v, decimals)
    }
}

/// `v` with 4 significant digits (`1.563`, `0.05000`, `20.00`), `—` when not finite.
pub fn sig4(v: f64) -> String {
    if !v.is_finite() {
        return "—".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let magnitude = v.abs().log10().floor() as i32;
    let decimals = (3 - magnitude).max(0) as usize;
    fixed(v, decimals)
}

/// A small positive or negative number: `0` for an exact zero, one digit of mantissa in
/// exponent form below 0.01 (`7.0e-7`), three decimals above.
pub fn small(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if !v.is_finite() {
        "—".into()
    } else if v.abs() < 0.01 {
        minus(format!("{v:.1e}"))
    } else {
        fixed(v, 3)
    }
}

/// A field of a JSON object as a number (`null` and a missing field are NaN).
pub fn num(v: &Value, key: &str) -> f64 {
    v.get(key).and_then(Value::as_f64).unwrap_or(f64::NAN)
}

/// A field of a JSON object as a count.
pub fn count(v: &Value, key: &str) -> Result<u64, String> {
    v.get(key)
        .and_then(Value::as_u64)
        .ok_or_else(|| format!("field `{key}`: expected a count, found {:?}", v.get(key)))
}

/// A field of a JSON object as text.
pub fn text<'a>(v: &'a Value, key: &str) -> Result<&'a str, String> {
    v.get(key)
        .and_then(Value::as_str)
        .ok_or_else(|| format!("field `{key}`: expected text, found {:?}", v.get(key)))
}

/// A Markdown table: the header row, its rule and one line per row.
pub fn table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut out = format!("| {} |\n", header.join(" | "));
    out.push_str(&format!("|{}\n", "---|".repeat(header.len())));
    for r in rows {
        out.push_str(&format!("| {} |\n", r.join(" | ")));
    }
    out
}
