//! Argument groups shared by `generate` and `tdf build`, turned into the library's specs.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;

use porospline::io::design_file::{DesignSpec, NumOrExpr, PerAxis};
use porospline::tbss::curvature::CurvatureKind;
use porospline::tdf::design::{LayerSpec, TdfSpec};

/// What the scaffold is made of.
#[derive(Debug, Clone, Default, Args)]
pub struct DesignArgs {
    /// Start from a design in the authors' TDF format.
    #[arg(long, value_name = "FILE.tdf")]
    pub from: Option<PathBuf>,
    /// The solid: a built-in name (`tbss list`), a .tdf or a G+Smo .xml file.
    #[arg(long, value_name = "SOURCE")]
    pub tbss: Option<String>,
    /// TPMS type: p, d, g, iwp (or g-authors, the authors' mirrored gyroid).
    #[arg(long)]
    pub tpms: Option<String>,
    /// pore, rod or sheet.
    #[arg(long)]
    pub structure: Option<String>,
    /// Unit cells along u, v, w: N or A,B,C.
    #[arg(long, value_name = "A,B,C")]
    pub cells: Option<String>,
    /// Sheet thickness eps (default 0.2).
    #[arg(long, value_name = "E")]
    pub sheet_thickness: Option<f64>,
}

/// How to build a B-spline TDF (the paper's three methods).
#[derive(Debug, Clone, Default, Args)]
pub struct TdfArgs {
    /// Prescribed function: TDF grid values from an expression in u, v, w.
    #[arg(long, value_name = "EXPR")]
    pub tdf_function: Option<String>,
    /// Layer method: AXIS=VALUES (e.g. w=-0.4,0,0.4 or w=0.1*i) or onion layers
    /// FACES=VALUES (e.g. u0+u1=0.6,0.3,0 or all=i/n).
    #[arg(long, value_name = "SPEC")]
    pub tdf_layers: Option<String>,
    /// Filling method: mean or gauss curvature of the boundary, diffused inward.
    #[arg(long, value_name = "mean|gauss")]
    pub tdf_fill: Option<String>,
    /// TDF grid vertices per axis: N or A,B,C (default 50).
    #[arg(long, value_name = "N")]
    pub tdf_grid: Option<String>,
    /// Control values per axis of the fitted spline: N or A,B,C (default 20).
    #[arg(long, value_name = "N")]
    pub tdf_control: Option<String>,
    /// Map the grid values onto LO,HI instead of the valid range.
    #[arg(long, value_name = "LO,HI")]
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
            tpms: self.tpms.clone(),
            structure: self.structure.clone(),
            sheet_thickness: self.sheet_thickness,
            cells: self
                .cells
                .as_deref()
                .map(|c| per_axis("cells", c))
                .transpose()?,
            ..DesignSpec::default()
        })
    }
}

impl TdfArgs {
    /// True when any TDF method flag is set.
    pub fn any_method(&self) -> bool {
        self.tdf_function.is_some() || self.tdf_layers.is_some() || self.tdf_fill.is_some()
    }

    /// The TDF spec, or None when no method is given.
    pub fn spec(&self) -> Result<Option<TdfSpec>> {
        if !self.any_method() {
            return Ok(None);
        }
        let layers = self.tdf_layers.as_deref().map(parse_layers).transpose()?;
        let fill = match self.tdf_fill.as_deref() {
            None => None,
            Some("mean") => Some(CurvatureKind::Mean),
            Some("gauss") | Some("gaussian") => Some(CurvatureKind::Gauss),
            Some(o) => bail!("--tdf-fill: '{o}' is not mean or gauss"),
        };
        let range = match self.tdf_range.as_deref() {
            None => None,
            Some(r) => {
                let v = numbers("tdf-range", r, 2, "LO,HI")?;
                Some([v[0], v[1]])
            }
        };
        Ok(Some(TdfSpec {
            function: self.tdf_function.clone(),
            layers,
            fill,
            grid: self
                .tdf_grid
                .as_deref()
                .map(|g| per_axis("tdf-grid", g))
                .transpose()?,
            control: self
                .tdf_control
                .as_deref()
                .map(|g| per_axis("tdf-control", g))
                .transpose()?,
            range,
            raw: self.tdf_raw.then_some(true),
            fit: self.tdf_fit.clone(),
            ..TdfSpec::default()
        }))
    }
}

/// Parses `AXIS=VALUES` or `FACES=VALUES` (faces joined by `+`).
pub fn parse_layers(s: &str) -> Result<LayerSpec> {
    let Some((left, right)) = s.split_once('=') else {
        bail!("--tdf-layers: '{s}' is not AXIS=VALUES or FACES=VALUES (e.g. w=0,0.2,0.4 or u0+u1=i/n)");
    };
    let left = left.trim();
    let (axis, faces) = if ["u", "v", "w"].contains(&left) {
        (Some(left.to_string()), None)
    } else {
        (
            None,
            Some(left.split('+').map(|f| f.trim().to_string()).collect()),
        )
    };
    let nums: std::result::Result<Vec<f64>, _> =
        right.split(',').map(|x| x.trim().parse::<f64>()).collect();
    let (values, expr) = match nums {
        Ok(v) => (Some(v), None),
        Err(_) => (None, Some(right.trim().to_string())),
    };
    Ok(LayerSpec {
        axis,
        faces,
        values,
        expr,
    })
}

/// A threshold flag as a spec value.
pub fn threshold(s: &str) -> NumOrExpr {
    match s.trim().parse::<f64>() {
        Ok(x) => NumOrExpr::Num(x),
        Err(_) => NumOrExpr::Expr(s.to_string()),
    }
}
