//! 3MF (3D Manufacturing Format): a zip of the model XML, units millimetres.

use std::io::Write;

use crate::mesh::Mesh;

pub(super) fn write_3mf(mesh: &Mesh, w: &mut dyn Write) -> std::io::Result<()> {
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
    let to_io = |e: zip::result::ZipError| std::io::Error::other(e);
    zip.start_file("[Content_Types].xml", opts).map_err(to_io)?;
    zip.write_all(content_types.as_bytes())?;
    zip.start_file("_rels/.rels", opts).map_err(to_io)?;
    zip.write_all(rels.as_bytes())?;
    zip.start_file("3D/3dmodel.model", opts).map_err(to_io)?;
    zip.write_all(model.as_bytes())?;
    let cursor = zip.finish().map_err(to_io)?;
    w.write_all(cursor.get_ref())
}
