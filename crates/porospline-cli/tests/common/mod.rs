//! Helpers shared by the CLI test binaries.

use porospline::io::tdf_file::TdfFile;

/// A small valid TDF file: a 2x3x4 box, P pore, 2 cells per axis, a 5^3 cubic TDF ramp.
pub fn small_tdf() -> String {
    let tbss = porospline::tbss::builtin("box:2,3,4").unwrap();
    let b = porospline::bspline::KnotVector::clamped_uniform(3, 5).unwrap();
    let tdf = porospline::bspline::BSplineVolume::new(
        [b.clone(), b.clone(), b],
        (0..125).map(|i| (i as f64 / 124.0) - 0.5).collect(),
    )
    .unwrap();
    TdfFile {
        tpms_code: 0,
        structure_code: 1,
        periods: [2.0, 2.0, 2.0],
        tdf,
        tbss,
        table1_conventions: false,
        sheet_thickness: None,
        thickness_field: None,
    }
    .to_text()
}
