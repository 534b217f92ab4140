//! A whole `generate` run as a library call: a [`DesignSpec`] (a design file and flags laid
//! over it) made into a design, its TDF built, the scaffold generated, every output written and
//! the report filled in. The command line only parses arguments into a spec and prints.
//!
//! Layer: the top of the library, above [`crate::io`] (files in and out), [`crate::tdf`]
//! (fitting TDFs) and [`crate::pipeline`].

use std::path::PathBuf;
use std::time::Instant;

use crate::io::design_file::DesignSpec;
use crate::io::mesh_format::write_mesh;
use crate::io::tdf_file::TdfFile;
use crate::io::{load_tbss, png, write_atomic, IoError};
use crate::mesh::render;
use crate::pipeline::{
    check_grid, generate_with_progress, Design, GenerateOptions, PipelineError, Progress, Scaffold,
};
use crate::tdf::{
    NumOrExpr, PerAxis, TdfBuild, TdfError, TdfMethod, TdfReport, TdfSpec, Threshold,
};
use crate::tpms::{
    PeriodCoefficients, PorosityCurve, Structure, TpmsError, TpmsKind, CURVE_SAMPLES,
    DEFAULT_SHEET_THICKNESS,
};

/// What can go wrong turning a specification into files. Each variant names the field.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum JobError {
    /// A file could not be read or written: see the cause.
    #[error(transparent)]
    Io(#[from] IoError),
    /// The TDF could not be built: see the cause.
    #[error(transparent)]
    Tdf(#[from] TdfError),
    /// The scaffold could not be generated: see the cause.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    /// A TPMS or structure name is wrong.
    #[error("{field}")]
    Tpms {
        /// The field.
        field: &'static str,
        /// What is wrong.
        #[source]
        source: TpmsError,
    },
    /// A field has a malformed value: the message says what is expected.
    #[error("{field}: {message}")]
    Value {
        /// The field.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
}

/// Result alias for this module.
pub type Result<T> = std::result::Result<T, JobError>;

fn missing(field: &'static str) -> JobError {
    JobError::Value {
        field,
        message: "not set (give it, or start from a TDF file)".into(),
    }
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

/// `spec` with the default design's fields filled in where `from` is not set (a TDF method or
/// porosity given in `spec` replaces the default threshold).
pub fn effective(spec: &DesignSpec) -> DesignSpec {
    match &spec.from {
        Some(_) => spec.clone(),
        None => {
            let mut s = default_spec().overlay(spec);
            if (spec.tdf.is_some() || spec.porosity.is_some()) && spec.threshold.is_none() {
                s.threshold = None;
            }
            s
        }
    }
}

/// Where a run writes.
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
    /// A PNG preview.
    pub preview: Option<PathBuf>,
    /// Drop components smaller than this fraction of the largest.
    pub drop_fragments: Option<f64>,
}

/// A design ready to generate, with its options, outputs and how its TDF was built.
#[derive(Debug, Clone)]
pub struct Job {
    /// The design.
    pub design: Design,
    /// Generation options.
    pub options: GenerateOptions,
    /// Output files.
    pub outputs: Outputs,
    /// The TDF construction, when one was built.
    pub tdf: Option<TdfReport>,
    /// Seconds spent making the design (reading files, building the TDF).
    pub seconds: f64,
}

/// What a finished run produced.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The design generated (its threshold fitted to a spline when a TDF file was saved).
    pub design: Design,
    /// The scaffold (both meshes) and its full report: as generated, with the TDF
    /// construction, file sizes and timings filled in.
    pub scaffold: Scaffold,
    /// Facts about what the run did beyond the design (fits, removed fragments, files).
    pub notes: Vec<String>,
}

impl Job {
    /// Makes the design, the generation options and the outputs of `spec`. Fields not set in
    /// `spec` come from the TDF file `from`, and then from [`default_spec`] (when `from` is not
    /// set). Builds the TDF when `spec` asks for one.
    pub fn new(spec: &DesignSpec) -> Result<Job> {
        let start = Instant::now();
        let given = [
            spec.threshold.is_some(),
            spec.tdf.is_some(),
            spec.porosity.is_some(),
        ];
        if given.iter().filter(|&&g| g).count() > 1 {
            return Err(JobError::Value {
                field: "threshold",
                message: "give one of a threshold, a porosity or a TDF method (tdf)".into(),
            });
        }
        let spec = effective(spec);
        let base: Option<Design> = match &spec.from {
            Some(p) => Some(TdfFile::read_design(p)?),
            None => None,
        };
        let tbss = match (&spec.tbss, &base) {
            (Some(s), _) => load_tbss(s)?,
            (None, Some(b)) => b.tbss.clone(),
            (None, None) => return Err(missing("tbss")),
        };
        let tpms = match (&spec.tpms, &base) {
            (Some(s), _) => TpmsKind::parse(s).map_err(|source| JobError::Tpms {
                field: "tpms",
                source,
            })?,
            (None, Some(b)) => b.tpms,
            (None, None) => return Err(missing("tpms")),
        };
        let thickness = spec
            .sheet_thickness
            .or(base.as_ref().and_then(|b| b.structure.thickness()))
            .unwrap_or(DEFAULT_SHEET_THICKNESS);
        let structure = match (&spec.structure, &base) {
            (Some(s), _) => Structure::parse(s, thickness).map_err(|source| JobError::Tpms {
                field: "structure",
                source,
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
        let resolution = spec
            .resolution
            .as_ref()
            .map(|r| r.get())
            .unwrap_or([100; 3]);
        // Before the TDF is built: a grid that cannot work is refused at once.
        check_grid(periods, resolution)?;
        if let Some(f) = spec.drop_fragments {
            if !(f.is_finite() && (0.0..=1.0).contains(&f)) {
                return Err(JobError::Value {
                    field: "drop_fragments",
                    message: format!("{f} is not a fraction between 0 and 1"),
                });
            }
        }
        let porosity_tdf = match &spec.porosity {
            Some(NumOrExpr::Expr(e)) => Some(TdfSpec::new(TdfMethod::Porosity(e.clone()))),
            _ => None,
        };
        let mut tdf_report = None;
        let threshold = match (spec.tdf.as_ref().or(porosity_tdf.as_ref()), &spec.porosity) {
            (Some(t), _) => {
                let TdfBuild { spline, report, .. } = t.build(&tbss, tpms, structure)?;
                tdf_report = Some(report);
                Threshold::Spline(spline)
            }
            (None, Some(NumOrExpr::Num(p))) => {
                Threshold::Constant(constant_for_porosity(tpms, structure, *p)?)
            }
            (None, _) => match (&spec.threshold, &base) {
                (Some(NumOrExpr::Num(c)), _) if !c.is_finite() => {
                    return Err(JobError::Value {
                        field: "threshold",
                        message: format!("{c} is not a finite number"),
                    })
                }
                (Some(NumOrExpr::Num(c)), _) => Threshold::Constant(*c),
                (Some(NumOrExpr::Expr(e)), _) => {
                    Threshold::parse(e).map_err(TdfError::expr("threshold"))?
                }
                (None, Some(b)) => b.threshold.clone(),
                (None, None) => return Err(missing("threshold")),
            },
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
            preview: spec.preview.clone(),
            drop_fragments: spec.drop_fragments,
        };
        Ok(Job {
            design,
            options,
            outputs,
            tdf: tdf_report,
            seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// Generates the scaffold and writes every output. When a TDF file is to be saved, an
    /// expression threshold is fitted to a B-spline first and the fit is what is generated, so
    /// the file regenerates the same mesh.
    pub fn run(mut self, progress: &dyn Progress) -> Result<Outcome> {
        let start = Instant::now();
        let mut notes = Vec::new();
        if self.outputs.save_tdf.is_some() {
            let (spline, fit) = self.design.threshold.to_spline()?;
            if let Some(f) = fit {
                notes.push(format!(
                    "threshold expression fitted to a {}^3 cubic B-spline for the TDF file (max error {:.2e}, rms {:.2e} on a {}^3 grid); the scaffold uses the fit",
                    f.control[0], f.fit.max_error, f.fit.rms_error, f.grid[0]
                ));
            }
            self.design.threshold = Threshold::Spline(spline);
        }
        let mut scaffold = generate_with_progress(&self.design, &self.options, progress)?;
        if let Some(f) = self.outputs.drop_fragments {
            let removed = scaffold.drop_fragments(f);
            notes.push(format!(
                "removed {removed} loose fragments (components under {f} of the largest)"
            ));
        }
        let Scaffold {
            mesh,
            param_mesh,
            report,
            ..
        } = &mut scaffold;
        report.seconds.tdf = self.tdf.as_ref().map(|t| t.seconds);
        report.tdf = self.tdf;
        let t = Instant::now();
        let out = &self.outputs;
        report.bytes.mesh = write_mesh(mesh, &out.out, out.ascii)?;
        if let Some(p) = &out.param_out {
            report.bytes.param_mesh = Some(write_mesh(param_mesh, p, out.ascii)?);
        }
        if let Some(p) = &out.save_tdf {
            let bytes = TdfFile::write_design(&self.design, p)?;
            report.bytes.tdf = Some(bytes);
            report.storage_saving = Some(1.0 - bytes as f64 / report.bytes.stl_equivalent as f64);
        }
        if let Some(p) = &out.preview {
            let (eye, up) = render::named_view("iso").expect("a named view");
            let bytes = png::write_png(&render::preview(mesh, eye, up, 800), p)?;
            notes.push(format!("wrote preview {} ({bytes} bytes)", p.display()));
        }
        report.seconds.write = t.elapsed().as_secs_f64();
        report.seconds.total = self.seconds + start.elapsed().as_secs_f64();
        if let Some(p) = &out.report {
            let json = serde_json::to_string_pretty(&*report).map_err(|e| JobError::Value {
                field: "report",
                message: e.to_string(),
            })?;
            write_atomic(p, |w| w.write_all(json.as_bytes()))?;
        }
        Ok(Outcome {
            design: self.design,
            scaffold,
            notes,
        })
    }
}

/// The constant threshold whose unit cell has porosity `p`.
fn constant_for_porosity(tpms: TpmsKind, structure: Structure, p: f64) -> Result<f64> {
    let curve = PorosityCurve::new(tpms, CURVE_SAMPLES);
    curve.threshold_for(structure, p).ok_or_else(|| {
        let (a, b) = curve.reachable_porosity(structure);
        JobError::Value {
            field: "porosity",
            message: format!(
                "{p} is outside what {} {} reaches in its valid range ({a:.3} to {b:.3}){}",
                tpms.name(),
                structure.name(),
                structure.porosity_hint()
            ),
        }
    })
}
