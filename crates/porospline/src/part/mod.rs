//! A part given by its closed surface mesh (from CT segmentation or CAD), for infill: checked
//! (closed, manifold, orientable, not self-intersecting), and its exact signed distance.
//!
//! The distance is the nearest triangle's ([`bvh::Bvh`]); the sign is the parity of the
//! surface's crossings along a line parallel to z, so it needs no orientation at all (an
//! inverted or inconsistently oriented mesh gives the same sign). A line through an edge or a
//! vertex is counted once: the point is perturbed symbolically by (e, e^2) and every edge is
//! evaluated in one canonical direction, so two triangles sharing an edge always agree.
//!
//! Layer: above [`crate::mesh`] (the input mesh, point-triangle distance); below
//! [`crate::pipeline`], whose [`crate::extract`] field it clips ([`PartClip`]).

pub mod bvh;
pub mod fit;
pub mod untangle;

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use crate::mesh::simplify::point_triangle_distance;
use crate::mesh::Mesh;
use bvh::Bvh;

/// What is wrong with a part's mesh. Each names a place (x, y, z, in the mesh's units).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PartError {
    /// The mesh has no triangles.
    #[error("the mesh has no triangles")]
    Empty,
    /// A coordinate is not a finite number.
    #[error("vertex {vertex} has a coordinate that is not a finite number")]
    NonFinite {
        /// The vertex.
        vertex: usize,
    },
    /// Edges used by one triangle only: the surface has holes.
    #[error("the mesh is open: {edges} edges bound one triangle only, the first at x,y,z {}; close the holes (e.g. MeshLab's Close Holes) and try again", xyz(at))]
    Open {
        /// Boundary edges.
        edges: usize,
        /// The midpoint of the first.
        at: [f64; 3],
    },
    /// Edges used by more than two triangles.
    #[error("the mesh is not manifold: {edges} edges are shared by more than two triangles, the first at x,y,z {}; repair it (e.g. MeshLab's Repair Non-Manifold Edges)", xyz(at))]
    NonManifold {
        /// Such edges.
        edges: usize,
        /// The midpoint of the first.
        at: [f64; 3],
    },
    /// Triangles that cross each other.
    #[error("the mesh intersects itself: {pairs} pairs of triangles cross, the first near x,y,z {}; repair it (e.g. MeshLab's Select Self Intersecting Faces, or a union of its shells)", xyz(at))]
    SelfIntersecting {
        /// Crossing pairs found.
        pairs: usize,
        /// The centroid of the first pair's first triangle.
        at: [f64; 3],
    },
}

/// Result alias for this module.
pub type Result<T> = std::result::Result<T, PartError>;

/// A place for a message: `[x, y, z]`, 5 significant digits.
fn xyz(at: &[f64; 3]) -> String {
    let g = |x: f64| format!("{}", format!("{x:.4e}").parse::<f64>().unwrap_or(x));
    format!("[{}, {}, {}]", g(at[0]), g(at[1]), g(at[2]))
}

/// A checked part: its mesh, the hierarchy over its triangles, its triangles oriented outward,
/// its volume and topology.
#[derive(Debug, Clone)]
pub struct Part {
    mesh: Mesh,
    bvh: Bvh,
    /// The mesh's triangles, each turned (when needed) to face out of the part.
    outward: Vec<[u32; 3]>,
    volume: f64,
    /// Connected components (through shared edges).
    components: usize,
    /// Used vertices - edges + triangles.
    euler: i64,
    /// Vertices merged into another at the same position ([`Mesh::weld_identical`]).
    welded: usize,
}

fn midpoint(m: &Mesh, a: u32, b: u32) -> [f64; 3] {
    (0.5 * (m.positions[a as usize] + m.positions[b as usize])).to_array()
}

/// The undirected edges with the triangles' directed uses: (lo, hi, uses as lo->hi, uses as
/// hi->lo), sorted.
fn edge_uses(m: &Mesh) -> Vec<(u32, u32, u32, u32)> {
    let mut e: Vec<(u32, u32, bool)> = m
        .triangles
        .par_iter()
        .flat_map_iter(|t| {
            (0..3).map(move |k| {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                (a.min(b), a.max(b), a < b)
            })
        })
        .collect();
    e.par_sort_unstable();
    let mut out = Vec::with_capacity(e.len() / 2);
    let mut i = 0;
    while i < e.len() {
        let (a, b) = (e[i].0, e[i].1);
        let mut uses = (0, 0);
        while i < e.len() && e[i].0 == a && e[i].1 == b {
            if e[i].2 {
                uses.0 += 1;
            } else {
                uses.1 += 1;
            }
            i += 1;
        }
        out.push((a, b, uses.0, uses.1));
    }
    out
}

/// Whether the perturbed point p + (e, e^2) lies left of the line a -> b, evaluated in the
/// canonical direction of the edge so that both its triangles get the same answer.
#[inline]
fn left_of(a: DVec2, b: DVec2, p: DVec2) -> bool {
    let flip = (a.x, a.y) > (b.x, b.y);
    let (s, e) = if flip { (b, a) } else { (a, b) };
    let v = (e.x - s.x) * (p.y - s.y) - (e.y - s.y) * (p.x - s.x);
    let left = if v != 0.0 {
        v > 0.0
    } else if s.y != e.y {
        s.y > e.y
    } else {
        e.x > s.x
    };
    left != flip
}

/// The side of d from the plane a, b, c: the sign of (b - a) x (c - a) . (d - a), or 0 where
/// floating point cannot be sure of it (under 1e-10 of the product of the three lengths).
fn orient(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> f64 {
    let (u, v, w) = (b - a, c - a, d - a);
    let x = u.cross(v).dot(w);
    let size = u.length() * v.length() * w.length();
    if x.abs() > 1e-10 * size {
        x.signum()
    } else {
        0.0
    }
}

/// Whether triangles a-b-c and a-b-d, sharing the edge a-b, overlap: folded onto each other,
/// in one plane with c and d on the same side of the edge. Otherwise they meet along the edge
/// only.
fn folded(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> bool {
    if orient(a, b, c, d) != 0.0 {
        return false;
    }
    let n = (b - a).cross(c - a);
    let side = (b - a).cross(d - a).dot(n);
    side > 1e-10 * (b - a).length_squared() * (c - a).length() * (d - a).length()
}

/// Crossing of segment p-q with triangle a-b-c: p and q strictly on either side of its plane,
/// and the segment through its inside or an edge's inside. A sign counts only where floating
/// point cannot have got it wrong (its size over 1e-10 of the product of the lengths it is
/// made of), else it is zero: an endpoint on the plane (touching, coplanar, a mesh's own seams)
/// is no crossing.
fn segment_crosses(p: DVec3, q: DVec3, [a, b, c]: [DVec3; 3]) -> bool {
    let o = orient;
    let (sp, sq) = (o(a, b, c, p), o(a, b, c, q));
    if sp * sq >= 0.0 {
        return false;
    }
    // Through the inside, or through an edge's inside (one sign zero: where two meshes cross
    // symmetrically, every crossing is an edge through an edge); through a corner (two zero)
    // is left out.
    let s = [o(p, q, a, b), o(p, q, b, c), o(p, q, c, a)];
    let zeros = s.iter().filter(|&&x| x == 0.0).count();
    zeros <= 1 && (s.iter().all(|&x| x >= 0.0) || s.iter().all(|&x| x <= 0.0))
}

/// `mesh` with every edge longer than `max_len` split at its midpoint, in rounds (a triangle
/// with one, two or three long edges into two, three or four, the two-edge case cut along the
/// shorter diagonal), until no edge is longer or another round would pass `max_triangles`:
/// the same surface, as closed and as oriented as it was. `None` when no edge is longer.
pub fn split_long_edges(mesh: &Mesh, max_len: f64, max_triangles: usize) -> Option<Mesh> {
    use std::collections::HashMap;
    let mut p = mesh.positions.clone();
    let mut triangles = mesh.triangles.clone();
    let key = |a: u32, b: u32| (a.min(b), a.max(b));
    let mut rounds = 0;
    loop {
        // The long edges, their midpoints numbered in the order of first use.
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut grow = 0;
        for t in &triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                if (p[a as usize] - p[b as usize]).length() > max_len {
                    grow += 1;
                    mid.entry(key(a, b)).or_insert(u32::MAX);
                }
            }
        }
        if mid.is_empty() || triangles.len() + grow > max_triangles {
            break;
        }
        for t in &triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                if let Some(m) = mid.get_mut(&key(a, b)) {
                    if *m == u32::MAX {
                        *m = p.len() as u32;
                        p.push(0.5 * (p[a as usize] + p[b as usize]));
                    }
                }
            }
        }
        let mut out = Vec::with_capacity(triangles.len() + grow);
        for t in &triangles {
            let m = |k: usize| mid.get(&key(t[k], t[(k + 1) % 3])).copied();
            let marked = [m(0), m(1), m(2)];
            match marked.iter().filter(|x| x.is_some()).count() {
                0 => out.push(*t),
                1 => {
                    // Turned so that the long edge is a-b.
                    let r = marked.iter().position(Option::is_some).unwrap();
                    let [a, b, c] = [t[r], t[(r + 1) % 3], t[(r + 2) % 3]];
                    let ab = marked[r].unwrap();
                    out.extend([[a, ab, c], [ab, b, c]]);
                }
                2 => {
                    // Turned so that c-a is the short edge: a-b and b-c are split.
                    let r = (marked.iter().position(Option::is_none).unwrap() + 1) % 3;
                    let [a, b, c] = [t[r], t[(r + 1) % 3], t[(r + 2) % 3]];
                    let (ab, bc) = (marked[r].unwrap(), marked[(r + 1) % 3].unwrap());
                    out.push([ab, b, bc]);
                    let d = |x: u32, y: u32| (p[x as usize] - p[y as usize]).length();
                    if d(a, bc) <= d(ab, c) {
                        out.extend([[a, ab, bc], [a, bc, c]]);
                    } else {
                        out.extend([[a, ab, c], [ab, bc, c]]);
                    }
                }
                _ => {
                    let [ab, bc, ca] = marked.map(Option::unwrap);
                    let [a, b, c] = *t;
                    out.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
                }
            }
        }
        triangles = out;
        rounds += 1;
    }
    (rounds > 0).then_some(Mesh {
        positions: p,
        triangles,
    })
}

impl Part {
    /// Checks `mesh` and builds the part: refuses a mesh that is empty, open, not manifold,
    /// or intersects itself, naming where. Its orientation does not matter. Vertices at one
    /// position are welded first, so that a triangle soup (an OBJ or PLY whose triangles each
    /// have corners of their own) is the closed surface it is.
    pub fn new(mut mesh: Mesh) -> Result<Part> {
        if mesh.triangles.is_empty() {
            return Err(PartError::Empty);
        }
        if let Some(v) = mesh.positions.iter().position(|p| !p.is_finite()) {
            return Err(PartError::NonFinite { vertex: v });
        }
        let welded = mesh.weld_identical();
        let edges = edge_uses(&mesh);
        let open: Vec<&(u32, u32, u32, u32)> = edges.iter().filter(|e| e.2 + e.3 == 1).collect();
        if let Some(e) = open.first() {
            return Err(PartError::Open {
                edges: open.len(),
                at: midpoint(&mesh, e.0, e.1),
            });
        }
        let bad: Vec<&(u32, u32, u32, u32)> = edges.iter().filter(|e| e.2 + e.3 > 2).collect();
        if let Some(e) = bad.first() {
            return Err(PartError::NonManifold {
                edges: bad.len(),
                at: midpoint(&mesh, e.0, e.1),
            });
        }
        let used = {
            let mut on = vec![false; mesh.positions.len()];
            for t in &mesh.triangles {
                for &v in t {
                    on[v as usize] = true;
                }
            }
            on.iter().filter(|&&u| u).count()
        };
        let euler = used as i64 - edges.len() as i64 + mesh.triangles.len() as i64;
        let bvh = Bvh::new(&mesh.positions, &mesh.triangles);
        let mut part = Part {
            mesh,
            bvh,
            outward: Vec::new(),
            volume: 0.0,
            components: 0,
            euler,
            welded,
        };
        if let Some((pairs, t)) = part.self_intersections() {
            let c = part.triangle(t);
            return Err(PartError::SelfIntersecting {
                pairs,
                at: ((c[0] + c[1] + c[2]) / 3.0).to_array(),
            });
        }
        part.orient_outward();
        Ok(part)
    }

    /// The mesh, as it was given but for its welded vertices.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// How many vertices were welded into another at the same position.
    pub fn welded(&self) -> usize {
        self.welded
    }

    /// The note for a part read from `file` whose vertices were welded, if any were.
    pub fn weld_note(&self, file: &std::path::Path) -> Option<String> {
        (self.welded > 0).then(|| {
            format!(
                "{}: {} vertices at the same position as another were welded into it",
                file.display(),
                self.welded
            )
        })
    }

    /// The volume the surface encloses (positive, whatever the orientation).
    pub fn volume(&self) -> f64 {
        self.volume
    }

    /// The mesh's triangles, each facing out of the part (counter-clockwise seen from
    /// outside), whatever the input's orientation.
    pub fn outward_triangles(&self) -> &[[u32; 3]] {
        &self.outward
    }

    /// Connected components of the surface (through shared edges).
    pub fn components(&self) -> usize {
        self.components
    }

    /// The surface's Euler characteristic, vertices - edges + triangles (2 for a sphere).
    pub fn euler_characteristic(&self) -> i64 {
        self.euler
    }

    /// The smallest box holding the mesh.
    pub fn bounding_box(&self) -> (DVec3, DVec3) {
        self.mesh.bounding_box()
    }

    fn triangle(&self, t: u32) -> [DVec3; 3] {
        self.mesh.triangles[t as usize].map(|i| self.mesh.positions[i as usize])
    }

    /// The triangle's corners in ascending vertex order: the same bits whichever way the
    /// triangle is oriented, so that the distance and crossings do not depend on it.
    fn corners(&self, t: u32) -> [DVec3; 3] {
        let mut v = self.mesh.triangles[t as usize];
        v.sort_unstable();
        v.map(|i| self.mesh.positions[i as usize])
    }

    /// The number of crossing pairs and the smallest triangle of one, if any. Triangles that
    /// share an edge cross only when folded flat onto each other (or the same corners twice).
    fn self_intersections(&self) -> Option<(usize, u32)> {
        let m = &self.mesh;
        // Each triangle with the number of later triangles it crosses.
        let found: Vec<(u32, usize)> = (0..m.triangles.len() as u32)
            .into_par_iter()
            .filter_map(|t| {
                let tv = m.triangles[t as usize];
                let a = self.triangle(t);
                let (lo, hi) = (a[0].min(a[1]).min(a[2]), a[0].max(a[1]).max(a[2]));
                let mut hits = 0;
                self.bvh.over_box(lo, hi, |u| {
                    if u <= t {
                        return;
                    }
                    let uv = m.triangles[u as usize];
                    let shared = tv.iter().filter(|v| uv.contains(v)).count();
                    let b = self.triangle(u);
                    let hit = match shared {
                        // The same corners twice.
                        3 => true,
                        // Neighbours across an edge meet there only, unless folded flat onto
                        // each other.
                        2 => {
                            let c = (0..3).find(|&k| !uv.contains(&tv[k])).unwrap_or(0);
                            let d = (0..3).find(|&k| !tv.contains(&uv[k])).unwrap_or(0);
                            folded(a[(c + 1) % 3], a[(c + 2) % 3], a[c], b[d])
                        }
                        _ => {
                            // An edge from a shared corner meets the other triangle's plane
                            // there only: only the edges away from it can cross.
                            let free = |v: &[u32; 3], k: usize| {
                                !tv.iter()
                                    .any(|x| uv.contains(x) && (*x == v[k] || *x == v[(k + 1) % 3]))
                            };
                            (0..3).any(|k| free(&tv, k) && segment_crosses(a[k], a[(k + 1) % 3], b))
                                || (0..3).any(|k| {
                                    free(&uv, k) && segment_crosses(b[k], b[(k + 1) % 3], a)
                                })
                        }
                    };
                    hits += usize::from(hit);
                });
                (hits > 0).then_some((t, hits))
            })
            .collect();
        found
            .first()
            .map(|&(t, _)| (found.iter().map(|f| f.1).sum(), t))
    }

    /// The z of the surface's crossings with the line through (x, y) parallel to z, sorted.
    fn crossings(&self, x: f64, y: f64, out: &mut Vec<f64>) {
        out.clear();
        let p = DVec2::new(x, y);
        self.bvh.over_column(x, y, |t| {
            let [a, b, c] = self.corners(t);
            let (a2, b2, c2) = (a.truncate(), b.truncate(), c.truncate());
            let area = (b2 - a2).perp_dot(c2 - a2);
            if area == 0.0 {
                return;
            }
            let sides = [left_of(a2, b2, p), left_of(b2, c2, p), left_of(c2, a2, p)];
            let inside = if area > 0.0 {
                sides.iter().all(|&s| s)
            } else {
                sides.iter().all(|&s| !s)
            };
            if inside {
                let la = (c2 - b2).perp_dot(p - b2) / area;
                let lb = (a2 - c2).perp_dot(p - c2) / area;
                let lc = 1.0 - la - lb;
                out.push(la * a.z + lb * b.z + lc * c.z);
            }
        });
        out.sort_unstable_by(f64::total_cmp);
    }

    /// Whether `p` is inside the part (odd crossings above it).
    pub fn contains(&self, p: DVec3) -> bool {
        let mut z = Vec::new();
        self.crossings(p.x, p.y, &mut z);
        z.iter().filter(|&&c| c > p.z).count() % 2 == 1
    }

    /// The distance from `p` to the surface, if under `cutoff`.
    pub fn distance(&self, p: DVec3, cutoff: f64) -> Option<f64> {
        self.bvh
            .nearest(p, cutoff, |t| point_triangle_distance(p, &self.corners(t)))
            .map(|(d, _)| d)
    }

    /// The signed distance at `p`: positive inside, clamped to `[-band, band]`.
    pub fn signed_distance(&self, p: DVec3, band: f64) -> f64 {
        let d = self.distance(p, band).unwrap_or(band);
        if self.contains(p) {
            d
        } else {
            -d
        }
    }

    /// Calls `f(index, node, inside)` for the nodes `(x, ys[j], zs[k])` of a plane, index
    /// `j * zs.len() + k`, `zs` ascending: one line of crossings per `j`, walked up in z.
    pub fn plane_parity(
        &self,
        x: f64,
        ys: &[f64],
        zs: &[f64],
        mut f: impl FnMut(usize, DVec3, bool),
    ) {
        let nz = zs.len();
        let mut cross = Vec::new();
        for (j, &y) in ys.iter().enumerate() {
            self.crossings(x, y, &mut cross);
            let mut below = 0;
            for (k, &z) in zs.iter().enumerate() {
                while below < cross.len() && cross[below] < z {
                    below += 1;
                }
                f(j * nz + k, DVec3::new(x, y, z), below % 2 == 1);
            }
        }
    }

    /// The signed distance (positive inside, clamped to `[-band, band]`) at the nodes
    /// `(x, ys[j], zs[k])` of a plane, into `out[j * zs.len() + k]`; `zs` ascending.
    pub fn signed_distance_plane(
        &self,
        x: f64,
        ys: &[f64],
        zs: &[f64],
        band: f64,
        out: &mut [f64],
    ) {
        self.plane_parity(x, ys, zs, |i, p, inside| {
            let d = self.distance(p, band).unwrap_or(band);
            out[i] = if inside { d } else { -d };
        });
    }

    /// Orients every triangle out of the part and measures the enclosed volume: each
    /// component's triangles agree with its first (breadth first over shared edges), and that
    /// one faces out when the point just in front of it is outside (parity). The volume is
    /// the divergence theorem over the oriented triangles.
    fn orient_outward(&mut self) {
        let m = &self.mesh;
        let n = m.triangles.len();
        let scale = {
            let (lo, hi) = m.bounding_box();
            (hi - lo).length()
        };
        // Directed edge -> triangle, sorted for lookups.
        let mut directed: Vec<(u32, u32, u32)> = m
            .triangles
            .iter()
            .enumerate()
            .flat_map(|(t, v)| (0..3).map(move |k| (v[k], v[(k + 1) % 3], t as u32)))
            .collect();
        directed.par_sort_unstable();
        let using = |a: u32, b: u32| {
            let lo = directed.partition_point(|e| (e.0, e.1) < (a, b));
            directed[lo..]
                .iter()
                .take_while(move |e| e.0 == a && e.1 == b)
                .map(|e| e.2)
        };
        let mut outward = m.triangles.clone();
        let mut flip = vec![false; n];
        let mut seen = vec![false; n];
        let mut queue = std::collections::VecDeque::new();
        let mut components = 0;
        for start in 0..n {
            if seen[start] {
                continue;
            }
            components += 1;
            seen[start] = true;
            queue.push_back(start as u32);
            let mut members = Vec::new();
            while let Some(t) = queue.pop_front() {
                members.push(t);
                let v = m.triangles[t as usize];
                let f = flip[t as usize];
                for k in 0..3 {
                    let (a, b) = (v[k], v[(k + 1) % 3]);
                    // t uses a->b (b->a when flipped); a neighbour agrees when it uses the
                    // other direction.
                    for (u, same) in using(b, a)
                        .map(|u| (u, false))
                        .chain(using(a, b).map(|u| (u, true)))
                    {
                        if u == t || seen[u as usize] {
                            continue;
                        }
                        seen[u as usize] = true;
                        flip[u as usize] = f ^ same;
                        queue.push_back(u);
                    }
                }
            }
            // The component's first triangle, as its component orients it: outward when the
            // point just in front of it is outside.
            let [a, b, c] = m.triangles[start].map(|i| m.positions[i as usize]);
            let front = (a + b + c) / 3.0 + (b - a).cross(c - a).normalize_or_zero() * scale * 1e-7;
            let turn = self.contains(front);
            for &t in &members {
                if flip[t as usize] != turn {
                    outward[t as usize].swap(1, 2);
                }
            }
        }
        // Summed in triangle order: the same bits whichever way the input was oriented.
        let total: f64 = outward
            .iter()
            .map(|o| {
                let [a, b, c] = o.map(|i| m.positions[i as usize]);
                a.dot(b.cross(c))
            })
            .sum();
        self.outward = outward;
        self.components = components;
        self.volume = total / 6.0;
    }
}

/// A part that clips a TPMS solid (infill): the TPMS lives in the box `lo .. lo + size`
/// (the parameter cube's image, through [`PartClip::box_tbss`]), and the material is the TPMS
/// solid inside the part, plus, with a skin, every point inside within `skin` of the surface.
#[derive(Debug, Clone)]
pub struct PartClip {
    /// The part.
    pub part: Part,
    /// The box's lowest corner.
    pub lo: DVec3,
    /// The box's sides.
    pub size: DVec3,
    /// A solid shell of this thickness under the surface (the part's units).
    pub skin: Option<f64>,
}

/// How much larger than the part's bounding box the box is, on each side, relative to the
/// box's longest side: the grid's outermost nodes are then outside the part, so nothing
/// touches the box's faces.
pub const BOX_MARGIN: f64 = 0.01;

impl PartClip {
    /// The part in a box [`BOX_MARGIN`] larger than its bounding box on every side.
    pub fn new(part: Part, skin: Option<f64>) -> PartClip {
        let (lo, hi) = part.bounding_box();
        let margin = BOX_MARGIN * (hi - lo).max_element();
        PartClip {
            part,
            lo: lo - DVec3::splat(margin),
            size: hi - lo + DVec3::splat(2.0 * margin),
            skin,
        }
    }

    /// The box as a TBSS: trilinear, x = lo + size * (u, v, w).
    pub fn box_tbss(&self) -> crate::tbss::Tbss {
        crate::tbss::box_solid(self.lo, self.size).expect("a box with positive sides")
    }

    /// The part's surface where `tbss` (the box TBSS, or the box as it was scaled since)
    /// puts it: each vertex at the box's parameters of its position, mapped through `tbss`,
    /// the triangles facing out. What the measure bounds the pores by: the part, not its box.
    pub fn surface_in(&self, tbss: &crate::tbss::Tbss) -> Mesh {
        let m = self.part.mesh();
        Mesh {
            positions: m
                .positions
                .par_iter()
                .map(|&p| {
                    let q = (p - self.lo) / self.size;
                    tbss.eval(q.x, q.y, q.z)
                })
                .collect(),
            triangles: self.part.outward_triangles().to_vec(),
        }
    }

    /// Clips one plane x of TPMS values: `g[j * zs.len() + k]` holds at node
    /// `(x, ys[j], zs[k])` the TPMS field at its single level (material where >= 0, at most
    /// `bound` in size) and becomes the field of the clipped material, still >= 0 exactly in
    /// the material.
    ///
    /// The part enters as `gain * d`, d the signed distance (positive inside), with `gain`
    /// such that `gain * 2h >= bound` for the grid spacing h: beyond 2h from the surface
    /// (beyond skin + 2h inside, with a skin) the TPMS value decides alone, so the distance is
    /// only looked for as near as it can matter.
    pub fn clip_plane(&self, x: f64, ys: &[f64], zs: &[f64], h: f64, bound: f64, g: &mut [f64]) {
        let reach = 2.0 * h;
        let gain = bound / reach;
        let part = &self.part;
        part.plane_parity(x, ys, zs, |i, p, inside| {
            let c = g[i];
            if !c.is_finite() {
                return; // left for the sampler's check to refuse
            }
            g[i] = match (inside, self.skin) {
                (true, Some(s)) => {
                    let d = part.distance(p, s + reach).unwrap_or(s + reach);
                    (gain * d).min(c.max(gain * (s - d)))
                }
                // Inside, the TPMS decides unless the surface is nearer than c / gain.
                (true, None) if c > 0.0 => match part.distance(p, c / gain) {
                    Some(d) => (gain * d).min(c),
                    None => c,
                },
                (true, None) => c,
                // Outside, with a skin the shell's field (positive) gives way to the distance;
                // without, the smaller of the two.
                (false, Some(_)) => -gain * part.distance(p, reach).unwrap_or(reach),
                (false, None) => (-gain * part.distance(p, reach).unwrap_or(reach)).min(c),
            };
        });
    }
}

/// A TPMS field clipped by a part: samples the inner field, folds its levels into one (the
/// smallest), and clips it ([`PartClip::clip_plane`]). Extract it with the single level
/// `(1, 0)`.
pub struct ClippedField<'a> {
    inner: Box<dyn crate::extract::FieldSource + 'a>,
    levels: Vec<(f64, f64)>,
    clip: &'a PartClip,
    bound: f64,
    /// The grid's node coordinates in the part, per axis.
    nodes: [Vec<f64>; 3],
    /// The grid spacing in the part: the longest of the three.
    spacing: f64,
}

impl<'a> ClippedField<'a> {
    /// `inner` (sampled on a grid of `cells` cells per axis over the clip's box) with its
    /// `levels`, clipped by `clip`; `bound` is the largest size of a folded level value.
    pub fn new(
        inner: Box<dyn crate::extract::FieldSource + 'a>,
        levels: Vec<(f64, f64)>,
        clip: &'a PartClip,
        cells: [usize; 3],
        bound: f64,
    ) -> Self {
        let nodes = [0, 1, 2].map(|a| {
            // At the node parameter k / n, as the box TBSS maps it.
            (0..=cells[a])
                .map(|k| clip.lo[a] + clip.size[a] * (k as f64 / cells[a] as f64))
                .collect()
        });
        let spacing = (0..3)
            .map(|a| clip.size[a] / cells[a] as f64)
            .fold(0.0, f64::max);
        ClippedField {
            inner,
            levels,
            clip,
            bound,
            nodes,
            spacing,
        }
    }
}

impl crate::extract::FieldSource for ClippedField<'_> {
    fn sample_plane(&self, i: usize, out: &mut [f64]) {
        self.inner.sample_plane(i, out);
        for o in out.iter_mut().filter(|o| o.is_finite()) {
            let g = *o;
            *o = self
                .levels
                .iter()
                .map(|&(s, c)| s * g + c)
                .fold(f64::INFINITY, f64::min);
        }
        let [xs, ys, zs] = &self.nodes;
        self.clip
            .clip_plane(xs[i], ys, zs, self.spacing, self.bound, out);
    }
}

/// An icosphere of radius `r` around the origin: an icosahedron subdivided `levels` times,
/// every vertex pushed onto the sphere (20 * 4^levels triangles, outward). A sample part.
pub fn icosphere(r: f64, levels: usize) -> Mesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut p: Vec<DVec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|&a| DVec3::from_array(a).normalize())
    .collect();
    let mut tris: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid = std::collections::HashMap::new();
        let mut next = Vec::new();
        let mut m = |a: u32, b: u32, p: &mut Vec<DVec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                p.push(((p[a as usize] + p[b as usize]) / 2.0).normalize());
                p.len() as u32 - 1
            })
        };
        for [a, b, c] in tris {
            let (ab, bc, ca) = (m(a, b, &mut p), m(b, c, &mut p), m(c, a, &mut p));
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        tris = next;
    }
    Mesh {
        positions: p.iter().map(|&q| q * r).collect(),
        triangles: tris,
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn long_edges_are_split_into_the_same_closed_oriented_surface() {
        // A box of 12 triangles, and an icosahedron stretched tenfold along x.
        let faces =
            crate::mesh::thickness::part_surface(&crate::tbss::builtin("box:26,27,21").unwrap(), 1);
        assert_eq!(faces.triangles.len(), 12);
        // Turned outward (the faces' surface is not oriented consistently).
        let cube = Mesh {
            triangles: Part::new(faces.clone())
                .unwrap()
                .outward_triangles()
                .to_vec(),
            positions: faces.positions,
        };
        let mut stretched = icosphere(1.0, 0);
        for p in &mut stretched.positions {
            p.x *= 10.0;
        }
        for (name, m, max_len) in [("box", cube, 2.15), ("stretched", stretched, 0.5)] {
            let before = m.check();
            let s = split_long_edges(&m, max_len, 1_000_000).unwrap();
            let after = s.check();
            assert!(after.ok && after.closed, "{name}: {after:?}");
            assert_eq!(after.misoriented_edges, 0, "{name}");
            assert_eq!(after.euler_characteristic, 2, "{name}");
            let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
            assert!(rel(after.volume, before.volume) < 1e-12, "{name}: volume");
            assert!(rel(after.area, before.area) < 1e-12, "{name}: area");
            let longest = s
                .triangles
                .iter()
                .flat_map(|t| (0..3).map(move |k| (t[k], t[(k + 1) % 3])))
                .map(|(a, b)| (s.positions[a as usize] - s.positions[b as usize]).length())
                .fold(0.0, f64::max);
            assert!(longest <= max_len, "{name}: {longest}");
            // Every new vertex lies on the surface given.
            let part = Part::new(m.clone()).unwrap();
            for &p in &s.positions {
                let d = part.distance(p, f64::INFINITY).unwrap();
                assert!(d < 1e-12 * before.area.sqrt(), "{name}: {d}");
            }
            assert!(s.triangles.len() > 8 * m.triangles.len(), "{name}");
            // Nothing to split, or no room for a round: none.
            assert!(split_long_edges(&s, max_len, 1_000_000).is_none(), "{name}");
            assert!(split_long_edges(&m, max_len, m.triangles.len() + 1).is_none());
        }
    }

    #[test]
    fn sphere_distance_and_sign_against_the_closed_form() {
        let m = icosphere(1.0, 4);
        let part = Part::new(m.clone()).unwrap();
        let exact = m.signed_volume();
        assert!(
            (part.volume() - exact).abs() < 1e-12 * exact,
            "{}",
            part.volume()
        );
        let mut flipped = m.clone();
        flipped.flip();
        let inv = Part::new(flipped).unwrap();
        assert!((inv.volume() - exact).abs() < 1e-12 * exact);
        // The polyhedron is within (1 - cos) of the sphere: compare with a tolerance of it.
        let tol = 0.005;
        let g: Vec<f64> = (0..=20).map(|i| -1.3 + 2.6 * i as f64 / 20.0).collect();
        let mut plane = vec![0.0; g.len() * g.len()];
        for &x in &g {
            part.signed_distance_plane(x, &g, &g, 10.0, &mut plane);
            let mut inv_plane = vec![0.0; plane.len()];
            inv.signed_distance_plane(x, &g, &g, 10.0, &mut inv_plane);
            let diff = plane
                .iter()
                .zip(&inv_plane)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(diff < 1e-14, "the orientation does not matter: {diff}");
            for (j, &y) in g.iter().enumerate() {
                for (k, &z) in g.iter().enumerate() {
                    let sd = 1.0 - DVec3::new(x, y, z).length();
                    let d = plane[j * g.len() + k];
                    assert!((d - sd).abs() < tol, "{x} {y} {z}: {d} vs {sd}");
                    assert_eq!(d, part.signed_distance(DVec3::new(x, y, z), 10.0));
                }
            }
        }
        // Clamped to the band.
        assert_eq!(part.signed_distance(DVec3::ZERO, 0.5), 0.5);
        assert_eq!(part.signed_distance(DVec3::splat(3.0), 0.5), -0.5);
    }

    #[test]
    fn lines_through_vertices_and_edges_count_once() {
        // An octahedron: the z axis goes through two vertices, the x and y planes through
        // edges; every node of a grid aligned with them must get the right sign.
        let m = Mesh {
            positions: vec![
                DVec3::X,
                DVec3::NEG_X,
                DVec3::Y,
                DVec3::NEG_Y,
                DVec3::Z,
                DVec3::NEG_Z,
            ],
            triangles: vec![
                [0, 2, 4],
                [2, 1, 4],
                [1, 3, 4],
                [3, 0, 4],
                [2, 0, 5],
                [1, 2, 5],
                [3, 1, 5],
                [0, 3, 5],
            ],
        };
        let part = Part::new(m).unwrap();
        assert!((part.volume() - 4.0 / 3.0).abs() < 1e-12);
        let g: Vec<f64> = (0..=8).map(|i| -1.0 + i as f64 / 4.0).collect();
        for &x in &g {
            for &y in &g {
                for &z in &g {
                    let l1 = x.abs() + y.abs() + z.abs();
                    if (l1 - 1.0).abs() < 1e-12 {
                        continue; // on the surface: either sign
                    }
                    assert_eq!(part.contains(DVec3::new(x, y, z)), l1 < 1.0, "{x} {y} {z}");
                }
            }
        }
    }

    #[test]
    fn open_nonmanifold_and_self_intersecting_meshes_are_refused_with_a_place() {
        let m = icosphere(1.0, 1);
        let mut open = m.clone();
        open.triangles.pop();
        assert!(matches!(
            Part::new(open),
            Err(PartError::Open { edges: 3, .. })
        ));
        assert_eq!(Part::new(Mesh::default()).unwrap_err(), PartError::Empty);
        // Two spheres overlapping: closed and manifold, but crossing.
        let mut two = m.clone();
        let n = two.positions.len() as u32;
        two.positions
            .extend(m.positions.iter().map(|&p| p + DVec3::new(0.5, 0.1, 0.05)));
        two.triangles
            .extend(m.triangles.iter().map(|t| t.map(|i| i + n)));
        match Part::new(two.clone()) {
            Err(PartError::SelfIntersecting { pairs, at }) => {
                assert!(pairs > 0);
                assert!(DVec3::from_array(at).length() < 1.6);
            }
            r => panic!("{r:?}"),
        }
        // Offset along an axis, where the icosphere's symmetric vertices line up.
        let big = icosphere(5.0, 2);
        let mut axis = big.clone();
        let k = axis.positions.len() as u32;
        axis.positions
            .extend(big.positions.iter().map(|&p| p + DVec3::new(3.0, 0.0, 0.0)));
        axis.triangles
            .extend(big.triangles.iter().map(|t| t.map(|i| i + k)));
        assert!(
            matches!(Part::new(axis), Err(PartError::SelfIntersecting { .. })),
            "crossing along an axis"
        );
        // Apart, the same two are fine, and their volumes add.
        for p in &mut two.positions[n as usize..] {
            *p += DVec3::new(3.0, 0.0, 0.0);
        }
        let part = Part::new(two).unwrap();
        assert!((part.volume() - 2.0 * m.signed_volume()).abs() < 1e-12);
        // A sphere inside a sphere (a hollow ball), the inner one oriented either way.
        let mut hollow = icosphere(2.0, 2);
        let inner = icosphere(1.0, 1);
        let n = hollow.positions.len() as u32;
        hollow.positions.extend(&inner.positions);
        hollow
            .triangles
            .extend(inner.triangles.iter().map(|t| t.map(|i| i + n)));
        let want = icosphere(2.0, 2).signed_volume() - inner.signed_volume();
        assert!((Part::new(hollow.clone()).unwrap().volume() - want).abs() < 1e-12);
        let len = hollow.triangles.len();
        for t in &mut hollow.triangles[len - inner.triangles.len()..] {
            t.swap(1, 2);
        }
        assert!((Part::new(hollow).unwrap().volume() - want).abs() < 1e-12);
        // A tetrahedron flattened into one plane: every pair of its triangles shares an edge,
        // and three fold onto the fourth. Closed, manifold and of volume 0, but refused.
        let flat = Mesh {
            positions: vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(0.25, 0.25, 0.0)],
            triangles: vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]],
        };
        assert!(matches!(
            Part::new(flat.clone()),
            Err(PartError::SelfIntersecting { pairs: 3, .. })
        ));
        // Lifted off the plane it is a proper tetrahedron.
        let mut tet = flat;
        tet.positions[3].z = 0.5;
        assert!((Part::new(tet).unwrap().volume() - 0.5 / 6.0).abs() < 1e-15);
        // The same corners twice: a closed, edge-manifold pillow of no volume.
        let pillow = Mesh {
            positions: vec![DVec3::ZERO, DVec3::X, DVec3::Y],
            triangles: vec![[0, 1, 2], [0, 2, 1]],
        };
        assert!(matches!(
            Part::new(pillow),
            Err(PartError::SelfIntersecting { .. })
        ));
        // A triangle used three times along one edge.
        let mut fin = m.clone();
        let [a, b, _] = fin.triangles[0];
        fin.positions.push(DVec3::splat(5.0));
        let c = fin.positions.len() as u32 - 1;
        fin.triangles.extend([[a, b, c], [b, a, c]]);
        assert!(matches!(Part::new(fin), Err(PartError::NonManifold { .. })));
    }
}
