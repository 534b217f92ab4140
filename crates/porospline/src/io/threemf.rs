//! 3MF (3D Manufacturing Format): a zip of the model XML, units millimetres; writer and reader.

use std::io::Write;
use std::path::Path;

use glam::DVec3;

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
    // The XML goes straight into the zip entry: this thread deflates a batch while the
    // pool encodes the next, and the uncompressed model is never held whole.
    let mut head = String::new();
    model_head(meta, &mut head);
    let mut zip = open_package(std::io::Cursor::new(Vec::new()))?;
    zip.write_all(head.as_bytes())?;
    vertex_xml(&mesh.positions, &mut zip)?;
    zip.write_all(MODEL_MIDDLE.as_bytes())?;
    triangle_xml(&mesh.triangles, &mut zip)?;
    zip.write_all(MODEL_TAIL.as_bytes())?;
    let cursor = zip.finish().map_err(to_io)?;
    w.write_all(cursor.get_ref())
}

pub(super) fn to_io(e: zip::result::ZipError) -> std::io::Error {
    std::io::Error::other(e)
}

/// Starts a 3MF package on `w`: the content types and relationships, then the model part,
/// open for its XML.
pub(super) fn open_package<W: Write + std::io::Seek>(w: W) -> std::io::Result<zip::ZipWriter<W>> {
    let content_types = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<Types xmlns=\"http://schemas.openxmlformats.org/package/2006/content-types\"><Default Extension=\"rels\" ContentType=\"application/vnd.openxmlformats-package.relationships+xml\"/><Default Extension=\"model\" ContentType=\"application/vnd.ms-package.3dmanufacturing-3dmodel+xml\"/></Types>\n";
    let rels = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<Relationships xmlns=\"http://schemas.openxmlformats.org/package/2006/relationships\"><Relationship Target=\"/3D/3dmodel.model\" Id=\"rel0\" Type=\"http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel\"/></Relationships>\n";
    let mut zip = zip::ZipWriter::new(w);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        // Level 3: measured on the default scaffold (470k triangles), the write takes 0.29 s
        // against level 6's 0.72 s, for a file 6.6 % larger (5.47 MB against 5.13 MB).
        .compression_level(Some(3))
        // Models past 4 GiB (streamed, fine grids) need the zip64 extension.
        .large_file(true);
    zip.start_file("[Content_Types].xml", opts).map_err(to_io)?;
    zip.write_all(content_types.as_bytes())?;
    zip.start_file("_rels/.rels", opts).map_err(to_io)?;
    zip.write_all(rels.as_bytes())?;
    zip.start_file("3D/3dmodel.model", opts).map_err(to_io)?;
    Ok(zip)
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

/// Reads the meshes of a 3MF file: every `<object>`'s `<mesh>` that a `<build>` `<item>` places,
/// with the item's transform applied (all objects when there is no build section). Components
/// (objects made of other objects) are refused.
pub(super) fn read_3mf(path: &Path, bytes: &[u8]) -> Result<Mesh> {
    use std::io::Read;
    let bad = |field: &str, m: String| IoError::parse(path, 0, field, m);
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes))
        .map_err(|e| bad("3MF", format!("not a 3MF (zip) package: {e}")))?;
    let name = (0..zip.len())
        .filter_map(|i| {
            zip.name_for_index(i)
                .and_then(|n| n.ok())
                .map(|n| n.to_string())
        })
        .find(|n| n.to_ascii_lowercase().ends_with(".model"))
        .ok_or_else(|| bad("3MF", "no 3D/*.model part in the package".into()))?;
    let mut text = String::new();
    zip.by_name(&name)
        .map_err(|e| bad("3MF", e.to_string()))?
        .take(MAX_MESH_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| bad(&name, format!("not UTF-8 XML: {e}")))?;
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
            let p = match &transform {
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
