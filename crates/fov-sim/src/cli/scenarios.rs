//! `fov scenarios`, `fov show NAME`, `fov campaigns` and `fov show-campaign NAME`.

use super::Status;
use crate::campaign::shipped;
use crate::scenario::{BUILTINS, builtin_list, builtin_text};
use anyhow::Result;

/// `fov scenarios`: one line per built-in.
pub fn list() -> Result<Status> {
    for (name, desc) in builtin_list() {
        println!("{name:<22} {desc}");
    }
    Ok(0)
}

/// `fov show NAME`: the built-in's TOML text.
pub fn show(name: &str) -> Result<Status> {
    let text = builtin_text(name).ok_or_else(|| {
        anyhow::anyhow!(
            "unknown scenario `{name}`: expected one of {}",
            BUILTINS.iter().map(|b| b.0).collect::<Vec<_>>().join(", ")
        )
    })?;
    print!("{text}");
    Ok(0)
}

/// `fov campaigns`: one line per shipped campaign.
pub fn list_campaigns() -> Result<Status> {
    for (name, desc) in shipped::list() {
        println!("{name:<22} {desc}");
    }
    Ok(0)
}

/// `fov show-campaign NAME`: the shipped campaign's self-contained spec text.
pub fn show_campaign(name: &str) -> Result<Status> {
    let text = shipped::text(name)?.ok_or_else(|| {
        let all = shipped::names();
        let close = crate::words::close_names(name, &all);
        let hint = if close.is_empty() {
            String::new()
        } else {
            let close: Vec<String> = close.iter().map(|n| format!("`{n}`")).collect();
            format!(" (did you mean {}?)", close.join(" or "))
        };
        anyhow::anyhow!(
            "unknown campaign `{name}`: expected one of {}{hint}",
            all.join(", ")
        )
    })?;
    print!("{text}");
    Ok(0)
}
