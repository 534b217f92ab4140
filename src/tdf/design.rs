//! Designing the TDF (SPEC.md, "Building the TDF"): values on a parametric grid by one of the
//! paper's three methods (filling, layer, prescribed function), mapped onto the valid range,
//! fitted by LSPIA to a trivariate B-spline, and edited locally.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::fill::{laplace_fill, LaplaceReport};
use super::Threshold;
use crate::bspline::{
    least_squares, lspia, lspia_cg, lspia_local, lspia_local_cg, BSplineVolume, FitOptions,
    FitReport, GridData, KnotVector,
};
use crate::expr::{Condition, Expr};
use crate::io::design_file::{DesignError, NumOrExpr, PerAxis};
use crate::tbss::curvature::{CurvatureKind, Face};
use crate::tbss::{unit_grid, Tbss};
use crate::tpms::{PorosityCurve, Structure, TpmsKind, CURVE_SAMPLES};

/// Layers: by one parametric coordinate, or "onion" layers by grid distance from faces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerSpec {
    /// Layers of constant u, v or w (one layer per grid plane).
    pub axis: Option<String>,
    /// Onion layers: distance in grid steps from the nearest of these faces
    /// (`u0`, `u1`, `v0`, `v1`, `w0`, `w1`; `all` for all six).
    pub faces: Option<Vec<String>>,
    /// One value per layer, innermost index first; the last value repeats for further layers.
    pub values: Option<Vec<f64>>,
    /// Or an expression in `i` (layer index from 0) and `n` (number of layers).
    pub expr: Option<String>,
}

/// A local modification: grid vertices in a region get new values, and local LSPIA moves only
/// the control values whose support holds them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Modification {
    /// A box in parameter space: [u0, u1, v0, v1, w0, w1].
    #[serde(rename = "box")]
    pub region_box: Option<[f64; 6]>,
    /// Or a condition in u, v, w, e.g. `(u-0.5)^2 + (v-0.5)^2 < 0.04 && w > 0.5`.
    pub region: Option<String>,
    /// The new threshold at the chosen vertices: a number or an expression in u, v, w and c
    /// (the current value). Thresholds are taken as given (no range map).
    pub value: NumOrExpr,
}

/// The default fitting method of a TDF.
pub const DEFAULT_FIT: &str = "lspia-cg";

/// How to build a B-spline TDF.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TdfSpec {
    /// Prescribed function: an expression in u, v, w.
    pub function: Option<String>,
    /// Layer method.
    pub layers: Option<LayerSpec>,
    /// Prescribed porosity: an expression in u, v, w of the unit-cell porosity wanted there;
    /// the grid values are the thresholds that give it (from the type's porosity curve), used
    /// as they are (no range map).
    pub porosity: Option<String>,
    /// Filling method: mean or gauss curvature of the TBSS's boundary surfaces.
    pub fill: Option<CurvatureKind>,
    /// Parametric grid vertices per axis (default 50).
    pub grid: Option<PerAxis<usize>>,
    /// Map the grid values linearly onto this range (default: the valid range of the TPMS
    /// type and structure). `raw = true` keeps the values as thresholds.
    pub range: Option<[f64; 2]>,
    /// Keep the grid values as they are (no range map).
    pub raw: Option<bool>,
    /// Control values per axis of the fitted spline (default 20).
    pub control: Option<PerAxis<usize>>,
    /// Degree of the fitted spline (default 3).
    pub degree: Option<usize>,
    /// LSPIA stops when the RMS error changes by less than this fraction (default 1e-5).
    pub tolerance: Option<f64>,
    /// LSPIA iteration cap (default 200).
    pub max_iterations: Option<usize>,
    /// `lspia-cg` (default: LSPIA's weights as the preconditioner of conjugate gradients, same
    /// limit, far fewer iterations), `lspia` (the paper's plain iteration) or `direct`
    /// (separable least squares, exact).
    pub fit: Option<String>,
    /// Local modifications, applied in order after the fit.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub modify: Vec<Modification>,
}

/// A built TDF with its history.
#[derive(Debug, Clone)]
pub struct TdfBuild {
    /// The fitted spline as a threshold.
    pub threshold: Threshold,
    /// The grid values after the range map (the fit's targets).
    pub grid: GridData<f64>,
    /// The fit.
    pub fit: FitReport,
    /// The Laplace solve, for the filling method.
    pub laplace: Option<LaplaceReport>,
    /// Control values clamped into the valid range after the fit (see [`TdfSpec::build`]).
    pub clamped: usize,
    /// Local modification reports, one per modification.
    pub modifications: Vec<(usize, FitReport)>,
    /// Wall-clock seconds for the whole construction.
    pub seconds: f64,
    /// The summary for reports.
    pub report: TdfReport,
}

/// What a TDF construction did, for reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TdfReport {
    /// function, layers, fill or porosity.
    pub method: String,
    /// Parametric grid vertices per axis.
    pub grid: [usize; 3],
    /// Control values per axis.
    pub control: [usize; 3],
    /// Degree of the spline.
    pub degree: usize,
    /// lspia-cg, lspia or direct.
    pub fit_method: String,
    /// Iterations and errors of the fit (of the clamped spline, when clamped).
    pub fit: FitReport,
    /// Control values clamped into the valid range.
    pub clamped: usize,
    /// The Laplace solve of the filling method.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub laplace: Option<LaplaceReport>,
    /// Each local modification: grid vertices chosen and the local fit.
    pub modifications: Vec<(usize, FitReport)>,
    /// Seconds.
    pub seconds: f64,
}

fn value_err(field: &'static str, message: impl Into<String>) -> DesignError {
    DesignError::Value {
        field,
        message: message.into(),
    }
}

fn expr_err(field: &'static str) -> impl Fn(crate::expr::ExprError) -> DesignError {
    move |e| DesignError::Expr { field, error: e }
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

impl TdfSpec {
    /// The parametric grid size.
    pub fn grid_size(&self) -> [usize; 3] {
        self.grid.as_ref().map(|g| g.get()).unwrap_or([50; 3])
    }

    /// The grid values by the chosen method (before the range map).
    pub fn grid_values(
        &self,
        tbss: &Tbss,
        tpms: TpmsKind,
        structure: Structure,
    ) -> Result<(GridData<f64>, Option<LaplaceReport>), DesignError> {
        let n = self.grid_size();
        if n.iter().any(|&x| !(2..=1000).contains(&x)) {
            return Err(value_err(
                "tdf.grid",
                format!("{n:?}: 2 to 1000 vertices per axis"),
            ));
        }
        let methods = [
            self.function.is_some(),
            self.layers.is_some(),
            self.fill.is_some(),
            self.porosity.is_some(),
        ];
        if methods.iter().filter(|&&m| m).count() != 1 {
            return Err(value_err(
                "tdf",
                "give exactly one of function, layers, fill, porosity",
            ));
        }
        if let Some(f) = &self.porosity {
            let e = Expr::parse(f, &["u", "v", "w"]).map_err(expr_err("tdf.porosity"))?;
            let table = PorosityCurve::new(tpms, CURVE_SAMPLES).inverse_table(structure);
            let g = fill_grid(n, |u, v, w, _, _, _| {
                table.threshold(e.eval(&[u, v, w])).unwrap_or(f64::NAN)
            });
            if let Some(i) = g.values.iter().position(|x| x.is_nan()) {
                let (a, b) = table.range();
                let [_, nb, nc] = n;
                let at = [
                    g.params[0][i / (nb * nc)],
                    g.params[1][i / nc % nb],
                    g.params[2][i % nc],
                ];
                return Err(value_err(
                    "tdf.porosity",
                    format!(
                        "porosity {} at u,v,w = {at:?} is outside what {} {} reaches in its valid range ({a:.3} to {b:.3}){}",
                        e.eval(&at),
                        tpms.name(),
                        structure.name(),
                        crate::io::design_file::sheet_hint(structure)
                    ),
                ));
            }
            return Ok((g, None));
        }
        if let Some(f) = &self.function {
            let e = Expr::parse(f, &["u", "v", "w"]).map_err(expr_err("tdf.function"))?;
            let g = fill_grid(n, |u, v, w, _, _, _| e.eval(&[u, v, w]));
            return Ok((g, None));
        }
        if let Some(l) = &self.layers {
            return Ok((layers(l, n)?, None));
        }
        let kind = self.fill.expect("one method");
        let mut g = fill_grid(n, |_, _, _, _, _, _| 0.0);
        // Boundary vertices: the mean curvature of the faces they lie on.
        let [_, nb, nc] = n;
        let mut sum = vec![0.0; g.values.len()];
        let mut count = vec![0u8; g.values.len()];
        for face in Face::ALL {
            let others: Vec<usize> = (0..3).filter(|&x| x != face.axis).collect();
            let (ps, pt) = (&g.params[others[0]], &g.params[others[1]]);
            let values = tbss.boundary_curvature_grid(face, ps, pt, kind);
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

    /// Builds the TDF for a TBSS, TPMS type and structure: grid values by the method, the range
    /// map, the fit, then the local modifications. When the values are mapped onto the valid
    /// range (the default), control values the fit pushed outside it are clamped back, so the
    /// TDF stays valid everywhere; the reported errors are those of the clamped spline.
    pub fn build(
        &self,
        tbss: &Tbss,
        tpms: TpmsKind,
        structure: Structure,
    ) -> Result<TdfBuild, DesignError> {
        let start = Instant::now();
        let (mut grid, laplace) = self.grid_values(tbss, tpms, structure)?;
        if let Some(i) = grid.values.iter().position(|v| !v.is_finite()) {
            return Err(value_err(
                "tdf",
                format!("the method gives a non-finite value at grid vertex {i}"),
            ));
        }
        // Mapped onto the valid range, the fit is clamped into it too (below).
        let clamp_to = (!self.raw.unwrap_or(false) && self.range.is_none())
            .then(|| tpms.valid_range(structure));
        if !self.raw.unwrap_or(false) {
            let (lo, hi) = match self.range {
                Some(r) => (r[0], r[1]),
                None => tpms.valid_range(structure),
            };
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(value_err(
                    "tdf.range",
                    format!("[{lo}, {hi}] is not an increasing pair of numbers"),
                ));
            }
            map_range(&mut grid.values, lo, hi);
        }
        let degree = self.degree.unwrap_or(3);
        let control = self.control.as_ref().map(|c| c.get()).unwrap_or([20; 3]);
        let mut bases = Vec::new();
        for (axis, &c) in control.iter().enumerate() {
            if c <= degree || c > grid.params[axis].len() {
                return Err(value_err(
                    "tdf.control",
                    format!("{c} control values along axis {axis}: need more than the degree ({degree}) and at most the grid size ({})", grid.params[axis].len()),
                ));
            }
            bases.push(
                KnotVector::clamped_uniform(degree, c)
                    .map_err(|e| value_err("tdf.degree", e.to_string()))?,
            );
        }
        let bases: [KnotVector; 3] = bases.try_into().expect("three bases");
        let options = FitOptions {
            tolerance: self.tolerance.unwrap_or(1e-5),
            max_iterations: self.max_iterations.unwrap_or(200),
        };
        let (mut spline, fit) = match self.fit.as_deref().unwrap_or(DEFAULT_FIT) {
            "lspia" => lspia(bases, &grid, options),
            "lspia-cg" => lspia_cg(bases, &grid, options),
            "direct" => least_squares(bases, &grid),
            other => {
                return Err(value_err(
                    "tdf.fit",
                    format!("'{other}' is not lspia, lspia-cg or direct"),
                ))
            }
        }
        .map_err(|e| value_err("tdf", e.to_string()))?;
        // A least-squares fit overshoots near kinks of the data; clamping the control values
        // keeps the spline inside the valid range (a B-spline lies in its control values' hull).
        let mut clamped = 0;
        if let Some((lo, hi)) = clamp_to {
            for c in spline.control_mut() {
                if *c < lo || *c > hi {
                    *c = c.clamp(lo, hi);
                    clamped += 1;
                }
            }
        }
        let fit = if clamped > 0 {
            let (rms, max) = crate::bspline::fit::grid_residual(&spline, &grid);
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
            let accelerate = self.fit.as_deref().unwrap_or(DEFAULT_FIT) != "lspia";
            modifications.push(modify(&mut spline, &grid.params, m, options, accelerate)?);
        }
        let method = if self.function.is_some() {
            "function"
        } else if self.layers.is_some() {
            "layers"
        } else if self.fill.is_some() {
            "fill"
        } else {
            "porosity"
        };
        let seconds = start.elapsed().as_secs_f64();
        let report = TdfReport {
            method: method.into(),
            grid: [
                grid.params[0].len(),
                grid.params[1].len(),
                grid.params[2].len(),
            ],
            control: spline.dims(),
            degree,
            fit_method: self.fit.clone().unwrap_or_else(|| DEFAULT_FIT.into()),
            fit,
            clamped,
            laplace,
            modifications: modifications.clone(),
            seconds,
        };
        Ok(TdfBuild {
            threshold: Threshold::Spline(spline),
            grid,
            fit,
            laplace,
            clamped,
            modifications,
            seconds,
            report,
        })
    }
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

fn layers(l: &LayerSpec, n: [usize; 3]) -> Result<GridData<f64>, DesignError> {
    let index: Box<dyn Fn(usize, usize, usize) -> usize + Sync> = match (&l.axis, &l.faces) {
        (Some(a), None) => {
            let axis = match a.as_str() {
                "u" => 0,
                "v" => 1,
                "w" => 2,
                _ => {
                    return Err(value_err(
                        "tdf.layers.axis",
                        format!("'{a}' is not u, v or w"),
                    ))
                }
            };
            Box::new(move |a, b, c| [a, b, c][axis])
        }
        (None, Some(faces)) => {
            let mut chosen = Vec::new();
            for f in faces {
                if f == "all" {
                    chosen.extend((0..3).flat_map(|a| [(a, false), (a, true)]));
                    continue;
                }
                let axis = match f.chars().next() {
                    Some('u') => 0,
                    Some('v') => 1,
                    Some('w') => 2,
                    _ => {
                        return Err(value_err(
                            "tdf.layers.faces",
                            format!("'{f}' is not u0, u1, v0, v1, w0, w1 or all"),
                        ))
                    }
                };
                let high = match &f[1..] {
                    "0" => false,
                    "1" => true,
                    _ => {
                        return Err(value_err(
                            "tdf.layers.faces",
                            format!("'{f}' is not u0, u1, v0, v1, w0, w1 or all"),
                        ))
                    }
                };
                chosen.push((axis, high));
            }
            if chosen.is_empty() {
                return Err(value_err("tdf.layers.faces", "name at least one face"));
            }
            Box::new(move |a, b, c| {
                let idx = [a, b, c];
                chosen
                    .iter()
                    .map(|&(axis, high)| {
                        if high {
                            n[axis] - 1 - idx[axis]
                        } else {
                            idx[axis]
                        }
                    })
                    .min()
                    .unwrap_or(0)
            })
        }
        _ => return Err(value_err("tdf.layers", "give exactly one of axis, faces")),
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
    let value: Box<dyn Fn(usize) -> f64 + Sync> = match (&l.values, &l.expr) {
        (Some(v), None) if !v.is_empty() => {
            let v = v.clone();
            Box::new(move |i| v[i.min(v.len() - 1)])
        }
        (None, Some(e)) => {
            let e = Expr::parse(e, &["i", "n"]).map_err(expr_err("tdf.layers.expr"))?;
            Box::new(move |i| e.eval(&[i as f64, count as f64]))
        }
        _ => {
            return Err(value_err(
                "tdf.layers",
                "give exactly one of values (a non-empty list), expr",
            ))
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
) -> Result<(usize, FitReport), DesignError> {
    let inside: Box<dyn Fn(f64, f64, f64) -> bool> = match (&m.region_box, &m.region) {
        (Some(b), None) => {
            let b = *b;
            Box::new(move |u, v, w| {
                b[0] <= u && u <= b[1] && b[2] <= v && v <= b[3] && b[4] <= w && w <= b[5]
            })
        }
        (None, Some(r)) => {
            let c = Condition::parse(r, &["u", "v", "w"]).map_err(expr_err("tdf.modify.region"))?;
            Box::new(move |u, v, w| c.eval(&[u, v, w]))
        }
        _ => return Err(value_err("tdf.modify", "give exactly one of box, region")),
    };
    let value: Box<dyn Fn(f64, f64, f64, f64) -> f64> = match &m.value {
        NumOrExpr::Num(x) => {
            let x = *x;
            Box::new(move |_, _, _, _| x)
        }
        NumOrExpr::Expr(s) => {
            let e = Expr::parse(s, &["u", "v", "w", "c"]).map_err(expr_err("tdf.modify.value"))?;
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
        return Err(value_err("tdf.modify", "the region holds no grid vertex"));
    }
    let fit = if accelerate {
        lspia_local_cg
    } else {
        lspia_local
    };
    let rep = fit(spline, &points, &targets, options)
        .map_err(|e| value_err("tdf.modify", e.to_string()))?;
    Ok((points.len(), rep))
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::tbss::builtin;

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
            axis: Some("w".into()),
            faces: None,
            values: None,
            expr: Some("0.1*i - n".into()),
        };
        let g = layers(&l, [4, 5, 6]).unwrap();
        // Vertex (a, b, c) = (1, 2, 3): w-layer 3 of 6.
        assert!((g.values[(5 + 2) * 6 + 3] - (0.3 - 6.0)).abs() < 1e-12);
        let l = LayerSpec {
            axis: None,
            faces: Some(vec!["u0".into(), "w1".into()]),
            values: Some(vec![1.0, 2.0, 3.0]),
            expr: None,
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
        let spec = TdfSpec {
            function: Some("abs(u-v) + abs(v-w) + abs(u-w)".into()),
            ..TdfSpec::default()
        };
        let t = builtin("unit-cube").unwrap();
        let b = spec.build(&t, TpmsKind::P, Structure::Pore).unwrap();
        // The function ranges over [0, 2]; mapped onto P's [-0.8, 0.8].
        let g = &b.grid;
        assert_eq!(g.values[0], -0.8);
        let max = g.values.iter().cloned().fold(f64::MIN, f64::max);
        assert_eq!(max, 0.8);
        assert!(b.fit.rms_error < 0.02, "{:?}", b.fit);
    }

    #[test]
    fn fill_from_tube_curvature() {
        let spec = TdfSpec {
            fill: Some(CurvatureKind::Mean),
            grid: Some(PerAxis::One(20)),
            control: Some(PerAxis::One(8)),
            raw: Some(true),
            ..TdfSpec::default()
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
    fn prescribed_porosity_gives_the_thresholds_of_the_curve() {
        let spec = TdfSpec {
            porosity: Some("0.4 + 0.3*u".into()),
            grid: Some(PerAxis::One(10)),
            control: Some(PerAxis::One(6)),
            ..TdfSpec::default()
        };
        let t = builtin("unit-cube").unwrap();
        let (g, _) = spec.grid_values(&t, TpmsKind::G, Structure::Pore).unwrap();
        let curve = PorosityCurve::new(TpmsKind::G, CURVE_SAMPLES);
        for (a, &u) in g.params[0].iter().enumerate() {
            let c = g.values[a * 100];
            assert!((curve.porosity(Structure::Pore, c) - (0.4 + 0.3 * u)).abs() < 2e-3);
        }
        let bad = TdfSpec {
            porosity: Some("0.99".into()),
            ..spec
        };
        assert!(bad.build(&t, TpmsKind::G, Structure::Pore).is_err());
    }

    #[test]
    fn local_modification_moves_only_the_support() {
        let spec = TdfSpec {
            function: Some("u + v*w".into()),
            ..TdfSpec::default()
        };
        let t = builtin("unit-cube").unwrap();
        let b = spec.build(&t, TpmsKind::G, Structure::Pore).unwrap();
        let Threshold::Spline(before) = b.threshold else {
            panic!()
        };
        let mut after = before.clone();
        let m = Modification {
            region_box: Some([0.0, 0.2, 0.0, 0.2, 0.0, 0.2]),
            region: None,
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
