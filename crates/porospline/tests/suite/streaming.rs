//! Streaming (issue 11): past the memory budget the mesh is made, checked and written slab by
//! slab; the files are the same bytes and the report the same as a run held in memory.

use std::path::Path;
use std::sync::Mutex;

use porospline::io::design_file::DesignSpec;
use porospline::job::{Job, Outcome};
use porospline::pipeline::Stage;
use porospline::tdf::{NumOrExpr, PerAxis};

use super::common::shared_file;

/// Runs `spec` into `dir` (same file names for both runs, so that 3MF names match) with the
/// memory budget `budget`; returns the outcome and the stages seen.
fn run_in(dir: &Path, spec: &DesignSpec, ext: &str, budget: &str) -> (Outcome, Vec<Stage>) {
    let spec = DesignSpec {
        out: Some(dir.join(format!("part.{ext}"))),
        param_out: Some(dir.join(format!("cube.{ext}"))),
        report: Some(dir.join("report.json")),
        preview: Some(dir.join("preview.png")),
        memory_budget: Some(budget.into()),
        ..spec.clone()
    };
    let seen = Mutex::new(Vec::new());
    let record = |s: Stage, _: usize, _: usize| seen.lock().unwrap().push(s);
    let o = Job::new(&spec).unwrap().run(&record).unwrap();
    let mut stages = seen.into_inner().unwrap();
    stages.dedup();
    (o, stages)
}

/// The report as JSON without what differs by nature between two runs (timings, memory).
fn comparable(o: &Outcome) -> serde_json::Value {
    let mut v = serde_json::to_value(&o.report).unwrap();
    let m = v.as_object_mut().unwrap();
    for k in ["seconds", "memory", "tdf", "porosity_regions"] {
        m.remove(k);
    }
    if let Some(t) = m.get_mut("porosity_trim").and_then(|t| t.as_object_mut()) {
        t.remove("seconds");
    }
    v
}

/// Streamed and held runs of `spec` give the same files and reports, in every format.
fn same_streamed_or_held(spec: &DesignSpec, formats: &[&str]) {
    for ext in formats {
        let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let (held, held_stages) = run_in(a.path(), spec, ext, "64G");
        let (streamed, stages) = run_in(b.path(), spec, ext, "0");
        assert!(!held.report.memory.unwrap().streamed && held.mesh.is_some());
        assert!(streamed.report.memory.unwrap().streamed && streamed.mesh.is_none());
        assert!(held_stages.contains(&Stage::Extract) && !held_stages.contains(&Stage::Stream));
        assert!(stages.contains(&Stage::Stream) && !stages.contains(&Stage::Extract));
        // The measure's grids were voxelized during the pass: no pass for them.
        assert!(
            !streamed.notes.iter().any(|n| n.contains("to voxelize")),
            "{:?}",
            streamed.notes
        );
        assert!(held.report.check.ok && held.report.triangles > 1000);
        assert_eq!(comparable(&held), comparable(&streamed), "{ext}");
        for name in [format!("part.{ext}"), format!("cube.{ext}")] {
            let x = std::fs::read(a.path().join(&name)).unwrap();
            let y = std::fs::read(b.path().join(&name)).unwrap();
            assert!(
                x == y,
                "{name}: streamed file differs ({} vs {} bytes)",
                x.len(),
                y.len()
            );
        }
        // Nothing but the outputs is left (no spool).
        assert_eq!(std::fs::read_dir(b.path()).unwrap().count(), 4);
        let png = std::fs::read(b.path().join("preview.png")).unwrap();
        assert!(png.len() > 1000);
    }
}

#[test]
fn streamed_runs_write_the_same_files_and_report() {
    // A graded pore structure with its porosity corrected in the part, and a graded sheet
    // with a preview coloured by the measured thickness (a second streamed pass); both have
    // many batches along u.
    same_streamed_or_held(
        &DesignSpec {
            tbss: Some("tube".into()),
            tpms: Some("g".into()),
            structure: Some("pore".into()),
            cells: Some(PerAxis::Three([2.0, 6.0, 2.0])),
            porosity: Some(NumOrExpr::Expr("0.5 + 0.2*v".into())),
            resolution: Some(PerAxis::Three([24, 72, 20])),
            ..DesignSpec::default()
        },
        &["stl", "ply", "obj", "3mf"],
    );
    same_streamed_or_held(
        &DesignSpec {
            tbss: Some("box".into()),
            tpms: Some("p".into()),
            structure: Some("sheet".into()),
            sheet_thickness: Some(NumOrExpr::Expr("0.2 + 0.3*u".into())),
            threshold: Some(NumOrExpr::Num(0.3)),
            cells: Some(PerAxis::One(3.0)),
            resolution: Some(PerAxis::One(45)),
            preview_color: Some("thickness".into()),
            ..DesignSpec::default()
        },
        &["stl"],
    );
}

#[test]
#[cfg_attr(
    not(shared_data),
    ignore = "needs ../shared/data/balljoint.tdf beside the repository"
)]
fn a_held_run_without_a_parameter_mesh_maps_in_place_to_the_same_file() {
    // Without param_out or drop_fragments the held run keeps one mesh, mapped in place (the
    // balljoint is left-handed, so the winding is flipped in place too).
    let spec = DesignSpec {
        from: Some(shared_file("balljoint.tdf")),
        resolution: Some(PerAxis::One(40)),
        voxel: Some(0.0),
        ..DesignSpec::default()
    };
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let (kept, _) = run_in(a.path(), &spec, "stl", "64G");
    let alone = Job::new(&DesignSpec {
        out: Some(b.path().join("part.stl")),
        memory_budget: Some("64G".into()),
        ..spec.clone()
    })
    .unwrap()
    .run(&|_, _, _| {})
    .unwrap();
    assert!(kept.param_mesh.is_some() && alone.param_mesh.is_none());
    assert_eq!(alone.mesh, kept.mesh);
    assert!(alone.report.check.ok && alone.report.triangles > 1000);
    let part = |d: &Path| std::fs::read(d.join("part.stl")).unwrap();
    assert!(part(a.path()) == part(b.path()));
    // The estimate counts the parameter mesh only when it is held.
    let (m, n) = (kept.report.memory.unwrap(), alone.report.memory.unwrap());
    assert!(n.estimated_in_memory_bytes < m.estimated_in_memory_bytes);
}

#[test]
#[cfg_attr(
    not(shared_data),
    ignore = "needs ../shared/data/balljoint.tdf beside the repository"
)]
fn the_left_handed_balljoint_streams_to_the_same_file() {
    // Left-handed, folded near its edges, unit-less: triangles flipped per batch.
    same_streamed_or_held(
        &DesignSpec {
            from: Some(shared_file("balljoint.tdf")),
            resolution: Some(PerAxis::One(48)),
            ..DesignSpec::default()
        },
        &["stl", "ply"],
    );
}

#[test]
fn a_streamed_size_is_the_size_of_the_written_mesh() {
    let spec = DesignSpec {
        tbss: Some("tube".into()),
        size: Some(25.0),
        resolution: Some(PerAxis::Three([20, 60, 20])),
        cells: Some(PerAxis::Three([1.0, 4.0, 1.0])),
        ..DesignSpec::default()
    };
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let (held, _) = run_in(a.path(), &spec, "stl", "64G");
    let (streamed, _) = run_in(b.path(), &spec, "stl", "0");
    let mesh = porospline::io::mesh_format::read_mesh(&b.path().join("part.stl")).unwrap();
    let (lo, hi) = mesh.bounding_box();
    let longest = (hi - lo).max_element();
    // 32-bit floats in the file.
    assert!((longest - 25.0).abs() < 25.0 * 1e-6, "{longest}");
    let (r, s) = (&held.report, &streamed.report);
    assert_eq!(r.triangles, s.triangles);
    assert!(
        (r.porosity - s.porosity).abs() < 1e-9,
        "{} {}",
        r.porosity,
        s.porosity
    );
    assert!((r.volume_solid / s.volume_solid - 1.0).abs() < 1e-9);
}

#[test]
fn streamed_runs_refuse_what_needs_the_whole_mesh_and_leave_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let base = DesignSpec {
        out: Some(dir.path().join("a.stl")),
        report: Some(dir.path().join("a.json")),
        memory_budget: Some("0".into()),
        resolution: Some(PerAxis::One(50)),
        ..DesignSpec::default()
    };
    let e = Job::new(&DesignSpec {
        drop_fragments: Some(0.01),
        ..base.clone()
    })
    .unwrap()
    .run(&|_, _, _| {})
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("drop_fragments") && e.contains("--memory-budget"),
        "{e}"
    );
    // A threshold that is not a number on a thin slab (between the 17^3 points looked at
    // first): found while sampling, after batches were written; nothing is left.
    let e = Job::new(&DesignSpec {
        threshold: Some(NumOrExpr::Expr("sqrt(abs(u - 0.62) - 0.003)".into())),
        porosity: None,
        ..base.clone()
    })
    .unwrap()
    .run(&|_, _, _| {})
    .unwrap_err()
    .to_string();
    assert!(e.contains("not finite"), "{e}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    // Sizes that are not sizes are refused by name.
    let e = Job::new(&DesignSpec {
        memory_budget: Some("2".into()),
        ..base
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("memory_budget") && e.contains("no unit"), "{e}");
}

/// A design of the soak (`scripts/soak.py --seed 20261224`, its 126th) whose map puts the
/// middle vertex of 8 cap triangles on the line through the other two: on `bent-beam`, the
/// authors' gyroid crosses two edges of a face square at t and 1 - t, on one chord of the
/// bend. The run refused it (8 degenerate triangles) before slivers were flipped.
fn sliver_design() -> DesignSpec {
    DesignSpec {
        tbss: Some("bent-beam".into()),
        tpms: Some("g-authors".into()),
        structure: Some("pore".into()),
        cells: Some(PerAxis::Three([1.0, 2.0, 2.0])),
        threshold: Some(NumOrExpr::Num(0.364)),
        resolution: Some(PerAxis::Three([8, 16, 16])),
        // Every digit: rounded to f32 (STL, PLY, 3MF) these triangles are not flat
        // (`sliver_design_written_in_f32_has_none`).
        out: Some("scaffold.obj".into()),
        ..DesignSpec::default()
    }
}

#[test]
fn slivers_are_flipped_and_the_solid_is_the_one_without_them() {
    use porospline::extract::{extract, ExtractBuffer, TpmsField};
    use porospline::mesh::Mesh;
    let job = Job::new(&sliver_design()).unwrap();
    let (design, options) = (&job.design, &job.options);
    let s = porospline::pipeline::generate(design, options).unwrap();
    // The same solid, extracted and mapped here without the flips.
    let field = TpmsField::new(
        design.tpms,
        design.periods,
        &design.threshold,
        options.resolution,
    );
    let mut out = ExtractBuffer::default();
    extract(
        &field,
        options.resolution,
        &design.levels(),
        &|_, _| {},
        &mut out,
    )
    .unwrap();
    let raw = Mesh::from(out).map_through(&design.tbss, s.report.orientation);
    let before = raw.check();
    assert!(
        before.closed && before.degenerate_triangles > 0,
        "{before:?}"
    );
    // Every sliver flipped, each with one neighbour: two triangles changed per flip, the
    // vertices, the volume and the area the same.
    assert_eq!(s.report.slivers_flipped, before.degenerate_triangles);
    assert!(s.report.check.ok, "{:?}", s.report.check);
    assert_eq!(s.mesh.positions, raw.positions);
    let changed = (s.mesh.triangles.iter())
        .zip(&raw.triangles)
        .filter(|(a, b)| a != b)
        .count();
    assert_eq!(changed, 2 * s.report.slivers_flipped);
    assert!((s.report.volume_solid - before.volume).abs() <= 1e-12 * before.volume);
    assert!((s.report.check.area - before.area).abs() <= 1e-12 * before.area);
    assert!(s.report.notes().iter().any(|n| n.contains("zero area")));
}

#[test]
fn slivers_are_flipped_the_same_streamed_or_held_on_any_thread_count() {
    let spec = sliver_design();
    same_streamed_or_held(&spec, &["obj", "stl", "ply"]);
    // Held without a parameter mesh (mapped in place), and streamed on 1 and 3 threads (other
    // batches): the same file.
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, budget: &str, threads: usize| {
        let spec = DesignSpec {
            out: Some(dir.path().join(name)),
            memory_budget: Some(budget.into()),
            ..spec.clone()
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let o = pool.install(|| Job::new(&spec).unwrap().run(&|_, _, _| {}).unwrap());
        assert!(o.report.check.ok && o.report.slivers_flipped > 0);
        std::fs::read(dir.path().join(name)).unwrap()
    };
    let held = run("held.obj", "64G", 2);
    for threads in [1, 3] {
        assert!(
            held == run(&format!("s{threads}.obj"), "0", threads),
            "{threads}"
        );
    }
}

#[test]
fn sliver_design_written_in_f32_has_none() {
    // The mesh is checked as the file holds it: in an STL the 8 flat triangles' corners are
    // rounded off the line, so none is flipped, and the file read back checks the same.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("a.stl");
    let spec = DesignSpec {
        out: Some(out.clone()),
        ..sliver_design()
    };
    let o = Job::new(&spec).unwrap().run(&|_, _, _| {}).unwrap();
    assert!(o.report.check.ok, "{:?}", o.report.check);
    assert_eq!(o.report.slivers_flipped, 0);
    let back = porospline::io::mesh_format::read_mesh(&out)
        .unwrap()
        .check();
    assert!(back.ok, "{back:?}");
    assert_eq!(back.volume, o.report.volume_solid);
}

/// The triangle estimate that sizes memory and disk before a run (and decides whether it
/// streams) is an upper bound for every type and structure at every valid threshold, and not
/// far over the most a type makes: the old single figure (60 per cell) was under the sheets of
/// eight types (up to 113 for Lidinoid) and 2.2 times a P pore's.
#[test]
fn the_triangle_estimate_bounds_every_type_and_structure() {
    use porospline::job::{estimated_triangles, triangles_per_cell};
    use porospline::pipeline::{generate, Design, GenerateOptions};
    use porospline::tdf::Threshold;
    use porospline::tpms::{PeriodCoefficients, Structure, TpmsKind, DEFAULT_SHEET_THICKNESS};
    let tbss = porospline::tbss::builtin("unit-cube").unwrap();
    let resolution = [40, 40, 40];
    let periods = PeriodCoefficients([2.0; 3]);
    let sheet = Structure::Sheet {
        thickness: DEFAULT_SHEET_THICKNESS,
    };
    for tpms in TpmsKind::ALL {
        for structure in [Structure::Pore, Structure::Rod, sheet] {
            let estimate = estimated_triangles((periods, tpms, structure), resolution);
            let (lo, hi) = tpms.valid_range(structure);
            let mut most = 0usize;
            for k in 0..5 {
                let c = lo + (hi - lo) * k as f64 / 4.0;
                let design = Design {
                    tbss: tbss.clone(),
                    tpms,
                    structure,
                    periods,
                    threshold: Threshold::Constant(c),
                    sheet_thickness: None,
                    part: None,
                };
                let options = GenerateOptions {
                    resolution,
                    ..GenerateOptions::default()
                };
                let made = generate(&design, &options).unwrap().mesh.triangles.len();
                assert!(
                    made as f64 <= estimate,
                    "{} {} at C = {c}: {made} triangles made, {estimate} estimated",
                    tpms.name(),
                    structure.name()
                );
                most = most.max(made);
            }
            assert!(
                estimate <= 1.6 * most as f64,
                "{} {}: at most {most} triangles made, {estimate} estimated ({} per cell)",
                tpms.name(),
                structure.name(),
                triangles_per_cell(tpms, structure)
            );
        }
    }
}
