//! Files: the authors' TDF format, G+Smo XML, mesh writers and readers, PNG previews, design
//! files, `u v w` point lists. Every writer goes through [`write_atomic`]: a temporary file
//! renamed only when complete.
//!
//! Layer: above [`crate::pipeline`] (a TDF file holds a whole [`crate::pipeline::Design`]);
//! below [`crate::job`].

pub mod design_file;
pub mod gismo;
pub mod mesh_format;
mod obj;
mod ply;
pub mod png;
pub mod points;
mod stl;
pub mod tdf_file;
mod threemf;

use std::io::Write;
use std::path::{Path, PathBuf};

/// What can go wrong reading or writing a file. Parse errors name the file, line and field.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IoError {
    /// The file could not be read or written: check the path and permissions.
    #[error("{}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The operating system's error.
        #[source]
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
    /// A B-spline in the file is invalid at `line` (0: the file as a whole): fix the named
    /// field as the cause says.
    #[error("{}:{line}: {field}", file.display())]
    Spline {
        /// The file.
        file: PathBuf,
        /// The 1-based line.
        line: usize,
        /// The field being read.
        field: String,
        /// What is wrong with the spline.
        #[source]
        source: crate::bspline::BSplineError,
    },
    /// The solid in the file is invalid at `line` (0: the file as a whole).
    #[error("{}:{line}: {field}", file.display())]
    Solid {
        /// The file.
        file: PathBuf,
        /// The 1-based line.
        line: usize,
        /// The field being read.
        field: String,
        /// What is wrong with the solid.
        #[source]
        source: crate::tbss::TbssError,
    },
    /// The XML does not parse.
    #[error("{}:{line}: XML", file.display())]
    Xml {
        /// The file.
        file: PathBuf,
        /// The 1-based line.
        line: usize,
        /// The XML parser's error.
        #[source]
        source: roxmltree::Error,
    },
    /// A built-in solid could not be built, or a TBSS is invalid: see the inner error.
    #[error(transparent)]
    Tbss(#[from] crate::tbss::TbssError),
    /// A design cannot be written as a TDF file: its threshold is not a B-spline (fit it first,
    /// with [`crate::tdf::Threshold::to_spline`]).
    #[error("{}: a TDF file holds a B-spline threshold; fit the threshold to a spline first", file.display())]
    NotSpline {
        /// The file.
        file: PathBuf,
    },
    /// A design file is not valid TOML or holds an unknown or malformed field: fix the line the
    /// cause names.
    #[error("{}", file.display())]
    Toml {
        /// The file.
        file: PathBuf,
        /// toml's error, with line and column.
        #[source]
        source: toml::de::Error,
    },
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

    /// An invalid B-spline at `line` of `file` in `field`.
    pub fn spline(
        file: &Path,
        line: usize,
        field: impl Into<String>,
        source: crate::bspline::BSplineError,
    ) -> Self {
        IoError::Spline {
            file: file.to_path_buf(),
            line,
            field: field.into(),
            source,
        }
    }

    /// An invalid solid at `line` of `file` in `field`.
    pub fn solid(
        file: &Path,
        line: usize,
        field: impl Into<String>,
        source: crate::tbss::TbssError,
    ) -> Self {
        IoError::Solid {
            file: file.to_path_buf(),
            line,
            field: field.into(),
            source,
        }
    }

    /// The file, line and field an error names, when it names them.
    pub fn location(&self) -> Option<(&Path, usize, &str)> {
        match self {
            IoError::Parse {
                file, line, field, ..
            }
            | IoError::Spline {
                file, line, field, ..
            }
            | IoError::Solid {
                file, line, field, ..
            } => Some((file, *line, field)),
            IoError::Xml { file, line, .. } => Some((file, *line, "XML")),
            _ => None,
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
pub(crate) fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| IoError::io(path, e))
}

/// Formats a float so that it reads back to the same bits (Rust's shortest round-trip form).
pub(crate) fn fmt_f64(x: f64) -> String {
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
