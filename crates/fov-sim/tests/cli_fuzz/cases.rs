//! Generated command lines: each case comes from its seed alone

use crate::check::Stdout;
use crate::mutations::{Mutation, SCENARIO_LINES, apply, builtin_index, mutation};
use crate::scenario_gen::scenario_docs;
use crate::spec_gen::{SPEC_LINES, spec_doc};
use fov_sim::scenario::BUILTINS;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use std::time::Duration;
use toml::{Table, Value};

/// The largest step count a generated scenario may run: scenarios without a `max_steps` (or
/// with a larger one) get this one, so that a wild horizon is refused instead of running for
/// minutes. (The in-process fuzz caps its runs the same way, at fewer steps.)
pub(crate) const CASE_MAX_STEPS: i64 = 5000;

/// One command to run: its arguments, the files it reads (written into the case's folder
/// first), its environment, what a success prints and how long it may take.
#[derive(Debug, Clone)]
pub(crate) struct Case {
    pub(crate) kind: &'static str,
    pub(crate) args: Vec<String>,
    pub(crate) files: Vec<(String, Vec<u8>)>,
    pub(crate) env: Vec<(String, String)>,
    pub(crate) stdout: Stdout,
    pub(crate) limit: Duration,
}

/// Paths shared by every case (created once per test run): a FIFO nobody writes and a file of
/// about 100 MB that reads like a scenario.
#[derive(Debug, Clone)]
pub(crate) struct Shared {
    pub(crate) fifo: String,
    pub(crate) huge: String,
}

/// The generators, built once per thread (a proptest strategy is not `Send`).
pub(crate) struct Strategies {
    scenarios: BoxedStrategy<Table>,
    specs: BoxedStrategy<Table>,
    mutations: BoxedStrategy<Vec<Mutation>>,
    spec_mutations: BoxedStrategy<Vec<Mutation>>,
    builtin: BoxedStrategy<usize>,
}

/// Lines inserted into a spec: those of the in-process fuzz, less the random factors whose
/// draws may be invalid (a campaign then stops at the first such draw: handled elsewhere).
fn spec_lines() -> &'static [&'static str] {
    static LINES: std::sync::OnceLock<Vec<&'static str>> = std::sync::OnceLock::new();
    LINES.get_or_init(|| {
        SPEC_LINES
            .iter()
            .copied()
            .filter(|l| !l.contains("uniform = { low = -1e308"))
            .collect()
    })
}

impl Strategies {
    pub(crate) fn new() -> Self {
        Self {
            scenarios: scenario_docs(&[(0, 3), (1, 5), (2, 2)]),
            specs: spec_doc(),
            mutations: prop::collection::vec(mutation(SCENARIO_LINES), 1..=4).boxed(),
            spec_mutations: prop::collection::vec(mutation(spec_lines()), 1..=3).boxed(),
            builtin: builtin_index(),
        }
    }
}

/// The generator of one case: a ChaCha stream from the case's seed.
pub(crate) struct Gen {
    runner: TestRunner,
}

impl Gen {
    pub(crate) fn new(seed: u64) -> Self {
        let mut bytes = [0u8; 32];
        bytes[..8].copy_from_slice(&seed.to_le_bytes());
        bytes[8..16].copy_from_slice(&(!seed).to_le_bytes());
        let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &bytes);
        Self {
            runner: TestRunner::new_with_rng(Config::default(), rng),
        }
    }
    pub(crate) fn below_u64(&mut self, n: u64) -> u64 {
        self.runner.rng().next_u64() % n.max(1)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.runner.rng().next_u64() % n.max(1) as u64) as usize
    }
    fn chance(&mut self, percent: usize) -> bool {
        self.below(100) < percent
    }
    fn pick<T: Clone>(&mut self, xs: &[T]) -> T {
        xs[self.below(xs.len())].clone()
    }
    fn draw<T: std::fmt::Debug>(&mut self, s: &BoxedStrategy<T>) -> Option<T> {
        s.new_tree(&mut self.runner).ok().map(|t| t.current())
    }
}

fn s(x: &str) -> String {
    x.to_string()
}

/// A top-level `max_steps` of at most [`CASE_MAX_STEPS`] (a value of the wrong type is left:
/// it is refused anyway).
fn cap_steps(doc: &mut Table) {
    match doc.get("max_steps") {
        Some(Value::Integer(m)) if *m <= CASE_MAX_STEPS => {}
        Some(Value::Integer(_)) | None => {
            doc.insert("max_steps".into(), Value::Integer(CASE_MAX_STEPS));
        }
        Some(_) => {}
    }
}

/// The same on a text: when it parses and its `max_steps` is missing or too large, the line is
/// replaced by one at the top.
fn cap_steps_text(text: &str) -> String {
    let Ok(doc) = toml::from_str::<Table>(text) else {
        return text.to_string();
    };
    match doc.get("max_steps") {
        Some(Value::Integer(m)) if *m <= CASE_MAX_STEPS => text.to_string(),
        Some(Value::Integer(_)) | None => {
            let rest: Vec<&str> = text
                .lines()
                .filter(|l| !l.trim_start().starts_with("max_steps"))
                .collect();
            format!("max_steps = {CASE_MAX_STEPS}\n{}\n", rest.join("\n"))
        }
        Some(_) => text.to_string(),
    }
}

/// File names a scenario is written to (the default log is named after the file's stem).
const NAMES: &[&str] = &[
    "s.toml",
    "my scenario.toml",
    "é.toml",
    "s",
    "s.TOML",
    "a.b.toml",
];

/// The steps a scenario text asks for, about (`steps`, or `t_final_s / dt_s`), when it parses.
fn steps_of(text: &str) -> u64 {
    let Ok(doc) = toml::from_str::<Table>(text) else {
        return 0;
    };
    let number = |k: &str| match doc.get(k) {
        Some(Value::Float(x)) => Some(*x),
        Some(Value::Integer(i)) => Some(*i as f64),
        _ => None,
    };
    let steps = match (number("steps"), number("t_final_s"), number("dt_s")) {
        (Some(n), _, _) => n,
        (None, Some(t), dt) => t / dt.unwrap_or(0.01),
        _ => 0.0,
    };
    if steps.is_finite() && steps > 0.0 {
        (steps as u64).min(CASE_MAX_STEPS as u64)
    } else {
        0
    }
}

/// Rows of an MCAP log a case records at most: a recorded row costs about 2 ms in the debug
/// build of the log, so longer runs record every k-th step (the CSV outputs follow it).
const LOG_ROWS: u64 = 20;

/// `fov run FILE --json` with random outputs and flags; `steps` is about the run's length.
fn run_args(g: &mut Gen, file: &str, steps: u64) -> Vec<String> {
    let mut a = vec![s("run"), file.to_string(), s("--json")];
    let log = match g.below(10) {
        0..=4 => {
            a.push(s("--no-log"));
            false
        }
        5..=7 => {
            a.extend([s("--out"), s("o.mcap")]);
            true
        }
        // The default log, named after the file.
        _ => true,
    };
    if g.chance(30) {
        a.extend([s("--csv"), s("p.csv")]);
    }
    if g.chance(10) {
        a.extend([s("--csv-observer"), s("q.csv")]);
    }
    if log && steps > LOG_ROWS {
        let every = steps.div_ceil(LOG_ROWS) + g.below_u64(10);
        a.extend([s("--log-every"), every.to_string()]);
    } else if g.chance(15) && (a.iter().any(|x| x.ends_with(".csv") || x == "--out")) {
        a.extend([s("--log-every"), (1 + g.below(40)).to_string()]);
    }
    if g.chance(10) {
        a.extend([s("--threads"), g.below(4).to_string()]);
    }
    if g.chance(8) {
        a.extend([s("--kernel"), g.pick(&["exact", "fast"]).to_string()]);
    }
    if g.chance(10) {
        a.push(s("-q"));
    }
    a
}

fn scenario_case(g: &mut Gen, st: &Strategies) -> Case {
    let mut doc = g.draw(&st.scenarios).unwrap_or_default();
    cap_steps(&mut doc);
    let text = toml::to_string(&doc).unwrap_or_default();
    let name = g.pick(NAMES);
    if g.chance(12) {
        let mut args = vec![s("check-graph"), name.to_string()];
        if g.chance(50) {
            args.push(s("--json"));
        }
        let stdout = if args.len() == 3 {
            Stdout::Json
        } else {
            Stdout::Text
        };
        return Case {
            kind: "graph",
            args,
            files: vec![(name.to_string(), text.into_bytes())],
            env: Vec::new(),
            stdout,
            limit: Duration::from_secs(30),
        };
    }
    let steps = steps_of(&text);
    Case {
        kind: "scenario",
        args: run_args(g, name, steps),
        files: vec![(name.to_string(), text.into_bytes())],
        env: Vec::new(),
        stdout: Stdout::Json,
        limit: Duration::from_secs(30),
    }
}

/// A built-in with a short horizon (`t_final_s` and `steps` made small), then mutated.
fn mutated_case(g: &mut Gen, st: &Strategies) -> Case {
    let k = g.draw(&st.builtin).unwrap_or(0);
    let (_, original) = BUILTINS[k];
    let short: String = original
        .lines()
        .map(|l| {
            if l.starts_with("t_final_s = ") {
                s("t_final_s = 0.3")
            } else if l.starts_with("steps = ") {
                s("steps = 30")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let mut text = format!("max_steps = {CASE_MAX_STEPS}\n{short}\n");
    for m in g.draw(&st.mutations).unwrap_or_default() {
        text = apply(&text, &m);
    }
    let text = cap_steps_text(&text);
    let name = g.pick(NAMES);
    let steps = steps_of(&text);
    Case {
        kind: "mutated",
        args: run_args(g, name, steps),
        files: vec![(name.to_string(), text.into_bytes())],
        env: Vec::new(),
        stdout: Stdout::Json,
        limit: Duration::from_secs(30),
    }
}

/// Random factors whose draws are valid for every base, and some that are refused at load.
const RANDOM_FACTORS: &[&str] = &[
    "[[random]]\npath = \"control.k_p\"\nuniform = { low = 0.5, high = 2.0 }\n",
    "[[random]]\npath = \"control.k_theta\"\nuniform = { low = 0.5, high = 3.0 }\n",
    "[[random]]\npath = \"fov.range_m\"\nuniform = { low = 6.0, high = 9.0 }\n",
    "[[random]]\npath = \"control.k_p\"\nuniform = { low = 1.0, high = 0.0 }\n",
    "[[random]]\npath = \"control.k_p\"\nnormal = { mean = 1.0, std = -1.0 }\n",
    "[[random]]\npath = \"control.k_p\"\n",
    "[[random]]\npath = \"x[\"\nuniform = { low = 1.0, high = 2.0 }\n",
];

/// `fov campaign SPEC --out out` with few runs and random flags.
fn campaign_args(g: &mut Gen, spec: &str) -> (Vec<String>, Stdout) {
    let mut a = vec![s("campaign"), spec.to_string(), s("--out"), s("out")];
    // Always `--runs`: a spec's own `runs` may be huge.
    let runs = if g.chance(92) {
        (1 + g.below(2)).to_string()
    } else {
        g.pick(&["0", "-1", "abc", "18446744073709551616", "1e2", ""])
            .to_string()
    };
    a.extend([s("--runs"), runs]);
    a.extend([
        s("--threads"),
        if g.chance(95) {
            (1 + g.below(2)).to_string()
        } else {
            g.pick(&["0", "100000", "-2", "x"]).to_string()
        },
    ]);
    if g.chance(10) {
        let seed = g.pick(&[
            "0",
            "7",
            "9223372036854775807",
            "18446744073709551615",
            "-1",
        ]);
        a.extend([s("--seed"), seed.to_string()]);
    }
    if g.chance(10) {
        let shard = g.pick(&["0/2", "1/2", "2/2", "0/0", "1", "a/b", "0/1"]);
        a.extend([s("--shard"), shard.to_string()]);
    }
    if g.chance(6) {
        let runs = g.pick(&["0", "0,0", "99", "0,1", "x"]);
        a.extend([s("--log-runs"), runs.to_string()]);
    }
    if g.chance(5) {
        a.push(g.pick(&["--force", "--resume"]).to_string());
    }
    let json = g.chance(40);
    if json {
        a.push(s("--json"));
    }
    (a, if json { Stdout::Json } else { Stdout::Text })
}

fn spec_case(g: &mut Gen, st: &Strategies) -> Case {
    let mut doc = g.draw(&st.specs).unwrap_or_default();
    // A short horizon (the bases run 250 s), unless the value is broken on purpose.
    match doc.get("t_final_s") {
        Some(Value::Float(x)) if !x.is_finite() || *x <= 0.0 => {}
        Some(Value::Float(_)) | None => {
            let t = 0.05 + 0.05 * g.below(6) as f64;
            doc.insert("t_final_s".into(), Value::Float(t));
        }
        Some(_) => {}
    }
    doc.remove("random");
    let mut text = toml::to_string(&doc).unwrap_or_default();
    for _ in 0..g.below(3) {
        text.push_str(g.pick(RANDOM_FACTORS));
    }
    let (args, stdout) = campaign_args(g, "spec.toml");
    Case {
        kind: "campaign",
        args,
        files: vec![(s("spec.toml"), text.into_bytes())],
        env: Vec::new(),
        stdout,
        limit: Duration::from_secs(60),
    }
}

/// A shipped spec with a short horizon, mutated.
fn spec_mutated_case(g: &mut Gen, st: &Strategies) -> Case {
    let name = g.pick(&["leader-speed", "paper-faults", "sensor-noise"]);
    let path = crate::spec_gen::campaigns_dir().join(format!("{name}.toml"));
    let original = std::fs::read_to_string(path).expect("a shipped spec");
    let mut text: String = original
        .lines()
        .map(|l| {
            if l.starts_with("t_final_s = ") {
                s("t_final_s = 0.2")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    // A third as shipped (with a short horizon), the others mutated.
    if g.chance(67) {
        for m in g.draw(&st.spec_mutations).unwrap_or_default() {
            text = apply(&text, &m);
        }
    }
    // A horizon the mutations made long is made short again.
    if let Ok(doc) = toml::from_str::<Table>(&text) {
        let long = match doc.get("t_final_s") {
            Some(Value::Float(x)) => x.is_finite() && *x > 5.0,
            Some(Value::Integer(x)) => *x > 5,
            Some(_) => false,
            None => true,
        };
        if long {
            let rest: Vec<&str> = text
                .lines()
                .filter(|l| !l.starts_with("t_final_s"))
                .collect();
            text = format!("t_final_s = 0.2\n{}\n", rest.join("\n"));
        }
    }
    let file = format!("{name}.toml");
    let (args, stdout) = campaign_args(g, &file);
    Case {
        kind: "campaign",
        args,
        files: vec![(file, text.into_bytes())],
        env: Vec::new(),
        stdout,
        limit: Duration::from_secs(60),
    }
}

/// Values of `--edges`: good lists, and broken ones.
fn edges(g: &mut Gen, n: usize) -> String {
    match g.below(10) {
        0..=5 => {
            let k = g.below(12);
            (0..k)
                .map(|_| format!("{}-{}", 1 + g.below(n.max(1)), 1 + g.below(n.max(1))))
                .collect::<Vec<_>>()
                .join(",")
        }
        _ => g
            .pick(&[
                "",
                ",",
                "1-",
                "-",
                "-1-2",
                "1--2",
                "a-b",
                "1-1",
                "0-1",
                "1-99",
                "1-2,1-2",
                " 1 - 2 ",
                "1-2,,2-3",
                "1-18446744073709551616",
                "1-2;2-3",
                "1→2",
                "1-2-3",
                "1e3-2",
            ])
            .to_string(),
    }
}

fn graph_case(g: &mut Gen) -> Case {
    let n = 1 + g.below(12);
    let robots = if g.chance(80) {
        n.to_string()
    } else {
        g.pick(&[
            "0",
            "-1",
            "abc",
            "",
            "1e3",
            "18446744073709551616",
            "10000001",
            "1000000",
            " 3",
            "+3",
        ])
        .to_string()
    };
    let mut args = vec![s("check-graph")];
    if g.chance(90) {
        args.extend([s("--robots"), robots]);
    }
    if g.chance(90) {
        let e = edges(g, n);
        args.push(format!("--edges={e}"));
    }
    if g.chance(5) {
        args.push(s("paper"));
    }
    let json = g.chance(50);
    if json {
        args.push(s("--json"));
    }
    Case {
        kind: "graph",
        args,
        files: Vec::new(),
        env: Vec::new(),
        stdout: if json { Stdout::Json } else { Stdout::Text },
        limit: Duration::from_secs(30),
    }
}

fn show_case(g: &mut Gen) -> Case {
    let name = if g.chance(60) {
        BUILTINS[g.below(BUILTINS.len())].0.to_string()
    } else {
        g.pick(&[
            "",
            "Paper",
            "paper ",
            "paper.toml",
            "nope",
            "../paper",
            "é",
            "🤖",
            "-",
            "paper-nominal2",
            "x\ty",
        ])
        .to_string()
    };
    Case {
        kind: "show",
        args: vec![s("show"), name],
        files: Vec::new(),
        env: Vec::new(),
        stdout: Stdout::Toml,
        limit: Duration::from_secs(20),
    }
}

const NUMBERS: &[&str] = &[
    "1", "2", "0.5", "0", "-1", "-0.5", "nan", "NaN", "inf", "-inf", "1e308", "1e-308", "5e-324",
    "1e400", "abc", "", " 2", "2,0", "0x10", "1_000", "3.0", "10", "100",
];

fn design_case(g: &mut Gen) -> Case {
    // A third of the cases a design that exists (a nonsingular A, γ above its bound, r > 0):
    // its SDPs take about 0.1 s each.
    if g.chance(35) {
        let a = g.pick(&[
            "1",
            "2",
            "0.5",
            "-1",
            "1,0,0,1",
            "2,0,0,3",
            "-2,0,0,-3",
            "1,0.5,0,2",
        ]);
        let mut args = vec![s("design-observer"), format!("--a={a}")];
        if g.chance(70) {
            args.push(format!("--gamma={}", g.pick(&["3", "5", "10", "20"])));
        }
        if g.chance(50) {
            args.push(format!("--r={}", g.pick(&["0.1", "0.5", "1", "0.01"])));
        }
        let json = g.chance(50);
        if json {
            args.push(s("--json"));
        }
        return Case {
            kind: "design",
            args,
            files: Vec::new(),
            env: Vec::new(),
            stdout: if json { Stdout::Json } else { Stdout::Text },
            limit: Duration::from_secs(30),
        };
    }
    let a = if g.chance(50) {
        g.pick(NUMBERS).to_string()
    } else {
        g.pick(&[
            "1,0,0,1",
            "1,2,3,4",
            "0,1,-1,0",
            "1,0,0,0",
            "1,2,3",
            "1,2,3,4,5",
            ",,,",
            "1,,2,3",
            "nan,0,0,1",
            "1e308,0,0,1e308",
            "1;0;0;1",
            "-2,0,0,-3",
        ])
        .to_string()
    };
    let mut args = vec![s("design-observer")];
    if g.chance(95) {
        args.push(format!("--a={a}"));
    }
    for flag in ["--gamma", "--r"] {
        if g.chance(60) {
            args.push(format!("{flag}={}", g.pick(NUMBERS)));
        }
    }
    let json = g.chance(50);
    if json {
        args.push(s("--json"));
    }
    Case {
        kind: "design",
        args,
        files: Vec::new(),
        env: Vec::new(),
        stdout: if json { Stdout::Json } else { Stdout::Text },
        limit: Duration::from_secs(30),
    }
}

/// A small valid scenario and spec, for the flag cases.
pub(crate) const OK_SCENARIO: &str = "name = \"ok\"\nt_final_s = 0.2\nedges = [[1, 2]]\n\n[[robots]]\nposition_m = [0.0, 0.0]\n\n[[robots]]\nposition_m = [3.0, 0.0]\n";
pub(crate) const OK_SPEC: &str =
    "base = \"ok.toml\"\nruns = 1\n\n[[grid]]\npath = \"control.k_p\"\nlevels = [1.0, 2.0]\n";

/// Values given to flags.
const VALUES: &[&str] = &[
    "",
    "-1",
    "0",
    "1",
    "3",
    "abc",
    "1e3",
    "nan",
    "inf",
    "-",
    "18446744073709551616",
    "0x10",
    " 1",
    "1,2",
    "é",
    "99999999999999999999999999999999999999",
    "o.mcap",
    "o.csv",
    "dir",
    "sub/x.csv",
    "/dev/full",
    "/dev/null",
    "ok.toml",
    ".",
    "exact",
    "fast",
    "0/2",
    "1/1",
];

const BOOL_FLAGS: &[(&str, &[&str])] = &[
    (
        "run",
        // Not `--live-wait` nor `--realtime`: with `--live` they wait for a viewer, or pace the
        // run to the wall clock, as asked.
        &["--no-log", "--json", "-q", "--quiet"],
    ),
    ("campaign", &["--resume", "--force", "--json"]),
    ("check-graph", &["--json"]),
    ("design-observer", &["--json"]),
    ("campaign-merge", &["--force", "--json"]),
];

const VALUE_FLAGS: &[(&str, &[&str])] = &[
    (
        "run",
        &[
            "--out",
            "--log-every",
            "--record-every",
            "--threads",
            "--kernel",
            "--csv",
            "--csv-observer",
            "--port",
            "--live-rate-hz",
            "--live-grace-s",
        ],
    ),
    (
        "campaign",
        &[
            "--runs",
            "--threads",
            "--seed",
            "--out",
            "--shard",
            "--log-runs",
        ],
    ),
    ("check-graph", &["--robots", "--edges"]),
    ("design-observer", &["--a", "--gamma", "--r"]),
    ("campaign-merge", &["--out"]),
    ("show", &[]),
    ("scenarios", &[]),
];

fn flags_for<'a>(table: &'a [(&str, &'a [&str])], cmd: &str) -> &'a [&'a str] {
    table
        .iter()
        .find(|(c, _)| *c == cmd)
        .map_or(&[][..], |(_, f)| f)
}

/// A valid command line, then one to four edits: unknown flags, bad or missing values,
/// duplicates, flags of another command, a removed argument, `--help`.
fn flags_case(g: &mut Gen) -> Case {
    let cmd = g.pick(&[
        "run",
        "run",
        "run",
        "campaign",
        "campaign",
        "check-graph",
        "design-observer",
        "show",
        "scenarios",
        "campaign-merge",
    ]);
    let mut args: Vec<String> = match cmd {
        "run" => vec![s("run"), s("ok.toml"), s("--no-log"), s("--json")],
        "campaign" => vec![
            s("campaign"),
            s("ok-spec.toml"),
            s("--out"),
            s("out"),
            s("--threads"),
            s("1"),
        ],
        "check-graph" => vec![
            s("check-graph"),
            s("--robots"),
            s("3"),
            s("--edges"),
            s("1-2"),
        ],
        "design-observer" => vec![s("design-observer"), s("--a"), s("1")],
        "show" => vec![s("show"), s("paper")],
        "scenarios" => vec![s("scenarios")],
        _ => vec![s("campaign-merge"), s("dir"), s("--out"), s("merged")],
    };
    for _ in 0..1 + g.below(4) {
        let values = flags_for(VALUE_FLAGS, cmd);
        let bools = flags_for(BOOL_FLAGS, cmd);
        let at = 1 + g.below(args.len());
        match g.below(11) {
            0 => {
                let f = g.pick(&[
                    "--bogus",
                    "-x",
                    "--Out",
                    "--json=1",
                    "---",
                    "--",
                    "-",
                    "--no-log=yes",
                    "--=",
                    "-qq",
                    "--live",
                ]);
                if f == "--live" {
                    // The live view serves a port and waits: only with a grace of 0.
                    args.extend([
                        s("--live"),
                        s("--port"),
                        s("0"),
                        s("--live-grace-s"),
                        s("0"),
                    ]);
                } else {
                    args.insert(at, f.to_string());
                }
            }
            1 | 2 if !values.is_empty() => {
                let f = g.pick(values);
                let v = g.pick(VALUES);
                if g.chance(50) {
                    args.extend([f.to_string(), v.to_string()]);
                } else {
                    args.push(format!("{f}={v}"));
                }
            }
            // A flag without its value, at the end.
            3 if !values.is_empty() => args.push(g.pick(values).to_string()),
            // A flag given twice.
            4 => {
                let flagged: Vec<usize> = (0..args.len())
                    .filter(|&i| args[i].starts_with('-'))
                    .collect();
                if !flagged.is_empty() {
                    let i = g.pick(&flagged);
                    let mut dup = vec![args[i].clone()];
                    if i + 1 < args.len() && !args[i + 1].starts_with('-') {
                        dup.push(args[i + 1].clone());
                    }
                    args.extend(dup);
                }
            }
            5 if !bools.is_empty() => args.push(g.pick(bools).to_string()),
            // A flag of another command.
            6 => {
                let f = g.pick(&[
                    "--runs", "--robots", "--gamma", "--csv", "--shard", "--edges",
                ]);
                args.extend([f.to_string(), s("2")]);
            }
            7 if args.len() > 1 => {
                args.remove(at.min(args.len() - 1).max(1));
            }
            8 => args.insert(at, g.pick(VALUES).to_string()),
            9 if g.chance(30) => {
                args.push(g.pick(&["--help", "-h", "--version", "-V"]).to_string())
            }
            _ => {
                let v = g.pick(VALUES);
                args.insert(at, v.to_string());
            }
        }
    }
    // A run of `paper` (what `fov run` runs without a scenario) takes minutes with its log in
    // the debug build: the scenario stays.
    if args.first().is_some_and(|c| c == "run") && !args.iter().any(|a| a == "ok.toml") {
        args.insert(1, s("ok.toml"));
    }
    let help = args
        .iter()
        .any(|a| ["--help", "-h", "--version", "-V"].contains(&a.as_str()));
    let json = args.iter().filter(|a| *a == "--json").count() == 1 && !help;
    let stdout = if json && args.first().is_some_and(|c| c != "show") {
        Stdout::Json
    } else if !help && args.first().is_some_and(|c| c == "show") {
        Stdout::Toml
    } else {
        Stdout::Text
    };
    Case {
        kind: "flags",
        args,
        files: vec![
            (s("ok.toml"), OK_SCENARIO.as_bytes().to_vec()),
            (s("ok-spec.toml"), OK_SPEC.as_bytes().to_vec()),
        ],
        env: Vec::new(),
        stdout,
        limit: Duration::from_secs(60),
    }
}

/// Bytes that are not text, or text that is not TOML.
fn garbage(g: &mut Gen) -> Vec<u8> {
    let n = 1 + g.below(4096);
    let mut bytes: Vec<u8> = (0..n).map(|_| g.below(256) as u8).collect();
    if g.chance(30) {
        // Valid UTF-8 that starts like a scenario.
        let mut t = b"name = \"x\"\nt_final_s = 0.1\n".to_vec();
        t.extend(
            bytes
                .iter()
                .map(|b| b"[]{}=\"'#.,\n\t 1e-a\0"[*b as usize % 17]),
        );
        bytes = t;
    }
    bytes
}

/// Special files as the input of `run`, `campaign` and `check-graph`.
fn special_case(g: &mut Gen, shared: &Shared) -> Case {
    let cmd = g.pick(&["run", "run", "campaign", "check-graph"]);
    let mut files = Vec::new();
    let mut env = Vec::new();
    let input = match g.below(12) {
        0 => {
            env.push((
                s("FOV_INPUT_TIMEOUT_S"),
                g.pick(&["0.2", "0.5", "1"]).to_string(),
            ));
            shared.fifo.clone()
        }
        1 => s("/dev/zero"),
        2 => s("dir"),
        3 => {
            if g.chance(40) {
                // Within the size limit: the parser's memory is what refuses it.
                env.push((s("FOV_MAX_INPUT_BYTES"), s("200000000")));
            }
            shared.huge.clone()
        }
        4 => g
            .pick(&["nope.toml", "/no/such/dir/x.toml", "sub/", ""])
            .to_string(),
        5 => {
            files.push((s("empty.toml"), Vec::new()));
            s("empty.toml")
        }
        6 | 7 => {
            files.push((s("bin.toml"), garbage(g)));
            s("bin.toml")
        }
        8 => s("-"),
        9 => s("/dev/null"),
        10 => {
            let mut t = vec![0xEF, 0xBB, 0xBF];
            t.extend_from_slice(OK_SCENARIO.as_bytes());
            if g.chance(50) {
                t.extend_from_slice(b"\0");
            }
            files.push((s("bom.toml"), t));
            s("bom.toml")
        }
        _ => {
            // A bad limit in the environment.
            let (var, v) = g.pick(&[
                ("FOV_MAX_INPUT_BYTES", "lots"),
                ("FOV_MAX_INPUT_BYTES", "0"),
                ("FOV_MAX_INPUT_BYTES", "-1"),
                ("FOV_MAX_INPUT_BYTES", "10"),
                ("FOV_INPUT_TIMEOUT_S", "0"),
                ("FOV_INPUT_TIMEOUT_S", "nan"),
                ("FOV_INPUT_TIMEOUT_S", "1e7"),
            ]);
            env.push((var.to_string(), v.to_string()));
            files.push((s("ok.toml"), OK_SCENARIO.as_bytes().to_vec()));
            s("ok.toml")
        }
    };
    let (args, stdout) = match cmd {
        "run" => (
            vec![s("run"), input, s("--no-log"), s("--json")],
            Stdout::Json,
        ),
        "campaign" => (
            vec![
                s("campaign"),
                input,
                s("--out"),
                s("out"),
                s("--runs"),
                s("1"),
            ],
            Stdout::Text,
        ),
        _ => (vec![s("check-graph"), input], Stdout::Text),
    };
    Case {
        kind: "special",
        args,
        files,
        env,
        stdout,
        limit: Duration::from_secs(40),
    }
}

/// The case of `seed`.
pub(crate) fn case(seed: u64, st: &Strategies, shared: &Shared) -> Case {
    let mut g = Gen::new(seed);
    match g.below(100) {
        0..=29 => scenario_case(&mut g, st),
        30..=49 => mutated_case(&mut g, st),
        50..=56 => spec_case(&mut g, st),
        57..=60 => spec_mutated_case(&mut g, st),
        61..=68 => graph_case(&mut g),
        69..=72 => show_case(&mut g),
        73..=78 => design_case(&mut g),
        79..=92 => flags_case(&mut g),
        _ => special_case(&mut g, shared),
    }
}
