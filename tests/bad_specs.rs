//! The bad-spec corpus: every file under `tests/bad/` starts with
//! `# expect: LINE:COL MESSAGE` and must produce a diagnostic at exactly that
//! position whose message contains MESSAGE, from the library and from the
//! CLI (exit code 2, located text and JSON), without panicking.

use std::path::{Path, PathBuf};
use std::process::Command;

fn corpus() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> =
        std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
            .collect();
    files.sort();
    files
}

struct Expectation {
    line: usize,
    column: usize,
    message: String,
}

fn expectation(source: &str, path: &Path) -> Expectation {
    let first = source.lines().next().unwrap_or_default();
    let rest = first
        .strip_prefix("# expect: ")
        .unwrap_or_else(|| panic!("{}: no `# expect:` line", path.display()));
    let (pos, message) = rest.split_once(' ').unwrap();
    let (line, column) = pos.split_once(':').unwrap();
    Expectation {
        line: line.parse().unwrap(),
        column: column.parse().unwrap(),
        message: message.to_string(),
    }
}

#[test]
fn corpus_is_large_enough() {
    assert!(corpus().len() >= 20, "the bad-spec corpus shrank");
}

#[test]
fn every_bad_spec_gets_its_located_diagnostic() {
    let mut failures = Vec::new();
    for path in corpus() {
        let source = std::fs::read_to_string(&path).unwrap();
        let want = expectation(&source, &path);
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        match reachbc::front::parse_spec(&source, &name) {
            Ok(_) => failures.push(format!("{name}: accepted")),
            Err(diags) => {
                let hit = diags.iter().any(|d| {
                    d.line == want.line
                        && d.column == want.column
                        && d.message.contains(&want.message)
                });
                if !hit {
                    let got: Vec<String> = diags
                        .iter()
                        .map(|d| format!("{}:{} {}", d.line, d.column, d.message))
                        .collect();
                    failures.push(format!(
                        "{name}: wanted {}:{} `{}`, got {got:?}",
                        want.line, want.column, want.message
                    ));
                }
                assert!(diags.iter().all(|d| d.file == name));
            }
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn cli_reports_bad_specs_with_exit_code_2() {
    for path in corpus() {
        let source = std::fs::read_to_string(&path).unwrap();
        let want = expectation(&source, &path);
        let out = Command::new(env!("CARGO_BIN_EXE_reachbc"))
            .arg("check")
            .arg(&path)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{}", path.display());
        let stderr = String::from_utf8_lossy(&out.stderr);
        let location = format!("{}:{}:{}", path.display(), want.line, want.column);
        assert!(
            stderr.contains(&location),
            "{}: no `{location}` in\n{stderr}",
            path.display()
        );
        assert!(
            stderr.contains('^'),
            "{}: no caret in\n{stderr}",
            path.display()
        );

        let out = Command::new(env!("CARGO_BIN_EXE_reachbc"))
            .args(["check", "--json"])
            .arg(&path)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["ok"], false);
        let diags = v["diagnostics"].as_array().unwrap();
        assert!(diags.iter().any(|d| {
            d["line"] == want.line
                && d["column"] == want.column
                && d["message"].as_str().unwrap().contains(&want.message)
                && d["file"]
                    .as_str()
                    .unwrap()
                    .ends_with(&*path.file_name().unwrap().to_string_lossy())
        }));
    }
}

#[test]
fn missing_file_is_an_io_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_reachbc"))
        .args(["check", "no/such/spec.yaml", "--json"])
        .output()
        .unwrap();
    // I/O failures exit 1; mistakes in the spec exit 2.
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        v["diagnostics"][0]["message"]
            .as_str()
            .unwrap()
            .contains("cannot read spec")
    );
}

/// A controller that fails to read is reported where it fails, once: not
/// again as "does not set input(s)" nor where a problem names it.
#[test]
fn a_broken_controller_is_reported_once() {
    let spec = |controller: &str| {
        format!(
            "system:\n  name: s\n  states: [x]\n  inputs: [u]\n  dynamics:\n    x: -x + u\n\
             controllers:\n  pd:\n{controller}\
             sets:\n  d: {{box: {{x: [-2, 2]}}}}\n  i: {{box: {{x: [0, 0.5]}}}}\n  b: {{box: {{x: [1.5, 2]}}}}\n\
             templates:\n  q: {{degree: 2}}\n\
             problems:\n  p: {{domain: d, initial: i, unsafe: b, template: q, controller: pd}}\n"
        )
    };
    let cases = [
        // A law where the `feedback` map should be.
        ("    u: -2*x\n", "unknown key `u`"),
        // A law that names no state.
        ("    feedback:\n      u: -2*xx\n", "xx"),
    ];
    for (controller, message) in cases {
        let source = spec(controller);
        let diags = reachbc::front::parse_spec(&source, "s.yaml").unwrap_err();
        let messages: Vec<&str> = diags.iter().map(|d| d.message.as_str()).collect();
        assert_eq!(messages.len(), 1, "{messages:?}");
        assert!(messages[0].contains(message), "{messages:?}");
    }
    // A well-formed controller is still found by name.
    let source = spec("    feedback:\n      u: -2*x\n");
    assert!(reachbc::front::parse_spec(&source, "s.yaml").is_ok());
}
