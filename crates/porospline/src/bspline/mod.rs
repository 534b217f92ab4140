//! Trivariate B-splines: knot vectors and basis functions, the generic volume
//! [`BSplineVolume<T>`] (scalar TDF or R^3 TBSS) and fitting (LSPIA, local LSPIA, least squares).
//!
//! The lowest layer of the crate: it uses no other module.

mod grid_data;
mod knots;
mod least_squares;
mod local;
mod lspia;
mod volume;

/// Values on a tensor grid of parameters and the residual of a spline against them.
pub use grid_data::{grid_residual, GridData};
/// Knot vectors and basis functions (The NURBS Book, A2.1 to A2.3).
pub use knots::{BasisTable, KnotVector, MAX_DEGREE};
/// The exact separable least-squares fit on a tensor grid.
pub use least_squares::least_squares;
/// Local LSPIA for edits: only the support of the edited points moves.
pub use local::{lspia_local, lspia_local_cg};
/// LSPIA on a tensor grid, plain and accelerated by conjugate gradients.
pub use lspia::{lspia, lspia_bounded, lspia_cg, lspia_refine, FitOptions, FitReport};
/// The trivariate tensor-product B-spline, for scalars and points.
pub use volume::{BSplineVolume, ControlValue, Derivatives, GridTables};

/// What can go wrong building or fitting a B-spline. Each variant says how to fix the input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BSplineError {
    /// Degrees 1 to 7 are supported; use a degree in that range.
    #[error("unsupported degree {degree} (supported: 1 to {max})", max = MAX_DEGREE)]
    UnsupportedDegree {
        /// The degree found.
        degree: usize,
    },
    /// A knot vector must have (control points + degree + 1) values.
    #[error("wrong number of knots: expected {expected}, found {found}")]
    KnotCount {
        /// The number required.
        expected: usize,
        /// The number given.
        found: usize,
    },
    /// Every knot must be a finite number.
    #[error("knot {index} is not a finite number")]
    NonFiniteKnot {
        /// Position of the knot (0-based).
        index: usize,
    },
    /// Knots must not decrease.
    #[error("knots decrease at position {index}: {value} after {previous}")]
    DecreasingKnots {
        /// Position of the offending knot (0-based).
        index: usize,
        /// The knot before it.
        previous: f64,
        /// The offending knot.
        value: f64,
    },
    /// The first and last degree+1 knots must repeat (a clamped knot vector).
    #[error("knot vector is not clamped: the first and last {} knots must be equal", degree + 1)]
    NotClamped {
        /// The degree.
        degree: usize,
    },
    /// The first and last knot must differ.
    #[error("knot vector spans an empty domain")]
    EmptyDomain,
    /// An inner knot may repeat at most `degree` times.
    #[error("inner knot at position {index} repeats more than {degree} times")]
    KnotMultiplicity {
        /// Position of the knot (0-based).
        index: usize,
        /// The degree.
        degree: usize,
    },
    /// The number of control values must be the product of the basis sizes.
    #[error("wrong number of control values: expected {expected}, found {found}")]
    ControlCount {
        /// The product of the three basis sizes.
        expected: usize,
        /// The number given.
        found: usize,
    },
    /// Control values must be finite.
    #[error("control value {index} is not finite")]
    NonFiniteControl {
        /// Position of the value (0-based, u index outermost).
        index: usize,
    },
    /// Fitting data must fill the grid.
    #[error("wrong number of data values: expected {expected}, found {found}")]
    DataCount {
        /// The number required.
        expected: usize,
        /// The number given.
        found: usize,
    },
    /// Fitting data must be finite.
    #[error("data value {index} is not finite")]
    NonFiniteData {
        /// Position of the value.
        index: usize,
    },
    /// The data parameters do not determine every control value: use more data points per knot span.
    #[error("least-squares system is rank deficient: too few data points per knot span")]
    RankDeficient,
}

/// Result alias for this module.
pub type Result<T> = std::result::Result<T, BSplineError>;

#[cfg(test)]
pub(crate) mod test_data {
    //! Grid data and bases shared by the fitting tests.
    use super::{GridData, KnotVector};

    fn grid(n: usize) -> Vec<f64> {
        (0..n).map(|i| i as f64 / (n - 1) as f64).collect()
    }

    /// `f` sampled on an `n`^3 grid of the unit cube.
    pub fn data(n: usize, f: impl Fn(f64, f64, f64) -> f64) -> GridData<f64> {
        let g = grid(n);
        let mut values = Vec::new();
        for &u in &g {
            for &v in &g {
                for &w in &g {
                    values.push(f(u, v, w));
                }
            }
        }
        GridData {
            params: [g.clone(), g.clone(), g],
            values,
        }
    }

    /// Three clamped uniform cubic bases of `n` functions.
    pub fn cubic(n: usize) -> [KnotVector; 3] {
        let b = KnotVector::clamped_uniform(3, n).unwrap();
        [b.clone(), b.clone(), b]
    }
}
