//! The expression parser (thresholds, TDF functions, region conditions): never panics; what
//! parses evaluates to the same bits when parsed again from its text.
#![no_main]

use libfuzzer_sys::fuzz_target;
use porospline::expr::{Condition, Expr};
use porospline::tdf::Threshold;

const POINTS: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [0.25, 0.5, 0.75],
    [1.0, 1.0, 1.0],
    [0.1, 0.9, 0.3],
];

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if text.len() > 4096 {
        return;
    }
    let vars = ["u", "v", "w"];
    if let Ok(e) = Expr::parse(text, &vars) {
        let again = Expr::parse(e.text(), &vars).expect("an expression's text parses");
        for p in POINTS {
            assert_eq!(e.eval(&p).to_bits(), again.eval(&p).to_bits());
        }
    }
    if let Ok(c) = Condition::parse(text, &vars) {
        for p in POINTS {
            let _ = c.eval(&p);
        }
    }
    if let Ok(t) = Threshold::parse(text) {
        for p in POINTS {
            let _ = t.at(p[0], p[1], p[2]);
        }
    }
});
