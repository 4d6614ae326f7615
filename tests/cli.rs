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
