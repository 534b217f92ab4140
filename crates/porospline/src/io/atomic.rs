//! Writing files so that nothing partial is ever left: the data goes to an unnamed temporary
//! file in the target's folder (`O_TMPFILE` on Linux), which is linked into place only when it
//! is complete and flushed. A process killed before that, even by `SIGKILL`, leaves the earlier
//! file as it was and nothing else. Where `O_TMPFILE` is not available, a named temporary
//! `.NAME.tmpPID.K` is used and registered, so that [`remove_temporaries`] (which the command
//! line calls from its `SIGINT`, `SIGTERM` and `SIGHUP` handler, see
//! [`remove_temporaries_on_signals`]) can delete it.
//!
//! Several files can be staged first and committed together ([`stage`], [`Staged::commit`]):
//! a run writes all its outputs, then links them, so that a failure while writing any of them
//! changes none.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicPtr, AtomicUsize, Ordering};
use std::sync::Arc;

use super::{IoError, Result};

/// Set to any value, named temporaries are used even where `O_TMPFILE` works (to test the
/// fallback).
pub const ENV_NO_O_TMPFILE: &str = "POROSPLINE_NO_O_TMPFILE";
/// Set to a number of milliseconds, every 1 MiB written to a file waits that long (to test
/// signals arriving while a file is written).
pub const ENV_WRITE_DELAY_MS: &str = "POROSPLINE_TEST_WRITE_DELAY_MS";

/// A complete file, flushed, not yet in place. Dropped without [`Staged::commit`], it vanishes.
#[derive(Debug)]
pub struct Staged {
    file: File,
    target: PathBuf,
    /// The named temporary (fallback), registered for removal on signals.
    named: Option<Registered>,
    len: u64,
}

fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

static COUNTER: AtomicUsize = AtomicUsize::new(0);

fn temp_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let k = COUNTER.fetch_add(1, Ordering::Relaxed);
    folder_of(path).join(format!(".{name}.tmp{}.{k}", std::process::id()))
}

#[cfg(target_os = "linux")]
fn open_unnamed(dir: &Path) -> std::io::Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .custom_flags(libc::O_TMPFILE)
        .mode(0o644)
        .open(dir)
}

#[cfg(not(target_os = "linux"))]
fn open_unnamed(_dir: &Path) -> std::io::Result<File> {
    Err(std::io::Error::from(std::io::ErrorKind::Unsupported))
}

/// Opens the temporary for `path`: unnamed when possible, else named and registered.
fn open_temporary(path: &Path) -> std::io::Result<(File, Option<Registered>)> {
    let dir = folder_of(path);
    if std::env::var_os(ENV_NO_O_TMPFILE).is_none() {
        match open_unnamed(&dir) {
            Ok(f) => return Ok((f, None)),
            // Not supported here (file system or kernel): fall back to a named temporary.
            Err(e) if is_unsupported(&e) => {}
            Err(e) => return Err(e),
        }
    }
    let tmp = temp_name(path);
    let reg = Registered::new(&tmp);
    let f = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create_new(true)
        .open(&tmp)?;
    Ok((f, Some(reg)))
}

fn is_unsupported(e: &std::io::Error) -> bool {
    #[cfg(unix)]
    if let Some(code) = e.raw_os_error() {
        return code == libc::EOPNOTSUPP || code == libc::EISDIR || code == libc::EINVAL;
    }
    e.kind() == std::io::ErrorKind::Unsupported
}

/// Checks, without leaving anything behind, that a file can be created in `path`'s folder
/// and that `path` is not a folder or a device: what [`stage`] would meet, found before the
/// work that precedes writing.
pub fn check_writable(path: &Path) -> Result<()> {
    let dir = folder_of(path);
    match std::fs::metadata(&dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => {
            return Err(IoError::Refused {
                file: path.to_path_buf(),
                message: format!("{} is not a folder", dir.display()),
            })
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(IoError::Refused {
                file: path.to_path_buf(),
                message: format!(
                    "the folder {} does not exist; create it first",
                    dir.display()
                ),
            })
        }
        Err(e) => return Err(IoError::io(&dir, e)),
    }
    if let Ok(m) = std::fs::metadata(path) {
        if m.is_dir() {
            return Err(IoError::Refused {
                file: path.to_path_buf(),
                message: "is a folder: name the file in it".into(),
            });
        }
        if !m.is_file() {
            return Err(IoError::Refused {
                file: path.to_path_buf(),
                message: "exists and is not a regular file (a device or pipe); choose a file name"
                    .into(),
            });
        }
    }
    let (file, named) = open_temporary(path).map_err(|e| IoError::io(path, e))?;
    drop(file);
    drop(named);
    Ok(())
}

/// The file a path names, as (device, inode) when it exists, else its folder's canonical path
/// joined with its name.
type Identity = (Option<(u64, u64)>, PathBuf);

fn identity(path: &Path) -> Identity {
    use std::os::unix::fs::MetadataExt;
    let id = std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()));
    let canonical = std::fs::canonicalize(path).unwrap_or_else(|_| {
        let dir = std::fs::canonicalize(folder_of(path)).unwrap_or_else(|_| folder_of(path));
        dir.join(path.file_name().unwrap_or_default())
    });
    (id, canonical)
}

fn same_file(a: &Identity, b: &Identity) -> bool {
    match (a.0, b.0) {
        (Some(x), Some(y)) => x == y,
        _ => a.1 == b.1,
    }
}

/// Refuses, before any work, outputs that are the same file as each other or as an input (also
/// through symbolic or hard links), and outputs that cannot be written ([`check_writable`]).
/// `outputs` and `inputs` are (what it is, e.g. "--out", path).
pub fn check_outputs(outputs: &[(&str, &Path)], inputs: &[(&str, &Path)]) -> Result<()> {
    let ins: Vec<_> = inputs.iter().map(|(n, p)| (*n, *p, identity(p))).collect();
    let mut seen: Vec<(&str, &Path, Identity)> = Vec::new();
    for &(name, path) in outputs {
        let id = identity(path);
        if let Some((other, _, _)) = ins.iter().find(|(_, _, i)| same_file(i, &id)) {
            return Err(IoError::Refused {
                file: path.to_path_buf(),
                message: format!(
                    "{name} is the same file as the input {other}; write to another file"
                ),
            });
        }
        if let Some((other, _, _)) = seen.iter().find(|(_, _, i)| same_file(i, &id)) {
            return Err(IoError::Refused {
                file: path.to_path_buf(),
                message: format!("{name} and {other} are the same file; give each its own"),
            });
        }
        check_writable(path)?;
        seen.push((name, path, id));
    }
    Ok(())
}

/// Writes `write`'s bytes to a temporary beside `path`, flushed to disk; [`Staged::commit`]
/// puts it in place. On error nothing is left.
pub fn stage(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<Staged> {
    let mut f = StagedFile::create(path)?;
    write(&mut f).map_err(|e| IoError::io(path, e))?;
    f.finish()
}

/// A file being staged, written (and seeked) as data comes: [`StagedFile::finish`] flushes it
/// into a [`Staged`]. Dropped unfinished, it vanishes.
#[derive(Debug)]
pub struct StagedFile {
    buf: std::io::BufWriter<Throttled>,
    target: PathBuf,
    named: Option<Registered>,
}

fn write_delay() -> Option<std::time::Duration> {
    std::env::var(ENV_WRITE_DELAY_MS)
        .ok()
        .and_then(|d| d.parse::<u64>().ok())
        .map(std::time::Duration::from_millis)
}

impl StagedFile {
    /// Opens the temporary that will become `path`.
    pub fn create(path: &Path) -> Result<StagedFile> {
        StagedFile::open(path, true)
    }

    /// A temporary beside `path`; `durable` when it is to be put in place, so that its data
    /// is flushed to disk while it is written ([`Flusher`]).
    fn open(path: &Path, durable: bool) -> Result<StagedFile> {
        let (file, named) = open_temporary(path).map_err(|e| IoError::io(path, e))?;
        Ok(StagedFile {
            buf: std::io::BufWriter::with_capacity(
                1 << 20,
                Throttled {
                    file: Arc::new(file),
                    delay: write_delay(),
                    unsynced: 0,
                    flusher: durable.then(Flusher::default),
                },
            ),
            target: path.to_path_buf(),
            named,
        })
    }

    /// The file it will become.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// A spool: a temporary beside `path` (named in errors) for data that must wait, such as
    /// the faces of a format that lists its vertices first. It is written, then copied out
    /// once with [`StagedFile::copy_into`], never put in place; unnamed where `O_TMPFILE`
    /// works, else named and removed on drop and on signals.
    pub fn spool_beside(path: &Path) -> Result<StagedFile> {
        StagedFile::open(path, false)
    }

    /// Copies everything written to `out` (a spool's data), and removes the temporary.
    pub fn copy_into(self, out: &mut dyn Write) -> Result<u64> {
        use std::io::{Read, Seek};
        let path = self.target.clone();
        let io = |e| IoError::io(&path, e);
        let mut file = self
            .buf
            .into_inner()
            .map_err(|e| io(e.into_error()))?
            .into_file();
        file.seek(std::io::SeekFrom::Start(0)).map_err(io)?;
        let mut chunk = vec![0u8; 1 << 20];
        let mut n = 0u64;
        loop {
            let k = file.read(&mut chunk).map_err(io)?;
            if k == 0 {
                break;
            }
            out.write_all(&chunk[..k]).map_err(io)?;
            n += k as u64;
        }
        Ok(n)
    }

    /// Flushes the data to disk.
    pub fn finish(self) -> Result<Staged> {
        let path = self.target.clone();
        let named = self.named;
        let result = (|| -> std::io::Result<(File, u64)> {
            let file = self
                .buf
                .into_inner()
                .map_err(|e| e.into_error())?
                .into_file();
            file.sync_all()?;
            let len = file.metadata()?.len();
            Ok((file, len))
        })();
        match result {
            Ok((file, len)) => Ok(Staged {
                file,
                target: path,
                named,
                len,
            }),
            Err(e) => Err(IoError::io(&path, e)),
        }
    }
}

impl Write for StagedFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.buf.write(buf)
    }
    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        self.buf.write_all(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.buf.flush()
    }
}

impl std::io::Seek for StagedFile {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.buf.seek(pos)
    }
}

#[derive(Debug)]
struct Throttled {
    file: Arc<File>,
    delay: Option<std::time::Duration>,
    /// Bytes written since the disk was last asked to start writing them.
    unsynced: usize,
    /// For a file to be put in place; none for a spool.
    flusher: Option<Flusher>,
}

/// Every this many bytes written, the disk is asked to start writing them back (without
/// waiting), and the [`Flusher`] to flush them, so that the flush at the end has little left
/// to wait for.
const WRITEBACK_EVERY: usize = 32 << 20;

impl Throttled {
    #[cfg(target_os = "linux")]
    fn start_writeback(&self) {
        use std::os::fd::AsRawFd;
        // SAFETY: a valid open descriptor; the call only starts the write-out of dirty pages
        // (range 0..end of file) and reports errors, which the final sync_all reports again.
        unsafe {
            libc::sync_file_range(self.file.as_raw_fd(), 0, 0, libc::SYNC_FILE_RANGE_WRITE);
        }
    }

    #[cfg(not(target_os = "linux"))]
    fn start_writeback(&self) {}

    /// The file, once the flusher has stopped.
    fn into_file(self) -> File {
        if let Some(f) = self.flusher {
            f.stop();
        }
        Arc::into_inner(self.file).expect("the flusher has stopped")
    }
}

/// A thread that flushes a file's data to disk (`fdatasync`) while it is still being written,
/// woken every [`WRITEBACK_EVERY`] bytes (a wake while it flushes is dropped). On a virtual
/// disk whose host caches writes, starting the write-back is not enough: writing 633 MB at
/// 280 MB/s with the write-back started every 32 MB, the flush at the end still took 0.45 to
/// 0.58 s; flushing as it goes, 0.07 s. Its errors are left to the final flush, which reports
/// them.
#[derive(Debug, Default)]
struct Flusher {
    running: Option<(std::sync::mpsc::SyncSender<()>, std::thread::JoinHandle<()>)>,
}

impl Flusher {
    /// Wakes the thread (starting it the first time) to flush `file`.
    fn wake(&mut self, file: &Arc<File>) {
        if self.running.is_none() {
            let (wake, woken) = std::sync::mpsc::sync_channel::<()>(1);
            let file = Arc::clone(file);
            // Where no thread can be made, the final flush does it all.
            self.running = std::thread::Builder::new()
                .name("flush".into())
                .spawn(move || {
                    while woken.recv().is_ok() {
                        let _ = file.sync_data();
                    }
                })
                .ok()
                .map(|thread| (wake, thread));
        }
        if let Some((wake, _)) = &self.running {
            let _ = wake.try_send(());
        }
    }

    /// Stops the thread, waiting for a flush under way.
    fn stop(self) {
        if let Some((wake, thread)) = self.running {
            drop(wake);
            let _ = thread.join();
        }
    }
}

impl Write for Throttled {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if let Some(d) = self.delay {
            std::thread::sleep(d);
        }
        let n = (&*self.file).write(buf)?;
        self.unsynced += n;
        if self.unsynced >= WRITEBACK_EVERY {
            self.unsynced = 0;
            self.start_writeback();
            if let Some(f) = &mut self.flusher {
                f.wake(&self.file);
            }
        }
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        (&*self.file).flush()
    }
}

impl std::io::Seek for Throttled {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        (&*self.file).seek(pos)
    }
}

impl Staged {
    /// The bytes staged.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// True when nothing was written.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The file it will become.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Puts the file in place (replacing an earlier one in one step); returns its length.
    pub fn commit(mut self) -> Result<u64> {
        let target = self.target.clone();
        match self.named.take() {
            Some(reg) => {
                std::fs::rename(&reg.path, &target).map_err(|e| IoError::io(&target, e))?;
                reg.forget();
            }
            None => self.link_unnamed()?,
        }
        Ok(self.len)
    }

    #[cfg(target_os = "linux")]
    fn link_unnamed(&self) -> Result<()> {
        use std::os::unix::ffi::OsStrExt;
        use std::os::unix::io::AsRawFd;
        let proc_path = format!("/proc/self/fd/{}\0", self.file.as_raw_fd());
        let link = |to: &Path| -> std::io::Result<()> {
            let to = std::ffi::CString::new(to.as_os_str().as_bytes())
                .map_err(|_| std::io::Error::from(std::io::ErrorKind::InvalidInput))?;
            // SAFETY: both paths are NUL-terminated strings that outlive the call.
            let rc = unsafe {
                libc::linkat(
                    libc::AT_FDCWD,
                    proc_path.as_ptr().cast(),
                    libc::AT_FDCWD,
                    to.as_ptr(),
                    libc::AT_SYMLINK_FOLLOW,
                )
            };
            if rc == 0 {
                Ok(())
            } else {
                Err(std::io::Error::last_os_error())
            }
        };
        let target = &self.target;
        match link(target) {
            Ok(()) => Ok(()),
            Err(e) if e.raw_os_error() == Some(libc::EEXIST) => {
                // An earlier file is there: link under a registered temporary name, then
                // rename over it in one step.
                let tmp = temp_name(target);
                let reg = Registered::new(&tmp);
                link(&tmp).map_err(|e| IoError::io(target, e))?;
                std::fs::rename(&tmp, target).map_err(|e| IoError::io(target, e))?;
                reg.forget();
                Ok(())
            }
            Err(e) => Err(IoError::io(target, e)),
        }
    }

    #[cfg(not(target_os = "linux"))]
    fn link_unnamed(&self) -> Result<()> {
        unreachable!("unnamed temporaries are only made on Linux")
    }
}

/// Writes a file through [`stage`] and [`Staged::commit`]: complete or not at all. Returns the
/// number of bytes written.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<u64> {
    stage(path, write)?.commit()
}

/// Commits every staged file, in order; returns their lengths.
pub fn commit_all(staged: Vec<Staged>) -> Result<Vec<u64>> {
    staged.into_iter().map(Staged::commit).collect()
}

// --- Named temporaries, removable from a signal handler ------------------------------------

const SLOTS: usize = 64;
#[allow(clippy::declare_interior_mutable_const)]
const EMPTY: AtomicPtr<libc::c_char> = AtomicPtr::new(std::ptr::null_mut());
static TEMPORARIES: [AtomicPtr<libc::c_char>; SLOTS] = [EMPTY; SLOTS];

/// A named temporary file: registered while it exists, removed when dropped unless forgotten
/// (renamed into place).
#[derive(Debug)]
struct Registered {
    path: PathBuf,
    slot: Option<usize>,
}

impl Registered {
    fn new(path: &Path) -> Registered {
        use std::os::unix::ffi::OsStrExt;
        let slot = std::ffi::CString::new(path.as_os_str().as_bytes())
            .ok()
            .and_then(|c| {
                let p = c.into_raw();
                let slot = TEMPORARIES.iter().position(|s| {
                    s.compare_exchange(std::ptr::null_mut(), p, Ordering::SeqCst, Ordering::SeqCst)
                        .is_ok()
                });
                if slot.is_none() {
                    // SAFETY: `p` came from `into_raw` just above and was not stored.
                    drop(unsafe { std::ffi::CString::from_raw(p) });
                }
                slot
            });
        Registered {
            path: path.to_path_buf(),
            slot,
        }
    }

    fn unregister(&mut self) {
        if let Some(s) = self.slot.take() {
            let p = TEMPORARIES[s].swap(std::ptr::null_mut(), Ordering::SeqCst);
            if !p.is_null() {
                // SAFETY: every pointer stored in a slot came from `CString::into_raw`, and
                // the swap took it out, so it is freed once.
                drop(unsafe { std::ffi::CString::from_raw(p) });
            }
        }
    }

    /// The file was renamed into place: nothing to remove.
    fn forget(mut self) {
        self.unregister();
        self.path = PathBuf::new();
    }
}

impl Drop for Registered {
    fn drop(&mut self) {
        self.unregister();
        if !self.path.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Removes every registered named temporary. Async-signal-safe (only `unlink`): meant for
/// signal handlers.
pub fn remove_temporaries() {
    for s in &TEMPORARIES {
        let p = s.load(Ordering::SeqCst);
        if !p.is_null() {
            // SAFETY: a non-null slot holds a NUL-terminated path from `CString::into_raw`.
            unsafe {
                libc::unlink(p);
            }
        }
    }
}

extern "C" fn on_signal(sig: libc::c_int) {
    remove_temporaries();
    // SAFETY: restoring the default action and raising again are async-signal-safe; the
    // process then ends as the signal would have ended it.
    unsafe {
        libc::signal(sig, libc::SIG_DFL);
        libc::raise(sig);
    }
}

/// Installs handlers for `SIGINT`, `SIGTERM` and `SIGHUP` that remove the named temporaries
/// and then end the process as the signal would. Call once, early, from a program's `main`.
pub fn remove_temporaries_on_signals() {
    for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        // SAFETY: `on_signal` is an `extern "C" fn(c_int)` that only calls async-signal-safe
        // functions.
        unsafe {
            libc::signal(sig, on_signal as *const () as libc::sighandler_t);
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn staged_files_appear_only_when_committed() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        std::fs::write(&p, "old").unwrap();
        let s = stage(&p, |w| w.write_all(b"new")).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        assert_eq!(s.commit().unwrap(), 3);
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new");
        let q = dir.path().join("b.txt");
        drop(stage(&q, |w| w.write_all(b"x")).unwrap());
        assert!(!q.exists());
        let e = stage(&q, |_| Err(std::io::Error::other("disk full")));
        assert!(e.is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        assert!(check_writable(&dir.path().join("none/c.txt")).is_err());
        assert!(check_writable(dir.path()).is_err());
        check_writable(&q).unwrap();
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        // Collisions, also through links.
        let link = dir.path().join("link.txt");
        std::os::unix::fs::symlink(&p, &link).unwrap();
        let hard = dir.path().join("hard.txt");
        std::fs::hard_link(&p, &hard).unwrap();
        for (outs, ins) in [
            (
                vec![("--out", p.as_path())],
                vec![("input", link.as_path())],
            ),
            (
                vec![("--out", hard.as_path())],
                vec![("input", p.as_path())],
            ),
            (
                vec![("--out", q.as_path()), ("--report", q.as_path())],
                vec![],
            ),
            (
                vec![
                    ("--out", q.as_path()),
                    ("--report", &dir.path().join("./b.txt")),
                ],
                vec![],
            ),
        ] {
            let e = check_outputs(&outs, &ins).unwrap_err().to_string();
            assert!(e.contains("same file"), "{e}");
        }
        check_outputs(&[("--out", &q), ("--report", &p)], &[]).unwrap();
    }

    #[test]
    fn a_large_staged_file_is_flushed_as_it_is_written_and_keeps_its_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("big.bin");
        // Over twice WRITEBACK_EVERY, in odd-sized writes, with a seek back (as the STL
        // writer patches its count): the flusher wakes while the writing goes on.
        let len = 2 * WRITEBACK_EVERY + 12_345;
        let byte = |i: usize| (i.wrapping_mul(2_654_435_761) >> 13) as u8;
        let data: Vec<u8> = (0..len).map(byte).collect();
        let mut f = StagedFile::create(&p).unwrap();
        for c in data.chunks(777_777) {
            f.write_all(c).unwrap();
        }
        let flusher = &f.buf.get_ref().flusher;
        assert!(flusher.as_ref().is_some_and(|f| f.running.is_some()));
        use std::io::Seek;
        f.seek(std::io::SeekFrom::Start(5)).unwrap();
        f.write_all(b"patch").unwrap();
        let staged = f.finish().unwrap();
        assert_eq!(staged.len(), len as u64);
        assert!(!p.exists());
        staged.commit().unwrap();
        let back = std::fs::read(&p).unwrap();
        assert_eq!(&back[5..10], b"patch");
        assert_eq!(back[..5], data[..5]);
        assert_eq!(back[10..], data[10..]);
        // A spool is not flushed: it is read back, never put in place.
        let mut spool = StagedFile::spool_beside(&dir.path().join("spool.bin")).unwrap();
        spool.write_all(&data).unwrap();
        assert!(spool.buf.get_ref().flusher.is_none());
        let mut copied = Vec::new();
        assert_eq!(spool.copy_into(&mut copied).unwrap(), len as u64);
        assert!(copied == data);
        // Dropped unfinished while its flusher runs, it leaves nothing.
        let q = dir.path().join("dropped.bin");
        let mut f = StagedFile::create(&q).unwrap();
        f.write_all(&data).unwrap();
        drop(f);
        assert!(!q.exists());
        let mut left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        left.sort();
        assert_eq!(left, ["big.bin"]);
    }
}
