//! The threshold distribution field C(u, v, w): a constant, an expression, or (the paper's TDF)
//! a trivariate B-spline scalar function, and how the TDF is designed.

pub mod design;
pub mod fill;

use crate::bspline::BSplineVolume;
use crate::expr::Expr;
use crate::extract::sample::ThresholdSource;

/// The threshold C(u, v, w) of the TPMS.
#[derive(Debug, Clone)]
pub enum Threshold {
    /// One value everywhere (a homogeneous scaffold).
    Constant(f64),
    /// An expression in u, v, w, evaluated directly at every node.
    Expr(Box<Expr>),
    /// A trivariate B-spline (the TDF of the paper and of TDF files).
    Spline(BSplineVolume<f64>),
}

impl Threshold {
    /// Parses a number or an expression in u, v, w.
    pub fn parse(text: &str) -> Result<Self, crate::expr::ExprError> {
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
                let mut out = vec![0.0; n * n];
                let mut r = (f64::INFINITY, f64::NEG_INFINITY);
                for &u in &g {
                    self.plane(u, &g, &g, &mut out);
                    for &x in &out {
                        r = (r.0.min(x), r.1.max(x));
                    }
                }
                r
            }
        }
    }
}

impl ThresholdSource for Threshold {
    fn plane(&self, u: f64, vs: &[f64], ws: &[f64], out: &mut [f64]) {
        match self {
            Threshold::Constant(c) => out.iter_mut().for_each(|x| *x = *c),
            Threshold::Expr(e) => {
                for (j, &v) in vs.iter().enumerate() {
                    for (k, &w) in ws.iter().enumerate() {
                        out[j * ws.len() + k] = e.eval(&[u, v, w]);
                    }
                }
            }
            Threshold::Spline(s) => {
                let tables = s.grid_tables(&[u], vs, ws, [0, 0, 0]);
                s.eval_grid_into(&tables, [0, 0, 0], out);
            }
        }
    }

    fn at(&self, u: f64, v: f64, w: f64) -> f64 {
        match self {
            Threshold::Constant(c) => *c,
            Threshold::Expr(e) => e.eval(&[u, v, w]),
            Threshold::Spline(s) => s.eval(u, v, w),
        }
    }
}
