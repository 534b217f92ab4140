//! Mesh files by extension: writers (binary and ASCII STL, binary PLY, OBJ, 3MF) and readers
//! (STL, PLY, OBJ, 3MF); each format is a file of its own.

use std::io::Write;
use std::path::Path;

use glam::DVec3;

use super::obj::{read_obj, write_obj};
use super::ply::{read_ply, write_ply};
use super::stl::{read_stl, write_stl_ascii, write_stl_binary};
use super::threemf::{read_3mf, write_3mf};
use super::{read_bounded, write_atomic, IoError, Result, MAX_MESH_BYTES};
use crate::mesh::Mesh;

/// The mesh formats porospline writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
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

impl MeshFormat {
    /// Whether the format holds coordinates as 32-bit floats, as these writers write them
    /// (STL, binary and ASCII, PLY, 3MF; OBJ holds every digit of an `f64`).
    pub fn coordinates_f32(self) -> bool {
        !matches!(self, MeshFormat::Obj)
    }

    /// About how many bytes a file of this format takes per triangle of a closed mesh (which
    /// has about half as many vertices as triangles); for estimates before writing.
    pub fn bytes_per_triangle(self) -> u64 {
        match self {
            MeshFormat::StlBinary => 50,
            MeshFormat::StlAscii => 260,
            MeshFormat::Ply => 20,
            MeshFormat::Obj => 45,
            // Compressed on disk, as it is written.
            MeshFormat::ThreeMf => 25,
        }
    }
}

/// What a mesh file says about its mesh, where the format has room for it (3MF: the object's
/// name and the model's Title and Description metadata).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MeshMeta {
    /// The object's name.
    pub name: String,
    /// A one-line description of the design.
    pub description: String,
}

/// Writes `mesh` to `path` in the format of its extension, atomically; returns the bytes written.
pub fn write_mesh(mesh: &Mesh, path: &Path, ascii: bool) -> Result<u64> {
    let format = MeshFormat::from_path(path, ascii)?;
    write_atomic(path, |w| encode_mesh(mesh, format, w))
}

/// Writes `mesh` in `format` to `w`.
pub fn encode_mesh(mesh: &Mesh, format: MeshFormat, w: &mut dyn Write) -> std::io::Result<()> {
    encode_mesh_with(mesh, format, &MeshMeta::default(), w)
}

/// Writes `mesh` in `format` to `w`, with `meta` where the format keeps it.
pub fn encode_mesh_with(
    mesh: &Mesh,
    format: MeshFormat,
    meta: &MeshMeta,
    w: &mut dyn Write,
) -> std::io::Result<()> {
    match format {
        MeshFormat::StlBinary => write_stl_binary(mesh, w),
        MeshFormat::StlAscii => write_stl_ascii(mesh, w),
        MeshFormat::Ply => write_ply(mesh, w),
        MeshFormat::Obj => write_obj(mesh, w),
        MeshFormat::ThreeMf => write_3mf(mesh, meta, w),
    }
}

/// Reads a mesh from an STL (binary or ASCII), PLY (ASCII or binary little-endian), OBJ or 3MF
/// file of at most [`MAX_MESH_BYTES`]. STL vertices with identical coordinates are merged.
pub fn read_mesh(path: &Path) -> Result<Mesh> {
    let format = MeshFormat::from_path(path, false).map_err(|_| IoError::UnknownFormat {
        file: path.to_path_buf(),
        expected: ".stl, .ply, .obj or .3mf",
    })?;
    let bytes = read_bounded(path, MAX_MESH_BYTES)?;
    decode_mesh(path, &bytes, format)
}

/// Reads a mesh in `format` from `bytes` (STL: binary or ASCII, whichever `bytes` hold); `path`
/// names the file in errors.
pub fn decode_mesh(path: &Path, bytes: &[u8], format: MeshFormat) -> Result<Mesh> {
    match format {
        MeshFormat::StlBinary | MeshFormat::StlAscii => read_stl(path, bytes),
        MeshFormat::Ply => read_ply(path, bytes),
        MeshFormat::Obj => read_obj(path, bytes),
        MeshFormat::ThreeMf => read_3mf(path, bytes),
    }
}

/// The largest coordinate a mesh file may hold: mesh files store 32-bit floats (at most
/// 3.4e38), and a coordinate past this would be written back as infinity.
pub const MAX_MESH_COORDINATE: f64 = 1e30;

/// True when `x` is finite and at most [`MAX_MESH_COORDINATE`] in size.
pub(super) fn sane(x: f64) -> bool {
    x.is_finite() && x.abs() <= MAX_MESH_COORDINATE
}

/// Three finite coordinates from text tokens.
pub(super) fn parse_point(path: &Path, line: usize, field: &str, toks: &[&str]) -> Result<DVec3> {
    let mut c = [0.0; 3];
    for (o, t) in c.iter_mut().zip(toks) {
        *o = t.parse::<f64>().ok().filter(|&x| sane(x)).ok_or_else(|| {
            IoError::parse(
                path,
                line,
                field,
                format!("'{t}' is not a finite number of at most {MAX_MESH_COORDINATE:e}"),
            )
        })?;
    }
    Ok(DVec3::from_array(c))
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

    /// A mesh past the writers' chunks (16 Ki elements per task): vertices of many
    /// magnitudes, triangles over all of them.
    fn large() -> Mesh {
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let positions: Vec<DVec3> = (0..50_001)
            .map(|_| {
                let f = |r: u64| (r % 2_000_001) as f64 * 1e-3 - 1000.0 + (r % 7) as f64 * 1e-9;
                DVec3::new(f(next()), f(next()), f(next()))
            })
            .collect();
        let n = positions.len() as u64;
        let triangles = (0..80_003)
            .map(|_| [next() % n, next() % n, next() % n].map(|i| i as u32))
            .collect();
        Mesh {
            positions,
            triangles,
        }
    }

    #[test]
    fn binary_stls_are_read_by_their_records_as_slicers_read_them() {
        // A count of 0 (some exporters), padding after the last record, and a header that
        // begins "solid": the tetrahedron each time; cut inside a record: refused with sizes.
        let t = tetra();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.stl");
        write_mesh(&t, &path, false).unwrap();
        let good = std::fs::read(&path).unwrap();
        let mut zero = good.clone();
        zero[80..84].copy_from_slice(&0u32.to_le_bytes());
        let mut padded = good.clone();
        padded.extend_from_slice(&[0; 7]);
        let mut solid = good.clone();
        solid[..5].copy_from_slice(b"solid");
        for (name, bytes) in [("zero", zero), ("padded", padded), ("solid", solid)] {
            std::fs::write(&path, bytes).unwrap();
            let m = read_mesh(&path).unwrap();
            assert_eq!(m.triangles.len(), 4, "{name}");
            assert!(m.check().ok, "{name}");
        }
        std::fs::write(&path, &good[..good.len() - 20]).unwrap();
        let e = read_mesh(&path).unwrap_err().to_string();
        assert!(e.contains("cut short") && e.contains("284 bytes"), "{e}");
        // ASCII with a byte-order mark and capitals.
        let ascii = "\u{feff}SOLID t\nfacet normal 0 0 0\nouter loop\nvertex 0 0 0\nvertex 0 1 0\nvertex 1 0 0\nendloop\nendfacet\nendsolid\n";
        std::fs::write(&path, ascii).unwrap();
        assert_eq!(read_mesh(&path).unwrap().triangles.len(), 1);
    }

    #[test]
    fn ply_reads_by_property_names_in_either_byte_order() {
        // The tetrahedron in PLYs as scanners and other tools write them: ASCII with CRLF, the
        // normal before x, y, z and a colour after the face's list; binary big-endian with
        // doubles, int indices and a texture-coordinate list before the indices.
        let t = tetra();
        let dir = tempfile::tempdir().unwrap();
        let mut ascii = String::from("ply\r\nformat ascii 1.0\r\nelement vertex 4\r\nproperty float nx\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\nelement face 4\r\nproperty list uchar int vertex_indices\r\nproperty uchar red\r\nend_header\r\n");
        for p in &t.positions {
            ascii += &format!("9 {} {} {}\r\n", p.x, p.y, p.z);
        }
        for f in &t.triangles {
            ascii += &format!("3 {} {} {} 255\r\n", f[0], f[1], f[2]);
        }
        let mut big = b"ply\nformat binary_big_endian 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty double z\nelement face 4\nproperty list uchar float texcoord\nproperty list uchar int vertex_index\nend_header\n".to_vec();
        for p in &t.positions {
            for c in [p.x, p.y, p.z] {
                big.extend_from_slice(&c.to_be_bytes());
            }
        }
        for f in &t.triangles {
            big.push(6);
            for uv in [0.0f32, 0.0, 1.0, 0.0, 0.0, 1.0] {
                big.extend_from_slice(&uv.to_be_bytes());
            }
            big.push(3);
            for &i in f {
                big.extend_from_slice(&(i as i32).to_be_bytes());
            }
        }
        for (name, bytes) in [("ascii.ply", ascii.into_bytes()), ("big.ply", big)] {
            let path = dir.path().join(name);
            std::fs::write(&path, bytes).unwrap();
            let m = read_mesh(&path).unwrap();
            assert_eq!(m, t, "{name}");
        }
        // No z: refused, naming the element.
        let path = dir.path().join("noz.ply");
        std::fs::write(&path, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n").unwrap();
        let e = read_mesh(&path).unwrap_err().to_string();
        assert!(e.contains("noz.ply") && e.contains("x, y and z"), "{e}");
        // A line with a value too many is refused with its line.
        let path = dir.path().join("extra.ply");
        std::fs::write(&path, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0 7\n").unwrap();
        let e = read_mesh(&path).unwrap_err().to_string();
        assert!(
            e.contains("extra.ply:8") && e.contains("more values"),
            "{e}"
        );
    }

    #[test]
    fn obj_negative_indices_count_back_from_the_vertices_read_so_far() {
        // Two objects, each its vertices then its faces by negative index (as exporters write
        // groups), with quads and v/vt/vn slashes: two closed cubes side by side.
        let cube = |x0: f64| {
            let mut s = String::from("vt 0 0\nvn 0 0 1\n");
            for k in 0..8 {
                let (x, y, z) = (x0 + (k & 1) as f64, ((k >> 1) & 1) as f64, (k >> 2) as f64);
                s += &format!("v {x} {y} {z}\n");
            }
            // Corners 1..8 as -8..-1; each face counter-clockwise seen from outside.
            for f in [
                [1, 3, 4, 2],
                [5, 6, 8, 7],
                [1, 2, 6, 5],
                [3, 7, 8, 4],
                [1, 5, 7, 3],
                [2, 4, 8, 6],
            ] {
                let [a, b, c, d] = f.map(|i: i64| i - 9);
                s += &format!("f {a}/1/1 {b}//1 {c} {d}/1\n");
            }
            s
        };
        let text = cube(0.0) + &cube(3.0);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("two.obj");
        std::fs::write(&path, text).unwrap();
        let m = read_mesh(&path).unwrap();
        assert_eq!((m.positions.len(), m.triangles.len()), (16, 24));
        let c = m.check();
        assert!(c.ok && c.components == 2, "{c:?}");
        assert!((c.volume - 2.0).abs() < 1e-12, "{}", c.volume);
        // The second cube's faces use its own corners only.
        assert!(m.triangles[12..].iter().flatten().all(|&v| v >= 8));
    }

    #[test]
    fn every_format_writes_the_same_bytes_on_any_thread_count() {
        // The writers encode chunks on the pool and write them in order: one thread, three and
        // eight give the same bytes, and those of a plain loop for OBJ and PLY.
        let mesh = large();
        let mut obj = super::super::obj::OBJ_HEAD.as_bytes().to_vec();
        for p in &mesh.positions {
            writeln!(obj, "v {} {} {}", p.x, p.y, p.z).unwrap();
        }
        for t in &mesh.triangles {
            writeln!(obj, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1).unwrap();
        }
        let mut ply = Vec::new();
        super::super::ply::ply_header(mesh.positions.len(), mesh.triangles.len(), &mut ply)
            .unwrap();
        for p in &mesh.positions {
            for c in [p.x, p.y, p.z] {
                ply.extend_from_slice(&(c as f32).to_le_bytes());
            }
        }
        for t in &mesh.triangles {
            ply.push(3);
            for i in t {
                ply.extend_from_slice(&i.to_le_bytes());
            }
        }
        let formats = [
            MeshFormat::StlBinary,
            MeshFormat::Ply,
            MeshFormat::Obj,
            MeshFormat::ThreeMf,
        ];
        let encode = |threads: usize, format: MeshFormat| {
            let mut out = Vec::new();
            crate::on_threads(threads, || encode_mesh(&mesh, format, &mut out)).unwrap();
            out
        };
        for format in formats {
            let one = encode(1, format);
            for threads in [3, 8] {
                assert!(
                    encode(threads, format) == one,
                    "{format:?} on {threads} threads"
                );
            }
            match format {
                MeshFormat::Obj => assert!(one == obj, "OBJ against a plain loop"),
                MeshFormat::Ply => assert!(one == ply, "PLY against a plain loop"),
                _ => {}
            }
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
        let bytes = std::fs::read(&p).unwrap();
        let model = super::super::threemf::model_text(&bytes).unwrap();
        assert!(
            model.contains("unit=\"millimeter\"")
                && model.contains("<triangle v1=\"1\" v2=\"2\" v3=\"3\"/>")
        );
    }

    #[test]
    fn stl_merges_minus_zero_with_zero() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.stl");
        write_mesh(&tetra(), &p, true).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.contains("vertex 0e0 0e0 0e0"));
        std::fs::write(
            &p,
            text.replacen("vertex 0e0 0e0 0e0", "vertex -0e0 0e0 -0e0", 1),
        )
        .unwrap();
        let c = read_mesh(&p).unwrap().check();
        assert!(c.ok && c.vertices == 4, "{c:?}");
    }

    #[test]
    fn ply_refuses_nan_and_bad_indices() {
        let dir = tempfile::tempdir().unwrap();
        let head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
        for (body, field) in [
            ("0 0 0\n1 0 nan\n0 1 0\n3 0 1 2\n", "vertex 2"),
            ("0 0 0\n1 0 x\n0 1 0\n3 0 1 2\n", "vertex 2"),
            ("0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n", "face 1"),
            ("0 0 0\n1 0 0\n0 1 0\n3 0 1.5 2\n", "face 1"),
            ("0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", "face 1"),
        ] {
            let p = dir.path().join("b.ply");
            std::fs::write(&p, format!("{head}{body}")).unwrap();
            let e = read_mesh(&p).unwrap_err();
            assert_eq!(e.location().map(|l| l.2), Some(field), "{body}: {e}");
        }
        let p = dir.path().join("b.ply");
        std::fs::write(&p, format!("{head}0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")).unwrap();
        assert_eq!(read_mesh(&p).unwrap().triangles, [[0, 1, 2]]);
    }

    #[test]
    fn coordinates_past_32_bit_floats_are_refused() {
        // Found by the mesh fuzz target: 1e39 parsed as a finite f64 and was written back as
        // infinity.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("big.stl");
        std::fs::write(
            &p,
            "solid x\nouter loop\nvertex 0 0 0\nvertex 1e39 0 0\nvertex 0 1 0\nendloop\n",
        )
        .unwrap();
        let e = read_mesh(&p).unwrap_err();
        assert_eq!(e.location().map(|l| (l.1, l.2)), Some((4, "vertex")), "{e}");
        // Found next: a binary STL's 32-bit 7.3e31 was accepted, and refused once written as
        // ASCII. Both readers apply the same limit now.
        let mut bin = vec![0u8; 84];
        bin[80] = 1;
        let mut tri = vec![0u8; 50];
        tri[12..16].copy_from_slice(&7.3e31f32.to_le_bytes());
        bin.extend_from_slice(&tri);
        let p = dir.path().join("big_binary.stl");
        std::fs::write(&p, bin).unwrap();
        let e = read_mesh(&p).unwrap_err();
        assert_eq!(e.location().map(|l| l.2), Some("triangle 1"), "{e}");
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
