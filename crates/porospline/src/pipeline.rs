//! Design -> scaffold: the one function the command line and the library both call.
//!
//! Layer: above every algorithm ([`crate::tbss`], [`crate::tdf`], [`crate::extract`],
//! [`crate::mesh`]); below [`crate::io`] and [`crate::job`].

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use serde::Serialize;

use glam::DVec3;
use rayon::prelude::*;

use crate::extract::Batch;
use crate::extract::{self, ExtractBuffer, ExtractError, FieldSource, TpmsField};
use crate::mesh::simplify::{Simplifier, SimplifyStats};
use crate::mesh::sliver::{apply_flips, sliver_flips};
use crate::mesh::{
    degenerate_bound, map_points, CheckStream, ChunkedSum, Measures, Mesh, MeshCheck,
};
use crate::tbss::{FoldRegion, JacobianReport, Orientation, Tbss};
use crate::tdf::{RangeCheck, TdfReport, Threshold};
use crate::tpms::{PeriodCoefficients, Structure, TpmsKind};

/// What can go wrong turning a design into a scaffold.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// The grid or mesh size is out of range: see the inner error.
    #[error(transparent)]
    Extract(#[from] ExtractError),
    /// `--strict` refuses a TBSS whose sampled det J changes sign: repair the solid's folds.
    #[error("the TBSS folds: det J has the wrong sign at {fraction:.3e} of {samples}^3 samples (worst {worst:.3e} at u,v,w = {at:?}); rerun without --strict to generate anyway")]
    Folded {
        /// Folded fraction of samples.
        fraction: f64,
        /// Samples per axis.
        samples: usize,
        /// The det J furthest on the wrong side.
        worst: f64,
        /// Where.
        at: [f64; 3],
    },
    /// [`Scaffold::drop_fragments`] on a scaffold generated without its parameter mesh.
    #[error("dropping fragments needs the parameter-cube mesh: generate with keep_param_mesh")]
    NoParamMesh,
    /// The threshold is not a finite number somewhere: fix the expression.
    #[error("the threshold is not finite at u,v,w = {at:?} ({count} of the grid's samples): fix the expression or its domain")]
    NonFiniteThreshold {
        /// The first such sample found.
        at: [f64; 3],
        /// How many samples were not finite (1 when found before sampling).
        count: u64,
    },
    /// A graded sheet's threshold is not finite, or its thickness not positive, at some grid
    /// nodes: fix the expressions.
    #[error("the threshold is not finite or the sheet thickness not positive at u,v,w = {at:?} ({count} of the grid's samples): fix the expressions or their domain")]
    NonFiniteSheet {
        /// The first such sample found.
        at: [f64; 3],
        /// How many samples.
        count: u64,
    },
    /// A graded sheet's thickness is not positive (or not finite) somewhere: fix the thickness
    /// field.
    #[error("the sheet thickness is {value} at u,v,w = {at:?}: it must be a positive number everywhere; fix the thickness expression or field")]
    BadThickness {
        /// The offending value.
        value: f64,
        /// Where it was found (for a spline: the offending control value's index along each
        /// axis, scaled to [0, 1]).
        at: [f64; 3],
    },
    /// The solid is degenerate: see the inner error.
    #[error(transparent)]
    Tbss(#[from] crate::tbss::TbssError),
    /// Period coefficients must be positive.
    #[error("period coefficients {0:?} must be positive")]
    BadPeriods([f64; 3]),
    /// The grid samples a cell fewer than twice along an axis: the TPMS aliases (a flat slab
    /// instead of cells). Raise the resolution or lower the cell count.
    #[error("resolution {resolution} along {axis} gives {per_cell:.2} samples per cell for {cells} cells: at least 2 are needed (use {needed} or more; {good} gives the 8 per cell a faithful surface wants)")]
    TooCoarse {
        /// u, v or w.
        axis: char,
        /// Grid cells along the axis.
        resolution: usize,
        /// Unit cells along the axis.
        cells: f64,
        /// Samples per unit cell.
        per_cell: f64,
        /// The smallest resolution accepted.
        needed: usize,
        /// The resolution for 8 samples per cell.
        good: usize,
    },
}

/// Fewer samples per unit cell than this along an axis are refused ([`PipelineError::TooCoarse`]).
pub const MIN_SAMPLES_PER_CELL: f64 = 2.0;

/// Fewer samples per unit cell than this along an axis are warned about ([`Report::warnings`]).
pub const GOOD_SAMPLES_PER_CELL: f64 = 8.0;

/// Result alias for this module.
pub type Result<T> = std::result::Result<T, PipelineError>;

/// Everything that defines a scaffold.
#[derive(Debug, Clone)]
pub struct Design {
    /// The solid.
    pub tbss: Tbss,
    /// The TPMS type.
    pub tpms: TpmsKind,
    /// Pore, rod or sheet.
    pub structure: Structure,
    /// Unit cells along u, v, w.
    pub periods: PeriodCoefficients,
    /// The threshold field C.
    pub threshold: Threshold,
    /// A sheet's thickness as a field t(u, v, w), in place of the structure's one thickness
    /// (`None`: the structure's). The material is C - t <= psi <= C. Ignored for pore and rod.
    pub sheet_thickness: Option<Threshold>,
    /// Infill: the part whose inside the TPMS solid is clipped to. The TBSS is then the
    /// part's box ([`crate::part::PartClip::box_tbss`]), porosity is in the part's volume.
    pub part: Option<std::sync::Arc<crate::part::PartClip>>,
}

impl Design {
    /// The graded thickness, when the design is a sheet with a thickness field.
    pub fn thickness_field(&self) -> Option<&Threshold> {
        match self.structure {
            Structure::Sheet { .. } => self.sheet_thickness.as_ref(),
            _ => None,
        }
    }

    /// The levels extraction cuts: the structure's, or for a graded sheet those of
    /// g = (psi - C) / t, which is sampled instead of psi - C (the same two surfaces).
    pub fn levels(&self) -> Vec<(f64, f64)> {
        if self.part.is_some() {
            // The structure's levels are folded into one by the clipped field.
            return vec![(1.0, 0.0)];
        }
        self.tpms_levels()
    }

    /// The levels of the TPMS field alone (before any clipping by a part).
    pub fn tpms_levels(&self) -> Vec<(f64, f64)> {
        match self.thickness_field() {
            Some(_) => vec![(1.0, 1.0), (-1.0, 0.0)],
            None => self.structure.levels(),
        }
    }

    /// Whether the threshold stays inside the valid range of the type and structure. For a
    /// graded sheet the range is that of its two surfaces, from min (C - t) to max C, against
    /// the pore structure's valid range.
    pub fn range_check(&self) -> RangeCheck {
        let Some(t) = self.thickness_field() else {
            return self
                .threshold
                .check_range(self.tpms.valid_range(self.structure));
        };
        let valid = self.tpms.valid_range(Structure::Pore);
        let (_, hi) = self.threshold.range(33);
        let lo = match (&self.threshold, t) {
            (Threshold::Spline(c), Threshold::Spline(s))
                if c.bases() == s.bases() && c.dims() == s.dims() =>
            {
                c.control()
                    .iter()
                    .zip(s.control())
                    .map(|(a, b)| a - b)
                    .fold(f64::INFINITY, f64::min)
            }
            _ => {
                let g = crate::tbss::unit_grid(33);
                let mut lo = f64::INFINITY;
                for &u in &g {
                    for &v in &g {
                        for &w in &g {
                            lo = lo.min(self.threshold.at(u, v, w) - t.at(u, v, w));
                        }
                    }
                }
                lo
            }
        };
        RangeCheck::new((lo, hi), valid)
    }
}

/// How to generate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GenerateOptions {
    /// Grid cells along u, v, w.
    pub resolution: [usize; 3],
    /// Refuse a TBSS with folds.
    pub strict: bool,
    /// det J samples per axis for the fold report.
    pub jacobian_samples: usize,
    /// Simplify the mesh, keeping the unsimplified surface within this distance (in the
    /// part's units) of the result ([`crate::mesh::simplify`]).
    pub simplify: Option<f64>,
    /// Keep the solid in the parameter cube ([`Scaffold::param_mesh`]). Without it the
    /// vertices are mapped in place: the run holds one mesh instead of two (about 24 bytes per
    /// triangle less) and maps faster.
    pub keep_param_mesh: bool,
    /// The mesh is to be written with 32-bit coordinates (binary and ASCII STL, PLY, 3MF):
    /// each mapped position is rounded to the nearest `f32`, so that the check, the slivers,
    /// the volumes and the report are those of the mesh as written; and the cuts are kept far
    /// enough from the grid's nodes that they stay apart when rounded ([`f32_cut_clamp`]).
    pub round_to_f32: bool,
}

impl Default for GenerateOptions {
    fn default() -> Self {
        GenerateOptions {
            resolution: [100; 3],
            strict: false,
            jacobian_samples: 101,
            simplify: None,
            keep_param_mesh: true,
            round_to_f32: false,
        }
    }
}

/// How far from the grid's nodes (a fraction of the edge) the cuts are kept for a mesh written
/// in `f32`: eight units in the last place of its largest coordinate over the shortest grid
/// spacing in the part (the smallest iso-parameter line length over the resolution), and at
/// least [`extract::CUT_CLAMP`]. Rounding moves a vertex by at most 0.87 of a unit in the last
/// place; two cuts on edges from one node are then still apart, and a cut on the shortest edges
/// moves by at most eight of those units, the file's own precision. Far from the origin (a part placed at 500 mm
/// in a 0.01 mm grid: 3e-3 of the spacing per unit) the default clamp of 1e-3 let cuts round
/// onto one point.
pub fn f32_cut_clamp(tbss: &Tbss, resolution: [usize; 3]) -> f64 {
    let (lo, hi) = control_box(tbss);
    let ulp = crate::mesh::f32_step(lo.abs().max(hi.abs()).max_element());
    let spacing = (0..3)
        .map(|a| {
            let l = tbss.iso_line_lengths(a, 5, 64);
            l.iter().copied().fold(f64::INFINITY, f64::min) / resolution[a].max(1) as f64
        })
        .fold(f64::INFINITY, f64::min);
    if spacing > 0.0 && spacing.is_finite() {
        (8.0 * ulp / spacing).max(extract::CUT_CLAMP)
    } else {
        extract::CUT_CLAMP
    }
}

/// Wall-clock seconds per stage.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Seconds {
    /// TDF construction (set by callers that build one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tdf: Option<f64>,
    /// Sampling psi - C at the grid nodes (thread-seconds spent sampling, divided by the
    /// worker threads: sampling runs inside the slab loop).
    pub sample: f64,
    /// Marching tetrahedra and capping: the rest of the slab loop.
    pub extract: f64,
    /// Mapping the vertices through the TBSS.
    pub map: f64,
    /// The mesh check.
    pub check: f64,
    /// Writing the output files (set by callers).
    pub write: f64,
    /// The Jacobian sampling and TBSS volume.
    pub jacobian: f64,
    /// Simplifying the mesh, when it was.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub simplify: Option<f64>,
    /// Turning the specification into a design before generating: reading inputs, size
    /// curves, the TDF, trial grids (set by callers).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub design: Option<f64>,
    /// The trial runs of a filled part's porosity trim (set by [`crate::job`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trim: Option<f64>,
    /// The wall and pore thickness measure, voxelizing the mesh included (set by callers that
    /// measure).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub thickness: Option<f64>,
    /// Everything.
    pub total: f64,
}

/// Sizes of the files written (set by callers).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Bytes {
    /// The mesh file.
    pub mesh: u64,
    /// The parameter-cube mesh file, if written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub param_mesh: Option<u64>,
    /// The TDF file, if written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tdf: Option<u64>,
    /// The size a binary STL of this mesh takes (84 + 50 per triangle).
    pub stl_equivalent: u64,
}

/// A pore size or wall thickness the design was asked for, and what the mesh measures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SizeTargetReport {
    /// Pore size or wall thickness.
    pub quantity: crate::tpms::SizeQuantity,
    /// The target's smallest and largest value over the solid (mm; equal for a number).
    pub target_mm: [f64; 2],
    /// The unit cell's size the size curve was scaled by: the geometric mean of the mean cell
    /// sizes along u, v, w (mm).
    pub cell_mm: f64,
    /// What the type's size curve reaches at that cell size (mm).
    pub curve_reach_mm: [f64; 2],
    /// The median measured on the mesh (mm).
    pub achieved_mm: Option<f64>,
    /// (achieved - target) / target, for a number.
    pub relative_error: Option<f64>,
}

/// How a filled part's porosity was trimmed on the mesh ([`crate::job`]): its threshold, or a
/// solved sheet's thickness, moved by one offset everywhere until the mesh made on the run's
/// grid had the target porosity in the part.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PorosityTrim {
    /// The porosity asked for: the target's mean over the part's volume.
    pub target: f64,
    /// What the trials were made on: `the part` (a filled part, on the run's grid), or two
    /// unit cells a side at the run's grid cells per unit cell (a TBSS).
    pub trials_on: &'static str,
    /// The porosity the trials aimed at: the target (the part), or the type's curve at the
    /// mean setting plus what the region correction left of the target (unit cells).
    pub goal: f64,
    /// `threshold` or `sheet thickness`: what the offset moved.
    pub field: &'static str,
    /// (offset, porosity of the mesh) of each trial run, on the run's own grid.
    pub trials: Vec<(f64, f64)>,
    /// The offset the run was made with.
    pub offset: f64,
    /// The trials were held at the edge of the valid range and still missed their goal: the
    /// target is out of reach.
    pub clamped: bool,
    /// Seconds spent in the trials.
    pub seconds: f64,
}

impl PorosityTrim {
    /// The line for the run's screen report.
    pub fn line(&self) -> String {
        let first = self.trials.first().map_or(f64::NAN, |t| t.1);
        let trials: Vec<String> = self
            .trials
            .iter()
            .map(|(o, p)| format!("{p:.4} at {o:+.4}"))
            .collect();
        format!(
            "target {:.4} in the part; on {}, aiming at {:.4}, the curve's setting gave {first:.4}; {} offset {:+.4} (trials {}; {:.2} s){}",
            self.target,
            self.trials_on,
            self.goal,
            self.field,
            self.offset,
            trials.join(", "),
            self.seconds,
            if self.clamped {
                ", held at the valid range's edge"
            } else {
                ""
            }
        )
    }
}

/// How `auto_resolution` chose the grid: three trial grids (8, 12 and 18 grid cells per unit
/// cell), the order of convergence of their porosities (Richardson), the extrapolated
/// porosity, and the smallest grid whose estimated error is under the tolerance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AutoResolution {
    /// (grid cells per unit cell, physical porosity) of the trials.
    pub trials: Vec<(f64, f64)>,
    /// The observed order of convergence (clamped to 0.5..3).
    pub order: f64,
    /// The porosity extrapolated to an infinitely fine grid.
    pub extrapolated_porosity: f64,
    /// The tolerance asked for.
    pub tolerance: f64,
    /// Grid cells per unit cell chosen.
    pub samples_per_cell: f64,
    /// The estimated porosity error at the chosen grid.
    pub estimated_error: f64,
    /// The grid chosen.
    pub resolution: [usize; 3],
}

/// A unit cell's size per parametric axis, in millimetres.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct CellSize {
    /// Mean over the iso-parameter lines.
    pub mean: [f64; 3],
    /// Along the shortest line.
    pub min: [f64; 3],
    /// Along the longest line.
    pub max: [f64; 3],
}

impl CellSize {
    /// Of `periods` cells in `tbss`, from 5 x 5 iso-parameter lines per axis of 64 pieces each.
    pub fn of(tbss: &Tbss, periods: PeriodCoefficients) -> CellSize {
        let mut c = CellSize::default();
        for a in 0..3 {
            let l = tbss.iso_line_lengths(a, 5, 64);
            let n = periods.0[a];
            c.mean[a] = l.iter().sum::<f64>() / l.len() as f64 / n;
            c.min[a] = l.iter().copied().fold(f64::INFINITY, f64::min) / n;
            c.max[a] = l.iter().copied().fold(0.0, f64::max) / n;
        }
        c
    }
}

/// The report of one generation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// TPMS type.
    pub tpms: String,
    /// Infill: the part mesh the solid is clipped to (the TBSS is then its box).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub part: Option<PartReport>,
    /// The conformal route: how well the TBSS fitted to a part mesh follows it (set by
    /// [`crate::job`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub conformal: Option<ConformalReport>,
    /// Structure type.
    pub structure: String,
    /// Sheet thickness, for sheets of one thickness.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sheet_thickness: Option<f64>,
    /// A graded sheet's thickness field (description) and its smallest and largest value.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sheet_thickness_field: Option<(String, [f64; 2])>,
    /// Period coefficients.
    pub cells: [f64; 3],
    /// Grid cells per axis.
    pub resolution: [usize; 3],
    /// Grid cells per unit cell along each axis (resolution / cells).
    pub samples_per_cell: [f64; 3],
    /// The unit cell's size in millimetres along u, v, w: the mean length of the iso-parameter
    /// lines divided by the cell count, with the shortest and longest line's (the solid
    /// stretches cells unevenly).
    pub cell_size_mm: CellSize,
    /// The mesh's bounding box in millimetres, measured on the written vertices
    /// ([[xmin, ymin, zmin], [xmax, ymax, zmax]]).
    pub bbox_mm: [[f64; 3]; 2],
    /// The factor the solid's coordinates were multiplied by to give millimetres (unit, scale
    /// or size), when the caller applied one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scale_to_mm: Option<f64>,
    /// Mesh area over solid volume (mm^2/mm^3).
    pub specific_surface_per_mm: f64,
    /// Wall thickness and pore size (local thickness, mm), when the caller measured them
    /// ([`crate::job`] does).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub thickness: Option<crate::mesh::thickness::Thickness>,
    /// The threshold field.
    pub threshold: String,
    /// Smallest and largest threshold value (control values for a spline; for a graded sheet,
    /// the smallest C - t and the largest C: the range its two surfaces span).
    pub threshold_range: [f64; 2],
    /// The valid range of the type and structure.
    pub valid_range: [f64; 2],
    /// Triangles of the mesh.
    pub triangles: usize,
    /// Vertices of the mesh.
    pub vertices: usize,
    /// Every edge shared by two triangles in opposite directions, in the physical mesh.
    pub closed: bool,
    /// The physical mesh check.
    pub check: MeshCheck,
    /// 1 - V(solid) / V(TBSS) in physical space.
    pub porosity: f64,
    /// 1 - V(solid in the parameter cube).
    pub porosity_parametric: f64,
    /// Volume of the physical solid (divergence theorem).
    pub volume_solid: f64,
    /// Volume of the TBSS (Gauss-Legendre, |signed integral of det J|).
    pub volume_tbss: f64,
    /// Smallest sampled det J.
    pub jacobian_min: f64,
    /// Largest sampled det J.
    pub jacobian_max: f64,
    /// TBSS orientation.
    pub orientation: Orientation,
    /// Fraction of det J samples with the wrong sign.
    pub folded_fraction: f64,
    /// Where the folds are.
    pub folds: Vec<FoldRegion>,
    /// Timings.
    pub seconds: Seconds,
    /// File sizes.
    pub bytes: Bytes,
    /// How the TDF was built, when it was.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tdf: Option<TdfReport>,
    /// TDF file size as a fraction saved against the binary STL (when a TDF was written).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub storage_saving: Option<f64>,
    /// How the resolution was chosen, when the caller chose it by porosity error.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub auto_resolution: Option<AutoResolution>,
    /// The pore size or wall thickness asked for, against the measured one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub size_target: Option<SizeTargetReport>,
    /// The porosity of each region of the part against the target, before and after the
    /// correction for the part's volume (when a porosity target was corrected).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub porosity_regions: Option<crate::tdf::RegionPorosity>,
    /// A filled part's porosity trimmed on the mesh: the trials and the offset (set by
    /// [`crate::job`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub porosity_trim: Option<PorosityTrim>,
    /// Where each setting came from (flag, design file, TDF file, a default), when the caller
    /// knows ([`crate::job`] fills it in).
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub sources: std::collections::BTreeMap<String, String>,
    /// How the run used memory (set by [`crate::job`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub memory: Option<MemoryUse>,
    /// What simplification did, when the mesh was simplified.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub simplify: Option<SimplifyReport>,
    /// Triangles of zero area in the part (three distinct vertices on one line, where the TBSS
    /// maps a triangle of the cube so) removed by flipping the edge they share with a
    /// neighbour: the same surface and volume ([`crate::mesh::sliver`]).
    #[serde(skip_serializing_if = "is_zero")]
    pub slivers_flipped: usize,
}

/// What simplification did to the mesh ([`crate::mesh::simplify`]), in the part's units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SimplifyReport {
    /// The tolerance: every point of the unsimplified surface lies within it of the result.
    pub tolerance: f64,
    /// Triangles before and after.
    pub triangles: [usize; 2],
    /// Vertices before and after.
    pub vertices: [usize; 2],
    /// Triangles after over triangles before.
    pub triangle_ratio: f64,
    /// The largest deviation: the largest bound, over the simplified triangles, on the
    /// distance from the unsimplified surface each stands for (at most the tolerance).
    pub max_deviation: f64,
    /// The largest deviation the other way, from the simplified surface to the unsimplified
    /// one: sampled, not bounded (twelve points of each triangle a collapse on a folded fan
    /// made, held under 0.7 of the tolerance for what lies between them).
    pub max_deviation_back: f64,
    /// The solid's volume before and after.
    pub volume: [f64; 2],
    /// The relative change of volume, (after - before) / before.
    pub volume_change: f64,
}

/// A TBSS fitted to a part mesh ([`crate::part::fit`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConformalReport {
    /// Largest distance from the TBSS's boundary samples to the mesh (mm).
    pub boundary_max_mm: f64,
    /// Their mean distance (mm).
    pub boundary_mean_mm: f64,
    /// Largest distance from the mesh's vertices to the TBSS's boundary (mm): the other way.
    pub mesh_max_mm: f64,
    /// Their mean distance (mm).
    pub mesh_mean_mm: f64,
    /// The mesh's bounding-box diagonal (mm).
    pub diagonal_mm: f64,
    /// The fraction of the mesh's triangles flipped on the sphere map.
    pub sphere_flipped: f64,
    /// How unevenly the sphere map spreads the mesh (95th over 5th percentile of its linear
    /// scale; 1 is even).
    pub sphere_spread: f64,
    /// How unevenly the TBSS sizes its cells (95th over 5th percentile of det J's cube root;
    /// 1 is even).
    pub cell_spread: f64,
    /// How far from cubes the cells are (median condition number of J; 1 is cubes).
    pub cell_aspect: f64,
    /// Tetrahedra of the harmonic map's grid inverted before untangling, and after.
    pub grid_inverted: [usize; 2],
    /// Pairs of the boundary's sampled triangles that cross (0: it does not cross itself).
    pub boundary_crossings: usize,
    /// The fraction of det J samples of the wrong sign.
    pub folded_fraction: f64,
    /// The B-spline fit's RMS residual at the fitted grid (mm).
    pub fit_rms_mm: f64,
    /// When the mesh's long edges were split for the sphere map: its triangles before and
    /// after ([`crate::part::split_long_edges`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub split_triangles: Option<[usize; 2]>,
}

/// The part of an infill ([`Design::part`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PartReport {
    /// The part mesh's triangles and vertices.
    pub triangles: usize,
    /// Its vertices.
    pub vertices: usize,
    /// The volume it encloses (mm^3): what the porosity is of.
    pub volume: f64,
    /// Its bounding box (mm).
    pub bbox_mm: [[f64; 3]; 2],
    /// The box the TPMS fills (the TBSS), a margin larger on every side (mm).
    pub box_mm: [[f64; 3]; 2],
    /// The solid shell under its surface (mm), if asked.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub skin_mm: Option<f64>,
}

impl PartReport {
    /// Of a part.
    pub fn of(clip: &crate::part::PartClip) -> PartReport {
        let (lo, hi) = clip.part.bounding_box();
        PartReport {
            triangles: clip.part.mesh().triangles.len(),
            vertices: clip.part.mesh().positions.len(),
            volume: clip.part.volume(),
            bbox_mm: [lo.to_array(), hi.to_array()],
            box_mm: [clip.lo.to_array(), (clip.lo + clip.size).to_array()],
            skin_mm: clip.skin,
        }
    }
}

impl Report {
    /// What may make this result differ from what was meant, one sentence each.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        for (a, (&r, &c)) in self.resolution.iter().zip(&self.cells).enumerate() {
            if (r as f64) < GOOD_SAMPLES_PER_CELL * c {
                w.push(format!(
                    "resolution {r} along {} gives {:.1} samples per cell: the surface is coarse (resolution {} gives 8 per cell)",
                    ['u', 'v', 'w'][a],
                    r as f64 / c,
                    (GOOD_SAMPLES_PER_CELL * c).ceil() as usize
                ));
            }
        }
        // An infill's cells are cut by the part anyway.
        if self.part.is_none() && self.cells.iter().any(|c| (c - c.round()).abs() > 1e-9) {
            w.push(format!(
                "cells {:?} are not whole numbers: the cells at the faces u, v, w = 1 are cut",
                self.cells
            ));
        }
        let [lo, hi] = self.threshold_range;
        let [vlo, vhi] = self.valid_range;
        if !RangeCheck::new((lo, hi), (vlo, vhi)).inside {
            w.push(
                "the threshold leaves the valid range; some cells may be incomplete or pinched"
                    .into(),
            );
        }
        let longest = (0..3)
            .map(|a| self.bbox_mm[1][a] - self.bbox_mm[0][a])
            .fold(0.0, f64::max);
        if self.triangles > 0 && longest < 1.0 {
            w.push(format!(
                "the part is {longest:.3e} mm long: under 1 mm, too small to print (give --unit, --scale or --size)"
            ));
        } else if longest > 1000.0 {
            w.push(format!(
                "the part is {longest:.0} mm long: over 1 m (give --unit, --scale or --size)"
            ));
        }
        if let Some(t) = &self.thickness {
            if t.wall_mm.voxels > 0 && t.wall_mm.median < 5.0 * t.wall_voxel_mm {
                w.push(format!(
                    "the median wall ({:.3} mm) spans under 5 voxels of {:.3} mm: the thickness figures are coarse (give --voxel {:.3})",
                    t.wall_mm.median,
                    t.wall_voxel_mm,
                    t.wall_mm.median / 10.0
                ));
            }
        }
        if self.triangles == 0 {
            w.push(
                "the solid is empty: the threshold leaves no material (see porospline tpms curves)"
                    .into(),
            );
        }
        w
    }

    /// Facts worth a line that are not problems.
    pub fn notes(&self) -> Vec<String> {
        let mut n = Vec::new();
        if self.slivers_flipped > 0 {
            n.push(format!(
                "{} triangles of zero area in the part (three vertices on one line) removed by flipping the edge each shares with a neighbour: the same surface and volume",
                self.slivers_flipped
            ));
        }
        if self.check.components > 1 {
            n.push(format!(
                "{} connected components; --drop-fragments removes the loose small ones",
                self.check.components
            ));
        }
        n
    }
}

/// How a run used memory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MemoryUse {
    /// The mesh was made, checked and written batch by batch of slabs, never whole.
    pub streamed: bool,
    /// The budget the run had (bytes): it streams when the estimate in memory exceeds it.
    pub budget_bytes: u64,
    /// The estimated memory to hold the meshes whole (bytes).
    pub estimated_in_memory_bytes: u64,
    /// The estimated memory streaming takes (bytes).
    pub estimated_streamed_bytes: u64,
    /// The most memory the process held, measured at the end of the run (bytes; Linux).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peak_bytes: Option<u64>,
}

/// A generated scaffold: the solid in the parameter cube, in physical space, and the report.
#[derive(Debug, Clone)]
pub struct Scaffold {
    /// The solid in the parameter cube (outward normals in parameter space), when
    /// [`GenerateOptions::keep_param_mesh`] asked for it.
    pub param_mesh: Option<Mesh>,
    /// The physical solid (same vertices in the same order; outward normals).
    pub mesh: Mesh,
    /// Measurements.
    pub report: Report,
    /// The full Jacobian report.
    pub jacobian: JacobianReport,
}

impl Scaffold {
    /// Scales the physical mesh about the origin by `factor` and updates every length, area
    /// and volume of the report (porosity does not change); the parameter-cube mesh stays.
    pub fn rescale(&mut self, factor: f64) {
        for p in &mut self.mesh.positions {
            *p *= factor;
        }
        let (f2, f3) = (factor * factor, factor * factor * factor);
        let r = &mut self.report;
        r.volume_solid *= f3;
        r.volume_tbss *= f3;
        r.jacobian_min *= f3;
        r.jacobian_max *= f3;
        r.check.volume *= f3;
        r.check.area *= f2;
        r.specific_surface_per_mm /= factor;
        for b in &mut r.bbox_mm {
            *b = b.map(|x| x * factor);
        }
        let c = &mut r.cell_size_mm;
        for v in [&mut c.mean, &mut c.min, &mut c.max] {
            *v = v.map(|x| x * factor);
        }
        r.scale_to_mm = r.scale_to_mm.map(|s| s * factor);
        for f in r.folds.iter_mut().chain(self.jacobian.folds.iter_mut()) {
            f.xyz_min = f.xyz_min.map(|x| x * factor);
            f.xyz_max = f.xyz_max.map(|x| x * factor);
        }
        self.jacobian.min *= f3;
        self.jacobian.max *= f3;
    }

    /// Removes the connected components with fewer than `fraction` of the largest one's
    /// triangles (loose fragments where a sheet or rod is cut by the cube's faces), from both
    /// meshes alike, and updates the report. Returns the number of components removed. The
    /// parametric porosity comes from the parameter mesh: without it
    /// ([`GenerateOptions::keep_param_mesh`] false) nothing is removed and the call fails.
    pub fn drop_fragments(&mut self, fraction: f64) -> Result<usize> {
        let Some(param_mesh) = &mut self.param_mesh else {
            return Err(PipelineError::NoParamMesh);
        };
        let (labels, sizes) = self.mesh.triangle_components();
        let largest = sizes.iter().copied().max().unwrap_or(0);
        let small: Vec<bool> = sizes
            .iter()
            .map(|&s| (s as f64) < fraction * largest as f64)
            .collect();
        let removed = small.iter().filter(|&&x| x).count();
        if removed == 0 {
            return Ok(0);
        }
        let keep: Vec<bool> = labels.iter().map(|&l| !small[l as usize]).collect();
        self.mesh.retain_triangles(&keep);
        param_mesh.retain_triangles(&keep);
        let check = self.mesh.check();
        let r = &mut self.report;
        r.triangles = self.mesh.triangles.len();
        r.vertices = self.mesh.positions.len();
        r.closed = check.closed;
        r.volume_solid = check.volume;
        r.porosity = 1.0 - check.volume / r.volume_tbss;
        r.porosity_parametric = 1.0 - param_mesh.signed_volume();
        r.bytes.stl_equivalent = 84 + 50 * r.triangles as u64;
        r.bbox_mm = box_arrays(self.mesh.bounding_box());
        r.specific_surface_per_mm = check.area / check.volume;
        r.check = check;
        Ok(removed)
    }
}

struct Timed<'a> {
    inner: Box<dyn FieldSource + 'a>,
    cut_clamp: f64,
    nanos: AtomicU64,
    /// Samples that were not finite, and the smallest (plane, index) of one.
    non_finite: AtomicU64,
    first_non_finite: AtomicU64,
}

impl FieldSource for Timed<'_> {
    fn cut_clamp(&self) -> f64 {
        self.cut_clamp
    }

    fn sample_plane(&self, i: usize, out: &mut [f64]) {
        let t = Instant::now();
        self.inner.sample_plane(i, out);
        let mut bad = 0;
        for (k, x) in out.iter_mut().enumerate() {
            if !x.is_finite() {
                // Kept finite so that the extraction stays defined; the run is refused after it.
                *x = -1e300;
                if bad == 0 {
                    let key = ((i as u64) << 40) | k as u64;
                    self.first_non_finite.fetch_min(key, Ordering::Relaxed);
                }
                bad += 1;
            }
        }
        if bad > 0 {
            self.non_finite.fetch_add(bad, Ordering::Relaxed);
        }
        self.nanos
            .fetch_add(t.elapsed().as_nanos() as u64, Ordering::Relaxed);
    }
}

/// A stage of [`generate`], as progress reports name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Stage {
    /// Turning the specification into a design: inputs, size curves, the TDF and its
    /// correction in the part ([`crate::job::Job::layered_with_progress`]).
    Design,
    /// The det J report and the solid's volume.
    Jacobian,
    /// Sampling, marching tetrahedra and capping, slab by slab.
    Extract,
    /// Mapping the vertices through the TBSS, by chunks of vertices.
    Map,
    /// The mesh check.
    Check,
    /// Extraction, mapping, the check and writing together, batch by batch of slabs
    /// ([`generate_streamed`]).
    Stream,
    /// The wall and pore thickness measure ([`crate::job`]).
    Measure,
    /// Encoding and writing the outputs, one by one ([`crate::job`]).
    Write,
    /// A trial run of a filled part's porosity trim, by slabs ([`crate::job`]).
    Trim,
}

impl Stage {
    /// The stage's name for progress bars.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Design => "design",
            Stage::Jacobian => "det J",
            Stage::Extract => "extract",
            Stage::Map => "map",
            Stage::Check => "check",
            Stage::Stream => "stream",
            Stage::Measure => "measure",
            Stage::Write => "write",
            Stage::Trim => "porosity trim",
        }
    }
}

/// Receives progress: (stage, work done, work in all), from any thread.
pub trait Progress: Sync {
    /// Called as a stage advances.
    fn update(&self, stage: Stage, done: usize, total: usize);
}

impl<F: Fn(Stage, usize, usize) + Sync> Progress for F {
    fn update(&self, stage: Stage, done: usize, total: usize) {
        self(stage, done, total)
    }
}

/// Refuses period coefficients that are not positive numbers, and grids that are empty, too
/// large for the extraction, or sample a unit cell fewer than [`MIN_SAMPLES_PER_CELL`] times
/// along an axis. [`generate`] checks this first; callers that do other work before it (like
/// building a TDF) can check earlier.
pub fn check_grid(periods: PeriodCoefficients, resolution: [usize; 3]) -> Result<()> {
    if periods.0.iter().any(|&p| !(p.is_finite() && p > 0.0)) {
        return Err(PipelineError::BadPeriods(periods.0));
    }
    if resolution.iter().any(|&r| r > extract::MAX_CELLS) {
        return Err(ExtractError::BadResolution(resolution).into());
    }
    for (a, (&r, &c)) in resolution.iter().zip(&periods.0).enumerate() {
        let per_cell = r as f64 / c;
        if r < 2 || per_cell < MIN_SAMPLES_PER_CELL {
            return Err(PipelineError::TooCoarse {
                axis: ['u', 'v', 'w'][a],
                resolution: r,
                cells: c,
                per_cell,
                needed: ((MIN_SAMPLES_PER_CELL * c).ceil() as usize).max(2),
                good: (GOOD_SAMPLES_PER_CELL * c).ceil() as usize,
            });
        }
    }
    Ok(())
}

/// A box (min, max) as the report keeps it.
fn box_arrays((lo, hi): (glam::DVec3, glam::DVec3)) -> [[f64; 3]; 2] {
    [lo.to_array(), hi.to_array()]
}

/// Refuses a thickness field that is not positive: a spline's smallest control value (the
/// spline lies in their hull), an expression or constant on 17^3 points (every node is
/// checked again while sampling).
fn check_thickness(t: &Threshold) -> Result<()> {
    let bad = |x: f64| !(x.is_finite() && x > 0.0);
    match t {
        Threshold::Spline(s) => {
            if let Some(i) = s.control().iter().position(|&c| bad(c)) {
                let d = s.dims();
                let idx = [i / (d[1] * d[2]), i / d[2] % d[1], i % d[2]];
                return Err(PipelineError::BadThickness {
                    value: s.control()[i],
                    at: [0, 1, 2].map(|a| idx[a] as f64 / (d[a] - 1).max(1) as f64),
                });
            }
        }
        _ => {
            let g = crate::tbss::unit_grid(17);
            for &u in &g {
                for &v in &g {
                    for &w in &g {
                        let x = t.at(u, v, w);
                        if bad(x) {
                            return Err(PipelineError::BadThickness {
                                value: x,
                                at: [u, v, w],
                            });
                        }
                    }
                }
            }
        }
    }
    Ok(())
}

/// A bound on the size of the TPMS field's folded level value (the smallest of its levels):
/// psi's largest size over a period, the threshold's, over the smallest sheet thickness,
/// with a margin. It only steers how steeply a part's distance enters the clipped field.
fn level_bound(design: &Design) -> f64 {
    let n = 24;
    let step = std::f64::consts::TAU / n as f64;
    let mut psi: f64 = 0.0;
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let (x, y, z) = (i as f64 * step, j as f64 * step, k as f64 * step);
                psi = psi.max(design.tpms.psi(x, y, z).abs());
            }
        }
    }
    let (lo, hi) = design.threshold.range(33);
    let t = design
        .thickness_field()
        .map(|t| t.range(33).0)
        .filter(|&t| t > 0.0)
        .unwrap_or(1.0);
    let offset = design
        .tpms_levels()
        .iter()
        .map(|l| l.1.abs())
        .fold(0.0, f64::max);
    1.1 * ((psi + lo.abs().max(hi.abs())) / t + offset)
}

/// Generates the scaffold of `design`.
pub fn generate(design: &Design, options: &GenerateOptions) -> Result<Scaffold> {
    generate_with_progress(design, options, &|_: Stage, _: usize, _: usize| {})
}

/// What [`generate`] and [`generate_streamed`] do before extraction: the det J report, the
/// solid's volume, the refusals, and the field to sample.
struct Prepared<'a> {
    jacobian: JacobianReport,
    tbss_volume: f64,
    jac_seconds: f64,
    field: Timed<'a>,
}

fn prepare<'a>(
    design: &'a Design,
    options: &GenerateOptions,
    progress: &dyn Progress,
) -> Result<Prepared<'a>> {
    check_grid(design.periods, options.resolution)?;
    let t = Instant::now();
    progress.update(Stage::Jacobian, 0, 1);
    let jacobian = design.tbss.jacobian_report(options.jacobian_samples);
    let tbss_volume = design.tbss.checked_volume()?;
    progress.update(Stage::Jacobian, 1, 1);
    let jac_seconds = t.elapsed().as_secs_f64();
    if options.strict && jacobian.folded_fraction > 0.0 {
        let worst_at = if jacobian.orientation == Orientation::Positive {
            jacobian.min_at
        } else {
            jacobian.max_at
        };
        let worst = if jacobian.orientation == Orientation::Positive {
            jacobian.min
        } else {
            jacobian.max
        };
        return Err(PipelineError::Folded {
            fraction: jacobian.folded_fraction,
            samples: jacobian.samples_per_axis,
            worst,
            at: worst_at,
        });
    }
    // A threshold that is NaN somewhere would leave holes: look for it first.
    if let Threshold::Expr(_) = design.threshold {
        let g = crate::tbss::unit_grid(17);
        for &u in &g {
            for &v in &g {
                for &w in &g {
                    if !design.threshold.at(u, v, w).is_finite() {
                        return Err(PipelineError::NonFiniteThreshold {
                            at: [u, v, w],
                            count: 1,
                        });
                    }
                }
            }
        }
    }
    if let Some(t) = design.thickness_field() {
        check_thickness(t)?;
    }
    let mut inner = TpmsField::new(
        design.tpms,
        design.periods,
        &design.threshold,
        options.resolution,
    );
    if let Some(t) = design.thickness_field() {
        inner = inner.with_thickness(t);
    }
    let (inner, tbss_volume): (Box<dyn FieldSource + 'a>, f64) = match &design.part {
        Some(clip) => (
            Box::new(crate::part::ClippedField::new(
                Box::new(inner),
                design.tpms_levels(),
                clip,
                options.resolution,
                level_bound(design),
            )),
            clip.part.volume(),
        ),
        None => (Box::new(inner), tbss_volume.signed.abs()),
    };
    Ok(Prepared {
        jacobian,
        tbss_volume,
        jac_seconds,
        field: Timed {
            inner,
            cut_clamp: if options.round_to_f32 {
                f32_cut_clamp(&design.tbss, options.resolution)
            } else {
                extract::CUT_CLAMP
            },
            nanos: AtomicU64::new(0),
            non_finite: AtomicU64::new(0),
            first_non_finite: AtomicU64::new(u64::MAX),
        },
    })
}

impl Timed<'_> {
    /// Refuses the run when a sample was not finite: the holes it leaves are not a solid.
    fn refuse_non_finite(&self, design: &Design, resolution: [usize; 3]) -> Result<()> {
        // Every sampled value is checked, not a coarser grid: a thin region where the
        // threshold is NaN leaves holes in the mesh.
        let count = self.non_finite.load(Ordering::Relaxed);
        if count == 0 {
            return Ok(());
        }
        let key = self.first_non_finite.load(Ordering::Relaxed);
        let [n0, n1, n2] = resolution;
        let (i, k) = ((key >> 40) as usize, (key & ((1 << 40) - 1)) as usize);
        let (j, l) = (k / (n2 + 1), k % (n2 + 1));
        let at = [
            i as f64 / n0 as f64,
            j as f64 / n1 as f64,
            l as f64 / n2 as f64,
        ];
        Err(match design.thickness_field() {
            Some(_) => PipelineError::NonFiniteSheet { at, count },
            None => PipelineError::NonFiniteThreshold { at, count },
        })
    }

    /// The seconds spent sampling, per worker thread, at most `loop_seconds`.
    fn sample_seconds(&self, loop_seconds: f64) -> f64 {
        let threads = rayon::current_num_threads().max(1) as f64;
        (self.nanos.load(Ordering::Relaxed) as f64 * 1e-9 / threads).min(loop_seconds)
    }
}

/// What the report is made of, however the mesh was made.
struct Measured {
    check: MeshCheck,
    bbox: [[f64; 3]; 2],
    vertices: usize,
    param_volume: f64,
    /// When the run started, and the seconds of sampling and extraction together, mapping,
    /// the check and handing the mesh on.
    start: Instant,
    loop_seconds: f64,
    map: f64,
    check_seconds: f64,
    write: f64,
    simplify: Option<SimplifyStats>,
    /// Slivers removed by flipping an edge ([`crate::mesh::sliver`]).
    slivers: usize,
}

fn report(design: &Design, options: &GenerateOptions, p: &Prepared<'_>, m: Measured) -> Report {
    let Measured {
        check,
        bbox,
        vertices,
        param_volume,
        start,
        loop_seconds,
        map,
        check_seconds,
        write,
        simplify: m_simplify,
        slivers,
    } = m;
    let sample = p.field.sample_seconds(loop_seconds);
    let seconds = Seconds {
        sample,
        extract: loop_seconds - sample,
        map,
        check: check_seconds,
        write,
        simplify: m_simplify.map(|s| s.seconds),
        jacobian: p.jac_seconds,
        total: start.elapsed().as_secs_f64(),
        ..Seconds::default()
    };
    let jacobian = &p.jacobian;
    let volume_solid = check.volume;
    let volume_tbss = p.tbss_volume;
    let range = design.range_check();
    Report {
        part: design.part.as_deref().map(PartReport::of),
        conformal: None,
        tpms: design.tpms.name().to_string(),
        structure: design.structure.name().to_string(),
        sheet_thickness: design
            .structure
            .thickness()
            .filter(|_| design.thickness_field().is_none()),
        sheet_thickness_field: design.thickness_field().map(|t| {
            let (lo, hi) = t.range(33);
            (t.describe(), [lo, hi])
        }),
        cells: design.periods.0,
        resolution: options.resolution,
        samples_per_cell: [0, 1, 2].map(|a| options.resolution[a] as f64 / design.periods.0[a]),
        cell_size_mm: CellSize::of(&design.tbss, design.periods),
        bbox_mm: bbox,
        scale_to_mm: None,
        specific_surface_per_mm: check.area / check.volume,
        thickness: None,
        threshold: design.threshold.describe(),
        threshold_range: [range.range.0, range.range.1],
        valid_range: [range.valid.0, range.valid.1],
        triangles: check.triangles,
        vertices,
        closed: check.closed,
        porosity: 1.0 - volume_solid / volume_tbss,
        porosity_parametric: 1.0 - param_volume,
        volume_solid,
        volume_tbss,
        jacobian_min: jacobian.min,
        jacobian_max: jacobian.max,
        orientation: jacobian.orientation,
        folded_fraction: jacobian.folded_fraction,
        folds: jacobian.folds.clone(),
        seconds,
        bytes: Bytes {
            stl_equivalent: 84 + 50 * check.triangles as u64,
            ..Bytes::default()
        },
        storage_saving: None,
        tdf: None,
        sources: Default::default(),
        auto_resolution: None,
        size_target: None,
        porosity_regions: None,
        porosity_trim: None,
        memory: None,
        slivers_flipped: slivers,
        simplify: m_simplify.map(|st| SimplifyReport {
            tolerance: st.tolerance,
            triangles: [st.triangles_before, st.triangles_after],
            vertices: [st.vertices_before, st.vertices_after],
            triangle_ratio: st.triangles_after as f64 / st.triangles_before.max(1) as f64,
            max_deviation: st.max_deviation,
            max_deviation_back: st.max_deviation_back,
            volume: [st.volume_before, volume_solid],
            volume_change: (volume_solid - st.volume_before) / st.volume_before,
        }),
        check,
    }
}

/// [`generate`], reporting progress to `progress`.
pub fn generate_with_progress(
    design: &Design,
    options: &GenerateOptions,
    progress: &dyn Progress,
) -> Result<Scaffold> {
    generate_beside(design, options, progress, |_, _, _| (), |_, _| ()).map(|(s, ..)| s)
}

/// [`generate_with_progress`], with `beside` run on a thread of its own from the moment the
/// mesh is mapped, while the mesh is checked here and `after` then runs on the checked mesh
/// and its report: work that needs the mesh but not the check's verdict (writing it to a
/// staged file, say) starts a check's time earlier. `beside` gets the physical mesh, the
/// parameter-cube mesh when one is held, and the report as the check will leave it but for
/// the check's own counts (`check`, `closed`, `triangles`, the area and the specific
/// surface): its volume, porosity and box are final. A simplified run is checked batch by
/// batch as it is made, so there both closures run after it, `beside` on this thread.
/// Returns the scaffold and what the two closures gave.
pub fn generate_beside<T: Send, U>(
    design: &Design,
    options: &GenerateOptions,
    progress: &dyn Progress,
    beside: impl FnOnce(&Mesh, Option<&Mesh>, &Report) -> T + Send,
    after: impl FnOnce(&Mesh, &mut Report) -> U,
) -> Result<(Scaffold, T, U)> {
    if options.simplify.is_some() {
        let mut s = generate_gathered(design, options, progress)?;
        let t = beside(&s.mesh, s.param_mesh.as_ref(), &s.report);
        let u = after(&s.mesh, &mut s.report);
        return Ok((s, t, u));
    }
    let start = Instant::now();
    let prepared = prepare(design, options, progress)?;
    let field = &prepared.field;
    let t = Instant::now();
    let mut solid = ExtractBuffer::default();
    extract::extract(
        field,
        options.resolution,
        &design.levels(),
        &|done, total| progress.update(Stage::Extract, done, total),
        &mut solid,
    )?;
    field.refuse_non_finite(design, options.resolution)?;
    let slab_ends = std::mem::take(&mut solid.slab_ends);
    let param_mesh = Mesh::from(solid);
    let loop_seconds = t.elapsed().as_secs_f64();
    let param_volume = param_mesh.signed_volume();
    let t = Instant::now();
    let orientation = prepared.jacobian.orientation;
    let mapped = &|d, n| progress.update(Stage::Map, d, n);
    let round = options.round_to_f32;
    let (mut param_mesh, mut mesh) = if options.keep_param_mesh {
        let mesh = param_mesh.map_through_with_progress(&design.tbss, orientation, round, mapped);
        (Some(param_mesh), mesh)
    } else {
        let mut mesh = param_mesh;
        mesh.map_in_place_with_progress(&design.tbss, orientation, round, mapped);
        (None, mesh)
    };
    let map = t.elapsed().as_secs_f64();
    // Slivers are looked for in the volume's pass, and flipped in the rare mesh that has one.
    let diagonal = control_diagonal(&design.tbss);
    let bound = degenerate_bound(diagonal * diagonal);
    let (mut volume, may_have_slivers) = mesh.signed_volume_and_slivers(bound);
    let mut slivers = 0;
    if may_have_slivers {
        let p = &mesh.positions;
        let flips = sliver_flips(&|i| p[i as usize], &mesh.triangles, &slab_ends, bound);
        let param = param_mesh.as_mut().map(|m| &mut m.triangles[..]);
        let reversed = orientation == Orientation::Negative;
        apply_flips(&flips, &mut mesh.triangles, param, reversed);
        slivers = flips.len();
        if slivers > 0 {
            volume = mesh.signed_volume();
        }
    }
    let bounds = mesh.bounding_box();
    let bbox = box_arrays(bounds);
    let measured = |check, check_seconds| Measured {
        bbox,
        vertices: mesh.positions.len(),
        param_volume,
        start,
        loop_seconds,
        map,
        check_seconds,
        write: 0.0,
        simplify: None,
        slivers,
        check,
    };
    let unchecked = MeshCheck {
        volume,
        ..MeshCheck::default()
    };
    let unchecked = report(design, options, &prepared, measured(unchecked, 0.0));
    let (report, t, u) = std::thread::scope(|scope| {
        let beside = scope.spawn(|| beside(&mesh, param_mesh.as_ref(), &unchecked));
        progress.update(Stage::Check, 0, 1);
        let t = Instant::now();
        let check = mesh.check_knowing(Some((volume, bounds)));
        let check_seconds = t.elapsed().as_secs_f64();
        progress.update(Stage::Check, 1, 1);
        let mut report = report(design, options, &prepared, measured(check, check_seconds));
        let u = after(&mesh, &mut report);
        let t = beside
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        (report, t, u)
    });
    Ok((
        Scaffold {
            param_mesh,
            mesh,
            report,
            jacobian: prepared.jacobian,
        },
        t,
        u,
    ))
}

/// A simplified run, made and checked batch by batch ([`generate_streamed`]) and gathered.
fn generate_gathered(
    design: &Design,
    options: &GenerateOptions,
    progress: &dyn Progress,
) -> Result<Scaffold> {
    // Simplification works batch by batch: the streamed run, gathered.
    let (mut param_mesh, mut mesh) = (Mesh::default(), Mesh::default());
    let keep = options.keep_param_mesh;
    let streamed = generate_streamed(design, options, progress, &mut |p: &Batch<'_>,
                                                                      m: &Batch<'_>|
     -> Result<()> {
        if keep {
            param_mesh.push_batch(p);
        }
        mesh.push_batch(m);
        Ok(())
    })?;
    let mut report = streamed.report;
    report.seconds.write = 0.0;
    Ok(Scaffold {
        param_mesh: keep.then_some(param_mesh),
        mesh,
        report,
        jacobian: streamed.jacobian,
    })
}

/// A scaffold generated by [`generate_streamed`]: its report, the meshes having gone to the
/// consumer.
#[derive(Debug, Clone)]
pub struct Streamed {
    /// Measurements: the same as [`generate`]'s, accumulated batch by batch.
    pub report: Report,
    /// The full Jacobian report.
    pub jacobian: JacobianReport,
}

/// [`generate`] in memory that grows with the square of the resolution: the solid is made,
/// mapped and checked batch by batch of slabs, and each batch goes to `consumer` as (the
/// parameter-cube batch, the physical batch) with the same vertices, in the order of
/// [`generate`]'s meshes. The report is [`generate`]'s, the check accumulated
/// ([`CheckStream`]); its `seconds.write` is the time spent in `consumer`. Progress comes as
/// [`Stage::Stream`], by slabs. An error from `consumer` stops the run.
pub fn generate_streamed<E: From<PipelineError>>(
    design: &Design,
    options: &GenerateOptions,
    progress: &dyn Progress,
    consumer: &mut dyn FnMut(&Batch<'_>, &Batch<'_>) -> std::result::Result<(), E>,
) -> std::result::Result<Streamed, E> {
    let start = Instant::now();
    let prepared = prepare(design, options, progress)?;
    let field = &prepared.field;
    let orientation = prepared.jacobian.orientation;
    let diagonal = control_diagonal(&design.tbss);
    let mut check = CheckStream::new(diagonal);
    let bound = degenerate_bound(diagonal * diagonal);
    let mut slivers = 0;
    let mut param_volume = ChunkedSum::default();
    // The window mapped into the part: the positions of the batch's ids from its base on.
    let mut physical: Vec<DVec3> = Vec::new();
    let mut vertices = 0;
    let (mut map, mut checking, mut writing) = (0.0, 0.0, 0.0);
    let mut simplifier = options
        .simplify
        .map(|tol| Simplifier::new(tol, orientation == Orientation::Negative));
    let t = Instant::now();
    progress.update(Stage::Stream, 0, options.resolution[0]);
    // The simplification fixes the vertices where batches meet: its batches are the same on
    // any thread count, so that its result is too.
    let batch = match simplifier {
        Some(_) => extract::MIN_BATCH_SLABS,
        None => extract::batch_slabs(),
    };
    extract::extract_batches_of(
        field,
        options.resolution,
        &design.levels(),
        batch,
        &mut |b: extract::Batch<'_>| -> std::result::Result<(), Stop<E>> {
            let t = Instant::now();
            physical.extend(map_points(
                &design.tbss,
                b.positions(),
                options.round_to_f32,
                &|_, _| {},
            ));
            let flipped: Vec<[u32; 3]>;
            let triangles = if orientation == Orientation::Negative {
                flipped = b.triangles.par_iter().map(|t| [t[0], t[2], t[1]]).collect();
                &flipped[..]
            } else {
                b.triangles
            };
            let mapped = b.with(&physical, triangles);
            map += t.elapsed().as_secs_f64();
            // Slivers are looked for in the check's measures of the batch (with a
            // simplification, which checks other triangles, in a pass of their own), and
            // flipped in both meshes, copied, in the rare batch that has one.
            let t = Instant::now();
            let mut measures = simplifier.is_none().then(|| check.measures(&mapped));
            let (fixed_p, fixed_m): (Vec<[u32; 3]>, Vec<[u32; 3]>);
            let flips = if measures.as_ref().is_none_or(Measures::may_have_slivers) {
                sliver_flips(
                    &|i| mapped.position(i),
                    mapped.triangles,
                    b.slab_ends,
                    bound,
                )
            } else {
                Vec::new()
            };
            slivers += flips.len();
            let (b, mapped) = if flips.is_empty() {
                (b, mapped)
            } else {
                let reversed = orientation == Orientation::Negative;
                let (mut p, mut m) = (b.triangles.to_vec(), mapped.triangles.to_vec());
                apply_flips(&flips, &mut m, Some(&mut p), reversed);
                (fixed_p, fixed_m) = (p, m);
                let repaired = b.with(&physical, &fixed_m);
                measures = measures.map(|_| check.measures(&repaired));
                (b.with(b.window, &fixed_p), repaired)
            };
            checking += t.elapsed().as_secs_f64();
            // The check, the parameter volume and the consumer take the (simplified) mesh.
            let mut take = |p: &Batch<'_>, m: &Batch<'_>| -> std::result::Result<(), Stop<E>> {
                let t = Instant::now();
                vertices += m.positions().len();
                let terms: Vec<f64> = p
                    .triangles
                    .par_iter()
                    .map(|t| {
                        let (a, b, c) = (p.position(t[0]), p.position(t[1]), p.position(t[2]));
                        a.dot(b.cross(c))
                    })
                    .collect();
                param_volume.extend(&terms);
                match measures.take() {
                    Some(measured) => check.push_measured(m, measured),
                    None => check.push(m),
                }
                checking += t.elapsed().as_secs_f64();
                let t = Instant::now();
                consumer(p, m).map_err(Stop::Consumer)?;
                writing += t.elapsed().as_secs_f64();
                Ok(())
            };
            match &mut simplifier {
                Some(s) => s.push(&b, &mapped, &mut take)?,
                None => take(&b, &mapped)?,
            }
            physical.drain(..(b.keep_from - b.base) as usize);
            progress.update(Stage::Stream, b.slabs.0, b.slabs.1);
            Ok(())
        },
    )
    .map_err(|e| match e {
        Stop::Extract(e) => E::from(PipelineError::from(e)),
        Stop::Consumer(e) => e,
    })?;
    field.refuse_non_finite(design, options.resolution)?;
    let simplified = simplifier.map(|s| s.stats());
    let loop_seconds = t.elapsed().as_secs_f64()
        - map
        - checking
        - writing
        - simplified.map_or(0.0, |s| s.seconds);
    let (lo, hi) = check.bounding_box();
    let t = Instant::now();
    let check = check.finish();
    checking += t.elapsed().as_secs_f64();
    let bbox = if check.vertices == 0 && check.triangles == 0 && lo.x > hi.x {
        [[0.0; 3]; 2]
    } else {
        [lo.to_array(), hi.to_array()]
    };
    let measured = Measured {
        bbox,
        vertices,
        param_volume: param_volume.total() / 6.0,
        start,
        loop_seconds,
        map,
        check_seconds: checking,
        write: writing,
        simplify: simplified,
        slivers,
        check,
    };
    let report = report(design, options, &prepared, measured);
    Ok(Streamed {
        report,
        jacobian: prepared.jacobian,
    })
}

/// Why a streamed extraction stopped.
enum Stop<E> {
    Extract(ExtractError),
    Consumer(E),
}

impl<E> From<ExtractError> for Stop<E> {
    fn from(e: ExtractError) -> Self {
        Stop::Extract(e)
    }
}

/// The box of a TBSS's control points, which holds the solid (a B-spline lies in the convex
/// hull of its control points).
/// For serde: a count of zero is left out of the report.
fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// The diagonal of the TBSS's control box, a hair over: at least the diagonal of any mesh
/// mapped through it (a B-spline solid lies in its control points' hull).
fn control_diagonal(tbss: &Tbss) -> f64 {
    let (lo, hi) = control_box(tbss);
    (hi - lo).length() * (1.0 + 1e-9)
}

fn control_box(tbss: &Tbss) -> (DVec3, DVec3) {
    tbss.volume().control().iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    )
}
