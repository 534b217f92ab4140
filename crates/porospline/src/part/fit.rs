//! A TBSS whose boundary follows a closed genus-0 mesh (the conformal route): the mesh is
//! mapped onto the unit sphere (central projection from its centroid, then Tutte relaxation on
//! the sphere, recentred every step), the sphere onto the cube's boundary by radial projection,
//! the inside filled by the harmonic map (the direct Laplace solve of [`crate::tdf`]'s
//! filling, per coordinate), and a trivariate B-spline fitted to the grid with the existing
//! LSPIA (conjugate gradients).
//!
//! What it handles: shapes whose spherical map is one-to-one, in practice star-shaped parts and
//! moderately concave ones (the relaxation untangles some of the projection's folds). Deep
//! concavities, long thin branches and bent tubes leave triangles flipped on the sphere; the
//! report counts them, and the TBSS's folds (det J of the wrong sign) are reported, never
//! hidden. Only closed genus-0 surfaces (one component, Euler characteristic 2) are taken.

use glam::DVec3;
use rayon::prelude::*;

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
    /// Tutte relaxation steps on the sphere.
    pub sphere_steps: usize,
    /// Samples per axis of each face for the boundary error, and of the cube for det J.
    pub samples: usize,
}

impl Default for FitSettings {
    fn default() -> Self {
        FitSettings {
            grid: 33,
            control: 14,
            sphere_steps: 400,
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
    /// Largest and mean distance (mesh units) from the TBSS's boundary samples to the mesh.
    pub boundary_max: f64,
    /// The mean.
    pub boundary_mean: f64,
    /// The mesh's bounding-box diagonal, that the errors are relative to.
    pub size: f64,
    /// The LSPIA fit's residuals at the grid (RMS and largest).
    pub fit_rms: f64,
    /// Largest.
    pub fit_max: f64,
    /// det J over the cube, with the folded fraction and where.
    pub jacobian: JacobianReport,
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
    /// The B-spline fit failed.
    #[error("the B-spline fit failed: {0}")]
    Spline(String),
}

/// The mesh's vertex neighbours (each vertex's distinct neighbours).
fn neighbours(n: usize, triangles: &[[u32; 3]]) -> Vec<Vec<u32>> {
    let mut nb = vec![Vec::new(); n];
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k] as usize, t[(k + 1) % 3]);
            nb[a].push(b);
            nb[b as usize].push(t[k]);
        }
    }
    for l in &mut nb {
        l.sort_unstable();
        l.dedup();
    }
    nb
}

/// Triangles of `tris` whose orientation on the sphere disagrees with the mesh's.
fn flipped(s: &[DVec3], tris: &[[u32; 3]], sign: f64) -> usize {
    tris.par_iter()
        .filter(|t| {
            let [a, b, c] = t.map(|i| s[i as usize]);
            sign * a.dot(b.cross(c)) <= 0.0
        })
        .count()
}

/// Fits a TBSS to the closed genus-0 surface of `part`.
pub fn fit_tbss(part: &Part, settings: FitSettings) -> Result<FitResult, FitError> {
    let FitSettings {
        grid: n,
        control,
        sphere_steps,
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
    let tris = part.outward_triangles();
    let p = &mesh.positions;
    let nv = p.len();
    // The sphere: central projection from the centroid of the vertices, then Tutte steps.
    let centre = p.iter().copied().sum::<DVec3>() / nv as f64;
    let mut s: Vec<DVec3> = p
        .iter()
        .map(|&q| (q - centre).try_normalize().unwrap_or(DVec3::Z))
        .collect();
    let nb = neighbours(nv, tris);
    let mut next = s.clone();
    let mut best = (flipped(&s, tris, 1.0), s.clone());
    for step in 0..sphere_steps {
        next.par_iter_mut().enumerate().for_each(|(i, o)| {
            let m: DVec3 = nb[i].iter().map(|&j| s[j as usize]).sum();
            *o = m.try_normalize().unwrap_or(s[i]);
        });
        let mean = next.iter().copied().sum::<DVec3>() / nv as f64;
        s.par_iter_mut().zip(&next).for_each(|(o, &x)| {
            *o = (x - mean).try_normalize().unwrap_or(x);
        });
        if step % 20 == 19 || step + 1 == sphere_steps {
            let f = flipped(&s, tris, 1.0);
            if f < best.0 {
                best = (f, s.clone());
            }
        }
    }
    let (nflip, s) = best;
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
        best.map(|b| b.1).unwrap_or(centre)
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
                (q, on_mesh(2.0 * c - DVec3::ONE))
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
    // The boundary error: the six faces' samples against the mesh.
    let g: Vec<f64> = (0..samples)
        .map(|i| i as f64 / (samples - 1) as f64)
        .collect();
    let mut face_points = Vec::with_capacity(6 * samples * samples);
    for a in 0..3 {
        for side in [0.0, 1.0] {
            for &r in &g {
                for &q in &g {
                    let mut c = [0.0; 3];
                    c[a] = side;
                    c[(a + 1) % 3] = r;
                    c[(a + 2) % 3] = q;
                    face_points.push(c);
                }
            }
        }
    }
    let dist: Vec<f64> = face_points
        .par_iter()
        .map(|c| {
            let x = tbss.eval(c[0], c[1], c[2]);
            part.distance(x, f64::INFINITY).unwrap_or(f64::INFINITY)
        })
        .collect();
    let (lo, hi) = part.bounding_box();
    Ok(FitResult {
        jacobian: tbss.jacobian_report(samples),
        tbss,
        sphere_flipped: nflip as f64 / tris.len() as f64,
        boundary_max: dist.iter().copied().fold(0.0, f64::max),
        boundary_mean: dist.iter().sum::<f64>() / dist.len() as f64,
        size: (hi - lo).length(),
        fit_rms: report.rms_error,
        fit_max: report.max_error,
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
