//! A whole `generate` run as a library call: a [`DesignSpec`] (a design file and flags laid
//! over it) made into a design, its TDF built, the scaffold generated, every output written and
//! the report filled in. The command line only parses arguments into a spec and prints.
//!
//! Layer: the top of the library, above [`crate::io`] (files in and out), [`crate::tdf`]
//! (fitting TDFs) and [`crate::pipeline`].

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::extract::Batch;
use crate::io::atomic::Staged;
use crate::io::atomic::{check_outputs, commit_all, stage};
use crate::io::design_file::{DesignSpec, Simplify};
use crate::io::limits::{available_memory, free_disk, human, parse_size, peak_memory};
use crate::io::mesh_format::{encode_mesh, encode_mesh_with, MeshFormat, MeshMeta};
use crate::io::mesh_stream::MeshWriter;
use crate::io::tdf_file::TdfFile;
use crate::io::{load_tbss, png, IoError};
use crate::mesh::{render, thickness, Mesh};

mod trim;
pub use trim::{Knob, TrimPlan, TRIM_TOLERANCE, UNIT_CELL_TOLERANCE};

/// At most this many voxels for the automatic thickness measure.
pub const MAX_THICKNESS_VOXELS: f64 = 16e6;
use crate::pipeline::{
    check_grid, generate_beside, generate_streamed, generate_with_progress, AutoResolution,
    CellSize, Design, GenerateOptions, MemoryUse, PipelineError, PorosityTrim, Progress, Report,
    Scaffold, SizeTargetReport, Stage, Streamed, MIN_SAMPLES_PER_CELL,
};
use crate::tbss::{JacobianReport, Tbss};
use crate::tdf::{
    build_sheet, thickness_bounds, NumOrExpr, PerAxis, SheetBuild, SheetTarget, TdfBuild, TdfError,
    TdfMethod, TdfReport, TdfSpec, Threshold,
};
use crate::tpms::{
    design_at, PeriodCoefficients, PorosityCurve, SizeCurve, SizeQuantity, Structure, TpmsError,
    TpmsKind, CURVE_SAMPLES, DEFAULT_SHEET_THICKNESS,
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
    /// The part's mesh cannot be filled: the cause names the defect and where it is.
    #[error("mesh {}", file.display())]
    Part {
        /// The mesh file.
        file: PathBuf,
        /// What is wrong with it.
        #[source]
        source: crate::part::PartError,
    },
    /// No conformal TBSS could be fitted to the part's mesh.
    #[error("mesh {}", file.display())]
    Fit {
        /// The mesh file.
        file: PathBuf,
        /// Why.
        #[source]
        source: crate::part::fit::FitError,
    },
    /// The work would not fit the machine: the message has the figures and what would fit.
    #[error("{0}")]
    TooLarge(String),
    /// `strict`: walls or pores fall below the printing minimums; nothing was written.
    #[error("strict: the design is not printable as asked, so nothing was written: {}", .0.join("; "))]
    Printability(Vec<String>),
    /// The result failed its check, so nothing was written (`keep_invalid` writes it anyway).
    #[error("the result is not a valid solid, so nothing was written: {}. Rerun with --keep-invalid to write it anyway", .0.join("; "))]
    Invalid(Vec<String>),
}

/// Result alias for this module.
pub type Result<T> = std::result::Result<T, JobError>;

fn missing(field: &'static str) -> JobError {
    JobError::Value {
        field,
        message: "not set (give it, or start from a TDF file)".into(),
    }
}

/// The embedded default design's porosity: 0.30 at one end of the ring to 0.75 at the other.
pub const DEFAULT_POROSITY: &str = "0.30 + 0.45*v";

/// The embedded default design: a half ring (`tube`: radii 10 to 20 mm, 10 mm high, 40 mm
/// across) holding a gyroid pore structure of 10 cells along the ring (4.7 mm cells) whose
/// porosity grades from 0.30 at one end to 0.75 at the other ([`DEFAULT_POROSITY`]).
pub fn default_spec() -> DesignSpec {
    DesignSpec {
        tbss: Some("tube".into()),
        tpms: Some("g".into()),
        structure: Some("pore".into()),
        sheet_thickness: Some(NumOrExpr::Num(DEFAULT_SHEET_THICKNESS)),
        cells: Some(PerAxis::Three([2.0, 10.0, 2.0])),
        porosity: Some(NumOrExpr::Expr(DEFAULT_POROSITY.into())),
        resolution: Some(PerAxis::Three([40, 200, 40])),
        out: Some("scaffold.stl".into()),
        ..DesignSpec::default()
    }
}

/// The neutral defaults, for the fields a design that is not the embedded default leaves
/// unset: the unit cube, a gyroid pore structure, one cell, threshold 0 (and, in [`Job::new`],
/// [`DEFAULT_SAMPLES_PER_CELL`] grid cells per unit cell).
pub fn neutral_spec() -> DesignSpec {
    DesignSpec {
        tbss: Some("unit-cube".into()),
        tpms: Some("g".into()),
        structure: Some("pore".into()),
        sheet_thickness: Some(NumOrExpr::Num(DEFAULT_SHEET_THICKNESS)),
        cells: Some(PerAxis::One(1.0)),
        threshold: Some(NumOrExpr::Num(0.0)),
        out: Some("scaffold.stl".into()),
        ..DesignSpec::default()
    }
}

/// Grid cells per unit cell when no resolution is given.
pub const DEFAULT_SAMPLES_PER_CELL: f64 = 20.0;

/// The largest default grid (200^3 nodes): designs of many cells get fewer grid cells per unit
/// cell, down to 8.
pub const DEFAULT_MAX_NODES: f64 = 8e6;

/// The fields that say what the scaffold is (as opposed to where it goes and how finely).
const DESIGN_FIELDS: [&str; 12] = [
    "from",
    "tbss",
    "mesh",
    "tpms",
    "structure",
    "sheet_thickness",
    "cells",
    "threshold",
    "porosity",
    "pore_size",
    "wall_thickness",
    "tdf",
];

/// Which defaults fill the fields `spec` leaves unset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Base {
    /// No design field is set: the embedded default design ([`default_spec`]).
    Embedded,
    /// A TDF file (`from`) gives the design; outputs get the neutral defaults.
    TdfFile,
    /// Some design field is set: the rest are the neutral defaults ([`neutral_spec`]), never
    /// the embedded design's.
    Neutral,
}

impl Base {
    /// Of a specification.
    pub fn of(spec: &DesignSpec) -> Base {
        let set = spec.set_fields();
        if spec.from.is_some() {
            Base::TdfFile
        } else if set.iter().any(|f| DESIGN_FIELDS.contains(&f.as_str())) {
            Base::Neutral
        } else {
            Base::Embedded
        }
    }

    /// How a report names it.
    pub fn label(self) -> &'static str {
        match self {
            Base::Embedded => "embedded default design",
            Base::TdfFile => "TDF file",
            Base::Neutral => "neutral default",
        }
    }
}

/// `spec` with its unset fields filled in: from the embedded default design when `spec` sets
/// no design field at all, else from the neutral defaults ([`neutral_spec`]; with `from`,
/// only the output name, the TDF file giving the design). A TDF method or porosity given in
/// `spec` replaces the default threshold.
pub fn effective(spec: &DesignSpec) -> DesignSpec {
    let mut s = match Base::of(spec) {
        Base::Embedded => default_spec().overlay(spec),
        Base::Neutral => neutral_spec().overlay(spec),
        Base::TdfFile => DesignSpec {
            out: Some("scaffold.stl".into()),
            ..DesignSpec::default()
        }
        .overlay(spec),
    };
    let target = spec.tdf.is_some()
        || spec.porosity.is_some()
        || spec.pore_size.is_some()
        || spec.wall_thickness.is_some();
    if target && spec.threshold.is_none() {
        s.threshold = None;
    }
    if spec.mesh.is_some() {
        // A part's mesh is the solid; its cells default to cubes, DEFAULT_MESH_CELLS along
        // the longest side of its bounding box.
        s.tbss = spec.tbss.clone();
        if spec.cells.is_none() {
            s.cells = None;
        }
    }
    s
}

/// Unit cells along the longest side of a part mesh's bounding box when neither `cells` nor
/// `cell_size` is given (cubic cells).
pub const DEFAULT_MESH_CELLS: f64 = 5.0;

/// One source of settings: a design file or the command line's flags. Later layers override
/// earlier ones.
#[derive(Debug, Clone)]
pub struct Layer {
    /// How the report names it ("flag", "design file d.toml").
    pub label: String,
    /// The file it was read from, an input no output may overwrite.
    pub file: Option<PathBuf>,
    /// What it sets.
    pub spec: DesignSpec,
}

/// The fields whose source a report gives.
const SOURCE_FIELDS: [&str; 9] = [
    "scale",
    "tbss",
    "tpms",
    "structure",
    "sheet_thickness",
    "cells",
    "threshold",
    "resolution",
    "out",
];

fn sources(layers: &[Layer], merged: &DesignSpec) -> BTreeMap<String, String> {
    let base = Base::of(merged);
    let sets: Vec<Vec<String>> = layers.iter().map(|l| l.spec.set_fields()).collect();
    let mut out = BTreeMap::new();
    for field in SOURCE_FIELDS {
        // A part mesh is the solid in place of a TBSS.
        let field = if field == "tbss" && merged.mesh.is_some() {
            "mesh"
        } else {
            field
        };
        let aliases = match field {
            "threshold" => vec![
                "threshold",
                "porosity",
                "pore_size",
                "wall_thickness",
                "tdf",
            ],
            "cells" => vec!["cells", "cell_size"],
            "resolution" => vec!["resolution", "auto_resolution"],
            "scale" => vec!["unit", "scale", "size"],
            f => vec![f],
        };
        let from_layer = layers.iter().zip(&sets).rev().find_map(|(l, set)| {
            aliases
                .iter()
                .find(|a| set.iter().any(|s| s == *a))
                .map(|a| match (field, *a) {
                    ("threshold", "porosity") => format!("{} (porosity)", l.label),
                    ("threshold", "pore_size") => format!("{} (pore size)", l.label),
                    ("threshold", "wall_thickness") => format!("{} (wall thickness)", l.label),
                    ("threshold", "tdf") => format!("{} (TDF method)", l.label),
                    _ => l.label.clone(),
                })
        });
        let source = match (from_layer, field, base) {
            (Some(s), _, _) => s,
            (None, _, Base::Embedded) => base.label().into(),
            (None, "resolution", _) => {
                format!("{DEFAULT_SAMPLES_PER_CELL} grid cells per unit cell, at most 200^3 in all")
            }
            (None, "out", _) => Base::Neutral.label().into(),
            (None, "scale", _) => "none: the coordinates are millimetres".into(),
            (None, _, Base::TdfFile) => match &merged.from {
                Some(f) => format!("TDF file {}", f.display()),
                None => base.label().into(),
            },
            (None, _, _) => base.label().into(),
        };
        out.insert(field.to_string(), source);
    }
    out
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
    /// Write the outputs even when the result fails its check.
    pub keep_invalid: bool,
    /// The voxel side for the thickness measure (None: automatic; 0: skip).
    pub voxel: Option<f64>,
    /// Colour the preview by local wall thickness.
    pub preview_thickness: bool,
    /// The thinnest printable wall (mm).
    pub min_wall: Option<f64>,
    /// The narrowest printable pore (mm).
    pub min_pore: Option<f64>,
    /// The memory the run may take before it streams (bytes; `None`: a quarter of the
    /// available memory).
    pub memory_budget: Option<u64>,
}

impl Outputs {
    /// Whether the output mesh's format holds 32-bit coordinates
    /// ([`MeshFormat::coordinates_f32`]).
    pub fn writes_f32(&self) -> bool {
        MeshFormat::from_path(&self.out, self.ascii).is_ok_and(MeshFormat::coordinates_f32)
    }

    /// The memory budget in bytes: as given, else a quarter of the available memory (8 GiB
    /// when that cannot be told).
    pub fn budget(&self) -> u64 {
        self.memory_budget
            .unwrap_or_else(|| available_memory().map_or(8 << 30, |m| m / 4))
    }

    /// Whether a held run must keep the parameter-cube mesh beside the mapped one: to write it
    /// (`param_out`) or to drop fragments from both (`drop_fragments`).
    pub fn need_param_mesh(&self) -> bool {
        self.param_out.is_some() || self.drop_fragments.is_some()
    }

    /// Whether a run on this grid streams: its estimated memory in memory exceeds the budget.
    pub fn streams(&self, shape: MeshShape, resolution: [usize; 3]) -> bool {
        estimated_memory(shape, resolution, self).0 > self.budget() as f64
    }

    /// Every output file, named by its field.
    pub fn files(&self) -> Vec<(&'static str, &Path)> {
        let mut v = vec![("out", self.out.as_path())];
        let opt = [
            ("param_out", &self.param_out),
            ("report", &self.report),
            ("save_tdf", &self.save_tdf),
            ("preview", &self.preview),
        ];
        v.extend(
            opt.iter()
                .filter_map(|(n, p)| p.as_deref().map(|p| (*n, p))),
        );
        v
    }

    /// Refuses extensions the writers do not honour (mesh formats; `.json`, `.tdf`, `.png`;
    /// `ascii` with anything but STL). A folder is not looked at here: it is refused with
    /// every other place that cannot be written ([`check_outputs`]), not for its name.
    fn check_extensions(&self) -> Result<()> {
        fn file(p: Option<&PathBuf>) -> Option<&PathBuf> {
            p.filter(|p| !p.is_dir())
        }
        let ext = |p: &Path| {
            p.extension()
                .and_then(|e| e.to_str())
                .map(|e| e.to_ascii_lowercase())
                .unwrap_or_default()
        };
        for (field, p) in [
            ("out", Some(&self.out)),
            ("param_out", self.param_out.as_ref()),
        ] {
            let Some(p) = file(p) else { continue };
            let format = MeshFormat::from_path(p, self.ascii).map_err(|_| {
                let what = match ext(p) {
                    e if e.is_empty() => "a name without an extension is".to_string(),
                    e => format!("'.{e}' is"),
                };
                JobError::Value {
                    field,
                    message: format!(
                        "{}: {what} not a mesh format porospline writes (use .stl, .ply, .obj or .3mf)",
                        p.display(),
                    ),
                }
            })?;
            if self.ascii && format != MeshFormat::StlAscii {
                return Err(JobError::Value {
                    field: "ascii",
                    message: format!(
                        "ASCII output is STL only, and {} is .{}: drop --ascii or write .stl",
                        p.display(),
                        ext(p)
                    ),
                });
            }
        }
        for (field, p, want, what) in [
            ("report", &self.report, "json", "a JSON report"),
            ("save_tdf", &self.save_tdf, "tdf", "a TDF file"),
            ("preview", &self.preview, "png", "a PNG image"),
        ] {
            if let Some(p) = file(p.as_ref()) {
                if ext(p) != want {
                    return Err(JobError::Value {
                        field,
                        message: format!(
                            "{} is written as {what}: name it .{want}, not '.{}'",
                            p.display(),
                            ext(p)
                        ),
                    });
                }
            }
        }
        Ok(())
    }
}

/// What the triangle estimate needs of a design: its cells, its TPMS type and structure.
pub type MeshShape = (PeriodCoefficients, TpmsKind, Structure);

/// Triangles of a pore (or rod) solid per unit cell per squared grid cells per unit cell: the
/// most measured over the type's valid thresholds (2 cells a side, 20 grid cells per cell, the
/// caps on the cube's faces included), 15 % more. A sheet has two surfaces: twice as many.
/// Measured: P 26.8, D 38.5, G 31.4, I-WP 35.1, Neovius 36.7, Fischer-Koch S 53.0, F-RD 48.3,
/// Lidinoid 62.3, Split-P 48.7, I2-Y 56.7, Tubular-P 26.8, Tubular-G 31.0; sheets 42.9 (P) to
/// 113.2 (Lidinoid), each under twice its pore's.
pub fn triangles_per_cell(tpms: TpmsKind, structure: Structure) -> f64 {
    let pore = match tpms {
        TpmsKind::P | TpmsKind::TubularP => 31.0,
        TpmsKind::G | TpmsKind::GAuthors => 37.0,
        TpmsKind::TubularG => 36.0,
        TpmsKind::D => 45.0,
        TpmsKind::Iwp => 41.0,
        TpmsKind::Neovius => 43.0,
        TpmsKind::FischerKochS => 61.0,
        TpmsKind::Frd | TpmsKind::SplitP => 56.0,
        TpmsKind::Lidinoid => 72.0,
        TpmsKind::I2Y => 66.0,
    };
    match structure {
        Structure::Sheet { .. } => 2.0 * pore,
        _ => pore,
    }
}

/// About how many triangles, at most, a TPMS solid has on this grid: [`triangles_per_cell`]
/// per unit cell per squared grid cells per unit cell (whose measure took in the caps of a
/// 2-cell cube), and one more per grid square on the cube's faces for the caps of fewer
/// cells. An upper estimate, since it sizes memory and disk before a run: 1.15-1.51 times the
/// most a type and structure make over their valid thresholds (a test); balljoint at 200^3
/// makes 13.25 M, estimated 20.0 M.
pub fn estimated_triangles((periods, tpms, structure): MeshShape, resolution: [usize; 3]) -> f64 {
    let cells: f64 = periods.0.iter().product();
    let [nx, ny, nz] = resolution.map(|r| r as f64);
    let per_cell = (nx * ny * nz / cells).cbrt();
    let caps = 2.0 * (ny * nz + nx * nz + nx * ny);
    triangles_per_cell(tpms, structure) * cells * per_cell * per_cell + caps
}

/// Bytes of memory a run needs per triangle: the mesh (mapped in place), the mesh check's
/// edge lists and the extraction's buffers (measured: about 52 at 200^3).
pub const MEMORY_PER_TRIANGLE: f64 = 64.0;

/// Bytes per triangle more when the parameter-cube mesh is held beside the mapped one, for
/// `param_out` or `drop_fragments` (measured: about 25).
pub const PARAM_MESH_PER_TRIANGLE: f64 = 32.0;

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
    /// Where each setting came from.
    pub sources: BTreeMap<String, String>,
    /// The factor applied to the solid's coordinates to give millimetres.
    pub scale_to_mm: f64,
    /// The longest side of the mesh's bounding box asked for (`size`), in mm.
    pub size_mm: Option<f64>,
    /// How the resolution was chosen, when `auto_resolution` asked.
    pub auto_resolution: Option<AutoResolution>,
    /// The pore size or wall thickness asked for (its achieved value is filled in by the run).
    pub size_target: Option<SizeTargetReport>,
    /// The porosity of each region of the part against the target, when the target was
    /// corrected for the part's volume.
    pub porosity_regions: Option<crate::tdf::RegionPorosity>,
    /// The porosity target held in the part, to be trimmed for the grid before the run
    /// ([`TrimPlan`]).
    pub trim: Option<TrimPlan>,
    /// How the trim went, once the run has made it.
    pub porosity_trim: Option<PorosityTrim>,
    /// What the design stage has to say (printed with the run's notes).
    pub notes: Vec<String>,
    /// Simplify the mesh: within this many mm, or (`Some(None)`) within half the grid
    /// spacing in the part. The run sets [`GenerateOptions::simplify`] from it once the
    /// solid's size is final.
    pub simplify_mm: Option<Option<f64>>,
    /// The conformal fit's figures, when the TBSS was fitted to a part mesh.
    pub conformal: Option<crate::pipeline::ConformalReport>,
}

/// The porosity error `auto_resolution` aims under when no tolerance is given.
pub const DEFAULT_POROSITY_TOLERANCE: f64 = 0.005;

/// Chooses the smallest grid whose porosity error, estimated from three trial grids by
/// Richardson extrapolation, is under `tolerance` (at most 40 grid cells per unit cell).
fn choose_resolution(design: &Design, tolerance: f64) -> Result<AutoResolution> {
    let max = crate::extract::MAX_CELLS;
    let grid = |s: f64| {
        design
            .periods
            .0
            .map(|c| ((s * c).ceil() as usize).clamp(2, max))
    };
    let mut trials = Vec::new();
    for s in [8.0, 12.0, 18.0] {
        let options = GenerateOptions {
            resolution: grid(s),
            jacobian_samples: 21,
            keep_param_mesh: false,
            ..GenerateOptions::default()
        };
        let r = crate::pipeline::generate(design, &options)?.report;
        trials.push((s, r.porosity));
    }
    let (p1, p2, p3) = (trials[0].1, trials[1].1, trials[2].1);
    let ratio: f64 = 1.5;
    let (d1, d2) = (p2 - p1, p3 - p2);
    let order = if d1 != 0.0 && d2 != 0.0 && d1.signum() == d2.signum() {
        ((d1 / d2).abs().ln() / ratio.ln()).clamp(0.5, 3.0)
    } else {
        2.0
    };
    let extrapolated = p3 + d2 / (ratio.powf(order) - 1.0);
    let e3 = (extrapolated - p3).abs();
    // e(s) = e3 (18 / s)^order: the smallest s with e(s) <= tolerance, 8 to 40 per cell.
    let s = (18.0 * (e3 / tolerance).powf(1.0 / order)).clamp(8.0, 40.0);
    let estimated_error = e3 * (18.0 / s).powf(order);
    Ok(AutoResolution {
        trials,
        order,
        extrapolated_porosity: extrapolated,
        tolerance,
        samples_per_cell: s,
        estimated_error,
        resolution: grid(s),
    })
}

/// What a finished run produced.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The design generated (its threshold fitted to a spline when a TDF file was saved).
    pub design: Design,
    /// The full report: as generated, with the TDF construction, file sizes, timings and
    /// memory filled in.
    pub report: Report,
    /// The full Jacobian report.
    pub jacobian: JacobianReport,
    /// The solid in the parameter cube, when the run held it in memory and kept it: for
    /// `param_out`, `drop_fragments` or [`GenerateOptions::keep_param_mesh`] (`None` when it
    /// streamed).
    pub param_mesh: Option<Mesh>,
    /// The physical solid, likewise.
    pub mesh: Option<Mesh>,
    /// Facts about what the run did beyond the design (fits, removed fragments, files).
    pub notes: Vec<String>,
    /// Why the result failed its check (written anyway, as `keep_invalid` asked); empty for a
    /// valid result.
    pub defects: Vec<String>,
}

impl Job {
    /// [`Job::layered`] with `spec` as the one layer, labelled "given".
    pub fn new(spec: &DesignSpec) -> Result<Job> {
        Job::layered(&[Layer {
            label: "given".into(),
            file: None,
            spec: spec.clone(),
        }])
    }

    /// Makes the design, the generation options and the outputs of `layers` (each overriding
    /// the ones before it). Fields none sets come from the TDF file `from`, and then from the
    /// defaults [`effective`] picks. Before any work (the TDF is built here), refuses outputs
    /// that collide with each other or with an input, cannot be written or have the wrong
    /// extension, and runs that would not fit the machine's memory or disk.
    pub fn layered(layers: &[Layer]) -> Result<Job> {
        Job::build(layers, true)
    }

    /// [`Job::layered`], reporting [`Stage::Design`] to `progress` (its start and its end: the
    /// TDF, its correction in the part and the trial grids of an automatic resolution can
    /// take seconds).
    pub fn layered_with_progress(layers: &[Layer], progress: &dyn Progress) -> Result<Job> {
        progress.update(Stage::Design, 0, 1);
        let job = Job::build(layers, true);
        progress.update(Stage::Design, 1, 1);
        job
    }

    /// The design of `layers` alone, for callers that write no mesh (`tdf build`): no output
    /// or size checks.
    pub fn design_only(layers: &[Layer]) -> Result<Job> {
        Job::build(layers, false)
    }

    fn build(layers: &[Layer], for_run: bool) -> Result<Job> {
        let start = Instant::now();
        let merged = layers
            .iter()
            .fold(DesignSpec::default(), |acc, l| acc.overlay(&l.spec));
        let spec = &merged;
        let given = [
            spec.threshold.is_some(),
            spec.tdf.is_some(),
            spec.porosity.is_some(),
            spec.pore_size.is_some(),
            spec.wall_thickness.is_some(),
        ];
        if given.iter().filter(|&&g| g).count() > 1 {
            return Err(JobError::Value {
                field: "threshold",
                message: "give one of a threshold, a porosity, a pore size, a wall thickness or a TDF method (tdf)".into(),
            });
        }
        let size_target = match (&spec.pore_size, &spec.wall_thickness) {
            (Some(t), _) => Some((SizeQuantity::PoreSize, t.clone())),
            (_, Some(t)) => Some((SizeQuantity::WallThickness, t.clone())),
            _ => None,
        };
        if let Some((q, _)) = &size_target {
            if spec.voxel == Some(0.0) {
                return Err(JobError::Value {
                    field: q.field(),
                    message:
                        "is measured on the mesh by the thickness measure, which voxel = 0 skips"
                            .into(),
                });
            }
        }
        let thickness_given = spec.sheet_thickness.is_some();
        let mut sources = sources(layers, spec);
        let spec = effective(spec);
        let outputs = Outputs {
            out: spec.out.clone().unwrap_or_else(|| "scaffold.stl".into()),
            ascii: spec.ascii.unwrap_or(false),
            param_out: spec.param_out.clone(),
            report: spec.report.clone(),
            save_tdf: spec.save_tdf.clone(),
            preview: spec.preview.clone(),
            drop_fragments: spec.drop_fragments,
            keep_invalid: spec.keep_invalid.unwrap_or(false),
            voxel: spec.voxel,
            min_wall: spec.min_wall,
            min_pore: spec.min_pore,
            memory_budget: spec
                .memory_budget
                .as_deref()
                .map(parse_size)
                .transpose()
                .map_err(|message| JobError::Value {
                    field: "memory_budget",
                    message,
                })?,
            preview_thickness: match spec.preview_color.as_deref() {
                None | Some("plain") => false,
                Some("thickness") => true,
                Some(o) => {
                    return Err(JobError::Value {
                        field: "preview_color",
                        message: format!("'{o}' is not plain or thickness"),
                    })
                }
            },
        };
        for (field, v) in [("min_wall", spec.min_wall), ("min_pore", spec.min_pore)] {
            match v {
                Some(m) if !(m.is_finite() && m > 0.0) => {
                    return Err(JobError::Value {
                        field,
                        message: format!("{m} is not a positive size in mm"),
                    })
                }
                Some(_) if spec.voxel == Some(0.0) => {
                    return Err(JobError::Value {
                        field,
                        message: "needs the thickness measure, which voxel = 0 skips".into(),
                    })
                }
                _ => {}
            }
        }
        if let Some(v) = outputs.voxel {
            if !(v.is_finite() && v >= 0.0) {
                return Err(JobError::Value {
                    field: "voxel",
                    message: format!("{v} is not a size in mm (0 skips the thickness measure)"),
                });
            }
        }
        if for_run {
            outputs.check_extensions()?;
            let tbss_file = spec.tbss.as_deref().map(Path::new).filter(|p| p.exists());
            let mut inputs: Vec<(&str, &Path)> = layers
                .iter()
                .filter_map(|l| l.file.as_deref().map(|f| ("design file", f)))
                .collect();
            inputs.extend(spec.from.as_deref().map(|f| ("from", f)));
            inputs.extend(tbss_file.map(|f| ("tbss", f)));
            inputs.extend(spec.mesh.as_deref().map(|f| ("mesh", f)));
            check_outputs(&outputs.files(), &inputs)?;
        }
        let base: Option<Design> = match &spec.from {
            Some(p) => Some(TdfFile::read_design(p)?),
            None => None,
        };
        if spec.skin.is_some() && spec.mesh.is_none() {
            return Err(JobError::Value {
                field: "skin",
                message: "is a shell under a part mesh's surface: give mesh too".into(),
            });
        }
        let mut conformal_tbss = None;
        let mut conformal_note = None;
        let mut part_notes = Vec::new();
        let mut conformal_report = None;
        let clip = match &spec.mesh {
            Some(_) if spec.tbss.is_some() || spec.from.is_some() => {
                return Err(JobError::Value {
                    field: "mesh",
                    message: "give one solid: mesh, tbss or from".into(),
                })
            }
            Some(path) if spec.conformal == Some(true) => {
                if spec.skin.is_some() {
                    return Err(JobError::Value {
                        field: "skin",
                        message: "is for infill: leave it out with conformal".into(),
                    });
                }
                let (part, factor) = load_part(path, &spec, &mut part_notes)?;
                let fit =
                    crate::part::fit::fit_tbss(&part, Default::default()).map_err(|source| {
                        JobError::Fit {
                            file: path.to_path_buf(),
                            source,
                        }
                    })?;
                if let (Some(true), Some(source)) = (spec.strict, fit.crossing_error()) {
                    return Err(JobError::Fit {
                        file: path.to_path_buf(),
                        source,
                    });
                }
                let r = crate::pipeline::ConformalReport {
                    boundary_max_mm: fit.boundary_max,
                    boundary_mean_mm: fit.boundary_mean,
                    mesh_max_mm: fit.mesh_max,
                    mesh_mean_mm: fit.mesh_mean,
                    diagonal_mm: fit.size,
                    sphere_flipped: fit.sphere_flipped,
                    sphere_spread: fit.sphere_spread,
                    cell_spread: fit.cell_spread,
                    cell_aspect: fit.cell_aspect,
                    grid_inverted: fit
                        .untangled
                        .map_or([0, 0], |u| [u.inverted_before, u.inverted_after]),
                    boundary_crossings: fit.boundary_crossings.map_or(0, |c| c.0),
                    folded_fraction: fit.jacobian.folded_fraction,
                    fit_rms_mm: fit.fit_rms,
                    split_triangles: fit.split.map(|(a, b)| [a, b]),
                };
                conformal_note = Some(format!(
                    "conformal TBSS fitted to {}: boundary within {:.4} mm of the mesh (mean {:.4} mm, {:.2}% of its diagonal at most), mesh within {:.4} mm of the boundary ({:.2}%), {:.2}% of its triangles flipped on the sphere map, cell sizes vary {:.2}-fold (5th to 95th percentile), det J folded in {:.3e} of samples, the boundary crossing itself in {} pairs of sampled triangles (--strict refuses folds and crossings)",
                    path.display(),
                    r.boundary_max_mm,
                    r.boundary_mean_mm,
                    100.0 * r.boundary_max_mm / r.diagonal_mm,
                    r.mesh_max_mm,
                    100.0 * r.mesh_max_mm / r.diagonal_mm,
                    100.0 * r.sphere_flipped,
                    r.cell_spread,
                    r.folded_fraction,
                    r.boundary_crossings
                ));
                if let (Some(note), Some([a, b])) = (&mut conformal_note, r.split_triangles) {
                    note.push_str(&format!(
                        "; the mesh's {a} triangles were split into {b} (edges of at most a twentieth of its diagonal) for the sphere map, the same surface"
                    ));
                }
                conformal_report = Some(r);
                conformal_tbss = Some((fit.tbss, factor));
                None
            }
            Some(path) => {
                let (part, factor) = load_part(path, &spec, &mut part_notes)?;
                if let Some(s) = spec.skin {
                    let (lo, hi) = part.bounding_box();
                    let half = 0.5 * (hi - lo).min_element();
                    if !(s.is_finite() && s > 0.0 && s < half) {
                        return Err(JobError::Value {
                            field: "skin",
                            message: format!(
                                "{s} is not a thickness in mm between 0 and half the part's smallest side ({half:.3} mm)"
                            ),
                        });
                    }
                }
                Some((crate::part::PartClip::new(part, spec.skin), factor))
            }
            None => None,
        };
        let (tbss, scale_to_mm) = match (&clip, conformal_tbss) {
            (Some((clip, factor)), _) => (clip.box_tbss(), *factor),
            (None, Some(t)) => t,
            (None, None) => {
                let tbss = match (&spec.tbss, &base) {
                    (Some(s), _) => load_tbss(s)?,
                    (None, Some(b)) => b.tbss.clone(),
                    (None, None) => return Err(missing("tbss")),
                };
                to_millimetres(tbss, &spec)?
            }
        };
        tbss.checked_volume().map_err(IoError::from)?;
        if clip.is_some() && outputs.save_tdf.is_some() {
            return Err(JobError::Value {
                field: "save_tdf",
                message: "a TDF file holds a TBSS, not a part mesh: leave save_tdf out with mesh"
                    .into(),
            });
        }
        let tpms = match (&spec.tpms, &base) {
            (Some(s), _) => TpmsKind::parse(s).map_err(|source| JobError::Tpms {
                field: "tpms",
                source,
            })?,
            (None, Some(b)) => b.tpms,
            (None, None) => return Err(missing("tpms")),
        };
        // A sheet's thickness: one number, or a field (an expression, or the TDF file's).
        let mut thickness_field = match &spec.sheet_thickness {
            Some(NumOrExpr::Expr(e)) => {
                Some(Threshold::parse(e).map_err(TdfError::expr("sheet_thickness"))?)
            }
            Some(NumOrExpr::Num(_)) if thickness_given => None,
            // A target solves the thickness: the TDF file's field gives way.
            _ if spec.porosity.is_some() || size_target.is_some() => None,
            _ => base.as_ref().and_then(|b| b.sheet_thickness.clone()),
        };
        let thickness = match (&spec.sheet_thickness, &thickness_field) {
            // A field's nominal thickness is its largest: the sheet's valid thresholds are
            // those that keep its thickest band valid.
            (_, Some(t)) => t.range(33).1,
            (Some(NumOrExpr::Num(x)), None) if thickness_given => *x,
            _ => base
                .as_ref()
                .and_then(|b| b.structure.thickness())
                .unwrap_or(DEFAULT_SHEET_THICKNESS),
        };
        if !(thickness.is_finite() && thickness > 0.0) && thickness_field.is_some() {
            return Err(JobError::Value {
                field: "sheet_thickness",
                message: format!(
                    "the thickness field reaches at most {thickness}: a thickness is positive"
                ),
            });
        }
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
        let periods = match (&spec.cells, &spec.cell_size, &base) {
            (Some(_), Some(_), _) if cell_size_given_with_cells(layers) => {
                return Err(JobError::Value {
                    field: "cell_size",
                    message: "give cells or cell_size, not both".into(),
                })
            }
            // In a part's box, cells of exactly the size asked (no whole cells to keep).
            (_, Some(size), _) => match &clip {
                Some((c, _)) => cells_for_size(c.size.to_array(), size.get(), false)?,
                None => cells_for_size(mean_lengths(&tbss), size.get(), true)?,
            },
            (Some(c), None, _) => PeriodCoefficients(c.get()),
            (None, None, Some(b)) => b.periods,
            (None, None, None) if clip.is_some() => {
                let box_size = clip.as_ref().expect("checked").0.size;
                sources.insert(
                    "cells".into(),
                    format!(
                        "default: cubic cells, {DEFAULT_MESH_CELLS} along the part's longest side"
                    ),
                );
                let cell = box_size.max_element() / DEFAULT_MESH_CELLS;
                cells_for_size(box_size.to_array(), [cell; 3], false)?
            }
            (None, None, None) => return Err(missing("cells")),
        };
        if periods.0.iter().any(|&p| !(p.is_finite() && p > 0.0)) {
            return Err(PipelineError::BadPeriods(periods.0).into());
        }
        let resolution = match &spec.resolution {
            Some(r) => r.get(),
            None => {
                let max = crate::extract::MAX_CELLS;
                if let Some((a, c)) = periods
                    .0
                    .iter()
                    .enumerate()
                    .find(|(_, &c)| MIN_SAMPLES_PER_CELL * c > max as f64)
                {
                    return Err(JobError::Value {
                        field: "cells",
                        message: format!(
                            "{c} cells along {} need at least {} grid cells (2 per cell), more than the {max} the extraction takes: give at most {} cells",
                            ['u', 'v', 'w'][a],
                            (MIN_SAMPLES_PER_CELL * c).ceil(),
                            max / 2
                        ),
                    });
                }
                // 20 per cell, but a grid of at most DEFAULT_MAX_NODES (fewer per cell for
                // designs of many cells, never fewer than the 8 a faithful surface wants).
                let cells: f64 = periods.0.iter().product();
                let per_cell = (DEFAULT_MAX_NODES / cells).cbrt().clamp(
                    crate::pipeline::GOOD_SAMPLES_PER_CELL,
                    DEFAULT_SAMPLES_PER_CELL,
                );
                periods
                    .0
                    .map(|c| ((per_cell * c).ceil() as usize).clamp(2, max))
            }
        };
        // Before the TDF is built: a grid that cannot work is refused at once.
        check_grid(periods, resolution)?;
        if for_run {
            check_limits((periods, tpms, structure), resolution, &outputs)?;
        }
        if let Some(f) = spec.drop_fragments {
            if !(f.is_finite() && (0.0..=1.0).contains(&f)) {
                return Err(JobError::Value {
                    field: "drop_fragments",
                    message: format!("{f} is not a fraction between 0 and 1"),
                });
            }
        }
        // A pore size or wall thickness: thresholds from the type's size curve at the
        // design's cell size (for a sheet, its thickness and a centred band).
        let mut structure = structure;
        let mut size_threshold = None;
        let mut sheet_build: Option<SheetBuild> = None;
        let mut size_report = None;
        let size_tdf = match &size_target {
            None => None,
            Some((q, target)) => {
                let cell_mm = mean_cell_mm(&tbss, periods);
                let curve = SizeCurve::cached(tpms, structure);
                let (a, b) = curve.reach(*q);
                let is_sheet = matches!(structure, Structure::Sheet { .. });
                if is_sheet && (thickness_given || thickness_field.is_some()) {
                    return Err(JobError::Value {
                        field: q.field(),
                        message: "sets a sheet's thickness: give it or sheet_thickness, not both"
                            .into(),
                    });
                }
                let (target_mm, tdf) = match target {
                    NumOrExpr::Num(x) => {
                        let Some(p) = curve.parameter_for(*q, x / cell_mm) else {
                            return Err(JobError::Value {
                                field: q.field(),
                                message: format!(
                                    "{x} mm is outside what {} {} reaches with {cell_mm:.3} mm cells ({:.3} to {:.3} mm): change the cell size (cell_size) or the target",
                                    tpms.name(),
                                    structure.name(),
                                    a * cell_mm,
                                    b * cell_mm
                                ),
                            });
                        };
                        let (s, c) = design_at(tpms, structure, p);
                        structure = s;
                        size_threshold = Some(c);
                        ([*x, *x], None)
                    }
                    NumOrExpr::Expr(e) => {
                        let spec = TdfSpec::new(TdfMethod::Size {
                            quantity: *q,
                            expr: e.clone(),
                            cell_mm,
                        });
                        if is_sheet {
                            // A graded size on a sheet is a graded thickness.
                            let target = SheetTarget::Size {
                                quantity: *q,
                                expr: e,
                                cell_mm,
                            };
                            let (b, _) = build_sheet(&spec, target, &tbss, tpms, periods, false)?;
                            sheet_build = Some(b);
                        }
                        let expr = crate::expr::Expr::parse(e, &["u", "v", "w"])
                            .map_err(TdfError::expr(q.field()))?;
                        // The target's range over the TDF's grid, for the report.
                        let n = spec.grid;
                        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                        let t = |i: usize, a: usize| i as f64 / (n[a] - 1) as f64;
                        for i in 0..n[0] {
                            for j in 0..n[1] {
                                for k in 0..n[2] {
                                    let v = expr.eval(&[t(i, 0), t(j, 1), t(k, 2)]);
                                    lo = lo.min(v);
                                    hi = hi.max(v);
                                }
                            }
                        }
                        // A sheet's TDF is its solved thickness's (sheet_build), not this.
                        ([lo, hi], (!is_sheet).then_some(spec))
                    }
                };
                size_report = Some(SizeTargetReport {
                    quantity: *q,
                    target_mm,
                    cell_mm,
                    curve_reach_mm: [a * cell_mm, b * cell_mm],
                    achieved_mm: None,
                    relative_error: None,
                });
                tdf
            }
        };
        // A porosity target holds in the part (each region weighted by det J) unless asked
        // for in the parameter cube; a solid of constant det J needs no correction.
        let physical = match spec.porosity_space.as_deref() {
            None | Some("physical") => true,
            Some("parametric") => false,
            Some(o) => {
                return Err(JobError::Value {
                    field: "porosity_space",
                    message: format!("'{o}' is not physical or parametric"),
                })
            }
        };
        let mut notes: Vec<String> = part_notes;
        notes.extend(conformal_note);
        let mut porosity_regions = None;
        let is_sheet = matches!(structure, Structure::Sheet { .. });
        let correct_in_part = physical && !uniform_det_j(&tbss);
        if let (Some(_), true) = (&spec.porosity, is_sheet) {
            if thickness_field.is_some() {
                return Err(JobError::Value {
                    field: "porosity",
                    message: "a sheet's porosity sets its thickness: give the porosity or a graded sheet_thickness, not both".into(),
                });
            }
        }
        // A porosity on a sheet whose thickness is not given solves the thickness, with the
        // band centred (a number in a solid of uniform det J: one thickness).
        let solve_sheet = is_sheet && !thickness_given;
        let sheet_porosity = match &spec.porosity {
            Some(p) if solve_sheet => {
                let text = match p {
                    NumOrExpr::Num(x) => format!("{x}"),
                    NumOrExpr::Expr(e) => e.clone(),
                };
                match (p, correct_in_part) {
                    (NumOrExpr::Num(x), false) => {
                        let table = PorosityCurve::new(tpms, CURVE_SAMPLES).centred_sheet_table();
                        let Some(t) = table.threshold(*x) else {
                            let (a, b) = table.range();
                            return Err(JobError::Value {
                                field: "porosity",
                                message: format!("{x} is outside what a {} sheet reaches with its band in the valid range ({a:.3} to {b:.3})", tpms.name()),
                            });
                        };
                        structure = Structure::Sheet { thickness: t };
                        size_threshold = Some(tpms.sheet_centre() + 0.5 * t);
                        None
                    }
                    _ => {
                        let tdf = TdfSpec::new(TdfMethod::Porosity(text.clone()));
                        let target = SheetTarget::Porosity(&text);
                        let (b, r) =
                            build_sheet(&tdf, target, &tbss, tpms, periods, correct_in_part)?;
                        porosity_regions = r;
                        Some(b)
                    }
                }
            }
            _ => None,
        };
        sheet_build = sheet_build.or(sheet_porosity);
        let physical_tdf = match &spec.porosity {
            Some(_) if solve_sheet => None,
            Some(p) if correct_in_part => {
                if let Structure::Sheet { .. } = structure {
                    notes.push("a sheet of a given thickness holds its porosity in the parameter cube (its threshold is solved, and a band's porosity is not monotone in it): leave sheet_thickness out to have the thickness solved and the porosity held in the part".to_string());
                    None
                } else {
                    let text = match p {
                        NumOrExpr::Num(x) => {
                            constant_for_porosity(tpms, structure, *x)?;
                            format!("{x}")
                        }
                        NumOrExpr::Expr(e) => e.clone(),
                    };
                    let tdf = TdfSpec::new(TdfMethod::Porosity(text.clone()));
                    let (b, r) =
                        crate::tdf::build_physical(&tdf, &text, &tbss, tpms, structure, periods)?;
                    porosity_regions = Some(r);
                    Some(b)
                }
            }
            _ => None,
        };
        let porosity_tdf = match &spec.porosity {
            Some(NumOrExpr::Expr(e)) => Some(TdfSpec::new(TdfMethod::Porosity(e.clone()))),
            _ => size_tdf,
        };
        let mut tdf_report = None;
        // A solved sheet: its thickness field, and the threshold that centres its band.
        let mut sheet_threshold = None;
        if let Some(b) = sheet_build {
            structure = Structure::Sheet {
                thickness: thickness_bounds(tpms).1,
            };
            tdf_report = Some(b.thickness.report);
            thickness_field = Some(Threshold::Spline(b.thickness.spline));
            sheet_threshold = Some(Threshold::Spline(b.threshold));
        }
        // A sheet whose thickness a target solved says so.
        let solved =
            (solve_sheet && spec.porosity.is_some()) || (is_sheet && size_target.is_some());
        if solved {
            if let Some(t) = sources.get("threshold").cloned() {
                sources.insert("sheet_thickness".into(), t);
            }
        }
        let threshold = match (spec.tdf.as_ref().or(porosity_tdf.as_ref()), &spec.porosity) {
            _ if sheet_threshold.is_some() => sheet_threshold.take().expect("checked"),
            _ if physical_tdf.is_some() || size_threshold.is_some() => {
                match (physical_tdf, size_threshold) {
                    (Some(TdfBuild { spline, report, .. }), _) => {
                        tdf_report = Some(report);
                        Threshold::Spline(spline)
                    }
                    (None, c) => Threshold::Constant(c.unwrap_or_default()),
                }
            }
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
        let infill = clip.is_some();
        // A porosity target held in the part is trimmed on the mesh (see `trim`): not with a
        // skin (whose solid the target does not count), nor on a sheet of a given thickness
        // (which holds its porosity in the parameter cube).
        let skin = clip.as_ref().is_some_and(|(c, _)| c.skin.is_some());
        let trim = match &spec.porosity {
            Some(p)
                if physical && !skin && size_target.is_none() && !(is_sheet && thickness_given) =>
            {
                let target = match p {
                    NumOrExpr::Num(x) => *x,
                    NumOrExpr::Expr(e) => {
                        let expr = crate::expr::Expr::parse(e, &["u", "v", "w"])
                            .map_err(TdfError::expr("porosity"))?;
                        match &clip {
                            Some((c, _)) => trim::part_mean(c, &expr),
                            None => trim::solid_mean(&tbss, &expr),
                        }
                    }
                };
                let knob = if solve_sheet {
                    Knob::CentredSheet
                } else {
                    Knob::Threshold
                };
                // What the region correction left of the target on the exact solid (its
                // samples' whole part): the unit cells' trim takes it out too.
                let residual = porosity_regions
                    .as_ref()
                    .map_or(0.0, |r: &crate::tdf::RegionPorosity| target - r.whole_after);
                Some(TrimPlan {
                    target,
                    knob,
                    residual,
                })
            }
            _ => None,
        };
        let design = Design {
            tbss,
            tpms,
            structure,
            periods,
            threshold,
            sheet_thickness: thickness_field,
            part: clip.map(|(c, _)| std::sync::Arc::new(c)),
        };
        let mut auto_resolution = None;
        let resolution = if spec.auto_resolution == Some(true) {
            let tolerance = spec
                .porosity_tolerance
                .unwrap_or(DEFAULT_POROSITY_TOLERANCE);
            if !(tolerance.is_finite() && tolerance > 0.0) {
                return Err(JobError::Value {
                    field: "porosity_tolerance",
                    message: format!("{tolerance} is not a positive porosity error"),
                });
            }
            let a = choose_resolution(&design, tolerance)?;
            let r = a.resolution;
            if for_run {
                check_limits((periods, tpms, structure), r, &outputs)?;
            }
            auto_resolution = Some(a);
            r
        } else {
            resolution
        };
        let options = GenerateOptions {
            resolution,
            strict: spec.strict.unwrap_or(false),
            // Kept when the outputs need it (`Job::run`), or when set here by the caller.
            keep_param_mesh: false,
            // The mesh is checked and measured as written: rounded to f32 where the file is.
            round_to_f32: outputs.writes_f32(),
            ..GenerateOptions::default()
        };
        let simplify_mm = match spec.simplify {
            None | Some(Simplify::On(false)) => None,
            Some(Simplify::On(true)) => Some(None),
            Some(Simplify::Tolerance(t)) if t.is_finite() && t > 0.0 => Some(Some(t)),
            Some(Simplify::Tolerance(t)) => {
                return Err(JobError::Value {
                    field: "simplify",
                    message: format!(
                        "{t} is not a tolerance in mm: give a positive number, or true for half the grid spacing in the part"
                    ),
                })
            }
        };
        if simplify_mm.is_some() && outputs.drop_fragments.is_some() {
            notes.push(
                "drop_fragments removes components after simplification; the simplify report's counts are before it"
                    .into(),
            );
        }
        Ok(Job {
            design,
            options,
            outputs,
            tdf: tdf_report,
            seconds: start.elapsed().as_secs_f64(),
            sources,
            scale_to_mm,
            // A part mesh was scaled to the size itself (the infill is cut by it).
            size_mm: spec.size.filter(|_| !infill),
            auto_resolution,
            size_target: size_report,
            porosity_regions,
            trim,
            porosity_trim: None,
            notes,
            simplify_mm,
            conformal: conformal_report,
        })
    }

    /// Generates the scaffold and writes every output. When a TDF file is to be saved, an
    /// expression threshold is fitted to a B-spline first and the fit is what is generated, so
    /// the file regenerates the same mesh. When the meshes would take more memory than the
    /// budget ([`Outputs::budget`]), the run streams ([`generate_streamed`]): the same files
    /// and report, in memory that grows with the square of the resolution.
    pub fn run(mut self, progress: &dyn Progress) -> Result<Outcome> {
        let start = Instant::now();
        let mut notes = std::mem::take(&mut self.notes);
        if self.outputs.save_tdf.is_some() {
            notes.extend(fit_for_tdf_file(&mut self.design)?);
            let p = self.design.periods.0;
            if p.iter().any(|c| c.fract() != 0.0) {
                notes.push(format!(
                    "the TDF file's cells {p:?} are not whole numbers: its period line holds them rounded, {:?}, the integers the authors' reader expects (their program makes that many cells, a different scaffold); porospline reads the exact counts from the [porospline: cells ...] mark",
                    p.map(|c| c.round().max(1.0))
                ));
            }
        }
        if let Some(plan) = self.trim.take() {
            let t = trim::trim(&mut self.design, &self.options, plan, progress)?;
            if t.clamped {
                notes.push(format!(
                    "porosity {:.4} is out of reach in this part: the {} is held at the edge of {} {}'s valid range (the trials gave {}); the report's porosity is what was made",
                    t.target,
                    t.field,
                    self.design.tpms.name(),
                    self.design.structure.name(),
                    t.trials
                        .iter()
                        .map(|x| format!("{:.4}", x.1))
                        .collect::<Vec<_>>()
                        .join(", ")
                ));
            }
            self.porosity_trim = Some(t);
        }
        let d = &self.design;
        let (whole, streamed) = estimated_memory(
            (d.periods, d.tpms, d.structure),
            self.options.resolution,
            &self.outputs,
        );
        let budget = self.outputs.budget();
        let memory = MemoryUse {
            streamed: whole > budget as f64,
            budget_bytes: budget,
            estimated_in_memory_bytes: whole as u64,
            estimated_streamed_bytes: streamed as u64,
            peak_bytes: None,
        };
        if memory.streamed {
            return self.run_streamed(progress, start, notes, memory);
        }
        // Sized before generating (as a streamed run is), or after.
        let mut sized = false;
        if self.simplify_mm.is_some() {
            if let Some(size) = self.size_mm {
                sized = true;
                // The tolerance is in the final millimetres: the size first, from a pass that
                // measures the unsimplified mesh's box.
                self.scale_for_size(size, progress)?;
                notes.push("one pass over the grid measured the mesh's box first, for the size asked, so that the simplification's tolerance is in the final millimetres".into());
            }
            self.set_simplify(&mut notes);
        }
        // The parameter mesh is held only for the outputs that need it.
        self.options.keep_param_mesh |= self.outputs.need_param_mesh();
        let mut size_target = self.size_target.take();
        let resize = self.size_mm.filter(|_| !sized);
        let strict = self.options.strict;
        let abandon = AtomicBool::new(false);
        let (scaffold, written, measured) =
            if resize.is_none() && self.outputs.drop_fragments.is_none() {
                // Nothing changes the mesh after its check: the writing starts beside the
                // check, and is abandoned when the check refuses the mesh.
                let (out, design) = (&self.outputs, &self.design);
                generate_beside(
                    design,
                    &self.options,
                    progress,
                    |mesh, param_mesh, report| {
                        let meta = mesh_meta(&out.out, report);
                        write_meshes(out, mesh, param_mesh, &meta, &abandon)
                    },
                    |mesh, report| {
                        let measured = refuse_defects(out, report).and_then(|()| {
                            let m = (out, design, strict);
                            measure_mesh(m, &mut size_target, report, mesh, progress)
                        });
                        abandoning(&abandon, measured)
                    },
                )?
            } else {
                let mut scaffold = generate_with_progress(&self.design, &self.options, progress)?;
                if let Some(size) = resize {
                    // The solid was scaled by its sampled bounding box; the mesh's own box
                    // decides.
                    if let Some(f) = size_factor(size, scaffold.report.bbox_mm) {
                        scaffold.rescale(f);
                        self.design.tbss = self.design.tbss.scaled(f).map_err(IoError::from)?;
                        self.scale_to_mm *= f;
                    }
                }
                if let Some(f) = self.outputs.drop_fragments {
                    let removed = scaffold.drop_fragments(f)?;
                    notes.push(format!(
                        "removed {removed} loose fragments (components under {f} of the largest)"
                    ));
                }
                // The result is checked before anything is kept.
                refuse_defects(&self.outputs, &scaffold.report)?;
                let (out, design) = (&self.outputs, &self.design);
                let Scaffold {
                    mesh,
                    param_mesh,
                    report,
                    ..
                } = &mut scaffold;
                let meta = mesh_meta(&out.out, report);
                let (written, measured) = write_beside_measure(
                    || write_meshes(out, mesh, param_mesh.as_ref(), &meta, &abandon),
                    || {
                        let m = (out, design, strict);
                        let measured = measure_mesh(m, &mut size_target, report, mesh, progress);
                        abandoning(&abandon, measured)
                    },
                );
                (scaffold, written, measured)
            };
        let ((mut staged, writing), wall_field) = measured_first(written, measured)?;
        let Scaffold {
            mesh,
            param_mesh,
            mut report,
            jacobian,
        } = scaffold;
        report.scale_to_mm = Some(self.scale_to_mm);
        report.conformal = self.conformal.clone();
        let defects = report.check.defects();
        report.size_target = size_target;
        self.fill_report(&mut report, memory);
        let t = Instant::now();
        let out = &self.outputs;
        let outputs_in_all = out.files().len();
        progress.update(Stage::Write, staged.len(), outputs_in_all);
        mesh_bytes(&mut report, &staged);
        self.stage_tdf(&mut report, &mut staged)?;
        progress.update(Stage::Write, staged.len(), outputs_in_all);
        if let Some(p) = &out.preview {
            let (eye, up) = render::named_view("iso").expect("a named view");
            let colors = if out.preview_thickness {
                let field = wall_field.unwrap_or_else(|| {
                    thickness::WallField::of(&mesh, report.cell_size_mm.mean[0] / 30.0)
                });
                let t = field.per_triangle(&mesh);
                let lo = t
                    .iter()
                    .copied()
                    .filter(|&x| x > 0.0)
                    .fold(f64::INFINITY, f64::min);
                let hi = t.iter().copied().fold(0.0, f64::max);
                notes.push(thickness_note(lo, hi, field.grid.spacing));
                Some(t.iter().map(|&x| ramp(x, lo, hi)).collect::<Vec<_>>())
            } else {
                None
            };
            let marks = fold_marks(&report, &mut notes);
            let image = render::preview_marked(&mesh, eye, up, 800, colors.as_deref(), &marks);
            stage_png(p, &image, &mut staged, &mut notes)?;
            progress.update(Stage::Write, staged.len(), outputs_in_all);
        }
        // The meshes' writing (beside the measure) and what came after it.
        report.seconds.write = writing + t.elapsed().as_secs_f64();
        self.finish(report, staged, start, progress, outputs_in_all)
            .map(|report| Outcome {
                design: self.design,
                report,
                jacobian,
                param_mesh,
                mesh: Some(mesh),
                notes,
                defects,
            })
    }

    /// [`Job::run`] streamed: the mesh is made, checked, written, voxelized for the measure
    /// and drawn for the preview batch by batch of slabs. What needs the whole mesh first (its
    /// box for `size`, a finer voxelization for thin walls, a preview coloured by a measured
    /// thickness) takes another streamed pass.
    fn run_streamed(
        mut self,
        progress: &dyn Progress,
        start: Instant,
        mut notes: Vec<String>,
        memory: MemoryUse,
    ) -> Result<Outcome> {
        if self.outputs.drop_fragments.is_some() {
            return Err(JobError::Value {
                field: "drop_fragments",
                message: format!(
                    "needs the whole mesh in memory, and this run streams (the meshes would take about {}, over the memory budget of {}): raise --memory-budget or lower the resolution",
                    human(memory.estimated_in_memory_bytes),
                    human(memory.budget_bytes)
                ),
            });
        }
        notes.push(format!(
            "streamed: the meshes would take about {} in memory, over the budget of {}; made, checked and written slab by slab instead (about {})",
            human(memory.estimated_in_memory_bytes),
            human(memory.budget_bytes),
            human(memory.estimated_streamed_bytes)
        ));
        let mut passes = 1;
        if let Some(size) = self.size_mm {
            // The mesh's own box decides the size: a first pass measures it.
            self.scale_for_size(size, progress)?;
            passes += 1;
        }
        if self.simplify_mm.is_some() {
            self.set_simplify(&mut notes);
        }
        let out = self.outputs.clone();
        let part = measure_part(&self.design);
        // The measure's grids, voxelized during the pass (a ray crossing list per column is
        // cheap, another pass over a fine grid is not).
        let mut voxelizers = measure_voxelizers(&out, &part, &self.design);
        let (eye, up) = render::named_view("iso").expect("a named view");
        let preview_bounds = part.bounding_box();
        let mut canvas = (out.preview.is_some() && !out.preview_thickness)
            .then(|| render::Canvas::preview(preview_bounds, eye, up, 800));
        let mut voxelizing = 0.0;
        let mut writer = MeshWriter::create(&out.out, MeshFormat::from_path(&out.out, out.ascii)?)?;
        let mut param_writer = match &out.param_out {
            Some(p) => Some(MeshWriter::create(p, MeshFormat::from_path(p, out.ascii)?)?),
            None => None,
        };
        let streamed = generate_streamed(
            &self.design,
            &self.options,
            progress,
            &mut |param: &Batch<'_>, mesh: &Batch<'_>| -> Result<()> {
                writer.push(mesh)?;
                if let Some(w) = &mut param_writer {
                    w.push(param)?;
                }
                let t = Instant::now();
                thickness::Voxelizer::add_to_all(
                    &mut voxelizers,
                    &|i| mesh.position(i),
                    mesh.triangles,
                );
                voxelizing += t.elapsed().as_secs_f64();
                if let Some(c) = &mut canvas {
                    c.draw(&|i| mesh.position(i), mesh.triangles, None);
                }
                Ok(())
            },
        )?;
        let Streamed {
            mut report,
            jacobian,
        } = streamed;
        // The pass's voxelizing is the measure's time, not the writing's.
        report.seconds.write -= voxelizing;
        let writing = report.seconds.write;
        report.scale_to_mm = Some(self.scale_to_mm);
        report.conformal = self.conformal.clone();
        refuse_defects(&out, &report)?;
        let defects = report.check.defects();
        // The measure voxelizes on the grids voxelized during the pass, and streams again for
        // any other grid.
        let mut extra = 0;
        let design = &self.design;
        let options = &self.options;
        let mut voxelize = |grid: &thickness::VoxelGrid| -> Result<Vec<bool>> {
            if let Some(inside) = take_voxelized(&mut voxelizers, grid) {
                return Ok(inside);
            }
            extra += 1;
            let mut v = thickness::Voxelizer::new(grid.clone());
            stream_again(design, options, progress, &mut |mesh| {
                v.add(&|i| mesh.position(i), mesh.triangles)
            })?;
            Ok(v.finish())
        };
        let mut size_target = self.size_target.take();
        let meta = mesh_meta(&out.out, &report);
        let (written, measured) = write_beside_measure(
            || {
                let t = Instant::now();
                let mut staged = vec![writer.finish(&meta)?];
                if let Some(w) = param_writer {
                    staged.push(w.finish(&MeshMeta::default())?);
                }
                Ok((staged, t.elapsed().as_secs_f64()))
            },
            || {
                measure(
                    &out,
                    options.strict,
                    &mut size_target,
                    &mut report,
                    &part,
                    &mut voxelize,
                    progress,
                )
            },
        );
        let ((mut staged, finishing), wall_field) = measured_first(written, measured)?;
        voxelized(&mut report, voxelizing);
        report.size_target = size_target;
        let fallback_field =
            if out.preview.is_some() && out.preview_thickness && wall_field.is_none() {
                let grid = thickness::measure_grid(&part, report.cell_size_mm.mean[0] / 30.0);
                let inside = voxelize(&grid)?;
                Some(thickness::WallField::from_inside(&inside, grid))
            } else {
                None
            };
        passes += extra;
        self.fill_report(&mut report, memory);
        let t = Instant::now();
        let outputs_in_all = out.files().len();
        mesh_bytes(&mut report, &staged);
        progress.update(Stage::Write, staged.len(), outputs_in_all);
        self.stage_tdf(&mut report, &mut staged)?;
        progress.update(Stage::Write, staged.len(), outputs_in_all);
        if let Some(p) = &out.preview {
            let canvas = match canvas {
                Some(c) => c,
                None => {
                    // Coloured by the wall field: one more pass, each batch's triangles
                    // coloured as they come, on the field's range of thickness.
                    let field = wall_field.or(fallback_field).expect("a wall field");
                    let d = field.distribution();
                    let (lo, hi) = (d.min.max(field.grid.spacing), d.max);
                    notes.push(thickness_note(lo, hi, field.grid.spacing));
                    let mut c = render::Canvas::preview(preview_bounds, eye, up, 800);
                    stream_again(&self.design, &self.options, progress, &mut |mesh| {
                        let position = |i| mesh.position(i);
                        let colors: Vec<[u8; 3]> = field
                            .per_triangle_of(&position, mesh.triangles)
                            .iter()
                            .map(|&x| ramp(x, lo, hi))
                            .collect();
                        c.draw(&position, mesh.triangles, Some(&colors));
                    })?;
                    passes += 1;
                    c
                }
            };
            let marks = fold_marks(&report, &mut notes);
            stage_png(p, &canvas.finish(&marks), &mut staged, &mut notes)?;
            progress.update(Stage::Write, staged.len(), outputs_in_all);
        }
        if passes > 1 {
            notes.push(format!(
                "streamed in {passes} passes over the grid ({})",
                [
                    self.size_mm
                        .map(|_| "one for the mesh's box, for the size asked"),
                    Some("one to make, check and write the mesh"),
                    (extra > 0).then_some("more to voxelize the solid finer for the measure"),
                    (out.preview_thickness && out.preview.is_some())
                        .then_some("one to draw the preview coloured by the measure"),
                ]
                .into_iter()
                .flatten()
                .collect::<Vec<_>>()
                .join(", ")
            ));
        }
        report.seconds.write = writing + finishing + t.elapsed().as_secs_f64();
        self.finish(report, staged, start, progress, outputs_in_all)
            .map(|report| Outcome {
                design: self.design,
                report,
                jacobian,
                param_mesh: None,
                mesh: None,
                notes,
                defects,
            })
    }

    /// Scales the solid so that the (unsimplified) mesh's box has `size` as its longest side,
    /// from a streamed pass that measures it.
    fn scale_for_size(&mut self, size: f64, progress: &dyn Progress) -> Result<()> {
        let options = GenerateOptions {
            simplify: None,
            ..self.options
        };
        let first = generate_streamed(&self.design, &options, progress, &mut |_, _| {
            Ok::<(), JobError>(())
        })?;
        if let Some(f) = size_factor(size, first.report.bbox_mm) {
            self.design.tbss = self.design.tbss.scaled(f).map_err(IoError::from)?;
            self.scale_to_mm *= f;
        }
        Ok(())
    }

    /// Sets the simplification's tolerance in mm: as asked, or half the grid spacing in the
    /// part (the smallest over u, v, w of the mean iso-parameter line length over the grid
    /// cells along it).
    fn set_simplify(&mut self, notes: &mut Vec<String>) {
        let Some(asked) = self.simplify_mm else {
            return;
        };
        let spacing = grid_spacing_mm(&self.design, self.options.resolution);
        let tol = asked.unwrap_or(0.5 * spacing);
        if asked.is_none() {
            notes.push(format!(
                "simplified within {} mm: half the grid spacing in the part ({} mm)",
                four_digits(tol),
                four_digits(spacing)
            ));
        } else if tol > spacing {
            notes.push(format!(
                "the simplification's tolerance {} mm is {:.1} grid spacings in the part ({} mm): the surface was sampled to one spacing, so walls and pores may lose their shape (the default is half a spacing)",
                four_digits(tol),
                tol / spacing,
                four_digits(spacing)
            ));
        }
        self.options.simplify = Some(tol);
    }

    /// What the job knows that the generation does not: the TDF, the sources, the resolution
    /// and region reports, memory.
    fn fill_report(&mut self, report: &mut Report, memory: MemoryUse) {
        report.seconds.tdf = self.tdf.as_ref().map(|t| t.seconds);
        report.tdf = self.tdf.take();
        report.sources = std::mem::take(&mut self.sources);
        report.auto_resolution = self.auto_resolution.take();
        report.porosity_regions = self.porosity_regions.take();
        report.seconds.trim = self.porosity_trim.as_ref().map(|t| t.seconds);
        report.porosity_trim = self.porosity_trim.take();
        report.memory = Some(memory);
    }

    /// Stages the TDF file, when one is asked for.
    fn stage_tdf(&self, report: &mut Report, staged: &mut Vec<Staged>) -> Result<()> {
        if let Some(p) = &self.outputs.save_tdf {
            let file = TdfFile::from_design(&self.design)
                .ok_or_else(|| IoError::NotSpline { file: p.clone() })?;
            let text = file.to_text();
            let s = stage(p, |w| w.write_all(text.as_bytes()))?;
            let bytes = s.len();
            report.bytes.tdf = Some(bytes);
            report.storage_saving = Some(1.0 - bytes as f64 / report.bytes.stl_equivalent as f64);
            staged.push(s);
        }
        Ok(())
    }

    /// The last of a run: timings, peak memory, the report file, and every output put in
    /// place.
    fn finish(
        &self,
        mut report: Report,
        mut staged: Vec<Staged>,
        start: Instant,
        progress: &dyn Progress,
        outputs_in_all: usize,
    ) -> Result<Report> {
        report.seconds.design = Some(self.seconds);
        report.seconds.total = self.seconds + start.elapsed().as_secs_f64();
        if let Some(m) = &mut report.memory {
            m.peak_bytes = peak_memory();
        }
        if let Some(p) = &self.outputs.report {
            let json = serde_json::to_string_pretty(&report).map_err(|e| JobError::Value {
                field: "report",
                message: e.to_string(),
            })?;
            staged.push(stage(p, |w| w.write_all(json.as_bytes()))?);
            progress.update(Stage::Write, staged.len(), outputs_in_all);
        }
        commit_all(staged)?;
        Ok(report)
    }
}

/// One more streamed pass over the design for what needs the whole mesh again: each batch in
/// the part goes to `f`.
fn stream_again(
    design: &Design,
    options: &GenerateOptions,
    progress: &dyn Progress,
    f: &mut dyn FnMut(&Batch<'_>),
) -> Result<()> {
    generate_streamed(design, options, progress, &mut |_, mesh| {
        f(mesh);
        Ok::<(), JobError>(())
    })
    .map(|_| ())
}

/// `x` with four decimals, or four significant digits when it is smaller (a tolerance of
/// 0.000122 on a part 0.086 long is not 0.0001): for sizes on the screen.
///
/// ```
/// use porospline::job::four_digits;
/// assert_eq!(four_digits(0.125), "0.1250");
/// assert_eq!(four_digits(2.5), "2.5000");
/// assert_eq!(four_digits(0.000121733), "0.0001217");
/// assert_eq!(four_digits(0.0), "0.0000");
/// ```
pub fn four_digits(x: f64) -> String {
    format!("{x:.*}", decimals_for(x, 4))
}

/// The decimals that keep four significant digits of `x`, at least `least` (at most 12; `least`
/// for zero or a non-finite `x`).
pub fn decimals_for(x: f64, least: usize) -> usize {
    let digits = if x > 0.0 && x.is_finite() {
        3 - x.log10().floor() as i64
    } else {
        0
    };
    digits.clamp(least as i64, 12) as usize
}

/// The grid's spacing in the part in mm: the smallest over u, v, w of the mean iso-parameter
/// line length over the grid cells along it.
pub fn grid_spacing_mm(design: &Design, resolution: [usize; 3]) -> f64 {
    let cell = CellSize::of(&design.tbss, design.periods);
    grid_spacings_mm(&cell, design.periods.0, resolution)
        .into_iter()
        .fold(f64::INFINITY, f64::min)
}

/// The grid's spacing in the part along u, v and w (mm): the mean iso-parameter line length
/// (`cell`'s means times the cells along it) over the grid cells along it.
fn grid_spacings_mm(cell: &CellSize, periods: [f64; 3], resolution: [usize; 3]) -> [f64; 3] {
    [0, 1, 2].map(|a| cell.mean[a] * periods[a] / resolution[a] as f64)
}

/// The factor that makes the longest side of the box `bbox` equal to `size`, when it is not.
fn size_factor(size: f64, [lo, hi]: [[f64; 3]; 2]) -> Option<f64> {
    let longest = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max);
    (longest > 0.0 && size != longest).then(|| size / longest)
}

/// What a mesh file says about its design (3MF keeps it).
fn mesh_meta(out: &Path, report: &Report) -> MeshMeta {
    let [lo, hi] = report.bbox_mm;
    MeshMeta {
        name: out
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        description: format!(
            "{} {}, cells {:?}, threshold {}, {:.2} x {:.2} x {:.2} mm, porosity {:.4}",
            report.tpms,
            report.structure,
            report.cells,
            report.threshold,
            hi[0] - lo[0],
            hi[1] - lo[1],
            hi[2] - lo[2],
            report.porosity
        ),
    }
}

/// The colour of thickness `x` on the ramp from `lo` to `hi`.
fn ramp(x: f64, lo: f64, hi: f64) -> [u8; 3] {
    render::ramp((x - lo) / (hi - lo).max(1e-12))
}

fn thickness_note(lo: f64, hi: f64, h: f64) -> String {
    format!("preview coloured by wall thickness: purple {lo:.3} mm to yellow {hi:.3} mm ({h:.4} mm voxels)")
}

/// The TBSS's folds, as boxes around their folded samples (padded so that a single sample
/// still shows); notes how many.
fn fold_marks(report: &Report, notes: &mut Vec<String>) -> Vec<(glam::DVec3, glam::DVec3)> {
    let [blo, bhi] = report.bbox_mm;
    let pad = 0.01 * (0..3).map(|a| bhi[a] - blo[a]).fold(0.0, f64::max);
    let marks: Vec<(glam::DVec3, glam::DVec3)> = report
        .folds
        .iter()
        .map(|f| {
            (
                glam::DVec3::from_array(f.xyz_min) - pad,
                glam::DVec3::from_array(f.xyz_max) + pad,
            )
        })
        .collect();
    if !marks.is_empty() {
        notes.push(format!(
            "preview marks {} fold regions of the TBSS in magenta",
            marks.len()
        ));
    }
    marks
}

/// Encodes and stages a preview.
fn stage_png(
    p: &Path,
    image: &render::Image,
    staged: &mut Vec<Staged>,
    notes: &mut Vec<String>,
) -> Result<()> {
    let png = png::encode_png(image, p)?;
    let s = stage(p, |w| w.write_all(&png))?;
    notes.push(format!("wrote preview {} ({} bytes)", p.display(), s.len()));
    staged.push(s);
    Ok(())
}

/// The voxel side of the measure's first voxelization: the smallest mean cell size over 30,
/// or the part's box's smallest side over 30 when that is smaller (a part smaller than a cell,
/// whose walls the cell's voxels would not resolve), coarsened to at most a eighth of
/// [`MAX_THICKNESS_VOXELS`] over the part's box; or as given.
fn first_spacing(out: &Outputs, part: &Mesh, cell: &CellSize) -> f64 {
    out.voxel.unwrap_or_else(|| {
        let c = cell.mean.iter().copied().fold(f64::INFINITY, f64::min);
        let (lo, hi) = part.bounding_box();
        let side = (0..3).map(|a| hi[a] - lo[a]).fold(f64::INFINITY, f64::min);
        (c.min(side) / 30.0).max(2.0 * finest_spacing(part))
    })
}

/// Runs `write` (staging the meshes) on a thread of its own while `measure` runs here, since
/// much of writing waits for the disk; returns what each gave. Nothing is put in place here:
/// if either fails, the staged files are dropped and vanish unnamed ([`measured_first`]).
fn write_beside_measure<W: Send, M>(
    write: impl FnOnce() -> Result<W> + Send,
    measure: impl FnOnce() -> Result<M>,
) -> (Result<W>, Result<M>) {
    std::thread::scope(|scope| {
        let writing = scope.spawn(write);
        let measured = measure();
        let written = writing
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        (written, measured)
    })
}

/// Both results, or the measure's error first (a writing abandoned for it fails too).
fn measured_first<W, M>(written: Result<W>, measured: Result<M>) -> Result<(W, M)> {
    let measured = measured?;
    Ok((written?, measured))
}

/// Stages the mesh in the format of `out.out`, and the parameter-cube mesh when
/// `out.param_out` asks for it; returns the staged files and the seconds it took. Once
/// `abandon` is set, the next write fails and the staging stops.
fn write_meshes(
    out: &Outputs,
    mesh: &Mesh,
    param_mesh: Option<&Mesh>,
    meta: &MeshMeta,
    abandon: &AtomicBool,
) -> Result<(Vec<Staged>, f64)> {
    let t = Instant::now();
    let format = MeshFormat::from_path(&out.out, out.ascii)?;
    let mut staged = vec![stage(&out.out, |w| {
        encode_mesh_with(mesh, format, meta, &mut Abandonable { w, abandon })
    })?];
    if let Some(p) = &out.param_out {
        let format = MeshFormat::from_path(p, out.ascii)?;
        let cube = param_mesh.ok_or(PipelineError::NoParamMesh)?;
        staged.push(stage(p, |w| {
            encode_mesh(cube, format, &mut Abandonable { w, abandon })
        })?);
    }
    Ok((staged, t.elapsed().as_secs_f64()))
}

/// A writer that fails once `abandon` is set, so that a staging no longer wanted stops.
struct Abandonable<'a> {
    w: &'a mut dyn Write,
    abandon: &'a AtomicBool,
}

impl Write for Abandonable<'_> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.abandon.load(Ordering::Relaxed) {
            return Err(std::io::Error::other("abandoned: the run was refused"));
        }
        self.w.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.w.flush()
    }
}

/// `result`, after setting `abandon` when it is an error: the staging beside it stops.
fn abandoning<T>(abandon: &AtomicBool, result: Result<T>) -> Result<T> {
    if result.is_err() {
        abandon.store(true, Ordering::Relaxed);
    }
    result
}

/// Refuses a mesh with defects unless `out.keep_invalid` keeps it.
fn refuse_defects(out: &Outputs, report: &Report) -> Result<()> {
    let mut defects = report.check.defects();
    if defects.is_empty() || out.keep_invalid {
        return Ok(());
    }
    let c = &report.check;
    if out.writes_f32() && (c.degenerate_triangles > 0 || c.duplicate_vertices > 0) {
        defects.push(f32_hint(report));
    }
    Err(JobError::Invalid(defects))
}

/// Why a mesh checked as written with 32-bit coordinates can have collapsed triangles, with
/// the figures, and what to do.
fn f32_hint(report: &Report) -> String {
    let [lo, hi] = report.bbox_mm;
    let r = (0..3)
        .map(|a| lo[a].abs().max(hi[a].abs()))
        .fold(0.0, f64::max);
    let step = crate::mesh::f32_step(r);
    let spacing = (0..3)
        .map(|a| report.cell_size_mm.mean[a] * report.cells[a] / report.resolution[a] as f64)
        .fold(f64::INFINITY, f64::min);
    format!(
        "the file holds 32-bit coordinates, which step by {step:.2e} mm at {r:.1} mm from the origin, against a grid spacing of {spacing:.3e} mm: move the part nearer the origin, use a coarser grid, or write .obj (every digit)"
    )
}

/// Voxelizes `mesh` on the measure's grids (in one pass) and runs [`measure`] on it, in the
/// part of `design`'s TBSS, adding the seconds spent voxelizing to the measure's.
fn measure_mesh(
    (out, design, strict): (&Outputs, &Design, bool),
    size_target: &mut Option<SizeTargetReport>,
    report: &mut Report,
    mesh: &Mesh,
    progress: &dyn Progress,
) -> Result<Option<thickness::WallField>> {
    let part = measure_part(design);
    let mut voxelizers = measure_voxelizers(out, &part, design);
    let t = Instant::now();
    let p = |i: u32| mesh.positions[i as usize];
    thickness::Voxelizer::add_to_all(&mut voxelizers, &p, &mesh.triangles);
    let voxelizing = t.elapsed().as_secs_f64();
    // The wall field of the measure, kept for a thickness-coloured preview.
    let field = measure(
        out,
        strict,
        size_target,
        report,
        &part,
        &mut |g| {
            Ok(take_voxelized(&mut voxelizers, g).unwrap_or_else(|| thickness::voxelize(mesh, g)))
        },
        progress,
    )?;
    voxelized(report, voxelizing);
    Ok(field)
}

/// The part's surface the measure voxelizes: an infill's part (where the design's box TBSS
/// now puts it), else the TBSS's outer surface. The pores are the void between the solid and
/// it, and the porosity profile is taken inside it.
fn measure_part(design: &Design) -> Mesh {
    match &design.part {
        Some(clip) => clip.surface_in(&design.tbss),
        None => thickness::part_surface(&design.tbss, 64),
    }
}

/// The bytes of the mesh and of the parameter mesh, when there is one: `staged` holds them
/// in that order.
fn mesh_bytes(report: &mut Report, staged: &[Staged]) {
    report.bytes.mesh = staged[0].len();
    report.bytes.param_mesh = staged.get(1).map(Staged::len);
}

/// The voxelization on `grid` from `voxelizers` (removed from them), when one was made.
fn take_voxelized(
    voxelizers: &mut Vec<thickness::Voxelizer>,
    grid: &thickness::VoxelGrid,
) -> Option<Vec<bool>> {
    let k = voxelizers.iter().position(|v| v.grid() == grid)?;
    Some(voxelizers.swap_remove(k).finish())
}

/// Adds the seconds spent voxelizing the mesh for the measure to the measure's, when it ran.
fn voxelized(report: &mut Report, seconds: f64) {
    if let Some(s) = &mut report.seconds.thickness {
        *s += seconds;
    }
}

/// Empty voxelizations on the measure's first grid and on the finest it may refine to when
/// walls are thin (unless a voxel side is given), none when the measure is off: voxelized
/// together, the mesh is read once for both.
fn measure_voxelizers(out: &Outputs, part: &Mesh, design: &Design) -> Vec<thickness::Voxelizer> {
    let mut voxelizers = Vec::new();
    if out.voxel != Some(0.0) {
        let cell = CellSize::of(&design.tbss, design.periods);
        let h = first_spacing(out, part, &cell);
        voxelizers.push(thickness::Voxelizer::new(thickness::measure_grid(part, h)));
        let finest = finest_spacing(part);
        if out.voxel.is_none() && finest < 0.8 * h {
            voxelizers.push(thickness::Voxelizer::new(thickness::measure_grid(
                part, finest,
            )));
        }
    }
    voxelizers
}

/// For an infill, half the grid spacing (mm, the largest of the three axes): about how far
/// under the part's surface the clipped solid ends where the grid's linear interpolation
/// rounds a crease of `min(TPMS, k d)`, the film of void there not being pore
/// ([`thickness::measure_voxelized`]); 0 for a TBSS, whose faces the solid's caps lie on.
fn infill_margin(report: &Report) -> f64 {
    if report.part.is_none() {
        return 0.0;
    }
    let spacings = grid_spacings_mm(&report.cell_size_mm, report.cells, report.resolution);
    0.5 * spacings.into_iter().fold(0.0, f64::max)
}

/// The finest voxels the measure refines to: [`MAX_THICKNESS_VOXELS`] over the part's box.
fn finest_spacing(part: &Mesh) -> f64 {
    let (lo, hi) = part.bounding_box();
    let box_volume: f64 = (0..3).map(|a| hi[a] - lo[a] + 1e-9).product();
    (box_volume / MAX_THICKNESS_VOXELS).cbrt()
}

/// The wall and pore thickness measure on the solid that `voxelize` voxelizes (any grid),
/// into `report`; refuses under `strict` what falls below the minimums; fills `size_target`'s
/// achieved value. Returns the wall field (for a coloured preview); `None` when skipped. Its
/// seconds leave out voxelizing the mesh before it, which the callers add ([`voxelized`]).
fn measure(
    out: &Outputs,
    strict: bool,
    size_target: &mut Option<SizeTargetReport>,
    report: &mut Report,
    part: &Mesh,
    voxelize: &mut dyn FnMut(&thickness::VoxelGrid) -> Result<Vec<bool>>,
    progress: &dyn Progress,
) -> Result<Option<thickness::WallField>> {
    if out.voxel == Some(0.0) || report.triangles == 0 {
        return Ok(None);
    }
    let measuring = Instant::now();
    progress.update(Stage::Measure, 0, 1);
    let h = first_spacing(out, part, &report.cell_size_mm);
    let mins = thickness::Minimums {
        wall: out.min_wall,
        pore: out.min_pore,
    };
    let grid = thickness::measure_grid(part, h);
    let inside = voxelize(&grid)?;
    let margin = infill_margin(report);
    let (mut t, mut field) = thickness::measure_voxelized(&inside, part, grid, mins, margin);
    drop(inside);
    // Thin walls span few voxels: measure again finer, as far as the voxel cap allows.
    let finest = finest_spacing(part);
    let wanted = t.wall_mm.median / 10.0;
    if out.voxel.is_none() && wanted < 0.8 * h && finest < 0.8 * h {
        let fine = wanted.max(finest);
        let grid = thickness::measure_grid(part, fine);
        let inside = voxelize(&grid)?;
        field = thickness::WallField::from_inside(&inside, grid);
        t.wall_mm = field.distribution();
        t.thin_walls = mins.wall.map(|m| field.violation(m));
        t.wall_voxel_mm = fine;
        t.voxels = t.voxels.max(field.grid.len());
    }
    if strict {
        let bad: Vec<String> = [("walls thinner", t.thin_walls), ("pores narrower", t.narrow_pores)]
            .iter()
            .filter_map(|(what, v)| v.filter(|v| v.fraction > 0.0).map(|v| {
                format!(
                    "{:.2}% of the {} than {} mm, within x,y,z [{:.2}, {:.2}, {:.2}] to [{:.2}, {:.2}, {:.2}] mm",
                    100.0 * v.fraction,
                    what,
                    v.min_mm,
                    v.xyz_min[0], v.xyz_min[1], v.xyz_min[2],
                    v.xyz_max[0], v.xyz_max[1], v.xyz_max[2]
                )
            }))
            .collect();
        if !bad.is_empty() {
            return Err(JobError::Printability(bad));
        }
    }
    if let Some(target) = size_target {
        let achieved = match target.quantity {
            SizeQuantity::PoreSize => t.pore_mm.median,
            SizeQuantity::WallThickness => t.wall_mm.median,
        };
        target.achieved_mm = Some(achieved);
        let [lo, hi] = target.target_mm;
        if lo == hi && lo > 0.0 {
            target.relative_error = Some((achieved - lo) / lo);
        }
    }
    report.thickness = Some(t);
    report.seconds.thickness = Some(measuring.elapsed().as_secs_f64());
    progress.update(Stage::Measure, 1, 1);
    Ok(Some(field))
}

/// True when the last layer that sets either of cells and cell_size sets both (a later layer
/// setting one overrides an earlier layer's other).
fn cell_size_given_with_cells(layers: &[Layer]) -> bool {
    layers
        .iter()
        .rev()
        .map(|l| (l.spec.cells.is_some(), l.spec.cell_size.is_some()))
        .find(|(a, b)| *a || *b)
        .is_some_and(|(a, b)| a && b)
}

/// Millimetres per unit of the solid's coordinates.
pub fn unit_in_mm(unit: &str) -> Option<f64> {
    Some(match unit {
        "mm" => 1.0,
        "cm" => 10.0,
        "m" => 1000.0,
        "in" => 25.4,
        _ => return None,
    })
}

/// The solid in millimetres: its coordinates times the unit, then the scale, or scaled so the
/// longest side of its bounding box is `size` mm. Returns the factor applied.
fn to_millimetres(tbss: Tbss, spec: &DesignSpec) -> Result<(Tbss, f64)> {
    let factor = millimetre_factor(spec, tbss.bounding_box())?;
    if factor == 1.0 {
        return Ok((tbss, 1.0));
    }
    let scaled = tbss.scaled(factor).map_err(IoError::from)?;
    Ok((scaled, factor))
}

/// The factor that turns coordinates into millimetres: the unit, then `scale`, or `size` over
/// the longest side of the bounding box `lo..hi`.
fn millimetre_factor(spec: &DesignSpec, (lo, hi): (glam::DVec3, glam::DVec3)) -> Result<f64> {
    let unit = match spec.unit.as_deref() {
        None => 1.0,
        Some(u) => unit_in_mm(u).ok_or_else(|| JobError::Value {
            field: "unit",
            message: format!("'{u}' is not mm, cm, m or in"),
        })?,
    };
    let positive = |field: &'static str, x: Option<f64>| -> Result<Option<f64>> {
        match x {
            Some(v) if !(v.is_finite() && v > 0.0) => Err(JobError::Value {
                field,
                message: format!("{v} is not a positive number"),
            }),
            _ => Ok(x),
        }
    };
    Ok(
        match (positive("scale", spec.scale)?, positive("size", spec.size)?) {
            (Some(_), Some(_)) => {
                return Err(JobError::Value {
                    field: "size",
                    message: "give scale or size, not both".into(),
                })
            }
            (Some(s), None) => unit * s,
            (None, Some(size)) => size / (hi - lo).max_element(),
            (None, None) => unit,
        },
    )
}

/// Reads, scales to millimetres and checks a part mesh (its vertices at one position welded,
/// and a note saying how many); returns the factor applied.
fn load_part(
    path: &Path,
    spec: &DesignSpec,
    notes: &mut Vec<String>,
) -> Result<(crate::part::Part, f64)> {
    let is_3mf = MeshFormat::from_path(path, false).is_ok_and(|f| f == MeshFormat::ThreeMf);
    if let (true, Some(u)) = (is_3mf, spec.unit.as_deref().filter(|&u| u != "mm")) {
        return Err(JobError::Value {
            field: "unit",
            message: format!(
                "{u} for {}: a 3MF file states its own unit (millimeter when it says none) and is read in mm; leave unit out, or give scale",
                path.display()
            ),
        });
    }
    let mut mesh = crate::io::mesh_format::read_mesh(path)?;
    let factor = millimetre_factor(spec, mesh.bounding_box())?;
    if factor != 1.0 {
        for p in &mut mesh.positions {
            *p *= factor;
        }
    }
    let part = crate::part::Part::new(mesh).map_err(|source| JobError::Part {
        file: path.to_path_buf(),
        source,
    })?;
    notes.extend(part.weld_note(path));
    Ok((part, factor))
}

/// True when det J is the same everywhere (a box): the cube's porosity is the part's.
fn uniform_det_j(tbss: &Tbss) -> bool {
    let g = crate::tbss::unit_grid(5);
    let d = tbss.det_j_grid(&g, &g, &g);
    let (lo, hi) = d
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    hi - lo <= 1e-9 * hi.abs().max(lo.abs())
}

/// The geometric mean of the unit cell's mean sizes along u, v, w (mm): the length a size
/// curve is scaled by (the report's `cell_size_mm` means).
fn mean_cell_mm(tbss: &Tbss, periods: PeriodCoefficients) -> f64 {
    crate::pipeline::CellSize::of(tbss, periods)
        .mean
        .iter()
        .product::<f64>()
        .cbrt()
}

/// The mean length of the solid's iso-parameter lines along u, v and w.
fn mean_lengths(tbss: &Tbss) -> [f64; 3] {
    [0, 1, 2].map(|a| {
        let l = tbss.iso_line_lengths(a, 5, 64);
        l.iter().sum::<f64>() / l.len() as f64
    })
}

/// The cell counts that give cells of `size` mm along sides of `lengths` mm: whole numbers
/// (the closest, at least 1) when `whole`, so that the cells end on the cube's faces; else
/// exact (an infill's box, which the part cuts).
fn cells_for_size(lengths: [f64; 3], size: [f64; 3], whole: bool) -> Result<PeriodCoefficients> {
    let mut cells = [1.0; 3];
    for a in 0..3 {
        if !(size[a].is_finite() && size[a] > 0.0) {
            return Err(JobError::Value {
                field: "cell_size",
                message: format!("{} is not a positive size in mm", size[a]),
            });
        }
        cells[a] = if whole {
            (lengths[a] / size[a]).round().max(1.0)
        } else {
            lengths[a] / size[a]
        };
    }
    Ok(PeriodCoefficients(cells))
}

/// Refuses, with the figures, a run whose estimated memory or output bytes exceed what the
/// machine has, naming the largest resolution that fits.
/// Bytes of memory a run on this grid needs: (holding the meshes whole, streaming). Both
/// count the thickness measure's voxels (at most [`MAX_THICKNESS_VOXELS`], 48 bytes each).
/// Streaming holds a batch of planes of the grid (sampled values and vertex ids, about 60
/// bytes per node) and a batch of slabs' vertices and triangles (about 250 bytes per
/// triangle, for the batch's buffers, the check's edges and the writers' encodings).
pub fn estimated_memory(shape: MeshShape, resolution: [usize; 3], outputs: &Outputs) -> (f64, f64) {
    let triangles = estimated_triangles(shape, resolution);
    let voxels = if outputs.voxel == Some(0.0) {
        0.0
    } else {
        MAX_THICKNESS_VOXELS * 48.0
    };
    let batch = (4 * rayon::current_num_threads()).max(8) as f64 + 1.0;
    let plane = ((resolution[1] + 1) * (resolution[2] + 1)) as f64;
    let per_slab = triangles / resolution[0].max(1) as f64;
    let streamed = batch * (plane * 60.0 + per_slab * 250.0) + voxels + 64e6;
    let per_triangle = if outputs.need_param_mesh() {
        MEMORY_PER_TRIANGLE + PARAM_MESH_PER_TRIANGLE
    } else {
        MEMORY_PER_TRIANGLE
    };
    (triangles * per_triangle + voxels, streamed)
}

fn check_limits(shape: MeshShape, resolution: [usize; 3], outputs: &Outputs) -> Result<()> {
    let triangles = estimated_triangles(shape, resolution);
    let streams = outputs.streams(shape, resolution);
    // Bytes scale with the squared resolution: the largest factor that fits `have`.
    let fits = |need: f64, have: u64| -> Option<String> {
        let f = (have as f64 / need).sqrt() * 0.9;
        (f < 1.0).then(|| {
            let r = resolution.map(|r| ((r as f64 * f).floor() as usize).max(2));
            format!("{},{},{}", r[0], r[1], r[2])
        })
    };
    let res = format!("{},{},{}", resolution[0], resolution[1], resolution[2]);
    let (whole, streamed) = estimated_memory(shape, resolution, outputs);
    let memory = if streams { streamed } else { whole };
    if let Some(have) = available_memory() {
        if let Some(r) = fits(memory, have) {
            return Err(JobError::TooLarge(format!(
                "resolution {res} makes about {:.2e} triangles, which need about {} of memory; this machine has {} available. The largest resolution that fits is about {r}",
                triangles,
                human(memory as u64),
                human(have)
            )));
        }
    }
    let mut per_disk: Vec<(PathBuf, f64)> = Vec::new();
    for (field, p) in outputs.files() {
        let bytes = match field {
            // Streamed, every format but STL waits in spools beside the file first.
            "out" | "param_out" => MeshFormat::from_path(p, outputs.ascii)
                .map(|f| {
                    let spooled =
                        streams && !matches!(f, MeshFormat::StlBinary | MeshFormat::StlAscii);
                    let k = if spooled { 2.0 } else { 1.0 };
                    k * f.bytes_per_triangle() as f64 * triangles
                })
                .unwrap_or(0.0),
            "report" | "save_tdf" => 1e6,
            _ => 2e6,
        };
        let dir = std::fs::canonicalize(
            p.parent()
                .filter(|d| !d.as_os_str().is_empty())
                .unwrap_or(Path::new(".")),
        )
        .unwrap_or_default();
        match per_disk.iter_mut().find(|(d, _)| *d == dir) {
            Some(e) => e.1 += bytes,
            None => per_disk.push((dir, bytes)),
        }
    }
    for (dir, need) in per_disk {
        if let Some(have) = free_disk(&dir.join("x")) {
            if let Some(r) = fits(need, have) {
                return Err(JobError::TooLarge(format!(
                    "the outputs would take about {} in {}, which has {} free. The largest resolution that fits is about {r}",
                    human(need as u64),
                    dir.display(),
                    human(have)
                )));
            }
        }
    }
    Ok(())
}

/// The constant threshold whose unit cell has porosity `p`.
/// Turns the design's threshold (and a graded sheet's thickness) into B-splines, as a TDF file
/// holds them: a spline stays, a constant is exact, an expression is fitted (the notes say how
/// well; the design then uses the fit, so the file regenerates the same mesh).
pub fn fit_for_tdf_file(design: &mut Design) -> Result<Vec<String>> {
    let mut notes = Vec::new();
    let (spline, fit) = design.threshold.to_spline()?;
    if let Some(f) = fit {
        notes.push(format!(
            "threshold expression fitted to a {}^3 cubic B-spline for the TDF file (max error {:.2e}, rms {:.2e} on a {}^3 grid); the scaffold uses the fit",
            f.control[0], f.fit.max_error, f.fit.rms_error, f.grid[0]
        ));
    }
    design.threshold = Threshold::Spline(spline);
    if let Some(t) = design.thickness_field() {
        let (spline, fit) = t.to_spline()?;
        if let Some(f) = fit {
            notes.push(format!(
                "sheet thickness expression fitted to a {}^3 cubic B-spline for the TDF file (max error {:.2e}, rms {:.2e}); the scaffold uses the fit",
                f.control[0], f.fit.max_error, f.fit.rms_error
            ));
        }
        design.sheet_thickness = Some(Threshold::Spline(spline));
    }
    Ok(notes)
}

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
