//! Clamped knot vectors, span search and B-spline basis functions with derivatives
//! (The NURBS Book, algorithms A2.1, A2.2 and A2.3).

use super::{BSplineError, Result};

/// The highest polynomial degree a [`KnotVector`] accepts.
pub const MAX_DEGREE: usize = 7;

/// A validated, clamped knot vector on `[0, 1]` with its polynomial degree.
///
/// Clamped means the first `degree + 1` knots equal the first knot and the last `degree + 1`
/// equal the last; the parameter domain is `[knots[degree], knots[n]]` where `n` is the number of
/// basis functions. Knots that differ from 0 or 1 by less than `1e-9` are accepted as clamped
/// (the authors' files print six digits).
#[derive(Debug, Clone, PartialEq)]
pub struct KnotVector {
    degree: usize,
    knots: Vec<f64>,
    /// Spans per unit parameter: the first guess of `find_span`, exact for uniform knots.
    spans_per_unit: f64,
}

impl KnotVector {
    /// Validates `knots` for `n_basis` basis functions of degree `degree`.
    ///
    /// Fails when the degree is outside 1..=7, the length is not `n_basis + degree + 1`, a knot is
    /// not finite, the knots decrease, the ends are not clamped, or the domain is empty.
    pub fn new(degree: usize, knots: Vec<f64>) -> Result<Self> {
        if degree == 0 || degree > MAX_DEGREE {
            return Err(BSplineError::UnsupportedDegree { degree });
        }
        if knots.len() < 2 * (degree + 1) {
            return Err(BSplineError::KnotCount {
                expected: 2 * (degree + 1),
                found: knots.len(),
            });
        }
        if let Some(index) = knots.iter().position(|k| !k.is_finite()) {
            return Err(BSplineError::NonFiniteKnot { index });
        }
        if let Some(index) = knots.windows(2).position(|w| w[1] < w[0]) {
            return Err(BSplineError::DecreasingKnots {
                index: index + 1,
                previous: knots[index],
                value: knots[index + 1],
            });
        }
        let first = knots[0];
        let last = knots[knots.len() - 1];
        let tol = 1e-9 * (last - first).abs().max(1.0);
        let n = knots.len();
        let clamped_start = knots[..=degree].iter().all(|k| (k - first).abs() <= tol);
        let clamped_end = knots[n - degree - 1..]
            .iter()
            .all(|k| (k - last).abs() <= tol);
        if !clamped_start || !clamped_end {
            return Err(BSplineError::NotClamped { degree });
        }
        if last - first <= tol {
            return Err(BSplineError::EmptyDomain);
        }
        // Inner knots of multiplicity > degree would make the basis discontinuous.
        let mut run = 1;
        for i in degree + 1..n - degree - 1 {
            if knots[i] == knots[i - 1] {
                run += 1;
                if run > degree {
                    return Err(BSplineError::KnotMultiplicity { index: i, degree });
                }
            } else {
                run = 1;
            }
        }
        let mut knots = knots;
        // Snap the clamped ends exactly, so that evaluation at the domain ends is exact.
        for k in knots[..=degree].iter_mut() {
            *k = first;
        }
        for k in knots[n - degree - 1..].iter_mut() {
            *k = last;
        }
        let nb = knots.len() - degree - 1;
        let spans_per_unit = (nb - degree) as f64 / (last - first);
        Ok(Self {
            degree,
            knots,
            spans_per_unit,
        })
    }

    /// Builds the validated knot vector for `n_basis` functions of degree `degree` and checks its
    /// length.
    pub fn with_count(degree: usize, n_basis: usize, knots: Vec<f64>) -> Result<Self> {
        if knots.len() != n_basis + degree + 1 {
            return Err(BSplineError::KnotCount {
                expected: n_basis + degree + 1,
                found: knots.len(),
            });
        }
        Self::new(degree, knots)
    }

    /// A clamped uniform knot vector on `[0, 1]` with `n_basis` functions of degree `degree`.
    pub fn clamped_uniform(degree: usize, n_basis: usize) -> Result<Self> {
        if n_basis <= degree {
            return Err(BSplineError::KnotCount {
                expected: 2 * (degree + 1),
                found: n_basis + degree + 1,
            });
        }
        let spans = n_basis - degree;
        let mut knots = vec![0.0; degree + 1];
        knots.extend((1..spans).map(|i| i as f64 / spans as f64));
        knots.extend(std::iter::repeat_n(1.0, degree + 1));
        Self::new(degree, knots)
    }

    /// The same basis on [0, 1]: knots mapped linearly from the domain onto the unit interval.
    pub fn rescaled_to_unit(&self) -> KnotVector {
        let (lo, hi) = self.domain();
        let knots: Vec<f64> = self
            .knots
            .iter()
            .map(|&k| ((k - lo) / (hi - lo)).clamp(0.0, 1.0))
            .collect();
        KnotVector::new(self.degree, knots)
            .expect("an affine image of a valid knot vector is valid")
    }

    /// The polynomial degree.
    pub fn degree(&self) -> usize {
        self.degree
    }

    /// The knot values.
    pub fn knots(&self) -> &[f64] {
        &self.knots
    }

    /// The number of basis functions (control points along this direction).
    pub fn n_basis(&self) -> usize {
        self.knots.len() - self.degree - 1
    }

    /// The parameter domain `[knots[p], knots[n]]`.
    pub fn domain(&self) -> (f64, f64) {
        (self.knots[self.degree], self.knots[self.n_basis()])
    }

    /// The distinct knot values from the start to the end of the domain (span boundaries).
    pub fn breakpoints(&self) -> Vec<f64> {
        let mut b: Vec<f64> = Vec::new();
        for &k in &self.knots[self.degree..=self.n_basis()] {
            if b.last() != Some(&k) {
                b.push(k);
            }
        }
        b
    }

    /// Greville abscissae: the averages of `degree` consecutive knots, one per basis function.
    /// A spline whose control values are these abscissae is the identity function.
    pub fn greville(&self) -> Vec<f64> {
        let p = self.degree;
        (0..self.n_basis())
            .map(|i| self.knots[i + 1..=i + p].iter().sum::<f64>() / p as f64)
            .collect()
    }

    /// The knot span index `i` with `knots[i] <= u < knots[i+1]` (A2.1), clamped to the domain;
    /// `u` at the domain's end maps to the last non-empty span.
    #[inline]
    pub fn find_span(&self, u: f64) -> usize {
        let p = self.degree;
        let n = self.n_basis();
        let k = &self.knots;
        if u >= k[n] {
            // Last non-empty span.
            let mut i = n - 1;
            while i > p && k[i] == k[i + 1] {
                i -= 1;
            }
            return i;
        }
        if u <= k[p] {
            return p;
        }
        // Guess from a uniform spacing, then step to the right span; exact in one step for
        // (nearly) uniform knots, binary search otherwise.
        let guess = p + ((u - k[p]) * self.spans_per_unit) as usize;
        let mut i = guess.min(n - 1);
        for _ in 0..2 {
            if u < k[i] {
                i -= 1;
            } else if u >= k[i + 1] {
                i += 1;
            } else {
                return i;
            }
        }
        if k[i] <= u && u < k[i + 1] {
            return i;
        }
        // Binary search on k[p..=n] for the span.
        let mut lo = p;
        let mut hi = n;
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if u < k[mid] {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        lo
    }

    /// Fills `out[0..=p]` with the non-zero basis functions `N_{span-p..=span, p}(u)` (A2.2).
    /// Degrees 1 to 3 get the loop with their degree as a constant, which the compiler
    /// unrolls (the map evaluates three per vertex): the same operations, the same bits.
    #[inline]
    pub fn basis_funs(&self, span: usize, u: f64, out: &mut [f64]) {
        match self.degree {
            1 => self.basis_funs_of(1, span, u, out),
            2 => self.basis_funs_of(2, span, u, out),
            3 => self.basis_funs_of(3, span, u, out),
            p => self.basis_funs_of(p, span, u, out),
        }
    }

    /// [`KnotVector::basis_funs`] of degree `p` (the vector's), the knots and `out`
    /// bounds-checked once.
    #[inline(always)]
    fn basis_funs_of(&self, p: usize, span: usize, u: f64, out: &mut [f64]) {
        // k[i] is knot span + 1 - p + i.
        let k = &self.knots[span + 1 - p..=span + p];
        let out = &mut out[..=p];
        let mut left = [0.0; MAX_DEGREE + 1];
        let mut right = [0.0; MAX_DEGREE + 1];
        out[0] = 1.0;
        for j in 1..=p {
            left[j] = u - k[p - j];
            right[j] = k[p - 1 + j] - u;
            let mut saved = 0.0;
            for r in 0..j {
                let temp = out[r] / (right[r + 1] + left[j - r]);
                out[r] = saved + right[r + 1] * temp;
                saved = left[j - r] * temp;
            }
            out[j] = saved;
        }
    }

    /// Basis functions and their derivatives up to order `n` (A2.3):
    /// `ders[d][r]` is the `d`-th derivative of `N_{span-p+r, p}` at `u`, for `d <= n`.
    /// Derivatives above the degree are zero.
    pub fn ders_basis_funs(&self, span: usize, u: f64, n: usize) -> Vec<Vec<f64>> {
        let w = self.degree + 1;
        let mut flat = vec![0.0; (n + 1) * w];
        self.ders_basis_funs_into(span, u, n, &mut flat);
        flat.chunks(w).map(<[f64]>::to_vec).collect()
    }

    /// [`KnotVector::ders_basis_funs`] into `out`, row after row: `out[d * (p + 1) + r]`
    /// (`out` holds at least `(n + 1) * (p + 1)` values). Its tables are on the stack (the
    /// degree is at most [`MAX_DEGREE`]), so that evaluating at a point allocates nothing.
    pub fn ders_basis_funs_into(&self, span: usize, u: f64, n: usize, out: &mut [f64]) {
        const W: usize = MAX_DEGREE + 1;
        let p = self.degree;
        let w = p + 1;
        let k = &self.knots;
        let mut ndu = [0.0; W * W];
        let mut a = [0.0; 2 * W];
        let (mut left, mut right) = ([0.0; W], [0.0; W]);
        let ndu_at = |j: usize, r: usize| j * w + r;
        ndu[0] = 1.0;
        for j in 1..=p {
            left[j] = u - k[span + 1 - j];
            right[j] = k[span + j] - u;
            let mut saved = 0.0;
            for r in 0..j {
                ndu[ndu_at(j, r)] = right[r + 1] + left[j - r];
                let temp = ndu[ndu_at(r, j - 1)] / ndu[ndu_at(j, r)];
                ndu[ndu_at(r, j)] = saved + right[r + 1] * temp;
                saved = left[j - r] * temp;
            }
            ndu[ndu_at(j, j)] = saved;
        }
        let out = &mut out[..(n + 1) * w];
        out.fill(0.0);
        for j in 0..=p {
            out[j] = ndu[ndu_at(j, p)];
        }
        for r in 0..=p {
            let (mut s1, mut s2) = (0usize, w);
            a[0] = 1.0;
            for kk in 1..=n.min(p) {
                let mut d = 0.0;
                let rk = r as isize - kk as isize;
                let pk = p - kk;
                if r >= kk {
                    a[s2] = a[s1] / ndu[ndu_at(pk + 1, rk as usize)];
                    d = a[s2] * ndu[ndu_at(rk as usize, pk)];
                }
                let j1 = if rk >= -1 { 1 } else { (-rk) as usize };
                let j2 = if r as isize - 1 <= pk as isize {
                    kk - 1
                } else {
                    p - r
                };
                for j in j1..=j2 {
                    let idx = (rk + j as isize) as usize;
                    a[s2 + j] = (a[s1 + j] - a[s1 + j - 1]) / ndu[ndu_at(pk + 1, idx)];
                    d += a[s2 + j] * ndu[ndu_at(idx, pk)];
                }
                if r <= pk {
                    a[s2 + kk] = -a[s1 + kk - 1] / ndu[ndu_at(pk + 1, r)];
                    d += a[s2 + kk] * ndu[ndu_at(r, pk)];
                }
                out[kk * w + r] = d;
                std::mem::swap(&mut s1, &mut s2);
            }
        }
        let mut factor = p as f64;
        for (kk, row) in out.chunks_mut(w).enumerate().take(n.min(p) + 1).skip(1) {
            for v in row.iter_mut() {
                *v *= factor;
            }
            factor *= (p - kk) as f64;
        }
    }

    /// Precomputed spans and basis values (and derivatives up to `order`) at many parameters:
    /// the per-axis table of a tensor-grid evaluation.
    pub fn basis_table(&self, params: &[f64], order: usize) -> BasisTable {
        let p = self.degree;
        let w = p + 1;
        let mut spans = Vec::with_capacity(params.len());
        let mut values = vec![0.0; params.len() * w * (order + 1)];
        let mut d = vec![0.0; (order + 1) * w];
        for (i, &u) in params.iter().enumerate() {
            let span = self.find_span(u);
            spans.push(span - p);
            if order == 0 {
                self.basis_funs(span, u, &mut values[i * w..(i + 1) * w]);
            } else {
                self.ders_basis_funs_into(span, u, order, &mut d);
                for (o, row) in d.chunks(w).enumerate() {
                    let base = (o * params.len() + i) * w;
                    values[base..base + w].copy_from_slice(row);
                }
            }
        }
        BasisTable {
            first: spans,
            width: w,
            count: params.len(),
            values,
        }
    }
}

/// Per-axis basis values at a list of parameters, as used by tensor-grid evaluation.
#[derive(Debug, Clone)]
pub struct BasisTable {
    /// For each parameter, the index of the first non-zero basis function.
    pub first: Vec<usize>,
    /// Number of non-zero basis functions per parameter (degree + 1).
    pub width: usize,
    count: usize,
    values: Vec<f64>,
}

impl BasisTable {
    /// The non-zero values of the `order`-th derivative of the basis at parameter `i`.
    #[inline]
    pub fn values(&self, order: usize, i: usize) -> &[f64] {
        let base = (order * self.count + i) * self.width;
        &self.values[base..base + self.width]
    }

    /// The number of parameters in the table.
    pub fn len(&self) -> usize {
        self.count
    }

    /// True when the table holds no parameters.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use approx::assert_abs_diff_eq;
    use proptest::prelude::*;

    fn kv() -> KnotVector {
        KnotVector::new(3, vec![0., 0., 0., 0., 0.2, 0.5, 0.5, 0.7, 1., 1., 1., 1.]).unwrap()
    }

    #[test]
    fn rejects_bad_vectors() {
        assert!(matches!(
            KnotVector::new(0, vec![0., 1.]),
            Err(BSplineError::UnsupportedDegree { degree: 0 })
        ));
        assert!(matches!(
            KnotVector::new(8, vec![0.; 18]),
            Err(BSplineError::UnsupportedDegree { degree: 8 })
        ));
        assert!(matches!(
            KnotVector::new(2, vec![0., 0., 0., 0.6, 0.4, 1., 1., 1.]),
            Err(BSplineError::DecreasingKnots { index: 4, .. })
        ));
        assert!(matches!(
            KnotVector::new(2, vec![0., 0., 0.1, 0.5, 1., 1., 1.]),
            Err(BSplineError::NotClamped { .. })
        ));
        assert!(matches!(
            KnotVector::new(1, vec![0., 0., f64::NAN, 1., 1.]),
            Err(BSplineError::NonFiniteKnot { index: 2 })
        ));
        assert!(matches!(
            KnotVector::with_count(1, 3, vec![0., 0., 1., 1.]),
            Err(BSplineError::KnotCount { expected: 5, .. })
        ));
    }

    #[test]
    fn span_at_ends_and_repeated_knots() {
        let k = kv();
        assert_eq!(k.find_span(0.0), 3);
        assert_eq!(k.find_span(1.0), 7);
        assert_eq!(k.find_span(0.5), 6);
        assert_eq!(k.find_span(0.49), 4);
        let mut n = [0.0; 4];
        k.basis_funs(7, 1.0, &mut n);
        assert_eq!(n, [0.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn the_unrolled_basis_is_the_general_ones_bits() {
        // Degrees 1 to 3 take the unrolled loops; the degree hidden from the compiler keeps
        // the general ones. Degree 4 is general on both sides.
        for p in 1..=4 {
            let inner = [0.1, 0.25, 0.3, 0.6, 0.9];
            let knots: Vec<f64> = std::iter::repeat_n(0.0, p + 1)
                .chain(inner)
                .chain(std::iter::repeat_n(1.0, p + 1))
                .collect();
            let k = KnotVector::new(p, knots).unwrap();
            for i in 0..=1000 {
                let u = i as f64 / 1000.0 + if i % 7 == 0 { 1e-13 } else { 0.0 };
                let u = u.min(1.0);
                let s = k.find_span(u);
                let (mut a, mut b) = ([0.0; MAX_DEGREE + 1], [0.0; MAX_DEGREE + 1]);
                k.basis_funs(s, u, &mut a);
                k.basis_funs_of(std::hint::black_box(p), s, u, &mut b);
                assert_eq!(
                    a.map(f64::to_bits),
                    b.map(f64::to_bits),
                    "degree {p}, u {u}"
                );
            }
        }
    }

    #[test]
    fn greville_reproduces_identity() {
        let k = kv();
        let g = k.greville();
        for &u in &[0.0, 0.13, 0.5, 0.77, 1.0] {
            let s = k.find_span(u);
            let mut n = [0.0; 4];
            k.basis_funs(s, u, &mut n);
            let x: f64 = (0..4).map(|r| n[r] * g[s - 3 + r]).sum();
            assert_abs_diff_eq!(x, u, epsilon = 1e-14);
        }
    }

    proptest! {
        #[test]
        fn span_search_matches_a_linear_scan(u in 0.0f64..1.0, a in 0.01f64..0.3, b in 0.31f64..0.32, c in 0.33f64..0.99) {
            let k = KnotVector::new(2, vec![0., 0., 0., a, b, b, c, 1., 1., 1.]).unwrap();
            let s = k.find_span(u);
            let knots = k.knots();
            let expected = (2..k.n_basis()).rev().find(|&i| knots[i] <= u && u < knots[i + 1]).unwrap();
            prop_assert_eq!(s, expected);
        }

        #[test]
        fn partition_of_unity_and_nonnegative(u in 0.0f64..=1.0) {
            let k = kv();
            let s = k.find_span(u);
            let mut n = [0.0; 4];
            k.basis_funs(s, u, &mut n);
            prop_assert!((n.iter().sum::<f64>() - 1.0).abs() < 1e-13);
            prop_assert!(n.iter().all(|&v| v >= -1e-15));
            let d = k.ders_basis_funs(s, u, 2);
            for r in 0..4 {
                prop_assert!((d[0][r] - n[r]).abs() < 1e-14);
            }
            // Derivatives of a partition of unity sum to zero.
            prop_assert!(d[1].iter().sum::<f64>().abs() < 1e-10);
            prop_assert!(d[2].iter().sum::<f64>().abs() < 1e-8);
        }

        #[test]
        fn derivatives_match_finite_differences(u in 0.01f64..0.99) {
            let k = kv();
            // Stay away from knots where the second derivative jumps.
            for &knot in &[0.2, 0.5, 0.7] {
                prop_assume!((u - knot).abs() > 1e-3);
            }
            let h = 1e-5;
            let eval = |x: f64| {
                let mut full = vec![0.0; k.n_basis()];
                let s = k.find_span(x);
                let mut n = [0.0; 4];
                k.basis_funs(s, x, &mut n);
                for r in 0..4 { full[s - 3 + r] = n[r]; }
                full
            };
            let s = k.find_span(u);
            let d = k.ders_basis_funs(s, u, 2);
            let (fp, f0, fm) = (eval(u + h), eval(u), eval(u - h));
            for r in 0..4 {
                let i = s - 3 + r;
                let d1 = (fp[i] - fm[i]) / (2.0 * h);
                let d2 = (fp[i] - 2.0 * f0[i] + fm[i]) / (h * h);
                prop_assert!((d1 - d[1][r]).abs() < 1e-6 * (1.0 + d[1][r].abs()));
                prop_assert!((d2 - d[2][r]).abs() < 1e-3 * (1.0 + d[2][r].abs()));
            }
        }
    }
}
