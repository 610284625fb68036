//! Generators: campaign specs

use crate::scenario_gen::name;
use crate::values::{Chaos, boolean, float, garbage_value, integer, opt};
use proptest::prelude::*;
use std::path::{Path, PathBuf};
use toml::{Table, Value};

pub(crate) fn campaigns_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns")
}

pub(crate) const SPEC_PATHS: &[&str] = &[
    "control.k_p",
    "control.k_theta",
    "control.edge_margin_m",
    "fov.range_m",
    "fov.half_aperture_deg",
    "potentials.lookahead_m",
    "potentials.sigma_sq_m2",
    "observer.f",
    "observer.drive_with_w",
    "network.loss",
    "network.delay_s",
    "network.rate_hz",
    "network.seed",
    "reaction.hold_s",
    "adaptive.mode",
    "adaptive.k_max",
    "adaptive.k_initial",
    "leaders[0].speed_mps",
    "leaders[0].velocity",
    "leaders[0].turns[0].end_s",
    "robots[0].position_m[1]",
    "robots[2].heading_rad",
    "robots[1].heading_deg",
    "faults[0].slope_per_s",
    "faults[1].amplitude",
    "faults[1].frequency_hz",
    "faults[0].std_dev",
    "faults[0].seed",
    "faults[0].robots[0]",
    "dt_s",
    "t_final_s",
    "steps",
    "max_steps",
    "integrator",
    "name",
    "description",
    "compat.spring_rest_length_m",
    "compat.leader_feedforward",
    "edges[0]",
    "edges[0][1]",
    "edges",
    "robots[9].position_m",
    "faults[7].value",
    "robots",
    // Not field paths, or not fields.
    "",
    "control.",
    ".k_p",
    "control..k_p",
    "faults[",
    "faults[x]",
    "faults[0",
    "faults[]",
    "faults[99999999999999999999999].value",
    "control.bogus",
    "robots[0].position_m[7]",
    "0abc",
    "a b",
    "control[0]",
    "robots.x",
    "é",
    "control.k_p.x",
];

/// A level value: numbers (some wild), words, booleans, lists, tables.
pub(crate) fn level() -> BoxedStrategy<Value> {
    const WORDS: &[&str] = &[
        "euler",
        "rk4",
        "paper",
        "off",
        "regularized",
        "x",
        "",
        "fixed",
        "matlab-cumulative",
    ];
    (
        0..10u32,
        float(Chaos(2), -2.0..5.0),
        prop::sample::select(WORDS),
        any::<bool>(),
        -3i64..30,
        garbage_value(),
    )
        .prop_map(|(r, f, w, b, i, g)| match r {
            0..=3 => f,
            4 => Value::String(w.into()),
            5 => Value::Boolean(b),
            6 | 7 => Value::Integer(i),
            8 => Value::Array(vec![f, Value::Integer(i)]),
            _ => g,
        })
        .boxed()
}

pub(crate) fn spec_doc() -> BoxedStrategy<Table> {
    const BASES: &[&str] = &[
        "paper",
        "paper-nominal",
        "paper-adaptive",
        "adaptive-diamond",
        "matlab-n5",
        "matlab-n4",
        "matlab-n3",
        "scenarios/paper-sensor-noise.toml",
        "../scenarios/paper.toml",
        "nope",
        "",
        "scenarios",
        "missing.toml",
        "../campaigns",
        "paper.toml",
    ];
    let c = Chaos(2);
    let grid = (
        prop::sample::select(SPEC_PATHS),
        prop::collection::vec(level(), 0..=4),
    )
        .prop_map(|(p, levels)| {
            let mut t = Table::new();
            t.insert("path".into(), Value::String(p.into()));
            t.insert("levels".into(), Value::Array(levels));
            Value::Table(t)
        });
    let dist = (0..10u32, float(c, -1.0..1.0), float(c, 0.0..2.0)).prop_map(|(r, a, b)| {
        let mut t = Table::new();
        let (ka, kb) = if r < 5 {
            ("low", "high")
        } else {
            ("mean", "std")
        };
        t.insert(ka.into(), a);
        if r != 4 {
            t.insert(kb.into(), b);
        }
        (
            if r < 5 { "uniform" } else { "normal" },
            Value::Table(t),
            r == 9,
        )
    });
    let random =
        (prop::sample::select(SPEC_PATHS), dist, 0..20u32).prop_map(|(p, (kind, d, both), r)| {
            let mut t = Table::new();
            t.insert("path".into(), Value::String(p.into()));
            if r > 0 {
                t.insert(kind.into(), d.clone());
            }
            if both {
                t.insert(
                    if kind == "uniform" {
                        "normal"
                    } else {
                        "uniform"
                    }
                    .into(),
                    d,
                );
            }
            Value::Table(t)
        });
    (
        prop::sample::select(BASES),
        opt(20, name(Chaos(1))),
        opt(50, float(c, 0.5..20.0)),
        opt(70, integer(c, 1..6i64)),
        opt(50, integer(c, 0..i64::MAX)),
        opt(20, boolean(c)),
        prop::collection::vec(grid, 0..=3),
        prop::collection::vec(random, 0..=3),
        opt(3, garbage_value()),
    )
        .prop_map(
            |(base, name, t_final, runs, seed, reseed, grid, random, bad_base)| {
                let mut t = Table::new();
                t.insert(
                    "base".into(),
                    bad_base.unwrap_or_else(|| Value::String(base.into())),
                );
                let fields = [
                    ("name", name),
                    ("t_final_s", t_final),
                    ("runs", runs),
                    ("seed", seed),
                    ("reseed_noise", reseed),
                ];
                for (k, v) in fields {
                    if let Some(v) = v {
                        t.insert(k.into(), v);
                    }
                }
                if !grid.is_empty() {
                    t.insert("grid".into(), Value::Array(grid));
                }
                if !random.is_empty() {
                    t.insert("random".into(), Value::Array(random));
                }
                t
            },
        )
        .boxed()
}

pub(crate) const SPEC_LINES: &[&str] = &[
    "runs = 0",
    "runs = -1",
    "runs = 9223372036854775807",
    "seed = -1",
    "seed = 9223372036854775807",
    "t_final_s = -1.0",
    "t_final_s = nan",
    "t_final_s = 1e300",
    "base = \"nope\"",
    "base = 1",
    "reseed_noise = 1",
    "bogus = true",
    "name = \"\"",
    "[[grid]]\npath = \"control.k_p\"\nlevels = [nan]",
    "[[grid]]\npath = \"control.k_p\"\nlevels = []",
    "[[grid]]\npath = \"faults[0].seed\"\nlevels = [-1, 1e300, \"x\"]",
    "[[grid]]\npath = \"robots\"\nlevels = [[]]",
    "[[grid]]\npath = \"steps\"\nlevels = [0, 1]",
    "[[grid]]\npath = \"dt_s\"\nlevels = [1e-300]",
    "[[grid]]\npath = \"x[\"\nlevels = [1]",
    "[[grid]]\npath = \"control.k_p\"\nlevels = [1.0, 2.0]\nbogus = 1",
    "[[random]]\npath = \"control.k_p\"\nuniform = { low = 1.0, high = 0.0 }",
    "[[random]]\npath = \"control.k_p\"\nnormal = { mean = 1.0, std = -1.0 }",
    "[[random]]\npath = \"control.k_p\"\nnormal = { mean = 1.0, std = inf }",
    "[[random]]\npath = \"control.k_p\"",
    "[[random]]\npath = \"observer.f\"\nuniform = { low = 1.0, high = 2.0 }\nnormal = { mean = 1.0, std = 1.0 }",
    "[[random]]\npath = \"faults[0].amplitude\"\nuniform = { low = -1e308, high = 1e308 }",
];
