//! The design-file (TOML) reader: never panics; what parses writes back to TOML that parses to
//! the same TOML.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use porospline::io::design_file::DesignSpec;
use porospline::job::effective;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let p = Path::new("fuzz.toml");
    if let Ok(spec) = DesignSpec::parse(p, text) {
        let once = spec.to_toml();
        let again = DesignSpec::parse(p, &once).expect("written TOML parses");
        assert_eq!(once, again.to_toml(), "the TOML changed on a round trip");
        let _ = effective(&spec).to_toml();
    }
});
