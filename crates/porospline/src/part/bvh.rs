//! A bounding volume hierarchy over a mesh's triangles: axis-aligned boxes split at the median
//! of the longest axis, four triangles at most per leaf. It answers the three questions the
//! part needs: the nearest triangle to a point (within a cutoff), the triangles over a line
//! parallel to z, and the triangles whose boxes meet a box.

use glam::DVec3;

/// Triangles per leaf at most.
const LEAF: usize = 4;

#[derive(Debug, Clone, Copy)]
struct Node {
    lo: DVec3,
    hi: DVec3,
    /// A leaf: `count > 0` triangles from `first` in [`Bvh::order`]; else children `first`
    /// and `first + 1`.
    first: u32,
    count: u32,
}

/// The hierarchy: nodes, and the triangles in leaf order.
#[derive(Debug, Clone, Default)]
pub struct Bvh {
    nodes: Vec<Node>,
    order: Vec<u32>,
}

fn bounds(boxes: &[(DVec3, DVec3)], ids: &[u32]) -> (DVec3, DVec3) {
    ids.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), &i| {
            let b = boxes[i as usize];
            (lo.min(b.0), hi.max(b.1))
        },
    )
}

impl Bvh {
    /// The hierarchy over `triangles` of `positions`.
    pub fn new(positions: &[DVec3], triangles: &[[u32; 3]]) -> Bvh {
        let boxes: Vec<(DVec3, DVec3)> = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| positions[i as usize]);
                (a.min(b).min(c), a.max(b).max(c))
            })
            .collect();
        let mut order: Vec<u32> = (0..triangles.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * triangles.len() / LEAF + 1);
        if triangles.is_empty() {
            return Bvh { nodes, order };
        }
        let (lo, hi) = bounds(&boxes, &order);
        nodes.push(Node {
            lo,
            hi,
            first: 0,
            count: order.len() as u32,
        });
        // Split nodes breadth-first; a node's triangles are order[first..first + count].
        let mut stack = vec![0usize];
        while let Some(n) = stack.pop() {
            let Node {
                first,
                count,
                lo,
                hi,
                ..
            } = nodes[n];
            if count as usize <= LEAF {
                continue;
            }
            let range = first as usize..(first + count) as usize;
            let ids = &mut order[range.clone()];
            let centre = |i: u32| {
                let b = boxes[i as usize];
                b.0 + b.1
            };
            let ext = hi - lo;
            let axis = if ext.x >= ext.y && ext.x >= ext.z {
                0
            } else if ext.y >= ext.z {
                1
            } else {
                2
            };
            let mid = ids.len() / 2;
            ids.select_nth_unstable_by(mid, |&a, &b| centre(a)[axis].total_cmp(&centre(b)[axis]));
            let children = nodes.len() as u32;
            for (s, c) in [
                (first, mid as u32),
                (first + mid as u32, count - mid as u32),
            ] {
                let (lo, hi) = bounds(&boxes, &order[s as usize..(s + c) as usize]);
                nodes.push(Node {
                    lo,
                    hi,
                    first: s,
                    count: c,
                });
            }
            nodes[n] = Node {
                lo,
                hi,
                first: children,
                count: 0,
            };
            stack.push(children as usize);
            stack.push(children as usize + 1);
        }
        Bvh { nodes, order }
    }

    /// The smallest `dist(p, t)` over the triangles t, and that triangle, when it is under
    /// `cutoff` (else `None`). `dist` must be at least the distance from p to t's box.
    pub fn nearest(&self, p: DVec3, cutoff: f64, dist: impl Fn(u32) -> f64) -> Option<(f64, u32)> {
        if self.nodes.is_empty() {
            return None;
        }
        let box_dist = |n: &Node| {
            let d = (n.lo - p).max(p - n.hi).max(DVec3::ZERO);
            d.length()
        };
        let mut best = (cutoff, u32::MAX);
        let mut stack: Vec<(f64, u32)> = Vec::with_capacity(64);
        stack.push((box_dist(&self.nodes[0]), 0));
        while let Some((d, n)) = stack.pop() {
            if d >= best.0 {
                continue;
            }
            let node = &self.nodes[n as usize];
            if node.count > 0 {
                for &t in &self.order[node.first as usize..(node.first + node.count) as usize] {
                    let dt = dist(t);
                    if dt < best.0 {
                        best = (dt, t);
                    }
                }
            } else {
                let (a, b) = (node.first, node.first + 1);
                let (da, db) = (
                    box_dist(&self.nodes[a as usize]),
                    box_dist(&self.nodes[b as usize]),
                );
                // The nearer child is looked at first (pushed last).
                if da <= db {
                    stack.push((db, b));
                    stack.push((da, a));
                } else {
                    stack.push((da, a));
                    stack.push((db, b));
                }
            }
        }
        (best.1 != u32::MAX).then_some(best)
    }

    /// Calls `f` for every triangle whose leaf's box contains the point (x, y) in projection
    /// onto the xy plane: at least every triangle the line through it parallel to z meets.
    pub fn over_column(&self, x: f64, y: f64, mut f: impl FnMut(u32)) {
        self.visit(
            |n| n.lo.x <= x && x <= n.hi.x && n.lo.y <= y && y <= n.hi.y,
            &mut f,
        );
    }

    /// Calls `f` for every triangle whose leaf's box meets the box `lo..hi`: at least every
    /// triangle that meets it.
    pub fn over_box(&self, lo: DVec3, hi: DVec3, mut f: impl FnMut(u32)) {
        self.visit(|n| n.lo.cmple(hi).all() && lo.cmple(n.hi).all(), &mut f);
    }

    fn visit(&self, keep: impl Fn(&Node) -> bool, f: &mut impl FnMut(u32)) {
        if self.nodes.is_empty() {
            return;
        }
        let mut stack = vec![0u32];
        while let Some(n) = stack.pop() {
            let node = &self.nodes[n as usize];
            if !keep(node) {
                continue;
            }
            if node.count > 0 {
                for &t in &self.order[node.first as usize..(node.first + node.count) as usize] {
                    f(t);
                }
            } else {
                stack.push(node.first);
                stack.push(node.first + 1);
            }
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn nearest_and_column_match_brute_force() {
        // A soup of small triangles on a jittered grid.
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        let mut s = 7u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..500 {
            let c = DVec3::new(rnd(), rnd(), rnd());
            let k = positions.len() as u32;
            for _ in 0..3 {
                positions.push(c + 0.05 * DVec3::new(rnd(), rnd(), rnd()));
            }
            triangles.push([k, k + 1, k + 2]);
        }
        let bvh = Bvh::new(&positions, &triangles);
        let tri = |t: u32| triangles[t as usize].map(|i| positions[i as usize]);
        let dist = |p: DVec3, t: u32| crate::mesh::simplify::point_triangle_distance(p, &tri(t));
        for _ in 0..200 {
            let p = DVec3::new(rnd(), rnd(), rnd()) * 1.2 - 0.1;
            let brute = (0..triangles.len() as u32)
                .map(|t| dist(p, t))
                .fold(f64::INFINITY, f64::min);
            let (d, _) = bvh.nearest(p, f64::INFINITY, |t| dist(p, t)).unwrap();
            assert_eq!(d, brute);
            // A cutoff under the distance finds nothing; above it, the same.
            assert!(bvh.nearest(p, brute * 0.999, |t| dist(p, t)).is_none());
            assert_eq!(
                bvh.nearest(p, brute * 1.001, |t| dist(p, t)).unwrap().0,
                brute
            );
            let mut over = Vec::new();
            bvh.over_column(p.x, p.y, |t| over.push(t));
            let want: Vec<u32> = (0..triangles.len() as u32)
                .filter(|&t| {
                    let [a, b, c] = tri(t);
                    let (lo, hi) = (a.min(b).min(c), a.max(b).max(c));
                    lo.x <= p.x && p.x <= hi.x && lo.y <= p.y && p.y <= hi.y
                })
                .collect();
            assert!(
                want.iter().all(|t| over.contains(t)),
                "{want:?} in {over:?}"
            );
            assert!(over.len() < triangles.len() / 4, "pruned: {}", over.len());
        }
    }
}
