//! Fitting trivariate B-splines to values on a tensor grid of parameters: LSPIA (least squares
//! progressive iterative approximation, Deng & Lin 2014), its local variant for edits, and a
//! direct separable least-squares solve.

use rayon::prelude::*;

use super::knots::{BasisTable, KnotVector};
use super::volume::{BSplineVolume, ControlValue};
use super::{BSplineError, Result};

/// Values on a tensor grid of parameters, w index fastest:
/// `values[(a * params[1].len() + b) * params[2].len() + c]`.
#[derive(Debug, Clone, PartialEq)]
pub struct GridData<T> {
    /// Increasing parameters along u, v and w.
    pub params: [Vec<f64>; 3],
    /// One value per grid vertex.
    pub values: Vec<T>,
}

impl<T: ControlValue> GridData<T> {
    /// The grid size along each axis.
    pub fn dims(&self) -> [usize; 3] {
        [
            self.params[0].len(),
            self.params[1].len(),
            self.params[2].len(),
        ]
    }

    /// Trilinear interpolation of the grid values at (u, v, w), clamped to the grid.
    pub fn interpolate(&self, x: [f64; 3]) -> T {
        let [_, nv, nw] = self.dims();
        let mut idx = [0usize; 3];
        let mut t = [0.0f64; 3];
        for axis in 0..3 {
            let p = &self.params[axis];
            if p.len() == 1 {
                idx[axis] = 0;
                t[axis] = 0.0;
                continue;
            }
            let xa = x[axis].clamp(p[0], p[p.len() - 1]);
            let mut i = p.partition_point(|&q| q <= xa).saturating_sub(1);
            i = i.min(p.len() - 2);
            idx[axis] = i;
            let h = p[i + 1] - p[i];
            t[axis] = if h > 0.0 { (xa - p[i]) / h } else { 0.0 };
        }
        let at = |a: usize, b: usize, c: usize| self.values[(a * nv + b) * nw + c];
        let step = |axis: usize| usize::from(self.params[axis].len() > 1);
        let (su, sv, sw) = (step(0), step(1), step(2));
        let mut acc = T::default();
        for da in 0..=su {
            for db in 0..=sv {
                for dc in 0..=sw {
                    let wa = if da == 1 {
                        t[0]
                    } else {
                        1.0 - t[0] * su as f64
                    };
                    let wb = if db == 1 {
                        t[1]
                    } else {
                        1.0 - t[1] * sv as f64
                    };
                    let wc = if dc == 1 {
                        t[2]
                    } else {
                        1.0 - t[2] * sw as f64
                    };
                    acc += at(idx[0] + da, idx[1] + db, idx[2] + dc) * (wa * wb * wc);
                }
            }
        }
        acc
    }
}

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

/// Residual statistics (rms, max) of a spline against grid data.
pub fn grid_residual<T: ControlValue>(vol: &BSplineVolume<T>, data: &GridData<T>) -> (f64, f64) {
    let fitted = vol.eval_grid(&data.params[0], &data.params[1], &data.params[2], [0, 0, 0]);
    residual_stats(&data.values, &fitted)
}

fn residual_stats<T: ControlValue>(target: &[T], fitted: &[T]) -> (f64, f64) {
    let (sum, max) = target
        .par_iter()
        .zip(fitted.par_iter())
        .map(|(&t, &f)| {
            let e = (t - f).norm();
            (e * e, e)
        })
        .reduce(|| (0.0, 0.0), |a, b| (a.0 + b.0, a.1.max(b.1)));
    ((sum / target.len().max(1) as f64).sqrt(), max)
}

fn check_data<T: ControlValue>(data: &GridData<T>) -> Result<()> {
    let n: usize = data.dims().iter().product();
    if n == 0 || data.values.len() != n {
        return Err(BSplineError::DataCount {
            expected: n,
            found: data.values.len(),
        });
    }
    if let Some(index) = data.values.iter().position(|v| !v.is_finite()) {
        return Err(BSplineError::NonFiniteData { index });
    }
    Ok(())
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
    let mut vol = BSplineVolume::new(bases, init)?;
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
    let (mut vol, _) = lspia(
        bases,
        data,
        FitOptions {
            tolerance: 0.0,
            max_iterations: 0,
        },
    )?;
    let tables = vol.grid_tables(&data.params[0], &data.params[1], &data.params[2], [0, 0, 0]);
    let dims = vol.dims();
    let [nu, nv, nw] = dims;
    let sums = [
        column_sums(&tables.u, dims[0]),
        column_sums(&tables.v, dims[1]),
        column_sums(&tables.w, dims[2]),
    ];
    let weight = |i: usize| {
        let (a, b, c) = (i / (nv * nw), i / nw % nv, i % nw);
        let den = sums[0][a] * sums[1][b] * sums[2][c];
        if den > 0.0 {
            1.0 / den
        } else {
            0.0
        }
    };
    let weights: Vec<f64> = (0..nu * nv * nw).map(weight).collect();
    let mut dir = vol.clone();
    let mut apply = |x: &[T], out: &mut [T]| {
        dir.control_mut().copy_from_slice(x);
        dir.eval_grid_into(&tables, [0, 0, 0], out);
    };
    let adjoint =
        |d: &[T], out: &mut [T]| out.copy_from_slice(&self::adjoint(&tables, dims, data.dims(), d));
    let (iterations, converged) = preconditioned_cg(
        vol.control_mut(),
        &data.values,
        &weights,
        &mut apply,
        &adjoint,
        options,
        1e-10,
    );
    // Report the residual of the returned spline itself.
    let (rms, max) = grid_residual(&vol, data);
    Ok((
        vol,
        FitReport {
            iterations,
            rms_error: rms,
            max_error: max,
            converged,
        },
    ))
}

/// Conjugate gradients on the normal equations A^T A x = A^T b, preconditioned by the diagonal
/// `inv_den` (LSPIA's weights; 0 marks a control value that must not move, and keeps its bits).
/// `apply` computes A x at the data points, `adjoint` computes A^T d. Starts from `x` as given.
/// Stops when the RMS residual changes by less than the tolerance, falls below `floor` times
/// the largest target, would rise (rounding, on an underdetermined system), or at the cap.
/// Returns (iterations, converged).
fn preconditioned_cg<T: ControlValue>(
    x: &mut [T],
    targets: &[T],
    inv_den: &[f64],
    apply: &mut dyn FnMut(&[T], &mut [T]),
    adjoint: &dyn Fn(&[T], &mut [T]),
    options: FitOptions,
    floor: f64,
) -> (usize, bool) {
    let support: Vec<usize> = (0..x.len()).filter(|&i| inv_den[i] > 0.0).collect();
    let rms_of = |d: &[T]| {
        (d.iter().map(|v| v.norm() * v.norm()).sum::<f64>() / d.len().max(1) as f64).sqrt()
    };
    let floor = floor
        * targets
            .iter()
            .map(|v| v.norm())
            .fold(0.0, f64::max)
            .max(1e-300);
    let mut ap = vec![T::default(); targets.len()];
    apply(x, &mut ap);
    // Data residual d = b - A x, gradient r = A^T d, preconditioned z = W r.
    let mut d: Vec<T> = targets.iter().zip(&ap).map(|(&t, &f)| t - f).collect();
    let mut r = vec![T::default(); x.len()];
    adjoint(&d, &mut r);
    let mut z = vec![T::default(); x.len()];
    for &i in &support {
        z[i] = r[i] * inv_den[i];
    }
    let mut p = z.clone();
    let mut rz: f64 = support.iter().map(|&i| r[i].dot(z[i])).sum();
    let rz0 = rz;
    let mut rms = rms_of(&d);
    let mut q = vec![T::default(); x.len()];
    let mut iterations = 0;
    let mut converged = rms <= floor;
    while !converged && iterations < options.max_iterations {
        apply(&p, &mut ap);
        adjoint(&ap, &mut q);
        let pq: f64 = support.iter().map(|&i| p[i].dot(q[i])).sum();
        if pq <= 0.0 || !pq.is_finite() {
            converged = true;
            break;
        }
        let alpha = rz / pq;
        // The residual only falls in exact arithmetic; if rounding makes it rise, stop.
        let trial: Vec<T> = d.iter().zip(&ap).map(|(&v, &a)| v - a * alpha).collect();
        let trial_rms = rms_of(&trial);
        if trial_rms > rms {
            converged = true;
            break;
        }
        d = trial;
        for &i in &support {
            x[i] += p[i] * alpha;
            r[i] = r[i] - q[i] * alpha;
            z[i] = r[i] * inv_den[i];
        }
        iterations += 1;
        let rz_new: f64 = support.iter().map(|&i| r[i].dot(z[i])).sum();
        let previous = rms;
        rms = trial_rms;
        converged = rms <= floor
            || (previous - rms).abs() <= options.tolerance * previous
            || rz_new <= 1e-30 * rz0;
        let beta = if rz > 0.0 { rz_new / rz } else { 0.0 };
        rz = rz_new;
        for &i in &support {
            p[i] = z[i] + p[i] * beta;
        }
    }
    (iterations, converged)
}

/// Runs LSPIA iterations on an existing spline (all control values move).
pub fn lspia_refine<T: ControlValue>(
    vol: &mut BSplineVolume<T>,
    data: &GridData<T>,
    options: FitOptions,
) -> FitReport {
    let tables = vol.grid_tables(&data.params[0], &data.params[1], &data.params[2], [0, 0, 0]);
    let dims = vol.dims();
    let sums = [
        column_sums(&tables.u, dims[0]),
        column_sums(&tables.v, dims[1]),
        column_sums(&tables.w, dims[2]),
    ];
    let mut fitted = vec![T::default(); data.values.len()];
    let mut residual = vec![T::default(); data.values.len()];
    let mut previous = f64::INFINITY;
    let mut iterations = 0;
    loop {
        vol.eval_grid_into(&tables, [0, 0, 0], &mut fitted);
        residual
            .par_iter_mut()
            .zip(data.values.par_iter().zip(fitted.par_iter()))
            .for_each(|(r, (&t, &f))| *r = t - f);
        let (rms, max) = residual_stats(&data.values, &fitted);
        let converged = rms <= 1e-15
            || (previous.is_finite() && (previous - rms).abs() <= options.tolerance * previous);
        if converged || iterations >= options.max_iterations {
            return FitReport {
                iterations,
                rms_error: rms,
                max_error: max,
                converged,
            };
        }
        previous = rms;
        let numerator = adjoint(&tables, dims, data.dims(), &residual);
        let [nu, nv, nw] = dims;
        vol.control_mut()
            .par_chunks_mut(nv * nw)
            .enumerate()
            .for_each(|(i, plane)| {
                for j in 0..nv {
                    for k in 0..nw {
                        let den = sums[0][i] * sums[1][j] * sums[2][k];
                        if den > 0.0 {
                            plane[j * nw + k] += numerator[(i * nv + j) * nw + k] * (1.0 / den);
                        }
                    }
                }
            });
        debug_assert_eq!(numerator.len(), nu * nv * nw);
        iterations += 1;
    }
}

/// `sum_a N_i(t_a)` for every basis function i of one axis.
fn column_sums(t: &BasisTable, n: usize) -> Vec<f64> {
    let mut s = vec![0.0; n];
    for a in 0..t.len() {
        for (r, &v) in t.values(0, a).iter().enumerate() {
            s[t.first[a] + r] += v;
        }
    }
    s
}

/// The transpose of grid evaluation: `out[i,j,k] = sum_abc Nu_i(a) Nv_j(b) Nw_k(c) d[a,b,c]`.
fn adjoint<T: ControlValue>(
    t: &super::volume::GridTables,
    ctrl: [usize; 3],
    data: [usize; 3],
    d: &[T],
) -> Vec<T> {
    let [nu, nv, nw] = ctrl;
    let [da, db, dc] = data;
    // Contract w and v for each data plane a: tmp[a][j][k].
    let mut tmp = vec![T::default(); da * nv * nw];
    tmp.par_chunks_mut(nv * nw)
        .enumerate()
        .for_each(|(a, plane)| {
            let mut line = vec![T::default(); nw];
            for b in 0..db {
                line.iter_mut().for_each(|x| *x = T::default());
                let row = &d[(a * db + b) * dc..(a * db + b + 1) * dc];
                for (c, &val) in row.iter().enumerate() {
                    let f = t.w.first[c];
                    for (r, &n) in t.w.values(0, c).iter().enumerate() {
                        line[f + r] += val * n;
                    }
                }
                let f = t.v.first[b];
                for (r, &n) in t.v.values(0, b).iter().enumerate() {
                    let dst = &mut plane[(f + r) * nw..(f + r + 1) * nw];
                    for (x, &l) in dst.iter_mut().zip(&line) {
                        *x += l * n;
                    }
                }
            }
        });
    let mut out = vec![T::default(); nu * nv * nw];
    out.par_chunks_mut(nv * nw)
        .enumerate()
        .for_each(|(i, dst)| {
            for a in 0..da {
                let f = t.u.first[a];
                if i < f || i > f + t.u.width - 1 {
                    continue;
                }
                let n = t.u.values(0, a)[i - f];
                let src = &tmp[a * nv * nw..(a + 1) * nv * nw];
                for (x, &s) in dst.iter_mut().zip(src) {
                    *x += s * n;
                }
            }
        });
    out
}

/// Local LSPIA: fits the spline to new `targets` at the parameter points `points`, moving only
/// the control values whose basis functions are non-zero at one of the points. Every other
/// control value is left bit for bit as it was. Returns the report on those points.
pub fn lspia_local<T: ControlValue>(
    vol: &mut BSplineVolume<T>,
    points: &[[f64; 3]],
    targets: &[T],
    options: FitOptions,
) -> Result<FitReport> {
    local_fit(vol, points, targets, options, false)
}

/// Local LSPIA accelerated by conjugate gradients (as [`lspia_cg`]): the same support, the same
/// limit, the same guarantee that every other control value keeps its bits, fewer iterations.
pub fn lspia_local_cg<T: ControlValue>(
    vol: &mut BSplineVolume<T>,
    points: &[[f64; 3]],
    targets: &[T],
    options: FitOptions,
) -> Result<FitReport> {
    local_fit(vol, points, targets, options, true)
}

fn local_fit<T: ControlValue>(
    vol: &mut BSplineVolume<T>,
    points: &[[f64; 3]],
    targets: &[T],
    options: FitOptions,
    accelerate: bool,
) -> Result<FitReport> {
    if points.len() != targets.len() || points.is_empty() {
        return Err(BSplineError::DataCount {
            expected: points.len(),
            found: targets.len(),
        });
    }
    if let Some(index) = targets.iter().position(|v| !v.is_finite()) {
        return Err(BSplineError::NonFiniteData { index });
    }
    let [bu, bv, bw] = vol.bases().clone();
    let degrees = vol.degrees();
    let [_, nv, nw] = vol.dims();
    // Per point: first indices and basis values along each axis.
    struct Local {
        first: [usize; 3],
        n: [[f64; 8]; 3],
    }
    let locals: Vec<Local> = points
        .iter()
        .map(|p| {
            let mut l = Local {
                first: [0; 3],
                n: [[0.0; 8]; 3],
            };
            for (axis, b) in [&bu, &bv, &bw].iter().enumerate() {
                let (lo, hi) = b.domain();
                let x = p[axis].clamp(lo, hi);
                let s = b.find_span(x);
                b.basis_funs(s, x, &mut l.n[axis]);
                l.first[axis] = s - b.degree();
            }
            l
        })
        .collect();
    let n_ctrl = vol.control().len();
    let mut den = vec![0.0f64; n_ctrl];
    let for_support = |l: &Local, f: &mut dyn FnMut(usize, f64)| {
        for a in 0..=degrees[0] {
            for b in 0..=degrees[1] {
                for c in 0..=degrees[2] {
                    let w = l.n[0][a] * l.n[1][b] * l.n[2][c];
                    let idx = ((l.first[0] + a) * nv + l.first[1] + b) * nw + l.first[2] + c;
                    f(idx, w);
                }
            }
        }
    };
    for l in &locals {
        for_support(l, &mut |i, w| den[i] += w);
    }
    if accelerate {
        let inv_den: Vec<f64> = den
            .iter()
            .map(|&w| if w > 0.0 { 1.0 / w } else { 0.0 })
            .collect();
        let mut apply = |x: &[T], out: &mut [T]| {
            for (o, l) in out.iter_mut().zip(&locals) {
                let mut value = T::default();
                for_support(l, &mut |i, w| value += x[i] * w);
                *o = value;
            }
        };
        let adjoint = |d: &[T], out: &mut [T]| {
            out.iter_mut().for_each(|x| *x = T::default());
            for (l, &r) in locals.iter().zip(d) {
                for_support(l, &mut |i, w| out[i] += r * w);
            }
        };
        // Edits usually interpolate exactly: 1e-7 of the targets is as close as a threshold needs.
        let (iterations, converged) = preconditioned_cg(
            vol.control_mut(),
            targets,
            &inv_den,
            &mut apply,
            &adjoint,
            options,
            1e-7,
        );
        // The residual of the returned spline itself.
        let mut fitted = vec![T::default(); points.len()];
        apply(vol.control(), &mut fitted);
        let (mut sum, mut max) = (0.0f64, 0.0f64);
        for (&t, &f) in targets.iter().zip(&fitted) {
            let e = (t - f).norm();
            sum += e * e;
            max = max.max(e);
        }
        return Ok(FitReport {
            iterations,
            rms_error: (sum / points.len() as f64).sqrt(),
            max_error: max,
            converged,
        });
    }
    let mut num = vec![T::default(); n_ctrl];
    let mut residual = vec![T::default(); points.len()];
    let mut previous = f64::INFINITY;
    let mut iterations = 0;
    loop {
        let (mut sum, mut max) = (0.0f64, 0.0f64);
        for (r, (l, &t)) in residual.iter_mut().zip(locals.iter().zip(targets)) {
            let mut value = T::default();
            for_support(l, &mut |i, w| value += vol.control()[i] * w);
            *r = t - value;
            let e = r.norm();
            sum += e * e;
            max = max.max(e);
        }
        let rms = (sum / points.len() as f64).sqrt();
        let converged = rms <= 1e-15
            || (previous.is_finite() && (previous - rms).abs() <= options.tolerance * previous);
        if converged || iterations >= options.max_iterations {
            return Ok(FitReport {
                iterations,
                rms_error: rms,
                max_error: max,
                converged,
            });
        }
        previous = rms;
        num.iter_mut().for_each(|x| *x = T::default());
        for (l, &r) in locals.iter().zip(&residual) {
            for_support(l, &mut |i, w| num[i] += r * w);
        }
        let control = vol.control_mut();
        for i in 0..n_ctrl {
            if den[i] > 0.0 {
                control[i] += num[i] * (1.0 / den[i]);
            }
        }
        iterations += 1;
    }
}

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
    use super::*;

    fn grid(n: usize) -> Vec<f64> {
        (0..n).map(|i| i as f64 / (n - 1) as f64).collect()
    }

    fn data(n: usize, f: impl Fn(f64, f64, f64) -> f64) -> GridData<f64> {
        let g = grid(n);
        let mut values = Vec::new();
        for &u in &g {
            for &v in &g {
                for &w in &g {
                    values.push(f(u, v, w));
                }
            }
        }
        GridData {
            params: [g.clone(), g.clone(), g],
            values,
        }
    }

    fn cubic(n: usize) -> [KnotVector; 3] {
        let b = KnotVector::clamped_uniform(3, n).unwrap();
        [b.clone(), b.clone(), b]
    }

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
    fn accelerated_local_lspia_moves_only_the_support() {
        let d = data(15, |u, v, w| u + v * w);
        let (mut vol, _) = lspia(cubic(8), &d, FitOptions::default()).unwrap();
        let before = vol.clone();
        let pts: Vec<[f64; 3]> = (0..20)
            .map(|i| [0.02 + 0.008 * i as f64, 0.1, 0.05 + 0.005 * i as f64])
            .collect();
        let targets = vec![1.5; pts.len()];
        let options = FitOptions {
            tolerance: 1e-12,
            max_iterations: 2000,
        };
        let mut plain = vol.clone();
        let rp = lspia_local(&mut plain, &pts, &targets, options).unwrap();
        let rc = lspia_local_cg(&mut vol, &pts, &targets, options).unwrap();
        assert!(rc.iterations < rp.iterations, "{rc:?} vs {rp:?}");
        assert!(rc.max_error <= rp.max_error + 1e-9, "{rc:?} vs {rp:?}");
        let [_, nv, nw] = vol.dims();
        for (idx, (a, b)) in before.control().iter().zip(vol.control()).enumerate() {
            let (i, j, k) = (idx / (nv * nw), idx / nw % nv, idx % nw);
            if i > 3 || j > 3 || k > 3 {
                assert_eq!(a.to_bits(), b.to_bits());
            }
        }
    }

    #[test]
    fn local_lspia_moves_only_the_support() {
        let d = data(15, |u, v, w| u + v * w);
        let (mut vol, _) = lspia(cubic(8), &d, FitOptions::default()).unwrap();
        let before = vol.clone();
        let pts = vec![[0.1, 0.1, 0.1], [0.15, 0.12, 0.1]];
        let rep = lspia_local(
            &mut vol,
            &pts,
            &[2.0, 2.0],
            FitOptions {
                tolerance: 1e-12,
                max_iterations: 1000,
            },
        )
        .unwrap();
        assert!(rep.max_error < 1e-6, "{rep:?}");
        let [_, nv, nw] = vol.dims();
        let mut changed = 0;
        for (idx, (a, b)) in before.control().iter().zip(vol.control()).enumerate() {
            let (i, j, k) = (idx / (nv * nw), idx / nw % nv, idx % nw);
            // Cubic with 8 functions: 5 spans of 0.2, so points in [0, 0.2) touch indices 0..=3.
            if i > 3 || j > 3 || k > 3 {
                assert_eq!(a.to_bits(), b.to_bits());
            } else if a != b {
                changed += 1;
            }
        }
        assert!(changed > 0);
        assert!((vol.eval(0.1, 0.1, 0.1) - 2.0).abs() < 1e-6);
    }
}
