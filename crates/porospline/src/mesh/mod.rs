//! Triangle meshes: mapping through the TBSS, checks (closed, manifold, oriented), volume,
//! and preview pictures.
//!
//! Layer: above [`crate::extract`] (a mesh takes over an [`ExtractBuffer`]) and
//! [`crate::tbss`] (mapping).

mod check;
mod forest;
pub mod render;
pub mod simplify;
pub mod sliver;
mod stream_check;
pub mod thickness;

pub use check::MeshCheck;
pub use stream_check::{CheckStream, ChunkedSum, Measures};

use crate::extract::{Batch, ExtractBuffer};
use crate::tbss::{Orientation, Tbss};
use glam::DVec3;
use rayon::prelude::*;

/// A triangle mesh with shared vertices.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<DVec3>,
    /// Triangles as vertex indices, counter-clockwise seen from outside the material.
    pub triangles: Vec<[u32; 3]>,
}

/// The smallest and largest coordinates of `points`, in parallel (infinite, min above max,
/// when there are none). Minima and maxima are exact, so the box is the same on any thread
/// count.
pub(crate) fn bounds(points: &[DVec3]) -> (DVec3, DVec3) {
    let empty = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    points
        .par_chunks(1 << 16)
        .map(|c| c.iter().fold(empty, |(lo, hi), &p| (lo.min(p), hi.max(p))))
        .reduce(|| empty, |(a, b), (c, d)| (a.min(c), b.max(d)))
}

/// The squared doubled area at or under which a triangle counts as degenerate, in a mesh
/// whose bounding box has the squared diagonal `scale` (or less): 1e-30 of it, squared. The
/// checks ([`Mesh::check`], [`CheckStream`]) and the slivers ([`sliver`]) share it.
pub fn degenerate_bound(scale: f64) -> f64 {
    let scale = scale.max(f64::MIN_POSITIVE);
    1e-30 * scale * scale
}

impl Mesh {
    /// The signed volume enclosed (divergence theorem), positive when normals point outward.
    pub fn signed_volume(&self) -> f64 {
        let p = &self.positions;
        self.triangle_sum(|t| {
            let (a, b, c) = (p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]);
            a.dot(b.cross(c))
        }) / 6.0
    }

    /// [`Mesh::signed_volume`] (the same bits), and whether some triangle has a squared
    /// doubled area of at most `bound`: maybe a sliver ([`sliver`]), looked for in the same
    /// pass.
    pub fn signed_volume_and_slivers(&self, bound: f64) -> (f64, bool) {
        let p = &self.positions;
        let (sum, sliver) = self.triangle_sum_and_any(|t| {
            let (a, b, c) = (p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]);
            // Without a branch (a repeated corner, which no extraction makes, raises the flag
            // too, and the search then finds no sliver).
            let small = (b - a).cross(c - a).length_squared() <= bound;
            (a.dot(b.cross(c)), small)
        });
        (sum / 6.0, sliver)
    }

    /// The sum of `f` over the triangles, in parallel but in fixed chunks added in a fixed
    /// order, so volumes and areas are the same bits on any number of threads.
    fn triangle_sum(&self, f: impl Fn(&[u32; 3]) -> f64 + Sync) -> f64 {
        self.triangle_sum_and_any(|t| (f(t), false)).0
    }

    /// [`Mesh::triangle_sum`] of the first of what `f` gives, and whether the second was true
    /// for any triangle.
    fn triangle_sum_and_any(&self, f: impl Fn(&[u32; 3]) -> (f64, bool) + Sync) -> (f64, bool) {
        let partial: Vec<(f64, bool)> = self
            .triangles
            .par_chunks(stream_check::SUM_CHUNK)
            .map(|c| {
                let mut any = false;
                let sum = (c.iter())
                    .map(|t| {
                        let (x, flag) = f(t);
                        any |= flag;
                        x
                    })
                    .sum::<f64>();
                (sum, any)
            })
            .collect();
        (
            partial.iter().map(|x| x.0).sum(),
            partial.iter().any(|x| x.1),
        )
    }

    /// The total surface area.
    pub fn area(&self) -> f64 {
        let p = &self.positions;
        self.triangle_sum(|t| {
            let (a, b, c) = (p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]);
            0.5 * (b - a).cross(c - a).length()
        })
    }

    /// Reverses every triangle's winding.
    pub fn flip(&mut self) {
        self.triangles.par_iter_mut().for_each(|t| t.swap(1, 2));
    }

    /// The axis-aligned bounding box (min, max); zero for an empty mesh. In parallel (min
    /// and max are exact, so the same on any thread count).
    pub fn bounding_box(&self) -> (DVec3, DVec3) {
        if self.positions.is_empty() {
            return (DVec3::ZERO, DVec3::ZERO);
        }
        bounds(&self.positions)
    }

    /// Maps a mesh of the parameter cube through the TBSS: same vertices in the same order and
    /// same triangles, winding flipped when the TBSS is left-handed so that normals still point
    /// out of the material.
    pub fn map_through(&self, tbss: &Tbss, orientation: Orientation) -> Mesh {
        self.map_through_with_progress(tbss, orientation, false, &|_, _| {})
    }

    /// [`Mesh::map_through`], each image rounded to the nearest `f32` when `round` (see
    /// [`round_to_f32`]), calling `progress(vertices mapped, vertices)` as chunks of vertices
    /// finish (from any thread).
    pub fn map_through_with_progress(
        &self,
        tbss: &Tbss,
        orientation: Orientation,
        round: bool,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Mesh {
        let positions = map_points(tbss, &self.positions, round, progress);
        // The triangles copied in parallel, flipped on the way when the TBSS is left-handed.
        let flip = orientation == Orientation::Negative;
        let triangles = self
            .triangles
            .par_iter()
            .map(|&[a, b, c]| if flip { [a, c, b] } else { [a, b, c] })
            .collect();
        Mesh {
            positions,
            triangles,
        }
    }

    /// [`Mesh::map_through_with_progress`] on this mesh itself: each vertex replaced by its
    /// image and the winding flipped in place, with no second copy of the mesh.
    pub fn map_in_place_with_progress(
        &mut self,
        tbss: &Tbss,
        orientation: Orientation,
        round: bool,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) {
        map_chunks(tbss, &mut self.positions, None, round, progress);
        if orientation == Orientation::Negative {
            self.flip();
        }
    }

    /// Appends a batch of a mesh that comes in batches ([`Batch`]): its new vertices and its
    /// triangles, whose ids are this mesh's when every batch before it was appended.
    pub fn push_batch(&mut self, b: &Batch<'_>) {
        self.positions.extend_from_slice(b.positions());
        self.triangles.extend_from_slice(b.triangles);
    }

    /// Merges each vertex into the first one at the same position (bit for bit, -0 read as
    /// 0), renumbering the triangles; returns how many vertices were merged away.
    pub fn weld_identical(&mut self) -> usize {
        self.weld_with_capacity(self.positions.len())
    }

    /// [`Mesh::weld_identical`], its index sized for `capacity` distinct positions.
    pub(crate) fn weld_with_capacity(&mut self, capacity: usize) -> usize {
        let mut index: std::collections::HashMap<[u64; 3], u32> =
            std::collections::HashMap::with_capacity(capacity);
        let mut positions = Vec::new();
        let map: Vec<u32> = (self.positions.iter())
            .map(|&p| {
                *index.entry(position_key(p)).or_insert_with(|| {
                    positions.push(p);
                    (positions.len() - 1) as u32
                })
            })
            .collect();
        let merged = self.positions.len() - positions.len();
        if merged > 0 {
            for t in &mut self.triangles {
                *t = t.map(|v| map[v as usize]);
            }
            self.positions = positions;
        }
        merged
    }

    /// Keeps the triangles with `keep[i]` and the vertices they use, in their order; returns
    /// the new index of every old vertex (`u32::MAX` for a dropped one).
    pub fn retain_triangles(&mut self, keep: &[bool]) -> Vec<u32> {
        let mut map = vec![u32::MAX; self.positions.len()];
        let mut used = vec![false; self.positions.len()];
        for (t, &k) in self.triangles.iter().zip(keep) {
            if k {
                for &v in t {
                    used[v as usize] = true;
                }
            }
        }
        let mut positions = Vec::new();
        for (i, &u) in used.iter().enumerate() {
            if u {
                map[i] = positions.len() as u32;
                positions.push(self.positions[i]);
            }
        }
        self.triangles = self
            .triangles
            .iter()
            .zip(keep)
            .filter(|(_, &k)| k)
            .map(|(t, _)| t.map(|v| map[v as usize]))
            .collect();
        self.positions = positions;
        map
    }
}

/// `p` with each coordinate rounded to the nearest `f32`: the point a file with 32-bit
/// coordinates (STL, PLY, 3MF as written here) holds.
#[inline]
pub fn round_to_f32(p: DVec3) -> DVec3 {
    DVec3::new(p.x as f32 as f64, p.y as f32 as f64, p.z as f32 as f64)
}

/// The step between neighbouring `f32` values at `r` (its unit in the last place; 0 for 0 or
/// a value that is not finite).
pub fn f32_step(r: f64) -> f64 {
    let x = r.abs() as f32;
    if x.is_finite() && x > 0.0 {
        (f32::from_bits(x.to_bits() + 1) - x) as f64
    } else {
        0.0
    }
}

/// `tbss` at every parameter point (u, v, w), rounded to the nearest `f32` when `round`, in
/// parallel by chunks, calling `progress(points mapped, points)` as chunks finish (from any
/// thread).
pub fn map_points(
    tbss: &Tbss,
    params: &[DVec3],
    round: bool,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Vec<DVec3> {
    let mut positions = vec![DVec3::ZERO; params.len()];
    map_chunks(tbss, &mut positions, Some(params), round, progress);
    positions
}

/// Sets `out[i]` to `tbss` at `params[i]`, or at `out[i]` itself when `params` is `None`
/// (rounded to the nearest `f32` when `round`), in parallel by chunks, calling
/// `progress(points mapped, points)` as chunks finish.
fn map_chunks(
    tbss: &Tbss,
    out: &mut [DVec3],
    params: Option<&[DVec3]>,
    round: bool,
    progress: &(dyn Fn(usize, usize) + Sync),
) {
    use std::sync::atomic::{AtomicUsize, Ordering};
    const CHUNK: usize = 4096;
    let total = out.len();
    debug_assert!(params.is_none_or(|p| p.len() == total));
    let done = AtomicUsize::new(0);
    out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, o)| {
        let from = params.map(|p| &p[c * CHUNK..c * CHUNK + o.len()]);
        for (k, x) in o.iter_mut().enumerate() {
            let q = from.map_or(*x, |f| f[k]);
            *x = tbss.eval(q.x, q.y, q.z);
            if round {
                *x = round_to_f32(*x);
            }
        }
        let d = done.fetch_add(o.len(), Ordering::Relaxed) + o.len();
        // Every 64 chunks: often enough for a bar, rare enough to cost nothing.
        if d % (64 * CHUNK) < o.len() || d == total {
            progress(d, total);
        }
    });
}

/// The bits of a position with -0 read as 0: equal coordinates give equal keys, so that
/// merging and duplicate checks see -0 and 0 as the same point.
pub(crate) fn position_key(p: DVec3) -> [u64; 3] {
    // -0 + 0 is +0 in IEEE arithmetic; every other value is unchanged.
    [
        (p.x + 0.0).to_bits(),
        (p.y + 0.0).to_bits(),
        (p.z + 0.0).to_bits(),
    ]
}

impl From<ExtractBuffer> for Mesh {
    /// The solid in the parameter cube as a mesh (no copy).
    fn from(b: ExtractBuffer) -> Self {
        Mesh {
            positions: b.positions,
            triangles: b.triangles,
        }
    }
}
