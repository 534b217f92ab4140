//! Local LSPIA for edits: fit a spline to new values at scattered parameter points, moving
//! only the control values whose basis functions are non-zero at one of the points. Every
//! other control value keeps its bits.

use super::lspia::{plain_lspia, preconditioned_cg, Collocation, FitOptions, FitReport};
use super::volume::{BSplineVolume, ControlValue};
use super::{BSplineError, Result};

/// One point's non-zero basis functions: the first index and the values along each axis.
struct Local {
    first: [usize; 3],
    n: [[f64; 8]; 3],
}

/// The collocation map at scattered points, summed over each point's support.
struct PointCollocation {
    locals: Vec<Local>,
    degrees: [usize; 3],
    /// Control values per axis.
    dims: [usize; 3],
}

impl PointCollocation {
    fn new<T: ControlValue>(vol: &BSplineVolume<T>, points: &[[f64; 3]]) -> Self {
        let bases = vol.bases();
        let locals = points
            .iter()
            .map(|p| {
                let mut l = Local {
                    first: [0; 3],
                    n: [[0.0; 8]; 3],
                };
                for (axis, b) in bases.iter().enumerate() {
                    let (lo, hi) = b.domain();
                    let x = p[axis].clamp(lo, hi);
                    let s = b.find_span(x);
                    b.basis_funs(s, x, &mut l.n[axis]);
                    l.first[axis] = s - b.degree();
                }
                l
            })
            .collect();
        PointCollocation {
            locals,
            degrees: vol.degrees(),
            dims: vol.dims(),
        }
    }

    /// Calls `f(control index, weight)` over the support of one point.
    #[inline]
    fn for_support(&self, l: &Local, f: &mut dyn FnMut(usize, f64)) {
        let [_, nv, nw] = self.dims;
        for a in 0..=self.degrees[0] {
            for b in 0..=self.degrees[1] {
                for c in 0..=self.degrees[2] {
                    let w = l.n[0][a] * l.n[1][b] * l.n[2][c];
                    let idx = ((l.first[0] + a) * nv + l.first[1] + b) * nw + l.first[2] + c;
                    f(idx, w);
                }
            }
        }
    }
}

impl<T: ControlValue> Collocation<T> for PointCollocation {
    fn apply(&mut self, x: &[T], out: &mut [T]) {
        for (o, l) in out.iter_mut().zip(&self.locals) {
            let mut value = T::default();
            self.for_support(l, &mut |i, w| value += x[i] * w);
            *o = value;
        }
    }

    fn adjoint(&mut self, d: &[T], out: &mut [T]) {
        out.iter_mut().for_each(|x| *x = T::default());
        for (l, &r) in self.locals.iter().zip(d) {
            self.for_support(l, &mut |i, w| out[i] += r * w);
        }
    }

    fn column_sums(&self) -> Vec<f64> {
        let mut den = vec![0.0; self.dims.iter().product()];
        for l in &self.locals {
            self.for_support(l, &mut |i, w| den[i] += w);
        }
        den
    }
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

/// Local LSPIA accelerated by conjugate gradients (as [`super::lspia_cg`]): the same support,
/// the same limit, the same guarantee that every other control value keeps its bits, fewer
/// iterations.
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
    let mut op = PointCollocation::new(vol, points);
    let weights = Collocation::<T>::weights(&op);
    Ok(if accelerate {
        // Edits usually interpolate exactly: 1e-7 of the targets is as close as a threshold needs.
        preconditioned_cg(&mut op, vol.control_mut(), targets, &weights, options, 1e-7)
    } else {
        plain_lspia(&mut op, vol.control_mut(), targets, &weights, options)
    })
}

#[cfg(test)]
mod test {
    use super::super::lspia::lspia;
    use super::super::test_data::{cubic, data};
    use super::*;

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
