//! Writing a mesh file as the mesh comes, batch by batch ([`Batch`]), into a staged
//! file: the same bytes as [`super::mesh_format::encode_mesh_with`] writes from the whole
//! mesh, in memory that does not grow with the mesh.
//!
//! - Binary STL: the records as they come; the triangle count in the header is written last.
//! - ASCII STL: the facets as they come.
//! - OBJ: the `v` lines as they come; the `f` lines wait in a spool
//!   ([`StagedFile::spool_beside`]) and are copied after the last vertex.
//! - PLY: the header needs both counts, so vertices and faces wait in two spools.
//! - 3MF: the model's metadata (the design's measured porosity and size) comes before the
//!   vertices, so vertices and triangles wait in two spools, and the model is zipped last.

use std::io::{Seek, SeekFrom, Write};
use std::path::Path;

use super::atomic::{Staged, StagedFile};
use super::deflate::DeflateSegment;
use super::mesh_format::{MeshFormat, MeshMeta};
use super::{obj, ply, stl, threemf, IoError, Result};
use crate::extract::Batch;

/// A mesh file being written batch by batch: [`MeshWriter::push`] each batch, then
/// [`MeshWriter::finish`]. Dropped unfinished, it leaves nothing.
pub struct MeshWriter {
    path: std::path::PathBuf,
    kind: Kind,
    vertices: u64,
    triangles: u64,
}

enum Kind {
    StlBinary {
        file: StagedFile,
    },
    StlAscii {
        file: StagedFile,
    },
    Obj {
        file: StagedFile,
        faces: StagedFile,
    },
    Ply {
        file: StagedFile,
        vertices: StagedFile,
        faces: StagedFile,
    },
    /// The vertices and the rest of the model, compressed as they come.
    ThreeMf {
        file: StagedFile,
        vertices: DeflateSegment<StagedFile>,
        faces: DeflateSegment<StagedFile>,
    },
}

impl MeshWriter {
    /// Starts `path` in `format`.
    pub fn create(path: &Path, format: MeshFormat) -> Result<MeshWriter> {
        let io = |e| IoError::io(path, e);
        let mut file = StagedFile::create(path)?;
        let kind = match format {
            MeshFormat::StlBinary => {
                stl::stl_binary_header(0, &mut file).map_err(io)?;
                Kind::StlBinary { file }
            }
            MeshFormat::StlAscii => {
                file.write_all(stl::STL_ASCII_HEAD.as_bytes()).map_err(io)?;
                Kind::StlAscii { file }
            }
            MeshFormat::Obj => {
                file.write_all(obj::OBJ_HEAD.as_bytes()).map_err(io)?;
                Kind::Obj {
                    file,
                    faces: StagedFile::spool_beside(path)?,
                }
            }
            MeshFormat::Ply => Kind::Ply {
                file,
                vertices: StagedFile::spool_beside(path)?,
                faces: StagedFile::spool_beside(path)?,
            },
            MeshFormat::ThreeMf => {
                let mut faces = DeflateSegment::new(StagedFile::spool_beside(path)?);
                faces
                    .write_all(threemf::MODEL_MIDDLE.as_bytes())
                    .map_err(io)?;
                Kind::ThreeMf {
                    file,
                    vertices: DeflateSegment::new(StagedFile::spool_beside(path)?),
                    faces,
                }
            }
        };
        Ok(MeshWriter {
            path: path.to_path_buf(),
            kind,
            vertices: 0,
            triangles: 0,
        })
    }

    /// Writes a batch.
    pub fn push(&mut self, b: &Batch<'_>) -> Result<()> {
        let path = self.path.clone();
        let io = |e| IoError::io(&path, e);
        self.vertices += b.positions().len() as u64;
        self.triangles += b.triangles.len() as u64;
        if self.triangles > u32::MAX as u64 {
            return Err(IoError::Refused {
                file: path.clone(),
                message: "more than 2^32 triangles: lower the resolution".into(),
            });
        }
        match &mut self.kind {
            Kind::StlBinary { file } => {
                stl::stl_binary_records(&|i| b.position(i), b.triangles, file).map_err(io)?;
            }
            Kind::StlAscii { file } => {
                stl::stl_ascii_facets(&|i| b.position(i), b.triangles, file).map_err(io)?;
            }
            Kind::Obj { file, faces } => {
                obj::obj_vertices(b.positions(), file).map_err(io)?;
                obj::obj_faces(b.triangles, faces).map_err(io)?;
            }
            Kind::Ply {
                vertices, faces, ..
            } => {
                let mut buf = Vec::new();
                ply::ply_vertices(b.positions(), &mut buf);
                vertices.write_all(&buf).map_err(io)?;
                ply::ply_faces(b.triangles, &mut buf);
                faces.write_all(&buf).map_err(io)?;
            }
            Kind::ThreeMf {
                vertices, faces, ..
            } => {
                threemf::vertex_xml(b.positions(), vertices).map_err(io)?;
                threemf::triangle_xml(b.triangles, faces).map_err(io)?;
            }
        }
        Ok(())
    }

    /// Completes the file (counts, spooled parts, the zip's directory, `meta` where the
    /// format keeps it) and flushes it.
    pub fn finish(self, meta: &MeshMeta) -> Result<Staged> {
        let path = self.path;
        let io = |e| IoError::io(&path, e);
        let file = match self.kind {
            Kind::StlBinary { mut file } => {
                file.seek(SeekFrom::Start(80)).map_err(io)?;
                file.write_all(&(self.triangles as u32).to_le_bytes())
                    .map_err(io)?;
                file.seek(SeekFrom::End(0)).map_err(io)?;
                file
            }
            Kind::StlAscii { mut file } => {
                file.write_all(stl::STL_ASCII_TAIL.as_bytes()).map_err(io)?;
                file
            }
            Kind::Obj { mut file, faces } => {
                faces.copy_into(&mut file)?;
                file
            }
            Kind::Ply {
                mut file,
                vertices,
                faces,
            } => {
                ply::ply_header(self.vertices as usize, self.triangles as usize, &mut file)
                    .map_err(io)?;
                vertices.copy_into(&mut file)?;
                faces.copy_into(&mut file)?;
                file
            }
            Kind::ThreeMf {
                file,
                vertices,
                mut faces,
            } => {
                faces
                    .write_all(threemf::MODEL_TAIL.as_bytes())
                    .map_err(io)?;
                let (vertices, v) = vertices.finish().map_err(io)?;
                let (faces, t) = faces.finish().map_err(io)?;
                let mut head = String::new();
                threemf::model_head(meta, &mut head);
                let mut package = threemf::open_package(file).map_err(io)?;
                let (mut entry, _) = threemf::start_model(&mut package).map_err(io)?;
                let h = threemf::segment(&mut entry, head.as_bytes()).map_err(io)?;
                vertices.copy_into(&mut entry)?;
                faces.copy_into(&mut entry)?;
                threemf::end_entry(entry, &h.then(&v).then(&t)).map_err(io)?;
                package.finish().map_err(|e| io(threemf::to_io(e)))?
            }
        };
        file.finish()
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::extract::{extract_batches, ExtractError, FnField};
    use crate::io::mesh_format::encode_mesh_with;
    use crate::mesh::Mesh;
    use glam::DVec3;

    #[test]
    fn streamed_files_are_the_same_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let cells = [33, 10, 12];
        let field = FnField {
            cells,
            f: |u: f64, v: f64, w: f64| {
                let t = std::f64::consts::TAU * 2.0;
                (t * u).sin() * (t * v).cos()
                    + (t * v).sin() * (t * w).cos()
                    + (t * w).sin() * (t * u).cos()
                    - 0.2
            },
        };
        let map = |p: DVec3| DVec3::new(3.0 * p.x, p.y + 0.1 * p.x * p.x, p.z - 0.3);
        let meta = MeshMeta {
            name: "part <1> & co".into(),
            description: "a \"test\"".into(),
        };
        let formats = [
            ("a.stl", MeshFormat::StlBinary),
            ("b.stl", MeshFormat::StlAscii),
            ("c.ply", MeshFormat::Ply),
            ("d.obj", MeshFormat::Obj),
            ("e.3mf", MeshFormat::ThreeMf),
        ];
        let mut writers: Vec<MeshWriter> = formats
            .iter()
            .map(|(n, f)| MeshWriter::create(&dir.path().join(n), *f).unwrap())
            .collect();
        let mut mesh = Mesh::default();
        let mut batches = 0;
        extract_batches(
            &field,
            cells,
            &[(1.0, 0.0)],
            &mut |b: Batch<'_>| -> std::result::Result<(), ExtractError> {
                let p: Vec<DVec3> = b.window.iter().map(|&q| map(q)).collect();
                let mb = b.with(&p, b.triangles);
                for w in writers.iter_mut() {
                    w.push(&mb).unwrap();
                }
                mesh.push_batch(&mb);
                batches += 1;
                Ok(())
            },
        )
        .unwrap();
        assert!(batches > 2 && mesh.triangles.len() > 1000);
        let staged: Vec<Staged> = writers
            .into_iter()
            .map(|w| w.finish(&meta).unwrap())
            .collect();
        for ((name, format), s) in formats.iter().zip(staged) {
            let mut whole = Vec::new();
            encode_mesh_with(&mesh, *format, &meta, &mut whole).unwrap();
            assert_eq!(s.len(), whole.len() as u64, "{name}");
            s.commit().unwrap();
            let streamed = std::fs::read(dir.path().join(name)).unwrap();
            assert!(streamed == whole, "{name}: the streamed file differs");
        }
        // The spools are gone: only the five files are left.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 5);
    }
}
