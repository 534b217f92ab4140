//! Closed, manifold, oriented solids for every TPMS type and structure, across each valid
//! range and several resolutions; volumes against an independent Monte Carlo estimate.

use porospline::extract::{extract, ExtractBuffer, FieldSource, TpmsField};
use porospline::mesh::Mesh;
use porospline::pipeline::{generate, Design, GenerateOptions};
use porospline::tbss::builtin;
use porospline::tdf::Threshold;
use porospline::tpms::{AxisTrig, PeriodCoefficients, Structure, TpmsKind};

use super::common::Rng;

const KINDS: [TpmsKind; 4] = [TpmsKind::P, TpmsKind::D, TpmsKind::G, TpmsKind::Iwp];
const CELLS: [f64; 3] = [1.0, 2.0, 1.0];

fn structures() -> [Structure; 3] {
    [
        Structure::Pore,
        Structure::Rod,
        Structure::Sheet { thickness: 0.2 },
    ]
}

/// Monte Carlo estimate of the solid's volume fraction in the parameter cube, and its standard
/// error, straight from psi and C (no grid).
fn monte_carlo(kind: TpmsKind, structure: Structure, c: f64, n: usize) -> (f64, f64) {
    let mut rng = Rng(0x9E3779B97F4A7C15);
    let periods = PeriodCoefficients(CELLS);
    let mut hits = 0usize;
    for _ in 0..n {
        let [x, y, z] = periods.angles(rng.next_f64(), rng.next_f64(), rng.next_f64());
        if structure.is_solid(kind.psi(x, y, z) - c) {
            hits += 1;
        }
    }
    let p = hits as f64 / n as f64;
    (p, (p * (1.0 - p) / n as f64).sqrt())
}

fn design(kind: TpmsKind, structure: Structure, c: f64) -> Design {
    Design {
        tbss: builtin("unit-cube").unwrap(),
        tpms: kind,
        structure,
        periods: PeriodCoefficients(CELLS),
        sheet_thickness: None,
        part: None,
        threshold: Threshold::Constant(c),
    }
}

#[test]
fn all_types_structures_thresholds_and_resolutions_are_closed() {
    let resolutions: [[usize; 3]; 4] = [[20; 3], [37; 3], [64; 3], [31, 17, 25]];
    let mut cases = 0;
    let mut worst_scaled = 0.0f64;
    for kind in KINDS {
        for structure in structures() {
            let (lo, hi) = kind.valid_range(structure);
            for c in [lo, 0.5 * (lo + hi), hi, lo + 0.37 * (hi - lo)] {
                let (mc, sigma) = monte_carlo(kind, structure, c, 200_000);
                for res in resolutions {
                    let options = GenerateOptions {
                        resolution: res,
                        strict: true,
                        jacobian_samples: 3,
                        simplify: None,
                        keep_param_mesh: true,
                        round_to_f32: false,
                    };
                    let s = generate(&design(kind, structure, c), &options).unwrap();
                    let chk = s.param_mesh.as_ref().expect("kept").check();
                    let label = format!("{kind:?} {structure:?} C={c} N={res:?}");
                    assert!(chk.ok, "{label}: {chk:?}");
                    assert_eq!(chk.degenerate_triangles, 0, "{label}");
                    assert_eq!(chk.duplicate_vertices, 0, "{label}");
                    // The mapped mesh of the identity TBSS is the same solid.
                    assert!(s.report.closed, "{label}");
                    // Volume against Monte Carlo: the grid error shrinks like 1/N^2 (the level
                    // set is linearly interpolated), the Monte Carlo error is ~sigma.
                    let v = 1.0 - s.report.porosity_parametric;
                    let n = *res.iter().min().unwrap() as f64;
                    let tol = 60.0 / (n * n) + 5.0 * sigma;
                    let err = (v - mc).abs();
                    worst_scaled = worst_scaled.max((err - 5.0 * sigma).max(0.0) * n * n);
                    assert!(
                        err < tol,
                        "{label}: volume {v} vs Monte Carlo {mc} (tolerance {tol})"
                    );
                    cases += 1;
                }
            }
        }
    }
    eprintln!("{cases} cases; worst (error - 5 sigma) * N^2 = {worst_scaled:.2}");
}

/// A field that is exactly zero at many nodes: the threshold equals psi at chosen nodes, and
/// psi is exactly the same number at symmetric nodes.
#[test]
fn thresholds_that_hit_node_values_stay_manifold() {
    let n = 24;
    let periods = PeriodCoefficients(CELLS);
    for kind in KINDS {
        for structure in structures() {
            let (lo, hi) = kind.valid_range(structure);
            // A node value of psi inside the valid range, exactly as sampling computes it.
            let mut hit = None;
            'search: for i in 0..=n {
                for j in 0..=n {
                    for k in 0..=n {
                        let t = |x: usize, axis: usize| {
                            AxisTrig::new(
                                periods.angles(
                                    x as f64 / n as f64,
                                    x as f64 / n as f64,
                                    x as f64 / n as f64,
                                )[axis],
                            )
                        };
                        let v = kind.psi_trig(t(i, 0), t(j, 1), t(k, 2));
                        if v > lo + 0.1 && v < hi - 0.1 && (i + j + k) % 3 == 1 {
                            hit = Some(v);
                            break 'search;
                        }
                    }
                }
            }
            let c = hit.expect("a node value in range");
            let threshold = Threshold::Constant(c);
            let field = TpmsField::new(kind, periods, &threshold, [n; 3]);
            let mut zeros = 0;
            let mut plane = vec![0.0; (n + 1) * (n + 1)];
            for i in 0..=n {
                field.sample_plane(i, &mut plane);
                zeros += plane.iter().filter(|&&g| g == 0.0).count();
            }
            assert!(zeros > 0, "{kind:?}: no exact zero");
            let mut out = ExtractBuffer::default();
            extract(&field, [n; 3], &structure.levels(), &|_, _| {}, &mut out).unwrap();
            let m = Mesh::from(out);
            let chk = m.check();
            assert!(
                chk.ok,
                "{kind:?} {structure:?} C={c} ({zeros} exact zeros): {chk:?}"
            );
        }
    }
}

#[test]
fn curved_builtins_map_to_closed_outward_meshes() {
    for name in ["tube", "bent-beam", "ball"] {
        let d = Design {
            tbss: builtin(name).unwrap(),
            tpms: TpmsKind::G,
            structure: Structure::Sheet { thickness: 0.2 },
            periods: PeriodCoefficients([2.0, 3.0, 2.0]),
            sheet_thickness: None,
            part: None,
            threshold: Threshold::parse("-0.4 + 0.8*w").unwrap(),
        };
        let options = GenerateOptions {
            resolution: [30, 40, 30],
            strict: true,
            jacobian_samples: 21,
            simplify: None,
            keep_param_mesh: true,
            round_to_f32: false,
        };
        let s = generate(&d, &options).unwrap();
        assert!(s.report.check.ok, "{name}: {:?}", s.report.check);
        assert!(s.report.volume_solid > 0.0);
        let p = s.report.porosity;
        assert!(p > 0.0 && p < 1.0, "{name}: porosity {p}");
    }
}

#[test]
fn mirrored_solid_gets_its_winding_flipped() {
    let t = builtin("box:2,3,4").unwrap();
    let mirrored =
        porospline::tbss::Tbss::new(t.volume().map_control(|p| glam::DVec3::new(-p.x, p.y, p.z)))
            .unwrap();
    let d = Design {
        tbss: mirrored,
        ..design(TpmsKind::P, Structure::Pore, 0.2)
    };
    let options = GenerateOptions {
        resolution: [20; 3],
        strict: true,
        jacobian_samples: 5,
        simplify: None,
        keep_param_mesh: true,
        round_to_f32: false,
    };
    let mut s = generate(&d, &options).unwrap();
    assert!(s.report.check.ok, "{:?}", s.report.check);
    assert!((s.report.porosity - s.report.porosity_parametric).abs() < 1e-9);
    assert_eq!(
        s.mesh.positions.len(),
        s.param_mesh.as_ref().expect("kept").positions.len()
    );
    // Mapped in place, without the parameter mesh: the same mesh, bit for bit, and the same
    // report; dropping fragments then refuses, as it cannot update the parametric porosity.
    let mut alone = generate(
        &d,
        &GenerateOptions {
            keep_param_mesh: false,
            ..options
        },
    )
    .unwrap();
    assert!(alone.param_mesh.is_none());
    assert_eq!(alone.mesh.triangles, s.mesh.triangles);
    let bits = |m: &Mesh| -> Vec<[u64; 3]> {
        m.positions
            .iter()
            .map(|p| p.to_array().map(f64::to_bits))
            .collect()
    };
    assert_eq!(bits(&alone.mesh), bits(&s.mesh));
    alone.report.seconds = s.report.seconds;
    assert_eq!(alone.report, s.report);
    assert!(alone.drop_fragments(0.5).is_err());
    assert_eq!(alone.report, s.report);
    assert!(s.drop_fragments(0.5).is_ok());
}

#[test]
fn generate_beside_hands_on_the_mapped_mesh_before_its_check_with_the_final_volume() {
    // Left-handed, so that the winding is flipped before the mesh is handed on.
    let t = builtin("box:1,2,1").unwrap();
    let mirrored =
        porospline::tbss::Tbss::new(t.volume().map_control(|p| glam::DVec3::new(-p.x, p.y, p.z)))
            .unwrap();
    let d = Design {
        tbss: mirrored,
        ..design(TpmsKind::G, Structure::Pore, 0.3)
    };
    for keep_param_mesh in [false, true] {
        let options = GenerateOptions {
            resolution: [18, 24, 16],
            strict: true,
            jacobian_samples: 5,
            simplify: None,
            keep_param_mesh,
            round_to_f32: false,
        };
        let whole = generate(&d, &options).unwrap();
        let checked_here = std::sync::atomic::AtomicBool::new(false);
        let (s, seen, after) = porospline::pipeline::generate_beside(
            &d,
            &options,
            &|_: porospline::pipeline::Stage, _: usize, _: usize| {},
            |mesh, param_mesh, report| {
                (
                    mesh.clone(),
                    param_mesh.map(|m| m.triangles.len()),
                    report.clone(),
                )
            },
            |mesh, report| {
                checked_here.store(true, std::sync::atomic::Ordering::Relaxed);
                (mesh.triangles.len(), report.check.ok)
            },
        )
        .unwrap();
        let (mesh, param_triangles, unchecked) = seen;
        assert!(checked_here.into_inner());
        assert_eq!(after, (whole.mesh.triangles.len(), true));
        // The mesh handed on is the final one, bit for bit, winding flipped.
        assert_eq!(mesh.triangles, whole.mesh.triangles);
        let bits = |m: &Mesh| -> Vec<[u64; 3]> {
            m.positions
                .iter()
                .map(|p| p.to_array().map(f64::to_bits))
                .collect()
        };
        assert_eq!(bits(&mesh), bits(&whole.mesh));
        assert_eq!(bits(&s.mesh), bits(&whole.mesh));
        assert_eq!(
            param_triangles,
            keep_param_mesh.then_some(whole.mesh.triangles.len())
        );
        // Its report has the final volume, porosity and box; the check's counts come after.
        let r = &whole.report;
        assert_eq!(unchecked.volume_solid.to_bits(), r.volume_solid.to_bits());
        assert_eq!(unchecked.porosity.to_bits(), r.porosity.to_bits());
        assert_eq!(unchecked.bbox_mm, r.bbox_mm);
        assert_eq!(unchecked.cells, r.cells);
        assert_eq!(unchecked.threshold, r.threshold);
        assert_eq!(unchecked.check.triangles, 0);
        assert!(!unchecked.check.ok);
        // The scaffold is generate's.
        let mut report = s.report.clone();
        report.seconds = r.seconds;
        assert_eq!(&report, r);
    }
}

#[test]
fn extra_types_are_closed_across_their_derived_ranges() {
    for kind in [
        TpmsKind::Neovius,
        TpmsKind::FischerKochS,
        TpmsKind::Frd,
        TpmsKind::Lidinoid,
        TpmsKind::SplitP,
        TpmsKind::GAuthors,
        TpmsKind::I2Y,
        TpmsKind::TubularP,
        TpmsKind::TubularG,
    ] {
        for structure in structures() {
            let (lo, hi) = kind.valid_range(structure);
            for c in [lo, 0.5 * (lo + hi), hi] {
                let options = GenerateOptions {
                    resolution: [24, 30, 27],
                    strict: true,
                    jacobian_samples: 3,
                    simplify: None,
                    keep_param_mesh: true,
                    round_to_f32: false,
                };
                let s = generate(&design(kind, structure, c), &options).unwrap();
                let chk = s.param_mesh.as_ref().expect("kept").check();
                assert!(chk.ok, "{kind:?} {structure:?} C={c}: {chk:?}");
            }
        }
    }
}

#[test]
fn reports_are_the_same_bits_on_one_thread_and_on_two() {
    // A built TDF (filling method: curvature, Laplace solve, lspia-cg fit) and a generated
    // scaffold: every number but the timings must not depend on how work was split.
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let tbss = builtin("tube").unwrap();
                let spec = porospline::tdf::TdfSpec::new(porospline::tdf::TdfMethod::Fill(
                    porospline::tbss::curvature::CurvatureKind::Mean,
                ));
                let b = spec.build(&tbss, TpmsKind::D, Structure::Pore).unwrap();
                let mut tdf = b.report.clone();
                let d = Design {
                    tbss,
                    tpms: TpmsKind::D,
                    structure: Structure::Pore,
                    periods: PeriodCoefficients([2.0, 6.0, 2.0]),
                    sheet_thickness: None,
                    part: None,
                    threshold: b.into_threshold(),
                };
                let options = GenerateOptions {
                    resolution: [24, 72, 24],
                    ..GenerateOptions::default()
                };
                let mut report = generate(&d, &options).unwrap().report;
                tdf.seconds = 0.0;
                report.seconds = Default::default();
                (tdf, report)
            })
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.0, two.0, "TDF construction");
    assert_eq!(one.1, two.1, "scaffold report");
}

#[test]
fn a_porosity_target_on_a_tbss_is_trimmed_for_the_grid() {
    // The region correction holds a target on the exact solid; the grid rounds the surface,
    // the same in every cell: I-WP pore 0.6 in a box of whole cells gave 0.6047 on the mesh.
    // Two unit cells at the run's grid measure that, and the threshold moves by their offset.
    use porospline::io::design_file::DesignSpec;
    use porospline::job::Job;
    use porospline::tdf::{NumOrExpr, PerAxis};
    let dir = tempfile::tempdir().unwrap();
    let run = |space: Option<&str>| {
        let out = dir.path().join("box.stl");
        let spec = DesignSpec {
            tbss: Some("box:30,20,10".into()),
            cells: Some(PerAxis::Three([8.0, 5.0, 3.0])),
            tpms: Some("iwp".into()),
            porosity: Some(NumOrExpr::Num(0.6)),
            porosity_space: space.map(Into::into),
            voxel: Some(0.0),
            out: Some(out.clone()),
            ..DesignSpec::default()
        };
        let o = Job::new(&spec).unwrap().run(&|_, _, _| {}).unwrap();
        let m = porospline::io::mesh_format::read_mesh(&out).unwrap();
        (o, 1.0 - m.signed_volume() / 6000.0)
    };
    let (o, written) = run(None);
    let trim = o.report.porosity_trim.as_ref().expect("trimmed");
    assert!(trim.trials_on.contains("unit cells"), "{trim:?}");
    assert!(trim.offset < 0.0, "{trim:?}");
    assert!((written - 0.6).abs() < 0.002, "{written}: {trim:?}");
    let (p, untrimmed) = run(Some("parametric"));
    assert!(p.report.porosity_trim.is_none());
    assert!(untrimmed - 0.6 > 0.003, "{untrimmed}");
    // Where the region correction leaves the exact solid short of the target (a box has no
    // regions to correct: the residual is set by hand), the cells aim past the curve by it.
    let spec = DesignSpec {
        tbss: Some("box:30,20,10".into()),
        cells: Some(PerAxis::Three([8.0, 5.0, 3.0])),
        tpms: Some("iwp".into()),
        porosity: Some(NumOrExpr::Num(0.6)),
        voxel: Some(0.0),
        out: Some(dir.path().join("residual.stl")),
        ..DesignSpec::default()
    };
    let mut job = Job::new(&spec).unwrap();
    assert_eq!(job.trim.as_ref().map(|t| t.residual), Some(0.0));
    job.trim.as_mut().unwrap().residual = 0.01;
    let o = job.run(&|_, _, _| {}).unwrap();
    assert!(
        (o.report.porosity - 0.61).abs() < 0.002,
        "{}",
        o.report.porosity
    );
}

#[test]
fn a_trimmed_sheet_saved_as_a_tdf_file_regenerates_the_same_mesh() {
    // The trim moved a solved sheet's thickness and replaced its spline threshold by a
    // constant, which a TDF file cannot hold: the run was refused after its trials.
    use porospline::io::design_file::DesignSpec;
    use porospline::job::Job;
    use porospline::tdf::{NumOrExpr, PerAxis};
    let dir = tempfile::tempdir().unwrap();
    let (a, b, tdf) = (
        dir.path().join("a.stl"),
        dir.path().join("b.stl"),
        dir.path().join("a.tdf"),
    );
    let spec = DesignSpec {
        tbss: Some("box:20,20,20".into()),
        cells: Some(PerAxis::One(2.0)),
        tpms: Some("g".into()),
        structure: Some("sheet".into()),
        porosity: Some(NumOrExpr::Num(0.8)),
        resolution: Some(PerAxis::One(40)),
        voxel: Some(0.0),
        out: Some(a.clone()),
        save_tdf: Some(tdf.clone()),
        ..DesignSpec::default()
    };
    let o = Job::new(&spec).unwrap().run(&|_, _, _| {}).unwrap();
    let trim = o.report.porosity_trim.as_ref().expect("trimmed");
    assert_ne!(trim.offset, 0.0, "{trim:?}");
    let again = DesignSpec {
        from: Some(tdf),
        resolution: Some(PerAxis::One(40)),
        voxel: Some(0.0),
        out: Some(b.clone()),
        ..DesignSpec::default()
    };
    Job::new(&again).unwrap().run(&|_, _, _| {}).unwrap();
    assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap());
}
