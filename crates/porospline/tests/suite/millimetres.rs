//! Sizes in millimetres (issue 9, the parts done): unit, scale and size give the requested
//! bounding box measured on the written mesh; cell size gives the expected cell counts.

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
    assert_eq!(o.scaffold.report.scale_to_mm, Some(10.0));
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
    let [lo, hi] = o.scaffold.report.bbox_mm;
    assert!((hi[0] - lo[0] - 25.0).abs() < 1e-9, "{lo:?} {hi:?}");
    // The report's volumes follow the scale: tube's default is 40 mm wide, so (25/40)^3.
    let v = o.scaffold.report.volume_tbss;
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
    let r = &o.scaffold.report;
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
    let r = &o.scaffold.report;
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
    let w = o.scaffold.report.warnings();
    assert!(w.iter().any(|w| w.contains("under 1 mm")), "{w:?}");
}
