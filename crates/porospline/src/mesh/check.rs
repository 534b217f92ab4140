//! The mesh check: is a mesh a closed, consistently oriented 2-manifold, and what does it
//! measure (volume, area, components, Euler characteristic)?

use rayon::prelude::*;
use serde::Serialize;

use super::forest::Forest;
use super::Mesh;
use crate::extract::split_lengths;

/// The lengths between consecutive `bounds`.
fn lengths(bounds: &[usize]) -> impl Iterator<Item = usize> + '_ {
    bounds.windows(2).map(|w| w[1] - w[0])
}

/// What [`Mesh::check`] found.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct MeshCheck {
    /// Number of triangles.
    pub triangles: usize,
    /// Number of vertices used by triangles.
    pub vertices: usize,
    /// Number of distinct (undirected) edges.
    pub edges: usize,
    /// Edges used by only one triangle (holes).
    pub boundary_edges: usize,
    /// Edges used by more than two triangles.
    pub nonmanifold_edges: usize,
    /// Edges used twice in the same direction (inconsistent winding).
    pub misoriented_edges: usize,
    /// Triangles with a repeated vertex or zero area.
    pub degenerate_triangles: usize,
    /// Distinct vertices at exactly the same position.
    pub duplicate_vertices: usize,
    /// Connected components (through shared vertices).
    pub components: usize,
    /// V - E + F.
    pub euler_characteristic: i64,
    /// Enclosed volume by the divergence theorem (positive for outward normals).
    pub volume: f64,
    /// Surface area.
    pub area: f64,
    /// Every edge is shared by exactly two triangles in opposite directions.
    pub closed: bool,
    /// Closed, no degenerate triangles, no duplicate vertices, and positive volume.
    pub ok: bool,
}

impl MeshCheck {
    /// Why the mesh is not printable, one phrase each (empty when [`MeshCheck::ok`]).
    pub fn defects(&self) -> Vec<String> {
        let mut d = Vec::new();
        let mut count = |n: usize, what: &str| {
            if n > 0 {
                d.push(format!("{n} {what}"));
            }
        };
        count(self.boundary_edges, "boundary edges (open)");
        count(self.nonmanifold_edges, "non-manifold edges");
        count(self.misoriented_edges, "misoriented edges");
        count(self.degenerate_triangles, "degenerate triangles");
        count(self.duplicate_vertices, "duplicate vertices");
        if self.triangles == 0 {
            d.push("no triangles (an empty solid)".into());
        } else if self.volume.is_nan() || self.volume <= 0.0 {
            d.push(format!(
                "volume {:.3e} is not positive (inverted or flat)",
                self.volume
            ));
        }
        d
    }
}

/// Edge counts: undirected edges, and of them boundary (used once), non-manifold (more than
/// twice) and misoriented (twice in the same direction).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(super) struct EdgeStats {
    pub edges: usize,
    pub boundary: usize,
    pub nonmanifold: usize,
    pub misoriented: usize,
}

impl std::ops::AddAssign for EdgeStats {
    fn add_assign(&mut self, o: EdgeStats) {
        self.edges += o.edges;
        self.boundary += o.boundary;
        self.nonmanifold += o.nonmanifold;
        self.misoriented += o.misoriented;
    }
}

/// Directed edges grouped by their source vertex (a compressed adjacency list), each vertex's
/// targets sorted. An edge from a vertex to itself (a triangle's repeated vertex) is no edge.
pub(super) struct Adjacency {
    start: Vec<u32>,
    targets: Vec<u32>,
}

impl Adjacency {
    /// Over vertices `0..n`, from the directed edges that `edges()` yields. The vertices are
    /// split into one range per thread; each range counts, fills and sorts its own sources'
    /// lists, calling `edges()` twice (to count, then to fill) and skipping the other ranges'
    /// edges, so the writes are disjoint and the result does not depend on the thread count.
    pub(super) fn new<I: Iterator<Item = (u32, u32)>>(
        n: usize,
        edges: impl Fn() -> I + Sync,
    ) -> Self {
        let parts = rayon::current_num_threads().clamp(1, 64).min(n.max(1));
        let bounds: Vec<usize> = (0..=parts).map(|p| p * n / parts).collect();
        let mut start = vec![0u32; n + 1];
        // start[x + 1] counts x's edges; range p owns start[b_p + 1..b_(p+1) + 1].
        split_lengths(&mut start[1..], lengths(&bounds))
            .into_par_iter()
            .enumerate()
            .for_each(|(p, counts)| {
                let (lo, hi) = (bounds[p] as u32, bounds[p + 1] as u32);
                for (x, y) in edges() {
                    if x != y && (lo..hi).contains(&x) {
                        counts[(x - lo) as usize] += 1;
                    }
                }
            });
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut targets = vec![0u32; start[n] as usize];
        let edge_bounds: Vec<usize> = bounds.iter().map(|&b| start[b] as usize).collect();
        let start_ref = &start;
        split_lengths(&mut targets, lengths(&edge_bounds))
            .into_par_iter()
            .enumerate()
            .for_each(|(p, out)| {
                let (lo, hi) = (bounds[p], bounds[p + 1]);
                let base = start_ref[lo];
                let mut fill: Vec<u32> = start_ref[lo..hi].iter().map(|&s| s - base).collect();
                for (x, y) in edges() {
                    if x != y && (lo as u32..hi as u32).contains(&x) {
                        let f = &mut fill[x as usize - lo];
                        out[*f as usize] = y;
                        *f += 1;
                    }
                }
                // Each source's targets sorted (a few each).
                for v in lo..hi {
                    out[(start_ref[v] - base) as usize..(start_ref[v + 1] - base) as usize]
                        .sort_unstable();
                }
            });
        Adjacency { start, targets }
    }

    fn out(&self, v: usize) -> &[u32] {
        &self.targets[self.start[v] as usize..self.start[v + 1] as usize]
    }

    /// Classifies each undirected edge by how often it is used in each direction, but for the
    /// edges `wait(a, b)` picks, which are returned as their directed edges instead.
    pub(super) fn classify(
        &self,
        wait: impl Fn(u32, u32) -> bool + Sync,
    ) -> (EdgeStats, Vec<[u32; 2]>) {
        let count = |list: &[u32], x: u32| {
            let lo = list.partition_point(|&y| y < x);
            list[lo..].iter().take_while(|&&y| y == x).count()
        };
        (0..self.start.len() - 1)
            .into_par_iter()
            .fold(
                || (EdgeStats::default(), Vec::new()),
                |(mut st, mut waiting), a| {
                    let list = self.out(a);
                    let a = a as u32;
                    let mut i = 0;
                    while i < list.len() {
                        let b = list[i];
                        let f = list[i..].iter().take_while(|&&y| y == b).count();
                        i += f;
                        let r = count(self.out(b as usize), a);
                        // Each undirected edge once: at its smaller end, or at the larger end
                        // when the smaller end never leads to it.
                        if !(b > a || r == 0) {
                            continue;
                        }
                        if wait(a, b) {
                            waiting.extend(std::iter::repeat_n([a, b], f));
                            waiting.extend(std::iter::repeat_n([b, a], r));
                            continue;
                        }
                        st.edges += 1;
                        match f + r {
                            1 => st.boundary += 1,
                            2 if f == 1 => {}
                            2 => st.misoriented += 1,
                            _ => st.nonmanifold += 1,
                        }
                    }
                    (st, waiting)
                },
            )
            .reduce(
                || (EdgeStats::default(), Vec::new()),
                |(mut x, mut wx), (y, wy)| {
                    x += y;
                    wx.extend(wy);
                    (x, wx)
                },
            )
    }
}

impl Mesh {
    /// The edge counts of the whole mesh.
    fn edge_stats(&self) -> EdgeStats {
        let adjacency = Adjacency::new(self.positions.len(), || {
            self.triangles
                .iter()
                .flat_map(|t| (0..3).map(move |e| (t[e], t[(e + 1) % 3])))
        });
        adjacency.classify(|_, _| false).0
    }

    /// The vertices joined through the triangles.
    fn vertex_forest(&self) -> Forest {
        let forest = Forest::new(self.positions.len());
        forest.union_triangles(&self.triangles, 0);
        forest
    }

    /// The union-find of [`Mesh::triangle_components`]: the forest (its links reused as
    /// scratch by the caller) and every triangle's root.
    fn triangle_roots(&self) -> (Forest, Vec<u32>) {
        let forest = self.vertex_forest();
        let roots = self
            .triangles
            .par_iter()
            .map(|t| forest.find(t[0]))
            .collect();
        (forest, roots)
    }

    /// The number of connected components, without numbering them: the distinct roots of
    /// the triangles, each counted by the first thread to set its bit (one bit per vertex,
    /// rather than a root per triangle: 53 MB less fresh memory for balljoint at 200^3).
    fn component_count(&self) -> usize {
        use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
        let forest = self.vertex_forest();
        let bits: Vec<AtomicU64> = (0..self.positions.len().div_ceil(64))
            .map(|_| AtomicU64::new(0))
            .collect();
        self.triangles
            .par_iter()
            .filter(|t| {
                let r = forest.find(t[0]) as usize;
                let (word, bit) = (&bits[r / 64], 1u64 << (r % 64));
                // Read first: most triangles find their root set, and a read shares the line.
                word.load(Relaxed) & bit == 0 && word.fetch_or(bit, Relaxed) & bit == 0
            })
            .count()
    }

    /// The connected component (through shared vertices) of every triangle, numbered from 0
    /// in the order of each component's first triangle, and the number of triangles in each.
    ///
    /// In parallel: a union-find whose links go from a root to a smaller root (by compare and
    /// swap), so that every component's root is its smallest vertex whatever the threads'
    /// order; then each root's first triangle (an atomic minimum) gives the numbering. The
    /// result is the same on any thread count.
    pub fn triangle_components(&self) -> (Vec<u32>, Vec<usize>) {
        use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};
        const NONE: u32 = u32::MAX;
        let (forest, mut labels) = self.triangle_roots();
        let first = forest.links();
        // Each root's first triangle.
        first.par_iter().for_each(|f| f.store(NONE, Relaxed));
        labels.par_iter().enumerate().for_each(|(i, &r)| {
            first[r as usize].fetch_min(i as u32, Relaxed);
        });
        let mut order: Vec<(u32, u32)> = first
            .par_iter()
            .enumerate()
            .filter_map(|(r, f)| {
                let f = f.load(Relaxed);
                (f != NONE).then_some((f, r as u32))
            })
            .collect();
        order.par_sort_unstable();
        // The roots' numbers in place of their first triangles, then every triangle's.
        order
            .par_iter()
            .enumerate()
            .for_each(|(k, &(_, r))| first[r as usize].store(k as u32, Relaxed));
        labels
            .par_iter_mut()
            .for_each(|l| *l = first[*l as usize].load(Relaxed));
        // Sizes by runs of one label (a component's triangles mostly come together).
        let sizes: Vec<AtomicUsize> = (0..order.len()).map(|_| AtomicUsize::new(0)).collect();
        labels.par_chunks(1 << 14).for_each(|c| {
            let mut run = (c[0], 0);
            for &l in c {
                if l == run.0 {
                    run.1 += 1;
                } else {
                    sizes[run.0 as usize].fetch_add(run.1, Relaxed);
                    run = (l, 1);
                }
            }
            sizes[run.0 as usize].fetch_add(run.1, Relaxed);
        });
        (
            labels,
            sizes.into_iter().map(AtomicUsize::into_inner).collect(),
        )
    }

    /// Checks that the mesh is a closed, consistently oriented 2-manifold and measures it.
    /// The edge counts, the components (a parallel union-find), the duplicate positions and the
    /// sums run side by side, each parallel inside where it can be.
    pub fn check(&self) -> MeshCheck {
        self.check_knowing(None)
    }

    /// [`Mesh::check`], given the mesh's [`Mesh::signed_volume`] and
    /// [`Mesh::bounding_box`] when they are known already.
    pub(crate) fn check_knowing(
        &self,
        known: Option<(f64, (glam::DVec3, glam::DVec3))>,
    ) -> MeshCheck {
        let n = self.positions.len();
        let p = &self.positions;
        let volume = known.map(|(v, _)| v);
        let scale = {
            let (lo, hi) = known.map_or_else(|| self.bounding_box(), |(_, b)| b);
            (hi - lo).length_squared().max(f64::MIN_POSITIVE)
        };
        let degenerate = || {
            self.triangles
                .par_iter()
                .filter(|t| {
                    if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                        return true;
                    }
                    let (a, b, c) = (p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]);
                    (b - a).cross(c - a).length_squared() <= super::degenerate_bound(scale)
                })
                .count()
        };
        // Vertices used by a triangle, and how many of them share a position.
        let used_and_duplicates = || {
            use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
            let used: Vec<AtomicBool> = (0..n).map(|_| AtomicBool::new(false)).collect();
            self.triangles.par_chunks(1 << 13).for_each(|c| {
                for &v in c.iter().flatten() {
                    used[v as usize].store(true, Relaxed);
                }
            });
            let used: Vec<bool> = used.into_iter().map(AtomicBool::into_inner).collect();
            let vertices = used.par_iter().filter(|&&u| u).count();
            (vertices, duplicate_positions(p, &used))
        };
        let (
            (
                EdgeStats {
                    edges,
                    boundary,
                    nonmanifold,
                    misoriented,
                },
                components,
            ),
            ((vertices, duplicates), (degenerate, (volume, area))),
        ) = rayon::join(
            || rayon::join(|| self.edge_stats(), || self.component_count()),
            || {
                rayon::join(used_and_duplicates, || {
                    rayon::join(degenerate, || {
                        (volume.unwrap_or_else(|| self.signed_volume()), self.area())
                    })
                })
            },
        );
        let closed = boundary == 0 && nonmanifold == 0 && misoriented == 0;
        MeshCheck {
            triangles: self.triangles.len(),
            vertices,
            edges,
            boundary_edges: boundary,
            nonmanifold_edges: nonmanifold,
            misoriented_edges: misoriented,
            degenerate_triangles: degenerate,
            duplicate_vertices: duplicates,
            components,
            euler_characteristic: vertices as i64 - edges as i64 + self.triangles.len() as i64,
            volume,
            area,
            closed,
            ok: closed
                && degenerate == 0
                && duplicates == 0
                && volume > 0.0
                && !self.triangles.is_empty(),
        }
    }
}

/// How many of the used vertices (`used[v]`) share their position with an earlier one: the
/// used count less the distinct positions. The positions' 63-bit hashes are sorted, and only
/// those whose hash repeats are compared whole, so that a mesh without duplicates sorts 8
/// bytes per vertex instead of 24.
fn duplicate_positions(p: &[glam::DVec3], used: &[bool]) -> usize {
    let key = |v: usize| super::position_key(p[v]);
    // Unused vertices hash to u64::MAX, which no position does: they sort last, and go.
    let mut hashes: Vec<u64> = p
        .par_iter()
        .zip(used)
        .map(|(&q, &u)| {
            if u {
                position_hash(super::position_key(q))
            } else {
                u64::MAX
            }
        })
        .collect();
    hashes.par_sort_unstable();
    hashes.truncate(hashes.partition_point(|&h| h != u64::MAX));
    let mut repeated: Vec<u64> = hashes
        .windows(2)
        .filter(|w| w[0] == w[1])
        .map(|w| w[0])
        .collect();
    if repeated.is_empty() {
        return 0;
    }
    repeated.dedup();
    // The vertices whose hash repeats, compared by their whole positions.
    let mut keys: Vec<[u64; 3]> = (0..p.len())
        .into_par_iter()
        .filter(|&v| used[v])
        .map(key)
        .filter(|&k| repeated.binary_search(&position_hash(k)).is_ok())
        .collect();
    keys.par_sort_unstable();
    keys.windows(2).filter(|w| w[0] == w[1]).count()
}

/// A 63-bit hash of a position's key (splitmix64's finalizer over the three words), never
/// `u64::MAX`.
fn position_hash(k: [u64; 3]) -> u64 {
    let mix = |mut z: u64| {
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    mix(k[2] ^ mix(k[1] ^ mix(k[0]))) >> 1
}

#[cfg(test)]
mod test {
    use glam::DVec3;

    use super::*;

    /// Numbers below `m`, from a xorshift generator seeded with `seed` (repeatable).
    fn below(mut x: u64) -> impl FnMut(u32) -> u32 {
        move |m| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x % m as u64) as u32
        }
    }

    fn tetra() -> Mesh {
        Mesh {
            positions: vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z],
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        }
    }

    #[test]
    fn closed_tetrahedron() {
        let c = tetra().check();
        assert!(c.ok, "{c:?}");
        assert_eq!(
            (
                c.vertices,
                c.edges,
                c.triangles,
                c.euler_characteristic,
                c.components
            ),
            (4, 6, 4, 2, 1)
        );
        assert!((c.volume - 1.0 / 6.0).abs() < 1e-15);
    }

    /// The components by a serial union-find, numbered in the order of each one's first
    /// triangle (the reference for the parallel one).
    fn serial_components(m: &Mesh) -> (Vec<u32>, Vec<usize>) {
        let mut parent: Vec<usize> = (0..m.positions.len()).collect();
        fn root(parent: &mut [usize], mut x: usize) -> usize {
            while parent[x] != x {
                parent[x] = parent[parent[x]];
                x = parent[x];
            }
            x
        }
        for t in &m.triangles {
            let a = root(&mut parent, t[0] as usize);
            for &v in &t[1..] {
                let b = root(&mut parent, v as usize);
                parent[b] = a;
            }
        }
        let mut number = vec![u32::MAX; parent.len()];
        let mut sizes = Vec::new();
        let labels = m
            .triangles
            .iter()
            .map(|t| {
                let r = root(&mut parent, t[0] as usize);
                if number[r] == u32::MAX {
                    number[r] = sizes.len() as u32;
                    sizes.push(0);
                }
                sizes[number[r] as usize] += 1;
                number[r]
            })
            .collect();
        (labels, sizes)
    }

    #[test]
    fn components_match_a_serial_union_find_on_any_thread_count() {
        // Random triangles over part of the vertices: from thousands of small components to
        // one that takes nearly all, and vertices no triangle uses.
        let mut x = 0x2545_F491_4F6C_DD1Du64;
        let mut next = move |n: u64| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x % n) as u32
        };
        for (vertices, used, triangles) in [
            (30_000, 20_000, 6_000),
            (30_000, 20_000, 40_000),
            (9, 9, 2),
            (4, 4, 0),
        ] {
            let m = Mesh {
                positions: vec![DVec3::ZERO; vertices],
                triangles: (0..triangles)
                    .map(|_| [next(used), next(used), next(used)])
                    .collect(),
            };
            let want = serial_components(&m);
            for threads in [1, 2, 3, 7] {
                let got = crate::on_threads(threads, || m.triangle_components());
                assert_eq!(
                    crate::on_threads(threads, || m.component_count()),
                    want.1.len()
                );
                assert!(
                    got == want,
                    "{triangles} triangles, {threads} threads: {} components against {}",
                    got.1.len(),
                    want.1.len()
                );
            }
            eprintln!("{triangles} triangles: {} components", want.1.len());
        }
    }

    #[test]
    fn components_and_retain() {
        let mut m = tetra();
        let mut far = tetra();
        for p in far.positions.iter_mut() {
            *p += DVec3::splat(5.0);
        }
        let off = m.positions.len() as u32;
        m.positions.extend(far.positions);
        m.triangles
            .extend(far.triangles.iter().map(|t| t.map(|v| v + off)));
        m.triangles.truncate(7); // the second tetrahedron loses a face: 3 triangles
        let (labels, sizes) = m.triangle_components();
        assert_eq!(sizes, vec![4, 3]);
        assert_eq!(labels, vec![0, 0, 0, 0, 1, 1, 1]);
        let keep: Vec<bool> = labels.iter().map(|&l| l == 0).collect();
        let map = m.retain_triangles(&keep);
        assert_eq!(m.positions.len(), 4);
        assert_eq!(&map[..4], &[0, 1, 2, 3]);
        assert!(map[4..].iter().all(|&x| x == u32::MAX));
        assert!(m.check().ok);
    }

    #[test]
    fn finds_defects() {
        let mut m = tetra();
        m.triangles[3].swap(1, 2);
        let c = m.check();
        assert!(!c.closed && c.misoriented_edges == 3);
        let mut m = tetra();
        m.triangles.pop();
        let c = m.check();
        assert_eq!(c.boundary_edges, 3);
        let mut m = tetra();
        m.flip();
        let c = m.check();
        assert!(c.closed && !c.ok && c.volume < 0.0);
        let mut m = tetra();
        m.positions.push(DVec3::X);
        m.triangles[1] = [0, 4, 3];
        let c = m.check();
        assert_eq!(c.duplicate_vertices, 1);
        // -0 and 0 are the same coordinate.
        let mut m = tetra();
        m.positions.push(DVec3::new(-0.0, 0.0, -0.0));
        m.triangles[0][0] = 4;
        assert_eq!(m.check().duplicate_vertices, 1);
        // Two tetrahedra glued along one edge only: that edge has four triangles.
        let mut m = tetra();
        let off = m.positions.len() as u32;
        m.positions.extend([
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, -1.0, 0.0),
            DVec3::new(0.0, 0.0, -1.0),
        ]);
        let second = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
        for t in second {
            m.triangles.push(t.map(|i| if i < 2 { i } else { i + off }));
        }
        let c = m.check();
        assert_eq!(
            (c.nonmanifold_edges, c.boundary_edges, c.misoriented_edges),
            (1, 0, 0),
            "{c:?}"
        );
        assert!(!c.closed);
    }

    #[test]
    fn duplicate_positions_match_a_count_of_distinct_positions() {
        // Positions drawn from a few values per axis, so that many repeat (with -0 beside 0),
        // some vertices unused; against the used count less a set of distinct keys.
        let mut pick = below(0x2545_f491_4f6c_dd1d);
        let values = [0.0, -0.0, 1.0, 0.5, -2.25];
        for (n, kinds) in [(0, 5), (1, 5), (50, 2), (2000, 5), (5000, 1)] {
            let p: Vec<DVec3> = (0..n)
                .map(|_| {
                    let mut c = || values[pick(kinds) as usize];
                    DVec3::new(c(), c(), c())
                })
                .collect();
            let used: Vec<bool> = (0..n).map(|_| pick(4) != 0).collect();
            let distinct: std::collections::HashSet<[u64; 3]> = (0..n)
                .filter(|&v| used[v])
                .map(|v| super::super::position_key(p[v]))
                .collect();
            let count = used.iter().filter(|&&u| u).count();
            assert_eq!(
                duplicate_positions(&p, &used),
                count - distinct.len(),
                "{n}"
            );
        }
        // Distinct positions: none.
        let p: Vec<DVec3> = (0..3000).map(|i| DVec3::new(i as f64, 0.5, -1.0)).collect();
        assert_eq!(duplicate_positions(&p, &vec![true; p.len()]), 0);
    }

    #[test]
    fn components_match_a_breadth_first_search() {
        // Random sparse triangles over many vertices (many components, long chains), against
        // a breadth-first search: the same labels, numbered in order of first appearance.
        let mut next = below(0x1234_5678_9ABC_DEF0);
        for (n, count) in [(1000u32, 300usize), (200_000, 90_000), (50_000, 60_000)] {
            let triangles: Vec<[u32; 3]> = (0..count)
                .map(|_| {
                    let a = next(n);
                    [a, (a + 1 + next(7)) % n, next(n)]
                })
                .collect();
            let mesh = Mesh {
                positions: vec![glam::DVec3::ZERO; n as usize],
                triangles: triangles.clone(),
            };
            let (labels, sizes) = mesh.triangle_components();
            // Reference: vertex graph, BFS from each triangle's first vertex in order.
            let mut adj = vec![Vec::new(); n as usize];
            for t in &triangles {
                for e in 0..3 {
                    adj[t[e] as usize].push(t[(e + 1) % 3]);
                    adj[t[(e + 1) % 3] as usize].push(t[e]);
                }
            }
            let mut comp = vec![u32::MAX; n as usize];
            let mut next_label = 0u32;
            let mut want = Vec::new();
            for t in &triangles {
                let s = t[0] as usize;
                if comp[s] == u32::MAX {
                    let mut queue = vec![s];
                    comp[s] = next_label;
                    while let Some(v) = queue.pop() {
                        for &w in &adj[v] {
                            if comp[w as usize] == u32::MAX {
                                comp[w as usize] = next_label;
                                queue.push(w as usize);
                            }
                        }
                    }
                    next_label += 1;
                }
                want.push(comp[s]);
            }
            assert_eq!(labels, want, "n {n}");
            assert_eq!(sizes.len(), next_label as usize);
            assert_eq!(sizes.iter().sum::<usize>(), count);
        }
    }

    #[test]
    fn adjacency_is_the_same_on_any_thread_count() {
        // Random directed edges (with self-edges, repeats and vertices without edges) against
        // a reference built by sorting; on 1, 2, 3 and 7 threads, so the ranges split
        // unevenly and some hold no edge at all.
        let mut next = below(0x0F1E_2D3C_4B5A_6978);
        for (n, count) in [(1usize, 3usize), (5, 0), (10, 40), (997, 5000)] {
            let edges: Vec<(u32, u32)> = (0..count)
                .map(|_| (next(n as u32), next(n as u32)))
                .collect();
            let mut want: Vec<(u32, u32)> = edges.iter().copied().filter(|e| e.0 != e.1).collect();
            want.sort_unstable();
            for threads in [1, 2, 3, 7] {
                let a = crate::on_threads(threads, || Adjacency::new(n, || edges.iter().copied()));
                let got: Vec<(u32, u32)> = (0..n)
                    .flat_map(|v| a.out(v).iter().map(move |&y| (v as u32, y)))
                    .collect();
                assert_eq!(got, want, "n {n}, {threads} threads");
                assert_eq!(a.start.len(), n + 1);
            }
        }
    }
}
