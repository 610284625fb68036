//! Arguments that are either TOML text or the path of a `.toml` file (a scenario, a campaign
//! spec): a `str`, UTF-8 `bytes` or a path-like.

use crate::args::repr;
use crate::errors::{Kind, error};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes, PyMemoryView, PyString};

/// The bytes as text, or `place: not UTF-8 text (byte 0x89 at offset 0)`.
fn not_utf8(bytes: &[u8], place: &str) -> Result<String, String> {
    match std::str::from_utf8(bytes) {
        Ok(s) => Ok(s.to_string()),
        Err(e) => {
            let at = e.valid_up_to();
            Err(format!(
                "{place}: not UTF-8 text (byte {:#04x} at offset {at})",
                bytes[at]
            ))
        }
    }
}

/// The argument as a Python string: path-likes through `os.fspath`, bytes decoded as UTF-8.
fn as_text<'py>(source: &Bound<'py, PyAny>, what: &str) -> Result<Bound<'py, PyString>, String> {
    let py = source.py();
    let is_bytes = source.is_instance_of::<PyBytes>()
        || source.is_instance_of::<PyByteArray>()
        || source.is_instance_of::<PyMemoryView>();
    let raw = if is_bytes {
        source.clone()
    } else {
        let path = py
            .import("os")
            .and_then(|os| os.call_method1("fspath", (source,)))
            .map_err(|_| {
                format!(
                    "{what}: expected TOML text, a path or UTF-8 bytes, found {}",
                    repr(source)
                )
            })?;
        match path.cast_into::<PyString>() {
            Ok(s) => return Ok(s),
            // A path-like of bytes.
            Err(e) => e.into_inner(),
        }
    };
    let bytes: Vec<u8> = py
        .get_type::<PyBytes>()
        .call1((raw,))
        .and_then(|b| b.extract())
        .map_err(|e| e.to_string())?;
    not_utf8(&bytes, &format!("<bytes>: cannot read the {what}"))
        .map(|text| PyString::new(py, &text))
}

/// `(text, path)`: the TOML text of `source` and the path of the file it was read from, or
/// `None` when `source` is the text itself. A single line that ends in `.toml` or names an
/// existing file is a path. Read errors and text that is not UTF-8 raise `fov.ScenarioError`
/// for `what = "scenario"`, else `fov.FovError`, naming the file.
#[pyfunction]
pub fn read_source<'py>(
    source: &Bound<'py, PyAny>,
    what: &str,
) -> PyResult<(Bound<'py, PyString>, Option<String>)> {
    let kind = if what == "scenario" {
        Kind::Scenario
    } else {
        Kind::Fov
    };
    let text = as_text(source, what).map_err(|e| error(kind, e))?;
    // Lossy only for the look at its shape: the text itself goes on as given.
    let shown = text.to_string_lossy().to_string();
    let path = std::path::Path::new(&shown);
    if shown.contains('\n') || !(shown.ends_with(".toml") || path.exists()) {
        return Ok((text, None));
    }
    let bytes = std::fs::read(path)
        .map_err(|e| error(kind, format!("{shown}: cannot read the {what} file: {e}")))?;
    let body = not_utf8(&bytes, &format!("{shown}: cannot read the {what} file"))
        .map_err(|e| error(kind, e))?;
    Ok((PyString::new(source.py(), &body), Some(shown)))
}
