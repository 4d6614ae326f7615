//! Certified synthesis and datasets: every bundled problem certifies, the
//! certificate object round-trips through `verify`, and datasets resume
//! after a kill without loss or duplicates, shard and merge.

mod common;

use reachbc::model::instance::Instance;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_reachbc"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

use common::cli as run;

#[test]
fn synth_certifies_every_bundled_problem_and_the_result_verifies() {
    let dir = common::temp_dir("synth");
    for (spec, problem, extra) in [
        ("linear_real", "reach_closed", vec![]),
        ("linear_real", "reach_hull", vec![]),
        ("linear_complex", "reach", vec![]),
        ("linear_complex", "sweep", vec![]),
        ("car", "step", vec!["--axes", "x,y"]),
        ("car", "sweep", vec!["--input", "v=6,omega=0.1"]),
    ] {
        let plot = dir.join(format!("{spec}-{problem}.svg"));
        let spec_path = format!("spec/{spec}.yaml");
        let mut args = vec![
            "synth",
            spec_path.as_str(),
            "-p",
            problem,
            "--json",
            "--timeout",
            "10s",
            "--plot",
            plot.to_str().unwrap(),
        ];
        args.extend(extra.iter().copied());
        let (code, v, err) = run(&args);
        assert_eq!(code, Some(0), "{spec}/{problem}: {err} {v}");
        assert_eq!(v["certified"], true);
        for key in [
            "states",
            "initial",
            "epsilon",
            "mode",
            "region",
            "iterations",
            "seconds",
        ] {
            assert!(!v[key].is_null(), "{spec}/{problem}: missing `{key}`");
        }
        let n = v["certificate"]["coefficients"].as_array().unwrap().len();
        assert_eq!(v["certificate"]["monomials"].as_array().unwrap().len(), n);
        // The polynomial string is the certificate, exactly, in the spec grammar.
        let poly =
            reachbc::front::expr::parse_free(v["certificate"]["polynomial"].as_str().unwrap())
                .unwrap();
        assert!(!poly.is_zero());
        assert!(std::fs::metadata(&plot).unwrap().len() > 1000);
        // The object is a certificate file: verify re-proves it independently.
        let file = dir.join(format!("{spec}-{problem}.json"));
        std::fs::write(&file, v.to_string()).unwrap();
        let (code, r, err) = run(&[
            "verify",
            &spec_path,
            "-p",
            problem,
            "-c",
            file.to_str().unwrap(),
            "--json",
        ]);
        assert_eq!(
            (code, r["verdict"].as_str()),
            (Some(0), Some("valid")),
            "{spec}/{problem}: {err} {r}"
        );
    }
}

#[test]
fn synth_reports_failure_for_a_really_unsafe_instance() {
    // This initial box spirals into the obstacle of `linear_complex/reach`:
    // no certificate exists, and none may be claimed.
    let (code, v, _) = run(&[
        "synth",
        "spec/linear_complex.yaml",
        "-p",
        "reach",
        "--initial",
        "x=0.7:0.9,y=0.6:0.8",
        "--json",
    ]);
    assert_eq!(code, Some(5));
    assert_eq!(v["certified"], false);
    assert!(v["failure"].is_string());
}

fn records(path: &Path) -> Vec<serde_json::Value> {
    reachbc::learn::dataset::read_records(path, false)
        .unwrap()
        .iter()
        .map(|r| serde_json::to_value(r).unwrap())
        .collect()
}

fn keyed(path: &Path) -> Vec<(u64, u64, String)> {
    let mut v: Vec<(u64, u64, String)> = records(path)
        .iter()
        .map(|r| {
            (
                r["index"].as_u64().unwrap(),
                r["augment"].as_u64().unwrap(),
                r["certificate"]["coefficients"].to_string(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn dataset_resumes_after_a_kill_without_loss_or_duplicates() {
    let dir = common::temp_dir("dataset-resume");
    let full = dir.join("full.jsonl");
    let killed = dir.join("killed.jsonl");
    let args = |out: &Path| -> Vec<String> {
        [
            "dataset",
            "spec/car.yaml",
            "-p",
            "sweep",
            "--count",
            "24",
            "--augment",
            "2",
            "--seed",
            "3",
            "--out",
            out.to_str().unwrap(),
            "--json",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let (code, v, err) = run(&args(&full).iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["certified"], 24);

    // Start the same run, kill it once a few records are on disk.
    let mut child = bin()
        .args(args(&killed))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    while std::fs::read_to_string(&killed)
        .map(|s| s.lines().count())
        .unwrap_or(0)
        < 6
        && std::time::Instant::now() < deadline
    {
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let partial = records(&killed).len();
    assert!(
        partial >= 6 && partial < records(&full).len(),
        "killed run wrote {partial} records"
    );
    // A torn write: half a record at the end.
    {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&killed)
            .unwrap();
        f.write_all(b"{\"index\": 99, \"augm").unwrap();
    }
    let (code, v, err) = run(&args(&killed).iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, Some(0), "{err}");
    assert!(v["resumed"].as_u64().unwrap() >= 1);
    // Same records, same coefficients, each once.
    assert_eq!(keyed(&killed), keyed(&full));
    let keys: Vec<(u64, u64)> = keyed(&killed).into_iter().map(|(i, a, _)| (i, a)).collect();
    let mut unique = keys.clone();
    unique.dedup();
    assert_eq!(keys, unique);

    // Every record re-verifies independently.
    let (code, v, err) = run(&[
        "verify",
        "spec/car.yaml",
        "-p",
        "sweep",
        "--dataset",
        killed.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["invalid"], 0);
    assert_eq!(
        v["valid"].as_u64().unwrap() as usize,
        records(&killed).len()
    );
}

#[test]
fn interior_datasets_hold_verified_certificates() {
    let dir = common::temp_dir("dataset-interior");
    let out = dir.join("interior.jsonl");
    let (code, v, err) = run(&[
        "dataset",
        "spec/linear_complex.yaml",
        "-p",
        "sweep",
        "--count",
        "6",
        "--interior",
        "0.5",
        "--interior-flow",
        "0.5",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["certified"], 6);
    let (code, v, err) = run(&[
        "verify",
        "spec/linear_complex.yaml",
        "-p",
        "sweep",
        "--dataset",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!((code, v["valid"].as_u64()), (Some(0), Some(6)), "{err}");
    // Fractions outside [0, 1] are user errors.
    let bad = dir.join("bad.jsonl");
    for (flag, value) in [
        ("--interior", "1.5"),
        ("--interior-flow", "1.5"),
        ("--min-flow-margin", "2"),
    ] {
        let (code, _, err) = run(&[
            "dataset",
            "spec/linear_complex.yaml",
            "-p",
            "sweep",
            "--count",
            "2",
            flag,
            value,
            "--out",
            bad.to_str().unwrap(),
        ]);
        assert_eq!(code, Some(2), "{flag} {value}: {err}");
        assert!(err.contains(flag), "{err}");
    }
}

#[test]
fn certificate_coefficients_round_trip_exactly_through_json() {
    // serde_json's default float parser may be off by an ulp; the
    // float_roundtrip feature makes a file's coefficients exactly the ones
    // that were proved.
    let xs: [f64; 5] = [
        -0.005936518862492402,
        0.1,
        1.0 / 3.0,
        2.2250738585072014e-308,
        123456.78901234567,
    ];
    for x in xs {
        let back: f64 = serde_json::from_str(&serde_json::to_string(&x).unwrap()).unwrap();
        assert_eq!(back.to_bits(), x.to_bits(), "{x}");
    }
}

#[test]
fn dataset_shards_merge_deterministically() {
    let dir = common::temp_dir("dataset-shards");
    let mut shards = Vec::new();
    for k in 0..3 {
        let out = dir.join(format!("shard{k}.jsonl"));
        let shard = format!("{k}/3");
        let (code, _, err) = run(&[
            "dataset",
            "spec/linear_real.yaml",
            "-p",
            "reach_hull",
            "--count",
            "30",
            "--shard",
            &shard,
            "--out",
            out.to_str().unwrap(),
            "--json",
        ]);
        assert_eq!(code, Some(0), "{err}");
        shards.push(out);
    }
    let merged = dir.join("merged.jsonl");
    let mut args = vec![
        "dataset".to_string(),
        "merge".into(),
        "--json".into(),
        "--out".into(),
        merged.to_str().unwrap().into(),
    ];
    // Merge in a shuffled order, twice: the result must not depend on it.
    args.extend(
        [&shards[2], &shards[0], &shards[1]]
            .iter()
            .map(|p| p.to_str().unwrap().to_string()),
    );
    let (code, v, err) = run(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["records"], 30);
    let first = std::fs::read(&merged).unwrap();
    let merged2 = dir.join("merged2.jsonl");
    args[4] = merged2.to_str().unwrap().into();
    args[5..].reverse();
    run(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(first, std::fs::read(&merged2).unwrap());
    let indices: Vec<u64> = records(&merged)
        .iter()
        .map(|r| r["index"].as_u64().unwrap())
        .collect();
    assert_eq!(indices, (0..30).collect::<Vec<_>>());

    for bad in [
        vec![
            "dataset",
            "spec/linear_real.yaml",
            "-p",
            "reach_hull",
            "--count",
            "5",
            "--shard",
            "3/3",
            "--out",
            "/tmp/x.jsonl",
        ],
        vec![
            "dataset",
            "spec/linear_real.yaml",
            "-p",
            "reach_closed",
            "--count",
            "5",
            "--out",
            "/tmp/x.jsonl",
        ],
    ] {
        let (code, _, err) = run(&bad);
        assert_eq!(code, Some(2), "{bad:?}: {err}");
    }
}

/// How many of `draws` seeded perturbations of `coefficients` (noise of
/// norm `eps` times theirs) the sound verifier still proves the flow
/// condition for, on the synthesis's own region.
fn flow_robustness(
    spec: &reachbc::ir::Spec,
    problem: &reachbc::ir::Problem,
    synthesis: &reachbc::synth::Synthesis,
    eps: f64,
    draws: usize,
) -> usize {
    use rand::{Rng, SeedableRng};
    use reachbc::verify;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let c = &synthesis.coefficients;
    let norm = c.iter().map(|v| v * v).sum::<f64>().sqrt();
    let scale = eps * norm / (c.len() as f64).sqrt();
    let (vs, vp) = Instance::of(spec, problem)
        .with_region(synthesis.region.to_shape())
        .with_mode(problem.mode)
        .into_parts();
    (0..draws)
        .filter(|_| {
            let exact: Vec<_> = c
                .iter()
                .map(|v| {
                    let noisy = v + scale * rng.random_range(-1.7f64..1.7);
                    reachbc::symbolic::rational::rational_from_f64(noisy).unwrap()
                })
                .collect();
            let report = verify::verify(&vs, &vp, &exact, &verify::Options::default());
            report
                .conditions
                .iter()
                .any(|c| c.name == "flow" && c.verdict == verify::Verdict::Valid)
        })
        .count()
}

/// linear_complex's `sweep` instance with initial box `bounds` and its
/// certificate synthesized with `interior`.
fn linear_complex_instance(
    bounds: [(f64, f64); 2],
    interior: reachbc::synth::Interior,
) -> (
    reachbc::ir::Spec,
    reachbc::ir::Problem,
    reachbc::synth::Synthesis,
) {
    use reachbc::symbolic::rational::rational_from_f64;
    use reachbc::{sim::simulate, synth};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("spec/linear_complex.yaml");
    let spec = reachbc::load_spec(&path).map_err(|(_, e)| e).unwrap().0;
    let initial: Vec<_> = bounds
        .iter()
        .map(|&(l, h)| (rational_from_f64(l).unwrap(), rational_from_f64(h).unwrap()))
        .collect();
    let (s, p) = Instance::of(&spec, spec.problem("sweep").unwrap())
        .with_initial(&initial)
        .with_inputs(&[])
        .into_parts();
    let options = synth::SynthOptions {
        seed: 0,
        max_iterations: 30,
        interior,
        seed_weight: 0.5,
        learner: synth::Learner::Lp,
        on_declared_set: false,
        ..synth::SynthOptions::new(
            Duration::from_secs(20),
            p.mode,
            synth::bloats_of(&p),
            simulate::Settings::new(30.0),
        )
    };
    let r = synth::synthesize(&s, &p, &options).unwrap();
    assert!(r.certified, "{bounds:?} {interior:?}: {:?}", r.failure);
    (s, p, r)
}

#[test]
fn flow_interior_certificates_are_proved_and_tolerate_more_perturbation() {
    use reachbc::synth::Interior;
    let (mut tight, mut inner) = (0, 0);
    for (x, y) in [(0.5, 0.0), (-0.7, 0.6), (0.9, 0.8), (0.2, -0.8)] {
        let bounds = [(x - 0.1, x + 0.1), (y - 0.1, y + 0.1)];
        let (s, p, r) = linear_complex_instance(bounds, Interior::NONE);
        tight += flow_robustness(&s, &p, &r, 0.01, 24);
        let flow = Interior {
            all: 0.0,
            flow: 0.8,
            min_flow_margin: 0.0,
        };
        let (s, p, r) = linear_complex_instance(bounds, flow);
        inner += flow_robustness(&s, &p, &r, 0.01, 24);
    }
    eprintln!("flow proved under 1% noise: interior-flow {inner}, tightest {tight} of 96");
    // Certificates away from tangency with the flow keep it under the
    // kind of coefficient error a MetaNN makes.
    assert!(
        inner > tight,
        "interior-flow {inner} vs tightest {tight} of 96"
    );
}

#[test]
fn a_minimum_flow_margin_escalates_the_bloat_to_robust_certificates() {
    use reachbc::sim::region::Bloat;
    use reachbc::symbolic::rational::rational_from_f64;
    use reachbc::{synth, verify};
    // A corner of the family: the spiral from X0 is wide, and the tightest
    // working regions leave invariant ellipses almost no room.
    let run = |min_flow_margin: f64| {
        let interior = synth::Interior {
            all: 0.3,
            flow: 0.8,
            min_flow_margin,
        };
        linear_complex_instance([(0.85, 1.05), (-1.0, -0.8)], interior)
    };
    let (s, p, first) = run(0.0);
    let (_, _, robust) = run(0.015);
    let relative = |b: Bloat| match b {
        Bloat::Relative(e) => e,
        other => panic!("the sweep's bloat is relative, found {other:?}"),
    };
    assert!(
        relative(robust.bloat) > relative(first.bloat),
        "{:?} vs {:?}",
        robust.bloat,
        first.bloat
    );
    // The escalated certificate is proved on its own region, and keeps the
    // flow condition under larger coefficient errors.
    let exact: Vec<_> = robust
        .coefficients
        .iter()
        .map(|v| rational_from_f64(*v).unwrap())
        .collect();
    let (vs, vp) = Instance::of(&s, &p)
        .with_region(robust.region.to_shape())
        .with_mode(p.mode)
        .into_parts();
    let report = verify::verify(&vs, &vp, &exact, &verify::Options::default());
    assert_eq!(report.verdict, verify::Verdict::Valid);
    let (a, b) = (
        flow_robustness(&s, &p, &robust, 0.02, 24),
        flow_robustness(&s, &p, &first, 0.02, 24),
    );
    eprintln!("flow proved under 2% noise: escalated {a}, first bloat {b} of 24");
    assert!(a > b, "escalated {a} vs first bloat {b} of 24");
}

/// `dataset --region declared` certifies every record on the problem's
/// declared working region (the octagon `hull` of `reach_hull`): each
/// record carries that region (those whose initial box lies outside it
/// cannot be certified), and `verify --dataset` proves the others again.
#[test]
fn a_dataset_on_the_declared_region_is_certified_there() {
    let dir = common::temp_dir("dataset-declared");
    let out = dir.join("declared.jsonl");
    let _ = std::fs::remove_file(&out);
    let out_s = out.to_str().unwrap();
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_reachbc"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(args)
            .output()
            .unwrap()
    };
    let o = run(&[
        "dataset",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "--count",
        "20",
        "--region",
        "declared",
        "--timeout",
        "500ms",
        "--out",
        out_s,
        "--json",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let records: Vec<serde_json::Value> = std::fs::read_to_string(&out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(records.len(), 20);
    let certified = records.iter().filter(|r| r["certified"] == true).count();
    assert!(certified >= 1, "no record certified on the declared region");
    for r in &records {
        // The octagon's 8 rows (x, y, x + y, x - y, each two-sided).
        assert_eq!(r["region"].as_array().map(Vec::len), Some(8), "{r}");
        if r["certified"] != true {
            assert!(r["failure"].is_string(), "{r}");
        }
    }
    let o = run(&[
        "verify",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "--dataset",
        out_s,
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["valid"].as_u64(), Some(certified as u64), "{v}");
}
