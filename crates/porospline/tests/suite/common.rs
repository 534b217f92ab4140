//! Helpers shared by the end-to-end tests.

use std::path::PathBuf;

/// A file of the shared data folder (`../shared/data` beside the repository). The tests that
/// call this are compiled with `#[cfg_attr(not(shared_data), ignore = ...)]` (see build.rs),
/// so they are listed as ignored when the folder is absent; when they run, a missing file is
/// a failure, never a silent skip.
pub fn shared_file(name: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(name);
    assert!(
        p.exists(),
        "{} not found, though build.rs saw the shared data folder",
        p.display()
    );
    p
}

/// A small deterministic generator (xorshift64*), so Monte Carlo estimates are repeatable.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(2685821657736338717) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Whether the design's material holds the parameter point `p`, straight from the formulas
/// (psi, C and a graded sheet's t evaluated there; independent of the mesh and of the TDF
/// construction): pore psi >= C, rod psi <= C, sheet C - t <= psi <= C.
pub fn solid_at(d: &porospline::pipeline::Design, p: [f64; 3]) -> bool {
    use porospline::tpms::Structure;
    let [x, y, z] = d.periods.angles(p[0], p[1], p[2]);
    let psi = d.tpms.psi(x, y, z);
    let c = d.threshold.at(p[0], p[1], p[2]);
    match (d.structure, &d.sheet_thickness) {
        (Structure::Sheet { .. }, Some(t)) => psi <= c && psi >= c - t.at(p[0], p[1], p[2]),
        (s, _) => s.is_solid(psi - c),
    }
}
