//! The certificate object shared by `synth --json`, `verify --certificate`
//! and dataset records: coefficients plus the instance they were proved on
//! (initial box, held inputs, working region, mode).

use crate::ir::{Mode, Problem, Shape, Spec};
use crate::symbolic::rational::{Rational, rational_from_f64};
use crate::verify::with_set;
use serde_json::Value;

/// A number from JSON: a number is the exact rational of the double it
/// denotes; a string is parsed exactly in the spec grammar (`"1/3"`, `"0.2"`).
pub fn exact_number(v: &Value, what: &str) -> Result<Rational, String> {
    match v {
        Value::Number(n) => n
            .as_f64()
            .and_then(rational_from_f64)
            .ok_or_else(|| format!("{what}: `{n}` is not a finite number")),
        Value::String(s) => crate::front::expr::parse_free(s)
            .ok()
            .and_then(|e| e.as_const().cloned())
            .ok_or_else(|| format!("{what}: `{s}` is not an exact number")),
        other => Err(format!("{what}: expected a number, found {other}")),
    }
}

/// Parses a mode name.
pub fn parse_mode(m: &str) -> Result<Mode, String> {
    match m {
        "closed" => Ok(Mode::Closed),
        "working-region" => Ok(Mode::WorkingRegion),
        other => Err(format!(
            "unknown mode `{other}` (expected closed or working-region)"
        )),
    }
}

/// Applies a certificate object to a spec and problem: returns the spec and
/// problem with its initial box, inputs, working region and mode, and the
/// exact coefficients. `what` names the source in messages.
pub fn from_json(
    spec: &Spec,
    problem: &Problem,
    v: &Value,
    what: &str,
) -> Result<(Spec, Problem, Vec<Rational>), String> {
    if let Some(states) = v.get("states") {
        let names: Option<Vec<&str>> = states
            .as_array()
            .map(|a| a.iter().filter_map(Value::as_str).collect());
        let expected: Vec<&str> = spec.states.iter().map(String::as_str).collect();
        if names.as_deref() != Some(&expected[..]) {
            return Err(format!(
                "{what}: `states` {states} do not match the spec's states {:?}",
                spec.states
            ));
        }
    }
    let coeffs = v
        .get("coefficients")
        .or_else(|| v.get("certificate").and_then(|c| c.get("coefficients")))
        .and_then(Value::as_array)
        .ok_or_else(|| format!("{what}: no `coefficients` list (or `certificate.coefficients`)"))?;
    let basis = spec.templates[problem.template].basis.len();
    if coeffs.len() != basis {
        return Err(format!(
            "{what}: {} coefficients, but the template has {basis}",
            coeffs.len()
        ));
    }
    let coefficients = coeffs
        .iter()
        .map(|c| exact_number(c, what))
        .collect::<Result<Vec<_>, _>>()?;
    let mut spec = spec.clone();
    let mut problem = problem.clone();
    if let Some(init) = v.get("initial") {
        let obj = init
            .as_object()
            .ok_or_else(|| format!("{what}: `initial` must map states to [lo, hi]"))?;
        let mut bounds = Vec::new();
        for (name, iv) in obj {
            let i = spec
                .states
                .iter()
                .position(|s| s == name)
                .ok_or_else(|| format!("{what}: unknown state `{name}` in `initial`"))?;
            let pair = iv
                .as_array()
                .filter(|a| a.len() == 2)
                .ok_or_else(|| format!("{what}: `initial.{name}` must be [lo, hi]"))?;
            let (lo, hi) = (exact_number(&pair[0], what)?, exact_number(&pair[1], what)?);
            if lo > hi {
                return Err(format!("{what}: empty interval for `{name}`"));
            }
            bounds.push((i, lo, hi));
        }
        let (s2, idx) = with_set(&spec, "certificate_initial", Shape::Box(bounds));
        spec = s2;
        problem.initial = idx;
    }
    if let Some(inputs) = v.get("inputs").and_then(Value::as_object) {
        for (name, value) in inputs {
            let i = spec
                .inputs
                .iter()
                .position(|s| s == name)
                .ok_or_else(|| format!("{what}: unknown input `{name}`"))?;
            problem.input_values[i] = Some(exact_number(value, what)?);
        }
    }
    if let Some(region) = v.get("region") {
        let rows = region
            .as_array()
            .ok_or_else(|| format!("{what}: `region` must be a list of {{normal, bound}}"))?;
        let mut parts = Vec::new();
        for r in rows {
            let normal = r
                .get("normal")
                .and_then(Value::as_array)
                .filter(|n| n.len() == spec.states.len());
            let normal = normal.ok_or_else(|| {
                format!("{what}: each region row needs `normal` with one entry per state")
            })?;
            let normal: Vec<(usize, Rational)> = normal
                .iter()
                .enumerate()
                .map(|(i, c)| exact_number(c, what).map(|q| (i, q)))
                .collect::<Result<_, _>>()?;
            let bound = exact_number(r.get("bound").unwrap_or(&Value::Null), what)?;
            let (s2, idx) = with_set(
                &spec,
                "certificate_region_row",
                Shape::Halfspace { normal, bound },
            );
            spec = s2;
            parts.push(idx);
        }
        if parts.is_empty() {
            return Err(format!("{what}: `region` is empty"));
        }
        let (s2, idx) = with_set(&spec, "certificate_region", Shape::Intersection(parts));
        spec = s2;
        problem.working_region = Some(idx);
    }
    if let Some(m) = v.get("mode").and_then(Value::as_str) {
        problem.mode = parse_mode(m).map_err(|e| format!("{what}: {e}"))?;
    }
    Ok((spec, problem, coefficients))
}
