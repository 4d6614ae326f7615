//! The second route for transcendental conditions: a sound polynomial
//! relaxation decided by Z3.
//!
//! Every function application `g(u)` (and every non-integer power) in the
//! query is replaced by a fresh variable `t`, constrained by facts that hold
//! for the true value on the search box:
//!
//! * its interval enclosure over the box (`lo <= t <= hi`);
//! * for `sin u` and `cos u` of the same `u`: `s² + c² = 1`;
//! * for `sin`/`cos` of a polynomial `u` with `|u| <= 1.5` on the box, the
//!   Taylor polynomial with its Lagrange remainder bound
//!   (`|sin u - (u - u³/6)| <= |u|⁵/120`, `|cos u - (1 - u²/2 + u⁴/24)| <= |u|⁶/720`),
//!   with `|u|` bounded by its enclosure;
//! * for `sqrt u`: `t >= 0` and `t² = u` where `u >= 0`.
//!
//! Every real solution of the original query extends to a solution of the
//! relaxation, so `unsat` proves the condition; `sat` proves nothing and is
//! reported as unknown.

use super::smt::{self, SmtOutcome};
use crate::exec::function::CompileError;
use crate::exec::interval::Interval;
use crate::exec::tape::Tape;
use crate::model::formula::{Formula, Rel};
use crate::symbolic::expr::{self as sx, Expr, Func};
use crate::symbolic::rational::{Rational, as_small_integer, rational_from_f64};
use std::ops::Div;
use std::time::Duration;

/// Replaces function applications by fresh variables (memoised).
fn abstract_calls(e: &Expr, found: &mut Vec<(Expr, String)>) -> Expr {
    let non_integer_power =
        matches!(e, Expr::Pow(p) if p.1.as_const().and_then(as_small_integer).is_none());
    if matches!(e, Expr::Call(..)) || non_integer_power {
        if let Some((_, name)) = found.iter().find(|(x, _)| x == e) {
            return sx::var(name);
        }
        let name = format!("relaxed_{}", found.len());
        found.push((e.clone(), name.clone()));
        return sx::var(&name);
    }
    e.map_children(&mut |c| abstract_calls(c, found))
}

fn q(x: f64) -> Option<Expr> {
    rational_from_f64(x).map(sx::constant)
}

fn within(t: Expr, iv: Interval) -> Vec<Formula> {
    let mut out = Vec::new();
    if let Some(lo) = q(iv.lo) {
        out.push(Formula::atom(lo, Rel::Le, t.clone()));
    }
    if let Some(hi) = q(iv.hi) {
        out.push(Formula::atom(t, Rel::Le, hi));
    }
    out
}

/// Why the relaxation could not be posed (the condition stays unknown).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum RelaxError {
    /// A function argument could not be compiled for its enclosure.
    #[error(transparent)]
    Compile(#[from] CompileError),
    /// Some atom stays non-polynomial after abstraction.
    #[error("the relaxation is not polynomial")]
    NotPolynomial,
}

/// Decides the polynomial relaxation of `query` over `vars` within `domain`.
pub fn check(
    query: &Formula,
    vars: &[String],
    domain: &[Interval],
    timeout: Duration,
) -> Result<SmtOutcome, RelaxError> {
    // Long by design: builds the relaxation in one pass: every abstracted call gets
    // enclosure facts whose form depends on its function.
    let mut found = Vec::new();
    let relaxed = query.map_exprs(&mut |e| abstract_calls(e, &mut found));
    let mut facts = vec![relaxed];
    // Enclosures over the search box, and the box itself.
    for (v, iv) in vars.iter().zip(domain) {
        facts.extend(within(sx::var(v), *iv));
    }
    let exprs: Vec<Expr> = found.iter().map(|(e, _)| e.clone()).collect();
    let tape = Tape::new(&exprs, vars)?;
    let (mut scratch, mut out) = (Vec::new(), Vec::new());
    tape.eval(domain, &mut scratch, &mut out);
    let enclosures = out.clone();
    for ((e, name), iv) in found.iter().zip(&enclosures) {
        let t = sx::var(name);
        facts.extend(within(t.clone(), *iv));
        if let Expr::Call(f, args) = e {
            let u = &args[0];
            let u_box = {
                let t = Tape::new(std::slice::from_ref(u), vars)?;
                t.eval(domain, &mut scratch, &mut out);
                out[0]
            };
            let reach = u_box.lo.abs().max(u_box.hi.abs());
            let poly_arg = u.is_polynomial();
            match f {
                Func::Sin | Func::Cos if poly_arg && reach <= 1.5 => {
                    // Taylor polynomial and Lagrange remainder bound M.
                    let (taylor, m) = if *f == Func::Sin {
                        (
                            sx::sub(
                                u.clone(),
                                sx::mul([
                                    sx::constant(Rational::new(1.into(), 6.into())),
                                    sx::pow(u.clone(), sx::int(3)),
                                ]),
                            ),
                            Interval::point(reach)
                                .powi(5)
                                .div(Interval::point(120.0))
                                .hi,
                        )
                    } else {
                        (
                            sx::add([
                                sx::int(1),
                                sx::mul([
                                    sx::constant(Rational::new((-1).into(), 2.into())),
                                    sx::pow(u.clone(), sx::int(2)),
                                ]),
                                sx::mul([
                                    sx::constant(Rational::new(1.into(), 24.into())),
                                    sx::pow(u.clone(), sx::int(4)),
                                ]),
                            ]),
                            Interval::point(reach)
                                .powi(6)
                                .div(Interval::point(720.0))
                                .hi,
                        )
                    };
                    if let Some(m) = q(m) {
                        let diff = sx::sub(t.clone(), taylor);
                        facts.push(Formula::atom(diff.clone(), Rel::Le, m.clone()));
                        facts.push(Formula::atom(sx::neg(m), Rel::Le, diff));
                    }
                }
                Func::Sqrt => {
                    facts.push(Formula::atom(t.clone(), Rel::Ge, sx::int(0)));
                    facts.push(Formula::Or(vec![
                        Formula::atom(u.clone(), Rel::Lt, sx::int(0)),
                        Formula::atom(sx::pow(t.clone(), sx::int(2)), Rel::Eq, u.clone()),
                    ]));
                }
                _ => {}
            }
            // sin² + cos² = 1 for a matching pair.
            if *f == Func::Sin
                && let Some((_, c)) = found
                    .iter()
                    .find(|(x, _)| *x == sx::call(Func::Cos, vec![u.clone()]))
            {
                facts.push(Formula::atom(
                    sx::add([
                        sx::pow(t.clone(), sx::int(2)),
                        sx::pow(sx::var(c), sx::int(2)),
                    ]),
                    Rel::Eq,
                    sx::int(1),
                ));
            }
        }
    }
    let mut all_vars = vars.to_vec();
    all_vars.extend(found.iter().map(|(_, n)| n.clone()));
    smt::check(&Formula::and(facts), &all_vars, timeout).ok_or(RelaxError::NotPolynomial)
}
