//! A real `porospline generate` killed by SIGINT, SIGTERM and SIGKILL, both while it computes
//! and while it writes, leaves the earlier output intact and no other file behind.
#![cfg(target_os = "linux")]

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const OLD: &str = "the earlier output\n";

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Whether `pid` has a file open in `dir` (an unnamed O_TMPFILE shows as `dir/#N (deleted)`).
fn writes_into(pid: u32, dir: &Path) -> bool {
    let dir = std::fs::canonicalize(dir).unwrap();
    let Ok(fds) = std::fs::read_dir(format!("/proc/{pid}/fd")) else {
        return false;
    };
    fds.filter_map(|e| std::fs::read_link(e.ok()?.path()).ok())
        .any(|t| t.starts_with(&dir))
}

fn spawn(dir: &Path, fallback: bool) -> Child {
    let mut c = Command::new(env!("CARGO_BIN_EXE_porospline"));
    c.current_dir(dir)
        .args([
            "generate",
            "--resolution",
            "80,320,80",
            "-o",
            "a.stl",
            "--report",
            "a.json",
            "-q",
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        // Writing 140 MB in 1 MiB pieces, 40 ms each: about 5 s of writing to land a signal in.
        .env("POROSPLINE_TEST_WRITE_DELAY_MS", "40");
    if fallback {
        c.env("POROSPLINE_NO_O_TMPFILE", "1");
    }
    c.spawn().expect("run porospline")
}

/// Waits until `pid` writes into `dir` (or fails after 60 s).
fn wait_for_writing(child: &mut Child, dir: &Path) {
    let start = Instant::now();
    loop {
        while !writes_into(child.id(), dir) {
            assert!(
                child.try_wait().unwrap().is_none(),
                "porospline ended before it wrote"
            );
            assert!(start.elapsed() < Duration::from_secs(60), "never wrote");
            std::thread::sleep(Duration::from_millis(5));
        }
        // The check that the folder takes files opens one for an instant before the work:
        // a file still open 50 ms later is the output being written.
        std::thread::sleep(Duration::from_millis(50));
        if writes_into(child.id(), dir) {
            break;
        }
    }
    // Well inside the write: a few pieces are in the temporary file.
    std::thread::sleep(Duration::from_millis(300));
    assert!(writes_into(child.id(), dir), "the write ended too soon");
}

fn kill_and_check(dir: &Path, mut child: Child, signal: i32, what: &str) {
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as i32, signal) }, 0);
    let status = child.wait().unwrap();
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(status.signal(), Some(signal), "{what}: {status:?}");
    assert_eq!(
        std::fs::read_to_string(dir.join("a.stl")).unwrap(),
        OLD,
        "{what}: the earlier file changed"
    );
    assert_eq!(files_in(dir), ["a.stl"], "{what}: files left behind");
}

fn fresh() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a.stl"), OLD).unwrap();
    dir
}

#[test]
fn signals_while_computing_leave_nothing() {
    for (signal, name) in [
        (libc::SIGINT, "SIGINT"),
        (libc::SIGTERM, "SIGTERM"),
        (libc::SIGKILL, "SIGKILL"),
    ] {
        let dir = fresh();
        let child = spawn(dir.path(), false);
        // Generating 2.8 million triangles takes far longer than this.
        std::thread::sleep(Duration::from_millis(100));
        assert!(
            !writes_into(child.id(), dir.path()),
            "{name}: already writing after 100 ms"
        );
        kill_and_check(
            dir.path(),
            child,
            signal,
            &format!("{name} while computing"),
        );
    }
}

#[test]
fn signals_while_writing_leave_the_earlier_file() {
    for (signal, name) in [
        (libc::SIGINT, "SIGINT"),
        (libc::SIGTERM, "SIGTERM"),
        (libc::SIGKILL, "SIGKILL"),
    ] {
        let dir = fresh();
        let mut child = spawn(dir.path(), false);
        wait_for_writing(&mut child, dir.path());
        kill_and_check(dir.path(), child, signal, &format!("{name} while writing"));
    }
}

#[test]
fn without_o_tmpfile_the_signal_handler_removes_the_named_temporary() {
    for (signal, name) in [(libc::SIGINT, "SIGINT"), (libc::SIGTERM, "SIGTERM")] {
        let dir = fresh();
        let mut child = spawn(dir.path(), true);
        wait_for_writing(&mut child, dir.path());
        // The named temporary is there while it is written.
        assert!(
            files_in(dir.path())
                .iter()
                .any(|f| f.starts_with(".a.stl.tmp")),
            "{:?}",
            files_in(dir.path())
        );
        kill_and_check(
            dir.path(),
            child,
            signal,
            &format!("{name}, named temporary"),
        );
    }
}

#[test]
fn an_uninterrupted_run_replaces_the_earlier_file() {
    let dir = fresh();
    let status = Command::new(env!("CARGO_BIN_EXE_porospline"))
        .current_dir(dir.path())
        .args(["generate", "-o", "a.stl", "--report", "a.json", "-q"])
        .env("POROSPLINE_NO_O_TMPFILE", "1")
        .status()
        .unwrap();
    assert!(status.success());
    assert_eq!(files_in(dir.path()), ["a.json", "a.stl"]);
    assert!(std::fs::metadata(dir.path().join("a.stl")).unwrap().len() > 1_000_000);
}
