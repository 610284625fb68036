//! Bad input found by a sweep of the command line, each a regression test: a full standard
//! output, a swarm larger than the process may allocate, dense matrices of a graph with many
//! robots, a design with no correct digit, fields that do not apply or repeat, and numbers
//! printed as hundreds of digits.

mod common;

use common::{Scratch, builtin_with, fov_in, refused, scratch_in, sh};
use std::path::Path;

fn scratch(name: &str) -> Scratch {
    scratch_in("refusals", name)
}

/// The path of [`builtin_with`]'s file, as an argument; the edit must change the text.
fn edited(dir: &Path, file: &str, name: &str, edit: impl Fn(String) -> String) -> String {
    let (_, before, _) = fov_in(dir, &["show", name]);
    let path = builtin_with(dir, file, name, edit);
    assert_ne!(
        std::fs::read_to_string(&path).unwrap(),
        before,
        "{file}: the edit changed nothing"
    );
    path.to_str().unwrap().to_string()
}

#[cfg(unix)]
#[test]
fn a_stdout_that_cannot_be_written_is_an_error_not_a_panic() {
    let d = scratch("stdout");
    // A file size limit of 0 makes every write to the redirected stdout fail (EFBIG).
    for cmd in [
        "show paper",
        "scenarios",
        "run paper-nominal --no-log --json",
    ] {
        let (code, _, err) = sh(
            &d,
            &format!("trap '' XFSZ; ulimit -f 0; \"$FOV\" {cmd} > out.txt"),
        );
        assert_eq!(code, 1, "{cmd}: {err}");
        assert!(!err.contains("panicked"), "{cmd}: {err}");
        assert!(
            err.contains("error: cannot write to standard output"),
            "{cmd}: {err}"
        );
    }
    // A closed pipe stays quiet (exit 141, as a Unix tool killed by SIGPIPE).
    let (code, _, err) = sh(&d, "\"$FOV\" show paper | head -c 1 > /dev/null; exit 0");
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[cfg(target_os = "linux")]
#[test]
fn a_swarm_larger_than_the_address_space_allows_is_refused_before_it_is_built() {
    let d = scratch("memory");
    let f = d.join("big.toml");
    std::fs::write(
        &f,
        "name = \"big\"\nt_final_s = 0.01\n[formation]\nkind = \"chain\"\nrobots = 10000000\nspacing_m = 3.85\n",
    )
    .unwrap();
    // 3 GB of address space: 10^7 robots need about 8 GB.
    for cmd in ["run big.toml --no-log", "check-graph big.toml"] {
        let (code, out, err) = sh(&d, &format!("ulimit -v 3000000; \"$FOV\" {cmd}"));
        assert_eq!(code, 1, "{cmd}: {err}");
        assert!(out.is_empty(), "{cmd}: {out}");
        assert!(!err.contains("memory allocation"), "{cmd}: {err}");
        assert!(err.contains("field `formation.robots`"), "{cmd}: {err}");
        assert!(err.contains("could not be reserved"), "{cmd}: {err}");
    }
    let (code, _, err) = sh(
        &d,
        "ulimit -v 3000000; \"$FOV\" check-graph --robots 10000000 --edges 1-2",
    );
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("--robots") && err.contains("could not be reserved"),
        "{err}"
    );
}

#[test]
fn check_graph_of_many_robots_and_few_edges_prints_no_dense_matrices() {
    let d = scratch("dense");
    let (code, out, err) = fov_in(&d, &["check-graph", "--robots", "200000", "--edges", "1-2"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.len() < 2000, "{} bytes", out.len());
    assert!(!out.contains("incidence B"), "{out}");
    assert!(out.contains("lambda_min"), "{out}");
    // A small graph keeps them.
    let (code, out, err) = fov_in(&d, &["check-graph", "--robots", "3", "--edges", "1-2,2-3"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("incidence B"), "{out}");
}

#[test]
fn observer_designs_outside_the_reliable_scale_are_refused_by_name() {
    let d = scratch("design");
    refused(
        &d,
        &["design-observer", "--a", "1", "--r", "1e-20"],
        &[
            "--r: expected a number between 1e-10 and 1e12",
            "found 1e-20",
        ],
    );
    refused(
        &d,
        &["design-observer", "--a", "1e300"],
        &["--a:", "found [[1e300, 0], [0, 1e300]]"],
    );
    refused(
        &d,
        &["design-observer", "--a", "1", "--gamma", "1e300"],
        &["--gamma:", "found 1e300"],
    );
    let err = refused(
        &d,
        &["design-observer", "--a", "1", "--gamma", "1e-300"],
        &["--gamma:", "γ = 1e-300"],
    );
    assert!(err.len() < 400, "{err}");
    // The scenario fields take the same refusal.
    let f = edited(&d, "hinf.toml", "paper", |t| {
        t.replace(
            "gains = \"fixed\"\nf = 2.0",
            "gains = \"hinf\"\ndesign_a = 1.0\ndesign_r = 1e-20",
        )
    });
    refused(&d, &["run", &f, "--no-log"], &["observer.design_r"]);
}

#[test]
fn fields_that_do_not_apply_or_repeat_are_refused() {
    let d = scratch("fields");
    let formation = |kind: &str, extra: &str| {
        format!(
            "name = \"f\"\nt_final_s = 0.1\n[formation]\nkind = \"{kind}\"\nrobots = 10\nspacing_m = 3.85\n{extra}"
        )
    };
    for (file, text, needles) in [
        (
            "rows.toml",
            formation("lattice", "rows = 11\n"),
            &["field `formation.rows`", "robots - 1 = 9", "found 11"][..],
        ),
        (
            "branching.toml",
            formation("chain", "branching = 2\n"),
            &["field `formation.branching`", "kind = \"tree\""][..],
        ),
        (
            "cross.toml",
            formation("tree", "cross_links = true\n"),
            &["field `formation.cross_links`", "kind = \"lattice\""][..],
        ),
        (
            "spacing.toml",
            formation("chain", "").replace("3.85", "1e-300"),
            &["field `formation.spacing_m`", "7.07106781186547"][..],
        ),
    ] {
        std::fs::write(d.join(file), text).unwrap();
        let err = refused(&d, &["run", file, "--no-log"], needles);
        assert!(err.len() < 400, "{err}");
    }
    let twice = edited(&d, "twice.toml", "paper", |t| {
        t.replace("robots = [3]", "robots = [3, 3]")
    });
    refused(
        &d,
        &["run", &twice, "--no-log"],
        &["field `faults[0].robots[1]`", "robot 3 a second time"],
    );
    let leader = edited(&d, "leader.toml", "paper", |t| {
        t.replace(
            "speed_mps = 0.1",
            "speed_mps = 0.1\nvelocity = [0.1, 0.0, 0.0]",
        )
    });
    refused(
        &d,
        &["run", &leader, "--no-log"],
        &["field `leaders[0].velocity`", "motion = \"unicycle\""],
    );
    let fixed = edited(&d, "fixed.toml", "paper", |t| {
        t.replace("gains = \"fixed\"", "gains = \"fixed\"\ndesign_gamma = 3.0")
    });
    refused(
        &d,
        &["run", &fixed, "--no-log"],
        &["field `observer.design_gamma`", "gains = \"hinf\" only"],
    );
    let hinf = edited(&d, "hinf.toml", "paper", |t| {
        t.replace("gains = \"fixed\"", "gains = \"hinf\"\ndesign_a = 1.0")
    });
    refused(
        &d,
        &["run", &hinf, "--no-log"],
        &["field `observer.f`", "gains = \"fixed\" only"],
    );
    // A signal field the signal does not read, for each signal that reads some other field.
    for (k, from, to, needles) in [
        (
            "ramp",
            "slope_per_s = 0.2",
            "slope_per_s = 0.2\namplitude = 3.0",
            &[
                "field `faults[0].amplitude`",
                "no amplitude for signal = \"ramp\" (it reads slope_per_s)",
                "found amplitude = 3",
            ][..],
        ),
        (
            "sine",
            "frequency_hz = 1.0",
            "frequency_hz = 1.0\nslope_per_s = 1e300",
            &[
                "field `faults[1].slope_per_s`",
                "(it reads amplitude, frequency_hz, phase_rad)",
                "found slope_per_s = 1e300",
            ][..],
        ),
    ] {
        let f = edited(&d, &format!("{k}.toml"), "paper", |t| t.replace(from, to));
        refused(&d, &["run", &f, "--no-log"], needles);
    }
    let constant = edited(&d, "constant.toml", "paper", |t| {
        t.replace(
            "signal = \"ramp\"\nslope_per_s = 0.2",
            "signal = \"constant\"\nvalue = 0.2\nseed = 7",
        )
    });
    refused(
        &d,
        &["run", &constant, "--no-log"],
        &[
            "field `faults[0].seed`",
            "no seed for signal = \"constant\" (it reads value)",
        ],
    );
    let edge_twice = edited(&d, "edge-twice.toml", "paper", |t| {
        format!(
            "{t}\n[[faults]]\ntarget = \"camera\"\nedges = [[2, 3], [1, 2], [2, 3]]\nsignal = \"dropout\"\n"
        )
    });
    refused(
        &d,
        &["run", &edge_twice, "--no-log"],
        &[
            "field `faults[2].edges[2]`",
            "each edge at most once",
            "edge [2, 3] a second time",
        ],
    );
    std::fs::write(
        d.join("speed.toml"),
        formation("chain", "leader_speed_mps = 0.2\n[[leaders]]\nrobot = 10\nmotion = \"unicycle\"\nspeed_mps = 0.1\n"),
    )
    .unwrap();
    refused(
        &d,
        &["run", "speed.toml", "--no-log"],
        &[
            "field `formation.leader_speed_mps`",
            "beside [[leaders]]",
            "found leader_speed_mps = 0.2 and 1 [[leaders]]",
        ],
    );
    std::fs::write(
        d.join("levels.toml"),
        "base = \"paper-nominal\"\nt_final_s = 0.1\nruns = 1\nseed = 1\n[[grid]]\npath = \"control.k_p\"\nlevels = [1.5, 2.0, 1.5]\n",
    )
    .unwrap();
    refused(
        &d,
        &["campaign", "levels.toml", "--out", "out"],
        &["grid[0].levels[2]", "the value of levels[0]"],
    );
    assert!(!d.join("out").exists(), "a refused campaign writes nothing");
}

#[test]
fn a_horizon_other_than_t_final_s_is_said() {
    let d = scratch("horizon");
    for (file, edit, needle) in [
        (
            "coarse.toml",
            "dt_s = 100.0",
            "t_final_s = 250 s is not a whole number of steps of dt_s = 100 s: the run takes 3 steps and ends at t = 300 s",
        ),
        (
            "steps.toml",
            "steps = 5\ndt_s = 0.01",
            "steps = 5 overrides t_final_s = 250 s: the run ends at t = 0.05 s",
        ),
    ] {
        let f = edited(&d, file, "paper-nominal", |t| {
            t.replace("dt_s = 0.01", edit)
        });
        let (code, _, err) = fov_in(&d, &["run", &f, "--no-log"]);
        assert_eq!(code, 0, "{err}");
        assert!(err.contains(&format!("warning: {f}: {needle}")), "{err}");
    }
    // A horizon of whole steps says nothing.
    let (code, _, err) = fov_in(&d, &["run", "matlab-n3", "--no-log"]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("warning"), "{err}");
}

#[cfg(unix)]
#[test]
fn outputs_follow_symbolic_links_and_leave_devices_and_fifos_alone() {
    let d = scratch("special");
    // A FIFO (as a device such as /dev/null) would be replaced by the renamed output.
    let (code, _, err) = sh(&d, "mkfifo fifo && \"$FOV\" run paper-nominal --out fifo");
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("found a device, FIFO or socket"), "{err}");
    use std::os::unix::fs::FileTypeExt;
    assert!(
        std::fs::symlink_metadata(d.join("fifo"))
            .unwrap()
            .file_type()
            .is_fifo()
    );
    // A link stays a link; the file it points to gets the output.
    std::fs::write(d.join("real.csv"), "old").unwrap();
    std::os::unix::fs::symlink("real.csv", d.join("link.csv")).unwrap();
    let (code, _, err) = fov_in(
        &d,
        &["run", "paper-nominal", "--no-log", "--csv", "link.csv"],
    );
    assert_eq!(code, 0, "{err}");
    assert!(
        std::fs::symlink_metadata(d.join("link.csv"))
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(
        std::fs::read_to_string(d.join("real.csv"))
            .unwrap()
            .starts_with("t,x1,y1,th1")
    );
    std::os::unix::fs::symlink("missing.mcap", d.join("dangling.mcap")).unwrap();
    refused(
        &d,
        &["run", "paper-nominal", "--out", "dangling.mcap"],
        &["a symbolic link to nothing"],
    );
}

#[test]
fn gauss_markov_faults_without_a_positive_time_constant_are_refused_by_name() {
    let d = scratch("gauss-markov");
    for (file, tail, needles) in [
        (
            "zero.toml",
            "std_dev = 0.01\ntau_s = 0.0",
            &["field `faults[0].tau_s`", "found 0"][..],
        ),
        (
            "absent.toml",
            "std_dev = 0.01",
            &["field `faults[0].tau_s`", "signal = \"gauss_markov\""][..],
        ),
        (
            "period.toml",
            "std_dev = 0.01\ntau_s = 0.1\nperiod_s = -1.0",
            &["field `faults[0].period_s`", "found -1"][..],
        ),
    ] {
        let f = edited(&d, file, "paper", |t| {
            t.replace(
                "signal = \"ramp\"\nslope_per_s = 0.2",
                &format!("signal = \"gauss_markov\"\n{tail}"),
            )
        });
        refused(&d, &["run", &f, "--no-log"], needles);
    }
    let white = edited(&d, "white.toml", "paper", |t| {
        t.replace(
            "signal = \"ramp\"\nslope_per_s = 0.2",
            "signal = \"noise\"\nstd_dev = 0.01\ntau_s = 0.1",
        )
    });
    refused(
        &d,
        &["run", &white, "--no-log"],
        &["field `faults[0].tau_s`", "signal = \"gauss_markov\""],
    );
}

/// `fov run` checks the room a run takes beside the swarm's own bytes (address space for
/// reserved capacity, thread stacks and arenas): a chain of 2·10⁵ robots under a 500 MB
/// address-space limit aborted before.
#[test]
fn a_run_checks_its_address_space_before_it_is_built() {
    let d = scratch("room");
    std::fs::write(
        d.join("chain.toml"),
        "name = \"c\"\nt_final_s = 0.05\n[formation]\nkind = \"chain\"\nrobots = 200000\nspacing_m = 3.85\n",
    )
    .unwrap();
    let (code, out, err) = sh(&d, "ulimit -v 500000; \"$FOV\" run chain.toml --no-log");
    assert_eq!(code, 1, "{err}");
    assert!(out.is_empty(), "{out}");
    assert!(!err.contains("memory allocation"), "{err}");
    assert!(
        err.contains(
            "chain.toml: field `formation.robots`: expected a swarm this process can hold"
        ) && err.contains("the address space this process may still reserve, ulimit -v"),
        "{err}"
    );
}
