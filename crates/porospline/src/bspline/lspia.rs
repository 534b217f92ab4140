//! LSPIA (least squares progressive iterative approximation, Deng & Lin 2014) and its
//! conjugate-gradient acceleration, for every fit in the crate.
//!
//! A fit is a [`Collocation`]: the linear map A from control values to values at the data
//! points, and its transpose. Global fits on a tensor grid ([`GridCollocation`]) and local
//! fits at scattered points (`super::local`) share the two iteration loops here and one
//! convergence test ([`settled`]); every buffer is allocated once per fit, not per iteration.

use rayon::prelude::*;

use super::grid_data::{check_data, norm_stats, rms, GridData};
use super::knots::{BasisTable, KnotVector};
use super::volume::{eval_grid_with, BSplineVolume, ControlValue, GridTables};
use super::Result;

/// When to stop LSPIA (plain or accelerated).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Stop when the RMS residual changes by less than this fraction between two iterations.
    pub tolerance: f64,
    /// Stop after this many iterations at the most.
    pub max_iterations: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            tolerance: 1e-6,
            max_iterations: 200,
        }
    }
}

/// What a fit did: iterations run and the final residuals of the returned spline.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FitReport {
    /// LSPIA iterations performed (0 for a direct solve).
    pub iterations: usize,
    /// Root-mean-square residual at the data points.
    pub rms_error: f64,
    /// Largest residual norm at the data points.
    pub max_error: f64,
    /// True when the tolerance, not the iteration cap, ended the iteration.
    pub converged: bool,
}

/// The collocation map of a fit: control values -> values at the data points (A), and its
/// transpose. Implementations keep their scratch buffers, so calls do not allocate.
pub(crate) trait Collocation<T: ControlValue> {
    /// `out = A x` (one value per data point).
    fn apply(&mut self, x: &[T], out: &mut [T]);
    /// `out = A^T d` (one value per control value).
    fn adjoint(&mut self, d: &[T], out: &mut [T]);
    /// LSPIA's denominators `sum_a N_i(t_a)`, one per control value (0: not in the support
    /// of any data point, so the value must not move).
    fn column_sums(&self) -> Vec<f64>;

    /// LSPIA's weights, the reciprocals of [`Collocation::column_sums`] (0 where that is 0).
    fn weights(&self) -> Vec<f64> {
        self.column_sums()
            .iter()
            .map(|&w| if w > 0.0 { 1.0 / w } else { 0.0 })
            .collect()
    }
}

/// The one convergence test of every LSPIA loop: the residual is below `floor`, or it changed
/// by at most `tolerance` of its previous value.
pub(crate) fn settled(previous: f64, rms: f64, tolerance: f64, floor: f64) -> bool {
    rms <= floor || (previous.is_finite() && (previous - rms).abs() <= tolerance * previous)
}

/// Plain LSPIA: `x += W A^T (b - A x)` until [`settled`] (absolute floor 1e-15) or the cap.
/// Values with weight 0 keep their bits. Returns the report of the final `x`.
pub(crate) fn plain_lspia<T: ControlValue>(
    op: &mut dyn Collocation<T>,
    x: &mut [T],
    targets: &[T],
    inv_den: &[f64],
    options: FitOptions,
) -> FitReport {
    projected_lspia(op, x, targets, inv_den, options, &|_| {})
}

/// [`plain_lspia`] with each moved value passed through `project` (the identity for plain
/// LSPIA, the clamp into a box for [`lspia_bounded`]).
fn projected_lspia<T: ControlValue>(
    op: &mut dyn Collocation<T>,
    x: &mut [T],
    targets: &[T],
    inv_den: &[f64],
    options: FitOptions,
    project: &(dyn Fn(&mut T) + Sync),
) -> FitReport {
    let mut residual = vec![T::default(); targets.len()];
    let mut step = vec![T::default(); x.len()];
    let mut previous = f64::INFINITY;
    let mut iterations = 0;
    loop {
        residual_into(op, x, targets, &mut residual);
        let now = rms(&residual);
        let converged = settled(previous, now, options.tolerance, 1e-15);
        if converged || iterations >= options.max_iterations {
            let (rms_error, max_error) = norm_stats(&residual);
            return FitReport {
                iterations,
                rms_error,
                max_error,
                converged,
            };
        }
        previous = now;
        op.adjoint(&residual, &mut step);
        x.par_iter_mut()
            .zip(step.par_iter().zip(inv_den.par_iter()))
            .for_each(|(c, (&s, &w))| {
                if w > 0.0 {
                    *c += s * w;
                    project(c);
                }
            });
        iterations += 1;
    }
}

/// `d = targets - A x`.
fn residual_into<T: ControlValue>(
    op: &mut dyn Collocation<T>,
    x: &[T],
    targets: &[T],
    d: &mut [T],
) {
    op.apply(x, d);
    d.par_iter_mut()
        .zip(targets.par_iter())
        .for_each(|(f, &t)| *f = t - *f);
}

/// Conjugate gradients on the normal equations A^T A x = A^T b, preconditioned by LSPIA's
/// weights `inv_den` (0 marks a control value that must not move, and keeps its bits).
/// Starts from `x` as given. Stops when [`settled`] (floor: `floor` times the largest target),
/// when the residual would rise (rounding, on an underdetermined system), or at the cap.
/// Returns the report of the final `x`.
pub(crate) fn preconditioned_cg<T: ControlValue>(
    op: &mut dyn Collocation<T>,
    x: &mut [T],
    targets: &[T],
    inv_den: &[f64],
    options: FitOptions,
    floor: f64,
) -> FitReport {
    let support: Vec<usize> = (0..x.len()).filter(|&i| inv_den[i] > 0.0).collect();
    let floor = floor
        * targets
            .iter()
            .map(|v| v.norm())
            .fold(0.0, f64::max)
            .max(1e-300);
    // Data residual d = b - A x, gradient r = A^T d, preconditioned z = W r.
    let mut d = vec![T::default(); targets.len()];
    residual_into(op, x, targets, &mut d);
    let mut ap = vec![T::default(); targets.len()];
    let mut trial = vec![T::default(); targets.len()];
    let mut r = vec![T::default(); x.len()];
    op.adjoint(&d, &mut r);
    let mut z = vec![T::default(); x.len()];
    for &i in &support {
        z[i] = r[i] * inv_den[i];
    }
    let mut p = z.clone();
    let mut rz: f64 = support.iter().map(|&i| r[i].dot(z[i])).sum();
    let rz0 = rz;
    let mut current = rms(&d);
    let mut q = vec![T::default(); x.len()];
    let mut iterations = 0;
    let mut converged = settled(f64::INFINITY, current, options.tolerance, floor);
    while !converged && iterations < options.max_iterations {
        op.apply(&p, &mut ap);
        op.adjoint(&ap, &mut q);
        let pq: f64 = support.iter().map(|&i| p[i].dot(q[i])).sum();
        if pq <= 0.0 || !pq.is_finite() {
            converged = true;
            break;
        }
        let alpha = rz / pq;
        // The residual only falls in exact arithmetic; if rounding makes it rise, stop.
        for ((t, &v), &a) in trial.iter_mut().zip(&d).zip(&ap) {
            *t = v - a * alpha;
        }
        let trial_rms = rms(&trial);
        if trial_rms > current {
            converged = true;
            break;
        }
        std::mem::swap(&mut d, &mut trial);
        for &i in &support {
            x[i] += p[i] * alpha;
            r[i] = r[i] - q[i] * alpha;
            z[i] = r[i] * inv_den[i];
        }
        iterations += 1;
        let rz_new: f64 = support.iter().map(|&i| r[i].dot(z[i])).sum();
        let previous = current;
        current = trial_rms;
        converged = settled(previous, current, options.tolerance, floor) || rz_new <= 1e-30 * rz0;
        let beta = if rz > 0.0 { rz_new / rz } else { 0.0 };
        rz = rz_new;
        for &i in &support {
            p[i] = z[i] + p[i] * beta;
        }
    }
    // Report the residual of the returned values themselves.
    residual_into(op, x, targets, &mut d);
    let (rms_error, max_error) = norm_stats(&d);
    FitReport {
        iterations,
        rms_error,
        max_error,
        converged,
    }
}

/// The collocation map of a tensor grid of data: evaluation and its transpose both use the
/// tensor-product structure, so each costs O(data * degree).
pub(crate) struct GridCollocation<T: ControlValue> {
    tables: GridTables,
    /// Control values per axis.
    dims: [usize; 3],
    /// Data values per axis.
    data: [usize; 3],
    /// A^T after the w contraction: (data u, data v, control w).
    by_w: Vec<T>,
    /// After the v contraction: (data u, control v, control w).
    by_vw: Vec<T>,
}

impl<T: ControlValue> GridCollocation<T> {
    /// The map of `vol`'s basis at the parameters of `data`.
    pub(crate) fn new(vol: &BSplineVolume<T>, data: &GridData<T>) -> Self {
        let tables = vol.grid_tables(&data.params[0], &data.params[1], &data.params[2], [0, 0, 0]);
        let [_, nv, nw] = vol.dims();
        let [da, db, _] = data.dims();
        GridCollocation {
            tables,
            dims: vol.dims(),
            data: data.dims(),
            by_w: vec![T::default(); da * db * nw],
            by_vw: vec![T::default(); da * nv * nw],
        }
    }
}

impl<T: ControlValue> Collocation<T> for GridCollocation<T> {
    fn apply(&mut self, x: &[T], out: &mut [T]) {
        let t = &self.tables;
        eval_grid_with(x, self.dims, [&t.u, &t.v, &t.w], [0, 0, 0], out);
    }

    /// `out[i,j,k] = sum_abc Nu_i(a) Nv_j(b) Nw_k(c) d[a,b,c]`, contracting w, then v, then u,
    /// in parallel over the data planes a.
    fn adjoint(&mut self, d: &[T], out: &mut [T]) {
        let [_, nv, nw] = self.dims;
        let [da, db, dc] = self.data;
        let t = &self.tables;
        self.by_w
            .par_chunks_mut(db * nw)
            .zip(self.by_vw.par_chunks_mut(nv * nw))
            .enumerate()
            .for_each(|(a, (lines, plane))| {
                lines.iter_mut().for_each(|x| *x = T::default());
                for b in 0..db {
                    let line = &mut lines[b * nw..(b + 1) * nw];
                    let row = &d[(a * db + b) * dc..(a * db + b + 1) * dc];
                    for (c, &val) in row.iter().enumerate() {
                        let f = t.w.first[c];
                        for (r, &n) in t.w.values(0, c).iter().enumerate() {
                            line[f + r] += val * n;
                        }
                    }
                }
                plane.iter_mut().for_each(|x| *x = T::default());
                for b in 0..db {
                    let line = &lines[b * nw..(b + 1) * nw];
                    let f = t.v.first[b];
                    for (r, &n) in t.v.values(0, b).iter().enumerate() {
                        let dst = &mut plane[(f + r) * nw..(f + r + 1) * nw];
                        for (x, &l) in dst.iter_mut().zip(line) {
                            *x += l * n;
                        }
                    }
                }
            });
        let by_vw = &self.by_vw;
        out.par_chunks_mut(nv * nw)
            .enumerate()
            .for_each(|(i, dst)| {
                dst.iter_mut().for_each(|x| *x = T::default());
                for a in 0..da {
                    let f = t.u.first[a];
                    if i < f || i > f + t.u.width - 1 {
                        continue;
                    }
                    let n = t.u.values(0, a)[i - f];
                    let src = &by_vw[a * nv * nw..(a + 1) * nv * nw];
                    for (x, &s) in dst.iter_mut().zip(src) {
                        *x += s * n;
                    }
                }
            });
    }

    fn column_sums(&self) -> Vec<f64> {
        let dims = self.dims;
        let sums = [
            axis_sums(&self.tables.u, dims[0]),
            axis_sums(&self.tables.v, dims[1]),
            axis_sums(&self.tables.w, dims[2]),
        ];
        let [nu, nv, nw] = dims;
        (0..nu * nv * nw)
            .map(|i| {
                let (a, b, c) = (i / (nv * nw), i / nw % nv, i % nw);
                sums[0][a] * sums[1][b] * sums[2][c]
            })
            .collect()
    }
}

/// `sum_a N_i(t_a)` for every basis function i of one axis.
fn axis_sums(t: &BasisTable, n: usize) -> Vec<f64> {
    let mut s = vec![0.0; n];
    for a in 0..t.len() {
        for (r, &v) in t.values(0, a).iter().enumerate() {
            s[t.first[a] + r] += v;
        }
    }
    s
}

/// The spline with knot vectors `bases` whose control values are interpolated trilinearly
/// from the data at the Greville abscissae: where every LSPIA fit starts.
fn initial_spline<T: ControlValue>(
    bases: [KnotVector; 3],
    data: &GridData<T>,
) -> Result<BSplineVolume<T>> {
    check_data(data)?;
    let [gu, gv, gw] = [
        bases[0].greville(),
        bases[1].greville(),
        bases[2].greville(),
    ];
    let mut init = Vec::with_capacity(gu.len() * gv.len() * gw.len());
    for &x in &gu {
        for &y in &gv {
            for &z in &gw {
                init.push(data.interpolate([x, y, z]));
            }
        }
    }
    BSplineVolume::new(bases, init)
}

/// Fits a B-spline with the given knot vectors to grid data by LSPIA.
///
/// Starts from control values interpolated trilinearly from the data at the Greville abscissae;
/// each step moves every control value by the basis-weighted mean of the residuals in its
/// support, `D_i = sum_a N_i(t_a) d_a / sum_a N_i(t_a)`. Both the evaluation and the weighted
/// sums use the tensor-product structure, so an iteration costs O(data * degree).
pub fn lspia<T: ControlValue>(
    bases: [KnotVector; 3],
    data: &GridData<T>,
    options: FitOptions,
) -> Result<(BSplineVolume<T>, FitReport)> {
    let mut vol = initial_spline(bases, data)?;
    let report = lspia_refine(&mut vol, data, options);
    Ok((vol, report))
}

/// LSPIA accelerated by conjugate gradients: the same weights `1 / sum_a N_i(t_a)` serve as a
/// diagonal preconditioner of the normal equations, and conjugate directions replace LSPIA's
/// plain steps. Same start, same limit (the least-squares fit), far fewer iterations; each
/// iteration costs one evaluation and one weighted sum, as in LSPIA.
pub fn lspia_cg<T: ControlValue>(
    bases: [KnotVector; 3],
    data: &GridData<T>,
    options: FitOptions,
) -> Result<(BSplineVolume<T>, FitReport)> {
    let mut vol = initial_spline(bases, data)?;
    let mut op = GridCollocation::new(&vol, data);
    let weights = op.weights();
    let report = preconditioned_cg(
        &mut op,
        vol.control_mut(),
        &data.values,
        &weights,
        options,
        1e-10,
    );
    Ok((vol, report))
}

/// Runs plain LSPIA iterations on an existing spline (all control values move).
pub fn lspia_refine<T: ControlValue>(
    vol: &mut BSplineVolume<T>,
    data: &GridData<T>,
    options: FitOptions,
) -> FitReport {
    let mut op = GridCollocation::new(vol, data);
    let weights = op.weights();
    plain_lspia(&mut op, vol.control_mut(), &data.values, &weights, options)
}

/// The least-squares fit whose control values lie in `[lo, hi]`: the unconstrained fit
/// (accelerated LSPIA) clamped into the bounds, then projected LSPIA steps, `x = clamp(x + W
/// A^T (b - A x))`, a projected gradient in the metric of LSPIA's weights (in which the box's
/// projection is the clamp), until the convergence test or the cap. It converges to the bounded optimum,
/// which clipping the unconstrained fit does not reach.
pub fn lspia_bounded(
    bases: [KnotVector; 3],
    data: &GridData<f64>,
    bounds: (f64, f64),
    options: FitOptions,
) -> Result<(BSplineVolume<f64>, FitReport, usize)> {
    let (mut vol, free) = lspia_cg(bases, data, options)?;
    let (lo, hi) = bounds;
    let outside = vol.control().iter().filter(|&&c| c < lo || c > hi).count();
    if outside == 0 {
        return Ok((vol, free, 0));
    }
    let mut op = GridCollocation::new(&vol, data);
    let weights = op.weights();
    let x = vol.control_mut();
    x.iter_mut().for_each(|c| *c = c.clamp(lo, hi));
    let fit = projected_lspia(&mut op, x, &data.values, &weights, options, &|c| {
        *c = c.clamp(lo, hi)
    });
    let report = FitReport {
        iterations: free.iterations + fit.iterations,
        ..fit
    };
    Ok((vol, report, outside))
}

#[cfg(test)]
mod test {
    use super::super::least_squares::least_squares;
    use super::super::test_data::{cubic, data};
    use super::*;

    #[test]
    fn the_bounded_fit_is_the_bounded_least_squares_optimum() {
        // An independent solve: the dense collocation matrix (columns from unit control
        // vectors), then coordinate descent with clamping on the normal equations (exact
        // minimization along each coordinate of a convex quadratic over a box) to convergence.
        let f =
            |u: f64, v: f64, w: f64| -0.8 + 0.8 * ((u - v).abs() + (v - w).abs() + (u - w).abs());
        let d = data(10, f);
        let bounds = (-0.8, 0.8);
        let options = FitOptions {
            tolerance: 1e-13,
            max_iterations: 100_000,
        };
        let (fit, rep, outside) = lspia_bounded(cubic(5), &d, bounds, options).unwrap();
        assert!(
            outside > 0,
            "the free fit leaves the bounds: the test needs that"
        );
        assert!(fit.control().iter().all(|&c| (-0.8..=0.8).contains(&c)));
        let m = fit.control().len();
        let g: Vec<f64> = d.params[0].clone();
        let mut cols = Vec::with_capacity(m);
        for i in 0..m {
            let mut unit = vec![0.0; m];
            unit[i] = 1.0;
            let b = BSplineVolume::new(cubic(5), unit).unwrap();
            cols.push(b.eval_grid(&g, &g, &g, [0, 0, 0]));
        }
        let b = &d.values;
        let ata: Vec<Vec<f64>> = (0..m)
            .map(|i| {
                (0..m)
                    .map(|j| cols[i].iter().zip(&cols[j]).map(|(x, y)| x * y).sum())
                    .collect()
            })
            .collect();
        let atb: Vec<f64> = (0..m)
            .map(|i| cols[i].iter().zip(b).map(|(x, y)| x * y).sum())
            .collect();
        let mut x = vec![0.0; m];
        for _ in 0..20_000 {
            for i in 0..m {
                let r: f64 = atb[i]
                    - (0..m)
                        .filter(|&j| j != i)
                        .map(|j| ata[i][j] * x[j])
                        .sum::<f64>();
                x[i] = (r / ata[i][i]).clamp(bounds.0, bounds.1);
            }
        }
        let worst = x
            .iter()
            .zip(fit.control())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-4, "control values differ by {worst}");
        // And the clipped free fit is worse.
        let (mut free, _) = lspia_cg(cubic(5), &d, options).unwrap();
        free.control_mut()
            .iter_mut()
            .for_each(|c| *c = c.clamp(bounds.0, bounds.1));
        let (clipped, _) = super::super::grid_residual(&free, &d);
        assert!(
            rep.rms_error < clipped,
            "{} vs clipped {clipped}",
            rep.rms_error
        );
    }

    #[test]
    fn lspia_converges_to_direct_least_squares() {
        let d = data(11, |u, v, w| {
            (6.0 * u).sin() * (4.0 * v).cos() + (w - 0.5).abs()
        });
        let (direct, drep) = least_squares(cubic(5), &d).unwrap();
        let (iter, rep) = lspia(
            cubic(5),
            &d,
            FitOptions {
                tolerance: 1e-14,
                max_iterations: 20000,
            },
        )
        .unwrap();
        assert!(rep.rms_error >= drep.rms_error - 1e-12);
        assert!((rep.rms_error - drep.rms_error).abs() < 1e-6 * drep.rms_error.max(1e-3));
        let diff = direct
            .control()
            .iter()
            .zip(iter.control())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(diff < 1e-4, "control values differ by {diff}");
    }

    #[test]
    fn accelerated_lspia_reaches_the_same_fit_in_fewer_iterations() {
        let d = data(11, |u, v, w| {
            (6.0 * u).sin() * (4.0 * v).cos() + (w - 0.5).abs()
        });
        let (direct, drep) = least_squares(cubic(5), &d).unwrap();
        let (cg, rep) = lspia_cg(
            cubic(5),
            &d,
            FitOptions {
                tolerance: 1e-12,
                max_iterations: 500,
            },
        )
        .unwrap();
        assert!(rep.iterations < 200, "{rep:?}");
        assert!(
            (rep.rms_error - drep.rms_error).abs() < 1e-9 * drep.rms_error.max(1e-3),
            "{rep:?} vs {drep:?}"
        );
        let diff = direct
            .control()
            .iter()
            .zip(cg.control())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(diff < 1e-6, "{diff}");
    }

    #[test]
    fn grid_adjoint_is_the_transpose_of_evaluation() {
        // <A x, d> = <x, A^T d> for random-ish x and d.
        let d = data(7, |u, v, w| u + v * w);
        let vol = BSplineVolume::new(cubic(5), vec![0.0; 125]).unwrap();
        let mut op = GridCollocation::new(&vol, &d);
        let x: Vec<f64> = (0..125).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
        let dd: Vec<f64> = (0..343).map(|i| ((i * 13) % 7) as f64 - 3.0).collect();
        let mut ax = vec![0.0; 343];
        let mut atd = vec![0.0; 125];
        op.apply(&x, &mut ax);
        op.adjoint(&dd, &mut atd);
        let lhs: f64 = ax.iter().zip(&dd).map(|(a, b)| a * b).sum();
        let rhs: f64 = x.iter().zip(&atd).map(|(a, b)| a * b).sum();
        assert!(
            (lhs - rhs).abs() < 1e-9 * lhs.abs().max(1.0),
            "{lhs} vs {rhs}"
        );
    }
}
