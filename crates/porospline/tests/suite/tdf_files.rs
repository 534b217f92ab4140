//! TDF files: byte-for-byte re-save, the shared files' numbers, design round trips.

use porospline::io::tdf_file::TdfFile;
use porospline::pipeline::{generate, Design, GenerateOptions};
use porospline::tbss::builtin;
use porospline::tdf::{TdfMethod, TdfSpec};
use porospline::tpms::{PeriodCoefficients, Structure, TpmsKind};

use super::common::shared_file;

#[test]
#[cfg_attr(
    not(shared_data),
    ignore = "needs ../shared/data/balljoint.tdf and tooth.tdf, absent here"
)]
fn shared_files_resave_to_the_same_numbers() {
    for name in ["balljoint.tdf", "tooth.tdf"] {
        let path = shared_file(name);
        let f = TdfFile::read(&path).unwrap();
        let text = f.to_text();
        let back = TdfFile::parse(std::path::Path::new("resaved.tdf"), &text).unwrap();
        assert_eq!(f, back, "{name}");
        // Re-saving again is byte for byte.
        assert_eq!(text, back.to_text());
        // The design keeps the authors' conventions: no porospline mark for these files.
        assert!(!back.table1_conventions);
        let d = f.to_design().unwrap();
        let again = TdfFile::from_design(&d).unwrap();
        assert_eq!(
            again.to_text(),
            text,
            "{name}: design -> file changed the file"
        );
    }
}

#[test]
fn designs_of_every_type_round_trip_through_tdf_files() {
    let dir = tempfile::tempdir().unwrap();
    for tpms in TpmsKind::ALL {
        for structure in [
            Structure::Pore,
            Structure::Rod,
            Structure::Sheet { thickness: 0.2 },
            // At most half the thickest valid band (a derived range can be narrow).
            Structure::Sheet {
                thickness: (0.5 * tpms.max_sheet_thickness()).min(0.35),
            },
        ] {
            let tbss = builtin("bent-beam").unwrap();
            let spec = TdfSpec {
                grid: [12; 3],
                control: [6; 3],
                ..TdfSpec::new(TdfMethod::Function("abs(u-v) + abs(v-w) + abs(u-w)".into()))
            };
            let threshold = spec.build(&tbss, tpms, structure).unwrap().into_threshold();
            let d = Design {
                tbss,
                tpms,
                structure,
                periods: PeriodCoefficients([3.0, 1.0, 1.0]),
                sheet_thickness: None,
                part: None,
                threshold,
            };
            let path = dir.path().join("d.tdf");
            TdfFile::write_design(&d, &path).unwrap();
            let back = TdfFile::read_design(&path).unwrap();
            assert_eq!((back.tpms, back.structure), (tpms, structure));
            let o = GenerateOptions {
                resolution: [16, 8, 8],
                strict: true,
                jacobian_samples: 5,
                simplify: None,
                keep_param_mesh: true,
                round_to_f32: false,
            };
            let a = generate(&d, &o).unwrap();
            let b = generate(&back, &o).unwrap();
            assert_eq!(a.mesh, b.mesh, "{tpms:?} {structure:?}");
            let text = std::fs::read_to_string(&path).unwrap();
            assert_eq!(
                text,
                TdfFile::read(&path).unwrap().to_text(),
                "byte-for-byte re-save"
            );
        }
    }
}

#[test]
fn fig17_and_tube_filling_generate_end_to_end() {
    for (name, spec) in [
        (
            "fig17",
            TdfSpec::new(TdfMethod::Function("abs(u-v) + abs(v-w) + abs(u-w)".into())),
        ),
        (
            "tube-fill",
            TdfSpec::new(TdfMethod::Fill(
                porospline::tbss::curvature::CurvatureKind::Mean,
            )),
        ),
    ] {
        let tbss = builtin("tube").unwrap();
        let b = spec.build(&tbss, TpmsKind::P, Structure::Pore).unwrap();
        let r = b.report.clone();
        assert!(r.fit.rms_error < 0.05, "{name}: {:?}", r.fit);
        let threshold = b.into_threshold();
        let (lo, hi) = threshold.range(0);
        assert!(
            lo >= -0.8 && hi <= 0.8,
            "{name}: [{lo}, {hi}] leaves the valid range"
        );
        let d = Design {
            tbss,
            tpms: TpmsKind::P,
            structure: Structure::Pore,
            periods: PeriodCoefficients([2.0, 6.0, 2.0]),
            sheet_thickness: None,
            part: None,
            threshold,
        };
        let s = generate(
            &d,
            &GenerateOptions {
                resolution: [40, 120, 40],
                strict: true,
                jacobian_samples: 21,
                simplify: None,
                keep_param_mesh: true,
                round_to_f32: false,
            },
        )
        .unwrap();
        assert!(s.report.check.ok, "{name}: {:?}", s.report.check);
        eprintln!("{name}: {} triangles, porosity {:.4}, fit rms {:.2e} max {:.2e} in {} iterations, {} clamped, {:.3} s", s.report.triangles, s.report.porosity, r.fit.rms_error, r.fit.max_error, r.fit.iterations, r.clamped, r.seconds);
    }
}

#[test]
fn saving_cells_that_are_not_whole_rounds_them_for_the_authors_reader_and_keeps_them_exact() {
    use porospline::io::design_file::DesignSpec;
    use porospline::job::Job;
    use porospline::tdf::PerAxis;
    let dir = tempfile::tempdir().unwrap();
    let run = |cells: f64, name: &str| {
        Job::new(&DesignSpec {
            tbss: Some("box:5,5,5".into()),
            cells: Some(PerAxis::One(cells)),
            voxel: Some(0.0),
            out: Some(dir.path().join(format!("{name}.stl"))),
            save_tdf: Some(dir.path().join(format!("{name}.tdf"))),
            ..DesignSpec::default()
        })
        .unwrap()
        .run(&|_, _, _| {})
        .unwrap()
    };
    let half = run(2.5, "half");
    assert!(
        half.notes.iter().any(|n| n.contains("not whole numbers")),
        "{:?}",
        half.notes
    );
    // The period line holds integers (2.5 rounds to 3), the exact counts sit in the mark,
    // and porospline reads them back as they were.
    let text = std::fs::read_to_string(dir.path().join("half.tdf")).unwrap();
    assert!(
        text.contains("[porospline: cells 2.5 2.5 2.5]\n3 3 3\n"),
        "{text:.300}"
    );
    let back = TdfFile::read(&dir.path().join("half.tdf")).unwrap();
    assert_eq!(back.periods, [2.5; 3]);
    // A period line that does not match its mark is refused, with the line named.
    let bad = text.replace("\n3 3 3\n", "\n2 3 3\n");
    let e = TdfFile::parse(std::path::Path::new("bad.tdf"), &bad).unwrap_err();
    assert!(e.to_string().contains("period coefficients"), "{e}");
    let whole = run(2.0, "whole");
    assert!(!whole.notes.iter().any(|n| n.contains("not whole numbers")));
    let text = std::fs::read_to_string(dir.path().join("whole.tdf")).unwrap();
    assert!(
        text.contains("\n2 2 2\n"),
        "integers where the reader wants them"
    );
}
