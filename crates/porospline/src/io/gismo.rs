//! G+Smo XML for trivariate B-splines (`<Geometry type="TensorBSpline3">`), the format G+Smo
//! and splinepy exchange. Coefficients are listed with the u index fastest. Knot vectors on
//! another interval are rescaled to [0, 1] on reading (the solid is unchanged; det J scales by
//! the product of the interval lengths).

use std::fmt::Write as _;
use std::path::Path;

use glam::DVec3;

use super::{fmt_f64, read_text, write_atomic, IoError, Result};
use crate::bspline::KnotVector;
use crate::tbss::Tbss;

/// Reads the first `TensorBSpline3` geometry of a G+Smo XML file as a TBSS.
pub fn read(path: &Path) -> Result<Tbss> {
    let text = read_text(path)?;
    parse(path, &text)
}

/// Parses G+Smo XML text; `path` names it in errors.
pub fn parse(path: &Path, text: &str) -> Result<Tbss> {
    let doc = roxmltree::Document::parse(text).map_err(|e| {
        let pos = e.pos();
        IoError::Xml {
            file: path.to_path_buf(),
            line: pos.row as usize,
            source: e,
        }
    })?;
    let line = |n: roxmltree::Node| doc.text_pos_at(n.range().start).row as usize;
    let err =
        |n: roxmltree::Node, field: &str, msg: String| IoError::parse(path, line(n), field, msg);
    let geo = doc
        .descendants()
        .find(|n| n.has_tag_name("Geometry") && n.attribute("type") == Some("TensorBSpline3"))
        .ok_or_else(|| {
            // A geometry of another type is pointed at: its line, and what to do.
            let other = doc.descendants().find(|n| n.has_tag_name("Geometry"));
            let found = other
                .and_then(|n| n.attribute("type"))
                .map(|t| {
                    format!(" (found type=\"{t}\"; only non-rational TensorBSpline3 is supported: a NURBS with all weights equal is one, rename its type and drop its weights)")
                })
                .unwrap_or_default();
            IoError::parse(
                path,
                other.map_or(0, line),
                "Geometry",
                format!("no <Geometry type=\"TensorBSpline3\">{found}"),
            )
        })?;
    let basis = geo
        .children()
        .find(|n| n.has_tag_name("Basis"))
        .ok_or_else(|| {
            err(
                geo,
                "Basis",
                "missing <Basis type=\"TensorBSplineBasis3\">".into(),
            )
        })?;
    if basis.attribute("type") != Some("TensorBSplineBasis3") {
        return Err(err(
            basis,
            "Basis",
            format!(
                "type {:?} is not TensorBSplineBasis3",
                basis.attribute("type")
            ),
        ));
    }
    let mut bases: Vec<Option<KnotVector>> = vec![None, None, None];
    for (pos, b) in basis
        .children()
        .filter(|n| n.has_tag_name("Basis"))
        .enumerate()
    {
        let field = "Basis (BSplineBasis)";
        let index = match b.attribute("index") {
            Some(t) => t
                .trim()
                .parse::<usize>()
                .map_err(|_| err(b, field, format!("index '{t}' is not 0, 1 or 2")))?,
            None => pos,
        };
        if index > 2 {
            return Err(err(b, field, format!("index {index} is not 0, 1 or 2")));
        }
        let kv = b
            .children()
            .find(|n| n.has_tag_name("KnotVector"))
            .ok_or_else(|| err(b, field, "missing <KnotVector>".into()))?;
        let kfield = format!("KnotVector {index}");
        let degree = kv
            .attribute("degree")
            .ok_or_else(|| err(kv, &kfield, "missing degree attribute".into()))?;
        let degree: usize = degree.trim().parse().map_err(|_| {
            err(
                kv,
                &kfield,
                format!("degree '{degree}' is not a whole number"),
            )
        })?;
        let knots = numbers(kv.text().unwrap_or("")).map_err(|m| err(kv, &kfield, m))?;
        let k = KnotVector::new(degree, knots)
            .map_err(|e| IoError::spline(path, line(kv), &kfield, e))?;
        bases[index] = Some(k);
    }
    let bases: Vec<KnotVector> = bases
        .into_iter()
        .enumerate()
        .map(|(i, b)| {
            b.ok_or_else(|| err(basis, "Basis", format!("missing the basis with index {i}")))
        })
        .collect::<Result<_>>()?;
    let coefs = geo
        .children()
        .find(|n| n.has_tag_name("coefs"))
        .ok_or_else(|| err(geo, "coefs", "missing <coefs>".into()))?;
    if let Some(d) = coefs.attribute("geoDim") {
        if d.trim() != "3" {
            return Err(err(coefs, "coefs", format!("geoDim {d} is not 3")));
        }
    }
    let values = numbers(coefs.text().unwrap_or("")).map_err(|m| err(coefs, "coefs", m))?;
    let [nu, nv, nw] = [bases[0].n_basis(), bases[1].n_basis(), bases[2].n_basis()];
    if values.len() != 3 * nu * nv * nw {
        return Err(err(
            coefs,
            "coefs",
            format!(
                "expected {} numbers ({nu}x{nv}x{nw} points), found {}",
                3 * nu * nv * nw,
                values.len()
            ),
        ));
    }
    let mut control = vec![DVec3::ZERO; nu * nv * nw];
    for k in 0..nw {
        for j in 0..nv {
            for i in 0..nu {
                let src = 3 * ((k * nv + j) * nu + i);
                control[(i * nv + j) * nw + k] =
                    DVec3::new(values[src], values[src + 1], values[src + 2]);
            }
        }
    }
    // The solid is the same on any parameter interval: bring each knot vector to [0, 1].
    let bases: Vec<KnotVector> = bases.iter().map(|b| b.rescaled_to_unit()).collect();
    let bases: [KnotVector; 3] = bases.try_into().expect("three bases");
    Tbss::from_parts(bases, control).map_err(|e| IoError::solid(path, line(geo), "Geometry", e))
}

fn numbers(text: &str) -> std::result::Result<Vec<f64>, String> {
    text.split_whitespace()
        .map(|t| match t.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            Ok(_) => Err(format!("'{t}' is not a finite number")),
            Err(_) => Err(format!("'{t}' is not a number")),
        })
        .collect()
}

/// The G+Smo XML text of a TBSS.
pub fn to_xml(tbss: &Tbss) -> String {
    let v = tbss.volume();
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
    let _ = writeln!(s, "<xml>");
    let _ = writeln!(s, "  <Geometry type=\"TensorBSpline3\" id=\"0\">");
    let _ = writeln!(s, "    <Basis type=\"TensorBSplineBasis3\">");
    for (i, b) in v.bases().iter().enumerate() {
        let knots: Vec<String> = b.knots().iter().map(|&k| fmt_f64(k)).collect();
        let _ = writeln!(s, "      <Basis type=\"BSplineBasis\" index=\"{i}\">");
        let _ = writeln!(
            s,
            "        <KnotVector degree=\"{}\">{}</KnotVector>",
            b.degree(),
            knots.join(" ")
        );
        let _ = writeln!(s, "      </Basis>");
    }
    let _ = writeln!(s, "    </Basis>");
    let _ = writeln!(s, "    <coefs geoDim=\"3\">");
    let [nu, nv, nw] = v.dims();
    for k in 0..nw {
        for j in 0..nv {
            for i in 0..nu {
                let p = v.control()[(i * nv + j) * nw + k];
                let _ = writeln!(s, "{} {} {}", fmt_f64(p.x), fmt_f64(p.y), fmt_f64(p.z));
            }
        }
    }
    let _ = writeln!(s, "    </coefs>");
    let _ = writeln!(s, "  </Geometry>");
    let _ = writeln!(s, "</xml>");
    s
}

/// Writes a TBSS as G+Smo XML, atomically; returns the size in bytes.
pub fn write(tbss: &Tbss, path: &Path) -> Result<u64> {
    let text = to_xml(tbss);
    write_atomic(path, |w| w.write_all(text.as_bytes()))
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::tbss::builtin;

    #[test]
    fn round_trip_is_exact() {
        for name in ["tube", "bent-beam", "ball"] {
            let t = builtin(name).unwrap();
            let back = parse(Path::new("x.xml"), &to_xml(&t)).unwrap();
            assert_eq!(t, back, "{name}");
        }
    }

    #[test]
    fn other_parameter_intervals_are_rescaled() {
        let t = builtin("bent-beam").unwrap();
        let xml = to_xml(&t).replace(">0 0 0 1 1 1<", ">0 0 0 4 4 4<");
        assert!(xml.contains(">0 0 0 4 4 4<"));
        let back = parse(Path::new("x.xml"), &xml).unwrap();
        assert_eq!(t, back);
    }

    #[test]
    fn u_index_is_fastest() {
        let t = builtin("box:1,2,3").unwrap();
        let xml = to_xml(&t);
        let coefs: Vec<&str> = xml
            .lines()
            .skip_while(|l| !l.contains("<coefs"))
            .skip(1)
            .take(2)
            .collect();
        assert_eq!(coefs, ["0 0 0", "1 0 0"]);
    }

    #[test]
    fn errors_name_line_and_field() {
        let t = builtin("unit-cube").unwrap();
        let xml = to_xml(&t);
        let bad = xml.replacen("0 0 1 1", "0 1 0 1", 1);
        let e = parse(Path::new("x.xml"), &bad).unwrap_err();
        assert!(matches!(e, IoError::Spline { .. }), "{e:?}");
        assert_eq!(e.location(), Some((Path::new("x.xml"), 6, "KnotVector 0")));
        let bad = xml.replace("1 1 1\n    </coefs>", "1 1\n    </coefs>");
        match parse(Path::new("x.xml"), &bad) {
            Err(IoError::Parse { line, field, .. }) => {
                assert_eq!((line, field.as_str()), (15, "coefs"))
            }
            other => panic!("{other:?}"),
        }
        let e = parse(Path::new("x.xml"), "<xml><Geometry").unwrap_err();
        assert!(matches!(e, IoError::Xml { .. }), "{e:?}");
        assert_eq!(e.location().map(|l| l.2), Some("XML"));
        // A NURBS is pointed at by its line (it was line 0, the whole file), with what to do.
        let nurbs = xml.replace("TensorBSpline3\"", "TensorNurbs3\"");
        let e = parse(Path::new("x.xml"), &nurbs).unwrap_err();
        let at = nurbs
            .lines()
            .position(|l| l.contains("TensorNurbs3"))
            .unwrap()
            + 1;
        assert_eq!(e.location(), Some((Path::new("x.xml"), at, "Geometry")));
        assert!(e.to_string().contains("drop its weights"), "{e}");
    }
}
