//! `porospline generate`: flags and a design file -> the library's job; progress and report.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use porospline::io::design_file::{DesignSpec, Simplify};
use porospline::job::{effective, four_digits, Job, Layer, Outputs};
use porospline::pipeline::{Design, Report, Stage};
use porospline::tdf::NumOrExpr;

use super::args::{per_axis, DesignArgs, TdfArgs};

#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// A design file (TOML) with any of the options below; flags override it.
    pub design: Option<PathBuf>,
    #[command(flatten)]
    pub design_args: DesignArgs,
    /// The threshold C: a number or an expression in u, v, w (e.g. 0.3*u-0.2).
    #[arg(long, value_name = "EXPR", allow_hyphen_values = true)]
    pub threshold: Option<String>,
    /// Or the unit-cell porosity wanted: a number, or an expression in u, v, w (graded; built
    /// into a B-spline TDF from the type's porosity curve, see `porospline tpms curves`).
    #[arg(long, value_name = "P|EXPR")]
    pub porosity: Option<String>,
    /// Where --porosity holds: physical (default: in the part, each region of about two
    /// cells weighted by its volume; with --mesh, the threshold trimmed until the mesh has the
    /// porosity, after trial runs) or parametric (in every cell of the parameter cube, the
    /// unit cell's porosity curve).
    #[arg(long, value_name = "SPACE")]
    pub porosity_space: Option<String>,
    /// Or the pore size wanted in mm (the median local thickness of the void): a number, or
    /// an expression in u, v, w (graded: a B-spline TDF from the type's size curve at the
    /// design's cell size, see `porospline tpms sizes`). A sheet takes a number, which sets
    /// its thickness.
    #[arg(long, value_name = "MM|EXPR")]
    pub pore_size: Option<String>,
    /// Or the wall thickness wanted in mm (the median local thickness of the solid), as
    /// --pore-size.
    #[arg(long, value_name = "MM|EXPR")]
    pub wall_thickness: Option<String>,
    #[command(flatten)]
    pub tdf: TdfArgs,
    /// Grid cells per axis: N or A,B,C, or `auto`: the smallest grid whose porosity error,
    /// estimated from three trial grids, is under --porosity-tolerance (default: 20 per unit
    /// cell, at most 200^3).
    #[arg(long, value_name = "N")]
    pub resolution: Option<String>,
    /// The porosity error `--resolution auto` aims under (default 0.005).
    #[arg(long, value_name = "E")]
    pub porosity_tolerance: Option<f64>,
    /// Output mesh: .stl (binary), .ply, .obj or .3mf (default scaffold.stl).
    #[arg(long, short, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Write ASCII STL instead of binary.
    #[arg(long)]
    pub ascii: bool,
    /// Also write the solid in the parameter cube (same vertices, same order).
    #[arg(long, value_name = "FILE")]
    pub param_out: Option<PathBuf>,
    /// Write the report as JSON.
    #[arg(long, value_name = "FILE.json")]
    pub report: Option<PathBuf>,
    /// Save the design as a TDF file (an expression threshold is fitted to a B-spline first,
    /// and that spline is what is generated, so the file regenerates the same mesh).
    #[arg(long, value_name = "FILE.tdf")]
    pub save_tdf: Option<PathBuf>,
    /// Remove loose fragments: components with fewer than FRACTION (default 0.01) of the
    /// largest component's triangles.
    #[arg(long, value_name = "FRACTION", num_args = 0..=1, default_missing_value = "0.01")]
    pub drop_fragments: Option<f64>,
    /// Also write a PNG preview of the scaffold.
    #[arg(long, value_name = "FILE.png")]
    pub preview: Option<PathBuf>,
    /// Also plot each region's porosity in the part against its target, before and after
    /// the correction (needs a porosity target held in the part), as SVG.
    #[arg(long, value_name = "FILE.svg")]
    pub regions_plot: Option<PathBuf>,
    /// Colour the preview: plain (default) or thickness (local wall thickness, purple thin to
    /// yellow thick; back faces stay red).
    #[arg(long, value_name = "plain|thickness")]
    pub preview_color: Option<String>,
    /// Refuse a TBSS with folds (det J of the wrong sign anywhere sampled), and walls or
    /// pores under --min-wall / --min-pore.
    #[arg(long)]
    pub strict: bool,
    /// Voxel side in mm for measuring wall thickness and pore size (default: the smallest
    /// cell size over 30, at most 8 million voxels; 0 skips the measure).
    #[arg(long, value_name = "MM")]
    pub voxel: Option<f64>,
    /// The thinnest wall the printer makes (mm): the report gives the fraction of thinner wall
    /// and where it is; with --strict, such a design is refused.
    #[arg(long, value_name = "MM")]
    pub min_wall: Option<f64>,
    /// The narrowest pore the print keeps open (mm), likewise.
    #[arg(long, value_name = "MM")]
    pub min_pore: Option<f64>,
    /// Write the outputs even when the result fails its check (open, non-manifold,
    /// degenerate, inverted or empty); the run still exits with status 1.
    #[arg(long)]
    pub keep_invalid: bool,
    /// The memory the run may take before it streams: the mesh is then made, checked and
    /// written slab by slab, in memory that grows with the square of the resolution (same
    /// file, same report). A size: 512M, 2G, 1.5GiB; 0 streams always. Default: a quarter of
    /// the available memory.
    #[arg(long, value_name = "SIZE")]
    pub memory_budget: Option<String>,
    /// Simplify the mesh (edge collapse onto the mesh's own vertices, closed, manifold and
    /// outward, the cube's faces kept): every point of the unsimplified surface stays within
    /// TOL_MM of the result (default: half the grid spacing in the part), and the result
    /// within 0.7 TOL_MM of it where sampled (rims, ridges, creases). The report gives the
    /// triangles before and after, the largest deviation both ways and the volume change.
    #[arg(long, value_name = "TOL_MM", num_args = 0..=1, default_missing_value = "auto")]
    pub simplify: Option<String>,
    /// Print the design file (TOML) these options amount to, and stop.
    #[arg(long)]
    pub print_design: bool,
    /// No progress bar and no report on screen.
    #[arg(long, short)]
    pub quiet: bool,
}

impl GenerateArgs {
    /// The design file (when given) and the flags, in that order.
    fn layers(&self) -> Result<Vec<Layer>> {
        let mut layers = Vec::new();
        if let Some(p) = &self.design {
            layers.push(Layer {
                label: format!("design file {}", p.display()),
                file: Some(p.clone()),
                spec: DesignSpec::read(p)?,
            });
        }
        layers.push(Layer {
            label: "flag".into(),
            file: None,
            spec: self.flags()?,
        });
        Ok(layers)
    }

    fn flags(&self) -> Result<DesignSpec> {
        let mut flags = self.design_args.spec()?;
        flags.threshold = self.threshold.as_deref().map(NumOrExpr::parse);
        flags.porosity = self.porosity.as_deref().map(NumOrExpr::parse);
        flags.porosity_space = self.porosity_space.clone();
        flags.pore_size = self.pore_size.as_deref().map(NumOrExpr::parse);
        flags.wall_thickness = self.wall_thickness.as_deref().map(NumOrExpr::parse);
        match self.resolution.as_deref() {
            Some("auto") => flags.auto_resolution = Some(true),
            r => {
                flags.resolution = r.map(|r| per_axis("resolution", r)).transpose()?;
            }
        }
        flags.porosity_tolerance = self.porosity_tolerance;
        flags.out = self.out.clone();
        flags.ascii = self.ascii.then_some(true);
        flags.param_out = self.param_out.clone();
        flags.report = self.report.clone();
        flags.save_tdf = self.save_tdf.clone();
        flags.strict = self.strict.then_some(true);
        flags.drop_fragments = self.drop_fragments;
        flags.preview = self.preview.clone();
        flags.keep_invalid = self.keep_invalid.then_some(true);
        flags.memory_budget = self.memory_budget.clone();
        flags.simplify = match self.simplify.as_deref() {
            None => None,
            Some("auto") => Some(Simplify::On(true)),
            Some(t) => Some(Simplify::Tolerance(t.parse().map_err(|_| {
                anyhow::anyhow!("--simplify {t}: not a tolerance in mm (a number such as 0.02), or give no value for half the grid spacing")
            })?)),
        };
        flags.voxel = self.voxel;
        flags.preview_color = self.preview_color.clone();
        flags.min_wall = self.min_wall;
        flags.min_pore = self.min_pore;
        flags.tdf = self.tdf.spec()?;
        Ok(flags)
    }
}

/// Returns false when the result failed its check and was kept (`--keep-invalid`).
pub fn run(args: GenerateArgs) -> Result<bool> {
    let layers = args.layers()?;
    if args.print_design {
        let merged = layers
            .iter()
            .fold(DesignSpec::default(), |a, l| a.overlay(&l.spec));
        print!("{}", effective(&merged).to_toml());
        return Ok(true);
    }
    // One bar for every stage, named by it; it ticks on its own through stages that report
    // only their start and end.
    let show = !args.quiet && std::io::stderr().is_terminal();
    let bar = if show {
        let b = ProgressBar::new(1);
        b.set_style(
            ProgressStyle::with_template(
                "{spinner} {prefix:8} {pos}/{len} [{bar:40}] {elapsed_precise} eta {eta}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        b.enable_steady_tick(std::time::Duration::from_millis(120));
        b
    } else {
        ProgressBar::hidden()
    };
    let progress = |stage: Stage, done: usize, total: usize| {
        bar.set_prefix(stage.name());
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let job = Job::layered_with_progress(&layers, &progress);
    let job = match job {
        Ok(j) => j,
        Err(e) => {
            bar.finish_and_clear();
            return Err(e.into());
        }
    };
    let outputs = job.outputs.clone();
    if let Some(p) = &args.regions_plot {
        let files = outputs.files();
        let mut taken: Vec<(&str, &std::path::Path)> = files.to_vec();
        taken.extend(
            layers
                .iter()
                .filter_map(|l| l.file.as_deref().map(|f| ("design file", f))),
        );
        let checked = super::args::check_output("--regions-plot", p, &["svg"], &taken);
        if checked.is_err() || job.porosity_regions.is_none() {
            bar.finish_and_clear();
        }
        checked?;
        if job.porosity_regions.is_none() {
            anyhow::bail!("--regions-plot: no porosity target is corrected in the part here (give --porosity on a solid whose det J varies, not --porosity-space parametric)");
        }
    }
    let outcome = job.run(&progress);
    bar.finish_and_clear();
    let outcome = outcome?;
    if let (Some(path), Some(r)) = (&args.regions_plot, &outcome.report.porosity_regions) {
        draw_regions(path, r)?;
        if !args.quiet {
            eprintln!("wrote {}", path.display());
        }
    }
    if !args.quiet {
        print_report(&outcome.design, &outcome.report);
        print_written(&outputs, &outcome.report, &outcome.notes);
        for w in outcome.report.warnings() {
            eprintln!("warning: {w}");
        }
    }
    // A kept invalid result is said even with -q: the files are not printable.
    for d in &outcome.defects {
        eprintln!("warning: the result is not a valid solid: {d} (kept as --keep-invalid asked)");
    }
    Ok(outcome.defects.is_empty())
}

/// How many decimals the screen gives a length in mm: three, or enough for the part's longest
/// side to keep four significant digits. A part whose coordinates carry no unit may be 0.086
/// long: its sides then read 0.08600, its 0.0025 cells 0.00250, not 0.086 and 0.003 (and its
/// thinnest walls not 0.000).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Mm(usize);

impl Mm {
    /// The decimals for a part whose longest side is `side` mm.
    fn for_side(side: f64) -> Mm {
        Mm(porospline::job::decimals_for(side, 3))
    }

    /// The decimals for the report's part (its box in mm).
    fn of(r: &Report) -> Mm {
        let [lo, hi] = r.bbox_mm;
        Mm::for_side((0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max))
    }

    /// `x` mm with these decimals.
    fn f(self, x: f64) -> String {
        format!("{x:.*}", self.0)
    }

    /// `by` decimals fewer, at least `least` (for lines that give coarser places).
    fn fewer(self, by: usize, least: usize) -> Mm {
        Mm(self.0.saturating_sub(by).max(least))
    }

    /// `x`, `y` and `z` mm, comma-separated.
    fn xyz(self, p: [f64; 3]) -> String {
        p.map(|x| self.f(x)).join(", ")
    }
}

fn print_report(design: &Design, r: &Report) {
    let mm = Mm::of(r);
    let thick = match (&r.sheet_thickness, &r.sheet_thickness_field) {
        (Some(t), _) => format!(" (thickness {t})"),
        (None, Some((_, [lo, hi]))) => format!(" (graded thickness {lo:.3} to {hi:.3})"),
        (None, None) => String::new(),
    };
    println!(
        "design       {} {}{thick}, cells {:?}, grid {:?} ({:.1} x {:.1} x {:.1} per cell)",
        r.tpms,
        r.structure,
        r.cells,
        r.resolution,
        r.samples_per_cell[0],
        r.samples_per_cell[1],
        r.samples_per_cell[2]
    );
    let [lo, hi] = r.bbox_mm;
    let scale = r
        .scale_to_mm
        .filter(|&f| f != 1.0)
        .map(|f| format!(" (coordinates x {f:.6})"))
        .unwrap_or_default();
    println!(
        "size         {} x {} x {} mm{scale}, box [{}] to [{}]",
        mm.f(hi[0] - lo[0]),
        mm.f(hi[1] - lo[1]),
        mm.f(hi[2] - lo[2]),
        mm.xyz(lo),
        mm.xyz(hi)
    );
    let c = &r.cell_size_mm;
    let range = |a: usize| format!("{}-{}", mm.f(c.min[a]), mm.f(c.max[a]));
    println!(
        "cell size    {} x {} x {} mm (u, v, w means; from {}, {}, {})",
        mm.f(c.mean[0]),
        mm.f(c.mean[1]),
        mm.f(c.mean[2]),
        range(0),
        range(1),
        range(2)
    );
    if let Some(a) = &r.auto_resolution {
        let t: Vec<String> = a
            .trials
            .iter()
            .map(|(s, p)| format!("{s}/cell {p:.4}"))
            .collect();
        println!(
            "auto grid    {:.1} per cell: estimated porosity error {:.1e} (tolerance {}), extrapolated {:.4}, order {:.2}, from trials {}",
            a.samples_per_cell,
            a.estimated_error,
            a.tolerance,
            a.extrapolated_porosity,
            a.order,
            t.join(", ")
        );
    }
    if let Some(p) = &r.porosity_regions {
        println!(
            "regions      {}x{}x{} regions of the part: porosity within {:.4} of the target (before the correction {:.4}; whole part {:.4}, before {:.4}; {} rounds, {:.2} s)",
            p.regions[0],
            p.regions[1],
            p.regions[2],
            p.max_error_after,
            p.max_error_before,
            p.whole_after,
            p.whole_before,
            p.rounds,
            p.seconds
        );
    }
    if let Some(t) = &r.porosity_trim {
        println!("trim         {}", t.line());
    }
    if let Some(t) = &r.size_target {
        let words = match t.quantity {
            porospline::tpms::SizeQuantity::PoreSize => "pore size",
            porospline::tpms::SizeQuantity::WallThickness => "wall thickness",
        };
        let target = if t.target_mm[0] == t.target_mm[1] {
            format!("{} mm", mm.f(t.target_mm[0]))
        } else {
            format!("{} to {} mm", mm.f(t.target_mm[0]), mm.f(t.target_mm[1]))
        };
        let achieved = match (t.achieved_mm, t.relative_error) {
            (Some(a), Some(e)) => {
                format!("achieved median {} mm ({:+.1}%)", mm.f(a), 100.0 * e)
            }
            (Some(a), None) => format!("achieved median {} mm", mm.f(a)),
            _ => "not measured".into(),
        };
        println!(
            "target       {words} {target}: {achieved}; size curve at {} mm cells reaches {} to {} mm",
            mm.f(t.cell_mm),
            mm.f(t.curve_reach_mm[0]),
            mm.f(t.curve_reach_mm[1])
        );
    }
    if !r.sources.is_empty() {
        let s: Vec<String> = r.sources.iter().map(|(k, v)| format!("{k}: {v}")).collect();
        println!("sources      {}", s.join(", "));
    }
    let what = if r.sheet_thickness_field.is_some() {
        "; the sheet's surfaces C - t and C"
    } else {
        ""
    };
    println!(
        "threshold    {}{what} in [{:.4}, {:.4}] (valid [{}, {}])",
        r.threshold, r.threshold_range[0], r.threshold_range[1], r.valid_range[0], r.valid_range[1]
    );
    if let Some(t) = &r.tdf {
        println!("tdf          {}", super::tdf_cmd::describe(t));
    }
    let d = design.tbss.volume().dims();
    match &r.part {
        Some(p) => {
            let skin = p
                .skin_mm
                .map(|s| format!(", skin {s} mm"))
                .unwrap_or_default();
            println!(
                "part         {} triangles, {} vertices, volume {:.6e} mm^3, filled in the box [{}] to [{}]{skin}",
                p.triangles,
                p.vertices,
                p.volume,
                mm.xyz(p.box_mm[0]),
                mm.xyz(p.box_mm[1])
            );
        }
        None => println!(
            "tbss         {}x{}x{} control points, volume {:.6e}, det J in [{:.4e}, {:.4e}], {:?}",
            d[0], d[1], d[2], r.volume_tbss, r.jacobian_min, r.jacobian_max, r.orientation
        ),
    }
    if r.folded_fraction > 0.0 {
        // Each place once: the faces it is near, and where it is in mm.
        let mut near: Vec<&str> = Vec::new();
        for f in &r.folds {
            if !near.contains(&f.near.as_str()) {
                near.push(&f.near);
            }
        }
        println!(
            "  folds: {:.3e} of det J samples have the wrong sign, near {}",
            r.folded_fraction,
            near.join("; ")
        );
        for f in r.folds.iter().take(4) {
            println!(
                "    {} samples at x,y,z [{}] to [{}] mm ({})",
                f.samples,
                mm.xyz(f.xyz_min),
                mm.xyz(f.xyz_max),
                f.near
            );
        }
    }
    println!(
        "mesh         {} triangles, {} vertices, closed {}, components {}, Euler {}, degenerate {}",
        r.triangles,
        r.vertices,
        r.closed,
        r.check.components,
        r.check.euler_characteristic,
        r.check.degenerate_triangles
    );
    if let Some(x) = &r.simplify {
        println!(
            "simplified   {} -> {} triangles ({:.1}%), {} -> {} vertices; largest deviation {} mm, back {} mm sampled (tolerance {} mm); volume {:+.4}%",
            x.triangles[0],
            x.triangles[1],
            100.0 * x.triangle_ratio,
            x.vertices[0],
            x.vertices[1],
            four_digits(x.max_deviation),
            four_digits(x.max_deviation_back),
            four_digits(x.tolerance),
            100.0 * x.volume_change
        );
    }
    for n in r.notes() {
        println!("  note: {n}");
    }
    match &r.part {
        Some(_) => println!(
            "porosity     {:.4} in the part (solid {:.6e} of the part's {:.6e} mm^3)",
            r.porosity, r.volume_solid, r.volume_tbss
        ),
        None => println!(
            "porosity     {:.4} physical, {:.4} parametric (solid {:.6e} of {:.6e})",
            r.porosity, r.porosity_parametric, r.volume_solid, r.volume_tbss
        ),
    }
    if let Some(t) = &r.thickness {
        let d = |x: &porospline::mesh::thickness::Distribution| {
            format!(
                "min {}, p10 {}, median {}, p90 {}, max {}",
                mm.f(x.min),
                mm.f(x.p10),
                mm.f(x.median),
                mm.f(x.p90),
                mm.f(x.max)
            )
        };
        let voxel = Mm(mm.0 + 1);
        println!(
            "wall mm      {} ({} mm voxels)",
            d(&t.wall_mm),
            voxel.f(t.wall_voxel_mm)
        );
        println!(
            "pore mm      {} ({} mm voxels)",
            d(&t.pore_mm),
            voxel.f(t.voxel_mm)
        );
        let p = &t.porosity_profile;
        if let (Some(first), Some(last)) = (p.slabs.first(), p.slabs.last()) {
            let values: Vec<String> = p.slabs.iter().map(|s| format!("{:.3}", s.2)).collect();
            println!(
                "grading      porosity along {} from {} to {} mm in {} slabs: {} (voxels of the mesh)",
                ["x", "y", "z"][p.axis],
                mm.fewer(2, 1).f(first.0),
                mm.fewer(2, 1).f(last.1),
                p.slabs.len(),
                values.join(", ")
            );
        }
        for (what, v) in [("walls", t.thin_walls), ("pores", t.narrow_pores)] {
            if let Some(v) = v {
                let place = if v.fraction > 0.0 {
                    let place = mm.fewer(1, 2);
                    format!(
                        ", within x,y,z [{}] to [{}] mm",
                        place.xyz(v.xyz_min),
                        place.xyz(v.xyz_max)
                    )
                } else {
                    String::new()
                };
                println!(
                    "printable    {:.2}% of the {what} under {} mm{place}",
                    100.0 * v.fraction,
                    v.min_mm
                );
            }
        }
    }
    println!(
        "surface      {:.4} mm^2/mm^3 (area {:.6e} mm^2)",
        r.specific_surface_per_mm, r.check.area
    );
    let s = &r.seconds;
    let design = match (s.design, s.tdf) {
        (Some(d), Some(t)) => format!("design {d:.3} (tdf {t:.3}), "),
        (Some(d), None) => format!("design {d:.3}, "),
        (None, Some(t)) => format!("tdf {t:.3}, "),
        (None, None) => String::new(),
    };
    let thickness = s
        .thickness
        .map(|t| format!("thickness {t:.3}, "))
        .unwrap_or_default();
    let trim = s.trim.map(|t| format!("trim {t:.3}, ")).unwrap_or_default();
    let simplify = s
        .simplify
        .map(|t| format!("simplify {t:.3}, "))
        .unwrap_or_default();
    println!(
        "seconds      {design}{trim}sample {:.3}, extract {:.3}, map {:.3}, {simplify}check {:.3}, jacobian {:.3}, {thickness}write {:.3}, total {:.3}",
        s.sample, s.extract, s.map, s.check, s.jacobian, s.write, s.total
    );
    let tdf = r
        .bytes
        .tdf
        .map(|b| {
            format!(
                ", TDF {b} ({:.2}% saved against binary STL)",
                100.0 * r.storage_saving.unwrap_or(0.0)
            )
        })
        .unwrap_or_default();
    let param = r
        .bytes
        .param_mesh
        .map(|b| format!(", parameter-cube mesh {b}"))
        .unwrap_or_default();
    println!("bytes        mesh {}{param}{tdf}", r.bytes.mesh);
    if let Some(m) = &r.memory {
        use porospline::io::limits::human;
        let peak = m
            .peak_bytes
            .map(|p| format!("peak {}, ", human(p)))
            .unwrap_or_default();
        println!(
            "memory       {peak}{} (estimated {} held, {} streamed; budget {})",
            if m.streamed { "streamed" } else { "held" },
            human(m.estimated_in_memory_bytes),
            human(m.estimated_streamed_bytes),
            human(m.budget_bytes)
        );
    }
}

/// What was written, on stderr (messages), after the report.
fn print_written(outputs: &Outputs, r: &Report, notes: &[String]) {
    eprintln!("wrote {} ({} bytes)", outputs.out.display(), r.bytes.mesh);
    if let (Some(p), Some(b)) = (&outputs.param_out, r.bytes.param_mesh) {
        eprintln!("wrote {} ({b} bytes)", p.display());
    }
    if let (Some(p), Some(b)) = (&outputs.save_tdf, r.bytes.tdf) {
        eprintln!("wrote {} ({b} bytes)", p.display());
    }
    if let Some(p) = &outputs.report {
        eprintln!("wrote {}", p.display());
    }
    for n in notes {
        eprintln!("note: {n}");
    }
}

/// Each region's porosity in the part against its target: before the correction (red) and
/// after (blue), with the diagonal.
fn draw_regions(path: &std::path::Path, r: &porospline::tdf::RegionPorosity) -> Result<()> {
    use plotters::prelude::*;
    super::plot::write_svg(path, (640, 560), |root| {
        let all = r.target.iter().chain(&r.before).chain(&r.after);
        let (lo, hi) = all.fold((1.0f64, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
        let (lo, hi) = ((lo - 0.02).max(0.0), (hi + 0.02).min(1.0));
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "{}x{}x{} regions: largest error {:.3} -> {:.3}",
                    r.regions[0], r.regions[1], r.regions[2], r.max_error_before, r.max_error_after
                ),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(52)
            .build_cartesian_2d(lo..hi, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc("target porosity of the region")
            .y_desc("porosity in the part (det J weighted)")
            .draw()?;
        chart.draw_series(LineSeries::new([(lo, lo), (hi, hi)], BLACK.stroke_width(1)))?;
        for (label, color, values) in [
            ("cube's porosity (before)", RED, &r.before),
            ("corrected (after)", BLUE, &r.after),
        ] {
            chart
                .draw_series(
                    r.target
                        .iter()
                        .zip(values.iter())
                        .map(|(&t, &p)| Circle::new((t, p), 3, color.mix(0.6).filled())),
                )?
                .label(label)
                .legend(move |(x, y)| Circle::new((x + 8, y), 4, color.filled()));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
        Ok(())
    })
}

#[cfg(test)]
mod test {
    use super::Mm;

    #[test]
    fn lengths_keep_four_digits_of_the_part() {
        // A part in mm keeps three decimals; a smaller one gets more, so that its longest
        // side keeps four significant digits.
        assert_eq!(Mm::for_side(20.0), Mm(3));
        assert_eq!(Mm::for_side(1.0), Mm(3));
        assert_eq!(Mm::for_side(0.5), Mm(4));
        assert_eq!(Mm::for_side(0.0984).f(0.0984), "0.09840");
        assert_eq!(Mm::for_side(0.0984).f(0.0025), "0.00250");
        assert_eq!(Mm::for_side(0.0001).f(1e-4), "0.0001000");
        // No box (nothing made) or a degenerate one: three decimals.
        assert_eq!(Mm::for_side(0.0), Mm(3));
        assert_eq!(Mm::for_side(f64::NAN), Mm(3));
        assert_eq!(Mm(5).fewer(2, 1), Mm(3));
        assert_eq!(Mm(3).fewer(2, 1), Mm(1));
        assert_eq!(Mm(3).xyz([1.0, -2.5, 0.0]), "1.000, -2.500, 0.000");
    }
}
