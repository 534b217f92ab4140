//! Runs one kernel once, for instruction counts that repeat exactly (wall-clock time on this
//! machine drifts by tens of percent between runs):
//!
//! RAYON_NUM_THREADS=1 valgrind --tool=callgrind \
//!     target/release/examples/kernels fit-plain|fit-cg|sample [FILE.tdf]
//!
//! `fit-plain`: 10 plain LSPIA iterations and `fit-cg`: an lspia-cg fit to 1e-5, both on the
//! Fig. 17 function on a 50^3 grid into 20^3 cubic control values (the `tdf` bench's data).
//! `sample`: psi - C on every plane of a 200^3 grid of the design in FILE.tdf (default
//! ../shared/data/balljoint.tdf).

use porospline::bspline::{lspia, lspia_cg, FitOptions, GridData, KnotVector};
use porospline::extract::{FieldSource, TpmsField};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let mode = args.get(1).map(String::as_str).unwrap_or("fit-cg");
    if mode == "sample" {
        let path = args.get(2).map(String::as_str).unwrap_or(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../../shared/data/balljoint.tdf"
        ));
        let d = porospline::io::tdf_file::TdfFile::read_design(std::path::Path::new(path))?;
        let n = 200;
        let field = TpmsField::new(d.tpms, d.periods, &d.threshold, [n; 3]);
        let mut plane = vec![0.0; (n + 1) * (n + 1)];
        let mut sum = 0.0;
        for i in 0..=n {
            field.sample_plane(i, &mut plane);
            sum += plane.iter().sum::<f64>();
        }
        println!("sum of psi - C over the grid: {sum:.12e}");
        return Ok(());
    }
    let n = 50;
    let g: Vec<f64> = (0..n).map(|i| i as f64 / (n - 1) as f64).collect();
    let mut values = Vec::with_capacity(n * n * n);
    for &u in &g {
        for &v in &g {
            for &w in &g {
                values.push((u - v).abs() + (v - w).abs() + (u - w).abs());
            }
        }
    }
    let data = GridData {
        params: [g.clone(), g.clone(), g],
        values,
    };
    let k = KnotVector::clamped_uniform(3, 20)?;
    let bases = [k.clone(), k.clone(), k];
    let (_, report) = match mode {
        "fit-plain" => lspia(
            bases,
            &data,
            FitOptions {
                tolerance: 0.0,
                max_iterations: 10,
            },
        )?,
        _ => lspia_cg(
            bases,
            &data,
            FitOptions {
                tolerance: 1e-5,
                max_iterations: 200,
            },
        )?,
    };
    println!("{report:?}");
    Ok(())
}
