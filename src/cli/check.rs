//! `reachbc check`: parse and check a spec, and say what it declares.

use super::common::{load_with_source, rendered_warnings};
use super::{CliError, Outcome};
use reachbc::ir::Spec;
use reachbc::symbolic::rational;
use serde_json::{Value, json};
use std::path::Path;

/// What the spec declares, for `--json`.
fn summary(spec: &Spec) -> Value {
    json!({
        "name": spec.name,
        "states": spec.states,
        "inputs": spec.inputs,
        "parameters": spec.parameters.iter().map(|(n, v)| json!({"name": n, "value": v.to_string(), "approx": rational::to_f64(v)})).collect::<Vec<_>>(),
        "controllers": spec.controllers.iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
        "sets": spec.sets.iter().map(|s| s.name.clone()).collect::<Vec<_>>(),
        "templates": spec.templates.iter().map(|t| json!({
            "name": t.name,
            "states": t.vars(&spec.states),
            "degree": t.degree,
            "basis": t.basis_names(&spec.states),
        })).collect::<Vec<_>>(),
        "problems": spec.problems.iter().map(|p| json!({
            "name": p.name,
            "mode": p.mode,
            "template": spec.templates[p.template].name,
            "certificates": p.certificates.iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}
/// `reachbc check`.
pub fn run(path: &Path) -> Result<Outcome, CliError> {
    let (spec, source) = load_with_source(path)?;
    let (warnings, warning_text) = rendered_warnings(&spec, path, &source);
    let mut text = format!(
        "{}: ok: system `{}` with {} state(s), {} input(s), {} set(s), {} template(s), {} problem(s)\n",
        path.display(),
        spec.name,
        spec.states.len(),
        spec.inputs.len(),
        spec.sets.len(),
        spec.templates.len(),
        spec.problems.len()
    );
    for p in &spec.problems {
        let t = &spec.templates[p.template];
        text.push_str(&format!(
            "  problem `{}`: {} mode, template `{}` ({} coefficients), {} certificate(s)\n",
            p.name,
            p.mode.as_str(),
            t.name,
            t.basis.len(),
            p.certificates.len()
        ));
    }
    for p in &spec.plans {
        text.push_str(&format!(
            "  plan `{}`: problem `{}`, base controller `{}`, {} safe controller(s), horizon {} in steps of {}\n",
            p.name,
            spec.problems[p.problem].name,
            spec.controllers[p.base].name,
            p.safe.len(),
            p.horizon,
            p.step
        ));
    }
    text.push_str(&warning_text);
    Ok(Outcome::ok(
        text,
        json!({"ok": true, "diagnostics": warnings, "spec": summary(&spec)}),
    ))
}
