//! A union-find forest built and read on the pool: links only ever go from a root to a
//! smaller root (by compare and swap), so every tree's root is its smallest vertex whatever
//! the threads' order, and a stale read still leads to an ancestor.

use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

use rayon::prelude::*;

/// Triangles per task of [`Forest::union_triangles`].
const CHUNK: usize = 1 << 12;

/// The forest over vertices `0..len`.
#[derive(Debug, Default)]
pub(super) struct Forest {
    parent: Vec<AtomicU32>,
}

impl Forest {
    /// Every vertex of `0..n` its own root.
    pub(super) fn new(n: usize) -> Forest {
        let mut f = Forest::default();
        f.grow(n);
        f
    }

    /// A forest of these links (each at most its vertex).
    pub(super) fn from_links(links: Vec<u32>) -> Forest {
        debug_assert!(links.iter().enumerate().all(|(v, &p)| p as usize <= v));
        Forest {
            parent: links.into_iter().map(AtomicU32::new).collect(),
        }
    }

    /// Adds vertices, each its own root, up to `n`.
    pub(super) fn grow(&mut self, n: usize) {
        let old = self.parent.len() as u32;
        self.parent.extend((old..n as u32).map(AtomicU32::new));
    }

    /// The links, reused by callers as scratch once the roots are read.
    pub(super) fn links(&self) -> &[AtomicU32] {
        &self.parent
    }

    /// The root of `x` (the smallest vertex of its tree), halving the path on the way.
    pub(super) fn find(&self, mut x: u32) -> u32 {
        let parent = &self.parent;
        loop {
            let up = parent[x as usize].load(Relaxed);
            if up == x {
                return x;
            }
            let grand = parent[up as usize].load(Relaxed);
            if grand != up {
                let _ = parent[x as usize].compare_exchange(up, grand, Relaxed, Relaxed);
            }
            x = grand;
        }
    }

    /// Joins the trees of `a` and `b`.
    pub(super) fn union(&self, mut a: u32, mut b: u32) {
        loop {
            a = self.find(a);
            b = self.find(b);
            if a == b {
                return;
            }
            let (high, low) = if a > b { (a, b) } else { (b, a) };
            // Linked only while still a root; else another thread linked it: again.
            if self.parent[high as usize]
                .compare_exchange(high, low, Relaxed, Relaxed)
                .is_ok()
            {
                return;
            }
        }
    }

    /// Joins each triangle's vertices (ids less `base`), in parallel.
    pub(super) fn union_triangles(&self, triangles: &[[u32; 3]], base: u32) {
        triangles.par_chunks(CHUNK).for_each(|c| {
            for t in c {
                self.union(t[0] - base, t[1] - base);
                self.union(t[0] - base, t[2] - base);
            }
        });
    }

    /// The roots of `vertices`, in parallel.
    pub(super) fn roots(&self, vertices: std::ops::Range<u32>) -> Vec<u32> {
        vertices.into_par_iter().map(|v| self.find(v)).collect()
    }
}
