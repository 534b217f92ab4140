//! What the machine has: memory available to a new process and free space on a file's
//! disk, so that work that cannot fit is refused before it starts.

use std::path::Path;

/// Bytes of memory available (Linux: `MemAvailable` in `/proc/meminfo`, capped by a cgroup
/// limit when one is set); `None` when it cannot be told.
pub fn available_memory() -> Option<u64> {
    let mut bytes = proc_kib("/proc/meminfo", "MemAvailable:")? * 1024;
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

/// The most memory this process has held so far (Linux: `VmHWM` in `/proc/self/status`);
/// `None` when it cannot be told.
pub fn peak_memory() -> Option<u64> {
    Some(proc_kib("/proc/self/status", "VmHWM:")? * 1024)
}

/// The number (kB) on the line of `file` that starts with `key`, as /proc writes them.
fn proc_kib(file: &str, key: &str) -> Option<u64> {
    std::fs::read_to_string(file)
        .ok()?
        .lines()
        .find(|l| l.starts_with(key))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

/// A size in bytes from text such as "512M", "2G", "1.5GiB", "300 MB" or "0" (K, M, G, T are
/// powers of 1024, with or without "iB" or "B"). A number other than 0 needs its unit.
pub fn parse_size(text: &str) -> std::result::Result<u64, String> {
    let t = text.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (number, unit) = (&t[..split], t[split..].trim());
    let x: f64 = number
        .parse()
        .map_err(|_| format!("'{text}' is not a size: write it as 512M, 2G or 1.5GiB"))?;
    let power = match unit
        .to_ascii_uppercase()
        .trim_end_matches('B')
        .trim_end_matches('I')
    {
        "" if x == 0.0 => 0,
        "" => {
            return Err(format!(
                "'{text}' has no unit: write 512M, 2G or 1.5GiB (0 streams always)"
            ))
        }
        "K" => 1,
        "M" => 2,
        "G" => 3,
        "T" => 4,
        _ => {
            return Err(format!(
                "'{text}': the unit '{unit}' is not K, M, G or T (powers of 1024)"
            ))
        }
    };
    let bytes = x * 1024f64.powi(power);
    if !(0.0..1.8e19).contains(&bytes) {
        return Err(format!("'{text}' is out of range"));
    }
    Ok(bytes as u64)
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
        assert!(peak_memory().is_some_and(|m| m > 1 << 16));
        assert_eq!(parse_size("0"), Ok(0));
        assert_eq!(parse_size("512M"), Ok(512 << 20));
        assert_eq!(parse_size("2G"), Ok(2 << 30));
        assert_eq!(parse_size("1.5GiB"), Ok(3 << 29));
        assert_eq!(parse_size(" 300 MB "), Ok(300 << 20));
        assert_eq!(parse_size("4k"), Ok(4096));
        for bad in ["", "2", "x", "2X", "-1G", "1e9G"] {
            assert!(parse_size(bad).is_err(), "{bad}");
        }
        assert!(free_disk(Path::new("x")).is_some());
        assert_eq!(human(2_500_000_000), "2.5 GB");
    }
}
