//! Fewer triangles at the same accuracy: half-edge collapse ordered by quadric error, batch by
//! batch, so that simplifying combines with streaming.
//!
//! A collapse moves a vertex v onto a neighbour w and removes v and the two triangles on the
//! edge. No vertex ever moves anywhere but onto another vertex of the mesh, so every vertex of
//! the result is a vertex of the unsimplified mesh (on the TPMS surface, or on the image of the
//! cube's face it was on), and the parameter mesh is simplified by the same collapses.
//!
//! A collapse is made only when all of these hold:
//! - **Closed and manifold.** The link condition: v and w have exactly the two neighbours in
//!   common that the edge's triangles hold, and neither of those has only three triangles (a
//!   tetrahedron would flatten).
//! - **Outward.** No triangle that changes turns by more than 60 degrees in the part, flips in
//!   the parameter cube, or keeps less than 1e-4 of its area in either.
//! - **On the cube's faces.** v lies on no face of the cube that w is not on, and no triangle
//!   changes which faces all its corners share: cap triangles stay on their face, triangles of
//!   the surface never fold into one.
//! - **Within the tolerance.** Every triangle carries a bound on the distance from the part
//!   of the unsimplified surface it stands for; a collapse adds to it the distance from v to
//!   the changed triangle (the farthest any point of the old triangle is from the new one, by
//!   convexity), and is refused when a bound would pass the tolerance. The bound is an upper
//!   bound of the one-sided Hausdorff distance from the unsimplified surface.
//! - **And back, sampled.** The other way, from the simplified surface to the unsimplified
//!   one, is not bounded but sampled where it can grow: on a folded fan (a ridge, a crease, a
//!   thin wall's rim) a collapse can move an edge along the surface, past where the
//!   unsimplified surface ends. There each new triangle is sampled at twelve points (its
//!   edges' quarters and three inside), each taken to the nearest old triangle of the fan
//!   (plus that triangle's own distance back), and the collapse is refused when one passes
//!   0.7 of the tolerance, the margin for what lies between the samples. On a flat fan the new
//!   triangles cover what the old ones did and take their largest distance back.
//! - **Volume.** The volume a collapse sweeps, over its fan's area, is at most a tenth of the
//!   tolerance: chords of a curved surface all fall on one side, and their sum is the change of
//!   volume. That sum is steered: once the collapses made have changed the volume by more than
//!   a mean displacement of 0.0005 of the tolerance over the area taken in, a collapse that
//!   would change it further the same way is held to a fiftieth of the tolerance, and tried
//!   again when the change turns. The change is summed pass by pass, in order of cost, so every
//!   collapse of a pass sees the same sum on any number of threads. On a thin sheet, where the
//!   collapses drift one way, this keeps the volume within 0.1 % instead of 0.86 %.
//!
//! Collapses are made in passes: every vertex that may collapse finds its collapse (in
//! parallel, reading only): of its eight cheapest by quadric error, the valid one that leaves
//! the least bound on its triangles, so that the bounds grow slowly. In order of cost, each is
//! made when no collapse of the same pass has touched its vertices (tested again when one
//! touched the edge's opposite corners). A vertex is looked at again when something within
//! two steps of it changed; one whose every collapse failed on its own triangles, only when
//! those change. Which are made is decided on the pool, in rounds that give the same choice
//! as taking them one by one in order (`Simplifier::choose`), and they are then made together,
//! on the pool (`Simplifier::apply_all`): the result is the same on any number of threads. On
//! a pool of one thread, where rounds would only add work, they are made one by one in order.
//!
//! Streaming: each batch is simplified with the triangles the previous batch held back. The
//! vertices later batches use (the last plane's) stay where they are, and so do the vertices of
//! triangles already handed on; a triangle that uses a vertex later batches use is held back
//! to the next batch, so the seam between batches is simplified too. A collapse never joins two
//! such fixed vertices by a new edge (the edge may exist in a triangle outside the batch).
//!
//! Layer: inside [`crate::mesh`]; fed by [`crate::pipeline::generate_streamed`].

use glam::DVec3;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU8, Ordering::Relaxed};

use crate::extract::Batch;

const NONE: u32 = u32::MAX;
/// The cheapest collapses of a vertex tested in a pass.
const TRIES: usize = 8;
/// The most triangles a collapse changes: a vertex with more than this many plus two
/// triangles stays.
const MAX_CHANGED: usize = 14;
/// The cosine of the largest turn a changed triangle may make in the part.
const MIN_NORMAL_COS: f64 = 0.5;
/// The least area a changed triangle keeps, as a share of its area before (in the part and
/// in the cube): no collapse makes a sliver out of a triangle.
const MIN_AREA_SHARE: f64 = 1e-4;
/// The mean displacement a collapse may make over its fan, as a share of the tolerance.
const VOLUME_SHARE: f64 = 0.1;
/// The same, for a collapse that would move the volume further the way the collapses made
/// so far moved it, once they moved it by more than [`DRIFT_SHARE`].
const STEER_SHARE: f64 = 0.02;
/// The change of volume the collapses may make before they are steered, as a mean
/// displacement over the area taken in so far, a share of the tolerance.
const DRIFT_SHARE: f64 = 0.0005;
/// A collapse's state while a pass chooses ([`Simplifier::choose`]).
const WAIT: u8 = 0;
const MADE: u8 = 1;
const REFUSED: u8 = 2;
/// A fan whose triangles' normals differ by more than this cosine somewhere is folded (a
/// ridge, a crease, a thin wall's rim): there a collapse can move the surface along itself,
/// past where the unsimplified surface ends, and the way back is sampled.
const FOLD_COS: f64 = 0.5;
/// The share of the tolerance the sampled distance back may reach: between the samples (a
/// quarter of an edge apart) it was measured up to a fifth larger with the whole tolerance
/// (1.19 of it on balljoint 64^3, 4 M points sampled by pymeshlab); at 0.7, at most 0.89.
const BACK_SHARE: f64 = 0.7;
/// Where a new triangle on a folded fan is sampled, barycentric times four: every (i, j, k)
/// with i + j + k = 4 but the corners.
const BACK_SAMPLES: [[f64; 3]; 12] = [
    [3.0, 1.0, 0.0],
    [3.0, 0.0, 1.0],
    [1.0, 3.0, 0.0],
    [0.0, 3.0, 1.0],
    [1.0, 0.0, 3.0],
    [0.0, 1.0, 3.0],
    [2.0, 2.0, 0.0],
    [2.0, 0.0, 2.0],
    [0.0, 2.0, 2.0],
    [2.0, 1.0, 1.0],
    [1.0, 2.0, 1.0],
    [1.0, 1.0, 2.0],
];
/// A coordinate this close to 0 or 1 lies on the cube's face.
const FACE_EPS: f64 = 1e-9;

/// What simplification did, in the part's units (mm for [`crate::job`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SimplifyStats {
    /// The tolerance: no point of the unsimplified surface lies farther than this from the
    /// simplified one.
    pub tolerance: f64,
    /// Triangles before.
    pub triangles_before: usize,
    /// Triangles after.
    pub triangles_after: usize,
    /// Vertices before.
    pub vertices_before: usize,
    /// Vertices after.
    pub vertices_after: usize,
    /// The largest bound on the distance from the unsimplified surface to the simplified one
    /// over the simplified triangles (each triangle's bound holds for the part of the surface
    /// it stands for).
    pub max_deviation: f64,
    /// The largest distance the other way, from the simplified surface to the unsimplified
    /// one, sampled: over the simplified triangles, the largest distance of twelve points of
    /// each triangle made on a folded fan (a ridge, a crease, a rim), carried through later
    /// collapses. At most 0.7 of the tolerance, the margin for what lies between the points.
    pub max_deviation_back: f64,
    /// The signed volume of the unsimplified mesh (divergence theorem).
    pub volume_before: f64,
    /// Seconds spent simplifying.
    pub seconds: f64,
}

/// A symmetric 4x4 quadric: the sum of squared distances to planes, weighted by area.
#[derive(Debug, Clone, Copy, Default)]
struct Quadric([f64; 10]);

impl Quadric {
    /// The plane through `p` with unit normal `n`, weighted by `w`.
    fn plane(n: DVec3, p: DVec3, w: f64) -> Quadric {
        let d = -n.dot(p);
        Quadric([
            w * n.x * n.x,
            w * n.x * n.y,
            w * n.x * n.z,
            w * n.x * d,
            w * n.y * n.y,
            w * n.y * n.z,
            w * n.y * d,
            w * n.z * n.z,
            w * n.z * d,
            w * d * d,
        ])
    }

    fn add(&mut self, o: &Quadric) {
        for (a, b) in self.0.iter_mut().zip(&o.0) {
            *a += b;
        }
    }

    /// The error of (self + o) at p.
    fn eval_sum(&self, o: &Quadric, p: DVec3) -> f64 {
        let mut q = *self;
        q.add(o);
        let q = &q.0;
        let (x, y, z) = (p.x, p.y, p.z);
        (q[0] * x * x
            + q[4] * y * y
            + q[7] * z * z
            + 2.0 * (q[1] * x * y + q[2] * x * z + q[5] * y * z)
            + 2.0 * (q[3] * x + q[6] * y + q[8] * z)
            + q[9])
            .max(0.0)
    }
}

#[derive(Debug, Clone)]
struct Vert {
    /// The id in the batches that come in.
    input: u32,
    phys: DVec3,
    param: DVec3,
    q: Quadric,
    /// The cube's faces the vertex lies on: bit 2a for coordinate a = 0, 2a+1 for a = 1.
    faces: u8,
    /// The id handed on, once a triangle using the vertex has been.
    out: u32,
    /// Later batches use it.
    future: bool,
    removed: bool,
    tris: Vec<u32>,
}

impl Vert {
    /// Later batches use it, or a triangle handed on does: it stays where it is.
    fn frozen(&self) -> bool {
        self.future || self.out != NONE
    }

    /// It may be collapsed onto a neighbour.
    fn free(&self) -> bool {
        !self.removed && !self.frozen()
    }
}

#[derive(Debug, Clone, Copy)]
struct Tri {
    v: [u32; 3],
    alive: bool,
    /// The bound on the distance from the unsimplified surface the triangle stands for.
    err: f64,
    /// The other way: the distance from the triangle to the unsimplified surface, sampled
    /// (at [`BACK_SAMPLES`], at every collapse on a folded fan).
    back: f64,
}

/// A collapse that passed every test: the two triangles it deletes, and the triangles it
/// changes with their new bounds.
#[derive(Debug, Default, Clone, Copy)]
struct Plan {
    deleted: [u32; 2],
    opposite: [u32; 2],
    changed: Changed,
    /// The change of volume.
    dv: f64,
}

/// The triangles a collapse changes, with their new bounds: at most [`MAX_CHANGED`], held in
/// place (a plan is made for most vertices in every pass; no allocation).
#[derive(Debug, Clone, Copy)]
struct Changed {
    len: u8,
    items: [(u32, f64); MAX_CHANGED],
    /// Each changed triangle's distance back to the unsimplified surface ([`Tri::back`]).
    back: [f64; MAX_CHANGED],
}

impl Default for Changed {
    fn default() -> Self {
        Changed {
            len: 0,
            items: [(NONE, 0.0); MAX_CHANGED],
            back: [0.0; MAX_CHANGED],
        }
    }
}

impl Changed {
    fn clear(&mut self) {
        self.len = 0;
    }

    /// False when full.
    fn push(&mut self, x: (u32, f64)) -> bool {
        if self.len as usize == MAX_CHANGED {
            return false;
        }
        self.items[self.len as usize] = x;
        self.len += 1;
        true
    }

    fn iter(&self) -> std::slice::Iter<'_, (u32, f64)> {
        self.items[..self.len as usize].iter()
    }

    fn iter_mut(&mut self) -> std::slice::IterMut<'_, (u32, f64)> {
        self.items[..self.len as usize].iter_mut()
    }
}

/// Per-vertex marks for choosing a pass's collapses ([`Simplifier::choose`]), made once for
/// a batch and reset where set.
#[derive(Debug)]
struct Marks {
    /// The index in [`Chosen`] of the vertex's collapse.
    cand: Vec<AtomicU32>,
    /// The lowest rank of a made collapse that touches the vertex.
    touched: Vec<AtomicU32>,
    /// The lowest rank of an undecided collapse that touches the vertex, in a round.
    reserved: Vec<AtomicU32>,
}

impl Marks {
    fn new(n: usize) -> Marks {
        let none = || {
            (0..n)
                .into_par_iter()
                .map(|_| AtomicU32::new(NONE))
                .collect()
        };
        Marks {
            cand: none(),
            touched: none(),
            reserved: none(),
        }
    }
}

/// A run of a pass's search for collapses, in order of vertex.
#[derive(Debug, Default)]
struct Run {
    /// The vertices that found no collapse, whether on their own triangles, and whether
    /// one was refused for the way it moves the volume.
    failed: Vec<(u32, bool, bool)>,
    /// (cost, v, w, plan) of those that found one.
    found: Vec<(u64, u32, u32, Plan)>,
    /// Their fans (v, then its neighbours), one after another, and the fans' lengths.
    fans: Vec<u32>,
    lens: Vec<u32>,
}

/// A pass's collapses while [`Simplifier::choose`] decides them, in order of vertex.
struct Chosen<'a> {
    /// (cost, v, w, plan).
    found: Vec<(u64, u32, u32, &'a Plan)>,
    /// The rank of each in order of cost, then vertex.
    rank: Vec<u32>,
    /// Each one's verdict: [`WAIT`], [`MADE`] or [`REFUSED`].
    status: Vec<AtomicU8>,
    /// The vertices each touches, each once: `fans[fan_at[i]..fan_at[i + 1]]`.
    fans: Vec<u32>,
    fan_at: Vec<u32>,
}

impl<'a> Chosen<'a> {
    fn fan(&self, i: u32) -> &[u32] {
        &self.fans[self.fan_at[i as usize] as usize..self.fan_at[i as usize + 1] as usize]
    }

    /// The runs' collapses joined; each vertex's mark in `marks.cand` points to its own.
    fn new(runs: &'a [Run], marks: &Marks) -> Chosen<'a> {
        let found: Vec<(u64, u32, u32, &Plan)> = runs
            .par_iter()
            .flat_map_iter(|r| r.found.iter().map(|f| (f.0, f.1, f.2, &f.3)))
            .collect();
        let mut keys: Vec<(u64, u32, u32)> = found
            .par_iter()
            .enumerate()
            .map(|(i, f)| (f.0, f.1, i as u32))
            .collect();
        keys.par_sort_unstable();
        let rank: Vec<AtomicU32> = found.par_iter().map(|_| AtomicU32::new(0)).collect();
        keys.par_iter()
            .enumerate()
            .for_each(|(r, k)| rank[k.2 as usize].store(r as u32, Relaxed));
        found
            .par_iter()
            .enumerate()
            .for_each(|(i, f)| marks.cand[f.1 as usize].store(i as u32, Relaxed));
        let mut fan_at: Vec<u32> = Vec::with_capacity(found.len() + 1);
        fan_at.push(0);
        let mut end = 0;
        for l in runs.iter().flat_map(|r| &r.lens) {
            end += l;
            fan_at.push(end);
        }
        Chosen {
            fans: runs
                .par_iter()
                .flat_map_iter(|r| r.fans.iter().copied())
                .collect(),
            fan_at,
            rank: rank.into_par_iter().map(AtomicU32::into_inner).collect(),
            status: found.par_iter().map(|_| AtomicU8::new(WAIT)).collect(),
            found,
        }
    }
}

/// Applies `ops`, sorted by the item each changes, to `items`, a chunk of items per task.
fn by_chunk<T: Send, O: Sync>(
    items: &mut [T],
    ops: &[O],
    item: impl Fn(&O) -> u32 + Sync,
    apply: impl Fn(&mut T, &O) + Sync,
) {
    const CHUNK: usize = 4096;
    items
        .par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(k, chunk)| {
            let lo = (k * CHUNK) as u32;
            let a = ops.partition_point(|o| item(o) < lo);
            let b = ops.partition_point(|o| item(o) < lo + chunk.len() as u32);
            for o in &ops[a..b] {
                apply(&mut chunk[(item(o) - lo) as usize], o);
            }
        });
}

/// A triangle of the vertex v being collapsed, as it is: what does not depend on the
/// neighbour v moves onto.
#[derive(Debug, Clone, Copy)]
struct FanTri {
    t: u32,
    v: [u32; 3],
    /// The corners in the part, in the cube, and their faces.
    p: [DVec3; 3],
    u: [DVec3; 3],
    f: [u8; 3],
    /// Which corner is v.
    at: usize,
    /// Twice the area's vector, in the part and in the cube.
    n0: DVec3,
    m0: DVec3,
    l0: f64,
    k0: f64,
    /// Six times the signed volume of the tetrahedron on the origin.
    vol0: f64,
    err: f64,
    back: f64,
}

/// The triangles of the vertex being collapsed, and what follows from them for every collapse
/// of it, loaded together ([`Simplifier::load_fan`]).
#[derive(Debug, Default)]
struct Fan {
    tris: Vec<FanTri>,
    /// Whether the triangles are folded: two normals differ by more than [`FOLD_COS`].
    folded: bool,
    /// Their largest distance back.
    back: f64,
}

/// What a thread needs to test collapses.
#[derive(Debug, Default)]
struct Scratch {
    /// The triangles of the vertex being collapsed ([`Simplifier::load_fan`]).
    fan: Fan,
    /// Set when a test failed on w's surroundings (the link condition) rather than on v's
    /// own triangles.
    link_failed: bool,
    /// Set when a collapse was refused for moving the volume further the way it drifted (tried
    /// again when the drift turns).
    steered: bool,
    nb: Vec<u32>,
    costs: Vec<(u64, u32)>,
    nw: Vec<u32>,
    plan: Plan,
    /// The best plan found so far.
    best: Plan,
}

impl Scratch {
    /// Whether every collapse of the vertex searched failed on its own triangles: it is not
    /// tested again until they change.
    fn own_failed(&self) -> bool {
        !self.link_failed && !self.steered
    }
}

/// Simplifies a mesh that comes in [`Batch`]es (parameter and physical, the same ids) and hands
/// the simplified mesh on in batches with the same contract.
#[derive(Debug)]
#[cfg_attr(test, derive(Clone))]
pub struct Simplifier {
    tol: f64,
    param_reversed: bool,
    verts: Vec<Vert>,
    tris: Vec<Tri>,
    /// Local indices of the input ids from `in_base` on: the vertices later batches use.
    carried: Vec<u32>,
    in_base: u32,
    out_base: u32,
    next_out: u32,
    out_phys: Vec<DVec3>,
    out_param: Vec<DVec3>,
    /// The change of volume of the collapses made so far, summed pass by pass.
    drift: f64,
    /// The area of the unsimplified triangles taken in so far.
    area: f64,
    stats: SimplifyStats,
}

impl Simplifier {
    /// A simplifier keeping the unsimplified surface within `tolerance` (in the part's
    /// units) of the result. `param_reversed`: the parameter batches' triangles wind the other
    /// way from the physical ones (a left-handed TBSS).
    pub fn new(tolerance: f64, param_reversed: bool) -> Simplifier {
        Simplifier {
            tol: tolerance,
            param_reversed,
            verts: Vec::new(),
            tris: Vec::new(),
            carried: Vec::new(),
            in_base: 0,
            out_base: 0,
            next_out: 0,
            out_phys: Vec::new(),
            out_param: Vec::new(),
            drift: 0.0,
            area: 0.0,
            stats: SimplifyStats {
                tolerance,
                ..SimplifyStats::default()
            },
        }
    }

    /// What was done so far (complete after the last batch).
    pub fn stats(&self) -> SimplifyStats {
        self.stats
    }

    /// Takes the next batch (parameter and physical: the same ids, windows and triangles,
    /// the physical triangles counter-clockwise from outside), simplifies what it can and hands
    /// the result on to `emit` as (parameter, physical) batches. The last batch (its slabs all
    /// done) finishes the mesh.
    pub fn push<E>(
        &mut self,
        param: &Batch<'_>,
        phys: &Batch<'_>,
        emit: &mut dyn FnMut(&Batch<'_>, &Batch<'_>) -> Result<(), E>,
    ) -> Result<(), E> {
        let t = std::time::Instant::now();
        let (end, last) = self.load(param, phys);
        self.collapse_all();
        self.stats.seconds += t.elapsed().as_secs_f64();
        self.emit_and_compact(phys.keep_from, end, last, phys.slabs, emit)
    }

    /// Takes a batch in: its vertices, its triangles and their quadrics. Gives the end of
    /// its ids, and whether it is the last.
    fn load(&mut self, param: &Batch<'_>, phys: &Batch<'_>) -> (u32, bool) {
        let last = phys.slabs.0 >= phys.slabs.1;
        assert_eq!(phys.base, self.in_base, "batches in order");
        let end = phys.base + phys.window.len() as u32;
        let first_local = self.verts.len() as u32;
        self.verts
            .par_extend((phys.first_id..end).into_par_iter().map(|id| {
                let u = param.position(id);
                let mut faces = 0u8;
                for a in 0..3 {
                    if u[a] <= FACE_EPS {
                        faces |= 1 << (2 * a);
                    }
                    if u[a] >= 1.0 - FACE_EPS {
                        faces |= 1 << (2 * a + 1);
                    }
                }
                Vert {
                    input: id,
                    phys: phys.position(id),
                    param: u,
                    q: Quadric::default(),
                    faces,
                    out: NONE,
                    future: !last && id >= phys.keep_from,
                    removed: false,
                    tris: Vec::new(),
                }
            }));
        self.stats.vertices_before += (end - phys.first_id) as usize;
        let carried = &self.carried;
        let local = |id: u32| -> u32 {
            if id < phys.first_id {
                carried[(id - phys.base) as usize]
            } else {
                first_local + (id - phys.first_id)
            }
        };
        // The vertices carried from the last batch (one plane's) may be its last use.
        for id in phys.base..phys.first_id {
            let l = local(id) as usize;
            self.verts[l].future = !last && id >= phys.keep_from;
        }
        // The triangles, their volume terms and plane quadrics on the pool; each vertex then
        // takes its triangles' quadrics and ids in the triangles' order (the same sums, in
        // the same order, as adding them triangle by triangle).
        let t0 = self.tris.len() as u32;
        let verts = &self.verts;
        let terms: Vec<([u32; 3], f64, Option<Quadric>, f64)> = phys
            .triangles
            .par_iter()
            .map(|t| {
                let v = t.map(local);
                let [a, b, c] = v.map(|i| verts[i as usize].phys);
                let n = (b - a).cross(c - a);
                let area2 = n.length();
                let q = (area2 > 0.0).then(|| Quadric::plane(n / area2, a, 0.5 * area2));
                (v, a.dot(b.cross(c)), q, area2)
            })
            .collect();
        let (volume, area2) = terms
            .iter()
            .fold((0.0, 0.0), |(v, a), t| (v + t.1, a + t.3));
        self.area += area2 / 2.0;
        let mut incidence: Vec<(u32, u32)> = terms
            .par_iter()
            .enumerate()
            .flat_map_iter(|(k, t)| t.0.map(|i| (i, t0 + k as u32)))
            .collect();
        incidence.par_sort_unstable();
        self.tris.par_extend(terms.par_iter().map(|t| Tri {
            v: t.0,
            alive: true,
            err: 0.0,
            back: 0.0,
        }));
        let from = incidence.first().map_or(0, |p| p.0 as usize);
        self.verts[from..]
            .par_iter_mut()
            .enumerate()
            .for_each(|(k, vert)| {
                let i = (from + k) as u32;
                let start = incidence.partition_point(|p| p.0 < i);
                for &(_, ti) in incidence[start..].iter().take_while(|p| p.0 == i) {
                    if let Some(q) = &terms[(ti - t0) as usize].2 {
                        vert.q.add(q);
                    }
                    vert.tris.push(ti);
                }
            });
        self.stats.volume_before += volume / 6.0;
        self.stats.triangles_before += phys.triangles.len();
        (end, last)
    }

    /// The vertices sharing a triangle with v, each once (a short list: a linear search
    /// beats sorting).
    fn neighbours(&self, v: u32, out: &mut Vec<u32>) {
        out.clear();
        for &t in &self.verts[v as usize].tris {
            for &x in &self.tris[t as usize].v {
                if x != v && !out.contains(&x) {
                    out.push(x);
                }
            }
        }
    }

    /// Collapses in passes until none is left to make: in rounds on the pool, or one by one
    /// on a pool of one thread (the same collapses).
    fn collapse_all(&mut self) {
        if rayon::current_num_threads() == 1 {
            self.collapse_in_order();
        } else {
            self.collapse_in_rounds();
        }
    }

    /// [`Self::collapse_all`] on the pool.
    fn collapse_in_rounds(&mut self) {
        let n = self.verts.len();
        // The vertices to look at again, marked on the pool; a pass takes them in order of
        // id (the order does not matter: collapses are ordered by cost, then vertex).
        let dirty: Vec<AtomicBool> = self
            .verts
            .par_iter()
            .map(|a| AtomicBool::new(a.free()))
            .collect();
        // Vertices whose every collapse failed on their own triangles (their bounds, turns,
        // faces, volume): tested again only when those triangles change.
        let stuck: Vec<AtomicBool> = (0..n).into_par_iter().map(|_| false.into()).collect();
        let marks = Marks::new(n);
        let mut steered = Vec::new();
        loop {
            let live: Vec<u32> = (0..n as u32)
                .into_par_iter()
                .filter(|&v| {
                    let d = &dirty[v as usize];
                    d.load(Relaxed) && {
                        d.store(false, Relaxed);
                        self.verts[v as usize].free() && !stuck[v as usize].load(Relaxed)
                    }
                })
                .collect();
            if live.is_empty() {
                break;
            }
            // Each vertex's cheapest collapse, gathered in runs in order of vertex: the
            // vertices that found none, and those that did with their plans and fans.
            let this = &*self;
            let runs: Vec<Run> = live
                .par_iter()
                .with_min_len(256)
                .fold(
                    || (Run::default(), Scratch::default()),
                    |(mut run, mut s), &v| {
                        match this.best_collapse(v, &mut s) {
                            Some((c, w)) => {
                                run.found.push((c, v, w, s.plan));
                                // The search left v's neighbours in `s.nb`.
                                run.fans.push(v);
                                run.fans.extend_from_slice(&s.nb);
                                run.lens.push(s.nb.len() as u32 + 1);
                            }
                            None => run.failed.push((v, s.own_failed(), s.steered)),
                        }
                        (run, s)
                    },
                )
                .map(|(run, _)| run)
                .collect();
            runs.par_iter()
                .flat_map_iter(|r| &r.failed)
                .for_each(|&(v, own, _)| stuck[v as usize].store(own, Relaxed));
            steered.extend(
                runs.iter()
                    .flat_map(|r| &r.failed)
                    .filter(|f| f.2)
                    .map(|f| f.0),
            );
            let chosen = Chosen::new(&runs, &marks);
            let found = chosen.found.as_slice();
            self.choose(&chosen, &marks);
            let made: Vec<u32> = (0..found.len() as u32)
                .into_par_iter()
                .filter(|&i| chosen.status[i as usize].load(Relaxed) == MADE)
                .collect();
            // Refused collapses are tried again in the next pass; the fans of the made ones
            // change.
            found.par_iter().zip(&chosen.status).for_each(|(f, st)| {
                marks.cand[f.1 as usize].store(NONE, Relaxed);
                if st.load(Relaxed) != MADE {
                    dirty[f.1 as usize].store(true, Relaxed);
                }
            });
            let touched: Vec<u32> = made
                .par_iter()
                .flat_map_iter(|&i| chosen.fan(i).iter().copied())
                .collect();
            touched.par_iter().for_each(|&x| {
                stuck[x as usize].store(false, Relaxed);
                marks.touched[x as usize].store(NONE, Relaxed);
            });
            // The pass's change of volume, summed in order of rank (as made one by one).
            let mut dv: Vec<(u32, f64)> = made
                .par_iter()
                .map(|&i| (chosen.rank[i as usize], found[i as usize].3.dv))
                .collect();
            dv.par_sort_unstable_by_key(|d| d.0);
            let before = self.drift;
            self.drift += dv.iter().fold(0.0, |s, d| s + d.1);
            if self.turned(before) {
                steered
                    .drain(..)
                    .for_each(|v: u32| dirty[v as usize].store(true, Relaxed));
            }
            let made: Vec<(u32, u32, &Plan)> = made
                .par_iter()
                .map(|&i| {
                    let f = found[i as usize];
                    (f.1, f.2, f.3)
                })
                .collect();
            self.apply_all(&made);
            // What the tests read may have changed up to two steps from a collapse: every
            // vertex of the triangles of the vertices whose triangles changed (a removed
            // vertex has none).
            let (verts, tris) = (&self.verts, &self.tris);
            touched.par_iter().for_each(|&x| {
                for &t in &verts[x as usize].tris {
                    for &y in &tris[t as usize].v {
                        dirty[y as usize].store(true, Relaxed);
                    }
                }
            });
            if made.is_empty() {
                break;
            }
        }
    }

    /// Which of a pass's collapses are made: the same ones as taking them in order of cost
    /// (then vertex) and making each whose vertices no collapse made before it touched (one
    /// that touched only the edge's opposite corners may have left one of them with three
    /// triangles), decided in rounds on the pool. A collapse is decided once every collapse
    /// before it that touches its vertices or opposite corners is: refused when a made one
    /// touched v or w, made otherwise unless an opposite corner has three triangles left. No
    /// collapse is made until all are decided, so the mesh stays as the pass found it. The
    /// collapses are taken in order of vertex, for locality; the verdicts go to `c.status`.
    fn choose(&self, c: &Chosen<'_>, marks: &Marks) {
        let reserve = |pending: &[u32]| {
            pending.par_iter().for_each(|&i| {
                let r = c.rank[i as usize];
                for &x in c.fan(i) {
                    let m = &marks.reserved[x as usize];
                    if m.load(Relaxed) > r {
                        m.fetch_min(r, Relaxed);
                    }
                }
            })
        };
        let mut pending: Vec<u32> = (0..c.found.len() as u32).collect();
        reserve(&pending);
        while !pending.is_empty() {
            let verdicts: Vec<u8> = pending
                .par_iter()
                .map_init(Vec::new, |nb, &i| {
                    let (_, v, w, plan) = c.found[i as usize];
                    let r = c.rank[i as usize];
                    let before = |m: &[AtomicU32], x: u32| m[x as usize].load(Relaxed) < r;
                    let [o0, o1] = plan.opposite;
                    if before(&marks.touched, v) || before(&marks.touched, w) {
                        REFUSED
                    } else if [v, w, o0, o1].iter().any(|&x| before(&marks.reserved, x)) {
                        WAIT
                    } else if plan.opposite.iter().any(|&o| {
                        before(&marks.touched, o) && self.tris_left(o, r, c, marks, nb) <= 3
                    }) {
                        REFUSED
                    } else {
                        MADE
                    }
                })
                .collect();
            // The decided ones free their vertices, and the undecided ones reserve theirs
            // again (a vertex freed may have been theirs too).
            pending.par_iter().zip(&verdicts).for_each(|(&i, &d)| {
                if d == WAIT {
                    return;
                }
                let r = c.rank[i as usize];
                for &x in c.fan(i) {
                    marks.reserved[x as usize].store(NONE, Relaxed);
                    if d == MADE {
                        marks.touched[x as usize].fetch_min(r, Relaxed);
                    }
                }
                c.status[i as usize].store(d, Relaxed);
            });
            pending = pending
                .par_iter()
                .zip(&verdicts)
                .filter(|(_, &d)| d == WAIT)
                .map(|(&i, _)| i)
                .collect();
            reserve(&pending);
        }
    }

    /// How many triangles o has when the collapse of rank `r` comes: those it has, less
    /// those that the collapses made before it deleted, plus those they moved onto o. Every
    /// collapse before r that touches o is decided.
    fn tris_left(&self, o: u32, r: u32, c: &Chosen<'_>, marks: &Marks, nb: &mut Vec<u32>) -> isize {
        // A collapse changes o's triangles only if o is in its fan: its v is a neighbour.
        self.neighbours(o, nb);
        let mut left = self.verts[o as usize].tris.len() as isize;
        for &y in nb.iter() {
            let a = marks.cand[y as usize].load(Relaxed);
            if a == NONE || c.rank[a as usize] >= r || c.status[a as usize].load(Relaxed) != MADE {
                continue;
            }
            let (_, _, w, plan) = c.found[a as usize];
            left -= plan
                .deleted
                .iter()
                .filter(|&&t| self.tris[t as usize].v.contains(&o))
                .count() as isize;
            if w == o {
                left += plan.changed.len as isize;
            }
        }
        left
    }

    /// v's triangles into `fan`, in order, with their fold and largest distance back.
    fn load_fan(&self, v: u32, fan: &mut Fan) {
        let out = &mut fan.tris;
        out.clear();
        out.extend(self.verts[v as usize].tris.iter().map(|&t| {
            let tri = &self.tris[t as usize];
            let tv = tri.v;
            let p = tv.map(|x| self.verts[x as usize].phys);
            let u = tv.map(|x| self.verts[x as usize].param);
            let n0 = (p[1] - p[0]).cross(p[2] - p[0]);
            let m0 = (u[1] - u[0]).cross(u[2] - u[0]);
            FanTri {
                t,
                v: tv,
                p,
                u,
                f: tv.map(|x| self.verts[x as usize].faces),
                at: tv.iter().position(|&x| x == v).expect("v in its triangle"),
                n0,
                m0,
                l0: n0.length(),
                k0: m0.length(),
                vol0: p[0].dot(p[1].cross(p[2])),
                err: tri.err,
                back: tri.back,
            }
        }));
        fan.back = out.iter().fold(0.0, |m: f64, f| m.max(f.back));
        fan.folded = out.iter().enumerate().any(|(i, a)| {
            out[i + 1..]
                .iter()
                .any(|b| a.n0.dot(b.n0) < FOLD_COS * a.l0 * b.l0)
        });
    }

    /// v's collapse, (cost, w), its plan in `s.plan`: of the [`TRIES`] cheapest by quadric
    /// error, the valid one whose changed triangles' largest bound is the least.
    fn best_collapse(&self, v: u32, s: &mut Scratch) -> Option<(u64, u32)> {
        let a = &self.verts[v as usize];
        if !a.free() {
            return None;
        }
        let mut nb = std::mem::take(&mut s.nb);
        let mut costs = std::mem::take(&mut s.costs);
        s.link_failed = false;
        s.steered = false;
        self.neighbours(v, &mut nb);
        costs.clear();
        costs.extend(
            nb.iter()
                .filter(|&&w| a.faces & !self.verts[w as usize].faces == 0)
                .map(|&w| {
                    let b = &self.verts[w as usize];
                    (a.q.eval_sum(&b.q, b.phys).to_bits(), w)
                }),
        );
        costs.sort_unstable();
        // Of the valid ones, the one whose changed triangles' largest bound is the least (the
        // cheaper on a tie): the bounds grow slowest, and more collapses pass later.
        let mut fan = std::mem::take(&mut s.fan);
        self.load_fan(v, &mut fan);
        let mut best: Option<((u64, u32), f64)> = None;
        for &(c, w) in costs.iter().take(TRIES) {
            let under = best.map_or(f64::INFINITY, |b| b.1);
            if self.plan_with(v, w, &nb, &fan, under, s) {
                let e = s.plan.changed.iter().fold(0.0, |m: f64, x| m.max(x.1));
                best = Some(((c, w), e));
                s.best = s.plan;
            }
        }
        if best.is_some() {
            s.plan = s.best;
        }
        s.fan = fan;
        s.nb = nb;
        s.costs = costs;
        best.map(|b| b.0)
    }

    /// Tests the collapse of v onto w, v's neighbours `nv` given; when it passes, `s.plan`
    /// holds it. The cheap tests come first, the link condition (w's neighbours) last. It
    /// fails as well when a changed triangle's bound would reach `under` (a collapse with
    /// smaller bounds is known).
    fn plan_with(
        &self,
        v: u32,
        w: u32,
        nv: &[u32],
        fan: &Fan,
        under: f64,
        s: &mut Scratch,
    ) -> bool {
        let Scratch {
            nw,
            plan,
            link_failed,
            steered,
            ..
        } = s;
        let vi = v as usize;
        // The edge's two triangles and their third corners.
        let mut deleted = [NONE; 2];
        let mut opposite = [NONE; 2];
        let mut k = 0;
        for ft in &fan.tris {
            let (t, tv) = (ft.t, ft.v);
            if tv.contains(&w) {
                if k == 2 {
                    return false;
                }
                deleted[k] = t;
                opposite[k] = tv.into_iter().find(|&x| x != v && x != w).unwrap_or(NONE);
                k += 1;
            }
        }
        if k != 2 || opposite[0] == opposite[1] || opposite.contains(&NONE) {
            return false;
        }
        let (pv, pw, uw, fw) = {
            let (x, y) = (&self.verts[vi], &self.verts[w as usize]);
            (x.phys, y.phys, y.param, y.faces)
        };
        plan.changed.clear();
        plan.deleted = deleted;
        plan.opposite = opposite;
        // The volume the collapse sweeps (six times), and the fan's area (twice).
        let (mut swept, mut area) = (0.0, 0.0);
        for ft in &fan.tris {
            let t = ft.t;
            if deleted.contains(&t) {
                swept -= ft.vol0;
                area += ft.l0;
                continue;
            }
            let FanTri {
                p,
                u,
                f,
                at,
                n0,
                m0,
                l0,
                k0,
                ..
            } = *ft;
            let (mut p1, mut u1, mut f1) = (p, u, f);
            p1[at] = pw;
            u1[at] = uw;
            f1[at] = fw;
            let n1 = (p1[1] - p1[0]).cross(p1[2] - p1[0]);
            let m1 = (u1[1] - u1[0]).cross(u1[2] - u1[0]);
            let (l1, k1) = (n1.length(), m1.length());
            swept += p1[0].dot(p1[1].cross(p1[2])) - ft.vol0;
            area += l0;
            if l1 <= MIN_AREA_SHARE * l0
                || k1 <= MIN_AREA_SHARE * k0
                || n0.dot(n1) < MIN_NORMAL_COS * l0 * l1
                || m0.dot(m1) <= 0.0
                || (f[0] & f[1] & f[2]) != (f1[0] & f1[1] & f1[2])
            {
                return false;
            }
            // Every point of the old triangle is within v's distance of the new one.
            let err = ft.err + point_triangle_distance(pv, &p1);
            if err > self.tol {
                return false;
            }
            if err >= under {
                // Valid or not, no better than one found.
                return false;
            }
            if !plan.changed.push((t, err)) {
                return false;
            }
        }
        let dv = swept / 6.0;
        if dv.abs() > VOLUME_SHARE * self.tol * area / 2.0 {
            return false;
        }
        if self.steers(self.drift, dv) && dv.abs() > STEER_SHARE * self.tol * area / 2.0 {
            // Not for good: tried again when the drift turns.
            *steered = true;
            return false;
        }
        plan.dv = dv;
        // Link condition, and no tetrahedron flattened.
        self.neighbours(w, nw);
        let mut common = 0;
        let wf = self.verts[w as usize].frozen();
        for &x in nv.iter() {
            if x == w {
                continue;
            }
            if nw.contains(&x) {
                if !opposite.contains(&x) {
                    *link_failed = true;
                    return false;
                }
                common += 1;
            } else if wf && self.verts[x as usize].frozen() {
                // A new edge between two fixed vertices may already exist outside the batch.
                *link_failed = true;
                return false;
            }
        }
        if common != 2
            || opposite
                .iter()
                .any(|&x| self.verts[x as usize].tris.len() <= 3)
        {
            *link_failed = true;
            return false;
        }
        // A deleted triangle (v, w, a) goes into the changed triangle that shares a with v,
        // which holds w and a: within v's distance of it.
        for (&t, &a) in deleted.iter().zip(&opposite) {
            let e = self.tris[t as usize].err;
            let Some(c) = plan
                .changed
                .iter_mut()
                .find(|(c, _)| self.tris[*c as usize].v.contains(&a))
            else {
                return false;
            };
            let tv = self.tris[c.0 as usize].v;
            let p1 = tv.map(|x| {
                if x == v {
                    pw
                } else {
                    self.verts[x as usize].phys
                }
            });
            let err = e + point_triangle_distance(pv, &p1);
            if err > self.tol {
                return false;
            }
            if err >= under {
                return false;
            }
            c.1 = c.1.max(err);
        }
        self.plan_back(pw, fan, &mut s.plan)
    }

    /// The changed triangles' distances back to the unsimplified surface, into the plan; false
    /// when one passes [`BACK_SHARE`] of the tolerance. On a flat fan the new triangles cover
    /// what the old ones did (none turns far or flips) and take the fan's largest. On a folded
    /// one each new triangle's [`BACK_SAMPLES`] are taken to the nearest old triangle (its own
    /// distance back added): where a collapse moved a rim or a crease along the surface, the
    /// new edge stands out past the old one's end.
    fn plan_back(&self, pw: DVec3, fan: &Fan, plan: &mut Plan) -> bool {
        let Changed { len, back, .. } = &mut plan.changed;
        let back = &mut back[..*len as usize];
        if !fan.folded {
            back.fill(fan.back);
            return true;
        }
        // The changed triangles are the fan's but the deleted ones, in the fan's order.
        let changed = fan.tris.iter().filter(|f| !plan.deleted.contains(&f.t));
        debug_assert_eq!(changed.clone().count(), back.len());
        for (ft, back) in changed.zip(back.iter_mut()) {
            let t = ft.t;
            let mut p1 = ft.p;
            p1[ft.at] = pw;
            let [a, b, c] = p1;
            // The largest over the samples of the nearest over the old triangles, the
            // triangle's own old one first: a sample that comes within the largest so far of
            // one old triangle cannot raise it, and the others are not looked at.
            let mut far: f64 = 0.0;
            for &[i, j, k] in &BACK_SAMPLES {
                let q = (a * i + b * j + c * k) * 0.25;
                let mut near = ft.back + point_triangle_distance(q, &ft.p);
                for f in fan.tris.iter().filter(|f| f.t != t) {
                    if near <= far {
                        break;
                    }
                    // The distance to the triangle's plane is at most the distance to it
                    // (a hair less, for the rounding): farther than the nearest so far, it
                    // cannot be nearer. (No plane for a triangle without area.)
                    let plane = if f.l0 > 0.0 {
                        f.n0.dot(q - f.p[0]).abs() / f.l0 * (1.0 - 1e-9)
                    } else {
                        0.0
                    };
                    if f.back + plane < near {
                        near = near.min(f.back + point_triangle_distance(q, &f.p));
                    }
                }
                far = far.max(near);
            }
            if far > BACK_SHARE * self.tol {
                return false;
            }
            *back = far;
        }
        true
    }

    /// Whether, the collapses so far having changed the volume by `drift`, a collapse
    /// changing it by `dv` is held to [`STEER_SHARE`].
    fn steers(&self, drift: f64, dv: f64) -> bool {
        dv * drift > 0.0 && drift.abs() > DRIFT_SHARE * self.tol * self.area
    }

    /// Whether the collapses held to [`STEER_SHARE`] at a drift of `before` no longer are.
    fn turned(&self, before: f64) -> bool {
        !self.steers(self.drift, before)
    }

    /// [`Self::collapse_all`] on one thread: in order of cost, one by one, each collapse made
    /// when no collapse of the pass touched its vertices (planned again when one touched the
    /// edge's opposite corners). The rounds give the same collapses; this is the reference
    /// they are tested against, and it does less work.
    fn collapse_in_order(&mut self) {
        let n = self.verts.len();
        let mut dirty: Vec<bool> = self.verts.iter().map(|a| a.free()).collect();
        let mut stuck = vec![false; n];
        let mut s = Scratch::default();
        let mut nv = Vec::new();
        let mut fan = Fan::default();
        let mut steered = Vec::new();
        loop {
            let live: Vec<u32> = (0..n as u32)
                .filter(|&v| std::mem::take(&mut dirty[v as usize]))
                .filter(|&v| self.verts[v as usize].free() && !stuck[v as usize])
                .collect();
            if live.is_empty() {
                break;
            }
            let mut order = Vec::new();
            for &v in &live {
                match self.best_collapse(v, &mut s) {
                    Some((c, w)) => order.push((c, v, w, s.plan)),
                    None => {
                        stuck[v as usize] = s.own_failed();
                        if s.steered {
                            steered.push(v);
                        }
                    }
                }
            }
            order.sort_unstable_by_key(|o| (o.0, o.1));
            let mut touched = vec![false; n];
            let mut applied = 0;
            let mut dv = 0.0;
            for (_, v, w, mut plan) in order {
                if touched[v as usize] || touched[w as usize] {
                    dirty[v as usize] = true;
                    continue;
                }
                self.neighbours(v, &mut nv);
                if plan.opposite.iter().any(|&x| touched[x as usize]) {
                    self.load_fan(v, &mut fan);
                    if !self.plan_with(v, w, &nv, &fan, f64::INFINITY, &mut s) {
                        dirty[v as usize] = true;
                        continue;
                    }
                    plan = s.plan;
                }
                for &x in nv.iter().chain([v].iter()) {
                    stuck[x as usize] = false;
                    touched[x as usize] = true;
                }
                self.apply_one(v, w, &plan);
                dv += plan.dv;
                applied += 1;
            }
            let before = self.drift;
            self.drift += dv;
            if self.turned(before) {
                steered
                    .drain(..)
                    .for_each(|v: u32| dirty[v as usize] = true);
            }
            for x in 0..n {
                if touched[x] {
                    for &t in &self.verts[x].tris {
                        for &y in &self.tris[t as usize].v {
                            dirty[y as usize] = true;
                        }
                    }
                }
            }
            if applied == 0 {
                break;
            }
        }
    }

    /// Makes one collapse.
    fn apply_one(&mut self, v: u32, w: u32, plan: &Plan) {
        self.verts[v as usize].tris.clear();
        for &t in &plan.deleted {
            self.tris[t as usize].alive = false;
            for x in self.tris[t as usize].v {
                if x != v {
                    self.verts[x as usize].tris.retain(|&s| s != t);
                }
            }
        }
        for (k, &(t, err)) in plan.changed.iter().enumerate() {
            let tri = &mut self.tris[t as usize];
            for x in tri.v.iter_mut() {
                if *x == v {
                    *x = w;
                }
            }
            tri.err = err;
            tri.back = plan.changed.back[k];
            self.verts[w as usize].tris.push(t);
        }
        let qv = self.verts[v as usize].q;
        self.verts[w as usize].q.add(&qv);
        self.verts[v as usize].removed = true;
    }

    /// Makes a pass's collapses, on the pool. No two of them change the same triangle, remove
    /// or move onto the same vertex, so each triangle and each vertex is changed by one task
    /// (its chunk's); only the lists of the edges' corners lose triangles of several, and
    /// those are filtered after every triangle is marked. The result is the same as making
    /// them one by one in order.
    fn apply_all(&mut self, made: &[(u32, u32, &Plan)]) {
        const DEAD: u32 = 1 << 31;
        // The triangles' changes: deleted, or v moved onto w with a new bound.
        let mut tri_ops: Vec<(u32, u32)> = made
            .par_iter()
            .enumerate()
            .flat_map_iter(|(m, (_, _, p))| {
                let m = m as u32;
                let deleted = p.deleted.iter().map(move |&t| (t, m | DEAD));
                deleted.chain(p.changed.iter().map(move |&(t, _)| (t, m)))
            })
            .collect();
        tri_ops.par_sort_unstable();
        assert!(
            tri_ops.par_windows(2).all(|p| p[0].0 != p[1].0),
            "two collapses of a pass change one triangle"
        );
        by_chunk(
            &mut self.tris,
            &tri_ops,
            |o| o.0,
            |tri, &(t, m)| {
                if m & DEAD != 0 {
                    tri.alive = false;
                    return;
                }
                let (v, w, p) = &made[m as usize];
                for x in tri.v.iter_mut() {
                    if *x == *v {
                        *x = *w;
                    }
                }
                if let Some(k) = p.changed.iter().position(|c| c.0 == t) {
                    tri.err = p.changed.items[k].1;
                    tri.back = p.changed.back[k];
                }
            },
        );
        // The vertices' changes, in this order for a vertex: removed (0) or taking the
        // changed triangles and the quadric of v (1), then losing the deleted triangles (2).
        let qs: Vec<Quadric> = made
            .par_iter()
            .map(|m| self.verts[m.0 as usize].q)
            .collect();
        let tris = &self.tris;
        let mut vert_ops: Vec<(u32, u8, u32)> = made
            .par_iter()
            .enumerate()
            .flat_map_iter(|(m, &(v, w, p))| {
                let m = m as u32;
                let corners = p
                    .deleted
                    .into_iter()
                    .flat_map(move |t| tris[t as usize].v)
                    .filter(move |&x| x != v)
                    .map(move |x| (x, 2, m));
                [(v, 0, m), (w, 1, m)].into_iter().chain(corners)
            })
            .collect();
        vert_ops.par_sort_unstable();
        vert_ops.dedup();
        assert!(
            vert_ops
                .par_windows(2)
                .all(|p| p[0].0 != p[1].0 || p[1].1 == 2),
            "two collapses of a pass remove or move onto one vertex"
        );
        by_chunk(
            &mut self.verts,
            &vert_ops,
            |o| o.0,
            |vert, &(_, op, m)| match op {
                0 => {
                    vert.tris = Vec::new();
                    vert.removed = true;
                }
                1 => {
                    vert.q.add(&qs[m as usize]);
                    let changed = made[m as usize].2.changed;
                    vert.tris.extend(changed.iter().map(|c| c.0));
                }
                _ => vert.tris.retain(|&t| tris[t as usize].alive),
            },
        );
    }

    /// Hands on every triangle that uses no vertex later batches use, and keeps the rest
    /// (with the vertices they and later batches use) for the next batch. On the pool: the
    /// same ids and order as handing the triangles on one by one.
    fn emit_and_compact<E>(
        &mut self,
        keep_from: u32,
        end: u32,
        last: bool,
        slabs: (usize, usize),
        emit: &mut dyn FnMut(&Batch<'_>, &Batch<'_>) -> Result<(), E>,
    ) -> Result<(), E> {
        let t0 = std::time::Instant::now();
        let n = self.verts.len();
        let (verts, tris) = (&self.verts, &self.tris);
        let held: Vec<AtomicBool> = (0..n).into_par_iter().map(|_| false.into()).collect();
        let out_tris: Vec<u32> = (0..tris.len() as u32)
            .into_par_iter()
            .filter(|&i| {
                let t = &tris[i as usize];
                if !t.alive {
                    return false;
                }
                if t.v.iter().any(|&x| verts[x as usize].future) {
                    for &x in &t.v {
                        held[x as usize].store(true, Relaxed);
                    }
                    return false;
                }
                true
            })
            .collect();
        let held: Vec<bool> = held.into_par_iter().map(AtomicBool::into_inner).collect();
        let (deviation, back) = out_tris
            .par_iter()
            .map(|&t| (tris[t as usize].err, tris[t as usize].back))
            .reduce(|| (0.0, 0.0), |a, b| (a.0.max(b.0), a.1.max(b.1)));
        self.stats.max_deviation = self.stats.max_deviation.max(deviation);
        self.stats.max_deviation_back = self.stats.max_deviation_back.max(back);
        // New ids for the vertices not handed on yet, in order of their first corner among
        // the triangles handed on: those no held triangle uses first, the others last.
        let first: Vec<AtomicU32> = (0..n).into_par_iter().map(|_| NONE.into()).collect();
        out_tris.par_iter().enumerate().for_each(|(k, &t)| {
            for (j, &x) in tris[t as usize].v.iter().enumerate() {
                if verts[x as usize].out == NONE {
                    first[x as usize].fetch_min(3 * k as u32 + j as u32, Relaxed);
                }
            }
        });
        let mut seen: Vec<(u32, u32)> = first
            .par_iter()
            .enumerate()
            .filter_map(|(x, f)| {
                let f = f.load(Relaxed);
                (f != NONE).then_some((f, x as u32))
            })
            .collect();
        seen.par_sort_unstable();
        let (inner, rim): (Vec<u32>, Vec<u32>) = seen
            .par_iter()
            .map(|s| s.1)
            .partition(|&x| !held[x as usize]);
        let first_new = self.next_out;
        let order = || inner.par_iter().chain(rim.par_iter());
        // The same array, now each vertex's new id.
        let new_ids: Vec<AtomicU32> = first;
        new_ids.par_iter().for_each(|f| f.store(NONE, Relaxed));
        order()
            .enumerate()
            .for_each(|(k, &x)| new_ids[x as usize].store(first_new + k as u32, Relaxed));
        self.out_phys
            .par_extend(order().map(|&x| verts[x as usize].phys));
        self.out_param
            .par_extend(order().map(|&x| verts[x as usize].param));
        self.next_out += (inner.len() + rim.len()) as u32;
        self.verts.par_iter_mut().zip(&new_ids).for_each(|(v, id)| {
            let id = id.load(Relaxed);
            if id != NONE {
                v.out = id;
            }
        });
        let (verts, tris) = (&self.verts, &self.tris);
        let keep_out = verts
            .par_iter()
            .zip(&held)
            .filter(|(v, &h)| h && v.out != NONE && !v.removed)
            .map(|(v, _)| v.out)
            .min()
            .unwrap_or(self.next_out);
        let phys_tris: Vec<[u32; 3]> = out_tris
            .par_iter()
            .map(|&t| tris[t as usize].v.map(|x| verts[x as usize].out))
            .collect();
        let param_tris: Vec<[u32; 3]> = if self.param_reversed {
            phys_tris.par_iter().map(|t| [t[0], t[2], t[1]]).collect()
        } else {
            phys_tris.clone()
        };
        self.stats.triangles_after += phys_tris.len();
        self.stats.vertices_after = self.next_out as usize;
        let make = |window, triangles| Batch {
            base: self.out_base,
            window,
            first_id: first_new,
            triangles,
            keep_from: keep_out,
            slabs,
            slab_ends: &[],
        };
        let (pb, mb) = (
            make(&self.out_param[..], &param_tris[..]),
            make(&self.out_phys[..], &phys_tris[..]),
        );
        self.stats.seconds += t0.elapsed().as_secs_f64();
        emit(&pb, &mb)?;
        let t0 = std::time::Instant::now();
        let handed = (keep_out - self.out_base) as usize;
        self.out_phys.drain(..handed);
        self.out_param.drain(..handed);
        self.out_base = keep_out;
        // Keep the held triangles and the vertices they or later batches use, in order.
        let kept: Vec<u32> = (0..n as u32)
            .into_par_iter()
            .filter(|&i| {
                let v = &self.verts[i as usize];
                !v.removed && (v.future || held[i as usize])
            })
            .collect();
        let map: Vec<AtomicU32> = new_ids;
        map.par_iter().for_each(|m| m.store(NONE, Relaxed));
        kept.par_iter()
            .enumerate()
            .for_each(|(k, &i)| map[i as usize].store(k as u32, Relaxed));
        let map: Vec<u32> = map.into_par_iter().map(AtomicU32::into_inner).collect();
        let old = std::mem::take(&mut self.verts);
        let mut verts: Vec<Vert> = kept
            .par_iter()
            .map(|&i| {
                let v = &old[i as usize];
                Vert {
                    tris: Vec::new(),
                    ..*v
                }
            })
            .collect();
        drop(old);
        let old = std::mem::take(&mut self.tris);
        let tris: Vec<Tri> = old
            .par_iter()
            .filter(|t| {
                let kept =
                    |x: u32| map[x as usize] != NONE && verts[map[x as usize] as usize].future;
                t.alive && t.v.iter().any(|&x| kept(x))
            })
            .map(|t| Tri {
                v: t.v.map(|x| map[x as usize]),
                ..*t
            })
            .collect();
        // Each vertex's triangles in order, as adding them one by one.
        let mut incidence: Vec<(u32, u32)> = tris
            .par_iter()
            .enumerate()
            .flat_map_iter(|(k, t)| t.v.map(|x| (x, k as u32)))
            .collect();
        incidence.par_sort_unstable();
        verts.par_iter_mut().enumerate().for_each(|(i, v)| {
            let i = i as u32;
            let start = incidence.partition_point(|p| p.0 < i);
            v.tris.extend(
                incidence[start..]
                    .iter()
                    .take_while(|p| p.0 == i)
                    .map(|p| p.1),
            );
        });
        self.verts = verts;
        self.tris = tris;
        let carried: Vec<AtomicU32> = (keep_from..end)
            .into_par_iter()
            .map(|_| NONE.into())
            .collect();
        if !last {
            self.verts.par_iter().enumerate().for_each(|(i, v)| {
                if v.input >= keep_from && v.future {
                    carried[(v.input - keep_from) as usize].store(i as u32, Relaxed);
                }
            });
            self.in_base = keep_from;
        }
        self.carried = carried.into_par_iter().map(AtomicU32::into_inner).collect();
        self.stats.seconds += t0.elapsed().as_secs_f64();
        Ok(())
    }
}

/// The distance from `p` to the triangle `t` (closest point by regions, as in Ericson's
/// Real-Time Collision Detection, 5.1.5).
pub(crate) fn point_triangle_distance(p: DVec3, t: &[DVec3; 3]) -> f64 {
    let [a, b, c] = *t;
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return ap.length();
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return bp.length();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let s = d1 / (d1 - d3);
        return (ap - s * ab).length();
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return cp.length();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let s = d2 / (d2 - d6);
        return (ap - s * ac).length();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let s = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (bp - s * (c - b)).length();
    }
    let denom = va + vb + vc;
    if denom.abs() < f64::MIN_POSITIVE {
        // A degenerate triangle: the nearest of its edges.
        return [(a, b), (b, c), (c, a)]
            .iter()
            .map(|&(s, e)| {
                let d = e - s;
                let l = d.length_squared();
                let h = if l > 0.0 {
                    ((p - s).dot(d) / l).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (p - s - h * d).length()
            })
            .fold(f64::INFINITY, f64::min);
    }
    let (v, w) = (vb / denom, vc / denom);
    (p - (a + ab * v + ac * w)).length()
}

/// Simplifies a whole mesh (parameter and physical, the same vertices; `param_reversed` as in
/// [`Simplifier::new`]) as one batch.
pub fn simplify_mesh(
    param: &super::Mesh,
    phys: &super::Mesh,
    tolerance: f64,
    param_reversed: bool,
) -> (super::Mesh, super::Mesh, SimplifyStats) {
    let mut s = Simplifier::new(tolerance, param_reversed);
    fn batch<'a>(positions: &'a [DVec3], triangles: &'a [[u32; 3]]) -> Batch<'a> {
        Batch {
            base: 0,
            window: positions,
            first_id: 0,
            triangles,
            keep_from: positions.len() as u32,
            slabs: (1, 1),
            slab_ends: &[],
        }
    }
    let (mut p, mut m) = (super::Mesh::default(), super::Mesh::default());
    s.push(
        &batch(&param.positions, &param.triangles),
        &batch(&phys.positions, &phys.triangles),
        &mut |a: &Batch<'_>, b: &Batch<'_>| -> Result<(), ()> {
            p.push_batch(a);
            m.push_batch(b);
            Ok(())
        },
    )
    .expect("collecting cannot fail");
    (p, m, s.stats())
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::extract::{extract, extract_batches, ExtractBuffer, FnField};
    use crate::mesh::{CheckStream, Mesh};

    /// A gyroid-like solid in the cube, and the cube mapped onto a bent box (x stretched,
    /// y bent by a parabola): not a similarity, so physical and parameter normals differ.
    fn field(u: f64, v: f64, w: f64) -> f64 {
        let t = std::f64::consts::TAU * 2.0;
        (t * u).sin() * (t * v).cos()
            + (t * v).sin() * (t * w).cos()
            + (t * w).sin() * (t * u).cos()
            - 0.3
    }

    fn map(p: DVec3) -> DVec3 {
        DVec3::new(
            20.0 * p.x,
            10.0 * p.y + 2.0 * (p.x - 0.5).powi(2),
            10.0 * p.z,
        )
    }

    type State = (
        Vec<([u32; 3], bool, u64, u64)>,
        Vec<(bool, Vec<u32>, Vec<u64>)>,
        u64,
    );

    impl Simplifier {
        /// Everything the collapses change, bit for bit: per triangle its corners, whether
        /// alive, its bounds both ways; per vertex whether removed, its triangles, its
        /// quadric; the drift of the volume.
        fn state(&self) -> State {
            let tris = self
                .tris
                .iter()
                .map(|t| (t.v, t.alive, t.err.to_bits(), t.back.to_bits()));
            let verts = self.verts.iter().map(|v| {
                let q = v.q.0.iter().map(|x| x.to_bits()).collect();
                (v.removed, v.tris.clone(), q)
            });
            (tris.collect(), verts.collect(), self.drift.to_bits())
        }
    }

    /// The solid's batches, each with its physical batch (the map, mirrored when asked: a
    /// left-handed map, whose triangles are reversed in the part), handed to `f`; how many.
    fn each_batch(
        n: usize,
        mirrored: bool,
        f: &mut dyn FnMut(&Batch<'_>, &Batch<'_>) -> Result<(), crate::extract::ExtractError>,
    ) -> usize {
        let cells = [n; 3];
        let mut batches = 0;
        let (mut window, mut flipped) = (Vec::new(), Vec::new());
        extract_batches(
            &FnField { cells, f: field },
            cells,
            &[(1.0, 0.0)],
            &mut |b: Batch<'_>| -> Result<(), crate::extract::ExtractError> {
                batches += 1;
                let z = if mirrored { -1.0 } else { 1.0 };
                window.clear();
                window.extend(b.window.iter().map(|&x| map(x) * DVec3::new(1.0, 1.0, z)));
                flipped.clear();
                flipped.extend(b.triangles.iter().map(|t| match mirrored {
                    true => [t[0], t[2], t[1]],
                    false => *t,
                }));
                f(&b, &b.with(&window, &flipped))
            },
        )
        .unwrap();
        batches
    }

    #[test]
    fn rounds_choose_and_make_the_collapses_made_in_order() {
        // Batches, whose seams hold vertices that stay (where a collapse made before may leave
        // an opposite corner with three triangles); coarse and fine grids, tight and loose
        // tolerances; a mirrored map, for the parameter winding. Each batch starts with the
        // volume drifted past the budget, one way then the other, so that collapses are steered
        // and tried again when the drift turns.
        for (n, tol, mirrored) in [(24, 0.2, false), (40, 0.125, true), (40, 0.5, false)] {
            let mut s = Simplifier::new(tol, mirrored);
            let mut batch = 0;
            let batches = each_batch(n, mirrored, &mut |b, mb| {
                batch += 1;
                let (end, last) = s.load(b, mb);
                let mut free = s.clone();
                free.drift = 0.0;
                free.collapse_in_order();
                let sign = if batch % 2 == 0 { 1.0 } else { -1.0 };
                s.drift = sign * 1.5 * DRIFT_SHARE * tol * s.area;
                let loaded = s.state();
                let mut reference = s.clone();
                reference.collapse_in_order();
                let want = reference.state();
                assert_ne!(want, loaded);
                assert_ne!(want.0, free.state().0, "steering changed nothing");
                for threads in [1, 2, 3, 7] {
                    let mut t = s.clone();
                    crate::on_threads(threads, || t.collapse_in_rounds());
                    assert!(
                        t.state() == want,
                        "grid {n}, batch {batch}, {threads} threads"
                    );
                }
                s = reference;
                s.emit_and_compact(mb.keep_from, end, last, mb.slabs, &mut |_, _| Ok(()))
            });
            assert!(batches > 2, "{batches}");
            let st = s.stats();
            assert!(st.triangles_after < st.triangles_before / 2, "{st:?}");
        }
    }

    fn solid(n: usize) -> (Mesh, Mesh) {
        let cells = [n; 3];
        let mut out = ExtractBuffer::default();
        extract(
            &FnField { cells, f: field },
            cells,
            &[(1.0, 0.0)],
            &|_, _| {},
            &mut out,
        )
        .unwrap();
        let param = Mesh::from(out);
        let phys = Mesh {
            positions: param.positions.iter().map(|&p| map(p)).collect(),
            triangles: param.triangles.clone(),
        };
        (param, phys)
    }

    /// The largest distance from a vertex of `from` to the surface of `to`, by brute force.
    fn deviation(from: &Mesh, to: &Mesh) -> f64 {
        use rayon::prelude::*;
        let tris: Vec<[DVec3; 3]> = to
            .triangles
            .iter()
            .map(|t| t.map(|i| to.positions[i as usize]))
            .collect();
        from.positions
            .par_iter()
            .map(|&p| {
                tris.iter()
                    .map(|t| point_triangle_distance(p, t))
                    .fold(f64::INFINITY, f64::min)
            })
            .reduce(|| 0.0, f64::max)
    }

    #[test]
    fn whole_mesh_stays_closed_within_tolerance() {
        // 20 grid cells per unit cell, the default.
        let n = 40;
        let (param, phys) = solid(n);
        let h = 10.0 / n as f64;
        let tol = 0.5 * h;
        let (sp, sm, stats) = simplify_mesh(&param, &phys, tol, false);
        let before = phys.check();
        let after = sm.check();
        assert!(after.ok, "{after:?}");
        assert!(sp.check().ok, "{:?}", sp.check());
        assert_eq!(after.components, before.components);
        assert_eq!(after.euler_characteristic, before.euler_characteristic);
        assert_eq!(stats.triangles_before, phys.triangles.len());
        assert_eq!(stats.triangles_after, sm.triangles.len());
        let ratio = sm.triangles.len() as f64 / phys.triangles.len() as f64;
        let dv = (after.volume - before.volume).abs() / before.volume;
        eprintln!("{stats:?} ratio {ratio} dv {dv}");
        assert!(ratio < 0.4, "{ratio}");
        assert!(dv < 3e-3, "{dv}");
        assert!((stats.volume_before - before.volume).abs() < 1e-9 * before.volume);
        // The bound it reports holds, measured independently; and every vertex it kept is
        // one of the mesh's.
        let d = deviation(&phys, &sm);
        assert!(
            d <= stats.max_deviation + 1e-12,
            "{d} > {}",
            stats.max_deviation
        );
        assert!(stats.max_deviation <= tol);
        let mut keys: Vec<[u64; 3]> = phys
            .positions
            .iter()
            .map(|&p| crate::mesh::position_key(p))
            .collect();
        keys.sort_unstable();
        for &p in &sm.positions {
            assert!(keys.binary_search(&crate::mesh::position_key(p)).is_ok());
        }
        // Vertices on the cube's faces keep their caps: the parameter mesh's cap area on
        // each face (triangles with three corners on it) is the unsimplified one's.
        for a in 0..3 {
            for side in [0.0, 1.0] {
                let cap = |m: &Mesh| -> f64 {
                    m.triangles
                        .iter()
                        .map(|t| t.map(|i| m.positions[i as usize]))
                        .filter(|c| c.iter().all(|p| p[a] == side))
                        .map(|[p, q, r]| 0.5 * (q - p).cross(r - p).length())
                        .sum()
                };
                let (c0, c1) = (cap(&param), cap(&sp));
                assert!(
                    (c0 - c1).abs() < 0.02 * c0.max(1e-3),
                    "face {a} {side}: {c0} {c1}"
                );
            }
        }
    }

    #[test]
    fn batches_combine_with_streaming() {
        let n = 40;
        let tol = 0.5 * 10.0 / n as f64;
        let mut s = Simplifier::new(tol, true);
        let mut check = CheckStream::new(100.0);
        let (mut p, mut m) = (Mesh::default(), Mesh::default());
        let batches = each_batch(n, true, &mut |b, mb| {
            s.push(b, mb, &mut |pb: &Batch<'_>, qb: &Batch<'_>| {
                check.push(qb);
                p.push_batch(pb);
                m.push_batch(qb);
                Ok(())
            })
        });
        assert!(batches > 2, "{batches}");
        let whole = m.check();
        assert!(whole.ok, "{whole:?}");
        assert_eq!(check.finish(), whole);
        // The parameter mesh keeps the cube's winding; the physical one is reversed.
        let pc = p.check();
        assert!(pc.ok && pc.volume > 0.0, "{pc:?}");
        let stats = s.stats();
        let ratio = stats.triangles_after as f64 / stats.triangles_before as f64;
        assert!(ratio < 0.4, "{ratio}");
        assert_eq!(stats.vertices_after, m.positions.len());
        let dv = (whole.volume - stats.volume_before).abs() / stats.volume_before.abs();
        eprintln!("{stats:?} ratio {ratio} dv {dv}");
        assert!(dv < 3e-3, "{dv} {} {}", whole.volume, stats.volume_before);
    }
}
