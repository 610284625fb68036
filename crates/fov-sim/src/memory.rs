//! How much memory this process can still take, known before the work starts.
//!
//! Three limits bound it, and the smallest one binds:
//!
//! - the memory the kernel says is available (`MemAvailable` in `/proc/meminfo`: free memory
//!   plus what it can reclaim without swapping);
//! - the process's control group: `memory.max` less `memory.current` (cgroup v2), or
//!   `memory.limit_in_bytes` less `memory.usage_in_bytes` (cgroup v1), where a limit is set;
//! - the address space the process may still reserve (`ulimit -v`, and the kernel's overcommit
//!   rule), probed by reserving it with [`Vec::try_reserve_exact`]: the reservation touches no
//!   page and is given back at once.
//!
//! [`available_bytes`] gives the first two (the numbers a file states); [`check`] tests a need
//! against all three and [`how_many`] finds how many equal parts fit. On systems without these
//! files the first two are unknown and only the probe remains.

use std::path::Path;

/// The limit that binds a [`Shortfall`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limit {
    /// `MemAvailable` in `/proc/meminfo`.
    MemAvailable,
    /// The control group's memory limit less its usage.
    Cgroup,
    /// The address space the process can still reserve (`ulimit -v`, overcommit).
    AddressSpace,
}

impl Limit {
    /// Where the limit comes from, in the user's words.
    pub fn words(self) -> &'static str {
        match self {
            Self::MemAvailable => "MemAvailable in /proc/meminfo",
            Self::Cgroup => "the control group's memory limit less its usage",
            Self::AddressSpace => "the address space this process may still reserve, ulimit -v",
        }
    }
}

/// A need that does not fit: how much was needed, how much is available, and which limit says
/// so.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shortfall {
    /// Bytes needed.
    pub need_bytes: u64,
    /// Bytes available under `limit`.
    pub available_bytes: u64,
    /// The limit that binds.
    pub limit: Limit,
}

impl std::fmt::Display for Shortfall {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "about {} needed, but {} available ({})",
            gb(self.need_bytes),
            gb(self.available_bytes),
            self.limit.words()
        )
    }
}

/// Bytes in short form: `1.6 GB`, `420 MB`.
pub fn gb(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else {
        format!("{:.0} MB", (b / 1e6).max(1.0))
    }
}

/// The bytes this process can still use as the system states them: the smallest of
/// `MemAvailable` and the control group's headroom; `None` when neither is known.
pub fn available_bytes() -> Option<u64> {
    stated().map(|(b, _)| b)
}

/// [`available_bytes`] with the limit it comes from.
fn stated() -> Option<(u64, Limit)> {
    let mem = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| mem_available(&t))
        .map(|b| (b, Limit::MemAvailable));
    let cg = cgroup_headroom().map(|b| (b, Limit::Cgroup));
    [mem, cg].into_iter().flatten().min_by_key(|(b, _)| *b)
}

/// `MemAvailable` of a `/proc/meminfo` text, in bytes.
fn mem_available(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let mut words = line.split_whitespace().skip(1);
    let n: u64 = words.next()?.parse().ok()?;
    match words.next() {
        Some("kB") => n.checked_mul(1024),
        None => Some(n),
        Some(_) => None,
    }
}

/// A limit file's value: bytes, or `None` for `max` (no limit), a limit beyond 2^62 (cgroup v1
/// writes "no limit" as a huge number) or an unreadable file.
fn limit_value(text: &str) -> Option<u64> {
    let t = text.trim();
    if t == "max" {
        return None;
    }
    t.parse::<u64>().ok().filter(|&b| b < 1 << 62)
}

/// The control group's limit less its usage (v2, then v1), where a limit is set.
fn cgroup_headroom() -> Option<u64> {
    let own = std::fs::read_to_string("/proc/self/cgroup").unwrap_or_default();
    let v2 = own
        .lines()
        .find_map(|l| l.strip_prefix("0::"))
        .map(|p| Path::new("/sys/fs/cgroup").join(p.trim_start_matches('/')));
    let v1 = own
        .lines()
        .find_map(|l| l.split_once(":memory:").map(|(_, p)| p.to_string()))
        .map(|p| Path::new("/sys/fs/cgroup/memory").join(p.trim_start_matches('/')));
    let read = |d: &Path, limit: &str, usage: &str| -> Option<u64> {
        let max = limit_value(&std::fs::read_to_string(d.join(limit)).ok()?)?;
        let used = std::fs::read_to_string(d.join(usage))
            .ok()
            .and_then(|t| t.trim().parse::<u64>().ok())
            .unwrap_or(0);
        Some(max.saturating_sub(used))
    };
    // The folder of the process's own group, then the root of the group namespace.
    let v2_dirs = v2
        .into_iter()
        .chain([Path::new("/sys/fs/cgroup").to_path_buf()]);
    let v1_dirs = v1
        .into_iter()
        .chain([Path::new("/sys/fs/cgroup/memory").to_path_buf()]);
    v2_dirs
        .filter_map(|d| read(&d, "memory.max", "memory.current"))
        .chain(v1_dirs.filter_map(|d| read(&d, "memory.limit_in_bytes", "memory.usage_in_bytes")))
        .min()
}

/// Whether `bytes` of address space can be reserved now (nothing is touched; the reservation
/// is given back at once). The probe behind [`check_with`], and the one the scenario's and
/// the parser's own checks ask.
pub fn reservable(bytes: u64) -> bool {
    let Ok(n) = usize::try_from(bytes) else {
        return false;
    };
    Vec::<u8>::new().try_reserve_exact(n).is_ok()
}

/// The largest reservable amount below `upper` (within 1 %), for messages.
fn largest_reservable(upper: u64) -> u64 {
    let (mut lo, mut hi) = (0u64, upper);
    while hi - lo > (hi / 100).max(1 << 20) {
        let mid = lo + (hi - lo) / 2;
        if reservable(mid) { lo = mid } else { hi = mid }
    }
    lo
}

/// The bytes this process may still use, all three limits applied: [`available_bytes`], cut
/// to the largest amount of address space that can be reserved now (within 1 %). A budget for
/// work that checks its allocations as it goes (`fov check-graph`'s Theorem 1 test).
pub fn usable_bytes() -> u64 {
    // 2^47 bytes: the user address space of x86-64 and AArch64 Linux.
    let upper = available_bytes().unwrap_or(1 << 47);
    if reservable(upper) {
        upper
    } else {
        largest_reservable(upper)
    }
}

/// Checks `need_bytes` against the stated limits ([`available_bytes`]) and the address space.
pub fn check(need_bytes: u64) -> Result<(), Shortfall> {
    check_with(need_bytes, need_bytes)
}

/// [`check`] of `need_bytes` of memory that takes `address_bytes` of address space (more than
/// it touches: allocator arenas, thread stacks, capacity reserved ahead). The stated limits
/// bound the memory, the probe the address space.
pub fn check_with(need_bytes: u64, address_bytes: u64) -> Result<(), Shortfall> {
    if let Some((available_bytes, limit)) = stated()
        && need_bytes > available_bytes
    {
        return Err(Shortfall {
            need_bytes,
            available_bytes,
            limit,
        });
    }
    if !reservable(address_bytes) {
        return Err(Shortfall {
            need_bytes: address_bytes,
            available_bytes: largest_reservable(address_bytes),
            limit: Limit::AddressSpace,
        });
    }
    Ok(())
}

/// The largest k in 1 ..= `want` such that k parts of `per_part_bytes`, each taking
/// `per_part_address_bytes` of address space, fit ([`check_with`]), and the shortfall of k + 1
/// parts when k < `want`. One part is taken to fit (the caller checks it, as [`check`] of
/// `per_part_bytes`).
pub fn how_many(
    per_part_bytes: u64,
    per_part_address_bytes: u64,
    want: usize,
) -> (usize, Option<Shortfall>) {
    let fits = |k: usize| {
        let k = k as u64;
        check_with(
            per_part_bytes.saturating_mul(k),
            per_part_address_bytes.saturating_mul(k),
        )
    };
    if want <= 1 {
        return (1, None);
    }
    let Err(mut short) = fits(want) else {
        return (want, None);
    };
    // k = lo fits (or is 1), k = hi does not.
    let (mut lo, mut hi) = (1usize, want);
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        match fits(mid) {
            Ok(()) => lo = mid,
            Err(e) => {
                hi = mid;
                short = e;
            }
        }
    }
    (lo, Some(short))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn meminfo_and_limit_files_are_read_in_bytes() {
        let t = "MemTotal:       24683716 kB\nMemFree:        10976764 kB\nMemAvailable:   23840124 kB\n";
        assert_eq!(mem_available(t), Some(23_840_124 * 1024));
        assert_eq!(mem_available("MemTotal: 1 kB\n"), None);
        assert_eq!(limit_value("max\n"), None);
        assert_eq!(limit_value("9223372036854771712\n"), None);
        assert_eq!(limit_value("2147483648\n"), Some(2_147_483_648));
        assert_eq!(limit_value("junk"), None);
    }

    #[test]
    fn what_fits_is_bounded_by_the_address_space() {
        // A few bytes always fit; more than any address space never does.
        assert!(check(4096).is_ok());
        let e = check(u64::MAX / 2).unwrap_err();
        assert!(e.available_bytes < e.need_bytes, "{e}");
        assert_eq!(how_many(4096, 4096, 8), (8, None));
        let (k, short) = how_many(4096, u64::MAX / 8, 4);
        let short = short.unwrap();
        assert_eq!((k, short.limit), (1, Limit::AddressSpace));
        assert_eq!(short.need_bytes, u64::MAX / 8 * 2);
        // Parts of a quarter of what is reservable: between 1 and 4 of them fit, never 8.
        let room = largest_reservable(u64::MAX / 4);
        let (k, _) = how_many(4096, room / 4, 8);
        assert!((1..=4).contains(&k), "{k} parts of {}", gb(room / 4));
        assert_eq!(gb(1_600_000_000), "1.6 GB");
        assert_eq!(gb(420_000_000), "420 MB");
    }
}
