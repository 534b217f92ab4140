//! Building the TDF (SPEC.md, "Building the TDF"): values on a parametric grid by one of the
//! paper's three methods (filling, layer, prescribed function) or a porosity target, mapped
//! onto the valid range, fitted by LSPIA to a trivariate B-spline, and edited locally.

use std::time::Instant;

use serde::Serialize;

use super::fill::{laplace_fill, LaplaceReport};
use super::spec::{
    FitMethod, LayerIndex, LayerSpec, LayerValues, Modification, RangeMap, Region, TdfMethod,
    TdfSpec,
};
use super::{NumOrExpr, Result, TdfError, Threshold};
use crate::bspline::{
    grid_residual, least_squares, lspia, lspia_bounded, lspia_cg, lspia_local, lspia_local_cg,
    BSplineVolume, FitOptions, FitReport, GridData, KnotVector,
};
use crate::expr::{Condition, Expr};
use crate::tbss::curvature::Face;
use crate::tbss::{unit_grid, Tbss};
use crate::tpms::{
    InverseTable, PorosityCurve, SizeCurve, SizeQuantity, Structure, TpmsKind, CURVE_SAMPLES,
};

/// A built TDF: the fitted spline, the grid values it was fitted to, and what was done.
#[derive(Debug, Clone)]
pub struct TdfBuild {
    /// The fitted spline.
    pub spline: BSplineVolume<f64>,
    /// The grid values after the range map (the fit's targets).
    pub grid: GridData<f64>,
    /// What the construction did.
    pub report: TdfReport,
}

/// What a TDF construction did, for reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TdfReport {
    /// function, layers, fill, porosity, pore_size or wall_thickness.
    pub method: String,
    /// The method's expression in u, v, w (function, porosity and size targets).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub expression: Option<String>,
    /// Parametric grid vertices per axis.
    pub grid: [usize; 3],
    /// Control values per axis.
    pub control: [usize; 3],
    /// Degree of the spline.
    pub degree: usize,
    /// The fitting method.
    pub fit_method: FitMethod,
    /// Iterations and errors of the fit (of the clamped spline, when clamped).
    pub fit: FitReport,
    /// Control values clamped into the valid range.
    pub clamped: usize,
    /// The share of the valid range the middle 90 % of the control values spans, when the
    /// values were mapped onto it (see [`range_use`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub range_use: Option<f64>,
    /// The Laplace solve of the filling method.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub laplace: Option<LaplaceReport>,
    /// Each local modification: grid vertices chosen and the local fit.
    pub modifications: Vec<(usize, FitReport)>,
    /// Seconds.
    pub seconds: f64,
}

/// The grid data of `n` vertices per axis filled by `f(u, v, w, a, b, c)`.
fn fill_grid(
    n: [usize; 3],
    f: impl Fn(f64, f64, f64, usize, usize, usize) -> f64 + Sync,
) -> GridData<f64> {
    use rayon::prelude::*;
    let params = [unit_grid(n[0]), unit_grid(n[1]), unit_grid(n[2])];
    let mut values = vec![0.0; n[0] * n[1] * n[2]];
    values
        .par_chunks_mut(n[1] * n[2])
        .enumerate()
        .for_each(|(a, plane)| {
            for b in 0..n[1] {
                for c in 0..n[2] {
                    plane[b * n[2] + c] = f(params[0][a], params[1][b], params[2][c], a, b, c);
                }
            }
        });
    GridData { params, values }
}

/// The (u, v, w) of the first grid vertex a target could not reach (its value NaN).
fn first_unreachable(g: &GridData<f64>) -> Option<[f64; 3]> {
    let i = g.values.iter().position(|x| x.is_nan())?;
    let [_, nb, nc] = g.dims();
    Some([
        g.params[0][i / (nb * nc)],
        g.params[1][i / nc % nb],
        g.params[2][i % nc],
    ])
}

/// The grid of thresholds (or sheet thicknesses) whose unit cells have the porosity `e`
/// gives at each vertex, by `table`; an unreachable porosity is refused in `field`, naming
/// where, what `reach`es it and the reachable range, then `hint`.
pub(super) fn porosity_grid(
    n: [usize; 3],
    e: &Expr,
    table: &InverseTable,
    field: &'static str,
    reach: &str,
    hint: &str,
) -> Result<GridData<f64>> {
    let g = fill_grid(n, |u, v, w, _, _, _| {
        table.threshold(e.eval(&[u, v, w])).unwrap_or(f64::NAN)
    });
    if let Some(at) = first_unreachable(&g) {
        let (a, b) = table.range();
        return Err(TdfError::value(
            field,
            format!(
                "porosity {} at u,v,w = {at:?} is outside what {reach} ({a:.3} to {b:.3}){hint}",
                e.eval(&at)
            ),
        ));
    }
    Ok(g)
}

/// The grid of size-curve parameters (thresholds, or a sheet's thicknesses) that give the
/// size in mm `e` gives at each vertex, at cells of `cell_mm`; an unreachable size is refused
/// in `field`, naming where, `who` misses it and the reachable range.
pub(super) fn size_grid(
    n: [usize; 3],
    e: &Expr,
    curve: &SizeCurve,
    quantity: SizeQuantity,
    cell_mm: f64,
    field: &'static str,
    who: &str,
) -> Result<GridData<f64>> {
    let inverse = curve.inverse(quantity);
    let g = fill_grid(n, |u, v, w, _, _, _| {
        inverse
            .parameter(e.eval(&[u, v, w]) / cell_mm)
            .unwrap_or(f64::NAN)
    });
    if let Some(at) = first_unreachable(&g) {
        let (a, b) = curve.reach(quantity);
        return Err(TdfError::value(
            field,
            format!(
                "{} {} mm at u,v,w = {at:?} is outside what {who} reaches with {cell_mm:.3} mm cells ({:.3} to {:.3} mm): change the cell size or the target",
                quantity.words(),
                e.eval(&at),
                a * cell_mm,
                b * cell_mm
            ),
        ));
    }
    Ok(g)
}

impl TdfBuild {
    /// The fitted spline as a threshold.
    pub fn into_threshold(self) -> Threshold {
        Threshold::Spline(self.spline)
    }
}

impl TdfSpec {
    /// The grid values by the chosen method (before the range map).
    pub fn grid_values(
        &self,
        tbss: &Tbss,
        tpms: TpmsKind,
        structure: Structure,
    ) -> Result<(GridData<f64>, Option<LaplaceReport>)> {
        let n = self.grid;
        if n.iter().any(|&x| !(2..=1000).contains(&x)) {
            return Err(TdfError::value(
                "tdf.grid",
                format!("{n:?}: 2 to 1000 vertices per axis"),
            ));
        }
        match &self.method {
            TdfMethod::Porosity(f) => {
                let e = Expr::parse(f, &["u", "v", "w"]).map_err(TdfError::expr("tdf.porosity"))?;
                let table = PorosityCurve::new(tpms, CURVE_SAMPLES).inverse_table(structure);
                let reach = format!(
                    "{} {} reaches in its valid range",
                    tpms.name(),
                    structure.name()
                );
                let hint = structure.porosity_hint();
                Ok((
                    porosity_grid(n, &e, &table, "tdf.porosity", &reach, hint)?,
                    None,
                ))
            }
            TdfMethod::Size {
                quantity,
                expr,
                cell_mm,
            } => {
                let field = match quantity {
                    SizeQuantity::PoreSize => "tdf.pore_size",
                    SizeQuantity::WallThickness => "tdf.wall_thickness",
                };
                if let Structure::Sheet { .. } = structure {
                    return Err(TdfError::value(
                        field,
                        "a sheet's sizes are set by its thickness: build its thickness field (tdf::build_sheet)",
                    ));
                }
                let e = Expr::parse(expr, &["u", "v", "w"]).map_err(TdfError::expr(field))?;
                let curve = SizeCurve::cached(tpms, structure);
                let who = format!("{} {}", tpms.name(), structure.name());
                let g = size_grid(n, &e, &curve, *quantity, *cell_mm, field, &who)?;
                Ok((g, None))
            }
            TdfMethod::Function(f) => Ok((function_grid(f, n)?, None)),
            // The authors' grid is theirs (101^3), already mapped onto the valid range.
            TdfMethod::FillAuthors => Ok((
                super::authors_fill::authors_grid(tbss, tpms.valid_range(structure)).0,
                None,
            )),
            TdfMethod::Layers(l) => Ok((layers(l, n)?, None)),
            TdfMethod::Fill(kind) => {
                let mut g = fill_grid(n, |_, _, _, _, _, _| 0.0);
                // Boundary vertices: the mean curvature of the faces they lie on.
                let [_, nb, nc] = n;
                let mut sum = vec![0.0; g.values.len()];
                let mut count = vec![0u8; g.values.len()];
                for face in Face::ALL {
                    let others: Vec<usize> = (0..3).filter(|&x| x != face.axis).collect();
                    let (ps, pt) = (&g.params[others[0]], &g.params[others[1]]);
                    let values = tbss.boundary_curvature_grid(face, ps, pt, *kind);
                    let at = if face.high { n[face.axis] - 1 } else { 0 };
                    for (i, _) in ps.iter().enumerate() {
                        for (j, _) in pt.iter().enumerate() {
                            let mut idx = [0usize; 3];
                            idx[face.axis] = at;
                            idx[others[0]] = i;
                            idx[others[1]] = j;
                            let flat = (idx[0] * nb + idx[1]) * nc + idx[2];
                            sum[flat] += values[i * pt.len() + j];
                            count[flat] += 1;
                        }
                    }
                }
                for ((v, s), c) in g.values.iter_mut().zip(&sum).zip(&count) {
                    if *c > 0 {
                        *v = s / *c as f64;
                    }
                }
                let rep = laplace_fill(&mut g.values, n);
                Ok((g, Some(rep)))
            }
        }
    }

    /// Builds the TDF for a TBSS, TPMS type and structure: grid values by the method, the range
    /// map, the fit, then the local modifications. When the values are mapped onto the valid
    /// range (the default), control values the fit pushed outside it are clamped back, so the
    /// TDF stays valid everywhere; the reported errors are those of the clamped spline.
    pub fn build(&self, tbss: &Tbss, tpms: TpmsKind, structure: Structure) -> Result<TdfBuild> {
        let start = Instant::now();
        let valid = tpms.valid_range(structure);
        if let TdfMethod::FillAuthors = self.method {
            return self.build_authors(tbss, valid, start);
        }
        let (grid, laplace) = self.grid_values(tbss, tpms, structure)?;
        if let (Structure::Sheet { thickness }, true) = (structure, valid.0 > valid.1) {
            return Err(TdfError::value(
                "sheet_thickness",
                format!(
                    "a {thickness} sheet of {} has no valid threshold: both its surfaces must lie in [{}, {}], so it is at most {} thick",
                    tpms.name(),
                    valid.0 - thickness,
                    valid.1,
                    tpms.max_sheet_thickness()
                ),
            ));
        }
        // A porosity or size target's grid values are already the thresholds that give it:
        // they are clamped into the valid range, not stretched onto it.
        let thresholds = self.method.gives_thresholds();
        let (map_to, clamp_to) = match self.range {
            RangeMap::Valid if thresholds => (None, Some(valid)),
            RangeMap::Valid => (Some(valid), Some(valid)),
            RangeMap::Onto(r) => (Some((r[0], r[1])), None),
            RangeMap::Raw => (None, None),
        };
        self.fit_grid(grid, laplace, map_to, clamp_to, start)
    }

    /// The authors' filling ([`super::authors_fill`]) on `control[0]`^3 cubic controls: their
    /// grid, map and fit, whatever this spec's grid and fit say.
    fn build_authors(&self, tbss: &Tbss, valid: (f64, f64), start: Instant) -> Result<TdfBuild> {
        let c = self.control[0];
        if self.control.iter().any(|&x| x != c) || c < 4 {
            return Err(TdfError::value(
                "tdf.control",
                format!("{:?}: the authors' filling takes one count of 4 or more for all axes (theirs is 20)", self.control),
            ));
        }
        let a = super::authors_fill(tbss, valid, c)?;
        let report = TdfReport {
            method: self.method.name().into(),
            expression: None,
            grid: a.grid.dims(),
            control: a.spline.dims(),
            degree: 3,
            fit_method: FitMethod::Lspia,
            fit: a.fit,
            clamped: 0,
            range_use: Some(range_use(a.spline.control(), valid.0, valid.1)),
            laplace: None,
            modifications: Vec::new(),
            seconds: start.elapsed().as_secs_f64(),
        };
        Ok(TdfBuild {
            spline: a.spline,
            grid: a.grid,
            report,
        })
    }

    /// Maps the grid values linearly onto `map_to`, fits, clamps the control values into
    /// `clamp_to`, and applies the edits.
    pub(super) fn fit_grid(
        &self,
        mut grid: GridData<f64>,
        laplace: Option<LaplaceReport>,
        map_to: Option<(f64, f64)>,
        clamp_to: Option<(f64, f64)>,
        start: Instant,
    ) -> Result<TdfBuild> {
        if let Some(i) = grid.values.iter().position(|v| !v.is_finite()) {
            return Err(TdfError::value(
                "tdf",
                format!("the method gives a non-finite value at grid vertex {i}"),
            ));
        }
        if let Some((lo, hi)) = map_to {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(TdfError::value(
                    "tdf.range",
                    format!("[{lo}, {hi}] is not an increasing pair of numbers"),
                ));
            }
            let first = grid.values.first().copied().unwrap_or(0.0);
            if grid.values.iter().all(|&v| v == first) {
                return Err(TdfError::value(
                    "tdf",
                    format!("the method gives {first} at every grid vertex, and a constant has no range to map onto [{lo}, {hi}]: give the threshold {first} itself (--threshold), or keep the values (--tdf-raw)"),
                ));
            }
            if let TdfMethod::Fill(_) = self.method {
                // Curvature has singular points (balljoint's reaches 1e10): a min-max map puts
                // nearly every value at one end. The tails are clipped instead.
                map_range_clipped(&mut grid.values, lo, hi, FILL_TAIL);
            } else {
                map_range(&mut grid.values, lo, hi);
            }
        }
        let degree = self.degree;
        let mut bases = Vec::new();
        for (axis, &c) in self.control.iter().enumerate() {
            if c <= degree || c > grid.params[axis].len() {
                return Err(TdfError::value(
                    "tdf.control",
                    format!("{c} control values along axis {axis}: need more than the degree ({degree}) and at most the grid size ({})", grid.params[axis].len()),
                ));
            }
            bases.push(
                KnotVector::clamped_uniform(degree, c).map_err(|source| TdfError::Fit {
                    field: "tdf.degree",
                    source,
                })?,
            );
        }
        let bases: [KnotVector; 3] = bases.try_into().expect("three bases");
        let options = self.fit_options;
        let fit_error = |source| TdfError::Fit {
            field: "tdf",
            source,
        };
        // Within bounds, the default fit solves the bounded least-squares problem (projected
        // LSPIA from the clamped free fit) instead of clipping the free fit.
        let mut bounded = None;
        let (mut spline, fit) = match (self.fit, clamp_to) {
            (FitMethod::LspiaCg, Some(b)) => {
                let (s, f, outside) = lspia_bounded(
                    bases,
                    &grid,
                    b,
                    FitOptions {
                        max_iterations: options.max_iterations.max(BOUNDED_ITERATIONS),
                        ..options
                    },
                )
                .map_err(fit_error)?;
                bounded = Some(outside);
                (s, f)
            }
            (FitMethod::Lspia, _) => lspia(bases, &grid, options).map_err(fit_error)?,
            (FitMethod::LspiaCg, None) => lspia_cg(bases, &grid, options).map_err(fit_error)?,
            (FitMethod::Direct, _) => least_squares(bases, &grid).map_err(fit_error)?,
        };
        // A least-squares fit overshoots near kinks of the data; clamping the control values
        // keeps the spline inside the valid range (a B-spline lies in its control values' hull).
        let mut clamped = bounded.unwrap_or(0);
        if let (Some((lo, hi)), None) = (clamp_to, bounded) {
            for c in spline.control_mut() {
                if *c < lo || *c > hi {
                    *c = c.clamp(lo, hi);
                    clamped += 1;
                }
            }
        }
        let fit = if clamped > 0 {
            let (rms, max) = grid_residual(&spline, &grid);
            FitReport {
                rms_error: rms,
                max_error: max,
                ..fit
            }
        } else {
            fit
        };
        let mut modifications = Vec::new();
        for m in &self.modify {
            let accelerate = self.fit != FitMethod::Lspia;
            modifications.push(modify(&mut spline, &grid.params, m, options, accelerate)?);
        }
        let report = TdfReport {
            method: self.method.name().into(),
            expression: match &self.method {
                TdfMethod::Function(e) | TdfMethod::Porosity(e) => Some(e.clone()),
                TdfMethod::Size { expr, .. } => Some(format!("{expr} mm")),
                _ => None,
            },
            grid: grid.dims(),
            control: spline.dims(),
            degree,
            fit_method: self.fit,
            fit,
            clamped,
            range_use: clamp_to.map(|(lo, hi)| range_use(spline.control(), lo, hi)),
            laplace,
            modifications,
            seconds: start.elapsed().as_secs_f64(),
        };
        Ok(TdfBuild {
            spline,
            grid,
            report,
        })
    }
}

impl Threshold {
    /// This threshold as a B-spline, as a TDF file needs: a spline as it is, a constant as a
    /// 20^3 cubic spline with every control value equal (exact), an expression fitted by the
    /// function method with the default settings and no range map (the report says how well).
    pub fn to_spline(&self) -> Result<(BSplineVolume<f64>, Option<TdfReport>)> {
        match self {
            Threshold::Spline(s) => Ok((s.clone(), None)),
            Threshold::Constant(c) => {
                let b = KnotVector::clamped_uniform(3, 20).expect("valid knots");
                let s = BSplineVolume::new([b.clone(), b.clone(), b], vec![*c; 8000]).map_err(
                    |source| TdfError::Fit {
                        field: "threshold",
                        source,
                    },
                )?;
                Ok((s, None))
            }
            Threshold::Expr(e) => {
                let start = Instant::now();
                let spec = TdfSpec {
                    range: RangeMap::Raw,
                    ..TdfSpec::new(TdfMethod::Function(e.text().to_string()))
                };
                let grid = function_grid(e.text(), spec.grid)?;
                let b = spec.fit_grid(grid, None, None, None, start)?;
                Ok((b.spline, Some(b.report)))
            }
        }
    }
}

fn function_grid(f: &str, n: [usize; 3]) -> Result<GridData<f64>> {
    let e = Expr::parse(f, &["u", "v", "w"]).map_err(TdfError::expr("tdf.function"))?;
    Ok(fill_grid(n, |u, v, w, _, _, _| e.eval(&[u, v, w])))
}

/// Iterations the bounded fit may take at least (projected LSPIA converges slowly near the
/// bounds).
pub const BOUNDED_ITERATIONS: usize = 2000;

/// The fraction of the filling method's values clipped at each end of the range map.
pub const FILL_TAIL: f64 = 0.05;

/// Maps values linearly so that their `tail` quantile goes to `lo` and their 1 - `tail`
/// quantile to `hi`, clipping the values beyond (a robust min-max map: outliers do not
/// squeeze the rest into one end). Falls back to [`map_range`] when those quantiles are
/// equal.
pub fn map_range_clipped(values: &mut [f64], lo: f64, hi: f64, tail: f64) {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let q = |f: f64| sorted[((sorted.len() - 1) as f64 * f).round() as usize];
    let (a, b) = (q(tail), q(1.0 - tail));
    if b.partial_cmp(&a) != Some(std::cmp::Ordering::Greater) {
        map_range(values, lo, hi);
        return;
    }
    let s = (hi - lo) / (b - a);
    for v in values.iter_mut() {
        *v = lo + (v.clamp(a, b) - a) * s;
    }
}

/// The share of the range [`lo`, `hi`] that the middle 90 % of `values` spans (1: spread
/// over all of it; 0: all in one place).
pub fn range_use(values: &[f64], lo: f64, hi: f64) -> f64 {
    if values.is_empty() || hi <= lo {
        return 0.0;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let q = |f: f64| sorted[((sorted.len() - 1) as f64 * f).round() as usize];
    ((q(0.95) - q(0.05)) / (hi - lo)).clamp(0.0, 1.0)
}

/// Maps values linearly so that their minimum goes to `lo` and their maximum to `hi`
/// (a constant field goes to the middle of the range).
pub fn map_range(values: &mut [f64], lo: f64, hi: f64) {
    let (min, max) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    if max > min {
        let s = (hi - lo) / (max - min);
        for v in values.iter_mut() {
            *v = if *v == max { hi } else { lo + (*v - min) * s };
        }
    } else {
        values.iter_mut().for_each(|v| *v = 0.5 * (lo + hi));
    }
}

fn layers(l: &LayerSpec, n: [usize; 3]) -> Result<GridData<f64>> {
    let index: Box<dyn Fn(usize, usize, usize) -> usize + Sync> = match &l.index {
        LayerIndex::Axis(axis) => {
            let axis = *axis;
            Box::new(move |a, b, c| [a, b, c][axis])
        }
        LayerIndex::Faces(faces) => {
            let chosen = faces.clone();
            Box::new(move |a, b, c| {
                let idx = [a, b, c];
                chosen
                    .iter()
                    .map(|f| {
                        if f.high {
                            n[f.axis] - 1 - idx[f.axis]
                        } else {
                            idx[f.axis]
                        }
                    })
                    .min()
                    .unwrap_or(0)
            })
        }
    };
    let count = {
        let mut m = 0;
        for a in [0, n[0] - 1, n[0] / 2] {
            for b in [0, n[1] - 1, n[1] / 2] {
                for c in [0, n[2] - 1, n[2] / 2] {
                    m = m.max(index(a, b, c));
                }
            }
        }
        m + 1
    };
    let value: Box<dyn Fn(usize) -> f64 + Sync> = match &l.values {
        LayerValues::List(v) if !v.is_empty() => {
            let v = v.clone();
            Box::new(move |i| v[i.min(v.len() - 1)])
        }
        LayerValues::List(_) => {
            return Err(TdfError::value(
                "tdf.layers.values",
                "give at least one value",
            ))
        }
        LayerValues::Expr(e) => {
            let e = Expr::parse(e, &["i", "n"]).map_err(TdfError::expr("tdf.layers.expr"))?;
            Box::new(move |i| e.eval(&[i as f64, count as f64]))
        }
    };
    Ok(fill_grid(n, |_, _, _, a, b, c| value(index(a, b, c))))
}

/// Applies one local modification to a fitted spline; returns (vertices chosen, fit report).
/// With `accelerate`, local LSPIA runs with conjugate-gradient acceleration (the default fit).
pub fn modify(
    spline: &mut BSplineVolume<f64>,
    params: &[Vec<f64>; 3],
    m: &Modification,
    options: FitOptions,
    accelerate: bool,
) -> Result<(usize, FitReport)> {
    let inside: Box<dyn Fn(f64, f64, f64) -> bool> = match &m.region {
        Region::Box(b) => {
            let b = *b;
            Box::new(move |u, v, w| {
                b[0] <= u && u <= b[1] && b[2] <= v && v <= b[3] && b[4] <= w && w <= b[5]
            })
        }
        Region::Condition(r) => {
            let c = Condition::parse(r, &["u", "v", "w"])
                .map_err(TdfError::expr("tdf.modify.region"))?;
            Box::new(move |u, v, w| c.eval(&[u, v, w]))
        }
    };
    let value: Box<dyn Fn(f64, f64, f64, f64) -> f64> = match &m.value {
        NumOrExpr::Num(x) => {
            let x = *x;
            Box::new(move |_, _, _, _| x)
        }
        NumOrExpr::Expr(s) => {
            let e = Expr::parse(s, &["u", "v", "w", "c"])
                .map_err(TdfError::expr("tdf.modify.value"))?;
            Box::new(move |u, v, w, c| e.eval(&[u, v, w, c]))
        }
    };
    let mut points = Vec::new();
    let mut targets = Vec::new();
    for &u in &params[0] {
        for &v in &params[1] {
            for &w in &params[2] {
                if inside(u, v, w) {
                    points.push([u, v, w]);
                    targets.push(value(u, v, w, spline.eval(u, v, w)));
                }
            }
        }
    }
    if points.is_empty() {
        return Err(TdfError::value(
            "tdf.modify",
            "the region holds no grid vertex",
        ));
    }
    let fit = if accelerate {
        lspia_local_cg
    } else {
        lspia_local
    };
    let rep = fit(spline, &points, &targets, options).map_err(|source| TdfError::Fit {
        field: "tdf.modify",
        source,
    })?;
    Ok((points.len(), rep))
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::tbss::builtin;
    use crate::tbss::curvature::CurvatureKind;

    #[test]
    fn range_map_hits_both_ends() {
        let mut v = vec![3.0, -1.0, 0.5, 2.0];
        map_range(&mut v, -0.8, 0.8);
        assert_eq!(v[1], -0.8);
        assert_eq!(v[0], 0.8);
        assert!((v[2] - (-0.8 + 1.5 / 4.0 * 1.6)).abs() < 1e-15);
    }

    #[test]
    fn layer_methods_give_documented_values() {
        let l = LayerSpec {
            index: LayerIndex::Axis(2),
            values: LayerValues::Expr("0.1*i - n".into()),
        };
        let g = layers(&l, [4, 5, 6]).unwrap();
        // Vertex (a, b, c) = (1, 2, 3): w-layer 3 of 6.
        assert!((g.values[(5 + 2) * 6 + 3] - (0.3 - 6.0)).abs() < 1e-12);
        let l = LayerSpec {
            index: LayerIndex::Faces(vec![Face::ALL[0], Face::ALL[5]]),
            values: LayerValues::List(vec![1.0, 2.0, 3.0]),
        };
        let g = layers(&l, [7, 7, 7]).unwrap();
        let at = |a: usize, b: usize, c: usize| g.values[(a * 7 + b) * 7 + c];
        assert_eq!(at(0, 3, 3), 1.0); // on u0
        assert_eq!(at(3, 3, 6), 1.0); // on w1
        assert_eq!(at(1, 3, 3), 2.0); // one step from u0
        assert_eq!(at(3, 3, 3), 3.0); // three steps: last value repeats
    }

    #[test]
    fn function_method_and_fit() {
        let spec = TdfSpec::new(TdfMethod::Function("abs(u-v) + abs(v-w) + abs(u-w)".into()));
        let t = builtin("unit-cube").unwrap();
        let b = spec.build(&t, TpmsKind::P, Structure::Pore).unwrap();
        // The function ranges over [0, 2]; mapped onto P's [-0.8, 0.8].
        let g = &b.grid;
        assert_eq!(g.values[0], -0.8);
        let max = g.values.iter().cloned().fold(f64::MIN, f64::max);
        assert_eq!(max, 0.8);
        assert!(b.report.fit.rms_error < 0.02, "{:?}", b.report.fit);
    }

    #[test]
    fn an_expression_threshold_becomes_a_close_spline() {
        let t = Threshold::parse("0.3*u - 0.2*v*w").unwrap();
        let (s, rep) = t.to_spline().unwrap();
        let rep = rep.unwrap();
        // A polynomial of degree <= 3 per axis: the cubic fit is exact to the solver's floor.
        assert!(rep.fit.max_error < 1e-8, "{rep:?}");
        assert!((s.eval(0.3, 0.6, 0.9) - (0.09 - 0.108)).abs() < 1e-8);
        let (c, rep) = Threshold::Constant(0.25).to_spline().unwrap();
        assert!(rep.is_none() && c.control().iter().all(|&x| x == 0.25));
    }

    #[test]
    fn fill_from_tube_curvature() {
        let spec = TdfSpec {
            grid: [20; 3],
            control: [8; 3],
            range: RangeMap::Raw,
            ..TdfSpec::new(TdfMethod::Fill(CurvatureKind::Mean))
        };
        let t = builtin("tube").unwrap();
        let (g, rep) = spec.grid_values(&t, TpmsKind::P, Structure::Pore).unwrap();
        assert!(rep.unwrap().relative_residual <= super::super::fill::LAPLACE_TOLERANCE);
        // Inner cylinder H = -1/20 at u=0 (away from edges), outer 1/40 at u=1.
        let at = |a: usize, b: usize, c: usize| g.values[(a * 20 + b) * 20 + c];
        assert!((at(0, 10, 10) + 0.05).abs() < 1e-4);
        assert!((at(19, 10, 10) - 0.025).abs() < 1e-4);
        // Inside: between them.
        assert!(at(10, 10, 10) > -0.05 && at(10, 10, 10) < 0.025);
    }

    #[test]
    fn the_paper_fig17_fit_stays_in_range_by_a_bounded_fit_not_by_clipping() {
        // Fig. 17's function on a 50^3 grid, mapped onto P pore's [-0.8, 0.8], fitted to 20^3
        // cubic controls. Clipping the free fit gives rms 0.0049; the bounded optimum 0.0030.
        let spec = TdfSpec::new(TdfMethod::Function("abs(u-v) + abs(v-w) + abs(u-w)".into()));
        let t = builtin("unit-cube").unwrap();
        let b = spec.build(&t, TpmsKind::P, Structure::Pore).unwrap();
        assert!(b
            .spline
            .control()
            .iter()
            .all(|&c| (-0.8..=0.8).contains(&c)));
        assert!(b.report.clamped > 0);
        let rms = b.report.fit.rms_error;
        let bases = b.spline.bases().clone();
        let (mut free, _) = lspia_cg(bases, &b.grid, spec.fit_options).unwrap();
        free.control_mut()
            .iter_mut()
            .for_each(|c| *c = c.clamp(-0.8, 0.8));
        let (clipped, _) = grid_residual(&free, &b.grid);
        assert!(
            rms < 0.0032 && clipped > 0.0045,
            "bounded {rms}, clipped {clipped}"
        );
        // Plain LSPIA runs to its tolerance, not to a fixed count (measured: 703 iterations).
        let plain = TdfSpec {
            fit: FitMethod::Lspia,
            ..spec
        }
        .build(&t, TpmsKind::P, Structure::Pore)
        .unwrap();
        assert!(plain.report.fit.converged, "{:?}", plain.report.fit);
        assert!(plain.report.fit.iterations > 200, "{:?}", plain.report.fit);
    }

    #[test]
    fn a_clipped_map_spreads_the_bulk_over_the_range_despite_an_outlier() {
        // 99 values in 0..1 and one of 1e10 (a curvature singularity).
        let mut v: Vec<f64> = (0..99).map(|i| i as f64 / 98.0).collect();
        v.push(1e10);
        let mut plain = v.clone();
        map_range(&mut plain, -0.8, 0.8);
        assert!(range_use(&plain, -0.8, 0.8) < 1e-6);
        map_range_clipped(&mut v, -0.8, 0.8, 0.05);
        assert!(range_use(&v, -0.8, 0.8) > 0.95, "{v:?}");
        assert_eq!(v[99], 0.8);
        assert_eq!(v[0], -0.8);
        // Linear in between.
        let (a, b) = (v[30], v[60]);
        assert!(((b - a) - 2.0 * (v[45] - a)).abs() < 1e-12);
    }

    #[test]
    fn prescribed_porosity_gives_the_thresholds_of_the_curve() {
        let spec = TdfSpec {
            grid: [10; 3],
            control: [6; 3],
            ..TdfSpec::new(TdfMethod::Porosity("0.4 + 0.3*u".into()))
        };
        let t = builtin("unit-cube").unwrap();
        let (g, _) = spec.grid_values(&t, TpmsKind::G, Structure::Pore).unwrap();
        let curve = PorosityCurve::new(TpmsKind::G, CURVE_SAMPLES);
        for (a, &u) in g.params[0].iter().enumerate() {
            let c = g.values[a * 100];
            assert!((curve.porosity(Structure::Pore, c) - (0.4 + 0.3 * u)).abs() < 2e-3);
        }
        let bad = TdfSpec {
            method: TdfMethod::Porosity("0.99".into()),
            ..spec
        };
        assert!(bad.build(&t, TpmsKind::G, Structure::Pore).is_err());
    }

    #[test]
    fn local_modification_moves_only_the_support() {
        let spec = TdfSpec::new(TdfMethod::Function("u + v*w".into()));
        let t = builtin("unit-cube").unwrap();
        let b = spec.build(&t, TpmsKind::G, Structure::Pore).unwrap();
        let before = b.spline;
        let mut after = before.clone();
        let m = Modification {
            region: Region::Box([0.0, 0.2, 0.0, 0.2, 0.0, 0.2]),
            value: NumOrExpr::Num(0.7),
        };
        let (count, rep) = modify(
            &mut after,
            &b.grid.params,
            &m,
            FitOptions {
                tolerance: 1e-10,
                max_iterations: 2000,
            },
            true,
        )
        .unwrap();
        assert_eq!(count, 10 * 10 * 10); // i/49 <= 0.2 for i = 0..=9
        assert!(rep.max_error < 0.05, "{rep:?}");
        // 20 cubic functions on 17 spans: u <= 0.2 touches spans 0..=3, functions 0..=6.
        let [_, nv, nw] = before.dims();
        let mut moved = 0;
        for (idx, (a, c)) in before.control().iter().zip(after.control()).enumerate() {
            let (i, j, k) = (idx / (nv * nw), idx / nw % nv, idx % nw);
            if i > 6 || j > 6 || k > 6 {
                assert_eq!(a.to_bits(), c.to_bits(), "control ({i},{j},{k}) moved");
            } else if a != c {
                moved += 1;
            }
        }
        assert!(moved > 0);
        assert!((after.eval(0.1, 0.1, 0.1) - 0.7).abs() < 0.05);
    }
}
