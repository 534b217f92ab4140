//! PLY: binary little-endian with shared vertices (written), ASCII or binary little-endian
//! (read).

use std::io::Write;
use std::path::Path;

use glam::DVec3;

use super::{IoError, Result};
use crate::mesh::Mesh;

pub(super) fn write_ply(mesh: &Mesh, w: &mut dyn Write) -> std::io::Result<()> {
    ply_header(mesh.positions.len(), mesh.triangles.len(), w)?;
    let mut buf = Vec::new();
    ply_vertices(&mesh.positions, &mut buf);
    w.write_all(&buf)?;
    ply_faces(&mesh.triangles, &mut buf);
    w.write_all(&buf)
}

/// The header of a binary PLY of `vertices` vertices and `faces` triangles.
pub(super) fn ply_header(vertices: usize, faces: usize, w: &mut dyn Write) -> std::io::Result<()> {
    write!(
        w,
        "ply\nformat binary_little_endian 1.0\ncomment porospline\nelement vertex {vertices}\nproperty float x\nproperty float y\nproperty float z\nelement face {faces}\nproperty list uchar uint vertex_indices\nend_header\n",
    )
}

/// The vertex records of `positions`, into `buf` (cleared first), encoded in parallel.
pub(super) fn ply_vertices(positions: &[glam::DVec3], buf: &mut Vec<u8>) {
    super::ordered::fixed_records(
        positions,
        12,
        |p, r| {
            for (k, c) in [p.x, p.y, p.z].into_iter().enumerate() {
                r[4 * k..4 * k + 4].copy_from_slice(&(c as f32).to_le_bytes());
            }
        },
        buf,
    );
}

/// The face records of `triangles`, into `buf` (cleared first), encoded in parallel.
pub(super) fn ply_faces(triangles: &[[u32; 3]], buf: &mut Vec<u8>) {
    super::ordered::fixed_records(
        triangles,
        13,
        |t, r| {
            r[0] = 3;
            for (k, &i) in t.iter().enumerate() {
                r[1 + 4 * k..5 + 4 * k].copy_from_slice(&i.to_le_bytes());
            }
        },
        buf,
    );
}

pub(super) fn read_ply(path: &Path, bytes: &[u8]) -> Result<Mesh> {
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .ok_or_else(|| IoError::parse(path, 0, "PLY header", "no end_header line"))?;
    let header = std::str::from_utf8(&bytes[..end])
        .map_err(|_| IoError::parse(path, 0, "PLY header", "not text"))?;
    let body = &bytes[end + 11..];
    let mut format = "";
    let mut elements: Vec<(String, usize, Vec<Vec<String>>)> = Vec::new();
    let mut element_lines = Vec::new();
    for (ln, line) in header.lines().enumerate() {
        let t: Vec<&str> = line.split_whitespace().collect();
        match t.first() {
            Some(&"format") => format = if t.len() > 1 { t[1] } else { "" },
            Some(&"element") if t.len() == 3 => {
                let n = t[2].parse().map_err(|_| {
                    IoError::parse(
                        path,
                        ln + 1,
                        "element",
                        format!("'{}' is not a count", t[2]),
                    )
                })?;
                elements.push((t[1].to_string(), n, Vec::new()));
                element_lines.push(ln + 1);
            }
            Some(&"property") => {
                let scalar = t.len() == 3 && t[1] != "list";
                let list = t.len() == 5 && t[1] == "list";
                if !(scalar || list) {
                    return Err(IoError::parse(
                        path,
                        ln + 1,
                        "property",
                        "expected 'property TYPE NAME' or 'property list COUNT_TYPE TYPE NAME'",
                    ));
                }
                match elements.last_mut() {
                    Some(e) => e.2.push(t[1..].iter().map(|s| s.to_string()).collect()),
                    None => {
                        return Err(IoError::parse(
                            path,
                            ln + 1,
                            "property",
                            "a property before any element",
                        ))
                    }
                }
            }
            _ => {}
        }
    }
    let size = |ty: &str| -> Option<usize> {
        Some(match ty {
            "char" | "uchar" | "int8" | "uint8" => 1,
            "short" | "ushort" | "int16" | "uint16" => 2,
            "int" | "uint" | "float" | "int32" | "uint32" | "float32" => 4,
            "double" | "float64" => 8,
            _ => return None,
        })
    };
    // Counts are checked against the bytes there are before anything is allocated or looped
    // over: a header may claim 10^18 elements.
    for ((name, n, props), &ln) in elements.iter().zip(&element_lines) {
        let min_bytes: usize = match format {
            "binary_little_endian" => props
                .iter()
                .map(|p| size(if p[0] == "list" { &p[1] } else { &p[0] }).unwrap_or(1))
                .sum(),
            _ => 2 * usize::from(!props.is_empty()),
        };
        let too_many = *n > u32::MAX as usize
            || (*n > 0 && min_bytes == 0)
            || n.saturating_mul(min_bytes) > body.len();
        if too_many {
            return Err(IoError::parse(
                path,
                ln,
                "element",
                format!(
                    "{name}: {n} elements cannot fit in the {} bytes after the header",
                    body.len()
                ),
            ));
        }
    }
    let vertex_count = elements.iter().find(|e| e.0 == "vertex").map_or(0, |e| e.1);
    let mut mesh = Mesh::default();
    match format {
        "ascii" => {
            let text = std::str::from_utf8(body)
                .map_err(|_| IoError::parse(path, 0, "PLY body", "not text"))?;
            let mut lines = text.lines();
            // 1-based line numbers: the header, its end_header line, then one per element.
            let mut ln = header.lines().count() + 1;
            for (name, n, props) in &elements {
                for i in 0..*n {
                    ln += 1;
                    let line = lines.next().ok_or_else(|| {
                        IoError::parse(
                            path,
                            0,
                            name.clone(),
                            format!("truncated at element {}", i + 1),
                        )
                    })?;
                    let vals: Vec<f64> = line
                        .split_whitespace()
                        .map(|s| {
                            s.parse().map_err(|_| {
                                IoError::parse(
                                    path,
                                    ln,
                                    format!("{name} {}", i + 1),
                                    format!("'{s}' is not a number"),
                                )
                            })
                        })
                        .collect::<Result<_>>()?;
                    if name == "vertex" {
                        mesh.positions.push(point(path, ln, i, &vals)?);
                    } else if name == "face" && !props.is_empty() {
                        // A face line is its vertex count and exactly that many indices.
                        let k = vals.first().copied().unwrap_or(0.0);
                        if vals.len() < 4 || k != (vals.len() - 1) as f64 {
                            return Err(IoError::parse(
                                path,
                                ln,
                                format!("face {}", i + 1),
                                format!(
                                    "expected a count of at least 3 and that many indices, found {} values",
                                    vals.len()
                                ),
                            ));
                        }
                        let idx: Vec<u32> = vals[1..]
                            .iter()
                            .map(|&x| index(path, ln, i, x))
                            .collect::<Result<_>>()?;
                        if let Some(&bad) = idx.iter().find(|&&x| x as usize >= vertex_count) {
                            return Err(IoError::parse(
                                path,
                                ln,
                                format!("face {}", i + 1),
                                format!(
                                    "vertex index {bad} is not below the {vertex_count} vertices"
                                ),
                            ));
                        }
                        for m in 1..idx.len().saturating_sub(1) {
                            mesh.triangles.push([idx[0], idx[m], idx[m + 1]]);
                        }
                    }
                }
            }
        }
        "binary_little_endian" => {
            let mut off = 0usize;
            let take = |off: &mut usize, ty: &str| -> Option<f64> {
                let s = size(ty)?;
                let b = body.get(*off..*off + s)?;
                *off += s;
                Some(match ty {
                    "char" | "int8" => b[0] as i8 as f64,
                    "uchar" | "uint8" => b[0] as f64,
                    "short" | "int16" => i16::from_le_bytes([b[0], b[1]]) as f64,
                    "ushort" | "uint16" => u16::from_le_bytes([b[0], b[1]]) as f64,
                    "int" | "int32" => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                    "uint" | "uint32" => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                    "float" | "float32" => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                    _ => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
                })
            };
            let truncated = |name: &str| {
                IoError::parse(
                    path,
                    0,
                    name.to_string(),
                    "binary data truncated or bad property type",
                )
            };
            for (name, n, props) in &elements {
                for i in 0..*n {
                    let mut vals = Vec::new();
                    let mut list = Vec::new();
                    for p in props {
                        if p[0] == "list" && p.len() >= 4 {
                            let k = take(&mut off, &p[1]).ok_or_else(|| truncated(name))? as usize;
                            for _ in 0..k {
                                let x = take(&mut off, &p[2]).ok_or_else(|| truncated(name))?;
                                list.push(index(path, 0, i, x)?);
                            }
                        } else {
                            vals.push(take(&mut off, &p[0]).ok_or_else(|| truncated(name))?);
                        }
                    }
                    if name == "vertex" {
                        mesh.positions.push(point(path, 0, i, &vals)?);
                    } else if name == "face" {
                        for m in 1..list.len().saturating_sub(1) {
                            mesh.triangles.push([list[0], list[m], list[m + 1]]);
                        }
                    }
                }
            }
        }
        other => {
            return Err(IoError::parse(
                path,
                2,
                "format",
                format!("'{other}' is not supported (ascii or binary_little_endian)"),
            ));
        }
    }
    let n = mesh.positions.len() as u32;
    if let Some(t) = mesh
        .triangles
        .iter()
        .position(|t| t.iter().any(|&i| i >= n))
    {
        return Err(IoError::parse(
            path,
            0,
            format!("face {}", t + 1),
            "vertex index out of range",
        ));
    }
    Ok(mesh)
}

/// Vertex `i` (0-based) from its first three values, which must be finite numbers.
fn point(path: &Path, line: usize, i: usize, vals: &[f64]) -> Result<DVec3> {
    let field = || format!("vertex {}", i + 1);
    if vals.len() < 3 {
        return Err(IoError::parse(
            path,
            line,
            field(),
            "fewer than 3 coordinates",
        ));
    }
    let p = DVec3::new(vals[0], vals[1], vals[2]);
    if !p.to_array().into_iter().all(super::mesh_format::sane) {
        return Err(IoError::parse(
            path,
            line,
            field(),
            "a coordinate is not finite or larger than 1e30",
        ));
    }
    Ok(p)
}

/// A vertex index of face `i` (0-based): a whole number from 0 to 2^32 - 1 (the range against
/// the vertex count is checked once all are read).
fn index(path: &Path, line: usize, i: usize, x: f64) -> Result<u32> {
    if x.fract() == 0.0 && (0.0..=u32::MAX as f64).contains(&x) {
        Ok(x as u32)
    } else {
        Err(IoError::parse(
            path,
            line,
            format!("face {}", i + 1),
            format!("{x} is not a vertex index"),
        ))
    }
}
