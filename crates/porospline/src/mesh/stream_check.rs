//! The mesh check of [`super::check`], accumulated batch by batch over a mesh that is never
//! whole in memory (streaming): each batch brings new vertices and triangles that use them and
//! a bounded window of earlier vertices.
//!
//! - Edges are classified as soon as no later batch can use them (one end retired); the
//!   others wait for the next batch.
//! - Components: union-find over the window; a component is counted when its last vertex
//!   retires, and the live part of the forest is rebuilt on the next window.
//! - Volume and area are summed in the same fixed chunks of triangles as [`Mesh::check`], in
//!   the same order: the same bits.
//! - Degenerate triangles are decided at the end, against the final bounding box: triangles
//!   small against an upper bound of it are kept as candidates.
//! - Duplicate vertices are sought among the vertices that retire together and the ones that
//!   retired just before: the mesh's vertices are ordered along u, so these are the ones that
//!   can meet unless the map sends distant points of the cube to one point. That case, which
//!   [`Mesh::check`] counts and this check does not, needs a map that is not one to one.

use glam::DVec3;
use rayon::prelude::*;

use super::{position_key, MeshCheck};

/// One batch of a streamed mesh: new vertices and triangles, in the order of
/// [`crate::extract::extract_batches`].
#[derive(Debug, Clone, Copy)]
pub struct MeshBatch<'a> {
    /// The id of `positions[0]`: ids are given in order, batch after batch.
    pub first_id: u32,
    /// The new vertices, in id order.
    pub positions: &'a [DVec3],
    /// The batch's triangles: ids of its own vertices and of earlier ones from the last
    /// batch's `keep_from` on.
    pub triangles: &'a [[u32; 3]],
    /// Vertices with ids below this one are used by no later batch; those from it on (the
    /// batch's newest) may be.
    pub keep_from: u32,
}

/// The positions of the vertices a streamed mesh's next triangles can use: ids `base..`.
#[derive(Debug, Clone, Default)]
pub struct VertexWindow {
    /// The id of `positions[0]`.
    pub base: u32,
    /// Positions of ids `base..`.
    pub positions: Vec<DVec3>,
}

impl VertexWindow {
    /// The position of vertex `id`.
    #[inline]
    pub fn get(&self, id: u32) -> DVec3 {
        self.positions[(id - self.base) as usize]
    }

    /// The id after the last vertex.
    pub fn top(&self) -> u32 {
        self.base + self.positions.len() as u32
    }

    /// Adds a batch's new vertices (the batch's triangles can then be looked up).
    pub fn add(&mut self, b: &MeshBatch<'_>) {
        assert_eq!(b.first_id, self.top(), "batches must come in id order");
        self.positions.extend_from_slice(b.positions);
    }

    /// Forgets the vertices below `keep_from`.
    pub fn retire(&mut self, keep_from: u32) {
        self.positions.drain(..(keep_from - self.base) as usize);
        self.base = keep_from;
    }
}

/// The triangles per chunk of [`Mesh::check`]'s sums.
pub(super) const SUM_CHUNK: usize = 4096;

/// A sum over triangles in fixed chunks of 4096, each summed in order, the chunks
/// then summed in order: what [`super::Mesh`]'s sums do, fed piece by piece.
#[derive(Debug, Clone, Default)]
pub struct ChunkedSum {
    partials: Vec<f64>,
    current: Option<f64>,
    in_chunk: usize,
}

impl ChunkedSum {
    /// Adds the terms of the next triangles, in order.
    pub fn extend(&mut self, terms: &[f64]) {
        let mut rest = terms;
        // Finish the open chunk first, then whole chunks in parallel.
        if self.in_chunk > 0 {
            let take = (SUM_CHUNK - self.in_chunk).min(rest.len());
            let c = self.current.take().expect("an open chunk");
            self.current = Some(rest[..take].iter().fold(c, |a, &b| a + b));
            self.in_chunk += take;
            rest = &rest[take..];
            if self.in_chunk == SUM_CHUNK {
                self.partials
                    .push(self.current.take().expect("an open chunk"));
                self.in_chunk = 0;
            }
        }
        let whole = rest.len() / SUM_CHUNK * SUM_CHUNK;
        let sums: Vec<f64> = rest[..whole]
            .par_chunks(SUM_CHUNK)
            .map(|c| c.iter().sum::<f64>())
            .collect();
        self.partials.extend(sums);
        let tail = &rest[whole..];
        if !tail.is_empty() {
            self.current = Some(tail.iter().fold(empty_sum(), |a, &b| a + b));
            self.in_chunk = tail.len();
        }
    }

    /// The total.
    pub fn total(&self) -> f64 {
        self.partials.iter().chain(self.current.iter()).sum()
    }
}

/// The sorted union (with repeats) of two sorted lists.
fn merged(a: &[[u64; 3]], b: &[[u64; 3]]) -> Vec<[u64; 3]> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        if a[i] <= b[j] {
            out.push(a[i]);
            i += 1;
        } else {
            out.push(b[j]);
            j += 1;
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
    out
}

/// What `sum::<f64>()` of nothing is (the start of every chunk's sum).
fn empty_sum() -> f64 {
    std::iter::empty::<f64>().sum()
}

/// The mesh check accumulated batch by batch ([`CheckStream::push`], then
/// [`CheckStream::finish`]).
#[derive(Debug, Clone)]
pub struct CheckStream {
    scale_bound: f64,
    /// The window, and which of its vertices triangles use.
    window: VertexWindow,
    used: Vec<bool>,
    /// Union-find over the window, by local index.
    parent: Vec<u32>,
    /// Directed edges (global ids) between vertices later batches use, waiting for them.
    waiting: Vec<[u32; 2]>,
    /// The sorted keys of the vertices retired last, and their duplicates.
    last_keys: Vec<[u64; 3]>,
    last_duplicates: usize,
    volume: ChunkedSum,
    area: ChunkedSum,
    /// Squared doubled areas of triangles that may be degenerate.
    small: Vec<f64>,
    lo: DVec3,
    hi: DVec3,
    triangles: usize,
    vertices: usize,
    edges: usize,
    boundary: usize,
    nonmanifold: usize,
    misoriented: usize,
    repeated: usize,
    duplicates: usize,
    components: usize,
}

impl CheckStream {
    /// A check for a mesh whose bounding box diagonal is at most `diagonal_bound` (an upper
    /// bound is enough: it only selects the candidates for degenerate triangles).
    pub fn new(diagonal_bound: f64) -> CheckStream {
        CheckStream {
            scale_bound: (diagonal_bound * diagonal_bound).max(f64::MIN_POSITIVE),
            window: VertexWindow::default(),
            used: Vec::new(),
            parent: Vec::new(),
            waiting: Vec::new(),
            last_keys: Vec::new(),
            last_duplicates: 0,
            volume: ChunkedSum::default(),
            area: ChunkedSum::default(),
            small: Vec::new(),
            lo: DVec3::splat(f64::INFINITY),
            hi: DVec3::splat(f64::NEG_INFINITY),
            triangles: 0,
            vertices: 0,
            edges: 0,
            boundary: 0,
            nonmanifold: 0,
            misoriented: 0,
            repeated: 0,
            duplicates: 0,
            components: 0,
        }
    }

    /// The bounding box of the vertices so far (min, max).
    pub fn bounding_box(&self) -> (DVec3, DVec3) {
        (self.lo, self.hi)
    }

    /// Adds a batch. Batches must come in id order.
    pub fn push(&mut self, b: &MeshBatch<'_>) {
        for &p in b.positions {
            self.lo = self.lo.min(p);
            self.hi = self.hi.max(p);
        }
        let old = self.used.len() as u32;
        self.window.add(b);
        self.used.resize(self.window.positions.len(), false);
        self.parent.extend(old..self.used.len() as u32);
        self.measure(b);
        self.topology(b);
        self.retire(b.keep_from);
    }

    /// Volume, area and degenerate candidates.
    fn measure(&mut self, b: &MeshBatch<'_>) {
        self.triangles += b.triangles.len();
        let bound = 1e-30 * self.scale_bound * self.scale_bound;
        let w = &self.window;
        let terms: Vec<(f64, f64, Option<f64>, bool)> = b
            .triangles
            .par_iter()
            .map(|t| {
                let (p, q, r) = (w.get(t[0]), w.get(t[1]), w.get(t[2]));
                let cross = (q - p).cross(r - p);
                let repeated = t[0] == t[1] || t[1] == t[2] || t[0] == t[2];
                let c2 = cross.length_squared();
                let small = (!repeated && c2 <= bound).then_some(c2);
                (p.dot(q.cross(r)), 0.5 * cross.length(), small, repeated)
            })
            .collect();
        let v: Vec<f64> = terms.iter().map(|t| t.0).collect();
        self.volume.extend(&v);
        let a: Vec<f64> = terms.iter().map(|t| t.1).collect();
        self.area.extend(&a);
        self.small.extend(terms.iter().filter_map(|t| t.2));
        self.repeated += terms.iter().filter(|t| t.3).count();
    }

    fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let g = self.parent[self.parent[x as usize] as usize];
            self.parent[x as usize] = g;
            x = g;
        }
        x
    }

    /// Edges and components.
    fn topology(&mut self, b: &MeshBatch<'_>) {
        let base = self.window.base;
        for t in b.triangles {
            let l = t.map(|v| v - base);
            for &v in &l {
                self.used[v as usize] = true;
            }
            let r = self.find(l[0]);
            for &v in &l[1..] {
                let s = self.find(v);
                if s != r {
                    self.parent[s as usize] = r;
                }
            }
        }
        // Directed edges by source (a compressed adjacency list over the window, as the
        // whole check builds), the waiting ones first; a repeated vertex's edge is no edge.
        let n = self.used.len();
        let k0 = b.keep_from - base;
        let waiting = std::mem::take(&mut self.waiting);
        let edges = || {
            waiting.iter().map(|e| (e[0] - base, e[1] - base)).chain(
                b.triangles
                    .iter()
                    .flat_map(|t| (0..3).map(move |e| (t[e] - base, t[(e + 1) % 3] - base))),
            )
        };
        let mut start = vec![0u32; n + 1];
        for (x, y) in edges() {
            if x != y {
                start[x as usize + 1] += 1;
            }
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut targets = vec![0u32; start[n] as usize];
        for (x, y) in edges() {
            if x != y {
                targets[fill[x as usize] as usize] = y;
                fill[x as usize] += 1;
            }
        }
        drop(fill);
        let mut slices: Vec<&mut [u32]> = Vec::with_capacity(n);
        let mut rest: &mut [u32] = &mut targets;
        for v in 0..n {
            let (head, tail) = rest.split_at_mut((start[v + 1] - start[v]) as usize);
            slices.push(head);
            rest = tail;
        }
        slices.par_iter_mut().for_each(|s| s.sort_unstable());
        let targets = &targets;
        let start = &start;
        let out = |v: usize| &targets[start[v] as usize..start[v + 1] as usize];
        let count = |list: &[u32], x: u32| {
            let lo = list.partition_point(|&y| y < x);
            list[lo..].iter().take_while(|&&y| y == x).count()
        };
        // Each undirected edge once: at its smaller end, or at the larger end when the smaller
        // end never leads to it. Edges between two vertices later batches use wait.
        let (stats, wait) = (0..n)
            .into_par_iter()
            .fold(
                || ([0usize; 4], Vec::new()),
                |(mut st, mut wait), a| {
                    let list = out(a);
                    let mut i = 0;
                    while i < list.len() {
                        let y = list[i];
                        let f = list[i..].iter().take_while(|&&z| z == y).count();
                        i += f;
                        let r = count(out(y as usize), a as u32);
                        if !((y as usize) > a || r == 0) {
                            continue;
                        }
                        if a as u32 >= k0 && y >= k0 {
                            let (ga, gy) = (a as u32 + base, y + base);
                            wait.extend(std::iter::repeat_n([ga, gy], f));
                            wait.extend(std::iter::repeat_n([gy, ga], r));
                            continue;
                        }
                        st[0] += 1;
                        match f + r {
                            1 => st[1] += 1,
                            2 if f == 1 => {}
                            2 => st[3] += 1,
                            _ => st[2] += 1,
                        }
                    }
                    (st, wait)
                },
            )
            .reduce(
                || ([0usize; 4], Vec::new()),
                |(x, mut wx), (y, wy)| {
                    wx.extend(wy);
                    ([x[0] + y[0], x[1] + y[1], x[2] + y[2], x[3] + y[3]], wx)
                },
            );
        self.add_edge_stats(stats);
        self.waiting = wait;
    }

    fn add_edge_stats(&mut self, st: [usize; 4]) {
        self.edges += st[0];
        self.boundary += st[1];
        self.nonmanifold += st[2];
        self.misoriented += st[3];
    }

    /// Classifies the waiting edges at the end: every edge is final.
    fn classify_waiting(&mut self) {
        let mut keys: Vec<(u64, bool)> = std::mem::take(&mut self.waiting)
            .iter()
            .map(|&[x, y]| (((x.min(y) as u64) << 32) | x.max(y) as u64, x > y))
            .collect();
        keys.sort_unstable();
        let mut st = [0usize; 4];
        for group in keys.chunk_by(|a, b| a.0 == b.0) {
            let back = group.iter().filter(|e| e.1).count();
            st[0] += 1;
            match group.len() {
                1 => st[1] += 1,
                2 if back == 1 => {}
                2 => st[3] += 1,
                _ => st[2] += 1,
            }
        }
        self.add_edge_stats(st);
    }

    /// Retires the vertices below `keep_from`: counts them, their finished components and
    /// their duplicates, and moves the window.
    fn retire(&mut self, keep_from: u32) {
        let k0 = (keep_from - self.window.base) as usize;
        let len = self.used.len();
        let roots: Vec<u32> = (0..len as u32).map(|v| self.find(v)).collect();
        let mut live_root = vec![false; len];
        for &r in &roots[k0..] {
            live_root[r as usize] = true;
        }
        let mut counted = vec![false; len];
        for v in 0..k0 {
            let r = roots[v] as usize;
            if self.used[v] && !live_root[r] && !counted[r] {
                counted[r] = true;
                self.components += 1;
            }
        }
        // Duplicates among the retiring vertices and the ones retired before.
        let mut keys: Vec<[u64; 3]> = (0..k0)
            .filter(|&v| self.used[v])
            .map(|v| position_key(self.window.positions[v]))
            .collect();
        self.vertices += keys.len();
        keys.par_sort_unstable();
        let dups = |k: &[[u64; 3]]| k.windows(2).filter(|w| w[0] == w[1]).count();
        let own = dups(&keys);
        let both = merged(&self.last_keys, &keys);
        self.duplicates += dups(&both) - self.last_duplicates;
        self.last_keys = keys;
        self.last_duplicates = own;
        // The live forest, re-rooted inside the new window.
        let mut rep = vec![u32::MAX; k0];
        let mut parent = Vec::with_capacity(len - k0);
        for v in k0..len {
            let r = roots[v] as usize;
            let local = (v - k0) as u32;
            parent.push(if r >= k0 {
                (r - k0) as u32
            } else {
                if rep[r] == u32::MAX {
                    rep[r] = local;
                }
                rep[r]
            });
        }
        self.parent = parent;
        self.used.drain(..k0);
        self.window.retire(keep_from);
    }

    /// The check of the whole mesh.
    pub fn finish(mut self) -> MeshCheck {
        self.classify_waiting();
        let top = self.window.top();
        self.retire(top);
        let scale = if self.triangles == 0 && self.vertices == 0 {
            f64::MIN_POSITIVE
        } else {
            (self.hi - self.lo).length_squared().max(f64::MIN_POSITIVE)
        };
        debug_assert!(
            scale <= self.scale_bound * (1.0 + 1e-9),
            "scale bound too small"
        );
        let degenerate = self.repeated
            + self
                .small
                .iter()
                .filter(|&&c| c <= 1e-30 * scale * scale)
                .count();
        let volume = self.volume.total() / 6.0;
        let closed = self.boundary == 0 && self.nonmanifold == 0 && self.misoriented == 0;
        MeshCheck {
            triangles: self.triangles,
            vertices: self.vertices,
            edges: self.edges,
            boundary_edges: self.boundary,
            nonmanifold_edges: self.nonmanifold,
            misoriented_edges: self.misoriented,
            degenerate_triangles: degenerate,
            duplicate_vertices: self.duplicates,
            components: self.components,
            euler_characteristic: self.vertices as i64 - self.edges as i64 + self.triangles as i64,
            volume,
            area: self.area.total(),
            closed,
            ok: closed
                && degenerate == 0
                && self.duplicates == 0
                && volume > 0.0
                && self.triangles > 0,
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::extract::{extract_batches, ExtractError, FnField};
    use crate::mesh::Mesh;

    /// A batch kept: first id, new positions, triangles, keep_from.
    type Kept = (u32, Vec<DVec3>, Vec<[u32; 3]>, u32);

    /// The batches of an extraction, mapped by `map`, with `edit` applied to each batch's
    /// triangles; and the whole mesh they make.
    fn batches(
        cells: [usize; 3],
        levels: &[(f64, f64)],
        f: impl Fn(f64, f64, f64) -> f64 + Sync,
        map: impl Fn(DVec3) -> DVec3,
        mut edit: impl FnMut(usize, &mut Vec<[u32; 3]>),
    ) -> (Vec<Kept>, Mesh) {
        let mut out = Vec::new();
        let mut mesh = Mesh::default();
        let mut k = 0;
        extract_batches(
            &FnField { cells, f },
            cells,
            levels,
            &mut |b: crate::extract::Batch<'_>| -> Result<(), ExtractError> {
                let p: Vec<DVec3> = b.positions.iter().map(|&q| map(q)).collect();
                let mut t = b.triangles.to_vec();
                edit(k, &mut t);
                k += 1;
                mesh.positions.extend_from_slice(&p);
                mesh.triangles.extend_from_slice(&t);
                out.push((b.first_id, p, t, b.keep_from));
                Ok(())
            },
        )
        .unwrap();
        (out, mesh)
    }

    fn streamed(b: &[Kept], bound: f64) -> MeshCheck {
        let mut c = CheckStream::new(bound);
        for (first_id, p, t, keep_from) in b {
            c.push(&MeshBatch {
                first_id: *first_id,
                positions: p,
                triangles: t,
                keep_from: *keep_from,
            });
        }
        c.finish()
    }

    fn gyroid(u: f64, v: f64, w: f64) -> f64 {
        let (x, y, z) = (
            u * std::f64::consts::TAU * 2.0,
            v * std::f64::consts::TAU * 2.0,
            w * std::f64::consts::TAU * 2.0,
        );
        x.sin() * y.cos() + y.sin() * z.cos() + z.sin() * x.cos() - 0.3
    }

    fn bent(p: DVec3) -> DVec3 {
        DVec3::new(
            p.x * (1.0 + 0.3 * p.y),
            p.y + 0.2 * (3.0 * p.x).sin(),
            p.z * 2.0,
        )
    }

    #[test]
    fn streamed_check_is_the_whole_check() {
        // Many batches (u has the most cells), pore and sheet, several components.
        for (cells, levels) in [
            ([37, 9, 11], vec![(1.0, 0.0)]),
            ([41, 7, 8], vec![(1.0, 0.6), (-1.0, 0.0)]),
            ([20, 20, 3], vec![(-1.0, 0.0)]),
        ] {
            let (b, mesh) = batches(cells, &levels, gyroid, bent, |_, _| {});
            assert!(b.len() > 2, "{} batches", b.len());
            let whole = mesh.check();
            assert!(whole.ok, "{whole:?}");
            assert_eq!(streamed(&b, 10.0), whole, "cells {cells:?}");
        }
        // Separate balls, some cut by the cube's faces: many components, each finished in
        // a different batch.
        let balls = |u: f64, v: f64, w: f64| {
            let d = |x: f64| (x * 5.0 - (x * 5.0).round()) / 5.0;
            0.006 - (d(u).powi(2) + d(v).powi(2) + d(w).powi(2))
        };
        let (b, mesh) = batches([60, 20, 20], &[(1.0, 0.0)], balls, bent, |_, _| {});
        let whole = mesh.check();
        assert!(whole.ok && whole.components == 216, "{whole:?}");
        assert_eq!(streamed(&b, 10.0), whole);
    }

    #[test]
    fn streamed_check_finds_the_same_defects() {
        let cells = [30, 8, 9];
        // A hole, a misoriented triangle, a triangle used twice (non-manifold edges) and a
        // repeated vertex, in different batches.
        let (b, mesh) = batches(cells, &[(1.0, 0.0)], gyroid, bent, |k, t| match k {
            0 => {
                t.remove(t.len() / 2);
            }
            1 => {
                let n = t.len() / 3;
                t[n].swap(1, 2);
            }
            2 => {
                let x = t[5];
                t.push(x);
                t[7][1] = t[7][0];
            }
            _ => {}
        });
        let whole = mesh.check();
        assert!(
            whole.boundary_edges > 0
                && whole.misoriented_edges > 0
                && whole.nonmanifold_edges > 0
                && whole.degenerate_triangles > 0,
            "{whole:?}"
        );
        assert_eq!(streamed(&b, 10.0), whole);
        // Duplicates: a map that flattens part of the solid onto a plane.
        let flat = |p: DVec3| DVec3::new(p.x.max(0.4), p.y, p.z);
        let (b, mesh) = batches(cells, &[(1.0, 0.0)], gyroid, flat, |_, _| {});
        let whole = mesh.check();
        assert!(whole.duplicate_vertices > 0, "{whole:?}");
        assert_eq!(streamed(&b, 10.0), whole);
    }

    #[test]
    fn chunked_sums_are_the_same_bits() {
        let terms: Vec<f64> = (0..20_000)
            .map(|i| ((i as f64) * 0.37).sin() * 1e3)
            .collect();
        let whole: f64 = terms
            .par_chunks(SUM_CHUNK)
            .map(|c| c.iter().sum::<f64>())
            .collect::<Vec<_>>()
            .iter()
            .sum();
        for cut in [1usize, 100, 4095, 4096, 4097, 9000] {
            let mut s = ChunkedSum::default();
            for piece in terms.chunks(cut) {
                s.extend(piece);
            }
            assert_eq!(s.total().to_bits(), whole.to_bits(), "pieces of {cut}");
        }
    }
}
