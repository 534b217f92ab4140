//! `porospline tpms ...`: the TPMS types, their valid ranges, porosity curves and size curves.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Subcommand;

use porospline::tpms::{
    derive_valid_range, CurveSummary, PorosityCurve, RangeOrigin, SizeCurve, Structure, TpmsKind,
    CURVE_SAMPLES, DEFAULT_SHEET_THICKNESS, DERIVED_MARGIN, SIZE_STEPS, SIZE_VOXELS,
};

#[derive(Debug, Subcommand)]
pub enum TpmsCommand {
    /// The types with their formulas and valid threshold ranges.
    List,
    /// Derive valid ranges from the connectivity of both phases on the periodic unit cell.
    Derive {
        /// Grid points per axis of one period (4 to 256).
        #[arg(long, default_value_t = 48, value_parser = super::args::bounded::<4, 256>)]
        samples: usize,
        /// Thresholds scanned between min and max psi (2 to 100000).
        #[arg(long, default_value_t = 400, value_parser = super::args::bounded::<2, 100000>)]
        steps: usize,
    },
    /// Unit-cell porosity against the threshold C over each valid range, with the slope at 0.
    Curves {
        /// Types, comma-separated (default p,d,g,iwp).
        #[arg(long, default_value = "p,d,g,iwp")]
        tpms: String,
        /// pore, rod or sheet (default pore).
        #[arg(long, default_value = "pore")]
        structure: String,
        /// Sheet thickness.
        #[arg(long, default_value_t = DEFAULT_SHEET_THICKNESS)]
        sheet_thickness: f64,
        /// Points per curve (2 to 100000).
        #[arg(long, default_value_t = 17, value_parser = super::args::bounded::<2, 100000>)]
        steps: usize,
        /// Also draw the curves into an SVG file.
        #[arg(long, value_name = "FILE.svg")]
        plot: Option<PathBuf>,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Median wall thickness and pore size of a unit cell against the threshold C (for a
    /// sheet, its thickness, the band centred on the surface): what --pore-size and
    /// --wall-thickness invert. Per unit cell size, or in mm with --cell-size.
    Sizes {
        /// The type.
        #[arg(long, default_value = "g")]
        tpms: String,
        /// pore, rod or sheet.
        #[arg(long, default_value = "pore")]
        structure: String,
        /// Give the sizes in mm for cells of this size.
        #[arg(long, value_name = "MM")]
        cell_size: Option<f64>,
        /// Points on the curve (2 to 200).
        #[arg(long, default_value_t = SIZE_STEPS, value_parser = super::args::bounded::<2, 200>)]
        steps: usize,
        /// Voxels per period (8 to 128).
        #[arg(long, default_value_t = SIZE_VOXELS, value_parser = super::args::bounded::<8, 128>)]
        voxels: usize,
        /// Also draw the curves into an SVG file.
        #[arg(long, value_name = "FILE.svg")]
        plot: Option<PathBuf>,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(cmd: TpmsCommand) -> Result<()> {
    match cmd {
        TpmsCommand::List => {
            for kind in TpmsKind::ALL {
                let (a, b) = kind.valid_range(Structure::Pore);
                let (c, d) = kind.valid_range(Structure::Sheet {
                    thickness: DEFAULT_SHEET_THICKNESS,
                });
                let origin = match kind.range_origin() {
                    RangeOrigin::Table1 => "Table 1",
                    _ => "derived from connectivity",
                };
                println!(
                    "{:<10} {}\n           valid C ({origin}): pore and rod [{a}, {b}], sheet [{c}, {d}]",
                    kind.name(),
                    kind.formula()
                );
            }
            Ok(())
        }
        TpmsCommand::Derive { samples, steps } => {
            println!(
                "both phases one component, periodic in 3 directions, on a {samples}^3 cell; valid = that interval shrunk by {DERIVED_MARGIN} of its half-width, rounded inward to 0.05"
            );
            for kind in TpmsKind::ALL {
                let used = kind.valid_range(Structure::Pore);
                match derive_valid_range(kind, samples, steps) {
                    Some(r) => println!(
                        "{:<10} complete for C in [{:.3}, {:.3}]; derived [{}, {}]; in use [{}, {}]",
                        kind.name(),
                        r.complete.0,
                        r.complete.1,
                        r.valid.0,
                        r.valid.1,
                        used.0,
                        used.1
                    ),
                    None => println!(
                        "{:<10} no complete interval found at this resolution",
                        kind.name()
                    ),
                }
            }
            Ok(())
        }
        TpmsCommand::Curves {
            tpms,
            structure,
            sheet_thickness,
            steps,
            plot,
            json,
        } => {
            if let Some(p) = &plot {
                super::args::check_output("--plot", p, &["svg"], &[])?;
            }
            let structure = Structure::parse(&structure, sheet_thickness)?;
            let kinds: Vec<TpmsKind> = tpms
                .split(',')
                .map(|t| TpmsKind::parse(t.trim()))
                .collect::<std::result::Result<_, _>>()?;
            if steps < 2 {
                bail!("--steps must be at least 2");
            }
            let curves: Vec<CurveSummary> = kinds
                .into_iter()
                .map(|k| PorosityCurve::new(k, CURVE_SAMPLES).summary(structure, steps))
                .collect();
            if json {
                let v: Vec<_> = curves
                    .iter()
                    .map(|c| serde_json::json!({"tpms": c.tpms.name(), "structure": structure.name(), "points": c.points, "slope_at_0": c.slope_at_0, "porosity_at_0": c.porosity_at_0}))
                    .collect();
                println!("{}", serde_json::to_string_pretty(&v)?);
            } else {
                println!(
                    "unit-cell porosity of the {} structure ({}^3 samples of one period)",
                    structure.name(),
                    CURVE_SAMPLES
                );
                for c in &curves {
                    println!(
                        "{}: porosity at C=0 {:.4}, slope d(porosity)/dC at 0 {:.4}",
                        c.tpms.name(),
                        c.porosity_at_0,
                        c.slope_at_0
                    );
                    for (x, p) in &c.points {
                        println!("   C {x:>7.3}  porosity {p:.4}");
                    }
                }
            }
            if let Some(path) = plot {
                draw(&path, structure, &curves)?;
                eprintln!("wrote {}", path.display());
            }
            Ok(())
        }
        TpmsCommand::Sizes {
            tpms,
            structure,
            cell_size,
            steps,
            voxels,
            plot,
            json,
        } => sizes(&tpms, &structure, cell_size, steps, voxels, plot, json),
    }
}

fn sizes(
    tpms: &str,
    structure: &str,
    cell_size: Option<f64>,
    steps: usize,
    voxels: usize,
    plot: Option<PathBuf>,
    json: bool,
) -> Result<()> {
    if let Some(p) = &plot {
        super::args::check_output("--plot", p, &["svg"], &[])?;
    }
    if let Some(c) = cell_size {
        if !(c.is_finite() && c > 0.0) {
            bail!("--cell-size: {c} is not a positive size in mm");
        }
    }
    let kind = TpmsKind::parse(tpms.trim())?;
    let structure = Structure::parse(structure, DEFAULT_SHEET_THICKNESS)?;
    let curve = SizeCurve::new(kind, structure, voxels, steps);
    let (scale, unit) = match cell_size {
        Some(c) => (c, "mm"),
        None => (1.0, "cells"),
    };
    if json {
        let points: Vec<_> = curve
            .points
            .iter()
            .map(|p| {
                serde_json::json!({
                    curve.parameter: p.parameter,
                    "porosity": p.porosity,
                    "wall": p.wall * scale,
                    "pore": p.pore * scale,
                })
            })
            .collect();
        let doc = serde_json::json!({
            "tpms": kind.name(),
            "structure": structure.name(),
            "unit": unit,
            "cell_size_mm": cell_size,
            "voxels_per_cell": voxels,
            "points": points,
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!(
            "{} {}: median wall thickness and pore size (local thickness, {voxels}^3 voxels per period) in {unit}",
            kind.name(),
            structure.name()
        );
        for p in &curve.points {
            println!(
                "   {} {:>7.3}  porosity {:.4}  wall {:.4}  pore {:.4}",
                if curve.parameter == "threshold" {
                    "C"
                } else {
                    "t"
                },
                p.parameter,
                p.porosity,
                p.wall * scale,
                p.pore * scale
            );
        }
    }
    if let Some(path) = plot {
        draw_sizes(&path, &curve, scale, unit)?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

fn draw_sizes(path: &std::path::Path, curve: &SizeCurve, scale: f64, unit: &str) -> Result<()> {
    use plotters::prelude::*;
    super::plot::write_svg(path, (720, 480), |root| {
        let xs: Vec<f64> = curve.points.iter().map(|p| p.parameter).collect();
        let ymax = curve
            .points
            .iter()
            .map(|p| p.wall.max(p.pore) * scale)
            .fold(0.0, f64::max)
            * 1.1;
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "{} {}: median wall and pore ({unit})",
                    curve.tpms.name(),
                    curve.structure
                ),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(xs[0]..xs[xs.len() - 1], 0.0..ymax.max(1e-9))?;
        chart
            .configure_mesh()
            .x_desc(if curve.parameter == "threshold" {
                "threshold C"
            } else {
                "sheet thickness t (band centred on the surface)"
            })
            .y_desc(unit)
            .draw()?;
        for (label, color, pick) in [("wall thickness", RED, 0usize), ("pore size", BLUE, 1usize)] {
            chart
                .draw_series(LineSeries::new(
                    curve
                        .points
                        .iter()
                        .map(|p| (p.parameter, [p.wall, p.pore][pick] * scale)),
                    color.stroke_width(2),
                ))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
        Ok(())
    })
}

fn draw(path: &std::path::Path, structure: Structure, curves: &[CurveSummary]) -> Result<()> {
    use plotters::prelude::*;
    super::plot::write_svg(path, (720, 480), |root| {
        let (xmin, xmax) = curves
            .iter()
            .flat_map(|c| c.points.iter().map(|p| p.0))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            });
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("unit-cell porosity, {} structure", structure.name()),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(48)
            .build_cartesian_2d(xmin..xmax, 0.0..1.0)?;
        chart
            .configure_mesh()
            .x_desc("threshold C")
            .y_desc("porosity")
            .draw()?;
        let colors = [RED, BLUE, GREEN, MAGENTA, BLACK];
        for (i, c) in curves.iter().enumerate() {
            let color = colors[i % colors.len()];
            chart
                .draw_series(LineSeries::new(
                    c.points.iter().copied(),
                    color.stroke_width(2),
                ))?
                .label(c.tpms.name())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
        Ok(())
    })
}
