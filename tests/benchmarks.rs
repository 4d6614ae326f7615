//! The published benchmarks of `spec/benchmarks/`: every spec reads, and
//! FOSSIL's `barr_1` with FOSSIL's own statement (the flow condition on the
//! whole domain) is certified, each certificate re-checked by the `z3`
//! binary on the SMT-LIB that `compile` emits for it; `hi_ord_8` with
//! FOSSIL's statement (X0 not required inside the domain) is certified and
//! says that it covers no trajectory from X0; `hi_ord_4` in closed mode is
//! certified for all time, and closed mode says why where no bounded
//! invariant can hold (`barr_1`); `barr_4`'s cubic certificate is proved
//! and its mutants refuted.

mod common;

use std::path::Path;
use std::process::Command;

#[test]
fn every_benchmark_spec_reads() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("spec/benchmarks");
    let mut n = 0;
    for e in std::fs::read_dir(&root).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "yaml") {
            let (code, _, err) = common::cli_text(&["check", p.to_str().unwrap()]);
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
        let (code, out, err) = common::cli_text(&[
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
        let (code, _, err) = common::cli_text(&[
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
    let (code, out, err) = common::cli_text(&[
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
    let (code, _, err) = common::cli_text(&[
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

/// Closed mode on FOSSIL's `hi_ord_4`: its trajectories leave the domain
/// ball and come back, so closed mode follows them past it, and the
/// quadratic invariant that holds them needs more room than their hull:
/// it is found on the hull's bounding box, widened. The certificate is
/// proved again from its file, a mutant is refuted, and the `z3` binary
/// agrees on the boundary condition (on init and unsafe it takes 12-24 s,
/// and on flow more than a minute, too long for this suite).
#[test]
fn hi_ord_4_in_closed_mode_is_certified_for_all_time_on_a_widened_box() {
    let dir = common::temp_dir("hi-ord-4-closed");
    let args = [
        "synth",
        "spec/benchmarks/hi_ord_4.yaml",
        "--mode",
        "closed",
        "--degree",
        "2",
        "--timeout",
        "40s",
        "--json",
    ];
    let (code, out, err) = common::cli_text(&args);
    assert_eq!(code, Some(0), "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["certified"], true, "{v}");
    assert_eq!(v["guarantee"]["kind"], "all-time", "{v}");
    assert_eq!(v["bloat"], "widened", "{v}");
    let good = dir.join("good.json");
    std::fs::write(&good, &out).unwrap();
    let spec = "spec/benchmarks/hi_ord_4.yaml";
    let verify = |file: &Path| {
        let (code, out, err) = common::cli_text(&[
            "verify",
            spec,
            "--certificate-file",
            file.to_str().unwrap(),
            "--json",
        ]);
        let w: serde_json::Value =
            serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}{err}"));
        (code, w)
    };
    let (code, w) = verify(&good);
    assert_eq!(code, Some(0), "{w}");
    assert_eq!(w["verdict"], "valid", "{w}");
    // -B is positive on X0.
    let bad_file = dir.join("bad.json");
    common::write_mutant(&bad_file, &v, |a| {
        for c in a {
            *c = serde_json::json!(-c.as_f64().unwrap());
        }
    });
    let (code, w) = verify(&bad_file);
    assert_ne!(code, Some(0), "{w}");
    assert_eq!(w["verdict"], "invalid", "{w}");
    let out_dir = dir.join("smt");
    let (code, _, err) = common::cli_text(&[
        "compile",
        spec,
        "--certificate-file",
        good.to_str().unwrap(),
        "--dialect",
        "z3",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let z3 = Command::new("z3")
        .arg(out_dir.join("z3/fossil/good/boundary.smt2"))
        .arg("-T:60")
        .output()
        .unwrap();
    assert_eq!(String::from_utf8_lossy(&z3.stdout).trim(), "unsat");
}

/// Closed mode says why where simulation shows that no bounded invariant
/// holds the trajectories (FOSSIL's `barr_1`: they blow up), and where the
/// template cannot have one (an affine `B`); `reach` does not escalate
/// the degree in closed mode for the first.
#[test]
fn closed_mode_says_when_no_bounded_invariant_can_hold() {
    let (code, out, err) = common::cli_text(&[
        "synth",
        "spec/benchmarks/barr_1.yaml",
        "-p",
        "fossil",
        "--mode",
        "closed",
        "--timeout",
        "20s",
        "--json",
    ]);
    assert_eq!(code, Some(5), "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let why = v["failure"].as_str().unwrap();
    assert!(why.starts_with("no bounded invariant"), "{why}");
    assert_eq!(v["iterations"], 0, "{v}");
    let (_, out, err) = common::cli_text(&[
        "synth",
        "spec/benchmarks/hi_ord_4.yaml",
        "--mode",
        "closed",
        "--timeout",
        "20s",
        "--json",
    ]);
    let v: serde_json::Value =
        serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}{err}"));
    assert_eq!(v["certified"], false, "{v}");
    assert!(
        v["failure"]
            .as_str()
            .unwrap()
            .contains("closed mode needs a template of degree 2 or more"),
        "{v}"
    );
    let (_, out, err) = common::cli_text(&[
        "reach",
        "spec/benchmarks/barr_1.yaml",
        "-p",
        "fossil",
        "--json",
    ]);
    let v: serde_json::Value =
        serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}{err}"));
    let closed: Vec<_> = v["attempts"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|a| a["mode"] == "closed")
        .collect();
    assert_eq!(closed.len(), 1, "{v}");
}

/// Where closed mode is not certified on a system whose trajectories come
/// back to a section, the failure says what simulations show: on
/// Lotka-Volterra a neutral cycle (no strict invariant can hold its orbits),
/// on Van der Pol a cycle the trajectories converge onto (an invariant must
/// hold it whole).
#[test]
fn closed_mode_failures_say_what_cycle_the_trajectories_come_back_to() {
    // Lotka-Volterra's learner ends its search at about 85% of a 2 s
    // limit in a debug build, so a loaded machine ran past it: 3 s.
    for (spec, says, limit) in [
        (
            "spec/benchmarks/lotka_volterra.yaml",
            "a neutral cycle",
            "3s",
        ),
        (
            "spec/benchmarks/van_der_pol.yaml",
            "converge onto a cycle",
            "2s",
        ),
    ] {
        let (code, out, err) = common::cli_text(&[
            "synth",
            spec,
            "--mode",
            "closed",
            "--timeout",
            limit,
            "--json",
        ]);
        let v: serde_json::Value =
            serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}{err}"));
        assert_eq!(code, Some(5), "{spec}: {v}");
        let why = v["failure"].as_str().unwrap();
        assert!(why.contains(says), "{spec}: {why}");
    }
}

/// FOSSIL's `barr_4` (obstacle avoidance: `sin`, `cos` and a quotient in
/// 3 states) with FOSSIL's statement: the spec's cubic certificate is
/// proved on the domain by the interval prover, through the CLI, and its
/// mutants are refuted with a counterexample (`-B` on X0, `B - 1` on the
/// unsafe set).
#[test]
fn barr_4_has_a_cubic_certificate_on_its_domain() {
    let path = "spec/benchmarks/barr_4.yaml";
    let verify = |spec: &str, certificate: &str| {
        let (code, v, err) = common::cli(&["verify", spec, "-c", certificate, "--json"]);
        let refuted: Vec<String> = v["conditions"]
            .as_array()
            .unwrap_or_else(|| panic!("{v}{err}"))
            .iter()
            .filter(|c| c["verdict"] == "invalid")
            .map(|c| c["name"].as_str().unwrap().to_string())
            .collect();
        (code, v, refuted)
    };
    let (code, v, refuted) = verify(path, "cubic");
    assert_eq!(code, Some(0), "{v}");
    assert!(refuted.is_empty(), "{v}");
    assert_eq!(v["guarantee"]["kind"], "until-exit", "{v}");
    // The mutants, as certificates of a copy of the spec.
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).unwrap();
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("cubic: \""))
        .unwrap();
    let b = line
        .trim_start()
        .trim_start_matches("cubic: ")
        .trim_matches('"');
    let mutants = format!("      negated: \"-({b})\"\n      lowered: \"{b} - 1\"\n");
    let dir = common::temp_dir("barr-4");
    let copy = dir.join("barr_4.yaml");
    std::fs::write(
        &copy,
        text.replace(&format!("{line}\n"), &format!("{line}\n{mutants}")),
    )
    .unwrap();
    for (name, failing) in [("negated", "init"), ("lowered", "unsafe")] {
        let (code, v, refuted) = verify(copy.to_str().unwrap(), name);
        assert_eq!(code, Some(3), "{name}: {v}");
        assert!(
            refuted.iter().any(|r| r == failing),
            "{name}: {refuted:?} {v}"
        );
    }
}
