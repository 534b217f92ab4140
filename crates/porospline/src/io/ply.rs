//! PLY: binary little-endian with shared vertices (written); ASCII or binary in either byte
//! order, with any other properties beside the vertices' x, y, z and the faces' indices (read).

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
    // The header ends with a line end_header, after \n or \r\n (written on Windows).
    let end = bytes
        .windows(10)
        .enumerate()
        .position(|(k, w)| w == b"end_header" && (k == 0 || bytes[k - 1] == b'\n'))
        .ok_or_else(|| IoError::parse(path, 0, "PLY header", "no end_header line"))?;
    let after = match &bytes[end + 10..] {
        [b'\n', ..] => end + 11,
        [b'\r', b'\n', ..] => end + 12,
        _ => return Err(IoError::parse(path, 0, "PLY header", "no end_header line")),
    };
    let header = std::str::from_utf8(&bytes[..end])
        .map_err(|_| IoError::parse(path, 0, "PLY header", "not text"))?;
    let body = &bytes[after..];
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
    // Counts are checked against the bytes there are before anything is allocated or looped
    // over: a header may claim 10^18 elements.
    for ((name, n, props), &ln) in elements.iter().zip(&element_lines) {
        let min_bytes: usize = match format {
            "binary_little_endian" | "binary_big_endian" => props
                .iter()
                .map(|p| type_size(if p[0] == "list" { &p[1] } else { &p[0] }).unwrap_or(1))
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
    let big = match format {
        "ascii" | "binary_little_endian" => false,
        "binary_big_endian" => true,
        other => {
            return Err(IoError::parse(
                path,
                2,
                "format",
                format!(
                    "'{other}' is not a PLY format (ascii, binary_little_endian or binary_big_endian)"
                ),
            ));
        }
    };
    // What each element's values are for: the vertex's x, y, z by name, the face's list of
    // vertex indices (`vertex_indices` or `vertex_index`, else its first list).
    let xyz: Option<[usize; 3]> = elements
        .iter()
        .find(|e| e.0 == "vertex")
        .map(|e| {
            let at = |name: &str| e.2.iter().position(|p| p[0] != "list" && p[1] == name);
            [at("x"), at("y"), at("z")]
        })
        .map(|a| -> Result<[usize; 3]> {
            let ln = element_lines[elements.iter().position(|e| e.0 == "vertex").unwrap()];
            match a {
                [Some(x), Some(y), Some(z)] => Ok([x, y, z]),
                _ => Err(IoError::parse(
                    path,
                    ln,
                    "vertex",
                    "no float properties named x, y and z",
                )),
            }
        })
        .transpose()?;
    let face_list = |props: &[Vec<String>]| {
        let lists = || props.iter().enumerate().filter(|(_, p)| p[0] == "list");
        lists()
            .find(|(_, p)| p[3] == "vertex_indices" || p[3] == "vertex_index")
            .or_else(|| lists().next())
            .map(|(k, _)| k)
    };
    let mut mesh = Mesh::default();
    let mut reader = match format {
        "ascii" => Values::Ascii {
            lines: std::str::from_utf8(body)
                .map_err(|_| IoError::parse(path, 0, "PLY body", "not text"))?
                .lines(),
            tokens: "".split_ascii_whitespace(),
            // 1-based line numbers: the header, its end_header line, then one per element.
            ln: header.lines().count() + 1,
        },
        _ => Values::Binary { body, off: 0, big },
    };
    for (name, n, props) in &elements {
        let wanted_list = if name == "face" {
            face_list(props)
        } else {
            None
        };
        for i in 0..*n {
            let field = || format!("{name} {}", i + 1);
            let ln = reader.start(path, &field)?;
            let mut scalars = Vec::with_capacity(props.len());
            let mut list = Vec::new();
            for (k, p) in props.iter().enumerate() {
                if p[0] == "list" {
                    let count = reader.value(path, ln, &field, &p[1])?;
                    if !(count.fract() == 0.0 && (0.0..=1e6).contains(&count)) {
                        return Err(IoError::parse(
                            path,
                            ln,
                            field(),
                            format!("{count} is not a list length"),
                        ));
                    }
                    for _ in 0..count as usize {
                        let x = reader.value(path, ln, &field, &p[2])?;
                        if wanted_list == Some(k) {
                            list.push(index(path, ln, i, x)?);
                        }
                    }
                } else {
                    scalars.push((k, reader.value(path, ln, &field, &p[0])?));
                }
            }
            reader.finish(path, ln, &field)?;
            if name == "vertex" {
                let [x, y, z] = xyz.expect("a vertex element has its x, y, z");
                let get = |k: usize| scalars.iter().find(|s| s.0 == k).map(|s| s.1);
                let vals = [get(x), get(y), get(z)].map(|v| v.unwrap_or(f64::NAN));
                mesh.positions.push(point(path, ln, i, &vals)?);
            } else if wanted_list.is_some() {
                if list.len() < 3 {
                    return Err(IoError::parse(
                        path,
                        ln,
                        field(),
                        format!("{} vertex indices: a face needs at least 3", list.len()),
                    ));
                }
                if let Some(&bad) = list.iter().find(|&&x| x as usize >= vertex_count) {
                    return Err(IoError::parse(
                        path,
                        ln,
                        field(),
                        format!("vertex index {bad} is not below the {vertex_count} vertices"),
                    ));
                }
                for m in 1..list.len() - 1 {
                    mesh.triangles.push([list[0], list[m], list[m + 1]]);
                }
            }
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

/// The values of a PLY body, element by element: an ASCII element's line, or binary records
/// in either byte order.
enum Values<'a> {
    Ascii {
        lines: std::str::Lines<'a>,
        tokens: std::str::SplitAsciiWhitespace<'a>,
        ln: usize,
    },
    Binary {
        body: &'a [u8],
        off: usize,
        big: bool,
    },
}

impl Values<'_> {
    /// Starts element `field`: an ASCII one takes its line. Returns the line number (0 in a
    /// binary body).
    fn start(&mut self, path: &Path, field: &dyn Fn() -> String) -> Result<usize> {
        match self {
            Values::Ascii { lines, tokens, ln } => {
                let line = lines.next().ok_or_else(|| {
                    IoError::parse(path, 0, field(), "truncated: the body ends before it")
                })?;
                *tokens = line.split_ascii_whitespace();
                *ln += 1;
                Ok(*ln)
            }
            Values::Binary { .. } => Ok(0),
        }
    }

    /// The next value, of PLY type `ty`.
    fn value(
        &mut self,
        path: &Path,
        ln: usize,
        field: &dyn Fn() -> String,
        ty: &str,
    ) -> Result<f64> {
        match self {
            Values::Ascii { tokens, .. } => {
                let t = tokens.next().ok_or_else(|| {
                    IoError::parse(
                        path,
                        ln,
                        field(),
                        "fewer values than the header's properties",
                    )
                })?;
                t.parse().map_err(|_| {
                    IoError::parse(path, ln, field(), format!("'{t}' is not a number"))
                })
            }
            Values::Binary { body, off, big } => {
                let bad = || {
                    IoError::parse(
                        path,
                        0,
                        field(),
                        "binary data truncated or bad property type",
                    )
                };
                let s = type_size(ty).ok_or_else(bad)?;
                let b = body.get(*off..*off + s).ok_or_else(bad)?;
                *off += s;
                let mut a = [0u8; 8];
                a[..s].copy_from_slice(b);
                if *big {
                    a[..s].reverse();
                }
                let [b0, b1, b2, b3, ..] = a;
                Ok(match ty {
                    "char" | "int8" => b0 as i8 as f64,
                    "uchar" | "uint8" => b0 as f64,
                    "short" | "int16" => i16::from_le_bytes([b0, b1]) as f64,
                    "ushort" | "uint16" => u16::from_le_bytes([b0, b1]) as f64,
                    "int" | "int32" => i32::from_le_bytes([b0, b1, b2, b3]) as f64,
                    "uint" | "uint32" => u32::from_le_bytes([b0, b1, b2, b3]) as f64,
                    "float" | "float32" => f32::from_le_bytes([b0, b1, b2, b3]) as f64,
                    _ => f64::from_le_bytes(a),
                })
            }
        }
    }

    /// Ends an element: an ASCII line must hold no more values.
    fn finish(&mut self, path: &Path, ln: usize, field: &dyn Fn() -> String) -> Result<()> {
        if let Values::Ascii { tokens, .. } = self {
            if let Some(t) = tokens.next() {
                return Err(IoError::parse(
                    path,
                    ln,
                    field(),
                    format!("more values than the header's properties ('{t}' and on)"),
                ));
            }
        }
        Ok(())
    }
}

/// Bytes of a PLY scalar type.
fn type_size(ty: &str) -> Option<usize> {
    Some(match ty {
        "char" | "uchar" | "int8" | "uint8" => 1,
        "short" | "ushort" | "int16" | "uint16" => 2,
        "int" | "uint" | "float" | "int32" | "uint32" | "float32" => 4,
        "double" | "float64" => 8,
        _ => return None,
    })
}

/// Vertex `i` (0-based) from its x, y, z, which must be finite numbers.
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
