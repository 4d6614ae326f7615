//! Command-line behaviour shared by every subcommand.

use std::process::{Command, Stdio};

mod common;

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
    let dir = common::temp_dir("cert-types");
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

fn linear_real_variant(tag: &str, edit: impl Fn(String) -> String) -> std::path::PathBuf {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("reachbc-why-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root.join("spec/linear_real.yaml")).unwrap();
    let path = dir.join("spec.yaml");
    std::fs::write(&path, edit(text)).unwrap();
    path
}

fn synth_stderr_stdout(spec: &std::path::Path, problem: &str) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_reachbc"))
        .args(["synth", spec.to_str().unwrap(), "-p", problem])
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.code(), text)
}

/// Failures say why: a trajectory that really enters the unsafe set, a
/// problem without a horizon, an initial set that cannot be simulated.
#[test]
fn failures_say_why() {
    let blocked = linear_real_variant("blocked", |s| {
        s.replace(
            "  outside:\n",
            "  blocker:\n    ball: {center: {x: 0.3, y: 0}, radius: 0.1}\n  outside:\n",
        )
        .replace(
            "    initial: init\n    working_region: hull\n",
            "    initial: init\n    unsafe: blocker\n    working_region: hull\n",
        )
    });
    let (code, text) = synth_stderr_stdout(&blocked, "reach_hull");
    assert_eq!(code, Some(5), "{text}");
    assert!(text.contains("enters the unsafe set `blocker`"), "{text}");

    let no_horizon = linear_real_variant("horizon", |s| s.replacen("    horizon: 5\n", "", 1));
    let (code, text) = synth_stderr_stdout(&no_horizon, "reach_closed");
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("has no `horizon`"), "{text}");
    assert!(text.contains("spec line 37"), "{text}");
    assert!(text.contains("add `horizon: T`"), "{text}");

    let ball = linear_real_variant("ball", |s| {
        s.replace(
            "  init:\n    box: {x: [0.5, 1], y: [-0.25, 0.25]}\n",
            "  init:\n    ball: {center: {x: 0.75, y: 0}, radius: 0.2}\n",
        )
    });
    // A ball is simulated from inside it, and certified.
    let (code, text) = synth_stderr_stdout(&ball, "reach_closed");
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("CERTIFIED"), "{text}");
    // An unbounded initial set cannot be simulated, and says where it is.
    let half = linear_real_variant("halfspace", |s| {
        s.replace(
            "  init:\n    box: {x: [0.5, 1], y: [-0.25, 0.25]}\n",
            "  init:\n    halfspace: {normal: {x: 1}, bound: 1}\n",
        )
    });
    let (code, text) = synth_stderr_stdout(&half, "reach_hull");
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("does not bound state"), "{text}");
    assert!(text.contains("(spec line "), "{text}");
    assert!(text.contains("intersect it with a box"), "{text}");
}

/// `reach` on every bundled spec: a certified reach set, its guarantee,
/// and a picture.
#[test]
fn reach_gives_a_certified_reach_set_for_every_bundled_spec() {
    let dir = common::temp_dir("reach");
    for (spec, problem) in [
        ("spec/car.yaml", "step"),
        ("spec/linear_complex.yaml", "reach"),
        ("spec/linear_real.yaml", "reach_closed"),
        ("spec/linear_real.yaml", "reach_hull"),
    ] {
        let picture = dir.join(format!("{problem}.svg"));
        let out = Command::new(env!("CARGO_BIN_EXE_reachbc"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["reach", spec, "-p", problem, "--plot"])
            .arg(&picture)
            .arg("--json")
            .output()
            .unwrap();
        assert_eq!(
            out.status.code(),
            Some(0),
            "{spec} {problem}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["certified"], true);
        assert_eq!(v["reach_set"], "{B <= 0} ∩ Xb");
        assert!(v["guarantee"]["kind"].is_string(), "{v}");
        let svg = std::fs::read_to_string(&picture).unwrap();
        assert!(svg.contains("<svg"), "{spec} {problem}: not a picture");
        let text = Command::new(env!("CARGO_BIN_EXE_reachbc"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["reach", spec, "-p", problem])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&text.stdout);
        assert!(
            text.contains(": certified") && text.contains("B = "),
            "{text}"
        );
    }
}

/// `reach --out DIR`: the picture, the report, a certificate file that
/// `verify --certificate-file` proves, and the SMT-LIB of each condition;
/// a second run replaces the tree, and a directory reachbc did not write is
/// refused (exit 2) and left as it was.
#[test]
fn reach_writes_its_results_to_a_directory_it_owns() {
    let dir = common::temp_dir("reach-out");
    let out = dir.join("lc");
    let run = |target: &std::path::Path| {
        Command::new(env!("CARGO_BIN_EXE_reachbc"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["reach", "spec/linear_complex.yaml", "-p", "reach", "--out"])
            .arg(target)
            .arg("--json")
            .output()
            .unwrap()
    };
    for _ in 0..2 {
        let o = run(&out);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["files"].as_array().unwrap().len(), 19, "{v}");
    }
    assert!(
        std::fs::read_to_string(out.join("reach.svg"))
            .unwrap()
            .contains("<svg")
    );
    assert!(
        std::fs::read_to_string(out.join("reach.txt"))
            .unwrap()
            .contains("for all time")
    );
    for condition in ["contained", "init", "unsafe", "boundary", "flow"] {
        for dialect in ["z3", "cvc5", "dreal"] {
            let smt = out.join(format!("{dialect}/reach/certificate/{condition}.smt2"));
            assert!(
                std::fs::read_to_string(&smt)
                    .unwrap()
                    .contains("(check-sat)")
            );
        }
    }
    let o = Command::new(env!("CARGO_BIN_EXE_reachbc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "verify",
            "spec/linear_complex.yaml",
            "-p",
            "reach",
            "--certificate-file",
        ])
        .arg(out.join("certificate.json"))
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let foreign = dir.join("foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("notes.txt"), "mine").unwrap();
    let o = run(&foreign);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(
        std::fs::read_to_string(foreign.join("notes.txt")).unwrap(),
        "mine"
    );
    assert_eq!(std::fs::read_dir(&foreign).unwrap().count(), 1);
}

/// `certify --region declared` proves the MetaNN's certificate (or its
/// repair) on the problem's declared working region, here the double
/// integrator's domain box, and the record re-verifies from its file.
#[test]
fn certify_on_the_declared_region_is_re_proved_from_its_file() {
    let dir = common::temp_dir("certify-declared");
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_reachbc"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(args)
            .output()
            .unwrap()
    };
    let o = run(&[
        "certify",
        "spec/double_integrator.yaml",
        "-p",
        "plan_step",
        "--model",
        "models/double_integrator_plan_step",
        "--input",
        "ax=0.5,ay=0",
        "--region",
        "declared",
        "--timeout",
        "20s",
        "--json",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["certified"], true, "{v}");
    // The domain box: |x|, |y| <= 20 and |vx|, |vy| <= 5, each bound an ulp out.
    let bounds: Vec<f64> = v["region"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["bound"].as_f64().unwrap())
        .collect();
    assert_eq!(bounds.len(), 8, "{v}");
    assert!(
        bounds
            .iter()
            .all(|b| (b - 20.0).abs() < 1e-9 || (b - 5.0).abs() < 1e-9),
        "{bounds:?}"
    );
    let record = dir.join("declared.json");
    let mut body = v.clone();
    for key in ["ok", "path", "prediction_failure", "prediction", "times"] {
        body.as_object_mut().unwrap().remove(key);
    }
    std::fs::write(&record, body.to_string()).unwrap();
    let o = run(&[
        "verify",
        "spec/double_integrator.yaml",
        "-p",
        "plan_step",
        "--certificate-file",
        record.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
}

/// An initial set that reaches past a box domain is a warning, located at
/// the problem, in `check`'s text and JSON (exit code 0: the spec is
/// usable) and on `synth`'s stderr; a spec whose X0 lies inside has none.
#[test]
fn an_initial_set_past_the_domain_is_a_located_warning() {
    let spec = |init: &str| {
        format!(
            "system:\n  name: w\n  states: [x, y]\n  dynamics:\n    x: y\n    y: -x - y\nsets:\n  domain: {{box: {{x: [-2, 2], y: [-2, 2]}}}}\n  init: {init}\n  bad: {{box: {{x: [-2, -1.9], y: [-2, 2]}}}}\ntemplates:\n  q: {{degree: 2}}\nproblems:\n  p: {{domain: domain, initial: init, unsafe: bad, template: q, mode: closed, horizon: 10}}\n"
        )
    };
    let dir = std::env::temp_dir().join(format!("reachbc-lint-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let run = common::cli_text;
    let outside = dir.join("outside.yaml");
    std::fs::write(
        &outside,
        spec("{ball: {center: {x: 1.9, y: 0}, radius: 0.2}}"),
    )
    .unwrap();
    let path = outside.to_str().unwrap();
    let (code, text, _) = run(&["check", path]);
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("warning: problem `p`: the initial set `init` reaches x = 2.1, outside the domain `domain` (x in [-2, 2])"),
        "{text}"
    );
    assert!(text.contains(&format!("--> {path}:14:3")), "{text}");
    let (_, json, _) = run(&["check", path, "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["ok"], true);
    assert_eq!(v["diagnostics"][0]["severity"], "warning", "{json}");
    assert_eq!(v["diagnostics"][0]["line"], 14, "{json}");
    let (_, _, stderr) = run(&["synth", path]);
    assert!(stderr.contains("warning: problem `p`"), "{stderr}");
    let inside = dir.join("inside.yaml");
    std::fs::write(
        &inside,
        spec("{ball: {center: {x: 1.7, y: 0}, radius: 0.2}}"),
    )
    .unwrap();
    let (code, text, _) = run(&["check", inside.to_str().unwrap(), "--json"]);
    assert_eq!(code, Some(0), "{text}");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["diagnostics"], serde_json::json!([]), "{text}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A closed-mode failure whose simulated starts lie past the domain (an
/// X0 that reaches past it) says so, and does not call them trajectories
/// that leave the domain "by t = 0": SIR epidemics, whose rest points
/// (every state with no infected) leave no strictly entering boundary.
#[test]
fn a_start_past_the_domain_is_not_said_to_leave_it() {
    let dir = common::temp_dir("closed-start-outside");
    let spec = dir.join("sir.yaml");
    std::fs::write(
        &spec,
        "system:\n  name: sir\n  states: [s, i, r]\n  dynamics:\n    s: -0.3*s*i\n    i: 0.3*s*i - 0.1*i\n    r: 0.1*i\n\
         sets:\n  domain: {box: {s: [0, 1], i: [0, 1], r: [0, 1]}}\n\
         \x20 init: {box: {s: [0.95, 1.01], i: [0.01, 0.05], r: [0, 0]}}\n\
         \x20 bad: {box: {i: [0.4, 1]}}\n\
         templates:\n  t: {degree: 2}\n\
         problems:\n  p: {domain: domain, initial: init, unsafe: bad, template: t, mode: closed, horizon: 100}\n",
    )
    .unwrap();
    let (code, text, _) = common::cli_text(&["synth", spec.to_str().unwrap(), "--timeout", "3s"]);
    assert_eq!(code, Some(5), "{text}");
    assert!(
        text.contains("the initial set reaches past the domain (the simulated start (s = 1.0100"),
        "{text}"
    );
    assert!(!text.contains("leave the domain"), "{text}");
    std::fs::remove_dir_all(&dir).ok();
}
