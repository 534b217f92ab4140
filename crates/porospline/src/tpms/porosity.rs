//! Unit-cell porosity as a function of the threshold: sampled psi of one period, sorted, so
//! that every porosity and its inverse is a binary search.

use std::f64::consts::TAU;

use serde::Serialize;

use super::{AxisTrig, Structure, TpmsKind};

/// A porosity curve over a valid range, for tables and plots.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CurveSummary {
    /// The TPMS type.
    pub tpms: TpmsKind,
    /// The structure.
    pub structure: Structure,
    /// (C, porosity) over the valid range, evenly spaced.
    pub points: Vec<(f64, f64)>,
    /// d(porosity)/dC at C = 0 (central difference, step 0.05).
    pub slope_at_0: f64,
    /// The porosity at C = 0.
    pub porosity_at_0: f64,
}

/// The porosity of one unit cell as a function of the threshold C, from psi sampled at the
/// midpoints of an `n`^3 grid over one period (sorted, so every query is a binary search).
#[derive(Debug, Clone)]
pub struct PorosityCurve {
    kind: TpmsKind,
    sorted: Vec<f64>,
}

/// The samples per axis of [`PorosityCurve::new`]'s default.
pub const CURVE_SAMPLES: usize = 96;

impl PorosityCurve {
    /// Samples psi of `kind` on `n`^3 cell midpoints of one period.
    pub fn new(kind: TpmsKind, n: usize) -> Self {
        let n = n.max(4);
        let t: Vec<AxisTrig> = (0..n)
            .map(|i| AxisTrig::new(TAU * (i as f64 + 0.5) / n as f64))
            .collect();
        let mut sorted = Vec::with_capacity(n * n * n);
        for x in &t {
            for y in &t {
                for z in &t {
                    sorted.push(kind.psi_trig(*x, *y, *z));
                }
            }
        }
        sorted.sort_unstable_by(f64::total_cmp);
        PorosityCurve { kind, sorted }
    }

    /// The TPMS type.
    pub fn kind(&self) -> TpmsKind {
        self.kind
    }

    /// The median of psi over the cell: the threshold of porosity 1/2 for pore and rod.
    pub fn median(&self) -> f64 {
        self.sorted[self.sorted.len() / 2]
    }

    /// The curve of `structure` over the valid range in `steps` points (at least 2), with its
    /// porosity and slope at C = 0: what `porospline tpms curves` prints and plots.
    pub fn summary(&self, structure: Structure, steps: usize) -> CurveSummary {
        let steps = steps.max(2);
        let (lo, hi) = self.kind.valid_range(structure);
        let points = (0..steps)
            .map(|i| {
                let c = lo + (hi - lo) * i as f64 / (steps - 1) as f64;
                (c, self.porosity(structure, c))
            })
            .collect();
        let h = 0.05;
        CurveSummary {
            tpms: self.kind,
            structure,
            points,
            slope_at_0: (self.porosity(structure, h) - self.porosity(structure, -h)) / (2.0 * h),
            porosity_at_0: self.porosity(structure, 0.0),
        }
    }

    /// Fraction of samples with psi < c.
    fn below(&self, c: f64) -> f64 {
        self.sorted.partition_point(|&x| x < c) as f64 / self.sorted.len() as f64
    }

    /// Fraction of samples with psi <= c.
    fn at_or_below(&self, c: f64) -> f64 {
        self.sorted.partition_point(|&x| x <= c) as f64 / self.sorted.len() as f64
    }

    /// The porosity (1 - solid fraction) of a unit cell of `structure` at threshold `c`.
    pub fn porosity(&self, structure: Structure, c: f64) -> f64 {
        match structure {
            Structure::Pore => self.below(c),
            Structure::Rod => 1.0 - self.at_or_below(c),
            Structure::Sheet { thickness } => {
                1.0 - (self.at_or_below(c) - self.below(c - thickness))
            }
        }
    }

    /// The threshold in the valid range that gives `porosity`: the largest such C, found by a
    /// scan and bisection (pore porosity rises with C and rod porosity falls, so theirs is
    /// unique; a sheet's is lowest in the middle of the range, and the upper branch is taken).
    /// `None` when the valid range does not reach the target.
    pub fn threshold_for(&self, structure: Structure, porosity: f64) -> Option<f64> {
        let (lo, hi) = self.kind.valid_range(structure);
        let steps = 400;
        let at = |i: usize| hi - (hi - lo) * i as f64 / steps as f64;
        let f = |c: f64| self.porosity(structure, c) - porosity;
        let mut prev = (at(0), f(at(0)));
        if prev.1.abs() < 1e-12 {
            return Some(prev.0);
        }
        for i in 1..=steps {
            let c = at(i);
            let v = f(c);
            if v == 0.0 || (v < 0.0) != (prev.1 < 0.0) {
                // Bracket [c, prev.0]: bisect.
                let (mut a, mut b, fb) = (c, prev.0, prev.1);
                for _ in 0..60 {
                    let m = 0.5 * (a + b);
                    if (f(m) < 0.0) == (fb < 0.0) {
                        b = m;
                    } else {
                        a = m;
                    }
                }
                return Some(0.5 * (a + b));
            }
            prev = (c, v);
        }
        None
    }

    /// A monotone table for inverting porosity fast: the run of the curve that ends at the high
    /// end of the valid range (all of it for pore and rod; the upper branch for a sheet).
    pub fn inverse_table(&self, structure: Structure) -> InverseTable {
        let (lo, hi) = self.kind.valid_range(structure);
        let n = 2000;
        let cs: Vec<f64> = (0..=n)
            .map(|i| lo + (hi - lo) * i as f64 / n as f64)
            .collect();
        let ps: Vec<f64> = cs.iter().map(|&c| self.porosity(structure, c)).collect();
        // The branch that ends at the top: rising from the lowest point if the top value is in
        // the upper half of the curve's range, falling from the highest point otherwise; made
        // monotone by a running extremum (sampling leaves flickers of 1e-6).
        let (imin, imax) = (0..=n).fold((0, 0), |(a, b), i| {
            (
                if ps[i] < ps[a] { i } else { a },
                if ps[i] > ps[b] { i } else { b },
            )
        });
        let increasing = ps[n] >= 0.5 * (ps[imin] + ps[imax]);
        let start = if increasing { imin } else { imax };
        let (mut c, mut p) = (cs[start..].to_vec(), ps[start..].to_vec());
        for i in 1..p.len() {
            p[i] = if increasing {
                p[i].max(p[i - 1])
            } else {
                p[i].min(p[i - 1])
            };
        }
        if !increasing {
            c.reverse();
            p.reverse();
        }
        InverseTable { c, p }
    }

    /// The porosity of a sheet of thickness `t` centred at [`TpmsKind::sheet_centre`]: the
    /// solid is |psi - c0| <= t/2.
    pub fn centred_sheet_porosity(&self, t: f64) -> f64 {
        let c0 = self.kind.sheet_centre();
        self.porosity(Structure::Sheet { thickness: t }, c0 + 0.5 * t)
    }

    /// Porosity -> thickness of a centred sheet ([`PorosityCurve::centred_sheet_porosity`]),
    /// over the thicknesses from 0 to [`TpmsKind::max_sheet_thickness`]: the porosity falls as
    /// the band widens, so the inverse is unique.
    pub fn centred_sheet_table(&self) -> InverseTable {
        let n = 2000;
        let max = self.kind.max_sheet_thickness();
        // Thickness from thickest to thinnest: porosity rising.
        let c: Vec<f64> = (0..=n).map(|i| max * (n - i) as f64 / n as f64).collect();
        let mut p: Vec<f64> = c.iter().map(|&t| self.centred_sheet_porosity(t)).collect();
        for i in 1..p.len() {
            p[i] = p[i].max(p[i - 1]);
        }
        InverseTable { c, p }
    }

    /// The smallest and largest unit-cell porosity over the valid range.
    pub fn reachable_porosity(&self, structure: Structure) -> (f64, f64) {
        let (lo, hi) = self.kind.valid_range(structure);
        (0..=400)
            .map(|i| self.porosity(structure, lo + (hi - lo) * i as f64 / 400.0))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p), b.max(p))
            })
    }
}

/// Porosity -> threshold by interpolation in a monotone table (see
/// [`PorosityCurve::inverse_table`]).
#[derive(Debug, Clone)]
pub struct InverseTable {
    c: Vec<f64>,
    p: Vec<f64>,
}

impl InverseTable {
    /// The porosities the table covers.
    pub fn range(&self) -> (f64, f64) {
        (self.p[0], self.p[self.p.len() - 1])
    }

    /// The threshold for `porosity`, or `None` outside the table's range.
    pub fn threshold(&self, porosity: f64) -> Option<f64> {
        let (lo, hi) = self.range();
        if !(porosity >= lo && porosity <= hi) {
            return None;
        }
        let i = self
            .p
            .partition_point(|&x| x < porosity)
            .clamp(1, self.p.len() - 1);
        let (p0, p1) = (self.p[i - 1], self.p[i]);
        let t = if p1 > p0 {
            (porosity - p0) / (p1 - p0)
        } else {
            0.0
        };
        Some(self.c[i - 1] + t * (self.c[i] - self.c[i - 1]))
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn porosity_curves_match_the_published_slopes() {
        // SPEC.md: pore porosity is about 0.5 + 0.289 C (P), 0.5 + 0.334 C (G), 0.5 + 0.59 C (D).
        for (kind, slope) in [
            (TpmsKind::P, 0.289),
            (TpmsKind::G, 0.334),
            (TpmsKind::D, 0.59),
        ] {
            let c = PorosityCurve::new(kind, 64);
            assert!(
                (c.porosity(Structure::Pore, 0.0) - 0.5).abs() < 0.01,
                "{kind:?}"
            );
            let s = (c.porosity(Structure::Pore, 0.2) - c.porosity(Structure::Pore, -0.2)) / 0.4;
            assert!((s - slope).abs() < 0.03, "{kind:?}: slope {s} vs {slope}");
            // Rod is the complement.
            let r = c.porosity(Structure::Rod, 0.3) + c.porosity(Structure::Pore, 0.3);
            assert!((r - 1.0).abs() < 1e-3);
        }
        let c = PorosityCurve::new(TpmsKind::G, 64);
        let sheet = Structure::Sheet { thickness: 0.2 };
        let p = c.porosity(sheet, 0.1);
        let back = c.threshold_for(sheet, p).unwrap();
        assert!((c.porosity(sheet, back) - p).abs() < 1e-3, "{back}");
        let t = c.threshold_for(Structure::Pore, 0.6).unwrap();
        assert!((c.porosity(Structure::Pore, t) - 0.6).abs() < 1e-4);
        assert!(c.threshold_for(Structure::Pore, 0.99).is_none());
        for st in [Structure::Pore, Structure::Rod, sheet] {
            let table = c.inverse_table(st);
            let (a, b) = table.range();
            let target = 0.3 * a + 0.7 * b;
            let t = table.threshold(target).unwrap();
            assert!((c.porosity(st, t) - target).abs() < 2e-3, "{st:?}");
        }
    }
}
