//! Lists of parameter points, one `u v w` a line (what `porospline tbss eval` reads): blank
//! lines and `#` comments are skipped, every value must lie in the parameter domain [0, 1].

use std::path::Path;

use super::{IoError, Result};

const NAMES: [&str; 3] = ["u", "v", "w"];

/// Parses line `line` (1-based) of `file`: `None` for a blank or comment line, else the point.
pub fn parse_uvw_line(file: &Path, line: usize, text: &str) -> Result<Option<[f64; 3]>> {
    let t = text.trim();
    if t.is_empty() || t.starts_with('#') {
        return Ok(None);
    }
    let toks: Vec<&str> = t.split_whitespace().collect();
    if toks.len() != 3 {
        return Err(IoError::parse(
            file,
            line,
            "u v w",
            format!("expected 3 numbers, found {}", toks.len()),
        ));
    }
    let mut p = [0.0; 3];
    for ((o, tok), name) in p.iter_mut().zip(&toks).zip(NAMES) {
        *o = match tok.parse::<f64>() {
            Ok(x) if x.is_finite() => x,
            _ => {
                return Err(IoError::parse(
                    file,
                    line,
                    name,
                    format!("'{tok}' is not a finite number"),
                ))
            }
        };
        if !(0.0..=1.0).contains(o) {
            return Err(IoError::parse(
                file,
                line,
                name,
                format!("{o} is outside the parameter domain [0, 1]"),
            ));
        }
    }
    Ok(Some(p))
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn lines_parse_or_name_the_field() {
        let f = Path::new("<stdin>");
        assert_eq!(parse_uvw_line(f, 1, " # c").unwrap(), None);
        assert_eq!(
            parse_uvw_line(f, 1, "0 0.5 1").unwrap(),
            Some([0.0, 0.5, 1.0])
        );
        for (text, field) in [
            ("0 1", "u v w"),
            ("0 x 1", "v"),
            ("0 0 1.5", "w"),
            ("nan 0 0", "u"),
        ] {
            let e = parse_uvw_line(f, 7, text).unwrap_err();
            assert_eq!(e.location(), Some((f, 7, field)), "{text}");
        }
    }
}
