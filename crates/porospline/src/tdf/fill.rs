//! Diffusing boundary values into a grid: the discrete Laplace equation with the boundary fixed
//! (every inner vertex the mean of its six neighbours, the fixed point of Laplace smoothing),
//! solved directly by diagonalizing the 7-point Laplacian with discrete sine transforms.

use rayon::prelude::*;

/// How the Laplace solve ended.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LaplaceReport {
    /// Iterations (0: the solve is direct).
    pub iterations: usize,
    /// Final max |mean of neighbours - value| over the inner vertices, relative to the range of
    /// the boundary values.
    pub relative_residual: f64,
}

/// The relative residual the Laplace solve guarantees (it is direct; rounding leaves ~1e-14).
pub const LAPLACE_TOLERANCE: f64 = 1e-10;

/// The orthogonal sine transform of size m: `S[j][k] = sqrt(2/(m+1)) sin(pi (j+1)(k+1)/(m+1))`,
/// which diagonalizes tridiag(-1, 2, -1) with eigenvalues `2 - 2 cos(pi (k+1)/(m+1))`.
fn sine_basis(m: usize) -> (Vec<f64>, Vec<f64>) {
    let h = std::f64::consts::PI / (m + 1) as f64;
    let c = (2.0 / (m + 1) as f64).sqrt();
    let mut s = vec![0.0; m * m];
    for j in 0..m {
        for k in 0..m {
            s[j * m + k] = c * (h * ((j + 1) * (k + 1)) as f64).sin();
        }
    }
    let lambda = (0..m)
        .map(|k| 2.0 - 2.0 * (h * (k + 1) as f64).cos())
        .collect();
    (s, lambda)
}

/// Applies the symmetric matrix `s` (m x m) along `axis` of the array `x` with dims `d`.
fn apply_along(x: &mut [f64], d: [usize; 3], axis: usize, s: &[f64]) {
    let m = d[axis];
    let stride = match axis {
        0 => d[1] * d[2],
        1 => d[2],
        _ => 1,
    };
    // Lines along `axis`: the other two indices.
    let lines: Vec<usize> = (0..d[0] * d[1] * d[2])
        .filter(|&i| (i / stride) % m == 0)
        .collect();
    let results: Vec<Vec<f64>> = lines
        .par_iter()
        .map(|&start| {
            let line: Vec<f64> = (0..m).map(|j| x[start + j * stride]).collect();
            (0..m)
                .map(|k| {
                    s[k * m..(k + 1) * m]
                        .iter()
                        .zip(&line)
                        .map(|(a, b)| a * b)
                        .sum()
                })
                .collect()
        })
        .collect();
    for (&start, r) in lines.iter().zip(results) {
        for (j, v) in r.into_iter().enumerate() {
            x[start + j * stride] = v;
        }
    }
}

/// Replaces the inner values of the grid `values` (dims `n`, w fastest) by the harmonic
/// interpolation of its boundary values: the fixed point of Laplace smoothing.
pub fn laplace_fill(values: &mut [f64], n: [usize; 3]) -> LaplaceReport {
    let [na, nb, nc] = n;
    let idx = |a: usize, b: usize, c: usize| (a * nb + b) * nc + c;
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
            (l.min(x), h.max(x))
        });
    let scale = (hi - lo).abs().max(1e-300);
    if na < 3 || nb < 3 || nc < 3 {
        return LaplaceReport {
            iterations: 0,
            relative_residual: 0.0,
        };
    }
    let m = [na - 2, nb - 2, nc - 2];
    let inner = |a: usize, b: usize, c: usize| {
        a > 0 && b > 0 && c > 0 && a + 1 < na && b + 1 < nb && c + 1 < nc
    };
    // Right-hand side: the boundary neighbours of each inner vertex.
    let mut x = vec![0.0; m[0] * m[1] * m[2]];
    for a in 1..na - 1 {
        for b in 1..nb - 1 {
            for c in 1..nc - 1 {
                let mut s = 0.0;
                for (a2, b2, c2) in [
                    (a - 1, b, c),
                    (a + 1, b, c),
                    (a, b - 1, c),
                    (a, b + 1, c),
                    (a, b, c - 1),
                    (a, b, c + 1),
                ] {
                    if !inner(a2, b2, c2) {
                        s += values[idx(a2, b2, c2)];
                    }
                }
                x[((a - 1) * m[1] + b - 1) * m[2] + c - 1] = s;
            }
        }
    }
    let bases: Vec<(Vec<f64>, Vec<f64>)> = m.iter().map(|&k| sine_basis(k)).collect();
    for axis in 0..3 {
        apply_along(&mut x, m, axis, &bases[axis].0);
    }
    for a in 0..m[0] {
        for b in 0..m[1] {
            for c in 0..m[2] {
                x[(a * m[1] + b) * m[2] + c] /= bases[0].1[a] + bases[1].1[b] + bases[2].1[c];
            }
        }
    }
    for axis in 0..3 {
        apply_along(&mut x, m, axis, &bases[axis].0);
    }
    for a in 1..na - 1 {
        for b in 1..nb - 1 {
            for c in 1..nc - 1 {
                values[idx(a, b, c)] = x[((a - 1) * m[1] + b - 1) * m[2] + c - 1];
            }
        }
    }
    // The residual of the fixed point, measured.
    let mut res = 0.0f64;
    for a in 1..na - 1 {
        for b in 1..nb - 1 {
            for c in 1..nc - 1 {
                let mean = (values[idx(a - 1, b, c)]
                    + values[idx(a + 1, b, c)]
                    + values[idx(a, b - 1, c)]
                    + values[idx(a, b + 1, c)]
                    + values[idx(a, b, c - 1)]
                    + values[idx(a, b, c + 1)])
                    / 6.0;
                res = res.max((mean - values[idx(a, b, c)]).abs());
            }
        }
    }
    LaplaceReport {
        iterations: 0,
        relative_residual: res / scale,
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn reproduces_a_harmonic_function() {
        // u^2 - v^2 + 0.5 w + u v w is harmonic, and the 7-point Laplacian is exact on it.
        let n = [21, 17, 13];
        let f = |a: usize, b: usize, c: usize| {
            // Index coordinates: Laplace smoothing averages neighbours with equal weights.
            let (x, y, z) = (a as f64, b as f64, c as f64);
            x * x - y * y + 0.5 * z + x * y * z
        };
        let mut values = Vec::new();
        for a in 0..n[0] {
            for b in 0..n[1] {
                for c in 0..n[2] {
                    let boundary = a == 0
                        || b == 0
                        || c == 0
                        || a == n[0] - 1
                        || b == n[1] - 1
                        || c == n[2] - 1;
                    values.push(if boundary { f(a, b, c) } else { 0.0 });
                }
            }
        }
        let rep = laplace_fill(&mut values, n);
        assert!(rep.relative_residual <= LAPLACE_TOLERANCE, "{rep:?}");
        // And it is the fixed point of plain Laplace smoothing: one more sweep changes nothing.
        let mut worst_sweep = 0.0f64;
        for a in 1..n[0] - 1 {
            for b in 1..n[1] - 1 {
                for c in 1..n[2] - 1 {
                    let i = |a: usize, b: usize, c: usize| values[(a * n[1] + b) * n[2] + c];
                    let mean = (i(a - 1, b, c)
                        + i(a + 1, b, c)
                        + i(a, b - 1, c)
                        + i(a, b + 1, c)
                        + i(a, b, c - 1)
                        + i(a, b, c + 1))
                        / 6.0;
                    worst_sweep = worst_sweep.max((mean - i(a, b, c)).abs());
                }
            }
        }
        assert!(worst_sweep < 1e-9);
        let mut worst = 0.0f64;
        for a in 0..n[0] {
            for b in 0..n[1] {
                for c in 0..n[2] {
                    worst = worst.max((values[(a * n[1] + b) * n[2] + c] - f(a, b, c)).abs());
                }
            }
        }
        let range = 400.0 + 256.0;
        assert!(worst / range < 1e-8, "worst {worst}, {rep:?}");
    }
}
