//! Generators: scenario sections

use crate::values::{
    Chaos, always, boolean, float, garbage_value, integer, opt, table, wild_f64, word,
};
use proptest::prelude::*;
use toml::{Table, Value};

pub(crate) fn robot_numbers(c: Chaos, n: usize) -> BoxedStrategy<Value> {
    integer(c, 1..=(n.max(1) as i64))
}

pub(crate) fn robot(c: Chaos) -> BoxedStrategy<Value> {
    // heading_rad, heading_deg, neither or (a conflict, with chaos) both.
    let both = if c.0 == 0 { 0 } else { 1 };
    let heading = (0..9 + both).prop_map(|i| match i {
        0..=2 => (true, false),
        3..=5 => (false, true),
        6..=8 => (false, false),
        _ => (true, true),
    });
    (
        prop::collection::vec(float(c, -20.0..20.0), 2..=2),
        heading,
        float(c, -4.0..4.0),
        float(c, -400.0..400.0),
        opt(if c.0 == 0 { 0 } else { c.garbage() }, garbage_value()),
    )
        .prop_map(|(pos, (rad, deg), r, d, wrong_pos)| {
            let mut t = Table::new();
            t.insert("position_m".into(), wrong_pos.unwrap_or(Value::Array(pos)));
            if rad {
                t.insert("heading_rad".into(), r);
            }
            if deg {
                t.insert("heading_deg".into(), d);
            }
            Value::Table(t)
        })
        .boxed()
}

pub(crate) fn edges(c: Chaos, n: usize) -> BoxedStrategy<Value> {
    let n = n as i64;
    let good = (1..=n.max(1), 1..n.max(2)).prop_map(move |(i, d)| {
        // A distinct head: i + d wrapped into 1..=n.
        let j = (i - 1 + d) % n.max(1) + 1;
        (i, j)
    });
    let bad = (-1..=n + 2, -1..=n + 2);
    let pair = if c.0 == 0 {
        good.boxed()
    } else {
        prop_oneof![100 - c.wild() => good, c.wild() => bad].boxed()
    };
    let dup = if c.0 == 0 { 0 } else { c.wild() };
    (
        prop::collection::vec(pair, 0..=10),
        0..100u32,
        any::<prop::sample::Index>(),
    )
        .prop_map(move |(mut pairs, r, k)| {
            if c.0 == 0 {
                let mut seen = std::collections::BTreeSet::new();
                pairs.retain(|p| seen.insert(*p));
                // Without two robots there is no edge.
                if n < 2 {
                    pairs.clear();
                }
            } else if r < dup && !pairs.is_empty() {
                let p = pairs[k.index(pairs.len())];
                pairs.push(p);
            }
            Value::Array(
                pairs
                    .into_iter()
                    .map(|(i, j)| Value::Array(vec![Value::Integer(i), Value::Integer(j)]))
                    .collect(),
            )
        })
        .boxed()
}

pub(crate) fn turn(c: Chaos) -> BoxedStrategy<Value> {
    (
        0.0..5.0f64,
        0.01..5.0f64,
        float(c, -1.0..1.0),
        0..100u32,
        wild_f64(),
    )
        .prop_map(move |(start, len, yaw, r, w)| {
            let mut t = Table::new();
            let (start, end) = if r < c.wild() {
                // A wild end (before the start, NaN, ...).
                (start, w)
            } else if r < 2 * c.wild() {
                (w, start + len)
            } else {
                (start, start + len)
            };
            t.insert("start_s".into(), Value::Float(start));
            t.insert("end_s".into(), Value::Float(end));
            t.insert("yaw_rate_rps".into(), yaw);
            Value::Table(t)
        })
        .boxed()
}

pub(crate) fn leader(c: Chaos, n: usize) -> BoxedStrategy<Value> {
    let need = if c.0 == 0 { 100 } else { 100 - c.wild() };
    (
        robot_numbers(c, n),
        word(c, &["velocity", "unicycle"]),
        opt(need, always_vec(float(c, -1.0..1.0), 3, c)),
        opt(need, float(c, -1.0..1.0)),
        prop::collection::vec(turn(c), 0..=2),
    )
        .prop_map(|(robot, motion, velocity, speed, turns)| {
            let mut t = Table::new();
            t.insert("robot".into(), robot);
            let unicycle = motion.as_str() == Some("unicycle");
            t.insert("motion".into(), motion);
            if unicycle {
                if let Some(s) = speed {
                    t.insert("speed_mps".into(), s);
                }
                if !turns.is_empty() {
                    t.insert("turns".into(), Value::Array(turns));
                }
            } else if let Some(v) = velocity {
                t.insert("velocity".into(), v);
            }
            Value::Table(t)
        })
        .boxed()
}

/// An array of `len` items (with chaos, sometimes one too few or too many).
pub(crate) fn always_vec(item: BoxedStrategy<Value>, len: usize, c: Chaos) -> BoxedStrategy<Value> {
    let lens = if c.0 == 0 {
        Just(len).boxed()
    } else {
        prop_oneof![100 - c.garbage() => Just(len), c.garbage() => Just(len - 1), c.garbage() => Just(len + 1)].boxed()
    };
    lens.prop_flat_map(move |l| prop::collection::vec(item.clone(), l..=l))
        .prop_map(Value::Array)
        .boxed()
}

pub(crate) const SIGNALS: &[&str] = &["ramp", "sine", "step", "constant", "noise"];

pub(crate) fn fault(c: Chaos, n: usize) -> BoxedStrategy<Value> {
    // The signal's own fields are present unless chaos drops one.
    let need = if c.0 == 0 { 100 } else { 100 - c.wild() };
    // Fields of other signals are refused: valid documents have none, chaotic ones sometimes.
    let other = if c.0 == 0 { 0 } else { 20 };

    (
        word(c, &["sensor", "actuator"]),
        prop::collection::vec(robot_numbers(c, n), if c.0 == 0 { 1..=3 } else { 0..=3 }),
        opt(70, word(c, &["x", "y", "both"])),
        word(c, SIGNALS),
        (
            float(c, -1.0..1.0),
            float(c, -2.0..2.0),
            float(c, 0.0..3.0),
            opt(50, float(c, -3.0..3.0)),
            float(c, -2.0..2.0),
            float(c, 0.0..1.0),
            opt(50, integer(c, 0..i64::MAX)),
            opt(30, float(c, 0.005..1.0)),
        ),
        (opt(40, float(c, 0.0..1.0)), opt(30, float(c, 1.0..5.0))),
        (0..100u32, 0..100u32),
    )
        .prop_map(
            move |(
                target,
                robots,
                axes,
                signal,
                (slope, amp, freq, phase, value, std_dev, seed, period),
                (start, end),
                (keep, extra),
            )| {
                let mut t = Table::new();
                t.insert("target".into(), target);
                let mut robots = robots;
                if c.0 == 0 {
                    // Each robot at most once per fault.
                    let mut seen = std::collections::BTreeSet::new();
                    robots.retain(|r| seen.insert(r.as_integer()));
                }
                t.insert("robots".into(), Value::Array(robots));
                if let Some(a) = axes {
                    t.insert("axes".into(), a);
                }
                let kind = signal.as_str().unwrap_or("").to_string();
                t.insert("signal".into(), signal);
                let mut own = |name: &str, v: Value, of: &[&str]| {
                    let mine = of.contains(&kind.as_str());
                    if (mine && keep < need) || (!mine && extra < other) {
                        t.insert(name.into(), v);
                    }
                };
                own("slope_per_s", slope, &["ramp"]);
                own("amplitude", amp, &["sine"]);
                own("frequency_hz", freq, &["sine"]);
                own("value", value, &["step", "constant"]);
                own("std_dev", std_dev, &["noise"]);
                // Optional fields: only where the signal reads them (or as chaos's extras).
                if let Some(p) = phase {
                    own("phase_rad", p, &["sine"]);
                }
                if let Some(s) = seed {
                    own("seed", s, &["noise", "gauss_markov"]);
                }
                if let Some(p) = period {
                    own("period_s", p, &["noise", "gauss_markov"]);
                }
                if let Some(s) = start {
                    t.insert("start_s".into(), s);
                }
                if let Some(e) = end {
                    t.insert("end_s".into(), e);
                }
                Value::Table(t)
            },
        )
        .boxed()
}

pub(crate) fn matrix2(c: Chaos, range: std::ops::Range<f64>) -> BoxedStrategy<Value> {
    let row = prop::collection::vec(float(c, range), 2..=2).prop_map(Value::Array);
    prop::collection::vec(row, 2..=2)
        .prop_map(Value::Array)
        .boxed()
}

/// `[observer]`: absent or fixed gains; with `hinf_only` the H∞ design (kept apart: each
/// design solves SDPs, up to seconds in a debug build).
pub(crate) fn observer(c: Chaos, hinf_only: bool) -> BoxedStrategy<Option<Value>> {
    let fixed = table(
        c,
        vec![
            (
                "gains",
                opt(50, Just(Value::String("fixed".into())).boxed()),
            ),
            ("f", opt(60, float(c, -0.5..8.0))),
            ("f1", opt(15, matrix2(c, -4.0..0.0))),
            ("f2", opt(15, matrix2(c, 0.0..4.0))),
            ("drive_with_w", opt(30, boolean(c))),
        ],
    );
    // The design parameters are wild now and then even in a valid scenario.
    let d = Chaos(c.0.max(1));
    let hinf = table(
        c,
        vec![
            ("gains", always(Just(Value::String("hinf".into())).boxed())),
            ("design_a", opt(70, float(d, -2.0..3.0))),
            ("design_gamma", opt(70, float(d, 0.05..5.0))),
            ("design_r", opt(70, float(d, 0.01..2.0))),
            ("f", opt(10, float(d, 0.0..3.0))),
            ("drive_with_w", opt(30, boolean(c))),
        ],
    );
    if hinf_only {
        return hinf.prop_map(Some).boxed();
    }
    prop_oneof![1 => Just(None), 1 => fixed.prop_map(Some)].boxed()
}

pub(crate) fn adaptive(c: Chaos) -> BoxedStrategy<Option<Value>> {
    let section = (
        opt(70, word(c, &["regularized", "paper", "off"])),
        0.01..1.0f64,
        1.0..30.0f64,
        0.0..=1.0f64,
        (0..100u32, 0..100u32, 0..100u32),
        opt(30, float(c, 1e-12..1e-3)),
        opt(30, float(c, 1.0..200.0)),
        (
            float(c, 0.01..1.0),
            float(c, 1.0..30.0),
            float(c, 0.0..30.0),
        ),
    )
        .prop_map(
            move |(mode, k_min, k_max, u, (pmin, pmax, pinit), eps, w_max, (wmin, wmax, winit))| {
                let mut t = Table::new();
                if let Some(m) = mode {
                    t.insert("mode".into(), m);
                }
                // Bounds consistent with each other (and with the defaults 0.05, 20, 1) unless
                // chaos picks a wild one.
                let wild = |v: &Value| !matches!(v, Value::Float(x) if x.is_finite() && *x > 0.0);
                let lo = if pmin < 30 { k_min.min(0.05) } else { 0.05 };
                let hi = if pmax < 30 { k_max.max(20.0) } else { 20.0 };
                if pmin < 30 {
                    t.insert(
                        "k_min".into(),
                        if wild(&wmin) { wmin } else { Value::Float(lo) },
                    );
                }
                if pmax < 30 {
                    t.insert(
                        "k_max".into(),
                        if wild(&wmax) { wmax } else { Value::Float(hi) },
                    );
                }
                if pinit < 30 {
                    let init = lo + u * (hi - lo);
                    t.insert(
                        "k_initial".into(),
                        if wild(&winit) && winit != Value::Float(0.0) {
                            winit
                        } else {
                            Value::Float(init)
                        },
                    );
                }
                if let Some(e) = eps {
                    t.insert("eps_alpha".into(), e);
                }
                if let Some(w) = w_max {
                    t.insert("w_max".into(), w);
                }
                Value::Table(t)
            },
        )
        .boxed();
    prop_oneof![3 => Just(None), 2 => section.prop_map(Some)].boxed()
}

pub(crate) fn name(c: Chaos) -> BoxedStrategy<Value> {
    const FIRST: &[char] = &['a', 'q', 'Z', 'é', '7', '-', ' '];
    const REST: &[char] = &['a', 'z', '0', '9', '-', '_', ' ', 'ü', '.', '🤖'];
    let good = (
        prop::sample::select(FIRST),
        prop::collection::vec(prop::sample::select(REST), 0..=15),
    )
        .prop_map(|(f, rest)| Value::String(std::iter::once(f).chain(rest).collect()));
    if c.0 == 0 {
        return good.boxed();
    }
    let bad = prop_oneof![
        Just(String::new()),
        Just(".hidden".to_string()),
        Just("a/b".to_string()),
        Just("a\\b".to_string()),
        Just("bell\u{7}".to_string()),
        Just("x".repeat(201)),
        Just("x".repeat(200)),
        Just("tab\there".to_string()),
    ]
    .prop_map(Value::String);
    prop_oneof![100 - c.wild() => good, c.wild() => bad].boxed()
}

/// `dt_s`, `t_final_s`, `steps` and `max_steps`, as one group (their checks interact).
pub(crate) fn timing(c: Chaos) -> BoxedStrategy<Vec<(&'static str, Value)>> {
    let dt = prop_oneof![Just(0.01), 0.001..0.05f64,];
    let dt_wild = prop_oneof![
        Just(1e-300),
        Just(1e300),
        Just(1e6),
        Just(1e-9),
        Just(5e-324),
        wild_f64(),
    ];
    let dt = if c.0 == 0 {
        dt.boxed()
    } else {
        prop_oneof![100 - c.wild() => dt, c.wild() => dt_wild].boxed()
    };
    (
        opt(80, dt.prop_map(Value::Float).boxed()),
        float(c, 0.05..2.0),
        opt(30, integer(c, 1..200i64)),
        // At chaos 0 a limit above any step count generated (2 s / 1 ms).
        opt(
            if c.0 == 0 { 10 } else { 20 },
            integer(
                c,
                if c.0 == 0 {
                    2_000..20_000i64
                } else {
                    1..20_000i64
                },
            ),
        ),
        0..100u32,
        garbage_value(),
    )
        .prop_map(move |(dt, t_final, steps, max_steps, r, x)| {
            let mut v = Vec::new();
            if let Some(dt) = dt {
                v.push(("dt_s", if r < c.garbage() { x } else { dt }));
            }
            v.push(("t_final_s", t_final));
            if let Some(s) = steps {
                v.push(("steps", s));
            }
            if let Some(m) = max_steps {
                v.push(("max_steps", m));
            }
            v
        })
        .boxed()
}

pub(crate) fn sections(c: Chaos, hinf: bool) -> BoxedStrategy<Vec<(&'static str, Option<Value>)>> {
    let fov = table(
        c,
        vec![
            ("range_m", opt(70, float(c, 2.0..20.0))),
            (
                "half_aperture_deg",
                opt(
                    70,
                    if c.0 == 0 {
                        float(c, 10.0..80.0)
                    } else {
                        prop_oneof![
                            9 => float(c, 10.0..80.0),
                            1 => prop_oneof![Just(89.99999999999999), Just(90.0), Just(1e-320), Just(1e-300)].prop_map(Value::Float),
                        ]
                        .boxed()
                    },
                ),
            ),
        ],
    );
    let potentials = table(
        c,
        vec![
            ("lookahead_m", opt(70, float(c, 0.5..10.0))),
            ("sigma_sq_m2", opt(70, float(c, 0.5..10.0))),
        ],
    );
    let control = table(
        c,
        vec![
            ("k_p", opt(70, float(c, 0.1..5.0))),
            ("k_theta", opt(70, float(c, 0.1..5.0))),
            ("edge_margin_m", opt(50, float(c, 0.0..1e-3))),
        ],
    );
    let compat = table(
        c,
        vec![
            ("matlab_far_side_half", opt(30, boolean(c))),
            ("lagged_mask_and_spring", opt(20, boolean(c))),
            ("spring_rest_length_m", opt(20, float(c, 0.5..5.0))),
            (
                "leader_feedforward",
                opt(
                    30,
                    word(c, &["off", "in-edge-descent", "matlab-cumulative"]),
                ),
            ),
        ],
    );
    (
        (
            opt(60, fov),
            opt(60, potentials),
            opt(60, control),
            opt(30, compat),
        ),
        observer(c, hinf),
        adaptive(c),
        opt(40, word(c, &["euler", "rk4"])),
        resilience(c),
    )
        .prop_map(
            |((fov, potentials, control, compat), observer, adaptive, integrator, resilience)| {
                let mut v = vec![
                    ("fov", fov),
                    ("potentials", potentials),
                    ("control", control),
                    ("compat", compat),
                    ("observer", observer),
                    ("adaptive", adaptive),
                    ("integrator", integrator),
                ];
                v.extend(resilience);
                v
            },
        )
        .boxed()
}

/// `[detector]`, `[reaction]` and `[network]`: each absent or with random fields; at chaos 0
/// a reaction only with a detector, and every value in range for any generated `dt_s`
/// (at least 1 ms, at most 50 ms: a rate of at most 20 Hz is at most one message per step).
pub(crate) fn resilience(c: Chaos) -> BoxedStrategy<Vec<(&'static str, Option<Value>)>> {
    let detector = table(
        c,
        vec![
            ("window_s", opt(50, float(c, 0.05..2.0))),
            ("false_alarms_per_hour", opt(30, float(c, 1e-3..10.0))),
            ("sensor_sigma_m", opt(30, float(c, 1e-3..0.1))),
            ("camera_sigma_m", opt(30, float(c, 1e-3..0.1))),
            ("motion_time_constant_s", opt(30, float(c, 0.05..3.0))),
            ("threshold", opt(10, float(c, 1.0..100.0))),
        ],
    );
    let reaction = table(
        c,
        vec![
            ("camera", opt(50, word(c, &["broadcast", "off"]))),
            ("sensor", opt(50, word(c, &["distrust", "off"]))),
            ("hold_s", opt(50, float(c, 0.05..5.0))),
        ],
    );
    let network = table(
        c,
        vec![
            ("rate_hz", opt(60, float(c, 1.0..20.0))),
            ("delay_s", opt(60, float(c, 0.0..0.2))),
            ("jitter_s", opt(60, float(c, 0.0..0.2))),
            ("loss", opt(60, float(c, 0.0..0.9))),
            ("seed", opt(40, integer(c, 0..1_000_000i64))),
        ],
    );
    (opt(30, detector), opt(30, reaction), opt(30, network))
        .prop_map(move |(detector, reaction, network)| {
            let reaction = reaction.filter(|_| c.0 > 0 || detector.is_some());
            // At chaos 0 the detector's window holds its two rounds of isolation over any
            // generated network (2 × (1 s + 0.2 s + 0.2 s) at the slowest).
            let mut detector = detector;
            if c.0 == 0
                && network.is_some()
                && let Some(Value::Table(d)) = detector.as_mut()
            {
                d.insert("window_s".into(), Value::Float(3.0));
            }
            vec![
                ("detector", detector),
                ("reaction", reaction),
                ("network", network),
            ]
        })
        .boxed()
}

/// A whole scenario document with `n` robots in the graph's numbering and `n_robots`
/// `[[robots]]` entries: at chaos 0 a valid one, above it one with broken fields.
pub(crate) fn doc(c: Chaos, n: usize, n_robots: usize, hinf: bool) -> BoxedStrategy<Table> {
    (
        name(c),
        opt(30, text(c, 20)),
        timing(c),
        prop::collection::vec(robot(c), n_robots..=n_robots),
        edges(c, n),
        prop::collection::vec(leader(c, n), 0..=n.min(3)),
        prop::collection::vec(fault(c, n), 0..=3),
        sections(c, hinf),
    )
        .prop_map(
            move |(name, description, timing, robots, edges, mut leaders, faults, sections)| {
                let mut t = Table::new();
                t.insert("name".into(), name);
                if let Some(d) = description {
                    t.insert("description".into(), d);
                }
                for (k, v) in timing {
                    t.insert(k.into(), v);
                }
                if c.0 == 0 {
                    // One leader per robot.
                    let mut seen = std::collections::BTreeSet::new();
                    leaders.retain(|l| seen.insert(l.get("robot").and_then(Value::as_integer)));
                }
                t.insert("robots".into(), Value::Array(robots));
                t.insert("edges".into(), edges);
                if !leaders.is_empty() {
                    t.insert("leaders".into(), Value::Array(leaders));
                }
                if !faults.is_empty() {
                    t.insert("faults".into(), Value::Array(faults));
                }
                for (k, v) in sections {
                    if let Some(v) = v {
                        t.insert(k.into(), v);
                    }
                }
                if c.0 == 0
                    && t.get("integrator").and_then(Value::as_str) == Some("rk4")
                    && let Some(Value::Table(compat)) = t.get_mut("compat")
                {
                    compat.insert("lagged_mask_and_spring".into(), Value::Boolean(false));
                }
                t
            },
        )
        .boxed()
}

/// Scenario documents of every size and chaos level. The strategies are built once per
/// (chaos, size) and picked from, so that generating a case does not rebuild them.
pub(crate) fn scenario_docs(chaos: &[(u32, u32)]) -> BoxedStrategy<Table> {
    let mut arms = Vec::new();
    for &(level, weight) in chaos {
        let c = Chaos(level);
        for n in 1..=8 {
            arms.push((weight, doc(c, n, n, false)));
        }
        if level > 0 {
            // No robot at all (the edges and leaders then name robots that do not exist).
            arms.push((weight / 4 + 1, doc(c, 3, 0, false)));
        }
    }
    proptest::strategy::Union::new_weighted(arms).boxed()
}

/// Free text: printable ASCII, accents, an emoji; with chaos also control characters.
pub(crate) fn text(c: Chaos, max: usize) -> BoxedStrategy<Value> {
    const PRINTABLE: &[char] = &[
        'a', 'Z', '0', ' ', '-', '_', '.', 'é', 'ü', 'π', '🤖', '"', '\\', '#', '=',
    ];
    const CONTROL: &[char] = &['\t', '\n', '\u{7}', '\u{0}', '\r', '/'];
    let chars: &'static [char] = if c.0 == 0 {
        PRINTABLE
    } else {
        static ALL: std::sync::OnceLock<Vec<char>> = std::sync::OnceLock::new();
        ALL.get_or_init(|| PRINTABLE.iter().chain(CONTROL).copied().collect())
    };
    prop::collection::vec(prop::sample::select(chars), 0..=max)
        .prop_map(|v| Value::String(v.into_iter().collect()))
        .boxed()
}
