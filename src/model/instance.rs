//! An instance of a problem: its exact initial box and the values of the
//! held inputs it leaves open, resolved against the spec (what `--initial`
//! and `--input` name on the command line, or a sweep point).

use super::closed_loop;
use crate::ir::{Problem, Shape, Spec};
use crate::symbolic::rational::Rational;

/// Exact bounds per state, in state order.
pub type ExactBox = Vec<(Rational, Rational)>;

/// The problem's initial box, exactly as the spec states it. The initial
/// set must be a box that bounds every state.
pub fn initial_box(spec: &Spec, problem: &Problem) -> Result<ExactBox, String> {
    let set = &spec.sets[problem.initial];
    let Shape::Box(bounds) = &set.shape else {
        return Err(format!(
            "the initial set `{}` must be a box to be simulated",
            set.name
        ));
    };
    let mut out = vec![None; spec.states.len()];
    for (i, lo, hi) in bounds {
        out[*i] = Some((lo.clone(), hi.clone()));
    }
    out.into_iter()
        .enumerate()
        .map(|(i, b)| {
            b.ok_or_else(|| {
                format!(
                    "the initial box `{}` does not bound state `{}`",
                    set.name, spec.states[i]
                )
            })
        })
        .collect()
}

/// The problem's initial box with the bounds of some states replaced:
/// `(state index, lo, hi)`, each with `lo <= hi`.
pub fn initial_with(
    spec: &Spec,
    problem: &Problem,
    overrides: &[(usize, Rational, Rational)],
) -> Result<ExactBox, String> {
    let mut exact = initial_box(spec, problem)?;
    for (i, lo, hi) in overrides {
        if lo > hi {
            return Err(format!(
                "--initial: empty interval for `{}`",
                spec.states[*i]
            ));
        }
        exact[*i] = (lo.clone(), hi.clone());
    }
    Ok(exact)
}

/// Names of the held inputs that the problem leaves without a value (they
/// stay symbolic in its model), in input order.
pub fn open_inputs(spec: &Spec, problem: &Problem) -> Vec<String> {
    closed_loop(spec, problem)
        .1
        .into_iter()
        .map(|s| s.name)
        .collect()
}

/// Checks that `given` assigns every open held input (see [`open_inputs`])
/// and returns it.
pub fn require_inputs(
    spec: &Spec,
    problem: &Problem,
    given: Vec<(String, Rational)>,
) -> Result<Vec<(String, Rational)>, String> {
    let open = open_inputs(spec, problem);
    let missing: Vec<&str> = open
        .iter()
        .filter(|n| !given.iter().any(|(m, _)| m == *n))
        .map(String::as_str)
        .collect();
    if let Some(first) = missing.first() {
        return Err(format!(
            "problem `{}` holds input(s) {} without values: give them with --input (e.g. --input {first}=1)",
            problem.name,
            missing.join(", "),
        ));
    }
    Ok(given)
}
