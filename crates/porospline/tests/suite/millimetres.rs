//! Sizes in millimetres (issue 9): unit, scale and size give the requested bounding box
//! measured on the written mesh; cell size gives the expected cell counts; the thickness
//! measure against closed forms; pore size and wall thickness targets; printability minimums;
//! the resolution chosen by porosity error.

use porospline::io::design_file::DesignSpec;
use porospline::io::mesh_format::read_mesh;
use porospline::job::Job;
use porospline::tdf::{NumOrExpr, PerAxis};

fn run(spec: DesignSpec) -> (porospline::job::Outcome, porospline::mesh::Mesh) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("a.ply");
    let spec = DesignSpec {
        tpms: Some("p".into()),
        structure: Some("pore".into()),
        threshold: Some(NumOrExpr::Num(0.0)),
        out: Some(out.clone()),
        ..spec
    };
    let outcome = Job::new(&spec).unwrap().run(&|_, _, _| {}).unwrap();
    let mesh = read_mesh(&out).unwrap();
    (outcome, mesh)
}

fn extents(m: &porospline::mesh::Mesh) -> [f64; 3] {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in &m.positions {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    [0, 1, 2].map(|a| hi[a] - lo[a])
}

fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    a.iter()
        .zip(&b)
        .all(|(x, y)| (x - y).abs() <= tol * y.abs().max(1.0))
}

#[test]
fn unit_scale_and_size_give_the_bounding_box_asked_for() {
    // The written file holds 32-bit floats: 1e-6 relative.
    let (o, m) = run(DesignSpec {
        tbss: Some("box:1,2,3".into()),
        unit: Some("cm".into()),
        cells: Some(PerAxis::One(1.0)),
        ..DesignSpec::default()
    });
    assert!(
        close(extents(&m), [10.0, 20.0, 30.0], 1e-6),
        "{:?}",
        extents(&m)
    );
    assert_eq!(o.report.scale_to_mm, Some(10.0));
    let (_, m) = run(DesignSpec {
        tbss: Some("box:1,2,3".into()),
        unit: Some("in".into()),
        scale: Some(2.0),
        cells: Some(PerAxis::One(1.0)),
        ..DesignSpec::default()
    });
    assert!(
        close(extents(&m), [50.8, 101.6, 152.4], 1e-6),
        "{:?}",
        extents(&m)
    );
    // --size on a curved solid: the longest side of the mesh's box, measured.
    let (o, m) = run(DesignSpec {
        tbss: Some("tube".into()),
        size: Some(25.0),
        cells: Some(PerAxis::Three([1.0, 4.0, 1.0])),
        ..DesignSpec::default()
    });
    let e = extents(&m);
    assert!(
        (e.iter().copied().fold(0.0, f64::max) - 25.0).abs() < 1e-5,
        "{e:?}"
    );
    let [lo, hi] = o.report.bbox_mm;
    assert!((hi[0] - lo[0] - 25.0).abs() < 1e-9, "{lo:?} {hi:?}");
    // The report's volumes follow the scale: tube's default is 40 mm wide, so (25/40)^3.
    let v = o.report.volume_tbss;
    let want = 0.5 * std::f64::consts::PI * (20.0f64.powi(2) - 10.0f64.powi(2)) * 10.0;
    assert!(
        (v - want * (25.0f64 / 40.0).powi(3)).abs() < 1e-3 * v,
        "{v}"
    );
}

#[test]
fn cell_size_gives_cell_counts_from_the_solids_lengths() {
    let (o, _) = run(DesignSpec {
        tbss: Some("box:20,10,10".into()),
        cell_size: Some(PerAxis::One(2.5)),
        ..DesignSpec::default()
    });
    let r = &o.report;
    assert_eq!(r.cells, [8.0, 4.0, 4.0]);
    assert!(
        close(r.cell_size_mm.mean, [2.5; 3], 1e-12),
        "{:?}",
        r.cell_size_mm
    );
    assert_eq!(r.resolution, [160, 80, 80]);
    assert_eq!(r.samples_per_cell, [20.0; 3]);
    // tube 10..20 mm, half a turn, 10 high: radial 10 mm, mean arc 15 pi = 47.1 mm, height 10.
    let (o, _) = run(DesignSpec {
        tbss: Some("tube".into()),
        cell_size: Some(PerAxis::One(5.0)),
        ..DesignSpec::default()
    });
    let r = &o.report;
    assert_eq!(r.cells, [2.0, 9.0, 2.0]);
    let c = r.cell_size_mm;
    assert!(
        (c.mean[1] - 15.0 * std::f64::consts::PI / 9.0).abs() < 0.01,
        "{c:?}"
    );
    // Arcs at radii 11 and 19 (the 5 lines' outermost midpoints) bound the spread.
    assert!(c.min[1] < c.mean[1] && c.mean[1] < c.max[1], "{c:?}");
    assert!((c.max[1] / c.min[1] - 19.0 / 11.0).abs() < 0.01, "{c:?}");
}

#[test]
fn a_part_under_a_millimetre_is_warned_about() {
    let (o, _) = run(DesignSpec {
        tbss: Some("box:0.08,0.05,0.05".into()),
        cells: Some(PerAxis::One(1.0)),
        ..DesignSpec::default()
    });
    let w = o.report.warnings();
    assert!(w.iter().any(|w| w.contains("under 1 mm")), "{w:?}");
}

/// A closed polygonal prism (rod) of `sides` sides, radius `r`, along z from 0 to `len`.
fn rod(r: f64, len: f64, sides: usize) -> porospline::mesh::Mesh {
    use glam::DVec3;
    let mut m = porospline::mesh::Mesh::default();
    for z in [0.0, len] {
        for s in 0..sides {
            let a = std::f64::consts::TAU * s as f64 / sides as f64;
            m.positions.push(DVec3::new(r * a.cos(), r * a.sin(), z));
        }
    }
    m.positions.push(DVec3::new(0.0, 0.0, 0.0));
    m.positions.push(DVec3::new(0.0, 0.0, len));
    let (c0, c1) = (2 * sides as u32, 2 * sides as u32 + 1);
    for s in 0..sides as u32 {
        let t = (s + 1) % sides as u32;
        let n = sides as u32;
        m.triangles.push([s, t, t + n]);
        m.triangles.push([s, t + n, s + n]);
        m.triangles.push([c0, t, s]);
        m.triangles.push([c1, s + n, t + n]);
    }
    m
}

/// A UV sphere of radius `r`.
fn ball(r: f64, n: usize) -> porospline::mesh::Mesh {
    use glam::DVec3;
    let mut m = porospline::mesh::Mesh::default();
    m.positions.push(DVec3::new(0.0, 0.0, r));
    for i in 1..n {
        let th = std::f64::consts::PI * i as f64 / n as f64;
        for j in 0..2 * n {
            let ph = std::f64::consts::PI * j as f64 / n as f64;
            m.positions
                .push(r * DVec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()));
        }
    }
    m.positions.push(DVec3::new(0.0, 0.0, -r));
    let ring = |i: usize, j: usize| (1 + (i - 1) * 2 * n + j % (2 * n)) as u32;
    let last = m.positions.len() as u32 - 1;
    for j in 0..2 * n {
        m.triangles.push([0, ring(1, j), ring(1, j + 1)]);
        m.triangles.push([last, ring(n - 1, j + 1), ring(n - 1, j)]);
    }
    for i in 1..n - 1 {
        for j in 0..2 * n {
            m.triangles
                .push([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)]);
            m.triangles
                .push([ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)]);
        }
    }
    m
}

#[test]
fn local_thickness_of_rods_and_balls_is_their_diameter() {
    use porospline::mesh::thickness::measure;
    // The part: a box just around the shapes (its void is measured too).
    let part = porospline::mesh::thickness::part_surface(
        &porospline::tbss::builtin("box:3,3,7").unwrap(),
        2,
    );
    let moved = |mut m: porospline::mesh::Mesh| {
        for p in &mut m.positions {
            *p += glam::DVec3::new(1.5, 1.5, 0.5);
        }
        m
    };
    // The stated accuracy: 1.6 voxels of the diameter, below (a ball centred on a voxel centre
    // is up to 0.87 voxel off the medial axis). The rod's axis and the ball's centre lie on
    // voxel corners here: the worst case (measured: rod 0.943 mm, ball 1.855 mm).
    // A 1 mm rod, 0.05 mm voxels (20 across): every voxel's ball is the rod's cross-section.
    let (t, _) = measure(&moved(rod(0.5, 6.0, 96)), &part, 0.05, Default::default());
    assert!((t.wall_mm.median - 1.0).abs() <= 0.08, "{:?}", t.wall_mm);
    assert!((t.wall_mm.p10 - 1.0).abs() <= 0.08, "{:?}", t.wall_mm);
    // A 2 mm ball at 0.1 mm voxels.
    let mut b = moved(ball(1.0, 48));
    for p in &mut b.positions {
        p.z += 1.0;
    }
    let (t, _) = measure(&b, &part, 0.1, Default::default());
    assert!((t.wall_mm.median - 2.0).abs() <= 0.16, "{:?}", t.wall_mm);
    assert!((t.wall_mm.max - 2.0).abs() <= 0.16, "{:?}", t.wall_mm);
}

#[test]
fn a_part_smaller_than_a_cell_is_measured_in_voxels_of_its_own_size() {
    // A 0.6 mm ball filled with 1 mm cells: the automatic voxels follow the part, not the
    // cell (3 mm cells' 0.1 mm voxels made 6 across it: no pore resolved, and a refinement to
    // the voxel cap that took 35 s on 24 triangles). The medians agree with a measure at half
    // those voxels, given explicitly. (With 3 mm cells the ball lies in one wall; its void is
    // the film the grid leaves under the surface, which is not pore: none is reported.)
    let dir = tempfile::tempdir().unwrap();
    let part = dir.path().join("ball.stl");
    porospline::io::mesh_format::write_mesh(&porospline::part::icosphere(0.3, 3), &part, false)
        .unwrap();
    let measured_in = |cell: f64, voxel: Option<f64>| {
        let spec = DesignSpec {
            mesh: Some(part.clone()),
            cell_size: Some(PerAxis::One(cell)),
            tpms: Some("g".into()),
            structure: Some("pore".into()),
            threshold: Some(NumOrExpr::Num(0.0)),
            voxel,
            out: Some(dir.path().join("a.stl")),
            ..DesignSpec::default()
        };
        let o = Job::new(&spec).unwrap().run(&|_, _, _| {}).unwrap();
        o.report.thickness.unwrap()
    };
    let measured = |voxel: Option<f64>| measured_in(1.0, voxel);
    let auto = measured(None);
    // The part is filled in its box grown by 2 % (0.612 mm).
    assert!(auto.voxel_mm <= 0.62 / 30.0, "{}", auto.voxel_mm);
    assert_eq!(
        auto.wall_voxel_mm, auto.voxel_mm,
        "no refinement past the part's voxels"
    );
    let fine = measured(Some(auto.voxel_mm / 2.0));
    for (a, f) in [
        (auto.wall_mm.median, fine.wall_mm.median),
        (auto.pore_mm.median, fine.pore_mm.median),
    ] {
        assert!(f > 0.05 && (a - f).abs() <= 0.1 * f, "{a} vs {f}");
    }
    // The film under the surface of a ball in one wall is no pore (it measured two voxels,
    // then one at half the voxels).
    for voxel in [None, Some(auto.voxel_mm / 2.0)] {
        let wall = measured_in(3.0, voxel);
        assert_eq!(wall.pore_mm.max, 0.0, "{:?}", wall.pore_mm);
        assert!(wall.wall_mm.median > 0.4, "{:?}", wall.wall_mm);
    }
}

#[test]
fn a_solid_cube_voxelizes_whole_at_any_voxel_size() {
    // All material (P pore with C below psi's minimum): a 4 mm cube whose faces carry
    // vertices every 0.5 mm, so some rays pass within 1e-7 mm of mesh edges. A rounding slip
    // once dropped such a column and halved the measured thickness.
    use porospline::pipeline::{generate, Design, GenerateOptions};
    let s = generate(
        &Design {
            tbss: porospline::tbss::builtin("box:4,4,4").unwrap(),
            tpms: porospline::tpms::TpmsKind::P,
            structure: porospline::tpms::Structure::Pore,
            periods: porospline::tpms::PeriodCoefficients([1.0; 3]),
            sheet_thickness: None,
            part: None,
            threshold: porospline::tdf::Threshold::Constant(-3.5),
        },
        &GenerateOptions {
            resolution: [8; 3],
            ..GenerateOptions::default()
        },
    )
    .unwrap();
    let part = porospline::mesh::thickness::part_surface(
        &porospline::tbss::builtin("box:4,4,4").unwrap(),
        4,
    );
    for h in [0.08, 0.1, 0.12, 0.2] {
        let (t, _) = porospline::mesh::thickness::measure(&s.mesh, &part, h, Default::default());
        let across = (4.0f64 / h).round();
        assert_eq!(t.wall_mm.voxels as f64, across.powi(3), "{h}");
        assert!(
            (t.wall_mm.max - 4.0).abs() <= 1.5 * h,
            "{h}: {:?}",
            t.wall_mm
        );
    }
}

#[test]
fn min_wall_flags_a_thin_sheet_and_strict_refuses_it() {
    let dir = tempfile::tempdir().unwrap();
    let spec = DesignSpec {
        tbss: Some("box:10,10,10".into()),
        tpms: Some("g".into()),
        structure: Some("sheet".into()),
        cells: Some(PerAxis::One(2.0)),
        threshold: Some(NumOrExpr::Num(0.0)),
        min_wall: Some(0.8),
        out: Some(dir.path().join("s.stl")),
        ..DesignSpec::default()
    };
    let o = Job::new(&spec).unwrap().run(&|_, _, _| {}).unwrap();
    let t = o.report.thickness.unwrap();
    // The default sheet (eps 0.2) of 5 mm cells has walls of about 0.1 to 0.2 mm.
    assert!(t.wall_mm.p90 < 0.3, "{:?}", t.wall_mm);
    assert_eq!(t.thin_walls.unwrap().fraction, 1.0);
    // A P pore structure of the same cells has walls of about 2 mm: hardly any under 0.3 mm.
    let p = Job::new(&DesignSpec {
        tpms: Some("p".into()),
        structure: Some("pore".into()),
        min_wall: Some(0.3),
        out: Some(dir.path().join("p.stl")),
        ..spec.clone()
    })
    .unwrap()
    .run(&|_, _, _| {})
    .unwrap();
    let v = p.report.thickness.unwrap().thin_walls.unwrap();
    assert!(v.fraction < 0.02, "{v:?}");
    // The mesh is written beside the measure: refused, held or streamed, nothing is left.
    for budget in ["64T", "0"] {
        let strict = DesignSpec {
            strict: Some(true),
            out: Some(dir.path().join("strict.stl")),
            param_out: Some(dir.path().join("strict-param.ply")),
            memory_budget: Some(budget.into()),
            ..spec.clone()
        };
        let e = Job::new(&strict).unwrap().run(&|_, _, _| {}).unwrap_err();
        assert!(
            e.to_string()
                .contains("100.00% of the walls thinner than 0.8 mm"),
            "{budget}: {e}"
        );
        let mut left: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left, ["p.stl", "s.stl"], "{budget}");
    }
}

#[test]
fn auto_resolution_meets_its_tolerance_against_a_fine_grid() {
    // A graded gyroid sheet in the tube (the embedded default before), whose porosity moves with the
    // grid (0.9278, 0.9319, 0.9338 at 8, 12, 18 per cell); the reference is 40 grid cells per
    // unit cell (measured: auto picks 15.8 per cell and 0.9334, the reference is 0.9348).
    let dir = tempfile::tempdir().unwrap();
    let spec = DesignSpec {
        tbss: Some("tube".into()),
        tpms: Some("g".into()),
        structure: Some("sheet".into()),
        cells: Some(PerAxis::Three([2.0, 8.0, 2.0])),
        threshold: Some(NumOrExpr::Expr("-0.5 + 1.2*v".into())),
        voxel: Some(0.0),
        out: Some(dir.path().join("a.stl")),
        ..DesignSpec::default()
    };
    let tolerance = 0.002;
    let auto = Job::new(&DesignSpec {
        auto_resolution: Some(true),
        porosity_tolerance: Some(tolerance),
        ..spec.clone()
    })
    .unwrap();
    let a = auto.auto_resolution.clone().unwrap();
    assert!(a.estimated_error <= tolerance * 1.0001, "{a:?}");
    assert!((1.0..3.0).contains(&a.order), "{a:?}");
    let p_auto = auto.run(&|_, _, _| {}).unwrap().report.porosity;
    let reference = Job::new(&DesignSpec {
        resolution: Some(PerAxis::Three([80, 320, 80])),
        out: Some(dir.path().join("r.stl")),
        ..spec
    })
    .unwrap()
    .run(&|_, _, _| {})
    .unwrap()
    .report
    .porosity;
    assert!(
        (p_auto - reference).abs() <= tolerance,
        "auto {p_auto} at {:?}, reference {reference}",
        a.resolution
    );
    assert!(a.samples_per_cell > 12.0, "{a:?}");
    assert!((a.extrapolated_porosity - reference).abs() < (p_auto - reference).abs());
}

#[test]
fn the_preview_can_be_coloured_by_wall_thickness() {
    let dir = tempfile::tempdir().unwrap();
    let o = Job::new(&DesignSpec {
        tbss: Some("box:20,10,10".into()),
        tpms: Some("p".into()),
        structure: Some("pore".into()),
        cells: Some(PerAxis::Three([4.0, 2.0, 2.0])),
        threshold: Some(NumOrExpr::Expr("-0.6 + 1.2*u".into())),
        preview: Some(dir.path().join("p.png")),
        preview_color: Some("thickness".into()),
        out: Some(dir.path().join("a.stl")),
        ..DesignSpec::default()
    })
    .unwrap()
    .run(&|_, _, _| {})
    .unwrap();
    let note = o
        .notes
        .iter()
        .find(|n| n.contains("coloured by wall thickness"))
        .unwrap();
    assert!(note.contains("purple") && note.contains("yellow"), "{note}");
    assert!(dir.path().join("p.png").metadata().unwrap().len() > 10_000);
    assert_eq!(porospline::mesh::render::ramp(0.0), [68, 1, 84]);
    assert_eq!(porospline::mesh::render::ramp(1.0), [253, 231, 37]);
}

/// A 10 mm box of 2.5 mm cells with the design `spec` adds, run; the size target's report.
fn size_run(spec: DesignSpec) -> Result<porospline::pipeline::SizeTargetReport, String> {
    let dir = tempfile::tempdir().unwrap();
    let spec = DesignSpec {
        tbss: Some("box:10,10,10".into()),
        tpms: Some("g".into()),
        cell_size: Some(PerAxis::One(2.5)),
        out: Some(dir.path().join("s.stl")),
        ..spec
    };
    let job = Job::new(&spec).map_err(|e| e.to_string())?;
    let o = job.run(&|_, _, _| {}).map_err(|e| e.to_string())?;
    Ok(o.report.size_target.expect("a size target"))
}

#[test]
fn pore_size_and_wall_thickness_targets_are_met_within_ten_percent_on_a_box() {
    // Measured: pore -0.3 %, wall +0.0 %, rod pore +1.1 %, sheet pore -0.1 %, sheet wall
    // -2.8 % (0.04 mm voxels for the sheet's walls).
    for (structure, pore, wall) in [
        ("pore", Some(0.9), None),
        ("pore", None, Some(1.0)),
        ("rod", Some(1.2), None),
        ("sheet", Some(0.8), None),
        ("sheet", None, Some(0.3)),
    ] {
        let t = size_run(DesignSpec {
            structure: Some(structure.into()),
            pore_size: pore.map(NumOrExpr::Num),
            wall_thickness: wall.map(NumOrExpr::Num),
            ..DesignSpec::default()
        })
        .unwrap();
        let target = pore.or(wall).unwrap();
        assert_eq!(t.target_mm, [target, target]);
        assert!((t.cell_mm - 2.5).abs() < 1e-9, "{t:?}");
        let achieved = t.achieved_mm.unwrap();
        let e = t.relative_error.unwrap();
        assert!((achieved - target) / target == e);
        assert!(e.abs() <= 0.10, "{structure}: {t:?}");
    }
}

#[test]
fn a_graded_pore_size_grades_the_threshold_and_targets_out_of_reach_are_refused() {
    // 0.8 mm pores at u = 0 growing to 1.3 mm at u = 1: the measured median lies between.
    let t = size_run(DesignSpec {
        structure: Some("pore".into()),
        pore_size: Some(NumOrExpr::Expr("0.8 + 0.5*u".into())),
        ..DesignSpec::default()
    })
    .unwrap();
    assert_eq!(t.target_mm, [0.8, 1.3]);
    assert!(t.relative_error.is_none());
    let a = t.achieved_mm.unwrap();
    assert!(a > 0.85 && a < 1.25, "{t:?}");
    // Out of reach: the message gives what the type reaches at this cell size.
    let e = size_run(DesignSpec {
        structure: Some("pore".into()),
        pore_size: Some(NumOrExpr::Num(0.3)),
        ..DesignSpec::default()
    })
    .unwrap_err();
    assert!(
        e.contains("outside what g pore reaches with 2.500 mm cells"),
        "{e}"
    );
    let e = size_run(DesignSpec {
        structure: Some("pore".into()),
        pore_size: Some(NumOrExpr::Expr("0.3 + u".into())),
        ..DesignSpec::default()
    })
    .unwrap_err();
    assert!(
        e.contains("pore size 0.3 mm at u,v,w = [0.0, 0.0, 0.0]"),
        "{e}"
    );
    // A target with a threshold, or with a sheet thickness, or without the measure that
    // checks it, is refused (a graded size on a sheet grades its thickness: tests/suite/sheets).
    for (spec, words) in [
        (
            DesignSpec {
                structure: Some("sheet".into()),
                sheet_thickness: Some(NumOrExpr::Num(0.3)),
                wall_thickness: Some(NumOrExpr::Num(0.3)),
                ..DesignSpec::default()
            },
            "not both",
        ),
        (
            DesignSpec {
                structure: Some("pore".into()),
                threshold: Some(NumOrExpr::Num(0.1)),
                pore_size: Some(NumOrExpr::Num(0.9)),
                ..DesignSpec::default()
            },
            "give one of",
        ),
        (
            DesignSpec {
                structure: Some("pore".into()),
                voxel: Some(0.0),
                pore_size: Some(NumOrExpr::Num(0.9)),
                ..DesignSpec::default()
            },
            "voxel = 0",
        ),
    ] {
        let e = size_run(spec).unwrap_err();
        assert!(e.contains(words), "{e}");
    }
}

#[test]
fn a_graded_porosity_target_is_kept_not_stretched_over_the_valid_range() {
    // 0.65 to 0.70 along u: the mean is 0.675 (before the fix the thresholds were mapped onto
    // the whole valid range, and the porosity came out 0.5).
    let dir = tempfile::tempdir().unwrap();
    let o = Job::new(&DesignSpec {
        tbss: Some("box:10,10,10".into()),
        tpms: Some("g".into()),
        structure: Some("pore".into()),
        cells: Some(PerAxis::One(3.0)),
        porosity: Some(NumOrExpr::Expr("0.65 + 0.05*u".into())),
        voxel: Some(0.0),
        out: Some(dir.path().join("p.stl")),
        ..DesignSpec::default()
    })
    .unwrap()
    .run(&|_, _, _| {})
    .unwrap();
    let p = o.report.porosity;
    assert!((p - 0.675).abs() < 0.01, "{p}");
}
