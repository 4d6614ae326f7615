//! `reachbc dataset`: certified certificates over a problem's family,
//! sharded and resumable; `dataset merge` joins shards.

use super::args::{DatasetAction, DatasetArgs, DatasetCmd, RegionArg};
use super::common::{load, pick_problem, progress};
use super::{CliError, Outcome};
use reachbc::learn::{dataset, metann};
use reachbc::synth;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// `reachbc dataset` and `reachbc dataset merge`.
pub fn run(cmd: &DatasetCmd) -> Result<Outcome, CliError> {
    if let Some(DatasetAction::Merge { out, inputs, .. }) = &cmd.action {
        let paths: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
        let n = dataset::merge(&paths, out).map_err(CliError::from)?;
        let text = format!(
            "merged {} file(s) into {}: {n} record(s)\n",
            inputs.len(),
            out.display()
        );
        return Ok(Outcome::ok(
            text,
            json!({"ok": true, "out": out.display().to_string(), "records": n}),
        ));
    }
    let a = cmd
        .generate
        .as_ref()
        .ok_or_else(|| CliError::Input("give a spec, or `merge`".into()))?;
    generate(a)
}

/// Generates (or resumes) a dataset.
fn generate(a: &DatasetArgs) -> Result<Outcome, CliError> {
    let spec = load(&a.spec)?;
    let problem = pick_problem(&spec, a.problem.as_deref())?;
    let (k, m) = (a.shard.index, a.shard.count);
    let options = dataset::DatasetOptions {
        count: a.count as usize,
        shard: (k, m),
        seed: a.seed,
        timeout: a.timeout,
        augment: a.augment,
        sigma: a.sigma,
        mode: a.mode.map_or(problem.mode, Into::into),
        bloats: synth::bloats_of(problem),
        samples: problem.simulation.samples.unwrap_or(32),
        interior: synth::Interior {
            all: a.interior,
            flow: a.interior_flow,
            min_flow_margin: a.min_flow_margin,
        },
        seed_weight: a.seed_weight,
        random: a.random,
        region: match a.region {
            RegionArg::Simulated => None,
            RegionArg::Declared => Some(super::synth::declared_region(&spec, problem)?),
        },
    };
    let bar = progress(
        0,
        "{bar:40} {pos}/{len} certificates  {per_sec}  ETA {eta}",
        a.json,
    );
    let net = match &a.seed_model {
        Some(m) => Some(metann::MetaNet::load(m, &spec, problem).map_err(CliError::from)?),
        None => None,
    };
    let predict = |point: &dataset::SweepPoint| -> Option<Vec<f64>> {
        let net = net.as_ref()?;
        let f = metann::features(&point.initial, &point.inputs, &net.meta.features);
        Some(net.predict(&f)).filter(|a| a.iter().all(|v| v.is_finite()))
    };
    let seeder: Option<dataset::Seeder<'_>> = net.as_ref().map(|_| &predict as dataset::Seeder<'_>);
    let summary = dataset::generate_seeded(
        &spec,
        problem,
        &options,
        &a.out,
        seeder,
        &mut |done, total| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        },
    )
    .map_err(CliError::from)?;
    bar.finish_and_clear();
    let text = format!(
        "{}: shard {k}/{m}, {} point(s) ({} resumed): {} certified, {} not certified, {} augmented, in {:.1} s\n",
        a.out.display(),
        summary.points,
        summary.resumed,
        summary.certified,
        summary.failed,
        summary.augmented,
        summary.seconds
    );
    let mut v = serde_json::to_value(&summary).unwrap_or(Value::Null);
    v["ok"] = json!(true);
    v["out"] = json!(a.out.display().to_string());
    Ok(Outcome::ok(text, v))
}
