//! `reachbc lie`: the Lie derivative of a problem's template or of one of
//! its certificates.

use super::args::ProblemArgs;
use super::common::{load, pick_problem};
use super::{CliError, Outcome};
use reachbc::model::BarrierModel;
use serde_json::json;

/// `reachbc lie`.
pub fn run(target: &ProblemArgs, certificate: Option<&str>) -> Result<Outcome, CliError> {
    let spec = load(&target.spec)?;
    let p = pick_problem(&spec, target.problem.as_deref())?;
    let model = BarrierModel::build(&spec, p);
    let (label, b, l) = match certificate {
        None => (
            "template".to_string(),
            model.barrier_template(),
            model.lie_template(),
        ),
        Some(c) => {
            let cert = p.certificates.iter().find(|x| x.name == c).ok_or_else(|| {
                let known: Vec<&str> = p.certificates.iter().map(|x| x.name.as_str()).collect();
                CliError::Input(format!(
                    "problem `{}` has no certificate `{c}` (certificates: {})",
                    p.name,
                    known.join(", ")
                ))
            })?;
            (
                format!("certificate `{c}`"),
                model.barrier(&cert.coefficients),
                model.lie(&cert.coefficients),
            )
        }
    };
    let mut text = format!("problem `{}`, {label}\nB = {b}\ndB/dt = {l}\n", p.name);
    if certificate.is_none() {
        text.push_str("basis Lie derivatives:\n");
        for (i, (m, lm)) in model.basis.iter().zip(&model.lie_basis).enumerate() {
            text.push_str(&format!("  [{i}] d({m})/dt = {lm}\n"));
        }
    }
    let value = json!({
        "ok": true,
        "problem": p.name,
        "certificate": certificate,
        "states": spec.states,
        "barrier": b.to_string(),
        "lie": l.to_string(),
        "basis": model.basis.iter().map(|m| m.to_string()).collect::<Vec<_>>(),
        "lie_basis": model.lie_basis.iter().map(|m| m.to_string()).collect::<Vec<_>>(),
    });
    Ok(Outcome::ok(text, value))
}
