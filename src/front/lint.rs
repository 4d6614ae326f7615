//! Warnings about a checked spec: usable, but probably not what was meant.
//!
//! Errors stop at the reader ([`super::reader`]); these do not. Each is
//! located at the problem it concerns.

use super::diagnostics::Diagnostic;
use crate::ir::{Problem, Shape, Spec};
use crate::symbolic::rational::{self, Rational};

/// The warnings about `spec` (read from `file`), in problem order.
pub fn warnings(spec: &Spec, file: &str) -> Vec<Diagnostic> {
    spec.problems
        .iter()
        .flat_map(|p| problem_warnings(spec, p, file))
        .collect()
}

/// The warnings about the problem `p` of `spec` (read from `file`).
pub fn problem_warnings(spec: &Spec, p: &Problem, file: &str) -> Vec<Diagnostic> {
    let Some(message) = initial_outside_domain(spec, p.initial, p.domain) else {
        return Vec::new();
    };
    vec![
        Diagnostic::warning(file, p.span, format!("problem `{}`: {message}", p.name)).with_help(
            "simulations stop at the domain's boundary, so those from outside it end at once (the proof still covers every state of X0); shrink X0 or widen the domain",
        ),
    ]
}

/// Where the initial set reaches past a box domain, for an initial set
/// that attains its bounding box's bounds (a box, a ball, an ellipsoid):
/// it then has states outside the domain. `None` where it lies inside, or
/// where that is not decided this way (other shapes, a domain that is not
/// a box).
fn initial_outside_domain(spec: &Spec, initial: usize, domain: usize) -> Option<String> {
    let Shape::Box(domain_bounds) = &spec.sets[domain].shape else {
        return None;
    };
    let attained = attained_bounds(&spec.sets[initial].shape)?;
    let show = |v: &Rational| format!("{}", rational::to_f64(v));
    for (i, lo, hi) in domain_bounds {
        let Some((l, h)) = attained
            .iter()
            .find(|(j, ..)| j == i)
            .map(|(_, l, h)| (l, h))
        else {
            continue;
        };
        let name = &spec.states[*i];
        let past = if l < lo {
            Some(l)
        } else if h > hi {
            Some(h)
        } else {
            None
        };
        if let Some(v) = past {
            return Some(format!(
                "the initial set `{}` reaches {name} = {}, outside the domain `{}` ({name} in [{}, {}])",
                spec.sets[initial].name,
                show(v),
                spec.sets[domain].name,
                show(lo),
                show(hi),
            ));
        }
    }
    None
}

/// Per state, the bounds a set attains (its least and largest value in that
/// state), for the shapes whose bounding box is tight.
fn attained_bounds(shape: &Shape) -> Option<Vec<(usize, Rational, Rational)>> {
    match shape {
        Shape::Box(bounds) => Some(bounds.clone()),
        Shape::Ball { center, radius } => Some(
            center
                .iter()
                .map(|(i, c)| (*i, c - radius, c + radius))
                .collect(),
        ),
        Shape::Ellipsoid { center, radii } => Some(
            center
                .iter()
                .zip(radii)
                .map(|((i, c), r)| (*i, c - r, c + r))
                .collect(),
        ),
        _ => None,
    }
}
