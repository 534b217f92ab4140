//! The authors' two real designs (../shared/data). Each test skips visibly when the folder is
//! absent, so a clone elsewhere still passes.

use porospline::io::tdf_file::TdfFile;
use porospline::pipeline::{generate, Design, GenerateOptions};
use porospline::tbss::Orientation;

use super::common::{shared_file, Rng};

const FILES: [&str; 2] = ["balljoint.tdf", "tooth.tdf"];

#[test]
#[cfg_attr(
    not(shared_data),
    ignore = "needs ../shared/data/balljoint.tdf and tooth.tdf, absent here"
)]
fn both_files_load_left_handed_with_small_folds() {
    for name in FILES {
        let path = shared_file(name);
        let f = TdfFile::read(&path).unwrap();
        let j = f.tbss.jacobian_report(101);
        assert_eq!(j.orientation, Orientation::Negative, "{name}");
        assert!(
            j.folded_fraction > 0.0 && j.folded_fraction < 1e-3,
            "{name}: {}",
            j.folded_fraction
        );
        assert!(!j.folds.is_empty());
        // The folds sit near the faces of the parameter cube.
        assert!(
            j.folds.iter().all(|r| r.near != "interior"),
            "{name}: {:?}",
            j.folds
        );
        let v = f.tbss.volume_report();
        assert!(v.signed < 0.0);
        eprintln!(
            "{name}: folded fraction {:.3e}, det J [{:.3e}, {:.3e}]",
            j.folded_fraction, j.min, j.max
        );
    }
}

/// Porosity by Monte Carlo straight from the TBSS and TDF: random parameters weighted by
/// |det J|, material where the structure says so.
fn monte_carlo_porosity(d: &Design, n: usize) -> f64 {
    let mut rng = Rng(0x2545F4914F6CDD1D);
    let (mut all, mut solid) = (0.0, 0.0);
    for _ in 0..n {
        let (u, v, w) = (rng.next_f64(), rng.next_f64(), rng.next_f64());
        let jac = d.tbss.det_j(u, v, w).abs();
        let [x, y, z] = d.periods.angles(u, v, w);
        let g = d.tpms.psi(x, y, z) - d.threshold.at(u, v, w);
        all += jac;
        if d.structure.is_solid(g) {
            solid += jac;
        }
    }
    1.0 - solid / all
}

#[test]
#[cfg_attr(
    not(shared_data),
    ignore = "needs ../shared/data/balljoint.tdf and tooth.tdf, absent here"
)]
fn both_files_generate_closed_outward_meshes_with_trusted_porosity() {
    for name in FILES {
        let path = shared_file(name);
        let d = TdfFile::read_design(&path).unwrap();
        let s = generate(&d, &GenerateOptions::default()).unwrap();
        let c = &s.report.check;
        assert!(c.closed, "{name}: {c:?}");
        assert_eq!(c.degenerate_triangles, 0, "{name}");
        assert_eq!(c.duplicate_vertices, 0, "{name}");
        assert!(c.volume > 0.0, "{name}: not outward");
        let mc = monte_carlo_porosity(&d, 400_000);
        let p = s.report.porosity;
        eprintln!(
            "{name}: porosity {p:.4} (mesh) vs {mc:.4} (Monte Carlo), parametric {:.4}",
            s.report.porosity_parametric
        );
        assert!(
            (p - mc).abs() < 0.01,
            "{name}: porosity {p} vs Monte Carlo {mc}"
        );
    }
}

#[test]
#[cfg_attr(
    not(shared_data),
    ignore = "needs ../shared/data/balljoint.tdf, absent here"
)]
fn auto_resolution_on_balljoint_is_within_its_tolerance_of_the_continuous_porosity() {
    // The reference is the porosity of the design itself (Monte Carlo, 10^6 points weighted
    // by |det J|: standard error about 5e-4), not of any grid. Measured: auto picks 8 grid
    // cells per unit cell, porosity 0.3797; at 24 per cell the mesh gives 0.3831.
    use porospline::io::design_file::DesignSpec;
    use porospline::job::Job;
    let path = shared_file("balljoint.tdf");
    let dir = tempfile::tempdir().unwrap();
    let tolerance = 0.005;
    let job = Job::new(&DesignSpec {
        from: Some(path.clone()),
        auto_resolution: Some(true),
        porosity_tolerance: Some(tolerance),
        voxel: Some(0.0),
        out: Some(dir.path().join("b.stl")),
        ..DesignSpec::default()
    })
    .unwrap();
    let a = job.auto_resolution.clone().unwrap();
    assert!(a.estimated_error <= tolerance, "{a:?}");
    let p = job.run(&|_, _, _| {}).unwrap().scaffold.report.porosity;
    let mc = monte_carlo_porosity(&TdfFile::read_design(&path).unwrap(), 1_000_000);
    eprintln!(
        "balljoint auto: {:.1} per cell, porosity {p:.4}, estimated error {:.1e}, Monte Carlo {mc:.4}",
        a.samples_per_cell, a.estimated_error
    );
    assert!(
        (p - mc).abs() <= tolerance + 0.0015,
        "auto {p} at {:?} vs Monte Carlo {mc}",
        a.resolution
    );
}
