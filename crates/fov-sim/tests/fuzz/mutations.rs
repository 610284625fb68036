//! Generators: edits of a file's text (built-in scenarios, shipped campaign specs)

use fov_sim::scenario::BUILTINS;
use proptest::prelude::*;

/// Tokens a number or a value is replaced with.
pub(crate) const TOKENS: &[&str] = &[
    "nan",
    "-nan",
    "inf",
    "-inf",
    "+inf",
    "-1",
    "0",
    "0.0",
    "-0.0",
    "1e400",
    "-1e400",
    "1e-400",
    "1e300",
    "1e-300",
    "5e-324",
    "1e6",
    "89.99999999999999",
    "\"x\"",
    "\"\"",
    "[]",
    "{}",
    "true",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551616",
    "100000000000",
    "0x10",
    "1_000",
    "\"",
    "[",
    "1979-05-27",
    "'nan'",
    "[1, 2, 3]",
    "[[1, 2]]",
    "{ a = 1 }",
    "[0.0, 0.0, 0.0, 0.0]",
    "\"hinf\"",
    "\"rk4\"",
    "\"paper\"",
    "\"noise\"",
    "\"unicycle\"",
];

/// Lines inserted into a scenario file.
pub(crate) const SCENARIO_LINES: &[&str] = &[
    "max_steps = 3",
    "max_steps = 0",
    "max_steps = 1000000000001",
    "steps = 0",
    "steps = 1",
    "steps = 5",
    "dt_s = 1e-300",
    "dt_s = 1e6",
    "dt_s = 1e300",
    "t_final_s = 1e300",
    "t_final_s = 0.0",
    "name = \"\"",
    "name = \"a/b\"",
    "integrator = \"rk4\"",
    "bogus = 1",
    "edges = [[1, 1]]",
    "edges = [[1, 99]]",
    "[compat]\nlagged_mask_and_spring = true",
    "[compat]\nspring_rest_length_m = 1e300",
    "[compat]\nleader_feedforward = \"matlab-cumulative\"",
    "[[robots]]\nposition_m = [1e300, 0.0]",
    "[[robots]]\nposition_m = [0.0, 0.0]\nheading_deg = 1e308",
    "[[robots]]",
    "[[faults]]\ntarget = \"sensor\"\nrobots = [1]\nsignal = \"noise\"\nstd_dev = 1e300",
    "[[faults]]\ntarget = \"actuator\"\nrobots = [1, 2]\nsignal = \"sine\"\namplitude = 1e300\nfrequency_hz = 1e300",
    "[[faults]]\ntarget = \"sensor\"\nrobots = [2]\nsignal = \"noise\"\nstd_dev = 1.0\nperiod_s = 5e-324",
    "[[faults]]\ntarget = \"sensor\"\nrobots = [1]\nsignal = \"ramp\"",
    "[[faults]]\ntarget = \"sensor\"\nrobots = []\nsignal = \"step\"\nvalue = 1.0",
    "[[leaders]]\nrobot = 1\nmotion = \"velocity\"",
    "[[leaders]]\nrobot = 2\nmotion = \"unicycle\"\nspeed_mps = 1e300",
    "[adaptive]\nmode = \"paper\"",
    "[adaptive]\nk_min = 30.0",
    "[adaptive]\nmode = \"off\"\nw_max = 5e-324\neps_alpha = 1e300",
    "[observer]\nf = 1e300",
    "[observer]\nf = -1e300\ndrive_with_w = true",
    "[observer]\nf1 = [[1e300, 0.0], [0.0, 1e300]]",
    "[fov]\nhalf_aperture_deg = 5e-324",
    "[fov]\nrange_m = 1e-300",
    "[control]\nk_p = 1e300\nk_theta = 1e300",
    "[control]\nedge_margin_m = 1e300",
    "[potentials]\nsigma_sq_m2 = 5e-324\nlookahead_m = 1e300",
];

/// One edit of a file's text.
#[derive(Debug, Clone)]
pub(crate) enum Mutation {
    DeleteLine(usize),
    DuplicateLine(usize),
    SwapLines(usize, usize),
    /// The k-th number of the text becomes a token.
    ReplaceNumber(usize, &'static str),
    /// The value of the k-th `key = value` line becomes a token.
    ReplaceValue(usize, &'static str),
    InsertLine(usize, &'static str),
    Truncate(usize),
    InsertText(usize, String),
    DeleteBytes(usize, usize),
}

pub(crate) fn floor_char(s: &str, mut at: usize) -> usize {
    at = at.min(s.len());
    while !s.is_char_boundary(at) {
        at -= 1;
    }
    at
}

/// Byte ranges of the numbers in `s` (a digit run with sign, point, exponent).
pub(crate) fn numbers(s: &str) -> Vec<(usize, usize)> {
    let b = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit()
            && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'));
        if starts {
            let mut j = i;
            while j < b.len() && (b[j].is_ascii_digit() || b"._eE+-".contains(&b[j])) {
                j += 1;
            }
            let start = if i > 0 && b[i - 1] == b'-' { i - 1 } else { i };
            out.push((start, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

pub(crate) fn apply(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let n = lines.len().max(1);
    let join = |lines: Vec<String>| lines.join("\n") + "\n";
    match m {
        Mutation::DeleteLine(k) => {
            if !lines.is_empty() {
                lines.remove(k % n);
            }
            join(lines)
        }
        Mutation::DuplicateLine(k) => {
            if !lines.is_empty() {
                let l = lines[k % n].clone();
                lines.insert(k % n, l);
            }
            join(lines)
        }
        Mutation::SwapLines(a, b) => {
            if !lines.is_empty() {
                lines.swap(a % n, b % n);
            }
            join(lines)
        }
        Mutation::ReplaceNumber(k, tok) => {
            let nums = numbers(text);
            if nums.is_empty() {
                return text.to_string();
            }
            let (a, b) = nums[k % nums.len()];
            format!("{}{tok}{}", &text[..a], &text[b..])
        }
        Mutation::ReplaceValue(k, tok) => {
            let keyed: Vec<usize> = (0..lines.len())
                .filter(|&i| lines[i].contains(" = "))
                .collect();
            if keyed.is_empty() {
                return text.to_string();
            }
            let i = keyed[k % keyed.len()];
            let key = lines[i].split(" = ").next().unwrap_or("").to_string();
            lines[i] = format!("{key} = {tok}");
            join(lines)
        }
        Mutation::InsertLine(k, line) => {
            lines.insert(k % (lines.len() + 1), line.to_string());
            join(lines)
        }
        Mutation::Truncate(at) => text[..floor_char(text, *at % (text.len() + 1))].to_string(),
        Mutation::InsertText(at, t) => {
            let at = floor_char(text, *at % (text.len() + 1));
            format!("{}{t}{}", &text[..at], &text[at..])
        }
        Mutation::DeleteBytes(at, len) => {
            let a = floor_char(text, *at % (text.len() + 1));
            let b = floor_char(text, a + len % 40);
            format!("{}{}", &text[..a], &text[b..])
        }
    }
}

/// Text of the kind a broken file holds: syntax characters, quotes, control bytes, non-ASCII.
pub(crate) fn garbage_text() -> BoxedStrategy<String> {
    const CHARS: &[char] = &[
        '[', ']', '{', '}', '=', '"', '\'', '#', '.', ',', '\n', '\t', '\r', '\0', '\u{7f}',
        '\u{feff}', 'é', '🤖', 'a', '1', '-', '+', 'e', ' ', '\\',
    ];
    prop::collection::vec(prop::sample::select(CHARS), 1..12)
        .prop_map(|v| v.into_iter().collect())
        .boxed()
}

pub(crate) fn mutation(lines: &'static [&'static str]) -> BoxedStrategy<Mutation> {
    let tok = prop::sample::select(TOKENS);
    prop_oneof![
        2 => any::<usize>().prop_map(Mutation::DeleteLine),
        1 => any::<usize>().prop_map(Mutation::DuplicateLine),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        4 => (any::<usize>(), tok.clone()).prop_map(|(k, t)| Mutation::ReplaceNumber(k, t)),
        3 => (any::<usize>(), tok).prop_map(|(k, t)| Mutation::ReplaceValue(k, t)),
        3 => (any::<usize>(), prop::sample::select(lines)).prop_map(|(k, l)| Mutation::InsertLine(k, l)),
        1 => any::<usize>().prop_map(Mutation::Truncate),
        1 => (any::<usize>(), garbage_text()).prop_map(|(k, t)| Mutation::InsertText(k, t)),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, l)| Mutation::DeleteBytes(a, l)),
    ]
    .boxed()
}

/// The built-ins, the H∞ one rarely (each of its loads solves the design).
pub(crate) fn builtin_index() -> BoxedStrategy<usize> {
    let weights: Vec<(u32, BoxedStrategy<usize>)> = BUILTINS
        .iter()
        .enumerate()
        .map(|(k, (name, _))| {
            (
                if *name == "paper-seed-observer" {
                    1
                } else {
                    12
                },
                Just(k).boxed(),
            )
        })
        .collect();
    proptest::strategy::Union::new_weighted(weights).boxed()
}
