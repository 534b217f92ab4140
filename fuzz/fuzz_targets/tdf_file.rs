//! The TDF reader: never panics; what parses writes back to text that parses to the same text.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use porospline::io::tdf_file::TdfFile;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let p = Path::new("fuzz.tdf");
    if let Ok(file) = TdfFile::parse(p, text) {
        let once = file.to_text();
        let again = TdfFile::parse(p, &once).expect("a written TDF file parses");
        assert_eq!(
            once,
            again.to_text(),
            "the TDF text changed on a round trip"
        );
        if let Ok(design) = file.to_design() {
            assert!(TdfFile::from_design(&design).is_some());
        }
    }
});
