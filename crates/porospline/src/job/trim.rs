//! Porosity held in a filled part, measured on the mesh. The unit cell's porosity curve gives
//! the threshold for a porosity in an endless lattice; a part cuts the lattice where it ends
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
                    d.threshold = Threshold::Constant(centre + 0.5 * t);
                }
                _ => {}
            }
        }
    }
    (d, clamped.get())
}

/// The unit cell's d(porosity)/d(offset) at the design's mean setting (a central difference
/// on the type's porosity curve).
fn slope(design: &Design, knob: Knob) -> f64 {
    let curve = PorosityCurve::new(design.tpms, CURVE_SAMPLES);
    let mean = |t: &Threshold| match t {
        Threshold::Constant(c) => *c,
        Threshold::Spline(s) => s.control().iter().sum::<f64>() / s.control().len() as f64,
        Threshold::Expr(e) => e.eval(&[0.5, 0.5, 0.5]),
    };
    let h = 0.02;
    match knob {
        Knob::Threshold => {
            let c = mean(&design.threshold);
            (curve.porosity(design.structure, c + h) - curve.porosity(design.structure, c - h))
                / (2.0 * h)
        }
        Knob::CentredSheet => {
            let t = match (&design.sheet_thickness, design.structure) {
                (Some(t), _) => mean(t),
                (None, Structure::Sheet { thickness }) => thickness,
                _ => 0.0,
            };
            let lo = (t - h).max(0.0);
            (curve.centred_sheet_porosity(t + h) - curve.centred_sheet_porosity(lo)) / (t + h - lo)
        }
    }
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

/// Trims `design` so that its mesh on `options`' grid has the plan's porosity in the part:
/// up to two trial runs in streamed memory (nothing kept), then the offset to make the run
/// with. The design is replaced by the trimmed one.
pub fn trim(
    design: &mut Design,
    options: &GenerateOptions,
    plan: TrimPlan,
    progress: &dyn Progress,
) -> Result<PorosityTrim> {
    let start = Instant::now();
    let options = GenerateOptions {
        simplify: None,
        keep_param_mesh: false,
        jacobian_samples: 21,
        ..*options
    };
    let progress = AsTrim(progress);
    let trial = |d: &Design| -> Result<f64> {
        let r = generate_streamed(d, &options, &progress, &mut |_, _| Ok::<(), JobError>(()))?;
        Ok(r.report.porosity)
    };
    let field = match plan.knob {
        Knob::Threshold => "threshold",
        Knob::CentredSheet => "sheet thickness",
    };
    let p0 = trial(design)?;
    let mut trials = vec![(0.0, p0)];
    let (mut offset, mut clamped) = (0.0, false);
    let s = slope(design, plan.knob);
    if (p0 - plan.target).abs() > TRIM_TOLERANCE && s.abs() > 1e-6 {
        // Along the curve's slope, then along the secant of the two trials.
        let o1 = -(p0 - plan.target) / s;
        let (d1, c1) = shifted(design, plan.knob, o1);
        let p1 = trial(&d1)?;
        trials.push((o1, p1));
        (offset, clamped) = (o1, c1);
        let mut best = d1;
        if (p1 - plan.target).abs() > TRIM_TOLERANCE && p1 != p0 && !c1 {
            let o2 = o1 - (p1 - plan.target) * o1 / (p1 - p0);
            // A secant that leaves the slope's side by more than twice its step is a sign of
            // a porosity that does not follow the offset (a sheet's band near its ends): the
            // first step stays.
            if o2.is_finite() && (o2 - o1).abs() <= 2.0 * o1.abs() {
                let (d2, c2) = shifted(design, plan.knob, o2);
                (offset, clamped, best) = (o2, c2, d2);
            }
        }
        *design = best;
    }
    Ok(PorosityTrim {
        target: plan.target,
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
