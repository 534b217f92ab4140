//! The table of bad inputs: every input file kind the program reads and every flag that takes
//! a value, given something wrong. Each case must exit with status 2, print nothing on stdout,
//! leave the folder exactly as it was (no output, no temporary), and say what is wrong: the
//! messages are snapshotted (insta) in `snapshots/bad_inputs__bad_inputs.snap`.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};

mod common;

use common::small_tdf;

/// The input files the cases read.
fn inputs(dir: &Path) {
    let w = |name: &str, text: &[u8]| std::fs::write(dir.join(name), text).unwrap();
    let tet = porospline::mesh::Mesh {
        positions: vec![
            glam::DVec3::ZERO,
            glam::DVec3::X,
            glam::DVec3::Y,
            glam::DVec3::Z,
        ],
        triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    };
    porospline::io::mesh_format::write_mesh(&tet, &dir.join("tet.stl"), false).unwrap();
    // Part meshes for infill: one with a hole, two spheres crossing, two apart (not genus 0).
    let ball = porospline::part::icosphere(5.0, 2);
    let mut holed = ball.clone();
    holed.triangles.remove(0);
    porospline::io::mesh_format::write_mesh(&holed, &dir.join("holed.stl"), false).unwrap();
    let two = |offset: f64| {
        let mut m = ball.clone();
        let n = m.positions.len() as u32;
        m.positions
            .extend(ball.positions.iter().map(|&p| p + glam::DVec3::X * offset));
        m.triangles
            .extend(ball.triangles.iter().map(|t| t.map(|i| i + n)));
        m
    };
    porospline::io::mesh_format::write_mesh(&two(3.0), &dir.join("crossing.stl"), false).unwrap();
    porospline::io::mesh_format::write_mesh(&two(20.0), &dir.join("two.stl"), false).unwrap();
    // A tetrahedron flattened into a plane: closed and manifold, its faces folded onto each
    // other.
    let mut flat = tet.clone();
    flat.positions[3] = glam::DVec3::new(0.25, 0.25, 0.0);
    porospline::io::mesh_format::write_mesh(&flat, &dir.join("flat.stl"), false).unwrap();
    porospline::io::gismo::write(
        &porospline::tbss::builtin("box:1,1,1").unwrap(),
        &dir.join("in.xml"),
    )
    .unwrap();
    std::fs::create_dir(dir.join("meshes")).unwrap();
    std::os::unix::fs::symlink("in.xml", dir.join("link.stl")).unwrap();
    std::os::unix::fs::symlink("tet.stl", dir.join("link.png")).unwrap();
    let tdf = small_tdf();
    w("small.tdf", tdf.as_bytes());
    let mut lines: Vec<&str> = tdf.lines().collect();
    lines[1] = "9";
    w("bad_code.tdf", lines.join("\n").as_bytes());
    w("truncated.tdf", &tdf.as_bytes()[..tdf.len() / 2]);
    w(
        "bad.xml",
        b"<xml>\n<Geometry type=\"TensorBSpline3\">\n</xml>\n",
    );
    w("unknown.toml", b"tbss = \"box\"\ncolour = \"red\"\n");
    w("syntax.toml", b"tbss = \"box\"\ncells = \n");
    w(
        "badout.toml",
        b"tbss = \"box\"\nout = \"x.stl\"\nparam_out = \"x.stl\"\n",
    );
    let head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
    w(
        "nan.ply",
        format!("{head}0 0 0\n1 0 nan\n0 1 0\n3 0 1 2\n").as_bytes(),
    );
    w(
        "index.ply",
        format!("{head}0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n").as_bytes(),
    );
    w(
        "huge.ply",
        b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0",
    );
    w("bad.obj", b"v 0 0 0\nv 1 0 0\nf 1 2 3\n");
    w("inf.obj", b"v 0 0 inf\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    w("bad.3mf", b"not a zip file");
    w(
        "bad.stl",
        b"solid x\nfacet normal 0 0 0\nouter loop\nvertex 0 0\nendloop\nendfacet\n",
    );
}

fn snapshot_of_folder(dir: &Path) -> Vec<(String, u64)> {
    let mut v: Vec<(String, u64)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            let len = std::fs::symlink_metadata(e.path()).unwrap().len();
            (e.file_name().to_string_lossy().into_owned(), len)
        })
        .collect();
    v.sort();
    v
}

#[test]
fn bad_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    inputs(d);
    let long_line = format!("0.5 0.5 0.5\n{}", "7".repeat(10_000));
    // (what is wrong, arguments, standard input)
    let cases: Vec<(&str, Vec<&str>, &str)> = vec![
        (
            "unknown built-in solid",
            vec!["generate", "--tbss", "sphere"],
            "",
        ),
        (
            "built-in parameters",
            vec!["generate", "--tbss", "box:1,x,1"],
            "",
        ),
        (
            "overflowing solid",
            vec!["generate", "--tbss", "box:1e39,1,1"],
            "",
        ),
        (
            "zero-size solid",
            vec!["generate", "--tbss", "box:0,1,1"],
            "",
        ),
        ("TPMS type", vec!["generate", "--tpms", "q"], ""),
        ("unit", vec!["generate", "--unit", "furlong"], ""),
        ("scale zero", vec!["generate", "--scale", "0"], ""),
        ("size not a number", vec!["generate", "--size", "big"], ""),
        ("size zero", vec!["generate", "--size", "0"], ""),
        (
            "scale and size",
            vec!["generate", "--scale", "2", "--size", "50"],
            "",
        ),
        ("cell size zero", vec!["generate", "--cell-size", "0"], ""),
        (
            "cells and cell size",
            vec!["generate", "--cells", "2", "--cell-size", "3"],
            "",
        ),
        ("structure", vec!["generate", "--structure", "foam"], ""),
        (
            "part mesh with a hole",
            vec!["generate", "--mesh", "holed.stl"],
            "",
        ),
        (
            "part mesh crossing itself",
            vec!["generate", "--mesh", "crossing.stl"],
            "",
        ),
        (
            "part mesh folded flat onto itself",
            vec!["generate", "--mesh", "flat.stl"],
            "",
        ),
        (
            "part mesh missing",
            vec!["generate", "--mesh", "none.stl"],
            "",
        ),
        (
            "part mesh and a TBSS",
            vec!["generate", "--mesh", "tet.stl", "--tbss", "ball"],
            "",
        ),
        ("skin without a mesh", vec!["generate", "--skin", "1"], ""),
        (
            "skin thicker than the part",
            vec!["generate", "--mesh", "tet.stl", "--skin", "5"],
            "",
        ),
        (
            "conformal fit of two shells",
            vec!["generate", "--mesh", "two.stl", "--conformal"],
            "",
        ),
        (
            "tbss fit of a mesh with a hole",
            vec!["tbss", "fit", "holed.stl", "-o", "fit.xml"],
            "",
        ),
        ("zero cells", vec!["generate", "--cells", "0"], ""),
        ("two cell counts", vec!["generate", "--cells", "1,2"], ""),
        (
            "cells alias the grid",
            vec!["generate", "--cells", "10000"],
            "",
        ),
        ("resolution 1", vec!["generate", "--resolution", "1"], ""),
        (
            "resolution not a number",
            vec!["generate", "--resolution", "ten"],
            "",
        ),
        (
            "resolution past the extraction's cap",
            vec!["generate", "--resolution", "100000"],
            "",
        ),
        (
            "threshold syntax",
            vec!["generate", "--threshold", "u +* )"],
            "",
        ),
        (
            "threshold variable",
            vec!["generate", "--threshold", "x + 1"],
            "",
        ),
        ("threshold 1/0", vec!["generate", "--threshold", "1/0"], ""),
        ("threshold NaN", vec!["generate", "--threshold", "nan"], ""),
        (
            "threshold NaN where the grid samples",
            vec![
                "generate",
                "--threshold",
                "sqrt(abs(u-0.51)-0.001)*0.1",
                "--resolution",
                "100",
            ],
            "",
        ),
        (
            "porosity out of reach",
            vec!["generate", "--porosity", "2"],
            "",
        ),
        (
            "porosity and threshold",
            vec!["generate", "--porosity", "0.5", "--threshold", "0"],
            "",
        ),
        (
            "constant TDF function",
            vec!["generate", "--tbss", "box:1,1,1", "--tdf-function", "0.3"],
            "",
        ),
        (
            "TDF layers axis",
            vec!["generate", "--tdf-layers", "q=1,2"],
            "",
        ),
        (
            "TDF fill kind",
            vec!["generate", "--tdf-fill", "median"],
            "",
        ),
        (
            "TDF grid 1",
            vec!["generate", "--tdf-function", "u", "--tdf-grid", "1"],
            "",
        ),
        (
            "TDF control 2",
            vec!["generate", "--tdf-function", "u", "--tdf-control", "2"],
            "",
        ),
        (
            "TDF range",
            vec!["generate", "--tdf-function", "u", "--tdf-range", "1"],
            "",
        ),
        (
            "TDF fit",
            vec!["generate", "--tdf-function", "u", "--tdf-fit", "newton"],
            "",
        ),
        (
            "sheet thickness",
            vec![
                "generate",
                "--structure",
                "sheet",
                "--sheet-thickness",
                "-1",
            ],
            "",
        ),
        (
            "sheet thickness field not positive",
            vec![
                "generate",
                "--structure",
                "sheet",
                "--sheet-thickness",
                "0.1-u",
            ],
            "",
        ),
        (
            "sheet thickness field with a porosity",
            vec![
                "generate",
                "--structure",
                "sheet",
                "--sheet-thickness",
                "0.1+u",
                "--porosity",
                "0.8",
            ],
            "",
        ),
        (
            "drop fragments",
            vec!["generate", "--drop-fragments", "2"],
            "",
        ),
        ("voxel", vec!["generate", "--voxel", "nan"], ""),
        (
            "preview colour",
            vec!["generate", "--preview-color", "rainbow"],
            "",
        ),
        (
            "porosity tolerance",
            vec![
                "generate",
                "--resolution",
                "auto",
                "--porosity-tolerance",
                "0",
            ],
            "",
        ),
        ("min wall zero", vec!["generate", "--min-wall", "0"], ""),
        (
            "min pore without the measure",
            vec!["generate", "--min-pore", "0.3", "--voxel", "0"],
            "",
        ),
        ("output extension", vec!["generate", "-o", "out.xyz"], ""),
        (
            "output without extension",
            vec!["generate", "-o", "out"],
            "",
        ),
        ("output a folder", vec!["generate", "-o", "meshes"], ""),
        ("ASCII PLY", vec!["generate", "-o", "a.ply", "--ascii"], ""),
        ("JPEG preview", vec!["generate", "--preview", "p.jpg"], ""),
        (
            "report extension",
            vec!["generate", "--report", "r.txt"],
            "",
        ),
        (
            "TDF file extension",
            vec!["generate", "--save-tdf", "s.txt"],
            "",
        ),
        (
            "two outputs, one file",
            vec!["generate", "-o", "a.stl", "--param-out", "./a.stl"],
            "",
        ),
        (
            "output onto an input through a link",
            vec!["generate", "--tbss", "in.xml", "-o", "link.stl"],
            "",
        ),
        (
            "output folder missing",
            vec!["generate", "-o", "missing/a.stl"],
            "",
        ),
        (
            "design file: unknown field",
            vec!["generate", "unknown.toml"],
            "",
        ),
        (
            "design file: TOML syntax",
            vec!["generate", "syntax.toml"],
            "",
        ),
        (
            "design file: outputs collide",
            vec!["generate", "badout.toml"],
            "",
        ),
        ("design file missing", vec!["generate", "nope.toml"], ""),
        (
            "TDF file: TPMS code",
            vec!["generate", "--from", "bad_code.tdf"],
            "",
        ),
        (
            "TDF file: truncated",
            vec!["generate", "--from", "truncated.tdf"],
            "",
        ),
        (
            "TDF file: a device",
            vec!["generate", "--from", "/dev/zero"],
            "",
        ),
        ("G+Smo XML", vec!["generate", "--tbss", "bad.xml"], ""),
        ("check: missing file", vec!["check", "missing.stl"], ""),
        ("check: NaN in PLY", vec!["check", "nan.ply"], ""),
        ("check: PLY index", vec!["check", "index.ply"], ""),
        (
            "check: PLY claims 10^18 vertices",
            vec!["check", "huge.ply"],
            "",
        ),
        ("check: OBJ index", vec!["check", "bad.obj"], ""),
        ("check: OBJ infinity", vec!["check", "inf.obj"], ""),
        ("check: not a 3MF", vec!["check", "bad.3mf"], ""),
        ("check: ASCII STL vertex", vec!["check", "bad.stl"], ""),
        ("check: unknown extension", vec!["check", "in.xml"], ""),
        ("check: a device", vec!["check", "/dev/zero"], ""),
        (
            "render onto its input through a link",
            vec!["render", "tet.stl", "-o", "link.png"],
            "",
        ),
        (
            "render to JPEG",
            vec!["render", "tet.stl", "-o", "x.jpg"],
            "",
        ),
        (
            "render view",
            vec!["render", "tet.stl", "-o", "x.png", "--view", "sideways"],
            "",
        ),
        (
            "render size",
            vec!["render", "tet.stl", "-o", "x.png", "--size", "100000"],
            "",
        ),
        (
            "tdf build without a method",
            vec!["tdf", "build", "-o", "x.tdf"],
            "",
        ),
        (
            "tdf build output extension",
            vec!["tdf", "build", "--tdf-function", "u", "-o", "x.txt"],
            "",
        ),
        (
            "tdf modify box",
            vec![
                "tdf",
                "modify",
                "small.tdf",
                "--box",
                "0,1",
                "--value",
                "0",
                "-o",
                "y.tdf",
            ],
            "",
        ),
        (
            "tdf modify onto its input",
            vec![
                "tdf",
                "modify",
                "small.tdf",
                "--box",
                "0,1,0,1,0,1",
                "--value",
                "0",
                "-o",
                "small.tdf",
            ],
            "",
        ),
        (
            "tdf modify grid",
            vec![
                "tdf",
                "modify",
                "small.tdf",
                "--box",
                "0,1,0,1,0,1",
                "--value",
                "0",
                "--grid",
                "5000",
                "-o",
                "y.tdf",
            ],
            "",
        ),
        ("tdf info missing", vec!["tdf", "info", "nope.tdf"], ""),
        (
            "tbss info samples",
            vec!["tbss", "info", "box", "--samples", "5000"],
            "",
        ),
        (
            "tbss export extension",
            vec!["tbss", "export", "box", "out.stl"],
            "",
        ),
        (
            "tbss eval short line",
            vec!["tbss", "eval", "box"],
            "0.5 0.5\n",
        ),
        (
            "tbss eval endless line",
            vec!["tbss", "eval", "box"],
            &long_line,
        ),
        (
            "tpms curves type",
            vec!["tpms", "curves", "--tpms", "q"],
            "",
        ),
        (
            "tpms curves steps",
            vec!["tpms", "curves", "--steps", "1"],
            "",
        ),
        (
            "tpms curves plot extension",
            vec!["tpms", "curves", "--plot", "c.png"],
            "",
        ),
        (
            "tpms derive samples",
            vec!["tpms", "derive", "--samples", "100000"],
            "",
        ),
    ];
    assert!(cases.len() >= 40);
    let before = snapshot_of_folder(d);
    let shown = d.to_string_lossy().into_owned();
    let canonical = std::fs::canonicalize(d)
        .unwrap()
        .to_string_lossy()
        .into_owned();
    let mut table = String::new();
    for (what, args, stdin) in &cases {
        let mut child = Command::new(env!("CARGO_BIN_EXE_porospline"))
            .current_dir(d)
            .args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut input = child.stdin.take().unwrap();
        let _ = input.write_all(stdin.as_bytes());
        drop(input);
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr)
            .replace(&canonical, "[DIR]")
            .replace(&shown, "[DIR]");
        assert_eq!(out.status.code(), Some(2), "{what}: {args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{what}: {stderr}");
        assert!(
            out.stdout.is_empty() || args[..2] == ["tbss", "eval"],
            "{what}: stdout {}",
            String::from_utf8_lossy(&out.stdout)
        );
        assert_eq!(snapshot_of_folder(d), before, "{what}: the folder changed");
        table += &format!(
            "### {what}\n$ porospline {}\n{}\n",
            args.join(" "),
            stderr.trim_end()
        );
    }
    insta::assert_snapshot!(table);
}

#[test]
fn work_past_the_machine_is_refused_at_once_with_what_would_fit() {
    let dir = tempfile::tempdir().unwrap();
    // Held in memory (a budget no machine here has), 4096^3 does not fit the memory; streamed
    // (the default past the budget), it fits the memory but not the disk.
    for (budget, what) in [("64T", "of memory"), ("0", "the outputs would take about")] {
        let out = Command::new(env!("CARGO_BIN_EXE_porospline"))
            .current_dir(dir.path())
            .args([
                "generate",
                "--resolution",
                "4096",
                "--memory-budget",
                budget,
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(
            err.contains(what) && err.contains("The largest resolution that fits is about"),
            "{err}"
        );
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
