//! Files: the authors' TDF format, G+Smo XML, mesh writers and readers, design files.
//! Every writer goes through [`write_atomic`]: a temporary file renamed only when complete.

pub mod design_file;
pub mod gismo;
pub mod mesh_files;
pub mod tdf_file;

use std::io::Write;
use std::path::{Path, PathBuf};

/// What can go wrong reading or writing a file. Parse errors name the file, line and field.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The file could not be read or written: check the path and permissions.
    #[error("{}: {cause}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The operating system's error (shown in the message, so not chained again).
        cause: std::io::Error,
    },
    /// The file's content is malformed at `line` (1-based; 0 when the file as a whole is at
    /// fault): fix the named field.
    #[error("{}:{line}: {field}: {message}", file.display())]
    Parse {
        /// The file.
        file: PathBuf,
        /// The 1-based line.
        line: usize,
        /// The field being read.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A built-in solid could not be built, or a TBSS is invalid: see the inner error.
    #[error(transparent)]
    Tbss(#[from] crate::tbss::TbssError),
    /// The format cannot be told from the file name: use one of the listed extensions.
    #[error("{}: unknown format (use {expected})", file.display())]
    UnknownFormat {
        /// The file.
        file: PathBuf,
        /// The extensions accepted.
        expected: &'static str,
    },
}

/// Result alias for this module.
pub type Result<T> = std::result::Result<T, IoError>;

impl IoError {
    /// A parse error at `line` of `file` in `field`.
    pub fn parse(
        file: &Path,
        line: usize,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        IoError::Parse {
            file: file.to_path_buf(),
            line,
            field: field.into(),
            message: message.into(),
        }
    }

    /// An I/O error on `file`.
    pub fn io(file: &Path, source: std::io::Error) -> Self {
        IoError::Io {
            file: file.to_path_buf(),
            cause: source,
        }
    }
}

/// Writes a file through a temporary file in the same folder, renamed over `path` only when
/// `write` has succeeded and the data is flushed: a failed write never leaves a partial file.
/// Returns the number of bytes written.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<u64> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| -> std::io::Result<u64> {
        let file = std::fs::File::create(&tmp)?;
        let mut buf = std::io::BufWriter::with_capacity(1 << 20, file);
        write(&mut buf)?;
        let file = buf.into_inner().map_err(|e| e.into_error())?;
        file.sync_all().ok();
        let len = file.metadata()?.len();
        drop(file);
        std::fs::rename(&tmp, path)?;
        Ok(len)
    })();
    match result {
        Ok(n) => Ok(n),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(IoError::io(path, e))
        }
    }
}

/// Reads a whole text file.
pub fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| IoError::io(path, e))
}

/// Formats a float so that it reads back to the same bits (Rust's shortest round-trip form).
pub fn fmt_f64(x: f64) -> String {
    let s = format!("{x}");
    if s == "-0" {
        "0".to_string()
    } else {
        s
    }
}

/// Loads a TBSS from a SOURCE: a built-in name (`porospline tbss list`), a `.tdf` file (its TBSS
/// section) or a G+Smo `.xml` file.
pub fn load_tbss(source: &str) -> Result<crate::tbss::Tbss> {
    let path = Path::new(source);
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("tdf") => Ok(tdf_file::TdfFile::read(path)?.tbss),
        Some("xml") => gismo::read(path),
        _ if path.exists() => Err(IoError::UnknownFormat {
            file: path.to_path_buf(),
            expected: ".tdf or .xml",
        }),
        _ => Ok(crate::tbss::builtin(source)?),
    }
}
