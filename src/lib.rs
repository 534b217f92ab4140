//! # porospline
//!
//! Heterogeneous porous scaffolds after Hu & Lin (2019): a triply periodic minimal surface (TPMS)
//! is built in the parameter cube of a trivariate B-spline solid (TBSS), its threshold given by
//! a threshold distribution field (TDF, itself a trivariate B-spline), and mapped into the solid.
//!
//! The modules follow the pipeline:
//! - [`bspline`]: knot vectors, basis functions, [`bspline::BSplineVolume`] and fitting (LSPIA).
//! - [`tbss`]: the solid: Jacobian, orientation and folds, volume, built-in solids.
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
