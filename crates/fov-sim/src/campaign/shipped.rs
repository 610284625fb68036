//! The campaigns shipped with fov (the files of `crates/fov-sim/campaigns/`), embedded in the
//! library so that `fov campaign NAME`, `fov show-campaign NAME` and `fov.campaign(NAME)` work
//! wherever fov is installed.
//!
//! A shipped campaign by name is its *self-contained text* ([`text`]): the spec file as
//! shipped, except that a base scenario given as a file (`base = "scenarios/relative-noise.toml"`,
//! relative to the campaign folder) is written into the spec as its `[base]` table. That text
//! runs from any folder, and saved to a file it is the same campaign (the same spec hash, so
//! `--resume` and `fov campaign-merge` accept either); its rows are those of the file in the
//! checkout, whose spec hash differs only by the `base` it records.

use super::{CampaignError, CampaignSpec, spec_err};
use crate::scenario::{Scenario, builtin_text};
use std::path::Path;

/// `(name, spec file text)` of every shipped campaign, in the order `fov campaigns` lists them.
pub const SHIPPED: [(&str, &str); 6] = [
    (
        "leader-speed",
        include_str!("../../campaigns/leader-speed.toml"),
    ),
    (
        "paper-faults",
        include_str!("../../campaigns/paper-faults.toml"),
    ),
    (
        "sensor-noise",
        include_str!("../../campaigns/sensor-noise.toml"),
    ),
    (
        "resilience",
        include_str!("../../campaigns/resilience.toml"),
    ),
    (
        "noise-model",
        include_str!("../../campaigns/noise-model.toml"),
    ),
    ("reactions", include_str!("../../campaigns/reactions.toml")),
];

/// The scenario files the shipped campaigns name as `base`, by that name (a path relative to
/// the campaign folder).
const BASE_FILES: [(&str, &str); 2] = [
    (
        "scenarios/paper-sensor-noise.toml",
        include_str!("../../campaigns/scenarios/paper-sensor-noise.toml"),
    ),
    (
        "scenarios/relative-noise.toml",
        include_str!("../../campaigns/scenarios/relative-noise.toml"),
    ),
];

/// The names of the shipped campaigns.
pub fn names() -> Vec<&'static str> {
    SHIPPED.iter().map(|s| s.0).collect()
}

/// The spec file of a shipped campaign as shipped (its `base` may be a path relative to the
/// campaign folder: [`text`] is the form that runs anywhere).
pub fn file(name: &str) -> Option<&'static str> {
    SHIPPED.iter().find(|s| s.0 == name).map(|s| s.1)
}

/// `(name, description)` of every shipped campaign (the spec's `description`, one line).
pub fn list() -> Vec<(&'static str, String)> {
    SHIPPED
        .iter()
        .map(|(name, text)| {
            let description = text
                .parse::<toml::Table>()
                .ok()
                .and_then(|t| t.get("description")?.as_str().map(str::to_string))
                .unwrap_or_default();
            (
                *name,
                description.split_whitespace().collect::<Vec<_>>().join(" "),
            )
        })
        .collect()
}

/// The self-contained text of a shipped campaign (see the module's documentation), or `None`
/// when `name` is not one.
pub fn text(name: &str) -> Result<Option<String>, CampaignError> {
    let Some(shipped) = file(name) else {
        return Ok(None);
    };
    let internal = |m: String| spec_err(name, format!("internal error: the shipped spec: {m}"));
    let table = shipped
        .parse::<toml::Table>()
        .map_err(|e| internal(e.to_string()))?;
    let base = table
        .get("base")
        .and_then(toml::Value::as_str)
        .ok_or_else(|| internal("no `base` name".into()))?;
    if builtin_text(base).is_some() {
        return Ok(Some(shipped.to_string()));
    }
    let (_, base_text) = BASE_FILES
        .iter()
        .find(|f| f.0 == base)
        .ok_or_else(|| internal(format!("no shipped base scenario `{base}`")))?;
    let scenario = Scenario::from_toml_str(base_text, base).map_err(|e| internal(e.to_string()))?;
    // The `base = "..."` line (a top-level key: before the first table header) gives way to a
    // comment, and the scenario follows the spec as its `[base]` table.
    let mut out = String::with_capacity(shipped.len() + 4 * base_text.len());
    let mut replaced = false;
    let mut in_tables = false;
    for line in shipped.lines() {
        let t = line.trim_start();
        in_tables |= t.starts_with('[');
        let is_base = !in_tables
            && t.strip_prefix("base")
                .is_some_and(|rest| rest.trim_start().starts_with('='));
        if is_base && !replaced {
            out.push_str(&format!(
                "# base: the scenario file `{base}` shipped with fov, written out as the [base]\n# table at the end of this file.\n"
            ));
            replaced = true;
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    if !replaced {
        return Err(internal("no `base = ...` line".into()));
    }
    #[derive(serde::Serialize)]
    struct WithBase<'a> {
        base: &'a Scenario,
    }
    let inline = toml::to_string(&WithBase { base: &scenario })
        .map_err(|e| internal(format!("cannot write the base scenario: {e}")))?;
    out.push_str(&format!(
        "\n# The base scenario (`{base}` shipped with fov, every field written out).\n{inline}"
    ));
    Ok(Some(out))
}

/// A shipped campaign's spec, from its self-contained [`text`] (errors name the campaign).
pub fn spec(name: &str) -> Result<Option<CampaignSpec>, CampaignError> {
    match text(name)? {
        Some(t) => CampaignSpec::from_toml_str(&t, name, Path::new(".")).map(Some),
        None => Ok(None),
    }
}

/// The message for `name` that is neither a shipped campaign nor a file: what was expected,
/// and the shipped names close to it.
pub fn unknown_message(name: &str) -> String {
    let all = names();
    let close = crate::words::close_names(name, &all);
    let hint = if close.is_empty() {
        format!("one of {}", all.join(", "))
    } else {
        let close: Vec<String> = close.iter().map(|n| format!("`{n}`")).collect();
        format!("did you mean {}?", close.join(" or "))
    };
    format!(
        "unknown campaign `{name}`: expected a shipped campaign (`fov campaigns` lists them) or a campaign file (no file `{name}` here): {hint}"
    )
}

/// Whether `arg` reads as a name rather than a path: no folder separator and no extension.
pub fn looks_like_name(arg: &str) -> bool {
    !arg.is_empty()
        && arg != "-"
        && !arg.contains('/')
        && !arg.contains(std::path::MAIN_SEPARATOR)
        && Path::new(arg).extension().is_none()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The checkout's campaign folder (the files [`SHIPPED`] embeds).
    fn folder() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("campaigns")
    }

    #[test]
    fn every_campaign_file_is_shipped_and_described() {
        let mut files: Vec<String> = std::fs::read_dir(folder())
            .unwrap()
            .filter_map(|e| {
                let p = e.unwrap().path();
                (p.extension()? == "toml").then(|| p.file_stem().unwrap().to_string_lossy().into())
            })
            .collect();
        files.sort();
        let mut shipped: Vec<String> = names().iter().map(|n| n.to_string()).collect();
        shipped.sort();
        assert_eq!(files, shipped);
        for (name, description) in list() {
            assert!(!description.is_empty(), "{name}");
            assert!(!description.contains('\n'), "{name}");
        }
    }

    /// The self-contained text is the campaign of the file in the checkout: the same fields and
    /// the same base scenario, value for value; only the `base` it records differs when the
    /// file names a scenario file.
    #[test]
    fn a_shipped_name_is_the_campaign_of_its_file() {
        for name in names() {
            let from_file = CampaignSpec::load(&folder().join(format!("{name}.toml"))).unwrap();
            let by_name = spec(name).unwrap().unwrap();
            assert_eq!(by_name.scenario, from_file.scenario, "{name}");
            let inline = builtin_text(&from_file.base).is_none();
            assert_eq!(
                by_name.base,
                if inline {
                    crate::campaign::INLINE_BASE
                } else {
                    from_file.base.as_str()
                },
                "{name}"
            );
            let mut same = by_name.clone();
            same.base = from_file.base.clone();
            assert_eq!(same, from_file, "{name}");
            // The text itself is the file unless the base is a file.
            assert_eq!(
                text(name).unwrap().unwrap() == file(name).unwrap(),
                !inline,
                "{name}"
            );
        }
    }

    #[test]
    fn unknown_names_get_the_close_ones() {
        let m = unknown_message("leader-sped");
        assert!(m.contains("unknown campaign `leader-sped`"), "{m}");
        assert!(m.contains("did you mean `leader-speed`?"), "{m}");
        let m = unknown_message("zzzzzz");
        assert!(m.contains("one of leader-speed, paper-faults"), "{m}");
        assert!(text("nope").unwrap().is_none());
        assert!(looks_like_name("leader-speed"));
        assert!(!looks_like_name("dir/leader-speed"));
        assert!(!looks_like_name("leader-speed.toml"));
    }
}
