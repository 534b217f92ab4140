//! The G+Smo XML reader: never panics; what parses writes back to XML that parses to the same XML.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use porospline::io::gismo;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let p = Path::new("fuzz.xml");
    if let Ok(tbss) = gismo::parse(p, text) {
        let once = gismo::to_xml(&tbss);
        let again = gismo::parse(p, &once).expect("written XML parses");
        assert_eq!(
            once,
            gismo::to_xml(&again),
            "the XML changed on a round trip"
        );
    }
});
