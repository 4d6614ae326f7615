//! Sound certificate verification (the paper's "Verifier").
//!
//! Each condition's negation is refuted by Z3 in process (polynomial
//! conditions), by a sum-of-squares identity found by an SDP solver and
//! checked in exact rational arithmetic ([`putinar`], polynomial
//! conditions) or by our interval branch-and-prune prover (any condition,
//! transcendental ones included). A certificate is `valid` only when every
//! condition, including `contained` (X0 ⊆ Xb, assumed by Theorem 2), is
//! proved. A condition is `invalid` only with a counterexample that was
//! re-checked (exactly for Z3 models, in interval arithmetic otherwise).
//! Anything else, including timeouts, is `unknown`.

pub mod certificate;
mod level_set;
pub mod prover;
#[cfg(feature = "sos")]
pub mod putinar;
pub mod relax;
#[cfg(feature = "sos")]
pub mod sdp;
pub mod smt;
mod sublevel;
mod watchdog;

use crate::exec::interval::Interval;
use crate::ir::{Problem, Shape, Spec};
use crate::model::BarrierModel;
use crate::model::conditions::{self, Condition};
use crate::model::formula::{self, Formula};
use crate::symbolic::expr::Expr;
use crate::symbolic::rational::Rational;
use prover::{BoxQuery, Budget, Outcome, Witness};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashMap;
use std::time::{Duration, Instant};

/// Which prover decides the conditions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolverChoice {
    /// The interval prover first (the faster on the bundled problems, see
    /// `reachbc bench verify`); for polynomial
    /// conditions it gets a quarter of the time limit (2 s at most), and whatever it leaves
    /// undecided goes to the Putinar prover (half of the time left, where
    /// the `sos` feature is built), then to Z3, which is complete for
    /// polynomial arithmetic.
    Auto,
    /// Z3 only (transcendental conditions are `unknown`).
    Z3,
    /// The interval prover only.
    Interval,
    /// The Putinar prover only ([`putinar`]: an SOS identity checked
    /// exactly; polynomial conditions, and never a counterexample).
    Sos,
    /// Z3 only; transcendental conditions through a sound polynomial
    /// relaxation (see [`relax`]), which can prove but never refute them.
    Relaxation,
}

/// The most the interval prover gets under [`SolverChoice::Auto`] before
/// the Putinar prover and Z3 are tried on a polynomial condition.
const QUICK_INTERVAL_LIMIT: Duration = Duration::from_secs(2);

/// The least time worth giving the Putinar prover: converting a
/// condition to exact polynomials alone takes longer on large templates.
const MIN_PUTINAR_TIME: Duration = Duration::from_millis(50);

/// Verification settings.
#[derive(Clone, Debug)]
pub struct Options {
    /// Prover choice.
    pub solver: SolverChoice,
    /// Time limit per condition.
    pub timeout: Duration,
    /// Interval prover resolution (fraction of the search box per side).
    pub delta: f64,
    /// Interval prover box budget per disjunct.
    pub max_boxes: usize,
    /// Decide `contained` and `init` (cheap) first and stop if one is not
    /// proved; the others are then reported `unknown` (skipped). For
    /// callers that only need a yes, such as checking a prediction.
    pub early_exit: bool,
    /// An overall deadline: no condition runs past it, whatever
    /// `timeout` leaves (the CLI's `--timeout` bounds the whole command).
    pub deadline: Option<Instant>,
    /// Under [`SolverChoice::Auto`], give the interval prover only a short
    /// first pass on polynomial conditions (a twentieth of the limit, at
    /// most 100 ms) and the Putinar prover three quarters of the rest: for
    /// candidates that come from an SOS program, which usually have the
    /// identity it looks for, while the interval prover branches for long
    /// on them in 3-D and up.
    pub sos_first: bool,
    /// Prepared atoms to share with other verifications (an online loop
    /// whose unsafe set repeats at every step); `None`: one cache for
    /// this verification alone.
    pub atoms: Option<std::sync::Arc<prover::AtomCache>>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            solver: SolverChoice::Auto,
            timeout: Duration::from_secs(2),
            delta: 1e-6,
            max_boxes: 2_000_000,
            early_exit: false,
            deadline: None,
            sos_first: false,
            atoms: None,
        }
    }
}

/// A verdict.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    /// Proved.
    Valid,
    /// Disproved by a re-checked counterexample.
    Invalid,
    /// Neither (timeout, unsupported, undecided δ-box).
    Unknown,
}

/// A counterexample as reported.
#[derive(Clone, Debug, Serialize)]
pub struct CounterexampleReport {
    /// Variable values (states, then symbolic inputs), as a JSON object.
    #[serde(serialize_with = "ordered_map")]
    pub point: Vec<(String, f64)>,
    /// `B` and `dB/dt` at the point (in `f64`, for information).
    pub barrier: f64,
    /// `dB/dt` at the point.
    pub lie: f64,
    /// How it was confirmed.
    pub witness: String,
}

fn ordered_map<S: serde::Serializer>(v: &[(String, f64)], s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut m = s.serialize_map(Some(v.len()))?;
    for (k, x) in v {
        m.serialize_entry(k, x)?;
    }
    m.end()
}

/// One condition's result.
#[derive(Clone, Debug, Serialize)]
pub struct ConditionReport {
    /// `contained`, `init`, `unsafe`, `boundary` or `flow`.
    pub name: &'static str,
    /// Verdict.
    pub verdict: Verdict,
    /// A re-checked counterexample when invalid.
    pub counterexample: Option<CounterexampleReport>,
    /// Wall time.
    pub seconds: f64,
    /// Which prover gave the verdict.
    pub solver: &'static str,
    /// Why it is unknown, if it is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detail: Option<String>,
}

/// The whole result.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// `valid` only when every condition is valid.
    pub verdict: Verdict,
    /// Per condition.
    pub conditions: Vec<ConditionReport>,
    /// Wall time.
    pub seconds: f64,
}

/// The variables of a problem's queries: states, then symbolic inputs.
fn variables(model: &BarrierModel) -> Vec<String> {
    let mut v = model.states.clone();
    v.extend(model.symbolic_inputs.iter().map(|s| s.name.clone()));
    v
}

/// Verifies `coefficients` for `problem` (conditions as the problem's mode
/// says). The certificate is exact: coefficients are rationals.
pub fn verify(
    spec: &Spec,
    problem: &Problem,
    coefficients: &[Rational],
    options: &Options,
) -> Report {
    verify_with(
        spec,
        problem,
        &BarrierModel::build(spec, problem),
        coefficients,
        options,
    )
}

/// [`verify`] with the model already built: `model` must be
/// `BarrierModel::build` of a problem with the same dynamics, controllers,
/// inputs and template as `problem` (the sets may differ: the model does
/// not read them). Online loops build it once for many certificates.
pub fn verify_with(
    spec: &Spec,
    problem: &Problem,
    model: &BarrierModel,
    coefficients: &[Rational],
    options: &Options,
) -> Report {
    verify_conditions(spec, problem, model, coefficients, options, false)
}

/// The conditions of [`verify_with`] that name X0 alone, `contained` and
/// `init`, both deciding the verdict: whether X0 lies in Xb with `B <= 0`
/// on it. For a set that trajectories are shown to reach later (a
/// settling enclosure's end box), where the certificate's other
/// conditions were proved already.
pub fn verify_entry(
    spec: &Spec,
    problem: &Problem,
    model: &BarrierModel,
    coefficients: &[Rational],
    options: &Options,
) -> Report {
    verify_conditions(spec, problem, model, coefficients, options, true)
}

/// [`verify_with`], or with `entry` [`verify_entry`].
fn verify_conditions(
    spec: &Spec,
    problem: &Problem,
    model: &BarrierModel,
    coefficients: &[Rational],
    options: &Options,
    entry: bool,
) -> Report {
    let start = Instant::now();
    assert!(
        model.states == spec.states && model.coefficient_count() == coefficients.len(),
        "verify_with: the model is not this problem's"
    );
    let b = model.barrier(coefficients);
    // A field with functions or quotients is decided by the interval
    // prover, on the factored form (far fewer operations: expanding
    // distributes each function over every monomial); a polynomial one in
    // the expanded form the exact provers read.
    let lie = if model.is_polynomial() {
        model.lie(coefficients)
    } else {
        model.lie_factored(&b)
    };
    let is_entry = |k: conditions::ConditionKind| {
        matches!(
            k,
            conditions::ConditionKind::Contained | conditions::ConditionKind::Init
        )
    };
    let mut conds = conditions::conditions(spec, problem, model, &b, &lie);
    if entry {
        conds.retain(|c| is_entry(c.kind));
    }
    let vars = variables(model);
    let cache = options.atoms.clone().unwrap_or_default();
    let decide = |c: &Condition| {
        if c.kind == conditions::ConditionKind::Contained
            && let Some(r) = linear_containment(spec, problem, &vars, &b, &lie)
        {
            return r;
        }
        decide_condition(spec, model, c, &vars, &b, &lie, options, &cache)
    };
    let cheap = |c: &Condition| is_entry(c.kind);
    // X0 ⊆ Xb is decided and reported either way, but decides the verdict
    // only where the problem's statement needs it.
    let counts = |r: &ConditionReport| {
        entry
            || problem.requires_containment()
            || r.name != conditions::ConditionKind::Contained.name()
    };
    let results: Vec<ConditionReport> = if options.early_exit {
        // The cheap ones side by side (X0 ⊆ Xb is linear, the initial
        // condition prepares the barrier's atom that the others reuse).
        let cheap_ones: Vec<&Condition> = conds.iter().filter(|c| cheap(c)).collect();
        let first: Vec<ConditionReport> = cheap_ones.par_iter().map(|c| decide(c)).collect();
        let failed = first
            .iter()
            .any(|r| counts(r) && r.verdict != Verdict::Valid);
        let rest: Vec<ConditionReport> = if failed {
            conds
                .iter()
                .filter(|c| !cheap(c))
                .map(|c| ConditionReport {
                    name: c.kind.name(),
                    verdict: Verdict::Unknown,
                    counterexample: None,
                    seconds: 0.0,
                    solver: "none",
                    detail: Some("skipped: an earlier condition was not proved".into()),
                })
                .collect()
        } else {
            let rest: Vec<&Condition> = conds.iter().filter(|c| !cheap(c)).collect();
            rest.par_iter().map(|c| decide(c)).collect()
        };
        first.into_iter().chain(rest).collect()
    } else {
        conds.par_iter().map(decide).collect()
    };
    let counted = || results.iter().filter(|r| counts(r));
    let verdict = if counted().all(|r| r.verdict == Verdict::Valid) {
        Verdict::Valid
    } else if counted().any(|r| r.verdict == Verdict::Invalid) {
        Verdict::Invalid
    } else {
        Verdict::Unknown
    };
    Report {
        verdict,
        conditions: results,
        seconds: start.elapsed().as_secs_f64(),
    }
}

/// A linear constraint `normal · x <= bound` (normal as state, coefficient).
type LinearRow = (Vec<(usize, Rational)>, Rational);

/// The rows `normal · x <= bound` of a set that is an intersection of
/// linear constraints (box, octagon, halfspace), or `None`.
fn linear_rows(spec: &Spec, set: usize) -> Option<Vec<LinearRow>> {
    let one = || Rational::from_integer(1.into());
    Some(match &spec.sets[set].shape {
        Shape::Box(bounds) => bounds
            .iter()
            .flat_map(|(i, lo, hi)| [(vec![(*i, one())], hi.clone()), (vec![(*i, -one())], -lo)])
            .collect(),
        Shape::Octagon(rows) => rows
            .iter()
            .flat_map(|r| {
                let up: Vec<(usize, Rational)> = r
                    .terms
                    .iter()
                    .map(|(i, s)| (*i, Rational::from_integer((*s as i64).into())))
                    .collect();
                let down = up.iter().map(|(i, c)| (*i, -c)).collect();
                [(up, r.hi.clone()), (down, -&r.lo)]
            })
            .collect(),
        Shape::Halfspace { normal, bound } => vec![(normal.clone(), bound.clone())],
        Shape::Intersection(children) => {
            let mut all = Vec::new();
            for &c in children {
                all.extend(linear_rows(spec, c)?);
            }
            all
        }
        _ => return None,
    })
}

/// `contained` decided exactly when X0 is a box and Xb an intersection of
/// linear constraints: a linear form's maximum over a box is attained at a
/// vertex, `Σ max(c_i lo_i, c_i hi_i)`, computed in exact rationals. A
/// violated row gives that vertex as an exact counterexample. `None` when
/// the shapes do not fit (the general provers then decide it).
fn linear_containment(
    spec: &Spec,
    problem: &Problem,
    vars: &[String],
    b: &Expr,
    lie: &Expr,
) -> Option<ConditionReport> {
    let start = Instant::now();
    let Shape::Box(bounds) = &spec.sets[problem.initial].shape else {
        return None;
    };
    let rows = linear_rows(spec, problem.region())?;
    let side = |i: usize| {
        bounds
            .iter()
            .find(|(j, _, _)| *j == i)
            .map(|(_, lo, hi)| (lo, hi))
    };
    for (normal, bound) in &rows {
        let mut max = Rational::from_integer(0.into());
        let mut vertex: Vec<(usize, Rational)> = Vec::new();
        for (i, c) in normal {
            if c == &Rational::from_integer(0.into()) {
                continue;
            }
            let (lo, hi) = side(*i)?; // an unbounded state: not decidable here
            let v = if c > &Rational::from_integer(0.into()) {
                hi
            } else {
                lo
            };
            max += c * v;
            vertex.push((*i, v.clone()));
        }
        if &max > bound {
            let point: Vec<f64> = vars
                .iter()
                .enumerate()
                .map(|(k, _)| {
                    if let Some((_, v)) = vertex.iter().find(|(i, _)| *i == k) {
                        return crate::symbolic::rational::to_f64(v);
                    }
                    match side(k) {
                        Some((lo, hi)) => {
                            0.5 * (crate::symbolic::rational::to_f64(lo)
                                + crate::symbolic::rational::to_f64(hi))
                        }
                        None => 0.0,
                    }
                })
                .collect();
            let cx = report_point(
                vars,
                &point,
                b,
                lie,
                "a vertex of the box X0 violates a linear constraint of Xb (exact rational arithmetic)".into(),
            );
            return Some(ConditionReport {
                name: conditions::ConditionKind::Contained.name(),
                verdict: Verdict::Invalid,
                counterexample: Some(cx),
                seconds: start.elapsed().as_secs_f64(),
                solver: "exact",
                detail: None,
            });
        }
    }
    Some(ConditionReport {
        name: conditions::ConditionKind::Contained.name(),
        verdict: Verdict::Valid,
        counterexample: None,
        seconds: start.elapsed().as_secs_f64(),
        solver: "exact",
        detail: None,
    })
}

fn is_polynomial(f: &Formula) -> bool {
    let mut ok = true;
    f.for_each_expr(&mut |e| ok &= e.is_polynomial());
    ok
}

fn report_point(
    vars: &[String],
    p: &[f64],
    b: &Expr,
    lie: &Expr,
    witness: String,
) -> CounterexampleReport {
    let env: HashMap<&str, f64> = vars
        .iter()
        .map(String::as_str)
        .zip(p.iter().copied())
        .collect();
    let get = |n: &str| env.get(n).copied().unwrap_or(f64::NAN);
    CounterexampleReport {
        point: vars.iter().cloned().zip(p.iter().copied()).collect(),
        barrier: b.eval_f64(&get, &[]),
        lie: lie.eval_f64(&get, &[]),
        witness,
    }
}

#[allow(clippy::too_many_arguments)]
fn decide_condition(
    spec: &Spec,
    model: &BarrierModel,
    c: &Condition,
    vars: &[String],
    b: &Expr,
    lie: &Expr,
    options: &Options,
    cache: &prover::AtomCache,
) -> ConditionReport {
    // Long by design: the decision cascade (interval prover's first pass, Putinar
    // prover, Z3, relaxation, interval prover) in the order it is tried; each step
    // falls through to the next with the reasons gathered so far.
    let start = Instant::now();
    let deadline = options
        .deadline
        .map_or(start + options.timeout, |d| d.min(start + options.timeout));
    let polynomial = is_polynomial(&c.query);
    let done = |verdict, counterexample, solver, detail: Option<String>| ConditionReport {
        name: c.kind.name(),
        verdict,
        counterexample,
        seconds: start.elapsed().as_secs_f64(),
        solver,
        detail,
    };
    if start >= deadline {
        // Building a condition's tapes or terms takes tens of
        // milliseconds on large templates: none of it once time is up.
        return done(
            Verdict::Unknown,
            None,
            "none",
            Some("out of time before this condition was tried".into()),
        );
    }
    let mut z3_detail = None;
    let mut interval_detail = None;
    let mut sos_detail: Option<String> = None;
    let auto = options.solver == SolverChoice::Auto;
    // An ellipsoidal certificate's flow condition, from its linearisation
    // (milliseconds, whatever the dimension): where it does not apply or
    // is too loose, the others try (and their reasons are the ones said).
    if auto && c.kind == conditions::ConditionKind::Flow {
        let inputs: Vec<Interval> = model
            .symbolic_inputs
            .iter()
            .map(|s| prover::side(&s.range))
            .collect();
        if level_set::prove_flow(model, b, &inputs).is_ok() {
            return done(Verdict::Valid, None, "level-set", None);
        }
    }
    if auto && polynomial {
        // A quarter of the limit, at most 2 s: past that the interval
        // prover rarely settles a polynomial condition the others cannot.
        // An SOS candidate's conditions get a twentieth, at most 100 ms:
        // enough for the easy ones (a ball inside a 128-row octagon in
        // 8-D: 16 ms, against 270 ms for its 128 identities).
        let quick = if options.sos_first {
            (options.timeout / 20).min(QUICK_INTERVAL_LIMIT / 20)
        } else {
            (options.timeout / 4).min(QUICK_INTERVAL_LIMIT)
        };
        match interval_decide(spec, model, c, vars, options, start + quick, cache) {
            Outcome::Proved => return done(Verdict::Valid, None, "interval", None),
            Outcome::Counterexample(cx) => {
                return done(
                    Verdict::Invalid,
                    Some(interval_report(vars, &cx, b, lie)),
                    "interval",
                    None,
                );
            }
            Outcome::Unknown(why, _) => interval_detail = Some(why),
        }
    }
    if matches!(options.solver, SolverChoice::Auto | SolverChoice::Sos) && polynomial {
        // Half of what is left (three quarters for an SOS candidate), Z3
        // the rest.
        let now = Instant::now();
        let left = deadline.saturating_duration_since(now);
        let until = match options.solver {
            SolverChoice::Sos => deadline,
            _ if options.sos_first => now + left * 3 / 4,
            _ => now + left / 2,
        };
        if !time_for_putinar(until) {
            sos_detail = Some("sos: too little time left".into());
        } else {
            match putinar_decide(spec, model, c, vars, until) {
                Ok(()) => return done(Verdict::Valid, None, "sos", None),
                Err(why) => sos_detail = Some(format!("sos: {why}")),
            }
        }
    }
    if options.solver == SolverChoice::Sos {
        let detail = sos_detail.unwrap_or_else(|| {
            "not polynomial: the SOS prover cannot decide it (use --solver interval or auto)".into()
        });
        return done(Verdict::Unknown, None, "sos", Some(detail));
    }
    if polynomial && options.solver != SolverChoice::Interval {
        let left = deadline
            .saturating_duration_since(Instant::now())
            .max(Duration::from_millis(1));
        match smt::check(&c.query, vars, left) {
            Some(smt::SmtOutcome::Unsat) => return done(Verdict::Valid, None, "z3", None),
            Some(smt::SmtOutcome::Sat(values)) => {
                let exact: Option<HashMap<String, Rational>> = values
                    .iter()
                    .map(|(n, q, _)| q.clone().map(|q| (n.clone(), q)))
                    .collect();
                let approx: Vec<f64> = values.iter().map(|v| v.2).collect();
                match exact.map(|pt| smt::holds_exactly(&c.query, &pt)) {
                    Some(Some(true)) => {
                        let r = report_point(
                            vars,
                            &approx,
                            b,
                            lie,
                            "z3 model, re-checked in exact rational arithmetic".into(),
                        );
                        return done(Verdict::Invalid, Some(r), "z3", None);
                    }
                    _ => {
                        z3_detail = Some(
                            "z3 found a model that could not be re-checked exactly".to_string(),
                        )
                    }
                }
            }
            Some(smt::SmtOutcome::Unknown(reason)) => z3_detail = Some(format!("z3: {reason}")),
            None => {}
        }
    }
    if options.solver == SolverChoice::Relaxation && !polynomial {
        let domain = search_box(spec, model, c, vars);
        return match relax::check(&c.query, vars, &domain, options.timeout) {
            Ok(smt::SmtOutcome::Unsat) => done(Verdict::Valid, None, "relaxation", None),
            Ok(smt::SmtOutcome::Sat(_)) => done(
                Verdict::Unknown,
                None,
                "relaxation",
                Some("the polynomial relaxation has a model (not a counterexample)".into()),
            ),
            Ok(smt::SmtOutcome::Unknown(r)) => done(
                Verdict::Unknown,
                None,
                "relaxation",
                Some(format!("z3 on the relaxation: {r}")),
            ),
            Err(e) => done(Verdict::Unknown, None, "relaxation", Some(e.to_string())),
        };
    }
    if matches!(options.solver, SolverChoice::Z3 | SolverChoice::Relaxation) {
        let detail = z3_detail.unwrap_or_else(|| {
            "not polynomial: z3 cannot decide it (use --solver interval or auto)".into()
        });
        return done(Verdict::Unknown, None, "z3", Some(detail));
    }
    if polynomial && options.solver == SolverChoice::Auto {
        let detail = [
            interval_detail.map(|w| format!("interval prover: {w}")),
            sos_detail,
            z3_detail,
        ]
        .into_iter()
        .flatten()
        .collect::<Vec<_>>();
        return done(Verdict::Unknown, None, "z3", Some(detail.join("; ")));
    }
    match interval_decide(spec, model, c, vars, options, deadline, cache) {
        Outcome::Proved => done(Verdict::Valid, None, "interval", None),
        Outcome::Counterexample(cx) => done(
            Verdict::Invalid,
            Some(interval_report(vars, &cx, b, lie)),
            "interval",
            None,
        ),
        Outcome::Unknown(why, bx) => {
            let mut detail = match &z3_detail {
                Some(z) => format!("{z}; interval prover: {why}"),
                None => why,
            };
            if let Some(bx) = bx {
                let sides: Vec<String> = vars
                    .iter()
                    .zip(&bx)
                    .map(|(v, i)| format!("{v} in [{}, {}]", i.lo, i.hi))
                    .collect();
                detail.push_str(&format!(" (box: {})", sides.join(", ")));
            }
            done(Verdict::Unknown, None, "interval", Some(detail))
        }
    }
}

fn interval_report(
    vars: &[String],
    cx: &prover::Counterexample,
    b: &Expr,
    lie: &Expr,
) -> CounterexampleReport {
    let witness = match &cx.witness {
        Witness::Point => {
            "every constraint certainly holds at this point (interval arithmetic)".to_string()
        }
        Witness::SignChange { from, to } => format!(
            "B changes sign between {from:?} and {to:?} where every other constraint certainly holds: a root exists on that segment (the point is its approximation)"
        ),
    };
    report_point(vars, &cx.point, b, lie, witness)
}

/// A box containing every solution of the condition's query: the
/// intersection of its sets' bounding boxes, the input ranges, and the
/// box of every convex quadratic sublevel set the query requires.
fn search_box(spec: &Spec, model: &BarrierModel, c: &Condition, vars: &[String]) -> Vec<Interval> {
    let mut domain = vec![Interval::ENTIRE; vars.len()];
    for &set in &c.within {
        for (i, side) in formula::bounding_box(spec, set).iter().enumerate() {
            if let Some(x) = domain[i].intersect(&prover::side(side)) {
                domain[i] = x;
            }
        }
    }
    for (k, s) in model.symbolic_inputs.iter().enumerate() {
        if let Some(r) = &s.range {
            domain[model.states.len() + k] = prover::side(&Some(r.clone()));
        }
    }
    if let Some(axis) = &model.time {
        let zero = Rational::from_integer(0.into());
        let t = prover::side(&Some((zero, axis.horizon.clone())));
        if let Some(x) = domain[axis.state].intersect(&t) {
            domain[axis.state] = x;
        }
    }
    // `B <= 0` or `B = 0` for a convex quadratic B: its ellipsoid's box.
    sublevel::narrow(&c.query, vars, &mut domain);
    domain
}

/// Whether at least [`MIN_PUTINAR_TIME`] is left to `until`.
fn time_for_putinar(until: Instant) -> bool {
    until.saturating_duration_since(Instant::now()) >= MIN_PUTINAR_TIME
}

/// The Putinar prover on the condition, by `until`; why not, where it
/// does not prove it.
fn putinar_decide(
    spec: &Spec,
    model: &BarrierModel,
    c: &Condition,
    vars: &[String],
    until: Instant,
) -> Result<(), String> {
    #[cfg(feature = "sos")]
    {
        let domain = search_box(spec, model, c, vars);
        match putinar::prove(&c.query, vars, &domain, until) {
            putinar::Outcome::Proved => Ok(()),
            putinar::Outcome::Unknown(why) => Err(why),
        }
    }
    #[cfg(not(feature = "sos"))]
    {
        let _ = (spec, model, c, vars, until);
        Err("built without the `sos` feature".into())
    }
}

/// The interval prover on every disjunct of the condition, in parallel.
fn interval_decide(
    spec: &Spec,
    model: &BarrierModel,
    c: &Condition,
    vars: &[String],
    options: &Options,
    deadline: Instant,
    cache: &prover::AtomCache,
) -> Outcome {
    let Some(disjuncts) = c.query.dnf() else {
        return Outcome::Unknown(
            "the condition has too many disjuncts for the interval prover".into(),
            None,
        );
    };
    let domain = search_box(spec, model, c, vars);
    let budget = Budget {
        deadline,
        max_boxes: options.max_boxes,
        delta: options.delta,
    };
    let outcomes: Vec<Outcome> = disjuncts
        .par_iter()
        .map(
            |atoms| match BoxQuery::with_cache(atoms, vars, domain.clone(), cache) {
                Ok(q) => q.decide(&budget),
                Err(e) => Outcome::Unknown(e.to_string(), None),
            },
        )
        .collect();
    if let Some(cx) = outcomes
        .iter()
        .find(|o| matches!(o, Outcome::Counterexample(_)))
    {
        return cx.clone();
    }
    outcomes
        .into_iter()
        .find(|o| !matches!(o, Outcome::Proved))
        .unwrap_or(Outcome::Proved)
}
