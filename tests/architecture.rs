//! The pipeline's layering (docs/architecture.md): a module of the library
//! imports only from its own stage and the stages before it. This reads the
//! sources and fails on any `crate::<stage>` path that runs back up the
//! pipeline, or across two stages of the same rank.

use std::path::{Path, PathBuf};

/// Stages in pipeline order; stages that share a rank must not import each
/// other.
const STAGES: &[(&str, u32)] = &[
    ("symbolic", 0),
    ("stats", 0),
    ("ir", 1),
    ("front", 2),
    ("model", 3),
    ("back", 4),
    ("exec", 4),
    ("sim", 5),
    ("verify", 6),
    ("synth", 7),
    ("learn", 8),
    ("plan", 9),
    ("plot", 10),
    ("fuzz", 11),
];

fn rank(stage: &str) -> Option<u32> {
    STAGES.iter().find(|(s, _)| *s == stage).map(|(_, r)| *r)
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The stage a source file belongs to: its first path component under
/// `src/` (a file `src/plot.rs` is stage `plot`).
fn stage_of(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).ok()?;
    let first = rel.components().next()?.as_os_str().to_str()?;
    Some(first.trim_end_matches(".rs").to_string())
}

/// Every `crate::<name>` in the text (comments included: a doc link that
/// runs back up the pipeline is a dependency of the reader too).
fn crate_paths(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + "crate::".len()..];
        let name: String = rest
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect();
        out.push(name);
    }
    out
}

#[test]
fn no_module_imports_from_a_later_stage() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut violations = Vec::new();
    let mut checked = 0;
    for f in &files {
        let Some(stage) = stage_of(&src, f) else {
            continue;
        };
        // The binary (main.rs, cli/) and the crate root sit above every
        // stage.
        let Some(own) = rank(&stage) else {
            assert!(
                ["lib", "main", "cli"].contains(&stage.as_str()),
                "{}: a folder that is no stage of docs/architecture.md",
                f.display()
            );
            continue;
        };
        checked += 1;
        let text = std::fs::read_to_string(f).unwrap();
        for used in crate_paths(&text) {
            let Some(r) = rank(&used) else {
                continue; // crate::load_spec and other root items
            };
            if used != stage && r >= own {
                violations.push(format!("{}: uses crate::{used}", f.display()));
            }
        }
    }
    assert!(checked > 30, "only {checked} stage files found");
    assert!(
        violations.is_empty(),
        "imports that run back up the pipeline:\n{}",
        violations.join("\n")
    );
}

#[test]
fn the_binary_alone_holds_the_cli_and_the_benchmarks() {
    let lib =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs")).unwrap();
    assert!(!lib.contains("pub mod bench"), "bench is part of the CLI");
    assert!(
        !lib.contains("pub mod cli"),
        "the CLI is part of the binary"
    );
}
