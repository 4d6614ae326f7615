//! Pins the JSON keys of every subcommand's `--json` output (success and
//! error objects), so that a refactor that renames, drops or adds a key is
//! caught. The expected key paths are in `tests/json_keys.golden`;
//! `UPDATE_GOLDEN=1 cargo test --test json_keys` rewrites it, and the diff
//! is reviewed like any golden file.
//!
//! A key path is `command: a.b[].c`: object keys joined by `.`, `[]` for
//! the elements of an array (the union over all elements). Values are not
//! pinned (the other tests check them); keys that are data (state names,
//! input names) are pinned too, since they come from the bundled specs.

mod common;

use common::{cli, temp_dir};
use serde_json::Value;
use std::collections::BTreeSet;
use std::path::Path;

fn key_paths(v: &Value, prefix: &str, out: &mut BTreeSet<String>) {
    match v {
        Value::Object(map) => {
            for (k, x) in map {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                out.insert(p.clone());
                key_paths(x, &p, out);
            }
        }
        Value::Array(items) => {
            for x in items {
                key_paths(x, &format!("{prefix}[]"), out);
            }
        }
        _ => {}
    }
}

/// Runs one command, checks its exit code, and records its key paths under
/// `label`.
fn record(label: &str, args: &[&str], code: i32, lines: &mut Vec<String>) -> Value {
    let (got, v, err) = cli(args);
    assert_eq!(got, Some(code), "{label}: {args:?}\n{err}\n{v}");
    assert!(v.is_object(), "{label}: no JSON object on stdout: {err}");
    let mut keys = BTreeSet::new();
    key_paths(&v, "", &mut keys);
    lines.extend(keys.into_iter().map(|k| format!("{label}: {k}")));
    v
}

#[test]
fn every_subcommand_keeps_its_json_keys() {
    let dir = temp_dir("json-keys");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let out = s(&dir.join("compiled"));
    let cert = dir.join("cert.json");
    let data = s(&dir.join("d.jsonl"));
    let merged = s(&dir.join("m.jsonl"));
    let model = s(&dir.join("model"));
    let mut lines = Vec::new();
    let l = &mut lines;

    record("check", &["check", "spec/car.yaml", "--json"], 0, l);
    record(
        "check-error",
        &["check", "tests/bad/unknown_key.yaml", "--json"],
        2,
        l,
    );
    record(
        "compile",
        &["compile", "spec/linear_real.yaml", "--out", &out, "--json"],
        0,
        l,
    );
    record(
        "lie",
        &[
            "lie",
            "spec/linear_complex.yaml",
            "-p",
            "reach",
            "-c",
            "valid",
            "--json",
        ],
        0,
        l,
    );
    record(
        "simulate",
        &[
            "simulate",
            "spec/linear_real.yaml",
            "-p",
            "reach_hull",
            "--samples",
            "4",
            "--json",
        ],
        0,
        l,
    );
    record(
        "verify",
        &[
            "verify",
            "spec/linear_complex.yaml",
            "-p",
            "reach",
            "-c",
            "valid",
            "--json",
        ],
        0,
        l,
    );
    record(
        "verify-invalid",
        &[
            "verify",
            "spec/linear_real.yaml",
            "-p",
            "reach_closed",
            "-c",
            "too_small",
            "--json",
        ],
        3,
        l,
    );
    let synth = record(
        "synth",
        &[
            "synth",
            "spec/linear_real.yaml",
            "-p",
            "reach_hull",
            "--initial",
            "x=0.3:0.5,y=-0.2:0.1",
            "--json",
        ],
        0,
        l,
    );
    std::fs::write(&cert, synth.to_string()).unwrap();
    // A step of the car, whose unsafe set lies outside the simulated hull:
    // its guarantee carries a note whatever certificate the learner finds.
    record(
        "synth-notes",
        &["synth", "spec/car.yaml", "-p", "step", "--json"],
        0,
        l,
    );
    record(
        "verify-file",
        &[
            "verify",
            "spec/linear_real.yaml",
            "-p",
            "reach_hull",
            "-c",
            &s(&cert),
            "--json",
        ],
        0,
        l,
    );
    record(
        "dataset",
        &[
            "dataset",
            "spec/linear_real.yaml",
            "-p",
            "reach_hull",
            "--count",
            "6",
            "--augment",
            "1",
            "--out",
            &data,
            "--json",
        ],
        0,
        l,
    );
    // The records themselves are a file format: pin their keys too.
    let mut record_keys = BTreeSet::new();
    for line in std::fs::read_to_string(&data).unwrap().lines() {
        key_paths(&serde_json::from_str(line).unwrap(), "", &mut record_keys);
    }
    l.extend(
        record_keys
            .into_iter()
            .map(|k| format!("dataset-record: {k}")),
    );
    record(
        "dataset-merge",
        &["dataset", "merge", "--out", &merged, &data, "--json"],
        0,
        l,
    );
    record(
        "verify-dataset",
        &[
            "verify",
            "spec/linear_real.yaml",
            "-p",
            "reach_hull",
            "--dataset",
            &data,
            "--json",
        ],
        0,
        l,
    );
    record(
        "train",
        &[
            "train",
            "spec/linear_real.yaml",
            "-p",
            "reach_hull",
            "--dataset",
            &data,
            "--out",
            &model,
            "--epochs",
            "5",
            "--hidden",
            "8",
            "--json",
        ],
        0,
        l,
    );
    let (code, v, err) = cli(&[
        "certify",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "--model",
        &model,
        "--initial",
        "x=0.3:0.5,y=-0.2:0.1",
        "--json",
    ]);
    // A five-epoch model may or may not certify: the keys of a certified
    // answer are pinned by the planner's model below.
    assert!(matches!(code, Some(0 | 5)), "{err} {v}");
    record(
        "certify",
        &[
            "certify",
            "spec/car.yaml",
            "-p",
            "plan_step",
            "--model",
            "models/car_plan_step",
            "--input",
            "v=2,omega=0.1",
            "--json",
        ],
        0,
        l,
    );
    record(
        "evaluate",
        &[
            "evaluate",
            "spec/car.yaml",
            "-p",
            "plan_step",
            "--model",
            "models/car_plan_step",
            "--tests",
            "3",
            "--json",
        ],
        0,
        l,
    );
    record(
        "plan",
        &[
            "plan",
            "spec/car.yaml",
            "--model",
            "models/car_plan_step",
            "--json",
        ],
        0,
        l,
    );
    record(
        "plan-suite",
        &[
            "plan",
            "spec/car.yaml",
            "--model",
            "models/car_plan_step",
            "--suite",
            "2",
            "--json",
        ],
        0,
        l,
    );
    record(
        "error",
        &["lie", "spec/car.yaml", "-p", "nope", "--json"],
        2,
        l,
    );

    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/json_keys.golden");
    let text = lines.join("\n") + "\n";
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        std::fs::write(&golden, &text).unwrap();
        return;
    }
    let expected = std::fs::read_to_string(&golden)
        .expect("tests/json_keys.golden missing: run with UPDATE_GOLDEN=1");
    if expected != text {
        let want: BTreeSet<&str> = expected.lines().collect();
        let got: BTreeSet<&str> = text.lines().collect();
        let missing: Vec<_> = want.difference(&got).collect();
        let extra: Vec<_> = got.difference(&want).collect();
        panic!("JSON keys changed.\nmissing: {missing:#?}\nnew: {extra:#?}");
    }
}
