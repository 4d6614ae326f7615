//! Every result says what it proves: all time (closed mode), a horizon
//! (a time-augmented certificate, or a validated enclosure that keeps every
//! trajectory from X0 in Xb), or only until the trajectories leave Xb.

use std::path::Path;
use std::process::Command;

mod common;

fn reachbc(args: &[&str]) -> (Option<i32>, serde_json::Value) {
    let out = Command::new(env!("CARGO_BIN_EXE_reachbc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .arg("--json")
        .output()
        .unwrap();
    let v = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{args:?}: {e}: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (out.status.code(), v)
}

#[test]
fn closed_mode_certificates_hold_for_all_time() {
    let (code, v) = reachbc(&["synth", "spec/linear_real.yaml", "-p", "reach_closed"]);
    assert_eq!(code, Some(0), "{v}");
    assert_eq!(v["guarantee"]["kind"], "all-time", "{v}");
    let (code, v) = reachbc(&[
        "verify",
        "spec/linear_real.yaml",
        "-p",
        "reach_closed",
        "-c",
        "valid",
    ]);
    assert_eq!(code, Some(0));
    assert_eq!(v["guarantee"]["kind"], "all-time", "{v}");
}

#[test]
fn an_enclosure_inside_xb_makes_a_working_region_certificate_horizon_sound() {
    for args in [
        &["synth", "spec/linear_real.yaml", "-p", "reach_hull"][..],
        &[
            "verify",
            "spec/linear_real.yaml",
            "-p",
            "reach_hull",
            "-c",
            "valid",
        ][..],
    ] {
        let (code, v) = reachbc(args);
        assert_eq!(code, Some(0), "{args:?}: {v}");
        let g = &v["guarantee"];
        assert_eq!(g["kind"], "horizon", "{args:?}: {g}");
        assert_eq!(g["proof"], "enclosure", "{g}");
        assert_eq!(g["horizon"], 5.0, "{g}");
    }
}

#[test]
fn a_time_augmented_certificate_holds_over_its_horizon() {
    let (code, v) = reachbc(&[
        "synth",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "--sound-horizon",
        "--timeout",
        "10s",
    ]);
    assert_eq!(code, Some(0), "{v}");
    assert_eq!(v["guarantee"]["kind"], "horizon");
    assert_eq!(v["guarantee"]["proof"], "time-augmented");
}

/// Where the enclosure leaves Xb, the result says it holds only while the
/// trajectories stay in Xb, and why the horizon was not shown.
#[test]
fn otherwise_the_guarantee_is_until_exit_and_says_why() {
    let (code, v) = reachbc(&["verify", "spec/car.yaml", "-p", "step", "-c", "valid"]);
    assert_eq!(code, Some(0), "{v}");
    let g = &v["guarantee"];
    assert_eq!(g["kind"], "until-exit", "{g}");
    assert!(
        g["statement"]
            .as_str()
            .unwrap()
            .contains("leaves Xb by t ="),
        "{g}"
    );
    // No guarantee for a certificate that is not proved.
    let (code, v) = reachbc(&[
        "verify",
        "spec/linear_real.yaml",
        "-p",
        "reach_closed",
        "-c",
        "leaky",
    ]);
    assert_ne!(code, Some(0));
    assert!(v.get("guarantee").is_none(), "{v}");
}

/// `--region declared` certifies on the spec's own working region (here
/// the box [-1.25, 1.25]²), not on a hull of the simulation, and the record
/// it writes verifies.
#[test]
fn a_declared_working_region_is_used_as_it_is() {
    let (code, v) = reachbc(&[
        "synth",
        "spec/linear_real.yaml",
        "-p",
        "reach_closed",
        "--region",
        "declared",
    ]);
    assert_eq!(code, Some(0), "{v}");
    let rows = v["region"].as_array().unwrap();
    assert_eq!(rows.len(), 4, "{v}");
    // The declared bounds, rounded outward by at most an ulp.
    for r in rows {
        let b = r["bound"].as_f64().unwrap();
        assert!((1.25..=1.25 + 1e-12).contains(&b), "{r}");
    }
    assert_eq!(v["guarantee"]["kind"], "all-time");
    let dir = common::temp_dir("declared");
    let file = dir.join("cert.json");
    std::fs::write(&file, v.to_string()).unwrap();
    let (code, w) = reachbc(&[
        "verify",
        "spec/linear_real.yaml",
        "-p",
        "reach_closed",
        "--certificate-file",
        file.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{w}");
    // An ellipsoid, say, is not a region synthesis can sample.
    let (code, _) = reachbc(&[
        "synth",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "--region",
        "declared",
    ]);
    assert_eq!(code, Some(0));
}

/// A certificate can be true and say little: the result says so when
/// `{B <= 0}` covers (nearly) all of Xb, or the unsafe set misses Xb.
#[test]
fn vacuous_looking_results_say_so() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("spec/linear_real.yaml")).unwrap();
    let far = text
        .replace(
            "  outside:\n",
            "  far:\n    box: {x: [1.8, 2], y: [1.8, 2]}\n  outside:\n",
        )
        .replace(
            "    initial: init\n    working_region: hull\n",
            "    initial: init\n    unsafe: far\n    working_region: hull\n",
        );
    let dir = common::temp_dir("vacuity");
    let path = dir.join("far.yaml");
    std::fs::write(&path, far).unwrap();
    let (code, v) = reachbc(&["synth", path.to_str().unwrap(), "-p", "reach_hull"]);
    assert_eq!(code, Some(0), "{v}");
    let notes = common::guarantee_notes(&v);
    assert!(
        notes.iter().any(|n| n.contains("(nearly) Xb itself")),
        "{notes:?}"
    );
    // The horizon is proved here: trajectories stay in Xb, so an unsafe set
    // outside it is never reached, and no note says otherwise.
    assert_eq!(v["guarantee"]["kind"], "horizon");
    assert!(!notes.iter().any(|n| n.contains("meets none")), "{notes:?}");
    // The same in closed mode (all time).
    let (_, w) = reachbc(&["synth", "spec/linear_complex.yaml", "-p", "reach"]);
    assert_eq!(w["guarantee"]["kind"], "all-time");
    assert!(w["guarantee"].get("notes").is_none(), "{w}");
}

/// A `--sound-horizon` certificate file round-trips: `verify` rebuilds the
/// time-augmented problem it was proved for and proves it again (guarantee
/// `horizon`), refutes it with its constant term raised, and `compile`
/// writes its SMT-LIB files.
#[test]
fn a_sound_horizon_certificate_file_is_re_proved() {
    let dir = common::temp_dir("guarantee-sound-horizon");
    let (code, record, err) = common::cli(&[
        "synth",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "--sound-horizon",
        "--timeout",
        "10s",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(record["states"], serde_json::json!(["x", "y", "t"]));
    let good = dir.join("horizon.json");
    std::fs::write(&good, record.to_string()).unwrap();
    let verify = |file: &std::path::Path| {
        common::cli(&[
            "verify",
            "spec/linear_real.yaml",
            "-p",
            "reach_hull",
            "--certificate-file",
            file.to_str().unwrap(),
            "--json",
        ])
    };
    let (code, v, err) = verify(&good);
    assert_eq!(code, Some(0), "{err} {v}");
    assert_eq!(v["guarantee"]["kind"], "horizon", "{v}");
    let mut broken = record.clone();
    let c = &mut broken["certificate"]["coefficients"][0];
    *c = serde_json::json!(c.as_f64().unwrap() + 10.0);
    let bad = dir.join("broken.json");
    std::fs::write(&bad, broken.to_string()).unwrap();
    let (code, v, _) = verify(&bad);
    assert_eq!(code, Some(3), "{v}");
    // `--certificate FILE` (the spelling) is `--certificate-file`.
    let compile = |flag: &str, out: &Path| {
        let (code, v, err) = common::cli(&[
            "compile",
            "spec/linear_real.yaml",
            "-p",
            "reach_hull",
            flag,
            good.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--json",
        ]);
        assert_eq!(code, Some(0), "{flag}: {err}");
        let flow = out.join("z3/reach_hull/horizon/flow.smt2");
        std::fs::read_to_string(&flow).unwrap_or_else(|e| panic!("{flag}: {e}: {v}"))
    };
    let text = compile("--certificate-file", &dir.join("smt"));
    assert!(text.contains("(declare-fun t () Real)"), "{text}");
    assert_eq!(compile("--certificate", &dir.join("smt-again")), text);
}

/// `reach` proves the strongest guarantee it can: on the reversed Van der
/// Pol oscillator the working-region certificate proves only "until-exit"
/// (the validated enclosure leaves the tight simulated Xb), so closed mode
/// follows and its all-time certificate is the result; with `--mode` given,
/// only that mode is tried. On a linear focus the enclosure follows the
/// rotation (a zonotope, not boxes), so working-region mode proves
/// the horizon, and closed mode then proves all time.
#[test]
fn reach_tries_closed_mode_while_less_than_all_time_is_proved() {
    let dir = common::temp_dir("reach-strongest");
    let spec = dir.join("vdp.yaml");
    // The unsafe set's members are written inline.
    std::fs::write(
        &spec,
        "system:\n  name: vdp_reversed\n  states: [x, y]\n  dynamics:\n    x: -y\n    y: x - (1 - x^2)*y\n\
         sets:\n  domain: {box: {x: [-3, 3], y: [-3, 3]}}\n\
         \x20 init: {ellipsoid: {center: {x: 0.3, y: 0.2}, radii: {x: 0.1, y: 0.2}}}\n\
         \x20 bad: {union: [{box: {x: [1.5, 3], y: [-3, 3]}}, {box: {x: [-3, -1.5], y: [-3, 3]}}]}\n\
         templates:\n  t: {degree: 2}\n\
         problems:\n  safe: {domain: domain, initial: init, unsafe: bad, template: t, horizon: 10}\n",
    )
    .unwrap();
    let s = spec.to_str().unwrap();
    let (code, v) = reachbc(&["reach", s, "--timeout", "60s"]);
    assert_eq!(code, Some(0), "{v}");
    let attempts = v["attempts"].as_array().unwrap();
    assert_eq!(attempts[0]["mode"], "working-region", "{v}");
    assert_eq!(attempts[0]["certified"], true, "{v}");
    assert_eq!(attempts[0]["guarantee"], "until-exit", "{v}");
    let last = attempts.last().unwrap();
    assert_eq!(last["mode"], "closed", "{v}");
    assert_eq!(last["certified"], true, "{v}");
    assert_eq!(v["guarantee"]["kind"], "all-time", "{v}");
    assert_eq!(v["certified"], true);

    // With the mode given, the stronger attempt is working-region mode on
    // the octagon of a validated enclosure: its certificate holds on
    // [0, T] with nothing assumed.
    let (code, v) = reachbc(&["reach", s, "--mode", "working-region"]);
    assert_eq!(code, Some(0), "{v}");
    let attempts = v["attempts"].as_array().unwrap();
    assert!(
        attempts.iter().all(|a| a["mode"] == "working-region"),
        "{v}"
    );
    assert_eq!(attempts[0]["region"], "simulated", "{v}");
    assert_eq!(attempts[0]["guarantee"], "until-exit", "{v}");
    assert_eq!(attempts.last().unwrap()["region"], "enclosed", "{v}");
    assert_eq!(v["guarantee"]["kind"], "horizon", "{v}");
    assert_eq!(v["guarantee"]["proof"], "enclosure", "{v}");

    let focus = dir.join("focus.yaml");
    std::fs::write(
        &focus,
        "system:\n  name: focus\n  states: [x, y]\n  dynamics:\n    x: -0.5*x + 2*y\n    y: -2*x - 0.5*y\n\
         sets:\n  domain:\n    box: {x: [-3, 3], y: [-3, 3]}\n  init:\n    box: {x: [0.9, 1.1], y: [0.9, 1.1]}\n\
         \x20 bad:\n    box: {x: [2, 3], y: [2, 3]}\ntemplates:\n  t:\n    degree: 2\n\
         problems:\n  safe:\n    domain: domain\n    initial: init\n    unsafe: bad\n    template: t\n    horizon: 10\n",
    )
    .unwrap();
    // A horizon guarantee is not the strongest: closed mode follows, and
    // its all-time certificate replaces it.
    let (code, v) = reachbc(&["reach", focus.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{v}");
    let attempts = v["attempts"].as_array().unwrap();
    assert_eq!(attempts.len(), 2, "{v}");
    assert_eq!(attempts[0]["guarantee"], "horizon", "{v}");
    assert_eq!(attempts[1]["mode"], "closed", "{v}");
    assert_eq!(v["guarantee"]["kind"], "all-time", "{v}");
}

/// A problem declared closed whose trajectories leave every box (here they
/// blow up soon after the horizon) has no invariant, but `reach` still
/// proves a reach set on `[0, T]`: working-region mode on the octagon of a
/// validated enclosure. With `--mode closed` given, closed mode alone.
#[test]
fn reach_falls_back_to_the_horizon_when_a_closed_problem_has_no_invariant() {
    let dir = common::temp_dir("reach-closed-fallback");
    let spec = dir.join("blow.yaml");
    std::fs::write(
        &spec,
        "system:\n  name: blow\n  states: [x, y]\n  dynamics:\n    x: x^2\n    y: -y\n\
         sets:\n  domain: {box: {x: [-5, 5], y: [-5, 5]}}\n\
         \x20 init: {box: {x: [0.9, 1.1], y: [-0.1, 0.1]}}\n\
         \x20 bad: {box: {x: [3, 5], y: [-5, 5]}}\n\
         templates:\n  t: {degree: 2}\n\
         problems:\n  escape: {domain: domain, initial: init, unsafe: bad, template: t, mode: closed, horizon: 0.4}\n",
    )
    .unwrap();
    let s = spec.to_str().unwrap();
    let out = dir.join("out");
    let (code, v) = reachbc(&["reach", s, "--out", out.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{v}");
    let attempts = v["attempts"].as_array().unwrap();
    assert_eq!(attempts[0]["mode"], "closed", "{v}");
    assert_eq!(attempts[0]["certified"], false, "{v}");
    let why = attempts[0]["failure"].as_str().unwrap();
    assert!(why.starts_with("no bounded invariant"), "{v}");
    let last = attempts.last().unwrap();
    assert_eq!(last["mode"], "working-region", "{v}");
    assert_eq!(last["region"], "enclosed", "{v}");
    assert_eq!(last["certified"], true, "{v}");
    assert_eq!(v["guarantee"]["kind"], "horizon", "{v}");
    assert_eq!(v["guarantee"]["proof"], "enclosure", "{v}");
    // The horizon's certificate is proved again from the record.
    let record = out.join("certificate.json");
    let (code, w) = reachbc(&["verify", s, "--certificate-file", record.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{w}");

    let (code, v) = reachbc(&["reach", s, "--mode", "closed"]);
    assert_eq!(code, Some(5), "{v}");
    assert_eq!(v["attempts"].as_array().unwrap().len(), 1, "{v}");
}

/// An initial set written as an inequality that is an ellipsoid (here a
/// tilted one) is bounded by its exact extents, so it is simulated and
/// certified like a ball; the box simulation starts in holds it tightly.
#[test]
fn an_ellipsoid_written_as_an_inequality_is_an_initial_set() {
    let dir = common::temp_dir("reach-where-ellipse");
    let spec = dir.join("focus.yaml");
    std::fs::write(
        &spec,
        "system:\n  name: focus\n  states: [x, y]\n  dynamics:\n    x: -x + 2*y\n    y: -2*x - y\n\
         sets:\n  domain: {box: {x: [-3, 3], y: [-3, 3]}}\n\
         \x20 init: {where: \"2*(x - 1)^2 + (x - 1)*y + y^2 <= 0.05\"}\n\
         \x20 bad: {where: \"x + y >= 2\"}\n\
         templates:\n  t: {degree: 2}\n\
         problems:\n  safe: {domain: domain, initial: init, unsafe: bad, template: t, horizon: 10}\n",
    )
    .unwrap();
    let (code, v) = reachbc(&["reach", spec.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{v}");
    assert_eq!(v["certified"], true, "{v}");
    // Extents sqrt(r² (A⁻¹)_ii): sqrt(1/35) in x about 1, sqrt(2/35) in y;
    // simulation starts in that box.
    let (code, v) = reachbc(&["simulate", spec.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{v}");
    for (state, centre, extent) in [
        ("x", 1.0, (1.0f64 / 35.0).sqrt()),
        ("y", 0.0, (2.0f64 / 35.0).sqrt()),
    ] {
        let side = &v["initial"][state];
        let (lo, hi) = (side[0].as_f64().unwrap(), side[1].as_f64().unwrap());
        assert!(
            lo <= centre - extent && centre + extent <= hi,
            "{state}: {v}"
        );
        assert!(hi - lo < 2.0 * extent + 1e-6, "{state} tight: {v}");
    }
}

/// A triangle written as halfspaces and a linear inequality bounds no
/// state side by side, only jointly: its exact projections are the box
/// simulation starts in, and it is certified as an initial set.
#[test]
fn a_triangle_of_halfspaces_is_an_initial_set() {
    let dir = common::temp_dir("reach-triangle");
    let spec = dir.join("triangle.yaml");
    std::fs::write(
        &spec,
        "system:\n  name: tri\n  states: [x, y]\n  dynamics:\n    x: -x/(1 + y^2)\n    y: -y + x\n\
         sets:\n  domain: {box: {x: [-3, 3], y: [-3, 3]}}\n\
         \x20 init: {intersection: [{halfspace: {normal: {x: -1}, bound: -0.5}}, {halfspace: {normal: {y: -1}, bound: 0}}, {where: \"x + y <= 1\"}]}\n\
         \x20 bad: {box: {y: [1.5, 3]}}\n\
         templates:\n  t: {degree: 2}\n\
         problems:\n  safe: {domain: domain, initial: init, unsafe: bad, template: t, horizon: 10}\n",
    )
    .unwrap();
    let (code, v) = reachbc(&["simulate", spec.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{v}");
    for (state, lo, hi) in [("x", 0.5, 1.0), ("y", 0.0, 0.5)] {
        assert_eq!(v["initial"][state][0].as_f64(), Some(lo), "{state}: {v}");
        assert_eq!(v["initial"][state][1].as_f64(), Some(hi), "{state}: {v}");
    }
    let (code, v) = reachbc(&["reach", spec.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{v}");
    assert_eq!(v["certified"], true, "{v}");
}

/// A simulated start inside the unsafe set rules out every certificate:
/// `reach` says so and does not escalate the degree.
#[test]
fn reach_stops_when_the_initial_and_unsafe_sets_overlap() {
    let dir = common::temp_dir("reach-overlap");
    let spec = dir.join("duffing.yaml");
    std::fs::write(
        &spec,
        "system:\n  name: duffing\n  states: [x, y]\n  dynamics:\n    x: y\n    y: -0.5*y - x - x^3\n\
         sets:\n  domain: {box: {x: [-3, 3], y: [-3, 3]}}\n\
         \x20 init: {ball: {center: {x: 1, y: 0}, radius: 0.2}}\n\
         \x20 bad: {halfspace: {normal: {x: -1}, bound: 1.5}}\n\
         templates:\n  t: {degree: 2}\n\
         problems:\n  safe: {domain: domain, initial: init, unsafe: bad, template: t, horizon: 10}\n",
    )
    .unwrap();
    let (code, v) = reachbc(&["reach", spec.to_str().unwrap()]);
    assert_ne!(code, Some(0), "{v}");
    let attempts = v["attempts"].as_array().unwrap();
    assert_eq!(attempts.len(), 1, "{v}");
    let failure = attempts[0]["failure"].as_str().unwrap();
    assert!(
        failure.contains("the initial and unsafe sets overlap"),
        "{v}"
    );
}

/// A declared working region that is not a box or an octagon (here
/// FOSSIL's usual ball domain) is proved on as it is: sampled in its
/// bounding box, the conditions (the sphere as the closed-mode boundary)
/// proved on the ball. The record names no region rows, so `verify` reads
/// the problem's own region back; a mutated certificate is refuted.
#[test]
fn a_declared_ball_region_is_proved_on_as_it_is() {
    let dir = common::temp_dir("declared-ball");
    let spec = dir.join("jet.yaml");
    std::fs::write(
        &spec,
        "system:\n  name: jet_ball\n  states: [x, y]\n  dynamics:\n    x: -y - 1.5*x^2 - 0.5*x^3\n    y: 3*x - y\n\
         sets:\n  domain: {ball: {center: {x: 0, y: 0}, radius: 2}}\n\
         \x20 x0: {ball: {center: {x: 0.5, y: 0.5}, radius: 0.2}}\n\
         \x20 bad: {ball: {center: {x: -1.2, y: -1.2}, radius: 0.3}}\n\
         templates:\n  q: {degree: 2}\n\
         problems:\n  reach: {domain: domain, initial: x0, unsafe: bad, template: q, horizon: 10, working_region: domain}\n",
    )
    .unwrap();
    let s = spec.to_str().unwrap();
    let (code, v) = reachbc(&[
        "synth",
        s,
        "--region",
        "declared",
        "--mode",
        "closed",
        "--timeout",
        "60s",
    ]);
    assert_eq!(code, Some(0), "{v}");
    assert_eq!(v["certified"], true, "{v}");
    assert_eq!(v["guarantee"]["kind"], "all-time", "{v}");
    assert!(v.get("region").is_none_or(|r| r.is_null()), "{v}");
    let good = dir.join("good.json");
    std::fs::write(&good, v.to_string()).unwrap();
    let (code, w) = reachbc(&["verify", s, "--certificate-file", good.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{w}");
    assert_eq!(w["verdict"], "valid", "{w}");
    // Raising the constant term breaks `B <= 0` on X0.
    let bad_file = dir.join("bad.json");
    common::write_mutant(&bad_file, &v, |a| {
        a[0] = serde_json::json!(a[0].as_f64().unwrap().abs() + 1.0);
    });
    let (code, w) = reachbc(&[
        "verify",
        s,
        "--certificate-file",
        bad_file.to_str().unwrap(),
    ]);
    assert_ne!(code, Some(0), "{w}");
    assert_eq!(w["verdict"], "invalid", "{w}");
}

/// `synth --settle`: closed mode from the box at `T` of a validated
/// enclosure from X0 proves all time ("enclosure, then invariant");
/// `verify` computes the enclosure again, and a record whose `settle.from`
/// it does not reproduce (a wider X0, whose states at `T` leave the
/// record's initial box) is re-proved for that box only, and says so; its
/// SMT-LIB is emitted from the file.
#[test]
fn a_settled_certificate_holds_for_all_time_and_is_re_proved() {
    let dir = common::temp_dir("guarantee-settle");
    let spec = "tests/specs/spiral.yaml";
    let (code, record, err) =
        common::cli(&["synth", spec, "--settle", "--timeout", "10s", "--json"]);
    assert_eq!(code, Some(0), "{err} {record}");
    assert_eq!(record["mode"], "closed", "{record}");
    assert_eq!(record["guarantee"]["kind"], "all-time", "{record}");
    assert_eq!(record["guarantee"]["proof"], "enclosure, then invariant");
    assert_eq!(record["settle"]["time"], 6.0, "{record}");
    assert_eq!(record["settle"]["from"]["x"][0], 2.0, "{record}");
    // The certificate's initial box is the small box of the states at t = 6.
    let x = &record["initial"]["x"];
    assert!(
        x[1].as_f64().unwrap() - x[0].as_f64().unwrap() < 0.2,
        "{record}"
    );
    let good = dir.join("settled.json");
    std::fs::write(&good, record.to_string()).unwrap();
    let verify = |file: &Path| {
        common::cli(&[
            "verify",
            spec,
            "--certificate-file",
            file.to_str().unwrap(),
            "--json",
        ])
    };
    let (code, v, err) = verify(&good);
    assert_eq!(code, Some(0), "{err} {v}");
    assert_eq!(v["guarantee"]["proof"], "enclosure, then invariant", "{v}");
    assert!(
        v["instance"]["overrides"]
            .as_array()
            .unwrap()
            .contains(&serde_json::json!("settle")),
        "{v}"
    );
    let mut wider = record.clone();
    wider["settle"]["from"]["x"][0] = serde_json::json!(1.5);
    let bad = dir.join("wider.json");
    std::fs::write(&bad, wider.to_string()).unwrap();
    let (code, v, err) = verify(&bad);
    assert_eq!(code, Some(0), "{err} {v}");
    assert!(v["guarantee"]["proof"].is_null(), "{v}");
    assert!(
        common::guarantee_notes(&v)
            .iter()
            .any(|n| n.contains("settling enclosure was not reproduced")),
        "{v}"
    );
    let out = dir.join("smt");
    let (code, v, err) = common::cli(&[
        "compile",
        spec,
        "--certificate",
        good.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err} {v}");
    assert!(out.join("z3/safe/settled/flow.smt2").exists(), "{v}");
    // From farther out the trajectories dip into the unsafe set: no
    // settling enclosure misses it, and the search ends not certified.
    let (code, v, err) = common::cli(&[
        "synth",
        spec,
        "--settle",
        "--initial",
        "x=2.6:2.8",
        "--json",
    ]);
    assert_eq!(code, Some(5), "{err} {v}");
    assert_eq!(v["certified"], false, "{v}");
    assert!(
        v["failure"]
            .as_str()
            .is_some_and(|f| f.contains("may meet the unsafe set")),
        "{v}"
    );
}

/// `reach` on a working-region problem proves all time where it can: here
/// closed mode from X0, or, where that fails within its share of the
/// budget, closed mode after a settling enclosure; whichever certifies,
/// `verify` proves its file again with the same guarantee.
#[test]
fn reach_proves_all_time_on_a_settling_system() {
    let dir = common::temp_dir("guarantee-reach-settle");
    let spec = "tests/specs/spiral.yaml";
    let out = dir.join("reach");
    // The budget a debug build needs (release: 10 s is plenty).
    let (code, v, err) = common::cli(&[
        "reach",
        spec,
        "--timeout",
        "40s",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err} {v}");
    assert_eq!(v["guarantee"]["kind"], "all-time", "{v}");
    let file = out.join("certificate.json");
    let (code, w, err) = common::cli(&[
        "verify",
        spec,
        "--certificate-file",
        file.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err} {w}");
    assert_eq!(w["guarantee"]["kind"], "all-time", "{w}");
    assert_eq!(w["guarantee"]["proof"], v["guarantee"]["proof"], "{w}");
}

/// Near a stable rest point the settled box gets a quadratic Lyapunov
/// candidate of the linearisation, proved as is (no learner iteration) on
/// a box around its level set; `verify` re-proves the record, and a
/// mutant whose level set no longer holds the settled box is refuted.
#[test]
fn a_lyapunov_candidate_after_settling_is_proved_as_is_and_re_proved() {
    let dir = common::temp_dir("guarantee-lyapunov");
    let spec = "tests/specs/settling_rotation.yaml";
    let (code, record, err) =
        common::cli(&["synth", spec, "--settle", "--timeout", "30s", "--json"]);
    assert_eq!(code, Some(0), "{err} {record}");
    assert_eq!(
        record["guarantee"]["proof"], "enclosure, then invariant",
        "{record}"
    );
    assert_eq!(record["seeded"], true, "{record}");
    assert_eq!(record["iterations"], 0, "{record}");
    // B = (x - x*)ᵀP(x - x*) - c with x* = 0: no linear terms.
    let monomials = record["certificate"]["monomials"].as_array().unwrap();
    let coefficients = record["certificate"]["coefficients"].as_array().unwrap();
    for (m, a) in monomials.iter().zip(coefficients) {
        let m = m.as_str().unwrap();
        let a = a.as_f64().unwrap();
        if ["x", "y", "z"].contains(&m) {
            assert!(a.abs() < 1e-9, "{m}: {a} in {record}");
        }
        if m == "1" {
            assert!(a < 0.0, "{record}");
        }
    }
    let verify = |r: &serde_json::Value, name: &str| {
        let file = dir.join(name);
        std::fs::write(&file, r.to_string()).unwrap();
        common::cli(&[
            "verify",
            spec,
            "--certificate-file",
            file.to_str().unwrap(),
            "--json",
        ])
    };
    let (code, v, err) = verify(&record, "settled.json");
    assert_eq!(code, Some(0), "{err} {v}");
    assert_eq!(v["guarantee"]["proof"], "enclosure, then invariant", "{v}");
    // A level a hundredth as high: the settled box sticks out of it.
    let mut low = record.clone();
    let constant = monomials.iter().position(|m| m == "1").unwrap();
    let c = coefficients[constant].as_f64().unwrap();
    low["certificate"]["coefficients"][constant] = serde_json::json!(c / 100.0);
    low["certificate"]
        .as_object_mut()
        .unwrap()
        .remove("polynomial");
    let (code, v, err) = verify(&low, "low.json");
    assert_eq!(code, Some(3), "{err} {v}");
}

/// The record of `synth SPEC --region enclosed` (30 s), certified.
fn enclosed_record(spec: &str) -> serde_json::Value {
    let (code, record, err) = common::cli(&[
        "synth",
        spec,
        "--region",
        "enclosed",
        "--timeout",
        "30s",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err} {record}");
    record
}

/// `verify SPEC --certificate-file` (20 s) on `record`, written to `name`
/// in `dir`.
fn verify_copy(
    dir: &Path,
    spec: &str,
    name: &str,
    record: &serde_json::Value,
) -> (Option<i32>, serde_json::Value, String) {
    let file = dir.join(name);
    std::fs::write(&file, record.to_string()).unwrap();
    common::cli(&[
        "verify",
        spec,
        "--certificate-file",
        file.to_str().unwrap(),
        "--timeout",
        "20s",
        "--json",
    ])
}

/// A damped pendulum over `[0, 6]`: one enclosure of the ball X0 is too
/// wide to miss the unsafe set `w >= 6.2`, so the enclosed region is built
/// from pieces of X0 (its motion dies down: no section to come back to);
/// the certificate on it is horizon-sound, and `verify` finds the pieces
/// again. The record's piece count only bounds that work: with 1, X0 whole
/// leaves the region and the guarantee drops to until-exit.
#[test]
fn a_split_enclosure_makes_a_horizon_guarantee_that_verify_finds_again() {
    let dir = common::temp_dir("guarantee-split");
    let spec = "tests/specs/pendulum.yaml";
    let record = enclosed_record(spec);
    let g = &record["guarantee"];
    assert_eq!(g["kind"], "horizon", "{g}");
    assert_eq!(g["proof"], "enclosure", "{g}");
    let pieces = g["pieces"].as_u64().unwrap_or(1);
    assert!(pieces > 1, "{g}");
    let verify = |name: &str, record: &serde_json::Value| verify_copy(&dir, spec, name, record);
    let (code, v, err) = verify("split.json", &record);
    assert_eq!(code, Some(0), "{err} {v}");
    assert_eq!(v["guarantee"]["kind"], "horizon", "{v}");
    assert_eq!(v["guarantee"]["pieces"], pieces, "{v}");
    let mut whole = record.clone();
    whole["guarantee"]["pieces"] = serde_json::json!(1);
    let (code, v, err) = verify("whole.json", &whole);
    assert_eq!(code, Some(0), "{err} {v}");
    assert_eq!(v["guarantee"]["kind"], "until-exit", "{v}");
}

/// Van der Pol (ARCH-COMP's X0 and bound `y >= 2.75`): its trajectories
/// come back to a section near the limit cycle, so the enclosed region
/// holds the enclosures from X0 to the section and from the section back
/// to it, and the working-region certificate on it holds for all time.
/// `verify` computes the return again; a record whose section misses the
/// crossings from X0, or whose return horizon is too short, gets the
/// weaker guarantee with a note saying why, and a section on an unknown
/// state is a user error.
#[test]
fn a_return_to_a_section_makes_an_all_time_guarantee_that_verify_finds_again() {
    let dir = common::temp_dir("guarantee-return");
    let spec = "spec/benchmarks/van_der_pol.yaml";
    let record = enclosed_record(spec);
    let g = &record["guarantee"];
    assert_eq!(g["kind"], "all-time", "{g}");
    assert_eq!(g["proof"], "enclosure, then returns to a section", "{g}");
    let section = &g["section"];
    assert!(section["horizon"].as_f64().unwrap() > 0.0, "{g}");
    let verify = |name: &str, record: &serde_json::Value| verify_copy(&dir, spec, name, record);
    let (code, v, err) = verify("return.json", &record);
    assert_eq!(code, Some(0), "{err} {v}");
    assert_eq!(v["guarantee"]["kind"], "all-time", "{v}");
    assert_eq!(v["guarantee"]["section"], *section, "{v}");
    // The segment's other state, narrowed to its upper tenth.
    let state = section["state"].as_str().unwrap();
    let other = if state == "x" { "y" } else { "x" };
    let (lo, hi) = (
        section["segment"][other][0].as_f64().unwrap(),
        section["segment"][other][1].as_f64().unwrap(),
    );
    let mut narrow = record.clone();
    narrow["guarantee"]["section"]["segment"][other] =
        serde_json::json!([hi - 0.1 * (hi - lo), hi]);
    let mut short = record.clone();
    short["guarantee"]["section"]["horizon"] =
        serde_json::json!(section["horizon"].as_f64().unwrap() / 2.0);
    for (name, bad) in [("narrow.json", &narrow), ("short.json", &short)] {
        let (code, v, err) = verify(name, bad);
        assert_eq!(code, Some(0), "{err} {v}");
        assert_ne!(v["guarantee"]["kind"], "all-time", "{name}: {v}");
        let notes = v["guarantee"]["notes"].to_string();
        assert!(
            notes.contains("the return to the section was not shown"),
            "{name}: {v}"
        );
    }
    let mut unknown = record.clone();
    unknown["guarantee"]["section"]["state"] = serde_json::json!("z");
    let (code, v, err) = verify("unknown.json", &unknown);
    assert_eq!(code, Some(2), "{err} {v}");
    let error = v["error"].as_str().unwrap_or_default();
    assert!(
        error.contains("the section's state `z` is not a state"),
        "{err} {v}"
    );
}

/// Van der Pol with its damping held at a constant known only to lie in
/// `[0.97, 1.03]`: the return to a section is shown for every value at
/// once, the damping riding along as a state of rate 0 (from X0 and from
/// the section over its range), with the section's segment fitted to the
/// crossings under every scenario. Before, the return's split halved the
/// damping's side first (its own width counted as spread) and found no
/// return in 20 s. The guarantee holds for constant values (the
/// enclosures assume them) and says what holds for varying ones; `verify`
/// finds the return again.
#[test]
fn a_return_to_a_section_holds_for_every_value_of_a_ranged_input() {
    let dir = common::temp_dir("guarantee-return-range");
    let spec = "tests/specs/van_der_pol_mu_range.yaml";
    let record = enclosed_record(spec);
    let g = &record["guarantee"];
    assert_eq!(g["kind"], "all-time", "{g}");
    assert_eq!(g["proof"], "enclosure, then returns to a section", "{g}");
    assert_eq!(g["ranged_inputs"], "constant", "{g}");
    let statement = g["statement"].as_str().unwrap();
    assert!(
        statement.ends_with("for every constant value of the held input mu in [97/100, 103/100]"),
        "{statement}"
    );
    let notes = common::guarantee_notes(&record).join(" ");
    assert!(
        notes.contains(
            "vary in time within their ranges, the certificate still shows the until-exit statement"
        ),
        "{notes}"
    );
    let (code, v, err) = verify_copy(&dir, spec, "return.json", &record);
    assert_eq!(code, Some(0), "{err} {v}");
    assert_eq!(v["guarantee"]["kind"], "all-time", "{v}");
    assert_eq!(v["guarantee"]["section"], g["section"], "{v}");
}

/// `reach` on a Hopf normal form whose own (simulated) region proves a
/// horizon: simulations show the trajectories coming back to a section,
/// so the enclosed region is tried for a return, and the result holds for
/// all time (a horizon from the enclosed region would not have replaced
/// the first one), and the picture draws the enclosures' tube.
#[test]
fn reach_looks_for_a_return_where_a_horizon_is_proved_and_trajectories_come_back() {
    let dir = common::temp_dir("reach-return");
    let picture = dir.join("hopf.svg");
    let (code, v) = reachbc(&[
        "reach",
        "tests/specs/hopf.yaml",
        "--timeout",
        "30s",
        "--plot",
        picture.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{v}");
    let attempts = v["attempts"].as_array().unwrap();
    assert_eq!(attempts[0]["region"], "simulated", "{v}");
    assert_eq!(attempts[0]["guarantee"], "horizon", "{v}");
    assert_eq!(attempts[1]["region"], "enclosed", "{v}");
    assert_eq!(attempts[1]["guarantee"], "all-time", "{v}");
    assert_eq!(v["guarantee"]["kind"], "all-time", "{v}");
    assert_eq!(
        v["guarantee"]["proof"], "enclosure, then returns to a section",
        "{v}"
    );
    // The picture draws the enclosures' tube, the reach set for all time.
    let svg = std::fs::read_to_string(&picture).unwrap();
    assert!(
        svg.contains("validated enclosures to the section and back"),
        "no tube in the picture"
    );
}

/// A problem declared closed whose trajectories converge onto a cycle:
/// `reach` looks for a return to a section before closed mode (an
/// invariant would have to hold the whole cycle), and the return, shown,
/// ends the search with all time.
#[test]
fn reach_on_a_closed_problem_looks_for_a_return_first_where_trajectories_converge_onto_a_cycle() {
    let dir = common::temp_dir("reach-return-closed");
    let spec = dir.join("hopf_closed.yaml");
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/specs/hopf.yaml"),
    )
    .unwrap()
    .replace("mode: working-region", "mode: closed");
    std::fs::write(&spec, text).unwrap();
    let (code, v) = reachbc(&["reach", spec.to_str().unwrap(), "--timeout", "30s"]);
    assert_eq!(code, Some(0), "{v}");
    let attempts = v["attempts"].as_array().unwrap();
    assert_eq!(attempts.len(), 1, "{v}");
    assert_eq!(attempts[0]["region"], "enclosed", "{v}");
    assert_eq!(attempts[0]["guarantee"], "all-time", "{v}");
    assert_eq!(
        v["guarantee"]["proof"], "enclosure, then returns to a section",
        "{v}"
    );
}

/// Lotka-Volterra's orbits are neutral (a conserved quantity): they come
/// back to a section without converging onto it, so no return can be
/// shown; the enclosed region's guarantee is the horizon, and a note says
/// why it is not all time.
#[test]
fn a_neutral_cycle_gets_the_horizon_and_says_why_not_all_time() {
    let record = enclosed_record("spec/benchmarks/lotka_volterra.yaml");
    let g = &record["guarantee"];
    assert_eq!(g["kind"], "horizon", "{g}");
    let notes = g["notes"].to_string();
    assert!(notes.contains("do not converge onto a cycle"), "{g}");
}

/// A held input known only by range, settled: the settling enclosure
/// carries the input as a state of rate 0, so the box at `t = 10` stays
/// near the rest points `θ = asin(τ)` (with the torque as an interval at
/// each step it spread to `θ in [-1.27, 1.19]`), and the Lyapunov
/// candidate's level set holds every scenario's rest point well inside.
/// The certificate is proved for every torque in the range, the
/// guarantee says so, and `verify` reproduces the enclosure.
#[test]
fn a_settled_certificate_holds_for_every_value_of_a_ranged_input() {
    let dir = common::temp_dir("guarantee-settle-range");
    let spec = "tests/specs/pendulum_torque_range.yaml";
    let (code, record, err) = common::cli(&["synth", spec, "--settle", "--json"]);
    assert_eq!(code, Some(0), "{err} {record}");
    assert_eq!(record["guarantee"]["proof"], "enclosure, then invariant");
    let statement = record["guarantee"]["statement"].as_str().unwrap();
    assert!(
        statement.ends_with("for every constant value of the held input tau in [-1/5, 1/5]"),
        "{statement}"
    );
    // The enclosure assumes a constant; the invariant alone would not.
    assert_eq!(record["guarantee"]["ranged_inputs"], "constant", "{record}");
    let notes = common::guarantee_notes(&record).join(" ");
    assert!(
        notes.contains("vary in time within their ranges, {B <= 0} ∩ Xb is still invariant"),
        "{notes}"
    );
    let th = &record["initial"]["th"];
    let (lo, hi) = (th[0].as_f64().unwrap(), th[1].as_f64().unwrap());
    assert!(lo < -0.2 && hi > 0.2 && lo > -0.5 && hi < 0.5, "{record}");
    let file = dir.join("settled.json");
    std::fs::write(&file, record.to_string()).unwrap();
    let (code, v, err) = common::cli(&[
        "verify",
        spec,
        "--certificate-file",
        file.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err} {v}");
    assert_eq!(v["guarantee"]["proof"], "enclosure, then invariant", "{v}");
}

/// A PID loop on a mass known only by range: linear in the states, so
/// the Lyapunov candidate's sampled margin does not change as the
/// trajectories settle, while the settling enclosure's end box doubled in
/// width with each doubling of the horizon (its remainder grows with the
/// mass's width). The horizon is not doubled where the margin does not
/// improve: the box at `t = 15` is the one certified (before, the search
/// started from the wider box at 30 or 60).
#[test]
fn the_settling_horizon_is_not_doubled_where_the_margin_does_not_improve() {
    let (code, record, err) = common::cli(&[
        "synth",
        "tests/specs/pid_mass_range.yaml",
        "--settle",
        "--timeout",
        "30s",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err} {record}");
    assert_eq!(record["settle"]["time"], 15.0, "{record}");
    assert_eq!(record["guarantee"]["kind"], "all-time", "{record}");
}

/// Trajectories that come to rest at different points where the Jacobian
/// is singular (an epidemic's `i = 0` plane of rest points) rule out every
/// bounded invariant: closed mode says why at once, without a search, and
/// `reach` skips the settling stage and closed mode's higher degrees.
/// Isolated rest points are not ruled out: the bistable system's closed
/// mode is still certified.
#[test]
fn a_continuum_of_rest_points_rules_out_closed_mode_and_says_why() {
    let spec = "tests/specs/sir.yaml";
    let (code, v, err) = common::cli(&["synth", spec, "--mode", "closed", "--json"]);
    assert_eq!(code, Some(5), "{err} {v}");
    assert_eq!(v["iterations"], 0, "{v}");
    let failure = v["failure"].as_str().unwrap();
    assert!(failure.contains("continuum of rest points"), "{failure}");
    assert!(failure.contains("the simulation's evidence"), "{failure}");
    let (code, v, err) = common::cli(&["reach", spec, "--json"]);
    assert_eq!(code, Some(0), "{err} {v}");
    let attempts = v["attempts"].as_array().unwrap();
    let closed: Vec<_> = attempts.iter().filter(|a| a["mode"] == "closed").collect();
    assert_eq!(closed.len(), 1, "{v}");
    assert!(
        closed[0]["failure"]
            .as_str()
            .is_some_and(|f| f.contains("continuum of rest points")),
        "{v}"
    );
    let bistable = [
        "synth",
        "tests/specs/bistable.yaml",
        "--mode",
        "closed",
        "--json",
    ];
    let (code, v, err) = common::cli(&bistable);
    assert_eq!(code, Some(0), "{err} {v}");
}

/// A horizon for held inputs that vary in time: on the enclosed region of
/// an oscillator pushed by `u in [-0.1, 0.1]`, the guarantee comes from an
/// enclosure of every input path, says so, and is reproduced by `verify`;
/// trajectories pushed in phase with their velocity (the input that moves
/// them farthest) and switched at seeded random times stay in Xb and in
/// `{B <= 0}` over `[0, T]`.
#[test]
fn a_horizon_holds_for_inputs_that_vary_in_time_where_their_enclosure_shows_it() {
    let spec = "tests/specs/pushed_oscillator.yaml";
    let synth = ["synth", spec, "-p", "reach", "--region", "enclosed"];
    let (code, v) = reachbc(&[&synth[..], &["--timeout", "10s"]].concat());
    assert_eq!(code, Some(0), "{v}");
    let g = &v["guarantee"];
    assert_eq!(g["kind"], "horizon", "{v}");
    assert_eq!(g["proof"], "enclosure for inputs varying in time", "{v}");
    assert_eq!(g["ranged_inputs"], "time-varying", "{v}");
    assert!(
        g["statement"]
            .as_str()
            .unwrap()
            .contains("constant or varying in time"),
        "{v}"
    );
    let dir = common::temp_dir("varying");
    let file = dir.join("cert.json");
    std::fs::write(&file, v.to_string()).unwrap();
    // Time enough for both enclosures when the suite runs in parallel.
    let (code, w) = reachbc(&[
        "verify",
        spec,
        "-p",
        "reach",
        "--certificate-file",
        file.to_str().unwrap(),
        "--timeout",
        "10s",
    ]);
    assert_eq!(code, Some(0), "{w}");
    assert_eq!(w["guarantee"]["proof"], g["proof"], "{w}");
    let b = common::certificate_polynomial(&v, &["x", "y"]);
    let rows: Vec<([f64; 2], f64)> = v["region"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let n = r["normal"].as_array().unwrap();
            (
                [n[0].as_f64().unwrap(), n[1].as_f64().unwrap()],
                r["bound"].as_f64().unwrap(),
            )
        })
        .collect();
    let mut next = common::xorshift(0x2545_f491_4f6c_dd1du64);
    let field = |s: [f64; 2], u: f64| [s[1], -s[0] - 0.5 * s[1] + u];
    for (k, start) in [[0.9, -0.1], [0.9, 0.1], [1.1, -0.1], [1.1, 0.1], [1.0, 0.0]]
        .iter()
        .enumerate()
    {
        for resonant in [true, false] {
            let (mut s, mut u, mut switch): ([f64; 2], f64, usize) = (*start, 0.1, 0);
            let h = 0.001;
            for step in 0..10_000 {
                if resonant {
                    u = 0.1 * s[1].signum();
                } else if step == switch {
                    u = -u;
                    switch = step + 20 + (next() * 1500.0) as usize;
                }
                s = common::rk4_step(|x| field(x, u), s, h);
                assert!(b(&s) <= 0.0, "start {k}: B = {} > 0 at {s:?}", b(&s));
                for (n, bound) in &rows {
                    let value = n[0] * s[0] + n[1] * s[1];
                    assert!(value <= *bound, "start {k}: {s:?} leaves Xb at step {step}");
                }
            }
        }
    }
}

/// Settling for held inputs that vary in time: where an enclosure for
/// every input path from X0 misses the unsafe set and ends inside the
/// certificate's `{B <= 0} ∩ Xb` (which is invariant for such inputs, its
/// conditions holding at every value), the all-time guarantee holds for
/// them, `verify` reproduces it, and trajectories under inputs switched
/// between their ends at seeded random times are in `{B <= 0}` from the
/// settling time on and never unsafe. `verify` does not take the record's
/// word: a pendulum record whose varying enclosure does not end inside its
/// invariant, marked as if it did, is proved for constant values only.
#[test]
fn a_settled_certificate_holds_for_inputs_that_vary_in_time_where_their_enclosure_enters_its_invariant()
 {
    let dir = common::temp_dir("guarantee-settle-varying");
    let spec = "tests/specs/two_disturbances.yaml";
    // Time enough for the seed's flow condition when the suite runs in
    // parallel (1 s at the default 2 s budget, and unknown under load).
    let timeout = ["--timeout", "10s"];
    let synth = ["synth", "--settle", "--json"];
    let (code, record, err) = common::cli(&[&synth[..], &[spec], &timeout[..]].concat());
    assert_eq!(code, Some(0), "{err} {record}");
    let g = &record["guarantee"];
    assert_eq!(
        g["proof"], "enclosure for inputs varying in time, then invariant",
        "{record}"
    );
    assert_eq!(g["ranged_inputs"], "time-varying", "{record}");
    assert_eq!(record["settle"]["varying_inputs"], true, "{record}");
    let file = dir.join("settled.json");
    std::fs::write(&file, record.to_string()).unwrap();
    let file = file.to_str().unwrap();
    let verify = ["verify", spec, "--certificate-file", file, "--json"];
    let (code, v, err) = common::cli(&[&verify[..], &timeout[..]].concat());
    assert_eq!(code, Some(0), "{err} {v}");
    assert_eq!(v["guarantee"]["proof"], g["proof"], "{v}");
    let b = common::certificate_polynomial(&record, &["x", "y", "z"]);
    let settled = record["settle"]["time"].as_f64().unwrap();
    let field = |s: [f64; 3], a: f64, c: f64| {
        [
            -s[0] + s[1] + a,
            -s[1] + s[0] * s[2],
            -2.0 * s[2] - s[0] * s[1] + c,
        ]
    };
    let mut next = common::xorshift(0x4f1b_bcdc_bfa5_3e0bu64);
    let h = 0.005;
    for start in [
        [0.5, 0.0, 0.0],
        [0.57, 0.0, 0.07],
        [0.43, 0.07, 0.0],
        [0.5, -0.07, -0.07],
    ] {
        let (mut s, mut a, mut c, mut switch) = (start, 0.2, 0.3, 0usize);
        for step in 0..6000 {
            if step == switch {
                a = if next() < 0.5 { -0.2 } else { 0.2 };
                c = if next() < 0.5 { 0.0 } else { 0.3 };
                switch = step + 10 + (next() * 400.0) as usize;
            }
            let at = |k: [f64; 3], d: f64| [s[0] + d * k[0], s[1] + d * k[1], s[2] + d * k[2]];
            let k1 = field(s, a, c);
            let k2 = field(at(k1, 0.5 * h), a, c);
            let k3 = field(at(k2, 0.5 * h), a, c);
            let k4 = field(at(k3, h), a, c);
            s = [0, 1, 2].map(|i| s[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
            assert!(s[0] + s[1] < 2.0, "unsafe at {s:?}");
            let t = (step + 1) as f64 * h;
            if t >= settled {
                assert!(b(&s) <= 0.0, "B = {} > 0 at {s:?}, t = {t}", b(&s));
            }
        }
    }
    // The pendulum's enclosure for a varying torque ends outside its
    // invariant: the claim in the file is checked, not read.
    let pendulum = "tests/specs/pendulum_torque_range.yaml";
    let (code, mut record, err) = common::cli(&[&synth[..], &[pendulum], &timeout[..]].concat());
    assert_eq!(code, Some(0), "{err} {record}");
    assert_eq!(record["guarantee"]["ranged_inputs"], "constant", "{record}");
    record["settle"]["varying_inputs"] = serde_json::json!(true);
    let file = dir.join("claimed.json");
    std::fs::write(&file, record.to_string()).unwrap();
    let file = file.to_str().unwrap();
    let verify = ["verify", pendulum, "--certificate-file", file, "--json"];
    let (code, v, err) = common::cli(&[&verify[..], &timeout[..]].concat());
    assert_eq!(code, Some(0), "{err} {v}");
    assert_eq!(v["guarantee"]["proof"], "enclosure, then invariant", "{v}");
    assert_eq!(v["guarantee"]["ranged_inputs"], "constant", "{v}");
    let notes = common::guarantee_notes(&v).join(" ");
    assert!(
        notes.contains("for inputs varying in time was not reproduced"),
        "{notes}"
    );
}
