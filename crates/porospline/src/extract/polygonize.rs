//! Marching tetrahedra and face capping on one slab of the grid (see the module above).

use glam::DVec3;

use super::FieldSource;

/// Cut positions on an edge are kept at least this fraction of the edge away from its nodes,
/// so that no vertex coincides with a node vertex or another cut and no triangle has zero area
/// (exact zeros at nodes count as material). A field may ask for more
/// ([`super::FieldSource::cut_clamp`]), up to a half.
pub const CUT_CLAMP: f64 = 1e-3;

const NONE: u32 = u32::MAX;

/// The grid and its levels.
pub(super) struct Grid {
    nx: usize,
    ny: usize,
    nz: usize,
    levels: Vec<(f64, f64)>,
    /// The cuts' distance from the nodes, a fraction of the edge ([`CUT_CLAMP`] or more).
    clamp: f64,
}

/// One plane I = const: its sampled g, and the vertices on its nodes and in-plane edges.
pub(super) struct Plane {
    i: usize,
    values: Vec<f64>,
    /// Vertex ids of boundary nodes that are material (NONE otherwise).
    node_ids: Vec<u32>,
    /// Vertex ids of in-plane edges: `(node * 3 + slot) * L + level`, slots y, z, yz.
    edge_ids: Vec<u32>,
    /// Vertex positions in id order (moved out once ids are final).
    pub positions: Vec<DVec3>,
}

/// The vertices on the edges crossing from plane I to plane I+1.
pub(super) struct Slab {
    /// `(node * 4 + slot) * L + level`, slots x, xy, xz, xyz, node in plane I.
    cross_ids: Vec<u32>,
    /// Vertex positions in id order (moved out once ids are final).
    pub positions: Vec<DVec3>,
}

/// Turns local ids into global ones starting at `offset`.
fn offset_ids(ids: &mut [u32], offset: u64) {
    let off = offset as u32;
    for id in ids.iter_mut().filter(|id| **id != NONE) {
        *id = id.wrapping_add(off);
    }
}

impl Plane {
    /// Makes the ids global, starting at `offset`; returns the vertex count.
    pub(super) fn finish_ids(&mut self, offset: u64) -> usize {
        offset_ids(&mut self.node_ids, offset);
        offset_ids(&mut self.edge_ids, offset);
        self.positions.len()
    }
}

impl Slab {
    /// Makes the ids global, starting at `offset`; returns the vertex count.
    pub(super) fn finish_ids(&mut self, offset: u64) -> usize {
        offset_ids(&mut self.cross_ids, offset);
        self.positions.len()
    }
}

/// A node of a slab: plane 0 or 1 of the slab, j, k.
type Node = (usize, usize, usize);

/// The six Kuhn tetrahedra of a cube as monotone paths of axes: corner 0, then one step
/// along each axis in the path's order, to the opposite corner.
pub(crate) const KUHN_PATHS: [[usize; 3]; 6] = [
    [0, 1, 2],
    [0, 2, 1],
    [1, 0, 2],
    [1, 2, 0],
    [2, 0, 1],
    [2, 1, 0],
];

impl Grid {
    pub(super) fn new(cells: [usize; 3], levels: &[(f64, f64)], clamp: f64) -> Self {
        Grid {
            nx: cells[0],
            ny: cells[1],
            nz: cells[2],
            levels: levels.to_vec(),
            clamp: clamp.clamp(CUT_CLAMP, 0.5),
        }
    }

    #[inline]
    fn cut_t(&self, a: f64, b: f64) -> f64 {
        (a / (a - b)).clamp(self.clamp, 1.0 - self.clamp)
    }

    #[inline]
    fn nl(&self) -> usize {
        self.levels.len()
    }

    #[inline]
    fn node_index(&self, j: usize, k: usize) -> usize {
        j * (self.nz + 1) + k
    }

    #[inline]
    fn param(&self, i: usize, j: usize, k: usize) -> DVec3 {
        DVec3::new(
            i as f64 / self.nx as f64,
            j as f64 / self.ny as f64,
            k as f64 / self.nz as f64,
        )
    }

    #[inline]
    fn level(&self, l: usize, g: f64) -> f64 {
        let (s, o) = self.levels[l];
        s * g + o
    }

    #[inline]
    fn inside(&self, g: f64) -> bool {
        (0..self.nl()).all(|l| self.level(l, g) >= 0.0)
    }

    /// Creates a vertex for every level that changes sign on the edge from node a (g, param)
    /// to node b, and writes its local id into `ids[level]`.
    #[inline]
    fn cut_edge(
        &self,
        (ga, pa): (f64, DVec3),
        (gb, pb): (f64, DVec3),
        ids: &mut [u32],
        positions: &mut Vec<DVec3>,
    ) {
        for (l, id) in ids.iter_mut().enumerate() {
            let (va, vb) = (self.level(l, ga), self.level(l, gb));
            if (va >= 0.0) != (vb >= 0.0) {
                *id = positions.len() as u32;
                positions.push(pa + (pb - pa) * self.cut_t(va, vb));
            }
        }
    }

    /// Samples plane `i` and creates its node and in-plane edge vertices (local ids).
    pub(super) fn plane(&self, field: &dyn FieldSource, i: usize) -> Plane {
        let (ny, nz, nl) = (self.ny, self.nz, self.nl());
        let n = (ny + 1) * (nz + 1);
        let mut values = vec![0.0; n];
        field.sample_plane(i, &mut values);
        let mut node_ids = vec![NONE; n];
        let mut edge_ids = vec![NONE; n * 3 * nl];
        let mut positions = Vec::new();
        let boundary_plane = i == 0 || i == self.nx;
        for j in 0..=ny {
            for k in 0..=nz {
                let a = self.node_index(j, k);
                let ga = values[a];
                let pa = self.param(i, j, k);
                let on_boundary = boundary_plane || j == 0 || j == ny || k == 0 || k == nz;
                if on_boundary && self.inside(ga) {
                    node_ids[a] = positions.len() as u32;
                    positions.push(pa);
                }
                for (slot, (dj, dk)) in [(1, 0), (0, 1), (1, 1)].into_iter().enumerate() {
                    if j + dj > ny || k + dk > nz {
                        continue;
                    }
                    let gb = values[self.node_index(j + dj, k + dk)];
                    let pb = self.param(i, j + dj, k + dk);
                    let at = (a * 3 + slot) * nl;
                    self.cut_edge(
                        (ga, pa),
                        (gb, pb),
                        &mut edge_ids[at..at + nl],
                        &mut positions,
                    );
                }
            }
        }
        Plane {
            i,
            values,
            node_ids,
            edge_ids,
            positions,
        }
    }

    /// Creates the vertices on the edges from plane `p0` to plane `p1` (local ids).
    pub(super) fn slab_vertices(&self, i: usize, p0: &Plane, p1: &Plane) -> Slab {
        debug_assert_eq!((p0.i, p1.i), (i, i + 1));
        let (ny, nz, nl) = (self.ny, self.nz, self.nl());
        let n = (ny + 1) * (nz + 1);
        let mut cross_ids = vec![NONE; n * 4 * nl];
        let mut positions = Vec::new();
        for j in 0..=ny {
            for k in 0..=nz {
                let a = self.node_index(j, k);
                let ga = p0.values[a];
                let pa = self.param(i, j, k);
                for (slot, (dj, dk)) in [(0, 0), (1, 0), (0, 1), (1, 1)].into_iter().enumerate() {
                    if j + dj > ny || k + dk > nz {
                        continue;
                    }
                    let gb = p1.values[self.node_index(j + dj, k + dk)];
                    let pb = self.param(i + 1, j + dj, k + dk);
                    let at = (a * 4 + slot) * nl;
                    self.cut_edge(
                        (ga, pa),
                        (gb, pb),
                        &mut cross_ids[at..at + nl],
                        &mut positions,
                    );
                }
            }
        }
        Slab {
            cross_ids,
            positions,
        }
    }

    /// All triangles of slab `i`: the level surfaces in its tetrahedra and the caps on the
    /// faces of the cube that it touches. Ids must be final.
    pub(super) fn slab_triangles(
        &self,
        i: usize,
        p0: &Plane,
        p1: &Plane,
        slab: &Slab,
        positions: Window<'_>,
    ) -> Vec<[u32; 3]> {
        let ctx = SlabCtx {
            g: self,
            i,
            planes: [p0, p1],
            slab,
            positions,
        };
        let mut out = Vec::new();
        let (ny, nz) = (self.ny, self.nz);
        for j in 0..ny {
            for k in 0..nz {
                ctx.cube(j, k, &mut out);
            }
        }
        let x = |d: usize| -> DVec3 {
            let mut v = DVec3::ZERO;
            v[d] = 1.0;
            v
        };
        // Faces u = 0 and u = 1 lie in the first and last planes.
        for (cond, pl, sign) in [(i == 0, 0usize, -1.0), (i + 1 == self.nx, 1usize, 1.0)] {
            if !cond {
                continue;
            }
            for j in 0..ny {
                for k in 0..nz {
                    let (a, b, c, d) = (
                        (pl, j, k),
                        (pl, j + 1, k),
                        (pl, j + 1, k + 1),
                        (pl, j, k + 1),
                    );
                    ctx.cap([a, b, c], x(0) * sign, &mut out);
                    ctx.cap([a, d, c], x(0) * sign, &mut out);
                }
            }
        }
        // Faces v = 0 and v = 1: squares over (plane, k).
        for (jj, sign) in [(0usize, -1.0), (ny, 1.0)] {
            for k in 0..nz {
                let (a, b, c, d) = ((0, jj, k), (1, jj, k), (1, jj, k + 1), (0, jj, k + 1));
                ctx.cap([a, b, c], x(1) * sign, &mut out);
                ctx.cap([a, d, c], x(1) * sign, &mut out);
            }
        }
        // Faces w = 0 and w = 1: squares over (plane, j).
        for (kk, sign) in [(0usize, -1.0), (nz, 1.0)] {
            for j in 0..ny {
                let (a, b, c, d) = ((0, j, kk), (1, j, kk), (1, j + 1, kk), (0, j + 1, kk));
                ctx.cap([a, b, c], x(2) * sign, &mut out);
                ctx.cap([a, d, c], x(2) * sign, &mut out);
            }
        }
        out
    }
}

struct SlabCtx<'a> {
    g: &'a Grid,
    i: usize,
    planes: [&'a Plane; 2],
    slab: &'a Slab,
    positions: Window<'a>,
}

/// The positions of the vertices with ids `base..base + positions.len()`.
#[derive(Clone, Copy)]
pub(super) struct Window<'a> {
    pub(super) base: u32,
    pub(super) positions: &'a [DVec3],
}

impl SlabCtx<'_> {
    #[inline]
    fn value(&self, n: Node) -> f64 {
        self.planes[n.0].values[self.g.node_index(n.1, n.2)]
    }

    #[inline]
    fn param(&self, n: Node) -> DVec3 {
        self.g.param(self.i + n.0, n.1, n.2)
    }

    /// The vertex of level `l` on the edge from `a` to `b` (a <= b componentwise).
    #[inline]
    fn edge_vertex(&self, a: Node, b: Node, l: usize) -> u32 {
        let nl = self.g.nl();
        let (di, dj, dk) = (b.0 - a.0, b.1 - a.1, b.2 - a.2);
        let node = self.g.node_index(a.1, a.2);
        let id = if di == 0 {
            let slot = match (dj, dk) {
                (1, 0) => 0,
                (0, 1) => 1,
                _ => 2,
            };
            self.planes[a.0].edge_ids[(node * 3 + slot) * nl + l]
        } else {
            let slot = match (dj, dk) {
                (0, 0) => 0,
                (1, 0) => 1,
                (0, 1) => 2,
                _ => 3,
            };
            self.slab.cross_ids[(node * 4 + slot) * nl + l]
        };
        debug_assert_ne!(id, NONE, "edge {a:?}->{b:?} level {l} has no vertex");
        id
    }

    #[inline]
    fn pos(&self, id: u32) -> DVec3 {
        self.positions.positions[(id - self.positions.base) as usize]
    }

    /// Pushes triangle (a, b, c), flipped if its normal does not point along `out_dir`.
    #[inline]
    fn push_oriented(&self, mut t: [u32; 3], out_dir: DVec3, out: &mut Vec<[u32; 3]>) {
        let (a, b, c) = (self.pos(t[0]), self.pos(t[1]), self.pos(t[2]));
        if (b - a).cross(c - a).dot(out_dir) < 0.0 {
            t.swap(1, 2);
        }
        out.push(t);
    }

    fn cube(&self, j: usize, k: usize, out: &mut Vec<[u32; 3]>) {
        let g = self.g;
        let corner = |d: [usize; 3]| -> Node { (d[0], j + d[1], k + d[2]) };
        let mut cv = [[0.0f64; 2]; 8];
        let mut all_out_per_level = [true; 2];
        let mut all_in_per_level = [true; 2];
        for (c, item) in cv.iter_mut().enumerate() {
            let gval = self.value(corner([c & 1, (c >> 1) & 1, (c >> 2) & 1]));
            for l in 0..g.nl() {
                let v = g.level(l, gval);
                item[l] = v;
                all_out_per_level[l] &= v < 0.0;
                all_in_per_level[l] &= v >= 0.0;
            }
        }
        for l in 0..g.nl() {
            if all_out_per_level[l] || all_in_per_level[l] {
                continue;
            }
            for path in KUHN_PATHS {
                let mut d = [0usize; 3];
                let mut verts = [corner(d); 4];
                let mut codes = [0usize; 4];
                for (s, &axis) in path.iter().enumerate() {
                    d[axis] = 1;
                    verts[s + 1] = corner(d);
                    codes[s + 1] = d[0] | (d[1] << 1) | (d[2] << 2);
                }
                let vals = codes.map(|c| cv[c][l]);
                self.tet(&verts, &vals, l, out);
            }
        }
    }

    fn tet(&self, v: &[Node; 4], vals: &[f64; 4], l: usize, out: &mut Vec<[u32; 3]>) {
        let mut pos = [0usize; 4];
        let mut neg = [0usize; 4];
        let (mut np, mut nn) = (0, 0);
        for m in 0..4 {
            if vals[m] >= 0.0 {
                pos[np] = m;
                np += 1;
            } else {
                neg[nn] = m;
                nn += 1;
            }
        }
        if np == 0 || nn == 0 {
            return;
        }
        // The edge vertex between tet vertices m and n (path order makes the lower one first).
        let e = |m: usize, n: usize| {
            let (a, b) = if m < n { (m, n) } else { (n, m) };
            self.edge_vertex(v[a], v[b], l)
        };
        let centroid =
            |idx: &[usize]| idx.iter().map(|&m| self.param(v[m])).sum::<DVec3>() / idx.len() as f64;
        let out_dir = centroid(&neg[..nn]) - centroid(&pos[..np]);
        match np {
            1 => {
                let p = pos[0];
                self.push_oriented([e(p, neg[0]), e(p, neg[1]), e(p, neg[2])], out_dir, out);
            }
            3 => {
                let n = neg[0];
                self.push_oriented([e(n, pos[0]), e(n, pos[1]), e(n, pos[2])], out_dir, out);
            }
            _ => {
                let (p1, p2, n1, n2) = (pos[0], pos[1], neg[0], neg[1]);
                let q = [e(p1, n1), e(p1, n2), e(p2, n2), e(p2, n1)];
                self.push_oriented([q[0], q[1], q[2]], out_dir, out);
                self.push_oriented([q[0], q[2], q[3]], out_dir, out);
            }
        }
    }

    /// Clips the boundary triangle `tri` to the material and triangulates it with outward
    /// normal `outward`.
    fn cap(&self, tri: [Node; 3], outward: DVec3, out: &mut Vec<[u32; 3]>) {
        let g = self.g;
        let nl = g.nl();
        let gv = tri.map(|n| self.value(n));
        let inside = gv.map(|x| g.inside(x));
        if inside.iter().all(|&x| !x) {
            // Fully outside unless a sheet band passes between the corners.
            let any_change = (0..nl).any(|l| {
                let s: Vec<bool> = gv.iter().map(|&x| g.level(l, x) >= 0.0).collect();
                s.iter().any(|&b| b != s[0])
            });
            if !any_change {
                return;
            }
        }
        let mut poly: Vec<u32> = Vec::with_capacity(9);
        for e in 0..3 {
            let (x, y) = (tri[e], tri[(e + 1) % 3]);
            if inside[e] {
                let id = self.planes[x.0].node_ids[g.node_index(x.1, x.2)];
                debug_assert_ne!(id, NONE);
                poly.push(id);
            }
            let (gx, gy) = (gv[e], gv[(e + 1) % 3]);
            let forward = x.0 <= y.0 && x.1 <= y.1 && x.2 <= y.2;
            let mut cuts: [(f64, u32); 2] = [(0.0, NONE); 2];
            let mut nc = 0;
            for l in 0..nl {
                let (vx, vy) = (g.level(l, gx), g.level(l, gy));
                if (vx >= 0.0) != (vy >= 0.0) {
                    let id = if forward {
                        self.edge_vertex(x, y, l)
                    } else {
                        self.edge_vertex(y, x, l)
                    };
                    cuts[nc] = (vx / (vx - vy), id);
                    nc += 1;
                }
            }
            if nc == 2 && cuts[1].0 < cuts[0].0 {
                cuts.swap(0, 1);
            }
            for c in &cuts[..nc] {
                poly.push(c.1);
            }
        }
        if poly.len() < 3 {
            return;
        }
        // Newell's normal of the polygon decides its orientation.
        let mut normal = DVec3::ZERO;
        for m in 0..poly.len() {
            let a = self.pos(poly[m]);
            let b = self.pos(poly[(m + 1) % poly.len()]);
            normal += a.cross(b);
        }
        if normal.dot(outward) < 0.0 {
            poly.reverse();
        }
        for m in 1..poly.len() - 1 {
            out.push([poly[0], poly[m], poly[m + 1]]);
        }
    }
}
