//! Diffusing boundary values into a grid: the discrete Laplace equation with the boundary fixed
//! (every inner vertex the mean of its six neighbours), solved by conjugate gradients.

use rayon::prelude::*;

/// How the Laplace solve ended.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LaplaceReport {
    /// Conjugate-gradient iterations.
    pub iterations: usize,
    /// Final max |mean of neighbours - value| over the inner vertices, relative to the range of
    /// the boundary values.
    pub relative_residual: f64,
}

/// The relative residual at which the Laplace solve stops.
pub const LAPLACE_TOLERANCE: f64 = 1e-10;

/// Replaces the inner values of the grid `values` (dims `n`, w fastest) by the harmonic
/// interpolation of its boundary values: the fixed point of Laplace smoothing.
pub fn laplace_fill(values: &mut [f64], n: [usize; 3]) -> LaplaceReport {
    let [na, nb, nc] = n;
    let idx = |a: usize, b: usize, c: usize| (a * nb + b) * nc + c;
    let inner = |a: usize, b: usize, c: usize| {
        a > 0 && b > 0 && c > 0 && a + 1 < na && b + 1 < nb && c + 1 < nc
    };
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
    // Unknowns are the inner values; A x = b with A = 6 I - (inner neighbours), b = boundary
    // neighbours' sum. Apply A on the full grid with boundary entries treated as zero.
    let total = values.len();
    let apply = |x: &[f64], out: &mut [f64]| {
        out.par_chunks_mut(nb * nc)
            .enumerate()
            .for_each(|(a, plane)| {
                for b in 0..nb {
                    for c in 0..nc {
                        let o = b * nc + c;
                        if !inner(a, b, c) {
                            plane[o] = 0.0;
                            continue;
                        }
                        let get = |a2: usize, b2: usize, c2: usize| {
                            if inner(a2, b2, c2) {
                                x[idx(a2, b2, c2)]
                            } else {
                                0.0
                            }
                        };
                        plane[o] = 6.0 * x[idx(a, b, c)]
                            - get(a - 1, b, c)
                            - get(a + 1, b, c)
                            - get(a, b - 1, c)
                            - get(a, b + 1, c)
                            - get(a, b, c - 1)
                            - get(a, b, c + 1);
                    }
                }
            });
    };
    let mut rhs = vec![0.0; total];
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
                rhs[idx(a, b, c)] = s;
            }
        }
    }
    // Start from the current inner values.
    let mut x: Vec<f64> = (0..total)
        .map(|i| {
            let (a, b, c) = (i / (nb * nc), i / nc % nb, i % nc);
            if inner(a, b, c) {
                values[i]
            } else {
                0.0
            }
        })
        .collect();
    let mut ax = vec![0.0; total];
    apply(&x, &mut ax);
    let mut r: Vec<f64> = rhs
        .par_iter()
        .zip(ax.par_iter())
        .map(|(b, a)| b - a)
        .collect();
    let mut p = r.clone();
    let mut rr: f64 = r.par_iter().map(|v| v * v).sum();
    let mut ap = vec![0.0; total];
    let mut iterations = 0;
    // The residual of "value = mean of neighbours" is |r| / 6.
    let max_res = |r: &[f64]| r.par_iter().map(|v| v.abs()).reduce(|| 0.0, f64::max) / 6.0 / scale;
    let mut res = max_res(&r);
    while res > LAPLACE_TOLERANCE && iterations < 10 * (na + nb + nc) * 10 {
        apply(&p, &mut ap);
        let pap: f64 = p.par_iter().zip(ap.par_iter()).map(|(a, b)| a * b).sum();
        if pap <= 0.0 {
            break;
        }
        let alpha = rr / pap;
        x.par_iter_mut()
            .zip(p.par_iter())
            .for_each(|(x, p)| *x += alpha * p);
        r.par_iter_mut()
            .zip(ap.par_iter())
            .for_each(|(r, a)| *r -= alpha * a);
        let rr_new: f64 = r.par_iter().map(|v| v * v).sum();
        let beta = rr_new / rr;
        rr = rr_new;
        p.par_iter_mut()
            .zip(r.par_iter())
            .for_each(|(p, r)| *p = r + beta * *p);
        iterations += 1;
        res = max_res(&r);
    }
    for (i, v) in values.iter_mut().enumerate() {
        let (a, b, c) = (i / (nb * nc), i / nc % nb, i % nc);
        if inner(a, b, c) {
            *v = x[i];
        }
    }
    LaplaceReport {
        iterations,
        relative_residual: res,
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
