//! Simplification (issue 11): fewer triangles, the same closed, manifold, outward solid within
//! the tolerance of the unsimplified surface, the same streamed or held.

use std::collections::HashMap;
use std::path::Path;

use glam::DVec3;
use porospline::io::design_file::{DesignSpec, Simplify};
use porospline::job::{Job, Outcome};
use porospline::mesh::Mesh;
use porospline::tdf::{NumOrExpr, PerAxis};

use super::common::shared_file;

fn run_in(dir: &Path, spec: &DesignSpec, budget: &str, simplify: Option<Simplify>) -> Outcome {
    let spec = DesignSpec {
        out: Some(dir.join("part.stl")),
        param_out: Some(dir.join("cube.stl")),
        report: Some(dir.join("report.json")),
        memory_budget: Some(budget.into()),
        voxel: Some(0.0),
        simplify,
        ..spec.clone()
    };
    Job::new(&spec).unwrap().run(&|_, _, _| {}).unwrap()
}

/// The held run in `held` and the streamed one in `streamed` wrote the same meshes.
fn same_files(held: &Path, streamed: &Path) {
    for name in ["part.stl", "cube.stl"] {
        let x = std::fs::read(held.join(name)).unwrap();
        let y = std::fs::read(streamed.join(name)).unwrap();
        assert!(x == y, "{name}: streamed differs from held");
    }
}

/// The distance from `p` to the triangle (a, b, c), by projecting onto the plane and else the
/// nearest edge: written apart from the library's.
fn distance(p: DVec3, [a, b, c]: [DVec3; 3]) -> f64 {
    let n = (b - a).cross(c - a);
    let nn = n.length_squared();
    if nn > 0.0 {
        let q = p - n * (n.dot(p - a) / nn);
        // Barycentric signs: inside when all three sub-triangles turn as n does.
        let inside = [(a, b), (b, c), (c, a)]
            .iter()
            .all(|&(s, e)| (e - s).cross(q - s).dot(n) >= 0.0);
        if inside {
            return (p - q).length();
        }
    }
    [(a, b), (b, c), (c, a)]
        .iter()
        .map(|&(s, e)| {
            let d = e - s;
            let h = if d.length_squared() > 0.0 {
                ((p - s).dot(d) / d.length_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (p - s - d * h).length()
        })
        .fold(f64::INFINITY, f64::min)
}

/// The largest distance from a vertex of `from` to the surface of `to`, for the vertices
/// within `reach` of it (farther ones count as `f64::INFINITY`): triangles binned by their
/// box grown by `reach`.
fn largest_deviation(from: &Mesh, to: &Mesh, reach: f64) -> f64 {
    largest_distance(&from.positions, to, reach)
}

/// Points on every triangle of `mesh`: barycentric (i, j, k) / 5 with i + j + k = 5, but the
/// corners (18 a triangle; the library samples at quarters, none of them).
fn surface_points(mesh: &Mesh) -> Vec<DVec3> {
    let mut out = Vec::new();
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|k| mesh.positions[k as usize]);
        for i in 0..=5 {
            for j in 0..=5 - i {
                let k = 5 - i - j;
                if i.max(j).max(k) < 5 {
                    out.push((a * i as f64 + b * j as f64 + c * k as f64) / 5.0);
                }
            }
        }
    }
    out
}

/// [`largest_deviation`] from the points `from`.
fn largest_distance(from: &[DVec3], to: &Mesh, reach: f64) -> f64 {
    let cell = 2.0 * reach;
    let key = |p: DVec3| (p / cell).floor().to_array().map(|x| x as i32);
    let mut bins: HashMap<[i32; 3], Vec<u32>> = HashMap::new();
    for (i, t) in to.triangles.iter().enumerate() {
        let c = t.map(|k| to.positions[k as usize]);
        let lo = key(c[0].min(c[1]).min(c[2]) - DVec3::splat(reach));
        let hi = key(c[0].max(c[1]).max(c[2]) + DVec3::splat(reach));
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    bins.entry([x, y, z]).or_default().push(i as u32);
                }
            }
        }
    }
    use rayon::prelude::*;
    from.par_iter()
        .map(|&p| {
            bins.get(&key(p)).map_or(f64::INFINITY, |ts| {
                ts.iter()
                    .map(|&t| {
                        distance(
                            p,
                            to.triangles[t as usize].map(|k| to.positions[k as usize]),
                        )
                    })
                    .fold(f64::INFINITY, f64::min)
            })
        })
        .reduce(|| 0.0, f64::max)
}

/// A simplified run against the unsimplified one: closed and oriented with the same topology,
/// at most `ratio` of the triangles, the volume within 0.3 %, every unsimplified vertex within
/// the tolerance, every simplified vertex one of the unsimplified mesh's, the parameter mesh
/// closed too; and the same bytes streamed or held.
fn simplified_against_whole(spec: &DesignSpec, ratio: f64) -> f64 {
    let (a, b, c) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    let whole = run_in(a.path(), spec, "64G", None);
    let held = run_in(b.path(), spec, "64G", Some(Simplify::On(true)));
    let streamed = run_in(c.path(), spec, "0", Some(Simplify::On(true)));
    assert!(streamed.report.memory.unwrap().streamed && !held.report.memory.unwrap().streamed);
    let s = held.report.simplify.expect("a simplify report");
    assert_eq!(streamed.report.simplify, Some(s));
    same_files(b.path(), c.path());
    let (w, r) = (&whole.report, &held.report);
    assert!(r.check.ok, "{:?}", r.check);
    assert_eq!(r.check.components, w.check.components);
    assert_eq!(r.check.euler_characteristic, w.check.euler_characteristic);
    assert_eq!(s.triangles, [w.triangles, r.triangles]);
    assert_eq!(s.vertices, [w.vertices, r.vertices]);
    eprintln!("{s:?}");
    assert!(s.triangle_ratio <= ratio, "{s:?}");
    assert!((s.volume[0] - w.volume_solid).abs() <= 1e-9 * w.volume_solid);
    assert!((s.volume[1] - r.volume_solid).abs() <= 1e-12 * r.volume_solid);
    assert!(s.volume_change.abs() <= 0.003, "{s:?}");
    assert!(s.max_deviation <= s.tolerance, "{s:?}");
    // The tolerance is half the grid spacing in the part.
    let spacing = porospline::job::grid_spacing_mm(&held.design, r.resolution);
    assert!((s.tolerance - 0.5 * spacing).abs() <= 1e-12 * spacing);
    let (wm, hm) = (whole.mesh.unwrap(), held.mesh.unwrap());
    let measured = largest_deviation(&wm, &hm, s.tolerance);
    assert!(
        measured <= s.max_deviation * (1.0 + 1e-9),
        "{measured} > {s:?}"
    );
    // The other way, sampled apart from the library's samples: within the tolerance, and
    // not far past the library's own estimate.
    let back = largest_distance(&surface_points(&hm), &wm, 2.0 * s.tolerance);
    eprintln!(
        "back {back} measured, {} reported, tolerance {}",
        s.max_deviation_back, s.tolerance
    );
    assert!(s.max_deviation_back <= s.tolerance, "{s:?}");
    assert!(back <= s.tolerance, "{back} measured back > {s:?}");
    let mut keys: Vec<[u64; 3]> = wm
        .positions
        .iter()
        .map(|p| p.to_array().map(f64::to_bits))
        .collect();
    keys.sort_unstable();
    assert!(hm
        .positions
        .iter()
        .all(|p| keys.binary_search(&p.to_array().map(f64::to_bits)).is_ok()));
    let cube = held.param_mesh.unwrap().check();
    assert!(cube.ok, "{cube:?}");
    assert!((1.0 - cube.volume - r.porosity_parametric).abs() < 1e-12);
    measured
}

#[test]
fn simplified_meshes_hold_their_guarantees_streamed_or_held() {
    // A graded pore structure on a bent tube, several batches along u.
    let d = simplified_against_whole(
        &DesignSpec {
            tbss: Some("tube".into()),
            tpms: Some("g".into()),
            structure: Some("pore".into()),
            cells: Some(PerAxis::Three([2.0, 6.0, 2.0])),
            porosity: Some(NumOrExpr::Expr("0.5 + 0.2*v".into())),
            resolution: Some(PerAxis::Three([40, 120, 40])),
            ..DesignSpec::default()
        },
        0.4,
    );
    assert!(d > 0.0);
    // A sheet: two surfaces close together, caps on every face of the box.
    simplified_against_whole(
        &DesignSpec {
            tbss: Some("box".into()),
            tpms: Some("p".into()),
            structure: Some("sheet".into()),
            sheet_thickness: Some(NumOrExpr::Num(0.3)),
            threshold: Some(NumOrExpr::Num(0.2)),
            cells: Some(PerAxis::One(3.0)),
            resolution: Some(PerAxis::One(60)),
            ..DesignSpec::default()
        },
        0.4,
    );
}

#[test]
fn a_thin_sheet_keeps_its_volume() {
    // A D sheet at porosity 0.8: walls of about one grid spacing, where collapses one by one
    // within their bound drifted the volume by +0.86 % before they were steered.
    simplified_against_whole(
        &DesignSpec {
            tbss: Some("box:10,10,5".into()),
            tpms: Some("d".into()),
            structure: Some("sheet".into()),
            porosity: Some(NumOrExpr::Num(0.8)),
            cells: Some(PerAxis::Three([2.0, 2.0, 1.0])),
            ..DesignSpec::default()
        },
        0.4,
    );
}

#[test]
#[cfg_attr(
    not(shared_data),
    ignore = "needs ../shared/data/balljoint.tdf beside the repository"
)]
fn the_left_handed_balljoint_simplifies_within_its_guarantees() {
    // A third of the default grid (the README's 200^3 keeps 34.0 % of the triangles): coarser
    // grids keep more, 38.7 % here (40.8 % when each vertex took its cheapest valid collapse
    // rather than the one leaving the least bound), under the 40 %.
    simplified_against_whole(
        &DesignSpec {
            from: Some(shared_file("balljoint.tdf")),
            resolution: Some(PerAxis::One(64)),
            ..DesignSpec::default()
        },
        0.40,
    );
}

#[test]
fn a_simplified_mesh_is_the_same_on_any_thread_count() {
    // The simplification fixes the vertices where batches meet, and its batches do not grow
    // with the threads: 1, 2, 3 and 5 threads write the same files.
    let spec = DesignSpec {
        tbss: Some("tube".into()),
        tpms: Some("g".into()),
        structure: Some("pore".into()),
        cells: Some(PerAxis::Three([2.0, 6.0, 2.0])),
        resolution: Some(PerAxis::Three([50, 60, 20])),
        ..DesignSpec::default()
    };
    let files = |threads: usize| {
        let dir = tempfile::tempdir().unwrap();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| run_in(dir.path(), &spec, "64T", Some(Simplify::On(true))));
        ["part.stl", "cube.stl"].map(|n| std::fs::read(dir.path().join(n)).unwrap())
    };
    let one = files(1);
    for threads in [2, 3, 5] {
        assert!(files(threads) == one, "{threads} threads");
    }
}

#[test]
fn a_tolerance_in_mm_is_kept_and_a_bad_one_refused() {
    let dir = tempfile::tempdir().unwrap();
    let spec = DesignSpec {
        tbss: Some("box:20,10,10".into()),
        tpms: Some("g".into()),
        cells: Some(PerAxis::Three([4.0, 2.0, 2.0])),
        resolution: Some(PerAxis::Three([80, 40, 40])),
        ..DesignSpec::default()
    };
    let o = run_in(dir.path(), &spec, "64G", Some(Simplify::Tolerance(0.05)));
    let s = o.report.simplify.unwrap();
    assert_eq!(s.tolerance, 0.05);
    assert!(s.max_deviation <= 0.05 && o.report.check.ok);
    let coarser = run_in(dir.path(), &spec, "64G", Some(Simplify::Tolerance(0.2)));
    assert!(coarser.report.triangles < o.report.triangles);
    for bad in [0.0, -1.0, f64::NAN] {
        let Err(e) = Job::new(&DesignSpec {
            simplify: Some(Simplify::Tolerance(bad)),
            ..spec.clone()
        }) else {
            panic!("simplify = {bad} was taken");
        };
        assert!(e.to_string().contains("simplify"), "{e}");
    }
}

#[test]
fn a_simplified_size_is_measured_first_and_the_same_streamed_or_held() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let spec = DesignSpec {
        tbss: Some("box:20,10,10".into()),
        tpms: Some("g".into()),
        cells: Some(PerAxis::Three([4.0, 2.0, 2.0])),
        resolution: Some(PerAxis::Three([60, 30, 30])),
        size: Some(40.0),
        ..DesignSpec::default()
    };
    let held = run_in(a.path(), &spec, "64G", Some(Simplify::On(true)));
    let streamed = run_in(b.path(), &spec, "0", Some(Simplify::On(true)));
    assert!(streamed.report.memory.unwrap().streamed);
    assert_eq!(streamed.report.simplify, held.report.simplify);
    // The tolerance is half the grid spacing of the 40 mm part, not of the 20 mm box.
    let s = held.report.simplify.unwrap();
    assert!((s.tolerance - 0.5 * 40.0 / 60.0).abs() < 1e-9, "{s:?}");
    let longest = (0..3)
        .map(|k| held.report.bbox_mm[1][k] - held.report.bbox_mm[0][k])
        .fold(0.0, f64::max);
    assert!((longest - 40.0).abs() < 1e-9, "{longest}");
    same_files(a.path(), b.path());
}
