//! How much memory this process may still take, read before large work starts so that a job
//! too large for the machine is refused (or made smaller) with an estimate instead of ending
//! in an allocation failure, which aborts the process without a message.

/// The bytes this process may still allocate: the least of the system's available memory
/// (`MemAvailable` of /proc/meminfo), the room left under the control group's limit
/// (`memory.max` less `memory.current`, cgroup v2) and the room left under the address-space
/// limit (`ulimit -v`, less the process's current virtual size). `None` where none of them
/// can be read (not Linux).
pub fn available_bytes() -> Option<u64> {
    [meminfo_available(), cgroup_room(), address_space_room()]
        .into_iter()
        .flatten()
        .min()
}

/// A `/proc`-style "Key:   123 kB" line's value in bytes.
fn kb_field(text: &str, key: &str) -> Option<u64> {
    let rest = text.lines().find_map(|l| l.strip_prefix(key))?;
    let kb: u64 = rest.trim().trim_end_matches("kB").trim().parse().ok()?;
    Some(kb.saturating_mul(1024))
}

fn meminfo_available() -> Option<u64> {
    kb_field(
        &std::fs::read_to_string("/proc/meminfo").ok()?,
        "MemAvailable:",
    )
}

fn cgroup_room() -> Option<u64> {
    let max = std::fs::read_to_string("/sys/fs/cgroup/memory.max").ok()?;
    let max: u64 = max.trim().parse().ok()?; // "max" (no limit) does not parse
    let current: u64 = std::fs::read_to_string("/sys/fs/cgroup/memory.current")
        .ok()
        .and_then(|c| c.trim().parse().ok())
        .unwrap_or(0);
    Some(max.saturating_sub(current))
}

fn address_space_room() -> Option<u64> {
    let limits = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = limits
        .lines()
        .find(|l| l.starts_with("Max address space"))?;
    // "Max address space   <soft>   <hard>   bytes": the soft limit binds.
    let soft: u64 = line
        .trim_start_matches("Max address space")
        .split_whitespace()
        .next()?
        .parse()
        .ok()?; // "unlimited" does not parse
    let size = kb_field(
        &std::fs::read_to_string("/proc/self/status").ok()?,
        "VmSize:",
    )?;
    Some(soft.saturating_sub(size))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_parse_in_bytes() {
        let text = "MemTotal:       24000000 kB\nMemAvailable:   1000 kB\n";
        assert_eq!(kb_field(text, "MemAvailable:"), Some(1_024_000));
        assert_eq!(kb_field(text, "Missing:"), None);
    }

    #[test]
    fn this_machine_reports_some_memory() {
        let b = available_bytes().expect("Linux reports MemAvailable");
        assert!(b > 1 << 20, "{b}");
    }
}
