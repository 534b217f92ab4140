//! Argument groups shared by `generate` and `tdf build`, turned into the library's specs.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;

use porospline::io::design_file::DesignSpec;
use porospline::tbss::curvature::CurvatureKind;
use porospline::tdf::{NumOrExpr, PerAxis, RangeMap, TdfMethod, TdfSpec};

/// What the scaffold is made of.
#[derive(Debug, Clone, Default, Args)]
pub struct DesignArgs {
    /// Start from a design in the authors' TDF format.
    #[arg(long, value_name = "FILE.tdf")]
    pub from: Option<PathBuf>,
    /// The solid: a built-in name (`tbss list`), a .tdf or a G+Smo .xml file.
    #[arg(long, value_name = "SOURCE")]
    pub tbss: Option<String>,
    /// Or fill a part given as a closed surface mesh (.stl, .ply, .obj, .3mf): the TPMS in
    /// physical space (--cell-size in mm, or --cells over the mesh's bounding box), clipped to
    /// the part's inside
    #[arg(long, value_name = "PART.stl", conflicts_with_all = ["tbss", "from"])]
    pub mesh: Option<PathBuf>,
    /// With --mesh: a solid shell of this thickness (mm) under the part's surface
    #[arg(long, value_name = "MM", requires = "mesh")]
    pub skin: Option<f64>,
    /// With --mesh: fit a TBSS to the mesh (closed genus 0; `tbss fit`) and build the scaffold
    /// in it, whole cells following the part's shape, instead of filling the mesh
    #[arg(long, requires = "mesh", conflicts_with = "skin")]
    pub conformal: bool,
    /// TPMS type: p, d, g, iwp (or g-authors, the authors' mirrored gyroid; `tpms list`).
    #[arg(long)]
    pub tpms: Option<String>,
    /// pore, rod or sheet.
    #[arg(long)]
    pub structure: Option<String>,
    /// Unit cells along u, v, w: N or A,B,C.
    #[arg(long, value_name = "A,B,C")]
    pub cells: Option<String>,
    /// Or the unit cell's size in mm along u, v, w: MM or A,B,C (the counts are the solid's
    /// mean iso-parameter line lengths over MM, rounded to whole cells).
    #[arg(long, value_name = "MM", conflicts_with = "cells")]
    pub cell_size: Option<String>,
    /// What the solid's coordinates mean: mm (default), cm, m or in (a 3MF part states its own unit, which is read).
    #[arg(long, value_name = "mm|cm|m|in")]
    pub unit: Option<String>,
    /// Scale the solid by FACTOR (after --unit).
    #[arg(long, value_name = "FACTOR", conflicts_with = "size")]
    pub scale: Option<f64>,
    /// Scale the solid so that the longest side of its bounding box is MM millimetres.
    #[arg(long, value_name = "MM")]
    pub size: Option<f64>,
    /// Sheet thickness eps (default 0.2): a number, or an expression in u, v, w for a graded
    /// sheet (left out with --porosity, the thickness is solved).
    #[arg(long, value_name = "E|EXPR", allow_hyphen_values = true)]
    pub sheet_thickness: Option<String>,
}

/// How to build a B-spline TDF (the paper's three methods; at most one).
#[derive(Debug, Clone, Default, Args)]
pub struct TdfArgs {
    /// Prescribed function: TDF grid values from an expression in u, v, w.
    #[arg(long, value_name = "EXPR", conflicts_with_all = ["tdf_layers", "tdf_fill"])]
    pub tdf_function: Option<String>,
    /// Layer method: AXIS=VALUES (e.g. w=-0.4,0,0.4 or w=0.1*i) or onion layers
    /// FACES=VALUES (e.g. u0+u1=0.6,0.3,0 or all=i/n).
    #[arg(long, value_name = "SPEC", conflicts_with = "tdf_fill")]
    pub tdf_layers: Option<String>,
    /// Filling method: mean or gauss curvature of the boundary, diffused inward; or authors,
    /// the authors' code's variant (for comparison: unconverged smoothing, 10 iterations,
    /// unclamped).
    #[arg(long, value_name = "mean|gauss|authors")]
    pub tdf_fill: Option<String>,
    /// TDF grid vertices per axis: N or A,B,C (default 50).
    #[arg(long, value_name = "N")]
    pub tdf_grid: Option<String>,
    /// Control values per axis of the fitted spline: N or A,B,C (default 20).
    #[arg(long, value_name = "N")]
    pub tdf_control: Option<String>,
    /// Map the grid values onto LO,HI instead of the valid range.
    #[arg(long, value_name = "LO,HI", conflicts_with = "tdf_raw")]
    pub tdf_range: Option<String>,
    /// Keep the grid values as thresholds (no range map).
    #[arg(long)]
    pub tdf_raw: bool,
    /// Fit by lspia-cg (default: LSPIA with conjugate-gradient acceleration), lspia (plain,
    /// the paper's) or direct least squares.
    #[arg(long, value_name = "lspia-cg|lspia|direct")]
    pub tdf_fit: Option<String>,
}

/// Parses exactly `count` comma-separated numbers for flag `--flag` (`form` shows the shape).
pub fn numbers(flag: &str, s: &str, count: usize, form: &str) -> Result<Vec<f64>> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| anyhow::anyhow!("--{flag}: '{s}' is not {form}"))?;
    if v.len() != count {
        bail!("--{flag}: '{s}' is not {form}");
    }
    Ok(v)
}

/// Parses `N` or `A,B,C`.
pub fn per_axis<T: std::str::FromStr + Copy>(field: &str, s: &str) -> Result<PerAxis<T>> {
    let parts: Vec<&str> = s.split(',').map(|p| p.trim()).collect();
    let parse = |p: &str| -> Result<T> {
        match p.parse::<T>() {
            Ok(x) => Ok(x),
            Err(_) => bail!("--{field}: '{p}' is not a valid number"),
        }
    };
    match parts.len() {
        1 => Ok(PerAxis::One(parse(parts[0])?)),
        3 => Ok(PerAxis::Three([
            parse(parts[0])?,
            parse(parts[1])?,
            parse(parts[2])?,
        ])),
        n => bail!("--{field}: expected 1 or 3 comma-separated values, found {n}"),
    }
}

impl DesignArgs {
    /// The fields these flags set.
    pub fn spec(&self) -> Result<DesignSpec> {
        Ok(DesignSpec {
            from: self.from.clone(),
            tbss: self.tbss.clone(),
            mesh: self.mesh.clone(),
            skin: self.skin,
            conformal: self.conformal.then_some(true),
            tpms: self.tpms.clone(),
            structure: self.structure.clone(),
            sheet_thickness: self.sheet_thickness.as_deref().map(NumOrExpr::parse),
            cells: self
                .cells
                .as_deref()
                .map(|c| per_axis("cells", c))
                .transpose()?,
            cell_size: self
                .cell_size
                .as_deref()
                .map(|c| per_axis("cell-size", c))
                .transpose()?,
            unit: self.unit.clone(),
            scale: self.scale,
            size: self.size,
            ..DesignSpec::default()
        })
    }
}

impl TdfArgs {
    /// The TDF spec, or None when no method is given.
    pub fn spec(&self) -> Result<Option<TdfSpec>> {
        let method = match (&self.tdf_function, &self.tdf_layers, &self.tdf_fill) {
            (Some(f), _, _) => TdfMethod::Function(f.clone()),
            (_, Some(l), _) => TdfMethod::Layers(l.parse()?),
            (_, _, Some(k)) => match k.as_str() {
                "mean" => TdfMethod::Fill(CurvatureKind::Mean),
                "gauss" | "gaussian" => TdfMethod::Fill(CurvatureKind::Gauss),
                "authors" => TdfMethod::FillAuthors,
                o => bail!("--tdf-fill: '{o}' is not mean, gauss or authors"),
            },
            _ => return Ok(None),
        };
        let mut spec = TdfSpec::new(method);
        if let Some(g) = &self.tdf_grid {
            spec.grid = per_axis("tdf-grid", g)?.get();
        }
        if let Some(c) = &self.tdf_control {
            spec.control = per_axis("tdf-control", c)?.get();
        }
        if let Some(r) = &self.tdf_range {
            let v = numbers("tdf-range", r, 2, "LO,HI")?;
            spec.range = RangeMap::Onto([v[0], v[1]]);
        }
        if self.tdf_raw {
            spec.range = RangeMap::Raw;
        }
        if let Some(f) = &self.tdf_fit {
            spec.fit = f.parse()?;
        }
        Ok(Some(spec))
    }
}

/// Refuses, before any work, an output `out` (given as `flag`) whose extension is not one of
/// `exts`, that is one of `inputs` (also through a link), or that cannot be written.
pub fn check_output(
    flag: &str,
    out: &std::path::Path,
    exts: &[&str],
    inputs: &[(&str, &std::path::Path)],
) -> Result<()> {
    let ext = out
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default();
    if !exts.contains(&ext.as_str()) {
        bail!(
            "{flag}: {} must end in .{} (found '.{ext}')",
            out.display(),
            exts.join(" or .")
        );
    }
    porospline::io::atomic::check_outputs(&[(flag, out)], inputs)?;
    Ok(())
}

/// A clap parser for whole numbers from `LO` to `HI` (caps on sizes that cost N^3 work).
pub fn bounded<const LO: usize, const HI: usize>(s: &str) -> std::result::Result<usize, String> {
    let n: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a whole number"))?;
    if (LO..=HI).contains(&n) {
        Ok(n)
    } else {
        Err(format!("{n} is outside {LO}..={HI}"))
    }
}
