//! Tells the tests whether the shared designs (`../shared/data` beside the repository, three
//! folders up from this crate) are present, so the tests that need them are listed as ignored,
//! with the reason, when they are not.

fn main() {
    println!("cargo::rustc-check-cfg=cfg(shared_data)");
    let dir = std::path::Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default())
        .join("../../../shared/data");
    println!("cargo::rerun-if-changed={}", dir.display());
    if dir.join("balljoint.tdf").exists() && dir.join("tooth.tdf").exists() {
        println!("cargo::rustc-cfg=shared_data");
    }
}
