//! Graded sheets (issue 10): a sheet's thickness as a field, a porosity on a sheet solved as
//! its thickness, graded sizes on sheets, the thickness field in TDF files, and refusals.

use porospline::io::design_file::DesignSpec;
use porospline::io::mesh_format::read_mesh;
use porospline::job::{Job, Outcome};
use porospline::tdf::{NumOrExpr, PerAxis, Threshold};

use super::common::{solid_at, Rng};

fn run(spec: DesignSpec) -> Result<Outcome, String> {
    let dir = tempfile::tempdir().unwrap();
    let spec = DesignSpec {
        structure: Some("sheet".into()),
        out: Some(dir.path().join("s.stl")),
        ..spec
    };
    Job::new(&spec)
        .and_then(|j| j.run(&|_, _, _| {}))
        .map_err(|e| e.to_string())
}

/// The design's porosity by Monte Carlo over the unit cube (uniform det J), from the formulas.
fn mc_porosity(d: &porospline::pipeline::Design, u_range: (f64, f64), n: usize) -> f64 {
    let mut rng = Rng(0x51ED_2701_A3C4_B5D6);
    let mut pore = 0usize;
    for _ in 0..n {
        let u = u_range.0 + (u_range.1 - u_range.0) * rng.next_f64();
        let p = [u, rng.next_f64(), rng.next_f64()];
        if !solid_at(d, p) {
            pore += 1;
        }
    }
    pore as f64 / n as f64
}

#[test]
fn sheet_porosity_targets_solve_the_thickness_and_are_met_on_the_mesh() {
    // Measured (mesh, 20 grid cells per unit cell): G 0.80 -> 0.7967 (t 0.620), 0.90 ->
    // 0.8974 (t 0.314); P 0.80 -> 0.7973 (t 0.704), 0.90 -> 0.9004 (t 0.346). The band is
    // centred on the minimal surface.
    for tpms in ["g", "p"] {
        for target in [0.8, 0.9] {
            let o = run(DesignSpec {
                tbss: Some("box:10,10,10".into()),
                tpms: Some(tpms.into()),
                cells: Some(PerAxis::One(4.0)),
                porosity: Some(NumOrExpr::Num(target)),
                voxel: Some(0.0),
                ..DesignSpec::default()
            })
            .unwrap();
            let r = &o.report;
            eprintln!(
                "{tpms} sheet porosity {target}: thickness {:?}, mesh {:.4}",
                r.sheet_thickness, r.porosity
            );
            assert!(r.check.ok, "{:?}", r.check);
            assert!(
                (r.porosity - target).abs() <= 0.01,
                "{tpms} {target}: {}",
                r.porosity
            );
            let t = r.sheet_thickness.expect("a solved thickness");
            let c = match o.design.threshold {
                Threshold::Constant(c) => c,
                ref other => panic!("{other:?}"),
            };
            assert!((c - 0.5 * t).abs() < 1e-12, "centred: C {c}, t {t}");
            assert!(
                r.sources["sheet_thickness"].ends_with("(porosity)"),
                "{:?}",
                r.sources
            );
        }
    }
}

#[test]
fn a_graded_thickness_grades_the_porosity_along_the_part() {
    // 0.2 to 0.8 along u, centred: the mesh's porosity matches the design's by Monte Carlo,
    // and the voxel profile falls from one end to the other (measured: 0.916 to 0.759 over
    // the five slabs against 0.917 and 0.763 by Monte Carlo in the end fifths).
    let o = run(DesignSpec {
        tbss: Some("box:20,10,10".into()),
        tpms: Some("g".into()),
        cells: Some(PerAxis::Three([8.0, 4.0, 4.0])),
        sheet_thickness: Some(NumOrExpr::Expr("0.2 + 0.6*u".into())),
        threshold: Some(NumOrExpr::Expr("0.1 + 0.3*u".into())),
        ..DesignSpec::default()
    })
    .unwrap();
    let r = &o.report;
    assert!(r.check.ok, "{:?}", r.check);
    let (_, [lo, hi]) = r.sheet_thickness_field.clone().expect("a graded sheet");
    assert!(
        (lo - 0.2).abs() < 0.01 && (hi - 0.8).abs() < 0.01,
        "{lo} {hi}"
    );
    let mc = mc_porosity(&o.design, (0.0, 1.0), 400_000);
    assert!(
        (r.porosity - mc).abs() < 0.006,
        "mesh {} vs MC {mc}",
        r.porosity
    );
    let profile = &r.thickness.as_ref().expect("the measure").porosity_profile;
    assert_eq!(profile.axis, 0);
    let p: Vec<f64> = profile.slabs.iter().map(|s| s.2).collect();
    assert!(p.windows(2).all(|w| w[1] < w[0]), "{p:?}");
    let (first, last) = (
        mc_porosity(&o.design, (0.0, 0.2), 200_000),
        mc_porosity(&o.design, (0.8, 1.0), 200_000),
    );
    eprintln!("graded sheet: profile {p:?}, Monte Carlo ends {first:.3} {last:.3}");
    assert!((p[0] - first).abs() < 0.02 && (p[4] - last).abs() < 0.02);
}

#[test]
fn a_graded_porosity_on_a_sheet_becomes_a_thickness_field() {
    // 0.75 + 0.15 u: each fifth of the box by Monte Carlo against the target's mean there
    // (measured within 0.006).
    let target = "0.75 + 0.15*u";
    let o = run(DesignSpec {
        tbss: Some("box:20,10,10".into()),
        tpms: Some("g".into()),
        cells: Some(PerAxis::Three([8.0, 4.0, 4.0])),
        porosity: Some(NumOrExpr::Expr(target.into())),
        voxel: Some(0.0),
        ..DesignSpec::default()
    })
    .unwrap();
    let r = &o.report;
    assert!(r.check.ok);
    assert!(r.sheet_thickness_field.is_some());
    assert!(r
        .tdf
        .as_ref()
        .unwrap()
        .method
        .starts_with("sheet thickness"));
    // A box has uniform det J: no correction, the cube's porosity is the part's.
    assert!(r.porosity_regions.is_none());
    for s in 0..5 {
        let (a, b) = (s as f64 / 5.0, (s + 1) as f64 / 5.0);
        let want = 0.75 + 0.15 * 0.5 * (a + b);
        let got = mc_porosity(&o.design, (a, b), 200_000);
        assert!((got - want).abs() < 0.01, "slab {s}: {got} vs {want}");
    }
    let mean = 0.75 + 0.15 * 0.5;
    assert!((r.porosity - mean).abs() < 0.01, "{}", r.porosity);
}

#[test]
fn a_graded_wall_thickness_on_a_sheet_grades_its_thickness() {
    // 0.25 to 0.45 mm walls along u of 2.5 mm cells: the mesh's median lies between
    // (measured 0.367 mm, the thickness field 0.86 to 1.52).
    let o = run(DesignSpec {
        tbss: Some("box:10,10,10".into()),
        tpms: Some("g".into()),
        cell_size: Some(PerAxis::One(2.5)),
        wall_thickness: Some(NumOrExpr::Expr("0.25 + 0.2*u".into())),
        voxel: Some(0.04),
        ..DesignSpec::default()
    })
    .unwrap();
    let r = &o.report;
    let (_, [lo, hi]) = r.sheet_thickness_field.clone().expect("graded");
    assert!(hi > lo + 0.05, "{lo} {hi}");
    let t = r.size_target.as_ref().unwrap();
    let m = t.achieved_mm.unwrap();
    eprintln!("graded sheet walls 0.25..0.45 mm: median {m:.3}, thickness {lo:.3}..{hi:.3}");
    assert!((0.25..=0.45).contains(&m), "{m}");
}

#[test]
fn a_graded_sheet_round_trips_through_its_tdf_file() {
    // The thickness field is saved after the TBSS and read back: the same mesh.
    let dir = tempfile::tempdir().unwrap();
    let first = DesignSpec {
        tbss: Some("bent-beam".into()),
        tpms: Some("d".into()),
        structure: Some("sheet".into()),
        cells: Some(PerAxis::Three([2.0, 2.0, 4.0])),
        sheet_thickness: Some(NumOrExpr::Expr("0.15 + 0.2*w".into())),
        threshold: Some(NumOrExpr::Expr("0.1 + 0.1*w".into())),
        resolution: Some(PerAxis::Three([24, 24, 48])),
        save_tdf: Some(dir.path().join("g.tdf")),
        out: Some(dir.path().join("a.ply")),
        voxel: Some(0.0),
        ..DesignSpec::default()
    };
    let a = Job::new(&first).unwrap().run(&|_, _, _| {}).unwrap();
    let text = std::fs::read_to_string(dir.path().join("g.tdf")).unwrap();
    assert!(text.contains("#porospline: sheet thickness field"));
    let b = Job::new(&DesignSpec {
        from: Some(dir.path().join("g.tdf")),
        resolution: Some(PerAxis::Three([24, 24, 48])),
        out: Some(dir.path().join("b.ply")),
        voxel: Some(0.0),
        ..DesignSpec::default()
    })
    .unwrap()
    .run(&|_, _, _| {})
    .unwrap();
    assert!(b.design.sheet_thickness.is_some());
    let (ma, mb) = (
        read_mesh(&dir.path().join("a.ply")).unwrap(),
        read_mesh(&dir.path().join("b.ply")).unwrap(),
    );
    assert_eq!(ma.triangles.len(), mb.triangles.len());
    let (ra, rb) = (&a.report, &b.report);
    assert!((ra.porosity - rb.porosity).abs() < 1e-12);
    // And the authors' reader stops before the block: everything up to the TBSS's last
    // knot vector is their layout (the block starts after it).
    let at = text.find("#porospline: sheet thickness field").unwrap();
    assert!(text[..at].contains("#knot vector in w-direction of TBSS"));
    // A porosity on that file solves a new thickness: the file's field gives way.
    let c = Job::new(&DesignSpec {
        from: Some(dir.path().join("g.tdf")),
        porosity: Some(NumOrExpr::Num(0.85)),
        out: Some(dir.path().join("c.ply")),
        ..DesignSpec::default()
    })
    .unwrap();
    // (bent-beam's det J is uniform: one thickness, no field.)
    assert!(c.design.sheet_thickness.is_none());
    let t = c.design.structure.thickness().unwrap();
    let want = porospline::tpms::PorosityCurve::new(
        porospline::tpms::TpmsKind::D,
        porospline::tpms::CURVE_SAMPLES,
    )
    .centred_sheet_porosity(t);
    assert!((want - 0.85).abs() < 1e-3, "{t}: {want}");
}

#[test]
fn bad_graded_sheets_are_refused_with_the_field_named() {
    for (spec, words) in [
        (
            DesignSpec {
                sheet_thickness: Some(NumOrExpr::Expr("0.2 + 0.1*u".into())),
                porosity: Some(NumOrExpr::Num(0.8)),
                ..DesignSpec::default()
            },
            "give the porosity or a graded sheet_thickness",
        ),
        (
            DesignSpec {
                sheet_thickness: Some(NumOrExpr::Expr("0.1 - 0.3*u".into())),
                ..DesignSpec::default()
            },
            "it must be a positive number everywhere",
        ),
        (
            DesignSpec {
                tpms: Some("i2y".into()),
                sheet_thickness: Some(NumOrExpr::Num(1.0)),
                tdf: Some(porospline::tdf::TdfSpec::new(
                    porospline::tdf::TdfMethod::Function("u".into()),
                )),
                ..DesignSpec::default()
            },
            "has no valid threshold",
        ),
        (
            DesignSpec {
                porosity: Some(NumOrExpr::Num(0.3)),
                ..DesignSpec::default()
            },
            "outside what a g sheet reaches",
        ),
    ] {
        let e = run(spec).unwrap_err();
        assert!(e.contains(words), "{e}");
    }
}
