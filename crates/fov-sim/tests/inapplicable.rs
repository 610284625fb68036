//! Inputs that do nothing, or that the program could only refuse late, are refused up front and
//! named: H∞ design parameters out of the design's range, a sine whose angular rate overflows,
//! grid levels that name the same cell (1 and 1.0), `--log-every` without an output, a run logged
//! twice, and a campaign spec inside its own output folder.

mod common;

use common::{builtin_with, fov_in, refused, scratch_in};

#[test]
fn design_parameters_beyond_the_design_s_range_are_refused_by_the_scenario() {
    let d = scratch_in("inapplicable", "design");
    for (field, value, expected) in [
        (
            "design_r",
            "1e300",
            "field `observer.design_r`: expected a number between 1e-10 and 1e12, found 1e300",
        ),
        (
            "design_gamma",
            "1e300",
            "field `observer.design_gamma`: expected a number > 0 and at most 1e12, found 1e300",
        ),
        (
            "design_a",
            "-1e7",
            "field `observer.design_a`: expected a number of magnitude at most 1e6, found -10000000",
        ),
    ] {
        let f = builtin_with(&d, &format!("{field}.toml"), "paper-seed-observer", |t| {
            t.lines()
                .map(|l| {
                    if l.starts_with(&format!("{field} = ")) {
                        format!("{field} = {value}")
                    } else {
                        l.to_string()
                    }
                })
                .collect::<Vec<_>>()
                .join("\n")
        });
        let text = std::fs::read_to_string(&f).unwrap();
        assert!(text.contains(&format!("{field} = {value}")), "{text}");
        let err = refused(&d, &["check-graph", f.to_str().unwrap()], &[expected]);
        assert_eq!(err.lines().count(), 1, "{err}");
    }
}

#[test]
fn a_sine_whose_angular_rate_overflows_is_refused() {
    let d = scratch_in("inapplicable", "sine");
    let f = builtin_with(&d, "sine.toml", "paper", |t| {
        t.replace("frequency_hz = 1.0", "frequency_hz = 1e308")
    });
    refused(
        &d,
        &["run", f.to_str().unwrap(), "--no-log"],
        &["faults[1].frequency_hz", "2π·f is finite", "found 1e308"],
    );
}

#[test]
fn flags_that_do_nothing_and_runs_logged_twice_are_refused() {
    let d = scratch_in("inapplicable", "flags");
    refused(
        &d,
        &["run", "matlab-n3", "--no-log", "--log-every", "5"],
        &[
            "--log-every: expected an output whose rows it decimates",
            "found --no-log",
        ],
    );
    // With a CSV the decimation applies.
    let (code, _, err) = fov_in(
        &d,
        &[
            "run",
            "matlab-n3",
            "--no-log",
            "--log-every",
            "5",
            "--csv",
            "p.csv",
        ],
    );
    assert_eq!(code, 0, "{err}");
    let spec = concat!(env!("CARGO_MANIFEST_DIR"), "/campaigns/leader-speed.toml");
    refused(
        &d,
        &[
            "campaign",
            spec,
            "--runs",
            "1",
            "--log-runs",
            "1,1",
            "--out",
            "x",
        ],
        &["--log-runs: expected each run once, found run 1 again (entry 2)"],
    );
    assert!(!d.join("x").exists());
}

#[test]
fn grid_levels_that_are_the_same_number_are_refused() {
    let d = scratch_in("inapplicable", "levels");
    std::fs::write(
        d.join("c.toml"),
        "base = \"paper-nominal\"\nt_final_s = 0.1\n[[grid]]\npath = \"control.k_p\"\nlevels = [1, 1.0]\n",
    )
    .unwrap();
    refused(
        &d,
        &["campaign", "c.toml", "--out", "out"],
        &[
            "grid[0].levels[1]: expected levels that differ",
            "the value of levels[0]",
        ],
    );
}

#[test]
fn a_spec_inside_its_own_output_folder_is_never_replaced() {
    let d = scratch_in("inapplicable", "inside");
    std::fs::create_dir_all(d.join("dir")).unwrap();
    let spec = "base = \"paper-nominal\"\nt_final_s = 0.1\nruns = 1\n";
    std::fs::write(d.join("dir/campaign.toml"), spec).unwrap();
    for extra in [&[][..], &["--force"][..]] {
        let mut args = vec![
            "campaign",
            "dir/campaign.toml",
            "--out",
            "dir",
            "--threads",
            "1",
        ];
        args.extend_from_slice(extra);
        let err = refused(
            &d,
            &args,
            &["this is the campaign's spec", "choose another --out"],
        );
        assert!(!err.contains("--force to replace"), "{err}");
        assert_eq!(
            std::fs::read_to_string(d.join("dir/campaign.toml")).unwrap(),
            spec
        );
    }
}
