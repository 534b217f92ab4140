//! Porosity held in the part, measured on the mesh. The unit cell's porosity curve gives
//! the threshold for a porosity in an endless lattice; a filled part cuts the lattice where it ends
//! (a P pore in a 30 x 20 x 10 mm box of 4 mm cells is 0.624 porous where the curve says 0.600,
//! by Monte Carlo on the exact solid), and the grid rounds the creases where the lattice meets
//! the part's surface (0.3 to 1 point more). So the infill's threshold (or a solved sheet's
//! thickness) is moved by one offset everywhere until the mesh itself, made on the run's own
//! grid, has the target porosity: a trial run, a step along the curve's slope, a second trial,
//! and a secant step from the two.

use std::time::Instant;

use super::{JobError, Result};
use crate::pipeline::{generate_streamed, Design, GenerateOptions, PorosityTrim, Progress, Stage};
use crate::tdf::{thickness_bounds, Threshold};
use crate::tpms::{PorosityCurve, Structure, CURVE_SAMPLES};

/// The trim stops when the mesh's porosity is this close to the target.
pub const TRIM_TOLERANCE: f64 = 0.001;

/// A TBSS is trimmed only when its unit cells miss the curve by more than this: the region
/// correction's own tolerance (the default design's cells miss it by 0.0011, its part by
/// 0.0004, and a trim from the cells' mean setting would not bring the graded part closer).
pub const UNIT_CELL_TOLERANCE: f64 = 0.002;

/// What the trim moves by one offset everywhere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Knob {
    /// The threshold C of a pore, rod or sheet of a given thickness.
    Threshold,
    /// The thickness t of a sheet centred on the type's centre: C moves by half the offset.
    CentredSheet,
}

/// A planned trim: the part's target and what moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrimPlan {
    /// The target's mean over the part's volume.
    pub target: f64,
    /// What moves.
    pub knob: Knob,
    /// What a TBSS's region correction left between the target and the exact solid's
    /// porosity in the part (by its samples; 0 without one): the unit cells aim past the curve
    /// by as much, so that the part's mesh meets the target, not the exact solid.
    pub residual: f64,
}

/// The design with its knob moved by `offset`, clamped into the valid range; and whether it
/// was clamped.
fn shifted(design: &Design, knob: Knob, offset: f64) -> (Design, bool) {
    let mut d = design.clone();
    let clamped = std::cell::Cell::new(false);
    let clamp = |x: f64, (lo, hi): (f64, f64)| {
        let c = x.clamp(lo, hi);
        clamped.set(clamped.get() | (c != x));
        c
    };
    match knob {
        Knob::Threshold => {
            let range = design.tpms.valid_range(design.structure);
            d.threshold = match &design.threshold {
                Threshold::Constant(c) => Threshold::Constant(clamp(c + offset, range)),
                Threshold::Spline(s) => {
                    Threshold::Spline(s.map_control(|c| clamp(c + offset, range)))
                }
                // Not made by a porosity target; left alone.
                Threshold::Expr(e) => Threshold::Expr(e.clone()),
            };
        }
        Knob::CentredSheet => {
            let bounds = thickness_bounds(design.tpms);
            let centre = design.tpms.sheet_centre();
            match (&design.sheet_thickness, design.structure) {
                (Some(Threshold::Spline(t)), _) => {
                    let t = t.map_control(|x| clamp(x + offset, bounds));
                    d.threshold = Threshold::Spline(t.map_control(|x| centre + 0.5 * x));
                    d.sheet_thickness = Some(Threshold::Spline(t));
                }
                (None, Structure::Sheet { thickness }) => {
                    let t = clamp(thickness + offset, bounds);
                    d.structure = Structure::Sheet { thickness: t };
                    // In the threshold's own form: a TDF file needs its spline.
                    d.threshold = match &design.threshold {
                        Threshold::Spline(s) => {
                            Threshold::Spline(s.map_control(|_| centre + 0.5 * t))
                        }
                        _ => Threshold::Constant(centre + 0.5 * t),
                    };
                }
                _ => {}
            }
        }
    }
    (d, clamped.get())
}

/// The knob's mean setting in `design`: the threshold's, or a centred sheet's thickness.
fn setting(design: &Design, knob: Knob) -> f64 {
    match (knob, &design.sheet_thickness, design.structure) {
        (Knob::CentredSheet, Some(t), _) => mean_of(t),
        (Knob::CentredSheet, None, Structure::Sheet { thickness }) => thickness,
        _ => mean_of(&design.threshold),
    }
}

/// The unit cell's porosity by the type's curve where the knob is at `x`.
fn curve_at(curve: &PorosityCurve, structure: Structure, knob: Knob, x: f64) -> f64 {
    match knob {
        Knob::Threshold => curve.porosity(structure, x),
        Knob::CentredSheet => curve.centred_sheet_porosity(x.max(0.0)),
    }
}

/// The unit cell's d(porosity)/d(offset) at the design's mean setting (a central difference
/// on the type's porosity curve; a thickness stops at 0).
fn slope(curve: &PorosityCurve, design: &Design, knob: Knob) -> f64 {
    let h = 0.02;
    let x = setting(design, knob);
    let lo = match knob {
        Knob::Threshold => x - h,
        Knob::CentredSheet => (x - h).max(0.0),
    };
    let at = |x| curve_at(curve, design.structure, knob, x);
    (at(x + h) - at(lo)) / (x + h - lo)
}

/// A trial's progress, by slabs, as the trim's.
struct AsTrim<'a>(&'a dyn Progress);

impl Progress for AsTrim<'_> {
    fn update(&self, stage: Stage, done: usize, total: usize) {
        if stage == Stage::Stream {
            self.0.update(Stage::Trim, done, total);
        }
    }
}

/// The mean of a threshold or thickness field (a spline's control values).
fn mean_of(t: &Threshold) -> f64 {
    match t {
        Threshold::Constant(c) => *c,
        Threshold::Spline(s) => s.control().iter().sum::<f64>() / s.control().len() as f64,
        Threshold::Expr(e) => e.eval(&[0.5, 0.5, 0.5]),
    }
}

/// Two unit cells a side of `design`'s type and structure, at its mean setting, on a grid of
/// its grid cells per unit cell: where a TBSS's whole cells are, without its distortion.
fn unit_cells(design: &Design, resolution: [usize; 3], knob: Knob) -> (Design, [usize; 3]) {
    const CELLS: f64 = 2.0;
    let grid = [0, 1, 2]
        .map(|a| ((CELLS * resolution[a] as f64 / design.periods.0[a]).round() as usize).max(4));
    let mut d = design.clone();
    d.tbss =
        crate::tbss::box_solid(glam::DVec3::ZERO, glam::DVec3::ONE).expect("a unit box is a solid");
    d.periods = crate::tpms::PeriodCoefficients([CELLS; 3]);
    d.part = None;
    d.sheet_thickness = None;
    let x = setting(design, knob);
    d.threshold = Threshold::Constant(match knob {
        Knob::CentredSheet => {
            d.structure = Structure::Sheet { thickness: x };
            design.tpms.sheet_centre() + 0.5 * x
        }
        Knob::Threshold => x,
    });
    (d, grid)
}

/// Trims `design` so that its mesh on `options`' grid has the plan's porosity in the part,
/// and replaces it by the trimmed one. A filled part is tried whole (up to two trial runs on
/// the run's grid, in streamed memory, nothing kept): its cut cells and the creases at its
/// surface are the part's own. A TBSS's cells are whole, and its correction by regions already
/// holds the target on the exact solid; what the grid adds is the same in every cell, so two
/// unit cells a side at the run's grid cells per unit cell are tried instead, against the
/// curve, and their offset is the run's.
pub fn trim(
    design: &mut Design,
    options: &GenerateOptions,
    plan: TrimPlan,
    progress: &dyn Progress,
) -> Result<PorosityTrim> {
    let start = Instant::now();
    let progress = AsTrim(progress);
    let curve = PorosityCurve::new(design.tpms, CURVE_SAMPLES);
    let (probe, goal, trial_options, on) = match design.part {
        Some(_) => (design.clone(), plan.target, options.resolution, "the part"),
        None => {
            let (d, grid) = unit_cells(design, options.resolution, plan.knob);
            let goal =
                curve_at(&curve, d.structure, plan.knob, setting(&d, plan.knob)) + plan.residual;
            (
                d,
                goal,
                grid,
                "two unit cells a side at the run's grid cells per cell",
            )
        }
    };
    let trial_options = GenerateOptions {
        resolution: trial_options,
        simplify: None,
        keep_param_mesh: false,
        jacobian_samples: 21,
        ..*options
    };
    let trial = |d: &Design| -> Result<f64> {
        let r = generate_streamed(d, &trial_options, &progress, &mut |_, _| {
            Ok::<(), JobError>(())
        })?;
        Ok(r.report.porosity)
    };
    let field = match plan.knob {
        Knob::Threshold => "threshold",
        Knob::CentredSheet => "sheet thickness",
    };
    let tolerance = match design.part {
        Some(_) => TRIM_TOLERANCE,
        None => UNIT_CELL_TOLERANCE,
    };
    let p0 = trial(&probe)?;
    let mut trials = vec![(0.0, p0)];
    let mut offset = 0.0;
    let s = slope(&curve, &probe, plan.knob);
    if (p0 - goal).abs() > tolerance && s.abs() > 1e-6 {
        // Along the curve's slope, then along the secant of the two trials.
        let o1 = -(p0 - goal) / s;
        let (d1, c1) = shifted(&probe, plan.knob, o1);
        let p1 = trial(&d1)?;
        trials.push((o1, p1));
        offset = o1;
        if (p1 - goal).abs() > TRIM_TOLERANCE && p1 != p0 && !c1 {
            let o2 = o1 - (p1 - goal) * o1 / (p1 - p0);
            // A secant that leaves the slope's side by more than twice its step is a sign of
            // a porosity that does not follow the offset (a sheet's band near its ends): the
            // first step stays.
            if o2.is_finite() && (o2 - o1).abs() <= 2.0 * o1.abs() {
                offset = o2;
            }
        }
    }
    // Out of reach: the trials' design held at the valid range's edge and still short of
    // the goal. (A graded spline may have values at an edge already and still reach it.)
    let last = trials.last().map_or(p0, |t| t.1);
    let clamped =
        offset != 0.0 && shifted(&probe, plan.knob, offset).1 && (last - goal).abs() > tolerance;
    if offset != 0.0 {
        *design = shifted(design, plan.knob, offset).0;
    }
    Ok(PorosityTrim {
        target: plan.target,
        trials_on: on,
        goal,
        field,
        trials,
        offset,
        clamped,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// The mean of `target(u, v, w)` over the part's volume: at the midpoints of a 48^3 grid over
/// the part's box, inside by the part's parity.
pub fn part_mean(clip: &crate::part::PartClip, target: &crate::expr::Expr) -> f64 {
    use rayon::prelude::*;
    const N: usize = 48;
    let mid = |k: usize| (k as f64 + 0.5) / N as f64;
    let along =
        |a: usize| -> Vec<f64> { (0..N).map(|k| clip.lo[a] + clip.size[a] * mid(k)).collect() };
    let (ys, zs) = (along(1), along(2));
    let (sum, count) = (0..N)
        .into_par_iter()
        .map(|i| {
            let x = clip.lo[0] + clip.size[0] * mid(i);
            let (mut sum, mut count) = (0.0, 0usize);
            clip.part.plane_parity(x, &ys, &zs, |at, _, inside| {
                if inside {
                    sum += target.eval(&[mid(i), mid(at / N), mid(at % N)]);
                    count += 1;
                }
            });
            (sum, count)
        })
        .reduce(|| (0.0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    if count > 0 {
        sum / count as f64
    } else {
        target.eval(&[0.5, 0.5, 0.5])
    }
}

/// The mean of `target(u, v, w)` over a solid's volume: at the midpoints of a 48^3 grid of the
/// parameter cube, each weighted by |det J|.
pub fn solid_mean(tbss: &crate::tbss::Tbss, target: &crate::expr::Expr) -> f64 {
    const N: usize = 48;
    let mid: Vec<f64> = (0..N).map(|k| (k as f64 + 0.5) / N as f64).collect();
    let det = tbss.det_j_grid(&mid, &mid, &mid);
    let (mut sum, mut weight) = (0.0, 0.0);
    for (at, d) in det.iter().enumerate() {
        let w = d.abs();
        let (i, j, k) = (at / (N * N), (at / N) % N, at % N);
        sum += w * target.eval(&[mid[i], mid[j], mid[k]]);
        weight += w;
    }
    if weight > 0.0 {
        sum / weight
    } else {
        target.eval(&[0.5, 0.5, 0.5])
    }
}
