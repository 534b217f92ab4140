//! Sampling f = psi - C on the grid nodes, one plane at a time (for a graded sheet,
//! (psi - C) / t).

use crate::tdf::{PlaneSampler, Threshold};
use crate::tpms::{AxisTrig, PeriodCoefficients, TpmsKind};

use super::FieldSource;

/// g = psi(2 pi wu u, 2 pi wv v, 2 pi ww w) - C(u, v, w) on a grid of `cells` cells; with a
/// thickness field t, g = (psi - C) / t, whose levels g + 1 = 0 and g = 0 are the sheet's two
/// surfaces psi = C - t and psi = C (t must be positive: elsewhere g is NaN).
pub struct TpmsField<'a> {
    kind: TpmsKind,
    threshold: PlaneSampler<'a>,
    thickness: Option<PlaneSampler<'a>>,
    cells: [usize; 3],
    periods: PeriodCoefficients,
    ty: Vec<AxisTrig>,
    tz: Vec<AxisTrig>,
}

/// The node parameters of an axis with `n` cells.
pub(crate) fn axis_params(n: usize) -> Vec<f64> {
    (0..=n).map(|i| i as f64 / n as f64).collect()
}

impl<'a> TpmsField<'a> {
    /// The field of `kind` with period coefficients `periods`, threshold `threshold`.
    pub fn new(
        kind: TpmsKind,
        periods: PeriodCoefficients,
        threshold: &'a Threshold,
        cells: [usize; 3],
    ) -> Self {
        let vs = axis_params(cells[1]);
        let ws = axis_params(cells[2]);
        let ty = vs
            .iter()
            .map(|&v| AxisTrig::new(periods.angles(0.0, v, 0.0)[1]))
            .collect();
        let tz = ws
            .iter()
            .map(|&w| AxisTrig::new(periods.angles(0.0, 0.0, w)[2]))
            .collect();
        TpmsField {
            kind,
            threshold: threshold.plane_sampler(&vs, &ws),
            thickness: None,
            cells,
            periods,
            ty,
            tz,
        }
    }

    /// Divides g by the thickness field `t`: the field of a graded sheet.
    pub fn with_thickness(mut self, t: &'a Threshold) -> Self {
        self.thickness = Some(t.plane_sampler(&self.threshold.vs, &self.threshold.ws));
        self
    }

    /// g at one point (not necessarily a node).
    pub fn at(&self, u: f64, v: f64, w: f64) -> f64 {
        let [x, y, z] = self.periods.angles(u, v, w);
        let g = self.kind.psi(x, y, z) - self.threshold.threshold().at(u, v, w);
        match &self.thickness {
            Some(t) => scaled(g, t.threshold().at(u, v, w)),
            None => g,
        }
    }
}

/// g / t for a positive thickness, NaN otherwise (so the sampler's check refuses it).
#[inline]
fn scaled(g: f64, t: f64) -> f64 {
    if t > 0.0 {
        g / t
    } else {
        f64::NAN
    }
}

impl FieldSource for TpmsField<'_> {
    fn sample_plane(&self, i: usize, out: &mut [f64]) {
        let u = i as f64 / self.cells[0] as f64;
        self.threshold.plane(u, out);
        let tx = AxisTrig::new(self.periods.angles(u, 0.0, 0.0)[0]);
        let nz = self.tz.len();
        for (j, ty) in self.ty.iter().enumerate() {
            let row = &mut out[j * nz..(j + 1) * nz];
            for (o, tz) in row.iter_mut().zip(&self.tz) {
                *o = self.kind.psi_trig(tx, *ty, *tz) - *o;
            }
        }
        if let Some(t) = &self.thickness {
            let mut th = vec![0.0; out.len()];
            t.plane(u, &mut th);
            for (o, t) in out.iter_mut().zip(th) {
                *o = scaled(*o, t);
            }
        }
    }
}
