//! Wavefront OBJ with shared vertices (polygons read as fans).

use std::io::Write;
use std::path::Path;

use super::mesh_format::parse_point;
use super::ordered::TEXT_CHUNK;
use super::{IoError, Result};
use crate::mesh::Mesh;

pub(super) const OBJ_HEAD: &str = "# porospline\n";

pub(super) fn write_obj(mesh: &Mesh, w: &mut dyn Write) -> std::io::Result<()> {
    w.write_all(OBJ_HEAD.as_bytes())?;
    obj_vertices(&mesh.positions, w)?;
    obj_faces(&mesh.triangles, w)
}

/// `v` lines, encoded in parallel and written in order.
pub(super) fn obj_vertices(positions: &[glam::DVec3], w: &mut dyn Write) -> std::io::Result<()> {
    let encode = |c: &[glam::DVec3], b: &mut Vec<u8>| {
        for p in c {
            // Writing to a Vec cannot fail.
            let _ = writeln!(b, "v {} {} {}", p.x, p.y, p.z);
        }
    };
    super::ordered::encode_in_order(positions, TEXT_CHUNK, &encode, w)
}

/// `f` lines (1-based), encoded in parallel and written in order.
pub(super) fn obj_faces(triangles: &[[u32; 3]], w: &mut dyn Write) -> std::io::Result<()> {
    let encode = |c: &[[u32; 3]], b: &mut Vec<u8>| {
        for t in c {
            let _ = writeln!(b, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
        }
    };
    super::ordered::encode_in_order(triangles, TEXT_CHUNK, &encode, w)
}

pub(super) fn read_obj(path: &Path, bytes: &[u8]) -> Result<Mesh> {
    let text =
        std::str::from_utf8(bytes).map_err(|_| IoError::parse(path, 0, "OBJ", "not UTF-8 text"))?;
    let mut mesh = Mesh::default();
    let mut faces = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let toks: Vec<&str> = line.split_whitespace().collect();
        match toks.first() {
            Some(&"v") => {
                if toks.len() < 4 {
                    return Err(IoError::parse(path, ln + 1, "v", "expected 3 coordinates"));
                }
                let c = parse_point(path, ln + 1, "v", &toks[1..4])?;
                mesh.positions.push(c);
            }
            Some(&"f") => {
                let mut idx = Vec::new();
                for t in &toks[1..] {
                    let first = t.split('/').next().unwrap_or("");
                    let i: i64 = first.parse().map_err(|_| {
                        IoError::parse(path, ln + 1, "f", format!("'{t}' is not a vertex index"))
                    })?;
                    idx.push((ln, i));
                }
                if idx.len() < 3 {
                    return Err(IoError::parse(path, ln + 1, "f", "a face needs 3 vertices"));
                }
                // A negative index counts back from the vertices read so far.
                faces.push((ln, idx, mesh.positions.len() as i64));
            }
            _ => {}
        }
    }
    let n = mesh.positions.len() as i64;
    for (ln, idx, so_far) in faces {
        let resolve = |i: i64| -> Result<u32> {
            let r = if i > 0 { i - 1 } else { so_far + i };
            if r < 0 || r >= n {
                return Err(IoError::parse(
                    path,
                    ln + 1,
                    "f",
                    format!("vertex index {i} out of range"),
                ));
            }
            Ok(r as u32)
        };
        let v: Vec<u32> = idx
            .iter()
            .map(|&(_, i)| resolve(i))
            .collect::<Result<_>>()?;
        for m in 1..v.len() - 1 {
            mesh.triangles.push([v[0], v[m], v[m + 1]]);
        }
    }
    Ok(mesh)
}
