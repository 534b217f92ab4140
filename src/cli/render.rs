//! `porospline render`: a PNG preview of a mesh (back faces red).

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use clap::Args;
use glam::DVec3;

use porospline::io::mesh_files::{read_mesh, write_png};
use porospline::mesh::render::render;
use porospline::mesh::Mesh;

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// An STL, PLY or OBJ file.
    pub file: PathBuf,
    /// The PNG to write.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Image width and height in pixels.
    #[arg(long, default_value_t = 800)]
    pub size: usize,
    /// Where the eye is: iso, x, -x, y, -y, z, -z, or X,Y,Z.
    #[arg(long, default_value = "iso", allow_hyphen_values = true)]
    pub view: String,
}

/// The eye direction and up vector of a view name.
pub fn view(name: &str) -> Result<(DVec3, DVec3)> {
    let eye = match name {
        "iso" => DVec3::new(1.0, -1.3, 0.9),
        "x" => DVec3::X,
        "-x" => DVec3::NEG_X,
        "y" => DVec3::Y,
        "-y" => DVec3::NEG_Y,
        "z" => DVec3::Z,
        "-z" => DVec3::NEG_Z,
        other => {
            let v: Vec<f64> = other
                .split(',')
                .filter_map(|x| x.trim().parse().ok())
                .collect();
            if v.len() != 3 || v.iter().all(|&x| x == 0.0) {
                bail!("--view: '{other}' is not iso, x, -x, y, -y, z, -z or X,Y,Z");
            }
            DVec3::new(v[0], v[1], v[2])
        }
    };
    let up = if eye.normalize().dot(DVec3::Z).abs() > 0.95 {
        DVec3::Y
    } else {
        DVec3::Z
    };
    Ok((eye, up))
}

/// Renders `mesh` into `out`; returns the bytes written.
pub fn preview(mesh: &Mesh, out: &Path, size: usize, view_name: &str) -> Result<u64> {
    let (eye, up) = view(view_name)?;
    let size = size.clamp(16, 8192);
    let img = render(mesh, -eye, up, size, size);
    Ok(write_png(&img, out)?)
}

pub fn run(args: RenderArgs) -> Result<()> {
    let mesh = read_mesh(&args.file)?;
    let bytes = preview(&mesh, &args.out, args.size, &args.view)?;
    eprintln!("wrote {} ({bytes} bytes)", args.out.display());
    Ok(())
}
