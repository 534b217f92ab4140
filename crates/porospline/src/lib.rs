//! # porospline
//!
//! Heterogeneous porous scaffolds after Hu & Lin (2019): a triply periodic minimal surface (TPMS)
//! is built in the parameter cube of a trivariate B-spline solid (TBSS), its threshold given by
//! a threshold distribution field (TDF, itself a trivariate B-spline), and mapped into the solid.
//!
//! # Layers
//!
//! The modules follow the pipeline, in the order data flows through it; each uses only the
//! modules above it in this list (a test, `tests/suite/layers.rs`, holds the code to it):
//!
//! 1. [`bspline`]: knot vectors, basis functions, [`bspline::BSplineVolume`] and fitting (LSPIA).
//!    [`expr`]: user expressions in u, v, w. [`voxel`]: distance transforms and local
//!    thickness on voxel grids.
//! 2. [`tbss`]: the solid: Jacobian, orientation and folds, volume, curvature, built-in solids.
//!    [`tpms`]: the TPMS types, valid threshold ranges, porosity, pore size and wall thickness
//!    curves; pore, rod, sheet.
//! 3. [`tdf`]: threshold fields and the paper's three ways to design a TDF, with local edits.
//! 4. [`extract`]: marching tetrahedra and face capping: a closed solid in the parameter cube.
//! 5. [`mesh`]: the mesh, mapping through the TBSS, checks (closed, manifold, oriented), previews.
//! 6. [`part`]: a part given by its closed surface mesh, for infill: checks (open,
//!    non-manifold, self-intersecting), exact signed distance, the field it clips.
//! 7. [`pipeline`]: design -> scaffold, with its report.
//! 8. [`io`]: TDF files, G+Smo XML, STL/PLY/OBJ/3MF, PNG, design files.
//! 9. [`job`]: a design file and flags -> design, TDF, scaffold, every output file and the
//!    report: what `porospline generate` runs.
//!
//! # Example
//!
//! A graded gyroid sheet in a half ring, closed and outward oriented, written as binary STL:
//!
//! ```
//! use porospline::pipeline::{generate, Design, GenerateOptions};
//! use porospline::tpms::{PeriodCoefficients, Structure, TpmsKind};
//!
//! let design = Design {
//!     tbss: porospline::tbss::builtin("tube")?,
//!     tpms: TpmsKind::G,
//!     structure: Structure::Sheet { thickness: 0.2 },
//!     periods: PeriodCoefficients([1.0, 4.0, 1.0]),
//!     sheet_thickness: None,
//!     part: None, // or Some(..): infill of a part mesh (porospline::part::PartClip)
//!     threshold: porospline::tdf::Threshold::parse("-0.4 + 0.8*v")?,
//! };
//! let options = GenerateOptions { resolution: [16, 48, 16], ..GenerateOptions::default() };
//! let scaffold = generate(&design, &options)?;
//! let out = std::env::temp_dir().join("porospline-doc-example.stl");
//! let bytes = porospline::io::mesh_format::write_mesh(&scaffold.mesh, &out, false)?;
//! assert!(scaffold.report.check.ok && (0.8..0.99).contains(&scaffold.report.porosity));
//! assert_eq!(bytes, 84 + 50 * scaffold.report.triangles as u64);
//! # std::fs::remove_file(out)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]
// Numeric kernels index several arrays with one loop variable; iterators would obscure them.
#![allow(clippy::needless_range_loop)]

pub mod bspline;
pub mod expr;
pub mod extract;
pub mod io;
pub mod job;
pub mod mesh;
pub mod part;
pub mod pipeline;
pub mod tbss;
pub mod tdf;
pub mod tpms;
pub mod voxel;

/// Runs `f` on a pool of `threads` threads (the tests that compare thread counts).
#[cfg(test)]
pub(crate) fn on_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool")
        .install(f)
}
