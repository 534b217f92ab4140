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
use crate::pipeline::Design;
use crate::tbss::{Tbss, TbssError};
use crate::tdf::Threshold;
use crate::tpms::{PeriodCoefficients, Structure, TpmsKind, DEFAULT_SHEET_THICKNESS};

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
    /// A graded sheet's thickness field: a block after the TBSS headed by
    /// [`THICKNESS_FIELD_MARK`], laid out as the TDF's block (resolution, control values, knot
    /// vectors). The authors' reader stops after the TBSS's last knot vector, so it ignores it.
    pub thickness_field: Option<BSplineVolume<f64>>,
}

const THICKNESS_MARK: &str = "[porospline: sheet thickness ";

/// The mark on the period comment line that holds cell counts which are not whole numbers:
/// the period line itself then holds them rounded (at least 1), the integers the authors'
/// reader expects, and porospline reads the exact counts from the mark.
const PERIODS_MARK: &str = "[porospline: cells ";

/// The comment that opens the thickness-field block (the reader looks for this start).
pub const THICKNESS_FIELD_MARK: &str = "#porospline: sheet thickness field";

/// The TPMS codes, both directions: (code m, the type in the authors' conventions, the type in
/// Table 1's). The authors' reader knows codes 0 to 3; porospline writes 4 and up only with
/// [`POROSPLINE_MARK`].
const TPMS_CODES: [(i64, Option<TpmsKind>, TpmsKind); 12] = [
    (0, Some(TpmsKind::P), TpmsKind::P),
    (1, Some(TpmsKind::GAuthors), TpmsKind::G),
    (2, Some(TpmsKind::D), TpmsKind::D),
    (3, Some(TpmsKind::Iwp), TpmsKind::Iwp),
    (4, None, TpmsKind::Neovius),
    (5, None, TpmsKind::FischerKochS),
    (6, None, TpmsKind::Frd),
    (7, None, TpmsKind::Lidinoid),
    (8, None, TpmsKind::SplitP),
    (9, None, TpmsKind::I2Y),
    (10, None, TpmsKind::TubularP),
    (11, None, TpmsKind::TubularG),
];

/// The structure codes n, in Table 1's conventions: 0 rod, 1 pore, 2 sheet.
const STRUCTURE_CODES: [&str; 3] = ["rod", "pore", "sheet"];

/// The type of code `m` in the given conventions.
fn tpms_of_code(m: i64, table1: bool) -> std::result::Result<TpmsKind, String> {
    TPMS_CODES
        .iter()
        .find(|e| e.0 == m)
        .and_then(|e| if table1 { Some(e.2) } else { e.1 })
        .ok_or_else(|| format!("TPMS type {m} is not 0 (P), 1 (G), 2 (D) or 3 (I-WP)"))
}

/// The code of a type and whether it needs Table 1's conventions: the authors' where they
/// hold the type faithfully (P, D, I-WP and their mirrored gyroid), Table 1's otherwise.
fn code_of_tpms(kind: TpmsKind) -> (i64, bool) {
    match TPMS_CODES.iter().find(|e| e.1 == Some(kind)) {
        Some(e) => (e.0, false),
        None => {
            let e = TPMS_CODES
                .iter()
                .find(|e| e.2 == kind)
                .expect("every TPMS type has a code");
            (e.0, true)
        }
    }
}

/// The authors' code swaps pore and rod for I-WP.
fn swaps_pore_and_rod(kind: TpmsKind, table1: bool) -> bool {
    kind == TpmsKind::Iwp && !table1
}

/// The structure of code `n` for `kind` in the given conventions.
fn structure_of_code(
    n: i64,
    kind: TpmsKind,
    table1: bool,
    thickness: f64,
) -> std::result::Result<Structure, String> {
    if !(0..=2).contains(&n) {
        return Err(format!(
            "structure type {n} is not 0 (rod), 1 (pore) or 2 (sheet)"
        ));
    }
    let n = if n < 2 && swaps_pore_and_rod(kind, table1) {
        1 - n
    } else {
        n
    };
    Structure::parse(STRUCTURE_CODES[n as usize], thickness).map_err(|e| e.to_string())
}

/// The code of a structure for `kind` in the given conventions.
fn code_of_structure(structure: Structure, kind: TpmsKind, table1: bool) -> i64 {
    let n = STRUCTURE_CODES
        .iter()
        .position(|&s| s == structure.name())
        .expect("every structure has a code") as i64;
    if n < 2 && swaps_pore_and_rod(kind, table1) {
        1 - n
    } else {
        n
    }
}

struct Reader<'a> {
    file: &'a Path,
    lines: Vec<(usize, &'a str)>,
    pos: usize,
    last_line: usize,
    first_comment: Option<&'a str>,
    thickness: Option<(usize, &'a str)>,
    /// The line of [`THICKNESS_FIELD_MARK`], if any.
    thickness_field: Option<usize>,
    /// The exact cell counts of [`PERIODS_MARK`], if any: line and text.
    periods: Option<(usize, &'a str)>,
}

impl<'a> Reader<'a> {
    fn new(file: &'a Path, text: &'a str) -> Self {
        let mut lines = Vec::new();
        let mut first_comment = None;
        let mut last_line = 0;
        let mut thickness = None;
        let mut thickness_field = None;
        let mut periods = None;
        for (i, l) in text.lines().enumerate() {
            last_line = i + 1;
            let t = l.trim();
            if t.starts_with('#') {
                // A mark's value: what follows it, up to its closing bracket.
                let value = |mark: &str| {
                    t.find(mark)
                        .map(|p| (i + 1, t[p + mark.len()..].trim_end_matches(']').trim()))
                };
                periods = value(PERIODS_MARK).or(periods);
                thickness = value(THICKNESS_MARK).or(thickness);
                if t.starts_with(THICKNESS_FIELD_MARK) && thickness_field.is_none() {
                    thickness_field = Some(i + 1);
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
            thickness_field,
            periods,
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

    /// A scalar spline's block (see [`write_scalar_spline`]); `name` names its fields.
    fn scalar_spline(&mut self, name: &str) -> Result<BSplineVolume<f64>> {
        let dims = self.resolution(&format!("resolution of the control grid of {name}"))?;
        let count: usize = dims.iter().product();
        let mut ctrl = Vec::with_capacity(count.min(self.lines.len()));
        for i in 0..count {
            let (_, v) = self.numbers(&format!("{name} control point {}", i + 1), Some(1))?;
            ctrl.push(v[0]);
        }
        let mut knots = Vec::new();
        for (a, &d) in dims.iter().enumerate() {
            knots.push(self.knots(
                &format!("knot vector in {}-direction of {name}", AXES[a]),
                d,
            )?);
        }
        let knots: [KnotVector; 3] = knots.try_into().expect("three knot vectors");
        BSplineVolume::new(knots, ctrl).map_err(|e| IoError::spline(self.file, 0, name, e))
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
        KnotVector::new(degree, k).map_err(|e| IoError::spline(self.file, line, field, e))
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
        let (ml, m) = r.integers("TPMS type", 1)?;
        let kind = tpms_of_code(m[0], table1_conventions).map_err(|e| r.err(ml, "TPMS type", e))?;
        let (nl, n) = r.integers("structure type", 1)?;
        structure_of_code(n[0], kind, table1_conventions, DEFAULT_SHEET_THICKNESS)
            .map_err(|e| r.err(nl, "structure type", e))?;
        let (pl, rounded) = r.numbers("period coefficients", Some(3))?;
        // Cells that are not whole: exact in the mark, rounded on the line.
        let (pl, periods) = match r.periods {
            Some((line, text)) => {
                let v = text
                    .split_whitespace()
                    .map(parse_f64)
                    .collect::<std::result::Result<Vec<f64>, String>>()
                    .map_err(|m| r.err(line, "porospline cells mark", m))?;
                if v.len() != 3 {
                    return Err(r.err(
                        line,
                        "porospline cells mark",
                        format!("expected 3 values, found {}", v.len()),
                    ));
                }
                if v.iter()
                    .zip(&rounded)
                    .any(|(x, y)| x.round().max(1.0) != *y)
                {
                    return Err(r.err(
                        pl,
                        "period coefficients",
                        format!("{rounded:?} are not the cells {v:?} of the mark on line {line} rounded: fix one or remove the mark"),
                    ));
                }
                (line, v)
            }
            None => (pl, rounded),
        };
        if let Some(p) = periods.iter().find(|p| **p <= 0.0 || **p > 10_000.0) {
            return Err(r.err(
                pl,
                "period coefficients",
                format!("{p} is not a positive number of cells"),
            ));
        }
        let tdf = r.scalar_spline("TDF")?;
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
        let thickness_field = match (r.lines.get(r.pos), r.thickness_field) {
            (None, _) => None,
            // Data after the TBSS is a thickness field only below its mark.
            (Some(&(line, _)), Some(mark)) if mark < line => {
                if n[0] != 2 {
                    return Err(r.err(
                        mark,
                        "sheet thickness field",
                        "a thickness field belongs to a sheet (structure type 2)",
                    ));
                }
                let t = r.scalar_spline("sheet thickness")?;
                if let Some(&(line, _)) = r.lines.get(r.pos) {
                    return Err(r.err(
                        line,
                        "end of file",
                        "unexpected data after the sheet thickness field",
                    ));
                }
                if let Some(x) = t.control().iter().find(|&&x| x <= 0.0) {
                    return Err(r.err(
                        mark,
                        "sheet thickness field",
                        format!("control value {x} is not positive: a thickness is"),
                    ));
                }
                Some(t)
            }
            (Some(&(line, _)), _) => {
                return Err(r.err(
                    line,
                    "end of file",
                    "unexpected data after the last knot vector",
                ))
            }
        };
        let knots: [KnotVector; 3] = knots.try_into().expect("three knot vectors");
        let tbss = Tbss::from_parts(knots, ctrl).map_err(|e| match e {
            TbssError::NotUnitDomain { axis, .. } => {
                let a = AXES.iter().position(|&c| c == axis).unwrap_or(0);
                IoError::solid(
                    path,
                    knot_lines[a],
                    format!("knot vector in {axis}-direction of TBSS"),
                    e,
                )
            }
            other => IoError::solid(path, 0, "TBSS", other),
        })?;
        for (name, spline) in std::iter::once(("TDF", &tdf))
            .chain(thickness_field.iter().map(|t| ("sheet thickness", t)))
        {
            for (a, b) in spline.bases().iter().enumerate() {
                let (lo, hi) = b.domain();
                if lo.abs() > 1e-9 || (hi - 1.0).abs() > 1e-9 {
                    return Err(r.err(
                        0,
                        &format!("knot vector in {}-direction of {name}", AXES[a]),
                        format!("spans [{lo}, {hi}], not [0, 1]"),
                    ));
                }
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
            thickness_field,
        })
    }

    /// The design the file holds, read in the file's conventions (see the module docs).
    /// Fails only for codes [`TdfFile::parse`] would have refused, in a hand-made `TdfFile`.
    pub fn to_design(&self) -> Result<Design> {
        let here = Path::new("TDF file");
        let tpms = tpms_of_code(self.tpms_code, self.table1_conventions)
            .map_err(|e| IoError::parse(here, 0, "TPMS type", e))?;
        let thickness = self.sheet_thickness.unwrap_or(DEFAULT_SHEET_THICKNESS);
        let structure = structure_of_code(
            self.structure_code,
            tpms,
            self.table1_conventions,
            thickness,
        )
        .map_err(|e| IoError::parse(here, 0, "structure type", e))?;
        Ok(Design {
            tbss: self.tbss.clone(),
            tpms,
            structure,
            periods: PeriodCoefficients(self.periods),
            threshold: Threshold::Spline(self.tdf.clone()),
            sheet_thickness: self.thickness_field.clone().map(Threshold::Spline),
            part: None,
        })
    }

    /// The TDF file of a design whose threshold (and a graded sheet's thickness) is a B-spline
    /// (`None` otherwise: fit it first with [`Threshold::to_spline`]). Written in the authors' conventions where they hold the
    /// type faithfully, in Table 1's (with [`POROSPLINE_MARK`]) otherwise.
    pub fn from_design(design: &Design) -> Option<TdfFile> {
        let Threshold::Spline(tdf) = &design.threshold else {
            return None;
        };
        let (tpms_code, table1_conventions) = code_of_tpms(design.tpms);
        let thickness_field = match design.thickness_field() {
            None => None,
            Some(Threshold::Spline(t)) => Some(t.clone()),
            Some(_) => return None,
        };
        let sheet_thickness = design
            .structure
            .thickness()
            .filter(|&t| t != DEFAULT_SHEET_THICKNESS && thickness_field.is_none());
        Some(TdfFile {
            tpms_code,
            structure_code: code_of_structure(design.structure, design.tpms, table1_conventions),
            periods: design.periods.0,
            tdf: tdf.clone(),
            tbss: design.tbss.clone(),
            table1_conventions,
            sheet_thickness,
            thickness_field,
        })
    }

    /// Reads the design a TDF file holds (its codes are checked as they are read, so the
    /// errors name their lines).
    pub fn read_design(path: &Path) -> Result<Design> {
        Self::read(path)?.to_design()
    }

    /// Writes `design` as a TDF file atomically; returns its size in bytes.
    pub fn write_design(design: &Design, path: &Path) -> Result<u64> {
        Self::from_design(design)
            .ok_or_else(|| IoError::NotSpline {
                file: path.to_path_buf(),
            })?
            .write(path)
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
        let p = self.periods;
        let whole = p.iter().all(|c| c.fract() == 0.0);
        let mark = if whole {
            String::new()
        } else {
            format!(
                " {PERIODS_MARK}{} {} {}]",
                fmt_f64(p[0]),
                fmt_f64(p[1]),
                fmt_f64(p[2])
            )
        };
        let _ = writeln!(s, "#period coefficients (rho_u,rho_v,rho_w){mark}");
        let line = p.map(|c| if whole { c } else { c.round().max(1.0) });
        let _ = writeln!(
            s,
            "{} {} {}",
            fmt_f64(line[0]),
            fmt_f64(line[1]),
            fmt_f64(line[2])
        );
        write_scalar_spline(&mut s, &self.tdf, "TDF");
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
        if let Some(t) = &self.thickness_field {
            let _ = writeln!(
                s,
                "{THICKNESS_FIELD_MARK} (after the TBSS: the authors' reader stops before it)"
            );
            write_scalar_spline(&mut s, t, "sheet thickness");
        }
        s
    }

    /// Writes the file atomically; returns its size in bytes.
    pub fn write(&self, path: &Path) -> Result<u64> {
        let text = self.to_text();
        write_atomic(path, |w| w.write_all(text.as_bytes()))
    }
}

/// A scalar spline's block: resolution, control values, knot vectors, each after its comment.
fn write_scalar_spline(s: &mut String, spline: &BSplineVolume<f64>, name: &str) {
    let d = spline.dims();
    let _ = writeln!(s, "#resolution of the control grid of {name}");
    let _ = writeln!(s, "{} {} {}", d[0], d[1], d[2]);
    let _ = writeln!(s, "#control points of {name}");
    for &c in spline.control() {
        let _ = writeln!(s, "{}", fmt_f64(c));
    }
    for (a, b) in spline.bases().iter().enumerate() {
        let _ = writeln!(s, "#knot vector in {}-direction of {name}", AXES[a]);
        let _ = writeln!(s, "{}", join(b.knots()));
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
            Err(e) => match e.location() {
                Some((_, l, f)) => assert_eq!((l, f), (line, field), "{e:?}"),
                None => panic!("expected a located error, got {e:?}"),
            },
            Ok(f) => panic!("expected an error, got {f:?}"),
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
    fn codes_are_checked_where_they_are_read() {
        expect_err(&SMALL.replacen("\n0\n", "\n9\n", 1), 2, "TPMS type");
        expect_err(&SMALL.replacen("\n1\n", "\n3\n", 1), 4, "structure type");
        // Code 4 (Neovius) only exists in porospline's files.
        expect_err(&SMALL.replacen("\n0\n", "\n4\n", 1), 2, "TPMS type");
    }

    #[test]
    fn every_type_and_structure_maps_to_codes_and_back() {
        for kind in TpmsKind::ALL {
            let (m, table1) = code_of_tpms(kind);
            assert_eq!(tpms_of_code(m, table1).unwrap(), kind);
            for s in [
                Structure::Pore,
                Structure::Rod,
                Structure::Sheet { thickness: 0.2 },
            ] {
                let n = code_of_structure(s, kind, table1);
                assert_eq!(
                    structure_of_code(n, kind, table1, 0.2).unwrap(),
                    s,
                    "{kind:?}"
                );
            }
        }
        // The authors' I-WP: code 1 is the rod (their swap), their G is the mirrored gyroid.
        assert_eq!(
            structure_of_code(1, TpmsKind::Iwp, false, 0.2),
            Ok(Structure::Rod)
        );
        assert_eq!(tpms_of_code(1, false), Ok(TpmsKind::GAuthors));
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
