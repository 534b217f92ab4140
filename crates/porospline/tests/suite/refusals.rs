//! A run ends with a complete, checked result or a refusal that changes nothing on disk:
//! the library side of issue 8 (the command line's table of bad inputs is in the CLI tests).

use std::path::Path;

use glam::DVec3;
use porospline::bspline::KnotVector;
use porospline::io::design_file::DesignSpec;
use porospline::io::mesh_format::read_mesh;
use porospline::job::{Job, JobError, Layer};
use porospline::pipeline::{generate, Design, GenerateOptions, PipelineError};
use porospline::tbss::{builtin, Tbss, TbssError};
use porospline::tdf::{NumOrExpr, PerAxis, Threshold};
use porospline::tpms::{PeriodCoefficients, Structure, TpmsKind};

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn spec_in(dir: &Path) -> DesignSpec {
    DesignSpec {
        tbss: Some("box:2,2,2".into()),
        tpms: Some("p".into()),
        structure: Some("pore".into()),
        cells: Some(PerAxis::One(2.0)),
        out: Some(dir.join("a.stl")),
        ..DesignSpec::default()
    }
}

#[test]
fn an_explicit_design_takes_neutral_defaults_and_says_where_each_value_came_from() {
    let dir = tempfile::tempdir().unwrap();
    let layers = [
        Layer {
            label: "design file d.toml".into(),
            file: None,
            spec: DesignSpec {
                tpms: Some("d".into()),
                ..spec_in(dir.path())
            },
        },
        Layer {
            label: "flag".into(),
            file: None,
            spec: DesignSpec {
                cells: Some(PerAxis::Three([2.0, 3.0, 1.0])),
                ..DesignSpec::default()
            },
        },
    ];
    let job = Job::layered(&layers).unwrap();
    // Not the embedded default's graded porosity and 40x200x40 grid.
    assert!(matches!(job.design.threshold, Threshold::Constant(c) if c == 0.0));
    assert_eq!(job.options.resolution, [40, 60, 20]);
    let s = job.sources.clone();
    assert_eq!(s["tpms"], "design file d.toml");
    assert_eq!(s["cells"], "flag");
    assert_eq!(s["threshold"], "neutral default");
    assert_eq!(
        s["resolution"],
        "20 grid cells per unit cell, at most 200^3 in all"
    );
    let outcome = job.run(&|_, _, _| {}).unwrap();
    assert_eq!(outcome.report.sources, s);
    assert!(outcome.defects.is_empty());
    assert_eq!(files_in(dir.path()), ["a.stl"]);
    // No design field at all: the embedded default, said so.
    let job = Job::new(&DesignSpec {
        out: Some(dir.path().join("b.stl")),
        ..DesignSpec::default()
    })
    .unwrap();
    assert_eq!(job.options.resolution, [40, 200, 40]);
    assert_eq!(job.sources["threshold"], "embedded default design");
}

#[test]
fn outputs_that_collide_or_cannot_be_written_are_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let input = d.join("in.xml");
    porospline::io::gismo::write(&builtin("box:1,1,1").unwrap(), &input).unwrap();
    let before = files_in(d);
    let cases: Vec<(DesignSpec, &str)> = vec![
        (
            DesignSpec {
                report: Some(d.join("a.stl")),
                ..spec_in(d)
            },
            "report",
        ),
        (
            DesignSpec {
                param_out: Some(d.join("./a.stl")),
                ..spec_in(d)
            },
            "same file",
        ),
        (
            DesignSpec {
                tbss: Some(input.to_string_lossy().into_owned()),
                out: Some(input.with_extension("stl")),
                save_tdf: Some(d.join("x.tdf")),
                report: Some(d.join("x.tdf").with_extension("json")),
                preview: Some(d.join("p.jpg")),
                ..spec_in(d)
            },
            "PNG",
        ),
        (
            DesignSpec {
                out: Some(d.join("m.ply")),
                ascii: Some(true),
                ..spec_in(d)
            },
            "ASCII output is STL only",
        ),
        (
            DesignSpec {
                out: Some(d.join("no/such/folder/a.stl")),
                ..spec_in(d)
            },
            "no/such/folder",
        ),
        (
            DesignSpec {
                out: Some(d.to_path_buf()),
                ..spec_in(d)
            },
            "is a folder: name the file in it",
        ),
        (
            DesignSpec {
                out: Some(d.join("sub.stl")),
                ..spec_in(d)
            },
            "sub.stl: is a folder",
        ),
        (
            DesignSpec {
                out: Some(d.join("noext")),
                ..spec_in(d)
            },
            "a name without an extension is not a mesh format",
        ),
    ];
    std::fs::create_dir(d.join("sub.stl")).unwrap();
    let before = {
        let mut b = before;
        b.push("sub.stl".into());
        b.sort();
        b
    };
    for (spec, want) in cases {
        let e = Job::new(&spec).unwrap_err().to_string();
        assert!(e.contains(want), "{want}: {e}");
        assert_eq!(files_in(d), before, "{e}");
    }
    // An output that is the input, through a link.
    let link = d.join("link.stl");
    std::os::unix::fs::symlink(&input, &link).unwrap();
    let e = Job::new(&DesignSpec {
        tbss: Some(input.to_string_lossy().into_owned()),
        out: Some(link),
        ..spec_in(d)
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("same file as the input tbss"), "{e}");
}

#[test]
fn an_empty_or_invalid_result_writes_nothing_unless_kept() {
    let dir = tempfile::tempdir().unwrap();
    // A P pore threshold far above psi's range leaves no material.
    let spec = DesignSpec {
        threshold: Some(NumOrExpr::Num(5.0)),
        report: Some(dir.path().join("r.json")),
        ..spec_in(dir.path())
    };
    let e = Job::new(&spec).unwrap().run(&|_, _, _| {}).unwrap_err();
    assert!(matches!(&e, JobError::Invalid(d) if d.iter().any(|d| d.contains("no triangles"))));
    assert!(e.to_string().contains("--keep-invalid"), "{e}");
    assert!(files_in(dir.path()).is_empty());
    let kept = Job::new(&DesignSpec {
        keep_invalid: Some(true),
        ..spec
    })
    .unwrap()
    .run(&|_, _, _| {})
    .unwrap();
    assert!(!kept.defects.is_empty());
    assert_eq!(files_in(dir.path()), ["a.stl", "r.json"]);
}

#[test]
fn a_threshold_that_is_not_finite_at_any_sample_is_refused() {
    let design = |t: &str| Design {
        tbss: builtin("unit-cube").unwrap(),
        tpms: TpmsKind::G,
        structure: Structure::Pore,
        periods: PeriodCoefficients([1.0; 3]),
        sheet_thickness: None,
        part: None,
        threshold: Threshold::parse(t).unwrap(),
    };
    // NaN only where |u - 0.51| < 0.001: a 17^3 pre-check misses it, the 100^3 samples do not.
    let d = design("sqrt(abs(u-0.51)-0.001)*0.1");
    let opts = GenerateOptions {
        resolution: [100; 3],
        ..GenerateOptions::default()
    };
    match generate(&d, &opts) {
        Err(PipelineError::NonFiniteThreshold { at, count }) => {
            assert!((at[0] - 0.51).abs() < 1e-12, "{at:?}");
            assert_eq!(count, 101 * 101);
        }
        other => panic!("{:?}", other.map(|s| s.report.check)),
    }
    assert!(matches!(
        generate(&design("1/0"), &opts),
        Err(PipelineError::NonFiniteThreshold { .. })
    ));
}

#[test]
fn a_long_expression_is_compiled_once_not_per_sample() {
    let terms: Vec<String> = (1..=60)
        .map(|k| format!("0.001*sin({k}*u+{k}e-1*v-w)"))
        .collect();
    let text = terms.join(" + ");
    let before = porospline::expr::parse_count();
    let d = Design {
        tbss: builtin("unit-cube").unwrap(),
        tpms: TpmsKind::P,
        structure: Structure::Pore,
        periods: PeriodCoefficients([2.0; 3]),
        sheet_thickness: None,
        part: None,
        threshold: Threshold::parse(&text).unwrap(),
    };
    let s = generate(
        &d,
        &GenerateOptions {
            resolution: [40; 3],
            ..GenerateOptions::default()
        },
    )
    .unwrap();
    assert!(s.report.check.ok);
    // 41^3 = 68921 samples; other tests in this process parse a few hundred at most.
    let parses = porospline::expr::parse_count() - before;
    assert!(parses < 2000, "{parses} parses");
}

#[test]
fn degenerate_and_overflowing_solids_are_refused() {
    let b = || KnotVector::new(1, vec![0.0, 0.0, 1.0, 1.0]).unwrap();
    let flat: Vec<DVec3> = (0..8)
        .map(|i| DVec3::new((i >> 2) as f64, ((i >> 1) & 1) as f64, 0.0))
        .collect();
    let t = Tbss::from_parts([b(), b(), b()], flat).unwrap();
    assert!(matches!(
        t.checked_volume(),
        Err(TbssError::Degenerate { .. })
    ));
    let same = Tbss::from_parts([b(), b(), b()], vec![DVec3::ONE; 8]).unwrap();
    assert!(same.checked_volume().is_err());
    let mut big: Vec<DVec3> = (0..8)
        .map(|i| DVec3::new((i >> 2) as f64, ((i >> 1) & 1) as f64, (i & 1) as f64))
        .collect();
    big[7].x = 1e308;
    assert!(matches!(
        Tbss::from_parts([b(), b(), b()], big),
        Err(TbssError::BadCoordinate { index: 7, .. })
    ));
    assert!(builtin("box:1e39,1,1").is_err());
    let dir = tempfile::tempdir().unwrap();
    let e = Job::new(&DesignSpec {
        tbss: Some("box:1e39,1,1".into()),
        ..spec_in(dir.path())
    })
    .unwrap_err();
    assert!(e.to_string().contains("1e39") || format!("{e:?}").contains("BadCoordinate"));
    assert!(files_in(dir.path()).is_empty());
}

#[test]
fn a_constant_tdf_function_is_refused_not_mapped_to_the_middle() {
    let dir = tempfile::tempdir().unwrap();
    let spec = DesignSpec {
        tdf: Some(porospline::tdf::TdfSpec::new(
            porospline::tdf::TdfMethod::Function("0.3".into()),
        )),
        ..spec_in(dir.path())
    };
    let e = Job::new(&spec).unwrap_err().to_string();
    assert!(e.contains("gives 0.3 at every grid vertex"), "{e}");
}

#[test]
fn readers_refuse_devices_and_impossible_counts_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("huge.ply");
    std::fs::write(
        &p,
        "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0",
    )
    .unwrap();
    let e = read_mesh(&p).unwrap_err().to_string();
    assert!(e.contains("cannot fit"), "{e}");
    let p = dir.path().join("empty.ply");
    std::fs::write(
        &p,
        "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000000000\nend_header\n",
    )
    .unwrap();
    assert!(read_mesh(&p).is_err());
    let e = porospline::io::read_bounded(Path::new("/dev/zero"), 1 << 20)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a regular file"), "{e}");
    let e = porospline::io::load_tbss("/dev/zero.tdf")
        .unwrap_err()
        .to_string();
    assert!(e.contains("/dev/zero.tdf"), "{e}");
}

#[test]
fn three_mf_files_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let s = generate(
        &Design {
            tbss: builtin("box:3,2,1").unwrap(),
            tpms: TpmsKind::D,
            structure: Structure::Rod,
            periods: PeriodCoefficients([1.0; 3]),
            sheet_thickness: None,
            part: None,
            threshold: Threshold::Constant(0.1),
        },
        &GenerateOptions {
            resolution: [16; 3],
            ..GenerateOptions::default()
        },
    )
    .unwrap();
    let p = dir.path().join("a.3mf");
    porospline::io::mesh_format::write_mesh(&s.mesh, &p, false).unwrap();
    let back = read_mesh(&p).unwrap();
    assert_eq!(back.triangles, s.mesh.triangles);
    let c = back.check();
    assert!(c.ok, "{c:?}");
    assert!((c.volume - s.report.volume_solid).abs() < 1e-5 * s.report.volume_solid);
}
