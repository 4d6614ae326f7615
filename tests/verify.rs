//! Sound verification: known verdicts under every prover, mutation tests
//! cross-checked against the other prover and dense sampling, certificate
//! files and the CLI.

mod common;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use reachbc::ir::Problem;
use reachbc::ir::Spec;
use reachbc::model::BarrierModel;
use reachbc::symbolic::rational::{Rational, rational_from_f64, to_f64};
use reachbc::verify::{self, Options, Report, SolverChoice, Verdict};
use std::path::Path;
use std::time::Duration;

fn load(name: &str) -> Spec {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    reachbc::load_spec(&root.join(format!("spec/{name}.yaml")))
        .ok()
        .unwrap()
        .0
}

fn opts(solver: SolverChoice) -> Options {
    Options {
        solver,
        timeout: Duration::from_secs(10),
        ..Options::default()
    }
}

/// Every certificate in the bundled specs, with the verdict it must get.
const KNOWN: &[(&str, &str, &str, Verdict)] = &[
    ("linear_real", "reach_closed", "valid", Verdict::Valid),
    ("linear_real", "reach_closed", "leaky", Verdict::Invalid),
    ("linear_real", "reach_closed", "too_small", Verdict::Invalid),
    ("linear_real", "reach_hull", "valid", Verdict::Valid),
    ("linear_real", "reach_hull", "too_small", Verdict::Invalid),
    ("linear_complex", "reach", "valid", Verdict::Valid),
    ("linear_complex", "reach", "circle", Verdict::Invalid),
    ("linear_complex", "reach", "shrunk", Verdict::Invalid),
    ("car", "step", "valid", Verdict::Valid),
    ("car", "step", "too_tight", Verdict::Invalid),
];

#[test]
fn every_bundled_certificate_gets_its_verdict_from_every_prover() {
    let mut count = 0;
    for spec_path in common::bundled_specs() {
        let spec = reachbc::load_spec(&Path::new(env!("CARGO_MANIFEST_DIR")).join(&spec_path))
            .ok()
            .unwrap()
            .0;
        for p in &spec.problems {
            for c in &p.certificates {
                let known = KNOWN
                    .iter()
                    .find(|k| k.0 == spec.name && k.1 == p.name && k.2 == c.name);
                let expected = known
                    .unwrap_or_else(|| {
                        panic!("{}/{}/{} has no known verdict", spec.name, p.name, c.name)
                    })
                    .3;
                for solver in [
                    SolverChoice::Auto,
                    SolverChoice::Interval,
                    SolverChoice::Z3,
                    SolverChoice::Relaxation,
                ] {
                    let r = verify::verify(&spec, p, &c.coefficients, &opts(solver));
                    let polynomial = BarrierModel::build(&spec, p).is_polynomial();
                    if solver == SolverChoice::Z3 && !polynomial {
                        // Z3 cannot decide trigonometric flow conditions; it must never claim them.
                        assert_ne!(
                            r.verdict,
                            Verdict::Valid,
                            "{}/{}: z3 claimed a trigonometric condition",
                            p.name,
                            c.name
                        );
                        continue;
                    }
                    assert_eq!(
                        r.verdict, expected,
                        "{}/{}/{} with {solver:?}: {r:#?}",
                        spec.name, p.name, c.name
                    );
                    count += 1;
                }
                // The Putinar prover proves every valid polynomial one and
                // never decides an invalid one (it has no counterexamples).
                #[cfg(feature = "sos")]
                {
                    let r = verify::verify(&spec, p, &c.coefficients, &opts(SolverChoice::Sos));
                    let polynomial = BarrierModel::build(&spec, p).is_polynomial();
                    let wanted = if polynomial && expected == Verdict::Valid {
                        Verdict::Valid
                    } else {
                        Verdict::Unknown
                    };
                    assert_eq!(
                        r.verdict, wanted,
                        "{}/{}/{} with the Putinar prover: {r:#?}",
                        spec.name, p.name, c.name
                    );
                }
            }
        }
    }
    assert!(count >= 35);
}

/// Checks a reported counterexample independently, in f64, at its point.
fn counterexample_is_real(
    spec: &Spec,
    problem: &Problem,
    coefficients: &[Rational],
    report: &Report,
) {
    let model = BarrierModel::build(spec, problem);
    let b = model.barrier(coefficients);
    let lie = model.lie(coefficients);
    for c in &report.conditions {
        let Some(cx) = &c.counterexample else {
            continue;
        };
        let get = |n: &str| cx.point.iter().find(|(k, _)| k == n).map(|p| p.1).unwrap();
        let (bv, lv) = (b.eval_f64(&get, &[]), lie.eval_f64(&get, &[]));
        let tol = 1e-6;
        match c.name {
            "init" => assert!(bv > -tol, "init counterexample with B = {bv}"),
            "unsafe" | "boundary" => assert!(bv < tol, "{} counterexample with B = {bv}", c.name),
            "flow" => assert!(
                bv.abs() < 1e-6 && lv > -1e-6,
                "flow counterexample with B = {bv}, dB/dt = {lv}"
            ),
            "contained" => {}
            other => panic!("unexpected condition {other}"),
        }
    }
}

/// Dense sampling of the conditions (a necessary check, not a proof):
/// returns a description of a sampled violation, if any.
fn sampled_violation(
    spec: &Spec,
    problem: &Problem,
    coefficients: &[Rational],
    rng: &mut ChaCha8Rng,
) -> Option<String> {
    use reachbc::exec::function::{FunctionSpec, Interpreter, VectorFunction};
    let model = BarrierModel::build(spec, problem);
    let f = Interpreter::new(&FunctionSpec {
        outputs: vec![model.barrier(coefficients), model.lie(coefficients)],
        x: spec.states.clone(),
        p: vec![],
    })
    .unwrap();
    let bbox = |set: usize| -> Vec<(f64, f64)> {
        reachbc::model::formula::bounding_box(spec, set)
            .iter()
            .map(|s| s.as_ref().map(|(l, h)| (to_f64(l), to_f64(h))).unwrap())
            .collect()
    };
    let (init, region) = (bbox(problem.initial), bbox(problem.region()));
    let region_set = reachbc::model::formula::membership(spec, problem.region());
    let unsafe_set = problem
        .unsafe_set
        .map(|u| reachbc::model::formula::membership(spec, u));
    let member = |f: &reachbc::model::formula::Formula, x: &[f64]| {
        f.holds_f64(&|name| x[spec.states.iter().position(|s| s == name).unwrap()])
    };
    let mut out = [0.0; 2];
    for _ in 0..4000 {
        let x: Vec<f64> = init.iter().map(|&(l, h)| rng.random_range(l..=h)).collect();
        f.eval(&x, &[], &mut out);
        if out[0] > 1e-9 {
            return Some(format!("init violated at {x:?}"));
        }
        let y: Vec<f64> = region
            .iter()
            .map(|&(l, h)| rng.random_range(l..=h))
            .collect();
        if !member(&region_set, &y) {
            continue;
        }
        f.eval(&y, &[], &mut out);
        if let Some(u) = &unsafe_set
            && member(u, &y)
            && out[0] < -1e-9
        {
            return Some(format!("unsafe violated at {y:?}"));
        }
        // Near the zero level set the flow must point inward.
        if out[0].abs() < 1e-3 && out[1] > 1e-2 {
            return Some(format!("flow violated near {y:?}"));
        }
    }
    None
}

#[test]
fn mutated_certificates_never_fool_the_provers() {
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let (mut valid, mut invalid, mut unknown) = (0, 0, 0);
    #[cfg_attr(not(feature = "sos"), allow(unused_mut))]
    let mut sos_checked = 0;
    let (mut t_interval, mut t_z3, mut t_sampling) = (0.0, 0.0, 0.0);
    for (name, problem, cert, count, sigma) in [
        ("linear_real", "reach_closed", "valid", 600, 0.15),
        ("linear_real", "reach_hull", "valid", 400, 0.15),
        ("linear_complex", "reach", "valid", 600, 0.1),
        ("car", "step", "valid", 400, 0.3),
        // FOSSIL's obstacle avoidance: `sin`, `cos` and a quotient in 3
        // states, on the domain.
        ("benchmarks/barr_4", "fossil", "cubic", 40, 0.1),
    ] {
        let spec = load(name);
        let p = spec.problem(problem).unwrap();
        let base = &p
            .certificates
            .iter()
            .find(|c| c.name == cert)
            .unwrap()
            .coefficients;
        let polynomial = BarrierModel::build(&spec, p).is_polynomial();
        for _ in 0..count {
            // Multiplicative noise c ~ N(1, sigma^2) per coefficient (Box-Muller),
            // plus an additive perturbation so that zero coefficients move too.
            let mutated: Vec<Rational> = base
                .iter()
                .map(|q| {
                    let (u1, u2): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random());
                    let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                    let add = if rng.random_bool(0.3) {
                        rng.random_range(-0.05..0.05)
                    } else {
                        0.0
                    };
                    rational_from_f64(to_f64(q) * (1.0 + sigma * z) + add).unwrap()
                })
                .collect();
            let t = std::time::Instant::now();
            let r = verify::verify(
                &spec,
                p,
                &mutated,
                &Options {
                    timeout: Duration::from_secs(1),
                    ..opts(SolverChoice::Interval)
                },
            );
            t_interval += t.elapsed().as_secs_f64();
            match r.verdict {
                Verdict::Valid => {
                    valid += 1;
                    let t = std::time::Instant::now();
                    if let Some(v) = sampled_violation(&spec, p, &mutated, &mut rng) {
                        panic!(
                            "{name}/{problem}: interval prover called {mutated:?} valid, but sampling found: {v}"
                        );
                    }
                    t_sampling += t.elapsed().as_secs_f64();
                    if polynomial {
                        let t = std::time::Instant::now();
                        let z = verify::verify(&spec, p, &mutated, &opts(SolverChoice::Z3));
                        t_z3 += t.elapsed().as_secs_f64();
                        assert_ne!(
                            z.verdict,
                            Verdict::Invalid,
                            "{name}: interval says valid, z3 says invalid for {mutated:?}: {z:#?}"
                        );
                    }
                }
                Verdict::Invalid => {
                    invalid += 1;
                    counterexample_is_real(&spec, p, &mutated, &r);
                    if polynomial {
                        let z = verify::verify(&spec, p, &mutated, &opts(SolverChoice::Z3));
                        assert_ne!(
                            z.verdict,
                            Verdict::Valid,
                            "{name}: interval says invalid, z3 says valid for {mutated:?}"
                        );
                        // Every fourth one through the Putinar prover too.
                        #[cfg(feature = "sos")]
                        if invalid % 4 == 0 {
                            let s = verify::verify(&spec, p, &mutated, &opts(SolverChoice::Sos));
                            assert_ne!(
                                s.verdict,
                                Verdict::Valid,
                                "{name}: interval says invalid, the Putinar prover says valid for {mutated:?}"
                            );
                            sos_checked += 1;
                        }
                    }
                }
                Verdict::Unknown => unknown += 1,
            }
        }
    }
    eprintln!(
        "mutations: {valid} proved valid, {invalid} disproved, {unknown} unknown ({sos_checked} disproved ones through the Putinar prover); seconds: interval {t_interval:.2}, z3 {t_z3:.2}, sampling {t_sampling:.2}"
    );
    assert!(
        valid > 100 && invalid > 100,
        "the mutation scale should produce both verdicts ({valid} valid, {invalid} invalid)"
    );
}

#[test]
fn counterexamples_of_bundled_invalid_certificates_are_real() {
    for &(name, problem, cert, expected) in KNOWN {
        if expected != Verdict::Invalid {
            continue;
        }
        let spec = load(name);
        let p = spec.problem(problem).unwrap();
        let c = &p
            .certificates
            .iter()
            .find(|c| c.name == cert)
            .unwrap()
            .coefficients;
        for solver in [SolverChoice::Auto, SolverChoice::Interval] {
            let r = verify::verify(&spec, p, c, &opts(solver));
            assert!(r.conditions.iter().any(|c| c.counterexample.is_some()));
            counterexample_is_real(&spec, p, c, &r);
        }
    }
}

use common::cli;

#[test]
fn cli_verify_reports_verdicts_and_reads_certificate_files() {
    let (code, v, err) = cli(&[
        "verify",
        "spec/linear_real.yaml",
        "-p",
        "reach_closed",
        "-c",
        "valid",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["verdict"], "valid");
    let conds = v["conditions"].as_array().unwrap();
    let names: Vec<&str> = conds.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["contained", "init", "unsafe", "boundary", "flow"]);
    assert!(
        conds
            .iter()
            .all(|c| c["seconds"].is_number() && c["counterexample"].is_null())
    );
    assert!(v["seconds"].is_number());

    let (code, v, _) = cli(&[
        "verify",
        "spec/linear_real.yaml",
        "-p",
        "reach_closed",
        "-c",
        "leaky",
        "--json",
    ]);
    assert_eq!(code, Some(3));
    assert_eq!(v["verdict"], "invalid");
    let boundary = v["conditions"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "boundary")
        .unwrap();
    assert!(boundary["counterexample"]["point"]["x"].is_number());
    // The same certificate is valid when the boundary is not required.
    let (code, v, _) = cli(&[
        "verify",
        "spec/linear_real.yaml",
        "-p",
        "reach_closed",
        "-c",
        "leaky",
        "--mode",
        "working-region",
        "--json",
    ]);
    assert_eq!((code, v["verdict"].as_str()), (Some(0), Some("valid")));

    // A certificate file with f64 coefficients (exact rationals of the doubles),
    // its own working region and mode.
    let dir = common::temp_dir("verify-cli");
    let file = dir.join("cert.json");
    std::fs::write(
        &file,
        r#"{"states": ["x", "y"], "mode": "closed",
            "certificate": {"coefficients": [-1.1, 0, 0, 1.0, 0, 1.0]},
            "region": [{"normal": [1, 0], "bound": 1.5}, {"normal": [-1, 0], "bound": 1.5},
                       {"normal": [0, 1], "bound": 1.5}, {"normal": [0, -1], "bound": 1.5}]}"#,
    )
    .unwrap();
    let (code, v, err) = cli(&[
        "verify",
        "spec/linear_real.yaml",
        "-p",
        "reach_closed",
        "-c",
        file.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err} {v}");
    assert_eq!(v["mode"], "closed");
    // A region too small for the certificate: the boundary fails.
    std::fs::write(
        &file,
        r#"{"coefficients": [-1.1, 0, 0, 1, 0, 1],
            "region": [{"normal": [1, 0], "bound": 1}, {"normal": [-1, 0], "bound": 1},
                       {"normal": [0, 1], "bound": 1}, {"normal": [0, -1], "bound": 1}]}"#,
    )
    .unwrap();
    let (code, v, _) = cli(&[
        "verify",
        "spec/linear_real.yaml",
        "-p",
        "reach_closed",
        "-c",
        file.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!((code, v["verdict"].as_str()), (Some(3), Some("invalid")));

    // Bad input: exit code 2 with a message.
    std::fs::write(&file, r#"{"coefficients": [1, 2]}"#).unwrap();
    let (code, _, err) = cli(&[
        "verify",
        "spec/linear_real.yaml",
        "-p",
        "reach_closed",
        "-c",
        file.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(2));
    assert!(err.contains("coefficients"), "{err}");
    std::fs::write(&file, "{not json").unwrap();
    let (code, _, err) = cli(&[
        "verify",
        "spec/linear_real.yaml",
        "-p",
        "reach_closed",
        "-c",
        file.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(2));
    assert!(err.contains("invalid JSON"), "{err}");
    for args in [
        vec![
            "verify",
            "spec/linear_real.yaml",
            "-p",
            "reach_closed",
            "-c",
            "nope",
        ],
        vec![
            "verify",
            "spec/linear_real.yaml",
            "-p",
            "reach_closed",
            "-c",
            "valid",
            "--solver",
            "yices",
        ],
        vec![
            "verify",
            "spec/linear_real.yaml",
            "-p",
            "reach_closed",
            "-c",
            "valid",
            "--timeout",
            "-1s",
        ],
        vec![
            "verify",
            "spec/linear_real.yaml",
            "-p",
            "reach_closed",
            "-c",
            "valid",
            "--mode",
            "open",
        ],
    ] {
        let (code, _, err) = cli(&args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
    }
}

#[test]
fn transcendental_conditions_are_decided_by_the_interval_prover() {
    let spec = load("car");
    let p = spec.problem("step").unwrap();
    let c = &p
        .certificates
        .iter()
        .find(|c| c.name == "valid")
        .unwrap()
        .coefficients;
    let r = verify::verify(&spec, p, c, &opts(SolverChoice::Auto));
    let flow = r.conditions.iter().find(|c| c.name == "flow").unwrap();
    assert_eq!((flow.verdict, flow.solver), (Verdict::Valid, "interval"));
    // The second route: Z3 on a sound polynomial relaxation proves it too.
    let r = verify::verify(&spec, p, c, &opts(SolverChoice::Relaxation));
    let flow = r.conditions.iter().find(|c| c.name == "flow").unwrap();
    assert_eq!((flow.verdict, flow.solver), (Verdict::Valid, "relaxation"));
    // It can prove but never refute: a mutated certificate whose flow
    // condition fails is unknown to it, never valid.
    let bad: Vec<Rational> = c
        .iter()
        .enumerate()
        .map(|(i, q)| {
            if i == 7 {
                q * Rational::from_integer(4.into())
            } else {
                q.clone()
            }
        })
        .collect();
    assert_eq!(
        verify::verify(&spec, p, &bad, &opts(SolverChoice::Interval)).verdict,
        Verdict::Invalid
    );
    let r = verify::verify(&spec, p, &bad, &opts(SolverChoice::Relaxation));
    let flow = r.conditions.iter().find(|c| c.name == "flow").unwrap();
    assert_eq!(flow.verdict, Verdict::Unknown, "{r:#?}");
    // With the inputs symbolic over the paper's training ranges, the same
    // certificate fails for some held speed and turn rate (a real
    // counterexample, or unknown), never valid.
    let sweep = spec.problem("sweep").unwrap();
    let r = verify::verify(&spec, sweep, c, &opts(SolverChoice::Auto));
    assert_ne!(r.verdict, Verdict::Valid);
}

#[test]
fn containment_is_decided_exactly_with_a_vertex_counterexample() {
    // X0 = [lo, hi] x [-0.1, 0.1] against the octagon |x|, |y| <= 1,
    // |x + y|, |x - y| <= 1.05: the corner (1, 0.1) violates x + y <= 1.05.
    let spec_for = |hi: &str| {
        let text = format!(
            "system: {{name: t, states: [x, y], dynamics: {{x: -x, y: -y}}}}\n\
             sets:\n  d: {{box: {{x: [-2, 2], y: [-2, 2]}}}}\n  i: {{box: {{x: [0.5, {hi}], y: [-0.1, 0.1]}}}}\n  \
             r: {{octagon: {{x: [-1, 1], y: [-1, 1], x + y: [-1.05, 1.05], x - y: [-1.05, 1.05]}}}}\n\
             templates: {{q: {{degree: 2}}}}\n\
             problems: {{p: {{domain: d, initial: i, working_region: r, template: q, certificates: {{c: \"x^2 + y^2 - 1\"}}}}}}\n"
        );
        reachbc::front::parse_spec(&text, "t.yaml").unwrap()
    };
    for (hi, expected) in [
        ("0.9", Verdict::Valid),
        ("0.95", Verdict::Valid),
        ("1", Verdict::Invalid),
    ] {
        let spec = spec_for(hi);
        let p = spec.problem("p").unwrap();
        let report = verify::verify(
            &spec,
            p,
            &p.certificates[0].coefficients,
            &opts(SolverChoice::Auto),
        );
        let c = report
            .conditions
            .iter()
            .find(|c| c.name == "contained")
            .unwrap();
        assert_eq!(c.verdict, expected, "hi = {hi}");
        assert_eq!(c.solver, "exact");
        if expected == Verdict::Invalid {
            let cx = c.counterexample.as_ref().unwrap();
            let x = cx.point[0].1;
            let y = cx.point[1].1;
            assert!(x + y > 1.05 || x - y > 1.05, "{:?}", cx.point);
        }
    }
}

#[test]
fn an_optional_containment_is_reported_but_does_not_decide_the_verdict() {
    // X0 = [0.5, 1] x [-0.1, 0.1] sticks out of Xb = [-0.9, 0.9]^2 at x > 0.9;
    // B = x^2 + y^2 - 1.2 holds the rest (init, flow) on Xb.
    let spec_for = |containment: &str, b: &str| {
        let text = format!(
            "system: {{name: t, states: [x, y], dynamics: {{x: -x, y: -y}}}}\n\
             sets:\n  d: {{box: {{x: [-2, 2], y: [-2, 2]}}}}\n  i: {{box: {{x: [0.5, 1], y: [-0.1, 0.1]}}}}\n  \
             r: {{box: {{x: [-0.9, 0.9], y: [-0.9, 0.9]}}}}\n\
             templates: {{q: {{degree: 2}}}}\n\
             problems: {{p: {{domain: d, initial: i, working_region: r, template: q, initial_in_region: {containment}, certificates: {{c: \"{b}\"}}}}}}\n"
        );
        reachbc::front::parse_spec(&text, "t.yaml").unwrap()
    };
    let fast = Options {
        early_exit: true,
        ..opts(SolverChoice::Auto)
    };
    for (containment, b, expected) in [
        ("required", "x^2 + y^2 - 1.2", Verdict::Invalid),
        ("optional", "x^2 + y^2 - 1.2", Verdict::Valid),
        // A mutant that fails init is refuted either way.
        ("optional", "x^2 + y^2 - 0.5", Verdict::Invalid),
    ] {
        let spec = spec_for(containment, b);
        let p = spec.problem("p").unwrap();
        for options in [opts(SolverChoice::Auto), fast.clone()] {
            let report = verify::verify(&spec, p, &p.certificates[0].coefficients, &options);
            assert_eq!(report.verdict, expected, "{containment}, {b}");
            let contained = report
                .conditions
                .iter()
                .find(|c| c.name == "contained")
                .unwrap();
            assert_eq!(contained.verdict, Verdict::Invalid, "{containment}");
            if expected == Verdict::Valid {
                // Decided, not skipped, after the failed containment.
                let flow = report.conditions.iter().find(|c| c.name == "flow").unwrap();
                assert_eq!(flow.verdict, Verdict::Valid);
                let note = reachbc::synth::guarantee::containment_note(p, &report).unwrap();
                assert!(note.contains("not inside Xb"), "{note}");
            }
        }
    }
}

#[test]
fn early_exit_skips_only_after_a_cheap_condition_fails() {
    let spec = load("car");
    let p = spec.problem("step").unwrap();
    let fast = Options {
        early_exit: true,
        ..opts(SolverChoice::Auto)
    };
    for c in &p.certificates {
        let full = verify::verify(&spec, p, &c.coefficients, &opts(SolverChoice::Auto));
        let quick = verify::verify(&spec, p, &c.coefficients, &fast);
        assert_eq!(
            full.verdict == Verdict::Valid,
            quick.verdict == Verdict::Valid,
            "{}",
            c.name
        );
        let init_ok = full
            .conditions
            .iter()
            .any(|r| r.name == "init" && r.verdict == Verdict::Valid);
        if init_ok {
            for (a, b) in full.conditions.iter().zip(&quick.conditions) {
                assert_eq!((a.name, a.verdict), (b.name, b.verdict));
            }
        } else {
            assert!(
                quick
                    .conditions
                    .iter()
                    .any(|r| r.solver == "none" && r.verdict == Verdict::Unknown)
            );
        }
    }
    // A certificate that is positive on X0 fails init; the rest is skipped.
    let mut up = p.certificates[0].coefficients.clone();
    up[0] = &up[0] + Rational::from_integer(10.into());
    let quick = verify::verify(&spec, p, &up, &fast);
    assert_eq!(quick.verdict, Verdict::Invalid);
    let flow = quick.conditions.iter().find(|r| r.name == "flow").unwrap();
    assert_eq!(flow.solver, "none");
}

#[test]
fn level_fit_repairs_a_level_that_misses_the_initial_set() {
    // linear_complex/reach's `shrunk` certificate has the valid shape with
    // its level too low: the initial condition fails. `fit_level` lowers
    // the constant term to cover X0's vertices; the verifier then proves it.
    let spec = load("linear_complex");
    let p = spec.problems.iter().find(|p| p.name == "reach").unwrap();
    let shrunk = &p
        .certificates
        .iter()
        .find(|c| c.name == "shrunk")
        .unwrap()
        .coefficients;
    let f64s: Vec<f64> = shrunk.iter().map(to_f64).collect();
    let r = verify::verify(&spec, p, shrunk, &opts(SolverChoice::Auto));
    assert_eq!(r.verdict, Verdict::Invalid);
    let model = BarrierModel::build(&spec, p);
    let initial = reachbc::sim::simulate::initial_box(&spec, p).unwrap();
    let fitted = reachbc::learn::metann::fit_level(&model, &f64s, &initial).unwrap();
    // Only the constant term moved, and downwards.
    for (i, (a, b)) in f64s.iter().zip(&fitted).enumerate() {
        if i == 0 {
            assert!(b < a, "{fitted:?}");
        } else {
            assert_eq!(a, b);
        }
    }
    let exact: Vec<Rational> = fitted
        .iter()
        .map(|v| rational_from_f64(*v).unwrap())
        .collect();
    let r = verify::verify(&spec, p, &exact, &opts(SolverChoice::Auto));
    assert_eq!(r.verdict, Verdict::Valid, "{fitted:?}");
}

/// A held input left without a value is proved over its family range:
/// the certificate `x^2 <= 0.36` of `x' = -x + u` holds for every `u` in
/// [-0.5, 0.5] (on `x = ±0.6` the flow is `-0.72 ± 1.2 u`) and not for
/// every `u` in [-0.7, 0.7]; synthesis proves its own certificate over
/// the range, and says so; without a range it says how to give one.
#[test]
fn a_held_input_without_a_value_is_proved_over_its_family_range() {
    let dir = common::temp_dir("held-range");
    let spec = |range: f64| {
        let path = dir.join(format!("held_{range}.yaml"));
        std::fs::write(
            &path,
            format!(
                "system:\n  name: held\n  states: [x]\n  inputs: [u]\n  dynamics:\n    x: -x + u\n\
                 controllers:\n  hold: {{constant: [u]}}\n\
                 sets:\n  domain: {{box: {{x: [-2, 2]}}}}\n  init: {{box: {{x: [-0.1, 0.1]}}}}\n  bad: {{box: {{x: [1, 2]}}}}\n\
                 templates:\n  t: {{degree: 2}}\n\
                 problems:\n  p:\n    domain: domain\n    initial: init\n    unsafe: bad\n    template: t\n    mode: closed\n    controller: hold\n    horizon: 5\n\
                 \x20   family: {{inputs: {{u: [-{range}, {range}]}}}}\n\
                 \x20   certificates: {{ring: \"x^2 - 0.36\"}}\n"
            ),
        )
        .unwrap();
        path.to_str().unwrap().to_owned()
    };
    let (narrow, wide) = (spec(0.5), spec(0.7));
    let (code, v, err) = cli(&["verify", &narrow, "-c", "ring", "--json"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["verdict"], "valid", "{v}");
    let (code, v, err) = cli(&["verify", &wide, "-c", "ring", "--json"]);
    assert_eq!(code, Some(3), "{err}");
    assert_eq!(v["verdict"], "invalid", "{v}");
    let (code, v, err) = cli(&["synth", &wide, "--json"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(
        v["input_ranges"]["u"],
        serde_json::json!(["-7/10", "7/10"]),
        "{v}"
    );
    // Closed mode's conditions alone prove it: for varying inputs too.
    let statement = v["guarantee"]["statement"].as_str().unwrap();
    assert!(
        statement.ends_with(
            "for every value of the held input u in [-7/10, 7/10], constant or varying in time"
        ),
        "{statement}"
    );
    assert_eq!(v["guarantee"]["ranged_inputs"], "time-varying", "{v}");
    // Without a range (the family gone) synthesis has no values to take.
    let source = std::fs::read_to_string(&narrow).unwrap();
    let bare = dir.join("bare.yaml");
    std::fs::write(
        &bare,
        source.replace("    family: {inputs: {u: [-0.5, 0.5]}}\n", ""),
    )
    .unwrap();
    let (code, _, err) = cli(&["synth", bare.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--input u=1"), "{err}");
    assert!(err.contains("--input u=-1:1"), "{err}");
}

/// A held input known only by range (`inputs: {u: [lo, hi]}`, or
/// `--input u=lo:hi`) is certified for every constant value in it. The
/// damped oscillator `x' = y, y' = -x - y + u` has its rest point at
/// `(u, 0)`: the LP learner in closed mode needs flow rows at the range's
/// corners (with rows at its centre alone it finds no certificate in 98
/// iterations). The record keeps the range, `verify` re-proves it, and
/// the same certificate is refuted over a range reaching `u = 2`, where
/// the rest point lies outside `{B <= 0}`.
#[test]
fn a_held_input_known_by_range_is_certified_for_every_value_in_it() {
    let dir = common::temp_dir("held-known-by-range");
    let spec = |name: &str, range: &str| {
        let path = dir.join(format!("{name}.yaml"));
        std::fs::write(
            &path,
            format!(
                "system:\n  name: held\n  states: [x, y]\n  inputs: [u]\n  dynamics:\n    x: y\n    y: -x - y + u\n\
                 controllers:\n  hold: {{constant: [u]}}\n\
                 sets:\n  domain: {{box: {{x: [-3, 3], y: [-3, 3]}}}}\n  start: {{box: {{x: [-0.1, 0.1], y: [-0.1, 0.1]}}}}\n\
                 \x20 danger: {{halfspace: {{normal: {{x: -1}}, bound: -1.2}}}}\n\
                 templates:\n  t: {{degree: 2}}\n\
                 problems:\n  p:\n    domain: domain\n    initial: start\n    unsafe: danger\n    template: t\n    controller: hold\n    horizon: 10\n{range}"
            ),
        )
        .unwrap();
        path.to_str().unwrap().to_owned()
    };
    let ranged = spec("ranged", "    inputs: {u: [0, 0.8]}\n");
    let open = spec("open", "");
    let wider = spec("wider", "    inputs: {u: [0, 2]}\n");
    let synth = ["synth", "--mode", "closed", "--learner", "lp", "--json"];
    let (code, v, err) = cli(&[&synth[..], &[&ranged]].concat());
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["guarantee"]["kind"], "all-time", "{v}");
    assert_eq!(
        v["input_ranges"]["u"],
        serde_json::json!([0.0, "4/5"]),
        "{v}"
    );
    // The same instance from the command line.
    let (code, w, err) = cli(&[&synth[..], &[&open, "--input", "u=0:0.8"]].concat());
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(w["certificate"], v["certificate"], "{w}");
    let record = dir.join("record.json");
    std::fs::write(&record, v.to_string()).unwrap();
    let record = record.to_str().unwrap();
    let (code, r, err) = cli(&["verify", &open, "--certificate-file", record, "--json"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(r["verdict"], "valid", "{r}");
    // Closed mode's invariant holds for an input that varies in time in
    // its range, as the guarantee says: switched between its ends at
    // seeded random times, every trajectory from X0's corners and centre
    // stays in {B <= 0}.
    assert_eq!(v["guarantee"]["ranged_inputs"], "time-varying", "{v}");
    let b = common::certificate_polynomial(&v, &["x", "y"]);
    let mut next = common::xorshift(0x9e37_79b9_7f4a_7c15u64);
    let field = |s: [f64; 2], u: f64| [s[1], -s[0] - s[1] + u];
    for start in [
        [0.0, 0.0],
        [-0.1, -0.1],
        [-0.1, 0.1],
        [0.1, -0.1],
        [0.1, 0.1],
    ] {
        let (mut s, mut u, mut switch) = (start, 0.8, 0usize);
        let h = 0.01;
        for step in 0..3000 {
            if step == switch {
                u = if u == 0.0 { 0.8 } else { 0.0 };
                switch = step + 10 + (next() * 190.0) as usize;
            }
            s = common::rk4_step(|x| field(x, u), s, h);
            assert!(b(&s) <= 0.0, "B = {} > 0 at {s:?}, step {step}", b(&s));
        }
    }
    // Over a wider range (the record's own range dropped), refuted.
    let mut narrowed = v.clone();
    narrowed.as_object_mut().unwrap().remove("input_ranges");
    let stripped = dir.join("stripped.json");
    std::fs::write(&stripped, narrowed.to_string()).unwrap();
    let (code, r, err) = cli(&[
        "verify",
        &wider,
        "--certificate-file",
        stripped.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, Some(3), "{err}");
    assert_eq!(r["verdict"], "invalid", "{r}");
    // An empty range is a located error.
    let empty = spec("empty", "    inputs: {u: [0.8, 0]}\n");
    let (code, err) = {
        let (c, _, e) = common::cli_text(&["check", &empty]);
        (c, e)
    };
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("empty interval in the range of `u`"), "{err}");
    assert!(err.contains(":24:"), "{err}");
}

/// The prover that decided the flow condition in `verify --json` output.
fn flow_solver(v: &serde_json::Value) -> &str {
    v["conditions"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "flow")
        .and_then(|c| c["solver"].as_str())
        .unwrap()
}

/// Six states with `tanh`: the Lyapunov level set `Σ 3/2 x_i² + x_i v_i +
/// v_i² = 1/100` of three damped oscillators is proved, its flow
/// condition by the level-set bound (no branching over six dimensions);
/// the level set at 100 (which meets the unsafe set, and which the flow
/// leaves where `tanh` saturates) is not.
#[test]
fn a_lyapunov_level_set_in_six_states_is_proved_by_its_linearisation() {
    let dir = common::temp_dir("level-set-6");
    let spec = dir.join("oscillators.yaml");
    let mut dynamics = String::new();
    let mut lyapunov = Vec::new();
    for i in 1..=3 {
        dynamics.push_str(&format!("    x{i}: v{i}\n    v{i}: -x{i} - tanh(v{i})\n"));
        lyapunov.push(format!("1.5*x{i}^2 + x{i}*v{i} + v{i}^2"));
    }
    let states = "x1, v1, x2, v2, x3, v3";
    std::fs::write(
        &spec,
        format!(
            "system:\n  name: osc\n  states: [{states}]\n  dynamics:\n{dynamics}\
             sets:\n  domain: {{box: {{x1: [-9, 9], v1: [-9, 9], x2: [-9, 9], v2: [-9, 9], x3: [-9, 9], v3: [-9, 9]}}}}\n\
             \x20 init: {{box: {{x1: [-0.01, 0.01], v1: [-0.01, 0.01], x2: [-0.01, 0.01], v2: [-0.01, 0.01], x3: [-0.01, 0.01], v3: [-0.01, 0.01]}}}}\n\
             \x20 bad: {{box: {{x1: [0.9, 9]}}}}\n\
             templates:\n  t: {{degree: 2}}\n\
             problems:\n  p:\n    domain: domain\n    initial: init\n    unsafe: bad\n    template: t\n\
             \x20   certificates: {{small: \"{0} - 0.01\", large: \"{0} - 100\"}}\n",
            lyapunov.join(" + ")
        ),
    )
    .unwrap();
    let s = spec.to_str().unwrap();
    let (code, v, err) = cli(&["verify", s, "-c", "small", "--json"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["verdict"], "valid", "{v}");
    assert_eq!(flow_solver(&v), "level-set", "{v}");
    let (_, v, _) = cli(&["verify", s, "-c", "large", "--json"]);
    assert_ne!(v["verdict"], "valid", "{v}");
}

/// A planar quadrotor-like loop with `sin` (4 states) settles near its
/// rest point, where the Lyapunov level set of its linearisation is
/// ill-conditioned (`P`'s eigenvalues 570 apart): the norm bounds do not
/// prove its flow condition and the entry-by-entry bound does, so
/// `synth --settle` is certified at its first candidate and `verify`
/// re-proves the record.
#[test]
fn an_ill_conditioned_level_set_is_proved_entry_by_entry() {
    let dir = common::temp_dir("level-set-quad");
    let spec = dir.join("quad.yaml");
    std::fs::write(
        &spec,
        "system:\n  name: quad\n  states: [px, vx, th, w]\n  parameters: {g: 9.81}\n  dynamics:\n\
         \x20   px: vx\n    vx: -g*sin(th) - 0.5*vx\n    th: w\n    w: -4*th - 3*w + 0.3*px + 0.4*vx\n\
         sets:\n  domain: {box: {px: [-3, 3], vx: [-3, 3], th: [-1, 1], w: [-3, 3]}}\n\
         \x20 start: {box: {px: [0.4, 0.6], vx: [-0.05, 0.05], th: [-0.05, 0.05], w: [-0.05, 0.05]}}\n\
         \x20 danger: {box: {px: [2, 3]}}\n\
         templates:\n  quadratic: {degree: 2}\n\
         problems:\n  reach: {domain: domain, initial: start, unsafe: danger, template: quadratic, horizon: 10}\n",
    )
    .unwrap();
    let s = spec.to_str().unwrap();
    let record = dir.join("settled.json");
    let (code, v, err) = cli(&["synth", s, "--settle", "--timeout", "10s", "--json"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["certified"], true, "{v}");
    std::fs::write(&record, v.to_string()).unwrap();
    let (code, v, err) = cli(&[
        "verify",
        s,
        "--certificate-file",
        record.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(flow_solver(&v), "level-set", "{v}");
}
