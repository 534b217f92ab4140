//! Design files (TOML): everything `porospline generate` takes, so that a design can be kept in
//! version control and rerun with `porospline generate design.toml`. Command-line flags use the
//! same [`DesignSpec`], laid over the file's.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::tdf_file::TdfFile;
use super::{load_tbss, IoError};
use crate::pipeline::{Design, GenerateOptions, PipelineError};
use crate::tdf::Threshold;
use crate::tpms::{PeriodCoefficients, Structure, TpmsError, TpmsKind, DEFAULT_SHEET_THICKNESS};

/// What can go wrong turning a design specification into a design.
#[derive(Debug, thiserror::Error)]
pub enum DesignError {
    /// A file could not be read: see the inner error.
    #[error(transparent)]
    Io(#[from] IoError),
    /// A TPMS or structure name is wrong.
    #[error("{field}: {error}")]
    Tpms {
        /// The field.
        field: &'static str,
        /// The error (in the message, not chained).
        error: TpmsError,
    },
    /// An expression is wrong.
    #[error("{field}: {error}")]
    Expr {
        /// The field.
        field: &'static str,
        /// The error (in the message, not chained).
        error: crate::expr::ExprError,
    },
    /// A TDF file's codes are wrong.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    /// A field has a malformed value: the message says what is expected.
    #[error("{field}: {message}")]
    Value {
        /// The field.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The TOML file does not parse: fix the named line.
    #[error("{}: {message}", file.display())]
    Toml {
        /// The file.
        file: PathBuf,
        /// toml's message, with line and column.
        message: String,
    },
}

/// For sheets, a hint that the thickness, not the threshold, sets the porosity.
pub fn sheet_hint(structure: Structure) -> &'static str {
    match structure {
        Structure::Sheet { .. } => {
            "; a sheet's porosity is set mostly by its thickness (--sheet-thickness)"
        }
        _ => "",
    }
}

fn missing(field: &'static str) -> DesignError {
    DesignError::Value {
        field,
        message: "not set (give it, or start from a TDF file)".into(),
    }
}

/// A number or an expression.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum NumOrExpr {
    /// A number.
    Num(f64),
    /// An expression in u, v, w.
    Expr(String),
}

/// One number for all three axes, or three.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PerAxis<T> {
    /// The same for all axes.
    One(T),
    /// u, v, w.
    Three([T; 3]),
}

impl<T: Copy> PerAxis<T> {
    /// The three values.
    pub fn get(&self) -> [T; 3] {
        match self {
            PerAxis::One(x) => [*x; 3],
            PerAxis::Three(a) => *a,
        }
    }
}

/// Everything `generate` takes; unset fields fall back to the TDF file (`from`) and then to
/// the embedded default design.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignSpec {
    /// A design in the authors' TDF format to start from.
    pub from: Option<PathBuf>,
    /// The solid: a built-in name, a .tdf or a G+Smo .xml file.
    pub tbss: Option<String>,
    /// TPMS type: p, d, g, iwp, g-authors.
    pub tpms: Option<String>,
    /// pore, rod or sheet.
    pub structure: Option<String>,
    /// Sheet thickness eps.
    pub sheet_thickness: Option<f64>,
    /// Unit cells along u, v, w (period coefficients).
    pub cells: Option<PerAxis<f64>>,
    /// The threshold C: a number or an expression in u, v, w.
    pub threshold: Option<NumOrExpr>,
    /// Or the unit-cell porosity wanted: a number (a constant threshold) or an expression in
    /// u, v, w (a B-spline TDF by the prescribed-porosity method).
    pub porosity: Option<NumOrExpr>,
    /// Grid cells per axis.
    pub resolution: Option<PerAxis<usize>>,
    /// Output mesh (.stl, .ply, .obj, .3mf).
    pub out: Option<PathBuf>,
    /// ASCII STL.
    pub ascii: Option<bool>,
    /// The solid in the parameter cube.
    pub param_out: Option<PathBuf>,
    /// JSON report.
    pub report: Option<PathBuf>,
    /// Refuse a folded TBSS.
    pub strict: Option<bool>,
    /// Save the design as a TDF file.
    pub save_tdf: Option<PathBuf>,
    /// Remove components with fewer than this fraction of the largest one's triangles.
    pub drop_fragments: Option<f64>,
    /// How to build a B-spline TDF (the paper's methods).
    pub tdf: Option<crate::tdf::design::TdfSpec>,
}

/// A design ready to generate, with its options, outputs and how its TDF was built.
#[derive(Debug, Clone)]
pub struct Built {
    /// The design.
    pub design: Design,
    /// Generation options.
    pub options: GenerateOptions,
    /// Output files.
    pub outputs: Outputs,
    /// The TDF construction, when one was built.
    pub tdf: Option<crate::tdf::design::TdfReport>,
}

/// Where `generate` writes.
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    /// The mesh.
    pub out: PathBuf,
    /// ASCII STL.
    pub ascii: bool,
    /// The parameter-cube mesh.
    pub param_out: Option<PathBuf>,
    /// The JSON report.
    pub report: Option<PathBuf>,
    /// The TDF file.
    pub save_tdf: Option<PathBuf>,
    /// Drop components smaller than this fraction of the largest.
    pub drop_fragments: Option<f64>,
}

/// The embedded default design: a half ring (`tube`) holding a gyroid sheet whose threshold
/// grows along the ring, so the walls thicken from one end to the other.
pub fn default_spec() -> DesignSpec {
    DesignSpec {
        tbss: Some("tube".into()),
        tpms: Some("g".into()),
        structure: Some("sheet".into()),
        sheet_thickness: Some(DEFAULT_SHEET_THICKNESS),
        cells: Some(PerAxis::Three([2.0, 8.0, 2.0])),
        threshold: Some(NumOrExpr::Expr("-0.5 + 1.2*v".into())),
        resolution: Some(PerAxis::Three([40, 160, 40])),
        out: Some("scaffold.stl".into()),
        ..DesignSpec::default()
    }
}

impl DesignSpec {
    /// Reads a TOML design file; relative paths in it are taken relative to its folder.
    pub fn read(path: &Path) -> Result<Self, DesignError> {
        let text = super::read_text(path)?;
        let mut spec: DesignSpec = toml::from_str(&text).map_err(|e| DesignError::Toml {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let base = path.parent().unwrap_or(Path::new(""));
        let fix = |p: &mut Option<PathBuf>| {
            if let Some(x) = p {
                if x.is_relative() {
                    *x = base.join(&*x);
                }
            }
        };
        fix(&mut spec.from);
        fix(&mut spec.out);
        fix(&mut spec.param_out);
        fix(&mut spec.report);
        fix(&mut spec.save_tdf);
        if let Some(t) = &spec.tbss {
            let p = base.join(t);
            if Path::new(t).is_relative() && p.exists() {
                spec.tbss = Some(p.to_string_lossy().into_owned());
            }
        }
        Ok(spec)
    }

    /// The TOML text of this specification.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// `self` with every field that `over` sets replaced by `over`'s.
    pub fn overlay(mut self, over: &DesignSpec) -> DesignSpec {
        // Destructured in full (no `..`), so that a new field cannot be forgotten here.
        macro_rules! take {
            ($($f:ident),*) => {
                let DesignSpec { $($f),* } = over.clone();
                $( if $f.is_some() { self.$f = $f; } )*
            };
        }
        take!(
            from,
            tbss,
            tpms,
            structure,
            sheet_thickness,
            cells,
            threshold,
            porosity,
            resolution,
            out,
            ascii,
            param_out,
            report,
            strict,
            save_tdf,
            drop_fragments,
            tdf
        );
        self
    }

    /// The specification with the default design's fields filled in where `from` is not set
    /// (a TDF method given here replaces the default threshold).
    pub fn effective(&self) -> DesignSpec {
        match &self.from {
            Some(_) => self.clone(),
            None => {
                let mut s = default_spec().overlay(self);
                if (self.tdf.is_some() || self.porosity.is_some()) && self.threshold.is_none() {
                    s.threshold = None;
                }
                s
            }
        }
    }

    /// Builds the design, the generation options and the outputs. Fields not set here come
    /// from the TDF file `from`, and then from [`default_spec`] (when `from` is not set).
    pub fn build(&self) -> Result<Built, DesignError> {
        let given = [
            self.threshold.is_some(),
            self.tdf.is_some(),
            self.porosity.is_some(),
        ];
        if given.iter().filter(|&&g| g).count() > 1 {
            return Err(DesignError::Value {
                field: "threshold",
                message: "give one of a threshold, a porosity or a TDF method (tdf)".into(),
            });
        }
        let spec = self.effective();
        let base: Option<Design> = match &spec.from {
            Some(p) => Some(Design::from_tdf_file(&TdfFile::read(p)?)?),
            None => None,
        };
        let tbss = match (&spec.tbss, &base) {
            (Some(s), _) => load_tbss(s)?,
            (None, Some(b)) => b.tbss.clone(),
            (None, None) => return Err(missing("tbss")),
        };
        let tpms = match (&spec.tpms, &base) {
            (Some(s), _) => TpmsKind::parse(s).map_err(|e| DesignError::Tpms {
                field: "tpms",
                error: e,
            })?,
            (None, Some(b)) => b.tpms,
            (None, None) => return Err(missing("tpms")),
        };
        let thickness = spec
            .sheet_thickness
            .or(match base.as_ref().map(|b| b.structure) {
                Some(Structure::Sheet { thickness }) => Some(thickness),
                _ => None,
            })
            .unwrap_or(DEFAULT_SHEET_THICKNESS);
        let structure = match (&spec.structure, &base) {
            (Some(s), _) => Structure::parse(s, thickness).map_err(|e| DesignError::Tpms {
                field: "structure",
                error: e,
            })?,
            (None, Some(b)) => match b.structure {
                Structure::Sheet { .. } => Structure::Sheet { thickness },
                s => s,
            },
            (None, None) => return Err(missing("structure")),
        };
        let periods = match (&spec.cells, &base) {
            (Some(c), _) => PeriodCoefficients(c.get()),
            (None, Some(b)) => b.periods,
            (None, None) => return Err(missing("cells")),
        };
        if periods.0.iter().any(|&p| !(p.is_finite() && p > 0.0)) {
            return Err(DesignError::Value {
                field: "cells",
                message: format!("{:?} must be positive numbers", periods.0),
            });
        }
        let resolution = spec
            .resolution
            .as_ref()
            .map(|r| r.get())
            .unwrap_or([100; 3]);
        if resolution.iter().any(|&r| r == 0 || r > 4096) {
            return Err(DesignError::Value {
                field: "resolution",
                message: format!("{resolution:?}: 1 to 4096 cells per axis"),
            });
        }
        let porosity_tdf = match &spec.porosity {
            Some(NumOrExpr::Expr(e)) => Some(crate::tdf::design::TdfSpec {
                porosity: Some(e.clone()),
                ..Default::default()
            }),
            _ => None,
        };
        let porosity_constant = match spec.porosity {
            Some(NumOrExpr::Num(p)) => {
                let curve = crate::tpms::PorosityCurve::new(tpms, crate::tpms::CURVE_SAMPLES);
                match curve.threshold_for(structure, p) {
                    Some(c) => Some(c),
                    None => {
                        let (a, b) = curve.reachable_porosity(structure);
                        return Err(DesignError::Value {
                            field: "porosity",
                            message: format!("{p} is outside what {} {} reaches in its valid range ({a:.3} to {b:.3}){}", tpms.name(), structure.name(), sheet_hint(structure)),
                        });
                    }
                }
            }
            _ => None,
        };
        let mut tdf_report = None;
        let threshold = match (
            spec.tdf.as_ref().or(porosity_tdf.as_ref()),
            porosity_constant,
            &spec.threshold,
            &base,
        ) {
            (Some(t), _, _, _) => {
                let b = t.build(&tbss, tpms, structure)?;
                tdf_report = Some(b.report);
                b.threshold
            }
            (None, Some(c), _, _) => Threshold::Constant(c),
            (None, None, Some(NumOrExpr::Num(c)), _) if !c.is_finite() => {
                return Err(DesignError::Value {
                    field: "threshold",
                    message: format!("{c} is not a finite number"),
                })
            }
            (None, None, Some(NumOrExpr::Num(c)), _) => Threshold::Constant(*c),
            (None, None, Some(NumOrExpr::Expr(e)), _) => {
                Threshold::parse(e).map_err(|e| DesignError::Expr {
                    field: "threshold",
                    error: e,
                })?
            }
            (None, None, None, Some(b)) => b.threshold.clone(),
            (None, None, None, None) => return Err(missing("threshold")),
        };
        let design = Design {
            tbss,
            tpms,
            structure,
            periods,
            threshold,
        };
        let options = GenerateOptions {
            resolution,
            strict: spec.strict.unwrap_or(false),
            ..GenerateOptions::default()
        };
        let outputs = Outputs {
            out: spec.out.clone().unwrap_or_else(|| "scaffold.stl".into()),
            ascii: spec.ascii.unwrap_or(false),
            param_out: spec.param_out.clone(),
            report: spec.report.clone(),
            save_tdf: spec.save_tdf.clone(),
            drop_fragments: spec.drop_fragments,
        };
        Ok(Built {
            design,
            options,
            outputs,
            tdf: tdf_report,
        })
    }
}
