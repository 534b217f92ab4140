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
    }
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
