//! User expressions in u, v, w (and other named variables), parsed by exmex, plus a small
//! boolean layer (`<`, `<=`, `>`, `>=`, `&&`, `||`) for selecting regions.
//!
//! Layer: the lowest: it uses no other module.

use exmex::prelude::*;
use exmex::{FloatOpsFactory, MatchLiteral};

/// What can go wrong with an expression.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ExprError {
    /// The text does not parse: check the syntax (operators + - * / ^, functions such as sin,
    /// abs, min, max, sqrt).
    #[error("cannot parse expression '{text}': {message}")]
    Parse {
        /// The expression.
        text: String,
        /// exmex's message.
        message: String,
    },
    /// Only the listed variables may appear.
    #[error("expression '{text}' uses variable '{name}'; allowed: {allowed}")]
    UnknownVariable {
        /// The expression.
        text: String,
        /// The offending name.
        name: String,
        /// The allowed names.
        allowed: String,
    },
}

/// Number literals with an optional exponent (`2`, `0.5`, `.5`, `1e-3`, `2.5E+2`); exmex's
/// own matcher stops before the exponent.
#[derive(Clone, Debug)]
pub struct SciNumber;

impl MatchLiteral for SciNumber {
    fn is_literal(text: &str) -> Option<&str> {
        let b = text.as_bytes();
        let digits = |mut i: usize| {
            while i < b.len() && b[i].is_ascii_digit() {
                i += 1;
            }
            i
        };
        let int_end = digits(0);
        let mut end = int_end;
        if end < b.len() && b[end] == b'.' {
            end = digits(end + 1);
        }
        if end == 0 || (int_end == 0 && end == 1) {
            return None;
        }
        if end < b.len() && (b[end] == b'e' || b[end] == b'E') {
            let mut i = end + 1;
            if i < b.len() && (b[i] == b'+' || b[i] == b'-') {
                i += 1;
            }
            let j = digits(i);
            if j > i {
                end = j;
            }
        }
        Some(&text[..end])
    }
}

type Flat = FlatEx<f64, FloatOpsFactory<f64>, SciNumber>;

static PARSES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// How many expressions this process has parsed: a long expression is compiled once per
/// design, never per sample (tests check it).
pub fn parse_count() -> usize {
    PARSES.load(std::sync::atomic::Ordering::Relaxed)
}

/// A parsed numeric expression over a fixed list of variables, compiled once (exmex's flat
/// form) and evaluated per sample without parsing again.
#[derive(Debug, Clone)]
pub struct Expr {
    text: String,
    flat: Flat,
    /// For each of exmex's (alphabetical) variables, its position in the caller's list.
    order: Vec<usize>,
}

impl Expr {
    /// Parses `text`, allowing only the variables in `vars` (in the order `eval` takes them).
    pub fn parse(text: &str, vars: &[&str]) -> Result<Self, ExprError> {
        PARSES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let flat = Flat::parse(text).map_err(|e| ExprError::Parse {
            text: text.to_string(),
            message: e.to_string(),
        })?;
        let mut order = Vec::new();
        for name in flat.var_names() {
            match vars.iter().position(|v| v == name) {
                Some(i) => order.push(i),
                None => {
                    return Err(ExprError::UnknownVariable {
                        text: text.to_string(),
                        name: name.clone(),
                        allowed: vars.join(", "),
                    })
                }
            }
        }
        Ok(Expr {
            text: text.to_string(),
            flat,
            order,
        })
    }

    /// The expression's text.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// Evaluates with `values` in the order of the `vars` given to `parse` (NaN on failure).
    #[inline]
    pub fn eval(&self, values: &[f64]) -> f64 {
        let mut buf = [0.0f64; 8];
        let n = self.order.len().min(8);
        for (b, &o) in buf.iter_mut().zip(&self.order) {
            *b = values[o];
        }
        self.flat.eval(&buf[..n]).unwrap_or(f64::NAN)
    }

    /// True when the expression uses no variables (a constant).
    pub fn is_constant(&self) -> bool {
        self.order.is_empty()
    }
}

/// A boolean condition: comparisons of expressions joined by `&&` and `||` (`&&` binds tighter).
#[derive(Debug, Clone)]
pub struct Condition {
    any: Vec<Vec<(Expr, Cmp, Expr)>>,
}

#[derive(Debug, Clone, Copy)]
enum Cmp {
    Lt,
    Le,
    Gt,
    Ge,
}

impl Condition {
    /// Parses e.g. `u < 0.3 && (v - 0.5)^2 + (w - 0.5)^2 <= 0.04 || w > 0.9`.
    pub fn parse(text: &str, vars: &[&str]) -> Result<Self, ExprError> {
        let mut any = Vec::new();
        for alt in text.split("||") {
            let mut all = Vec::new();
            for atom in alt.split("&&") {
                let (pos, op, len) = ["<=", ">=", "<", ">"]
                    .iter()
                    .filter_map(|op| atom.find(op).map(|p| (p, *op, op.len())))
                    .min_by_key(|x| (x.0, std::cmp::Reverse(x.2)))
                    .ok_or_else(|| ExprError::Parse {
                        text: atom.trim().to_string(),
                        message: "expected a comparison (<, <=, >, >=)".into(),
                    })?;
                let cmp = match op {
                    "<=" => Cmp::Le,
                    ">=" => Cmp::Ge,
                    "<" => Cmp::Lt,
                    _ => Cmp::Gt,
                };
                let lhs = Expr::parse(atom[..pos].trim(), vars)?;
                let rhs = Expr::parse(atom[pos + len..].trim(), vars)?;
                all.push((lhs, cmp, rhs));
            }
            any.push(all);
        }
        Ok(Condition { any })
    }

    /// Evaluates the condition.
    pub fn eval(&self, values: &[f64]) -> bool {
        self.any.iter().any(|all| {
            all.iter().all(|(l, c, r)| {
                let (a, b) = (l.eval(values), r.eval(values));
                match c {
                    Cmp::Lt => a < b,
                    Cmp::Le => a <= b,
                    Cmp::Gt => a > b,
                    Cmp::Ge => a >= b,
                }
            })
        })
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn variables_in_caller_order() {
        let e = Expr::parse("w - 2*u + 10*v", &["u", "v", "w"]).unwrap();
        assert_eq!(e.eval(&[1.0, 2.0, 3.0]), 3.0 - 2.0 + 20.0);
        let f = Expr::parse("abs(u-v) + abs(v-w) + abs(u-w)", &["u", "v", "w"]).unwrap();
        assert!((f.eval(&[0.1, 0.5, 0.2]) - 0.8).abs() < 1e-12);
        assert!(matches!(
            Expr::parse("x + u", &["u", "v", "w"]),
            Err(ExprError::UnknownVariable { .. })
        ));
        assert!(matches!(
            Expr::parse("u +* )", &["u"]),
            Err(ExprError::Parse { .. })
        ));
        assert!(Expr::parse("0.25", &["u"]).unwrap().is_constant());
    }

    #[test]
    fn scientific_notation() {
        let vars = ["u", "v", "w"];
        for (text, want) in [
            ("1e-3*u", 2e-3),
            ("2.5E+2 + u", 252.0),
            ("1E1*w", 30.0),
            (".5e1", 5.0),
            ("3e2-1", 299.0),
            ("exp(u)", 2f64.exp()),
        ] {
            let e = Expr::parse(text, &vars).unwrap_or_else(|e| panic!("{text}: {e}"));
            assert!((e.eval(&[2.0, 0.0, 3.0]) - want).abs() < 1e-12, "{text}");
        }
        assert!(Expr::parse("1e", &vars).is_err());
    }

    #[test]
    fn conditions() {
        let c = Condition::parse("u < 0.3 && v >= 0.5 || w > 0.9", &["u", "v", "w"]).unwrap();
        assert!(c.eval(&[0.2, 0.5, 0.0]));
        assert!(!c.eval(&[0.4, 0.5, 0.0]));
        assert!(c.eval(&[0.4, 0.0, 0.95]));
        assert!(Condition::parse("u + 1", &["u"]).is_err());
    }
}
