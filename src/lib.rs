//! # porospline
//!
//! Heterogeneous porous scaffolds after Hu & Lin (2019): a triply periodic minimal surface (TPMS)
//! is built in the parameter cube of a trivariate B-spline solid (TBSS), its threshold given by
//! a threshold distribution field (TDF, itself a trivariate B-spline), and mapped into the solid.
//!
//! The modules follow the pipeline, in the order data flows through it:
//! - [`bspline`]: knot vectors, basis functions, [`bspline::BSplineVolume`] and fitting (LSPIA).
//! - [`tbss`]: the solid: Jacobian, orientation and folds, volume, curvature, built-in solids.
//! - [`tpms`]: the TPMS types, valid threshold ranges, porosity curves; pore, rod, sheet.
//! - [`tdf`]: threshold fields and the paper's three ways to design a TDF, with local edits.
//! - [`extract`]: marching tetrahedra and face capping: a closed solid in the parameter cube.
//! - [`mesh`]: the mesh, mapping through the TBSS, checks (closed, manifold, oriented), previews.
//! - [`io`]: TDF files, G+Smo XML, STL/PLY/OBJ/3MF, design files.
//! - [`pipeline`]: design -> scaffold, the function the command line calls.
//! - [`expr`]: user expressions in u, v, w.
//!
//! # Example
//!
//! A graded gyroid sheet in a half ring, closed and outward oriented:
//!
//! ```
//! use porospline::pipeline::{generate, Design, GenerateOptions};
//! use porospline::tdf::Threshold;
//! use porospline::tpms::{PeriodCoefficients, Structure, TpmsKind};
//!
//! let design = Design {
//!     tbss: porospline::tbss::builtin("tube").unwrap(),
//!     tpms: TpmsKind::G,
//!     structure: Structure::Sheet { thickness: 0.2 },
//!     periods: PeriodCoefficients([1.0, 4.0, 1.0]),
//!     threshold: Threshold::parse("-0.4 + 0.8*v").unwrap(),
//! };
//! let options = GenerateOptions { resolution: [16, 48, 16], ..GenerateOptions::default() };
//! let scaffold = generate(&design, &options, &|_, _| {}).unwrap();
//! let report = &scaffold.report;
//! assert!(report.closed && report.check.ok);
//! assert!(report.porosity > 0.8 && report.porosity < 0.99);
//! ```
// Numeric kernels index several arrays with one loop variable; iterators would obscure them.
#![allow(clippy::needless_range_loop)]

pub mod bspline;
pub mod expr;
pub mod extract;
pub mod io;
pub mod mesh;
pub mod pipeline;
pub mod tbss;
pub mod tdf;
pub mod tpms;
