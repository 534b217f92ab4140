//! Untangling a grid map: the grid of the cube's nodes, mapped into the part with its
//! boundary nodes fixed, is split into tetrahedra (six per cell, along the main diagonal), and
//! the inside nodes are moved to minimise a barrier energy that is finite for inverted
//! tetrahedra and falls as they turn right side out (Garanzha et al., "Foldover-free maps in
//! 50 lines of code", 2021): per tetrahedron with Jacobian J and D = det J,
//!
//! f = (1 - theta) tr(J^T J) / chi(D)^(2/3) + theta (D^2 + 1) / chi(D),
//! chi(D) = (D + sqrt(eps^2 + D^2)) / 2,
//!
//! minimised by L-BFGS for a falling sequence of eps (their update rule). The first term keeps
//! the tetrahedra's shapes, the second their volumes; the map's own volume is scaled to the
//! reference's so that D = 1 is a tetrahedron of its share of the part.

use glam::{DMat3, DVec3};
use rayon::prelude::*;

/// The weight of the volume term against the shape term.
const THETA: f64 = 1.0 / 8.0;

/// What untangling did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UntangleReport {
    /// Tetrahedra of the grid with a corner inside (the others cannot move), and how many
    /// of them were inverted (D <= 0) before and after.
    pub tetrahedra: usize,
    /// Inverted before.
    pub inverted_before: usize,
    /// Inverted after.
    pub inverted_after: usize,
    /// Tetrahedra with every corner on the boundary (across the cube's edges, where the
    /// cells' diagonals cross them).
    pub fixed: usize,
    /// Of those, inverted by the boundary map itself: a cube's edge maps onto a smooth
    /// surface, so they are flat there, of either sign.
    pub fixed_inverted: usize,
    /// Outer (eps) iterations and L-BFGS iterations in all.
    pub outer: usize,
    /// L-BFGS iterations.
    pub iterations: usize,
}

/// The tetrahedra of an n^3 grid (node q = (i n + j) n + k), each with its reference edge
/// matrix's inverse (in units of the grid spacing).
fn tetrahedra(n: usize) -> (Vec<[u32; 4]>, Vec<u8>, [DMat3; 6]) {
    let unit = [DVec3::X, DVec3::Y, DVec3::Z];
    // Per permutation: the corner offsets in order, turned to positive orientation.
    let mut corners = [[DVec3::ZERO; 4]; 6];
    let mut inv = [DMat3::IDENTITY; 6];
    for (p, perm) in crate::extract::KUHN_PATHS.iter().enumerate() {
        let v1 = unit[perm[0]];
        let v2 = v1 + unit[perm[1]];
        let mut c = [DVec3::ZERO, v1, v2, DVec3::ONE];
        let r = DMat3::from_cols(c[1], c[2], c[3]);
        if r.determinant() < 0.0 {
            c.swap(1, 2);
        }
        corners[p] = c;
        inv[p] = DMat3::from_cols(c[1], c[2], c[3]).inverse();
    }
    let id = |i: usize, j: usize, k: usize| ((i * n + j) * n + k) as u32;
    let mut tets = Vec::with_capacity(6 * (n - 1).pow(3));
    let mut kind = Vec::with_capacity(6 * (n - 1).pow(3));
    for i in 0..n - 1 {
        for j in 0..n - 1 {
            for k in 0..n - 1 {
                for (p, c) in corners.iter().enumerate() {
                    tets.push(c.map(|o| id(i + o.x as usize, j + o.y as usize, k + o.z as usize)));
                    kind.push(p as u8);
                }
            }
        }
    }
    (tets, kind, inv)
}

fn chi(d: f64, eps: f64) -> f64 {
    0.5 * (d + (eps * eps + d * d).sqrt())
}

struct Problem {
    tets: Vec<[u32; 4]>,
    kind: Vec<u8>,
    inv: [DMat3; 6],
    free: Vec<bool>,
}

impl Problem {
    fn jacobian(&self, x: &[DVec3], t: usize) -> DMat3 {
        let [a, b, c, d] = self.tets[t].map(|i| x[i as usize]);
        DMat3::from_cols(b - a, c - a, d - a) * self.inv[self.kind[t] as usize]
    }

    fn dets(&self, x: &[DVec3]) -> Vec<f64> {
        (0..self.tets.len())
            .into_par_iter()
            .map(|t| self.jacobian(x, t).determinant())
            .collect()
    }

    /// One tetrahedron's energy and its gradient at its four corners.
    #[inline]
    fn element(&self, x: &[DVec3], t: usize, eps: f64) -> (f64, [DVec3; 4]) {
        let j = self.jacobian(x, t);
        let d = j.determinant();
        let c = chi(d, eps);
        let c13 = c.cbrt();
        let c23 = c13 * c13;
        let tr = j.x_axis.length_squared() + j.y_axis.length_squared() + j.z_axis.length_squared();
        let f = (1.0 - THETA) * tr / c23 + THETA * (d * d + 1.0) / c;
        // d f / d J = (1 - theta) 2 J / chi^(2/3) + (d f / d D) cof(J).
        let dchi = c / (eps * eps + d * d).sqrt();
        let df_dd = (1.0 - THETA) * tr * (-2.0 / 3.0) * dchi / (c23 * c)
            + THETA * (2.0 * d / c - (d * d + 1.0) * dchi / (c * c));
        let cof = DMat3::from_cols(
            j.y_axis.cross(j.z_axis),
            j.z_axis.cross(j.x_axis),
            j.x_axis.cross(j.y_axis),
        );
        let g = j * (2.0 * (1.0 - THETA) / c23) + cof * df_dd;
        // J = X B: d f / d X = g B^T, columns for corners 1..3, minus their sum for 0.
        let gx = g * self.inv[self.kind[t] as usize].transpose();
        let (g1, g2, g3) = (gx.x_axis, gx.y_axis, gx.z_axis);
        (f, [-(g1 + g2 + g3), g1, g2, g3])
    }

    /// The energy, and with `grad` its gradient (zero on fixed nodes). Summed in
    /// [`SHARES`] fixed shares of the tetrahedra, each in order, then the shares in order: the
    /// same bits whatever the threads and their schedule.
    fn energy(&self, x: &[DVec3], eps: f64, grad: Option<&mut [DVec3]>) -> f64 {
        let with_grad = grad.is_some();
        let per = self.tets.len().div_ceil(SHARES);
        let parts: Vec<(f64, Vec<DVec3>)> = (0..SHARES)
            .into_par_iter()
            .map(|s| {
                let mut g = if with_grad {
                    vec![DVec3::ZERO; x.len()]
                } else {
                    Vec::new()
                };
                let mut e = 0.0;
                for t in s * per..((s + 1) * per).min(self.tets.len()) {
                    let (f, gt) = self.element(x, t, eps);
                    e += f;
                    if with_grad {
                        for (k, &v) in self.tets[t].iter().enumerate() {
                            g[v as usize] += gt[k];
                        }
                    }
                }
                (e, g)
            })
            .collect();
        let e = parts.iter().map(|p| p.0).sum();
        if let Some(grad) = grad {
            grad.par_iter_mut().enumerate().for_each(|(v, g)| {
                *g = if self.free[v] {
                    parts.iter().map(|p| p.1[v]).sum()
                } else {
                    DVec3::ZERO
                };
            });
        }
        e
    }
}

/// The shares of tetrahedra the energy is summed in.
const SHARES: usize = 4;

/// A dot product over all nodes, summed in fixed chunks (the same bits whatever the
/// schedule).
fn dot(a: &[DVec3], b: &[DVec3]) -> f64 {
    let parts: Vec<f64> = a
        .par_chunks(4096)
        .zip(b.par_chunks(4096))
        .map(|(a, b)| a.iter().zip(b).map(|(x, y)| x.dot(*y)).sum::<f64>())
        .collect();
    parts.iter().sum()
}

/// L-BFGS (memory 8, backtracking line search) on the free nodes of `x`.
fn lbfgs(pb: &Problem, x: &mut [DVec3], eps: f64, iterations: usize) -> usize {
    let m = 8;
    let nvar = x.len();
    let mut g = vec![DVec3::ZERO; nvar];
    let mut e = pb.energy(x, eps, Some(&mut g));
    let mut hist: Vec<(Vec<DVec3>, Vec<DVec3>, f64)> = Vec::new();
    let mut trial = vec![DVec3::ZERO; nvar];
    let mut g_new = vec![DVec3::ZERO; nvar];
    for it in 0..iterations {
        // Two-loop recursion: d = -H g.
        let mut q = g.clone();
        let mut alphas = Vec::with_capacity(hist.len());
        for (s, y, rho) in hist.iter().rev() {
            let a = rho * dot(s, &q);
            q.par_iter_mut().zip(y).for_each(|(q, y)| *q -= *y * a);
            alphas.push(a);
        }
        let gamma = hist
            .last()
            .map_or(1.0 / dot(&g, &g).sqrt().max(1e-300), |(s, y, _)| {
                dot(s, y) / dot(y, y)
            });
        q.par_iter_mut().for_each(|q| *q *= gamma);
        for ((s, y, rho), a) in hist.iter().zip(alphas.iter().rev()) {
            let b = rho * dot(y, &q);
            q.par_iter_mut()
                .zip(s)
                .for_each(|(q, s)| *q += *s * (a - b));
        }
        let slope = -dot(&g, &q);
        if slope >= 0.0 {
            // Not a descent direction: start the memory over.
            hist.clear();
            continue;
        }
        let mut step = 1.0;
        let mut accepted = false;
        for _ in 0..40 {
            trial
                .par_iter_mut()
                .zip(&*x)
                .zip(&q)
                .for_each(|((t, &x), &q)| *t = x - q * step);
            let e_new = pb.energy(&trial, eps, Some(&mut g_new));
            if e_new.is_finite() && e_new <= e + 1e-4 * step * slope {
                let s: Vec<DVec3> = trial.iter().zip(&*x).map(|(a, b)| *a - *b).collect();
                let y: Vec<DVec3> = g_new.iter().zip(&g).map(|(a, b)| *a - *b).collect();
                let sy = dot(&s, &y);
                if sy > 1e-300 {
                    hist.push((s, y, 1.0 / sy));
                    if hist.len() > m {
                        hist.remove(0);
                    }
                }
                x.copy_from_slice(&trial);
                std::mem::swap(&mut g, &mut g_new);
                let rel = (e - e_new) / e.abs().max(1e-300);
                e = e_new;
                accepted = true;
                if rel < 1e-9 {
                    return it + 1;
                }
                break;
            }
            step *= 0.5;
        }
        if !accepted {
            return it + 1;
        }
    }
    iterations
}

/// Untangles the n^3 grid map `x` (node q = (i n + j) n + k for u, v, w), its boundary nodes
/// fixed: the inside nodes move so that, where it can be done, every tetrahedron has the
/// orientation most of them have.
pub fn untangle(x: &mut [DVec3], n: usize) -> UntangleReport {
    let (tets, kind, inv) = tetrahedra(n);
    let boundary = |q: usize| {
        let (i, j, k) = (q / (n * n), q / n % n, q % n);
        i == 0 || j == 0 || k == 0 || i == n - 1 || j == n - 1 || k == n - 1
    };
    let free: Vec<bool> = (0..x.len()).map(|q| !boundary(q)).collect();
    // Tetrahedra with every corner on the boundary cannot move (they lie across the cube's
    // edges, where the Kuhn diagonals cross): left out, and counted apart.
    let (fixed_tets, movable): (Vec<usize>, Vec<usize>) =
        (0..tets.len()).partition(|&t| tets[t].iter().all(|&v| !free[v as usize]));
    let fixed_inverted = fixed_tets
        .iter()
        .filter(|&&t| {
            let [a, b, c, d] = tets[t].map(|i| x[i as usize]);
            DMat3::from_cols(b - a, c - a, d - a).determinant()
                * inv[kind[t] as usize].determinant()
                <= 0.0
        })
        .count();
    let tets: Vec<[u32; 4]> = movable.iter().map(|&t| tets[t]).collect();
    let kind: Vec<u8> = movable.iter().map(|&t| kind[t]).collect();
    let pb = Problem {
        tets,
        kind,
        inv,
        free,
    };
    // Work on a copy turned to positive orientation and scaled to the reference's volume
    // (the grid spacing is 1 in the reference, so the cube is (n - 1)^3).
    let sum: f64 = pb.dets(x).iter().sum();
    let mirror = if sum < 0.0 { -1.0 } else { 1.0 };
    let volume = (sum.abs() / 6.0).max(f64::MIN_POSITIVE);
    let scale = ((n - 1).pow(3) as f64 / volume).cbrt();
    let centre = x.iter().copied().sum::<DVec3>() / x.len() as f64;
    let to = |p: DVec3| {
        let d = (p - centre) * scale;
        DVec3::new(mirror * d.x, d.y, d.z)
    };
    let mut y: Vec<DVec3> = x.iter().map(|&p| to(p)).collect();
    let inverted = |y: &[DVec3]| pb.dets(y).iter().filter(|&&d| d <= 0.0).count();
    let before = inverted(&y);
    if before == 0 {
        return UntangleReport {
            tetrahedra: pb.tets.len(),
            fixed: fixed_tets.len(),
            fixed_inverted,
            inverted_before: 0,
            inverted_after: 0,
            outer: 0,
            iterations: 0,
        };
    }
    let min_det = |y: &[DVec3]| pb.dets(y).into_iter().fold(f64::INFINITY, f64::min);
    let mut eps = {
        let d = min_det(&y).min(0.0);
        (1e-12 + 0.04 * d * d).sqrt()
    };
    let mut iterations = 0;
    let mut outer = 0;
    let mut e_prev = pb.energy(&y, eps, None);
    let mut best = (before, y.clone());
    let mut stalled = 0;
    for _ in 0..30 {
        outer += 1;
        iterations += lbfgs(&pb, &mut y, eps, 50);
        let e = pb.energy(&y, eps, None);
        let dmin = min_det(&y);
        let sigma = (1.0 - e / e_prev).max(0.1);
        let mu = (1.0 - sigma) * chi(dmin, eps);
        // Their rule, but falling at least by half each time: a tetrahedron that cannot be
        // turned (where the boundary itself is tangled) would hold eps up forever.
        eps = if dmin < mu {
            (2.0 * (mu * (mu - dmin)).sqrt()).min(0.5 * eps)
        } else {
            1e-10
        };
        let now = inverted(&y);
        if now < best.0 {
            best = (now, y.clone());
            stalled = 0;
        } else {
            stalled += 1;
        }
        let e_next = pb.energy(&y, eps, None);
        let settled = dmin > 0.0 && (e_prev - e).abs() < 1e-3 * e.abs();
        e_prev = e_next;
        if settled || stalled >= 3 || now == 0 {
            break;
        }
    }
    let (after, y) = if inverted(&y) <= best.0 {
        (inverted(&y), y)
    } else {
        best
    };
    // Back, the inside nodes only: the boundary keeps its bits.
    for ((p, &q), &f) in x.iter_mut().zip(&y).zip(&pb.free) {
        if f {
            *p = centre + DVec3::new(mirror * q.x, q.y, q.z) / scale;
        }
    }
    UntangleReport {
        tetrahedra: pb.tets.len(),
        fixed: fixed_tets.len(),
        fixed_inverted,
        inverted_before: before,
        inverted_after: after,
        outer,
        iterations,
    }
}

#[cfg(test)]
mod test {
    use super::*;

    /// The gradient against central differences, on a perturbed grid with inverted
    /// tetrahedra.
    #[test]
    fn the_gradient_is_the_energy_s_derivative() {
        let n = 4;
        let (tets, kind, inv) = tetrahedra(n);
        let mut x: Vec<DVec3> = (0..n * n * n)
            .map(|q| DVec3::new((q / 16) as f64, (q / 4 % 4) as f64, (q % 4) as f64))
            .collect();
        // Fold one inside node through its neighbours.
        x[21] += DVec3::new(1.7, -0.4, 0.9);
        let pb = Problem {
            tets,
            kind,
            inv,
            free: vec![true; x.len()],
        };
        assert!(pb.dets(&x).iter().any(|&d| d <= 0.0));
        let eps = 0.3;
        let mut g = vec![DVec3::ZERO; x.len()];
        pb.energy(&x, eps, Some(&mut g));
        for q in [0usize, 21, 42, 63] {
            for a in 0..3 {
                let h = 1e-6;
                let mut xp = x.clone();
                xp[q][a] += h;
                let mut xm = x.clone();
                xm[q][a] -= h;
                let fd = (pb.energy(&xp, eps, None) - pb.energy(&xm, eps, None)) / (2.0 * h);
                assert!(
                    (fd - g[q][a]).abs() < 1e-5 * (1.0 + fd.abs()),
                    "node {q} axis {a}: {fd} vs {}",
                    g[q][a]
                );
            }
        }
    }

    /// A grid whose inside is scrambled is untangled: every tetrahedron turns positive, the
    /// boundary does not move.
    #[test]
    fn a_scrambled_cube_is_untangled_with_its_boundary_fixed() {
        let n = 7;
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let t = |i: usize| i as f64 / (n - 1) as f64;
        let mut x: Vec<DVec3> = (0..n * n * n)
            .map(|q| DVec3::new(t(q / (n * n)), t(q / n % n), t(q % n)))
            .collect();
        let fixed = x.clone();
        let inside = |q: usize| {
            let c = [q / (n * n), q / n % n, q % n];
            c.iter().all(|&c| c > 0 && c < n - 1)
        };
        for (q, p) in x.iter_mut().enumerate() {
            if inside(q) {
                *p += DVec3::new(rnd(), rnd(), rnd()) * 0.5;
            }
        }
        // The same bits on one thread as on three.
        let on = |threads: usize| {
            let mut y = x.clone();
            crate::on_threads(threads, || untangle(&mut y, n));
            y
        };
        assert_eq!(on(1), on(3));
        let r = untangle(&mut x, n);
        assert!(r.inverted_before > 50, "{r:?}");
        assert_eq!(r.inverted_after, 0, "{r:?}");
        for (q, (a, b)) in x.iter().zip(&fixed).enumerate() {
            if !inside(q) {
                assert_eq!(a, b);
            }
        }
    }
}
