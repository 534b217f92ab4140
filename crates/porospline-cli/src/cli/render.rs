//! `porospline render`: a PNG preview of a mesh (back faces red).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use porospline::io::mesh_format::read_mesh;
use porospline::io::png::write_png;
use porospline::mesh::render::{named_view, preview};

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// An STL, PLY, OBJ or 3MF file.
    pub file: PathBuf,
    /// The PNG to write.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Image width and height in pixels (16 to 8192).
    #[arg(long, default_value_t = 800, value_parser = super::args::bounded::<16, 8192>)]
    pub size: usize,
    /// Where the eye is: iso, x, -x, y, -y, z, -z, or X,Y,Z.
    #[arg(long, default_value = "iso", allow_hyphen_values = true)]
    pub view: String,
}

pub fn run(args: RenderArgs) -> Result<()> {
    let (eye, up) = named_view(&args.view).with_context(|| {
        format!(
            "--view: '{}' is not iso, x, -x, y, -y, z, -z or X,Y,Z",
            args.view
        )
    })?;
    super::args::check_output("--out", &args.out, &["png"], &[("FILE", &args.file)])?;
    let mesh = read_mesh(&args.file)?;
    let bytes = write_png(&preview(&mesh, eye, up, args.size), &args.out)?;
    eprintln!("wrote {} ({bytes} bytes)", args.out.display());
    Ok(())
}
