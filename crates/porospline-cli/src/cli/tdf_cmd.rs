//! `porospline tdf ...`: build, modify and inspect TDF files.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};

use porospline::bspline::FitOptions;
use porospline::io::design_file::DesignSpec;
use porospline::io::tdf_file::TdfFile;
use porospline::job::{Job, Layer};

use super::args::check_output;
use porospline::tdf::{modify, Modification, NumOrExpr, Region, TdfReport};

use super::args::{numbers, DesignArgs, TdfArgs};

#[derive(Debug, Subcommand)]
pub enum TdfCommand {
    /// Build a TDF by one of the paper's methods and write a .tdf design file.
    Build(Box<BuildArgs>),
    /// Edit a TDF locally (local LSPIA) and write a new .tdf file.
    Modify(ModifyArgs),
    /// Types, sizes, value range and valid range check of a .tdf file.
    Info {
        /// The .tdf file.
        file: PathBuf,
    },
}

#[derive(Debug, Args)]
pub struct BuildArgs {
    #[command(flatten)]
    design: DesignArgs,
    #[command(flatten)]
    tdf: TdfArgs,
    /// The output .tdf file.
    #[arg(long, short)]
    out: PathBuf,
}

#[derive(Debug, Args)]
pub struct ModifyArgs {
    /// The .tdf file to edit.
    file: PathBuf,
    /// The region: a box u0,u1,v0,v1,w0,w1 of parameter space.
    #[arg(
        long = "box",
        value_name = "U0,U1,V0,V1,W0,W1",
        conflicts_with = "region",
        required_unless_present = "region"
    )]
    region_box: Option<String>,
    /// Or a condition in u, v, w, e.g. "u < 0.3 && w > 0.5".
    #[arg(long, value_name = "COND")]
    region: Option<String>,
    /// The new threshold there: a number or an expression in u, v, w and c (current value).
    #[arg(long, value_name = "EXPR", allow_hyphen_values = true)]
    value: String,
    /// TDF grid vertices per axis whose values are edited (2 to 1000, default 50).
    #[arg(long, default_value_t = 50, value_parser = super::args::bounded::<2, 1000>)]
    grid: usize,
    /// Use plain local LSPIA (the paper's) instead of its conjugate-gradient acceleration.
    #[arg(long)]
    plain: bool,
    /// The output .tdf file.
    #[arg(long, short)]
    out: PathBuf,
}

pub fn run(cmd: TdfCommand) -> Result<()> {
    match cmd {
        TdfCommand::Build(a) => {
            let Some(tdf) = a.tdf.spec()? else {
                bail!("give a method: --tdf-function, --tdf-layers or --tdf-fill");
            };
            let spec = DesignSpec {
                tdf: Some(tdf),
                ..a.design.spec()?
            };
            let mut inputs: Vec<(&str, &std::path::Path)> = Vec::new();
            inputs.extend(spec.from.as_deref().map(|f| ("--from", f)));
            inputs.extend(
                spec.tbss
                    .as_deref()
                    .map(std::path::Path::new)
                    .filter(|p| p.exists())
                    .map(|p| ("--tbss", p)),
            );
            check_output("--out", &a.out, &["tdf"], &inputs)?;
            let job = Job::design_only(&[Layer {
                label: "flag".into(),
                file: None,
                spec,
            }])?;
            if let Some(t) = &job.tdf {
                println!("built          {}", describe(t));
            }
            let mut design = job.design;
            for n in porospline::job::fit_for_tdf_file(&mut design)? {
                eprintln!("note: {n}");
            }
            let file = TdfFile::from_design(&design).context("the TDF is not a spline")?;
            let bytes = file.write(&a.out)?;
            eprintln!("wrote {} ({bytes} bytes)", a.out.display());
            info(&a.out, &file)
        }
        TdfCommand::Modify(a) => {
            check_output("--out", &a.out, &["tdf"], &[("FILE", &a.file)])?;
            let mut file = TdfFile::read(&a.file)?;
            let region = match (&a.region_box, &a.region) {
                (Some(b), _) => {
                    let v = numbers("box", b, 6, "six numbers u0,u1,v0,v1,w0,w1")?;
                    Region::Box([v[0], v[1], v[2], v[3], v[4], v[5]])
                }
                (None, Some(c)) => Region::Condition(c.clone()),
                (None, None) => bail!("give --box or --region"),
            };
            let m = Modification {
                region,
                value: NumOrExpr::parse(&a.value),
            };
            let g = porospline::tbss::unit_grid(a.grid.max(2));
            let params = [g.clone(), g.clone(), g];
            let (count, rep) = modify(
                &mut file.tdf,
                &params,
                &m,
                FitOptions {
                    tolerance: 1e-8,
                    max_iterations: 500,
                },
                !a.plain,
            )?;
            let bytes = file.write(&a.out)?;
            eprintln!(
                "modified {count} grid vertices: local LSPIA {} iterations, max error {:.3e}, rms {:.3e}; wrote {} ({bytes} bytes)",
                rep.iterations, rep.max_error, rep.rms_error, a.out.display()
            );
            Ok(())
        }
        TdfCommand::Info { file } => {
            let f = TdfFile::read(&file)?;
            info(&file, &f)
        }
    }
}

/// One line on how a TDF was built.
pub fn describe(t: &TdfReport) -> String {
    let g = t.grid;
    let c = t.control;
    let method = match &t.expression {
        Some(e) => format!("{} {e}", t.method),
        None => t.method.clone(),
    };
    let mut s = format!(
        "{} on a {}x{}x{} grid -> {}x{}x{} degree-{} spline by {}: {} iterations, rms {:.3e}, max {:.3e}",
        method, g[0], g[1], g[2], c[0], c[1], c[2], t.degree, t.fit_method.name(), t.fit.iterations, t.fit.rms_error, t.fit.max_error
    );
    if t.clamped > 0 {
        s += &format!(
            ", {} control values clamped into the valid range",
            t.clamped
        );
    }
    if let Some(u) = t.range_use {
        s += &format!(
            ", middle 90% of the control values span {:.0}% of the valid range",
            100.0 * u
        );
    }
    if let Some(l) = t.laplace {
        s += &format!(", Laplace residual {:.1e}", l.relative_residual);
    }
    for (n, f) in &t.modifications {
        s += &format!(
            "; modified {n} vertices (local LSPIA {} iterations, max {:.2e})",
            f.iterations, f.max_error
        );
    }
    s + &format!(" in {:.3} s", t.seconds)
}

fn info(path: &std::path::Path, f: &TdfFile) -> Result<()> {
    let design = f.to_design()?;
    let conv = if f.table1_conventions {
        "Table 1 (porospline)"
    } else {
        "the authors' code"
    };
    println!("file           {}", path.display());
    println!("conventions    {conv}");
    println!(
        "TPMS           {} (code {})",
        design.tpms.name(),
        f.tpms_code
    );
    println!(
        "structure      {} (code {})",
        design.structure.name(),
        f.structure_code
    );
    match (&f.thickness_field, design.structure.thickness()) {
        (Some(t), _) => {
            let (lo, hi) = t
                .control()
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &c| {
                    (a.min(c), b.max(c))
                });
            let d = t.dims();
            println!(
                "sheet          thickness field, {}x{}x{} control values in [{lo}, {hi}] (after the TBSS: the authors' reader ignores it and uses 0.2)",
                d[0], d[1], d[2]
            );
        }
        (None, Some(thickness)) => println!("sheet          thickness {thickness}"),
        (None, None) => {}
    }
    println!("cells          {:?}", f.periods);
    let d = f.tdf.dims();
    println!(
        "TDF            degrees {:?}, {}x{}x{} control values",
        f.tdf.degrees(),
        d[0],
        d[1],
        d[2]
    );
    let check = design.range_check();
    let ((lo, hi), (vlo, vhi)) = (check.range, check.valid);
    let what = if f.thickness_field.is_some() {
        " (the sheet's surfaces C - t and C)"
    } else {
        ""
    };
    println!(
        "TDF values     [{lo}, {hi}]{what} (valid [{vlo}, {vhi}]: {})",
        if check.inside { "inside" } else { "OUTSIDE" }
    );
    let t = f.tbss.volume().dims();
    println!(
        "TBSS           degrees {:?}, {}x{}x{} control points",
        f.tbss.volume().degrees(),
        t[0],
        t[1],
        t[2]
    );
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    println!("file size      {size} bytes");
    Ok(())
}
