//! Slivers: triangles of zero area in the part whose three vertices are distinct. A triangle
//! of the parameter cube can map to one where the TBSS happens to put its middle vertex on
//! the line through the other two (seen on `bent-beam` with the authors' gyroid, whose
//! crossings at t and 1 - t along two edges of a face square land on one chord of the bend).
//! The check counts them as degenerate and the run refuses the mesh. They are removed here by
//! flipping the sliver's longest edge with the triangle across it: the middle vertex lies on
//! that edge, so the two new triangles cover exactly the neighbour's, and the surface, its
//! volume and its closedness are unchanged.
//!
//! Only a neighbour in the same slab of the grid is used, so that a mesh held whole and one
//! made batch by batch (whole slabs each) get the same flips on any thread count. A sliver
//! whose neighbour is in another slab, or whose flip would make a sliver, an edge that is
//! there already or (within rounding) a triangle facing the other way, stays, and the check
//! refuses it as before.

use std::collections::HashMap;

use glam::DVec3;
use rayon::prelude::*;

/// Directed edges (from, to) and the first triangle with each.
type Edges = HashMap<(u32, u32), usize>;

/// One flip: the sliver and its neighbour (indices into the triangles) and their new corners.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Flip {
    /// The sliver's index, and its new corners.
    pub sliver: (usize, [u32; 3]),
    /// The neighbour's index, and its new corners.
    pub neighbour: (usize, [u32; 3]),
}

impl Flip {
    /// Writes the two new triangles into `triangles`, reversed when `reverse` (for the
    /// parameter mesh of a left-handed TBSS, whose triangles are the part's reversed).
    pub fn apply(&self, triangles: &mut [[u32; 3]], reverse: bool) {
        for (i, t) in [self.sliver, self.neighbour] {
            triangles[i] = if reverse { [t[0], t[2], t[1]] } else { t };
        }
    }
}

/// Applies `flips` to a mesh's triangles and, when it is given, to its parameter mesh's, whose
/// triangles are the mesh's reversed when `reversed` (a left-handed TBSS).
pub fn apply_flips(
    flips: &[Flip],
    triangles: &mut [[u32; 3]],
    mut param: Option<&mut [[u32; 3]]>,
    reversed: bool,
) {
    for f in flips {
        f.apply(triangles, false);
        if let Some(p) = param.as_deref_mut() {
            f.apply(p, reversed);
        }
    }
}

/// The squared doubled area of the triangle (a, b, c).
fn doubled_area_sq(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    (b - a).cross(c - a).length_squared()
}

/// The flips that remove the slivers of `triangles` (squared doubled area at most `bound`,
/// the checks' [`super::degenerate_bound`] for the part's box, and three distinct ids), each with the triangle across its longest edge in the same slab:
/// slab `s` holds the triangles `slab_ends[s - 1]..slab_ends[s]` (from 0; the ends ascend and
/// the last is `triangles.len()`). `position` gives a vertex's position in the part. Flips
/// are found in the order of their slivers; no triangle takes part in two.
pub fn sliver_flips(
    position: &(dyn Fn(u32) -> DVec3 + Sync),
    triangles: &[[u32; 3]],
    slab_ends: &[usize],
    bound: f64,
) -> Vec<Flip> {
    let area = |t: [u32; 3]| doubled_area_sq(position(t[0]), position(t[1]), position(t[2]));
    let is_sliver = |t: [u32; 3]| t[0] != t[1] && t[1] != t[2] && t[0] != t[2] && area(t) <= bound;
    let slivers: Vec<usize> = triangles
        .par_iter()
        .enumerate()
        .filter(|&(_, &t)| is_sliver(t))
        .map(|(i, _)| i)
        .collect();
    let mut used = std::collections::HashSet::new();
    let mut flips = Vec::new();
    // The directed edges of the slab of the slivers at hand, and the first triangle with each
    // (made once per slab that has slivers: they come in order).
    let mut slab_edges: Option<(usize, Edges)> = None;
    for &i in &slivers {
        if used.contains(&i) {
            continue;
        }
        // The slab's triangles.
        let s = slab_ends.partition_point(|&e| e <= i);
        let (lo, hi) = (
            if s == 0 { 0 } else { slab_ends[s - 1] },
            slab_ends.get(s).copied().unwrap_or(triangles.len()),
        );
        if slab_edges.as_ref().map(|(at, _)| *at) != Some(s) {
            let mut edges = HashMap::with_capacity(3 * (hi - lo));
            for (k, t) in triangles[lo..hi].iter().enumerate() {
                for e in 0..3 {
                    edges.entry((t[e], t[(e + 1) % 3])).or_insert(lo + k);
                }
            }
            slab_edges = Some((s, edges));
        }
        let edges = &slab_edges.as_ref().expect("made above").1;
        // The sliver as (x, y, z) with x -> y its longest edge.
        let t = triangles[i];
        let len = |k: usize| (position(t[(k + 1) % 3]) - position(t[k])).length_squared();
        let k = (0..3).fold(0, |best, k| if len(k) > len(best) { k } else { best });
        let (x, y, z) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
        // The triangle across it, (y, x, w).
        let Some(&j) = edges.get(&(y, x)) else {
            continue;
        };
        let n = triangles[j];
        let Some(w) = n.into_iter().find(|&v| v != x && v != y) else {
            continue;
        };
        if j == i || used.contains(&j) || is_sliver(n) || w == z {
            continue;
        }
        // The new diagonal z - w must not be an edge already.
        if edges.contains_key(&(z, w)) || edges.contains_key(&(w, z)) {
            continue;
        }
        // The quad x -> w -> y -> z cut along z - w instead of x - y.
        let new = [[x, w, z], [w, y, z]];
        let [px, py, pw] = [x, y, w].map(position);
        let normal = (px - py).cross(pw - py);
        let keeps = |t: [u32; 3]| {
            let [a, b, c] = t.map(position);
            let m = (b - a).cross(c - a);
            m.length_squared() > bound && m.dot(normal) > 0.0
        };
        if !new.iter().all(|&t| keeps(t)) {
            continue;
        }
        used.insert(i);
        used.insert(j);
        flips.push(Flip {
            sliver: (i, new[0]),
            neighbour: (j, new[1]),
        });
    }
    flips
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::mesh::{degenerate_bound, Mesh};

    /// The bound for a part whose box diagonal is under 10.
    fn bound() -> f64 {
        degenerate_bound(100.0)
    }

    /// A closed tetrahedron whose side (0, 1, 3) is split at vertex 4, the middle of its edge
    /// 0 - 1, closed by the sliver (0, 1, 4) against the base (0, 2, 1).
    fn with_sliver() -> Mesh {
        Mesh {
            positions: vec![
                DVec3::new(0.0, 0.0, 0.0),
                DVec3::new(2.0, 0.0, 0.0),
                DVec3::new(1.0, 2.0, 0.0),
                DVec3::new(1.0, 1.0, 2.0),
                DVec3::new(1.0, 0.0, 0.0),
            ],
            triangles: vec![
                [0, 2, 1],
                [0, 4, 3],
                [4, 1, 3],
                [1, 2, 3],
                [2, 0, 3],
                [0, 1, 4],
            ],
        }
    }

    fn flips(m: &Mesh, slab_ends: &[usize]) -> Vec<Flip> {
        let p = |i: u32| m.positions[i as usize];
        sliver_flips(&p, &m.triangles, slab_ends, bound())
    }

    #[test]
    fn a_sliver_is_flipped_with_its_neighbour_and_the_solid_stays_the_same() {
        let mut m = with_sliver();
        let before = m.check();
        assert!(before.closed);
        assert_eq!(before.degenerate_triangles, 1);
        let f = flips(&m, &[m.triangles.len()]);
        assert_eq!(
            f,
            vec![Flip {
                sliver: (5, [0, 2, 4]),
                neighbour: (0, [2, 1, 4]),
            }]
        );
        // Seen in the volume's own pass, which gives the volume's bits.
        let (volume, seen) = m.signed_volume_and_slivers(bound());
        assert!(seen && volume.to_bits() == m.signed_volume().to_bits());
        for f in &f {
            f.apply(&mut m.triangles, false);
        }
        let (volume, seen) = m.signed_volume_and_slivers(bound());
        assert!(!seen && volume.to_bits() == m.signed_volume().to_bits());
        let after = m.check();
        assert!(after.ok, "{after:?}");
        assert_eq!(after.degenerate_triangles, 0);
        assert_eq!(after.triangles, before.triangles);
        assert!((after.volume - before.volume).abs() <= 1e-15 * before.volume);
        assert!((after.area - before.area).abs() <= 1e-15 * before.area);
        // Reversed, for the parameter mesh of a left-handed TBSS.
        let mut t = with_sliver().triangles;
        f[0].apply(&mut t, true);
        assert_eq!((t[5], t[0]), ([0, 4, 2], [2, 4, 1]));
    }

    #[test]
    fn a_neighbour_in_another_slab_is_not_used() {
        let m = with_sliver();
        // The base alone in the first slab, the sliver in the second.
        assert!(flips(&m, &[1, m.triangles.len()]).is_empty());
        // Both in the second.
        assert_eq!(flips(&m, &[0, m.triangles.len()]).len(), 1);
    }

    #[test]
    fn a_flip_onto_an_edge_that_exists_is_not_made() {
        // Vertex 4 beyond 1 on the line 0 - 1: the sliver's longest edge is now 4 - 0, whose
        // neighbour (0, 4, 3) would be cut along 1 - 3, an edge of (4, 1, 3) and (1, 2, 3).
        let mut m = with_sliver();
        m.positions[4] = DVec3::new(3.0, 0.0, 0.0);
        assert_eq!(m.check().degenerate_triangles, 1);
        assert!(flips(&m, &[m.triangles.len()]).is_empty());
    }

    #[test]
    fn no_slivers_no_flips() {
        let mut m = with_sliver();
        m.positions[4] = DVec3::new(1.0, -0.5, 0.0);
        assert!(flips(&m, &[m.triangles.len()]).is_empty());
    }
}
