//! Graded sheets: a sheet's porosity and sizes are set by its thickness, so a porosity or size
//! target that varies over the part becomes a thickness field t(u, v, w) with the band centred
//! at [`TpmsKind::sheet_centre`] c0: the threshold is C = c0 + t/2 and the material is
//! c0 - t/2 <= psi <= c0 + t/2.
//!
//! The thickness is solved per grid vertex (the unit cell's centred-sheet porosity curve, or the
//! sheet's size curve, inverted), fitted to a B-spline within the thicknesses whose band stays
//! in the valid range (the bounded fit), and, for a porosity held in the part, corrected region
//! by region like a threshold ([`super::build_physical`]). The threshold is the thickness
//! spline with its control values mapped by c0 + t/2: a B-spline is affine in its control
//! values, so C = c0 + t/2 holds exactly everywhere.

use std::time::Instant;

use super::build::{porosity_grid, size_grid};
use super::physical::{correct, Corrected, RegionPorosity};
use super::{Result, TdfBuild, TdfError, TdfSpec};
use crate::bspline::BSplineVolume;
use crate::expr::Expr;
use crate::tbss::Tbss;
use crate::tpms::{
    PeriodCoefficients, PorosityCurve, SizeCurve, SizeQuantity, Structure, TpmsKind, CURVE_SAMPLES,
};

/// A graded sheet's two fields.
#[derive(Debug, Clone)]
pub struct SheetBuild {
    /// The thickness t, fitted within [`thickness_bounds`].
    pub thickness: TdfBuild,
    /// The threshold C = c0 + t/2, the thickness's spline with mapped control values.
    pub threshold: BSplineVolume<f64>,
}

/// What a sheet's thickness is solved for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SheetTarget<'a> {
    /// The unit-cell porosity, an expression in u, v, w.
    Porosity(&'a str),
    /// A pore size or wall thickness in mm (an expression in u, v, w) at cells of `cell_mm`.
    Size {
        /// Which size.
        quantity: SizeQuantity,
        /// The target in mm.
        expr: &'a str,
        /// The design's unit cell size in mm.
        cell_mm: f64,
    },
}

/// The thicknesses a solved sheet may take: from 0.1 % of the thickest to the thickest band
/// centred at c0 whose surfaces stay in the valid range ([`TpmsKind::max_sheet_thickness`]).
pub fn thickness_bounds(tpms: TpmsKind) -> (f64, f64) {
    let max = tpms.max_sheet_thickness();
    (1e-3 * max, max)
}

/// Solves, fits and (for a porosity with `physical`) corrects the thickness field of a sheet
/// of `tpms` for `target`; the grid, control values and fit come from `spec`.
pub fn build_sheet(
    spec: &TdfSpec,
    target: SheetTarget<'_>,
    tbss: &Tbss,
    tpms: TpmsKind,
    periods: PeriodCoefficients,
    physical: bool,
) -> Result<(SheetBuild, Option<RegionPorosity>)> {
    let start = Instant::now();
    let n = spec.grid;
    if n.iter().any(|&x| !(2..=1000).contains(&x)) {
        return Err(TdfError::value(
            "tdf.grid",
            format!("{n:?}: 2 to 1000 vertices per axis"),
        ));
    }
    let bounds = thickness_bounds(tpms);
    let sheet = Structure::Sheet {
        thickness: bounds.1,
    };
    let (field, text) = match target {
        SheetTarget::Porosity(t) => ("porosity", t),
        SheetTarget::Size { quantity, expr, .. } => (quantity.field(), expr),
    };
    let e = Expr::parse(text, &["u", "v", "w"]).map_err(TdfError::expr(field))?;
    let grid = match target {
        SheetTarget::Porosity(_) => {
            let table = PorosityCurve::new(tpms, CURVE_SAMPLES).centred_sheet_table();
            let reach = format!(
                "a {} sheet reaches with its band in the valid range",
                tpms.name()
            );
            porosity_grid(n, &e, &table, "porosity", &reach, "")?
        }
        SheetTarget::Size {
            quantity, cell_mm, ..
        } => {
            let curve = SizeCurve::cached(tpms, sheet);
            let who = format!("a {} sheet", tpms.name());
            size_grid(n, &e, &curve, quantity, cell_mm, field, &who)?
        }
    };
    let centre = tpms.sheet_centre();
    let (mut thickness, regions) = match target {
        SheetTarget::Porosity(t) if physical => {
            let (b, r) = correct(
                spec,
                t,
                grid,
                bounds,
                Corrected::CentredSheet { centre },
                (tbss, tpms, periods),
                start,
            )?;
            (b, Some(r))
        }
        _ => (spec.fit_grid(grid, None, None, Some(bounds), start)?, None),
    };
    thickness.report.method = match (target, physical) {
        (SheetTarget::Porosity(_), true) => "sheet thickness for porosity (physical)",
        (SheetTarget::Porosity(_), false) => "sheet thickness for porosity",
        (SheetTarget::Size { .. }, _) => "sheet thickness for size",
    }
    .into();
    thickness.report.expression = Some(text.to_string());
    thickness.report.seconds = start.elapsed().as_secs_f64();
    let threshold = thickness.spline.map_control(|t| centre + 0.5 * t);
    Ok((
        SheetBuild {
            thickness,
            threshold,
        },
        regions,
    ))
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::tdf::TdfMethod;

    #[test]
    fn a_graded_porosity_becomes_a_thickness_whose_cells_have_it() {
        // Parametric (the unit cube): each vertex's unit cell has the target porosity, and the
        // threshold is exactly the centred band's top.
        let tbss = crate::tbss::builtin("unit-cube").unwrap();
        let target = "0.75 + 0.15*u";
        let spec = TdfSpec::new(TdfMethod::Porosity(target.into()));
        let (b, r) = build_sheet(
            &spec,
            SheetTarget::Porosity(target),
            &tbss,
            TpmsKind::G,
            PeriodCoefficients([2.0; 3]),
            false,
        )
        .unwrap();
        assert!(r.is_none());
        let curve = PorosityCurve::new(TpmsKind::G, CURVE_SAMPLES);
        for &(u, v, w) in &[(0.1, 0.5, 0.5), (0.5, 0.2, 0.9), (0.93, 0.7, 0.3)] {
            let t = b.thickness.spline.eval(u, v, w);
            let want = 0.75 + 0.15 * u;
            let got = curve.centred_sheet_porosity(t);
            assert!((got - want).abs() < 0.005, "at u {u}: {got} vs {want}");
            let c = b.threshold.eval(u, v, w);
            assert!((c - 0.5 * t).abs() < 1e-12, "C {c} vs t/2 {}", 0.5 * t);
        }
        // The thickness stays in its bounds: its band in the valid range.
        let (lo, hi) = thickness_bounds(TpmsKind::G);
        assert!(b
            .thickness
            .spline
            .control()
            .iter()
            .all(|&t| (lo..=hi).contains(&t)));
    }

    #[test]
    fn a_porosity_no_centred_sheet_reaches_is_refused() {
        let spec = TdfSpec::new(TdfMethod::Porosity("0.2".into()));
        let e = build_sheet(
            &spec,
            SheetTarget::Porosity("0.2"),
            &crate::tbss::builtin("unit-cube").unwrap(),
            TpmsKind::G,
            PeriodCoefficients([2.0; 3]),
            false,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("outside what a g sheet reaches"), "{e}");
    }
}
