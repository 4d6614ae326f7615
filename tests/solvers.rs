//! The emitted SMT-LIB, run through the Debian `z3` and `cvc5` binaries.
//!
//! For the two linear systems: every condition of a known-valid certificate
//! must be `unsat` in both solvers; every known-invalid certificate must be
//! `sat` for some condition in z3; the solvers must never contradict each
//! other; no output may contain `(error`. Debian's cvc5 1.0.3 is built
//! without libpoly and times out on some satisfiable nonlinear queries, so
//! for cvc5 we require `sat` on the invalid certificates whose
//! counterexamples it can find, and agreement everywhere else it answers.
//!
//! Set `REACHBC_SKIP_SOLVERS=1` to skip where the binaries are not installed
//! (CI installs them and never sets it).

mod common;

use std::path::Path;
use std::process::Command;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Answer {
    Sat,
    Unsat,
    Unknown,
}

fn run(solver: &str, file: &Path) -> Answer {
    let mut cmd = Command::new(solver);
    match solver {
        "z3" => cmd.arg("-T:10"),
        _ => cmd.arg("--tlimit=5000"),
    };
    let out = cmd.arg(file).output().unwrap_or_else(|e| {
        panic!("cannot run `{solver}` ({e}); install it: apt-get install z3 cvc5")
    });
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        !text.contains("(error"),
        "{solver} rejected {}:\n{text}",
        file.display()
    );
    match text.lines().next().unwrap_or("").trim() {
        "sat" => Answer::Sat,
        "unsat" => Answer::Unsat,
        _ => Answer::Unknown,
    }
}

fn skip() -> bool {
    std::env::var("REACHBC_SKIP_SOLVERS").is_ok_and(|v| v == "1")
}

/// (spec, problem, certificate, valid?, cvc5 must find the counterexample?)
const CASES: &[(&str, &str, &str, bool, bool)] = &[
    ("linear_real", "reach_closed", "valid", true, false),
    ("linear_real", "reach_closed", "leaky", false, true),
    ("linear_real", "reach_closed", "too_small", false, false),
    ("linear_real", "reach_hull", "valid", true, false),
    ("linear_real", "reach_hull", "too_small", false, false),
    ("linear_complex", "reach", "valid", true, false),
    ("linear_complex", "reach", "circle", false, true),
    ("linear_complex", "reach", "shrunk", false, false),
];

#[test]
fn external_solvers_agree_with_the_known_verdicts() {
    if skip() {
        eprintln!("REACHBC_SKIP_SOLVERS=1: external solver test skipped");
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = common::temp_dir("solvers");
    for spec in ["linear_real", "linear_complex"] {
        let (s, _) = reachbc::load_spec(&root.join(format!("spec/{spec}.yaml")))
            .ok()
            .unwrap();
        let files = reachbc::compile(&s, &Default::default());
        reachbc::back::write_files(&out.join(spec), &files).unwrap();
    }
    let mut failures = Vec::new();
    for &(spec, problem, cert, valid, cvc5_finds) in CASES {
        let dir = |d: &str| out.join(spec).join(d).join(problem).join(cert);
        let conditions = common::list_files(&dir("z3"));
        assert!(
            conditions.len() >= 2,
            "{spec}/{problem}/{cert}: no queries emitted"
        );
        let mut z3_sat = false;
        let mut cvc5_sat = false;
        for c in &conditions {
            let z = run("z3", &dir("z3").join(c));
            let v = run("cvc5", &dir("cvc5").join(c));
            let label = format!("{spec}/{problem}/{cert}/{c}");
            if valid && (z != Answer::Unsat || v != Answer::Unsat) {
                failures.push(format!("{label}: valid certificate, z3 {z:?}, cvc5 {v:?}"));
            }
            if matches!(
                (z, v),
                (Answer::Sat, Answer::Unsat) | (Answer::Unsat, Answer::Sat)
            ) {
                failures.push(format!("{label}: solvers disagree (z3 {z:?}, cvc5 {v:?})"));
            }
            z3_sat |= z == Answer::Sat;
            cvc5_sat |= v == Answer::Sat;
        }
        if !valid && !z3_sat {
            failures.push(format!(
                "{spec}/{problem}/{cert}: invalid certificate but z3 found no counterexample"
            ));
        }
        if !valid && cvc5_finds && !cvc5_sat {
            failures.push(format!(
                "{spec}/{problem}/{cert}: invalid certificate but cvc5 found no counterexample"
            ));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn in_process_verdicts_match_the_external_solvers_condition_by_condition() {
    if skip() {
        return;
    }
    use reachbc::verify::{self, Options, SolverChoice, Verdict};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = common::temp_dir("solvers-cross");
    let mut compared = 0;
    for spec_name in ["linear_real", "linear_complex", "car"] {
        let (s, _) = reachbc::load_spec(&root.join(format!("spec/{spec_name}.yaml")))
            .ok()
            .unwrap();
        reachbc::back::write_files(
            &out.join(spec_name),
            &reachbc::compile(&s, &Default::default()),
        )
        .unwrap();
        for p in &s.problems {
            for c in &p.certificates {
                let mut solvers = vec![SolverChoice::Interval, SolverChoice::Z3];
                if cfg!(feature = "sos") {
                    solvers.push(SolverChoice::Sos);
                }
                for solver in solvers {
                    let report = verify::verify(
                        &s,
                        p,
                        &c.coefficients,
                        &Options {
                            solver,
                            ..Options::default()
                        },
                    );
                    for cond in &report.conditions {
                        let file = out
                            .join(spec_name)
                            .join("z3")
                            .join(&p.name)
                            .join(&c.name)
                            .join(format!("{}.smt2", cond.name));
                        let external = run("z3", &file);
                        let agree = !matches!(
                            (cond.verdict, external),
                            (Verdict::Valid, Answer::Sat) | (Verdict::Invalid, Answer::Unsat)
                        );
                        assert!(
                            agree,
                            "{spec_name}/{}/{}/{} ({solver:?}): in process {:?}, z3 binary {external:?}",
                            p.name, c.name, cond.name, cond.verdict
                        );
                        compared += 1;
                    }
                }
            }
        }
    }
    assert!(compared >= 60, "{compared}");
}

#[test]
fn transcendental_files_parse_in_every_solver() {
    if skip() {
        return;
    }
    // The car's files use sin, cos, exp, sqrt and atan2 encodings; the
    // solvers may answer unknown, but must accept every file.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = common::temp_dir("solvers-car");
    let (s, _) = reachbc::load_spec(&root.join("spec/car.yaml"))
        .ok()
        .unwrap();
    reachbc::back::write_files(&out, &reachbc::compile(&s, &Default::default())).unwrap();
    let mut count = 0;
    for solver in ["z3", "cvc5"] {
        for f in common::list_files(&out.join(solver)) {
            if f.starts_with("target/") || f.ends_with("init.smt2") {
                let answer = run(solver, &out.join(solver).join(&f));
                // The initial condition of the valid certificate is polynomial: a definite answer.
                if f == "step/valid/init.smt2" {
                    assert_eq!(answer, Answer::Unsat, "{solver} {f}");
                }
                count += 1;
            }
        }
    }
    assert!(count > 0);
}

/// The round trip of the design card: a synthesized certificate file,
/// compiled to SMT-LIB (`compile --certificate-file`), is proved by both
/// external solvers condition by condition; the same file with its constant
/// coefficient moved far enough to break the `init` condition is refuted by
/// z3 there.
#[test]
fn a_synthesized_certificate_compiles_to_files_the_solvers_prove() {
    if skip() {
        return;
    }
    let dir = common::temp_dir("solvers-roundtrip");
    let (code, record, err) = common::cli(&[
        "synth",
        "spec/linear_real.yaml",
        "-p",
        "reach_closed",
        "--region",
        "declared",
        "--seed",
        "3",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(record["certified"], true);
    let good = dir.join("synthesized.json");
    std::fs::write(&good, record.to_string()).unwrap();
    let mut broken = record.clone();
    // B's constant term up by 10: B > 0 on all of X0.
    let constant = &mut broken["certificate"]["coefficients"][0];
    *constant = serde_json::json!(constant.as_f64().unwrap() + 10.0);
    let bad = dir.join("broken.json");
    std::fs::write(&bad, broken.to_string()).unwrap();
    for (file, valid) in [(&good, true), (&bad, false)] {
        let out = dir.join(file.file_stem().unwrap());
        let (code, value, err) = common::cli(&[
            "compile",
            "spec/linear_real.yaml",
            "-p",
            "reach_closed",
            "--certificate-file",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--json",
        ]);
        assert_eq!(code, Some(0), "{err}");
        let name = file.file_stem().unwrap().to_str().unwrap();
        let files = value["files"].as_array().unwrap();
        for solver in ["z3", "cvc5"] {
            let conditions: Vec<_> = files
                .iter()
                .map(|f| Path::new(f.as_str().unwrap()).to_path_buf())
                .filter(|p| p.starts_with(out.join(solver).join("reach_closed").join(name)))
                .collect();
            assert_eq!(conditions.len(), 5, "{solver}: {files:?}");
            for c in &conditions {
                let answer = run(solver, c);
                let init = c.file_stem().unwrap() == "init";
                match (valid, solver, init) {
                    (true, _, _) => assert_eq!(answer, Answer::Unsat, "{}", c.display()),
                    (false, "z3", true) => assert_eq!(answer, Answer::Sat, "{}", c.display()),
                    _ => {}
                }
            }
        }
    }
}
