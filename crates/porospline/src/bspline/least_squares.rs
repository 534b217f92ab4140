//! The direct least-squares fit on a tensor grid: the normal matrix of a tensor grid is the
//! Kronecker product of the axes' normal matrices, so the exact solution is three
//! one-dimensional solves.

use super::grid_data::{check_data, grid_residual, GridData};
use super::knots::KnotVector;
use super::lspia::FitReport;
use super::volume::{BSplineVolume, ControlValue};
use super::{BSplineError, Result};

/// Direct least-squares fit on a tensor grid, solved exactly as three one-dimensional problems
/// (the normal matrix of a tensor grid is the Kronecker product of the axes' normal matrices).
pub fn least_squares<T: ControlValue>(
    bases: [KnotVector; 3],
    data: &GridData<T>,
) -> Result<(BSplineVolume<T>, FitReport)> {
    check_data(data)?;
    let dims = [bases[0].n_basis(), bases[1].n_basis(), bases[2].n_basis()];
    let [da, db, dc] = data.dims();
    let mut pinv = Vec::new();
    for axis in 0..3 {
        pinv.push(pseudo_inverse(&bases[axis], &data.params[axis])?);
    }
    let [nu, nv, nw] = dims;
    // Apply along w: (da, db, dc) -> (da, db, nw).
    let mut s1 = vec![T::default(); da * db * nw];
    for ab in 0..da * db {
        for k in 0..nw {
            let mut acc = T::default();
            for c in 0..dc {
                acc += data.values[ab * dc + c] * pinv[2][k * dc + c];
            }
            s1[ab * nw + k] = acc;
        }
    }
    // Along v: (da, db, nw) -> (da, nv, nw).
    let mut s2 = vec![T::default(); da * nv * nw];
    for a in 0..da {
        for j in 0..nv {
            for k in 0..nw {
                let mut acc = T::default();
                for b in 0..db {
                    acc += s1[(a * db + b) * nw + k] * pinv[1][j * db + b];
                }
                s2[(a * nv + j) * nw + k] = acc;
            }
        }
    }
    // Along u: (da, nv, nw) -> (nu, nv, nw).
    let mut control = vec![T::default(); nu * nv * nw];
    for i in 0..nu {
        for jk in 0..nv * nw {
            let mut acc = T::default();
            for a in 0..da {
                acc += s2[a * nv * nw + jk] * pinv[0][i * da + a];
            }
            control[i * nv * nw + jk] = acc;
        }
    }
    let vol = BSplineVolume::new(bases, control)?;
    let (rms, max) = grid_residual(&vol, data);
    Ok((
        vol,
        FitReport {
            iterations: 0,
            rms_error: rms,
            max_error: max,
            converged: true,
        },
    ))
}

/// `(A^T A)^-1 A^T` for the collocation matrix `A[a][i] = N_i(t_a)`, row-major `n x m`.
fn pseudo_inverse(basis: &KnotVector, params: &[f64]) -> Result<Vec<f64>> {
    let n = basis.n_basis();
    let m = params.len();
    let t = basis.basis_table(params, 0);
    let mut a = vec![0.0; m * n];
    for r in 0..m {
        for (c, &v) in t.values(0, r).iter().enumerate() {
            a[r * n + t.first[r] + c] = v;
        }
    }
    let mut ata = vec![0.0; n * n];
    for r in 0..m {
        for i in 0..n {
            let ai = a[r * n + i];
            if ai == 0.0 {
                continue;
            }
            for j in 0..n {
                ata[i * n + j] += ai * a[r * n + j];
            }
        }
    }
    // Solve ata X = A^T by Cholesky.
    let l = cholesky(&ata, n).ok_or(BSplineError::RankDeficient)?;
    let mut out = vec![0.0; n * m];
    let mut y = vec![0.0; n];
    for r in 0..m {
        // Right-hand side: column r of A^T = row r of A.
        for i in 0..n {
            let mut s = a[r * n + i];
            for k in 0..i {
                s -= l[i * n + k] * y[k];
            }
            y[i] = s / l[i * n + i];
        }
        for i in (0..n).rev() {
            let mut s = y[i];
            for k in i + 1..n {
                s -= l[k * n + i] * out[k * m + r];
            }
            out[i * m + r] = s / l[i * n + i];
        }
    }
    Ok(out)
}

fn cholesky(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    let scale = (0..n).map(|i| a[i * n + i]).fold(0.0f64, f64::max);
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            if i == j {
                if s <= 1e-13 * scale {
                    return None;
                }
                l[i * n + i] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    }
    Some(l)
}

#[cfg(test)]
mod test {
    use super::super::lspia::{lspia, FitOptions};
    use super::super::test_data::{cubic, data};
    use super::*;

    #[test]
    fn reproduces_a_polynomial_exactly() {
        // A tri-cubic polynomial lies in the spline space: LS and LSPIA both recover it.
        let d = data(12, |u, v, w| u * u * v - 0.5 * w * w * w + u * v * w);
        let (vol, rep) = least_squares(cubic(6), &d).unwrap();
        assert!(rep.max_error < 1e-11, "{rep:?}");
        assert!((vol.eval(0.3, 0.6, 0.9) - (0.09 * 0.6 - 0.5 * 0.729 + 0.162)).abs() < 1e-11);
        let (_, rep) = lspia(
            cubic(6),
            &d,
            FitOptions {
                tolerance: 1e-12,
                max_iterations: 5000,
            },
        )
        .unwrap();
        assert!(rep.max_error < 1e-5, "{rep:?}");
    }
}
