//! The threshold distribution field C(u, v, w): a constant, an expression, or (the paper's TDF)
//! a trivariate B-spline scalar function, and how the TDF is designed ([`TdfSpec`]) and built
//! ([`TdfSpec::build`]: grid values by one of the paper's methods, range map, fit, local edits).
//!
//! Layer: above [`crate::bspline`], [`crate::tbss`] (the filling method reads its boundary
//! curvature), [`crate::tpms`] (valid ranges, porosity curves) and [`crate::expr`].

mod authors_fill;
mod build;
mod fill;
mod physical;
mod sheet;
mod spec;

use serde::{Deserialize, Serialize};

use crate::bspline::{BSplineError, BSplineVolume, GridTables};
use crate::expr::{Expr, ExprError};

/// The authors' filling method, for comparison.
pub use authors_fill::{authors_fill, boundary_mean_curvature, correlation, AuthorsFill};
/// Building a TDF: the grid values, the fit and the local edits.
pub use build::{map_range, map_range_clipped, modify, range_use, TdfBuild, TdfReport, FILL_TAIL};
/// The filling method's Laplace solve.
pub use fill::{laplace_fill, LaplaceReport, LAPLACE_TOLERANCE};
/// Porosity in the part: the correction of a porosity target by physical volume.
pub use physical::{build_physical, regions_for, RegionPorosity};
/// Graded sheets: a thickness field solved for a porosity or size target.
pub use sheet::{build_sheet, thickness_bounds, SheetBuild, SheetTarget};
/// How a TDF is designed, and the form design files give it.
pub use spec::{
    FillKind, FitMethod, LayerIndex, LayerSpec, LayerSpecFile, LayerValues, Modification,
    ModificationFile, RangeMap, Region, TdfMethod, TdfSpec, TdfSpecFile, MAX_FIT_ITERATIONS,
};

/// What can go wrong designing or building a TDF. Each variant names the field at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TdfError {
    /// An expression does not parse: fix it as the cause says.
    #[error("{field}")]
    Expr {
        /// The field holding the expression (`tdf.function`, `threshold`, ...).
        field: &'static str,
        /// What is wrong with it.
        #[source]
        source: ExprError,
    },
    /// A value is malformed or out of range: the message says what is expected.
    #[error("{field}: {message}")]
    Value {
        /// The field.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The fit cannot be made (for example too few grid vertices per knot span): change the
    /// grid or the control values.
    #[error("{field}")]
    Fit {
        /// The field.
        field: &'static str,
        /// The B-spline error.
        #[source]
        source: BSplineError,
    },
}

impl TdfError {
    /// A malformed value in `field`.
    pub(crate) fn value(field: &'static str, message: impl Into<String>) -> Self {
        TdfError::Value {
            field,
            message: message.into(),
        }
    }

    /// A function that wraps an expression error of `field`.
    pub(crate) fn expr(field: &'static str) -> impl Fn(ExprError) -> Self {
        move |source| TdfError::Expr { field, source }
    }
}

/// Result alias for this module.
pub type Result<T> = std::result::Result<T, TdfError>;

/// A number or an expression.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum NumOrExpr {
    /// A number.
    Num(f64),
    /// An expression (in u, v, w, and others where the field says so).
    Expr(String),
}

impl NumOrExpr {
    /// A number when `text` is one, an expression otherwise.
    pub fn parse(text: &str) -> Self {
        match text.trim().parse::<f64>() {
            Ok(x) => NumOrExpr::Num(x),
            Err(_) => NumOrExpr::Expr(text.to_string()),
        }
    }
}

/// One value for all three axes, or three.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PerAxis<T> {
    /// The same for all axes.
    One(T),
    /// u, v, w.
    Three([T; 3]),
}

impl<T: Copy + PartialEq> PerAxis<T> {
    /// The three values.
    pub fn get(&self) -> [T; 3] {
        match self {
            PerAxis::One(x) => [*x; 3],
            PerAxis::Three(a) => *a,
        }
    }

    /// One value when all three are equal, three otherwise.
    pub fn of(values: [T; 3]) -> Self {
        if values[0] == values[1] && values[1] == values[2] {
            PerAxis::One(values[0])
        } else {
            PerAxis::Three(values)
        }
    }
}

/// The threshold C(u, v, w) of the TPMS.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub enum Threshold {
    /// One value everywhere (a homogeneous scaffold).
    Constant(f64),
    /// An expression in u, v, w, evaluated directly at every node.
    Expr(Box<Expr>),
    /// A trivariate B-spline (the TDF of the paper and of TDF files).
    Spline(BSplineVolume<f64>),
}

/// A threshold evaluated plane by plane (u = const) on fixed v and w parameters, as grid
/// sampling does: a spline's v and w basis tables are made once, not per plane.
#[derive(Debug, Clone)]
pub struct PlaneSampler<'a> {
    threshold: &'a Threshold,
    pub(crate) vs: Vec<f64>,
    pub(crate) ws: Vec<f64>,
    /// The spline's tables along v and w (its u table is not used).
    tables: Option<GridTables>,
}

impl<'a> PlaneSampler<'a> {
    /// The threshold sampled.
    pub fn threshold(&self) -> &'a Threshold {
        self.threshold
    }

    /// Fills `out[j * ws.len() + k]` with `C(u, vs[j], ws[k])`.
    pub fn plane(&self, u: f64, out: &mut [f64]) {
        let (vs, ws) = (&self.vs, &self.ws);
        match (self.threshold, &self.tables) {
            (Threshold::Spline(s), Some(t)) => s.eval_plane_into(u, t, out),
            (Threshold::Expr(e), _) => {
                for (j, &v) in vs.iter().enumerate() {
                    for (k, &w) in ws.iter().enumerate() {
                        out[j * ws.len() + k] = e.eval(&[u, v, w]);
                    }
                }
            }
            (Threshold::Constant(c), _) => out.iter_mut().for_each(|x| *x = *c),
            (t, _) => {
                for (j, &v) in vs.iter().enumerate() {
                    for (k, &w) in ws.iter().enumerate() {
                        out[j * ws.len() + k] = t.at(u, v, w);
                    }
                }
            }
        }
    }
}

/// Whether a threshold stays inside the valid range of its type and structure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RangeCheck {
    /// The smallest and largest value of C (see [`Threshold::range`]).
    pub range: (f64, f64),
    /// The valid range.
    pub valid: (f64, f64),
    /// True when the range lies inside the valid range (to 1e-9).
    pub inside: bool,
}

impl RangeCheck {
    /// Whether `range` lies inside `valid` (to 1e-9).
    pub fn new(range: (f64, f64), valid: (f64, f64)) -> Self {
        RangeCheck {
            range,
            valid,
            inside: range.0 >= valid.0 - 1e-9 && range.1 <= valid.1 + 1e-9,
        }
    }
}

impl Threshold {
    /// Parses a number or an expression in u, v, w.
    pub fn parse(text: &str) -> std::result::Result<Self, ExprError> {
        if let Ok(c) = text.trim().parse::<f64>() {
            if c.is_finite() {
                return Ok(Threshold::Constant(c));
            }
        }
        let e = Expr::parse(text, &["u", "v", "w"])?;
        if e.is_constant() {
            return Ok(Threshold::Constant(e.eval(&[])));
        }
        Ok(Threshold::Expr(Box::new(e)))
    }

    /// A short description for reports.
    pub fn describe(&self) -> String {
        match self {
            Threshold::Constant(c) => format!("constant {c}"),
            Threshold::Expr(e) => format!("expression {}", e.text()),
            Threshold::Spline(s) => {
                let d = s.dims();
                format!(
                    "B-spline TDF, degrees {:?}, {}x{}x{} control values",
                    s.degrees(),
                    d[0],
                    d[1],
                    d[2]
                )
            }
        }
    }

    /// The smallest and largest value of C on a grid of `n`^3 samples (the control values'
    /// range for a spline, which bounds it).
    pub fn range(&self, n: usize) -> (f64, f64) {
        match self {
            Threshold::Constant(c) => (*c, *c),
            Threshold::Spline(s) => s
                .control()
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &c| {
                    (lo.min(c), hi.max(c))
                }),
            Threshold::Expr(_) => {
                let g = crate::tbss::unit_grid(n);
                let sampler = self.plane_sampler(&g, &g);
                let mut out = vec![0.0; n * n];
                let mut r = (f64::INFINITY, f64::NEG_INFINITY);
                for &u in &g {
                    sampler.plane(u, &mut out);
                    for &x in &out {
                        r = (r.0.min(x), r.1.max(x));
                    }
                }
                r
            }
        }
    }

    /// Compares [`Threshold::range`] (expressions sampled at 33^3 points) with `valid`.
    pub fn check_range(&self, valid: (f64, f64)) -> RangeCheck {
        RangeCheck::new(self.range(33), valid)
    }

    /// A sampler of planes u = const on the parameters `vs` x `ws`.
    pub fn plane_sampler(&self, vs: &[f64], ws: &[f64]) -> PlaneSampler<'_> {
        let tables = match self {
            Threshold::Spline(s) => Some(s.grid_tables(&[0.0], vs, ws, [0, 0, 0])),
            _ => None,
        };
        PlaneSampler {
            threshold: self,
            vs: vs.to_vec(),
            ws: ws.to_vec(),
            tables,
        }
    }

    /// C at one point.
    pub fn at(&self, u: f64, v: f64, w: f64) -> f64 {
        match self {
            Threshold::Constant(c) => *c,
            Threshold::Expr(e) => e.eval(&[u, v, w]),
            Threshold::Spline(s) => s.eval(u, v, w),
        }
    }
}
