//! Files: the authors' TDF format, G+Smo XML, mesh writers and readers, PNG previews, design
//! files, `u v w` point lists. Every writer goes through [`write_atomic`]: a temporary file
//! renamed only when complete.
//!
//! Layer: above [`crate::pipeline`] (a TDF file holds a whole [`crate::pipeline::Design`]);
//! below [`crate::job`].

pub mod atomic;
mod deflate;
pub mod design_file;
pub mod gismo;
pub mod limits;
pub mod mesh_format;
pub mod mesh_stream;
mod obj;
mod ordered;
mod ply;
pub mod png;
pub mod points;
mod stl;
pub mod tdf_file;
mod threemf;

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
    /// The input is not a regular file or is larger than porospline reads for its kind: give
    /// the file itself (not a device or a pipe), or a smaller one.
    #[error("{}: {message}", file.display())]
    Refused {
        /// The file.
        file: PathBuf,
        /// Why it is refused, with the figures.
        message: String,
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

pub use atomic::{check_writable, write_atomic};

/// The largest text input read (TDF, G+Smo XML, design files): 256 MiB. The authors' largest
/// design is 1.3 MB.
pub const MAX_TEXT_BYTES: u64 = 256 << 20;
/// The largest mesh file read: 4 GiB (80 million STL triangles).
pub const MAX_MESH_BYTES: u64 = 4 << 30;

/// Reads a whole regular file of at most `max` bytes. Devices, pipes and folders are refused
/// before anything is read (`/dev/zero` would never end), and so are larger files.
pub fn read_bounded(path: &Path, max: u64) -> Result<Vec<u8>> {
    use std::io::Read;
    let meta = std::fs::metadata(path).map_err(|e| IoError::io(path, e))?;
    if !meta.is_file() {
        return Err(IoError::Refused {
            file: path.to_path_buf(),
            message: "not a regular file (a device, pipe or folder); give a file".into(),
        });
    }
    if meta.len() > max {
        return Err(IoError::Refused {
            file: path.to_path_buf(),
            message: format!(
                "{} bytes is more than the {max} bytes porospline reads for this kind of file",
                meta.len()
            ),
        });
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    std::fs::File::open(path)
        .and_then(|f| f.take(max + 1).read_to_end(&mut bytes))
        .map_err(|e| IoError::io(path, e))?;
    if bytes.len() as u64 > max {
        return Err(IoError::Refused {
            file: path.to_path_buf(),
            message: format!("grew past {max} bytes while being read"),
        });
    }
    Ok(bytes)
}

/// Reads a whole text file (UTF-8, at most [`MAX_TEXT_BYTES`]).
pub(crate) fn read_text(path: &Path) -> Result<String> {
    let bytes = read_bounded(path, MAX_TEXT_BYTES)?;
    String::from_utf8(bytes).map_err(|e| {
        let before = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        let line = 1 + before.iter().filter(|&&b| b == b'\n').count();
        IoError::parse(path, line, "text", "not UTF-8 text")
    })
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
