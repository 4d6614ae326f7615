//! The sum-of-squares learner (`--learner sos`): its candidates are proved
//! by our own interval prover as well as by the default verifier, mutated
//! ones are refuted, the `z3` binary agrees on the SMT-LIB emitted for one,
//! and a problem outside the route says why.
#![cfg(feature = "sos")]

mod common;

use reachbc::ir::{Problem, Spec};
use reachbc::model::BarrierModel;
use reachbc::model::instance::Instance;
use reachbc::sim::region::WorkingRegion;
use reachbc::sim::simulate::{self, Settings};
use reachbc::symbolic::rational::exact_all;
use reachbc::synth::{self, Learner, SynthOptions, Synthesis};
use reachbc::verify::{self, Options, SolverChoice, Verdict};
use std::process::Command;
use std::time::Duration;

/// One test at a time: a search's path depends on how much each
/// verification gets done within its time limit, so two searches sharing
/// two cores can end differently from one alone (the escalation test ran
/// into its limit when three ran at once).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn alone() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// The standard output of `reachbc ARGS` (its text report).
fn stdout(args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_reachbc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .unwrap();
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn load(path: &str) -> Spec {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    reachbc::load_spec(&root.join(path)).unwrap().0
}

fn problem<'a>(spec: &'a Spec, name: &str) -> &'a Problem {
    spec.problems.iter().find(|p| p.name == name).unwrap()
}

/// Synthesizes with the SOS learner alone, on the declared region when
/// `declared`.
fn by_sos(spec: &Spec, p: &Problem, declared: bool) -> Synthesis {
    let mut sim = Settings::new(p.horizon_seconds().unwrap());
    sim.domain = simulate::domain_box(spec, p);
    let options = SynthOptions {
        learner: Learner::Sos,
        ..SynthOptions::new(Duration::from_secs(20), p.mode, synth::bloats_of(p), sim)
    };
    let r = if declared {
        let region =
            WorkingRegion::from_shape(&spec.sets[p.region()].shape, spec.states.len()).unwrap();
        synth::synthesize_in(spec, p, region, &options).unwrap()
    } else {
        synth::synthesize(spec, p, &options).unwrap()
    };
    assert!(r.certified, "{}: {:?}", p.name, r.failure);
    assert_eq!(r.learner, Some(Learner::Sos));
    r
}

/// The verdicts of coefficients `a` on the region `r` was proved on.
fn verdict(spec: &Spec, p: &Problem, r: &Synthesis, a: &[f64], solver: SolverChoice) -> Verdict {
    let (vspec, vproblem) = Instance::of(spec, p)
        .with_region(r.region.to_shape())
        .into_parts();
    let model = BarrierModel::build(&vspec, &vproblem);
    let options = Options {
        solver,
        timeout: Duration::from_secs(30),
        ..Options::default()
    };
    verify::verify_with(&vspec, &vproblem, &model, &exact_all(a), &options).verdict
}

#[test]
fn sos_certificates_are_proved_by_the_interval_prover_and_mutants_refuted() {
    let _alone = alone();
    // FOSSIL's barr_1 at degree 4 on its domain (the LP learner's
    // candidates fail there), and the 4-D chain hi_ord_4 with an affine B.
    let barr_1 = load("spec/benchmarks/barr_1.yaml");
    let hi_ord_4 = load("spec/benchmarks/hi_ord_4.yaml");
    let cases = [
        (&barr_1, problem(&barr_1, "fossil_quartic"), true),
        (&hi_ord_4, problem(&hi_ord_4, "fossil"), false),
    ];
    for (spec, p, declared) in cases {
        let r = by_sos(spec, p, declared);
        let a = &r.coefficients;
        assert_eq!(
            verdict(spec, p, &r, a, SolverChoice::Interval),
            Verdict::Valid,
            "{}: the interval prover alone",
            spec.name
        );
        // B raised by a constant larger than it is anywhere on X0 or Xb:
        // positive on X0, so the init condition fails.
        let top = a.iter().map(|c| c.abs()).sum::<f64>() * 1e3;
        let mut raised = a.clone();
        raised[0] += top;
        assert_eq!(
            verdict(spec, p, &r, &raised, SolverChoice::Auto),
            Verdict::Invalid,
            "{}: raised",
            spec.name
        );
        // -B: positive on X0 where B was negative.
        let negated: Vec<f64> = a.iter().map(|c| -c).collect();
        assert_eq!(
            verdict(spec, p, &r, &negated, SolverChoice::Auto),
            Verdict::Invalid,
            "{}: negated",
            spec.name
        );
    }
}

/// A bistable field on its declared domain: no constant decay rate has an
/// SOS identity (the invariant must hold the rest point at the origin and
/// leave out those at `x = ±1`), so the learner's last resort, a
/// multiplier of `B` that varies over Xb, proposes the certificate. The
/// interval prover alone proves it, and its mutants are refuted.
#[test]
fn a_varying_multiplier_certifies_a_bistable_field_on_its_domain() {
    let _alone = alone();
    let spec = load("tests/specs/bistable.yaml");
    let p = problem(&spec, "p");
    let r = by_sos(&spec, p, true);
    let a = &r.coefficients;
    assert_eq!(
        verdict(&spec, p, &r, a, SolverChoice::Interval),
        Verdict::Valid
    );
    let negated: Vec<f64> = a.iter().map(|c| -c).collect();
    assert_eq!(
        verdict(&spec, p, &r, &negated, SolverChoice::Auto),
        Verdict::Invalid
    );
    // B lowered below its least on Xb: negative on the unsafe set.
    let top = a.iter().map(|c| c.abs()).sum::<f64>() * 1e3;
    let mut lowered = a.clone();
    lowered[0] -= top;
    assert_eq!(
        verdict(&spec, p, &r, &lowered, SolverChoice::Auto),
        Verdict::Invalid
    );
}

#[test]
fn z3_binary_refutes_every_condition_of_an_sos_certificate() {
    let _alone = alone();
    // hi_ord_8: 8 states, an affine B, found by one SOS program.
    let dir = common::temp_dir("sos-z3");
    let (code, v, err) = common::cli(&[
        "synth",
        "spec/benchmarks/hi_ord_8.yaml",
        "--learner",
        "sos",
        "--timeout",
        "20s",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["certified"], true, "{v}");
    assert_eq!(v["learner"], "sos", "{v}");
    let file = dir.join("cert.json");
    std::fs::write(&file, v.to_string()).unwrap();
    let out = dir.join("smt");
    let (code, _, err) = common::cli(&[
        "compile",
        "spec/benchmarks/hi_ord_8.yaml",
        "--certificate-file",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    // The conditions on B. `contained` (X0 ⊆ Xb: a ball inside an octagon,
    // nothing of B) is left to our interval prover, which proved it: the
    // z3 binary does not decide it in 8 dimensions within a minute.
    let files: Vec<String> = common::list_files(&out)
        .into_iter()
        .filter(|f| f.starts_with("z3/") && f.ends_with(".smt2"))
        .filter(|f| !f.ends_with("/contained.smt2"))
        .collect();
    assert_eq!(files.len(), 3, "{files:?}");
    for f in files {
        let z3 = Command::new("z3")
            .arg("-T:60")
            .arg(out.join(&f))
            .output()
            .expect("the z3 binary (installed by .ci/run)");
        let answer = String::from_utf8_lossy(&z3.stdout);
        assert_eq!(answer.trim(), "unsat", "{f}");
    }
}

#[test]
fn the_sos_route_says_why_it_does_not_apply() {
    let _alone = alone();
    // The car's field has sin and cos.
    let text = stdout(&["synth", "spec/car.yaml", "-p", "step", "--learner", "sos"]);
    assert!(text.contains("NOT CERTIFIED"), "{text}");
    assert!(
        text.contains("the SOS route does not apply: the vector field is not polynomial"),
        "{text}"
    );
    // `auto` goes on with the LP learner and certifies.
    let text = stdout(&["synth", "spec/car.yaml", "-p", "step", "--learner", "auto"]);
    assert!(
        text.contains("CERTIFIED, found by the LP learner"),
        "{text}"
    );
}

/// `reach` escalates the template degree when the spec's fails: FOSSIL's
/// barr_3 on its domain with a quadratic template is not certified by the
/// SOS learner (nor with a multiplier of B that varies: barr_1's quadratic
/// now is), the quartic is; the certificate file records the degree, so
/// `verify` re-proves it against the spec's quadratic template, and `synth
/// --degree` past the template size limit is a user error.
#[test]
fn reach_escalates_the_degree_and_the_certificate_records_it() {
    let _alone = alone();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("spec/benchmarks/barr_3.yaml")).unwrap();
    let quadratic = text.replace("    template: quartic\n", "    template: quadratic\n");
    assert_ne!(quadratic, text);
    let dir = common::temp_dir("sos-degree");
    let spec = dir.join("barr_3_quadratic.yaml");
    std::fs::write(&spec, quadratic).unwrap();
    let s = spec.to_str().unwrap();
    let out = dir.join("out");
    let (code, v, err) = common::cli(&[
        "reach",
        s,
        "-p",
        "fossil",
        "--region",
        "declared",
        // The problem's own mode only: without `--mode`, a certificate
        // that proves only "until-exit" is followed by closed-mode
        // attempts (tested in tests/cli.rs).
        "--mode",
        "working-region",
        // The SOS learner alone: escalation does not depend on the
        // learner, and here it settles each degree in under a second of a
        // debug build (the LP's CEGIS follows the verifier's
        // counterexamples, whose timing varies, and once ran into the
        // time limit on barr_3).
        "--learner",
        "sos",
        "--timeout",
        "60s",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let attempts = v["attempts"].as_array().unwrap();
    assert_eq!(attempts[0]["degree"], 2, "{v}");
    assert_eq!(attempts[0]["certified"], false, "{v}");
    let last = attempts.last().unwrap();
    assert_eq!(last["certified"], true, "{v}");
    assert!(last["degree"].as_u64().unwrap() >= 4, "{v}");
    assert_eq!(v["degree"], last["degree"], "{v}");
    assert_eq!(v["certified"], true);
    // The certificate file `reach --out` writes.
    let file = out.join("certificate.json");
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    assert_eq!(record["degree"], last["degree"]);
    let verify = |file: &std::path::Path| {
        common::cli(&[
            "verify",
            s,
            "-p",
            "fossil",
            "--certificate-file",
            file.to_str().unwrap(),
            "--json",
        ])
    };
    let (code, report, err) = verify(&file);
    assert_eq!(code, Some(0), "{report} {err}");
    // Its constant term raised: refuted.
    let file = dir.join("raised.json");
    let mut raised = record.clone();
    let c = &mut raised["certificate"]["coefficients"][0];
    *c = serde_json::json!(c.as_f64().unwrap() + 1e6);
    std::fs::write(&file, raised.to_string()).unwrap();
    assert_ne!(verify(&file).0, Some(0));
    // 2 states at degree 70: 2556 monomials.
    let (code, _, err) = common::cli(&["synth", s, "-p", "fossil", "--degree", "70"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("more than 2000"), "{err}");
}

/// The cyclic 3-D system of `reachbc bench scale`, `x_i' = -x_i + 0.5
/// x_(i+1) - 0.2 x_i^3`, with a quartic template (35 coefficients): the
/// interval prover alone does not settle its flow condition in 10 s.
const CYCLIC_3: &str = "system:
  name: cyclic_3
  states: [x1, x2, x3]
  dynamics:
    x1: -x1 + 0.5*x2 - 0.2*x1^3
    x2: -x2 + 0.5*x3 - 0.2*x2^3
    x3: -x3 + 0.5*x1 - 0.2*x3^3
sets:
  domain:
    box: {x1: [-2, 2], x2: [-2, 2], x3: [-2, 2]}
  init:
    box: {x1: [0.4, 0.6], x2: [0.4, 0.6], x3: [0.4, 0.6]}
  unsafe:
    box: {x1: [1.5, 2], x2: [-2, 2], x3: [-2, 2]}
templates:
  t:
    degree: 4
problems:
  p:
    domain: domain
    initial: init
    unsafe: unsafe
    template: t
    mode: working-region
    horizon: 5
";

/// The Putinar prover (`--solver sos`: an SOS identity found by Clarabel,
/// then checked in exact rational arithmetic) proves every condition of a
/// 3-D quartic certificate on its own, and none of three mutants, each of
/// which the default verifier refutes with a counterexample.
#[test]
fn the_putinar_prover_alone_proves_a_quartic_certificate_and_no_mutant() {
    let _alone = alone();
    let spec = reachbc::front::parse_spec(CYCLIC_3, "cyclic_3.yaml").unwrap();
    let p = &spec.problems[0];
    let r = by_sos(&spec, p, false);
    let a = &r.coefficients;
    assert_eq!(verdict(&spec, p, &r, a, SolverChoice::Sos), Verdict::Valid);
    let top = a.iter().map(|c| c.abs()).sum::<f64>() * 1e3;
    let mut raised = a.clone();
    raised[0] += top; // positive on X0: init fails
    // Raised just enough that B = 1e-3 at X0's centre: init fails there,
    // by a margin far below the prover's rounding of its multipliers.
    let b = BarrierModel::build(&spec, p).barrier(&exact_all(a));
    let at_centre = b.eval_f64(&|_: &str| 0.5, &[]);
    let mut barely = a.clone();
    barely[0] += 1e-3 - at_centre;
    let negated: Vec<f64> = a.iter().map(|c| -c).collect();
    for (name, mutant) in [("raised", raised), ("barely", barely), ("negated", negated)] {
        assert_ne!(
            verdict(&spec, p, &r, &mutant, SolverChoice::Sos),
            Verdict::Valid,
            "{name}"
        );
        assert_eq!(
            verdict(&spec, p, &r, &mutant, SolverChoice::Auto),
            Verdict::Invalid,
            "{name}"
        );
    }
}

/// The SOS learner with every Gram block of side 2 or more scaled
/// diagonally dominant (what it falls back to when the PSD program would
/// not end in time) still proposes only what the verifier proves: on
/// FOSSIL's `barr_1` at degree 4 on its domain (at the higher relaxation
/// order: the least one has no SDD candidate), its candidate is proved by
/// the interval prover alone and by the Putinar prover, and its mutants
/// are refuted.
#[test]
fn sdd_programs_propose_certificates_the_provers_confirm() {
    let _alone = alone();
    let spec = load("spec/benchmarks/barr_1.yaml");
    let p = problem(&spec, "fossil_quartic");
    let model = BarrierModel::build(&spec, p);
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    let program = reachbc::synth::sos::SosProgram::new(&spec, p, &model, deadline)
        .unwrap()
        .with_sdd(2)
        .with_order(2);
    let horizon = p.horizon_seconds().unwrap();
    let a = [0.0, 1.0, -1.0, 0.3, -0.3, 3.0, -3.0]
        .iter()
        .find_map(|rate| program.solve(rate / horizon, deadline).ok())
        .map(|(a, _)| a)
        .expect("an SDD candidate at some rate");
    let check = |a: &[f64], solver: SolverChoice| {
        let options = Options {
            solver,
            timeout: Duration::from_secs(30),
            ..Options::default()
        };
        verify::verify_with(&spec, p, &model, &exact_all(a), &options).verdict
    };
    assert_eq!(check(&a, SolverChoice::Interval), Verdict::Valid);
    assert_eq!(check(&a, SolverChoice::Sos), Verdict::Valid);
    let top = a.iter().map(|c| c.abs()).sum::<f64>() * 1e3;
    let mut raised = a.clone();
    raised[0] += top;
    let negated: Vec<f64> = a.iter().map(|c| -c).collect();
    for mutant in [raised, negated] {
        assert_eq!(check(&mutant, SolverChoice::Auto), Verdict::Invalid);
    }
}
