//! Values on a tensor grid of parameters: the data every fit starts from, its trilinear
//! interpolation (the fits' starting point) and the residual of a spline against it.

use rayon::prelude::*;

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

/// Residual statistics (rms, max) of a spline against grid data.
pub fn grid_residual<T: ControlValue>(vol: &BSplineVolume<T>, data: &GridData<T>) -> (f64, f64) {
    let mut d = vol.eval_grid(&data.params[0], &data.params[1], &data.params[2], [0, 0, 0]);
    d.par_iter_mut()
        .zip(data.values.par_iter())
        .for_each(|(f, &t)| *f = t - *f);
    norm_stats(&d)
}

/// (rms, max) of the norms of `d`.
pub(crate) fn norm_stats<T: ControlValue>(d: &[T]) -> (f64, f64) {
    (rms(d), d.iter().fold(0.0, |m: f64, v| m.max(v.norm())))
}

/// The root mean square of the norms of `d`, summed in fixed chunks in a fixed order: the same
/// bits on any number of threads (fits stop on it).
pub(crate) fn rms<T: ControlValue>(d: &[T]) -> f64 {
    let partial: Vec<f64> = d
        .par_chunks(4096)
        .map(|c| c.iter().map(|v| v.norm() * v.norm()).sum::<f64>())
        .collect();
    (partial.iter().sum::<f64>() / d.len().max(1) as f64).sqrt()
}

/// Refuses data that does not fill its grid or holds a non-finite value.
pub(crate) fn check_data<T: ControlValue>(data: &GridData<T>) -> Result<()> {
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
