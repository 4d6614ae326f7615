//! Golden files: `generated/<spec>/` holds exactly what `reachbc compile`
//! writes for each bundled spec, byte for byte. `UPDATE_GOLDEN=1 cargo test
//! --test golden` rewrites them; review the diff before committing.

mod common;

use reachbc::back::smtlib::SmtOptions;
use std::path::Path;
use std::process::Command;

#[test]
fn generated_files_match_the_compiler() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let update = std::env::var("UPDATE_GOLDEN").is_ok_and(|v| v == "1");
    let mut problems = Vec::new();
    let specs = common::bundled_specs();
    assert!(specs.len() >= 3, "the three case studies must be bundled");
    for spec_path in specs {
        let stem = spec_path.file_stem().unwrap().to_string_lossy().to_string();
        let (spec, _) = reachbc::load_spec(&root.join(&spec_path)).unwrap_or_else(|(d, src)| {
            panic!("{}", reachbc::front::render_diagnostics(&d, &src));
        });
        let files = reachbc::compile(&spec, &SmtOptions::default());
        let dir = root.join("generated").join(&stem);
        if update {
            let _ = std::fs::remove_dir_all(&dir);
            reachbc::back::write_tree(&dir, &files).unwrap();
            continue;
        }
        // The manifest of what compile wrote is checked below, by name.
        let on_disk: Vec<String> = common::list_files(&dir)
            .into_iter()
            .filter(|p| p != reachbc::back::MANIFEST)
            .collect();
        let mut expected: Vec<String> = files.iter().map(|f| f.path.clone()).collect();
        expected.sort();
        for missing in expected.iter().filter(|p| !on_disk.contains(p)) {
            problems.push(format!("generated/{stem}/{missing}: missing"));
        }
        for extra in on_disk.iter().filter(|p| !expected.contains(p)) {
            problems.push(format!(
                "generated/{stem}/{extra}: not produced by the compiler"
            ));
        }
        let listed = std::fs::read_to_string(dir.join(reachbc::back::MANIFEST)).unwrap_or_default();
        if listed.lines().collect::<Vec<_>>() != expected {
            problems.push(format!(
                "generated/{stem}/{}: does not list exactly the compiled files",
                reachbc::back::MANIFEST
            ));
        }
        for f in &files {
            if let Ok(text) = std::fs::read_to_string(dir.join(&f.path))
                && text != f.contents
            {
                problems.push(format!("generated/{stem}/{}: differs", f.path));
            }
        }
    }
    assert!(
        problems.is_empty(),
        "golden files are out of date:\n{}\nrun `UPDATE_GOLDEN=1 cargo test --test golden` and review the diff",
        problems.join("\n")
    );
}

#[test]
fn compilation_is_deterministic() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for spec_path in common::bundled_specs() {
        let (spec, _) = reachbc::load_spec(&root.join(&spec_path)).ok().unwrap();
        let a = reachbc::compile(&spec, &SmtOptions::default());
        let b = reachbc::compile(&spec, &SmtOptions::default());
        assert_eq!(a, b);
    }
}

#[test]
fn cli_compile_writes_what_it_reports() {
    let out = common::temp_dir("cli-compile");
    let cmd = Command::new(env!("CARGO_BIN_EXE_reachbc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["compile", "spec/linear_real.yaml", "--json", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        cmd.status.success(),
        "{}",
        String::from_utf8_lossy(&cmd.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&cmd.stdout).unwrap();
    assert_eq!(v["ok"], true);
    let files = v["files"].as_array().unwrap();
    // Every file it reports, and the manifest of them.
    assert_eq!(files.len() + 1, common::list_files(&out).len());
    assert!(out.join(reachbc::back::MANIFEST).is_file());
    for f in files {
        assert!(Path::new(f.as_str().unwrap()).is_file());
    }
    let flow = out.join("z3/reach_closed/valid/flow.smt2");
    assert!(files.iter().any(|f| Path::new(f.as_str().unwrap()) == flow));
    // The CLI output equals the golden copy.
    let golden = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("generated/linear_real/z3/reach_closed/valid/flow.smt2");
    assert_eq!(
        std::fs::read_to_string(flow).unwrap(),
        std::fs::read_to_string(golden).unwrap()
    );

    // A dialect filter writes only that dialect (plus the model dump).
    let only = common::temp_dir("cli-compile-dreal");
    let cmd = Command::new(env!("CARGO_BIN_EXE_reachbc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["compile", "spec/car.yaml", "--dialect", "dreal", "--out"])
        .arg(&only)
        .output()
        .unwrap();
    assert!(cmd.status.success());
    assert!(
        common::list_files(&only)
            .iter()
            .all(|p| p == "model.txt" || p == reachbc::back::MANIFEST || p.starts_with("dreal/"))
    );
    // Compiling again into the same tree, for another dialect, leaves no
    // file of the first behind.
    let again = Command::new(env!("CARGO_BIN_EXE_reachbc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["compile", "spec/car.yaml", "--dialect", "z3", "--out"])
        .arg(&only)
        .output()
        .unwrap();
    assert!(again.status.success());
    let left = common::list_files(&only);
    assert!(left.iter().any(|p| p.starts_with("z3/")));
    assert!(!left.iter().any(|p| p.starts_with("dreal/")), "{left:?}");
    // A directory that compile did not write is refused, untouched.
    let foreign = common::temp_dir("cli-compile-foreign");
    std::fs::write(foreign.join("notes.txt"), "mine").unwrap();
    let refused = Command::new(env!("CARGO_BIN_EXE_reachbc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["compile", "spec/car.yaml", "--out"])
        .arg(&foreign)
        .output()
        .unwrap();
    assert_eq!(refused.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("not written by `reachbc compile`"));
    assert_eq!(common::list_files(&foreign), ["notes.txt"]);
    let bad = Command::new(env!("CARGO_BIN_EXE_reachbc"))
        .args(["compile", "spec/car.yaml", "--dialect", "yices", "--out"])
        .arg(&only)
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
}

#[test]
fn cli_check_and_lie_json() {
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_reachbc"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(args)
            .output()
            .unwrap();
        (
            out.status.code(),
            serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap(),
        )
    };
    let (code, v) = run(&["check", "spec/car.yaml", "--json"]);
    assert_eq!(code, Some(0));
    assert_eq!(v["ok"], true);
    assert_eq!(v["diagnostics"].as_array().unwrap().len(), 0);
    assert_eq!(v["spec"]["states"], serde_json::json!(["x", "y", "theta"]));
    assert_eq!(
        v["spec"]["templates"][0]["basis"].as_array().unwrap().len(),
        10
    );

    let (code, v) = run(&[
        "lie",
        "spec/linear_complex.yaml",
        "--problem",
        "reach",
        "--certificate",
        "valid",
        "--json",
    ]);
    assert_eq!(code, Some(0));
    // V = x'Px with A'P + PA = -I: the Lie derivative is exactly -(x^2 + y^2).
    assert_eq!(v["lie"], "-x^2 - y^2");

    let (code, v) = run(&["lie", "spec/car.yaml", "--json"]);
    assert_eq!(
        code,
        Some(2),
        "the car has three problems: --problem is required"
    );
    assert_eq!(v["ok"], false);
    let (code, _) = run(&["lie", "spec/car.yaml", "--problem", "nope", "--json"]);
    assert_eq!(code, Some(2));
}
