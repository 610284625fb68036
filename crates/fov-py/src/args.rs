//! Python arguments as typed values, checked once, here.
//!
//! Each kind of argument is a type that implements `FromPyObject`: a finite real number that
//! refuses bools, complex numbers and strings ([`Finite`], [`NonNegative`], [`Positive`],
//! [`Number`]), a bounded integer that names its range ([`Int`]), a flag that takes only bools
//! ([`Flag`]), a fixed number of finite numbers ([`Vector`]), a robot number ([`RobotNumber`],
//! checked against the number of robots n by [`robot`]) and an edge `(i, j)` ([`EdgePair`]).
//! A conversion that fails is a [`Refused`]: what was expected, what was found (as Python
//! prints it) and where inside the argument (`[1]`); [`Refused::named`] makes it the `fov`
//! exception of the call, prefixed with the argument's name:
//! `velocity[1]: expected a finite number, found nan`.
//!
//! pyo3 cannot name an argument whose conversion failed with anything but a `TypeError`, so the
//! entry points take such arguments as `&Bound<PyAny>` and convert them with [`arg`].

use crate::errors::{Kind, error};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyFloat, PyInt, PyString, PyTuple};
use pyo3::{Borrowed, FromPyObject};

/// The largest integer argument by default, 2**63 - 1 (the native side counts in 64 bits).
pub const INT_MAX: u64 = i64::MAX as u64;

/// A Python argument that does not convert.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refused {
    /// Where inside the argument (`[1]`, `[0][1]`); empty for the argument itself.
    pub at: String,
    /// What was expected, e.g. `a finite number > 0`.
    pub expected: String,
    /// What was found, as Python shows it (`nan`, `'x'`, `True`).
    pub found: String,
}

impl Refused {
    /// A refusal of the argument itself.
    pub fn new(expected: impl Into<String>, found: impl Into<String>) -> Self {
        Self {
            at: String::new(),
            expected: expected.into(),
            found: found.into(),
        }
    }

    /// The same refusal with `expected` replaced when it is about the whole argument (an entry
    /// keeps its own expectation).
    #[must_use]
    pub fn expecting(mut self, expected: impl Into<String>) -> Self {
        if self.at.is_empty() {
            self.expected = expected.into();
        }
        self
    }

    /// The refusal of entry `index` of the argument.
    #[must_use]
    pub fn inside(mut self, index: usize) -> Self {
        self.at = format!("[{index}]{}", self.at);
        self
    }

    /// The message `name[at]: expected ..., found ...`.
    pub fn message(&self, name: &str) -> String {
        format!(
            "{name}{}: expected {}, found {}",
            self.at, self.expected, self.found
        )
    }

    /// The same refusal saying that `None` is accepted too, when it is about the whole argument
    /// (for a caller that takes `None` itself).
    #[must_use]
    pub fn or_none(self, or_none: bool) -> Self {
        if or_none && self.at.is_empty() {
            let expected = format!("None or {}", self.expected);
            self.expecting(expected)
        } else {
            self
        }
    }

    /// The exception of class `kind` naming the argument `name`.
    pub fn named(&self, kind: Kind, name: &str) -> PyErr {
        error(kind, self.message(name))
    }
}

impl From<Refused> for PyErr {
    fn from(r: Refused) -> PyErr {
        error(Kind::Fov, r.message("argument"))
    }
}

/// `obj` converted to `T`, or `fov.FovError` naming the argument `name`.
pub fn arg<'a, 'py, T>(obj: &'a Bound<'py, PyAny>, name: &str) -> PyResult<T>
where
    T: FromPyObject<'a, 'py, Error = Refused>,
{
    obj.extract::<T>().map_err(|r| r.named(Kind::Fov, name))
}

/// `obj` converted to `T`, or `fov.FovError` naming `name` with the whole-argument expectation
/// `expected` (e.g. `[dx, dy] (2 finite numbers)` instead of `2 finite numbers`).
pub fn arg_expecting<'a, 'py, T>(
    obj: &'a Bound<'py, PyAny>,
    name: &str,
    expected: &str,
) -> PyResult<T>
where
    T: FromPyObject<'a, 'py, Error = Refused>,
{
    obj.extract::<T>()
        .map_err(|r| r.expecting(expected).named(Kind::Fov, name))
}

/// `None` for Python's `None`, else `obj` converted as by [`arg`].
pub fn optional<'a, 'py, T>(obj: Option<&'a Bound<'py, PyAny>>, name: &str) -> PyResult<Option<T>>
where
    T: FromPyObject<'a, 'py, Error = Refused>,
{
    match obj {
        Some(o) if !o.is_none() => arg(o, name).map(Some),
        _ => Ok(None),
    }
}

/// `repr(obj)`, or `a TYPE` when its `__repr__` fails.
pub fn repr(obj: &Bound<'_, PyAny>) -> String {
    match obj.repr() {
        Ok(r) => r.to_string(),
        Err(_) => format!("a {}", type_name(obj)),
    }
}

/// The name of `obj`'s type (`list`, `float`).
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map_or_else(|_| "?".to_string(), |n| n.to_string())
}

/// A float as Python prints it (`nan`, `-inf`, `1e+20`, `-1.0`).
pub fn float_text(py: Python<'_>, v: f64) -> String {
    PyFloat::new(py, v)
        .repr()
        .map_or_else(|_| v.to_string(), |r| r.to_string())
}

/// Python's bool or numpy's (`numpy.bool`, named `numpy.bool_` before numpy 2).
pub fn is_bool(obj: &Bound<'_, PyAny>) -> bool {
    if obj.is_instance_of::<PyBool>() {
        return true;
    }
    obj.get_type()
        .fully_qualified_name()
        .is_ok_and(|n| n == "numpy.bool" || n == "numpy.bool_")
}

/// Text or bytes, which are sequences but never a vector of numbers or a pair of robots.
pub fn is_text(obj: &Bound<'_, PyAny>) -> bool {
    obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBytes>()
}

/// A real number as a float, whatever its range: an `int`, a `float` or any `numbers.Real`
/// (numpy scalars), never a bool, a complex number or a string. `expected` is the refusal's
/// expectation.
fn real(obj: &Bound<'_, PyAny>, expected: &str) -> Result<f64, Refused> {
    if let Ok(f) = obj.cast::<PyFloat>() {
        return Ok(f.value());
    }
    let refused = || Refused::new(expected, repr(obj));
    if is_bool(obj) {
        return Err(refused());
    }
    let py = obj.py();
    let is_real = obj.is_instance_of::<PyInt>()
        || py
            .import("numbers")
            .and_then(|m| m.getattr("Real"))
            .and_then(|real| obj.is_instance(&real))
            .unwrap_or(false);
    if !is_real {
        return Err(refused());
    }
    match py.get_type::<PyFloat>().call1((obj,)) {
        Ok(f) => f.extract::<f64>().map_err(|_| refused()),
        Err(e) if e.is_instance_of::<pyo3::exceptions::PyOverflowError>(py) => {
            Err(Refused::new(expected, "an integer too large for a float"))
        }
        Err(_) => Err(refused()),
    }
}

/// A real number in the range `admits`, refused as `expected` (with the float as Python prints
/// it when only its value is wrong).
fn real_in(
    obj: &Bound<'_, PyAny>,
    expected: &str,
    admits: impl Fn(f64) -> bool,
) -> Result<f64, Refused> {
    let v = real(obj, expected)?;
    if admits(v) {
        Ok(v)
    } else {
        Err(Refused::new(expected, float_text(obj.py(), v)))
    }
}

macro_rules! real_kind {
    ($(#[$doc:meta])* $name:ident, $expected:expr, $admits:expr) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct $name(pub f64);

        impl $name {
            /// What the argument must be, as the refusal says it.
            pub const EXPECTED: &'static str = $expected;
        }

        impl<'a, 'py> FromPyObject<'a, 'py> for $name {
            type Error = Refused;

            fn extract(obj: Borrowed<'a, 'py, PyAny>) -> Result<Self, Refused> {
                real_in(&obj, Self::EXPECTED, $admits).map(Self)
            }
        }
    };
}

real_kind!(
    /// Any real number, NaN and infinities included (for values the native side checks).
    Number,
    "a number",
    |_| true
);
real_kind!(
    /// A finite real number.
    Finite,
    "a finite number",
    f64::is_finite
);
real_kind!(
    /// A finite real number >= 0.
    NonNegative,
    "a finite number >= 0",
    |v: f64| v.is_finite() && v >= 0.0
);
real_kind!(
    /// A finite real number > 0.
    Positive,
    "a finite number > 0",
    |v: f64| v.is_finite() && v > 0.0
);

/// A Python integer (an `int` or anything with `__index__`, numpy integers included; never a
/// bool or a float): its value, clamped to the i128 range, and its decimal text.
pub fn integer(obj: &Bound<'_, PyAny>) -> Option<(i128, String)> {
    if is_bool(obj) {
        return None;
    }
    let py = obj.py();
    let int = if obj.is_instance_of::<PyInt>() {
        obj.clone()
    } else {
        py.import("operator")
            .and_then(|m| m.getattr("index"))
            .and_then(|index| index.call1((obj,)))
            .ok()?
    };
    let text = int.str().ok()?.to_string();
    let value = match (int.extract::<i64>(), int.extract::<u64>()) {
        (Ok(v), _) => i128::from(v),
        (_, Ok(v)) => i128::from(v),
        // Beyond 64 bits: only the side matters for a range check.
        _ if text.starts_with('-') => i128::MIN,
        _ => i128::MAX,
    };
    Some((value, text))
}

/// The largest value of an integer range as written in a message: `2**63 - 1` and `2**64 - 1`
/// for the native limits, else the number.
fn most_text(most: u64) -> String {
    match most {
        INT_MAX => "2**63 - 1".to_string(),
        u64::MAX => "2**64 - 1".to_string(),
        m => m.to_string(),
    }
}

/// An integer between `least` and `most`. Below the range (and for what is not an integer) the
/// refusal says `an integer >= least` when `most` is a native limit, else the whole range.
pub fn bounded(obj: &Bound<'_, PyAny>, least: u64, most: u64) -> Result<u64, Refused> {
    let whole = format!("an integer between {least} and {}", most_text(most));
    let low = if most == INT_MAX || most == u64::MAX {
        format!("an integer >= {least}")
    } else {
        whole.clone()
    };
    let Some((value, text)) = integer(obj) else {
        return Err(Refused::new(low, repr(obj)));
    };
    if value < i128::from(least) {
        return Err(Refused::new(low, text));
    }
    if value > i128::from(most) {
        return Err(Refused::new(whole, text));
    }
    // Within least..=most, which fits in u64.
    u64::try_from(value).map_err(|_| Refused::new(whole, text))
}

/// An integer between `MIN` and `MAX` (see [`bounded`] for the messages).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Int<const MIN: u64, const MAX: u64>(pub u64);

impl<'a, 'py, const MIN: u64, const MAX: u64> FromPyObject<'a, 'py> for Int<MIN, MAX> {
    type Error = Refused;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> Result<Self, Refused> {
        bounded(&obj, MIN, MAX).map(Self)
    }
}

/// A count of steps or rows, 0 ..= 2**63 - 1.
pub type Count = Int<0, INT_MAX>;
/// A count of at least one, 1 ..= 2**63 - 1.
pub type PositiveCount = Int<1, INT_MAX>;

/// `True` or `False` (numpy bools too); anything else is refused rather than read by its
/// truth value (the string `'no'` is true).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Flag(pub bool);

impl<'a, 'py> FromPyObject<'a, 'py> for Flag {
    type Error = Refused;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> Result<Self, Refused> {
        if is_bool(&obj) {
            obj.is_truthy()
                .map(Self)
                .map_err(|_| Refused::new("True or False", repr(&obj)))
        } else {
            Err(Refused::new("True or False", repr(&obj)))
        }
    }
}

/// The `size` entries of a sequence (a list, a tuple, a 1-D array), or a refusal expecting
/// `expected`; text is refused.
pub fn entries<'py>(
    obj: &Bound<'py, PyAny>,
    size: usize,
    expected: &str,
) -> Result<Vec<Bound<'py, PyAny>>, Refused> {
    let refused = || Refused::new(expected, repr(obj));
    if is_text(obj) || obj.len().ok() != Some(size) {
        return Err(refused());
    }
    let items: Vec<_> = obj
        .try_iter()
        .map_err(|_| refused())?
        .collect::<PyResult<_>>()
        .map_err(|_| refused())?;
    if items.len() == size {
        Ok(items)
    } else {
        Err(refused())
    }
}

/// `size` finite numbers (a list, a tuple or a 1-D array); an entry that is not one is
/// refused by its index.
pub fn finite_numbers(obj: &Bound<'_, PyAny>, size: usize) -> Result<Vec<f64>, Refused> {
    entries(obj, size, &format!("{size} finite numbers"))?
        .iter()
        .enumerate()
        .map(|(k, item)| real_in(item, Finite::EXPECTED, f64::is_finite).map_err(|r| r.inside(k)))
        .collect()
}

/// `N` finite numbers, e.g. a velocity `[vx, vy, yaw_rate]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vector<const N: usize>(pub [f64; N]);

impl<'a, 'py, const N: usize> FromPyObject<'a, 'py> for Vector<N> {
    type Error = Refused;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> Result<Self, Refused> {
        let v = finite_numbers(&obj, N)?;
        let mut out = [0.0; N];
        out.copy_from_slice(&v);
        Ok(Self(out))
    }
}

/// A robot number as given (any integer); [`RobotNumber::index`] checks it against n.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RobotNumber {
    value: i128,
    text: String,
}

impl RobotNumber {
    /// The 0-based index of the robot among `n` robots numbered 1 ..= n.
    pub fn index(&self, n: usize) -> Result<usize, Refused> {
        usize::try_from(self.value)
            .ok()
            .filter(|&r| (1..=n).contains(&r))
            .map(|r| r - 1)
            .ok_or_else(|| Refused::new(robot_range(n), self.text.clone()))
    }

    /// The number as Python prints it.
    pub fn text(&self) -> &str {
        &self.text
    }
}

fn robot_range(n: usize) -> String {
    format!("a robot number between 1 and {n}")
}

impl<'a, 'py> FromPyObject<'a, 'py> for RobotNumber {
    type Error = Refused;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> Result<Self, Refused> {
        integer(&obj)
            .map(|(value, text)| Self { value, text })
            .ok_or_else(|| Refused::new("a robot number", repr(&obj)))
    }
}

/// The 0-based index of robot `obj` (numbered 1 ..= n), or `fov.FovError` naming `name`.
pub fn robot(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<usize> {
    robot_arg(name, obj, n, false).map(|r| r - 1)
}

/// An edge `(i, j)`: two robot numbers (robot i sees robot j).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EdgePair(pub RobotNumber, pub RobotNumber);

impl EdgePair {
    /// What an edge argument must be.
    pub const EXPECTED: &'static str = "(i, j), two robot numbers";

    /// The 0-based indices of both robots among `n`, refused by the entry at fault.
    pub fn indices(&self, n: usize) -> Result<(usize, usize), Refused> {
        Ok((
            self.0.index(n).map_err(|r| r.inside(0))?,
            self.1.index(n).map_err(|r| r.inside(1))?,
        ))
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for EdgePair {
    type Error = Refused;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> Result<Self, Refused> {
        let items = entries(&obj, 2, Self::EXPECTED)?;
        let number = |k: usize| items[k].extract::<RobotNumber>().map_err(|r| r.inside(k));
        Ok(Self(number(0)?, number(1)?))
    }
}

/// The 0-based indices of the robots of edge `obj` among `n`, or `fov.FovError` naming `name`
/// (or its entry, `name[1]`), with the edge as given.
pub fn edge(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<(EdgePair, (usize, usize))> {
    let pair = obj
        .extract::<EdgePair>()
        .map_err(|r| {
            if r.at.is_empty() {
                r
            } else {
                Refused {
                    expected: robot_range(n),
                    ..r
                }
            }
        })
        .map_err(|r| r.named(Kind::Fov, name))?;
    let indices = pair.indices(n).map_err(|r| r.named(Kind::Fov, name))?;
    Ok((pair, indices))
}

/// One of `choices`, refused as `"a" or "b"` (the choices quoted, the value as Python shows it).
pub fn choice(obj: &Bound<'_, PyAny>, choices: &[&str]) -> Result<String, Refused> {
    let quoted: Vec<String> = choices.iter().map(|c| format!("\"{c}\"")).collect();
    let expected = match quoted.split_last() {
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => "nothing".to_string(),
    };
    obj.cast::<PyString>()
        .ok()
        .and_then(|s| s.to_str().ok().map(str::to_string))
        .filter(|s| choices.contains(&s.as_str()))
        .ok_or_else(|| Refused::new(expected, repr(obj)))
}

/// `(a, b)` as Python prints a tuple of the two objects.
pub fn pair_text(a: &Bound<'_, PyAny>, b: &Bound<'_, PyAny>) -> String {
    PyTuple::new(a.py(), [a, b]).map_or_else(
        |_| format!("({}, {})", repr(a), repr(b)),
        |t| repr(t.as_any()),
    )
}

// The conversions the pure-Python wrappers (fov.gym, fov.figures, fov.animate, fov.dask) call
// for their own arguments, so that no check is written a second time in Python.

/// An integer between `minimum` and `maximum` (default 2**63 - 1); raises `fov.FovError`
/// naming `name` (saying that None is accepted too when `or_none`: the caller takes it).
#[pyfunction]
#[pyo3(signature = (name, value, minimum, maximum = None, or_none = false))]
pub fn integer_arg(
    name: &str,
    value: &Bound<'_, PyAny>,
    minimum: u64,
    maximum: Option<u64>,
    or_none: bool,
) -> PyResult<u64> {
    bounded(value, minimum, maximum.unwrap_or(INT_MAX))
        .map_err(|r| r.or_none(or_none).named(Kind::Fov, name))
}

/// A finite real number (> 0 when `positive`); raises `fov.FovError` naming `name`.
#[pyfunction]
#[pyo3(signature = (name, value, positive = false))]
pub fn number_arg(name: &str, value: &Bound<'_, PyAny>, positive: bool) -> PyResult<f64> {
    if positive {
        arg::<Positive>(value, name).map(|v| v.0)
    } else {
        arg::<Finite>(value, name).map(|v| v.0)
    }
}

/// `size` finite numbers as a list; `expected` describes them in the refusal (`[x, y] (2
/// finite numbers)`). Raises `fov.FovError` naming `name` or the entry (`name[1]`).
#[pyfunction]
pub fn vector_arg(
    name: &str,
    value: &Bound<'_, PyAny>,
    size: usize,
    expected: &str,
) -> PyResult<Vec<f64>> {
    finite_numbers(value, size).map_err(|r| r.expecting(expected).named(Kind::Fov, name))
}

/// `True` or `False`; raises `fov.FovError` naming `name`.
#[pyfunction]
pub fn flag_arg(name: &str, value: &Bound<'_, PyAny>) -> PyResult<bool> {
    arg::<Flag>(value, name).map(|f| f.0)
}

/// A robot number 1 ..= `robots`; raises `fov.FovError` naming `name` (saying that None is
/// accepted too when `or_none`: the caller takes it).
#[pyfunction]
#[pyo3(signature = (name, value, robots, or_none = false))]
pub fn robot_arg(
    name: &str,
    value: &Bound<'_, PyAny>,
    robots: usize,
    or_none: bool,
) -> PyResult<usize> {
    value
        .extract::<RobotNumber>()
        .map_err(|r| r.expecting(robot_range(robots)))
        .and_then(|r| r.index(robots))
        .map(|i| i + 1)
        .map_err(|r| r.or_none(or_none).named(Kind::Fov, name))
}

/// One of the strings `choices`; raises `fov.FovError` naming `name`.
#[pyfunction]
pub fn choice_arg(name: &str, value: &Bound<'_, PyAny>, choices: Vec<String>) -> PyResult<String> {
    let choices: Vec<&str> = choices.iter().map(String::as_str).collect();
    choice(value, &choices).map_err(|r| r.named(Kind::Fov, name))
}

/// Adds the conversions above to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(integer_arg, m)?)?;
    m.add_function(wrap_pyfunction!(number_arg, m)?)?;
    m.add_function(wrap_pyfunction!(vector_arg, m)?)?;
    m.add_function(wrap_pyfunction!(flag_arg, m)?)?;
    m.add_function(wrap_pyfunction!(robot_arg, m)?)?;
    m.add_function(wrap_pyfunction!(choice_arg, m)?)?;
    Ok(())
}
