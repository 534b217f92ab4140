//! Local thickness (Hildebrand & Rüegsegger 1997, as in BoneJ): at each point of a solid, the
//! diameter of the largest ball inside the solid that contains the point. Measured on a
//! voxelization of closed meshes:
//!
//! 1. voxels whose centres are inside a closed mesh, by the parity of ray crossings along x
//!    (each column's crossings are found from the triangles that cover it);
//! 2. the exact Euclidean distance transform (separable, Felzenszwalb & Huttenlocher) to the
//!    nearest voxel outside; a voxel at distance d (in voxels) holds a ball of radius d - 1/2
//!    (the boundary lies half a voxel from the outside voxel's centre);
//! 3. the balls that no neighbour's ball contains (the distance ridge) are sized for the medial
//!    axis between the ridge voxel and its neighbour across it (the distance is a cone about
//!    the axis), and painted, smallest first, so each voxel keeps the diameter of the largest
//!    ball that covers it.
//!
//! Accuracy (measured in the tests, 20 voxels across): a plate's thickness exactly, a rod's
//! and a ball's diameter within 1.5 voxels below, with the axis or centre at the worst place
//! (voxel corners: the ball centred on a voxel centre is up to 0.87 voxel off it).

use glam::DVec3;
use rayon::prelude::*;

use super::Mesh;
use crate::voxel::{ceil_i64, floor_f64};

/// A regular grid of voxels: `dims` voxels of side `spacing` from `origin` (the corner of
/// voxel 0, whose centre is origin + spacing/2), x fastest.
#[derive(Debug, Clone, PartialEq)]
pub struct VoxelGrid {
    /// The lower corner.
    pub origin: DVec3,
    /// The side of a voxel.
    pub spacing: f64,
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
}

impl VoxelGrid {
    /// The grid of spacing `spacing` around the box `lo..hi`, with one empty voxel of margin.
    pub fn around(lo: DVec3, hi: DVec3, spacing: f64) -> VoxelGrid {
        let origin = lo - DVec3::splat(spacing);
        let n = ((hi - lo) / spacing).ceil() + DVec3::splat(2.0);
        VoxelGrid {
            origin,
            spacing,
            dims: [n.x as usize, n.y as usize, n.z as usize],
        }
    }

    /// Voxels in all.
    pub fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// True for a grid without voxels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The centre of voxel (i, j, k).
    pub fn centre(&self, i: usize, j: usize, k: usize) -> DVec3 {
        self.origin + (DVec3::new(i as f64, j as f64, k as f64) + 0.5) * self.spacing
    }

    /// The flat index of voxel (i, j, k).
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }
}

/// Which voxel centres are inside the closed mesh `mesh` (orientation does not matter).
pub fn voxelize(mesh: &Mesh, grid: &VoxelGrid) -> Vec<bool> {
    let mut v = Voxelizer::new(grid.clone());
    v.add(&|i| mesh.positions[i as usize], &mesh.triangles);
    v.finish()
}

/// The columns (index j + ny k) whose rays the triangle (a, b, c) crosses, and where along x.
/// `lo` and `hi` are the corners of the triangle's box (found once for every grid).
fn crossings(
    grid: &VoxelGrid,
    [a, b, c]: [DVec3; 3],
    [lo, hi]: [DVec3; 2],
    out: &mut Vec<(u32, f64)>,
) {
    let [_, ny, nz] = grid.dims;
    let h = grid.spacing;
    // The rays run along x through the voxel centres, nudged off the grid by an irrational
    // fraction so that they never pass exactly through a vertex or along an edge.
    let (dy, dz) = (1.234_567e-6 * h, 2.345_678e-6 * h);
    // The columns whose nudged rays lie within the triangle's box, widened by a millionth of
    // a voxel: rounding must never drop a column the triangle covers (the barycentric test
    // decides), and most triangles, smaller than a voxel, cover none.
    const SLACK: f64 = 1e-6;
    let inv = 1.0 / h;
    let (y0, z0) = (grid.origin.y + dy, grid.origin.z + dz);
    // The columns lo..=hi along one axis (y or z, from the rays' first coordinate `o`). None
    // when the box's range holds no integer at or above 0: floor(hi) < ceil(lo) exactly when
    // floor(hi) < lo, a floor in floating point alone for the many triangles that stop there.
    let span = |lo: f64, hi: f64, o: f64| -> Option<(usize, usize)> {
        let (lo, hi) = ((lo - o) * inv - 0.5 - SLACK, (hi - o) * inv - 0.5 + SLACK);
        let top = floor_f64(hi);
        // top is an integer in 0..=2^50 here: the conversion is exact.
        (top >= 0.0 && top >= lo).then(|| (ceil_i64(lo).max(0) as usize, top as usize))
    };
    let Some((j0, j1)) = span(lo.y, hi.y, y0) else {
        return;
    };
    let Some((k0, k1)) = span(lo.z, hi.z, z0) else {
        return;
    };
    let (e1, e2) = (b - a, c - a);
    let det = e1.y * e2.z - e1.z * e2.y;
    if det == 0.0 {
        return;
    }
    for k in k0..=k1.min(nz - 1) {
        for j in j0..=j1.min(ny - 1) {
            let y = grid.origin.y + (j as f64 + 0.5) * h + dy;
            let z = grid.origin.z + (k as f64 + 0.5) * h + dz;
            // Barycentric coordinates of (y, z) in the triangle's projection.
            let (qy, qz) = (y - a.y, z - a.z);
            let s = (qy * e2.z - qz * e2.y) / det;
            let r = (e1.y * qz - e1.z * qy) / det;
            if s >= 0.0 && r >= 0.0 && s + r <= 1.0 {
                out.push(((j + ny * k) as u32, a.x + s * e1.x + r * e2.x));
            }
        }
    }
}

/// One grid's ray crossings (column, x) from a chunk of triangles, by range of columns.
type ByRange = Vec<Vec<(u32, f64)>>;

/// [`voxelize`] for a mesh that comes in batches: [`Voxelizer::add`] each batch's triangles,
/// then [`Voxelizer::finish`]. Memory holds the grid's ray crossings, not the mesh.
#[derive(Debug, Clone)]
pub struct Voxelizer {
    grid: VoxelGrid,
    columns: Vec<Vec<f64>>,
}

impl Voxelizer {
    /// An empty voxelization on `grid`.
    pub fn new(grid: VoxelGrid) -> Voxelizer {
        let [_, ny, nz] = grid.dims;
        Voxelizer {
            columns: vec![Vec::new(); ny * nz],
            grid,
        }
    }

    /// The grid.
    pub fn grid(&self) -> &VoxelGrid {
        &self.grid
    }

    /// Adds the ray crossings of `triangles` (vertex positions by id from `p`), found in
    /// parallel (the columns are sorted at the end, so the order does not matter).
    pub fn add(&mut self, p: &(impl Fn(u32) -> DVec3 + Sync), triangles: &[[u32; 3]]) {
        Voxelizer::add_to_all(std::slice::from_mut(self), p, triangles);
    }

    /// [`Voxelizer::add`] to each of `voxelizers`, in one pass over the triangles (each
    /// triangle's corners fetched once for all the grids).
    pub fn add_to_all(
        voxelizers: &mut [Voxelizer],
        p: &(impl Fn(u32) -> DVec3 + Sync),
        triangles: &[[u32; 3]],
    ) {
        if voxelizers.is_empty() {
            return;
        }
        let grids: Vec<&VoxelGrid> = voxelizers.iter().map(|v| &v.grid).collect();
        // Each grid's columns in ranges, so that the hits go into their columns in parallel
        // (on one thread, with the pool idle, this was 60-100 ms of a 200^3 run): a chunk's
        // hits are sorted into the ranges as they are found, and each range then takes its
        // own from every chunk, in chunk order.
        let threads = rayon::current_num_threads().max(1);
        let ranges: Vec<(usize, usize)> = voxelizers
            .iter()
            .map(|v| {
                let n = v.columns.len();
                (n, (4 * threads).min(n).max(1))
            })
            .collect();
        let range_of = |g: usize, c: u32| {
            let (n, r) = ranges[g];
            c as usize * r / n
        };
        // Per chunk of triangles, per grid, per range: the hits (most small triangles cross
        // no ray).
        let hits: Vec<Vec<ByRange>> = triangles
            .par_chunks(1 << 14)
            .map(|chunk| {
                let mut out = vec![Vec::new(); grids.len()];
                for t in chunk {
                    let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
                    let bounds = [a.min(b).min(c), a.max(b).max(c)];
                    for (grid, out) in grids.iter().zip(out.iter_mut()) {
                        crossings(grid, [a, b, c], bounds, out);
                    }
                }
                out.into_iter()
                    .enumerate()
                    .map(|(g, found)| {
                        let mut by_range = vec![Vec::new(); ranges[g].1];
                        for (c, x) in found {
                            by_range[range_of(g, c)].push((c, x));
                        }
                        by_range
                    })
                    .collect()
            })
            .collect();
        for (g, v) in voxelizers.iter_mut().enumerate() {
            let (n, r) = ranges[g];
            // The columns c with c * r / n == k: from ceil(k n / r) on.
            let starts: Vec<usize> = (0..=r).map(|k| (k * n).div_ceil(r)).collect();
            let parts = crate::extract::split_lengths(
                &mut v.columns,
                starts.windows(2).map(|w| w[1] - w[0]),
            );
            let (hits, starts) = (&hits, &starts);
            parts.into_par_iter().enumerate().for_each(|(k, cols)| {
                for chunk in hits {
                    for &(c, x) in &chunk[g][k] {
                        cols[c as usize - starts[k]].push(x);
                    }
                }
            });
        }
    }

    /// Which voxel centres are inside.
    pub fn finish(mut self) -> Vec<bool> {
        let grid = &self.grid;
        let nx = grid.dims[0];
        let h = grid.spacing;
        let mut inside = vec![false; grid.len()];
        inside
            .par_chunks_mut(nx)
            .zip(self.columns.par_iter_mut())
            .for_each(|(row, xs)| {
                xs.sort_by(|a, b| a.total_cmp(b));
                for pair in xs.chunks_exact(2) {
                    let i0 = ((pair[0] - grid.origin.x) / h - 0.5).ceil().max(0.0) as usize;
                    let i1 = ((pair[1] - grid.origin.x) / h - 0.5).floor();
                    if i1 < 0.0 {
                        continue;
                    }
                    for v in row.iter_mut().take((i1 as usize + 1).min(nx)).skip(i0) {
                        *v = true;
                    }
                }
            });
        inside
    }
}

pub use crate::voxel::{local_thickness, squared_distance};

/// A distribution of a length over a volume: min, 10th percentile, median, 90th, max (mm),
/// by volume (each voxel counts once).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Distribution {
    /// Smallest.
    pub min: f64,
    /// 10th percentile.
    pub p10: f64,
    /// Median.
    pub median: f64,
    /// 90th percentile.
    pub p90: f64,
    /// Largest.
    pub max: f64,
    /// Mean.
    pub mean: f64,
    /// Voxels measured.
    pub voxels: usize,
}

impl Distribution {
    /// Of the non-zero `values`, each times `scale`.
    pub fn of(values: &[f64], scale: f64) -> Distribution {
        let mut v: Vec<f64> = values
            .par_iter()
            .filter(|&&x| x > 0.0)
            .map(|&x| x * scale)
            .collect();
        if v.is_empty() {
            return Distribution::default();
        }
        v.par_sort_unstable_by(|a, b| a.total_cmp(b));
        let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
        Distribution {
            min: v[0],
            p10: q(0.1),
            median: q(0.5),
            p90: q(0.9),
            max: v[v.len() - 1],
            mean: v.iter().sum::<f64>() / v.len() as f64,
            voxels: v.len(),
        }
    }
}

/// The wall thickness and pore size of a solid inside a part, measured by local thickness.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Thickness {
    /// The voxel side used for the pores (mm).
    pub voxel_mm: f64,
    /// The voxel side used for the walls (mm): finer when the walls are thin.
    pub wall_voxel_mm: f64,
    /// Voxels of the grid.
    pub voxels: usize,
    /// Local thickness of the solid.
    pub wall_mm: Distribution,
    /// Local thickness of the void inside the part.
    pub pore_mm: Distribution,
    /// Where the walls are thinner than the minimum asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub thin_walls: Option<Violation>,
    /// Where the pores are narrower than the minimum asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub narrow_pores: Option<Violation>,
    /// The porosity of slabs across the part's longest side, from the same voxels: how the
    /// design grades.
    pub porosity_profile: Profile,
}

/// Porosity in equal slabs along one axis (measured on voxels of the mesh).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Profile {
    /// 0, 1, 2 for x, y, z.
    pub axis: usize,
    /// Each slab: from and to (mm along the axis), and the porosity of the part in it.
    pub slabs: Vec<(f64, f64, f64)>,
}

impl Profile {
    /// The porosity of `slabs` slabs along the longest side of `grid`, from the solid's
    /// voxels `solid` and the part's `part`.
    pub fn of(solid: &[bool], part: &[bool], grid: &VoxelGrid, slabs: usize) -> Profile {
        let [nx, ny, _] = grid.dims;
        let axis = (0..3).max_by_key(|&a| grid.dims[a]).unwrap_or(0);
        // The part's extent along the axis, in voxels.
        let coord = |i: usize| [i % nx, (i / nx) % ny, i / (nx * ny)][axis];
        // In parallel by chunks of voxels (counts, minima and maxima: the same on any thread
        // count).
        const CHUNK: usize = 1 << 16;
        let (lo, hi) = part
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(c, ps)| {
                let (mut lo, mut hi) = (usize::MAX, 0usize);
                for (j, &p) in ps.iter().enumerate() {
                    if p {
                        let x = coord(c * CHUNK + j);
                        lo = lo.min(x);
                        hi = hi.max(x);
                    }
                }
                (lo, hi)
            })
            .reduce(|| (usize::MAX, 0), |a, b| (a.0.min(b.0), a.1.max(b.1)));
        if lo > hi || slabs == 0 {
            return Profile::default();
        }
        let span = (hi - lo + 1) as f64;
        let counts = part
            .par_chunks(CHUNK)
            .zip(solid.par_chunks(CHUNK))
            .enumerate()
            .map(|(c, (ps, ss))| {
                let mut counts = vec![(0usize, 0usize); slabs];
                for (j, (&p, &s)) in ps.iter().zip(ss).enumerate() {
                    if p {
                        let x = coord(c * CHUNK + j);
                        let k = (((x - lo) as f64 / span * slabs as f64) as usize).min(slabs - 1);
                        counts[k].0 += 1;
                        counts[k].1 += usize::from(s);
                    }
                }
                counts
            })
            .reduce(
                || vec![(0usize, 0usize); slabs],
                |mut a, b| {
                    for (x, y) in a.iter_mut().zip(b) {
                        x.0 += y.0;
                        x.1 += y.1;
                    }
                    a
                },
            );
        let h = grid.spacing;
        let origin = grid.origin[axis] + lo as f64 * h;
        let width = span * h / slabs as f64;
        Profile {
            axis,
            slabs: counts
                .iter()
                .enumerate()
                .map(|(k, &(n, s))| {
                    (
                        origin + k as f64 * width,
                        origin + (k + 1) as f64 * width,
                        if n > 0 {
                            1.0 - s as f64 / n as f64
                        } else {
                            0.0
                        },
                    )
                })
                .collect(),
        }
    }
}

/// Where a phase is thinner than a printing minimum.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Violation {
    /// The minimum (mm).
    pub min_mm: f64,
    /// The fraction of the phase's volume thinner than it.
    pub fraction: f64,
    /// The bounding box of those voxels' centres (x, y, z mm), when there are any.
    pub xyz_min: [f64; 3],
    /// Upper corner.
    pub xyz_max: [f64; 3],
}

impl Violation {
    fn of(values: &[f64], grid: &VoxelGrid, min_mm: f64) -> Violation {
        let h = grid.spacing;
        let [nx, ny, _] = grid.dims;
        let (mut n, mut thin) = (0usize, 0usize);
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for (i, &t) in values.iter().enumerate() {
            if t > 0.0 {
                n += 1;
                if t * h < min_mm {
                    thin += 1;
                    let c = grid.centre(i % nx, (i / nx) % ny, i / (nx * ny));
                    lo = lo.min(c);
                    hi = hi.max(c);
                }
            }
        }
        Violation {
            min_mm,
            fraction: if n > 0 { thin as f64 / n as f64 } else { 0.0 },
            xyz_min: if thin > 0 { lo.to_array() } else { [0.0; 3] },
            xyz_max: if thin > 0 { hi.to_array() } else { [0.0; 3] },
        }
    }
}

/// Slabs of the measured porosity profile.
pub const PROFILE_SLABS: usize = 5;

/// Printing minimums to check (mm).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Minimums {
    /// The thinnest wall the printer makes.
    pub wall: Option<f64>,
    /// The narrowest pore it keeps open.
    pub pore: Option<f64>,
}

/// The local thickness of a solid on a voxel grid (diameters in voxels, 0 outside).
#[derive(Debug, Clone, PartialEq)]
pub struct WallField {
    /// The grid.
    pub grid: VoxelGrid,
    /// Local thickness per voxel, in voxels.
    pub values: Vec<f64>,
}

impl WallField {
    /// `solid`'s local thickness on voxels of side `spacing` around its own bounding box (thin
    /// walls need finer voxels than pores; the balls of a wall are small, so this is cheap).
    pub fn of(solid: &Mesh, spacing: f64) -> WallField {
        let (lo, hi) = solid.bounding_box();
        let grid = VoxelGrid::around(lo, hi, spacing);
        WallField::from_inside(&voxelize(solid, &grid), grid)
    }

    /// The local thickness of the voxels `inside` of `grid`.
    pub fn from_inside(inside: &[bool], grid: VoxelGrid) -> WallField {
        WallField {
            values: local_thickness(inside, grid.dims),
            grid,
        }
    }

    /// The distribution in mm.
    pub fn distribution(&self) -> Distribution {
        Distribution::of(&self.values, self.grid.spacing)
    }

    /// Where it is thinner than `min_mm`.
    pub fn violation(&self, min_mm: f64) -> Violation {
        Violation::of(&self.values, &self.grid, min_mm)
    }

    /// The local thickness (mm) at each triangle of `mesh`: the largest among the voxels within
    /// a voxel of its centroid (a surface voxel's centre may lie just outside).
    pub fn per_triangle(&self, mesh: &Mesh) -> Vec<f64> {
        self.per_triangle_of(&|i| mesh.positions[i as usize], &mesh.triangles)
    }

    /// [`WallField::per_triangle`] for `triangles`, vertex positions by id from `p`.
    pub fn per_triangle_of(
        &self,
        p: &(dyn Fn(u32) -> DVec3 + Sync),
        triangles: &[[u32; 3]],
    ) -> Vec<f64> {
        let grid = &self.grid;
        let [nx, ny, nz] = grid.dims;
        triangles
            .par_iter()
            .map(|t| {
                let c = (p(t[0]) + p(t[1]) + p(t[2])) / 3.0;
                let g = (c - grid.origin) / grid.spacing - DVec3::splat(0.5);
                let (i, j, k) = (g.x.round() as i64, g.y.round() as i64, g.z.round() as i64);
                let mut best = 0.0f64;
                for dk in -1..=1 {
                    for dj in -1..=1 {
                        for di in -1..=1 {
                            let (a, b, e) = (i + di, j + dj, k + dk);
                            let inside = a >= 0
                                && b >= 0
                                && e >= 0
                                && (a as usize) < nx
                                && (b as usize) < ny
                                && (e as usize) < nz;
                            if inside {
                                let v = self.values[grid.index(a as usize, b as usize, e as usize)];
                                best = best.max(v);
                            }
                        }
                    }
                }
                best * grid.spacing
            })
            .collect()
    }
}

/// Measures `solid`'s wall thickness and the pore size of the void between `solid` and the
/// part's outer surface `part` (both closed meshes), on voxels of side `spacing`, and where
/// they fall below `mins`. Also returns the wall field, for colouring a preview without
/// measuring again.
pub fn measure(solid: &Mesh, part: &Mesh, spacing: f64, mins: Minimums) -> (Thickness, WallField) {
    let grid = measure_grid(part, spacing);
    let s = voxelize(solid, &grid);
    measure_voxelized(&s, part, grid, mins, 0.0)
}

/// The grid [`measure`] voxelizes on: voxels of side `spacing` around the part's box.
pub fn measure_grid(part: &Mesh, spacing: f64) -> VoxelGrid {
    let (lo, hi) = part.bounding_box();
    VoxelGrid::around(lo, hi, spacing)
}

/// [`measure`] from the solid already voxelized on `grid` (`s`, from [`measure_grid`]).
/// The pores are the void at least `margin` (mm) inside the part's surface: a solid clipped
/// to a part on a coarser grid leaves a film of void under the surface where the grid rounds
/// its creases, which is not pore (0: all the void in the part). The porosity profile counts
/// the whole part.
pub fn measure_voxelized(
    s: &[bool],
    part: &Mesh,
    grid: VoxelGrid,
    mins: Minimums,
    margin: f64,
) -> (Thickness, WallField) {
    let spacing = grid.spacing;
    let p = voxelize(part, &grid);
    let void: Vec<bool> = if margin > 0.0 {
        // Squared distances in voxels to the nearest voxel outside the part, whose centre
        // is half a voxel beyond the surface.
        let deep = (margin / spacing + 0.5).powi(2);
        let d = crate::voxel::squared_distance(&p, grid.dims);
        d.par_iter()
            .zip(s.par_iter())
            .map(|(&d, &s)| d > deep && !s)
            .collect()
    } else {
        p.par_iter()
            .zip(s.par_iter())
            .map(|(&p, &s)| p && !s)
            .collect()
    };
    let pore = local_thickness(&void, grid.dims);
    let wall = WallField {
        values: local_thickness(s, grid.dims),
        grid,
    };
    let t = Thickness {
        voxel_mm: spacing,
        wall_voxel_mm: spacing,
        voxels: wall.grid.len(),
        wall_mm: wall.distribution(),
        pore_mm: Distribution::of(&pore, spacing),
        thin_walls: mins.wall.map(|m| wall.violation(m)),
        narrow_pores: mins.pore.map(|m| Violation::of(&pore, &wall.grid, m)),
        porosity_profile: Profile::of(s, &p, &wall.grid, PROFILE_SLABS),
    };
    (t, wall)
}

/// A closed mesh of `tbss`'s outer surface: each face of the parameter cube as an `n x n`
/// grid of quads, mapped (for voxelizing the part; orientation is not made consistent).
pub fn part_surface(tbss: &crate::tbss::Tbss, n: usize) -> Mesh {
    let g = crate::tbss::unit_grid(n + 1);
    let mut mesh = Mesh::default();
    let mut index = std::collections::HashMap::new();
    let mut vertex = |mesh: &mut Mesh, uvw: [usize; 3]| -> u32 {
        *index.entry(uvw).or_insert_with(|| {
            mesh.positions
                .push(tbss.eval(g[uvw[0]], g[uvw[1]], g[uvw[2]]));
            (mesh.positions.len() - 1) as u32
        })
    };
    for axis in 0..3 {
        for side in [0, n] {
            for a in 0..n {
                for b in 0..n {
                    let at = |da: usize, db: usize| {
                        let mut c = [0; 3];
                        c[axis] = side;
                        c[(axis + 1) % 3] = a + da;
                        c[(axis + 2) % 3] = b + db;
                        c
                    };
                    let q = [at(0, 0), at(1, 0), at(1, 1), at(0, 1)].map(|c| vertex(&mut mesh, c));
                    mesh.triangles.push([q[0], q[1], q[2]]);
                    mesh.triangles.push([q[0], q[2], q[3]]);
                }
            }
        }
    }
    mesh
}

#[cfg(test)]
mod test {
    use super::*;

    fn box_mesh(lo: DVec3, hi: DVec3) -> Mesh {
        let c = |i: usize| {
            DVec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            )
        };
        Mesh {
            positions: (0..8).map(c).collect(),
            triangles: vec![
                [0, 2, 1],
                [1, 2, 3],
                [4, 5, 6],
                [5, 7, 6],
                [0, 1, 4],
                [1, 5, 4],
                [2, 6, 3],
                [3, 6, 7],
                [0, 4, 2],
                [2, 4, 6],
                [1, 3, 5],
                [3, 7, 5],
            ],
        }
    }

    #[test]
    fn a_box_voxelizes_to_its_volume() {
        let m = box_mesh(DVec3::ZERO, DVec3::new(2.0, 1.0, 0.5));
        let grid = VoxelGrid::around(DVec3::ZERO, DVec3::new(2.0, 1.0, 0.5), 0.05);
        let inside = voxelize(&m, &grid);
        let n = inside.iter().filter(|&&x| x).count();
        assert_eq!(n, 40 * 20 * 10);
    }

    #[test]
    fn voxels_and_profile_are_the_same_on_any_thread_count() {
        // Two boxes (the second above the first, over part of its columns), on a grid with
        // more columns than ranges and on one with fewer from 3 threads on (12 columns): the
        // hits go into their columns by ranges of 4 per thread.
        let mut m = box_mesh(DVec3::ZERO, DVec3::new(2.0, 1.0, 0.5));
        let b = box_mesh(DVec3::new(0.3, 0.2, 0.7), DVec3::new(1.1, 0.9, 1.4));
        let base = m.positions.len() as u32;
        m.positions.extend(b.positions);
        m.triangles
            .extend(b.triangles.iter().map(|t| t.map(|v| v + base)));
        let grid = VoxelGrid::around(DVec3::ZERO, DVec3::new(2.0, 1.0, 1.4), 0.05);
        let thin = VoxelGrid::around(DVec3::ZERO, DVec3::new(2.0, 0.04, 0.09), 0.05);
        assert_eq!(thin.dims[1] * thin.dims[2], 12);
        let on = |threads: usize| {
            crate::on_threads(threads, || {
                let (a, b) = (voxelize(&m, &grid), voxelize(&m, &thin));
                let all = vec![true; grid.len()];
                let profile = Profile::of(&a, &all, &grid, 7);
                (a, b, profile.axis, profile.slabs)
            })
        };
        let one = on(1);
        let count = |v: &[bool]| v.iter().filter(|&&x| x).count();
        assert_eq!(count(&one.0), 40 * 20 * 10 + 16 * 14 * 14);
        assert!(count(&one.1) > 0);
        assert_eq!(one.3.len(), 7);
        for threads in [2, 3, 7] {
            assert!(on(threads) == one, "{threads} threads");
        }
    }

    #[test]
    fn distances_match_brute_force() {
        let dims = [7, 6, 5];
        let inside: Vec<bool> = (0..210).map(|i| (i * 7919) % 11 != 0).collect();
        let d = squared_distance(&inside, dims);
        for (a, &da) in d.iter().enumerate() {
            let p = [a % 7, (a / 7) % 6, a / 42];
            let mut best = f64::INFINITY;
            for (b, &ib) in inside.iter().enumerate() {
                if !ib {
                    let q = [b % 7, (b / 7) % 6, b / 42];
                    let s: f64 = (0..3).map(|k| (p[k] as f64 - q[k] as f64).powi(2)).sum();
                    best = best.min(s);
                }
            }
            assert_eq!(da, best, "voxel {p:?}");
        }
    }

    #[test]
    fn a_plate_is_as_thick_as_it_is() {
        // 1 mm plate, 0.05 mm voxels: 20 voxels across.
        let m = box_mesh(DVec3::ZERO, DVec3::new(6.0, 6.0, 1.0));
        let (t, _) = measure(
            &m,
            &box_mesh(DVec3::splat(-1.0), DVec3::new(7.0, 7.0, 2.0)),
            0.05,
            Minimums {
                wall: Some(1.2),
                pore: None,
            },
        );
        // All of a 1 mm plate is thinner than 1.2 mm, over the plate's whole extent.
        let v = t.thin_walls.unwrap();
        assert_eq!(v.fraction, 1.0);
        assert!(v.xyz_min[0] < 0.05 && v.xyz_max[0] > 5.95, "{v:?}");
        assert!((t.wall_mm.median - 1.0).abs() <= 1e-9, "{:?}", t.wall_mm);
        assert!((t.wall_mm.max - 1.0).abs() <= 1e-9, "{:?}", t.wall_mm);
    }
}
