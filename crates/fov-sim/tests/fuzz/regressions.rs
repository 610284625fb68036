//! Exact regressions: single inputs the fuzzing is built around

use crate::contract::{Outcome, check_toml};
use fov_sim::scenario::{Scenario, ScenarioError};

/// A small valid scenario; `extra` lines are added at the top level, `tail` after the tables.
pub(crate) fn small(top: &str, tail: &str) -> String {
    format!(
        "name = \"small\"\n{top}\nedges = [[1, 2]]\n\n[[robots]]\nposition_m = [0.0, 0.0]\n\n[[robots]]\nposition_m = [3.0, 0.0]\n\n{tail}\n"
    )
}

pub(crate) fn refused(text: &str) -> ScenarioError {
    match Scenario::from_toml_str(text, "reg.toml") {
        Ok(s) => panic!("accepted (steps {}):\n{text}", s.step_count()),
        Err(e) => e,
    }
}

#[test]
fn small_scenario_is_valid() {
    let s = Scenario::from_toml_str(&small("t_final_s = 1.0", ""), "reg.toml").unwrap();
    assert_eq!(s.step_count(), 100);
    assert_eq!(
        check_toml(&small("t_final_s = 1.0", ""), "reg.toml"),
        Ok(Outcome::Ran)
    );
}

#[test]
fn tiny_dt_is_refused_naming_t_final_and_max_steps() {
    let e = refused(&small("dt_s = 1e-300\nt_final_s = 250.0", ""));
    assert_eq!(e.field(), Some("t_final_s"), "{e}");
    let text = e.to_string();
    assert!(
        text.starts_with("reg.toml: field `t_final_s`: expected "),
        "{text}"
    );
    assert!(text.contains("max_steps"), "{text}");
}

#[test]
fn huge_dt_or_zero_steps_is_refused() {
    // 250 s / 1e6 s rounds to 0 steps: refused, not a silent 0-step run.
    let e = refused(&small("dt_s = 1e6\nt_final_s = 250.0", ""));
    assert_eq!(e.field(), Some("t_final_s"), "{e}");
    assert!(e.to_string().contains("rounds to 0"), "{e}");
    let e = refused(&small("t_final_s = 1.0\nsteps = 0", ""));
    assert_eq!(e.field(), Some("steps"), "{e}");
    let e = refused(&small("dt_s = 0.0\nt_final_s = 1.0", ""));
    assert_eq!(e.field(), Some("dt_s"), "{e}");
    // More steps than the file's own limit.
    let e = refused(&small("t_final_s = 1.0\nmax_steps = 99", ""));
    assert_eq!(e.field(), Some("t_final_s"), "{e}");
    let e = refused(&small("t_final_s = 1.0\nsteps = 100\nmax_steps = 99", ""));
    assert_eq!(e.field(), Some("steps"), "{e}");
}

#[test]
fn empty_name_is_refused_naming_name() {
    let text = small("t_final_s = 1.0", "").replace("name = \"small\"", "name = \"\"");
    let e = refused(&text);
    assert_eq!(e.field(), Some("name"), "{e}");
    assert!(
        e.to_string()
            .starts_with("reg.toml: field `name`: expected "),
        "{e}"
    );
}

#[test]
fn nan_gain_is_refused_naming_control_k_p() {
    let e = refused(&small("t_final_s = 1.0", "[control]\nk_p = nan"));
    assert_eq!(e.field(), Some("control.k_p"), "{e}");
    assert!(
        e.to_string()
            .contains("field `control.k_p`: expected a finite number > 0, found NaN"),
        "{e}"
    );
    // The same through JSON, where NaN cannot be written: the parser names the field.
    let json = r#"{"name": "j", "t_final_s": 1.0, "edges": [], "robots": [{"position_m": [0, 0]}], "control": {"k_p": null}}"#;
    let e = Scenario::from_json_str(json, "<json>").unwrap_err();
    assert!(e.to_string().contains("field `control.k_p`"), "{e}");
}

/// Found by the fuzzing (TOML and JSON disagreed): the TOML parser filled a fixed-size array
/// from the first elements of a longer one and dropped the rest.
#[test]
fn arrays_of_the_wrong_length_are_refused() {
    for (top, tail, path) in [
        (
            "t_final_s = 1.0",
            "[[leaders]]\nrobot = 1\nmotion = \"velocity\"\nvelocity = [0.1, 0.0, 0.0, \"x\"]",
            "leaders[0].velocity",
        ),
        (
            "t_final_s = 1.0",
            "[[leaders]]\nrobot = 1\nmotion = \"velocity\"\nvelocity = [0.1, 0.0]",
            "leaders[0].velocity",
        ),
        (
            "t_final_s = 1.0",
            "[observer]\nf1 = [[-1.0, 0.0, 5.0], [0.0, -1.0]]",
            "observer.f1",
        ),
        (
            "t_final_s = 1.0",
            "[observer]\nf2 = [[1.0, 0.0], [0.0, 1.0], [2.0, 2.0]]",
            "observer.f2",
        ),
    ] {
        let e = refused(&small(top, tail));
        assert!(matches!(e, ScenarioError::Parse { .. }), "{e}");
        assert!(
            e.to_string().contains(&format!("field `{path}")),
            "{path}: {e}"
        );
        assert!(e.to_string().contains("line "), "{path}: {e}");
    }
    let text = small("t_final_s = 1.0", "")
        .replace("position_m = [3.0, 0.0]", "position_m = [3.0, 0.0, 1.57]");
    let e = refused(&text);
    assert!(
        e.to_string().contains("field `robots[1].position_m`"),
        "{e}"
    );
    let text = small("t_final_s = 1.0", "").replace("edges = [[1, 2]]", "edges = [[1, 2, 3]]");
    let e = refused(&text);
    assert!(e.to_string().contains("field `edges[0]`"), "{e}");
    // The JSON form says the same.
    let json = r#"{"name": "j", "t_final_s": 1.0, "edges": [[1, 2, 1]], "robots": [{"position_m": [0, 0]}, {"position_m": [3, 0]}]}"#;
    let e = Scenario::from_json_str(json, "<json>").unwrap_err();
    assert!(e.to_string().contains("field `edges[0]`"), "{e}");
}

/// Found by the fuzzing: a heading in degrees so large that its conversion to radians
/// overflows passed validation, and the build then refused `robots[0].pose`, a field no file has.
#[test]
fn heading_deg_that_overflows_in_radians_is_refused_naming_it() {
    let text = small("t_final_s = 1.0", "").replace(
        "position_m = [0.0, 0.0]",
        "position_m = [0.0, 0.0]\nheading_deg = 1e308",
    );
    let e = refused(&text);
    assert_eq!(e.field(), Some("robots[0].heading_deg"), "{e}");
}

/// Found by the fuzzing: a half-aperture in (0, 90) degrees whose radian value is 0 (below the
/// smallest positive double) or π/2 passed validation and failed the build naming
/// `fov.half_aperture_rad`, a field no file has.
#[test]
fn half_aperture_whose_radians_leave_the_range_is_refused_naming_it() {
    for a in ["5e-324", "1e-320", "89.99999999999999"] {
        let text = small(
            "t_final_s = 1.0",
            &format!("[fov]\nhalf_aperture_deg = {a}"),
        );
        match Scenario::from_toml_str(&text, "reg.toml") {
            Ok(s) => {
                // Accepted: then it must build.
                s.build()
                    .unwrap_or_else(|e| panic!("{a}: validated but not built: {e}"));
            }
            Err(e) => assert_eq!(e.field(), Some("fov.half_aperture_deg"), "{a}: {e}"),
        }
    }
}

/// Every wild number in every numeric field of `[detector]`, `[reaction]` and `[network]`,
/// at two steps: the scenario runs, or it is refused naming that very field.
#[test]
fn wild_resilience_values_run_or_are_refused_naming_their_field() {
    use crate::values::WILD_F64;
    let fields = [
        ("detector", "window_s"),
        ("detector", "camera_sigma_m"),
        ("detector", "threshold"),
        ("reaction", "hold_s"),
        ("network", "rate_hz"),
        ("network", "delay_s"),
        ("network", "jitter_s"),
        ("network", "loss"),
    ];
    let mut refusals = 0;
    for dt in ["0.01", "0.003"] {
        for (table, key) in fields {
            for x in WILD_F64
                .iter()
                .chain(&[0.5, 0.99, 1.0, 333.3333333, 100.0, 101.0])
            {
                let value = if x.is_nan() {
                    "nan".to_string()
                } else if x.is_infinite() {
                    if *x > 0.0 { "inf" } else { "-inf" }.to_string()
                } else {
                    format!("{x:?}")
                };
                let mut tail = String::new();
                for t in ["detector", "reaction", "network"] {
                    tail.push_str(&format!("[{t}]\n"));
                    if t == table {
                        tail.push_str(&format!("{key} = {value}\n"));
                    }
                }
                let text = small(&format!("dt_s = {dt}\nt_final_s = 0.1"), &tail);
                let out = check_toml(&text, "reg.toml").unwrap_or_else(|m| panic!("{m}\n{text}"));
                if out == Outcome::Invalid {
                    let e = refused(&text);
                    let path = format!("{table}.{key}");
                    assert_eq!(e.field(), Some(path.as_str()), "{e}\n{text}");
                    refusals += 1;
                }
            }
        }
    }
    // Each field refuses zero or negative numbers and NaN, at the least.
    assert!(refusals >= 2 * fields.len() * 4, "{refusals}");
}

#[test]
fn network_at_one_message_per_step_written_rounded_is_valid() {
    let tail = "[detector]\n[network]\nrate_hz = 333.3333333\nloss = 0.2\njitter_s = 0.05\n";
    let text = small("dt_s = 0.003\nt_final_s = 0.1", tail);
    assert_eq!(check_toml(&text, "reg.toml"), Ok(Outcome::Ran));
    let e = refused(&small(
        "dt_s = 0.003\nt_final_s = 0.1",
        "[network]\nrate_hz = 334.0\n",
    ));
    assert_eq!(e.field(), Some("network.rate_hz"), "{e}");
}
