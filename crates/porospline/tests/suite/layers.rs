//! The structure the crate docs promise: modules in layers that only point down, and a library
//! with no front-end crates among its dependencies.

use std::path::{Path, PathBuf};

/// The library's modules, lowest layer first; a module may use only modules of lower layers.
const LAYERS: [(&str, usize); 10] = [
    ("bspline", 0),
    ("expr", 0),
    ("tbss", 1),
    ("tpms", 1),
    ("tdf", 2),
    ("extract", 3),
    ("mesh", 4),
    ("pipeline", 5),
    ("io", 6),
    ("job", 7),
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
/// (which sit at the bottom of each file, after `#[cfg(test)]`), with their line numbers.
fn crate_references(text: &str) -> Vec<(usize, String)> {
    let mut refs = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let code = line.trim_start();
        if code.starts_with("#[cfg(test)]") {
            break;
        }
        if code.starts_with("//") {
            continue;
        }
        let code = code.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(i) = rest.find("crate::") {
            let after = &rest[i + 7..];
            let name: String = after
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            refs.push((n + 1, name));
            rest = after;
        }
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
            if target.is_empty() {
                violations.push(format!(
                    "{}:{line}: a grouped `crate::{{..}}` import; write one `use crate::MODULE::..` per module so the layers can be checked",
                    rel.display()
                ));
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
    let text = "use crate::tdf::Threshold;\n// crate::job in a comment\nfn f() { crate::io::x(); } // crate::job\n#[cfg(test)]\nuse crate::job;\n";
    let refs: Vec<String> = crate_references(text).into_iter().map(|r| r.1).collect();
    assert_eq!(refs, ["tdf", "io"]);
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
