//! `reachbc evaluate`: a MetaNN's first-shot validity, validity after
//! repair and times on fresh random instances.

use super::args::EvaluateArgs;
use super::common::{load, pick_problem};
use super::{CliError, Outcome};
use reachbc::learn::metann;
use serde_json::{Value, json};

/// `reachbc evaluate`.
pub fn run(a: &EvaluateArgs) -> Result<Outcome, CliError> {
    let spec = load(&a.target.spec)?;
    let problem = pick_problem(&spec, a.target.problem.as_deref())?;
    let net = metann::MetaNet::load(&a.model, &spec, problem).map_err(CliError::from)?;
    let options =
        metann::CertifyOptions::for_problem(problem, a.timeout).map_err(CliError::from)?;
    let e = metann::evaluate(&net, &spec, problem, a.tests as usize, a.seed, &options)
        .map_err(CliError::from)?;
    let text = format!(
        "{} fresh instances of `{}`: first-shot valid {:.1}%, without search {:.1}%, valid after repair {:.1}%, predict+verify median {:.2} ms, p99 {:.2} ms (median with simulation {:.2} ms; longest instance {:.2} ms)\n",
        e.tests,
        problem.name,
        100.0 * e.first_shot_valid,
        100.0 * e.valid_without_search,
        100.0 * e.valid_after_repair,
        e.median_ms,
        e.p99_ms,
        e.median_with_simulation_ms,
        e.max_instance_ms
    );
    let mut text = text;
    for (why, count) in &e.first_shot_failures {
        text.push_str(&format!("  predictions not proved: {count} x {why}\n"));
    }
    let mut v = serde_json::to_value(&e).unwrap_or(Value::Null);
    v["ok"] = json!(true);
    Ok(Outcome::ok(text, v))
}
