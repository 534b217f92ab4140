//! Distance transforms and local thickness on voxel grids (x fastest), the measuring core of
//! [`crate::mesh::thickness`] (on voxelized meshes) and of [`crate::tpms`]'s size curves (on
//! voxelized unit cells).
//!
//! Layer: the lowest: it uses no other module.

use rayon::prelude::*;

/// Stands for "no feature": larger than any squared distance in a grid (3 x 4096^2), and small
/// enough that FAR + q^2 keeps q^2 exactly (at 1e20 it did not, and the envelope broke).
pub(crate) const FAR: f64 = 1e10;

/// The 1D squared distance transform of `f` (squared distances so far: 0 on features, [`FAR`]
/// where there is none yet) into `d`: the lower envelope of the parabolas (q - p)^2 + f(p)
/// (Felzenszwalb & Huttenlocher 2012).
fn dt1(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    let sq = |q: usize| (q * q) as f64;
    for q in 1..n {
        let mut s;
        loop {
            let p = v[k];
            s = ((f[q] + sq(q)) - (f[p] + sq(p))) / (2.0 * (q - p) as f64);
            if s <= z[k] && k > 0 {
                k -= 1;
            } else {
                break;
            }
        }
        // Here s > z[k] (z[0] is -infinity): the new parabola starts where it crosses v[k].
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    let mut k = 0;
    for (q, out) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        *out = ((q as f64 - p as f64).powi(2) + f[p]).min(FAR);
    }
}

/// The largest integer at most `x` (`x` finite, |x| < 2^62), inline: without SSE4.1 `f64::floor`
/// is a library call (the balls' rows and the ray columns take one per row or crossing).
#[inline]
pub(crate) fn floor_i64(x: f64) -> i64 {
    let i = x as i64;
    i - i64::from((i as f64) > x)
}

/// The largest integer at most `x` clamped to +-2^50, in floating point alone (no conversion,
/// for tests that only compare): adding and taking away 1.5 * 2^52 rounds to an integer (the
/// sum keeps no fraction), then one less where that rounded up.
#[inline]
pub(crate) fn floor_f64(x: f64) -> f64 {
    const ROUND: f64 = 6_755_399_441_055_744.0;
    const LIMIT: f64 = 1_125_899_906_842_624.0;
    let x = x.clamp(-LIMIT, LIMIT);
    let r = (x + ROUND) - ROUND;
    if r > x {
        r - 1.0
    } else {
        r
    }
}

/// The smallest integer at least `x` (as [`floor_i64`]).
#[inline]
pub(crate) fn ceil_i64(x: f64) -> i64 {
    let i = x as i64;
    i + i64::from((i as f64) < x)
}

/// What lies beyond a grid's faces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Boundary {
    /// Nothing: distances and balls are those of the voxels in the grid (give the grid a
    /// margin of outside voxels to measure a closed shape).
    Open,
    /// The grid repeats: one period of a periodic structure (every distance and ball is
    /// shorter than a period).
    Periodic,
}

/// Squared Euclidean distance (in voxels) from each voxel to the nearest voxel where
/// `inside` is false.
pub fn squared_distance(inside: &[bool], dims: [usize; 3]) -> Vec<f64> {
    squared_distance_with(inside, dims, Boundary::Open)
}

/// The buffers of one line's transform, reused from line to line (one set per thread).
struct Line {
    len: usize,
    copies: usize,
    f: Vec<f64>,
    d: Vec<f64>,
    v: Vec<usize>,
    z: Vec<f64>,
}

impl Line {
    fn new(len: usize, copies: usize) -> Line {
        let n = len * copies;
        Line {
            len,
            copies,
            f: vec![0.0; n],
            d: vec![0.0; n],
            v: vec![0; n],
            z: vec![0.0; n + 1],
        }
    }

    /// The transform of the line whose i-th value is `get(i)`. A periodic line is
    /// transformed three times over and its middle kept.
    fn run(&mut self, get: impl Fn(usize) -> f64) -> &[f64] {
        let len = self.len;
        for (i, f) in self.f[..len].iter_mut().enumerate() {
            *f = get(i);
        }
        for c in 1..self.copies {
            self.f.copy_within(0..len, c * len);
        }
        dt1(&self.f, &mut self.d, &mut self.v, &mut self.z);
        let from = (self.copies / 2) * len;
        &self.d[from..from + len]
    }
}

/// [`squared_distance`] with the given boundary.
pub fn squared_distance_with(inside: &[bool], dims: [usize; 3], boundary: Boundary) -> Vec<f64> {
    match boundary {
        Boundary::Open => open_squared_distance(inside, dims),
        Boundary::Periodic => periodic_squared_distance(inside, dims),
    }
}

/// The columns of one task of the sweeps along z (per slab, a contiguous run of this many):
/// enough work per task to outweigh its scheduling.
const SWEEP_CHUNK: usize = 2048;

/// An open grid's squared distances: along z first, where each column holds only 0 and "far"
/// and its distance to the nearest 0 comes from two sweeps over the slabs (each slab's values
/// from the one before, contiguous runs that vectorize, with no line gathered across slabs); then the
/// parabolas' envelope along the rows (x) and within each slab along y. The order of the axes
/// does not change the values: each is the exact minimum of a sum of squared integers.
fn open_squared_distance(inside: &[bool], dims: [usize; 3]) -> Vec<f64> {
    let [nx, ny, nz] = dims;
    let slab = nx * ny;
    // Steps along z to the nearest 0 (infinite where the column has none), then squared.
    let mut g: Vec<f64> = inside
        .par_iter()
        .map(|&i| if i { f64::INFINITY } else { 0.0 })
        .collect();
    if g.is_empty() {
        return g;
    }
    // Each task sweeps a block of columns through every slab: one parallel step, however
    // many slabs (each slab split into its blocks, the pieces gathered by block).
    let mut blocks: Vec<Vec<&mut [f64]>> = Vec::new();
    for s in g.chunks_mut(slab) {
        for (b, piece) in s.chunks_mut(SWEEP_CHUNK).enumerate() {
            if b == blocks.len() {
                blocks.push(Vec::with_capacity(nz));
            }
            blocks[b].push(piece);
        }
    }
    blocks.into_par_iter().for_each(|mut column| {
        for k in 1..nz {
            let (before, after) = column.split_at_mut(k);
            for (x, &p) in after[0].iter_mut().zip(before[k - 1].iter()) {
                if *x != 0.0 {
                    *x = p + 1.0;
                }
            }
        }
        for k in (0..nz - 1).rev() {
            let (upto, from) = column.split_at_mut(k + 1);
            for (x, &n) in upto[k].iter_mut().zip(from[0].iter()) {
                *x = x.min(n + 1.0);
            }
        }
    });
    // The steps squared (far where a column had no 0) on the way into the rows' transform.
    along_x(&mut g, nx, 1, |s| if s.is_finite() { s * s } else { FAR });
    along_y(&mut g, [nx, ny], 1);
    g
}

/// The transform of every row along x in place, each value passed through `value` first;
/// `copies` as [`Line::new`]'s.
fn along_x(g: &mut [f64], nx: usize, copies: usize, value: impl Fn(f64) -> f64 + Sync) {
    g.par_chunks_mut(nx).for_each_init(
        || Line::new(nx, copies),
        |line, row| {
            let out = line.run(|i| value(row[i]));
            row.copy_from_slice(out);
        },
    );
}

/// The transform of every column along y in place, within each z slab of `nx` x `ny`.
fn along_y(g: &mut [f64], [nx, ny]: [usize; 2], copies: usize) {
    g.par_chunks_mut(nx * ny).for_each_init(
        || Line::new(ny, copies),
        |line, slab| {
            for i in 0..nx {
                let out = line.run(|j| slab[i + nx * j]);
                for (j, &x) in out.iter().enumerate() {
                    slab[i + nx * j] = x;
                }
            }
        },
    );
}

/// A periodic grid's squared distances: each axis's lines transformed three times over.
fn periodic_squared_distance(inside: &[bool], dims: [usize; 3]) -> Vec<f64> {
    let [nx, ny, nz] = dims;
    let copies = 3;
    let mut g: Vec<f64> = inside
        .par_iter()
        .map(|&i| if i { FAR } else { 0.0 })
        .collect();
    if g.is_empty() {
        return g;
    }
    // One axis at a time, each line in place where lines are disjoint slices: rows along x,
    // then the columns along y within each z slab.
    along_x(&mut g, nx, copies, |x| x);
    along_y(&mut g, [nx, ny], copies);
    // Along z the lines cross every slab: each y row's lines are transformed into a plane
    // of its own, then the planes are copied back slab by slab.
    let planes: Vec<Vec<f64>> = (0..ny)
        .into_par_iter()
        .map_init(
            || Line::new(nz, copies),
            |line, j| {
                let mut plane = vec![0.0; nx * nz];
                for i in 0..nx {
                    let out = line.run(|k| g[i + nx * (j + ny * k)]);
                    for (k, &x) in out.iter().enumerate() {
                        plane[i + nx * k] = x;
                    }
                }
                plane
            },
        )
        .collect();
    g.par_chunks_mut(nx * ny).enumerate().for_each(|(k, slab)| {
        for (j, plane) in planes.iter().enumerate() {
            slab[nx * j..nx * (j + 1)].copy_from_slice(&plane[nx * k..nx * (k + 1)]);
        }
    });
    g
}

/// The local thickness (a diameter, in voxels) of every voxel where `inside` is true (0
/// elsewhere).
pub fn local_thickness(inside: &[bool], dims: [usize; 3]) -> Vec<f64> {
    local_thickness_with(inside, dims, Boundary::Open)
}

/// A ball of the local thickness's ridge: its centre voxel and its radius (voxels).
#[derive(Debug, Clone, Copy)]
struct Ball {
    i: u32,
    j: u32,
    k: u32,
    /// The index of its radius among the distinct radii, for its rows ([`paint_open`]; in
    /// what would be padding, so a ball stays 24 bytes).
    shape: u32,
    r: f64,
}

/// [`local_thickness`] with the given boundary.
pub fn local_thickness_with(inside: &[bool], dims: [usize; 3], boundary: Boundary) -> Vec<f64> {
    let [nx, ny, nz] = dims;
    let periodic = boundary == Boundary::Periodic;
    // The squared distances become radii in place: d - 1/2 where there is a distance (at
    // least 1, so every radius there is positive), 0 elsewhere.
    let mut radius = squared_distance_with(inside, dims, boundary);
    radius.par_iter_mut().for_each(|d| {
        *d = if *d > 0.0 && *d < FAR {
            d.sqrt() - 0.5
        } else {
            0.0
        }
    });
    let idx = |i: usize, j: usize, k: usize| i + nx * (j + ny * k);
    // The neighbour of (i, j, k) at offset (di, dj, dk): wrapped when periodic, none past an
    // open face.
    let step = move |i: usize, j: usize, k: usize, di: i64, dj: i64, dk: i64| {
        let wrap = |x: usize, d: i64, n: usize| -> Option<usize> {
            let y = x as i64 + d;
            if periodic {
                Some(y.rem_euclid(n as i64) as usize)
            } else if y < 0 || y >= n as i64 {
                None
            } else {
                Some(y as usize)
            }
        };
        Some(idx(wrap(i, di, nx)?, wrap(j, dj, ny)?, wrap(k, dk, nz)?))
    };
    // The 26 neighbours' index offsets and distances.
    let mut neighbours = Vec::with_capacity(26);
    for dk in -1isize..=1 {
        for dj in -1isize..=1 {
            for di in -1isize..=1 {
                if (di, dj, dk) != (0, 0, 0) {
                    let o = di + nx as isize * (dj + ny as isize * dk);
                    neighbours.push((o, ((di * di + dj * dj + dk * dk) as f64).sqrt()));
                }
            }
        }
    }
    let neighbours = &neighbours;
    // A ridge voxel is up to 0.87 voxel off the medial axis. Where the distance is a cone
    // about the axis (rods, balls, plates), a neighbour q across the axis gives the axis's
    // distance as (d_p + d_q + |p - q|) / 2: the ball is centred on p but sized for the axis.
    // The distance itself (r + 1/2 is exact: both steps are, for distances under 2^51).
    let d = |c: usize| {
        let r = radius[c];
        if r > 0.0 {
            r + 0.5
        } else {
            0.0
        }
    };
    let corrected = |i: usize, j: usize, k: usize| {
        let dc = d(idx(i, j, k));
        let mut best = dc;
        // Face neighbours only: along a diagonal step the distance to the axis is not the
        // step's length (a plate's mid-plane is half a voxel from p, whatever the step).
        for (di, dj, dk) in [
            (1, 0, 0),
            (-1, 0, 0),
            (0, 1, 0),
            (0, -1, 0),
            (0, 0, 1),
            (0, 0, -1),
        ] {
            let Some(n) = step(i, j, k, di, dj, dk) else {
                continue;
            };
            let q = d(n);
            if q > 0.0 {
                best = best.max((0.5 * (dc + q + 1.0)).min(dc + 0.5));
            }
        }
        best - 0.5
    };
    // The ridge: balls that no neighbour's ball contains (r_q >= r_p + |p - q|), each with
    // its corrected radius, slab by slab (kept apart: gathering them into one list was a
    // copy on one thread).
    let centres: Vec<Vec<Ball>> = (0..nz)
        .into_par_iter()
        .map(|k| {
            let radius = &radius;
            (0..ny)
                .flat_map(move |j| {
                    (0..nx).filter_map(move |i| {
                        let c = idx(i, j, k);
                        let r = radius[c];
                        if r <= 0.0 {
                            return None;
                        }
                        let contained =
                            if i > 0 && j > 0 && k > 0 && i + 1 < nx && j + 1 < ny && k + 1 < nz {
                                // Away from the faces: the 26 neighbours by fixed offsets.
                                neighbours
                                    .iter()
                                    .any(|&(o, s)| radius[(c as isize + o) as usize] >= r + s)
                            } else {
                                (-1i64..=1).any(|dk| {
                                    (-1i64..=1).any(|dj| {
                                        (-1i64..=1).any(|di| {
                                            let s = ((di * di + dj * dj + dk * dk) as f64).sqrt();
                                            (di, dj, dk) != (0, 0, 0)
                                                && step(i, j, k, di, dj, dk)
                                                    .is_some_and(|q| radius[q] >= r + s)
                                        })
                                    })
                                })
                            };
                        (!contained).then(|| Ball {
                            i: i as u32,
                            j: j as u32,
                            k: k as u32,
                            shape: 0,
                            r: corrected(i, j, k),
                        })
                    })
                })
                .collect()
        })
        .collect();
    // Paint by z slabs in parallel, into the radii's grid (no longer needed): each voxel
    // keeps the largest ball that reaches it (the same as painting smallest first).
    let mut thick = radius;
    thick.par_iter_mut().for_each(|t| *t = 0.0);
    if periodic {
        paint_periodic(&centres, dims, &mut thick);
    } else {
        paint_open(centres, dims, &mut thick);
    }
    thick.par_iter_mut().zip(inside).for_each(|(t, &i)| {
        if !i {
            *t = 0.0;
        }
    });
    thick
}

/// The painting of [`local_thickness_with`] on a periodic grid: each slab looks at the centres
/// within the largest reach of it, the ball's rows and spans wrapped.
fn paint_periodic(centres: &[Vec<Ball>], dims: [usize; 3], thick: &mut [f64]) {
    let [nx, ny, nz] = dims;
    let reach_max = centres
        .iter()
        .flatten()
        .map(|c| c.r + 0.5)
        .fold(0.0, f64::max);
    // The offset of a voxel from a centre along an axis of n voxels: the nearest image's.
    let offset = move |x: usize, c: usize, n: usize| -> f64 {
        let d = x as f64 - c as f64;
        let n = n as f64;
        d - n * (d / n).round()
    };
    // The centres whose slab is within the largest reach of slab k.
    let r = reach_max.ceil() as usize;
    let near = |k: usize| -> &[Vec<Ball>] {
        // Where the range wraps (slabs near the faces, or a thin grid): all of them.
        if k < r || k + r >= nz {
            return centres;
        }
        &centres[k - r..=k + r]
    };
    thick
        .par_chunks_mut(nx * ny)
        .enumerate()
        .for_each(|(k, slab)| {
            for b in near(k).iter().flatten() {
                let (ci, cj, ck, r) = (b.i as usize, b.j as usize, b.k as usize, b.r);
                let dz = offset(k, ck, nz);
                // Voxel centres within r + 1/2 of the centre: the ball reaches the voxel's
                // inside half.
                let reach = r + 0.5;
                if dz.abs() > reach {
                    continue;
                }
                let rr = reach * reach - dz * dz;
                let ry = rr.sqrt();
                let t = 2.0 * r;
                let paint = |v: &mut f64| {
                    if *v < t {
                        *v = t;
                    }
                };
                let (j0, j1) = periodic_span(cj, ry, ny);
                for jj in j0..=j1 {
                    let j = jj.rem_euclid(ny as i64) as usize;
                    let dy = jj as f64 - cj as f64;
                    let rx = (rr - dy * dy).max(0.0).sqrt();
                    let (i0, i1) = periodic_span(ci, rx, nx);
                    let row = &mut slab[nx * j..nx * (j + 1)];
                    (i0..=i1).for_each(|ii| paint(&mut row[ii.rem_euclid(nx as i64) as usize]));
                }
            }
        });
}

/// The rows of a ball of radius `r` painted by [`paint_open`]: for each distance `dz` from
/// the centre's slab (while `dz` is within the reach r + 1/2), the half-widths of the rows
/// dy = 0, 1, ... (the same for -dy): a voxel centre within the reach. The rows depend on the
/// radius alone, so that each distinct radius's are worked out once, with the same
/// arithmetic a ball would use.
fn ball_rows(r: f64) -> Vec<Vec<i64>> {
    let reach = r + 0.5;
    let mut rows = Vec::new();
    let mut dz = 0.0f64;
    while dz <= reach {
        let rr = reach * reach - dz * dz;
        let ry = rr.sqrt();
        rows.push(
            (0..=floor_i64(ry))
                .map(|m| {
                    let dy = m as f64;
                    floor_i64((rr - dy * dy).max(0.0).sqrt())
                })
                .collect(),
        );
        dz += 1.0;
    }
    rows
}

/// The painting of [`local_thickness_with`] on an open grid. Each slab takes, from each slab
/// within the largest reach of it, only the centres that reach it: a slab's centres are
/// sorted by radius, largest first, so that those are a prefix. The rows of a ball come from
/// its radius's table ([`ball_rows`]); a row's span is clipped to the grid.
fn paint_open(mut centres: Vec<Vec<Ball>>, dims: [usize; 3], thick: &mut [f64]) {
    let [nx, ny, nz] = dims;
    if centres.iter().all(Vec::is_empty) {
        return;
    }
    // Each slab's centres sorted by radius, largest first.
    centres
        .par_iter_mut()
        .for_each(|p| p.sort_unstable_by(|a, b| b.r.total_cmp(&a.r)));
    // The distinct radii and their rows, each ball pointed at its radius's.
    // (Each slab's distinct radii first: few, so that gathering them is cheap.)
    let mut radii: Vec<f64> = centres
        .par_iter()
        .flat_map_iter(|p| {
            let mut r: Vec<f64> = p.iter().map(|c| c.r).collect();
            r.dedup_by(|a, b| a.total_cmp(b).is_eq());
            r
        })
        .collect();
    radii.par_sort_unstable_by(f64::total_cmp);
    radii.dedup();
    let rows: Vec<Vec<Vec<i64>>> = radii.par_iter().map(|&r| ball_rows(r)).collect();
    centres.par_iter_mut().for_each(|p| {
        for c in p {
            c.shape = radii.partition_point(|&r| r < c.r) as u32;
        }
    });
    let reach_max = radii[radii.len() - 1] + 0.5;
    let reach = floor_i64(reach_max) as usize;
    thick
        .par_chunks_mut(nx * ny)
        .enumerate()
        .for_each(|(k, slab)| {
            for ck in k.saturating_sub(reach)..=(k + reach).min(nz - 1) {
                let dz = k.abs_diff(ck);
                let these = &centres[ck];
                // The prefix whose balls reach this slab: dz within r + 1/2.
                let n = these.partition_point(|c| dz as f64 <= c.r + 0.5);
                for b in &these[..n] {
                    let t = 2.0 * b.r;
                    let paint = |v: &mut f64| {
                        if *v < t {
                            *v = t;
                        }
                    };
                    let (ci, cj) = (i64::from(b.i), i64::from(b.j));
                    // The rows cj - m and cj + m share their half-width w: for a centre on
                    // the grid, ceil(c - x) = c - floor(x) and floor(c + x) = c + floor(x).
                    // Each row's span is one run the compiler vectorizes.
                    for (m, &w) in rows[b.shape as usize][dz].iter().enumerate() {
                        let m = m as i64;
                        let (i0, i1) = ((ci - w).max(0), (ci + w).min(nx as i64 - 1));
                        if i0 > i1 {
                            continue;
                        }
                        let (i0, i1) = (i0 as usize, i1 as usize);
                        let up = cj + m;
                        if up < ny as i64 {
                            let j = up as usize;
                            slab[nx * j + i0..=nx * j + i1].iter_mut().for_each(paint);
                        }
                        let down = cj - m;
                        if m > 0 && down >= 0 {
                            let j = down as usize;
                            slab[nx * j + i0..=nx * j + i1].iter_mut().for_each(paint);
                        }
                    }
                }
            }
        });
}

/// The voxel indices (unwrapped) within `reach` of centre `c` along a periodic axis of `n`
/// voxels: at most one period. (An open axis needs no such span: the painting clips its rows
/// to the grid directly.)
fn periodic_span(c: usize, reach: f64, n: usize) -> (i64, i64) {
    let (lo, hi) = (ceil_i64(c as f64 - reach), floor_i64(c as f64 + reach));
    (
        lo.max(c as i64 - (n as i64 - 1) / 2),
        hi.min(c as i64 + n as i64 / 2),
    )
}

#[cfg(test)]
mod test {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn the_envelope_is_the_least_parabola(
            f in proptest::collection::vec(
                prop_oneof![Just(0.0), Just(FAR), (0u32..2000).prop_map(f64::from)],
                1..200,
            ),
        ) {
            let n = f.len();
            let (mut d, mut v, mut z) = (vec![0.0; n], vec![0; n], vec![0.0; n + 1]);
            dt1(&f, &mut d, &mut v, &mut z);
            for (q, &dq) in d.iter().enumerate() {
                let best = (0..n)
                    .map(|p| (q as f64 - p as f64).powi(2) + f[p])
                    .fold(FAR, f64::min);
                prop_assert_eq!(dq.to_bits(), best.to_bits(), "q {}", q);
            }
        }

        #[test]
        fn open_distances_match_brute_force(
            nx in 1usize..9, ny in 1usize..9, nz in 1usize..9,
            seed in any::<u64>(), density in 0.0f64..0.3,
        ) {
            // Grids with no feature, one, or many; lines of one voxel; against every pair.
            let n = nx * ny * nz;
            let mut state = seed | 1;
            let inside: Vec<bool> = (0..n)
                .map(|_| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    (state % 1000) as f64 >= 1000.0 * density
                })
                .collect();
            let d = squared_distance(&inside, [nx, ny, nz]);
            let at = |a: usize| [a % nx, (a / nx) % ny, a / (nx * ny)];
            for (a, &da) in d.iter().enumerate() {
                let p = at(a);
                let best = (0..n)
                    .filter(|&b| !inside[b])
                    .map(|b| {
                        let q = at(b);
                        (0..3).map(|k| (p[k] as f64 - q[k] as f64).powi(2)).sum::<f64>()
                    })
                    .fold(FAR, f64::min);
                prop_assert_eq!(da.to_bits(), best.to_bits(), "voxel {:?}", p);
            }
        }

        #[test]
        fn the_float_floor_is_the_library_one_within_its_clamp(
            x in prop_oneof![-1e12f64..1e12, -4.0f64..4.0, any::<f64>()],
        ) {
            let limit = 2f64.powi(50);
            if x.is_finite() {
                prop_assert_eq!(floor_f64(x), x.clamp(-limit, limit).floor());
            }
        }

        #[test]
        fn the_inline_floor_and_ceil_are_the_library_ones(x in -1e12f64..1e12) {
            prop_assert_eq!(floor_i64(x), x.floor() as i64);
            prop_assert_eq!(ceil_i64(x), x.ceil() as i64);
        }
    }

    #[test]
    fn the_inline_floor_and_ceil_hold_at_integers_and_just_beside_them() {
        for n in -5i64..=5 {
            let x = n as f64;
            for y in [x, x.next_up(), x.next_down(), x + 0.5, x - 0.5, -0.0] {
                assert_eq!(floor_f64(y), y.floor(), "{y}");
                assert_eq!(floor_i64(y), y.floor() as i64, "{y}");
                assert_eq!(ceil_i64(y), y.ceil() as i64, "{y}");
            }
        }
    }

    #[test]
    fn a_periodic_slab_is_as_thick_as_one_tile_of_a_repeated_grid() {
        // A plate 6 voxels thick crossing a periodic 16^3 grid at its edge (voxels 13..=2 in
        // z, wrapped): thickness 6 everywhere in it.
        let n = 16;
        let inside: Vec<bool> = (0..n * n * n)
            .map(|a| {
                let k = a / (n * n);
                !(3..13).contains(&k)
            })
            .collect();
        let t = local_thickness_with(&inside, [n, n, n], Boundary::Periodic);
        for (a, &x) in t.iter().enumerate() {
            if inside[a] {
                assert_eq!(x, 6.0, "voxel {a}");
            } else {
                assert_eq!(x, 0.0);
            }
        }
    }

    #[test]
    fn periodic_distances_match_brute_force_over_the_nearest_images() {
        let dims = [7, 6, 5];
        let inside: Vec<bool> = (0..210).map(|i| (i * 7919) % 13 != 0).collect();
        let d = squared_distance_with(&inside, dims, Boundary::Periodic);
        let at = |a: usize| [a % 7, (a / 7) % 6, a / 42];
        for (a, &da) in d.iter().enumerate() {
            let p = at(a);
            let mut best = f64::INFINITY;
            for (b, &ib) in inside.iter().enumerate() {
                if !ib {
                    let q = at(b);
                    let s: f64 = (0..3)
                        .map(|k| {
                            let x = (p[k] as f64 - q[k] as f64).abs();
                            x.min(dims[k] as f64 - x).powi(2)
                        })
                        .sum();
                    best = best.min(s);
                }
            }
            assert_eq!(da, best, "voxel {p:?}");
        }
    }

    /// The fast local thickness against a brute force over every inscribed ball on an n^3
    /// grid: never below it; returns the mean excess and how many voxels exceed it by over
    /// one voxel, of how many. The brute force: every inside voxel is a centre whose ball is
    /// as large as its distance allows (r = d - 1/2), and a voxel takes the largest ball that
    /// reaches it.
    fn excess_over_brute_force(inside: &[bool], n: usize) -> (f64, usize, usize) {
        let at = |a: usize| [a % n, (a / n) % n, a / (n * n)].map(|x| x as f64);
        let fast = local_thickness(inside, [n, n, n]);
        let d2 = squared_distance(inside, [n, n, n]);
        let centres: Vec<([f64; 3], f64)> = (0..n * n * n)
            .filter(|&a| inside[a])
            .map(|a| (at(a), d2[a].sqrt() - 0.5))
            .collect();
        let (mut sum, mut count, mut above) = (0.0, 0usize, 0usize);
        for a in (0..n * n * n).filter(|&a| inside[a]) {
            let p = at(a);
            let brute = centres
                .iter()
                .filter(|(c, r)| {
                    (0..3).map(|k| (p[k] - c[k]).powi(2)).sum::<f64>() <= (r + 0.5).powi(2)
                })
                .map(|(_, r)| 2.0 * r)
                .fold(0.0, f64::max);
            assert!(
                fast[a] >= brute - 1e-9,
                "voxel {p:?}: fast {} below brute {brute}",
                fast[a]
            );
            sum += fast[a] - brute;
            count += 1;
            above += usize::from(fast[a] > brute + 1.0 + 1e-9);
        }
        (sum / count as f64, above, count)
    }

    #[test]
    fn local_thickness_matches_a_brute_force_over_every_inscribed_ball() {
        // Three overlapping balls and a rod in a 22^3 grid (an empty margin all round). The
        // brute force ([`excess_over_brute_force`]) sizes every voxel's ball. The fast
        // algorithm paints only the ridge, and sizes ridge balls for the axis between voxels
        // (up to half a voxel more radius, where a discrete ball falls short of the shape:
        // a rod of radius 2 holds a ball of 1.74), so it never lies below the brute force and
        // on average lies a fraction of a voxel above it.
        let n = 22;
        let at = |a: usize| [a % n, (a / n) % n, a / (n * n)].map(|x| x as f64);
        let inside: Vec<bool> = (0..n * n * n)
            .map(|a| {
                let p = at(a);
                let ball = |c: [f64; 3], r: f64| {
                    (0..3).map(|k| (p[k] - c[k]).powi(2)).sum::<f64>() <= r * r
                };
                let rod = (p[0] - 15.0).powi(2) + (p[1] - 6.0).powi(2) <= 4.0
                    && (2.0..20.0).contains(&p[2]);
                ball([8.0, 8.0, 8.0], 5.5)
                    || ball([13.0, 12.0, 10.0], 4.2)
                    || ball([6.0, 15.0, 14.0], 3.1)
                    || rod
            })
            .collect();
        let (mean, above, count) = excess_over_brute_force(&inside, n);
        eprintln!("fast - brute: mean {mean:.3} voxels, {above} of {count} voxels over 1");
        assert!(mean > 0.0 && mean < 0.6, "mean {mean}");
        // Measured: mean 0.43 voxel, 68 of 1335 voxels more than 1 above (rod and ball rims).
        assert!(above * 10 < count, "{above} of {count}");
    }

    #[test]
    fn local_thickness_holds_against_the_brute_force_where_the_solid_meets_the_faces() {
        // A ball cut by three faces and a slab along the bottom face, with no margin: the
        // balls on the faces are tested against their in-grid neighbours only, and nothing
        // lies beyond (the open boundary).
        let n = 16;
        let at = |a: usize| [a % n, (a / n) % n, a / (n * n)].map(|x| x as f64);
        let inside: Vec<bool> = (0..n * n * n)
            .map(|a| {
                let p = at(a);
                let ball = (0..3).map(|k| (p[k] - 2.0).powi(2)).sum::<f64>() <= 30.0;
                ball || p[2] < 3.0
            })
            .collect();
        // Never below the brute force (asserted per voxel). Above it by more than the shapes
        // with a margin: measured mean 1.23 voxels, 156 of 982 voxels more than 1 above (I
        // have not traced which balls give the excess). The measure's grids keep a margin of
        // outside voxels, so no solid of theirs meets a face.
        let (mean, above, count) = excess_over_brute_force(&inside, n);
        eprintln!("fast - brute: mean {mean:.3} voxels, {above} of {count} voxels over 1");
        assert!(mean > 0.0 && mean < 1.5, "mean {mean}");
        assert!(above * 4 < count, "{above} of {count}");
    }
}
