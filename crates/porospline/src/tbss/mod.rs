//! The trivariate B-spline solid (TBSS): the map P(u,v,w) from the unit cube onto the part,
//! its Jacobian, orientation and folds, its volume, and the built-in solids.
//!
//! Layer: above [`crate::bspline`].

pub mod builtin;
pub mod curvature;
mod quadrature;

use glam::{DMat3, DVec3};
use rayon::prelude::*;
use serde::Serialize;

use crate::bspline::{BSplineError, BSplineVolume, KnotVector};

pub use builtin::{box_solid, builtin, builtin_names, BuiltinInfo};
pub(crate) use quadrature::gauss_legendre;

/// What can go wrong building a TBSS. Each variant says how to fix the input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TbssError {
    /// The underlying B-spline is invalid: see the inner error.
    #[error(transparent)]
    Spline(#[from] BSplineError),
    /// The parameter domain must be the unit cube `[0,1]^3`: rescale the knot vectors.
    #[error("the knot vector in {axis}-direction spans [{lo}, {hi}], not [0, 1]: rescale it")]
    NotUnitDomain {
        /// The direction: u, v or w.
        axis: char,
        /// Start of the domain.
        lo: f64,
        /// End of the domain.
        hi: f64,
    },
    /// A control point is not finite or lies further than [`MAX_COORDINATE`] from the origin:
    /// the solid's coordinates would overflow in det J and in 32-bit mesh files.
    #[error("control point {index} is {point:?}: coordinates must be finite and at most {max:e} in size (rescale the solid)")]
    BadCoordinate {
        /// Its index (u outermost).
        index: usize,
        /// The point.
        point: [f64; 3],
        /// The limit.
        max: f64,
    },
    /// The solid has no volume (its control points are all equal, collinear or coplanar).
    #[error("the solid has no volume (|det J| integrates to {volume:.3e} for a bounding box of size {extent:.3e}): its control points are equal, collinear or coplanar")]
    Degenerate {
        /// The integral of |det J|.
        volume: f64,
        /// The largest side of the bounding box.
        extent: f64,
    },
    /// The name is not a built-in solid: `porospline tbss list` shows them.
    #[error("unknown built-in solid '{0}' (see `porospline tbss list`)")]
    UnknownBuiltin(String),
    /// A built-in's parameters are malformed: give positive numbers separated by commas.
    #[error("bad parameters for built-in '{name}': {reason}")]
    BuiltinParameters {
        /// The built-in's name.
        name: String,
        /// What is wrong.
        reason: String,
    },
}

/// Result alias for this module.
pub type Result<T> = std::result::Result<T, TbssError>;

/// The largest control-point coordinate accepted (in any unit: 10^9 mm is 1000 km).
pub const MAX_COORDINATE: f64 = 1e9;

/// A trivariate B-spline solid on the unit parameter cube.
#[derive(Debug, Clone, PartialEq)]
pub struct Tbss {
    volume: BSplineVolume<DVec3>,
}

/// The sign of det J over the solid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Orientation {
    /// det J > 0 on (most of) the solid: right-handed.
    Positive,
    /// det J < 0 on (most of) the solid: left-handed; mapped meshes need their winding flipped.
    Negative,
}

impl Orientation {
    /// +1 or -1.
    pub fn sign(self) -> f64 {
        match self {
            Orientation::Positive => 1.0,
            Orientation::Negative => -1.0,
        }
    }
}

/// A box of parameter space in which sampled det J disagrees in sign with the orientation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FoldRegion {
    /// Lower corner (u, v, w).
    pub min: [f64; 3],
    /// Upper corner (u, v, w).
    pub max: [f64; 3],
    /// Number of folded samples inside.
    pub samples: usize,
    /// The physical bounding box of those samples: lower corner (x, y, z).
    pub xyz_min: [f64; 3],
    /// Upper corner (x, y, z).
    pub xyz_max: [f64; 3],
    /// The faces of the parameter cube the box touches, e.g. "u=0, w=1", or "interior".
    pub near: String,
}

/// det J sampled on a regular grid of the parameter cube.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JacobianReport {
    /// Samples per axis.
    pub samples_per_axis: usize,
    /// Smallest det J sampled.
    pub min: f64,
    /// Where the smallest det J was sampled (u, v, w).
    pub min_at: [f64; 3],
    /// Largest det J sampled.
    pub max: f64,
    /// Where the largest det J was sampled (u, v, w).
    pub max_at: [f64; 3],
    /// The sign of det J that holds on most of the solid (the sign of the samples' sum).
    pub orientation: Orientation,
    /// Fraction of samples whose sign disagrees with the orientation (or is zero).
    pub folded_fraction: f64,
    /// Boxes of parameter space holding the folded samples, largest count first (at most 12).
    pub folds: Vec<FoldRegion>,
}

/// The volume of the solid by Gauss-Legendre quadrature per knot span.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VolumeReport {
    /// Integral of det J (exact for a polynomial spline; negative for a left-handed solid).
    pub signed: f64,
    /// Integral of |det J|: the volume the solid's material occupies, counting folds twice.
    pub absolute: f64,
    /// Quadrature points per knot span and axis.
    pub points_per_span: usize,
}

impl Tbss {
    /// Wraps a B-spline volume of points; its domain must be the unit cube.
    pub fn new(volume: BSplineVolume<DVec3>) -> Result<Self> {
        if let Some((index, p)) = volume
            .control()
            .iter()
            .enumerate()
            .find(|(_, p)| !(p.is_finite() && p.abs().max_element() <= MAX_COORDINATE))
        {
            return Err(TbssError::BadCoordinate {
                index,
                point: p.to_array(),
                max: MAX_COORDINATE,
            });
        }
        for (axis, b) in ['u', 'v', 'w'].iter().zip(volume.bases()) {
            let (lo, hi) = b.domain();
            if lo.abs() > 1e-9 || (hi - 1.0).abs() > 1e-9 {
                return Err(TbssError::NotUnitDomain {
                    axis: *axis,
                    lo,
                    hi,
                });
            }
        }
        Ok(Self { volume })
    }

    /// Builds a TBSS from knot vectors and control points (u index outermost).
    pub fn from_parts(bases: [KnotVector; 3], control: Vec<DVec3>) -> Result<Self> {
        Self::new(BSplineVolume::new(bases, control)?)
    }

    /// The solid scaled by `factor` about the origin (every control point times `factor`):
    /// how a change of unit or size is applied.
    pub fn scaled(&self, factor: f64) -> Result<Tbss> {
        let mut volume = self.volume.clone();
        for p in volume.control_mut() {
            *p *= factor;
        }
        Tbss::new(volume)
    }

    /// The lengths of `n x n` iso-parameter lines along parametric axis `axis` (0, 1, 2 for u,
    /// v, w), at the midpoints of an `n x n` grid of the other two parameters, each measured
    /// as a polyline of `segments` pieces.
    pub fn iso_line_lengths(&self, axis: usize, n: usize, segments: usize) -> Vec<f64> {
        let across: Vec<f64> = (0..n).map(|i| (i as f64 + 0.5) / n as f64).collect();
        let along = unit_grid(segments + 1);
        let mut out = Vec::with_capacity(n * n);
        for &a in &across {
            for &b in &across {
                let mut len = 0.0;
                let mut prev: Option<DVec3> = None;
                for &t in &along {
                    let p = match axis {
                        0 => self.eval(t, a, b),
                        1 => self.eval(a, t, b),
                        _ => self.eval(a, b, t),
                    };
                    if let Some(q) = prev {
                        len += (p - q).length();
                    }
                    prev = Some(p);
                }
                out.push(len);
            }
        }
        out
    }

    /// The underlying B-spline volume.
    pub fn volume(&self) -> &BSplineVolume<DVec3> {
        &self.volume
    }

    /// The point P(u, v, w).
    #[inline]
    pub fn eval(&self, u: f64, v: f64, w: f64) -> DVec3 {
        self.volume.eval(u, v, w)
    }

    /// The Jacobian matrix, columns dP/du, dP/dv, dP/dw.
    pub fn jacobian(&self, u: f64, v: f64, w: f64) -> DMat3 {
        self.volume.jacobian(u, v, w)
    }

    /// The Jacobian determinant det(dP/d(u,v,w)).
    pub fn det_j(&self, u: f64, v: f64, w: f64) -> f64 {
        self.jacobian(u, v, w).determinant()
    }

    /// det J on the tensor grid `us x vs x ws` (w fastest), by separable grid evaluation.
    pub fn det_j_grid(&self, us: &[f64], vs: &[f64], ws: &[f64]) -> Vec<f64> {
        self.volume
            .jacobian_grid_map(us, vs, ws, |m| m.determinant())
    }

    /// The axis-aligned bounding box of the solid, from a 33^3 sample grid and the control
    /// points' hull (min, max).
    pub fn bounding_box(&self) -> (DVec3, DVec3) {
        let g = unit_grid(33);
        let pts = self.volume.eval_grid(&g, &g, &g, [0, 0, 0]);
        let lo = pts
            .iter()
            .fold(DVec3::splat(f64::INFINITY), |a, &b| a.min(b));
        let hi = pts
            .iter()
            .fold(DVec3::splat(f64::NEG_INFINITY), |a, &b| a.max(b));
        (lo, hi)
    }

    /// Samples det J on `n^3` grid points (n >= 2) and reports its range, the orientation,
    /// the folded fraction and where the folds are.
    pub fn jacobian_report(&self, n: usize) -> JacobianReport {
        let n = n.max(2);
        let g = unit_grid(n);
        let det = self.det_j_grid(&g, &g, &g);
        let at = |i: usize| [g[i / (n * n)], g[i / n % n], g[i % n]];
        let (mut imin, mut imax) = (0, 0);
        for (i, &d) in det.iter().enumerate() {
            if d < det[imin] {
                imin = i;
            }
            if d > det[imax] {
                imax = i;
            }
        }
        let orientation = if det.iter().sum::<f64>() >= 0.0 {
            Orientation::Positive
        } else {
            Orientation::Negative
        };
        let sign = orientation.sign();
        let bins = 8usize;
        let mut counts = vec![0usize; bins * bins * bins];
        let mut boxes = vec![
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
            bins * bins * bins
        ];
        let mut folded = 0usize;
        for (i, &d) in det.iter().enumerate() {
            if d * sign <= 0.0 {
                folded += 1;
                let p = at(i);
                let b = |x: f64| ((x * bins as f64) as usize).min(bins - 1);
                let bin = (b(p[0]) * bins + b(p[1])) * bins + b(p[2]);
                counts[bin] += 1;
                let x = self.eval(p[0], p[1], p[2]);
                boxes[bin] = (boxes[bin].0.min(x), boxes[bin].1.max(x));
            }
        }
        let mut folds: Vec<FoldRegion> = counts
            .iter()
            .enumerate()
            .filter(|(_, &c)| c > 0)
            .map(|(i, &c)| {
                let idx = [i / (bins * bins), i / bins % bins, i % bins];
                let min = idx.map(|k| k as f64 / bins as f64);
                let max = idx.map(|k| (k + 1) as f64 / bins as f64);
                let mut faces = Vec::new();
                for (axis, name) in ['u', 'v', 'w'].iter().enumerate() {
                    if idx[axis] == 0 {
                        faces.push(format!("{name}=0"));
                    }
                    if idx[axis] == bins - 1 {
                        faces.push(format!("{name}=1"));
                    }
                }
                let near = if faces.is_empty() {
                    "interior".to_string()
                } else {
                    faces.join(", ")
                };
                FoldRegion {
                    min,
                    max,
                    samples: c,
                    xyz_min: boxes[i].0.to_array(),
                    xyz_max: boxes[i].1.to_array(),
                    near,
                }
            })
            .collect();
        folds.sort_by_key(|f| std::cmp::Reverse(f.samples));
        folds.truncate(12);
        JacobianReport {
            samples_per_axis: n,
            min: det[imin],
            min_at: at(imin),
            max: det[imax],
            max_at: at(imax),
            orientation,
            folded_fraction: folded as f64 / det.len() as f64,
            folds,
        }
    }

    /// The volume report, or [`TbssError::Degenerate`] when the solid has no volume: the
    /// integral of |det J| is below 1e-12 of its bounding box's largest side cubed.
    pub fn checked_volume(&self) -> Result<VolumeReport> {
        let v = self.volume_report();
        let (lo, hi) = self.bounding_box();
        let extent = (hi - lo).max_element();
        if v.absolute.is_nan() || v.absolute <= 1e-12 * extent.powi(3) || extent == 0.0 {
            return Err(TbssError::Degenerate {
                volume: v.absolute,
                extent,
            });
        }
        Ok(v)
    }

    /// The volume by Gauss-Legendre quadrature on every knot span, with enough points per
    /// span that the signed integral of the polynomial det J is exact.
    pub fn volume_report(&self) -> VolumeReport {
        let [p, q, r] = self.volume.degrees();
        // det J has degree at most 3*max(p,q,r) - 1 in each parameter.
        let deg = 3 * p.max(q).max(r);
        let n = deg.div_ceil(2).max(1);
        let (nodes, weights) = gauss_legendre(n);
        let axis = |b: &KnotVector| {
            let bp = b.breakpoints();
            let mut xs = Vec::new();
            let mut ws = Vec::new();
            for s in bp.windows(2) {
                let (a, c) = (s[0], s[1]);
                for (x, w) in nodes.iter().zip(&weights) {
                    xs.push(0.5 * (a + c) + 0.5 * (c - a) * x);
                    ws.push(0.5 * (c - a) * w);
                }
            }
            (xs, ws)
        };
        let [bu, bv, bw] = self.volume.bases();
        let (xu, wu) = axis(bu);
        let (xv, wv) = axis(bv);
        let (xw, ww) = axis(bw);
        let det = self.det_j_grid(&xu, &xv, &xw);
        let (nv, nw) = (xv.len(), xw.len());
        // Per-plane sums collected in order and added in order: the same bits on any number
        // of threads.
        let planes: Vec<(f64, f64)> = det
            .par_chunks(nv * nw)
            .enumerate()
            .map(|(a, plane)| {
                let mut s = 0.0;
                let mut t = 0.0;
                for b in 0..nv {
                    for c in 0..nw {
                        let w = wu[a] * wv[b] * ww[c];
                        let d = plane[b * nw + c];
                        s += w * d;
                        t += w * d.abs();
                    }
                }
                (s, t)
            })
            .collect();
        let (signed, absolute) = planes
            .iter()
            .fold((0.0, 0.0), |x, y| (x.0 + y.0, x.1 + y.1));
        VolumeReport {
            signed,
            absolute,
            points_per_span: n,
        }
    }
}

/// `n` equally spaced parameters from 0 to 1 inclusive.
pub fn unit_grid(n: usize) -> Vec<f64> {
    if n <= 1 {
        return vec![0.0];
    }
    (0..n).map(|i| i as f64 / (n - 1) as f64).collect()
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn identity_cube_reports() {
        let t = builtin("unit-cube").unwrap();
        let v = t.volume_report();
        assert!((v.signed - 1.0).abs() < 1e-14);
        let j = t.jacobian_report(11);
        assert_eq!(j.orientation, Orientation::Positive);
        assert_eq!(j.folded_fraction, 0.0);
        assert!((j.min - 1.0).abs() < 1e-12 && (j.max - 1.0).abs() < 1e-12);
        assert!(j.folds.is_empty());
    }

    #[test]
    fn mirrored_cube_is_negative() {
        let t = builtin("unit-cube").unwrap();
        let m = Tbss::new(t.volume().map_control(|p| DVec3::new(-p.x, p.y, p.z))).unwrap();
        let j = m.jacobian_report(5);
        assert_eq!(j.orientation, Orientation::Negative);
        assert_eq!(j.folded_fraction, 0.0);
        assert!((m.volume_report().signed + 1.0).abs() < 1e-14);
    }

    #[test]
    fn rejects_non_unit_domain() {
        let b = KnotVector::new(1, vec![0.0, 0.0, 2.0, 2.0]).unwrap();
        let c = KnotVector::clamped_uniform(1, 2).unwrap();
        let err = Tbss::from_parts([b, c.clone(), c], vec![DVec3::ZERO; 8]).unwrap_err();
        assert!(matches!(err, TbssError::NotUnitDomain { axis: 'u', .. }));
    }
}
