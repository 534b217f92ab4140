//! LSPIA against an independent dense least-squares solve (faer's Cholesky on the full normal
//! equations, no tensor structure used) on a small case.

use faer::linalg::solvers::Solve;
use faer::Mat;
use porospline::bspline::{lspia, lspia_cg, FitOptions, GridData, KnotVector};
use porospline::tbss::unit_grid;

#[test]
fn lspia_converges_to_the_dense_least_squares_solution() {
    let bases = [
        KnotVector::clamped_uniform(3, 5).unwrap(),
        KnotVector::clamped_uniform(2, 4).unwrap(),
        KnotVector::clamped_uniform(3, 6).unwrap(),
    ];
    let params = [unit_grid(9), unit_grid(7), unit_grid(11)];
    let f = |u: f64, v: f64, w: f64| (5.0 * u).sin() + (u - v).abs() + w * w * v - (3.0 * w).cos();
    let mut values = Vec::new();
    for &u in &params[0] {
        for &v in &params[1] {
            for &w in &params[2] {
                values.push(f(u, v, w));
            }
        }
    }
    let data = GridData {
        params: params.clone(),
        values: values.clone(),
    };
    // Dense collocation matrix: rows data points, columns control values (u outermost).
    let dims = [bases[0].n_basis(), bases[1].n_basis(), bases[2].n_basis()];
    let ncols = dims[0] * dims[1] * dims[2];
    let nrows = values.len();
    let basis = |k: &KnotVector, x: f64, i: usize| {
        let s = k.find_span(x);
        let mut n = [0.0; 8];
        k.basis_funs(s, x, &mut n);
        let first = s - k.degree();
        if i >= first && i <= s {
            n[i - first]
        } else {
            0.0
        }
    };
    let a = Mat::<f64>::from_fn(nrows, ncols, |r, c| {
        let (ia, ib, ic) = (
            r / (params[1].len() * params[2].len()),
            r / params[2].len() % params[1].len(),
            r % params[2].len(),
        );
        let (ci, cj, ck) = (c / (dims[1] * dims[2]), c / dims[2] % dims[1], c % dims[2]);
        basis(&bases[0], params[0][ia], ci)
            * basis(&bases[1], params[1][ib], cj)
            * basis(&bases[2], params[2][ic], ck)
    });
    let b = Mat::<f64>::from_fn(nrows, 1, |r, _| values[r]);
    let ata = a.transpose() * &a;
    let atb = a.transpose() * &b;
    let x = ata
        .llt(faer::Side::Lower)
        .expect("normal matrix is positive definite")
        .solve(&atb);
    for (name, fit) in [
        (
            "lspia",
            lspia(
                bases.clone(),
                &data,
                FitOptions {
                    tolerance: 1e-15,
                    max_iterations: 200_000,
                },
            )
            .unwrap(),
        ),
        (
            "lspia-cg",
            lspia_cg(
                bases.clone(),
                &data,
                FitOptions {
                    tolerance: 1e-15,
                    max_iterations: 2_000,
                },
            )
            .unwrap(),
        ),
    ] {
        let (vol, rep) = fit;
        let diff = vol
            .control()
            .iter()
            .enumerate()
            .map(|(i, c)| (c - x[(i, 0)]).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{name}: {} iterations, max control difference to the dense solve {diff:.2e}",
            rep.iterations
        );
        assert!(diff < 1e-6, "{name}: {diff}");
    }
}
