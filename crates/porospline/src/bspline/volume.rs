//! `BSplineVolume<T>`: one trivariate tensor-product B-spline type for scalar fields (the TDF,
//! `T = f64`) and for solids (the TBSS, `T = DVec3`).

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Mul, Sub};

use glam::DVec3;
use rayon::prelude::*;

use super::knots::{BasisTable, KnotVector, MAX_DEGREE};
use super::{BSplineError, Result};

/// A value a B-spline can carry at its control points: a scalar or a point of R^3.
pub trait ControlValue:
    Copy
    + Send
    + Sync
    + Default
    + Debug
    + PartialEq
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<f64, Output = Self>
    + AddAssign
    + 'static
{
    /// The Euclidean norm, used for fitting errors.
    fn norm(self) -> f64;
    /// True when every component is finite.
    fn is_finite(self) -> bool;
    /// The Euclidean inner product.
    fn dot(self, other: Self) -> f64;
}

impl ControlValue for f64 {
    #[inline]
    fn norm(self) -> f64 {
        self.abs()
    }
    #[inline]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline]
    fn dot(self, other: Self) -> f64 {
        self * other
    }
}

impl ControlValue for DVec3 {
    #[inline]
    fn norm(self) -> f64 {
        self.length()
    }
    #[inline]
    fn is_finite(self) -> bool {
        DVec3::is_finite(self)
    }
    #[inline]
    fn dot(self, other: Self) -> f64 {
        DVec3::dot(self, other)
    }
}

/// Partial derivatives of a volume at one point: `d[a][b][c]` is
/// `d^(a+b+c) / du^a dv^b dw^c`, filled for `a + b + c <= order`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Derivatives<T> {
    /// The derivative table, indexed by the orders in u, v and w.
    pub d: [[[T; 3]; 3]; 3],
}

/// A trivariate tensor-product B-spline with control values of type `T`.
///
/// Control values are stored with the u index outermost and the w index innermost:
/// `index(i, j, k) = (i * nv + j) * nw + k`, the order of the authors' TDF files.
///
/// # Examples
///
/// A trilinear scalar field that is the identity in u:
///
/// ```
/// use porospline::bspline::{BSplineVolume, KnotVector};
///
/// let k = KnotVector::clamped_uniform(1, 2).unwrap();
/// let c = vec![0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0];
/// let f = BSplineVolume::new([k.clone(), k.clone(), k], c).unwrap();
/// assert_eq!(f.eval(0.25, 0.5, 1.0), 0.25);
/// let grid = f.eval_grid(&[0.0, 0.5, 1.0], &[0.3], &[0.7], [0, 0, 0]);
/// assert_eq!(grid, vec![0.0, 0.5, 1.0]);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct BSplineVolume<T> {
    bases: [KnotVector; 3],
    control: Vec<T>,
}

impl<T: ControlValue> BSplineVolume<T> {
    /// Builds a volume from three knot vectors and `nu * nv * nw` control values in
    /// u-outermost order. Fails on a count mismatch or a non-finite control value.
    pub fn new(bases: [KnotVector; 3], control: Vec<T>) -> Result<Self> {
        let expected: usize = bases.iter().map(|b| b.n_basis()).product();
        if control.len() != expected {
            return Err(BSplineError::ControlCount {
                expected,
                found: control.len(),
            });
        }
        if let Some(index) = control.iter().position(|c| !c.is_finite()) {
            return Err(BSplineError::NonFiniteControl { index });
        }
        Ok(Self { bases, control })
    }

    /// The three knot vectors (u, v, w).
    pub fn bases(&self) -> &[KnotVector; 3] {
        &self.bases
    }

    /// The degrees (p, q, r).
    pub fn degrees(&self) -> [usize; 3] {
        [
            self.bases[0].degree(),
            self.bases[1].degree(),
            self.bases[2].degree(),
        ]
    }

    /// The control grid size (nu, nv, nw).
    pub fn dims(&self) -> [usize; 3] {
        [
            self.bases[0].n_basis(),
            self.bases[1].n_basis(),
            self.bases[2].n_basis(),
        ]
    }

    /// The control values, u index outermost.
    pub fn control(&self) -> &[T] {
        &self.control
    }

    /// Mutable access to the control values (for fitting).
    pub fn control_mut(&mut self) -> &mut [T] {
        &mut self.control
    }

    /// The flat index of control value (i, j, k).
    #[inline]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        let [_, nv, nw] = self.dims();
        (i * nv + j) * nw + k
    }

    /// Evaluates the volume at (u, v, w); parameters outside the domain are clamped to it.
    #[inline]
    pub fn eval(&self, u: f64, v: f64, w: f64) -> T {
        let [bu, bv, bw] = &self.bases;
        let (p, q, r) = (bu.degree(), bv.degree(), bw.degree());
        let (su, sv, sw) = (bu.find_span(u), bv.find_span(v), bw.find_span(w));
        let mut nu = [0.0; MAX_DEGREE + 1];
        let mut nv = [0.0; MAX_DEGREE + 1];
        let mut nw = [0.0; MAX_DEGREE + 1];
        bu.basis_funs(su, clamp(u, bu), &mut nu);
        bv.basis_funs(sv, clamp(v, bv), &mut nv);
        bw.basis_funs(sw, clamp(w, bw), &mut nw);
        let dv = bv.n_basis();
        let dw = bw.n_basis();
        let (iu, iv, iw) = (su - p, sv - q, sw - r);
        if p == 3 && q == 3 && r == 3 {
            return self.eval_cubic([iu, iv, iw], &nu, &nv, &nw);
        }
        let mut acc = T::default();
        for a in 0..=p {
            let mut acc_v = T::default();
            for b in 0..=q {
                let base = ((iu + a) * dv + iv + b) * dw + iw;
                let row = &self.control[base..=base + r];
                let mut acc_w = T::default();
                for c in 0..=r {
                    acc_w += row[c] * nw[c];
                }
                acc_v += acc_w * nv[b];
            }
            acc += acc_v * nu[a];
        }
        acc
    }

    /// The tricubic case of [`BSplineVolume::eval`] with fixed trip counts, so the compiler
    /// unrolls it (the authors' files and most TDFs are tricubic).
    #[inline]
    fn eval_cubic(&self, first: [usize; 3], nu: &[f64], nv: &[f64], nw: &[f64]) -> T {
        let [_, dv, dw] = self.dims();
        let mut acc = T::default();
        for a in 0..4 {
            let mut acc_v = T::default();
            for b in 0..4 {
                let base = ((first[0] + a) * dv + first[1] + b) * dw + first[2];
                let row: &[T; 4] = self.control[base..base + 4]
                    .try_into()
                    .expect("four values");
                let acc_w = row[0] * nw[0] + row[1] * nw[1] + row[2] * nw[2] + row[3] * nw[3];
                acc_v += acc_w * nv[b];
            }
            acc += acc_v * nu[a];
        }
        acc
    }

    /// Evaluates the volume at many points in parallel, writing into `out` (same length).
    pub fn eval_many(&self, points: &[[f64; 3]], out: &mut [T]) {
        assert_eq!(points.len(), out.len(), "eval_many: output length");
        out.par_chunks_mut(4096)
            .zip(points.par_chunks(4096))
            .for_each(|(o, p)| {
                for (x, t) in o.iter_mut().zip(p) {
                    *x = self.eval(t[0], t[1], t[2]);
                }
            });
    }

    /// Partial derivatives up to total order `order` (at most 2) at (u, v, w).
    pub fn derivatives(&self, u: f64, v: f64, w: f64, order: usize) -> Derivatives<T> {
        let order = order.min(2);
        let [bu, bv, bw] = &self.bases;
        let (p, q, r) = (bu.degree(), bv.degree(), bw.degree());
        let (u, v, w) = (clamp(u, bu), clamp(v, bv), clamp(w, bw));
        let (su, sv, sw) = (bu.find_span(u), bv.find_span(v), bw.find_span(w));
        // Row `o` of each axis's table: the `o`-th derivatives, from `o * (degree + 1)`.
        const W: usize = MAX_DEGREE + 1;
        let (mut du, mut dv, mut dw) = ([0.0; 3 * W], [0.0; 3 * W], [0.0; 3 * W]);
        bu.ders_basis_funs_into(su, u, order, &mut du);
        bv.ders_basis_funs_into(sv, v, order, &mut dv);
        bw.ders_basis_funs_into(sw, w, order, &mut dw);
        let nv = bv.n_basis();
        let nw = bw.n_basis();
        let (iu, iv, iw) = (su - p, sv - q, sw - r);
        let mut d = [[[T::default(); 3]; 3]; 3];
        for (a, row_a) in d.iter_mut().enumerate().take(order + 1) {
            for (b, row_b) in row_a.iter_mut().enumerate().take(order + 1 - a) {
                for (c, out) in row_b.iter_mut().enumerate().take(order + 1 - a - b) {
                    let mut acc = T::default();
                    for x in 0..=p {
                        let mut acc_v = T::default();
                        for y in 0..=q {
                            let base = ((iu + x) * nv + iv + y) * nw + iw;
                            let mut acc_w = T::default();
                            for z in 0..=r {
                                acc_w += self.control[base + z] * dw[c * (r + 1) + z];
                            }
                            acc_v += acc_w * dv[b * (q + 1) + y];
                        }
                        acc += acc_v * du[a * (p + 1) + x];
                    }
                    *out = acc;
                }
            }
        }
        Derivatives { d }
    }

    /// Evaluates one partial derivative (orders `(a, b, c)` in u, v, w, each at most 2) on the
    /// tensor grid `us x vs x ws`. The result has `w` fastest:
    /// `out[(iu * vs.len() + iv) * ws.len() + iw]`. Uses per-axis basis tables and a separable
    /// contraction, in parallel over the u parameters.
    pub fn eval_grid(&self, us: &[f64], vs: &[f64], ws: &[f64], orders: [usize; 3]) -> Vec<T> {
        let tables = self.grid_tables(us, vs, ws, orders);
        let mut out = vec![T::default(); us.len() * vs.len() * ws.len()];
        self.eval_grid_into(&tables, orders, &mut out);
        out
    }

    /// Basis tables for [`BSplineVolume::eval_grid_into`].
    pub fn grid_tables(
        &self,
        us: &[f64],
        vs: &[f64],
        ws: &[f64],
        orders: [usize; 3],
    ) -> GridTables {
        let clamped =
            |xs: &[f64], b: &KnotVector| -> Vec<f64> { xs.iter().map(|&x| clamp(x, b)).collect() };
        GridTables {
            u: self.bases[0].basis_table(&clamped(us, &self.bases[0]), orders[0]),
            v: self.bases[1].basis_table(&clamped(vs, &self.bases[1]), orders[1]),
            w: self.bases[2].basis_table(&clamped(ws, &self.bases[2]), orders[2]),
        }
    }

    /// Tensor-grid evaluation into a caller-owned buffer of length `nu * nv * nw` of the tables.
    pub fn eval_grid_into(&self, t: &GridTables, orders: [usize; 3], out: &mut [T]) {
        eval_grid_with(&self.control, self.dims(), [&t.u, &t.v, &t.w], orders, out);
    }

    /// Values on the plane `u` = const of a tensor grid whose v and w basis tables are `t`'s
    /// (its u table is not used): a grid sampled plane by plane makes the v and w tables once.
    /// `out` holds `t.v.len() * t.w.len()` values, w fastest.
    pub fn eval_plane_into(&self, u: f64, t: &GridTables, out: &mut [T]) {
        let tu = self.bases[0].basis_table(&[clamp(u, &self.bases[0])], 0);
        eval_grid_with(
            &self.control,
            self.dims(),
            [&tu, &t.v, &t.w],
            [0, 0, 0],
            out,
        );
    }

    /// The minimum and maximum of the control values' components for scalars; for any `T`,
    /// a copy with every control value mapped by `f`.
    pub fn map_control(&self, f: impl Fn(T) -> T) -> Self {
        Self {
            bases: self.bases.clone(),
            control: self.control.iter().map(|&c| f(c)).collect(),
        }
    }
}

/// Tensor-grid evaluation of the spline with control values `control` (laid out as a volume of
/// `dims` control values) on the grid of the tables: what [`BSplineVolume::eval_grid_into`]
/// does, for fits that move the control values in a buffer of their own.
pub(crate) fn eval_grid_with<T: ControlValue>(
    control: &[T],
    dims: [usize; 3],
    [tu, tv, tw]: [&BasisTable; 3],
    orders: [usize; 3],
    out: &mut [T],
) {
    let (nus, nvs, nws) = (tu.len(), tv.len(), tw.len());
    assert_eq!(out.len(), nus * nvs * nws, "eval_grid_into: output length");
    assert_eq!(
        control.len(),
        dims.iter().product::<usize>(),
        "control count"
    );
    if out.is_empty() {
        return;
    }
    let [_, cv, cw] = dims;
    out.par_chunks_mut(nvs * nws).enumerate().for_each_init(
        || (vec![T::default(); cv * cw], vec![T::default(); cw]),
        |(plane, line), (iu, chunk)| {
            // Contract u: plane[j][k] = sum_a Nu_a P[first+a][j][k].
            let nu = tu.values(orders[0], iu);
            let fu = tu.first[iu];
            plane.iter_mut().for_each(|x| *x = T::default());
            for (a, &na) in nu.iter().enumerate() {
                let src = &control[(fu + a) * cv * cw..(fu + a + 1) * cv * cw];
                for (x, &s) in plane.iter_mut().zip(src) {
                    *x += s * na;
                }
            }
            for iv in 0..nvs {
                let nv = tv.values(orders[1], iv);
                let fv = tv.first[iv];
                line.iter_mut().for_each(|x| *x = T::default());
                for (b, &nb) in nv.iter().enumerate() {
                    let src = &plane[(fv + b) * cw..(fv + b + 1) * cw];
                    for (x, &s) in line.iter_mut().zip(src) {
                        *x += s * nb;
                    }
                }
                let dst = &mut chunk[iv * nws..(iv + 1) * nws];
                for (iw, o) in dst.iter_mut().enumerate() {
                    let nw = tw.values(orders[2], iw);
                    let fw = tw.first[iw];
                    let mut acc = T::default();
                    for (c, &nc) in nw.iter().enumerate() {
                        acc += line[fw + c] * nc;
                    }
                    *o = acc;
                }
            }
        },
    );
}

/// Basis tables of the three axes for a tensor-grid evaluation.
#[derive(Debug, Clone)]
pub struct GridTables {
    /// The u axis.
    pub u: BasisTable,
    /// The v axis.
    pub v: BasisTable,
    /// The w axis.
    pub w: BasisTable,
}

#[inline]
fn clamp(x: f64, b: &KnotVector) -> f64 {
    let (lo, hi) = b.domain();
    x.clamp(lo, hi)
}

impl BSplineVolume<DVec3> {
    /// The Jacobian matrix dP/d(u,v,w) at a point, as columns (dP/du, dP/dv, dP/dw).
    pub fn jacobian(&self, u: f64, v: f64, w: f64) -> glam::DMat3 {
        let d = self.derivatives(u, v, w, 1);
        glam::DMat3::from_cols(d.d[1][0][0], d.d[0][1][0], d.d[0][0][1])
    }

    /// `f(J)` for the Jacobian J at every point of the tensor grid `us x vs x ws` (w fastest),
    /// computing the three partial derivatives in one separable pass per u parameter.
    pub fn jacobian_grid_map<R: Send + Copy + Default>(
        &self,
        us: &[f64],
        vs: &[f64],
        ws: &[f64],
        f: impl Fn(glam::DMat3) -> R + Sync,
    ) -> Vec<R> {
        let t = self.grid_tables(us, vs, ws, [1, 1, 1]);
        let (nvs, nws) = (vs.len(), ws.len());
        let [_, cv, cw] = self.dims();
        let mut out = vec![R::default(); us.len() * nvs * nws];
        if out.is_empty() {
            return out;
        }
        let z = DVec3::ZERO;
        out.par_chunks_mut(nvs * nws)
            .enumerate()
            .for_each(|(iu, chunk)| {
                let mut p0 = vec![z; cv * cw];
                let mut p1 = vec![z; cv * cw];
                let fu = t.u.first[iu];
                for (a, (&n0, &n1)) in t.u.values(0, iu).iter().zip(t.u.values(1, iu)).enumerate() {
                    let src = &self.control[(fu + a) * cv * cw..(fu + a + 1) * cv * cw];
                    for ((x0, x1), &s) in p0.iter_mut().zip(p1.iter_mut()).zip(src) {
                        *x0 += s * n0;
                        *x1 += s * n1;
                    }
                }
                let (mut l00, mut l01, mut l10) = (vec![z; cw], vec![z; cw], vec![z; cw]);
                for iv in 0..nvs {
                    l00.iter_mut()
                        .chain(l01.iter_mut())
                        .chain(l10.iter_mut())
                        .for_each(|x| *x = z);
                    let fv = t.v.first[iv];
                    for (b, (&n0, &n1)) in
                        t.v.values(0, iv).iter().zip(t.v.values(1, iv)).enumerate()
                    {
                        let r0 = &p0[(fv + b) * cw..(fv + b + 1) * cw];
                        let r1 = &p1[(fv + b) * cw..(fv + b + 1) * cw];
                        for k in 0..cw {
                            l00[k] += r0[k] * n0;
                            l01[k] += r0[k] * n1;
                            l10[k] += r1[k] * n0;
                        }
                    }
                    for (iw, o) in chunk[iv * nws..(iv + 1) * nws].iter_mut().enumerate() {
                        let fw = t.w.first[iw];
                        let (mut du, mut dv, mut dw) = (z, z, z);
                        for (c, (&n0, &n1)) in
                            t.w.values(0, iw).iter().zip(t.w.values(1, iw)).enumerate()
                        {
                            du += l10[fw + c] * n0;
                            dv += l01[fw + c] * n0;
                            dw += l00[fw + c] * n1;
                        }
                        *o = f(glam::DMat3::from_cols(du, dv, dw));
                    }
                }
            });
        out
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn sample_volume() -> BSplineVolume<DVec3> {
        let bu = KnotVector::new(3, vec![0., 0., 0., 0., 0.3, 0.6, 1., 1., 1., 1.]).unwrap();
        let bv = KnotVector::new(2, vec![0., 0., 0., 0.5, 1., 1., 1.]).unwrap();
        let bw = KnotVector::clamped_uniform(1, 3).unwrap();
        let n = bu.n_basis() * bv.n_basis() * bw.n_basis();
        // Deterministic pseudo-random control points.
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let control = (0..n).map(|_| DVec3::new(rnd(), rnd(), rnd())).collect();
        BSplineVolume::new([bu, bv, bw], control).unwrap()
    }

    #[test]
    fn identity_at_greville_points_is_reproduced() {
        let bu = KnotVector::new(3, vec![0., 0., 0., 0., 0.25, 0.4, 1., 1., 1., 1.]).unwrap();
        let bv = KnotVector::clamped_uniform(2, 5).unwrap();
        let bw = KnotVector::clamped_uniform(4, 7).unwrap();
        let (gu, gv, gw) = (bu.greville(), bv.greville(), bw.greville());
        let mut control = Vec::new();
        for &x in &gu {
            for &y in &gv {
                for &z in &gw {
                    control.push(DVec3::new(x, y, z));
                }
            }
        }
        let vol = BSplineVolume::new([bu, bv, bw], control).unwrap();
        for &(u, v, w) in &[
            (0.0, 0.0, 0.0),
            (1.0, 1.0, 1.0),
            (0.3, 0.71, 0.05),
            (0.25, 0.5, 1.0),
        ] {
            let p = vol.eval(u, v, w);
            assert_abs_diff_eq!(p.x, u, epsilon = 1e-14);
            assert_abs_diff_eq!(p.y, v, epsilon = 1e-14);
            assert_abs_diff_eq!(p.z, w, epsilon = 1e-14);
            let j = vol.jacobian(u, v, w);
            assert_abs_diff_eq!(j.determinant(), 1.0, epsilon = 1e-12);
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let vol = sample_volume();
        let (u, v, w) = (0.41, 0.27, 0.63);
        let d = vol.derivatives(u, v, w, 2);
        let h = 1e-5;
        let f = |a: f64, b: f64, c: f64| vol.eval(a, b, c);
        let fd_u = (f(u + h, v, w) - f(u - h, v, w)) / (2.0 * h);
        let fd_v = (f(u, v + h, w) - f(u, v - h, w)) / (2.0 * h);
        let fd_w = (f(u, v, w + h) - f(u, v, w - h)) / (2.0 * h);
        assert!((fd_u - d.d[1][0][0]).length() < 1e-7);
        assert!((fd_v - d.d[0][1][0]).length() < 1e-7);
        assert!((fd_w - d.d[0][0][1]).length() < 1e-7);
        let fd_uu = (f(u + h, v, w) - f(u, v, w) * 2.0 + f(u - h, v, w)) / (h * h);
        let fd_uv = (f(u + h, v + h, w) - f(u + h, v - h, w) - f(u - h, v + h, w)
            + f(u - h, v - h, w))
            / (4.0 * h * h);
        let fd_vw = (f(u, v + h, w + h) - f(u, v + h, w - h) - f(u, v - h, w + h)
            + f(u, v - h, w - h))
            / (4.0 * h * h);
        assert!((fd_uu - d.d[2][0][0]).length() < 1e-3);
        assert!((fd_uv - d.d[1][1][0]).length() < 1e-3);
        assert!((fd_vw - d.d[0][1][1]).length() < 1e-3);
        assert_eq!(d.d[0][0][0], vol.eval(u, v, w));
    }

    #[test]
    fn grid_equals_pointwise() {
        let vol = sample_volume();
        let us = [0.0, 0.1, 0.3, 0.55, 1.0];
        let vs = [0.0, 0.5, 0.77, 1.0];
        let ws = [0.0, 0.2, 0.5, 0.9, 1.0, 0.33];
        let g = vol.eval_grid(&us, &vs, &ws, [0, 0, 0]);
        let gu = vol.eval_grid(&us, &vs, &ws, [1, 0, 0]);
        let gvw = vol.eval_grid(&us, &vs, &ws, [0, 1, 1]);
        let det = vol.jacobian_grid_map(&us, &vs, &ws, |m| m.determinant());
        for (a, &u) in us.iter().enumerate() {
            for (b, &v) in vs.iter().enumerate() {
                for (c, &w) in ws.iter().enumerate() {
                    let i = (a * vs.len() + b) * ws.len() + c;
                    assert!((g[i] - vol.eval(u, v, w)).length() < 1e-14);
                    let d = vol.derivatives(u, v, w, 2);
                    assert!((gu[i] - d.d[1][0][0]).length() < 1e-12);
                    assert!((gvw[i] - d.d[0][1][1]).length() < 1e-11);
                    let jd = vol.jacobian(u, v, w).determinant();
                    assert!((det[i] - jd).abs() < 1e-12 * (1.0 + jd.abs()));
                }
            }
        }
    }

    #[test]
    fn rejects_wrong_counts_and_nan() {
        let b = KnotVector::clamped_uniform(1, 2).unwrap();
        let bases = [b.clone(), b.clone(), b];
        assert!(matches!(
            BSplineVolume::new(bases.clone(), vec![0.0f64; 7]),
            Err(BSplineError::ControlCount {
                expected: 8,
                found: 7
            })
        ));
        let mut c = vec![0.0f64; 8];
        c[3] = f64::NAN;
        assert!(matches!(
            BSplineVolume::new(bases, c),
            Err(BSplineError::NonFiniteControl { index: 3 })
        ));
    }
}
