//! Bad input never panics: random edits of valid files go through every reader, which must
//! return Ok or a typed error.

use std::path::Path;

use proptest::prelude::*;

use porospline::io::mesh_format::{read_mesh, write_mesh};
use porospline::io::tdf_file::TdfFile;

fn small_tdf() -> String {
    let tbss = porospline::tbss::builtin("bent-beam").unwrap();
    let b = porospline::bspline::KnotVector::clamped_uniform(2, 3).unwrap();
    let tdf =
        porospline::bspline::BSplineVolume::new([b.clone(), b.clone(), b], vec![0.25; 27]).unwrap();
    // A graded sheet: the thickness block after the TBSS is fuzzed too.
    let thickness = tdf.map_control(|c| 0.2 + c);
    TdfFile {
        tpms_code: 1,
        structure_code: 2,
        periods: [1.0, 2.0, 3.0],
        tdf,
        tbss,
        table1_conventions: true,
        sheet_thickness: None,
        thickness_field: Some(thickness),
    }
    .to_text()
}

fn mutate(bytes: &[u8], edits: &[(usize, u8)], cut: usize) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for &(at, v) in edits {
        if !b.is_empty() {
            let i = at % b.len();
            b[i] = v;
        }
    }
    let keep = b.len() - cut % (b.len() + 1);
    b.truncate(keep);
    b
}

fn mesh_bytes() -> Vec<(String, Vec<u8>)> {
    let dir = tempfile::tempdir().unwrap();
    let mut out = porospline::extract::ExtractBuffer::default();
    porospline::extract::extract(
        &porospline::extract::FnField {
            cells: [2, 2, 2],
            f: |u, _, _| 0.5 - u,
        },
        [2, 2, 2],
        &[(1.0, 0.0)],
        &|_, _| {},
        &mut out,
    )
    .unwrap();
    let m = porospline::mesh::Mesh::from(out);
    let mut out = Vec::new();
    for (name, ascii) in [
        ("m.stl", false),
        ("a.stl", true),
        ("m.ply", false),
        ("m.obj", false),
    ] {
        let p = dir.path().join(name);
        write_mesh(&m, &p, ascii).unwrap();
        out.push((name.to_string(), std::fs::read(&p).unwrap()));
    }
    let ascii_ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
    out.push(("b.ply".into(), ascii_ply.as_bytes().to_vec()));
    out
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, .. ProptestConfig::default() })]

    #[test]
    fn tdf_reader_never_panics(edits in proptest::collection::vec((any::<usize>(), prop::sample::select(b" \n#.-e0123456789nax".to_vec())), 0..6), cut in any::<usize>()) {
        let text = small_tdf();
        let bytes = mutate(text.as_bytes(), &edits, cut % 64);
        let s = String::from_utf8_lossy(&bytes);
        let _ = TdfFile::parse(Path::new("fuzz.tdf"), &s);
    }

    #[test]
    fn gismo_reader_never_panics(edits in proptest::collection::vec((any::<usize>(), prop::sample::select(b" <>/\"=.-0123456789aex".to_vec())), 0..6), cut in any::<usize>()) {
        let xml = porospline::io::gismo::to_xml(&porospline::tbss::builtin("bent-beam").unwrap());
        let bytes = mutate(xml.as_bytes(), &edits, cut % 200);
        let _ = porospline::io::gismo::parse(Path::new("fuzz.xml"), &String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn mesh_readers_never_panic(which in 0usize..5, edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..8), cut in any::<usize>()) {
        let files = mesh_bytes();
        let (name, bytes) = &files[which];
        let bytes = mutate(bytes, &edits, cut % 300);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(name);
        std::fs::write(&p, &bytes).unwrap();
        if let Ok(m) = read_mesh(&p) {
            let _ = m.check();
        }
    }
}

#[test]
fn malformed_ply_headers_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    for (i, text) in [
        "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty\nend_header\n\0\0\0\0",
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty\nend_header\n0 0 0\n",
        "ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n255 1 2\n",
        "ply\nformat binary_middle_endian 1.0\nend_header\n",
        "ply\nformat ascii 1.0\nelement vertex 99999999999\nend_header\n",
    ]
    .iter()
    .enumerate()
    {
        let p = dir.path().join(format!("{i}.ply"));
        std::fs::write(&p, text).unwrap();
        let e = read_mesh(&p).expect_err(text);
        // Each error names the file.
        assert!(e.to_string().contains(&format!("{i}.ply")), "{e}");
    }
}
