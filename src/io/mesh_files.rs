//! Mesh writers (binary and ASCII STL, binary PLY, OBJ, 3MF) and readers (STL, PLY, OBJ).
//! The format follows the file's extension.

use std::io::{Read, Write};
use std::path::Path;

use glam::DVec3;

use super::{write_atomic, IoError, Result};
use crate::mesh::Mesh;

/// The mesh formats porospline writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    /// Binary STL (32-bit floats, one normal per triangle).
    StlBinary,
    /// ASCII STL.
    StlAscii,
    /// Binary little-endian PLY with shared vertices (32-bit floats).
    Ply,
    /// Wavefront OBJ with shared vertices.
    Obj,
    /// 3D Manufacturing Format (zip), units millimetres.
    ThreeMf,
}

impl MeshFormat {
    /// The format for a file name: .stl (binary unless `ascii`), .ply, .obj, .3mf.
    pub fn from_path(path: &Path, ascii: bool) -> Result<Self> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("stl") if ascii => Ok(MeshFormat::StlAscii),
            Some("stl") => Ok(MeshFormat::StlBinary),
            Some("ply") => Ok(MeshFormat::Ply),
            Some("obj") => Ok(MeshFormat::Obj),
            Some("3mf") => Ok(MeshFormat::ThreeMf),
            _ => Err(IoError::UnknownFormat {
                file: path.to_path_buf(),
                expected: ".stl, .ply, .obj or .3mf",
            }),
        }
    }
}

/// Writes `mesh` to `path` in the format of its extension, atomically; returns the bytes written.
pub fn write_mesh(mesh: &Mesh, path: &Path, ascii: bool) -> Result<u64> {
    let format = MeshFormat::from_path(path, ascii)?;
    write_atomic(path, |w| match format {
        MeshFormat::StlBinary => write_stl_binary(mesh, w),
        MeshFormat::StlAscii => write_stl_ascii(mesh, w),
        MeshFormat::Ply => write_ply(mesh, w),
        MeshFormat::Obj => write_obj(mesh, w),
        MeshFormat::ThreeMf => write_3mf(mesh, w),
    })
}

fn normal(mesh: &Mesh, t: &[u32; 3]) -> DVec3 {
    let p = |i: u32| mesh.positions[i as usize];
    (p(t[1]) - p(t[0]))
        .cross(p(t[2]) - p(t[0]))
        .normalize_or_zero()
}

fn write_stl_binary(mesh: &Mesh, w: &mut dyn Write) -> std::io::Result<()> {
    let mut header = [0u8; 80];
    let text = b"porospline binary STL";
    header[..text.len()].copy_from_slice(text);
    w.write_all(&header)?;
    w.write_all(&(mesh.triangles.len() as u32).to_le_bytes())?;
    let mut rec = [0u8; 50];
    for t in &mesh.triangles {
        let n = normal(mesh, t);
        let mut off = 0;
        for v in std::iter::once(n).chain(t.iter().map(|&i| mesh.positions[i as usize])) {
            for c in [v.x, v.y, v.z] {
                rec[off..off + 4].copy_from_slice(&(c as f32).to_le_bytes());
                off += 4;
            }
        }
        w.write_all(&rec)?;
    }
    Ok(())
}

fn write_stl_ascii(mesh: &Mesh, w: &mut dyn Write) -> std::io::Result<()> {
    writeln!(w, "solid porospline")?;
    for t in &mesh.triangles {
        let n = normal(mesh, t);
        writeln!(
            w,
            "facet normal {:e} {:e} {:e}\nouter loop",
            n.x as f32, n.y as f32, n.z as f32
        )?;
        for &i in t {
            let p = mesh.positions[i as usize];
            writeln!(
                w,
                "vertex {:e} {:e} {:e}",
                p.x as f32, p.y as f32, p.z as f32
            )?;
        }
        writeln!(w, "endloop\nendfacet")?;
    }
    writeln!(w, "endsolid porospline")
}

fn write_ply(mesh: &Mesh, w: &mut dyn Write) -> std::io::Result<()> {
    write!(
        w,
        "ply\nformat binary_little_endian 1.0\ncomment porospline\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar uint vertex_indices\nend_header\n",
        mesh.positions.len(),
        mesh.triangles.len()
    )?;
    let mut buf = Vec::with_capacity(mesh.positions.len() * 12);
    for p in &mesh.positions {
        for c in [p.x, p.y, p.z] {
            buf.extend_from_slice(&(c as f32).to_le_bytes());
        }
    }
    w.write_all(&buf)?;
    buf.clear();
    for t in &mesh.triangles {
        buf.push(3u8);
        for &i in t {
            buf.extend_from_slice(&i.to_le_bytes());
        }
    }
    w.write_all(&buf)
}

fn write_obj(mesh: &Mesh, w: &mut dyn Write) -> std::io::Result<()> {
    writeln!(w, "# porospline")?;
    for p in &mesh.positions {
        writeln!(w, "v {} {} {}", p.x, p.y, p.z)?;
    }
    for t in &mesh.triangles {
        writeln!(w, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
    }
    Ok(())
}

fn write_3mf(mesh: &Mesh, w: &mut dyn Write) -> std::io::Result<()> {
    use std::fmt::Write as _;
    let mut model = String::with_capacity(64 * (mesh.positions.len() + mesh.triangles.len()) + 512);
    model.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<model unit=\"millimeter\" xml:lang=\"en-US\" xmlns=\"http://schemas.microsoft.com/3dmanufacturing/core/2015/02\">\n <resources>\n  <object id=\"1\" type=\"model\">\n   <mesh>\n    <vertices>\n");
    for p in &mesh.positions {
        let _ = writeln!(
            model,
            "     <vertex x=\"{}\" y=\"{}\" z=\"{}\"/>",
            p.x as f32, p.y as f32, p.z as f32
        );
    }
    model.push_str("    </vertices>\n    <triangles>\n");
    for t in &mesh.triangles {
        let _ = writeln!(
            model,
            "     <triangle v1=\"{}\" v2=\"{}\" v3=\"{}\"/>",
            t[0], t[1], t[2]
        );
    }
    model.push_str("    </triangles>\n   </mesh>\n  </object>\n </resources>\n <build>\n  <item objectid=\"1\"/>\n </build>\n</model>\n");
    let content_types = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<Types xmlns=\"http://schemas.openxmlformats.org/package/2006/content-types\"><Default Extension=\"rels\" ContentType=\"application/vnd.openxmlformats-package.relationships+xml\"/><Default Extension=\"model\" ContentType=\"application/vnd.ms-package.3dmanufacturing-3dmodel+xml\"/></Types>\n";
    let rels = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<Relationships xmlns=\"http://schemas.openxmlformats.org/package/2006/relationships\"><Relationship Target=\"/3D/3dmodel.model\" Id=\"rel0\" Type=\"http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel\"/></Relationships>\n";
    let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    let to_io = |e: zip::result::ZipError| std::io::Error::other(e.to_string());
    zip.start_file("[Content_Types].xml", opts).map_err(to_io)?;
    zip.write_all(content_types.as_bytes())?;
    zip.start_file("_rels/.rels", opts).map_err(to_io)?;
    zip.write_all(rels.as_bytes())?;
    zip.start_file("3D/3dmodel.model", opts).map_err(to_io)?;
    zip.write_all(model.as_bytes())?;
    let cursor = zip.finish().map_err(to_io)?;
    w.write_all(cursor.get_ref())
}

/// Reads a mesh from an STL (binary or ASCII), PLY (ASCII or binary little-endian) or OBJ
/// file. STL vertices with identical coordinates are merged.
pub fn read_mesh(path: &Path) -> Result<Mesh> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(|e| IoError::io(path, e))?;
    match ext.as_deref() {
        Some("stl") => read_stl(path, &bytes),
        Some("ply") => read_ply(path, &bytes),
        Some("obj") => read_obj(path, &bytes),
        _ => Err(IoError::UnknownFormat {
            file: path.to_path_buf(),
            expected: ".stl, .ply or .obj",
        }),
    }
}

fn merge_soup(soup: Vec<[DVec3; 3]>) -> Mesh {
    use std::collections::HashMap;
    let mut index: HashMap<[u64; 3], u32> = HashMap::with_capacity(soup.len() / 2 + 8);
    let mut mesh = Mesh::default();
    for tri in soup {
        let mut t = [0u32; 3];
        for (o, p) in t.iter_mut().zip(tri) {
            let key = [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
            *o = *index.entry(key).or_insert_with(|| {
                mesh.positions.push(p);
                (mesh.positions.len() - 1) as u32
            });
        }
        mesh.triangles.push(t);
    }
    mesh
}

fn read_stl(path: &Path, bytes: &[u8]) -> Result<Mesh> {
    let binary_size = |n: usize| 84 + 50 * n;
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        if bytes.len() == binary_size(n) {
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
                if tri.iter().any(|p| !p.is_finite()) {
                    return Err(IoError::parse(
                        path,
                        0,
                        format!("triangle {}", t + 1),
                        "non-finite coordinate",
                    ));
                }
                soup.push(tri);
            }
            return Ok(merge_soup(soup));
        }
    }
    let text = std::str::from_utf8(bytes).map_err(|_| {
        IoError::parse(
            path,
            0,
            "STL",
            "neither a binary STL of consistent size nor ASCII text",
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

/// Three finite coordinates from text tokens.
fn parse_point(path: &Path, line: usize, field: &str, toks: &[&str]) -> Result<DVec3> {
    let mut c = [0.0; 3];
    for (o, t) in c.iter_mut().zip(toks) {
        *o = t
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| {
                IoError::parse(path, line, field, format!("'{t}' is not a finite number"))
            })?;
    }
    Ok(DVec3::from_array(c))
}

fn read_obj(path: &Path, bytes: &[u8]) -> Result<Mesh> {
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
                faces.push((ln, idx));
            }
            _ => {}
        }
    }
    let n = mesh.positions.len() as i64;
    for (ln, idx) in faces {
        let resolve = |i: i64| -> Result<u32> {
            let r = if i > 0 { i - 1 } else { n + i };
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

fn read_ply(path: &Path, bytes: &[u8]) -> Result<Mesh> {
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .ok_or_else(|| IoError::parse(path, 0, "PLY header", "no end_header line"))?;
    let header = std::str::from_utf8(&bytes[..end])
        .map_err(|_| IoError::parse(path, 0, "PLY header", "not text"))?;
    let body = &bytes[end + 11..];
    let mut format = "";
    let mut elements: Vec<(String, usize, Vec<Vec<String>>)> = Vec::new();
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
    let mut mesh = Mesh::default();
    match format {
        "ascii" => {
            let text = std::str::from_utf8(body)
                .map_err(|_| IoError::parse(path, 0, "PLY body", "not text"))?;
            let mut lines = text.lines();
            for (name, n, props) in &elements {
                for i in 0..*n {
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
                        .filter_map(|s| s.parse().ok())
                        .collect();
                    if name == "vertex" {
                        if vals.len() < 3 {
                            return Err(IoError::parse(
                                path,
                                0,
                                "vertex",
                                format!("vertex {} has fewer than 3 values", i + 1),
                            ));
                        }
                        mesh.positions.push(DVec3::new(vals[0], vals[1], vals[2]));
                    } else if name == "face" && !props.is_empty() && !vals.is_empty() {
                        let k = vals[0] as usize;
                        let idx: Vec<u32> = vals[1..=k.min(vals.len() - 1)]
                            .iter()
                            .map(|&x| x as u32)
                            .collect();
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
                for _ in 0..*n {
                    let mut vals = Vec::new();
                    let mut list = Vec::new();
                    for p in props {
                        if p[0] == "list" && p.len() >= 4 {
                            let k = take(&mut off, &p[1]).ok_or_else(|| truncated(name))? as usize;
                            for _ in 0..k {
                                list.push(
                                    take(&mut off, &p[2]).ok_or_else(|| truncated(name))? as u32
                                );
                            }
                        } else {
                            vals.push(take(&mut off, &p[0]).ok_or_else(|| truncated(name))?);
                        }
                    }
                    if name == "vertex" {
                        if vals.len() < 3 {
                            return Err(IoError::parse(
                                path,
                                0,
                                "vertex",
                                "fewer than 3 properties",
                            ));
                        }
                        mesh.positions.push(DVec3::new(vals[0], vals[1], vals[2]));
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

/// Writes a rendered preview as PNG, atomically; returns the bytes written.
pub fn write_png(image: &crate::mesh::render::Image, path: &Path) -> Result<u64> {
    let mut buf = Vec::new();
    let encoder = image::codecs::png::PngEncoder::new(&mut buf);
    image::ImageEncoder::write_image(
        encoder,
        &image.rgb,
        image.width as u32,
        image.height as u32,
        image::ExtendedColorType::Rgb8,
    )
    .map_err(|e| IoError::io(path, std::io::Error::other(e.to_string())))?;
    write_atomic(path, |w| w.write_all(&buf))
}

#[cfg(test)]
mod test {
    use super::*;

    fn tetra() -> Mesh {
        Mesh {
            positions: vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(0.0, 0.0, 1.5)],
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        }
    }

    #[test]
    fn every_format_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let m = tetra();
        for (name, ascii) in [
            ("a.stl", false),
            ("b.stl", true),
            ("c.ply", false),
            ("d.obj", false),
        ] {
            let p = dir.path().join(name);
            let bytes = write_mesh(&m, &p, ascii).unwrap();
            assert_eq!(bytes, std::fs::metadata(&p).unwrap().len());
            let back = read_mesh(&p).unwrap();
            let c = back.check();
            assert!(c.ok, "{name}: {c:?}");
            assert!((c.volume - 0.25).abs() < 1e-7, "{name}");
        }
        let p = dir.path().join("e.3mf");
        write_mesh(&m, &p, false).unwrap();
        let f = std::fs::File::open(&p).unwrap();
        let mut z = zip::ZipArchive::new(f).unwrap();
        let mut model = String::new();
        z.by_name("3D/3dmodel.model")
            .unwrap()
            .read_to_string(&mut model)
            .unwrap();
        assert!(
            model.contains("unit=\"millimeter\"")
                && model.contains("<triangle v1=\"1\" v2=\"2\" v3=\"3\"/>")
        );
    }

    #[test]
    fn unknown_extension_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.xyz");
        assert!(matches!(
            write_mesh(&tetra(), &p, false),
            Err(IoError::UnknownFormat { .. })
        ));
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
