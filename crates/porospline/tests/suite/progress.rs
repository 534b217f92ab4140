//! Progress (issue 11, in part): every stage of a run reports itself by name, in order, and
//! ends at its total.

use std::sync::Mutex;

use porospline::io::design_file::DesignSpec;
use porospline::job::{Job, Layer};
use porospline::pipeline::Stage;
use porospline::tdf::{NumOrExpr, PerAxis};

#[test]
fn every_stage_of_a_run_reports_its_progress_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let seen: Mutex<Vec<(Stage, usize, usize)>> = Mutex::new(Vec::new());
    let record = |s: Stage, d: usize, n: usize| seen.lock().unwrap().push((s, d, n));
    let job = Job::layered_with_progress(
        &[Layer {
            label: "test".into(),
            file: None,
            spec: DesignSpec {
                tbss: Some("tube".into()),
                tpms: Some("g".into()),
                structure: Some("pore".into()),
                cells: Some(PerAxis::Three([1.0, 4.0, 1.0])),
                porosity: Some(NumOrExpr::Expr("0.4 + 0.2*v".into())),
                resolution: Some(PerAxis::Three([12, 48, 12])),
                out: Some(dir.path().join("a.stl")),
                report: Some(dir.path().join("a.json")),
                save_tdf: Some(dir.path().join("a.tdf")),
                ..DesignSpec::default()
            },
        }],
        &record,
    )
    .unwrap();
    job.run(&record).unwrap();
    let seen = seen.into_inner().unwrap();
    let mut order: Vec<Stage> = seen.iter().map(|s| s.0).collect();
    order.dedup();
    assert_eq!(
        order,
        [
            Stage::Design,
            // The porosity target's trim: two unit cells at the run's grid.
            Stage::Trim,
            Stage::Jacobian,
            Stage::Extract,
            Stage::Map,
            Stage::Check,
            Stage::Measure,
            Stage::Write
        ]
    );
    // Each stage ends at its total; the writes count the three outputs.
    for stage in order {
        let last = seen.iter().rev().find(|s| s.0 == stage).unwrap();
        assert_eq!(last.1, last.2, "{stage:?} ends at {last:?}");
        assert!(!stage.name().is_empty());
    }
    let write = seen.iter().rev().find(|s| s.0 == Stage::Write).unwrap();
    assert_eq!(write.2, 3);
    // The map reports vertices: its total is the parameter mesh's vertex count.
    let map = seen.iter().rev().find(|s| s.0 == Stage::Map).unwrap();
    assert!(map.2 > 1000, "{map:?}");
}
