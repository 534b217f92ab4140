//! The structure the crate docs promise: modules in layers that only point down, and a library
//! with no front-end crates among its dependencies.

use std::path::{Path, PathBuf};

/// The library's modules, lowest layer first; a module may use only modules of lower layers.
const LAYERS: [(&str, usize); 12] = [
    ("bspline", 0),
    ("expr", 0),
    ("voxel", 0),
    ("tbss", 1),
    ("tpms", 1),
    ("tdf", 2),
    ("extract", 3),
    ("mesh", 4),
    ("part", 5),
    ("pipeline", 6),
    ("io", 7),
    ("job", 8),
];

fn layer(module: &str) -> Option<usize> {
    LAYERS.iter().find(|l| l.0 == module).map(|l| l.1)
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The `crate::MODULE` references of a source file, outside comments and its unit tests
/// (which sit at the bottom of each file, after `#[cfg(test)]`), with their line numbers. A
/// grouped `use crate::{a::X, b}` counts once per module named in it.
fn crate_references(text: &str) -> Vec<(usize, String)> {
    // The code, without comments and tests, and the line of every byte of it.
    let mut code = String::new();
    let mut lines = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        if trimmed.starts_with("#[cfg(test)]") {
            break;
        }
        let kept = trimmed.split("//").next().unwrap_or("");
        code.push_str(kept);
        code.push('\n');
        lines.extend(std::iter::repeat_n(n + 1, kept.len() + 1));
    }
    let ident = |s: &str| -> String {
        s.trim_start()
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    let mut refs = Vec::new();
    let mut from = 0;
    while let Some(i) = code[from..].find("crate::").map(|i| i + from) {
        let after = i + 7;
        if code[after..].starts_with('{') {
            // The group's top-level items, each naming a module first.
            let (mut depth, mut start) = (0, after + 1);
            for (k, c) in code[after..].char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' | ',' if depth == 1 => {
                        let item = &code[start..after + k];
                        let name = ident(item);
                        if !name.is_empty() {
                            let at = start + (item.len() - item.trim_start().len());
                            refs.push((lines[at], name));
                        }
                        start = after + k + 1;
                        if c == '}' {
                            break;
                        }
                    }
                    '}' => depth -= 1,
                    _ => {}
                }
            }
        } else {
            refs.push((lines[i], ident(&code[after..])));
        }
        from = after;
    }
    refs
}

#[test]
fn modules_only_use_lower_layers() {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src");
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap();
    let declared: Vec<&str> = lib
        .lines()
        .filter_map(|l| l.strip_prefix("pub mod "))
        .map(|l| l.trim_end_matches(';'))
        .collect();
    let mut listed: Vec<&str> = LAYERS.iter().map(|l| l.0).collect();
    listed.sort_unstable();
    assert_eq!(
        declared, listed,
        "lib.rs modules and this test's layers differ"
    );
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut checked = 0;
    let mut violations = Vec::new();
    for file in &files {
        let rel = file.strip_prefix(&src).unwrap();
        let module = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        if module == "lib" {
            continue;
        }
        let own = layer(&module).unwrap_or_else(|| panic!("{module} has no layer"));
        let text = std::fs::read_to_string(file).unwrap();
        for (line, target) in crate_references(&text) {
            checked += 1;
            if target == module {
                continue;
            }
            match layer(&target) {
                Some(t) if t < own => {}
                _ => violations.push(format!(
                    "{}:{line}: {module} (layer {own}) uses {target} ({:?})",
                    rel.display(),
                    layer(&target)
                )),
            }
        }
    }
    assert!(
        checked > 50,
        "only {checked} references found: is the scan broken?"
    );
    assert!(violations.is_empty(), "{}", violations.join("\n"));
}

#[test]
fn the_scan_sees_references_and_skips_tests_and_comments() {
    let text = "use crate::tdf::Threshold;\n// crate::job in a comment\nfn f() { crate::io::x(); } // crate::job\nuse crate::{\n    mesh::{Mesh, MeshCheck},\n    tbss,\n};\n#[cfg(test)]\nuse crate::job;\n";
    let refs = crate_references(text);
    assert_eq!(
        refs,
        [
            (1, "tdf".to_string()),
            (3, "io".to_string()),
            (5, "mesh".to_string()),
            (6, "tbss".to_string())
        ]
    );
}

#[test]
fn the_library_depends_on_no_front_end_crate() {
    // `cargo tree -p porospline -e normal`: the library's normal dependencies, transitively.
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args([
            "tree",
            "-p",
            "porospline",
            "-e",
            "normal",
            "--prefix",
            "none",
            "--offline",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run cargo tree");
    assert!(
        out.status.success(),
        "cargo tree failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let tree = String::from_utf8_lossy(&out.stdout);
    let crates: Vec<&str> = tree
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert!(crates.contains(&"rayon"), "{tree}");
    for front_end in ["clap", "indicatif", "anyhow", "plotters"] {
        assert!(
            !crates.contains(&front_end),
            "the library depends on {front_end}:\n{tree}"
        );
    }
}
