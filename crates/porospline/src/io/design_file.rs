//! Design files (TOML): everything `porospline generate` takes, so that a design can be kept in
//! version control and rerun with `porospline generate design.toml`. Command-line flags use the
//! same [`DesignSpec`], laid over the file's. Turning a specification into a design is
//! [`crate::job`]'s work.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{read_text, IoError, Result};
use crate::tdf::{NumOrExpr, PerAxis, TdfSpec};

/// Everything `generate` takes; unset fields fall back to the TDF file (`from`), and then to
/// the embedded default design when no design field is set at all, or else to the neutral
/// defaults (see [`crate::job::effective`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignSpec {
    /// A design in the authors' TDF format to start from.
    pub from: Option<PathBuf>,
    /// The solid: a built-in name, a .tdf or a G+Smo .xml file.
    pub tbss: Option<String>,
    /// Or the part as a closed surface mesh (.stl, .ply, .obj, .3mf) to fill: the TPMS in
    /// physical space (cells over its bounding box), clipped to its inside.
    pub mesh: Option<PathBuf>,
    /// With `mesh`: a solid shell of this thickness (mm) under the part's surface.
    pub skin: Option<f64>,
    /// With `mesh`: fit a TBSS to the mesh (the conformal route, closed genus-0 meshes) and
    /// build the scaffold in it, instead of filling the mesh.
    pub conformal: Option<bool>,
    /// TPMS type: p, d, g, iwp, g-authors.
    pub tpms: Option<String>,
    /// pore, rod or sheet.
    pub structure: Option<String>,
    /// Sheet thickness eps: a number, or an expression in u, v, w for a graded sheet (the
    /// material is C - eps <= psi <= C).
    pub sheet_thickness: Option<NumOrExpr>,
    /// Unit cells along u, v, w (period coefficients).
    pub cells: Option<PerAxis<f64>>,
    /// Or the unit cell's size in millimetres along u, v, w: the counts follow from the
    /// solid's mean iso-parameter line lengths, rounded to whole cells.
    pub cell_size: Option<PerAxis<f64>>,
    /// What the solid's coordinates mean: mm (default), cm, m or in (a 3MF part states its own unit, which is read).
    pub unit: Option<String>,
    /// Scale the solid by this factor (after the unit).
    pub scale: Option<f64>,
    /// Or scale it so that the longest side of its bounding box is this many millimetres.
    pub size: Option<f64>,
    /// The threshold C: a number or an expression in u, v, w.
    pub threshold: Option<NumOrExpr>,
    /// Or the unit-cell porosity wanted: a number (a constant threshold) or an expression in
    /// u, v, w (a B-spline TDF by the prescribed-porosity method).
    pub porosity: Option<NumOrExpr>,
    /// Where `porosity` holds: `physical` (default: in the part, each region weighted by its
    /// volume, det J) or `parametric` (in every unit cell of the parameter cube, the paper's).
    pub porosity_space: Option<String>,
    /// Or the pore size wanted (mm; the median local thickness of the void): a number or an
    /// expression in u, v, w, turned into thresholds by the type's size curve at the design's
    /// cell size. A sheet takes a number, which sets its thickness.
    pub pore_size: Option<NumOrExpr>,
    /// Or the wall thickness wanted (mm; the median local thickness of the solid), as
    /// `pore_size`.
    pub wall_thickness: Option<NumOrExpr>,
    /// Grid cells per axis.
    pub resolution: Option<PerAxis<usize>>,
    /// Choose the resolution: the smallest grid whose porosity error (estimated from three
    /// trial grids) is under `porosity_tolerance`.
    pub auto_resolution: Option<bool>,
    /// The porosity error `auto_resolution` aims under (default 0.005).
    pub porosity_tolerance: Option<f64>,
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
    /// Also write a PNG preview of the scaffold.
    pub preview: Option<PathBuf>,
    /// What colours the preview: plain (default) or thickness (local wall thickness).
    pub preview_color: Option<String>,
    /// The voxel side (mm) for measuring wall thickness and pore size (default: the smallest
    /// mean cell size over 30, coarsened to at most 8 million voxels); 0 skips the measure.
    pub voxel: Option<f64>,
    /// The thinnest wall the printer makes (mm): the report gives the volume fraction of thinner
    /// wall and where it is; `strict` refuses it.
    pub min_wall: Option<f64>,
    /// The narrowest pore the print keeps open (mm), likewise.
    pub min_pore: Option<f64>,
    /// Write the outputs even when the result fails its check (the run still fails).
    pub keep_invalid: Option<bool>,
    /// The memory a run may take before it streams (makes, checks and writes the mesh slab
    /// by slab, in memory that grows with the square of the resolution): a size such as
    /// "512M", "2G" or "1.5GiB"; "0" streams always. Default: a quarter of the available
    /// memory.
    pub memory_budget: Option<String>,
    /// Simplify the mesh: `true` keeps the unsimplified surface within half the grid spacing
    /// in the part of the result, a number within that many millimetres; `false` (default)
    /// does not simplify.
    pub simplify: Option<Simplify>,
    /// How to build a B-spline TDF (the paper's methods).
    pub tdf: Option<TdfSpec>,
}

/// Whether and how finely to simplify: `true`/`false`, or a tolerance in millimetres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Simplify {
    /// On at the default tolerance (half the grid spacing in the part), or off.
    On(bool),
    /// On, keeping the unsimplified surface within this many millimetres of the result.
    Tolerance(f64),
}

impl DesignSpec {
    /// Reads a TOML design file; relative paths in it are taken relative to its folder.
    pub fn read(path: &Path) -> Result<Self> {
        let text = read_text(path)?;
        let mut spec = Self::parse(path, &text)?;
        let base = path.parent().unwrap_or(Path::new(""));
        let fix = |p: &mut Option<PathBuf>| {
            if let Some(x) = p {
                if x.is_relative() {
                    *x = base.join(&*x);
                }
            }
        };
        fix(&mut spec.from);
        fix(&mut spec.mesh);
        fix(&mut spec.out);
        fix(&mut spec.param_out);
        fix(&mut spec.report);
        fix(&mut spec.save_tdf);
        fix(&mut spec.preview);
        if let Some(t) = &spec.tbss {
            let p = base.join(t);
            if Path::new(t).is_relative() && p.exists() {
                spec.tbss = Some(p.to_string_lossy().into_owned());
            }
        }
        Ok(spec)
    }

    /// Parses the TOML text of a design file as it stands (paths not resolved); `path` names
    /// the file in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Self> {
        toml::from_str(text).map_err(|source| IoError::Toml {
            file: path.to_path_buf(),
            source,
        })
    }

    /// The names of the fields this specification sets, as in the file.
    pub fn set_fields(&self) -> Vec<String> {
        match toml::Value::try_from(self) {
            Ok(toml::Value::Table(t)) => t.keys().cloned().collect(),
            _ => Vec::new(),
        }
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
            mesh,
            skin,
            conformal,
            tpms,
            structure,
            sheet_thickness,
            cells,
            cell_size,
            unit,
            scale,
            size,
            threshold,
            porosity,
            porosity_space,
            pore_size,
            wall_thickness,
            resolution,
            auto_resolution,
            porosity_tolerance,
            out,
            ascii,
            param_out,
            report,
            strict,
            save_tdf,
            drop_fragments,
            preview,
            preview_color,
            voxel,
            min_wall,
            min_pore,
            keep_invalid,
            memory_budget,
            simplify,
            tdf
        );
        self
    }
}
