//! TBSS evaluation: balljoint's TBSS (tricubic, 30x22x34) at 1e6 random points and on a 101^3
//! grid of parameters. Needs ../shared/data/balljoint.tdf (skips with a message otherwise).
//! splinepy's figures on the same volume and points: scripts/compare_splinepy.py.

use criterion::{criterion_group, criterion_main, Criterion};
use glam::DVec3;

fn bench(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/data/balljoint.tdf"
    );
    let Ok(tbss) = porospline::io::load_tbss(path) else {
        eprintln!("SKIPPED: {path} not found");
        return;
    };
    let vol = tbss.volume();
    let mut s = 42u64;
    let mut rnd = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let pts: Vec<[f64; 3]> = (0..1_000_000).map(|_| [rnd(), rnd(), rnd()]).collect();
    let mut out = vec![DVec3::ZERO; pts.len()];
    let mut g = c.benchmark_group("tbss_eval");
    g.sample_size(10);
    g.bench_function("balljoint 1e6 random points (parallel)", |b| {
        b.iter(|| vol.eval_many(&pts, &mut out))
    });
    g.bench_function("balljoint 1e6 random points (one thread, pointwise)", |b| {
        b.iter(|| {
            for (o, p) in out.iter_mut().zip(&pts) {
                *o = vol.eval(p[0], p[1], p[2]);
            }
        })
    });
    let grid = porospline::tbss::unit_grid(101);
    g.bench_function("balljoint 101^3 grid (separable)", |b| {
        b.iter(|| vol.eval_grid(&grid, &grid, &grid, [0, 0, 0]))
    });
    g.bench_function("balljoint det J on 101^3 grid", |b| {
        b.iter(|| tbss.det_j_grid(&grid, &grid, &grid))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
