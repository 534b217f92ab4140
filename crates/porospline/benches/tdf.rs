//! TDF construction (50^3 grid, 20^3 cubic fit): the paper reports about 2.7 s.

use criterion::{criterion_group, criterion_main, Criterion};

use porospline::bspline::{least_squares, lspia, lspia_cg, FitOptions, GridData, KnotVector};
use porospline::tbss::builtin;
use porospline::tbss::curvature::CurvatureKind;
use porospline::tdf::{FitMethod, TdfMethod, TdfSpec};
use porospline::tpms::{Structure, TpmsKind};

fn bench(c: &mut Criterion) {
    let tube = builtin("tube").unwrap();
    let mut g = c.benchmark_group("tdf");
    g.sample_size(10);
    let fig17 = TdfSpec::new(TdfMethod::Function("abs(u-v) + abs(v-w) + abs(u-w)".into()));
    g.bench_function("full construction: function (Fig. 17), lspia-cg", |b| {
        b.iter(|| fig17.build(&tube, TpmsKind::P, Structure::Pore).unwrap())
    });
    let plain = TdfSpec {
        fit: FitMethod::Lspia,
        ..fig17.clone()
    };
    g.bench_function("full construction: function (Fig. 17), plain lspia", |b| {
        b.iter(|| plain.build(&tube, TpmsKind::P, Structure::Pore).unwrap())
    });
    let fill = TdfSpec::new(TdfMethod::Fill(CurvatureKind::Mean));
    g.bench_function("full construction: filling (mean curvature of tube)", |b| {
        b.iter(|| fill.build(&tube, TpmsKind::P, Structure::Pore).unwrap())
    });
    // The fit alone on the Fig. 17 grid.
    let (grid, _) = fig17
        .grid_values(&tube, TpmsKind::P, Structure::Pore)
        .unwrap();
    let data = GridData {
        params: grid.params.clone(),
        values: grid.values.clone(),
    };
    let k = KnotVector::clamped_uniform(3, 20).unwrap();
    let bases = [k.clone(), k.clone(), k];
    g.bench_function("one LSPIA iteration 50^3 -> 20^3", |b| {
        b.iter(|| {
            lspia(
                bases.clone(),
                &data,
                FitOptions {
                    tolerance: 0.0,
                    max_iterations: 1,
                },
            )
            .unwrap()
        })
    });
    g.bench_function("lspia-cg fit to 1e-5", |b| {
        b.iter(|| {
            lspia_cg(
                bases.clone(),
                &data,
                FitOptions {
                    tolerance: 1e-5,
                    max_iterations: 200,
                },
            )
            .unwrap()
        })
    });
    g.bench_function("direct separable least squares", |b| {
        b.iter(|| least_squares(bases.clone(), &data).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
