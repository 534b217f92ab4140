//! A TBSS whose boundary follows a closed genus-0 mesh (the conformal route):
//!
//! 1. the mesh is mapped onto the unit sphere: central projection from its area centroid,
//!    Tutte relaxation on the sphere (recentred every step), then rounds of area balancing
//!    (each vertex's pull on its neighbours scaled by its share of the sphere over its share of
//!    the mesh), keeping the state with the fewest flipped triangles, then the most even;
//! 2. the sphere onto the cube's boundary by the equi-angular cube map ([`cube_to_sphere`]);
//! 3. the inside is filled by the harmonic map (the direct Laplace solve of [`crate::tdf`]'s
//!    filling, per coordinate), and the grid untangled where it folds ([`super::untangle`]);
//! 4. a trivariate B-spline is fitted to the grid with the existing LSPIA (conjugate
//!    gradients).
//!
//! What it handles: shapes whose spherical map is one-to-one, in practice star-shaped parts and
//! moderately concave ones (the relaxation untangles some of the projection's folds). Deep
//! concavities, long thin branches and bent tubes (a bunny's ears) leave triangles flipped on
//! the sphere, and there the boundary does not follow the mesh: the report counts them and
//! measures the distance both ways. The cube's edges map onto a smooth surface, so det J
//! vanishes along them and the spline's det J changes sign in a thin layer there; the folded
//! fraction is reported, never hidden, and `--strict` refuses it. Only closed genus-0 surfaces
//! (one component, Euler characteristic 2) are taken.

use glam::DVec3;
use rayon::prelude::*;

use super::untangle::UntangleReport;
use super::{Part, PartError};
use crate::bspline::{lspia_cg, BSplineVolume, FitOptions, GridData, KnotVector};
use crate::tbss::{JacobianReport, Tbss};

/// How to fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitSettings {
    /// Grid vertices per axis of the volumetric map that is fitted.
    pub grid: usize,
    /// Control points per axis (cubic).
    pub control: usize,
    /// Tutte relaxation steps on the sphere, per balancing round.
    pub sphere_steps: usize,
    /// Rounds of area balancing on the sphere after the first relaxation (0: plain Tutte).
    pub balance_rounds: usize,
    /// Untangle the harmonic map's grid before the fit ([`super::untangle`]).
    pub untangle: bool,
    /// Samples per axis of each face for the boundary error, and of the cube for det J.
    pub samples: usize,
}

impl Default for FitSettings {
    fn default() -> Self {
        FitSettings {
            grid: 33,
            control: 14,
            sphere_steps: 400,
            balance_rounds: 3,
            untangle: true,
            samples: 41,
        }
    }
}

/// What the fit gives, with its errors.
#[derive(Debug, Clone)]
pub struct FitResult {
    /// The solid.
    pub tbss: Tbss,
    /// The fraction of the mesh's triangles left flipped on the sphere (0 for a one-to-one
    /// boundary map).
    pub sphere_flipped: f64,
    /// How unevenly the sphere map spreads the mesh: the 95th over the 5th percentile of its
    /// linear scale, over the mesh's area (1 for a map that gives every part of the mesh its
    /// share of the sphere).
    pub sphere_spread: f64,
    /// How unevenly the TBSS sizes its cells: the 95th over the 5th percentile of the cube
    /// root of det J, sampled at the centres of a 20^3 grid (1 for an affine map).
    pub cell_spread: f64,
    /// How far from cubes the cells are: the median, over the same points, of J's condition
    /// number (largest over smallest singular value; 1 for a map that only scales).
    pub cell_aspect: f64,
    /// Largest and mean distance (mesh units) from the TBSS's boundary samples to the mesh.
    pub boundary_max: f64,
    /// The mean.
    pub boundary_mean: f64,
    /// Largest and mean distance from the mesh's vertices to the TBSS's boundary (its six
    /// faces sampled as grids of triangles): the error the other way.
    pub mesh_max: f64,
    /// The mean.
    pub mesh_mean: f64,
    /// The mesh's bounding-box diagonal, that the errors are relative to.
    pub size: f64,
    /// The LSPIA fit's residuals at the grid (RMS and largest).
    pub fit_rms: f64,
    /// Largest.
    pub fit_max: f64,
    /// det J over the cube, with the folded fraction and where.
    pub jacobian: JacobianReport,
    /// What untangling the grid map did, when asked for.
    pub untangled: Option<UntangleReport>,
    /// When the boundary (its six faces sampled as grids of triangles, welded) crosses
    /// itself: the crossing pairs and near where.
    pub boundary_crossings: Option<(usize, [f64; 3])>,
    /// When the mesh's long edges were split for the sphere map ([`super::split_long_edges`]):
    /// its triangles before and after.
    pub split: Option<(usize, usize)>,
}

/// The most triangles the splitting of a coarse mesh's long edges goes to.
const SPLIT_MAX_TRIANGLES: usize = 200_000;

impl FitResult {
    /// The refusal `--strict` gives when the boundary crosses itself.
    pub fn crossing_error(&self) -> Option<FitError> {
        self.boundary_crossings
            .map(|(pairs, at)| FitError::BoundaryCrosses { pairs, at })
    }
}

/// Why a fit cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FitError {
    /// The mesh is not a closed genus-0 surface.
    #[error("the conformal fit takes one closed surface of genus 0 (Euler characteristic 2); this mesh has {components} components and Euler characteristic {euler}: use infill (generate --mesh without --conformal)")]
    NotASphere {
        /// Connected components.
        components: usize,
        /// V - E + F.
        euler: i64,
    },
    /// The mesh itself is refused.
    #[error(transparent)]
    Part(#[from] PartError),
    /// The settings are out of range.
    #[error("fit settings: {0}")]
    Settings(String),
    /// The fitted boundary crosses itself (refused under `--strict`).
    #[error("the fitted TBSS's boundary crosses itself ({pairs} pairs of its sampled triangles cross, the first near x,y,z {at:?}): the sphere map spreads the part too unevenly there (long or branching features); use infill (generate --mesh without --conformal), or try more --balance rounds")]
    BoundaryCrosses {
        /// Crossing pairs of the boundary's sampled triangles.
        pairs: usize,
        /// Near where.
        at: [f64; 3],
    },
    /// The B-spline fit failed.
    #[error("the B-spline fit failed: {0}")]
    Spline(String),
}

/// The mesh's vertex neighbours with Floater's mean-value weights (positive, and following
/// the geometry, so that the map keeps angles where the triangles are uneven): for vertex i,
/// neighbour j weighs (tan(a/2) + tan(b/2)) / |x_j - x_i|, a and b the angles at i of the two
/// triangles on the edge.
fn neighbours(x: &[DVec3], triangles: &[[u32; 3]]) -> Vec<Vec<(u32, f64)>> {
    let mut nb: Vec<Vec<(u32, f64)>> = vec![Vec::new(); x.len()];
    for t in triangles {
        for k in 0..3 {
            let (i, j, l) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
            let (p, q, r) = (x[i as usize], x[j as usize], x[l as usize]);
            let (e1, e2) = (q - p, r - p);
            let (n1, n2) = (e1.length(), e2.length());
            if n1 == 0.0 || n2 == 0.0 {
                continue;
            }
            let cos = (e1.dot(e2) / (n1 * n2)).clamp(-1.0, 1.0);
            // tan(theta / 2) = sin / (1 + cos) = sqrt((1 - cos) / (1 + cos)).
            let half = ((1.0 - cos) / (1.0 + cos).max(1e-300)).sqrt();
            nb[i as usize].push((j, half / n1));
            nb[i as usize].push((l, half / n2));
        }
    }
    for l in &mut nb {
        l.sort_unstable_by_key(|e| e.0);
        let mut merged: Vec<(u32, f64)> = Vec::with_capacity(l.len() / 2);
        for &(j, w) in l.iter() {
            match merged.last_mut() {
                Some(m) if m.0 == j => m.1 += w,
                _ => merged.push((j, w)),
            }
        }
        *l = merged;
    }
    nb
}

/// Triangles of `tris` (outward) that face inward on the sphere `s`.
fn flipped(s: &[DVec3], tris: &[[u32; 3]]) -> usize {
    tris.par_iter()
        .filter(|t| {
            let [a, b, c] = t.map(|i| s[i as usize]);
            a.dot(b.cross(c)) <= 0.0
        })
        .count()
}

/// Each vertex's share of the area of `tris` (a third of each triangle it is a corner of).
fn vertex_areas(x: &[DVec3], tris: &[[u32; 3]]) -> Vec<f64> {
    let mut a = vec![0.0; x.len()];
    for (t, area) in tris.iter().zip(triangle_areas(x, tris)) {
        for &i in t {
            a[i as usize] += area;
        }
    }
    let total: f64 = a.iter().sum();
    a.iter_mut()
        .for_each(|v| *v /= total.max(f64::MIN_POSITIVE));
    a
}

/// Twice each triangle's area.
fn triangle_areas(x: &[DVec3], tris: &[[u32; 3]]) -> Vec<f64> {
    tris.par_iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| x[i as usize]);
            (b - a).cross(c - a).length()
        })
        .collect()
}

/// How unevenly the sphere map `s` spreads the mesh whose triangles have the areas
/// `mesh_areas`: each triangle's linear scale, the square root of its share of the sphere over
/// its share of the mesh, and the ratio of the 95th to the 5th percentile of that scale over
/// the mesh's area (1 when every part of the mesh gets its share of the sphere).
fn area_spread(mesh_areas: &[f64], s: &[DVec3], tris: &[[u32; 3]]) -> f64 {
    let sphere = triangle_areas(s, tris);
    let mp: f64 = mesh_areas.iter().sum();
    let ms: f64 = sphere.iter().sum();
    let scale: Vec<(f64, f64)> = mesh_areas
        .iter()
        .zip(&sphere)
        .map(|(&m, &a)| {
            let w = m / mp;
            ((a / ms / w.max(f64::MIN_POSITIVE)).sqrt(), w)
        })
        .collect();
    let [lo, hi] = weighted_quantiles(scale, [0.05, 0.95]);
    hi / lo.max(f64::MIN_POSITIVE)
}

/// J's condition number: the square root of the largest over the smallest eigenvalue of
/// J^T J (symmetric, by the closed form for 3 x 3).
fn condition(j: glam::DMat3) -> f64 {
    let a = j.transpose() * j;
    let (a11, a22, a33) = (a.x_axis.x, a.y_axis.y, a.z_axis.z);
    let (a12, a13, a23) = (a.y_axis.x, a.z_axis.x, a.z_axis.y);
    let p1 = a12 * a12 + a13 * a13 + a23 * a23;
    let q = (a11 + a22 + a33) / 3.0;
    let p2 = (a11 - q).powi(2) + (a22 - q).powi(2) + (a33 - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    if p == 0.0 {
        return 1.0;
    }
    let b = (a - glam::DMat3::from_diagonal(glam::DVec3::splat(q))) * (1.0 / p);
    let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let hi = q + 2.0 * p * phi.cos();
    let lo = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    (hi / lo.max(f64::MIN_POSITIVE)).sqrt()
}

/// The `qs` quantiles of values with weights.
fn weighted_quantiles<const N: usize>(mut v: Vec<(f64, f64)>, qs: [f64; N]) -> [f64; N] {
    v.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = v.iter().map(|x| x.1).sum();
    qs.map(|q| {
        let mut acc = 0.0;
        for &(x, w) in &v {
            acc += w;
            if acc >= q * total {
                return x;
            }
        }
        v.last().map_or(0.0, |x| x.0)
    })
}

/// The mesh `p`, `tris` (closed, genus 0, outward) on the unit sphere: central projection
/// from the area centroid, then Tutte steps (each vertex to the weighted mean of its
/// neighbours, projected; the image recentred on its area centroid after each step). With
/// `rounds` of balancing, each vertex's pull on its neighbours then grows with its share of
/// the sphere over its share of the mesh, so that every part of the mesh gets about its share
/// of the sphere. Of the states seen, the one with the fewest flipped triangles (then the
/// least uneven) is kept: the positions, the flipped count and the spread ([`area_spread`]).
fn sphere_map(
    p: &[DVec3],
    tris: &[[u32; 3]],
    steps: usize,
    rounds: usize,
) -> (Vec<DVec3>, usize, f64) {
    let nv = p.len();
    let mesh_area = vertex_areas(p, tris);
    let centroid = |x: &[DVec3]| -> DVec3 { x.iter().zip(&mesh_area).map(|(&v, &a)| v * a).sum() };
    let centre = centroid(p);
    let mut s: Vec<DVec3> = p
        .iter()
        .map(|&q| (q - centre).try_normalize().unwrap_or(DVec3::Z))
        .collect();
    let nb = neighbours(p, tris);
    let mut pull = vec![1.0; nv];
    let mut next = s.clone();
    let mesh_areas = triangle_areas(p, tris);
    let score = |s: &[DVec3]| (flipped(s, tris), area_spread(&mesh_areas, s, tris));
    let mut best = (score(&s), s.clone());
    let check = |s: &Vec<DVec3>, best: &mut ((usize, f64), Vec<DVec3>)| {
        let sc = score(s);
        if sc.0 < best.0 .0 || (sc.0 == best.0 .0 && sc.1 < best.0 .1) {
            *best = (sc, s.clone());
        }
    };
    for round in 0..=rounds {
        if round > 0 {
            // Balance: a vertex whose one-ring takes more of the sphere than of the mesh
            // pulls its neighbours closer (damped, and bounded).
            let sphere_area = vertex_areas(&s, tris);
            for ((w, &a), &m) in pull.iter_mut().zip(&sphere_area).zip(&mesh_area) {
                let rho = a / m.max(f64::MIN_POSITIVE);
                *w = (*w * rho.clamp(0.25, 4.0).powf(0.5)).clamp(1e-4, 1e4);
            }
        }
        for step in 0..steps {
            next.par_iter_mut().enumerate().for_each(|(i, o)| {
                let m: DVec3 = nb[i]
                    .iter()
                    .map(|&(j, w)| s[j as usize] * (w * pull[j as usize]))
                    .sum();
                *o = m.try_normalize().unwrap_or(s[i]);
            });
            let mean = centroid(&next);
            s.par_iter_mut().zip(&next).for_each(|(o, &x)| {
                *o = (x - mean).try_normalize().unwrap_or(x);
            });
            if step % 20 == 19 || step + 1 == steps {
                check(&s, &mut best);
            }
        }
    }
    let ((nflip, spread), s) = best;
    (s, nflip, spread)
}

/// The point of the unit sphere for a point `c` of the boundary of the cube [-1, 1]^3: the
/// equi-angular map (each face's two coordinates x -> tan(pi x / 4), then central projection),
/// under which the cube's faces cover the sphere far more evenly (largest to smallest area
/// about 1.4 to 1, against 5.2 for central projection).
pub fn cube_to_sphere(c: DVec3) -> DVec3 {
    let a = c.abs();
    let m = a.max_element();
    if m == 0.0 {
        return DVec3::Z;
    }
    let warp = |x: f64| (std::f64::consts::FRAC_PI_4 * x / m).tan() * m;
    let d = if a.x == m {
        DVec3::new(c.x, warp(c.y), warp(c.z))
    } else if a.y == m {
        DVec3::new(warp(c.x), c.y, warp(c.z))
    } else {
        DVec3::new(warp(c.x), warp(c.y), c.z)
    };
    d.normalize()
}

/// The cube's boundary sampled as six `samples^2` grids, welded into one closed mesh: the
/// vertices' parameters and the triangles.
struct FaceGrids {
    params: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
}

fn face_grids(samples: usize) -> FaceGrids {
    let last = samples - 1;
    let t = |i: usize| i as f64 / last as f64;
    // Vertex ids by sample (i, j, k) of the cube, for the boundary ones.
    let mut id = vec![u32::MAX; samples * samples * samples];
    let mut params = Vec::with_capacity(6 * samples * samples);
    let mut triangles = Vec::with_capacity(12 * last * last);
    for a in 0..3 {
        for side in [0, last] {
            let mut vertex = |r: usize, q: usize| {
                let mut c = [0; 3];
                c[a] = side;
                c[(a + 1) % 3] = r;
                c[(a + 2) % 3] = q;
                let slot = &mut id[(c[0] * samples + c[1]) * samples + c[2]];
                if *slot == u32::MAX {
                    *slot = params.len() as u32;
                    params.push(c.map(t));
                }
                *slot
            };
            for r in 0..last {
                for q in 0..last {
                    let [v00, v01, v10, v11] =
                        [(r, q), (r, q + 1), (r + 1, q), (r + 1, q + 1)].map(|(r, q)| vertex(r, q));
                    triangles.push([v00, v01, v10]);
                    triangles.push([v01, v11, v10]);
                }
            }
        }
    }
    FaceGrids { params, triangles }
}

/// Fits a TBSS to the closed genus-0 surface of `part`.
pub fn fit_tbss(part: &Part, settings: FitSettings) -> Result<FitResult, FitError> {
    let FitSettings {
        grid: n,
        control,
        sphere_steps,
        balance_rounds,
        untangle,
        samples,
    } = settings;
    if !(4..=129).contains(&n) || !(4..=n).contains(&control) || samples < 3 {
        return Err(FitError::Settings(format!(
            "grid {n} (4 to 129), control {control} (4 to the grid), samples {samples} (at least 3)"
        )));
    }
    let mesh = part.mesh();
    if part.components() != 1 || part.euler_characteristic() != 2 {
        return Err(FitError::NotASphere {
            components: part.components(),
            euler: part.euler_characteristic(),
        });
    }
    // The sphere map takes the mesh's own vertices: a coarse mesh (a box of 12 triangles, a
    // CAD export's long flat triangles) is first cut into the same surface with edges of at
    // most a twentieth of its diagonal. Its 12 triangles alone put a box's fitted boundary
    // 514 mm from its 43 mm diagonal.
    let (lo, hi) = part.bounding_box();
    let split = super::split_long_edges(mesh, (hi - lo).length() / 20.0, SPLIT_MAX_TRIANGLES);
    let refined;
    let (part, mesh, split) = match split {
        Some(m) => {
            let before = mesh.triangles.len();
            refined = Part::new(m)?;
            let after = refined.mesh().triangles.len();
            (&refined, refined.mesh(), Some((before, after)))
        }
        None => (part, mesh, None),
    };
    let tris = part.outward_triangles();
    let p = &mesh.positions;
    let (s, nflip, sphere_spread) = sphere_map(p, tris, sphere_steps, balance_rounds);
    // Directions -> mesh points: the spherical triangle each boundary sample falls in.
    let sphere_bvh = super::bvh::Bvh::new(&s, tris);
    let on_mesh = |d: DVec3| -> DVec3 {
        let d = d.normalize();
        // Triangles near the direction: those whose box is within a small distance of it.
        let mut best: Option<(f64, DVec3)> = None;
        let mut r = 1e-3;
        while best.is_none() && r < 4.0 {
            sphere_bvh.over_box(d - DVec3::splat(r), d + DVec3::splat(r), |t| {
                let [ia, ib, ic] = tris[t as usize].map(|i| i as usize);
                let (a, b, c) = (s[ia], s[ib], s[ic]);
                // The ray from the centre along d through the flat triangle.
                let nrm = (b - a).cross(c - a);
                let den = nrm.dot(d);
                if den.abs() < 1e-300 {
                    return;
                }
                let t_hit = nrm.dot(a) / den;
                if t_hit <= 0.0 {
                    return;
                }
                let x = d * t_hit;
                let area = nrm.length_squared();
                let wa = (b - x).cross(c - x).dot(nrm) / area;
                let wb = (c - x).cross(a - x).dot(nrm) / area;
                let wc = 1.0 - wa - wb;
                // The least negative barycentric weight: inside when >= 0.
                let worst = wa.min(wb).min(wc);
                if best.is_none_or(|(w, _)| worst > w) {
                    best = Some((worst, wa * p[ia] + wb * p[ib] + wc * p[ic]));
                }
            });
            r *= 4.0;
        }
        best.map(|b| b.1).unwrap_or(p[0])
    };
    let t = |i: usize| i as f64 / (n - 1) as f64;
    let mut x = vec![DVec3::ZERO; n * n * n];
    let is_boundary = |i: usize, j: usize, k: usize| {
        i == 0 || j == 0 || k == 0 || i == n - 1 || j == n - 1 || k == n - 1
    };
    let boundary: Vec<(usize, DVec3)> = (0..n * n * n)
        .into_par_iter()
        .filter_map(|q| {
            let (i, j, k) = (q / (n * n), q / n % n, q % n);
            is_boundary(i, j, k).then(|| {
                let c = DVec3::new(t(i), t(j), t(k));
                (q, on_mesh(cube_to_sphere(2.0 * c - DVec3::ONE)))
            })
        })
        .collect();
    for (q, v) in boundary {
        x[q] = v;
    }
    // The inside: the harmonic map with these boundary values, each coordinate by the
    // direct discrete Laplace solve the TDF filling uses.
    for axis in 0..3 {
        let mut c: Vec<f64> = x.iter().map(|v| v[axis]).collect();
        crate::tdf::laplace_fill(&mut c, [n; 3]);
        for (v, c) in x.iter_mut().zip(c) {
            v[axis] = c;
        }
    }
    // Harmonic maps in 3D fold where the part is concave (unlike in 2D): untangle the grid.
    let untangled = untangle.then(|| super::untangle::untangle(&mut x, n));
    let params = (0..n).map(t).collect::<Vec<f64>>();
    let data = GridData {
        params: [params.clone(), params.clone(), params],
        values: x,
    };
    let basis =
        || KnotVector::clamped_uniform(3, control).map_err(|e| FitError::Spline(e.to_string()));
    let (volume, report): (BSplineVolume<DVec3>, _) = lspia_cg(
        [basis()?, basis()?, basis()?],
        &data,
        FitOptions {
            tolerance: 1e-9,
            max_iterations: 400,
        },
    )
    .map_err(|e| FitError::Spline(e.to_string()))?;
    let tbss = Tbss::new(volume).map_err(|e| FitError::Spline(e.to_string()))?;
    // The boundary: the six faces sampled as grids, one closed mesh (a sample shared by
    // faces is one vertex), in parameters and then through the TBSS.
    let boundary = face_grids(samples);
    let on_face: Vec<DVec3> = boundary
        .params
        .par_iter()
        .map(|c| tbss.eval(c[0], c[1], c[2]))
        .collect();
    // Its distance to the mesh, and the mesh's vertices' distance back to it.
    let dist: Vec<f64> = on_face
        .par_iter()
        .map(|&x| part.distance(x, f64::INFINITY).unwrap_or(f64::INFINITY))
        .collect();
    let faces = super::bvh::Bvh::new(&on_face, &boundary.triangles);
    let back: Vec<f64> = p
        .par_iter()
        .map(|&v| {
            faces
                .nearest(v, f64::INFINITY, |t| {
                    let c = boundary.triangles[t as usize].map(|i| on_face[i as usize]);
                    crate::mesh::simplify::point_triangle_distance(v, &c)
                })
                .map_or(f64::INFINITY, |d| d.0)
        })
        .collect();
    // Whether it crosses itself, by the same check as a part's mesh.
    let boundary_crossings = match Part::new(crate::mesh::Mesh {
        positions: on_face,
        triangles: boundary.triangles,
    }) {
        Err(PartError::SelfIntersecting { pairs, at }) => Some((pairs, at)),
        _ => None,
    };
    let jacobian = tbss.jacobian_report(samples);
    // The cells: J at the centres of a 20^3 grid, where det J has the solid's orientation;
    // their size spread from det J's cube root (the local scale), their aspect from J's
    // condition number.
    let g: Vec<f64> = (0..20).map(|i| (i as f64 + 0.5) / 20.0).collect();
    let sign = jacobian.orientation.sign();
    let cells: Vec<[f64; 2]> = (0..8000)
        .into_par_iter()
        .filter_map(|q| {
            let j = tbss.jacobian(g[q / 400], g[q / 20 % 20], g[q % 20]);
            let d = sign * j.determinant();
            (d > 0.0).then(|| [d.cbrt(), condition(j)])
        })
        .collect();
    let of = |k: usize| cells.iter().map(|c| (c[k], 1.0)).collect::<Vec<_>>();
    let (cell_spread, cell_aspect) = if cells.is_empty() {
        (f64::INFINITY, f64::INFINITY)
    } else {
        let [lo, hi] = weighted_quantiles(of(0), [0.05, 0.95]);
        (hi / lo, weighted_quantiles(of(1), [0.5])[0])
    };
    let mean = |d: &[f64]| d.iter().sum::<f64>() / d.len() as f64;
    let largest = |d: &[f64]| d.iter().copied().fold(0.0, f64::max);
    let (lo, hi) = part.bounding_box();
    Ok(FitResult {
        jacobian,
        tbss,
        sphere_flipped: nflip as f64 / tris.len() as f64,
        sphere_spread,
        cell_spread,
        cell_aspect,
        boundary_max: largest(&dist),
        boundary_mean: mean(&dist),
        mesh_max: largest(&back),
        mesh_mean: mean(&back),
        size: (hi - lo).length(),
        fit_rms: report.rms_error,
        fit_max: report.max_error,
        untangled,
        boundary_crossings,
        split,
    })
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn a_sphere_becomes_a_ball_within_a_small_error_without_folds() {
        let part = Part::new(super::super::icosphere(10.0, 3)).unwrap();
        let r = fit_tbss(&part, FitSettings::default()).unwrap();
        assert_eq!(r.sphere_flipped, 0.0);
        assert!(
            r.boundary_max < 0.01 * r.size,
            "{} of {}",
            r.boundary_max,
            r.size
        );
        assert!(r.mesh_max < 0.01 * r.size, "{} of {}", r.mesh_max, r.size);
        assert_eq!(r.boundary_crossings, None);
        // A ball's map is already untangled, and its cells nearly even.
        assert_eq!(r.untangled.map(|u| u.inverted_before), Some(0));
        assert!(r.cell_spread < 1.5, "{}", r.cell_spread);
        assert!(r.cell_aspect < 2.0, "{}", r.cell_aspect);
        // A cube's edges and corners map onto the smooth sphere: det J vanishes there, and the
        // spline dips below it in a thin layer along them, reported (the shared TBSSs fold
        // the same way).
        let j = &r.jacobian;
        assert!(j.folded_fraction < 0.01, "{}", j.folded_fraction);
        assert!(
            j.folds.iter().all(|f| f.near.contains(',')),
            "folds only near edges: {:?}",
            j.folds.iter().map(|f| &f.near).collect::<Vec<_>>()
        );
        // Its volume is the mesh's, to the boundary error.
        let v = r.tbss.checked_volume().unwrap().signed.abs();
        assert!(
            (v - part.volume()).abs() < 0.02 * part.volume(),
            "{v} vs {}",
            part.volume()
        );
    }

    #[test]
    fn the_condition_number_is_the_singular_values_ratio() {
        // diag(4, 2, 1), turned: 4.
        let r = glam::DMat3::from_rotation_y(0.7) * glam::DMat3::from_rotation_x(0.3);
        let j = r * glam::DMat3::from_diagonal(DVec3::new(4.0, 2.0, 1.0)) * r.transpose();
        assert!((condition(j) - 4.0).abs() < 1e-9, "{}", condition(j));
        assert!((condition(glam::DMat3::IDENTITY * 3.0) - 1.0).abs() < 1e-12);
        // A shear [[1, 1], [0, 1]] in the plane: (golden ratio)^2.
        let shear = glam::DMat3::from_cols(DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Z);
        let phi = (1.0 + 5f64.sqrt()) / 2.0;
        assert!((condition(shear) - phi * phi).abs() < 1e-9);
    }

    #[test]
    fn two_spheres_touching_at_a_vertex_are_a_part_but_not_a_sphere() {
        // The second sphere's top vertex is the first's bottom one: one vertex, two sheets.
        let one = super::super::icosphere(1.0, 1);
        let top = (0..one.positions.len())
            .max_by(|&a, &b| one.positions[a].z.total_cmp(&one.positions[b].z))
            .unwrap();
        let bottom = (0..one.positions.len())
            .min_by(|&a, &b| one.positions[a].z.total_cmp(&one.positions[b].z))
            .unwrap();
        let shift = one.positions[bottom] - one.positions[top];
        let mut m = one.clone();
        let k = m.positions.len() as u32;
        m.positions.extend(one.positions.iter().map(|&p| p + shift));
        m.triangles.extend(one.triangles.iter().map(|t| {
            t.map(|i| {
                if i as usize == top {
                    bottom as u32
                } else {
                    i + k
                }
            })
        }));
        let part = Part::new(m).unwrap();
        assert!((part.volume() - 2.0 * one.signed_volume().abs()).abs() < 1e-12);
        assert_eq!(part.components(), 2);
        assert!(part.contains(one.positions[bottom] * 0.5));
        assert!(part.contains(one.positions[bottom] + shift * 0.5));
        assert!(matches!(
            fit_tbss(&part, FitSettings::default()),
            Err(FitError::NotASphere { components: 2, .. })
        ));
    }

    #[test]
    fn two_spheres_are_refused() {
        let mut m = super::super::icosphere(1.0, 1);
        let one = m.clone();
        let k = m.positions.len() as u32;
        m.positions
            .extend(one.positions.iter().map(|&p| p + DVec3::X * 5.0));
        m.triangles
            .extend(one.triangles.iter().map(|t| t.map(|i| i + k)));
        let part = Part::new(m).unwrap();
        assert!(matches!(
            fit_tbss(&part, FitSettings::default()),
            Err(FitError::NotASphere { components: 2, .. })
        ));
    }
}
