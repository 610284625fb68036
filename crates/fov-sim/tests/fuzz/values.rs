//! Generators: numbers and values

use proptest::prelude::*;
use toml::{Table, Value};

/// The numbers every numeric field is tried with: zeros, negatives, non-finite, extremes.
pub(crate) const WILD_F64: [f64; 15] = [
    0.0,
    -0.0,
    -1.0,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e300,
    -1e300,
    1e-300,
    f64::MAX,
    f64::MIN_POSITIVE,
    5e-324,
    1e308,
    1e6,
    -1e-9,
];

/// A number from [`WILD_F64`], or any double. (An index into a table rather than a
/// `prop_oneof!`: a union's value tree clones the runner once per arm, which makes generation
/// of a scenario with hundreds of numbers slow.)
pub(crate) fn wild_f64() -> BoxedStrategy<f64> {
    (0..WILD_F64.len() + 3, any::<f64>())
        .prop_map(|(i, x)| WILD_F64.get(i).copied().unwrap_or(x))
        .boxed()
}

/// A value of the wrong type for most fields.
pub(crate) fn garbage_value() -> BoxedStrategy<Value> {
    (0..8usize)
        .prop_map(|i| match i {
            0 => Value::String("x".into()),
            1 => Value::String(String::new()),
            2 => Value::Boolean(true),
            3 => Value::Integer(-1),
            4 => Value::Integer(i64::MAX),
            5 => Value::Array(Vec::new()),
            6 => Value::Table(Table::new()),
            _ => Value::Array(vec![Value::Float(1.0)]),
        })
        .boxed()
}

/// How often a generated field is broken: 0 = never (a valid scenario by construction).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Chaos(pub(crate) u32);

impl Chaos {
    /// Percent of fields that get a wild value (of the right type).
    pub(crate) fn wild(self) -> u32 {
        [0, 3, 15][self.0 as usize]
    }
    /// Percent of fields that get a value of the wrong type, or an unknown key.
    pub(crate) fn garbage(self) -> u32 {
        [0, 1, 4][self.0 as usize]
    }
}

/// `good` most of the time, a wild number (or garbage) at the chaos rates.
pub(crate) fn float(c: Chaos, good: impl Strategy<Value = f64> + 'static) -> BoxedStrategy<Value> {
    let good = good.prop_map(Value::Float);
    if c.0 == 0 {
        return good.boxed();
    }
    let wild = wild_f64().prop_map(Value::Float);
    (0..100u32, good, wild, garbage_value())
        .prop_map(move |(r, g, w, x)| {
            if r < c.garbage() {
                x
            } else if r < c.garbage() + c.wild() {
                w
            } else {
                g
            }
        })
        .boxed()
}

/// A value that is present with probability `present` percent.
pub(crate) fn opt(present: u32, s: BoxedStrategy<Value>) -> BoxedStrategy<Option<Value>> {
    (0..100u32, s)
        .prop_map(move |(r, v)| (r < present).then_some(v))
        .boxed()
}

/// One of `good` (strings), or with the chaos rates a bad spelling or garbage.
pub(crate) fn word(c: Chaos, good: &'static [&'static str]) -> BoxedStrategy<Value> {
    let pick = prop::sample::select(good).prop_map(|s| Value::String(s.into()));
    if c.0 == 0 {
        return pick.boxed();
    }
    let bad = prop::sample::select(&["", "EULER", "Sine", "nope", "in_edge_descent"][..])
        .prop_map(|s| Value::String(s.into()));
    (0..100u32, pick, bad, garbage_value())
        .prop_map(move |(r, g, b, x)| {
            if r < c.garbage() {
                x
            } else if r < c.garbage() + c.wild() {
                b
            } else {
                g
            }
        })
        .boxed()
}

pub(crate) fn boolean(c: Chaos) -> BoxedStrategy<Value> {
    let b = any::<bool>().prop_map(Value::Boolean);
    if c.0 == 0 {
        return b.boxed();
    }
    (0..100u32, b, garbage_value())
        .prop_map(move |(r, b, x)| if r < c.garbage() { x } else { b })
        .boxed()
}

/// An integer field: `good` most of the time, else zero, negative or extreme.
pub(crate) fn integer(
    c: Chaos,
    good: impl Strategy<Value = i64> + 'static,
) -> BoxedStrategy<Value> {
    let good = good.prop_map(Value::Integer);
    if c.0 == 0 {
        return good.boxed();
    }
    const WILD: [i64; 6] = [
        0,
        -1,
        i64::MIN,
        i64::MAX,
        1_000_000_000_000,
        1_000_000_000_001,
    ];
    let wild = (0..WILD.len() + 1, any::<i64>())
        .prop_map(|(i, x)| WILD.get(i).copied().unwrap_or(x))
        .prop_map(Value::Integer);
    (0..100u32, good, wild, garbage_value())
        .prop_map(move |(r, g, w, x)| {
            if r < c.garbage() {
                x
            } else if r < c.garbage() + c.wild() {
                w
            } else {
                g
            }
        })
        .boxed()
}

/// A table from optional entries; with chaos, sometimes an unknown key too.
pub(crate) fn table(
    c: Chaos,
    entries: Vec<(&'static str, BoxedStrategy<Option<Value>>)>,
) -> BoxedStrategy<Value> {
    let unknown = opt(
        if c.0 == 0 { 0 } else { c.garbage() },
        Just(Value::Integer(1)).boxed(),
    );
    (entries, unknown)
        .prop_map(|(entries, unknown)| {
            let mut t = Table::new();
            for (k, v) in entries {
                if let Some(v) = v {
                    t.insert(k.to_string(), v);
                }
            }
            if let Some(v) = unknown {
                t.insert("bogus_key".into(), v);
            }
            Value::Table(t)
        })
        .boxed()
}

pub(crate) fn always(s: BoxedStrategy<Value>) -> BoxedStrategy<Option<Value>> {
    s.prop_map(Some).boxed()
}
