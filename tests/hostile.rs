//! Hostile input: the reproducers of issue 18, each with the behaviour it
//! must now have (a located error and the right exit code, never a panic,
//! an abort or a silently different result).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The tests that measure time run alone ([`alone`]); every other test
/// of this file shares the machine ([`shared`]), so that a timing is never
/// taken while the fuzz run or a dataset loop of another test competes for
/// the two cores.
static MACHINE: std::sync::RwLock<()> = std::sync::RwLock::new(());

fn alone() -> std::sync::RwLockWriteGuard<'static, ()> {
    MACHINE
        .write()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn shared() -> std::sync::RwLockReadGuard<'static, ()> {
    MACHINE
        .read()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn reachbc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_reachbc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stdout)))
}

/// A copy of `spec/linear_real.yaml` with `from` replaced by `to`.
fn linear_real_with(dir: &Path, from: &str, to: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("spec/linear_real.yaml")).unwrap();
    assert!(text.contains(from));
    let path = dir.join("spec.yaml");
    std::fs::write(&path, text.replace(from, to)).unwrap();
    path
}

fn no_crash(o: &Output) {
    let code = o.status.code();
    assert!(
        code.is_some() && code != Some(101) && code != Some(134),
        "{code:?}: {}",
        stderr(o)
    );
}

#[test]
fn a_deep_power_chain_is_refused_where_it_starts_to_nest() {
    let _machine = shared();
    let dir = common::temp_dir("hostile-pow");
    let chain = format!("-x + 0*{}x", "x^".repeat(3000));
    let spec = linear_real_with(&dir, "x: -x\n", &format!("x: \"{chain}\"\n"));
    for sub in ["check", "compile", "verify"] {
        let mut args = vec![sub, spec.to_str().unwrap()];
        match sub {
            "compile" => args.extend(["--out", dir.to_str().unwrap()]),
            "verify" => args.extend(["-p", "reach_closed", "-c", "valid"]),
            _ => {}
        }
        let o = reachbc(&args);
        no_crash(&o);
        assert_eq!(o.status.code(), Some(2), "{sub}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("operators nested deeper than 100"),
            "{sub}: {}",
            stderr(&o)
        );
        assert!(stderr(&o).contains("spec.yaml:7:"), "{}", stderr(&o));
    }
}

#[test]
fn a_yaml_alias_bomb_is_refused_without_expanding() {
    let _machine = shared();
    let dir = common::temp_dir("hostile-alias");
    let mut text = String::from(
        "a: &a [\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\"]\n",
    );
    for (prev, name) in ["a", "b", "c", "d", "e", "f", "g", "h"]
        .iter()
        .zip(["b", "c", "d", "e", "f", "g", "h", "i"])
    {
        let refs = vec![format!("*{prev}"); 9].join(",");
        text.push_str(&format!("{name}: &{name} [{refs}]\n"));
    }
    let path = dir.join("bomb.yaml");
    std::fs::write(&path, text).unwrap();
    let o = reachbc(&["check", path.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("expands to more than"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn an_endless_input_is_not_read_to_the_end() {
    let _machine = shared();
    let o = reachbc(&["check", "/dev/zero", "--json"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v = json(&o);
    assert!(
        v["diagnostics"][0]["message"]
            .as_str()
            .unwrap()
            .contains("larger than")
    );
}

#[test]
fn a_damaged_model_sidecar_is_refused_on_load() {
    let _machine = shared();
    let dir = common::temp_dir("hostile-model");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for f in [
        "car_plan_step.bpk",
        "car_plan_step.m1.bpk",
        "car_plan_step.m2.bpk",
        "car_plan_step.m3.bpk",
    ] {
        std::fs::copy(root.join("models").join(f), dir.join(f)).unwrap();
    }
    let mut meta: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("models/car_plan_step.json")).unwrap(),
    )
    .unwrap();
    meta["x_std"] = serde_json::json!([1.0]);
    std::fs::write(dir.join("car_plan_step.json"), meta.to_string()).unwrap();
    let model = dir.join("car_plan_step");
    let o = reachbc(&[
        "plan",
        "spec/car.yaml",
        "--model",
        model.to_str().unwrap(),
        "--layout",
        "1",
    ]);
    no_crash(&o);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("damaged model"), "{}", stderr(&o));
}

fn dataset_args(out: &Path) -> Vec<String> {
    [
        "dataset",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "--count",
        "6",
        "--augment",
        "2",
        "--seed",
        "5",
        "--out",
        out.to_str().unwrap(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

fn run_dataset(out: &Path) -> Output {
    let args = dataset_args(out);
    reachbc(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

/// Resume equals an uninterrupted run, byte for byte, whatever record
/// boundary the first run was cut at (augmentations included), and the same
/// seed gives the same bytes.
#[test]
fn a_dataset_resumed_at_any_record_boundary_equals_an_uninterrupted_run() {
    let _machine = shared();
    let dir = common::temp_dir("hostile-resume");
    let full = dir.join("full.jsonl");
    assert!(run_dataset(&full).status.success());
    let again = dir.join("again.jsonl");
    assert!(run_dataset(&again).status.success());
    let bytes = std::fs::read(&full).unwrap();
    assert_eq!(
        bytes,
        std::fs::read(&again).unwrap(),
        "same seed, other bytes"
    );
    let lines: Vec<&[u8]> = bytes.split_inclusive(|b| *b == b'\n').collect();
    assert!(lines.len() > 8, "too few records to test: {}", lines.len());
    assert!(
        String::from_utf8_lossy(&bytes).contains("\"augment\":1"),
        "no augmentation to test"
    );
    let cut = dir.join("cut.jsonl");
    for k in 0..lines.len() {
        std::fs::write(&cut, lines[..k].concat()).unwrap();
        let o = run_dataset(&cut);
        assert!(o.status.success(), "cut at {k}: {}", stderr(&o));
        assert_eq!(std::fs::read(&cut).unwrap(), bytes, "cut at record {k}");
    }
}

#[test]
fn a_second_writer_is_refused_while_the_first_holds_the_file() {
    let _machine = shared();
    let dir = common::temp_dir("hostile-lock");
    let out = dir.join("d.jsonl");
    let held = std::fs::File::create(&out).unwrap();
    held.try_lock().unwrap();
    let o = run_dataset(&out);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("another reachbc run"), "{}", stderr(&o));
    drop(held);
    assert!(run_dataset(&out).status.success());
}

#[test]
fn a_file_that_is_not_a_dataset_is_never_truncated() {
    let _machine = shared();
    let dir = common::temp_dir("hostile-notdata");
    let config = dir.join("config.json");
    std::fs::write(&config, r#"{"threads": 2}"#).unwrap();
    let o = run_dataset(&config);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("not a dataset record"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        std::fs::read_to_string(&config).unwrap(),
        r#"{"threads": 2}"#
    );
}

#[test]
fn a_whole_last_record_without_its_newline_is_kept() {
    let _machine = shared();
    let dir = common::temp_dir("hostile-newline");
    let full = dir.join("full.jsonl");
    assert!(run_dataset(&full).status.success());
    let text = std::fs::read_to_string(&full).unwrap();
    let first = text.lines().next().unwrap();
    let cut = dir.join("cut.jsonl");
    std::fs::write(&cut, first).unwrap();
    let o = run_dataset(&cut);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&cut).unwrap(), text);
}

fn verify_file(spec: &str, problem: &str, body: &str, dir: &Path, name: &str) -> Output {
    let path = dir.join(name);
    std::fs::write(&path, body).unwrap();
    reachbc(&[
        "verify",
        spec,
        "-p",
        problem,
        "--certificate-file",
        path.to_str().unwrap(),
        "--json",
    ])
}

#[test]
fn certificate_files_with_unknown_or_repeated_keys_are_refused() {
    let _machine = shared();
    let dir = common::temp_dir("hostile-cert");
    for (name, body, says) in [
        (
            "typo",
            r#"{"coefficients": [-1.1, 0, 0, 1, 0, 1], "intial": {"x": [0, 1]}}"#,
            "unknown field `intial`",
        ),
        (
            "dup",
            r#"{"coefficients": [-1.1, 0, 0, 1, 0, 1], "initial": {"x": [0.5, 1], "x": [0, 0.1], "y": [0, 0.1]}}"#,
            "duplicate key `x`",
        ),
        (
            "states",
            r#"{"coefficients": [-1.1, 0, 0, 1, 0, 1], "states": [1, "y"]}"#,
            "invalid type",
        ),
        (
            "inputs",
            r#"{"coefficients": [-1.1, 0, 0, 1, 0, 1], "inputs": [1, 2]}"#,
            "invalid type",
        ),
    ] {
        let o = verify_file("spec/linear_real.yaml", "reach_closed", body, &dir, name);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        let v = json(&o);
        let msg = v["error"].as_str().unwrap();
        assert!(msg.contains(says), "{name}: {msg}");
        assert!(
            msg.contains(&format!("{name}:1:")),
            "{name}: not located: {msg}"
        );
    }
}

#[test]
fn a_certificate_name_is_not_shadowed_by_a_file_of_that_name() {
    let _machine = shared();
    let dir = common::temp_dir("hostile-name");
    std::fs::write(dir.join("valid"), "not json").unwrap();
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("spec/linear_real.yaml");
    let o = Command::new(env!("CARGO_BIN_EXE_reachbc"))
        .current_dir(&dir)
        .args([
            "verify",
            spec.to_str().unwrap(),
            "-p",
            "reach_closed",
            "-c",
            "valid",
            "--json",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(json(&o).get("instance").is_none());
}

#[test]
fn verify_says_which_instance_a_certificate_file_replaced() {
    let _machine = shared();
    let dir = common::temp_dir("hostile-instance");
    let o = verify_file(
        "spec/linear_real.yaml",
        "reach_closed",
        r#"{"coefficients": [-1.1, 0, 0, 1, 0, 1], "initial": {"x": ["1/2", "3/5"], "y": [0, 0.125]}}"#,
        &dir,
        "cert.json",
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["instance"]["overrides"], serde_json::json!(["initial"]));
    assert_eq!(
        v["instance"]["initial"]["x"],
        serde_json::json!(["1/2", "3/5"])
    );
    let path = dir.join("cert.json");
    let text = reachbc(&[
        "verify",
        "spec/linear_real.yaml",
        "-p",
        "reach_closed",
        "-c",
        path.to_str().unwrap(),
    ]);
    assert!(
        String::from_utf8_lossy(&text.stdout).contains("(not the spec's): initial x in [1/2, 3/5]"),
        "{}",
        String::from_utf8_lossy(&text.stdout)
    );
}

/// `0.6` as a double is below 3/5: a certificate checked on the rounded
/// box could be valid there and invalid on the spec's set. Bounds are
/// written and read exactly.
#[test]
fn initial_bounds_are_written_and_checked_exactly() {
    let _machine = shared();
    let dir = common::temp_dir("hostile-exact");
    let spec = linear_real_with(
        &dir,
        "x: [0.5, 1], y: [-0.25, 0.25]",
        "x: [0.5, 0.6], y: [-0.25, 0.25]",
    );
    let o = reachbc(&[
        "synth",
        spec.to_str().unwrap(),
        "-p",
        "reach_hull",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["initial"]["x"], serde_json::json!([0.5, "3/5"]));
    // x - c with 2·f64(0.3) = f64(0.6) < c < 3/5: B <= 0 on the rounded box,
    // not on the exact one (at x = 3/5).
    let crafted = r#"{"coefficients": ["-0.59999999999999999", 1, 0, 0, 0, 0], "initial": {"x": [0.5, "3/5"], "y": [-0.25, 0.25]}}"#;
    let o = verify_file(
        spec.to_str().unwrap(),
        "reach_hull",
        crafted,
        &dir,
        "crafted.json",
    );
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let v = json(&o);
    let init = v["conditions"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "init")
        .unwrap();
    assert_eq!(init["verdict"], "invalid", "{v}");
}

#[test]
fn an_unwritable_plot_is_an_io_error_with_a_plain_message() {
    let _machine = shared();
    let o = reachbc(&[
        "synth",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "--plot",
        "/nonexistent/dir/x.png",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("cannot write /nonexistent/dir/x.png"), "{e}");
    assert!(!e.contains("Os {"), "{e}");
}

fn verdicts(o: &Output) -> (String, serde_json::Value) {
    let v = json(o);
    let defined = v["conditions"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "defined")
        .cloned()
        .unwrap_or(serde_json::Value::Null);
    (v["verdict"].as_str().unwrap().to_string(), defined)
}

/// Where the field is undefined in the working region, no certificate is
/// valid, even when simplification cancelled the undefined operation.
#[test]
fn a_field_undefined_in_the_region_is_never_valid() {
    let _machine = shared();
    let dir = common::temp_dir("hostile-defined");
    let singular = linear_real_with(&dir, "x: -x\n", "x: -x + 0.0001/x\n");
    let o = reachbc(&[
        "verify",
        singular.to_str().unwrap(),
        "-p",
        "reach_closed",
        "-c",
        "valid",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let (verdict, defined) = verdicts(&o);
    assert_eq!(verdict, "invalid");
    assert_eq!(defined["verdict"], "invalid", "{defined}");

    let cancelled = dir.join("cancelled");
    std::fs::create_dir_all(&cancelled).unwrap();
    let cancelled = linear_real_with(
        &cancelled,
        "x: -x\n",
        "x: \"-x + 0*(1/(sin(x)^2 + cos(x)^2 - 1))\"\n",
    );
    let o = reachbc(&[
        "verify",
        cancelled.to_str().unwrap(),
        "-p",
        "reach_closed",
        "-c",
        "valid",
        "--timeout",
        "1s",
        "--json",
    ]);
    let (verdict, defined) = verdicts(&o);
    assert_ne!(verdict, "valid", "{}", String::from_utf8_lossy(&o.stdout));
    assert_ne!(defined["verdict"], "valid");

    // Defined everywhere: the condition is proved and the verdict stands.
    let fine = dir.join("fine");
    std::fs::create_dir_all(&fine).unwrap();
    let fine = linear_real_with(&fine, "x: -x\n", "x: -x/(1 + y^2)\n");
    let o = reachbc(&[
        "verify",
        fine.to_str().unwrap(),
        "-p",
        "reach_closed",
        "-c",
        "valid",
        "--json",
    ]);
    let (verdict, defined) = verdicts(&o);
    assert_eq!(defined["verdict"], "valid", "{defined}");
    assert_eq!(verdict, "valid", "{}", String::from_utf8_lossy(&o.stdout));
}

#[test]
fn an_identically_zero_denominator_is_refused_by_check() {
    let _machine = shared();
    let dir = common::temp_dir("hostile-zero-denominator");
    let spec = linear_real_with(&dir, "x: -x\n", "x: \"-x + 1/((x+1)^2 - x^2 - 2*x - 1)\"\n");
    let o = reachbc(&["check", spec.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("identically zero"), "{}", stderr(&o));
    assert!(stderr(&o).contains("spec.yaml:7:"), "{}", stderr(&o));
}

/// A spec with tens of thousands of states and parameters is read (the
/// reader is linear in the source; `reachbc bench reader` measures it).
#[test]
fn a_large_spec_is_read_whole() {
    let _machine = shared();
    let dir = common::temp_dir("hostile-large");
    let n = 20_000;
    let mut text = String::from("system:\n  name: big\n  states: [");
    text.push_str(
        &(0..n)
            .map(|i| format!("x{i}"))
            .collect::<Vec<_>>()
            .join(", "),
    );
    text.push_str("]\n  parameters:\n");
    for i in 0..n {
        text.push_str(&format!("    k{i}: {}\n", i % 7 + 1));
    }
    text.push_str("  dynamics:\n");
    for i in 0..n {
        text.push_str(&format!("    x{i}: -k{i}*x{i}\n"));
    }
    let path = dir.join("big.yaml");
    std::fs::write(&path, text).unwrap();
    let o = reachbc(&["check", path.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(json(&o)["spec"]["states"].as_array().unwrap().len(), n);
}

/// A 4-D polynomial system with a degree-4 template (35 coefficients),
/// whose synthesis runs past 10 s unbounded, written to `dir/chain4.yaml`
/// with `problem_tail` (indented keys) ending its problem `reach`.
fn chain4(dir: &Path, problem_tail: &str) -> PathBuf {
    let path = dir.join("chain4.yaml");
    std::fs::write(
        &path,
        format!(
            "system:
  name: chain4
  states: [a, b, c, d]
  dynamics:
    a: -a + b - a^3
    b: -b + c + a*d
    c: -c + d - b*c^2
    d: -d - a*b + c^3
sets:
  domain:
    box: {{a: [-2, 2], b: [-2, 2], c: [-2, 2], d: [-2, 2]}}
  init:
    box: {{a: [0.1, 0.3], b: [0.1, 0.3], c: [0.1, 0.3], d: [0.1, 0.3]}}
  region:
    box: {{a: [-1.5, 1.5], b: [-1.5, 1.5], c: [-1.5, 1.5], d: [-1.5, 1.5]}}
templates:
  quartic:
    states: [a, b, c, d]
    degree: 4
problems:
  reach:
    domain: domain
    initial: init
    working_region: region
    template: quartic
    mode: working-region
    horizon: 5
{problem_tail}"
        ),
    )
    .unwrap();
    path
}

/// Every subcommand with a time limit ends by it (5% and 50 ms over at
/// most, besides the process's own start and exit, measured here),
/// whatever the input costs: here a field whose model takes far longer to
/// build than the limit, and a solver left without an answer.
#[test]
fn time_limits_hold_end_to_end() {
    let _machine = alone();
    let dir = common::temp_dir("hostile-deadline");
    let heavy = linear_real_with(&dir, "x: -x\n", "x: \"-(x + y + 1)^64\"\n");
    let chain = chain4(
        &dir,
        "    certificates:
      guess: \"a^4 + b^4 + c^4 + d^4 + 0.37*a*b*c*d - 0.9*a^2*b^2 + 0.3*c^3*d - 1.3\"
",
    );
    let (heavy, chain) = (heavy.to_str().unwrap(), chain.to_str().unwrap());
    let runs: [(&[&str], u64); 4] = [
        (
            &[
                "verify",
                heavy,
                "-p",
                "reach_closed",
                "-c",
                "valid",
                "--timeout",
                "1s",
            ],
            1000,
        ),
        (
            &[
                "verify",
                chain,
                "-p",
                "reach",
                "-c",
                "guess",
                "--solver",
                "z3",
                "--timeout",
                "1s",
            ],
            1000,
        ),
        (&["synth", chain, "-p", "reach", "--timeout", "700ms"], 700),
        (
            &[
                "certify",
                "spec/car.yaml",
                "-p",
                "plan_step",
                "--model",
                "models/car_plan_step",
                "--input",
                "v=2,omega=0.1",
                "--timeout",
                "50ms",
            ],
            50,
        ),
    ];
    // What the process costs before `main` starts and after it returns
    // (loading an unoptimised binary, exiting), outside any limit: the
    // median of three `--version` runs on this machine now.
    let mut overhead: Vec<std::time::Duration> = (0..3)
        .map(|_| {
            let start = std::time::Instant::now();
            let o = reachbc(&["--version"]);
            assert!(o.status.success());
            start.elapsed()
        })
        .collect();
    overhead.sort();
    let overhead = overhead[1];
    for (args, limit_ms) in runs {
        let start = std::time::Instant::now();
        let o = reachbc(args);
        let wall = start.elapsed();
        no_crash(&o);
        // Proved, unknown or not certified: never an error, never late.
        assert!(
            matches!(o.status.code(), Some(0 | 4 | 5)),
            "{args:?}: {:?}: {}",
            o.status.code(),
            stderr(&o)
        );
        // `main` waits the limit, 5% and 30 ms from its start
        // (`cli::wall_limit`); 50 ms more for the exit of a process whose
        // worker is still running (on two busy cores the exit waits for
        // the scheduler: 20 ms was exceeded by 0.2 ms in 1 run of 3).
        let bound = std::time::Duration::from_millis(limit_ms + limit_ms / 20 + 30 + 50) + overhead;
        assert!(
            wall <= bound,
            "{args:?}: {wall:?} > {bound:?}: {}",
            stderr(&o)
        );
    }
}

/// The subcommands whose limit is per item (a dataset record, an evaluated
/// instance, a planning step's certification attempt) keep it for every
/// item (10% and 50 ms over at most), here with limits far below what the
/// items would take unbounded.
#[test]
fn per_item_budgets_hold() {
    let _machine = alone();
    let dir = common::temp_dir("hostile-budgets");
    let spec = chain4(
        &dir,
        "    family:
      center: {a: [0, 0.5], b: [0, 0.5]}
      width: {a: [0.05, 0.2]}
",
    );
    let within = |seconds: f64, limit_ms: f64, what: &str| {
        let bound = (limit_ms * 1.1 + 50.0) / 1e3;
        assert!(seconds <= bound, "{what}: {seconds} s > {bound} s");
    };
    // Dataset records, augmentations included, each within the limit.
    let out = dir.join("chain.jsonl");
    let o = reachbc(&[
        "dataset",
        spec.to_str().unwrap(),
        "-p",
        "reach",
        "--count",
        "2",
        "--augment",
        "1",
        "--timeout",
        "2s",
        "--out",
        out.to_str().unwrap(),
    ]);
    no_crash(&o);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let times = std::fs::read_to_string(dir.join("chain.jsonl.times")).unwrap();
    // One line per certified record: of 2 instances and 1 augmentation each,
    // how many certify within 2 s is the learner's business, not this test's.
    let records = times.lines().count();
    assert!((1..=4).contains(&records), "{times}");
    for line in times.lines() {
        let t: serde_json::Value = serde_json::from_str(line).unwrap();
        within(t["seconds"].as_f64().unwrap(), 2000.0, line);
    }
    // Evaluated instances, prediction to the end of repair.
    let o = reachbc(&[
        "evaluate",
        "spec/car.yaml",
        "-p",
        "plan_step",
        "--model",
        "models/car_plan_step",
        "--tests",
        "30",
        "--timeout",
        "50ms",
        "--json",
    ]);
    no_crash(&o);
    let e = json(&o);
    within(
        e["max_instance_ms"].as_f64().unwrap() / 1e3,
        50.0,
        "evaluate",
    );
    // Every certification attempt of a plan, in both modes.
    for mode in ["working-region", "sound-horizon"] {
        let o = reachbc(&[
            "plan",
            "spec/car.yaml",
            "--plan",
            "paper",
            "--budget",
            "30ms",
            "--mode",
            mode,
            "--json",
        ]);
        no_crash(&o);
        let plan = json(&o);
        let steps = plan["steps"].as_array().unwrap();
        assert!(!steps.is_empty());
        for step in steps {
            for attempt in step["attempts"].as_array().unwrap() {
                within(
                    attempt["times"]["total"].as_f64().unwrap(),
                    30.0,
                    &format!("plan ({mode}) attempt {attempt}"),
                );
            }
        }
    }
}

/// A seeded fuzz run: mutated bundled specs through check and compile, the
/// first that read also through simulate, verify and synth. No stage
/// panics, and every refusal is located. (`reachbc bench fuzz` runs more.)
#[test]
fn mutated_specs_never_panic_and_every_refusal_is_located() {
    let _machine = shared();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sources: Vec<(String, String)> = common::bundled_specs()
        .iter()
        .map(|p| {
            (
                p.display().to_string(),
                std::fs::read_to_string(root.join(p)).unwrap(),
            )
        })
        .collect();
    let f = reachbc::fuzz::run(
        &sources,
        300,
        12,
        18,
        std::time::Duration::from_millis(50),
        &mut |_| {},
    );
    assert_eq!(f.mutants, 300);
    assert!(f.refused > 50 && f.accepted > 12, "{f:?}");
    assert_eq!(f.panic_count, 0, "{:#?}", f.panics);
    assert_eq!(f.unlocated, 0);
    assert!(
        f.simulated > 0 && f.verified > 0 && f.synthesized > 0,
        "{f:?}"
    );
}
