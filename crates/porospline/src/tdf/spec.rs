//! How a B-spline TDF is designed: the method that gives the grid values, the range map, the
//! fit and the local edits, as typed values. Design files give the same in a flat form
//! ([`TdfSpecFile`], TOML table `[tdf]`), checked once when read.

use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::{NumOrExpr, PerAxis, TdfError};
use crate::bspline::FitOptions;
use crate::tbss::curvature::{CurvatureKind, Face};
use crate::tpms::SizeQuantity;

/// How the grid values of a TDF are made: the paper's three methods, or a porosity target.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum TdfMethod {
    /// Prescribed function: an expression in u, v, w.
    Function(String),
    /// Layer method.
    Layers(LayerSpec),
    /// Filling method: the mean or Gaussian curvature of the TBSS's boundary surfaces,
    /// diffused inward.
    Fill(CurvatureKind),
    /// The authors' filling as their code runs it (mean curvature of the triangulated boundary,
    /// five smoothing passes, |H| mapped with the top 5 % clipped, 10 LSPIA iterations, never
    /// clamped): for comparison ([`super::authors_fill`]).
    FillAuthors,
    /// Prescribed porosity: an expression in u, v, w of the unit-cell porosity wanted there;
    /// the grid values are the thresholds that give it (from the type's porosity curve).
    Porosity(String),
    /// Prescribed pore size or wall thickness: an expression in u, v, w of the length wanted
    /// there (mm), turned into thresholds by the type's size curve at `cell_mm` mm cells.
    Size {
        /// Pore size or wall thickness.
        quantity: SizeQuantity,
        /// The expression (mm).
        expr: String,
        /// The unit cell's size (mm) the curve is scaled by.
        cell_mm: f64,
    },
}

impl TdfMethod {
    /// The method's name in reports: function, layers, fill or porosity.
    pub fn name(&self) -> &'static str {
        match self {
            TdfMethod::Function(_) => "function",
            TdfMethod::Layers(_) => "layers",
            TdfMethod::Fill(_) => "fill",
            TdfMethod::FillAuthors => "fill (authors)",
            TdfMethod::Porosity(_) => "porosity",
            TdfMethod::Size { quantity, .. } => quantity.field(),
        }
    }

    /// True for a method whose grid values are thresholds already (a porosity or size
    /// target): the default range map keeps them, clamped into the valid range.
    pub fn gives_thresholds(&self) -> bool {
        matches!(self, TdfMethod::Porosity(_) | TdfMethod::Size { .. })
    }
}

/// The filling method's variants in design files: `mean`, `gauss`, or `authors`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FillKind {
    /// porospline's filling of the mean curvature.
    Mean,
    /// porospline's filling of the Gaussian curvature.
    Gauss,
    /// The authors' variant.
    Authors,
}

/// How the fitted spline is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum FitMethod {
    /// LSPIA's weights as the preconditioner of conjugate gradients: same limit as LSPIA, far
    /// fewer iterations (the default).
    #[default]
    LspiaCg,
    /// The paper's plain LSPIA iteration.
    Lspia,
    /// Separable least squares, exact.
    Direct,
}

impl FitMethod {
    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            FitMethod::LspiaCg => "lspia-cg",
            FitMethod::Lspia => "lspia",
            FitMethod::Direct => "direct",
        }
    }
}

impl FromStr for FitMethod {
    type Err = TdfError;
    fn from_str(s: &str) -> Result<Self, TdfError> {
        match s {
            "lspia-cg" => Ok(FitMethod::LspiaCg),
            "lspia" => Ok(FitMethod::Lspia),
            "direct" => Ok(FitMethod::Direct),
            other => Err(TdfError::value(
                "tdf.fit",
                format!("'{other}' is not lspia, lspia-cg or direct"),
            )),
        }
    }
}

/// What happens to the grid values before the fit.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[non_exhaustive]
pub enum RangeMap {
    /// Mapped linearly onto the valid range of the TPMS type and structure; control values the
    /// fit pushes outside it are clamped back, so the TDF stays valid (the default).
    #[default]
    Valid,
    /// Mapped linearly onto this range (no clamping).
    Onto([f64; 2]),
    /// Kept as they are: the values are thresholds.
    Raw,
}

/// How to build a B-spline TDF.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TdfSpecFile", into = "TdfSpecFile")]
pub struct TdfSpec {
    /// Where the grid values come from.
    pub method: TdfMethod,
    /// Parametric grid vertices per axis (default 50).
    pub grid: [usize; 3],
    /// The range map of the grid values.
    pub range: RangeMap,
    /// Control values per axis of the fitted spline (default 20).
    pub control: [usize; 3],
    /// Degree of the fitted spline (default 3).
    pub degree: usize,
    /// The fitting method (default [`FitMethod::LspiaCg`]).
    pub fit: FitMethod,
    /// When LSPIA stops (default: when the RMS residual changes by under 1e-5 of itself in an
    /// iteration; [`MAX_FIT_ITERATIONS`] is only a safety cap).
    pub fit_options: FitOptions,
    /// Local modifications, applied in order after the fit.
    pub modify: Vec<Modification>,
}

/// The default cap on fit iterations: high enough that the tolerance, not the cap, ends a
/// fit (plain LSPIA on the paper's Fig. 17 settles after 703).
pub const MAX_FIT_ITERATIONS: usize = 20_000;

impl TdfSpec {
    /// The specification of `method` with every other setting at its default.
    pub fn new(method: TdfMethod) -> Self {
        TdfSpec {
            method,
            grid: [50; 3],
            range: RangeMap::Valid,
            control: [20; 3],
            degree: 3,
            fit: FitMethod::LspiaCg,
            fit_options: FitOptions {
                tolerance: 1e-5,
                max_iterations: MAX_FIT_ITERATIONS,
            },
            modify: Vec::new(),
        }
    }
}

/// Layers: grid vertices are grouped into layers, and each layer gets one value.
#[derive(Debug, Clone, PartialEq)]
pub struct LayerSpec {
    /// How a vertex's layer is found.
    pub index: LayerIndex,
    /// The value of each layer.
    pub values: LayerValues,
}

/// How the layer of a grid vertex is found.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum LayerIndex {
    /// Layers of constant u, v or w (0, 1, 2): one layer per grid plane.
    Axis(usize),
    /// Onion layers: distance in grid steps from the nearest of these faces.
    Faces(Vec<Face>),
}

/// The values of the layers.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum LayerValues {
    /// One value per layer, innermost index first; the last value repeats for further layers.
    List(Vec<f64>),
    /// An expression in `i` (layer index from 0) and `n` (number of layers).
    Expr(String),
}

const AXIS_NAMES: [&str; 3] = ["u", "v", "w"];

/// 0, 1, 2 for `u`, `v`, `w`.
fn axis_of(name: &str) -> Option<usize> {
    AXIS_NAMES.iter().position(|&a| a == name)
}

fn face_name(f: Face) -> String {
    format!("{}{}", AXIS_NAMES[f.axis], u8::from(f.high))
}

fn parse_faces(names: &[String]) -> Result<Vec<Face>, TdfError> {
    let mut chosen = Vec::new();
    for f in names {
        if f == "all" {
            chosen.extend(Face::ALL);
            continue;
        }
        match Face::ALL.iter().find(|&&face| face_name(face) == *f) {
            Some(&face) => chosen.push(face),
            None => {
                return Err(TdfError::value(
                    "tdf.layers.faces",
                    format!("'{f}' is not u0, u1, v0, v1, w0, w1 or all"),
                ))
            }
        }
    }
    if chosen.is_empty() {
        return Err(TdfError::value(
            "tdf.layers.faces",
            "name at least one face",
        ));
    }
    Ok(chosen)
}

impl FromStr for LayerSpec {
    type Err = TdfError;

    /// `AXIS=VALUES` or `FACES=VALUES` (faces joined by `+`), VALUES a comma-separated list of
    /// numbers or an expression in i and n: `w=-0.4,0,0.4`, `u0+u1=0.6,0.3,0`, `all=i/n`.
    fn from_str(s: &str) -> Result<Self, TdfError> {
        let Some((left, right)) = s.split_once('=') else {
            return Err(TdfError::value(
                "tdf.layers",
                format!("'{s}' is not AXIS=VALUES or FACES=VALUES (e.g. w=0,0.2,0.4 or u0+u1=i/n)"),
            ));
        };
        let left = left.trim();
        let index = match axis_of(left) {
            Some(axis) => LayerIndex::Axis(axis),
            None => {
                let names: Vec<String> = left.split('+').map(|f| f.trim().to_string()).collect();
                LayerIndex::Faces(parse_faces(&names)?)
            }
        };
        let nums: Result<Vec<f64>, _> = right.split(',').map(|x| x.trim().parse()).collect();
        let values = match nums {
            Ok(v) => LayerValues::List(v),
            Err(_) => LayerValues::Expr(right.trim().to_string()),
        };
        Ok(LayerSpec { index, values })
    }
}

/// A local modification: grid vertices in a region get new values, and local LSPIA moves only
/// the control values whose support holds them.
#[derive(Debug, Clone, PartialEq)]
pub struct Modification {
    /// Which grid vertices change.
    pub region: Region,
    /// The new threshold at the chosen vertices: a number or an expression in u, v, w and c
    /// (the current value). Thresholds are taken as given (no range map).
    pub value: NumOrExpr,
}

/// A region of parameter space.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Region {
    /// A box [u0, u1, v0, v1, w0, w1].
    Box([f64; 6]),
    /// A condition in u, v, w, e.g. `(u-0.5)^2 + (v-0.5)^2 < 0.04 && w > 0.5`.
    Condition(String),
}

/// The `[tdf]` table of a design file: every setting optional, exactly one method.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TdfSpecFile {
    /// Prescribed function: an expression in u, v, w.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub function: Option<String>,
    /// Layer method.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub layers: Option<LayerSpecFile>,
    /// Prescribed porosity: an expression in u, v, w.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub porosity: Option<String>,
    /// Prescribed pore size (mm): an expression in u, v, w; needs `cell_mm`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pore_size: Option<String>,
    /// Prescribed wall thickness (mm): an expression in u, v, w; needs `cell_mm`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wall_thickness: Option<String>,
    /// The unit cell's size (mm) a pore size or wall thickness is relative to (the top-level
    /// `pore_size` and `wall_thickness` compute it from the solid).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cell_mm: Option<f64>,
    /// Filling method: mean, gauss, or authors (their code's variant, for comparison).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fill: Option<FillKind>,
    /// Parametric grid vertices per axis (default 50).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grid: Option<PerAxis<usize>>,
    /// Map the grid values linearly onto this range (default: the valid range).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub range: Option<[f64; 2]>,
    /// Keep the grid values as they are (no range map).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub raw: Option<bool>,
    /// Control values per axis of the fitted spline (default 20).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub control: Option<PerAxis<usize>>,
    /// Degree of the fitted spline (default 3).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub degree: Option<usize>,
    /// LSPIA stops when the RMS error changes by less than this fraction (default 1e-5).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
    /// LSPIA iteration cap (default 200).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_iterations: Option<usize>,
    /// `lspia-cg` (default), `lspia` or `direct`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fit: Option<FitMethod>,
    /// Local modifications, applied in order after the fit.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub modify: Vec<ModificationFile>,
}

/// The `layers` table of a design file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerSpecFile {
    /// Layers of constant u, v or w.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub axis: Option<String>,
    /// Onion layers from these faces (`u0`, `u1`, `v0`, `v1`, `w0`, `w1`; `all` for all six).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub faces: Option<Vec<String>>,
    /// One value per layer.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<f64>>,
    /// Or an expression in `i` and `n`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub expr: Option<String>,
}

/// A `[[tdf.modify]]` entry of a design file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModificationFile {
    /// A box in parameter space: [u0, u1, v0, v1, w0, w1].
    #[serde(rename = "box", skip_serializing_if = "Option::is_none")]
    pub region_box: Option<[f64; 6]>,
    /// Or a condition in u, v, w.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub region: Option<String>,
    /// The new threshold: a number or an expression in u, v, w and c.
    pub value: NumOrExpr,
}

impl TryFrom<LayerSpecFile> for LayerSpec {
    type Error = TdfError;
    fn try_from(f: LayerSpecFile) -> Result<Self, TdfError> {
        let index = match (f.axis, f.faces) {
            (Some(a), None) => match axis_of(&a) {
                Some(axis) => LayerIndex::Axis(axis),
                None => {
                    return Err(TdfError::value(
                        "tdf.layers.axis",
                        format!("'{a}' is not u, v or w"),
                    ))
                }
            },
            (None, Some(faces)) => LayerIndex::Faces(parse_faces(&faces)?),
            _ => {
                return Err(TdfError::value(
                    "tdf.layers",
                    "give exactly one of axis, faces",
                ))
            }
        };
        let values = match (f.values, f.expr) {
            (Some(v), None) if !v.is_empty() => LayerValues::List(v),
            (None, Some(e)) => LayerValues::Expr(e),
            _ => {
                return Err(TdfError::value(
                    "tdf.layers",
                    "give exactly one of values (a non-empty list), expr",
                ))
            }
        };
        Ok(LayerSpec { index, values })
    }
}

impl From<LayerSpec> for LayerSpecFile {
    fn from(l: LayerSpec) -> Self {
        let (axis, faces) = match l.index {
            LayerIndex::Axis(a) => (Some(AXIS_NAMES[a].to_string()), None),
            LayerIndex::Faces(f) => (None, Some(f.into_iter().map(face_name).collect())),
        };
        let (values, expr) = match l.values {
            LayerValues::List(v) => (Some(v), None),
            LayerValues::Expr(e) => (None, Some(e)),
        };
        LayerSpecFile {
            axis,
            faces,
            values,
            expr,
        }
    }
}

impl TryFrom<ModificationFile> for Modification {
    type Error = TdfError;
    fn try_from(m: ModificationFile) -> Result<Self, TdfError> {
        let region = match (m.region_box, m.region) {
            (Some(b), None) => Region::Box(b),
            (None, Some(r)) => Region::Condition(r),
            _ => {
                return Err(TdfError::value(
                    "tdf.modify",
                    "give exactly one of box, region",
                ))
            }
        };
        Ok(Modification {
            region,
            value: m.value,
        })
    }
}

impl From<Modification> for ModificationFile {
    fn from(m: Modification) -> Self {
        let (region_box, region) = match m.region {
            Region::Box(b) => (Some(b), None),
            Region::Condition(c) => (None, Some(c)),
        };
        ModificationFile {
            region_box,
            region,
            value: m.value,
        }
    }
}

impl TryFrom<TdfSpecFile> for TdfSpec {
    type Error = TdfError;
    fn try_from(f: TdfSpecFile) -> Result<Self, TdfError> {
        let mut methods = Vec::new();
        if let Some(e) = f.function {
            methods.push(TdfMethod::Function(e));
        }
        if let Some(l) = f.layers {
            methods.push(TdfMethod::Layers(l.try_into()?));
        }
        if let Some(k) = f.fill {
            methods.push(match k {
                FillKind::Mean => TdfMethod::Fill(CurvatureKind::Mean),
                FillKind::Gauss => TdfMethod::Fill(CurvatureKind::Gauss),
                FillKind::Authors => TdfMethod::FillAuthors,
            });
        }
        if let Some(p) = f.porosity {
            methods.push(TdfMethod::Porosity(p));
        }
        for (quantity, e) in [
            (SizeQuantity::PoreSize, f.pore_size),
            (SizeQuantity::WallThickness, f.wall_thickness),
        ] {
            if let Some(expr) = e {
                let cell_mm = match f.cell_mm {
                    Some(c) if c.is_finite() && c > 0.0 => c,
                    other => {
                        return Err(TdfError::value(
                            "tdf.cell_mm",
                            format!(
                                "{} needs the unit cell's size in mm (cell_mm), {}",
                                quantity.field(),
                                match other {
                                    Some(c) => format!("not {c}"),
                                    None => "which is missing".into(),
                                }
                            ),
                        ));
                    }
                };
                methods.push(TdfMethod::Size {
                    quantity,
                    expr,
                    cell_mm,
                });
            }
        }
        if methods.len() != 1 {
            return Err(TdfError::value(
                "tdf",
                "give exactly one of function, layers, fill, porosity, pore_size, wall_thickness",
            ));
        }
        let mut spec = TdfSpec::new(methods.remove(0));
        if let Some(g) = f.grid {
            spec.grid = g.get();
        }
        spec.range = match (f.raw.unwrap_or(false), f.range) {
            (true, Some(_)) => {
                return Err(TdfError::value(
                    "tdf.range",
                    "give range or raw = true, not both",
                ))
            }
            (true, None) => RangeMap::Raw,
            (false, Some(r)) => RangeMap::Onto(r),
            (false, None) => RangeMap::Valid,
        };
        if let Some(c) = f.control {
            spec.control = c.get();
        }
        if let Some(d) = f.degree {
            spec.degree = d;
        }
        if let Some(t) = f.tolerance {
            spec.fit_options.tolerance = t;
        }
        if let Some(m) = f.max_iterations {
            spec.fit_options.max_iterations = m;
        }
        if let Some(m) = f.fit {
            spec.fit = m;
        }
        spec.modify = f
            .modify
            .into_iter()
            .map(Modification::try_from)
            .collect::<Result<_, _>>()?;
        Ok(spec)
    }
}

impl From<TdfSpec> for TdfSpecFile {
    /// Every setting written out, so a printed design shows what was used.
    fn from(s: TdfSpec) -> Self {
        let mut f = TdfSpecFile {
            grid: Some(PerAxis::of(s.grid)),
            control: Some(PerAxis::of(s.control)),
            degree: Some(s.degree),
            tolerance: Some(s.fit_options.tolerance),
            max_iterations: Some(s.fit_options.max_iterations),
            fit: Some(s.fit),
            modify: s.modify.into_iter().map(ModificationFile::from).collect(),
            ..TdfSpecFile::default()
        };
        match s.method {
            TdfMethod::Function(e) => f.function = Some(e),
            TdfMethod::Layers(l) => f.layers = Some(l.into()),
            TdfMethod::Fill(k) => {
                f.fill = Some(match k {
                    CurvatureKind::Gauss => FillKind::Gauss,
                    _ => FillKind::Mean,
                })
            }
            TdfMethod::FillAuthors => f.fill = Some(FillKind::Authors),
            TdfMethod::Porosity(p) => f.porosity = Some(p),
            TdfMethod::Size {
                quantity,
                expr,
                cell_mm,
            } => {
                match quantity {
                    SizeQuantity::PoreSize => f.pore_size = Some(expr),
                    SizeQuantity::WallThickness => f.wall_thickness = Some(expr),
                }
                f.cell_mm = Some(cell_mm);
            }
        }
        match s.range {
            RangeMap::Valid => {}
            RangeMap::Onto(r) => f.range = Some(r),
            RangeMap::Raw => f.raw = Some(true),
        }
        f
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn file_form_round_trips_and_refuses_ambiguity() {
        let text = r#"
            layers = { faces = ["u0", "w1"], values = [1.0, 2.0] }
            grid = [10, 12, 14]
            raw = true
            fit = "direct"
            [[modify]]
            box = [0.0, 0.2, 0.0, 0.2, 0.0, 0.2]
            value = "c + 0.1"
        "#;
        let spec: TdfSpec = toml::from_str(text).unwrap();
        assert_eq!(spec.grid, [10, 12, 14]);
        assert_eq!(spec.range, RangeMap::Raw);
        assert_eq!(spec.fit, FitMethod::Direct);
        assert_eq!(
            spec.modify[0].region,
            Region::Box([0.0, 0.2, 0.0, 0.2, 0.0, 0.2])
        );
        let TdfMethod::Layers(l) = &spec.method else {
            panic!("{:?}", spec.method)
        };
        assert_eq!(l.index, LayerIndex::Faces(vec![Face::ALL[0], Face::ALL[5]]));
        let back: TdfSpec = toml::from_str(&toml::to_string(&spec).unwrap()).unwrap();
        assert_eq!(back, spec);
        for bad in [
            "function = \"u\"\nfill = \"mean\"",
            "grid = 5",
            "function = \"u\"\nraw = true\nrange = [0.0, 1.0]",
            "layers = { axis = \"q\", values = [1.0] }",
            "function = \"u\"\nfit = \"newton\"",
            "function = \"u\"\nspeed = 3",
        ] {
            assert!(toml::from_str::<TdfSpec>(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn layer_flags_parse() {
        let l: LayerSpec = "w=-0.4,0,0.4".parse().unwrap();
        assert_eq!(l.index, LayerIndex::Axis(2));
        assert_eq!(l.values, LayerValues::List(vec![-0.4, 0.0, 0.4]));
        let l: LayerSpec = "u0+u1=i/n".parse().unwrap();
        assert_eq!(l.index, LayerIndex::Faces(vec![Face::ALL[0], Face::ALL[1]]));
        assert_eq!(l.values, LayerValues::Expr("i/n".into()));
        assert!("x0=1".parse::<LayerSpec>().is_err());
        assert!("w".parse::<LayerSpec>().is_err());
    }
}
