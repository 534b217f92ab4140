//! `porospline check FILE`: is a mesh closed, manifold and outward oriented?

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use porospline::io::mesh_format::read_mesh;

#[derive(Debug, Args)]
pub struct CheckArgs {
    /// An STL, PLY, OBJ or 3MF file.
    pub file: PathBuf,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Returns true when the mesh passes.
pub fn run(args: CheckArgs) -> Result<bool> {
    let mesh = read_mesh(&args.file)?;
    let c = mesh.check();
    if args.json {
        println!("{}", serde_json::to_string_pretty(&c)?);
    } else {
        println!("file               {}", args.file.display());
        println!("triangles          {}", c.triangles);
        println!("vertices           {}", c.vertices);
        println!("edges              {}", c.edges);
        println!("boundary edges     {}", c.boundary_edges);
        println!("non-manifold edges {}", c.nonmanifold_edges);
        println!("misoriented edges  {}", c.misoriented_edges);
        println!("degenerate         {}", c.degenerate_triangles);
        println!("duplicate vertices {}", c.duplicate_vertices);
        println!("components         {}", c.components);
        println!("Euler              {}", c.euler_characteristic);
        println!("volume             {:.9e}", c.volume);
        println!("area               {:.9e}", c.area);
        println!("closed             {}", c.closed);
        println!(
            "ok                 {}{}",
            c.ok,
            if c.ok {
                ""
            } else {
                " (closed, no degenerate or duplicate, positive volume required)"
            }
        );
    }
    Ok(c.ok)
}
