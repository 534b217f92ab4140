//! Times TBSS evaluation at the points of a binary file of little-endian f64 triples, as the
//! Rust side of `scripts/compare_splinepy.py`; prints seconds per run and the first values.
//!
//! cargo run --release --example eval_timing -- SOURCE POINTS.bin [REPEATS]

use glam::DVec3;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let tbss = porospline::io::load_tbss(&args[1])?;
    let bytes = std::fs::read(&args[2])?;
    let repeats: usize = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(5);
    let pts: Vec<[f64; 3]> = bytes
        .chunks_exact(24)
        .map(|c| {
            let f = |o: usize| f64::from_le_bytes(c[o..o + 8].try_into().unwrap());
            [f(0), f(8), f(16)]
        })
        .collect();
    let mut out = vec![DVec3::ZERO; pts.len()];
    let mut best = f64::INFINITY;
    for _ in 0..repeats {
        let t = std::time::Instant::now();
        tbss.volume().eval_many(&pts, &mut out);
        best = best.min(t.elapsed().as_secs_f64());
    }
    // Grid of 101^3 parameters.
    let g = porospline::tbss::unit_grid(101);
    let mut best_grid = f64::INFINITY;
    for _ in 0..repeats {
        let t = std::time::Instant::now();
        let v = tbss.volume().eval_grid(&g, &g, &g, [0, 0, 0]);
        best_grid = best_grid.min(t.elapsed().as_secs_f64());
        std::hint::black_box(v);
    }
    let mut values = Vec::with_capacity(out.len() * 24);
    for p in &out {
        for c in [p.x, p.y, p.z] {
            values.extend_from_slice(&c.to_le_bytes());
        }
    }
    std::fs::write(format!("{}.rust-values", args[2]), values)?;
    println!(
        "points {} best {:.6} s; grid 101^3 best {:.6} s; threads {}",
        pts.len(),
        best,
        best_grid,
        rayon::current_num_threads()
    );
    Ok(())
}
