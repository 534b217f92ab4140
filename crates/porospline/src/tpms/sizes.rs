//! Pore size and wall thickness of one unit cell as functions of the design parameter, per
//! unit cell size: what `--pore-size` and `--wall-thickness` invert.
//!
//! The unit cell's solid is voxelized straight from psi (no mesh) over one period, and the
//! local thickness of the solid and of the void is measured with the grid wrapped around
//! ([`Boundary::Periodic`]: the same algorithm the report uses on the real mesh). The wall thickness and pore size of a design are the medians of those
//! (by volume), the same statistics the report measures on the real mesh.
//!
//! The parameter is the threshold C for pore and rod structures. For sheets it is the band's
//! thickness t, with the band centred at [`TpmsKind::sheet_centre`] c0 (the minimal surface,
//! c0 = 0, for Table 1's types): C = c0 + t/2, so c0 + t/2 >= psi >= c0 - t/2.

use std::f64::consts::TAU;

use serde::Serialize;

use super::{AxisTrig, Structure, TpmsKind};
use crate::voxel::{local_thickness_with, Boundary};

/// Voxels per period of [`SizeCurve::new`]'s default: wall and pore medians within 6 % of a
/// 64-per-period reference (measured: P rod walls 0.758 against 0.794 of a period, the
/// largest gap; the voxel measure is up to 1.5 voxels low on rods and balls).
pub const SIZE_VOXELS: usize = 32;

/// Parameter values sampled by default.
pub const SIZE_STEPS: usize = 17;

/// A length the design can be asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SizeQuantity {
    /// The pore size: the median local thickness of the void.
    PoreSize,
    /// The wall thickness: the median local thickness of the solid.
    WallThickness,
}

impl SizeQuantity {
    /// The design field's name: `pore_size` or `wall_thickness`.
    pub fn field(self) -> &'static str {
        match self {
            SizeQuantity::PoreSize => "pore_size",
            SizeQuantity::WallThickness => "wall_thickness",
        }
    }

    /// Words for messages: `pore size` or `wall thickness`.
    pub fn words(self) -> &'static str {
        match self {
            SizeQuantity::PoreSize => "pore size",
            SizeQuantity::WallThickness => "wall thickness",
        }
    }
}

/// One sample of a size curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SizePoint {
    /// The design parameter: C for pore and rod, the band thickness t for a sheet.
    pub parameter: f64,
    /// The porosity of the unit cell.
    pub porosity: f64,
    /// Median wall thickness, in unit cell sizes.
    pub wall: f64,
    /// Median pore size, in unit cell sizes.
    pub pore: f64,
}

/// Wall thickness and pore size (per unit cell size) against the design parameter.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SizeCurve {
    /// The TPMS type.
    pub tpms: TpmsKind,
    /// `pore`, `rod` or `sheet`.
    pub structure: &'static str,
    /// What the parameter is: `threshold` or `sheet_thickness`.
    pub parameter: &'static str,
    /// The samples, parameter increasing.
    pub points: Vec<SizePoint>,
}

/// The design a size curve's parameter stands for: the structure and the threshold (for a
/// sheet, the band of that thickness centred at [`TpmsKind::sheet_centre`]).
pub fn design_at(kind: TpmsKind, structure: Structure, parameter: f64) -> (Structure, f64) {
    match structure {
        Structure::Sheet { .. } => (
            Structure::Sheet {
                thickness: parameter,
            },
            kind.sheet_centre() + 0.5 * parameter,
        ),
        s => (s, parameter),
    }
}

/// The parameter range a size curve covers: the valid range of C for pore and rod; for a
/// sheet, the band thicknesses whose centred band stays inside the valid range (from 5 % of
/// the thickest up).
pub fn parameter_range(kind: TpmsKind, structure: Structure) -> (f64, f64) {
    match structure {
        Structure::Sheet { .. } => {
            let t = kind.max_sheet_thickness();
            (0.05 * t, t)
        }
        _ => kind.valid_range(structure),
    }
}

/// The median local thickness (per period) of the phase where `inside` is true on an `n`^3
/// periodic voxelization of one period.
fn median_thickness(inside: &[bool], n: usize) -> f64 {
    let t = local_thickness_with(inside, [n, n, n], Boundary::Periodic);
    median(t.into_iter().filter(|&x| x > 0.0).collect()) / n as f64
}

/// The median of `v` (0 when empty).
fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mid = v.len() / 2;
    *v.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// The median (by volume) of a sheet's normal thickness (per period) over the band samples
/// of an `m`^3 grid: at each sample, the chord of the band along the line through it in the
/// direction of grad psi. Where the sheet is flat against its thickness this is its local
/// thickness, which voxels cannot resolve at any affordable size (a 0.2 band of the gyroid is
/// 1/40 of a period).
fn sheet_wall(kind: TpmsKind, t: f64, c: f64, m: usize) -> f64 {
    use rayon::prelude::*;
    let inside = |p: [f64; 3]| {
        let g = kind.psi(p[0], p[1], p[2]);
        g <= c && g >= c - t
    };
    let h = 1e-5;
    let v: Vec<f64> = (0..m * m * m)
        .into_par_iter()
        .filter_map(|a| {
            let p = [a % m, (a / m) % m, a / (m * m)].map(|i| TAU * (i as f64 + 0.5) / m as f64);
            if !inside(p) {
                return None;
            }
            let d = |k: usize| {
                let (mut lo, mut hi) = (p, p);
                lo[k] -= h;
                hi[k] += h;
                (kind.psi(hi[0], hi[1], hi[2]) - kind.psi(lo[0], lo[1], lo[2])) / (2.0 * h)
            };
            let g = [d(0), d(1), d(2)];
            let len = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
            if len < 1e-9 {
                return None;
            }
            let n = g.map(|x| x / len);
            // The distance along +n or -n to the band's edge: steps of 1/200 period, then
            // bisection.
            let reach = |sign: f64| {
                let at = |s: f64| [0, 1, 2].map(|k| p[k] + sign * s * n[k]);
                let step = TAU / 200.0;
                let mut s = 0.0;
                while inside(at(s + step)) && s < TAU {
                    s += step;
                }
                let (mut a, mut b) = (s, s + step);
                for _ in 0..30 {
                    let mid = 0.5 * (a + b);
                    if inside(at(mid)) {
                        a = mid;
                    } else {
                        b = mid;
                    }
                }
                0.5 * (a + b)
            };
            Some((reach(1.0) + reach(-1.0)) / TAU)
        })
        .collect();
    median(v)
}

/// Which voxel centres of an `n`^3 grid over one period are solid.
fn voxelize(kind: TpmsKind, structure: Structure, c: f64, n: usize) -> Vec<bool> {
    let trig: Vec<AxisTrig> = (0..n)
        .map(|i| AxisTrig::new(TAU * (i as f64 + 0.5) / n as f64))
        .collect();
    let mut solid = vec![false; n * n * n];
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                solid[i + n * (j + n * k)] =
                    structure.is_solid(kind.psi_trig(trig[i], trig[j], trig[k]) - c);
            }
        }
    }
    solid
}

/// A sheet's walls are voxelized this many halves finer than the pores (80 per period at the
/// default 32).
const SHEET_VOXELS_FACTOR: usize = 5;

/// Fewest voxels across a median wall that the voxel measure is trusted with.
const MIN_WALL_VOXELS: f64 = 6.0;

/// Wall and pore medians (per cell size) and porosity of one unit cell of `structure` at
/// threshold `c`, voxelized at `n` voxels per period. A sheet's wall is voxelized at 2.5 `n`
/// per period, or where even that leaves under 6 voxels across, is its normal chord (see
/// `sheet_wall`, sampled at `n` per period).
pub fn cell_sizes(kind: TpmsKind, structure: Structure, c: f64, n: usize) -> SizePoint {
    let n = n.max(8);
    let solid = voxelize(kind, structure, c, n);
    let void: Vec<bool> = solid.iter().map(|&s| !s).collect();
    let solid_count = solid.iter().filter(|&&s| s).count();
    let wall = match structure {
        Structure::Sheet { thickness } => {
            // A sheet is thin: its own finer voxelization where that resolves it (the local
            // thickness of a sheet of varying thickness is above its normal thickness, 10 %
            // for the gyroid), its normal chord where even that cannot.
            let chord = sheet_wall(kind, thickness, c, n);
            let fine = SHEET_VOXELS_FACTOR * n / 2;
            if chord * fine as f64 >= MIN_WALL_VOXELS {
                median_thickness(&voxelize(kind, structure, c, fine), fine)
            } else {
                chord
            }
        }
        _ => median_thickness(&solid, n),
    };
    SizePoint {
        parameter: c,
        porosity: 1.0 - solid_count as f64 / (n * n * n) as f64,
        wall,
        pore: median_thickness(&void, n),
    }
}

impl SizeCurve {
    /// The curve of `kind` and `structure` (a sheet's own thickness is ignored: the thickness
    /// is the parameter) at `steps` parameter values over [`parameter_range`], each cell
    /// voxelized at `n` voxels per period.
    pub fn new(kind: TpmsKind, structure: Structure, n: usize, steps: usize) -> SizeCurve {
        use rayon::prelude::*;
        let (lo, hi) = parameter_range(kind, structure);
        let steps = steps.max(2);
        let points = (0..steps)
            .into_par_iter()
            .map(|i| {
                let p = lo + (hi - lo) * i as f64 / (steps - 1) as f64;
                let (s, c) = design_at(kind, structure, p);
                SizePoint {
                    parameter: p,
                    ..cell_sizes(kind, s, c, n)
                }
            })
            .collect();
        SizeCurve {
            tpms: kind,
            structure: structure.name(),
            parameter: match structure {
                Structure::Sheet { .. } => "sheet_thickness",
                _ => "threshold",
            },
            points,
        }
    }

    /// The curve at the default voxels and steps ([`SIZE_VOXELS`], [`SIZE_STEPS`]), computed
    /// once per type and structure in a process (a second design of the same kind reuses it).
    pub fn cached(kind: TpmsKind, structure: Structure) -> SizeCurve {
        use std::sync::Mutex;
        static CACHE: Mutex<Vec<SizeCurve>> = Mutex::new(Vec::new());
        let name = structure.name();
        if let Ok(c) = CACHE.lock() {
            if let Some(hit) = c.iter().find(|c| c.tpms == kind && c.structure == name) {
                return hit.clone();
            }
        }
        let curve = SizeCurve::new(kind, structure, SIZE_VOXELS, SIZE_STEPS);
        if let Ok(mut c) = CACHE.lock() {
            c.push(curve.clone());
        }
        curve
    }

    /// The smallest and largest value of `q` (per cell size) over the curve.
    pub fn reach(&self, q: SizeQuantity) -> (f64, f64) {
        self.points
            .iter()
            .map(|p| value(p, q))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            })
    }

    /// The parameter that gives `q` = `ratio` (per cell size); `None` outside
    /// [`SizeCurve::reach`]. See [`SizeCurve::inverse`] for many queries.
    pub fn parameter_for(&self, q: SizeQuantity, ratio: f64) -> Option<f64> {
        self.inverse(q).parameter(ratio)
    }

    /// The curve of `q` made monotone (a running extremum: the voxel medians move in steps),
    /// for inverting by linear interpolation.
    pub fn inverse(&self, q: SizeQuantity) -> SizeInverse {
        let xs: Vec<f64> = self.points.iter().map(|p| p.parameter).collect();
        let mut ys: Vec<f64> = self.points.iter().map(|p| value(p, q)).collect();
        let increasing = ys[ys.len() - 1] >= ys[0];
        for i in 1..ys.len() {
            ys[i] = if increasing {
                ys[i].max(ys[i - 1])
            } else {
                ys[i].min(ys[i - 1])
            };
        }
        SizeInverse { xs, ys }
    }
}

/// A size curve's monotone inverse (see [`SizeCurve::inverse`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SizeInverse {
    xs: Vec<f64>,
    ys: Vec<f64>,
}

impl SizeInverse {
    /// The parameter whose size (per cell size) is `ratio`, by linear interpolation; `None`
    /// outside the curve's range.
    pub fn parameter(&self, ratio: f64) -> Option<f64> {
        let (xs, ys) = (&self.xs, &self.ys);
        let n = ys.len();
        let (lo, hi) = (ys[0].min(ys[n - 1]), ys[0].max(ys[n - 1]));
        if !(ratio >= lo && ratio <= hi) {
            return None;
        }
        for i in 1..n {
            let (a, b) = (ys[i - 1], ys[i]);
            if (a.min(b)..=a.max(b)).contains(&ratio) {
                let t = if b != a { (ratio - a) / (b - a) } else { 0.0 };
                return Some(xs[i - 1] + t * (xs[i] - xs[i - 1]));
            }
        }
        None
    }
}

fn value(p: &SizePoint, q: SizeQuantity) -> f64 {
    match q {
        SizeQuantity::PoreSize => p.pore,
        SizeQuantity::WallThickness => p.wall,
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn the_curves_move_the_right_way_and_agree_with_a_finer_voxelization() {
        // Pore structure: a higher threshold removes solid, so walls thin and pores widen.
        let c = SizeCurve::new(TpmsKind::G, Structure::Pore, 24, 5);
        let first = c.points[0];
        let last = c.points[c.points.len() - 1];
        assert!(first.wall > last.wall && first.pore < last.pore, "{c:?}");
        assert!(first.porosity < last.porosity);
        // At C = 0 the gyroid's two phases are congruent: equal wall and pore.
        let mid = c.points[2];
        assert!(mid.parameter.abs() < 1e-12);
        assert!((mid.wall - mid.pore).abs() < 0.02, "{mid:?}");
        // Against 64 voxels per period.
        for (kind, s, p) in [
            (TpmsKind::G, Structure::Pore, 0.4),
            (TpmsKind::P, Structure::Rod, -0.3),
            (TpmsKind::D, Structure::Sheet { thickness: 0.8 }, 0.4),
        ] {
            let a = cell_sizes(kind, s, p, SIZE_VOXELS);
            let b = cell_sizes(kind, s, p, 64);
            for (x, y) in [(a.wall, b.wall), (a.pore, b.pore)] {
                assert!((x - y).abs() <= 0.06 * y, "{kind:?} {s:?}: {a:?} vs {b:?}");
            }
            assert!((a.porosity - b.porosity).abs() < 0.01);
        }
        // Inversion lands back on the curve.
        let r = 0.5 * (first.wall + last.wall);
        let t = c.parameter_for(SizeQuantity::WallThickness, r).unwrap();
        assert!(t > first.parameter && t < last.parameter);
        assert!(c.parameter_for(SizeQuantity::WallThickness, 2.0).is_none());
    }

    #[test]
    fn a_centred_sheet_thickens_its_walls_with_its_band() {
        let c = SizeCurve::new(TpmsKind::G, Structure::Sheet { thickness: 0.2 }, 24, 4);
        for w in c.points.windows(2) {
            assert!(w[1].wall > w[0].wall && w[1].pore < w[0].pore, "{c:?}");
        }
    }
}
