//! The authors' two real designs (../shared/data). Each test skips visibly when the folder is
//! absent, so a clone elsewhere still passes.

use porospline::io::tdf_file::TdfFile;
use porospline::pipeline::{generate, Design, GenerateOptions};
use porospline::tbss::Orientation;
use porospline::tdf::Threshold;

use super::common::{shared_file, solid_at, Rng};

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
        all += jac;
        if solid_at(d, [u, v, w]) {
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
    let p = job.run(&|_, _, _| {}).unwrap().report.porosity;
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

/// Per region of `regions` (equal parameter intervals), the |det J|-weighted porosity of the
/// design and the weighted mean of `target`, by stratified Monte Carlo: one random point in
/// each cell of an `n`^3 grid (independent of the mesh and of the correction's samples).
fn region_porosity_mc(
    d: &Design,
    target: &porospline::expr::Expr,
    regions: [usize; 3],
    n: usize,
) -> (Vec<f64>, Vec<f64>) {
    use rayon::prelude::*;
    let count: usize = regions.iter().product();
    let slabs: Vec<Vec<(f64, f64, f64)>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let mut rng = Rng(0x9E3779B97F4A7C15 ^ (i as u64 + 1).wrapping_mul(0xD1B54A32D192ED03));
            let mut acc = vec![(0.0, 0.0, 0.0); count];
            for j in 0..n {
                for k in 0..n {
                    let p = [i, j, k].map(|a| (a as f64 + rng.next_f64()) / n as f64);
                    let r = [0, 1, 2]
                        .map(|a| ((p[a] * regions[a] as f64) as usize).min(regions[a] - 1));
                    let at = (r[0] * regions[1] + r[1]) * regions[2] + r[2];
                    let w = d.tbss.det_j(p[0], p[1], p[2]).abs();
                    let pore = if solid_at(d, p) { 0.0 } else { w };
                    acc[at].0 += w;
                    acc[at].1 += pore;
                    acc[at].2 += w * target.eval(&p);
                }
            }
            acc
        })
        .collect();
    let mut sum = vec![(0.0, 0.0, 0.0); count];
    for s in &slabs {
        for (a, b) in sum.iter_mut().zip(s) {
            a.0 += b.0;
            a.1 += b.1;
            a.2 += b.2;
        }
    }
    (
        sum.iter().map(|s| s.1 / s.0).collect(),
        sum.iter().map(|s| s.2 / s.0).collect(),
    )
}

/// The balljoint design for the porosity `target` held in `space` (parametric or physical),
/// as `structure` (the file's when `None`), writing nowhere yet (`out` in `dir`).
fn balljoint_for_porosity(
    structure: Option<&str>,
    target: &str,
    space: &str,
    dir: &std::path::Path,
) -> porospline::job::Job {
    use porospline::io::design_file::DesignSpec;
    use porospline::tdf::NumOrExpr;
    porospline::job::Job::new(&DesignSpec {
        from: Some(shared_file("balljoint.tdf")),
        structure: structure.map(String::from),
        porosity: Some(NumOrExpr::parse(target)),
        porosity_space: Some(space.to_string()),
        voxel: Some(0.0),
        out: Some(dir.join("b.stl")),
        ..DesignSpec::default()
    })
    .unwrap()
}

/// The largest |porosity - target| over `regions` by [`region_porosity_mc`] at `n`^3 points.
fn largest_region_error(
    d: &Design,
    target: &porospline::expr::Expr,
    regions: [usize; 3],
    n: usize,
) -> f64 {
    let (p, t) = region_porosity_mc(d, target, regions, n);
    p.iter()
        .zip(&t)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}

#[test]
#[cfg_attr(
    not(shared_data),
    ignore = "needs ../shared/data/balljoint.tdf, absent here"
)]
fn porosity_targets_hold_in_each_region_of_the_balljoint_by_monte_carlo() {
    // Without the correction the cube's porosity is the target, and the part's 8x7x8 regions
    // miss it by up to 0.13; with it, every region is within 2 points. Measured (stratified
    // Monte Carlo, 160^3 points): constant 0.5, 0.127 -> 0.012; graded 0.3 + 0.4 w,
    // 0.129 -> 0.019 (its low end is near the porosity P pore reaches in its valid range).
    let dir = tempfile::tempdir().unwrap();
    for target in ["0.5", "0.3 + 0.4*w"] {
        let expr = porospline::expr::Expr::parse(target, &["u", "v", "w"]).unwrap();
        let mut worst = [0.0f64; 2];
        let mut regions = [0usize; 3];
        for (i, space) in ["parametric", "physical"].iter().enumerate() {
            let job = balljoint_for_porosity(None, target, space, dir.path());
            if *space == "physical" {
                let r = job.porosity_regions.as_ref().expect("a corrected target");
                assert_eq!(r.regions, regions);
                eprintln!(
                    "{target}: correction's own samples: before {:.4}, after {:.4} ({} rounds)",
                    r.max_error_before, r.max_error_after, r.rounds
                );
            } else {
                assert!(job.porosity_regions.is_none());
                regions = porospline::tdf::regions_for(job.design.periods);
            }
            worst[i] = largest_region_error(&job.design, &expr, regions, 160);
        }
        eprintln!(
            "{target}: {regions:?} regions, Monte Carlo largest error {:.4} in the cube's porosity, {:.4} corrected",
            worst[0], worst[1]
        );
        assert!(
            worst[0] > 0.05,
            "{target}: the uncorrected error {}",
            worst[0]
        );
        assert!(worst[1] <= 0.02, "{target}: corrected error {}", worst[1]);
    }
}

#[test]
#[cfg_attr(
    not(shared_data),
    ignore = "needs ../shared/data/balljoint.tdf, absent here"
)]
fn the_filling_on_balljoint_uses_most_of_the_valid_range() {
    // Measured: the middle 90 % of the control values spans 100 % of [-0.8, 0.8] (a min-max
    // map put 95.8 % of them at one value); the fit's rms error is 0.17 (the boundary
    // curvature is rough).
    use porospline::tbss::curvature::CurvatureKind;
    use porospline::tdf::{TdfMethod, TdfSpec};
    use porospline::tpms::{Structure, TpmsKind};
    let d = TdfFile::read_design(&shared_file("balljoint.tdf")).unwrap();
    let b = TdfSpec::new(TdfMethod::Fill(CurvatureKind::Mean))
        .build(&d.tbss, TpmsKind::P, Structure::Pore)
        .unwrap();
    let u = b.report.range_use.unwrap();
    eprintln!(
        "balljoint fill: range use {u:.3}, fit rms {:.3}",
        b.report.fit.rms_error
    );
    assert!(u > 0.6, "{u}");
}

#[test]
#[cfg_attr(
    not(shared_data),
    ignore = "needs ../shared/data/balljoint.tdf, absent here"
)]
fn sheet_porosity_targets_hold_in_each_region_of_the_balljoint_by_monte_carlo() {
    // A P sheet in the balljoint, its thickness solved for the porosity (the band centred on
    // the minimal surface), by region of the part: stratified Monte Carlo over the TBSS from
    // psi, C and t directly. Within 1 point over the whole part and 2 points in every region,
    // with the correction; the cube's thickness alone is reported for comparison.
    let dir = tempfile::tempdir().unwrap();
    // SHEET_MC=N samples N^3 points instead (320 measures the noise away, slowly).
    let n = std::env::var("SHEET_MC")
        .ok()
        .and_then(|x| x.parse().ok())
        .unwrap_or(160);
    for target in ["0.8", "0.9", "0.75 + 0.15*w"] {
        let expr = porospline::expr::Expr::parse(target, &["u", "v", "w"]).unwrap();
        let mut worst = [0.0f64; 2];
        let mut whole = [0.0f64; 2];
        let mut regions = [0usize; 3];
        for (i, space) in ["parametric", "physical"].iter().enumerate() {
            let job = balljoint_for_porosity(Some("sheet"), target, space, dir.path());
            // A thickness field, but for a constant target in the cube (one thickness).
            assert!(job.design.sheet_thickness.is_some() || (!target.contains('w') && i == 0));
            regions = porospline::tdf::regions_for(job.design.periods);
            if *space == "physical" {
                assert!(
                    job.porosity_regions.is_some(),
                    "{target}: a corrected sheet"
                );
            }
            worst[i] = largest_region_error(&job.design, &expr, regions, n);
            whole[i] = monte_carlo_porosity(&job.design, 400_000);
        }
        eprintln!(
            "sheet {target}: {regions:?} regions, Monte Carlo largest error {:.4} with the cube's thickness, {:.4} corrected; whole part {:.4} / {:.4}",
            worst[0], worst[1], whole[0], whole[1]
        );
        // Both are near the Monte Carlo's own noise (about 0.004 per region at 160^3
        // points, so 0.012 at most over 448 regions): a sheet spreads over its cell, and
        // the balljoint's stretching hardly moves its porosity.
        assert!(worst[1] <= 0.02, "{target}: corrected error {}", worst[1]);
        if let Ok(x) = target.parse::<f64>() {
            assert!(
                (whole[1] - x).abs() <= 0.01,
                "{target}: whole part {}",
                whole[1]
            );
        }
    }
}

#[test]
#[cfg_attr(
    not(shared_data),
    ignore = "needs ../shared/data/balljoint.tdf, absent here"
)]
fn the_authors_filling_reproduces_their_figures_and_is_compared_with_the_stored_tdf() {
    // SPEC-authors.md section 2 records what their code gives on the balljoint: 66 % of the
    // inner nodes within 0.01 of the low end, controls in -1.41 to 2.23 (never clamped), rms
    // residual 0.11 after 10 iterations; and the TDF shipped in balljoint.tdf correlates at
    // most 0.57 with every variant of it. Measured here: 67.0 %, -1.574 to 1.987, rms 0.1075;
    // correlation with the stored TDF 0.699 on the control values (porospline's filling
    // 0.404), 0.795 on the fields sampled at 41^3 (ours 0.505).
    use porospline::tbss::curvature::CurvatureKind;
    use porospline::tdf::{authors_fill, correlation, TdfMethod, TdfSpec};
    use porospline::tpms::{Structure, TpmsKind};
    let d = TdfFile::read_design(&shared_file("balljoint.tdf")).unwrap();
    let Threshold::Spline(stored) = &d.threshold else {
        panic!("a TDF file holds a spline")
    };
    let valid = TpmsKind::P.valid_range(Structure::Pore);
    let a = authors_fill(&d.tbss, valid, 20).unwrap();
    let (lo, hi) = a
        .spline
        .control()
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &c| {
            (l.min(c), h.max(c))
        });
    let r_authors = correlation(a.spline.control(), stored.control());
    let ours = TdfSpec::new(TdfMethod::Fill(CurvatureKind::Mean))
        .build(&d.tbss, TpmsKind::P, Structure::Pore)
        .unwrap();
    let r_ours = correlation(ours.spline.control(), stored.control());
    // The same on the fields, sampled on 41^3 points.
    let g = porospline::tbss::unit_grid(41);
    let sample = |s: &porospline::bspline::BSplineVolume<f64>| {
        let mut v = Vec::new();
        for &u in &g {
            for &vv in &g {
                for &w in &g {
                    v.push(s.eval(u, vv, w));
                }
            }
        }
        v
    };
    let field_authors = correlation(&sample(&a.spline), &sample(stored));
    let field_ours = correlation(&sample(&ours.spline), &sample(stored));
    eprintln!(
        "authors' filling on balljoint: {:.1} % of inner nodes at the low end, controls {lo:.3} to {hi:.3}, rms {:.4}, |H| up to {:.3e}; correlation with the stored TDF: controls {r_authors:.3} (ours {r_ours:.3}), fields {field_authors:.3} (ours {field_ours:.3})",
        100.0 * a.inner_at_low_end,
        a.fit.rms_error,
        a.curvature_range.0.abs().max(a.curvature_range.1.abs()),
    );
    assert!(
        (a.inner_at_low_end - 0.66).abs() < 0.05,
        "{}",
        a.inner_at_low_end
    );
    // Their extremes come from a few spikes of |H| and move with details the record leaves
    // open (each face's diagonal, float parameters): measured -1.57 to 1.99.
    assert!(
        (lo + 1.41).abs() < 0.3 && (hi - 2.23).abs() < 0.4,
        "{lo} {hi}"
    );
    assert!((a.fit.rms_error - 0.11).abs() < 0.02, "{}", a.fit.rms_error);
    // Related to the stored TDF, but not it (measured 0.70 on the control values).
    assert!((0.3..0.95).contains(&r_authors), "{r_authors}");
}
