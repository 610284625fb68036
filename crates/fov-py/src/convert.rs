//! Scenarios between Python dicts and TOML, without JSON in between (JSON cannot carry NaN or
//! infinities, so a non-finite value edited from Python used to fail with a JSON parser position
//! instead of the scenario field).

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// `parent.key` (or `key` at the top).
fn child(parent: &str, key: &str) -> String {
    if parent.is_empty() {
        key.to_string()
    } else {
        format!("{parent}.{key}")
    }
}

fn found(obj: &Bound<'_, PyAny>) -> String {
    let type_name = obj
        .get_type()
        .name()
        .map_or_else(|_| "?".to_string(), |n| n.to_string());
    match obj.repr() {
        Ok(r) => {
            let r = r.to_string();
            if r.chars().count() > 60 {
                format!("a {type_name}")
            } else {
                format!("{r} (a {type_name})")
            }
        }
        Err(_) => format!("a {type_name}"),
    }
}

fn field_error(path: &str, expected: &str, found: impl std::fmt::Display) -> String {
    format!("field `{path}`: expected {expected}, found {found}")
}

/// A Python string as UTF-8, or an error naming `what` when it holds lone surrogates.
pub fn utf8(s: &Bound<'_, PyString>, what: &str) -> Result<String, String> {
    s.to_str().map(str::to_string).map_err(|_| {
        format!(
            "{what}: not UTF-8 text (the string holds lone surrogates, e.g. from undecodable bytes)"
        )
    })
}

/// Deepest nesting of lists and tables [`to_toml`] converts (a scenario needs 4; a list that
/// contains itself would otherwise recurse until the stack overflows).
pub const MAX_DEPTH: usize = 32;

/// The TOML value of a Python object at `path`; `None` for Python's `None` (an absent field).
/// Errors name the field: "field `robots[2].position_m[0]`: expected ..., found ...".
pub fn to_toml(obj: &Bound<'_, PyAny>, path: &str) -> Result<Option<toml::Value>, String> {
    to_toml_at(obj, path, 0)
}

fn to_toml_at(
    obj: &Bound<'_, PyAny>,
    path: &str,
    depth: usize,
) -> Result<Option<toml::Value>, String> {
    if depth > MAX_DEPTH {
        return Err(field_error(
            path,
            &format!("at most {MAX_DEPTH} levels of nested lists and dicts"),
            "deeper nesting (or a list or dict that contains itself)",
        ));
    }
    if obj.is_none() {
        return Ok(None);
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(Some(toml::Value::Boolean(obj.is_truthy().unwrap_or(false))));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return utf8(s, &format!("field `{path}`")).map(|s| Some(toml::Value::String(s)));
    }
    if obj.is_instance_of::<PyInt>() {
        return match obj.extract::<i64>() {
            Ok(v) => Ok(Some(toml::Value::Integer(v))),
            Err(_) => Err(field_error(
                path,
                "an integer between -2^63 and 2^63 - 1",
                found(obj),
            )),
        };
    }
    if obj.is_instance_of::<PyFloat>() {
        let v = obj
            .extract::<f64>()
            .map_err(|_| field_error(path, "a number", found(obj)))?;
        return Ok(Some(toml::Value::Float(v)));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut table = toml::Table::new();
        for (k, v) in d.iter() {
            let key = match k.cast::<PyString>() {
                Ok(s) => utf8(s, &format!("a key of `{path}`"))?,
                Err(_) => {
                    return Err(field_error(
                        if path.is_empty() { "<top level>" } else { path },
                        "string keys",
                        format!("the key {}", found(&k)),
                    ));
                }
            };
            let p = child(path, &key);
            if let Some(value) = to_toml_at(&v, &p, depth + 1)? {
                table.insert(key, value);
            }
        }
        return Ok(Some(toml::Value::Table(table)));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for (k, item) in obj.try_iter().map_err(|e| e.to_string())?.enumerate() {
            let item = item.map_err(|e| e.to_string())?;
            let p = format!("{path}[{k}]");
            match to_toml_at(&item, &p, depth + 1)? {
                Some(v) => items.push(v),
                None => return Err(field_error(&p, "a value", "None")),
            }
        }
        return Ok(Some(toml::Value::Array(items)));
    }
    // numpy arrays and scalars: their Python equivalents.
    if let Ok(tolist) = obj.getattr("tolist")
        && let Ok(plain) = tolist.call0()
        && !plain.is(obj)
    {
        return to_toml_at(&plain, path, depth + 1);
    }
    Err(field_error(
        path,
        "a number, a string, a bool, a list or a dict",
        found(obj),
    ))
}

/// A TOML value as plain Python objects (dicts, lists, str, int, float, bool).
pub fn to_python<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => PyString::new(py, s).into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => PyFloat::new(py, *f).into_any(),
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Datetime(d) => PyString::new(py, &d.to_string()).into_any(),
        toml::Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(to_python(py, item)?)?;
            }
            list.into_any()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, item) in t {
                d.set_item(k, to_python(py, item)?)?;
            }
            d.into_any()
        }
    })
}
