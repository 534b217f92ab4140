//! Each stage of `generate` for balljoint.tdf at 100^3 and 200^3, and the whole pipeline.
//! Needs ../shared/data/balljoint.tdf (skips with a message otherwise).
//! PyScaffolder's figures on grids of the same size: scripts/compare_pyscaffolder.py.

use criterion::{criterion_group, criterion_main, Criterion};

use porospline::extract::{extract, ExtractBuffer, FieldSource, TpmsField};
use porospline::io::tdf_file::TdfFile;
use porospline::mesh::Mesh;
use porospline::pipeline::{generate, GenerateOptions};

fn bench(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/data/balljoint.tdf"
    );
    let Ok(design) = TdfFile::read_design(std::path::Path::new(path)) else {
        eprintln!("SKIPPED: {path} not found");
        return;
    };
    let mut g = c.benchmark_group("pipeline");
    g.sample_size(10);
    for n in [100usize, 200] {
        let cells = [n; 3];
        let field = TpmsField::new(design.tpms, design.periods, &design.threshold, cells);
        g.bench_function(format!("sample {n}^3"), |b| {
            let mut plane = vec![0.0; (n + 1) * (n + 1)];
            b.iter(|| {
                for i in 0..=n {
                    field.sample_plane(i, &mut plane);
                }
            })
        });
        let levels = design.structure.levels();
        g.bench_function(format!("sample+extract {n}^3"), |b| {
            let mut out = ExtractBuffer::default();
            b.iter(|| extract(&field, cells, &levels, &|_, _| {}, &mut out).unwrap())
        });
        let mut out = ExtractBuffer::default();
        extract(&field, cells, &levels, &|_, _| {}, &mut out).unwrap();
        let param = Mesh::from(out);
        g.bench_function(format!("map {n}^3"), |b| {
            b.iter(|| param.map_through(&design.tbss, porospline::tbss::Orientation::Negative))
        });
        let mapped = param.map_through(&design.tbss, porospline::tbss::Orientation::Negative);
        g.bench_function(format!("check {n}^3"), |b| b.iter(|| mapped.check()));
        // The held run's volume pass, with and without looking for slivers in it.
        g.bench_function(format!("volume {n}^3"), |b| {
            b.iter(|| mapped.signed_volume())
        });
        let bound = porospline::mesh::degenerate_bound(1.0);
        g.bench_function(format!("volume+slivers {n}^3"), |b| {
            b.iter(|| mapped.signed_volume_and_slivers(bound))
        });
        let options = GenerateOptions {
            resolution: cells,
            ..GenerateOptions::default()
        };
        g.bench_function(format!("generate {n}^3 (no file)"), |b| {
            b.iter(|| generate(&design, &options).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
