//! The authors' filling method as their code runs it (SPEC-authors.md, section 2), for
//! comparison with porospline's ([`super::TdfMethod::Fill`]):
//!
//! 1. a 101^3 node grid at i/100; the boundary nodes mapped through the TBSS and each boundary
//!    quad split along its 00-11 diagonal into a closed triangle mesh;
//! 2. the signed mean curvature of that mesh at each boundary node, from the vertex normal n
//!    (the normalized sum of the unit face normals) and the one-ring offsets d:
//!    H = (max + min) / 2 of -2 (n . d) / |d|^2;
//! 3. boundary nodes set to H, inner nodes to 0, then Gauss-Seidel smoothing in place (i, j, k
//!    ascending): 5 passes over the boundary (a face node the mean of its 8 in-face neighbours,
//!    an edge node of its 2 edge and 2 adjacent face neighbours, a corner of its 7 cube
//!    neighbours), then 5 over the inner nodes (each the mean of its 26 neighbours); this is
//!    not converged;
//! 4. |value| mapped linearly from [min, the value below the top 5 %] onto the valid range, the
//!    top 5 % set to its high end;
//! 5. 10 plain LSPIA iterations from zero onto cubic controls with uniform clamped knots,
//!    never clamped (the result leaves the valid range).
//!
//! porospline's own filling solves the Laplace equation exactly and maps robustly instead.

use super::{Result, TdfError};
use crate::bspline::{lspia_refine, BSplineVolume, FitOptions, FitReport, GridData, KnotVector};
use crate::tbss::{unit_grid, Tbss};

/// Nodes per axis of the authors' grid.
pub const AUTHORS_NODES: usize = 101;

/// Their smoothing passes (boundary, then inner).
pub const AUTHORS_PASSES: usize = 5;

/// Their LSPIA iterations.
pub const AUTHORS_ITERATIONS: usize = 10;

/// The share of values their map sends to the high end.
pub const AUTHORS_TAIL: f64 = 0.05;

/// What the authors' filling gives.
#[derive(Debug, Clone)]
pub struct AuthorsFill {
    /// The fitted spline (control values unclamped, as theirs).
    pub spline: BSplineVolume<f64>,
    /// The mapped grid values it was fitted to (101^3).
    pub grid: GridData<f64>,
    /// The 10 iterations' fit.
    pub fit: FitReport,
    /// The share of inner nodes within 0.01 of the valid range's low end after the map.
    pub inner_at_low_end: f64,
    /// The smallest and largest boundary mean curvature (physical units).
    pub curvature_range: (f64, f64),
}

/// The signed mean curvature at the boundary nodes of the `n`^3 grid (node index -> value),
/// computed on the triangulated boundary as the authors do.
pub fn boundary_mean_curvature(tbss: &Tbss, n: usize) -> Vec<(usize, f64)> {
    use rayon::prelude::*;
    let m = n - 1;
    let flat = |i: usize, j: usize, k: usize| (i * n + j) * n + k;
    let on_boundary =
        |i: usize, j: usize, k: usize| i == 0 || j == 0 || k == 0 || i == m || j == m || k == m;
    // Boundary vertices: grid index -> vertex id.
    let mut id = vec![u32::MAX; n * n * n];
    let mut nodes = Vec::new();
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                if on_boundary(i, j, k) {
                    id[flat(i, j, k)] = nodes.len() as u32;
                    nodes.push([i, j, k]);
                }
            }
        }
    }
    let params = unit_grid(n);
    let pos: Vec<glam::DVec3> = nodes
        .par_iter()
        .map(|&[i, j, k]| tbss.eval(params[i], params[j], params[k]))
        .collect();
    // Triangles, outward in the parameter cube, each quad split along its 00-11 diagonal.
    let mut tris: Vec<[u32; 3]> = Vec::new();
    for axis in 0..3 {
        let (b, c) = match axis {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        for high in [false, true] {
            // (e_b x e_c) . e_axis is +1 for axes 0 and 2, -1 for axis 1; outward is + on the
            // high face.
            let natural = if axis == 1 { -1 } else { 1 };
            let flip = (natural > 0) != high;
            for s in 0..m {
                for t in 0..m {
                    let node = |ds: usize, dt: usize| {
                        let mut q = [0usize; 3];
                        q[axis] = if high { m } else { 0 };
                        q[b] = s + ds;
                        q[c] = t + dt;
                        id[flat(q[0], q[1], q[2])]
                    };
                    let (p00, p10, p11, p01) = (node(0, 0), node(1, 0), node(1, 1), node(0, 1));
                    for tri in [[p00, p10, p11], [p00, p11, p01]] {
                        tris.push(if flip { [tri[0], tri[2], tri[1]] } else { tri });
                    }
                }
            }
        }
    }
    // Vertex normals: the normalized sum of unit face normals; one-rings from the edges.
    let mut normal = vec![glam::DVec3::ZERO; nodes.len()];
    let mut ring: Vec<Vec<u32>> = vec![Vec::new(); nodes.len()];
    for t in &tris {
        let [a, b, c] = t.map(|x| pos[x as usize]);
        let f = (b - a).cross(c - a);
        let len = f.length();
        for e in 0..3 {
            let (x, y) = (t[e] as usize, t[(e + 1) % 3]);
            if len > 0.0 {
                normal[x] += f / len;
            }
            if !ring[x].contains(&y) {
                ring[x].push(y);
            }
            if !ring[y as usize].contains(&t[e]) {
                ring[y as usize].push(t[e]);
            }
        }
    }
    (0..nodes.len())
        .into_par_iter()
        .map(|v| {
            let nv = normal[v].normalize_or_zero();
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for &w in &ring[v] {
                let d = pos[w as usize] - pos[v];
                let l2 = d.length_squared();
                if l2 > 0.0 {
                    let kappa = -2.0 * nv.dot(d) / l2;
                    lo = lo.min(kappa);
                    hi = hi.max(kappa);
                }
            }
            let h = if lo.is_finite() { 0.5 * (lo + hi) } else { 0.0 };
            let [i, j, k] = nodes[v];
            (flat(i, j, k), h)
        })
        .collect()
}

/// Gauss-Seidel smoothing of the boundary nodes, in place, i, j, k ascending (module docs).
fn smooth_outer(x: &mut [f64], n: usize) {
    let m = n - 1;
    let flat = |i: usize, j: usize, k: usize| (i * n + j) * n + k;
    let ext = |a: usize| a == 0 || a == m;
    // One step inward from an extreme index.
    let inward = |a: usize| if a == 0 { 1 } else { m - 1 };
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let q = [i, j, k];
                let fixed: Vec<usize> = (0..3).filter(|&a| ext(q[a])).collect();
                let (sum, count) = match fixed.len() {
                    0 => continue,
                    1 => {
                        // A face node: its 8 neighbours in the face.
                        let a = fixed[0];
                        let free: Vec<usize> = (0..3).filter(|&b| b != a).collect();
                        let mut s = 0.0;
                        for ds in [-1i64, 0, 1] {
                            for dt in [-1i64, 0, 1] {
                                if ds == 0 && dt == 0 {
                                    continue;
                                }
                                let mut p = q;
                                p[free[0]] = (p[free[0]] as i64 + ds) as usize;
                                p[free[1]] = (p[free[1]] as i64 + dt) as usize;
                                s += x[flat(p[0], p[1], p[2])];
                            }
                        }
                        (s, 8.0)
                    }
                    2 => {
                        // An edge node: its 2 edge neighbours and 2 adjacent face nodes.
                        let free = (0..3).find(|a| !fixed.contains(a)).expect("one free axis");
                        let mut s = 0.0;
                        for d in [-1i64, 1] {
                            let mut p = q;
                            p[free] = (p[free] as i64 + d) as usize;
                            s += x[flat(p[0], p[1], p[2])];
                        }
                        for &a in &fixed {
                            let mut p = q;
                            p[a] = inward(p[a]);
                            s += x[flat(p[0], p[1], p[2])];
                        }
                        (s, 4.0)
                    }
                    _ => {
                        // A corner: its 7 cube neighbours (one of them inner).
                        let mut s = 0.0;
                        for c in 1..8usize {
                            let mut p = q;
                            for (a, pa) in p.iter_mut().enumerate() {
                                if c >> a & 1 == 1 {
                                    *pa = inward(*pa);
                                }
                            }
                            s += x[flat(p[0], p[1], p[2])];
                        }
                        (s, 7.0)
                    }
                };
                x[flat(i, j, k)] = sum / count;
            }
        }
    }
}

/// Gauss-Seidel smoothing of the inner nodes (each the mean of its 26 neighbours), in place.
fn smooth_inner(x: &mut [f64], n: usize) {
    let flat = |i: usize, j: usize, k: usize| (i * n + j) * n + k;
    for i in 1..n - 1 {
        for j in 1..n - 1 {
            for k in 1..n - 1 {
                let mut s = 0.0;
                for a in i - 1..=i + 1 {
                    for b in j - 1..=j + 1 {
                        for c in k - 1..=k + 1 {
                            s += x[flat(a, b, c)];
                        }
                    }
                }
                x[flat(i, j, k)] = (s - x[flat(i, j, k)]) / 26.0;
            }
        }
    }
}

/// The authors' filling of `tbss` (module docs), mapped onto `valid` and fitted onto
/// `control`^3 cubic controls.
pub fn authors_fill(tbss: &Tbss, valid: (f64, f64), control: usize) -> Result<AuthorsFill> {
    let (grid, inner_at_low_end, curvature_range) = authors_grid(tbss, valid);
    let knots = KnotVector::clamped_uniform(3, control).map_err(|source| TdfError::Fit {
        field: "tdf.control",
        source,
    })?;
    let mut spline = BSplineVolume::new(
        [knots.clone(), knots.clone(), knots],
        vec![0.0; control * control * control],
    )
    .map_err(|source| TdfError::Fit {
        field: "tdf.control",
        source,
    })?;
    let fit = lspia_refine(
        &mut spline,
        &grid,
        FitOptions {
            tolerance: 0.0,
            max_iterations: AUTHORS_ITERATIONS,
        },
    );
    Ok(AuthorsFill {
        spline,
        grid,
        fit,
        inner_at_low_end,
        curvature_range,
    })
}

/// Steps 1 to 4 of the authors' filling (module docs): the 101^3 grid values mapped onto
/// `valid`, the share of inner nodes within 0.01 of its low end, and the range of H.
pub fn authors_grid(tbss: &Tbss, valid: (f64, f64)) -> (GridData<f64>, f64, (f64, f64)) {
    let n = AUTHORS_NODES;
    let mut x = vec![0.0; n * n * n];
    let curvature = boundary_mean_curvature(tbss, n);
    let mut curvature_range = (f64::INFINITY, f64::NEG_INFINITY);
    for &(i, h) in &curvature {
        x[i] = h;
        curvature_range = (curvature_range.0.min(h), curvature_range.1.max(h));
    }
    for _ in 0..AUTHORS_PASSES {
        smooth_outer(&mut x, n);
    }
    for _ in 0..AUTHORS_PASSES {
        smooth_inner(&mut x, n);
    }
    // zoom_TDF: |value| from [min, the value below the top 5 %] onto the valid range.
    let total = x.len();
    let mut a: Vec<f64> = x.iter().map(|v| v.abs()).collect();
    let min = a.iter().copied().fold(f64::INFINITY, f64::min);
    let mut sorted = a.clone();
    let at = total - 1 - (AUTHORS_TAIL * total as f64).floor() as usize;
    let max = *sorted.select_nth_unstable_by(at, f64::total_cmp).1;
    let (lo, hi) = valid;
    for v in a.iter_mut() {
        let f = if max > min {
            ((*v - min) / (max - min)).min(1.0)
        } else {
            0.0
        };
        *v = lo + (hi - lo) * f;
    }
    let mut inner = 0usize;
    let mut low = 0usize;
    for i in 1..n - 1 {
        for j in 1..n - 1 {
            for k in 1..n - 1 {
                inner += 1;
                if a[(i * n + j) * n + k] - lo <= 0.01 {
                    low += 1;
                }
            }
        }
    }
    let grid = GridData {
        params: [unit_grid(n), unit_grid(n), unit_grid(n)],
        values: a,
    };
    (grid, low as f64 / inner as f64, curvature_range)
}

/// Pearson's correlation of two equally long lists (0 when either is constant).
pub fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()) as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa > 0.0 && sbb > 0.0 {
        sab / (saa * sbb).sqrt()
    } else {
        0.0
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn a_ball_like_box_corner_is_curved_and_a_face_is_flat() {
        // The unit cube's faces are flat: H = 0 inside the faces, nonzero only near the edges
        // and corners (where the one-ring bends over the edge).
        let tbss = crate::tbss::builtin("unit-cube").unwrap();
        let h = boundary_mean_curvature(&tbss, 11);
        let at = |i: usize, j: usize, k: usize| {
            h.iter()
                .find(|(x, _)| *x == (i * 11 + j) * 11 + k)
                .map(|x| x.1)
                .unwrap()
        };
        assert!(at(0, 5, 5).abs() < 1e-12, "{}", at(0, 5, 5));
        assert!(at(5, 10, 5).abs() < 1e-12);
        assert!(at(0, 0, 5).abs() > 1.0, "{}", at(0, 0, 5));
        assert_eq!(h.len(), 6 * 121 - 12 * 11 + 8);
        // The tube's outer wall (radius 20) has |H| near 1/(2 * 20) away from its edges.
        let tube = crate::tbss::builtin("tube").unwrap();
        let h = boundary_mean_curvature(&tube, 21);
        let mut found = false;
        for (i, v) in &h {
            let (a, b, c) = (i / 441, i / 21 % 21, i % 21);
            if a == 20 && (5..16).contains(&b) && (5..16).contains(&c) {
                found = true;
                assert!((v.abs() - 0.025).abs() < 0.004, "{v}");
            }
        }
        assert!(found);
    }

    #[test]
    fn correlation_of_a_line_is_one() {
        let a = [1.0, 2.0, 3.0, 4.0];
        assert!((correlation(&a, &[2.0, 4.0, 6.0, 8.0]) - 1.0).abs() < 1e-12);
        assert!((correlation(&a, &[8.0, 6.0, 4.0, 2.0]) + 1.0).abs() < 1e-12);
    }
}
