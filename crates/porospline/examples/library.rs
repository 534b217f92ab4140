//! Using porospline as a library: a graded gyroid sheet in the `tube` built-in, written as
//! binary STL, with its report.
//!
//! cargo run --release --example library

use porospline::io::mesh_format::write_mesh;
use porospline::pipeline::{generate, Design, GenerateOptions};
use porospline::tbss::builtin;
use porospline::tdf::{TdfMethod, TdfSpec};
use porospline::tpms::{PeriodCoefficients, Structure, TpmsKind};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let tbss = builtin("tube")?;
    let (tpms, structure) = (TpmsKind::G, Structure::Sheet { thickness: 0.2 });
    // The paper's Fig. 17 field, mapped onto the valid range and fitted by LSPIA.
    let tdf = TdfSpec::new(TdfMethod::Function("abs(u-v) + abs(v-w) + abs(u-w)".into()))
        .build(&tbss, tpms, structure)?;
    println!("TDF: {:?} in {:.3} s", tdf.report.fit, tdf.report.seconds);
    let design = Design {
        tbss,
        tpms,
        structure,
        periods: PeriodCoefficients([2.0, 8.0, 2.0]),
        sheet_thickness: None,
        part: None,
        threshold: tdf.into_threshold(),
    };
    let options = GenerateOptions {
        resolution: [40, 160, 40],
        ..GenerateOptions::default()
    };
    let scaffold = generate(&design, &options)?;
    let bytes = write_mesh(
        &scaffold.mesh,
        std::path::Path::new("library-example.stl"),
        false,
    )?;
    let r = &scaffold.report;
    println!(
        "{} triangles, closed {}, porosity {:.4}, {bytes} bytes",
        r.triangles, r.closed, r.porosity
    );
    Ok(())
}
