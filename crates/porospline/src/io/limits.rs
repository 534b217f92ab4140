//! What the machine has: memory available to a new process and free space on a file's
//! disk, so that work that cannot fit is refused before it starts.

use std::path::Path;

/// Bytes of memory available (Linux: `MemAvailable` in `/proc/meminfo`, capped by a cgroup
/// limit when one is set); `None` when it cannot be told.
pub fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kb: u64 = info
        .lines()
        .find(|l| l.starts_with("MemAvailable:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()?;
    let mut bytes = kb * 1024;
    for f in [
        "/sys/fs/cgroup/memory.max",
        "/sys/fs/cgroup/memory/memory.limit_in_bytes",
    ] {
        if let Some(limit) = std::fs::read_to_string(f)
            .ok()
            .and_then(|s| s.trim().parse::<u64>().ok())
        {
            bytes = bytes.min(limit);
        }
    }
    Some(bytes)
}

/// Bytes free for an unprivileged user on the disk holding `path`'s folder; `None` when it
/// cannot be told.
pub fn free_disk(path: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let c = std::ffi::CString::new(dir.as_os_str().as_bytes()).ok()?;
    // SAFETY: statvfs writes into the zeroed struct; `c` is a NUL-terminated path.
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    let rc = unsafe { libc::statvfs(c.as_ptr(), &mut st) };
    (rc == 0).then(|| st.f_bavail as u64 * st.f_frsize as u64)
}

/// `bytes` as a short figure: "1.2 GB", "340 MB".
pub fn human(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.0} MB", b / 1e6)
    } else {
        format!("{:.0} kB", b / 1e3)
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn the_machine_has_memory_and_disk() {
        assert!(available_memory().is_some_and(|m| m > 1 << 20));
        assert!(free_disk(Path::new("x")).is_some());
        assert_eq!(human(2_500_000_000), "2.5 GB");
    }
}
