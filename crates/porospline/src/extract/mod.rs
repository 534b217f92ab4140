//! From a sampled field to a closed solid in the parameter cube: marching tetrahedra on a
//! regular grid, with the six faces of the cube capped, sharing every cut vertex.
//!
//! The material is the set where every *level* `sign * g + offset` is non-negative, with
//! g = psi - C sampled at the grid nodes (one level for pore and rod, two for a sheet, whose
//! surfaces never meet because the two levels sum to the thickness). Each cube of the grid is
//! cut into the six Kuhn tetrahedra around its main diagonal, the same way in every cube, so
//! neighbours share faces. Every grid edge crossed by a level gets one vertex, shared by all the
//! triangles that use it; on the six faces of the cube the tetrahedra's boundary triangles are
//! clipped to the material and triangulated with the same vertices. The result is closed and
//! oriented by construction (normals point out of the material).
//!
//! Work goes slab by slab along u (the planes I and I+1 of the grid), in batches of slabs run in
//! parallel; memory holds one batch of planes, so it grows with the square of the resolution.
//! [`extract_batches`] hands each batch's vertices and triangles on as they come (for
//! streaming), [`extract`] gathers them.
//!
//! Layer: above [`crate::tpms`] and [`crate::tdf`] (the sampled field); below [`crate::mesh`],
//! which takes the [`ExtractBuffer`] over as a mesh.

mod polygonize;
mod sample;

use glam::DVec3;
use rayon::prelude::*;

/// How close a cut may come to a grid node.
pub use polygonize::CUT_CLAMP;
pub(crate) use polygonize::KUHN_PATHS;
/// Sampling psi - C on the grid nodes.
pub use sample::TpmsField;

/// What can go wrong extracting a solid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ExtractError {
    /// The grid needs at least one cell per axis and at most [`MAX_CELLS`]: choose another
    /// resolution.
    #[error("resolution {0:?} is not 1 to {max} cells per axis", max = MAX_CELLS)]
    BadResolution([usize; 3]),
    /// The mesh would have more than 4 billion vertices: lower the resolution.
    #[error("the mesh would exceed 2^32 vertices: lower the resolution")]
    TooLarge,
}

/// The most grid cells [`extract`] takes along an axis.
pub const MAX_CELLS: usize = 4096;

/// Result alias for this module.
pub type Result<T> = std::result::Result<T, ExtractError>;

/// The solid [`extract`] writes: vertices in the parameter cube and triangles, counter-clockwise
/// seen from outside the material. The caller owns it and can reuse it ([`ExtractBuffer::reset`]
/// keeps the capacity).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExtractBuffer {
    /// Vertex positions (u, v, w).
    pub positions: Vec<DVec3>,
    /// Triangles as indices into `positions`.
    pub triangles: Vec<[u32; 3]>,
    /// Where each slab's triangles end in `triangles` (slab by slab along u).
    pub slab_ends: Vec<usize>,
}

impl ExtractBuffer {
    /// Empties the buffer, keeping its capacity.
    pub fn reset(&mut self) {
        self.positions.clear();
        self.triangles.clear();
        self.slab_ends.clear();
    }
}

/// The values of g on one plane I = const of the grid, `(ny+1) * (nz+1)` nodes, K fastest.
pub trait FieldSource: Sync {
    /// Fills `out` with g at the nodes of plane `i`.
    fn sample_plane(&self, i: usize, out: &mut [f64]);

    /// How close, as a fraction of the edge, a cut may come to a grid node: [`CUT_CLAMP`],
    /// or more for a mesh whose coordinates are written with fewer digits than the cuts need
    /// apart ([`crate::pipeline::GenerateOptions::round_to_f32`]).
    fn cut_clamp(&self) -> f64 {
        CUT_CLAMP
    }
}

/// One batch of a mesh that comes in batches ([`extract_batches`], and the same batch mapped
/// into the part by [`crate::pipeline::generate_streamed`]): its new vertices, its triangles,
/// and the window of earlier vertices they use.
#[derive(Debug, Clone, Copy)]
pub struct Batch<'a> {
    /// The id of `window[0]`.
    pub base: u32,
    /// The positions of ids `base..`: every vertex the triangles use, the batch's new ones
    /// (from `first_id`) last.
    pub window: &'a [DVec3],
    /// The first new vertex id: ids are given in order, batch after batch.
    pub first_id: u32,
    /// The batch's triangles, counter-clockwise seen from outside the material.
    pub triangles: &'a [[u32; 3]],
    /// Vertices with ids below this one are used by no later batch: the batch's vertices from
    /// it on (the last plane's) are the only ones later batches use, and the next window
    /// starts there.
    pub keep_from: u32,
    /// Slabs done so far, and in all.
    pub slabs: (usize, usize),
    /// Where each of the batch's slabs' triangles end in `triangles` (empty for a batch not
    /// made slab by slab, as a simplified one).
    pub slab_ends: &'a [usize],
}

impl<'a> Batch<'a> {
    /// The position of vertex `id`.
    #[inline]
    pub fn position(&self, id: u32) -> DVec3 {
        self.window[(id - self.base) as usize]
    }

    /// The new vertices, in id order.
    pub fn positions(&self) -> &'a [DVec3] {
        &self.window[(self.first_id - self.base) as usize..]
    }

    /// The same batch (ids, order) with other positions and triangles: mapped into the part.
    pub fn with<'b>(&self, window: &'b [DVec3], triangles: &'b [[u32; 3]]) -> Batch<'b>
    where
        'a: 'b,
    {
        assert_eq!(window.len(), self.window.len(), "the same window");
        Batch {
            base: self.base,
            window,
            first_id: self.first_id,
            triangles,
            keep_from: self.keep_from,
            slabs: self.slabs,
            slab_ends: self.slab_ends,
        }
    }
}

/// A plane or a slab whose ids are made global.
enum IdPart<'a> {
    Plane(&'a mut polygonize::Plane),
    Slab(&'a mut polygonize::Slab),
}

impl IdPart<'_> {
    fn positions(&self) -> &[DVec3] {
        match self {
            IdPart::Plane(p) => &p.positions,
            IdPart::Slab(s) => &s.positions,
        }
    }

    fn finish_ids(&mut self, offset: u64) {
        match self {
            IdPart::Plane(p) => p.finish_ids(offset),
            IdPart::Slab(s) => s.finish_ids(offset),
        };
    }
}

/// `slice` cut into consecutive parts of the given lengths (which sum to its length).
pub(crate) fn split_lengths<T>(
    mut slice: &mut [T],
    lengths: impl Iterator<Item = usize>,
) -> Vec<&mut [T]> {
    let mut parts = Vec::new();
    for n in lengths {
        let (head, tail) = std::mem::take(&mut slice).split_at_mut(n);
        parts.push(head);
        slice = tail;
    }
    parts
}

/// Appends `parts` to `v` in order, each copied in parallel straight into `v`'s spare room:
/// filling the room first (to copy into it safely) was a pass over it on one thread.
fn append_parts<T: Copy + Send + Sync>(v: &mut Vec<T>, parts: &[&[T]]) {
    let n: usize = parts.iter().map(|p| p.len()).sum();
    v.reserve(n);
    let room = &mut v.spare_capacity_mut()[..n];
    split_lengths(room, parts.iter().map(|p| p.len()))
        .into_par_iter()
        .zip(parts.par_iter())
        .for_each(|(d, s)| {
            for (d, &x) in d.iter_mut().zip(s.iter()) {
                d.write(x);
            }
        });
    // SAFETY: the parts' lengths sum to n, and each part was copied whole into its own piece
    // of the first n slots of spare room (split_lengths cuts them in order, without overlap),
    // so those n slots are initialized.
    unsafe { v.set_len(v.len() + n) };
}

/// Extracts the closed solid `{every level >= 0}` on a grid of `cells` cells per axis and
/// hands it to `sink` batch by batch, keeping only the planes in flight: memory grows with the
/// square of the resolution. The concatenated batches are what [`extract`] returns.
///
/// `levels` are `(sign, offset)` pairs applied to the sampled g. An error from `sink` stops
/// the extraction and is returned.
pub fn extract_batches<E: From<ExtractError>>(
    field: &dyn FieldSource,
    cells: [usize; 3],
    levels: &[(f64, f64)],
    sink: &mut dyn FnMut(Batch<'_>) -> std::result::Result<(), E>,
) -> std::result::Result<(), E> {
    extract_batches_of(field, cells, levels, batch_slabs(), sink)
}

/// The slabs in a batch of [`extract_batches`]: 4 per thread, at least [`MIN_BATCH_SLABS`].
pub fn batch_slabs() -> usize {
    (4 * rayon::current_num_threads()).max(MIN_BATCH_SLABS)
}

/// The fewest slabs in a batch of [`extract_batches`] (which takes 4 per thread), and the
/// batch of a run whose result depends on where batches meet (a simplified one), so that it
/// is the same on any thread count.
pub const MIN_BATCH_SLABS: usize = 8;

/// [`extract_batches`] in batches of `batch` slabs (at least 1; the last one may be shorter).
/// The vertices and triangles do not depend on it; only where the batches meet does.
pub fn extract_batches_of<E: From<ExtractError>>(
    field: &dyn FieldSource,
    cells: [usize; 3],
    levels: &[(f64, f64)],
    batch: usize,
    sink: &mut dyn FnMut(Batch<'_>) -> std::result::Result<(), E>,
) -> std::result::Result<(), E> {
    let batch = batch.max(1);
    assert!(
        (1..=2).contains(&levels.len()),
        "extract takes one or two levels"
    );
    if cells.iter().any(|&c| c == 0 || c > MAX_CELLS) {
        return Err(ExtractError::BadResolution(cells).into());
    }
    let grid = polygonize::Grid::new(cells, levels, field.cut_clamp());
    let nx = cells[0];
    // The positions of ids `base..`, and the first id not yet handed to the sink.
    let mut window: Vec<DVec3> = Vec::new();
    // One batch's triangles (the buffer reused, so its pages are touched once).
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut slab_ends: Vec<usize> = Vec::new();
    let mut base: u64 = 0;
    let mut emitted: u64 = 0;
    let mut offset: u64 = 0;
    // Plane 0 starts the first batch.
    let mut first = grid.plane(field, 0);
    offset += first.finish_ids(offset) as u64;
    window.append(&mut first.positions);
    let mut i0 = 0;
    while i0 < nx {
        let i1 = (i0 + batch).min(nx);
        // Planes i0+1 ..= i1, in parallel.
        let mut planes: Vec<polygonize::Plane> = (i0 + 1..=i1)
            .into_par_iter()
            .map(|i| grid.plane(field, i))
            .collect();
        planes.insert(0, first);
        // Crossing vertices of slabs i0 .. i1, in parallel.
        let mut slabs: Vec<polygonize::Slab> = (i0..i1)
            .into_par_iter()
            .map(|i| grid.slab_vertices(i, &planes[i - i0], &planes[i - i0 + 1]))
            .collect();
        // Ids in the order of the grid: each slab's crossings, then the plane after it. The
        // order does not depend on where batches start (nor so on the thread count, which
        // sizes them), and the vertices later batches use, the last plane's, are the newest.
        // The offsets come from the counts; the ids and the positions are then written in
        // parallel.
        let mut parts: Vec<IdPart<'_>> = slabs
            .iter_mut()
            .zip(planes[1..].iter_mut())
            .flat_map(|(s, p)| [IdPart::Slab(s), IdPart::Plane(p)])
            .collect();
        let mut offsets = Vec::with_capacity(parts.len());
        for part in &parts {
            offsets.push(offset);
            offset += part.positions().len() as u64;
        }
        let keep_from = *offsets.last().expect("the last plane");
        parts
            .par_iter_mut()
            .zip(offsets.par_iter())
            .for_each(|(part, &off)| part.finish_ids(off));
        let new: Vec<&[DVec3]> = parts.iter().map(|p| p.positions()).collect();
        append_parts(&mut window, &new);
        drop(parts);
        if offset > u32::MAX as u64 {
            return Err(ExtractError::TooLarge.into());
        }
        let view = polygonize::Window {
            base: base as u32,
            positions: &window,
        };
        let tris: Vec<Vec<[u32; 3]>> = (i0..i1)
            .into_par_iter()
            .map(|i| {
                grid.slab_triangles(
                    i,
                    &planes[i - i0],
                    &planes[i - i0 + 1],
                    &slabs[i - i0],
                    view,
                )
            })
            .collect();
        triangles.clear();
        let new: Vec<&[[u32; 3]]> = tris.iter().map(Vec::as_slice).collect();
        append_parts(&mut triangles, &new);
        slab_ends.clear();
        slab_ends.extend(tris.iter().scan(0, |end, t| {
            *end += t.len();
            Some(*end)
        }));
        drop(tris);
        sink(Batch {
            base: base as u32,
            window: &window,
            first_id: emitted as u32,
            triangles: &triangles,
            keep_from: keep_from as u32,
            slabs: (i1, nx),
            slab_ends: &slab_ends,
        })?;
        emitted = offset;
        window.drain(..(keep_from - base) as usize);
        base = keep_from;
        first = planes.pop().expect("last plane");
        i0 = i1;
    }
    Ok(())
}

/// Extracts the closed solid `{every level >= 0}` on a grid of `cells` cells per axis.
///
/// `levels` are `(sign, offset)` pairs applied to the sampled g. `progress` is called after
/// each batch of slabs with (slabs done, slabs in all). The solid replaces what `out` held.
pub fn extract(
    field: &dyn FieldSource,
    cells: [usize; 3],
    levels: &[(f64, f64)],
    progress: &(dyn Fn(usize, usize) + Sync),
    out: &mut ExtractBuffer,
) -> Result<()> {
    extract_of(field, cells, levels, batch_slabs(), progress, out)
}

/// [`extract`] in batches of `batch` slabs (the result does not depend on it).
fn extract_of(
    field: &dyn FieldSource,
    cells: [usize; 3],
    levels: &[(f64, f64)],
    batch: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
    out: &mut ExtractBuffer,
) -> Result<()> {
    out.reset();
    extract_batches_of(
        field,
        cells,
        levels,
        batch,
        &mut |b: Batch<'_>| -> Result<()> {
            let at = out.triangles.len();
            out.slab_ends.extend(b.slab_ends.iter().map(|e| at + e));
            append_at_rate(&mut out.positions, b.positions(), b.slabs);
            append_at_rate(&mut out.triangles, b.triangles, b.slabs);
            progress(b.slabs.0, b.slabs.1);
            Ok(())
        },
    )
}

/// Appends `add` to `v` in parallel, with `slabs` (done, in all) of the solid made. When `v`
/// is full it first makes room for the whole solid at the rate so far (a quarter more), so
/// that it is seldom moved as it grows; room not yet written costs no memory.
fn append_at_rate<T: Copy + Send + Sync>(v: &mut Vec<T>, add: &[T], (done, all): (usize, usize)) {
    if v.capacity() < v.len() + add.len() {
        let whole = (v.len() + add.len()) / done.max(1) * all / 4 * 5;
        v.reserve_exact(whole.saturating_sub(v.len()));
    }
    v.par_extend(add.par_iter().copied());
}

/// A field given by a closure over the node parameters (u, v, w): simple, and used by tests.
pub struct FnField<F: Fn(f64, f64, f64) -> f64 + Sync> {
    /// Cells per axis.
    pub cells: [usize; 3],
    /// g at (u, v, w).
    pub f: F,
}

impl<F: Fn(f64, f64, f64) -> f64 + Sync> FieldSource for FnField<F> {
    fn sample_plane(&self, i: usize, out: &mut [f64]) {
        let [nx, ny, nz] = self.cells;
        let u = i as f64 / nx as f64;
        for j in 0..=ny {
            for k in 0..=nz {
                out[j * (nz + 1) + k] = (self.f)(u, j as f64 / ny as f64, k as f64 / nz as f64);
            }
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::mesh::Mesh;

    fn solid(
        cells: [usize; 3],
        levels: &[(f64, f64)],
        f: impl Fn(f64, f64, f64) -> f64 + Sync,
    ) -> Mesh {
        solid_of(cells, levels, f, batch_slabs())
    }

    /// [`solid`] in batches of `batch` slabs.
    fn solid_of(
        cells: [usize; 3],
        levels: &[(f64, f64)],
        f: impl Fn(f64, f64, f64) -> f64 + Sync,
        batch: usize,
    ) -> Mesh {
        let mut out = ExtractBuffer::default();
        let field = FnField { cells, f };
        extract_of(&field, cells, levels, batch, &|_, _| {}, &mut out).unwrap();
        Mesh::from(out)
    }

    #[test]
    fn the_mesh_is_the_same_on_any_thread_count() {
        // Batches are 4 slabs per thread (at least 8): 1, 2, 3 and 5 threads cut the 45 slabs
        // into batches of 8, 8, 12 and 20, and give the same vertices in the same order.
        let cells = [45, 10, 12];
        let f = |u: f64, v: f64, w: f64| {
            let t = std::f64::consts::TAU;
            (3.0 * t * u).sin() * (t * v).cos()
                + (t * v).sin() * (t * w).cos()
                + (t * w).sin() * (3.0 * t * u).cos()
                - 0.3
        };
        // A batch of `None`: 4 slabs per thread, as `extract` cuts them.
        let on = |threads: usize, batch: Option<usize>| {
            let m = crate::on_threads(threads, || {
                solid_of(cells, &[(1.0, 0.0)], f, batch.unwrap_or_else(batch_slabs))
            });
            let bits: Vec<[u64; 3]> = m
                .positions
                .iter()
                .map(|p| p.to_array().map(f64::to_bits))
                .collect();
            (bits, m.triangles)
        };
        let one = on(1, None);
        assert!(one.1.len() > 1000, "{}", one.1.len());
        for threads in [2, 3, 5] {
            assert!(on(threads, None) == one, "{threads} threads");
        }
        // Any batch, from one slab to more than the grid: the concatenated batches are the
        // same mesh.
        for batch in [1, 2, 3, 7, 44, 45, 100] {
            for threads in [1, 2] {
                assert!(
                    on(threads, Some(batch)) == one,
                    "batches of {batch} on {threads} threads"
                );
            }
        }
    }

    #[test]
    fn whole_cube_is_a_closed_box() {
        let m = solid([3, 4, 5], &[(1.0, 0.0)], |_, _, _| 1.0);
        let c = m.check();
        assert!(c.ok, "{c:?}");
        assert!((c.volume - 1.0).abs() < 1e-12);
        assert_eq!(c.euler_characteristic, 2);
    }

    #[test]
    fn ball_in_cube_and_cut_ball() {
        // Inside a ball of radius 0.3 around the centre: a closed sphere.
        let m = solid([20, 20, 20], &[(1.0, 0.0)], |u, v, w| {
            0.09 - ((u - 0.5).powi(2) + (v - 0.5).powi(2) + (w - 0.5).powi(2))
        });
        let c = m.check();
        assert!(c.ok, "{c:?}");
        assert_eq!(c.euler_characteristic, 2);
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.027;
        assert!(
            (c.volume - exact).abs() / exact < 0.03,
            "{} vs {exact}",
            c.volume
        );
        // Ball centred on a corner: capped by three faces.
        let m = solid([16, 17, 18], &[(1.0, 0.0)], |u, v, w| {
            0.25 - (u * u + v * v + w * w)
        });
        let c = m.check();
        assert!(c.ok, "{c:?}");
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.125 / 8.0;
        assert!(
            (c.volume - exact).abs() / exact < 0.02,
            "{} vs {exact}",
            c.volume
        );
    }

    #[test]
    fn sheet_band_is_closed() {
        // A slab between two planes crossing the cube obliquely.
        let m = solid([10, 11, 12], &[(1.0, 0.2), (-1.0, 0.0)], |u, v, w| {
            0.5 - (u + 0.5 * v + 0.25 * w) / 1.75
        });
        let c = m.check();
        assert!(c.ok, "{c:?}");
        assert_eq!(c.euler_characteristic, 2);
    }

    #[test]
    fn exact_zeros_stay_manifold() {
        // g is exactly zero on many nodes.
        let m = solid([8, 8, 8], &[(1.0, 0.0)], |u, v, _| {
            ((u * 8.0).round() - 4.0) * ((v * 8.0).round() - 4.0).signum()
        });
        let c = m.check();
        assert!(c.ok, "{c:?}");
        let m = solid([6, 6, 6], &[(1.0, 0.2), (-1.0, 0.0)], |u, _, _| {
            if u < 0.5 {
                0.0
            } else {
                -0.2
            }
        });
        let c = m.check();
        assert!(c.ok, "{c:?}");
    }
}
