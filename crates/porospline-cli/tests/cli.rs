//! The command line: the default run, bad input (exit status 2, file:line: field, no panic,
//! no partial file), and the subcommands' output.

use std::path::Path;
use std::process::{Command, Output, Stdio};

mod common;

use common::small_tdf;

/// A file of the shared data folder (`../shared/data` beside the repository); the tests that
/// need it are listed as ignored when build.rs does not find it, so here it must exist.
fn shared_file(name: &str) -> std::path::PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(name);
    assert!(p.exists(), "{} not found", p.display());
    p
}

fn run(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_porospline"))
        .current_dir(dir)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("run porospline")
}

/// Runs porospline and asserts that it succeeded, showing its stderr if not.
fn run_ok(dir: &Path, args: &[&str]) -> Output {
    let out = run(dir, args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Replaces the first data line after the comment `comment` by `new`.
fn replace_after(text: &str, comment: &str, new: &str) -> (String, usize) {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let at = lines
        .iter()
        .position(|l| l.starts_with(comment))
        .expect("comment present")
        + 1;
    lines[at] = new.to_string();
    (lines.join("\n") + "\n", at + 1)
}

#[test]
fn bad_tdf_files_exit_2_naming_file_line_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let good = small_tdf();
    let lines: Vec<&str> = good.lines().collect();
    let truncated = lines[..lines.len() - 3].join("\n") + "\n";
    let (non_numeric, l1) = replace_after(&good, "#control points of TDF", "0.1abc");
    let (nan, l2) = replace_after(&good, "#control points of TBSS", "0 nan 0");
    let (counts, l3) = replace_after(&good, "#resolution of the control grid of TBSS", "2 2");
    let (decreasing, l4) =
        replace_after(&good, "#knot vector in v-direction of TBSS", "0 0.7 0.2 1");
    let (degree, l5) = replace_after(
        &good,
        "#knot vector in u-direction of TDF",
        "0 0 0 0 0 0 0 0 0 0 0.5 1 1 1 1 1 1 1 1 1 1",
    );
    let (wrong_count, l6) = replace_after(&good, "#period coefficients", "2 2");
    let cases: Vec<(&str, String, String)> = vec![
        (
            "truncated",
            truncated,
            format!(
                "truncated.tdf:{}: knot vector in v-direction of TBSS: unexpected end of file",
                lines.len() - 3
            ),
        ),
        (
            "non_numeric",
            non_numeric,
            format!("non_numeric.tdf:{l1}: TDF control point 1: '0.1abc' is not a number"),
        ),
        (
            "nan",
            nan,
            format!("nan.tdf:{l2}: TBSS control point 1: 'nan' is not a finite number"),
        ),
        (
            "counts",
            counts,
            format!("counts.tdf:{l3}: resolution of the control grid of TBSS: expected 3 values"),
        ),
        (
            "decreasing",
            decreasing,
            format!("decreasing.tdf:{l4}: knot vector in v-direction of TBSS: knots decrease"),
        ),
        (
            "degree",
            degree,
            format!("degree.tdf:{l5}: knot vector in u-direction of TDF: unsupported degree 15"),
        ),
        (
            "wrong_count",
            wrong_count,
            format!("wrong_count.tdf:{l6}: period coefficients: expected 3 values, found 2"),
        ),
    ];
    for (name, text, expected) in cases {
        let file = format!("{name}.tdf");
        std::fs::write(dir.path().join(&file), text).unwrap();
        for args in [
            vec!["tbss", "info", file.as_str()],
            vec!["generate", "--from", file.as_str(), "--out", "x.stl"],
            vec!["tdf", "info", file.as_str()],
        ] {
            let out = run(dir.path(), &args);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{name} {args:?}: {err}");
            assert!(
                err.contains(&expected),
                "{name} {args:?}: expected '{expected}' in '{err}'"
            );
            assert!(!err.contains("panicked"), "{name}: {err}");
            assert!(!dir.path().join("x.stl").exists(), "{name}: partial output");
        }
    }
    // The untouched file is fine.
    std::fs::write(dir.path().join("good.tdf"), &good).unwrap();
    run_ok(dir.path(), &["tbss", "info", "good.tdf"]);
}

#[test]
fn bad_xml_and_bad_flags_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("bad.xml"), "<xml><Geometry type=\"TensorBSpline3\">\n<Basis type=\"TensorBSplineBasis3\"></Basis></Geometry></xml>").unwrap();
    let out = run(dir.path(), &["tbss", "info", "bad.xml"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        err.contains("bad.xml:2: Basis: missing the basis with index 0"),
        "{err}"
    );
    for args in [
        vec!["generate", "--threshold", "0.3*x", "--resolution", "8"],
        vec!["generate", "--tpms", "q", "--resolution", "8"],
        vec!["generate", "--cells", "1,2", "--resolution", "8"],
        vec!["generate", "--resolution", "0"],
        vec!["generate", "--out", "scaffold.xyz", "--resolution", "8"],
        vec!["tbss", "info", "no-such-solid"],
    ] {
        let out = run(dir.path(), &args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.starts_with("error: "), "{args:?}: {err}");
        // The cause is said once, not repeated by the error chain.
        let parts: Vec<&str> = err.trim().split(": ").filter(|p| p.len() > 12).collect();
        let mut seen = std::collections::HashSet::new();
        assert!(
            parts.iter().all(|p| seen.insert(*p)),
            "{args:?}: repeated cause in '{err}'"
        );
        assert!(!err.contains("panicked"));
    }
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "only bad.xml should be there: {names:?}");
}

#[test]
fn default_generate_writes_a_closed_mesh_and_report() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_ok(
        dir.path(),
        &[
            "generate",
            "--report",
            "r.json",
            "--save-tdf",
            "d.tdf",
            "--preview",
            "p.png",
        ],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("porosity"), "{stdout}");
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("r.json")).unwrap()).unwrap();
    for key in [
        "triangles",
        "vertices",
        "closed",
        "porosity",
        "porosity_parametric",
        "volume_solid",
        "volume_tbss",
        "jacobian_min",
        "jacobian_max",
        "folded_fraction",
    ] {
        assert!(r.get(key).is_some(), "report lacks {key}");
    }
    for key in ["sample", "extract", "map", "write", "total"] {
        assert!(
            r["seconds"].get(key).is_some(),
            "report lacks seconds.{key}"
        );
    }
    assert!(r["closed"].as_bool().unwrap());
    // A part of printable size (40 x 20 x 10 mm) whose measured porosity grades from one end
    // to the other (designed 0.30 to 0.75; measured 0.69, 0.64, 0.51, 0.44, 0.34 in slabs).
    let b = &r["bbox_mm"];
    let side = |a: usize| b[1][a].as_f64().unwrap() - b[0][a].as_f64().unwrap();
    assert!(
        (side(0) - 40.0).abs() < 0.01 && (side(2) - 10.0).abs() < 0.01,
        "{b}"
    );
    let slabs: Vec<f64> = r["thickness"]["porosity_profile"]["slabs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s[2].as_f64().unwrap())
        .collect();
    assert_eq!(slabs.len(), 5);
    assert!(slabs.windows(2).all(|w| w[1] < w[0]), "{slabs:?}");
    assert!(slabs[0] - slabs[4] > 0.25, "{slabs:?}");
    assert!(stdout.contains("grading      porosity along x"), "{stdout}");
    let size = std::fs::metadata(dir.path().join("scaffold.stl"))
        .unwrap()
        .len();
    assert_eq!(r["bytes"]["mesh"].as_u64().unwrap(), size);
    assert_eq!(size, 84 + 50 * r["triangles"].as_u64().unwrap());
    let png = std::fs::read(dir.path().join("p.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let check = run(dir.path(), &["check", "scaffold.stl"]);
    assert!(
        check.status.success(),
        "{}",
        String::from_utf8_lossy(&check.stdout)
    );
    // The saved design regenerates the same mesh.
    run_ok(
        dir.path(),
        &[
            "generate",
            "--from",
            "d.tdf",
            "--resolution",
            "40,200,40",
            "--out",
            "again.stl",
        ],
    );
    assert_eq!(
        std::fs::read(dir.path().join("scaffold.stl")).unwrap(),
        std::fs::read(dir.path().join("again.stl")).unwrap()
    );
}

#[test]
fn check_reports_a_hole_with_exit_1() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("open.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\n",
    )
    .unwrap();
    let out = run(dir.path(), &["check", "open.obj"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("boundary edges     3"));
}

#[test]
fn tbss_eval_prints_points_and_jacobians() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_porospline"))
        .args(["tbss", "eval", "box:2,3,4"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"0 0 0\n1 1 1\n0.5 0.25 1\n")
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let rows: Vec<Vec<f64>> = text
        .lines()
        .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(
        rows,
        vec![
            vec![0.0, 0.0, 0.0, 24.0],
            vec![2.0, 3.0, 4.0, 24.0],
            vec![1.0, 0.75, 4.0, 24.0]
        ]
    );
}

#[test]
fn tbss_list_export_and_info() {
    let dir = tempfile::tempdir().unwrap();
    let out = run(dir.path(), &["tbss", "list"]);
    let text = String::from_utf8_lossy(&out.stdout);
    for name in ["unit-cube", "box", "bent-beam", "tube", "ball"] {
        assert!(text.contains(name));
    }
    let out = run(dir.path(), &["tbss", "export", "tube", "t.xml"]);
    assert!(out.status.success());
    let out = run(dir.path(), &["tbss", "info", "t.xml", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["jacobian"]["orientation"], "positive");
    assert_eq!(v["control_grid"], serde_json::json!([2, 16, 2]));
}

#[test]
fn design_files_rerun_the_same_scaffold() {
    let dir = tempfile::tempdir().unwrap();
    let flags = [
        "generate",
        "--tbss",
        "bent-beam",
        "--tpms",
        "d",
        "--structure",
        "rod",
        "--cells",
        "4,1,1",
        "--resolution",
        "48,16,16",
        "--tdf-function",
        "abs(u-v) + abs(v-w) + abs(u-w)",
        "--out",
        "a.stl",
    ];
    run_ok(dir.path(), &flags);
    // The same design as a file (what --print-design prints, with another output name).
    let mut print = flags.to_vec();
    print.push("--print-design");
    let toml = run(dir.path(), &print);
    let text = String::from_utf8_lossy(&toml.stdout).replace("a.stl", "b.stl");
    assert!(
        text.contains("tpms = \"d\"") && text.contains("[tdf]"),
        "{text}"
    );
    std::fs::write(dir.path().join("design.toml"), text).unwrap();
    run_ok(dir.path(), &["generate", "design.toml"]);
    assert_eq!(
        std::fs::read(dir.path().join("a.stl")).unwrap(),
        std::fs::read(dir.path().join("b.stl")).unwrap()
    );
    // A hand-written file with a layer TDF and a local modification.
    std::fs::write(
        dir.path().join("layers.toml"),
        "tbss = \"box:10,10,5\"\ntpms = \"p\"\nstructure = \"pore\"\ncells = [2, 2, 1]\nresolution = 24\nout = \"c.ply\"\n\n[tdf]\ngrid = 20\ncontrol = 8\nlayers = { axis = \"w\", expr = \"i / n\" }\n\n[[tdf.modify]]\nbox = [0.0, 0.5, 0.0, 0.5, 0.0, 1.0]\nvalue = 0.5\n",
    )
    .unwrap();
    run_ok(
        dir.path(),
        &["generate", "layers.toml", "--report", "r.json"],
    );
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("r.json")).unwrap()).unwrap();
    assert!(r["closed"].as_bool().unwrap());
    // A typo in a design file is named with its line.
    std::fs::write(
        dir.path().join("bad.toml"),
        "tpms = \"p\"\nstructur = \"pore\"\n",
    )
    .unwrap();
    let out = run(dir.path(), &["generate", "bad.toml"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        err.contains("bad.toml") && err.contains("line 2") && err.contains("structur"),
        "{err}"
    );
}

#[test]
#[cfg_attr(
    not(shared_data),
    ignore = "needs ../shared/data/balljoint.tdf and tooth.tdf, absent here"
)]
fn strict_refuses_the_folded_shared_solid_and_param_out_matches() {
    let path = shared_file("balljoint.tdf");
    let dir = tempfile::tempdir().unwrap();
    let p = path.to_string_lossy().to_string();
    let out = run(
        dir.path(),
        &[
            "generate",
            "--from",
            &p,
            "--resolution",
            "40",
            "--strict",
            "--out",
            "s.stl",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("the TBSS folds"), "{err}");
    assert!(!dir.path().join("s.stl").exists());
    // Without --strict: the folds are reported, and the parameter-cube mesh has the same
    // vertices in the same order.
    let out = run_ok(
        dir.path(),
        &[
            "generate",
            "--from",
            &p,
            "--resolution",
            "40",
            "--out",
            "s.ply",
            "--param-out",
            "p.ply",
        ],
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("folds:"));
    let s = porospline::io::mesh_format::read_mesh(&dir.path().join("s.ply")).unwrap();
    let q = porospline::io::mesh_format::read_mesh(&dir.path().join("p.ply")).unwrap();
    assert_eq!(s.positions.len(), q.positions.len());
    assert!(q
        .positions
        .iter()
        .all(|p| p.min_element() >= 0.0 && p.max_element() <= 1.0));
    // Left-handed solid: the physical winding is the parameter winding flipped.
    assert!(s
        .triangles
        .iter()
        .zip(&q.triangles)
        .all(|(a, b)| a[0] == b[0] && a[1] == b[2] && a[2] == b[1]));
    assert!(s.check().ok && q.check().ok);
}

#[test]
#[cfg_attr(
    not(shared_data),
    ignore = "needs ../shared/data/balljoint.tdf and tooth.tdf, absent here"
)]
fn drop_fragments_leaves_one_closed_component_of_the_tooth() {
    let path = shared_file("tooth.tdf");
    let dir = tempfile::tempdir().unwrap();
    let p = path.to_string_lossy().to_string();
    run_ok(
        dir.path(),
        &[
            "generate",
            "--from",
            &p,
            "--resolution",
            "60",
            "--drop-fragments",
            "--out",
            "t.ply",
            "--param-out",
            "q.ply",
            "--report",
            "r.json",
        ],
    );
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("r.json")).unwrap()).unwrap();
    assert_eq!(r["check"]["components"], 1);
    assert!(r["check"]["ok"].as_bool().unwrap());
    let t = porospline::io::mesh_format::read_mesh(&dir.path().join("t.ply")).unwrap();
    let q = porospline::io::mesh_format::read_mesh(&dir.path().join("q.ply")).unwrap();
    assert_eq!(
        (t.positions.len(), t.triangles.len()),
        (q.positions.len(), q.triangles.len())
    );
    assert!(q.check().ok);
}

#[test]
fn grids_that_alias_the_cells_are_refused() {
    // balljoint-like: 10 cells along u need at least 20 grid cells.
    let dir = tempfile::tempdir().unwrap();
    let args = |resolution: &'static str| {
        [
            "generate",
            "--tbss",
            "unit-cube",
            "--tpms",
            "p",
            "--cells",
            "10,2,2",
            "--threshold",
            "0",
            "--resolution",
            resolution,
        ]
    };
    let out = run(dir.path(), &args("19,40,40"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("resolution 19 along u gives 1.90 samples per cell for 10 cells")
            && err.contains("use 20 or more; 80 gives the 8 per cell"),
        "{err}"
    );
    assert!(!dir.path().join("scaffold.stl").exists());
    let out = run_ok(dir.path(), &args("20,40,40"));
    // Warnings go to stderr, the report to stdout.
    let text = String::from_utf8_lossy(&out.stderr);
    assert!(
        text.contains("warning: resolution 20 along u gives 2.0 samples per cell"),
        "{text}"
    );
    assert!(!text.contains("along v"), "{text}");
}

#[test]
fn a_closed_stdout_ends_quietly() {
    // `porospline tpms curves | head -1`: the reader goes away after the first line.
    use std::io::{BufRead, BufReader};
    let dir = tempfile::tempdir().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_porospline"))
        .current_dir(dir.path())
        .args(["tpms", "curves", "--steps", "4000"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.contains("porosity"), "{first}");
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_ne!(out.status.code(), Some(101), "{err}");
}

#[test]
fn an_invalid_result_is_refused_or_kept_with_status_1_and_a_warning_that_survives_quiet() {
    let dir = tempfile::tempdir().unwrap();
    // A P pore threshold above psi's range: no material at all.
    let args = [
        "generate",
        "--tbss",
        "box:2,2,2",
        "--tpms",
        "p",
        "--threshold",
        "5",
        "-q",
    ];
    let out = run(dir.path(), &args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("not a valid solid") && err.contains("--keep-invalid"),
        "{err}"
    );
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    let mut kept = args.to_vec();
    kept.push("--keep-invalid");
    let out = run(dir.path(), &kept);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("warning: the result is not a valid solid: no triangles"),
        "{err}"
    );
    assert!(out.stdout.is_empty());
    assert!(dir.path().join("scaffold.stl").exists());
}

#[test]
fn the_report_says_where_each_value_came_from() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("d.toml"), "tpms = \"d\"\ncells = 2\n").unwrap();
    let out = run_ok(
        dir.path(),
        &["generate", "d.toml", "--cells", "3", "--report", "r.json"],
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("grid [60, 60, 60]"), "{text}");
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("r.json")).unwrap()).unwrap();
    let s = &r["sources"];
    assert_eq!(s["tpms"], "design file d.toml");
    assert_eq!(s["cells"], "flag");
    assert_eq!(s["tbss"], "neutral default");
    assert_eq!(s["threshold"], "neutral default");
    assert_eq!(
        s["resolution"],
        "20 grid cells per unit cell, at most 200^3 in all"
    );
    assert_eq!(r["threshold"], "constant 0");
}

#[test]
fn tdf_build_saves_a_graded_sheet_and_generate_and_info_read_it() {
    // The thickness expression is fitted to a spline for the file (a note says how well);
    // `tdf info` describes the field; `generate --from` makes the graded sheet.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = run_ok(
        d,
        &[
            "tdf",
            "build",
            "--tbss",
            "box:10,10,10",
            "--tpms",
            "g",
            "--structure",
            "sheet",
            "--cells",
            "3",
            "--sheet-thickness",
            "0.2+0.3*u",
            "--tdf-function",
            "u",
            "--out",
            "g.tdf",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("sheet thickness expression fitted"), "{err}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("sheet          thickness field, 20x20x20"),
        "{stdout}"
    );
    assert!(
        stdout.contains("the sheet's surfaces C - t and C"),
        "{stdout}"
    );
    let out = run_ok(
        d,
        &["generate", "--from", "g.tdf", "--voxel", "0", "-o", "g.stl"],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("(graded thickness 0.200 to 0.500)"),
        "{stdout}"
    );
    assert!(stdout.contains("closed true"), "{stdout}");
}

#[test]
fn simplify_reports_counts_deviation_and_volume_and_refuses_a_bad_tolerance() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "generate",
        "--tbss",
        "box:20,10,10",
        "--cells",
        "4,2,2",
        "--resolution",
        "80,40,40",
        "--voxel",
        "0",
        "--report",
        "r.json",
    ];
    let mut with = args.to_vec();
    with.push("--simplify");
    let out = run_ok(dir.path(), &with);
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find(|l| l.starts_with("simplified"))
        .unwrap_or_else(|| panic!("no simplified line in {text}"));
    assert!(
        line.contains("triangles") && line.contains("deviation") && line.contains("volume"),
        "{line}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("r.json")).unwrap()).unwrap();
    let s = &report["simplify"];
    assert!(s["triangle_ratio"].as_f64().unwrap() < 0.4, "{s}");
    assert!(s["max_deviation"].as_f64().unwrap() <= s["tolerance"].as_f64().unwrap());
    let back = s["max_deviation_back"].as_f64().unwrap();
    assert!(
        back > 0.0 && back <= s["tolerance"].as_f64().unwrap(),
        "{s}"
    );
    assert!(line.contains("back"), "{line}");
    assert_eq!(report["check"]["ok"], true);
    // Under the grid spacing (0.25 mm here) a tolerance is taken as it is; past it the run
    // says what it may cost.
    let mut with = args.to_vec();
    with.extend(["--simplify", "0.1", "-o", "b.stl"]);
    let out = run_ok(dir.path(), &with);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("grid spacings"), "{err}");
    let mut with = args.to_vec();
    with.extend(["--simplify", "1", "-o", "d.stl"]);
    let out = run_ok(dir.path(), &with);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("tolerance 1.0000 mm is 4.0 grid spacings"),
        "{err}"
    );
    for bad in ["--simplify=abc", "--simplify=-1", "--simplify=0"] {
        let mut with = args.to_vec();
        with.extend([bad, "-o", "c.stl"]);
        let out = run(dir.path(), &with);
        assert_eq!(out.status.code(), Some(2), "{bad}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("simplify"), "{err}");
        assert!(!dir.path().join("c.stl").exists());
    }
}

#[test]
fn a_part_mesh_is_filled_and_a_holed_one_refused_naming_the_file_and_place() {
    let dir = tempfile::tempdir().unwrap();
    let sphere = porospline::part::icosphere(10.0, 3);
    porospline::io::mesh_format::write_mesh(&sphere, &dir.path().join("part.stl"), false).unwrap();
    let base = [
        "generate",
        "--mesh",
        "part.stl",
        "--cell-size",
        "4",
        "--tpms",
        "p",
        "--porosity",
        "0.6",
        "--voxel",
        "0",
    ];
    let mut args = base.to_vec();
    args.extend(["--report", "r.json", "-o", "fill.stl"]);
    let out = run_ok(dir.path(), &args);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("in the part") && text.lines().any(|l| l.starts_with("part ")),
        "{text}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("r.json")).unwrap()).unwrap();
    assert_eq!(report["check"]["ok"], true);
    let volume = report["part"]["volume"].as_f64().unwrap();
    // STL holds 32-bit floats.
    assert!(
        (volume - sphere.signed_volume()).abs() < 1e-5 * volume,
        "{volume}"
    );
    let porosity = report["porosity"].as_f64().unwrap();
    assert!((porosity - 0.6).abs() < 0.015, "{porosity}");
    // A skin adds solid.
    let mut args = base.to_vec();
    args.extend(["--skin", "1", "--report", "s.json", "-o", "skin.stl"]);
    run_ok(dir.path(), &args);
    let skinned: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("s.json")).unwrap()).unwrap();
    assert!(
        skinned["porosity"].as_f64().unwrap() < porosity - 0.05,
        "{skinned}"
    );
    assert_eq!(skinned["part"]["skin_mm"], 1.0);
    // A design file names the mesh relative to its own folder.
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    std::fs::copy(dir.path().join("part.stl"), dir.path().join("sub/p.stl")).unwrap();
    std::fs::write(
        dir.path().join("sub/d.toml"),
        "mesh = \"p.stl\"\ncell_size = 5\nvoxel = 0\nout = \"f.stl\"\n",
    )
    .unwrap();
    run_ok(dir.path(), &["generate", "sub/d.toml"]);
    assert!(dir.path().join("sub/f.stl").exists());
    // A hole: refused, naming the file, what is wrong and where; nothing written.
    let mut holed = sphere.clone();
    holed.triangles.remove(3);
    porospline::io::mesh_format::write_mesh(&holed, &dir.path().join("holed.obj"), false).unwrap();
    let mut args = base.to_vec();
    args[2] = "holed.obj";
    args.extend(["-o", "bad.stl"]);
    let out = run(dir.path(), &args);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("holed.obj") && err.contains("open") && err.contains("x,y,z"),
        "{err}"
    );
    assert!(!dir.path().join("bad.stl").exists());
    // A mesh and a TBSS, a TDF file to save, the input as the output: refused.
    let before = std::fs::read(dir.path().join("part.stl")).unwrap();
    for extra in [
        vec!["--tbss", "ball", "-o", "bad.stl"],
        vec!["--save-tdf", "x.tdf", "-o", "bad.stl"],
        vec!["-o", "part.stl"],
    ] {
        let mut args = base.to_vec();
        args.extend(extra.iter().copied());
        let out = run(dir.path(), &args);
        assert_eq!(out.status.code(), Some(2), "{extra:?}");
        assert!(!dir.path().join("bad.stl").exists());
        assert!(!dir.path().join("x.tdf").exists());
    }
    assert_eq!(std::fs::read(dir.path().join("part.stl")).unwrap(), before);
}

#[test]
fn tbss_fit_reports_boundary_error_and_folds_and_conformal_generate_is_closed() {
    let dir = tempfile::tempdir().unwrap();
    let sphere = porospline::part::icosphere(10.0, 3);
    porospline::io::mesh_format::write_mesh(&sphere, &dir.path().join("ball.stl"), false).unwrap();
    let out = run_ok(dir.path(), &["tbss", "fit", "ball.stl", "-o", "ball.xml"]);
    let text = String::from_utf8_lossy(&out.stdout);
    let line = |k: &str| {
        text.lines()
            .find(|l| l.starts_with(k))
            .unwrap_or_else(|| panic!("no {k} in {text}"))
            .to_string()
    };
    assert!(line("boundary").contains("max") && line("det J").contains("folded fraction"));
    // The error the other way, the cells' spread, and the boundary free of crossings.
    assert!(line("mesh ").contains("distance to the boundary"));
    assert!(line("cells").contains("-fold"));
    assert!(line("crossings").contains("none"), "{text}");
    // Without balancing on the sphere it still fits; --balance out of range is refused.
    run_ok(
        dir.path(),
        &["tbss", "fit", "ball.stl", "-o", "b0.xml", "--balance", "0"],
    );
    let out = run(
        dir.path(),
        &["tbss", "fit", "ball.stl", "-o", "b9.xml", "--balance", "99"],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(!dir.path().join("b9.xml").exists());
    // The fitted solid reads back.
    let info = run_ok(dir.path(), &["tbss", "info", "ball.xml", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    let vol = v["volume"]["signed"].as_f64().unwrap().abs();
    assert!((vol - sphere.signed_volume()).abs() < 0.02 * vol, "{vol}");
    // A cube's edges fold on a ball: --strict refuses it and writes nothing.
    let out = run(
        dir.path(),
        &["tbss", "fit", "ball.stl", "-o", "s.xml", "--strict"],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("strict"));
    assert!(!dir.path().join("s.xml").exists());
    // generate --mesh --conformal: the scaffold in the fitted TBSS, closed, with the fit's
    // figures in the report.
    run_ok(
        dir.path(),
        &[
            "generate",
            "--mesh",
            "ball.stl",
            "--conformal",
            "--cell-size",
            "4",
            "--tpms",
            "g",
            "--porosity",
            "0.7",
            "--voxel",
            "0",
            "--report",
            "r.json",
            "-o",
            "c.stl",
        ],
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("r.json")).unwrap()).unwrap();
    assert_eq!(r["check"]["ok"], true);
    assert!(
        r["conformal"]["boundary_max_mm"].as_f64().unwrap() < 0.1,
        "{}",
        r["conformal"]
    );
    assert!(
        r["conformal"]["mesh_max_mm"].as_f64().unwrap() < 0.1,
        "{}",
        r["conformal"]
    );
    assert_eq!(r["conformal"]["boundary_crossings"], 0);
    assert!(
        (r["porosity"].as_f64().unwrap() - 0.7).abs() < 0.02,
        "{}",
        r["porosity"]
    );
}
