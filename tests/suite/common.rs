//! Helpers shared by the end-to-end tests.

use std::path::PathBuf;

/// The shared data folder (`../shared/data` beside the repository), if present.
pub fn shared_file(name: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data")
        .join(name);
    if p.exists() {
        Some(p)
    } else {
        eprintln!(
            "SKIPPED: {} not found (the shared data folder is absent)",
            p.display()
        );
        None
    }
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
