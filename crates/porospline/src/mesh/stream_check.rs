//! The mesh check of [`super::check`], accumulated batch by batch over a mesh that is never
//! whole in memory (streaming): each [`Batch`] brings new vertices, triangles that use them,
//! and the window of earlier vertices they use.
//!
//! - Edges are classified through the whole check's adjacency list over each window, as soon
//!   as no later batch can use them; edges between two vertices later batches use wait.
//! - Components: union-find over the window; a component is counted when its last vertex
//!   retires, and the live part of the forest is re-rooted in the next window.
//! - Volume and area are summed in the same fixed chunks of triangles as [`Mesh::check`], in
//!   the same order: the same bits.
//! - Degenerate triangles are decided at the end, against the final bounding box: triangles
//!   small against an upper bound of it are kept as candidates.
//! - Duplicate vertices are sought among the vertices that retire together and the ones that
//!   retired just before: the mesh's vertices are ordered along u, so these are the ones that
//!   can meet unless the map sends distant points of the cube to one point. That case, which
//!   [`Mesh::check`] counts and this check does not, needs a map that is not one to one.
//!
//! [`Mesh::check`]: super::Mesh::check

use glam::DVec3;
use rayon::prelude::*;

use std::sync::atomic::{AtomicBool, AtomicU32, Ordering::Relaxed};

use super::check::{Adjacency, EdgeStats};
use super::forest::Forest;
use super::{position_key, MeshCheck};
use crate::extract::Batch;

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

/// What `sum::<f64>()` of nothing is (the start of every chunk's sum).
fn empty_sum() -> f64 {
    std::iter::empty::<f64>().sum()
}

/// A batch's measures for the check ([`CheckStream::measures`]).
#[derive(Debug, Clone)]
pub struct Measures {
    triangles: usize,
    volume: Vec<f64>,
    area: Vec<f64>,
    /// Squared doubled areas of the triangles of three distinct ids that may be degenerate.
    small: Vec<f64>,
    repeated: usize,
}

impl Measures {
    /// Some triangle of three distinct vertices may have zero area: a sliver
    /// ([`super::sliver`]) the check would count as degenerate.
    pub fn may_have_slivers(&self) -> bool {
        !self.small.is_empty()
    }
}

/// The mesh check accumulated batch by batch ([`CheckStream::push`], then
/// [`CheckStream::finish`]).
#[derive(Debug)]
pub struct CheckStream {
    scale_bound: f64,
    /// The id of the window's first vertex, and which of the window's vertices triangles use.
    base: u32,
    used: Vec<AtomicBool>,
    /// Union-find over the window, by local index.
    parent: Forest,
    /// The positions of the vertices later batches use (the last batch's from `keep_from`).
    carried: Vec<DVec3>,
    /// Directed edges (global ids) between vertices later batches use, waiting for them.
    waiting: Vec<[u32; 2]>,
    /// The sorted keys of the vertices retired last.
    last_keys: Vec<[u64; 3]>,
    volume: ChunkedSum,
    area: ChunkedSum,
    /// Squared doubled areas of triangles that may be degenerate.
    small: Vec<f64>,
    lo: DVec3,
    hi: DVec3,
    triangles: usize,
    vertices: usize,
    edges: EdgeStats,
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
            base: 0,
            used: Vec::new(),
            parent: Forest::default(),
            carried: Vec::new(),
            waiting: Vec::new(),
            last_keys: Vec::new(),
            volume: ChunkedSum::default(),
            area: ChunkedSum::default(),
            small: Vec::new(),
            lo: DVec3::splat(f64::INFINITY),
            hi: DVec3::splat(f64::NEG_INFINITY),
            triangles: 0,
            vertices: 0,
            edges: EdgeStats::default(),
            repeated: 0,
            duplicates: 0,
            components: 0,
        }
    }

    /// The bounding box of the vertices so far (min, max).
    pub fn bounding_box(&self) -> (DVec3, DVec3) {
        (self.lo, self.hi)
    }

    /// Adds a batch. Batches must come in id order, each window starting at the last batch's
    /// `keep_from`.
    pub fn push(&mut self, b: &Batch<'_>) {
        let m = self.measures(b);
        self.push_measured(b, m);
    }

    /// [`CheckStream::push`] with the batch's [`CheckStream::measures`] taken already.
    pub fn push_measured(&mut self, b: &Batch<'_>, m: Measures) {
        assert_eq!(
            b.base, self.base,
            "each window starts at the last keep_from"
        );
        assert_eq!(
            b.first_id as usize,
            self.base as usize + self.used.len(),
            "batches must come in id order"
        );
        assert_eq!(m.triangles, b.triangles.len(), "the batch's own measures");
        let (lo, hi) = super::bounds(b.positions());
        self.lo = self.lo.min(lo);
        self.hi = self.hi.max(hi);
        self.used
            .resize_with(b.window.len(), || AtomicBool::new(false));
        self.parent.grow(b.window.len());
        self.triangles += m.triangles;
        self.volume.extend(&m.volume);
        self.area.extend(&m.area);
        self.small.extend(m.small);
        self.repeated += m.repeated;
        self.topology(b);
        self.retire(b.window, b.keep_from, Some(b.keep_from));
    }

    /// A batch's volume and area terms and its degenerate candidates, for
    /// [`CheckStream::push_measured`]: taken first, they say whether the batch may hold
    /// slivers ([`Measures::may_have_slivers`]) at no extra pass over it.
    pub fn measures(&self, b: &Batch<'_>) -> Measures {
        let bound = super::degenerate_bound(self.scale_bound);
        let terms: Vec<(f64, f64, Option<f64>, bool)> = b
            .triangles
            .par_iter()
            .map(|t| {
                let (p, q, r) = (b.position(t[0]), b.position(t[1]), b.position(t[2]));
                let cross = (q - p).cross(r - p);
                let repeated = t[0] == t[1] || t[1] == t[2] || t[0] == t[2];
                let c2 = cross.length_squared();
                let small = (!repeated && c2 <= bound).then_some(c2);
                (p.dot(q.cross(r)), 0.5 * cross.length(), small, repeated)
            })
            .collect();
        let (volume, area): (Vec<f64>, Vec<f64>) = terms.par_iter().map(|t| (t.0, t.1)).unzip();
        Measures {
            triangles: b.triangles.len(),
            volume,
            area,
            small: terms.par_iter().filter_map(|t| t.2).collect(),
            repeated: terms.par_iter().filter(|t| t.3).count(),
        }
    }

    /// Edges and components (the union-find on the pool, as [`Mesh::check`]'s).
    ///
    /// [`Mesh::check`]: super::Mesh::check
    fn topology(&mut self, b: &Batch<'_>) {
        let (base, used) = (self.base, &self.used);
        b.triangles.par_iter().for_each(|t| {
            for &v in t {
                used[(v - base) as usize].store(true, Relaxed);
            }
        });
        self.parent.union_triangles(b.triangles, base);
        self.classify(b.triangles, Some(b.keep_from));
    }

    /// Classifies the waiting edges and those of `triangles` over the window, but for the
    /// edges between two vertices from `keep_from` on, which wait (none wait at the end,
    /// `None`).
    fn classify(&mut self, triangles: &[[u32; 3]], keep_from: Option<u32>) {
        let base = self.base;
        let waiting = std::mem::take(&mut self.waiting);
        let adjacency = Adjacency::new(self.used.len(), || {
            waiting.iter().map(|e| (e[0] - base, e[1] - base)).chain(
                triangles
                    .iter()
                    .flat_map(|t| (0..3).map(move |e| (t[e] - base, t[(e + 1) % 3] - base))),
            )
        });
        let k0 = keep_from.map(|k| k - base);
        let (stats, wait) = adjacency.classify(|a, b| k0.is_some_and(|k| a >= k && b >= k));
        self.edges += stats;
        self.waiting = wait.iter().map(|e| e.map(|v| v + base)).collect();
    }

    /// Retires the vertices of `window` (ids from the window's base) below `keep_from`: counts
    /// them, their finished components and their duplicates, and moves the window there.
    /// `next` is where the next window starts (`None` at the end).
    fn retire(&mut self, window: &[DVec3], keep_from: u32, next: Option<u32>) {
        let k0 = (keep_from - self.base) as usize;
        let len = self.used.len();
        let used = &self.used;
        // Each vertex's root: the smallest vertex of its component in the window, so a
        // component with a retiring vertex has a retiring root. For each retiring root, its
        // smallest staying vertex (none: the component is finished), the live forest's new
        // root below.
        let roots = self.parent.roots(0..len as u32);
        let rep: Vec<AtomicU32> = (0..k0)
            .into_par_iter()
            .map(|_| AtomicU32::new(u32::MAX))
            .collect();
        let stay = &roots[k0..];
        stay.par_iter().enumerate().for_each(|(local, &r)| {
            if (r as usize) < k0 {
                rep[r as usize].fetch_min(local as u32, Relaxed);
            }
        });
        // The finished components: retiring roots that triangles use (a used vertex's whole
        // component is) and no staying vertex reaches.
        self.components += (0..k0)
            .into_par_iter()
            .filter(|&r| {
                roots[r] as usize == r && used[r].load(Relaxed) && rep[r].load(Relaxed) == u32::MAX
            })
            .count();
        // Duplicates among the retiring vertices and the ones retired before.
        let mut keys: Vec<[u64; 3]> = (0..k0)
            .into_par_iter()
            .filter(|&v| used[v].load(Relaxed))
            .map(|v| position_key(window[v]))
            .collect();
        self.vertices += keys.len();
        keys.par_sort_unstable();
        // In the sorted union of both lists, the repeats are this list's own plus one for
        // each distinct key of this list that the last one holds.
        let own = keys.par_windows(2).filter(|w| w[0] == w[1]).count();
        let last = &self.last_keys;
        let across = keys
            .par_iter()
            .enumerate()
            .filter(|&(i, k)| (i == 0 || keys[i - 1] != *k) && last.binary_search(k).is_ok())
            .count();
        self.duplicates += own + across;
        self.last_keys = keys;
        // The live forest, flattened and re-rooted inside the new window: a component whose
        // root retires takes its smallest staying vertex as its root.
        let k = k0 as u32;
        self.parent = Forest::from_links(
            stay.par_iter()
                .map(|&r| {
                    if r >= k {
                        r - k
                    } else {
                        rep[r as usize].load(Relaxed)
                    }
                })
                .collect(),
        );
        self.used.drain(..k0);
        if next.is_some() {
            self.carried = window[k0..].to_vec();
        }
        self.base = keep_from;
    }

    /// The check of the whole mesh.
    pub fn finish(mut self) -> MeshCheck {
        self.classify(&[], None);
        let carried = std::mem::take(&mut self.carried);
        let top = self.base + self.used.len() as u32;
        self.retire(&carried, top, None);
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
                .filter(|&&c| c <= super::degenerate_bound(scale))
                .count();
        let volume = self.volume.total() / 6.0;
        let e = self.edges;
        let closed = e.boundary == 0 && e.nonmanifold == 0 && e.misoriented == 0;
        MeshCheck {
            triangles: self.triangles,
            vertices: self.vertices,
            edges: e.edges,
            boundary_edges: e.boundary,
            nonmanifold_edges: e.nonmanifold,
            misoriented_edges: e.misoriented,
            degenerate_triangles: degenerate,
            duplicate_vertices: self.duplicates,
            components: self.components,
            euler_characteristic: self.vertices as i64 - e.edges as i64 + self.triangles as i64,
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

    /// A batch kept: base, window (mapped), first id, triangles, keep_from.
    type Kept = (u32, Vec<DVec3>, u32, Vec<[u32; 3]>, u32);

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
            &mut |b: Batch<'_>| -> Result<(), ExtractError> {
                let w: Vec<DVec3> = b.window.iter().map(|&q| map(q)).collect();
                let mut t = b.triangles.to_vec();
                edit(k, &mut t);
                k += 1;
                mesh.positions
                    .extend_from_slice(&w[(b.first_id - b.base) as usize..]);
                mesh.triangles.extend_from_slice(&t);
                out.push((b.base, w, b.first_id, t, b.keep_from));
                Ok(())
            },
        )
        .unwrap();
        (out, mesh)
    }

    fn streamed(b: &[Kept], bound: f64) -> MeshCheck {
        let mut c = CheckStream::new(bound);
        for (base, window, first_id, triangles, keep_from) in b {
            c.push(&Batch {
                base: *base,
                window,
                first_id: *first_id,
                triangles,
                keep_from: *keep_from,
                slabs: (0, 0),
                slab_ends: &[],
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
        // The union-find, the counts and the re-rooting run on the pool: any thread count.
        for threads in [1, 2, 3, 7] {
            let s = crate::on_threads(threads, || streamed(&b, 10.0));
            assert_eq!(s, whole, "{threads} threads");
        }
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
        // A vertex no triangle uses (its triangles taken out of a middle batch): no component.
        let (b, mesh) = batches(cells, &[(1.0, 0.0)], gyroid, bent, |k, t| {
            if k == 1 {
                let x = t[t.len() / 2][0];
                t.retain(|t| !t.contains(&x));
            }
        });
        let whole = mesh.check();
        assert!(whole.vertices < mesh.positions.len(), "{whole:?}");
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
