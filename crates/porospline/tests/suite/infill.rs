//! Infill of a closed surface mesh: the TPMS solid in physical space, clipped to the part.
//! Every check is independent of the infill's own field: the output mesh is made a part
//! itself, so its inside is tested by crossing parity, and the porosity is compared with the
//! unit cell's from the porosity curve.

use std::sync::Arc;

use glam::DVec3;
use porospline::mesh::Mesh;
use porospline::part::{icosphere, Part, PartClip};
use porospline::pipeline::{generate, Design, GenerateOptions, Scaffold};
use porospline::tdf::Threshold;
use porospline::tpms::{PeriodCoefficients, PorosityCurve, Structure, TpmsKind};

use super::common::Rng;

fn infill(
    mesh: Mesh,
    kind: TpmsKind,
    structure: Structure,
    c: f64,
    cell: f64,
    skin: Option<f64>,
    per_cell: usize,
) -> (Scaffold, Arc<PartClip>) {
    let clip = Arc::new(PartClip::new(Part::new(mesh).unwrap(), skin));
    let periods = clip.size / cell;
    let resolution = [0, 1, 2].map(|a| (periods[a] * per_cell as f64).ceil() as usize);
    let design = Design {
        tbss: clip.box_tbss(),
        tpms: kind,
        structure,
        periods: PeriodCoefficients(periods.to_array()),
        threshold: Threshold::Constant(c),
        sheet_thickness: None,
        part: Some(clip.clone()),
    };
    let options = GenerateOptions {
        resolution,
        ..GenerateOptions::default()
    };
    (generate(&design, &options).unwrap(), clip)
}

/// Random points of the part's box with their signed distance to the part's surface.
fn samples(clip: &PartClip, n: usize, seed: u64) -> Vec<(DVec3, f64)> {
    let mut rng = Rng(seed);
    (0..n)
        .map(|_| {
            let p =
                clip.lo + clip.size * DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64());
            (p, clip.part.signed_distance(p, f64::INFINITY))
        })
        .collect()
}

#[test]
fn a_sphere_is_filled_closed_inside_the_part_at_the_unit_cells_porosity() {
    let r = 10.0;
    for (kind, structure, c) in [
        (TpmsKind::P, Structure::Pore, 0.3),
        (TpmsKind::G, Structure::Sheet { thickness: 1.0 }, 0.5),
    ] {
        let (s, clip) = infill(icosphere(r, 4), kind, structure, c, 4.0, None, 16);
        let rep = &s.report;
        assert!(rep.check.ok, "{kind:?}: {:?}", rep.check);
        assert!(s.mesh.signed_volume() > 0.0, "outward");
        // Porosity in the part against the unit cell's.
        let unit = PorosityCurve::new(kind, 96).porosity(structure, c);
        assert!(
            (rep.porosity - unit).abs() < 0.015,
            "{kind:?}: porosity {} vs unit cell {unit}",
            rep.porosity
        );
        // The solid lies inside the part: every vertex within a small fraction of the grid
        // spacing of its inside.
        let h = (0..3)
            .map(|a| clip.size[a] / rep.resolution[a] as f64)
            .fold(0.0, f64::max);
        let worst = s
            .mesh
            .positions
            .iter()
            .map(|&p| clip.part.signed_distance(p, f64::INFINITY))
            .fold(f64::INFINITY, f64::min);
        assert!(
            worst > -0.02 * h,
            "{kind:?}: a vertex {worst} outside (h {h})"
        );
        // Points inside the output are inside the part and in the TPMS solid, points
        // outside the part are outside the output (away from the surfaces, by 2h).
        let solid = Part::new(s.mesh.clone()).unwrap();
        let curve_solid = |p: DVec3| {
            let a = (p - clip.lo) / clip.size * DVec3::from_array(rep.cells);
            let t = std::f64::consts::TAU;
            let psi = kind.psi(t * a.x, t * a.y, t * a.z);
            match structure {
                Structure::Sheet { thickness } => (c - thickness..=c).contains(&psi),
                _ => psi >= c,
            }
        };
        let mut checked = 0;
        for (p, d) in samples(&clip, 8000, 17) {
            let inside_output = solid.contains(p);
            if d < -2.0 * h {
                assert!(!inside_output, "{p} outside the part is in the solid");
            }
            if d > 2.0 * h {
                // Far from the part's surface: the output follows the TPMS alone, but for
                // points near the TPMS surface, which the grid resolves to about h.
                let near_tpms = [DVec3::X, DVec3::Y, DVec3::Z].iter().any(|&e| {
                    curve_solid(p + e * h) != curve_solid(p)
                        || curve_solid(p - e * h) != curve_solid(p)
                });
                if !near_tpms {
                    assert_eq!(inside_output, curve_solid(p), "{p}");
                    checked += 1;
                }
            }
        }
        assert!(checked > 1000, "{checked}");
    }
}

#[test]
fn the_orientation_of_the_input_does_not_change_the_output() {
    let m = icosphere(5.0, 3);
    let mut inverted = m.clone();
    inverted.flip();
    let (a, _) = infill(m, TpmsKind::D, Structure::Pore, 0.0, 3.0, None, 12);
    let (b, _) = infill(inverted, TpmsKind::D, Structure::Pore, 0.0, 3.0, None, 12);
    assert!(a.mesh == b.mesh, "the same mesh");
    assert_eq!(a.report.porosity, b.report.porosity);
}

#[test]
fn a_skin_is_a_solid_shell_of_the_thickness_asked() {
    let (skin, r) = (1.0, 10.0);
    let (s, clip) = infill(
        icosphere(r, 4),
        TpmsKind::P,
        Structure::Pore,
        0.8,
        5.0,
        Some(skin),
        20,
    );
    assert!(s.report.check.ok, "{:?}", s.report.check);
    let solid = Part::new(s.mesh.clone()).unwrap();
    // Measured along rays from the centre: the solid reaches from the surface inward by the
    // skin, within a small part of the grid spacing, wherever the TPMS is void under it.
    let h = clip.size.max_element() / s.report.resolution[0] as f64;
    let mut shell_in = 0;
    for (p, d) in samples(&clip, 20000, 5) {
        if d > 0.1 * h && d < skin - 0.3 * h {
            assert!(
                solid.contains(p),
                "{p} at depth {d} is in the skin; to the output's surface {}",
                solid.signed_distance(p, f64::INFINITY)
            );
            shell_in += 1;
        }
    }
    assert!(shell_in > 100, "{shell_in}");
    // The thickness: along 200 rays, the depth where the solid first ends.
    let mut rng = Rng(9);
    let mut depths = Vec::new();
    for _ in 0..200 {
        let dir = DVec3::new(
            rng.next_f64() - 0.5,
            rng.next_f64() - 0.5,
            rng.next_f64() - 0.5,
        )
        .normalize();
        // Rays that stay in the TPMS solid under the skin end deeper, or not at all.
        if let Some(exit) = (0..400)
            .map(|i| dir * (r - 0.05 - i as f64 * 0.01))
            .find(|&p| !solid.contains(p))
        {
            depths.push(clip.part.signed_distance(exit, f64::INFINITY));
        }
    }
    assert!(depths.len() > 50, "{}", depths.len());
    depths.sort_by(f64::total_cmp);
    let least = depths[0];
    assert!(
        (least - skin).abs() < 0.25 * h + 0.02,
        "thinnest skin {least} vs {skin} (h {h})"
    );
}

#[test]
fn a_mesh_with_a_hole_is_refused_with_the_place() {
    let mut m = icosphere(5.0, 2);
    let t = m.triangles.remove(7);
    let e = porospline::part::Part::new(m.clone()).unwrap_err();
    let text = e.to_string();
    assert!(text.contains("open") && text.contains("3 edges"), "{text}");
    let at = match e {
        porospline::part::PartError::Open { at, .. } => DVec3::from_array(at),
        e => panic!("{e:?}"),
    };
    let centre = t.map(|i| m.positions[i as usize]).iter().sum::<DVec3>() / 3.0;
    assert!(at.distance(centre) < 2.0, "{at} near {centre}");
}

/// The outer surface of a shared TBSS: the whole solid (a threshold far below psi) at 40^3.
fn outer_surface(name: &str) -> Mesh {
    let mut d =
        porospline::io::tdf_file::TdfFile::read_design(&super::common::shared_file(name)).unwrap();
    d.tpms = TpmsKind::P;
    d.structure = Structure::Pore;
    d.periods = PeriodCoefficients([1.0; 3]);
    d.threshold = Threshold::Constant(-5.0);
    let options = GenerateOptions {
        resolution: [40; 3],
        ..GenerateOptions::default()
    };
    generate(&d, &options).unwrap().mesh
}

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data/balljoint.tdf")]
fn the_balljoints_outer_surface_is_filled_and_fitted_with_its_errors_reported() {
    let mut mesh = outer_surface("balljoint.tdf");
    // In mm: 40 mm long.
    let (lo, hi) = mesh.bounding_box();
    let f = 40.0 / (hi - lo).max_element();
    for p in &mut mesh.positions {
        *p *= f;
    }
    // Infill: closed, at the unit cell's porosity.
    let (s, _) = infill(
        mesh.clone(),
        TpmsKind::G,
        Structure::Pore,
        0.0,
        4.0,
        None,
        12,
    );
    assert!(s.report.check.ok, "{:?}", s.report.check);
    let unit = PorosityCurve::new(TpmsKind::G, 96).porosity(Structure::Pore, 0.0);
    assert!(
        (s.report.porosity - unit).abs() < 0.015,
        "{} vs {unit}",
        s.report.porosity
    );
    // Conformal: a TBSS whose boundary follows the surface, its errors and folds reported.
    let part = Part::new(mesh).unwrap();
    let fit = porospline::part::fit::fit_tbss(&part, Default::default()).unwrap();
    assert_eq!(fit.sphere_flipped, 0.0);
    assert!(
        fit.boundary_mean < 0.005 * fit.size,
        "{}",
        fit.boundary_mean
    );
    assert!(fit.boundary_max < 0.02 * fit.size, "{}", fit.boundary_max);
    // The other way: every vertex of the mesh near the TBSS's boundary.
    assert!(fit.mesh_max < 0.03 * fit.size, "{}", fit.mesh_max);
    assert_eq!(fit.boundary_crossings, None);
    // The harmonic map folds inside this concave part; untangled, no grid tetrahedron with a
    // corner inside is inverted, and only the thin layer along the cube's edges folds.
    let u = fit.untangled.unwrap();
    assert!(u.inverted_before > 1000, "{u:?}");
    assert_eq!(u.inverted_after, 0, "{u:?}");
    assert!(
        fit.jacobian.folded_fraction < 0.01,
        "{}",
        fit.jacobian.folded_fraction
    );
    assert!(
        fit.jacobian.folds.iter().all(|f| f.near.contains(',')),
        "folds only near edges: {:?}",
        fit.jacobian
            .folds
            .iter()
            .map(|f| &f.near)
            .collect::<Vec<_>>()
    );
    // Against the plain map (no balancing on the sphere, no untangling): fewer folds, more
    // even cells, a closer boundary.
    let plain = porospline::part::fit::fit_tbss(
        &part,
        porospline::part::fit::FitSettings {
            balance_rounds: 0,
            untangle: false,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(
        plain.jacobian.folded_fraction > 5.0 * fit.jacobian.folded_fraction,
        "{} vs {}",
        plain.jacobian.folded_fraction,
        fit.jacobian.folded_fraction
    );
    assert!(
        plain.cell_spread > fit.cell_spread,
        "{} vs {}",
        plain.cell_spread,
        fit.cell_spread
    );
    assert!(plain.sphere_spread > fit.sphere_spread);
    assert!(plain.mesh_max > fit.mesh_max);
    let v = fit.tbss.checked_volume().unwrap().signed.abs();
    assert!(
        (v - part.volume()).abs() < 0.03 * part.volume(),
        "{v} vs {}",
        part.volume()
    );
    // And a scaffold in it: closed.
    let design = Design {
        tbss: fit.tbss,
        tpms: TpmsKind::P,
        structure: Structure::Pore,
        periods: PeriodCoefficients([6.0, 4.0, 6.0]),
        threshold: Threshold::Constant(0.3),
        sheet_thickness: None,
        part: None,
    };
    let options = GenerateOptions {
        resolution: [60, 40, 60],
        ..GenerateOptions::default()
    };
    let s = generate(&design, &options).unwrap();
    assert!(s.report.check.ok, "{:?}", s.report.check);
}

#[test]
fn a_box_of_twelve_triangles_is_fitted_conformally_along_its_faces() {
    // The sphere map takes the mesh's vertices: with a box's 8, the fitted boundary lay 514 mm
    // from a 43 mm box (found by scripts/soak_mesh.py), and the run wrote that. Its long edges
    // are now split first (the same surface).
    let cube = porospline::mesh::thickness::part_surface(
        &porospline::tbss::builtin("box:26,27,21").unwrap(),
        1,
    );
    assert_eq!(cube.triangles.len(), 12);
    let part = Part::new(cube).unwrap();
    let fit = porospline::part::fit::fit_tbss(&part, Default::default()).unwrap();
    let (before, after) = fit.split.expect("split");
    assert_eq!(before, 12);
    assert!(after > 1000, "{after}");
    assert!(
        fit.boundary_max < 0.01 * fit.size,
        "{} of {}",
        fit.boundary_max,
        fit.size
    );
    assert!(
        fit.mesh_max < 0.02 * fit.size,
        "{} of {}",
        fit.mesh_max,
        fit.size
    );
    assert!(fit.boundary_crossings.is_none());
    let v = fit.tbss.checked_volume().unwrap().signed.abs();
    let box_volume = 26.0 * 27.0 * 21.0;
    assert!((v - box_volume).abs() < 0.02 * box_volume, "{v}");
}

#[test]
fn an_infill_streamed_batch_by_batch_is_the_same_mesh_and_report() {
    let clip = Arc::new(PartClip::new(
        Part::new(icosphere(6.0, 3)).unwrap(),
        Some(0.5),
    ));
    let design = Design {
        tbss: clip.box_tbss(),
        tpms: TpmsKind::G,
        structure: Structure::Pore,
        periods: PeriodCoefficients((clip.size / 3.0).to_array()),
        threshold: Threshold::Constant(0.2),
        sheet_thickness: None,
        part: Some(clip.clone()),
    };
    let options = GenerateOptions {
        resolution: [50, 50, 50],
        ..GenerateOptions::default()
    };
    let held = generate(&design, &options).unwrap();
    let mut mesh = Mesh::default();
    let streamed = porospline::pipeline::generate_streamed(
        &design,
        &options,
        &|_: porospline::pipeline::Stage, _: usize, _: usize| {},
        &mut |_: &porospline::extract::Batch<'_>, m: &porospline::extract::Batch<'_>| {
            mesh.push_batch(m);
            Ok::<(), porospline::pipeline::PipelineError>(())
        },
    )
    .unwrap();
    assert!(mesh == held.mesh, "the same mesh");
    assert_eq!(streamed.report.porosity, held.report.porosity);
    assert_eq!(streamed.report.check, held.report.check);
}

/// A 0.6 mm ball moved to `at`, written as OBJ (every digit) into `dir`; a G pore infill of it with 0.06 mm
/// cells on a 60^3 grid (0.0102 mm spacing) into `out`, run as a job.
fn far_ball_job(
    dir: &std::path::Path,
    at: DVec3,
    out: &str,
    budget: Option<&str>,
) -> Result<porospline::job::Outcome, porospline::job::JobError> {
    use porospline::io::design_file::DesignSpec;
    use porospline::tdf::{NumOrExpr, PerAxis};
    let mut ball = icosphere(0.3, 3);
    for p in &mut ball.positions {
        *p += at;
    }
    let part = dir.join("ball.obj");
    porospline::io::mesh_format::write_mesh(&ball, &part, false).unwrap();
    let spec = DesignSpec {
        mesh: Some(part),
        cell_size: Some(PerAxis::One(0.06)),
        tpms: Some("g".into()),
        structure: Some("pore".into()),
        threshold: Some(NumOrExpr::Num(0.1)),
        resolution: Some(PerAxis::One(60)),
        voxel: Some(0.0),
        memory_budget: budget.map(Into::into),
        out: Some(dir.join(out)),
        ..DesignSpec::default()
    };
    porospline::job::Job::new(&spec)?.run(&|_, _, _| {})
}

#[test]
fn a_part_far_from_the_origin_is_checked_as_its_32_bit_file_holds_it() {
    // At 500 mm from the origin an f32 steps by 3.05e-5 mm, 3e-3 of this grid's spacing: cuts
    // kept only 1e-3 of an edge from a node rounded onto one point (10 526 collapsed triangles
    // in the written STL of a like run, with exit status 0). The cuts are now kept apart, and
    // the mesh is checked with the coordinates the file holds.
    assert_eq!(porospline::mesh::f32_step(500.0), 2f64.powi(-15));
    assert_eq!(porospline::mesh::f32_step(-1.0), 2f64.powi(-23));
    // Near the origin the clamp is the one the extraction always had.
    let near = porospline::tbss::builtin("box:20,20,20").unwrap();
    assert_eq!(
        porospline::pipeline::f32_cut_clamp(&near, [200; 3]),
        porospline::extract::CUT_CLAMP
    );
    let dir = tempfile::tempdir().unwrap();
    let at = DVec3::new(500.0, 350.0, 150.0);
    for (out, budget) in [
        ("held.stl", None),
        ("streamed.stl", Some("0")),
        ("a.ply", None),
    ] {
        let o = far_ball_job(dir.path(), at, out, budget).unwrap();
        assert!(o.report.check.ok, "{out}: {:?}", o.report.check);
        let written = porospline::io::mesh_format::read_mesh(&dir.path().join(out)).unwrap();
        let c = written.check();
        assert!(c.ok, "{out}: as written {c:?}");
        // The report's volume is the written mesh's.
        let v = o.report.volume_solid;
        assert!(
            (c.volume - v).abs() <= 1e-9 * v,
            "{out}: {} vs {v}",
            c.volume
        );
        assert_eq!(c.triangles, o.report.triangles, "{out}");
    }
    let held = std::fs::read(dir.path().join("held.stl")).unwrap();
    assert!(held == std::fs::read(dir.path().join("streamed.stl")).unwrap());
    // At 2^20 mm (a kilometre) an f32 steps by 0.125 mm, twelve grid spacings: no clamp can
    // help, and the run is refused with the figures, writing nothing; an OBJ, which holds
    // every digit, is made.
    let far = DVec3::new(1048576.5, 0.0, 0.0);
    let e = far_ball_job(dir.path(), far, "km.stl", None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("32-bit coordinates") && e.contains(".obj"),
        "{e}"
    );
    assert!(!dir.path().join("km.stl").exists());
    let o = far_ball_job(dir.path(), far, "km.obj", None).unwrap();
    assert!(o.report.check.ok, "{:?}", o.report.check);
    let written = porospline::io::mesh_format::read_mesh(&dir.path().join("km.obj")).unwrap();
    assert!(written.check().ok);
}

#[test]
fn a_triangle_soup_is_welded_and_filled_as_the_mesh_it_is() {
    // An OBJ or PLY whose every triangle has corners of its own (no shared ids) is a closed
    // surface all the same: it was refused as open in all its edges.
    use porospline::io::design_file::DesignSpec;
    use porospline::tdf::{NumOrExpr, PerAxis};
    let ball = icosphere(5.0, 2);
    let soup = Mesh {
        positions: (ball.triangles.iter())
            .flat_map(|t| t.map(|v| ball.positions[v as usize]))
            .collect(),
        triangles: (0..ball.triangles.len() as u32)
            .map(|k| [3 * k, 3 * k + 1, 3 * k + 2])
            .collect(),
    };
    assert_eq!(soup.check().boundary_edges, 3 * ball.triangles.len());
    let dir = tempfile::tempdir().unwrap();
    let run = |mesh: &Mesh, name: &str| {
        let part = dir.path().join(format!("{name}.obj"));
        porospline::io::mesh_format::write_mesh(mesh, &part, false).unwrap();
        let out = dir.path().join(format!("{name}.stl"));
        let spec = DesignSpec {
            mesh: Some(part),
            cell_size: Some(PerAxis::One(2.5)),
            tpms: Some("g".into()),
            threshold: Some(NumOrExpr::Num(0.2)),
            voxel: Some(0.0),
            out: Some(out.clone()),
            ..DesignSpec::default()
        };
        let o = porospline::job::Job::new(&spec)
            .unwrap()
            .run(&|_, _, _| {})
            .unwrap();
        (o, std::fs::read(out).unwrap())
    };
    let (welded, a) = run(&ball, "ball");
    let (from_soup, b) = run(&soup, "soup");
    assert!(from_soup.report.check.ok);
    assert!(a == b, "the same scaffold");
    let note = format!(
        "{} vertices at the same position",
        soup.positions.len() - ball.positions.len()
    );
    assert!(
        from_soup.notes.iter().any(|n| n.contains(&note)),
        "{:?}",
        from_soup.notes
    );
    assert!(!welded.notes.iter().any(|n| n.contains("welded")));
}

#[test]
fn a_3mf_part_is_read_in_its_own_unit_and_unit_is_refused_for_it() {
    use porospline::io::design_file::DesignSpec;
    use porospline::tdf::PerAxis;
    let dir = tempfile::tempdir().unwrap();
    let part = dir.path().join("ball.3mf");
    porospline::io::mesh_format::write_mesh(&icosphere(5.0, 2), &part, false).unwrap();
    let spec = |unit: Option<&str>| DesignSpec {
        mesh: Some(part.clone()),
        unit: unit.map(Into::into),
        cell_size: Some(PerAxis::One(2.5)),
        voxel: Some(0.0),
        out: Some(dir.path().join("out.stl")),
        ..DesignSpec::default()
    };
    let e = porospline::job::Job::new(&spec(Some("in")))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("ball.3mf") && e.contains("states its own unit"),
        "{e}"
    );
    assert!(!dir.path().join("out.stl").exists());
    for unit in [None, Some("mm")] {
        let o = porospline::job::Job::new(&spec(unit))
            .unwrap()
            .run(&|_, _, _| {})
            .unwrap();
        let p = o.report.part.unwrap();
        assert!((p.bbox_mm[1][0] - 5.0).abs() < 1e-6, "{:?}", p.bbox_mm);
    }
}

/// `porosity` in a filled part (a box of 12 triangles, or a ball), run as a job; the
/// porosity of the file written, read back, against the part's volume.
fn porosity_job(
    part: &Mesh,
    tpms: &str,
    structure: &str,
    porosity: porospline::tdf::NumOrExpr,
    space: Option<&str>,
) -> (porospline::job::Outcome, f64) {
    use porospline::io::design_file::DesignSpec;
    use porospline::tdf::PerAxis;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("part.obj");
    porospline::io::mesh_format::write_mesh(part, &path, false).unwrap();
    let out = dir.path().join("out.stl");
    let spec = DesignSpec {
        mesh: Some(path),
        cell_size: Some(PerAxis::One(4.0)),
        tpms: Some(tpms.into()),
        structure: Some(structure.into()),
        porosity: Some(porosity),
        porosity_space: space.map(Into::into),
        voxel: Some(0.0),
        out: Some(out.clone()),
        ..DesignSpec::default()
    };
    let o = porospline::job::Job::new(&spec)
        .unwrap()
        .run(&|_, _, _| {})
        .unwrap();
    let written = porospline::io::mesh_format::read_mesh(&out).unwrap();
    let part_volume = Part::new(part.clone()).unwrap().volume();
    (o, 1.0 - written.signed_volume() / part_volume)
}

#[test]
fn a_porosity_target_holds_in_the_filled_part_as_written() {
    use porospline::tdf::NumOrExpr;
    // A box of 7.5 x 5 x 2.5 cells: the lattice's cut ends and the grid's rounded creases
    // gave P pore 0.6297 for 0.6 (the curve's threshold; 0.6244 on the exact solid by Monte
    // Carlo). The threshold is now trimmed on the mesh.
    let cube = porospline::mesh::thickness::part_surface(
        &porospline::tbss::builtin("box:30,20,10").unwrap(),
        1,
    );
    let (o, written) = porosity_job(&cube, "p", "pore", NumOrExpr::Num(0.6), None);
    let trim = o.report.porosity_trim.as_ref().expect("trimmed");
    assert!(o.report.check.ok);
    assert!(
        (written - 0.6).abs() < 2.0 * porospline::job::TRIM_TOLERANCE,
        "{written}: {trim:?}"
    );
    assert!((o.report.porosity - written).abs() < 1e-6);
    assert_eq!(trim.trials.len(), 2, "{trim:?}");
    assert!(
        (trim.trials[0].1 - 0.6).abs() > 0.02,
        "the curve's threshold is off: {trim:?}"
    );
    assert!(o.report.seconds.trim.is_some());
    // Held in every unit cell instead, nothing is trimmed: the curve's porosity, off in the
    // part as before.
    let (p, untrimmed) = porosity_job(&cube, "p", "pore", NumOrExpr::Num(0.6), Some("parametric"));
    assert!(p.report.porosity_trim.is_none());
    assert!((untrimmed - trim.trials[0].1).abs() < 1e-6, "{untrimmed}");
    // Near the curve's end the part cannot reach the target: the threshold stops at the
    // valid range's edge, and the run says so.
    let (o, written) = porosity_job(&cube, "p", "pore", NumOrExpr::Num(0.275), None);
    let trim = o.report.porosity_trim.as_ref().expect("trimmed");
    assert!(trim.clamped, "{trim:?}");
    assert!(
        written > 0.28 && written < trim.trials[0].1,
        "{written}: {trim:?}"
    );
    assert!(
        o.notes
            .iter()
            .any(|n| n.contains("out of reach in this part")),
        "{:?}",
        o.notes
    );

    // A solved sheet moves its thickness, a graded target its mean over the part.
    let ball = icosphere(9.0, 4);
    let (o, written) = porosity_job(&ball, "g", "sheet", NumOrExpr::Num(0.8), None);
    let trim = o.report.porosity_trim.as_ref().expect("trimmed");
    assert_eq!(trim.field, "sheet thickness");
    assert!(
        (written - 0.8).abs() < 2.0 * porospline::job::TRIM_TOLERANCE,
        "{written}: {trim:?}"
    );
    let graded = NumOrExpr::Expr("0.45 + 0.25*u".into());
    let (o, written) = porosity_job(&cube, "g", "pore", graded, None);
    let trim = o.report.porosity_trim.as_ref().expect("trimmed");
    assert!((trim.target - 0.575).abs() < 1e-3, "{trim:?}");
    assert!(
        (written - trim.target).abs() < 2.0 * porospline::job::TRIM_TOLERANCE,
        "{written}: {trim:?}"
    );
    // Still graded: the threshold rises along u.
    assert!(o.report.threshold_range[1] - o.report.threshold_range[0] > 0.5);
}

#[test]
fn a_filled_parts_pores_and_grading_are_measured_in_the_part_not_its_box() {
    use porospline::io::design_file::DesignSpec;
    use porospline::tdf::{NumOrExpr, PerAxis};
    // A ball in its box: the measure bounded the pores by the box, so the void outside the
    // ball counted as pores (median 5.1 mm, p90 15.7 mm for 4 mm cells of G pore 0.7, whose
    // unit cell's pores are 2.3 mm), and the porosity profile's end slabs, mostly outside
    // the ball, read 0.92 where the part has 0.70.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ball.stl");
    porospline::io::mesh_format::write_mesh(&icosphere(10.0, 4), &path, false).unwrap();
    for (k, budget) in [None, Some(0)].into_iter().enumerate() {
        let spec = DesignSpec {
            mesh: Some(path.clone()),
            cell_size: Some(PerAxis::One(4.0)),
            tpms: Some("g".into()),
            porosity: Some(NumOrExpr::Num(0.7)),
            voxel: Some(0.2),
            memory_budget: budget.map(|b: u64| b.to_string()),
            out: Some(dir.path().join(format!("out{k}.stl"))),
            ..DesignSpec::default()
        };
        let o = porospline::job::Job::new(&spec)
            .unwrap()
            .run(&|_, _, _| {})
            .unwrap();
        assert_eq!(o.report.memory.as_ref().unwrap().streamed, budget.is_some());
        let t = o.report.thickness.as_ref().expect("measured");
        // The unit cell's pore at this porosity (`tpms sizes`): 2.25-2.35 mm across.
        assert!(
            t.pore_mm.p90 < 3.0 && t.pore_mm.max < 4.0,
            "pores {:?}",
            t.pore_mm
        );
        let slabs = &t.porosity_profile.slabs;
        assert_eq!(slabs.len(), 5);
        for s in slabs {
            assert!((s.2 - o.report.porosity).abs() < 0.04, "{slabs:?}");
        }
        // The slabs span the ball, not its box.
        let axis = t.porosity_profile.axis;
        let (lo, hi) = (slabs[0].0, slabs[4].1);
        let part = o.report.part.as_ref().unwrap().bbox_mm;
        assert!((lo - part[0][axis]).abs() < 0.3 && (hi - part[1][axis]).abs() < 0.3);
    }
}
