//! The published benchmarks of `spec/benchmarks/`: every spec reads, and
//! FOSSIL's `barr_1` with FOSSIL's own statement (the flow condition on the
//! whole domain) is certified, each certificate re-checked by the `z3`
//! binary on the SMT-LIB that `compile` emits for it; `hi_ord_8` with
//! FOSSIL's statement (X0 not required inside the domain) is certified and
//! says that it covers no trajectory from X0.

mod common;

use std::path::Path;
use std::process::Command;

fn reachbc(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_reachbc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn every_benchmark_spec_reads() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("spec/benchmarks");
    let mut n = 0;
    for e in std::fs::read_dir(&root).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "yaml") {
            let (code, _, err) = reachbc(&["check", p.to_str().unwrap()]);
            assert_eq!(code, Some(0), "{}: {err}", p.display());
            n += 1;
        }
    }
    assert!(n >= 7, "{n} benchmark specs");
}

#[test]
fn barr_1_is_certified_with_fossils_statement_and_z3_agrees() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let spec = std::fs::read_to_string(root.join("spec/benchmarks/barr_1.yaml")).unwrap();
    let dir = common::temp_dir("barr-1");
    for seed in ["0", "1", "2"] {
        let (code, out, err) = reachbc(&[
            "synth",
            "spec/benchmarks/barr_1.yaml",
            "-p",
            "fossil",
            "--region",
            "declared",
            "--seed",
            seed,
            "--timeout",
            "10s",
            "--json",
        ]);
        assert_eq!(code, Some(0), "seed {seed}: {out}{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["certified"], true);
        // The certificate, as a spec certificate, compiled for Z3.
        let coefficients: Vec<String> = v["certificate"]["coefficients"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| format!("{}", c.as_f64().unwrap()))
            .collect();
        let with_cert = spec.replacen(
            "    horizon: 2\n  fossil_quartic:",
            &format!(
                "    horizon: 2\n    certificates:\n      learned: [{}]\n  fossil_quartic:",
                coefficients.join(", ")
            ),
            1,
        );
        let path = dir.join(format!("barr_1_{seed}.yaml"));
        std::fs::write(&path, with_cert).unwrap();
        let out_dir = dir.join(format!("smt_{seed}"));
        let (code, _, err) = reachbc(&[
            "compile",
            path.to_str().unwrap(),
            "--dialect",
            "z3",
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        assert_eq!(code, Some(0), "{err}");
        let files = common::list_files(&out_dir.join("z3/fossil/learned"));
        assert!(files.len() >= 4, "{files:?}");
        for f in files {
            let z3 = Command::new("z3")
                .arg(out_dir.join("z3/fossil/learned").join(&f))
                .arg("-T:60")
                .output()
                .unwrap();
            let answer = String::from_utf8_lossy(&z3.stdout);
            assert_eq!(answer.trim(), "unsat", "seed {seed}, {f}: z3 says {answer}");
        }
    }
}

#[test]
fn hi_ord_8_with_fossils_statement_is_certified_and_says_what_it_covers() {
    // FOSSIL's X0 and Xu both lie outside its domain XD: with
    // `initial_in_region: optional` the certificate is valid without
    // X0 ⊆ Xb, and its guarantee says it covers no trajectory from X0.
    let dir = common::temp_dir("hi-ord-8");
    let (code, out, err) = reachbc(&[
        "synth",
        "spec/benchmarks/hi_ord_8.yaml",
        "-p",
        "fossil",
        "--region",
        "declared",
        "--timeout",
        "10s",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["certified"], true);
    let g = &v["guarantee"];
    assert_eq!(g["kind"], "until-exit", "{g}");
    assert!(
        g["statement"].as_str().unwrap().contains("starts in Xb"),
        "{g}"
    );
    let notes = common::guarantee_notes(&v);
    assert!(
        notes.iter().any(|n| n.contains("X0 is not inside Xb")),
        "{notes:?}"
    );
    assert!(
        notes.iter().any(|n| n.contains("unsafe set meets none")),
        "{notes:?}"
    );
    // The `z3` binary on the emitted SMT-LIB: containment refuted, every
    // condition the statement needs proved.
    let file = dir.join("h8.json");
    std::fs::write(&file, &out).unwrap();
    let out_dir = dir.join("smt");
    let (code, _, err) = reachbc(&[
        "compile",
        "spec/benchmarks/hi_ord_8.yaml",
        "--certificate-file",
        file.to_str().unwrap(),
        "--dialect",
        "z3",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let cert = out_dir.join("z3/fossil/h8");
    let files = common::list_files(&cert);
    assert_eq!(
        files,
        ["contained.smt2", "flow.smt2", "init.smt2", "unsafe.smt2"],
        "{files:?}"
    );
    for f in files {
        let z3 = Command::new("z3")
            .arg(cert.join(&f))
            .arg("-T:60")
            .output()
            .unwrap();
        let answer = String::from_utf8_lossy(&z3.stdout);
        let expected = if f == "contained.smt2" {
            "sat"
        } else {
            "unsat"
        };
        assert_eq!(answer.trim(), expected, "{f}: z3 says {answer}");
    }
}
