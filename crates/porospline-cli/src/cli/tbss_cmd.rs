//! `porospline tbss ...`: list, info, export, eval.

use std::io::{BufRead, Read, Write};
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Subcommand;

use porospline::io::points::parse_uvw_line;
use porospline::io::{gismo, load_tbss};
use porospline::tbss::{builtin_names, Tbss};

#[derive(Debug, Subcommand)]
pub enum TbssCommand {
    /// List the built-in solids.
    List,
    /// Degrees, control grid, knots, bounding box, volume, det J range, orientation and folds.
    Info {
        /// A built-in name (see `tbss list`), a .tdf file or a G+Smo .xml file.
        source: String,
        /// det J samples per axis (2 to 1001).
        #[arg(long, default_value_t = 101, value_parser = super::args::bounded::<2, 1001>)]
        samples: usize,
        /// Print the report as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Write the solid as G+Smo XML.
    Export {
        /// A built-in name, a .tdf file or a G+Smo .xml file.
        source: String,
        /// The output .xml file.
        out: PathBuf,
    },
    /// Fit a TBSS whose boundary follows a closed genus-0 surface mesh (the conformal route):
    /// sphere map, cube boundary, harmonic inside, cubic B-spline by LSPIA. Reports the
    /// boundary error and det J's folds; --strict refuses a folded result.
    Fit {
        /// The part: a closed genus-0 .stl, .ply, .obj or .3mf (coordinates in mm).
        mesh: PathBuf,
        /// The output G+Smo .xml file.
        #[arg(long, short)]
        out: PathBuf,
        /// Control points per axis (4 to the grid).
        #[arg(long, default_value_t = 14, value_parser = super::args::bounded::<4, 129>)]
        control: usize,
        /// Grid vertices per axis of the map that is fitted (4 to 129).
        #[arg(long, default_value_t = 33, value_parser = super::args::bounded::<4, 129>)]
        grid: usize,
        /// Rounds of area balancing of the sphere map (0: plain Tutte); more even out long or
        /// branching parts further, at some risk of flipped triangles.
        #[arg(long, default_value_t = 3, value_parser = super::args::bounded::<0, 20>)]
        balance: usize,
        /// Refuse (write nothing) when det J has the wrong sign anywhere sampled, or the
        /// boundary crosses itself.
        #[arg(long)]
        strict: bool,
    },
    /// Read lines `u v w` from standard input, print `x y z detJ` per line.
    Eval {
        /// A built-in name, a .tdf file or a G+Smo .xml file.
        source: String,
    },
}

pub fn run(cmd: TbssCommand) -> Result<()> {
    match cmd {
        TbssCommand::List => {
            for b in builtin_names() {
                let params = if b.parameters.is_empty() {
                    String::new()
                } else {
                    format!(" [:{}]", b.parameters)
                };
                println!("{}{params}\n    {}", b.name, b.description);
            }
            Ok(())
        }
        TbssCommand::Info {
            source,
            samples,
            json,
        } => {
            let tbss = load_tbss(&source)?;
            info(&source, &tbss, samples, json)
        }
        TbssCommand::Export { source, out } => {
            let src = std::path::Path::new(&source);
            let inputs: Vec<(&str, &std::path::Path)> = src
                .exists()
                .then_some(("SOURCE", src))
                .into_iter()
                .collect();
            super::args::check_output("OUT", &out, &["xml"], &inputs)?;
            let tbss = load_tbss(&source)?;
            let bytes = gismo::write(&tbss, &out)?;
            eprintln!("wrote {} ({bytes} bytes)", out.display());
            Ok(())
        }
        TbssCommand::Eval { source } => {
            let tbss = load_tbss(&source)?;
            eval(&tbss)
        }
        TbssCommand::Fit {
            mesh,
            out,
            control,
            grid,
            balance,
            strict,
        } => fit(&mesh, &out, control, grid, balance, strict),
    }
}

fn fit(
    mesh: &std::path::Path,
    out: &std::path::Path,
    control: usize,
    grid: usize,
    balance: usize,
    strict: bool,
) -> Result<()> {
    use porospline::part::fit::{fit_tbss, FitSettings};
    super::args::check_output("--out", out, &["xml"], &[("MESH", mesh)])?;
    let start = std::time::Instant::now();
    let m = porospline::io::mesh_format::read_mesh(mesh)?;
    let part =
        porospline::part::Part::new(m).with_context(|| format!("mesh {}", mesh.display()))?;
    if let Some(note) = part.weld_note(mesh) {
        eprintln!("note: {note}");
    }
    let r = fit_tbss(
        &part,
        FitSettings {
            control,
            grid,
            balance_rounds: balance,
            ..FitSettings::default()
        },
    )
    .with_context(|| format!("mesh {}", mesh.display()))?;
    let j = &r.jacobian;
    if let Some((a, b)) = r.split {
        println!(
            "split        the mesh's {a} triangles into {b} (edges of at most a twentieth of its diagonal) for the sphere map: the same surface"
        );
    }
    println!(
        "fit          {}^3 control points (cubic) from a {grid}^3 map; LSPIA residual rms {:.4e}, max {:.4e} mm",
        control, r.fit_rms, r.fit_max
    );
    println!(
        "sphere map   {:.3}% of the mesh's triangles flipped on the sphere; scale varies {:.2}-fold (5th to 95th percentile over the mesh's area)",
        100.0 * r.sphere_flipped,
        r.sphere_spread
    );
    println!(
        "boundary     distance to the mesh: max {:.4} mm ({:.3}% of the {:.3} mm diagonal), mean {:.4} mm ({:.3}%)",
        r.boundary_max,
        100.0 * r.boundary_max / r.size,
        r.size,
        r.boundary_mean,
        100.0 * r.boundary_mean / r.size
    );
    println!(
        "mesh         distance to the boundary: max {:.4} mm ({:.3}%), mean {:.4} mm ({:.3}%)",
        r.mesh_max,
        100.0 * r.mesh_max / r.size,
        r.mesh_mean,
        100.0 * r.mesh_mean / r.size
    );
    if let Some(u) = &r.untangled {
        println!(
            "untangle     {} of the grid map's {} tetrahedra inverted, {} after ({} iterations); {} of the {} across the cube's edges inverted by the boundary map",
            u.inverted_before, u.tetrahedra, u.inverted_after, u.iterations, u.fixed_inverted, u.fixed
        );
    }
    println!(
        "cells        size varies {:.2}-fold (5th to 95th percentile of det J's cube root); aspect: J's condition number {:.2} (median; 1 is cubes)",
        r.cell_spread, r.cell_aspect
    );
    println!(
        "det J        in [{:.4e}, {:.4e}], {:?}; folded fraction {:.3e}",
        j.min, j.max, j.orientation, j.folded_fraction
    );
    let mut near: Vec<&str> = Vec::new();
    for f in &j.folds {
        if !near.contains(&f.near.as_str()) {
            near.push(&f.near);
        }
    }
    if !near.is_empty() {
        println!("  folds near {}", near.join("; "));
    }
    match r.boundary_crossings {
        Some((pairs, at)) => println!(
            "crossings    the boundary crosses itself: {pairs} pairs of its sampled triangles, the first near x,y,z [{:.4}, {:.4}, {:.4}]",
            at[0], at[1], at[2]
        ),
        None => println!("crossings    none: the boundary (6 x {0}^2 samples) does not cross itself", r.jacobian.samples_per_axis),
    }
    if let Some(e) = r.crossing_error().filter(|_| strict) {
        return Err(e)
            .with_context(|| format!("--strict: mesh {}, so nothing was written", mesh.display()));
    }
    if strict && j.folded_fraction > 0.0 {
        bail!(
            "--strict: the fitted TBSS folds ({:.3e} of det J samples have the wrong sign), so nothing was written",
            j.folded_fraction
        );
    }
    let bytes = gismo::write(&r.tbss, out)?;
    println!("seconds      {:.3}", start.elapsed().as_secs_f64());
    eprintln!("wrote {} ({bytes} bytes)", out.display());
    Ok(())
}

fn info(source: &str, tbss: &Tbss, samples: usize, json: bool) -> Result<()> {
    let v = tbss.volume();
    let jac = tbss.jacobian_report(samples);
    let vol = tbss.volume_report();
    let (lo, hi) = tbss.bounding_box();
    if json {
        let value = serde_json::json!({
            "source": source,
            "degrees": v.degrees(),
            "control_grid": v.dims(),
            "knots": v.bases().iter().map(|b| b.knots().to_vec()).collect::<Vec<_>>(),
            "bounding_box": {"min": lo.to_array(), "max": hi.to_array()},
            "volume": vol,
            "jacobian": jac,
        });
        println!("{}", serde_json::to_string_pretty(&value)?);
        return Ok(());
    }
    println!("source        {source}");
    println!("degrees       {:?}", v.degrees());
    println!(
        "control grid  {:?} ({} points)",
        v.dims(),
        v.control().len()
    );
    for (axis, b) in ['u', 'v', 'w'].iter().zip(v.bases()) {
        let k = b.knots();
        let shown: Vec<String> = if k.len() <= 16 {
            k.iter().map(|x| format!("{x}")).collect()
        } else {
            let mut s: Vec<String> = k[..6].iter().map(|x| format!("{x}")).collect();
            s.push(format!("... ({} knots) ...", k.len()));
            s.extend(k[k.len() - 6..].iter().map(|x| format!("{x}")));
            s
        };
        println!("knots {axis}       {}", shown.join(" "));
    }
    println!(
        "bounding box  [{:.6}, {:.6}, {:.6}] .. [{:.6}, {:.6}, {:.6}]",
        lo.x, lo.y, lo.z, hi.x, hi.y, hi.z
    );
    println!(
        "volume        {:.9e} (|det J| integral {:.9e}; Gauss-Legendre, {} points per span and axis)",
        vol.signed.abs(),
        vol.absolute,
        vol.points_per_span
    );
    println!(
        "det J         min {:.6e} at {:?}, max {:.6e} at {:?} ({}^3 samples)",
        jac.min, jac.min_at, jac.max, jac.max_at, jac.samples_per_axis
    );
    println!("orientation   {:?}", jac.orientation);
    println!("folded        {:.6e} of samples", jac.folded_fraction);
    for f in &jac.folds {
        println!(
            "  fold: {} samples in u [{:.3}, {:.3}] v [{:.3}, {:.3}] w [{:.3}, {:.3}] ({})",
            f.samples, f.min[0], f.max[0], f.min[1], f.max[1], f.min[2], f.max[2], f.near
        );
    }
    Ok(())
}

/// The longest input line `tbss eval` reads: a `u v w` line is tens of bytes.
const MAX_LINE: u64 = 4096;

fn eval(tbss: &Tbss) -> Result<()> {
    let stdin = std::io::stdin();
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let file = std::path::Path::new("<stdin>");
    let mut input = stdin.lock();
    let mut buf = Vec::new();
    // Line by line in bounded memory: endless input streams, an endless line is refused.
    for i in 0.. {
        buf.clear();
        let n = (&mut input)
            .take(MAX_LINE + 1)
            .read_until(b'\n', &mut buf)
            .context("reading standard input")?;
        if n == 0 {
            break;
        }
        if buf.len() as u64 > MAX_LINE && buf.last() != Some(&b'\n') {
            bail!(
                "<stdin>:{}: longer than {MAX_LINE} bytes; give one `u v w` per line",
                i + 1
            );
        }
        let line = std::str::from_utf8(&buf)
            .map_err(|_| anyhow::anyhow!("<stdin>:{}: not UTF-8 text", i + 1))?;
        let Some(p) = parse_uvw_line(file, i + 1, line.trim_end())? else {
            continue;
        };
        let x = tbss.eval(p[0], p[1], p[2]);
        let d = tbss.det_j(p[0], p[1], p[2]);
        writeln!(out, "{:e} {:e} {:e} {:e}", x.x, x.y, x.z, d)?;
    }
    out.flush()?;
    Ok(())
}
