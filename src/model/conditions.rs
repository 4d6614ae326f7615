//! The certificate conditions of a problem, each as the formula whose
//! unsatisfiability proves it (the negation of the condition).

use super::BarrierModel;
use super::formula::{self, Formula, Rel};
use crate::ir::{GuardRel, Mode, Problem, Spec};
use crate::symbolic::expr::{self as sx, Expr};

/// Which condition a query states.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ConditionKind {
    /// X0 ⊆ Xb: Theorem 2 assumes it, so it is checked like the others.
    Contained,
    /// `B(x) <= 0` for all `x` in X0.
    Init,
    /// `B(x) > 0` for all `x` in Xu ∩ Xb.
    Unsafe,
    /// `B(x) > 0` on the boundary of Xb (closed mode only).
    Boundary,
    /// `∇B·f < 0` wherever `B(x) = 0` in Xb.
    Flow,
    /// The vector field is defined on all of Xb: every denominator is
    /// non-zero, every `log` argument positive, ... (only for fields with
    /// such operations). Without it the other conditions speak of a field
    /// that does not exist somewhere.
    Defined,
}

impl ConditionKind {
    /// File and report name.
    pub fn name(self) -> &'static str {
        match self {
            ConditionKind::Contained => "contained",
            ConditionKind::Init => "init",
            ConditionKind::Unsafe => "unsafe",
            ConditionKind::Boundary => "boundary",
            ConditionKind::Flow => "flow",
            ConditionKind::Defined => "defined",
        }
    }

    /// The condition in words (what unsat proves).
    pub fn statement(self) -> &'static str {
        match self {
            ConditionKind::Contained => "the initial set X0 lies inside the working region Xb",
            ConditionKind::Init => "B(x) <= 0 for every x in the initial set X0",
            ConditionKind::Unsafe => {
                "B(x) > 0 for every x in the unsafe set Xu within the working region Xb"
            }
            ConditionKind::Boundary => {
                "B(x) > 0 for every x on the boundary of the working region Xb"
            }
            ConditionKind::Flow => "dB/dt = grad B . f < 0 for every x in Xb with B(x) = 0",
            ConditionKind::Defined => {
                "the vector field is defined at every x in Xb (no division by zero, log of a non-positive number, ...)"
            }
        }
    }
}

/// One condition's query: satisfying assignments are counterexamples.
#[derive(Clone, Debug)]
pub struct Condition {
    /// Which condition.
    pub kind: ConditionKind,
    /// The negated condition (plus input-range bounds), to be refuted.
    pub query: Formula,
    /// Sets whose bounding boxes, intersected, contain every solution of
    /// the query (to start a search).
    pub within: Vec<usize>,
}

/// The conditions of `problem` for barrier `b` with Lie derivative `lie`
/// (either the template with symbolic coefficients or a concrete certificate).
pub fn conditions(
    spec: &Spec,
    problem: &Problem,
    model: &BarrierModel,
    b: &Expr,
    lie: &Expr,
) -> Vec<Condition> {
    // Long by design: one block per condition of the mode (init, unsafe, flow, boundary,
    // contained) over the problem's sets.
    let region = problem.region();
    let zero = sx::int(0);
    // Symbolic inputs range over their family interval: unsat then proves
    // the condition for every held value in the interval.
    let input_bounds: Vec<Formula> = model
        .symbolic_inputs
        .iter()
        .filter_map(|s| s.range.as_ref().map(|r| (s, r)))
        .flat_map(|(s, (lo, hi))| {
            [
                Formula::atom(sx::constant(lo.clone()), Rel::Le, sx::var(&s.name)),
                Formula::atom(sx::var(&s.name), Rel::Le, sx::constant(hi.clone())),
            ]
        })
        .collect();
    // A time-augmented problem ranges over 0 <= t <= T in every condition.
    let input_bounds: Vec<Formula> = match &problem.time {
        Some(axis) => {
            let t = sx::var(&spec.states[axis.state]);
            let mut all = input_bounds;
            all.push(Formula::atom(zero.clone(), Rel::Le, t.clone()));
            all.push(Formula::atom(
                t,
                Rel::Le,
                sx::constant(axis.horizon.clone()),
            ));
            all
        }
        None => input_bounds,
    };
    let with_bounds = |mut parts: Vec<Formula>| {
        let mut all = input_bounds.clone();
        all.append(&mut parts);
        Formula::and(all)
    };
    let mut out = vec![
        Condition {
            kind: ConditionKind::Contained,
            query: with_bounds(vec![
                formula::membership(spec, problem.initial),
                Formula::Not(Box::new(formula::membership(spec, region))),
            ]),
            within: vec![problem.initial],
        },
        Condition {
            kind: ConditionKind::Init,
            query: with_bounds(vec![
                formula::membership(spec, problem.initial),
                Formula::atom(b.clone(), Rel::Gt, zero.clone()),
            ]),
            within: vec![problem.initial],
        },
    ];
    if let Some(u) = problem.unsafe_set {
        out.push(Condition {
            kind: ConditionKind::Unsafe,
            query: with_bounds(vec![
                formula::membership(spec, u),
                formula::membership(spec, region),
                Formula::atom(b.clone(), Rel::Le, zero.clone()),
            ]),
            within: vec![u, region],
        });
    }
    if problem.mode == Mode::Closed {
        let faces = formula::boundary(spec, region)
            .expect("spec reader admits closed mode only on convex regions");
        out.push(Condition {
            kind: ConditionKind::Boundary,
            query: with_bounds(vec![
                formula::membership(spec, region),
                faces,
                Formula::atom(b.clone(), Rel::Le, zero.clone()),
            ]),
            within: vec![region],
        });
    }
    if !model.guards.is_empty() {
        let undefined: Vec<Formula> = model
            .guards
            .iter()
            .map(|g| {
                let rel = match g.rel {
                    GuardRel::NonZero => Rel::Eq,
                    GuardRel::Positive => Rel::Le,
                    GuardRel::NonNegative => Rel::Lt,
                };
                Formula::atom(g.expr.clone(), rel, zero.clone())
            })
            .collect();
        out.push(Condition {
            kind: ConditionKind::Defined,
            query: with_bounds(vec![
                formula::membership(spec, region),
                Formula::or(undefined),
            ]),
            within: vec![region],
        });
    }
    out.push(Condition {
        kind: ConditionKind::Flow,
        query: with_bounds(vec![
            formula::membership(spec, region),
            Formula::atom(b.clone(), Rel::Eq, zero.clone()),
            Formula::atom(lie.clone(), Rel::Ge, zero),
        ]),
        within: vec![region],
    });
    out
}
