//! 3MF (3D Manufacturing Format): a zip of the model XML, units millimetres; writer and reader.

use std::io::Write;
use std::path::Path;

use glam::DVec3;

use super::deflate::{DeflateSegment, Summary, END};
use super::mesh_format::MeshMeta;
use super::ordered::TEXT_CHUNK;
use super::{IoError, Result, MAX_MESH_BYTES};
use crate::mesh::Mesh;

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

pub(super) fn write_3mf(mesh: &Mesh, meta: &MeshMeta, w: &mut dyn Write) -> std::io::Result<()> {
    // The XML goes straight into the deflater and the package straight onto `w`: the pool
    // encodes and compresses while this thread writes, and neither the model nor the package
    // is ever held whole.
    let mut head = String::new();
    model_head(meta, &mut head);
    let mut package = open_package(w)?;
    let (mut entry, _) = start_model(&mut package)?;
    let h = segment(&mut entry, head.as_bytes())?;
    let mut vertices = DeflateSegment::new(&mut entry);
    vertex_xml(&mesh.positions, &mut vertices)?;
    let (_, v) = vertices.finish()?;
    let mut triangles = DeflateSegment::new(&mut entry);
    triangles.write_all(MODEL_MIDDLE.as_bytes())?;
    triangle_xml(&mesh.triangles, &mut triangles)?;
    triangles.write_all(MODEL_TAIL.as_bytes())?;
    let (_, t) = triangles.finish()?;
    end_entry(entry, &h.then(&v).then(&t))?;
    package.finish().map_err(to_io)?;
    Ok(())
}

pub(super) fn to_io(e: rawzip::Error) -> std::io::Error {
    std::io::Error::other(e)
}

/// Starts a 3MF package on `w` with its content types and relationships. The entries are
/// written as a stream (sizes and checksums in data descriptors), so `w` needs no seeking.
pub(super) fn open_package<W: Write>(w: W) -> std::io::Result<rawzip::ZipArchiveWriter<W>> {
    let content_types = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<Types xmlns=\"http://schemas.openxmlformats.org/package/2006/content-types\"><Default Extension=\"rels\" ContentType=\"application/vnd.openxmlformats-package.relationships+xml\"/><Default Extension=\"model\" ContentType=\"application/vnd.ms-package.3dmanufacturing-3dmodel+xml\"/></Types>\n";
    let rels = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<Relationships xmlns=\"http://schemas.openxmlformats.org/package/2006/relationships\"><Relationship Target=\"/3D/3dmodel.model\" Id=\"rel0\" Type=\"http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel\"/></Relationships>\n";
    let mut package = rawzip::ZipArchiveWriter::new(w);
    for (name, text) in [
        ("[Content_Types].xml", content_types),
        ("_rels/.rels", rels),
    ] {
        let (mut entry, _) = deflated_entry(&mut package, name)?;
        let s = segment(&mut entry, text.as_bytes())?;
        end_entry(entry, &s)?;
    }
    Ok(package)
}

fn deflated_entry<'a, W: Write>(
    package: &'a mut rawzip::ZipArchiveWriter<W>,
    name: &str,
) -> std::io::Result<(rawzip::ZipEntryWriter<'a, W>, rawzip::ZipDataWriterConfig)> {
    package
        .new_file(name)
        .compression_method(rawzip::CompressionMethod::DEFLATE)
        .start()
        .map_err(to_io)
}

/// Starts the model part; its segments follow, then [`end_entry`].
pub(super) fn start_model<W: Write>(
    package: &mut rawzip::ZipArchiveWriter<W>,
) -> std::io::Result<(rawzip::ZipEntryWriter<'_, W>, rawzip::ZipDataWriterConfig)> {
    deflated_entry(package, "3D/3dmodel.model")
}

/// `text` compressed onto `out` as one segment.
pub(super) fn segment(out: &mut dyn Write, text: &[u8]) -> std::io::Result<Summary> {
    let mut segment = DeflateSegment::new(out);
    segment.write_all(text)?;
    Ok(segment.finish()?.1)
}

/// Closes an entry's deflate stream, whose segments compressed `all`.
pub(super) fn end_entry<W: Write>(
    mut entry: rawzip::ZipEntryWriter<'_, W>,
    all: &Summary,
) -> std::io::Result<()> {
    entry.write_all(&END)?;
    entry
        .finish(rawzip::DataDescriptorOutput::new(all.crc(), all.len()))
        .map_err(to_io)?;
    Ok(())
}

/// The model XML up to its first vertex.
pub(super) fn model_head(meta: &MeshMeta, model: &mut String) {
    use std::fmt::Write as _;
    model.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<model unit=\"millimeter\" xml:lang=\"en-US\" xmlns=\"http://schemas.microsoft.com/3dmanufacturing/core/2015/02\">\n");
    for (k, v) in [
        ("Title", meta.name.as_str()),
        ("Description", meta.description.as_str()),
        (
            "Application",
            concat!("porospline ", env!("CARGO_PKG_VERSION")),
        ),
    ] {
        if !v.is_empty() {
            let _ = writeln!(model, " <metadata name=\"{k}\">{}</metadata>", escape(v));
        }
    }
    let _ =
        write!(
        model,
        " <resources>\n  <object id=\"1\" name=\"{}\" type=\"model\">\n   <mesh>\n    <vertices>\n",
        escape(if meta.name.is_empty() { "scaffold" } else { &meta.name })
    );
}

/// Between the vertices and the triangles.
pub(super) const MODEL_MIDDLE: &str = "    </vertices>\n    <triangles>\n";
/// After the triangles.
pub(super) const MODEL_TAIL: &str = "    </triangles>\n   </mesh>\n  </object>\n </resources>\n <build>\n  <item objectid=\"1\"/>\n </build>\n</model>\n";

/// `<vertex>` elements, encoded in parallel and written in order.
pub(super) fn vertex_xml(positions: &[DVec3], w: &mut dyn Write) -> std::io::Result<()> {
    let encode = |c: &[DVec3], b: &mut Vec<u8>| {
        for p in c {
            // Writing to a Vec cannot fail.
            let _ = writeln!(
                b,
                "     <vertex x=\"{}\" y=\"{}\" z=\"{}\"/>",
                p.x as f32, p.y as f32, p.z as f32
            );
        }
    };
    super::ordered::encode_in_order(positions, TEXT_CHUNK, &encode, w)
}

/// `<triangle>` elements, encoded in parallel and written in order.
pub(super) fn triangle_xml(triangles: &[[u32; 3]], w: &mut dyn Write) -> std::io::Result<()> {
    let encode = |c: &[[u32; 3]], b: &mut Vec<u8>| {
        for t in c {
            let _ = writeln!(
                b,
                "     <triangle v1=\"{}\" v2=\"{}\" v3=\"{}\"/>",
                t[0], t[1], t[2]
            );
        }
    };
    super::ordered::encode_in_order(triangles, TEXT_CHUNK, &encode, w)
}

/// The text of the package's first `.model` part (at most [`MAX_MESH_BYTES`] + 1 bytes),
/// stored or deflated, its checksum verified; or the field and message of what is wrong.
pub(super) fn model_text(bytes: &[u8]) -> std::result::Result<String, (String, String)> {
    use std::io::Read;
    let not_zip = |e: rawzip::Error| ("3MF".to_string(), format!("not a 3MF (zip) package: {e}"));
    let zip = rawzip::ZipArchive::from_slice(bytes).map_err(not_zip)?;
    let mut entries = zip.entries();
    let (name, method, wayfinder) = loop {
        let Some(e) = entries.next_entry().map_err(not_zip)? else {
            return Err(("3MF".into(), "no 3D/*.model part in the package".into()));
        };
        let name = String::from_utf8_lossy(e.file_path().as_bytes()).into_owned();
        if name.to_ascii_lowercase().ends_with(".model") {
            break (name, e.compression_method(), e.wayfinder());
        }
    };
    let part = zip
        .get_entry(wayfinder)
        .map_err(|e| (name.clone(), e.to_string()))?;
    let limit = MAX_MESH_BYTES + 1;
    let mut raw = Vec::new();
    let read = match method {
        rawzip::CompressionMethod::STORE => part
            .verifying_reader(part.data())
            .take(limit)
            .read_to_end(&mut raw),
        rawzip::CompressionMethod::DEFLATE => part
            .verifying_reader(flate2::bufread::DeflateDecoder::new(part.data()))
            .take(limit)
            .read_to_end(&mut raw),
        m => {
            return Err((
                name,
                format!(
                "compressed by method {} ({}), which porospline does not read: store or deflate it",
                m.as_u16(),
                m.name().unwrap_or("unknown")
            ),
            ))
        }
    };
    read.map_err(|e| (name.clone(), format!("cannot be read: {e}")))?;
    String::from_utf8(raw).map_err(|e| (name, format!("not UTF-8 XML: {e}")))
}

/// Millimetres per unit of a 3MF model's `unit` attribute.
fn unit_in_mm(unit: &str) -> Option<f64> {
    Some(match unit {
        "micron" => 1e-3,
        "millimeter" => 1.0,
        "centimeter" => 10.0,
        "inch" => 25.4,
        "foot" => 304.8,
        "meter" => 1000.0,
        _ => return None,
    })
}

/// Reads the meshes of a 3MF file, in millimetres (the model's `unit` honoured): every `<object>`'s `<mesh>` that a `<build>` `<item>` places,
/// with the item's transform applied (all objects when there is no build section). Components
/// (objects made of other objects) are refused.
pub(super) fn read_3mf(path: &Path, bytes: &[u8]) -> Result<Mesh> {
    let bad = |field: &str, m: String| IoError::parse(path, 0, field, m);
    let text = model_text(bytes).map_err(|(field, m)| bad(&field, m))?;
    if text.len() as u64 > MAX_MESH_BYTES {
        return Err(IoError::Refused {
            file: path.to_path_buf(),
            message: format!("the model part is larger than {MAX_MESH_BYTES} bytes"),
        });
    }
    let line_of = |pos: usize| 1 + text[..pos].bytes().filter(|&b| b == b'\n').count();
    let doc = roxmltree::Document::parse(&text).map_err(|source| IoError::Xml {
        file: path.to_path_buf(),
        line: source.pos().row as usize,
        source,
    })?;
    let perr = |node: roxmltree::Node, field: &str, m: String| {
        IoError::parse(path, line_of(node.range().start), field, m)
    };
    // The model's unit (millimetres when it says none): coordinates are read in millimetres.
    let model = doc.root_element();
    let unit = match model.attribute("unit") {
        None => 1.0,
        Some(u) => unit_in_mm(u).ok_or_else(|| {
            perr(
                model,
                "unit",
                format!(
                    "'{u}' is not a 3MF unit (micron, millimeter, centimeter, inch, foot, meter)"
                ),
            )
        })?,
    };
    let mut objects = std::collections::HashMap::new();
    for obj in doc.descendants().filter(|n| n.has_tag_name("object")) {
        let id = obj.attribute("id").unwrap_or("").to_string();
        if obj.descendants().any(|n| n.has_tag_name("components")) {
            return Err(perr(
                obj,
                "object",
                format!("object {id} is made of components, which porospline does not read"),
            ));
        }
        if let Some(mesh) = obj.children().find(|n| n.has_tag_name("mesh")) {
            objects.insert(id, mesh);
        }
    }
    let mut placed = Vec::new();
    let items: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("item"))
        .collect();
    if items.is_empty() {
        let mut all: Vec<_> = objects.iter().collect();
        all.sort_by_key(|(_, m)| m.range().start);
        placed.extend(all.into_iter().map(|(_, &m)| (m, None)));
    }
    for item in items {
        let id = item.attribute("objectid").unwrap_or("");
        let mesh = *objects.get(id).ok_or_else(|| {
            perr(
                item,
                "item",
                format!("objectid '{id}' names no mesh object"),
            )
        })?;
        let transform = match item.attribute("transform") {
            None => None,
            Some(t) => {
                let m: Vec<f64> = t
                    .split_whitespace()
                    .map(|x| x.parse::<f64>().ok().filter(|x| x.is_finite()))
                    .collect::<Option<_>>()
                    .filter(|m: &Vec<f64>| m.len() == 12)
                    .ok_or_else(|| {
                        perr(item, "transform", format!("'{t}' is not 12 finite numbers"))
                    })?;
                Some(m)
            }
        };
        placed.push((mesh, transform));
    }
    let mut out = Mesh::default();
    for (mesh, transform) in placed {
        let base = out.positions.len();
        for v in mesh.descendants().filter(|n| n.has_tag_name("vertex")) {
            let mut c = [0.0; 3];
            for (o, a) in c.iter_mut().zip(["x", "y", "z"]) {
                *o = v
                    .attribute(a)
                    .and_then(|x| x.parse::<f64>().ok())
                    .filter(|&x| super::mesh_format::sane(x))
                    .ok_or_else(|| {
                        perr(
                            v,
                            "vertex",
                            format!("{a} is not a finite number of at most 1e30"),
                        )
                    })?;
            }
            let p = unit
                * match &transform {
                    None => DVec3::from_array(c),
                    Some(m) => DVec3::new(
                        c[0] * m[0] + c[1] * m[3] + c[2] * m[6] + m[9],
                        c[0] * m[1] + c[1] * m[4] + c[2] * m[7] + m[10],
                        c[0] * m[2] + c[1] * m[5] + c[2] * m[8] + m[11],
                    ),
                };
            if !p.to_array().into_iter().all(super::mesh_format::sane) {
                return Err(perr(
                    v,
                    "vertex",
                    "the item's transform takes it past 1e30".into(),
                ));
            }
            out.positions.push(p);
        }
        let n = out.positions.len() - base;
        for t in mesh.descendants().filter(|n| n.has_tag_name("triangle")) {
            let mut idx = [0u32; 3];
            for (o, a) in idx.iter_mut().zip(["v1", "v2", "v3"]) {
                let i = t
                    .attribute(a)
                    .and_then(|x| x.parse::<usize>().ok())
                    .filter(|&i| i < n)
                    .ok_or_else(|| {
                        perr(
                            t,
                            "triangle",
                            format!("{a} is not a vertex index below {n}"),
                        )
                    })?;
                *o = (base + i) as u32;
            }
            out.triangles.push(idx);
        }
    }
    if out.positions.len() > u32::MAX as usize {
        return Err(IoError::Refused {
            file: path.to_path_buf(),
            message: "more than 2^32 vertices".into(),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod test {
    use super::*;

    /// A package with one model part of `text`, by `method`.
    fn package(text: &[u8], method: rawzip::CompressionMethod) -> Vec<u8> {
        let mut out = Vec::new();
        let mut zip = rawzip::ZipArchiveWriter::new(&mut out);
        let (mut entry, config) = zip
            .new_file("3D/3dmodel.model")
            .compression_method(method)
            .start()
            .unwrap();
        let mut writer = config.wrap(&mut entry);
        writer.write_all(text).unwrap();
        let (_, descriptor) = writer.finish().unwrap();
        entry.finish(descriptor).unwrap();
        zip.finish().unwrap();
        out
    }

    #[test]
    fn the_models_unit_is_read_in_millimetres() {
        // One triangle with a corner at (1, 2, 3) in the model's unit.
        let model = |unit: &str| {
            let text = format!(
                "<model {unit}><resources><object id=\"1\"><mesh><vertices><vertex x=\"1\" y=\"2\" z=\"3\"/><vertex x=\"0\" y=\"0\" z=\"0\"/><vertex x=\"1\" y=\"0\" z=\"0\"/></vertices><triangles><triangle v1=\"0\" v2=\"1\" v3=\"2\"/></triangles></mesh></object></resources><build><item objectid=\"1\"/></build></model>"
            );
            let bytes = package(text.as_bytes(), rawzip::CompressionMethod::STORE);
            read_3mf(Path::new("a.3mf"), &bytes)
        };
        for (unit, mm) in [
            ("", 1.0),
            ("unit=\"millimeter\"", 1.0),
            ("unit=\"micron\"", 1e-3),
            ("unit=\"centimeter\"", 10.0),
            ("unit=\"inch\"", 25.4),
            ("unit=\"foot\"", 304.8),
            ("unit=\"meter\"", 1000.0),
        ] {
            let m = model(unit).unwrap();
            assert_eq!(m.positions[0], DVec3::new(1.0, 2.0, 3.0) * mm, "{unit}");
        }
        let e = model("unit=\"furlong\"").unwrap_err().to_string();
        assert!(
            e.contains("a.3mf") && e.contains("unit") && e.contains("furlong"),
            "{e}"
        );
    }

    #[test]
    fn stored_parts_are_read_and_bad_ones_named() {
        let text = b"<model>stored</model>";
        let stored = package(text, rawzip::CompressionMethod::STORE);
        assert_eq!(model_text(&stored).unwrap().as_bytes(), text);
        // A flipped byte fails the checksum.
        let at = stored.windows(text.len()).position(|w| w == text).unwrap();
        let mut bad = stored.clone();
        bad[at + 3] ^= 1;
        let (field, m) = model_text(&bad).unwrap_err();
        assert!(
            field == "3D/3dmodel.model" && m.contains("cannot be read"),
            "{m}"
        );
        // Another method is named.
        let bzip = package(text, rawzip::CompressionMethod::new(12));
        let (_, m) = model_text(&bzip).unwrap_err();
        assert!(
            m.contains("method 12") && m.contains("store or deflate"),
            "{m}"
        );
        let (field, _) = model_text(b"PK not a zip").unwrap_err();
        assert_eq!(field, "3MF");
    }

    #[test]
    fn written_packages_inflate_with_their_checksums() {
        let mesh = Mesh {
            positions: (0..40_000)
                .map(|i| DVec3::new(i as f64 * 0.25, (i % 7) as f64, -(i as f64)))
                .collect(),
            triangles: (0..70_000u32)
                .map(|i| [i % 40_000, (i * 7 + 1) % 40_000, (i * 13 + 2) % 40_000])
                .collect(),
        };
        let meta = MeshMeta {
            name: "a & b".into(),
            description: "d".into(),
        };
        let mut bytes = Vec::new();
        write_3mf(&mesh, &meta, &mut bytes).unwrap();
        // The whole model, as one pass writes it.
        let mut want = String::new();
        model_head(&meta, &mut want);
        let mut body = Vec::new();
        vertex_xml(&mesh.positions, &mut body).unwrap();
        body.extend_from_slice(MODEL_MIDDLE.as_bytes());
        triangle_xml(&mesh.triangles, &mut body).unwrap();
        body.extend_from_slice(MODEL_TAIL.as_bytes());
        want.push_str(std::str::from_utf8(&body).unwrap());
        assert!(model_text(&bytes).unwrap() == want);
        // Every part: its name, and its data against the size and CRC-32 in the directory.
        let zip = rawzip::ZipArchive::from_slice(&bytes).unwrap();
        let mut entries = zip.entries();
        let mut names = Vec::new();
        while let Some(e) = entries.next_entry().unwrap() {
            names.push(String::from_utf8_lossy(e.file_path().as_bytes()).into_owned());
            let part = zip.get_entry(e.wayfinder()).unwrap();
            let mut out = Vec::new();
            std::io::Read::read_to_end(
                &mut part.verifying_reader(flate2::bufread::DeflateDecoder::new(part.data())),
                &mut out,
            )
            .unwrap();
        }
        assert_eq!(
            names,
            ["[Content_Types].xml", "_rels/.rels", "3D/3dmodel.model"]
        );
    }
}
