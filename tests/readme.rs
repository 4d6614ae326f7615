//! The README's commands, run as written: the tutorial's spec is the one
//! in `examples/` and is certified as the README shows, and every line of
//! its examples block exits 0 (in a scratch directory, so that nothing is
//! written into the repository).

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

fn readme() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap()
}

/// The first fenced block of language `lang` after the line `heading`.
fn block_after(text: &str, heading: &str, lang: &str) -> String {
    let from = text
        .find(heading)
        .unwrap_or_else(|| panic!("README has no `{heading}`"));
    let fence = format!("```{lang}\n");
    let start = from
        + text[from..]
            .find(&fence)
            .unwrap_or_else(|| panic!("no {lang} block after `{heading}`"))
        + fence.len();
    let end = start + text[start..].find("```").unwrap();
    text[start..end].to_string()
}

#[test]
fn the_tutorial_spec_is_the_bundled_example_and_is_certified_for_all_time() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let shown = block_after(&readme(), "## Your own system in five minutes", "yaml");
    let bundled = std::fs::read_to_string(root.join("examples/tutorial.yaml")).unwrap();
    assert_eq!(
        shown, bundled,
        "README's tutorial spec differs from examples/tutorial.yaml"
    );
    let (code, v, err) = common::cli(&["reach", "examples/tutorial.yaml", "--json"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["certified"], true);
    assert_eq!(v["guarantee"]["kind"], "all-time", "{v}");
}

#[test]
fn every_example_command_of_the_readme_runs() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scratch = common::temp_dir("readme-examples");
    let link = |from: &Path, to: &Path| {
        if !to.exists() {
            std::os::unix::fs::symlink(from, to).unwrap();
        }
    };
    link(&root.join("spec"), &scratch.join("spec"));
    std::fs::create_dir_all(scratch.join("models")).unwrap();
    for entry in std::fs::read_dir(root.join("models")).unwrap() {
        let entry = entry.unwrap().path();
        link(
            &entry,
            &scratch.join("models").join(entry.file_name().unwrap()),
        );
    }
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_reachbc"));
    let path = format!(
        "{}:{}",
        bin.parent().unwrap().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let block = block_after(&readme(), "More examples", "sh");
    let lines: Vec<&str> = block
        .lines()
        .filter(|l| l.starts_with("reachbc "))
        .collect();
    assert!(lines.len() >= 8, "{block}");
    for line in lines {
        let out = Command::new("sh")
            .arg("-c")
            .arg(line)
            .current_dir(&scratch)
            .env("PATH", &path)
            .output()
            .unwrap();
        assert_eq!(
            out.status.code(),
            Some(0),
            "`{line}`:\n{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
}
