//! Fuzz of the `fov` command as a user runs it: generated command lines (scenario files, campaign
//! specs, `check-graph`, `show`, `design-observer`, random flags and values, special files as
//! the input), each run as a process under a memory limit (`ulimit -v`) and a wall-clock limit,
//! and SIGINT/SIGTERM/SIGHUP at random moments of long runs, campaigns and graph reports.
//!
//! Every case ends with a correct run (exit 0, the JSON summary parses, every output complete)
//! or a clear refusal (exit 1, 2 or 3, a message on stderr without panics, allocation failures
//! or Rust type names, in lines of at most about 200 characters); see `check`. Each case comes
//! from its 64-bit seed alone (`cases`); the seeds of failing cases are appended to
//! `tests/cli_fuzz/regressions.txt`, which is replayed first on the next run.
//!
//! Environment: `FOV_CLI_FUZZ_SEED` (master seed, decimal or 0x-hex; default fixed),
//! `FOV_CLI_FUZZ_CASES` (number of generated cases, default 10 000), `FOV_CLI_FUZZ_CASE` (run
//! only the case of this seed, printing its command, files and output), `FOV_CLI_FUZZ_TRACE`
//! (print every case's command and the first line of its stderr).
//!
//! The generators are those of the in-process fuzz (`tests/fuzz/`), shared by path.

#[path = "../fuzz/mutations.rs"]
#[allow(dead_code)]
mod mutations;
#[path = "../fuzz/scenario_gen.rs"]
#[allow(dead_code)]
mod scenario_gen;
#[path = "../fuzz/spec_gen.rs"]
#[allow(dead_code)]
mod spec_gen;
#[path = "../fuzz/values.rs"]
#[allow(dead_code)]
mod values;

mod cases;
mod check;
mod exec;
mod signals;

use cases::{Case, Shared, Strategies};
use check::{Outcome, check};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Generated cases per `cargo test`.
const CASES: usize = 10_000;
/// Worker threads, each running one `fov` process at a time.
const THREADS: usize = 2;
/// The default master seed.
const MASTER_SEED: u64 = 0x00f0_c11f_0220_0001;
/// Signal cases per (target, signal).
const SIGNAL_MOMENTS: usize = 3;

fn regressions_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/cli_fuzz/regressions.txt")
}

/// The seeds in the regressions file (the first word of each line that is not a comment).
fn regression_seeds() -> Vec<u64> {
    let text = std::fs::read_to_string(regressions_file()).unwrap_or_default();
    text.lines()
        .filter_map(|l| l.split_whitespace().next())
        .filter(|w| !w.starts_with('#'))
        .filter_map(parse_seed)
        .collect()
}

fn parse_seed(s: &str) -> Option<u64> {
    match s.strip_prefix("0x") {
        Some(h) => u64::from_str_radix(h, 16).ok(),
        None => s.parse().ok(),
    }
}

/// SplitMix64: the seed of case `i` from the master seed.
fn case_seed(master: u64, i: u64) -> u64 {
    let mut z = master.wrapping_add(i.wrapping_add(1).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

fn env_number(var: &str) -> Option<u64> {
    std::env::var(var).ok().map(|v| {
        parse_seed(v.trim()).unwrap_or_else(|| panic!("{var}: expected a number, found `{v}`"))
    })
}

/// The case's folder, emptied, with a sub-folder `dir` and the shipped campaign scenarios
/// under `scenarios` (the relative base of some generated specs).
fn fresh_dir(dir: &Path) {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir.join("dir")).expect("a scratch folder");
    let scenarios = spec_gen::campaigns_dir().join("scenarios");
    std::os::unix::fs::symlink(scenarios, dir.join("scenarios")).expect("a symbolic link");
}

/// The shared special inputs: a FIFO and a 100 MB scenario-like file.
fn shared_inputs(root: &Path) -> Shared {
    let fifo = root.join("fifo.toml");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success());
    assert!(made, "mkfifo failed");
    let huge = root.join("huge.toml");
    let mut text = String::from("name = \"huge\"\nt_final_s = 0.1\nedges = []\n");
    let robot = "\n[[robots]]\nposition_m = [1.0, 2.0]\nheading_rad = 0.5\n";
    text.reserve(100_000_000);
    while text.len() < 100_000_000 {
        text.push_str(robot);
    }
    std::fs::write(&huge, text).expect("the huge file is written");
    Shared {
        fifo: fifo.to_string_lossy().into_owned(),
        huge: huge.to_string_lossy().into_owned(),
    }
}

/// A failing case, with what is needed to reproduce it.
struct Failure {
    seed: u64,
    case: Case,
    message: String,
}

/// Runs one case in `dir`.
fn run_case(case: &Case, dir: &Path) -> (Result<Outcome, String>, exec::Ended) {
    fresh_dir(dir);
    let mut inputs = Vec::new();
    for (name, bytes) in &case.files {
        let p = dir.join(name);
        std::fs::write(&p, bytes).expect("the case folder is writable");
        inputs.push(p);
    }
    let ended = exec::run(dir, &case.args, &case.env, case.limit);
    let mut r = check(&ended, case.stdout, dir, &inputs);
    if r.is_ok() && matches!(case.kind, "scenario" | "mutated") {
        r = check::run_outputs_agree(&case.args, &ended, dir).and(r);
    }
    (r, ended)
}

fn describe(f: &Failure) -> String {
    let mut s = format!(
        "case {:#018x} ({}): {}\n  command: fov {:?}\n  environment: {:?}\n",
        f.seed, f.case.kind, f.message, f.case.args, f.case.env
    );
    for (name, bytes) in &f.case.files {
        let text = String::from_utf8_lossy(bytes);
        let shown: String = text.chars().take(3000).collect();
        s.push_str(&format!("  --- {name} ---\n{shown}\n"));
    }
    s
}

/// Appends the seeds of `failures` to the regressions file (those not there yet).
fn keep_seeds(failures: &[Failure]) {
    let known = regression_seeds();
    let mut text = std::fs::read_to_string(regressions_file()).unwrap_or_default();
    for f in failures {
        if !known.contains(&f.seed) {
            let first = f.message.lines().next().unwrap_or("");
            let first: String = first.chars().take(100).collect();
            text.push_str(&format!("{:#018x} # {}: {first}\n", f.seed, f.case.kind));
        }
    }
    let _ = std::fs::write(regressions_file(), text);
}

#[test]
fn the_command_line_runs_or_refuses_clearly() {
    let t0 = Instant::now();
    let root = tempfile::Builder::new()
        .prefix("fov-cli-fuzz-")
        .tempdir()
        .expect("a temporary folder");
    let shared = shared_inputs(root.path());
    let master = env_number("FOV_CLI_FUZZ_SEED").unwrap_or(MASTER_SEED);
    if let Some(seed) = env_number("FOV_CLI_FUZZ_CASE") {
        let st = Strategies::new();
        let case = cases::case(seed, &st, &shared);
        let dir = root.path().join("one");
        let (r, ended) = run_case(&case, &dir);
        eprintln!(
            "case {seed:#018x}: fov {:?} (env {:?})\n  {:?} after {:.3} s\n--- stdout ---\n{}\n--- stderr ---\n{}",
            case.args,
            case.env,
            ended.code,
            ended.elapsed.as_secs_f64(),
            String::from_utf8_lossy(&ended.stdout),
            String::from_utf8_lossy(&ended.stderr)
        );
        if let Err(m) = r {
            panic!(
                "{}",
                describe(&Failure {
                    seed,
                    case,
                    message: m
                })
            );
        }
        return;
    }
    let count = env_number("FOV_CLI_FUZZ_CASES").map_or(CASES, |n| n as usize);
    let mut seeds = regression_seeds();
    let replayed = seeds.len();
    seeds.extend((0..count as u64).map(|i| case_seed(master, i)));
    eprintln!("cli fuzz: master seed {master:#x}, {replayed} regression seeds, then {count} cases");

    let trace = std::env::var_os("FOV_CLI_FUZZ_TRACE").is_some();
    let next = AtomicUsize::new(0);
    let failures = Mutex::new(Vec::<Failure>::new());
    let tally = Mutex::new(BTreeMap::<(&'static str, String), u32>::new());
    let slowest = Mutex::new((Duration::ZERO, String::new()));
    let busy = Mutex::new(BTreeMap::<&'static str, f64>::new());
    std::thread::scope(|scope| {
        for w in 0..THREADS {
            let (next, failures, tally, slowest, busy, seeds, shared) =
                (&next, &failures, &tally, &slowest, &busy, &seeds, &shared);
            let dir = root.path().join(format!("w{w}"));
            scope.spawn(move || {
                let st = Strategies::new();
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&seed) = seeds.get(i) else { break };
                    let case = cases::case(seed, &st, shared);
                    let (r, ended) = run_case(&case, &dir);
                    if trace {
                        let err = String::from_utf8_lossy(&ended.stderr);
                        eprintln!(
                            "cli fuzz: {seed:#018x} {} {:?} -> {:?}: {}",
                            case.kind,
                            case.args,
                            ended.code,
                            err.lines().next().unwrap_or("")
                        );
                    }
                    let outcome = match &r {
                        Ok(o) => format!("{o:?}").to_lowercase(),
                        Err(_) => "FAILED".to_string(),
                    };
                    *tally
                        .lock()
                        .unwrap()
                        .entry((case.kind, outcome))
                        .or_default() += 1;
                    *busy.lock().unwrap().entry(case.kind).or_default() +=
                        ended.elapsed.as_secs_f64();
                    {
                        let mut s = slowest.lock().unwrap();
                        if ended.elapsed > s.0 {
                            *s = (ended.elapsed, format!("{seed:#018x} fov {:?}", case.args));
                        }
                    }
                    if let Err(message) = r {
                        let f = Failure {
                            seed,
                            case,
                            message,
                        };
                        eprintln!("cli fuzz: FAILED {}", describe(&f));
                        failures.lock().unwrap().push(f);
                    }
                }
            });
        }
    });
    let cases_s = t0.elapsed().as_secs_f64();

    // The signal matrix: every target, signal and a few random moments.
    let mut plan = Vec::new();
    for (t, target) in signals::TARGETS.iter().enumerate() {
        for (k, sig) in signals::SIGNALS.iter().enumerate() {
            for m in 0..SIGNAL_MOMENTS {
                let n = ((t * signals::SIGNALS.len() + k) * SIGNAL_MOMENTS + m) as u64;
                plan.push((*target, *sig, case_seed(master ^ 0x5167, n)));
            }
        }
    }
    let next = AtomicUsize::new(0);
    let signal_results = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for w in 0..THREADS {
            let (next, plan, results) = (&next, &plan, &signal_results);
            let dir = root.path().join(format!("s{w}"));
            scope.spawn(move || {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&(target, sig, seed)) = plan.get(i) else {
                        break;
                    };
                    fresh_dir(&dir);
                    let r = signals::signal_case(&dir, target, sig, seed);
                    if let Err(m) = &r.result {
                        eprintln!("cli fuzz: FAILED signal case {}: {m}", r.label);
                    }
                    results.lock().unwrap().push(r);
                }
            });
        }
    });
    let signal_results = signal_results.into_inner().unwrap();

    // The tally: cases per kind and outcome, the signal cases, the slowest stop.
    let tally = tally.into_inner().unwrap();
    let mut kinds = BTreeMap::<&str, u32>::new();
    let mut outcomes = BTreeMap::<&str, u32>::new();
    for ((kind, outcome), n) in &tally {
        *kinds.entry(kind).or_default() += n;
        *outcomes.entry(outcome.as_str()).or_default() += n;
    }
    let mut signal_outcomes = BTreeMap::<String, u32>::new();
    for r in &signal_results {
        let key = match &r.result {
            Ok(what) => what.to_string(),
            Err(_) => "FAILED".to_string(),
        };
        *signal_outcomes.entry(key).or_default() += 1;
    }
    let worst_stop = signal_results
        .iter()
        .max_by_key(|r| r.stop)
        .map(|r| format!("{:.2} s ({})", r.stop.as_secs_f64(), r.label))
        .unwrap_or_default();
    let slowest = slowest.into_inner().unwrap();
    let busy: BTreeMap<&str, String> = busy
        .into_inner()
        .unwrap()
        .into_iter()
        .map(|(k, s)| (k, format!("{s:.0} s")))
        .collect();
    // The tally, one line, on stderr past the test harness's capture (shown on success too).
    let line = format!(
        "cli fuzz: {} cases in {cases_s:.0} s {kinds:?} -> {outcomes:?}; slowest case {:.2} s ({}); {} signal cases {signal_outcomes:?}, slowest stop {worst_stop}; process time {busy:?}; {:.0} s in all\n",
        seeds.len(),
        slowest.0.as_secs_f64(),
        slowest.1,
        signal_results.len(),
        t0.elapsed().as_secs_f64()
    );
    {
        use std::io::Write;
        let _ = std::io::stderr().lock().write_all(line.as_bytes());
    }
    eprintln!("cli fuzz: by kind and outcome {tally:?}");

    let failures = failures.into_inner().unwrap();
    let signal_failures: Vec<String> = signal_results
        .iter()
        .filter_map(|r| r.result.as_ref().err().map(|m| format!("{}: {m}", r.label)))
        .collect();
    if !failures.is_empty() {
        keep_seeds(&failures);
    }
    assert!(
        failures.is_empty() && signal_failures.is_empty(),
        "{} of {} cases failed (their seeds are kept in {}), and {} signal cases:\n{}\n{}",
        failures.len(),
        seeds.len(),
        regressions_file().display(),
        signal_failures.len(),
        failures
            .iter()
            .take(10)
            .map(describe)
            .collect::<Vec<_>>()
            .join("\n"),
        signal_failures.join("\n")
    );
    // The generator reaches both sides of the contract for every kind.
    for kind in [
        "scenario", "mutated", "campaign", "graph", "flags", "design", "show",
    ] {
        for outcome in ["ran", "refused"] {
            let n = tally
                .get(&(kind, outcome.to_string()))
                .copied()
                .unwrap_or(0);
            assert!(
                count < 2000 || n > 0,
                "no `{kind}` case {outcome}: {tally:?}"
            );
        }
    }
}
