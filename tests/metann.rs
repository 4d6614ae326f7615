//! MetaNN smoke test: a tiny model trained on a tiny dataset certifies
//! online (predicted or repaired), evaluates, and refuses a spec whose
//! template differs.

mod common;

use common::{cli, temp_dir};

#[test]
fn tiny_model_trains_certifies_and_evaluates() {
    let dir = temp_dir("metann");
    let data = dir.join("lr.jsonl");
    let model = dir.join("lr.model");
    let plot = dir.join("loss.svg");
    let (code, v, err) = cli(&[
        "dataset",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "--count",
        "24",
        "--out",
        data.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["certified"], 24);
    let (code, v, err) = cli(&[
        "train",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "--dataset",
        data.to_str().unwrap(),
        "--out",
        model.to_str().unwrap(),
        "--epochs",
        "80",
        "--hidden",
        "16,16",
        "--plot",
        plot.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(v["val_loss"].as_f64().unwrap().is_finite());
    assert!(v["curve"].as_array().unwrap().len() >= 2);
    assert!(model.with_extension("bpk").is_file() && model.with_extension("json").is_file());
    assert!(std::fs::metadata(&plot).unwrap().len() > 500);
    // The loss options: both hinges, raw targets, stopping on the total
    // loss; a negative weight is a user error.
    let other = dir.join("other");
    let train = |extra: &[&str]| {
        let mut args = vec![
            "train",
            "spec/linear_real.yaml",
            "-p",
            "reach_hull",
            "--dataset",
            data.to_str().unwrap(),
            "--out",
            other.to_str().unwrap(),
            "--epochs",
            "30",
            "--hidden",
            "8",
            "--json",
        ];
        args.extend_from_slice(extra);
        cli(&args)
    };
    let (code, v, err) = train(&[
        "--flow-hinge",
        "0.5",
        "--target-scale",
        "raw",
        "--stop-on",
        "total",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(v["val_loss"].as_f64().unwrap().is_finite());
    let (code, _, err) = train(&["--init-hinge", "-1"]);
    assert_eq!(code, Some(2), "{err}");
    // An ensemble: one weights file per member, each member's figures, and
    // it loads and certifies like one network.
    let (code, v, err) = train(&["--members", "3", "--seed", "4"]);
    assert_eq!(code, Some(0), "{err}");
    let members = v["members"].as_array().unwrap();
    assert_eq!(members.len(), 3);
    assert_eq!(members[2]["seed"], 6);
    assert!(other.with_extension("m1.bpk").is_file() && other.with_extension("m2.bpk").is_file());
    let (code, v, err) = cli(&[
        "certify",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "--model",
        other.to_str().unwrap(),
        "--initial",
        "x=0.3:0.5,y=-0.2:0.1",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err} {v}");
    std::fs::remove_file(other.with_extension("m2.bpk")).unwrap();
    let (code, _, err) = cli(&[
        "certify",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "--model",
        other.to_str().unwrap(),
        "--initial",
        "x=0.3:0.5,y=-0.2:0.1",
    ]);
    assert_eq!(code, Some(2));
    assert!(err.contains("ensemble member 2"), "{err}");
    let (code, _, _) = train(&["--members", "0"]);
    assert_eq!(code, Some(2));

    // Online certification: the answer is sound whichever path produced it.
    let reach = dir.join("reach.svg");
    let (code, v, err) = cli(&[
        "certify",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "--model",
        model.to_str().unwrap(),
        "--initial",
        "x=0.3:0.5,y=-0.2:0.1",
        "--plot",
        reach.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err} {v}");
    assert!(
        matches!(v["path"].as_str(), Some("predicted" | "repaired")),
        "{v}"
    );
    for k in ["predict", "simulate", "verify", "repair"] {
        assert!(v["times"][k].is_number(), "{k}");
    }
    let cert = dir.join("cert.json");
    std::fs::write(&cert, v.to_string()).unwrap();
    let (code, r, _) = cli(&[
        "verify",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "-c",
        cert.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!((code, r["verdict"].as_str()), (Some(0), Some("valid")));

    let (code, v, err) = cli(&[
        "evaluate",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "--model",
        model.to_str().unwrap(),
        "--tests",
        "10",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["tests"], 10);
    assert_eq!(v["valid_after_repair"], 1.0, "{v}");
    for k in ["first_shot_valid", "median_ms", "p99_ms"] {
        assert!(v[k].is_number(), "{k}");
    }

    // Refinement data: random family points, each search seeded with the
    // model's prediction. Deterministic, every record certified and
    // re-verifiable, and a record marked seeded is the prediction itself.
    let refine = |name: &str| {
        let out = dir.join(name);
        let (code, v, err) = cli(&[
            "dataset",
            "spec/linear_real.yaml",
            "-p",
            "reach_hull",
            "--count",
            "12",
            "--random",
            "--seed",
            "3",
            "--seed-model",
            model.to_str().unwrap(),
            "--seed-weight",
            "5",
            "--out",
            out.to_str().unwrap(),
            "--json",
        ]);
        assert_eq!(code, Some(0), "{err}");
        assert_eq!(v["certified"], 12, "{v}");
        out
    };
    let (a, b) = (refine("r1.jsonl"), refine("r2.jsonl"));
    assert_eq!(std::fs::read_to_string(&a).unwrap().lines().count(), 12);
    let strip = |p: &std::path::Path| -> Vec<serde_json::Value> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .map(|l| {
                let mut r: serde_json::Value = serde_json::from_str(l).unwrap();
                for k in ["seconds", "stages"] {
                    r.as_object_mut().unwrap().remove(k);
                }
                r
            })
            .collect()
    };
    assert_eq!(strip(&a), strip(&b));
    let (code, v, err) = cli(&[
        "verify",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "--dataset",
        a.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err} {v}");

    // A model for another template is refused with a clear error.
    let (code, _, err) = cli(&[
        "certify",
        "spec/car.yaml",
        "-p",
        "step",
        "--model",
        model.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(2));
    assert!(err.contains("template basis"), "{err}");
    let (code, _, err) = cli(&[
        "train",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "--dataset",
        "/nonexistent.jsonl",
        "--out",
        "/tmp/x",
    ]);
    // A dataset that cannot be read is an I/O failure (exit 1), said as such.
    assert_eq!(code, Some(1));
    assert!(err.contains("cannot read /nonexistent.jsonl"), "{err}");
    // A device this build cannot use is a user error, not a panic.
    let (code, _, err) = cli(&[
        "train",
        "spec/linear_real.yaml",
        "-p",
        "reach_hull",
        "--dataset",
        data.to_str().unwrap(),
        "--out",
        "/tmp/x",
        "--device",
        if cfg!(feature = "gpu") { "tpu" } else { "gpu" },
    ]);
    assert_eq!(code, Some(2));
    assert!(err.contains("device") || err.contains("GPU"), "{err}");
}
