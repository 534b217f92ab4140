//! The authors' TDF file format (SPEC.md, "The TDF file format"): TPMS and structure codes,
//! period coefficients, the TDF spline and the TBSS, one item per line, `#` lines comments.
//!
//! Conventions: the authors' code evaluates its G-type as the mirror image of Table 1's gyroid
//! and swaps pore and rod for I-WP. A file is read in the authors' conventions unless its first
//! comment line carries [`POROSPLINE_MARK`], which porospline writes when the design needs
//! Table 1's conventions (a Table 1 gyroid, or one of the extra TPMS types, codes 4 and up).
//! The mark lives inside a comment, so the authors' reader still reads the file.

use std::fmt::Write as _;
use std::path::Path;

use glam::DVec3;

use super::{fmt_f64, read_text, write_atomic, IoError, Result};
use crate::bspline::{BSplineVolume, KnotVector};
use crate::tbss::{Tbss, TbssError};

/// The text porospline appends to the first comment line of files in Table 1's conventions.
pub const POROSPLINE_MARK: &str = "[porospline: Table 1 conventions]";

/// The raw content of a TDF file.
#[derive(Debug, Clone, PartialEq)]
pub struct TdfFile {
    /// The TPMS code m (0 P, 1 G, 2 D, 3 I-WP; porospline files: 4 and up for extra types).
    pub tpms_code: i64,
    /// The structure code n (0 rod, 1 pore, 2 sheet).
    pub structure_code: i64,
    /// Period coefficients (cells along u, v, w).
    pub periods: [f64; 3],
    /// The threshold distribution field.
    pub tdf: BSplineVolume<f64>,
    /// The solid.
    pub tbss: Tbss,
    /// True when the file is in Table 1's conventions (porospline's mark), false for the
    /// authors' conventions.
    pub table1_conventions: bool,
    /// A sheet thickness other than the authors' 0.2, kept in the structure comment line as
    /// `[porospline: sheet thickness E]`.
    pub sheet_thickness: Option<f64>,
}

const THICKNESS_MARK: &str = "[porospline: sheet thickness ";

struct Reader<'a> {
    file: &'a Path,
    lines: Vec<(usize, &'a str)>,
    pos: usize,
    last_line: usize,
    first_comment: Option<&'a str>,
    thickness: Option<(usize, &'a str)>,
}

impl<'a> Reader<'a> {
    fn new(file: &'a Path, text: &'a str) -> Self {
        let mut lines = Vec::new();
        let mut first_comment = None;
        let mut last_line = 0;
        let mut thickness = None;
        for (i, l) in text.lines().enumerate() {
            last_line = i + 1;
            let t = l.trim();
            if t.starts_with('#') {
                if let Some(p) = t.find(THICKNESS_MARK) {
                    let rest = &t[p + THICKNESS_MARK.len()..];
                    thickness = Some((i + 1, rest.trim_end_matches(']').trim()));
                }
                if first_comment.is_none() && lines.is_empty() {
                    first_comment = Some(t);
                }
                continue;
            }
            if !t.is_empty() {
                lines.push((i + 1, t));
            }
        }
        Reader {
            file,
            lines,
            pos: 0,
            last_line,
            first_comment,
            thickness,
        }
    }

    fn err(&self, line: usize, field: &str, message: impl Into<String>) -> IoError {
        IoError::parse(self.file, line, field, message)
    }

    fn line(&mut self, field: &str) -> Result<(usize, Vec<&'a str>)> {
        match self.lines.get(self.pos) {
            Some(&(n, t)) => {
                self.pos += 1;
                Ok((n, t.split_whitespace().collect()))
            }
            None => Err(self.err(self.last_line, field, "unexpected end of file (truncated?)")),
        }
    }

    fn numbers(&mut self, field: &str, count: Option<usize>) -> Result<(usize, Vec<f64>)> {
        let (n, toks) = self.line(field)?;
        if let Some(c) = count {
            if toks.len() != c {
                return Err(self.err(
                    n,
                    field,
                    format!("expected {c} values, found {}", toks.len()),
                ));
            }
        }
        let mut out = Vec::with_capacity(toks.len());
        for t in toks {
            out.push(parse_f64(t).map_err(|m| self.err(n, field, m))?);
        }
        Ok((n, out))
    }

    fn integers(&mut self, field: &str, count: usize) -> Result<(usize, Vec<i64>)> {
        let (n, toks) = self.line(field)?;
        if toks.len() != count {
            return Err(self.err(
                n,
                field,
                format!("expected {count} values, found {}", toks.len()),
            ));
        }
        let mut out = Vec::new();
        for t in toks {
            out.push(
                t.parse::<i64>()
                    .map_err(|_| self.err(n, field, format!("'{t}' is not an integer")))?,
            );
        }
        Ok((n, out))
    }

    fn resolution(&mut self, field: &str) -> Result<[usize; 3]> {
        let (n, v) = self.integers(field, 3)?;
        let mut r = [0usize; 3];
        for (o, &x) in r.iter_mut().zip(&v) {
            if !(2..=10_000).contains(&x) {
                return Err(self.err(
                    n,
                    field,
                    format!("{x} is not a control grid size (2 to 10000)"),
                ));
            }
            *o = x as usize;
        }
        if r.iter().product::<usize>() > 50_000_000 {
            return Err(self.err(n, field, "control grid too large"));
        }
        Ok(r)
    }

    fn knots(&mut self, field: &str, n_basis: usize) -> Result<KnotVector> {
        let (line, k) = self.numbers(field, None)?;
        if k.len() < n_basis + 2 {
            return Err(self.err(
                line,
                field,
                format!("{} knots for {n_basis} control points: the degree (knots - points - 1) must be 1 to 7", k.len()),
            ));
        }
        let degree = k.len() - n_basis - 1;
        KnotVector::new(degree, k).map_err(|e| self.err(line, field, e.to_string()))
    }
}

fn parse_f64(t: &str) -> std::result::Result<f64, String> {
    match t.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        Ok(_) => Err(format!("'{t}' is not a finite number")),
        Err(_) => Err(format!("'{t}' is not a number")),
    }
}

const AXES: [char; 3] = ['u', 'v', 'w'];

impl TdfFile {
    /// Reads a TDF file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = read_text(path)?;
        Self::parse(path, &text)
    }

    /// Parses the text of a TDF file; `path` names it in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Self> {
        let mut r = Reader::new(path, text);
        let table1_conventions = r.first_comment.is_some_and(|c| c.contains(POROSPLINE_MARK));
        let sheet_thickness = match r.thickness {
            Some((line, t)) => match parse_f64(t) {
                Ok(x) if x > 0.0 => Some(x),
                Ok(x) => {
                    return Err(r.err(line, "sheet thickness", format!("{x} is not positive")))
                }
                Err(m) => return Err(r.err(line, "sheet thickness", m)),
            },
            None => None,
        };
        let (_, m) = r.integers("TPMS type", 1)?;
        let (_, n) = r.integers("structure type", 1)?;
        let (pl, periods) = r.numbers("period coefficients", Some(3))?;
        if let Some(p) = periods.iter().find(|p| **p <= 0.0 || **p > 10_000.0) {
            return Err(r.err(
                pl,
                "period coefficients",
                format!("{p} is not a positive number of cells"),
            ));
        }
        let dims = r.resolution("resolution of the control grid of TDF")?;
        let count: usize = dims.iter().product();
        let mut tdf_ctrl = Vec::with_capacity(count.min(r.lines.len()));
        for i in 0..count {
            let (_, v) = r.numbers(&format!("TDF control point {}", i + 1), Some(1))?;
            tdf_ctrl.push(v[0]);
        }
        let mut tdf_knots = Vec::new();
        for (a, &d) in dims.iter().enumerate() {
            tdf_knots.push(r.knots(&format!("knot vector in {}-direction of TDF", AXES[a]), d)?);
        }
        let tdf_knots: [KnotVector; 3] = tdf_knots.try_into().expect("three knot vectors");
        let tdf =
            BSplineVolume::new(tdf_knots, tdf_ctrl).map_err(|e| r.err(0, "TDF", e.to_string()))?;
        let dims = r.resolution("resolution of the control grid of TBSS")?;
        let count: usize = dims.iter().product();
        let mut ctrl = Vec::with_capacity(count.min(r.lines.len()));
        for i in 0..count {
            let (_, v) = r.numbers(&format!("TBSS control point {}", i + 1), Some(3))?;
            ctrl.push(DVec3::new(v[0], v[1], v[2]));
        }
        let mut knots = Vec::new();
        let mut knot_lines = Vec::new();
        for (a, &d) in dims.iter().enumerate() {
            knot_lines.push(r.lines.get(r.pos).map(|l| l.0).unwrap_or(r.last_line));
            knots.push(r.knots(&format!("knot vector in {}-direction of TBSS", AXES[a]), d)?);
        }
        if let Some(&(line, _)) = r.lines.get(r.pos) {
            return Err(r.err(
                line,
                "end of file",
                "unexpected data after the last knot vector",
            ));
        }
        let knots: [KnotVector; 3] = knots.try_into().expect("three knot vectors");
        let tbss = Tbss::from_parts(knots, ctrl).map_err(|e| match e {
            TbssError::NotUnitDomain { axis, .. } => {
                let a = AXES.iter().position(|&c| c == axis).unwrap_or(0);
                r.err(
                    knot_lines[a],
                    &format!("knot vector in {axis}-direction of TBSS"),
                    e.to_string(),
                )
            }
            other => r.err(0, "TBSS", other.to_string()),
        })?;
        for (a, b) in tdf.bases().iter().enumerate() {
            let (lo, hi) = b.domain();
            if lo.abs() > 1e-9 || (hi - 1.0).abs() > 1e-9 {
                return Err(r.err(
                    0,
                    &format!("knot vector in {}-direction of TDF", AXES[a]),
                    format!("spans [{lo}, {hi}], not [0, 1]"),
                ));
            }
        }
        Ok(TdfFile {
            tpms_code: m[0],
            structure_code: n[0],
            periods: [periods[0], periods[1], periods[2]],
            tdf,
            tbss,
            table1_conventions,
            sheet_thickness,
        })
    }

    /// The file's text: the authors' layout, numbers in shortest round-trip form.
    pub fn to_text(&self) -> String {
        let mut s = String::with_capacity(1 << 20);
        let mark = if self.table1_conventions {
            format!(" {POROSPLINE_MARK}")
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            "#TPMS type, m=0: P-type; m=1: G-type; m=2: D-type; m=3: I-WP-type{mark}"
        );
        let _ = writeln!(s, "{}", self.tpms_code);
        let thick = self
            .sheet_thickness
            .map(|t| format!(" {THICKNESS_MARK}{}]", fmt_f64(t)))
            .unwrap_or_default();
        let _ = writeln!(
            s,
            "#structure type, n=0: rod structure; n=1: pore structure; n=2: sheet structure{thick}"
        );
        let _ = writeln!(s, "{}", self.structure_code);
        let _ = writeln!(s, "#period coefficients (rho_u,rho_v,rho_w)");
        let _ = writeln!(
            s,
            "{} {} {}",
            fmt_f64(self.periods[0]),
            fmt_f64(self.periods[1]),
            fmt_f64(self.periods[2])
        );
        let d = self.tdf.dims();
        let _ = writeln!(s, "#resolution of the control grid of TDF");
        let _ = writeln!(s, "{} {} {}", d[0], d[1], d[2]);
        let _ = writeln!(s, "#control points of TDF");
        for &c in self.tdf.control() {
            let _ = writeln!(s, "{}", fmt_f64(c));
        }
        for (a, b) in self.tdf.bases().iter().enumerate() {
            let _ = writeln!(s, "#knot vector in {}-direction of TDF", AXES[a]);
            let _ = writeln!(s, "{}", join(b.knots()));
        }
        let v = self.tbss.volume();
        let d = v.dims();
        let _ = writeln!(s, "#resolution of the control grid of TBSS");
        let _ = writeln!(s, "{} {} {}", d[0], d[1], d[2]);
        let _ = writeln!(s, "#control points of TBSS");
        for c in v.control() {
            let _ = writeln!(s, "{} {} {}", fmt_f64(c.x), fmt_f64(c.y), fmt_f64(c.z));
        }
        for (a, b) in v.bases().iter().enumerate() {
            let _ = writeln!(s, "#knot vector in {}-direction of TBSS", AXES[a]);
            let _ = writeln!(s, "{}", join(b.knots()));
        }
        s
    }

    /// Writes the file atomically; returns its size in bytes.
    pub fn write(&self, path: &Path) -> Result<u64> {
        let text = self.to_text();
        write_atomic(path, |w| w.write_all(text.as_bytes()))
    }
}

fn join(xs: &[f64]) -> String {
    xs.iter().map(|&x| fmt_f64(x)).collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod test {
    use super::*;

    const SMALL: &str = "#TPMS type\n0\n#structure\n1\n#periods\n2 2 2\n#res\n2 2 2\n#ctrl\n0.1\n0.2\n0.3\n0.4\n0.5\n0.6\n0.7\n0.8\n#ku\n0 0 1 1\n#kv\n0 0 1 1\n#kw\n0 0 1 1\n#res\n2 2 2\n#ctrl\n0 0 0\n0 0 1\n0 1 0\n0 1 1\n1 0 0\n1 0 1\n1 1 0\n1 1 1\n#ku\n0 0 1 1\n#kv\n0 0 1 1\n#kw\n0 0 1 1\n";

    fn parse(text: &str) -> Result<TdfFile> {
        TdfFile::parse(Path::new("t.tdf"), text)
    }

    fn expect_err(text: &str, line: usize, field: &str) {
        match parse(text) {
            Err(IoError::Parse {
                line: l,
                field: f,
                message,
                ..
            }) => {
                assert_eq!((l, f.as_str()), (line, field), "message: {message}");
            }
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    #[test]
    fn small_file_round_trips_byte_for_byte() {
        let f = parse(SMALL).unwrap();
        assert_eq!(f.tdf.eval(1.0, 1.0, 1.0), 0.8);
        assert_eq!(f.tbss.eval(1.0, 0.0, 1.0), DVec3::new(1.0, 0.0, 1.0));
        let t1 = f.to_text();
        let g = parse(&t1).unwrap();
        assert_eq!(f, g);
        assert_eq!(t1, g.to_text());
    }

    #[test]
    fn bad_input_names_line_and_field() {
        // Truncated.
        let cut: String = SMALL.lines().take(20).map(|l| format!("{l}\n")).collect();
        expect_err(&cut, 20, "knot vector in v-direction of TDF");
        // Non-numeric token.
        expect_err(
            &SMALL.replace("\n0.3\n", "\n0.3x\n"),
            12,
            "TDF control point 3",
        );
        // NaN.
        expect_err(
            &SMALL.replace("\n0.3\n", "\nnan\n"),
            12,
            "TDF control point 3",
        );
        // Wrong counts.
        expect_err(
            &SMALL.replace("\n2 2 2\n#ctrl\n0.1", "\n2 2\n#ctrl\n0.1"),
            8,
            "resolution of the control grid of TDF",
        );
        expect_err(
            &SMALL.replace("0 1 1\n1 0 0", "0 1\n1 0 0"),
            30,
            "TBSS control point 4",
        );
        // Decreasing knots.
        let lines: Vec<&str> = SMALL.lines().collect();
        let mut l = lines.clone();
        l[35] = "0 0.5 0.4 1";
        expect_err(
            &(l.join("\n") + "\n"),
            36,
            "knot vector in u-direction of TBSS",
        );
        // Unsupported degree: 12 knots for 2 points is degree 9.
        let mut l = lines.clone();
        l[18] = "0 0 0 0 0 0 0 0 0 0 0 1";
        expect_err(
            &(l.join("\n") + "\n"),
            19,
            "knot vector in u-direction of TDF",
        );
        // Domain not [0,1].
        let mut l = lines;
        l[39] = "0 0 2 2";
        expect_err(
            &(l.join("\n") + "\n"),
            40,
            "knot vector in w-direction of TBSS",
        );
    }

    #[test]
    fn conventions_mark_is_read() {
        let mut f = parse(SMALL).unwrap();
        assert!(!f.table1_conventions);
        f.table1_conventions = true;
        f.sheet_thickness = Some(0.35);
        let g = parse(&f.to_text()).unwrap();
        assert!(g.table1_conventions);
        assert_eq!(g.sheet_thickness, Some(0.35));
    }
}
