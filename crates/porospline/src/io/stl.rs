//! STL: binary (32-bit floats, one normal per triangle) and ASCII, written from a mesh and read
//! back with identical vertices merged.

use std::io::Write;
use std::path::Path;

use glam::DVec3;

use super::mesh_format::parse_point;
use super::{IoError, Result};
use crate::mesh::Mesh;

/// A vertex position by id.
pub(super) type Lookup<'a> = &'a (dyn Fn(u32) -> DVec3 + Sync);

fn normal(p: Lookup<'_>, t: &[u32; 3]) -> DVec3 {
    let [a, b, c] = t.map(p);
    unit_normal(a, b, c)
}

/// The unit normal of the triangle (a, b, c), or zero.
fn unit_normal(a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    (b - a).cross(c - a).normalize_or_zero()
}

/// Triangles per chunk of the parallel encoder (50 bytes each: 1.6 MB).
const CHUNK: usize = 32 * 1024;

/// The 50-byte binary STL records of `triangles`, into `out`.
fn encode_records(p: Lookup<'_>, triangles: &[[u32; 3]], out: &mut Vec<u8>) {
    out.clear();
    out.reserve(50 * triangles.len());
    for t in triangles {
        // Each corner fetched once, for the normal and the record.
        let [a, b, c] = t.map(p);
        let mut record = [0u8; 50];
        for (k, v) in [unit_normal(a, b, c), a, b, c].iter().enumerate() {
            for (l, x) in [v.x, v.y, v.z].into_iter().enumerate() {
                let at = 12 * k + 4 * l;
                record[at..at + 4].copy_from_slice(&(x as f32).to_le_bytes());
            }
        }
        out.extend_from_slice(&record);
    }
}

/// Binary STL. The records are encoded in parallel, a batch of chunks at a time (a few MB in
/// flight whatever the mesh's size), and written in order: the same bytes as one thread.
pub(super) fn write_stl_binary(mesh: &Mesh, w: &mut dyn Write) -> std::io::Result<()> {
    stl_binary_header(mesh.triangles.len() as u32, w)?;
    stl_binary_records(&|i| mesh.positions[i as usize], &mesh.triangles, w)
}

/// The 84-byte binary STL header for `triangles` triangles.
pub(super) fn stl_binary_header(triangles: u32, w: &mut dyn Write) -> std::io::Result<()> {
    let mut header = [0u8; 80];
    let text = b"porospline binary STL";
    header[..text.len()].copy_from_slice(text);
    w.write_all(&header)?;
    w.write_all(&triangles.to_le_bytes())
}

/// The binary records of `triangles`, encoded in parallel a batch of chunks at a time.
pub(super) fn stl_binary_records(
    p: Lookup<'_>,
    triangles: &[[u32; 3]],
    w: &mut dyn Write,
) -> std::io::Result<()> {
    super::ordered::encode_in_order(triangles, CHUNK, &|c, b| encode_records(p, c, b), w)
}

pub(super) const STL_ASCII_HEAD: &str = "solid porospline\n";
pub(super) const STL_ASCII_TAIL: &str = "endsolid porospline\n";

pub(super) fn write_stl_ascii(mesh: &Mesh, w: &mut dyn Write) -> std::io::Result<()> {
    w.write_all(STL_ASCII_HEAD.as_bytes())?;
    stl_ascii_facets(&|i| mesh.positions[i as usize], &mesh.triangles, w)?;
    w.write_all(STL_ASCII_TAIL.as_bytes())
}

/// The ASCII facets of `triangles`.
pub(super) fn stl_ascii_facets(
    p: Lookup<'_>,
    triangles: &[[u32; 3]],
    w: &mut dyn Write,
) -> std::io::Result<()> {
    for t in triangles {
        let n = normal(p, t);
        writeln!(
            w,
            "facet normal {:e} {:e} {:e}\nouter loop",
            n.x as f32, n.y as f32, n.z as f32
        )?;
        for &i in t {
            let q = p(i);
            writeln!(
                w,
                "vertex {:e} {:e} {:e}",
                q.x as f32, q.y as f32, q.z as f32
            )?;
        }
        writeln!(w, "endloop\nendfacet")?;
    }
    Ok(())
}

/// The mesh of a triangle soup: corners at one position are one vertex, numbered in the order
/// they first appear.
fn merge_soup(soup: Vec<[DVec3; 3]>) -> Mesh {
    let n = soup.len() as u32;
    let mut mesh = Mesh {
        positions: soup.into_flattened(),
        triangles: (0..n).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect(),
    };
    // A closed soup has about half as many vertices as triangles.
    mesh.weld_with_capacity(n as usize / 2 + 8);
    mesh
}

pub(super) fn read_stl(path: &Path, bytes: &[u8]) -> Result<Mesh> {
    let binary_size = |n: usize| 84 + 50 * n;
    // ASCII: text beginning "solid" (any case, after a byte-order mark). Looked at only when
    // the size is not a binary STL's, so a binary file is not scanned for it.
    let text = || {
        std::str::from_utf8(bytes).ok().filter(|t| {
            let t = t.trim_start_matches('\u{feff}').trim_start();
            t.get(..5).is_some_and(|s| s.eq_ignore_ascii_case("solid"))
        })
    };
    let mut ascii = None;
    if bytes.len() >= 84 {
        let stated = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        // A binary STL whose count is wrong (0 from some exporters) or that has bytes after
        // its last record (padding) is read as slicers read it: by its records.
        let n = if bytes.len() == binary_size(stated) {
            Some(stated)
        } else if let Some(t) = text() {
            ascii = Some(t);
            None
        } else if (bytes.len() - 84) % 50 == 0 {
            Some((bytes.len() - 84) / 50)
        } else if bytes.len() > binary_size(stated) {
            Some(stated)
        } else {
            return Err(IoError::parse(
                path,
                0,
                "STL",
                format!(
                    "a binary STL cut short: its header counts {stated} triangles ({} bytes), the file has {} bytes",
                    binary_size(stated),
                    bytes.len()
                ),
            ));
        };
        if let Some(n) = n {
            let f = |o: usize| {
                f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]) as f64
            };
            let mut soup = Vec::with_capacity(n);
            for t in 0..n {
                let base = 84 + 50 * t + 12;
                let v = |k: usize| {
                    DVec3::new(f(base + 12 * k), f(base + 12 * k + 4), f(base + 12 * k + 8))
                };
                let tri = [v(0), v(1), v(2)];
                if tri
                    .iter()
                    .any(|p| !p.to_array().into_iter().all(super::mesh_format::sane))
                {
                    return Err(IoError::parse(
                        path,
                        0,
                        format!("triangle {}", t + 1),
                        "a coordinate is not finite or larger than 1e30",
                    ));
                }
                soup.push(tri);
            }
            return Ok(merge_soup(soup));
        }
    }
    let text = ascii.or_else(text).ok_or_else(|| {
        IoError::parse(
            path,
            0,
            "STL",
            "neither a binary STL (84 bytes, then 50 per triangle) nor ASCII text beginning 'solid'",
        )
    })?;
    let mut soup = Vec::new();
    let mut current = Vec::with_capacity(3);
    for (ln, line) in text.lines().enumerate() {
        let toks: Vec<&str> = line.split_whitespace().collect();
        if toks.first() == Some(&"vertex") {
            if toks.len() != 4 {
                return Err(IoError::parse(
                    path,
                    ln + 1,
                    "vertex",
                    "expected 3 coordinates",
                ));
            }
            let c = parse_point(path, ln + 1, "vertex", &toks[1..])?;
            current.push(c);
        } else if toks.first() == Some(&"endloop") {
            if current.len() != 3 {
                return Err(IoError::parse(
                    path,
                    ln + 1,
                    "facet",
                    format!("{} vertices, expected 3", current.len()),
                ));
            }
            soup.push([current[0], current[1], current[2]]);
            current.clear();
        }
    }
    Ok(merge_soup(soup))
}

#[cfg(test)]
mod parallel_test {
    use super::*;

    #[test]
    fn the_parallel_encoder_writes_the_bytes_of_a_plain_loop() {
        // More triangles than a batch of chunks, and a ragged last chunk.
        let n = 9 * CHUNK + 123;
        let positions: Vec<DVec3> = (0..n + 2)
            .map(|i| {
                let x = i as f64;
                DVec3::new(x.sin(), (0.7 * x).cos(), 0.01 * x)
            })
            .collect();
        let triangles: Vec<[u32; 3]> = (0..n as u32).map(|i| [i, i + 1, i + 2]).collect();
        let mesh = Mesh {
            positions,
            triangles,
        };
        let mut fast = Vec::new();
        write_stl_binary(&mesh, &mut fast).unwrap();
        let mut plain = vec![0u8; 80];
        plain[..21].copy_from_slice(b"porospline binary STL");
        plain.extend_from_slice(&(n as u32).to_le_bytes());
        for t in &mesh.triangles {
            let p = |i: u32| mesh.positions[i as usize];
            let nrm = (p(t[1]) - p(t[0]))
                .cross(p(t[2]) - p(t[0]))
                .normalize_or_zero();
            for v in [nrm, p(t[0]), p(t[1]), p(t[2])] {
                for c in [v.x, v.y, v.z] {
                    plain.extend_from_slice(&(c as f32).to_le_bytes());
                }
            }
            plain.extend_from_slice(&[0, 0]);
        }
        assert_eq!(fast.len(), 84 + 50 * n);
        assert!(fast == plain, "the bytes differ");
    }
}
