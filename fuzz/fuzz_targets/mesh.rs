//! The mesh readers (STL, PLY, OBJ, 3MF; the first byte picks one): never panic; what parses
//! writes back in the same format, and that file reads back to the same mesh.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use porospline::io::mesh_format::{decode_mesh, encode_mesh, MeshFormat};

fuzz_target!(|data: &[u8]| {
    let Some((&pick, bytes)) = data.split_first() else {
        return;
    };
    let format = [
        MeshFormat::StlBinary,
        MeshFormat::StlAscii,
        MeshFormat::Ply,
        MeshFormat::Obj,
        MeshFormat::ThreeMf,
    ][pick as usize % 5];
    let p = Path::new("fuzz.mesh");
    if let Ok(mesh) = decode_mesh(p, bytes, format) {
        let _ = mesh.check();
        // Written once, the coordinates are 32-bit floats; from then on a round trip is exact.
        let mut first = Vec::new();
        encode_mesh(&mesh, format, &mut first).expect("writes to memory");
        let once = decode_mesh(p, &first, format).expect("a written mesh reads back");
        let mut second = Vec::new();
        encode_mesh(&once, format, &mut second).expect("writes to memory");
        let twice = decode_mesh(p, &second, format).expect("a written mesh reads back");
        assert_eq!(once.triangles, twice.triangles);
        assert_eq!(once.positions, twice.positions);
    }
});
