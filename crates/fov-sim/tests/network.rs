//! The `[network]` section: its defaults and what it builds into, the refusals naming its
//! fields, the warning when no detector sends messages over it, and campaigns that set it, set
//! `[reaction]`, and give each run its own network seed.

mod common;

use common::{builtin_with, fov_in, refused, scratch_in};
use fov_core::swarm::NetworkConfig;
use fov_sim::campaign::{self, CampaignOptions, CampaignSpec};
use fov_sim::scenario::{NetworkSection, Scenario};
use std::path::Path;

fn with_network(name: &str, section: &str) -> Result<Scenario, String> {
    let text = format!(
        "{}\n[network]\n{section}\n",
        fov_sim::scenario::builtin_text(name).unwrap()
    );
    Scenario::from_toml_str(&text, "net.toml").map_err(|e| e.to_string())
}

#[test]
fn a_network_section_builds_with_its_defaults_filled_in() {
    let s = with_network("paper-detector", "").unwrap();
    assert_eq!(s.network, Some(NetworkSection::default()));
    let b = s.build().unwrap();
    assert_eq!(b.config.network, Some(NetworkConfig::ideal(0.01)));
    assert_eq!(b.config.network.unwrap().rate_hz, 100.0);
    let s = with_network(
        "paper-detector",
        "rate_hz = 20.0\ndelay_s = 0.05\njitter_s = 0.02\nloss = 0.2\nseed = 42",
    )
    .unwrap();
    let b = s.build().unwrap();
    assert_eq!(
        b.config.network,
        Some(NetworkConfig {
            rate_hz: 20.0,
            delay_s: 0.05,
            jitter_s: 0.02,
            loss: 0.2,
            seed: 42
        })
    );
    assert!(b.warnings.is_empty(), "{:?}", b.warnings);
    // The section round-trips through the file form; without it, nothing changes.
    let again = Scenario::from_toml_str(&s.to_toml(), "again.toml").unwrap();
    assert_eq!(again, s);
    let plain = Scenario::builtin("paper-detector").unwrap();
    assert_eq!(plain.network, None);
    assert_eq!(plain.build().unwrap().config.network, None);
    assert!(!plain.to_toml().contains("[network]"));
}

#[test]
fn bad_network_values_are_refused_naming_the_field() {
    for (section, field, expected) in [
        (
            "loss = 1.0",
            "network.loss",
            "expected a probability in [0, 1)",
        ),
        ("loss = -0.1", "network.loss", "found -0.1"),
        ("loss = nan", "network.loss", "found NaN"),
        (
            "delay_s = -1.0",
            "network.delay_s",
            "expected a finite number >= 0",
        ),
        ("jitter_s = -0.5", "network.jitter_s", "found -0.5"),
        ("jitter_s = inf", "network.jitter_s", "found inf"),
        (
            "rate_hz = 0.0",
            "network.rate_hz",
            "expected a finite number > 0",
        ),
        (
            "rate_hz = 200.0",
            "network.rate_hz",
            "at most one message per step, 1/dt_s = 100 Hz, found 200",
        ),
        (
            "delay_s = 1e5",
            "network.delay_s",
            "a history of at most 1000000 steps",
        ),
        ("seed = -1", "network.seed", ""),
        ("loss = \"high\"", "network.loss", ""),
        ("bogus = 1", "network.bogus", "unknown field"),
    ] {
        let e = with_network("paper-detector", section).unwrap_err();
        assert!(e.contains(&format!("field `{field}`")), "{section}: {e}");
        assert!(e.contains(expected), "{section}: {e}");
    }
    // rate_hz = 1/dt_s written with a rounded inverse is one message per step.
    let s = Scenario::from_toml_str(
        &format!(
            "{}\n[network]\nrate_hz = 333.3333333\n",
            fov_sim::scenario::builtin_text("paper-detector")
                .unwrap()
                .replace("dt_s = 0.01", "dt_s = 0.003")
        ),
        "n.toml",
    )
    .unwrap();
    assert!(s.build().is_ok());
    // On the command line: exit 1, the field named, no panic.
    let d = scratch_in("network", "refused");
    let f = builtin_with(&d, "lossy.toml", "paper-detector", |t| {
        format!("{t}\n[network]\nloss = 1.5\n")
    });
    refused(
        &d,
        &["run", f.to_str().unwrap(), "--no-log"],
        &[
            "field `network.loss`: expected a probability in [0, 1)",
            "found 1.5",
        ],
    );
}

#[test]
fn a_network_without_a_detector_is_announced_as_inert() {
    let d = scratch_in("network", "inert");
    let warning =
        "[network] carries the detector's messages, and there is no [detector]: it has no effect";
    let f = builtin_with(&d, "plain.toml", "paper-nominal", |t| {
        format!("{t}\n[network]\nloss = 0.1\n")
    });
    let (code, _, err) = fov_in(&d, &["run", f.to_str().unwrap(), "--no-log", "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.lines()
            .any(|l| l.starts_with("warning: ") && l.ends_with(warning)),
        "{err}"
    );
    let s = with_network("paper-detector", "loss = 0.1").unwrap();
    assert!(s.build().unwrap().warnings.is_empty());
}

fn spec(text: &str) -> CampaignSpec {
    CampaignSpec::from_toml_str(text, "net.toml", Path::new(".")).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn campaigns_set_network_and_reaction_tables_and_reseed_the_network_per_run() {
    let s = spec(
        r#"
base = "paper-detector"
t_final_s = 0.5
runs = 2
seed = 11
[[grid]]
name = "network"
cases = [
  { label = "lossy", set = { "network" = { loss = 0.2, delay_s = 0.05 } } },
  { label = "seeded table", set = { "network" = { loss = 0.2, seed = 7 } } },
  { label = "seed path", set = { "network.loss" = 0.1, "network.seed" = 9 } },
  { label = "ideal", remove = ["network"] },
]
[[grid]]
name = "reaction"
cases = [
  { label = "hold 1 s", set = { "reaction" = { hold_s = 1.0, camera = "off" } } },
]
"#,
    );
    let result = campaign::run_campaign(
        &s,
        &CampaignOptions {
            threads: Some(1),
            ..CampaignOptions::default()
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(result.rows.len(), 8);
    let sc = |run: u64| campaign::replay(&s, run).unwrap().0;
    let derived = |run: usize| result.rows[run].seed;
    // Cells interleave: runs 0 and 4 are the two replicates of "lossy".
    for run in [0u64, 4] {
        let n = sc(run).network.unwrap();
        assert_eq!((n.loss, n.delay_s), (Some(0.2), Some(0.05)));
        assert_eq!(n.seed, Some(derived(run as usize)), "run {run}");
    }
    assert_ne!(derived(0), derived(4));
    assert_eq!(sc(1).network.unwrap().seed, Some(7));
    assert_eq!(sc(5).network.unwrap().seed, Some(7));
    assert_eq!(sc(2).network.unwrap().seed, Some(9));
    assert_eq!(sc(2).network.unwrap().loss, Some(0.1));
    assert_eq!(sc(3).network, None);
    for run in 0..8 {
        let r = sc(run).reaction.unwrap();
        assert_eq!(r.hold_s, Some(1.0), "run {run}");
        let b = sc(run).build().unwrap();
        assert_eq!(
            b.config.reaction.unwrap().camera,
            fov_core::swarm::CameraReaction::Off
        );
    }
    // Without reseeding the base's seed stays; a path factor on the seed is kept.
    let s = spec(
        "base = \"paper-detector\"\nt_final_s = 0.5\nreseed_noise = false\n[[grid]]\npath = \"network.loss\"\nlevels = [0.0, 0.3]\n",
    );
    assert_eq!(
        campaign::replay(&s, 1).unwrap().0.network.unwrap().seed,
        None
    );
    let s = spec(
        "base = \"paper-detector\"\nt_final_s = 0.5\n[[grid]]\npath = \"network.seed\"\nlevels = [1, 2]\n",
    );
    assert_eq!(
        campaign::replay(&s, 1).unwrap().0.network.unwrap().seed,
        Some(2)
    );
    // A bad level names the spec field and the scenario field.
    let e = CampaignSpec::from_toml_str(
        "base = \"paper-detector\"\n[[grid]]\npath = \"network.loss\"\nlevels = [0.1, 1.0]\n",
        "bad.toml",
        Path::new("."),
    )
    .map(|_| ())
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("grid[0].levels[1]") && e.contains("field `network.loss`"),
        "{e}"
    );
    let e = CampaignSpec::from_toml_str(
        "base = \"paper-nominal\"\n[[grid]]\npath = \"reaction.hold_s\"\nlevels = [1.0]\n",
        "bad.toml",
        Path::new("."),
    )
    .map(|_| ())
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("field `reaction`") && e.contains("[detector]"),
        "{e}"
    );
}
