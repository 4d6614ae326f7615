//! Command-line behaviour shared by every subcommand.

use std::process::{Command, Stdio};

/// A reader that goes away (`reachbc ... | head`) is not an error: the
/// output is dropped quietly, with no panic and the command's own exit code.
#[test]
fn a_closed_stdout_is_not_a_panic() {
    for args in [
        &["lie", "spec/car.yaml", "-p", "step", "--json"][..],
        &["lie", "spec/car.yaml", "-p", "step"][..],
        &["check", "tests/bad/unknown_key.yaml", "--json"][..],
    ] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_reachbc"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        let expected = if args[0] == "check" { 2 } else { 0 };
        assert_eq!(out.status.code(), Some(expected), "{args:?}: {stderr}");
    }
}

/// A certificate file whose fields have the wrong type is refused with a
/// located message, never read as a different instance.
#[test]
fn certificate_files_with_mistyped_fields_are_refused() {
    let dir = std::env::temp_dir().join(format!("reachbc-cert-types-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, body, says) in [
        (
            "mode",
            r#"{"coefficients": [-1.1, 0, 0, 1, 0, 1], "mode": 5}"#,
            "integer",
        ),
        (
            "inputs",
            r#"{"coefficients": [-1.1, 0, 0, 1, 0, 1], "inputs": [1, 2]}"#,
            "sequence",
        ),
        (
            "mode-name",
            r#"{"coefficients": [-1.1, 0, 0, 1, 0, 1], "mode": "open"}"#,
            "unknown mode",
        ),
    ] {
        let file = dir.join(format!("{name}.json"));
        std::fs::write(&file, body).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_reachbc"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args([
                "verify",
                "spec/linear_real.yaml",
                "-p",
                "reach_closed",
                "-c",
            ])
            .arg(&file)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {stderr}");
        assert!(
            stderr.contains("not a certificate record"),
            "{name}: {stderr}"
        );
        assert!(stderr.contains(says), "{name}: {stderr}");
        assert!(
            stderr.contains(&format!("{name}.json:1:")),
            "{name}: {stderr}"
        );
    }
}
