//! Which thresholds keep every cell complete: the connectivity of both phases of a TPMS on
//! its periodic unit cell, scanned over thresholds, and the valid ranges derived from it for
//! the types without published ones.

use std::f64::consts::TAU;

use serde::Serialize;

use super::porosity::PorosityCurve;
use super::{AxisTrig, TpmsKind};

impl TpmsKind {
    /// The pore and rod valid range of the types without published ones, derived by
    /// [`topology_scan`] and kept here (a test re-derives them).
    pub(super) fn derived_range(self) -> (f64, f64) {
        match self {
            TpmsKind::Neovius => DERIVED[0].1,
            TpmsKind::FischerKochS => DERIVED[1].1,
            TpmsKind::Frd => DERIVED[2].1,
            TpmsKind::Lidinoid => DERIVED[3].1,
            TpmsKind::SplitP => DERIVED[4].1,
            TpmsKind::I2Y => DERIVED[5].1,
            TpmsKind::TubularP => DERIVED[6].1,
            TpmsKind::TubularG => DERIVED[7].1,
            _ => (0.0, 0.0),
        }
    }
}

/// The derived pore and rod ranges (see [`derive_valid_range`]; 48^3 grid, 400 thresholds).
/// The same rule gives P +-0.75, D +-0.55, G +-1.1 and I-WP +-2.35 against Table 1's +-0.8,
/// +-0.6, +-0.8 and +-2.0: it matches the published ranges of P and D and is wider than the
/// authors' choice for G and I-WP.
pub const DERIVED: [(TpmsKind, (f64, f64)); 8] = [
    (TpmsKind::Neovius, (-0.55, 0.55)),
    (TpmsKind::FischerKochS, (-0.55, 0.55)),
    (TpmsKind::Frd, (-0.85, 0.75)),
    (TpmsKind::Lidinoid, (-0.1, 0.1)),
    (TpmsKind::SplitP, (-0.8, 0.4)),
    (TpmsKind::I2Y, (1.05, 1.3)),
    (TpmsKind::TubularP, (-17.45, -1.95)),
    (TpmsKind::TubularG, (-24.75, -2.3)),
];

/// The connectivity of both phases of a TPMS at one threshold, on the periodic unit cell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PhaseTopology {
    /// The threshold C.
    pub c: f64,
    /// Connected components of {psi >= C} (the pore structure's material).
    pub solid_components: usize,
    /// Connected components of {psi < C}.
    pub void_components: usize,
    /// Both phases are a single component that continues through the cell's faces in all
    /// three directions (its periodic loops span 3 dimensions).
    pub complete: bool,
}

/// Scans thresholds from the minimum to the maximum of psi on an `n`^3 periodic grid and
/// reports each phase's connectivity: topology changes show where the critical values lie.
pub fn topology_scan(kind: TpmsKind, n: usize, steps: usize) -> Vec<PhaseTopology> {
    let n = n.max(8);
    let t: Vec<AxisTrig> = (0..n)
        .map(|i| AxisTrig::new(TAU * i as f64 / n as f64))
        .collect();
    let mut psi = Vec::with_capacity(n * n * n);
    for x in &t {
        for y in &t {
            for z in &t {
                psi.push(kind.psi_trig(*x, *y, *z));
            }
        }
    }
    let (lo, hi) = psi
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    (1..steps)
        .map(|i| {
            let c = lo + (hi - lo) * i as f64 / steps as f64;
            let (sc, sd) = periodic_components(&psi, n, |v| v >= c);
            let (vc, vd) = periodic_components(&psi, n, |v| v < c);
            PhaseTopology {
                c,
                solid_components: sc,
                void_components: vc,
                complete: sc == 1 && vc == 1 && sd == 3 && vd == 3,
            }
        })
        .collect()
}

/// The widest interval of thresholds around the median of psi where both phases are complete,
/// as (low, high), from a scan; `None` if there is none.
pub fn complete_interval(scan: &[PhaseTopology], median: f64) -> Option<(f64, f64)> {
    let mid = scan
        .iter()
        .enumerate()
        .min_by(|a, b| (a.1.c - median).abs().total_cmp(&(b.1.c - median).abs()))?
        .0;
    if !scan[mid].complete {
        return None;
    }
    let (mut a, mut b) = (mid, mid);
    while a > 0 && scan[a - 1].complete {
        a -= 1;
    }
    while b + 1 < scan.len() && scan[b + 1].complete {
        b += 1;
    }
    Some((scan[a].c, scan[b].c))
}

/// The margin kept inside the complete interval: a fraction of its half-width at each end.
pub const DERIVED_MARGIN: f64 = 0.2;

/// A valid range derived from connectivity: the complete interval and the range kept in it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DerivedRange {
    /// The widest interval of thresholds around the median of psi where both phases are
    /// complete (see [`complete_interval`]).
    pub complete: (f64, f64),
    /// That interval shrunk by [`DERIVED_MARGIN`] of its half-width at each end and rounded
    /// inward to 0.05: the valid pore/rod range.
    pub valid: (f64, f64),
}

/// Derives a valid pore/rod range: the complete interval around the median of psi (both
/// phases one component, periodic in all three directions; when the median's is not, the
/// widest complete interval), shrunk by [`DERIVED_MARGIN`] of its half-width at each end and
/// rounded inward to 0.05. `None` when no complete interval is found at this resolution.
pub fn derive_valid_range(kind: TpmsKind, n: usize, steps: usize) -> Option<DerivedRange> {
    let scan = topology_scan(kind, n, steps);
    let median = PorosityCurve::new(kind, 48).median();
    // Around the median; else (I2-Y, whose pore phase is two networks below C = 1) the
    // widest complete interval anywhere.
    let (a, b) = complete_interval(&scan, median).or_else(|| {
        scan.iter()
            .filter(|s| s.complete)
            .filter_map(|s| complete_interval(&scan, s.c))
            .max_by(|x, y| (x.1 - x.0).total_cmp(&(y.1 - y.0)))
    })?;
    let half = 0.5 * (b - a);
    let (lo, hi) = (a + DERIVED_MARGIN * half, b - DERIVED_MARGIN * half);
    Some(DerivedRange {
        complete: (a, b),
        valid: ((lo * 20.0).ceil() / 20.0, (hi * 20.0).floor() / 20.0),
    })
}

/// Connected components of the nodes where `inside` holds, 6-connected on the periodic grid,
/// and the largest rank of the periodic loops of any component (3: it continues in all three
/// directions). Union-find that tracks, for each node, how many periods it lies from its root.
fn periodic_components(psi: &[f64], n: usize, inside: impl Fn(f64) -> bool) -> (usize, usize) {
    let total = n * n * n;
    let mut parent: Vec<u32> = (0..total as u32).collect();
    let mut shift: Vec<[i32; 3]> = vec![[0; 3]; total];
    let mut loops: Vec<Vec<[i64; 3]>> = vec![Vec::new(); total];
    fn find(parent: &mut [u32], shift: &mut [[i32; 3]], x: u32) -> (u32, [i32; 3]) {
        // Walk up summing shifts, then point every node on the path straight at the root.
        let mut root = x;
        let mut total = [0i32; 3];
        while parent[root as usize] != root {
            let s = shift[root as usize];
            total = [total[0] + s[0], total[1] + s[1], total[2] + s[2]];
            root = parent[root as usize];
        }
        let mut node = x;
        let mut rest = total;
        while parent[node as usize] != node {
            let next = parent[node as usize];
            let s = shift[node as usize];
            parent[node as usize] = root;
            shift[node as usize] = rest;
            rest = [rest[0] - s[0], rest[1] - s[1], rest[2] - s[2]];
            node = next;
        }
        (root, total)
    }
    let add_loop = |set: &mut Vec<[i64; 3]>, v: [i64; 3]| {
        if v == [0; 3] || set.len() >= 3 {
            return;
        }
        let independent = match set.len() {
            0 => true,
            1 => {
                let a = set[0];
                let c = [
                    a[1] * v[2] - a[2] * v[1],
                    a[2] * v[0] - a[0] * v[2],
                    a[0] * v[1] - a[1] * v[0],
                ];
                c != [0; 3]
            }
            _ => {
                let (a, b) = (set[0], set[1]);
                let c = [
                    a[1] * b[2] - a[2] * b[1],
                    a[2] * b[0] - a[0] * b[2],
                    a[0] * b[1] - a[1] * b[0],
                ];
                c[0] * v[0] + c[1] * v[1] + c[2] * v[2] != 0
            }
        };
        if independent {
            set.push(v);
        }
    };
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let a = (i * n + j) * n + k;
                if !inside(psi[a]) {
                    continue;
                }
                for axis in 0..3 {
                    let mut q = [i, j, k];
                    let mut wrap = [0i32; 3];
                    q[axis] += 1;
                    if q[axis] == n {
                        q[axis] = 0;
                        wrap[axis] = 1;
                    }
                    let b = (q[0] * n + q[1]) * n + q[2];
                    if !inside(psi[b]) {
                        continue;
                    }
                    let (ra, sa) = find(&mut parent, &mut shift, a as u32);
                    let (rb, sb) = find(&mut parent, &mut shift, b as u32);
                    // Lifted: L(b) = L(a) + step + wrap; shift s = periods from the node to its root.
                    let cyc = [
                        sa[0] + wrap[0] - sb[0],
                        sa[1] + wrap[1] - sb[1],
                        sa[2] + wrap[2] - sb[2],
                    ];
                    if ra == rb {
                        let v = [cyc[0] as i64, cyc[1] as i64, cyc[2] as i64];
                        add_loop(&mut loops[ra as usize], v);
                    } else {
                        // Hang rb under ra: shift(rb) = periods from rb to ra.
                        parent[rb as usize] = ra;
                        shift[rb as usize] = cyc;
                        let moved = std::mem::take(&mut loops[rb as usize]);
                        for v in moved {
                            add_loop(&mut loops[ra as usize], v);
                        }
                    }
                }
            }
        }
    }
    let mut components = 0;
    let mut rank = 0;
    for x in 0..total {
        if inside(psi[x]) && parent[x] as usize == x {
            components += 1;
            rank = rank.max(loops[x].len());
        }
    }
    (components, rank)
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::tpms::Structure;

    #[test]
    fn connectivity_finds_the_published_critical_values_and_the_derived_ranges() {
        // SPEC.md: topology changes at +-1 (P), +-0.71 (D), +-1.41 (G), -3 and 3 (I-WP).
        for (kind, crit) in [
            (TpmsKind::P, 1.0),
            (TpmsKind::D, 0.71),
            (TpmsKind::G, 1.41),
            (TpmsKind::Iwp, 3.0),
        ] {
            let scan = topology_scan(kind, 32, 240);
            let (a, b) = complete_interval(&scan, 0.0).unwrap();
            let tol = 0.04 + 0.04 * crit;
            assert!(
                (a + crit).abs() < tol && (b - crit).abs() < tol,
                "{kind:?}: [{a}, {b}] vs +-{crit}"
            );
            let (lo, hi) = kind.valid_range(Structure::Pore);
            assert!(
                a < lo && hi < b,
                "{kind:?}: Table 1's range lies inside the complete interval"
            );
        }
        for (kind, (lo, hi)) in DERIVED {
            let (dl, dh) = derive_valid_range(kind, 32, 240).unwrap().valid;
            // A coarser scan than the table's (48^3, 400 steps): within a step of 0.05, or 1 %
            // of the range for the tubular types, whose psi spans 60.
            let tol = 0.05 + 0.01 * (hi - lo) + 1e-9;
            assert!(
                (dl - lo).abs() <= tol && (dh - hi).abs() <= tol,
                "{kind:?}: [{dl}, {dh}] vs [{lo}, {hi}]"
            );
            let sheet = kind.valid_range(Structure::Sheet { thickness: 0.2 });
            assert!((sheet.0 - (lo + 0.2)).abs() < 1e-9 && sheet.1 == hi);
        }
    }
}
